"""Gap field per pole against coil current, from the FEM, cached per geometry and material set.

The damper stages need, for each coil current, the mean flux density and the yield stress over each
pole and the coil's flux linkage. This module runs the magnetostatic sweep once and keeps the table in a
cache folder under a key that hashes everything that changes the field: the piston dimensions, the
contents of every material file, the element order, the mesh scale and the package version.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pandas as pd

from .. import __version__
from ..geometry import PistonGeometry
from ..io import write_csv
from ..magnetics.piston import PistonModel, piston_materials

COLUMNS = ("current_A", "pole", "mean_B_T", "mean_Br_T", "tau_y_Pa", "flux_linkage_Wb", "inductance_secant_H",
           "inductance_incremental_H", "steel_B_max_T")


def field_key(geometry: PistonGeometry, order: int = 1, mesh_scale: float = 1.0) -> str:
    """A short hash of everything that determines the gap field [-]."""
    fluid, regions = piston_materials(geometry)
    description = {
        "geometry": {k: v for k, v in dataclasses.asdict(geometry).items() if k not in ("name", "source",
                                                                                        "materials")},
        "materials": {region: _material_fingerprint(m) for region, m in sorted(regions.items())},
        "fluid": _material_fingerprint(fluid) + _material_fingerprint(fluid.magnetic),
        "order": order, "mesh_scale": mesh_scale, "version": __version__,
    }
    text = json.dumps(description, sort_keys=True, default=_jsonable)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def gap_field_table(geometry: PistonGeometry, currents_A, cache_dir=None, order: int = 1,
                    mesh_scale: float = 1.0, progress=None) -> pd.DataFrame:
    """Per-pole gap field for each current, one row per (current, pole).

    Parameters
    ----------
    geometry : PistonGeometry
        The piston.
    currents_A : array_like
        Coil currents [A].
    cache_dir : path or None
        Folder for cached tables; currents already solved for this key are reused, the others solved
        (with warm starts) and added. None disables the cache.
    order, mesh_scale : int, float
        FEM element order and mesh scale.
    progress : callable or None
        Called with each solved current [A].

    Returns
    -------
    DataFrame with the columns of ``COLUMNS``, sorted by current and pole.
    """
    currents = np.unique(np.round(np.asarray(currents_A, dtype=float), 12))
    path = None
    cached = pd.DataFrame(columns=COLUMNS)
    if cache_dir is not None:
        path = Path(cache_dir) / f"gap-field-{geometry.name}-{field_key(geometry, order, mesh_scale)}.csv"
        if path.exists():
            cached = pd.read_csv(path)
    missing = [i for i in currents if not np.isclose(cached["current_A"].to_numpy(float), i, atol=1e-9).any()]
    if missing:
        model = PistonModel(geometry, order=order, mesh_scale=mesh_scale)
        rows = []
        for result in model.sweep(missing, progress=progress):
            for k, pole in enumerate(result.poles, start=1):
                rows.append((result.current_A, k, pole.mean_B_T, pole.mean_Br_T, pole.tau_y_Pa,
                             result.flux_linkage_Wb, result.inductance_secant_H, result.inductance_incremental_H,
                             result.steel_B_max_T))
        fresh = pd.DataFrame(rows, columns=COLUMNS)
        cached = fresh if cached.empty else pd.concat([cached, fresh], ignore_index=True)
        cached = cached.sort_values(["current_A", "pole"]).reset_index(drop=True)
        if path is not None:
            write_csv(path, cached)
    mask = np.isclose(cached["current_A"].to_numpy(float)[:, None], currents[None, :], atol=1e-9).any(axis=1)
    return cached[mask].reset_index(drop=True)


def pole_yield_stress(table: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Currents [A] and the yield stress per pole [Pa], shape (n_currents, n_poles), from a field table."""
    wide = table.pivot(index="current_A", columns="pole", values="tau_y_Pa").sort_index()
    return wide.index.to_numpy(float), wide.to_numpy(float)


def _material_fingerprint(material) -> str:
    """Hash of a material's defining data (its B-H points, or its permeability)."""
    parts = [type(material).__name__]
    for attr in ("h", "b", "mu_r", "b_points", "tau_points", "plastic_viscosity"):
        value = getattr(material, attr, None)
        if value is not None:
            parts.append(np.asarray(value, dtype=float).tobytes().hex())
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:16]


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return str(value)
