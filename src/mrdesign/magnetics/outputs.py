"""Writing the results of the stages to an output folder: JSON summaries, CSV tables, figures, VTU fields.

Every file is written atomically (see `mrdesign.io`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd
from numpy.typing import ArrayLike

from . import plots
from ..io import write_csv, write_json, write_vtu
from .fields import element_fields, region_ids, vertex_potential
from ..integrity import StrPath
from .geometry import Piston
from .tables import sweep_table

if TYPE_CHECKING:
    from .piston import PistonFieldResult, PistonModel
    from .transient import Drive, StepResponse


def fem_summary(result: PistonFieldResult, geometry: Piston) -> dict[str, Any]:
    """The JSON document of one solve: geometry, coil electrics and field results."""
    summary = {"geometry": geometry.summary(), **result.summary()}
    summary["coil_time_constant_s"] = result.inductance_secant_H / geometry.coil_resistance
    error = summary["inductance_secant_error_estimate_H"]
    summary["coil_time_constant_error_estimate_s"] = None if error is None else error / geometry.coil_resistance
    summary["regions"] = list(result.region_names)
    return summary


def write_fem_outputs(
    result: PistonFieldResult,
    geometry: Piston,
    out: StrPath,
    gap_profile: pd.DataFrame | None = None,
    figures: bool = True,
) -> list[Path]:
    """Write ``fem.json``, the flux-line figure ``fem_field.png``, the ParaView file ``fem_field.vtu`` and,
    given the table of `gap_profile`, ``gap_profile.csv``/``.png``
    (the figures only if ``figures``).
    """
    folder = Path(out)
    solution = result.solution
    mesh = solution.basis.mesh
    A = vertex_potential(solution)
    fields: dict[str, ArrayLike] = {**element_fields(solution), "region": region_ids(mesh, result.region_names)}
    files = [
        write_json(folder / "fem.json", fem_summary(result, geometry)),
        write_vtu(
            folder / "fem_field.vtu",
            mesh.p[:, : A.size],  # the vertices (a curved mesh's p also holds its mid-edge nodes)
            mesh.t,
            point_data={"A_phi_Wb_per_m": A, "flux_function_Wb_per_rad": mesh.p[0, : A.size] * A},
            cell_data=fields,
        ),
    ]
    if figures:
        files.append(plots.plot_field(result, geometry, folder / "fem_field.png"))
    if gap_profile is not None:
        files.append(write_csv(folder / "gap_profile.csv", gap_profile))
        if figures:
            files.append(plots.plot_gap_profile(gap_profile, geometry, folder / "gap_profile.png", result.current_A))
    return files


def write_step_outputs(
    response: StepResponse, model: PistonModel, geometry: Piston, out: StrPath, drive: Drive, figures: bool = True
) -> list[Path]:
    """Write ``step_response.csv`` (time histories), ``step_response.json`` (rise times, energy balance,
    drive), ``step_response.png`` and ``eddy_currents.png`` (if ``figures``) for a transient step response."""
    from dataclasses import asdict

    folder = Path(out)
    summary = {"geometry": geometry.summary(), "drive": asdict(drive), **response.summary()}
    files = [
        write_csv(folder / "step_response.csv", response.to_frame()),
        write_json(folder / "step_response.json", summary),
    ]
    if figures:
        files += [
            plots.plot_step_response(
                response, folder / "step_response.png", title=f"{geometry.name}: {drive.kind} step"
            ),
            plots.plot_eddy_currents(response, model, geometry, folder / "eddy_currents.png"),
        ]
    return files


def write_sweep_outputs(
    results: list[PistonFieldResult],
    geometry: Piston,
    out: StrPath,
    fluid_name: str = "MR fluid",
    figures: bool = True,
) -> list[Path]:
    """Write ``b_vs_current.csv``, ``b_vs_current.png`` (if ``figures``) and ``sweep.json`` for a current sweep."""
    folder = Path(out)
    table = sweep_table(results)
    files = [
        write_csv(folder / "b_vs_current.csv", table),
        write_json(folder / "sweep.json", {"geometry": geometry.summary(), "points": [r.summary() for r in results]}),
    ]
    if figures:
        files.append(plots.plot_b_vs_current(table, folder / "b_vs_current.png", fluid_name=fluid_name))
    return files
