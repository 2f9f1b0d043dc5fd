"""The stages of a design pipeline, each writing its outputs into one folder and returning what it found.

Every stage is a function ``stage(ctx, settings, folder) -> StageOutput`` that calls the library as the
subcommands do (``mrdesign fem``, ``map``, ``fit``, ``machine --compare``) and writes its files into
``folder``; `mrdesign.pipeline.run` decides whether it runs, hashes its inputs and publishes the folder
atomically. Nothing here prints.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..io import write_csv
from ..progress import Progress
from ..quality import check_fit_for_machine, fem_warnings, map_warnings

SATURATION_T = 1.6
"""Steel flux density reported as saturated [T] (the ``mrdesign fem`` default)."""


@dataclass
class StageOutput:
    """What one stage found: headline numbers, warnings, figures and tables (paths relative to its folder).

    Parameters
    ----------
    metrics : dict
        Headline results, names with their SI unit.
    warnings : list of str
        Anything a reader should check.
    figures : list of str
        PNG files, relative to the stage folder, in reading order.
    tables : dict
        Title -> list of row dicts, shown in the report.
    """

    metrics: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    figures: list = field(default_factory=list)
    tables: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Context:
    """What every stage may read: the design, its file, and the published folders of earlier stages;
    ``accept_poor_fit``: feed the machine a fit the quality gate refuses
    (`mrdesign.quality.check_fit_for_machine`); ``progress``: where long steps report (`mrdesign.progress`)."""

    design_file: Path
    stage_dirs: dict
    accept_poor_fit: bool = False
    progress: Progress | Callable[[str], None] | None = None


def all_fem_currents(design, settings: dict) -> np.ndarray:
    """Every coil current a later stage needs from the FEM [A], so that none of them solves again."""
    parts = [
        settings["fem"]["currents_A"],
        settings["map"]["currents_A"],
        settings["map"]["test_currents_A"],
        settings["fit"]["currents_A"],
        [settings["fem"]["field_current_A"]],
    ]
    return np.unique(np.round(np.concatenate([np.asarray(p, dtype=float) for p in parts]), 12))


def fem_stage(ctx: Context, settings: dict, folder: Path, design=None) -> StageOutput:
    """FEM: the gap-field table at every current of the run (the cache later stages read), B vs I and the
    flux plot at one current."""
    from ..damper.design import DamperDesign
    from ..gapfield import gap_field
    from ..magnetics.piston import PistonModel
    from ..magnetics.outputs import write_fem_outputs
    from ..magnetics.plots import plot_b_vs_current

    design = design or DamperDesign.from_toml(ctx.design_file)
    fem = settings["fem"]
    currents = all_fem_currents(design, settings)
    field = gap_field(
        design.piston, currents, yield_model=design.hydraulics.yield_model, cache_dir=folder, progress=ctx.progress
    )
    poles = field.poles
    wide = b_vs_current_table(poles, fem["currents_A"])
    out = StageOutput()
    write_csv(folder / "b_vs_current.csv", wide)
    plot_b_vs_current(wide, folder / "b_vs_current.png")
    model = PistonModel(design.piston)
    result = model.solve(float(fem["field_current_A"]), error_estimate=True)  # the FEM's quality gate needs it
    write_fem_outputs(result, design.piston, folder / "field", gap_profile=model.gap_profile(result))
    out.figures = ["field/fem_field.png", "b_vs_current.png", "field/gap_profile.png"]
    top = poles[poles["current_A"] == poles["current_A"].max()]
    out.metrics = {
        "currents_solved": int(currents.size),
        "current_max_A": float(top["current_A"].iloc[0]),
        **{f"pole{int(r.pole)}_mean_B_at_max_T": float(r.mean_B_T) for r in top.itertuples()},
        **{f"pole{int(r.pole)}_tau_y_at_max_Pa": float(r.tau_y_Pa) for r in top.itertuples()},
        "steel_B_max_T": float(poles["steel_B_max_T"].max()),
        "inductance_secant_at_max_H": float(top["inductance_secant_H"].iloc[0]),
        "coil_resistance_ohm": float(design.piston.coil_resistance),
        "field_plot_current_A": float(fem["field_current_A"]),
        **{f"pole{k}_mean_B_error_estimate_at_plot_T": p.mean_B_error_T for k, p in enumerate(result.poles, 1)},
    }
    out.warnings += fem_warnings(
        (k, result.current_A, p.mean_B_T, p.mean_B_error_T) for k, p in enumerate(result.poles, 1)
    )
    saturated = poles[poles["steel_B_max_T"] > SATURATION_T]
    if len(saturated):
        out.warnings.append(
            f"steel above {SATURATION_T:g} T from {saturated['current_A'].min():g} A "
            f"(max {poles['steel_B_max_T'].max():.2f} T): saturated"
        )
    out.tables["gap field per pole"] = _rows(
        wide[["current_A", *[c for c in wide.columns if c.endswith("_mean_B_T") or c.endswith("_tau_y_Pa")]]]
    )
    return out


def b_vs_current_table(poles: pd.DataFrame, currents_A) -> pd.DataFrame:
    """One row per current of the per-pole FEM table (``pole<k>_mean_B_T``, ``pole<k>_tau_y_Pa`` ...)."""
    keep = np.isclose(
        poles["current_A"].to_numpy(float)[:, None], np.asarray(currents_A, float)[None, :], atol=1e-9
    ).any(axis=1)
    poles = poles[keep]
    wide = poles.pivot(index="current_A", columns="pole", values=["mean_B_T", "flux_Br_T", "tau_y_Pa"])
    wide.columns = [f"pole{int(p)}_{q}" for q, p in wide.columns]
    common = poles.groupby("current_A")[["flux_linkage_Wb", "inductance_secant_H", "steel_B_max_T"]].first()
    return wide.join(common).reset_index()


def map_stage(ctx: Context, settings: dict, folder: Path, design=None) -> StageOutput:
    """Maps: steady F(v, I), the dynamic range and the sinusoidal virtual tests, the FEM from its stage."""
    from ..damper.design import DamperDesign
    from ..damper.figures import plot_force_velocity, plot_virtual_tests
    from ..damper.hydraulics import MRDamper
    from ..damper.maps import dynamic_range, force_velocity_map
    from ..damper.virtual_tests import virtual_test_table

    design = design or DamperDesign.from_toml(ctx.design_file)
    m = settings["map"]
    currents = np.asarray(m["currents_A"], float)
    tests_I = np.asarray(m["test_currents_A"], float)
    damper = MRDamper.from_design(
        design, np.union1d(currents, tests_I), cache_dir=ctx.stage_dirs["fem"], progress=ctx.progress
    )
    table = force_velocity_map(damper, currents, m["velocities_m_s"])
    ranges = dynamic_range(table)
    tests = virtual_test_table(damper, tests_I, m["amplitudes_m"], m["frequencies_Hz"], progress=ctx.progress)
    write_csv(folder / "force_velocity.csv", table)
    write_csv(folder / "dynamic_range.csv", ranges)
    write_csv(folder / "virtual_tests.csv", tests)
    name = design.piston.name
    plot_force_velocity(table, folder / "force_velocity.png", title=f"{name}: steady force")
    plot_virtual_tests(tests, folder / "virtual_tests.png", title=f"{name}: virtual tests")
    v_ref = float(m["reference_velocity_m_s"])
    on = damper.steady_force(0.0, np.array([-v_ref, v_ref]), float(currents.max()))
    off = damper.steady_force(0.0, np.array([-v_ref, v_ref]), float(currents.min()))
    row = ranges.iloc[(ranges["velocity_m_s"] - v_ref).abs().argmin()]
    out = StageOutput(figures=["force_velocity.png", "virtual_tests.png"])
    out.metrics = {
        "reference_velocity_m_s": v_ref,
        "current_on_A": float(currents.max()),
        "force_on_extension_N": float(on.force_N[1]),
        "force_on_compression_N": float(on.force_N[0]),
        "force_off_extension_N": float(off.force_N[1]),
        "force_off_compression_N": float(off.force_N[0]),
        "dynamic_range_at_reference": float(row["dynamic_range"]),
        "map_points": int(len(table)),
        "virtual_tests": int(tests["test"].nunique()),
    }
    out.warnings += map_warnings(zip(table["current_A"], table["velocity_m_s"], table["cavitating"]))
    out.tables["dynamic range"] = _rows(ranges.iloc[:: max(1, len(ranges) // 9)])
    return out


def fit_stage(ctx: Context, settings: dict, folder: Path, design=None) -> StageOutput:
    """Fit: the modified Bouc–Wen parameters from the design's virtual tests (``damper.toml``)."""
    import dataclasses

    from ..fit.chain import VIRTUAL_TEST_OPTIONS, fit_virtual_tests

    f = settings["fit"]
    # the same identification as `mrdesign fit --geometry` and the machine's design chain (fit.chain), eta from
    # the design's step response
    options = dataclasses.replace(
        VIRTUAL_TEST_OPTIONS, command=f["command"], seed=int(f["seed"]), max_nfev=int(f["max_nfev"])
    )
    result, metadata, files = fit_virtual_tests(
        design or ctx.design_file,
        folder / "damper.toml",
        f["currents_A"],
        f["amplitudes_m"],
        f["frequencies_Hz"],
        options=options,
        cache_dir=ctx.stage_dirs["fem"],
        progress=ctx.progress,
    )
    source = metadata["source"]
    out = StageOutput(warnings=list(result.warnings))
    out.figures = [Path(p).name for p in files if str(p).endswith(".png")]
    nrmse = {str(k): float(v) for k, v in result.nrmse.items()}
    out.metrics = {
        "nrmse_max": max(nrmse.values()),
        "nrmse_mean": float(np.mean(list(nrmse.values()))),
        "tests": len(nrmse),
        "fit_seconds": float(result.seconds["total"]),
        "eta_from_step_response_per_s": source["command_filter"]["eta_per_s"],
        "force_t90_after_command_step_s": source["command_filter"].get("force_t90_s"),
    }
    out.tables["fitted parameters"] = [{"parameter": k, "value": v} for k, v in result.parameters.to_dict().items()]
    out.tables["NRMSE per test"] = [{"test": k, "nrmse_pct": 100 * v} for k, v in nrmse.items()]
    return out


def machine_stage(ctx: Context, settings: dict, folder: Path, design=None) -> StageOutput:
    """Machine: the controller comparison with the fitted damper (``mrdesign machine --compare``)."""
    from ..control.compare import Case, compare_cases
    from ..control.outputs import write_comparison
    from ..damper.fitted import FittedDamper

    mc = settings["machine"]
    published = Path(ctx.stage_dirs["fit"]) / "damper.toml"  # the published fit (this folder is renamed later)
    check_fit_for_machine(
        published,
        accept=ctx.accept_poor_fit,
        field="fit",
        how="mrdesign run --accept, or accept_poor_fit = true in [fit]",
    )
    damper = FittedDamper.from_toml(published)  # read once: the cases take the object
    cases = [
        Case(
            name,
            machine=mc["machine"],
            damper=damper,
            bearing=mc["bearing"],
            duration_s=mc["duration_s"],
            gains=mc["gains"],
            control_rate_Hz=float(mc["control_rate_Hz"]),
            rtol=float(mc["rtol"]),
        )
        for name in mc["cases"]
    ]
    compared = compare_cases(cases, jobs=int(mc["jobs"]), progress=ctx.progress)
    runs = compared.runs
    table = compared.metrics
    written = write_comparison(folder, compared)
    figures = [p for p in written if str(p).endswith(".png")]
    # the report shows the overlays (all cases on shared axes); the per-case panels stay in the folder
    out = StageOutput(
        figures=[
            Path(p).relative_to(folder).as_posix()
            for p in figures
            if str(p).endswith(".png") and not str(p).endswith("_panels.png")
        ]
    )
    out.tables["metrics"] = _rows(table)
    for name, (_, summary) in runs.items():
        out.warnings += [f"{name}: {w}" for w in summary.get("warnings", [])]
        out.metrics[f"{name}_walking_final_mm"] = float(summary["walking"]["final_distance_mm"])
        out.metrics[f"{name}_max_damper_force_N"] = float(max(summary["max_damper_force_N"]))
    return out


def _rows(table: pd.DataFrame) -> list:
    """A table as JSON-ready row dicts (numbers as floats)."""
    return [
        {k: (v.item() if isinstance(v, np.generic) else v) for k, v in row.items()}
        for row in table.to_dict(orient="records")
    ]


STAGES = {"fem": fem_stage, "map": map_stage, "fit": fit_stage, "machine": machine_stage}
"""The computing stages in order; ``report`` follows them (`mrdesign.pipeline.report`)."""
