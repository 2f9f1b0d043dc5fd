"""Tables of piston results (pandas), one row per solve."""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import pandas as pd

if TYPE_CHECKING:
    from .piston import PistonFieldResult


def sweep_table(results: Iterable[PistonFieldResult]) -> pd.DataFrame:
    """One row per current of a sweep: gap fields per pole, steel peak, flux linkage, inductances, energy.

    Column names carry their SI unit.
    """
    rows = []
    for res in results:
        row: dict[str, Any] = {"current_A": res.current_A}
        for k, pole in enumerate(res.poles, start=1):
            row[f"pole{k}_mean_B_T"] = pole.mean_B_T
            row[f"pole{k}_flux_Br_T"] = pole.flux_Br_T
            row[f"pole{k}_H_A_per_m"] = pole.H_A_per_m
            row[f"pole{k}_tau_y_Pa"] = pole.tau_y_Pa
        row.update(
            steel_B_max_T=res.steel_B_max_T,
            core_neck_B_T=res.core_neck_B_T,
            housing_B_T=res.housing_B_T,
            flux_linkage_Wb=res.flux_linkage_Wb,
            inductance_secant_H=res.inductance_secant_H,
            inductance_incremental_H=res.inductance_incremental_H,
            energy_J=res.energy_J,
            newton_iterations=res.newton.iterations,
            newton_seconds=res.newton.seconds_total,
        )
        rows.append(row)
    return pd.DataFrame(rows)
