"""Steady force–velocity maps F(v, I) of a damper and their dynamic range."""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from .hydraulics import MRDamper


def check_grid(
    values: ArrayLike, name: str, unit: str, low: float = -np.inf, high: float = np.inf
) -> NDArray[np.float64]:
    """A 1-D grid of finite values within [low, high], or an InputError naming ``name``."""
    grid = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if grid.ndim != 1 or grid.size == 0:
        raise InputError("must be a non-empty list of numbers", source="grid", field=name)
    bad = ~np.isfinite(grid) | (grid < low) | (grid > high)
    if np.any(bad):
        raise InputError(
            f"every value must be a finite number in {low:g}…{high:g} {unit}, got {float(grid[bad][0]):g}",
            source="grid",
            field=name,
        )
    return grid


def force_velocity_map(
    damper: MRDamper, currents_A: ArrayLike, velocities_m_s: ArrayLike, position_m: float = 0.0
) -> pd.DataFrame:
    """The steady force at each (current, velocity), one tidy row per pair.

    Parameters
    ----------
    damper : MRDamper
        The damper, with its gap field.
    currents_A : array_like, shape (n_I,)
        Coil currents [A], within the solved range of the gap field.
    velocities_m_s : array_like, shape (n_v,)
        Rod velocities [m/s], positive in extension.
    position_m : float
        Rod extension from mid-stroke at which the map is taken [m].

    Returns
    -------
    DataFrame with current_A, velocity_m_s, force_N, gap_force_N, gas_force_N, friction_force_N,
    pressure_drop_Pa, cavitating, and tau_y_pole<k>_Pa (at each pole's mean |B|).
    """
    currents = check_grid(currents_A, "currents", "A", 0.0, np.inf)
    velocities = check_grid(velocities_m_s, "velocities", "m/s", -10.0, 10.0)
    f = damper.steady_force(position_m, velocities[None, :], currents[:, None])
    shape = (currents.size, velocities.size)
    table = pd.DataFrame(
        {
            "current_A": np.repeat(currents, velocities.size),
            "velocity_m_s": np.tile(velocities, currents.size),
            "force_N": f.force_N.ravel(),
            "gap_force_N": f.gap_force_N.ravel(),
            "gas_force_N": np.broadcast_to(f.gas_force_N, shape).ravel(),
            "friction_force_N": np.broadcast_to(f.friction_force_N, shape).ravel(),
            "pressure_drop_Pa": f.pressure_drop_Pa.ravel(),
            "cavitating": f.cavitating.ravel(),
        }
    )
    tau = damper.field.pole_yield_stress(currents)
    for k in range(tau.shape[1]):
        table[f"tau_y_pole{k + 1}_Pa"] = np.repeat(tau[:, k], velocities.size)
    return table


def dynamic_range(table: pd.DataFrame) -> pd.DataFrame:
    """F_on/F_off per velocity: the force at the largest current over the force at the smallest [-].

    Both forces are taken without the accumulator's force, which is the same at every current and does
    not dissipate; a dynamic range of 10 means the coil multiplies the damping force tenfold.
    """
    low, high = table["current_A"].min(), table["current_A"].max()
    off = table[table["current_A"] == low].set_index("velocity_m_s")["force_N"]
    on = table[table["current_A"] == high].set_index("velocity_m_s")["force_N"]
    gas = table[table["current_A"] == low]["gas_force_N"].iloc[0]
    result = pd.DataFrame({"force_off_N": off, "force_on_N": on})
    result["dynamic_range"] = (on - gas) / (off - gas)
    result = result.reset_index()
    return result[result["velocity_m_s"] != 0].reset_index(drop=True)
