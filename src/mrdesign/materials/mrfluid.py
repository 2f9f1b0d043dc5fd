"""Magnetorheological fluids: magnetisation curve, yield stress τy(B) and off-state viscosity.

A fluid is described by a CSV table with columns ``H_A_per_m,B_T,tau_y_Pa`` (its magnetisation curve and
its field-dependent yield stress at the same field strengths) and a small TOML file with its plastic
viscosity and density. The FEM gives the flux density B in the gap, so the yield stress is looked up as
τy(B) by monotone interpolation of (B_i, τy_i); above the table it stays at its last (saturated) value.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator

from ..errors import InputError
from ..integrity import StrPath
from ..io import read_toml
from .bh import BHCurve, Interpolant, read_bh_table


@dataclass(frozen=True, eq=False)
class MRFluid:
    """An MR fluid in the Bingham-plastic description.

    Parameters
    ----------
    name : str
        Product name.
    magnetic : BHCurve
        Magnetisation curve B(H) of the fluid (used as the gap material in the FEM).
    b_points, tau_points : ndarray
        Flux density [T] and yield stress [Pa] at the same field strengths, both increasing.
    plastic_viscosity : float
        Off-state plastic viscosity η [Pa s].
    density : float
        Density [kg/m³].
    """

    name: str
    magnetic: BHCurve
    b_points: NDArray[np.float64]
    tau_points: NDArray[np.float64]
    plastic_viscosity: float
    density: float
    _tau_of_b: Interpolant = field(init=False, repr=False)

    def __post_init__(self) -> None:
        tau = np.asarray(self.tau_points, dtype=np.float64)
        if not np.all(np.isfinite(tau)) or np.any(tau < 0):
            raise InputError("tau_y_Pa must be finite and >= 0", source=self.magnetic.source)
        if np.any(np.diff(tau) < 0):
            raise InputError("tau_y_Pa must not decrease with H", source=self.magnetic.source)
        object.__setattr__(self, "_tau_of_b", PchipInterpolator(self.b_points, tau))
        for name, value in (("plastic_viscosity", self.plastic_viscosity), ("density", self.density)):
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"must be a finite number > 0, got {value!r}", source=self.name, field=name)

    @classmethod
    def from_toml(cls, path: StrPath) -> MRFluid:
        """Load a fluid from its TOML description (which names its CSV curves file, relative to it)."""
        path = Path(path)
        data = read_toml(path)
        for key in ("name", "curves", "plastic_viscosity", "density"):
            if key not in data:
                raise InputError("missing key", source=str(path), field=key)
        for key in ("plastic_viscosity", "density"):
            if isinstance(data[key], bool) or not isinstance(data[key], (int, float)):
                raise InputError(f"must be a number, got {data[key]!r}", source=str(path), field=key)
        if not isinstance(data["name"], str) or not isinstance(data["curves"], str):
            raise InputError("name and curves must be text", source=str(path), field="curves")
        curves = path.parent / data["curves"]
        table = read_bh_table(curves)
        if "tau_y_Pa" not in table.columns:
            raise InputError("missing column 'tau_y_Pa'", source=str(curves))
        table["tau_y_Pa"] = pd.to_numeric(table["tau_y_Pa"], errors="coerce")
        magnetic = BHCurve(
            table["H_A_per_m"].to_numpy(), table["B_T"].to_numpy(), name=data["name"], source=str(curves)
        )
        return cls(
            name=data["name"],
            magnetic=magnetic,
            b_points=magnetic.b,
            tau_points=table["tau_y_Pa"].to_numpy(dtype=float),
            plastic_viscosity=float(data["plastic_viscosity"]),
            density=float(data["density"]),
        )

    def yield_stress(self, b: ArrayLike) -> NDArray[np.float64]:
        """Yield stress τy [Pa] at flux density magnitude ``b`` [T]; constant above the table."""
        b = np.clip(np.abs(np.asarray(b, dtype=np.float64)), 0.0, self.b_points[-1])
        return self._tau_of_b(b)

    def field_strength(self, b: ArrayLike) -> NDArray[np.float64]:
        """Field strength H [A/m] in the fluid at flux density magnitude ``b`` [T]."""
        return self.magnetic.h_of_b(np.abs(np.asarray(b, dtype=np.float64)))
