"""The gap's yield stress against coil current, from the FEM, cached per geometry and material set.

The damper stages need, for each coil current, the yield stress of the fluid along the gap. The gap is
described as segments in series, each of a length and a yield stress:

- ``poles`` (the classic model): one segment per pole with τy at the pole's mean |B|, and one field-free
  segment for the rest of the gap (coil groove and flanges);
- ``profile``: the whole gap cut into short slices, each with τy averaged over the gap height at its z
  (three-point Gauss rule across the gap), which counts the fringing field beyond the pole edges.

This module runs the magnetostatic sweep once and keeps its results in a cache folder under a key that
hashes everything that changes the field: the piston dimensions, the data of every material, the
element order, the mesh scale and the package version.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, TypeAlias

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator

from . import __version__, cache
from .errors import InputError
from .integrity import StrPath
from .io import write_csv
from .magnetics.fields import flux_density_at
from .magnetics.piston import DEFAULT_ORDER, PistonModel, piston_materials
from .progress import Progress, as_progress

if TYPE_CHECKING:
    from .magnetics.cad import CadPiston
    from .magnetics.geometry import PistonGeometry

AnyPiston: TypeAlias = "PistonGeometry | CadPiston"
"""A piston the FEM solves: parametric (`PistonGeometry`) or from CAD (`CadPiston`)."""

# every float of the cache read back bit for bit: pandas < 3's default parser is off by an ulp, pandas 3's is exact
# (and deprecates the option)
_EXACT_FLOATS = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}

POLE_COLUMNS = (
    "current_A",
    "pole",
    "mean_B_T",
    "flux_Br_T",
    "tau_y_Pa",
    "flux_linkage_Wb",
    "inductance_secant_H",
    "inductance_incremental_H",
    "steel_B_max_T",
)
PROFILE_COLUMNS = ("current_A", "z_m", "length_m", "tau_y_Pa")
YIELD_MODELS = ("poles", "profile")
PROFILE_SLICES = 120


@dataclass(frozen=True)
class GapField:
    """Yield stress of the gap segments against coil current.

    Attributes
    ----------
    currents_A : ndarray, shape (n_I,)
        Currents the FEM solved, increasing [A].
    segment_lengths_m : ndarray, shape (n_s,)
        Axial length of each segment of the gap [m]; they add up to the gap length.
    tau_y_Pa : ndarray, shape (n_I, n_s)
        Yield stress of each segment at each current [Pa].
    yield_model : str
        ``poles`` or ``profile`` (module docstring).
    poles : DataFrame
        The per-pole FEM table (``POLE_COLUMNS``), for reports.
    """

    currents_A: NDArray[np.float64]
    segment_lengths_m: NDArray[np.float64]
    tau_y_Pa: NDArray[np.float64]
    yield_model: str
    poles: pd.DataFrame

    def __post_init__(self) -> None:
        if self.tau_y_Pa.shape != (self.currents_A.size, self.segment_lengths_m.size):
            raise ValueError("tau_y_Pa must have one row per current and one column per segment")

    def yield_stress(self, current_A: ArrayLike) -> NDArray[np.float64]:
        """Yield stress per segment at ``current_A`` [Pa], shape (*current.shape, n_s).

        Monotone interpolation between the solved currents; a current outside them is an error.
        """
        current = np.asarray(current_A, dtype=np.float64)
        lo, hi = self.currents_A[0], self.currents_A[-1]
        bad = ~np.isfinite(current) | (current < lo - 1e-9) | (current > hi + 1e-9)
        if np.any(bad):
            raise InputError(
                f"coil current must lie in the solved range {lo:g}…{hi:g} A, got "
                f"{float(np.atleast_1d(current)[np.atleast_1d(bad)][0]):g}",
                source="gap field",
                field="current",
            )
        if self.currents_A.size == 1:
            tau: NDArray[np.float64] = np.broadcast_to(self.tau_y_Pa[0], current.shape + self.tau_y_Pa.shape[1:]).copy()
            return tau
        tau = PchipInterpolator(self.currents_A, self.tau_y_Pa, axis=0)(np.clip(current, lo, hi))
        return tau

    def pole_yield_stress(self, current_A: ArrayLike) -> NDArray[np.float64]:
        """τy at each pole's mean |B| [Pa], shape (*current.shape, n_poles), for reports."""
        wide = self.poles.pivot(index="current_A", columns="pole", values="tau_y_Pa").sort_index()
        table = wide.to_numpy(float)
        tau: NDArray[np.float64]
        if wide.shape[0] == 1:
            tau = np.broadcast_to(table[0], np.shape(current_A) + (wide.shape[1],)).copy()
        else:
            tau = PchipInterpolator(wide.index.to_numpy(float), table, axis=0)(current_A)
        return tau


def field_key(geometry: AnyPiston, order: int = DEFAULT_ORDER, mesh_scale: float = 1.0) -> str:
    """A short hash of everything that determines the gap field [-]."""
    fluid, regions = piston_materials(geometry)
    description = {
        "geometry": geometry.fingerprint(),
        "materials": {region: _material_fingerprint(m) for region, m in sorted(regions.items())},
        "fluid": _material_fingerprint(fluid) + _material_fingerprint(fluid.magnetic),
        "order": order,
        "mesh_scale": mesh_scale,
        "version": __version__,
        "profile_slices": PROFILE_SLICES,
    }
    return cache.key(description)


def gap_field(
    geometry: AnyPiston,
    currents_A: ArrayLike,
    yield_model: str = "poles",
    cache_dir: StrPath | None = None,
    order: int = DEFAULT_ORDER,
    mesh_scale: float = 1.0,
    progress: Progress | Callable[[str], None] | None = None,
) -> GapField:
    """The gap field at the given currents, from the cache where it has them, else from the FEM.

    Parameters
    ----------
    geometry : Piston
        The piston, parametric or from CAD.
    currents_A : array_like
        Coil currents [A].
    yield_model : str
        ``poles`` or ``profile``.
    cache_dir : path or None
        Folder for cached tables; currents already solved for this key are reused, the others solved
        (with warm starts) and added. None disables the cache.
    order, mesh_scale : int, float
        FEM element order and mesh scale.
    progress : mrdesign.progress.Progress, callable or None
        Where the solves are counted and the cache use noted (`mrdesign.progress.as_progress`).
    """
    if yield_model not in YIELD_MODELS:
        raise InputError(
            f"must be one of {YIELD_MODELS}, got {yield_model!r}",
            source=geometry.source or geometry.name,
            field="damper.yield_model",
        )
    currents = np.unique(np.round(np.asarray(currents_A, dtype=float), 12))
    poles, profile = _cached_tables(geometry, currents, cache_dir, order, mesh_scale, as_progress(progress))
    if yield_model == "poles":
        lengths = np.array([b - a for a, b in geometry.pole_spans()])
        lengths = np.append(lengths, geometry.piston_length - lengths.sum())
        wide = poles.pivot(index="current_A", columns="pole", values="tau_y_Pa").sort_index().to_numpy(float)
        tau = np.column_stack([wide, np.zeros(len(wide))])
    else:
        lengths = profile[profile["current_A"] == currents[0]]["length_m"].to_numpy(float)
        tau = profile.pivot(index="current_A", columns="z_m", values="tau_y_Pa").sort_index().to_numpy(float)
    return GapField(currents, lengths, tau, yield_model, poles)


def _cached_tables(
    geometry: AnyPiston,
    currents: NDArray[np.float64],
    cache_dir: StrPath | None,
    order: int,
    mesh_scale: float,
    progress: Progress,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(per-pole table, profile table) at ``currents``, solving the ones the cache lacks."""
    empty = pd.DataFrame(columns=POLE_COLUMNS), pd.DataFrame(columns=PROFILE_COLUMNS)
    if cache_dir is None:
        poles, profile = _completed(*empty, geometry, currents, order, mesh_scale, progress)
        return _select(poles, currents), _select(profile, currents)
    key = field_key(geometry, order, mesh_scale)
    folder = Path(cache_dir).resolve()
    stem = folder / f"gap-field-{geometry.name}-{key}"
    if stem.parent != folder:  # design names are slugs; never write outside the cache all the same
        raise InputError("the cache entry would leave the cache folder", source=str(cache_dir), field="name")
    files = {"poles": stem.with_suffix(".poles.csv"), "profile": stem.with_suffix(".profile.csv")}
    sums = stem.with_suffix(".sha256")
    # one writer of an entry at a time: a second process computing the same field waits, then reads it
    with cache.entry_lock(stem):
        cached = _read_checked(files, sums, key) if all(p.exists() for p in (*files.values(), sums)) else None
        poles, profile = cached or empty
        before = len(poles)
        poles, profile = _completed(poles, profile, geometry, currents, order, mesh_scale, progress)
        if len(poles) > before:
            write_csv(files["poles"], poles)
            write_csv(files["profile"], profile)
            cache.write_sums(sums, key, files)  # last: an entry is trusted only when both tables match it
    return _select(poles, currents), _select(profile, currents)


def _completed(
    poles: pd.DataFrame,
    profile: pd.DataFrame,
    geometry: AnyPiston,
    currents: NDArray[np.float64],
    order: int,
    mesh_scale: float,
    progress: Progress,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The tables with the ``currents`` they lack solved (with warm starts) and merged in."""
    known = np.intersect1d(
        np.round(poles["current_A"].to_numpy(float), 12), np.round(profile["current_A"].to_numpy(float), 12)
    )
    missing = [i for i in currents if not np.isclose(known, i, atol=1e-9).any()]
    if missing:
        progress.note(
            f"gap field of {geometry.name}: {len(missing)} of {len(currents)} currents to solve (FEM, P{order})"
            + (f", {len(currents) - len(missing)} from the cache" if len(missing) < len(currents) else "")
        )
        new_poles, new_profile = _solve(geometry, missing, order, mesh_scale, progress)
        poles = _merge(poles, new_poles, ["current_A", "pole"])
        profile = _merge(profile, new_profile, ["current_A", "z_m"])
    else:
        progress.note(f"gap field of {geometry.name}: all {len(currents)} currents from the cache")
    return poles, profile


def _read_checked(files: Mapping[str, Path], sums: Path, key: str) -> tuple[pd.DataFrame, pd.DataFrame] | None:
    """The cached (poles, profile) tables if their checksums, key and columns hold, else None (with a
    warning: the entry is then solved again and rewritten)."""
    ok = cache.sums_hold(sums, key, files)
    try:
        if ok:
            poles, profile = (pd.read_csv(files[name], **_EXACT_FLOATS) for name in ("poles", "profile"))
            ok = (
                list(poles.columns) == list(POLE_COLUMNS)
                and list(profile.columns) == list(PROFILE_COLUMNS)
                and np.isfinite(poles.to_numpy(float)).all()
                and np.isfinite(profile.to_numpy(float)).all()
            )
    except (OSError, ValueError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError):
        ok = False
    if not ok:
        warnings.warn(f"FEM cache entry {files['poles'].name} is corrupt or was edited: solving it again", stacklevel=4)
        return None
    return poles, profile


def _solve(
    geometry: AnyPiston, currents: Sequence[float], order: int, mesh_scale: float, progress: Progress
) -> tuple[pd.DataFrame, pd.DataFrame]:
    model = PistonModel(geometry, order=order, mesh_scale=mesh_scale)
    edges = np.linspace(*geometry.gap_extent(), PROFILE_SLICES + 1)
    z_mid = 0.5 * (edges[1:] + edges[:-1])
    # three-point Gauss rule across the gap height at each slice's middle
    r_in, g = geometry.radius, geometry.gap
    gauss_x, gauss_w = np.polynomial.legendre.leggauss(3)
    radii = r_in + g / 2 * (1 + gauss_x)
    points = np.vstack([np.repeat(radii, z_mid.size), np.tile(z_mid, radii.size)])
    pole_rows, profile_rows = [], []
    for result in model.sweep(currents, progress=progress):
        for k, pole in enumerate(result.poles, start=1):
            pole_rows.append(
                (
                    result.current_A,
                    k,
                    pole.mean_B_T,
                    pole.flux_Br_T,
                    pole.tau_y_Pa,
                    result.flux_linkage_Wb,
                    result.inductance_secant_H,
                    result.inductance_incremental_H,
                    result.steel_B_max_T,
                )
            )
        br, bz = flux_density_at(result.solution, points)
        tau = model.fluid.yield_stress(np.hypot(br, bz)).reshape(radii.size, z_mid.size)
        mean_tau = gauss_w @ tau / 2.0
        profile_rows += [(result.current_A, z, dz, t) for z, dz, t in zip(z_mid, np.diff(edges), mean_tau)]
    return pd.DataFrame(pole_rows, columns=POLE_COLUMNS), pd.DataFrame(profile_rows, columns=PROFILE_COLUMNS)


def _merge(old: pd.DataFrame, new: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    merged = new if old.empty else pd.concat([old, new], ignore_index=True)
    return merged.sort_values(keys).reset_index(drop=True)


def _select(table: pd.DataFrame, currents: NDArray[np.float64]) -> pd.DataFrame:
    mask = np.isclose(table["current_A"].to_numpy(float)[:, None], currents[None, :], atol=1e-9).any(axis=1)
    return table[mask].reset_index(drop=True)


def _material_fingerprint(material: object) -> str:
    """Hash of a material's defining data (its B-H points, or its permeability)."""
    parts = [type(material).__name__]
    for attr in ("h", "b", "mu_r", "b_points", "tau_points", "plastic_viscosity"):
        value = getattr(material, attr, None)
        if value is not None:
            parts.append(np.asarray(value, dtype=np.float64).tobytes().hex())
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:16]
