"""Soft-magnetic B-H curves as smooth, strictly monotone reluctivities ν(b²).

A curve is read from a CSV table of (H, B) points, validated, and interpolated as H(B) by a monotone
piecewise-cubic Hermite spline (Fritsch–Carlson slopes), whose slope at the last point is set to 1/μ0
so that the extension beyond the table, H = H_n + (B − B_n)/μ0, joins it with a continuous slope.
(A table that stops short of saturation, whose last secant slope is below 1/(3 μ0), keeps the
Fritsch–Carlson bound at its end instead, and its slope jumps to 1/μ0 there.)
Everything the solver needs follows from that one function:

- reluctivity ν(b²) = H(b)/b                             [m/H]
- its derivative dν/d(b²) = (H′(b) − ν)/(2 b²)           [m/(H T²)]
- energy density w(b) = ∫₀ᵇ H(b′) db′                    [J/m³]

so the Newton tangent dH/dB = ν I + 2 ν′(b²) B Bᵀ has eigenvalues ν and H′(b), both positive.

References
----------
F. N. Fritsch, R. E. Carlson, "Monotone piecewise cubic interpolation", SIAM J. Numer. Anal. 17 (1980) 238-246.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicHermiteSpline, PchipInterpolator

from ..errors import InputError
from ..integrity import StrPath
from ..io import read_text

MU0 = 4e-7 * np.pi
"""Vacuum permeability [H/m] (the pre-2019 exact value; the 2019 SI value differs by 1e-10)."""

MAX_FLUX_DENSITY = 5.0
"""Largest flux density a B-H table may reach [T]: its points past saturation lie near B = Js + μ0 H,
with Js ≤ 2.45 T for any known material (Fe-Co alloys); 5 T allows the μ0 H tail of a measured curve."""


class Interpolant(Protocol):
    """What the curves use of a SciPy piecewise polynomial (``CubicHermiteSpline``, ``PchipInterpolator``, their
    antiderivatives): its values, or its ``nu``-th derivative, at ``x``."""

    def __call__(self, x: ArrayLike, nu: int = 0) -> NDArray[np.float64]: ...


def read_bh_table(path: StrPath) -> pd.DataFrame:
    """Read a B-H CSV file with columns ``H_A_per_m,B_T`` (more columns allowed, ``#`` comments allowed).

    Parameters
    ----------
    path : str or Path
        The CSV file.

    Returns
    -------
    pandas.DataFrame
        The table, with at least the columns ``H_A_per_m`` [A/m] and ``B_T`` [T].

    Raises
    ------
    InputError
        If the file is missing, unreadable, lacks a column or holds a non-numeric value.
    """
    path = Path(path)
    text = read_text(path, missing="material file not found")
    try:
        table = pd.read_csv(io.StringIO(text), comment="#", skipinitialspace=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError):
        raise InputError(
            "not a readable CSV table (expected a header line H_A_per_m,B_T and rows of numbers)", source=str(path)
        ) from None
    for column in ("H_A_per_m", "B_T"):
        if column not in table.columns:
            # the header is not quoted: the path may point at a file that is not a material at all
            raise InputError(
                f"missing column {column!r}: the header must name H_A_per_m and B_T "
                f"({len(table.columns)} columns found)",
                source=str(path),
            )
        values = pd.to_numeric(table[column], errors="coerce")
        bad = np.flatnonzero(~np.isfinite(values.to_numpy(dtype=float)))
        if bad.size:
            raise InputError(f"{column} is not a finite number", source=str(path), field=f"data row {bad[0] + 1}")
        table[column] = values.astype(float)
    return table


def validate_bh_points(h: ArrayLike, b: ArrayLike, source: str = "B-H curve") -> None:
    """Check that (H, B) points start at (0, 0) and increase strictly in both H and B.

    Raises
    ------
    InputError
        Naming the source and the first offending data row (1-based, header excluded).
    """
    h = np.asarray(h, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if h.size < 3:
        raise InputError(f"needs at least 3 points (0,0 and two more), got {h.size}", source=source)
    if h[0] != 0.0 or b[0] != 0.0:
        raise InputError(
            f"must start at H = 0 A/m, B = 0 T, starts at ({h[0]:g}, {b[0]:g})", source=source, field="data row 1"
        )
    for name, values in (("H_A_per_m", h), ("B_T", b)):
        steps = np.diff(values)
        bad = np.flatnonzero(steps <= 0)
        if bad.size:
            row = bad[0] + 2
            raise InputError(
                f"{name} must increase strictly: {values[row - 2]:g} then {values[row - 1]:g}",
                source=source,
                field=f"data row {row}",
            )
    # physical plausibility: a magnetisable material (mu_r >= 1 at every point) of credible saturation
    below = np.flatnonzero(b[1:] < MU0 * h[1:] * (1 - 1e-9))
    if below.size:
        row = below[0] + 2
        raise InputError(
            f"B = {b[row - 1]:g} T at H = {h[row - 1]:g} A/m is below mu0 H (relative permeability "
            "< 1): not a steel or an MR fluid; check the columns' order and units",
            source=source,
            field=f"data row {row}",
        )
    if b[-1] > MAX_FLUX_DENSITY:
        raise InputError(
            f"B reaches {b[-1]:g} T: no magnetic material saturates above {MAX_FLUX_DENSITY:g} T "
            "(pure iron 2.15 T, FeCo alloys 2.4 T); check the units (T, not mT or gauss)",
            source=source,
            field=f"data row {b.size}",
        )


@dataclass(frozen=True, eq=False)
class BHCurve:
    """A nonlinear isotropic soft-magnetic material.

    Parameters
    ----------
    h : array_like
        Field strength points [A/m], starting at 0, strictly increasing.
    b : array_like
        Flux density points [T], starting at 0, strictly increasing.
    name : str
        Name used in messages and outputs.
    source : str
        Where the points come from (file path or citation).
    """

    h: NDArray[np.float64]
    b: NDArray[np.float64]
    name: str = "B-H curve"
    source: str = ""
    _h_of_b: Interpolant = field(init=False, repr=False)
    _w_of_b: Interpolant = field(init=False, repr=False)

    def __post_init__(self) -> None:
        h = np.asarray(self.h, dtype=np.float64)
        b = np.asarray(self.b, dtype=np.float64)
        validate_bh_points(h, b, source=self.source or self.name)
        slopes = PchipInterpolator(b, h).derivative()(b)
        # End the spline with the slope 1/mu0 of the extension, unless the Fritsch-Carlson bound
        # (slope <= 3 x secant) forbids it: a table that stops short of saturation then has a kink there.
        secant = (h[-1] - h[-2]) / (b[-1] - b[-2])
        slopes[-1] = min(1.0 / MU0, 3.0 * secant)
        spline = CubicHermiteSpline(b, h, slopes, extrapolate=False)
        object.__setattr__(self, "h", h)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "_h_of_b", spline)
        object.__setattr__(self, "_w_of_b", spline.antiderivative())
        fine = np.linspace(0.0, b[-1], 4001)
        if np.any(spline(fine, 1) <= 0):  # pragma: no cover - guaranteed by Fritsch-Carlson
            raise InputError("interpolated B-H curve is not strictly monotone", source=self.source or self.name)

    @classmethod
    def from_csv(cls, path: StrPath, name: str | None = None) -> BHCurve:
        """Load a curve from a CSV file with columns ``H_A_per_m,B_T``."""
        table = read_bh_table(path)
        return cls(
            table["H_A_per_m"].to_numpy(), table["B_T"].to_numpy(), name=name or Path(path).stem, source=str(path)
        )

    # --- the curve and its derivative, with the mu0 extension -------------------------------------------
    @property
    def b_max(self) -> float:
        """Last tabulated flux density [T]."""
        return float(self.b[-1])

    last_slope = 1.0 / MU0
    """dH/dB beyond the last tabulated point [A/(m T)]: the slope of vacuum."""

    def h_of_b(self, b: ArrayLike) -> NDArray[np.float64]:
        """Field strength H(b) [A/m] for flux density magnitudes ``b`` ≥ 0 [T]."""
        b = np.asarray(b, dtype=np.float64)
        inside = b <= self.b_max
        return np.where(
            inside, self._h_of_b(np.minimum(b, self.b_max)), self.h[-1] + (b - self.b_max) * self.last_slope
        )

    def dh_db(self, b: ArrayLike) -> NDArray[np.float64]:
        """Differential reluctivity dH/dB [A/(m T)] at flux density magnitudes ``b`` [T]."""
        b = np.asarray(b, dtype=np.float64)
        return np.where(b <= self.b_max, self._h_of_b(np.minimum(b, self.b_max), 1), self.last_slope)

    def b_of_h(self, h: ArrayLike) -> NDArray[np.float64]:
        """Flux density B(h) [T] for field strengths ``h`` ≥ 0 [A/m] (inverse of `h_of_b`)."""
        h = np.asarray(h, dtype=np.float64)
        h_max = float(self.h[-1])
        b_ext = self.b_max + (h - h_max) / self.last_slope
        inside = h <= h_max
        if not np.any(inside):
            return b_ext
        # Invert the monotone spline segment by segment with a few safeguarded Newton steps.
        hh = np.minimum(h, h_max)
        b = np.interp(hh, self.h, self.b)
        for _ in range(30):
            step = (self._h_of_b(b) - hh) / self._h_of_b(b, 1)
            b = np.clip(b - step, 0.0, self.b_max)
            if np.all(np.abs(step) < 1e-13):
                break
        return np.where(inside, b, b_ext)

    # --- what the solver uses ---------------------------------------------------------------------------
    def nu(self, b2: ArrayLike) -> NDArray[np.float64]:
        """Reluctivity ν = H/B [m/H] as a function of b² = |B|² [T²]; ν(0) = dH/dB at 0."""
        b = np.sqrt(np.asarray(b2, dtype=np.float64))
        small = b < 1e-9
        safe = np.where(small, 1.0, b)
        return np.where(small, self.dh_db(0.0), self.h_of_b(safe) / safe)

    def dnu_db2(self, b2: ArrayLike) -> NDArray[np.float64]:
        """Derivative dν/d(b²) [m/(H T²)], consistent with `nu`.

        It behaves like 1/b as b → 0 (H(b) has a quadratic term), but the Newton tangent term
        2 ν′ B Bᵀ it multiplies stays bounded and tends to zero.
        """
        return self.nu_dnu_db2(b2)[1]

    def nu_dnu_db2(self, b2: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """`nu` [m/H] and `dnu_db2` [m/(H T²)] together, from one evaluation of H(b) and one of dH/dB (the
        Newton tangent needs both; apart they take three)."""
        b = np.sqrt(np.asarray(b2, dtype=np.float64))
        safe = np.maximum(b, 1e-9)
        ratio = self.h_of_b(safe) / safe
        # below 1e-9 T, nu takes its limit dH/dB(0); dnu_db2 keeps its value at 1e-9 T
        nu = np.where(b < 1e-9, self.dh_db(0.0), ratio)
        return nu, (self.dh_db(safe) - ratio) / (2.0 * safe**2)

    def energy_density(self, b2: ArrayLike) -> NDArray[np.float64]:
        """Stored magnetic energy density w = ∫₀ᵇ H db′ [J/m³] as a function of b² [T²]."""
        b = np.sqrt(np.asarray(b2, dtype=np.float64))
        inside = b <= self.b_max
        bi = np.minimum(b, self.b_max)
        w_in = self._w_of_b(bi) - self._w_of_b(0.0)
        db = np.maximum(b - self.b_max, 0.0)
        w_max = self._w_of_b(self.b_max) - self._w_of_b(0.0)
        w_out = w_max + self.h[-1] * db + 0.5 * self.last_slope * db**2
        return np.where(inside, w_in, w_out)


@dataclass(frozen=True)
class LinearMaterial:
    """A linear isotropic material of constant relative permeability.

    Parameters
    ----------
    mu_r : float
        Relative permeability [-], > 0.
    name : str
        Name used in messages and outputs.
    """

    mu_r: float = 1.0
    name: str = "air"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.mu_r) and self.mu_r > 0):
            raise InputError(
                f"relative permeability must be a finite number > 0, got {self.mu_r!r}", field=f"{self.name}.mu_r"
            )

    def nu(self, b2: ArrayLike) -> NDArray[np.float64]:
        """Reluctivity 1/(μr μ0) [m/H], the same at every b² [T²]."""
        return np.full_like(np.asarray(b2, dtype=np.float64), 1.0 / (self.mu_r * MU0))

    def dnu_db2(self, b2: ArrayLike) -> NDArray[np.float64]:
        """Zero: the reluctivity does not depend on the field."""
        return np.zeros_like(np.asarray(b2, dtype=np.float64))

    def energy_density(self, b2: ArrayLike) -> NDArray[np.float64]:
        """Energy density ½ ν b² [J/m³]."""
        return 0.5 * self.nu(b2) * np.asarray(b2, dtype=np.float64)

    def h_of_b(self, b: ArrayLike) -> NDArray[np.float64]:
        """Field strength ν b [A/m]."""
        return np.asarray(b, dtype=np.float64) / (self.mu_r * MU0)
