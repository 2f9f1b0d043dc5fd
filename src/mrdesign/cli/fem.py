"""``mrdesign fem``: magnetostatic analysis of a piston at one coil current, or a sweep of currents."""

from __future__ import annotations

import argparse
import json
import sys
import time

from ..errors import InputError
from .constants import DEFAULT_ORDER, SATURATION_WARNING_T, shipped_designs
from .constants import MAX_CURRENT_A as MAX_CURRENT
from .options import add_quiet_option, check_outputs, input_files, progress_printer

DEFAULT_GEOMETRY = "rd1005-like"
"""The shipped default design (package data, found from any folder)."""


def add_parser(sub):
    """Register the ``fem`` subcommand."""
    p = sub.add_parser(
        "fem",
        help="flux density in the MR gap from the coil current (axisymmetric FEM)",
        description="Solve the nonlinear axisymmetric magnetostatics of a piston and report "
        "the gap flux density per pole, the steel peak, flux linkage, inductance and energy.",
    )
    p.add_argument("--current", type=str, default="1.0", help=f"coil current [A], |I| <= {MAX_CURRENT:g} (default 1.0)")
    p.add_argument(
        "--sweep",
        metavar="START:STOP:STEP",
        help="solve at currents START, START+STEP, ..., STOP [A] with warm starts; writes b_vs_current.csv/.png",
    )
    p.add_argument(
        "--geometry",
        default=DEFAULT_GEOMETRY,
        help=f"design TOML file, parametric or [model] from CAD, or a shipped design by name "
        f"({', '.join(shipped_designs())}; default {DEFAULT_GEOMETRY})",
    )
    p.add_argument(
        "--order", type=int, choices=(1, 2), default=DEFAULT_ORDER, help=f"element order (default {DEFAULT_ORDER})"
    )
    p.add_argument(
        "--no-error-estimate",
        dest="error_estimate",
        action="store_false",
        help="skip the estimate of the gap field's discretisation error (a solve one order up)",
    )
    p.add_argument(
        "--mesh-scale", type=float, default=1.0, help="factor on all element sizes, < 1 refines (default 1.0)"
    )
    p.add_argument(
        "--saturation",
        type=float,
        default=SATURATION_WARNING_T,
        help=f"steel flux density that counts as saturated [T] (default {SATURATION_WARNING_T:g})",
    )
    step = p.add_argument_group("step response (transient magnetics: eddy currents and the coil circuit)")
    step.add_argument(
        "--step",
        metavar="CURRENT",
        help="command a current step 0 -> CURRENT [A] at t = 0 and "
        "write the time histories (step_response.csv/.json/.png, eddy_currents.png)",
    )
    step.add_argument(
        "--drive",
        choices=("regulator", "voltage", "current"),
        default="regulator",
        help="regulator: current driver limited by its supply (default); voltage: a step of "
        "CURRENT x R across the coil; current: an ideal current source",
    )
    step.add_argument(
        "--supply",
        type=float,
        help="supply voltage of the regulator [V] (default: the design's [driver] supply_voltage_V)",
    )
    step.add_argument(
        "--duration",
        type=float,
        default=0.1,
        help="time simulated [s] (default 0.1); adaptive steps go on (up to 20x) until the response has settled",
    )
    step.add_argument(
        "--steps",
        type=int,
        help="fixed time steps growing geometrically, ending at --duration "
        "(default: adaptive steps with error control, rejected steps reported)",
    )
    step.add_argument(
        "--conductivity",
        metavar="KEY=S_PER_M,...",
        help="override conductivities [S/m] by material key or region, e.g. core=1e5 for "
        "a laminated core (shipped steels have datasheet values)",
    )
    p.add_argument("--out", default="out/fem", help="output folder (default out/fem)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    add_quiet_option(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON instead of a table")
    return p


def parse_sweep(text: str):
    """Currents [A] from ``START:STOP:STEP`` (STOP included when it lies on the grid), an array."""
    import numpy as np

    from ..magnetics.piston import check_current

    try:
        start, stop, step = (float(x) for x in text.split(":"))
    except ValueError:
        raise InputError(
            f"must be START:STOP:STEP in amperes, e.g. 0:2:0.25, got {text!r}", source="command line", field="--sweep"
        ) from None
    if not (np.isfinite(step) and step > 0):
        raise InputError(f"STEP must be a finite number > 0 A, got {step!r}", source="command line", field="--sweep")
    for value, name in ((start, "START"), (stop, "STOP")):
        checked(check_current, value, f"--sweep {name}")
    if stop < start:
        raise InputError(f"STOP {stop:g} A must be >= START {start:g} A", source="command line", field="--sweep")
    n = int(np.floor((stop - start) / step + 1e-9)) + 1
    if n > 1000:
        raise InputError(f"{n} points: at most 1000 allowed", source="command line", field="--sweep")
    return start + step * np.arange(n)


def checked(check, value, option):
    """Apply a library validator to a command-line value; errors name the option."""
    try:
        return check(value)
    except InputError as exc:
        raise InputError(exc.message, source="command line", field=option) from None


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit code."""
    from ..io import output_set
    from ..magnetics.geometry import load_piston
    from ..magnetics.outputs import fem_summary, write_fem_outputs, write_sweep_outputs
    from ..magnetics.piston import PistonModel, check_current, check_mesh_scale, check_saturation_threshold
    from ..progress import as_progress
    from ..quality import fem_warnings

    start = time.perf_counter()
    currents = parse_sweep(args.sweep) if args.sweep else None
    current = checked(check_current, args.current, "--current") if currents is None else None
    mesh_scale = checked(check_mesh_scale, args.mesh_scale, "--mesh-scale")
    saturation = checked(check_saturation_threshold, args.saturation, "--saturation")
    if args.step is not None and args.sweep:
        raise InputError(
            "--step and --sweep cannot be combined (a step response is one transient run): give one of them",
            source="command line",
            field="--step",
        )
    if args.conductivity and args.step is None:
        raise InputError(
            "applies to the step response only (eddy currents): add --step CURRENT",
            source="command line",
            field="--conductivity",
        )
    step = step_options(args) if args.step is not None else None
    geometry = load_piston(args.geometry)
    if step is not None:
        check_conductivity_keys(step["conductivity"], geometry)
    check_outputs(folders=[(args.out, "--out")], inputs=input_files(args))
    progress = as_progress(progress_printer(args))
    with progress.task(f"mesh of {geometry.name}"):
        model = PistonModel(geometry, order=args.order, mesh_scale=mesh_scale, saturation_threshold=saturation)
    if step is not None:
        return run_step(args, step, geometry, model, start, progress)
    if currents is None:
        assert current is not None  # checked above when there is no sweep
        with progress.task(f"FEM solve at {current:g} A (P{model.order})"):
            result = model.solve(current)
        if args.error_estimate:  # as long as a few solves: the same mesh one order up (--no-error-estimate)
            with progress.task(f"error estimate: the same mesh at P{model.order + 1}"):
                model.estimate_error(result)
        with output_set(args.out) as outputs:
            files = outputs.final(
                write_fem_outputs(
                    result,
                    geometry,
                    outputs.staging,
                    gap_profile=model.gap_profile(result),
                    figures=not args.no_figures,
                )
            )
        summary = fem_summary(result, geometry)
        summary["seconds"]["total"] = time.perf_counter() - start
        summary["files"] = [str(f) for f in files]
        summary["warnings"] = fem_warnings(  # the quality gates (mrdesign.quality)
            (p["pole"], summary["current_A"], p["mean_B_T"], p["mean_B_error_estimate_T"]) for p in summary["poles"]
        )
        print(json.dumps(summary, indent=2, default=float) if args.json else format_solve(summary))
        for warning in summary["warnings"]:
            print(f"mrdesign fem: warning: {warning}", file=sys.stderr)
        return 0
    results = model.sweep(currents, progress=progress)
    with output_set(args.out) as outputs:
        files = outputs.final(
            write_sweep_outputs(
                results, geometry, outputs.staging, fluid_name=model.fluid.name, figures=not args.no_figures
            )
        )
    total = time.perf_counter() - start
    if args.json:
        print(
            json.dumps(
                {"points": [r.summary() for r in results], "seconds_total": total, "files": [str(f) for f in files]},
                indent=2,
                default=float,
            )
        )
    else:
        print(
            f"mrdesign fem sweep: {geometry.name}, {len(results)} currents, P{args.order}, "
            f"{results[0].n_elements} elements; {total:.2f} s in all"
        )
        print("\n".join(f"wrote {f}" for f in files))
    return 0


def parse_conductivity(text) -> dict:
    """``key=value,...`` → {key: conductivity [S/m]}."""
    import numpy as np

    out = {}
    for item in filter(None, (text or "").split(",")):
        key, _, value = item.partition("=")
        try:
            out[key.strip()] = float(value)
            if not (np.isfinite(out[key.strip()]) and 0 <= out[key.strip()] <= 1e9):
                raise ValueError
        except ValueError:
            raise InputError(
                f"must be KEY=S_PER_M pairs (0 to 1e9 S/m) separated by commas, got {item!r}",
                source="command line",
                field="--conductivity",
            ) from None
    return out


def check_conductivity_keys(overrides: dict, geometry) -> None:
    """Every ``--conductivity`` key names a region of the design or the design-file key of one (``core``,
    ``housing`` ...); anything else would be ignored silently."""
    regions = geometry.region_materials()
    keys = set(regions) | {geometry.material_field(r).split(".", 1)[1] for r in regions}
    unknown = sorted(set(overrides) - keys)
    if unknown:
        raise InputError(
            f"no region or material key {', '.join(map(repr, unknown))} in this design; allowed: {sorted(keys)}",
            source="command line",
            field="--conductivity",
        )


def step_options(args) -> dict:
    """The ``--step`` options, validated before any work: target current [A], conductivities [S/m]."""
    import numpy as np

    from ..magnetics.piston import check_current

    target = checked(check_current, args.step, "--step")
    if args.steps is not None and not (isinstance(args.steps, int) and 2 <= args.steps <= 100_000):
        raise InputError(
            f"must be a whole number in 2..100000, got {args.steps}", source="command line", field="--steps"
        )
    if not (np.isfinite(args.duration) and 0 < args.duration <= 100):
        raise InputError(
            f"must be a number in (0, 100] s, got {args.duration}", source="command line", field="--duration"
        )
    if args.supply is not None and not (np.isfinite(args.supply) and 0 < args.supply <= 1000):
        raise InputError(f"must be a number in (0, 1000] V, got {args.supply}", source="command line", field="--supply")
    return {"current_A": target, "conductivity": parse_conductivity(args.conductivity)}


def run_step(args, step, geometry, model, start, progress=None) -> int:
    """``--step``: the transient response to a coil command step."""
    from ..damper.design import DamperDesign
    from ..io import output_set
    from ..magnetics.outputs import write_step_outputs
    from ..magnetics.transient import Drive, step_response

    target = step["current_A"]
    supply = args.supply if args.supply is not None else DamperDesign.from_toml(args.geometry).driver.supply_voltage_V
    resistance = geometry.coil_resistance
    try:
        drive = Drive(
            args.drive,
            current_A=target,
            voltage_V=target * resistance,
            supply_voltage_V=supply,
            resistance_ohm=resistance,
        )
    except InputError as exc:
        option = f"--{exc.field.split('_')[0]}" if exc.field else "--step"  # current_A -> --current
        raise InputError(exc.message, source="command line", field=option) from None
    response = step_response(
        model, drive, args.duration, steps=args.steps, conductivity=step["conductivity"], progress=progress
    )
    with output_set(args.out) as outputs:
        files = outputs.final(
            write_step_outputs(response, model, geometry, outputs.staging, drive, figures=not args.no_figures)
        )
    summary = response.summary()
    summary["seconds_total"] = time.perf_counter() - start
    if args.json:
        print(json.dumps(summary, indent=2, default=float))
    else:
        rt, rejected = summary["rise_times_s"], summary["rejected_steps"]
        print(
            f"mrdesign fem --step: {geometry.name}, 0 -> {target:g} A, {args.drive} drive"
            + (f" ({supply:g} V supply)" if args.drive == "regulator" else "")
            + f", P{model.order}, {summary['steps']} steps ({rejected['error']} rejected by the error control, "
            f"{rejected['newton']} by Newton), {summary['seconds']:.1f} s"
        )
        fraction = summary["settled_fraction"][summary["least_settled"]]
        print(
            f"window {1e3 * summary['window_s']:.1f} ms"
            + (
                f" (extended from {1e3 * summary['extended_from_s']:.1f} ms to settle)"
                if summary["extended_from_s"]
                else ""
            )
            + (
                f": settled to {summary['settle_tolerance']:g} of the static end state"
                if summary["settled"]
                else f": NOT settled, {summary['least_settled']} at {100 * fraction:.2f} % of its static end value"
            )
            + "; rise times against the static end state"
        )
        print(f"{'quantity':>16}  {'t63 [ms]':>9}  {'t90 [ms]':>9}")
        names = ["current", "flux_linkage"] + [
            f"pole{k + 1}_{q}" for k in range(len(geometry.pole_spans())) for q in ("mean_B", "tau_y")
        ]
        for name in names + (["L_over_R"] if "L_over_R_t63_s" in rt else []):
            print(f"{name:>16}  {1e3 * rt[name + '_t63_s']:9.2f}  {1e3 * rt[name + '_t90_s']:9.2f}")
        e = summary["energy_balance_J"]
        print(
            f"energy: supplied {e['supplied_J']:.4g} J = ohmic {e['ohmic_J']:.4g} + eddy {e['eddy_J']:.4g} "
            f"+ stored {e['stored_J']:.4g} J; residual {e['residual_J']:.2g} J ({100 * e['relative_residual']:+.3f} %)"
            + (f"; the ideal step's jump {e['ideal_step_J']:.3g} J apart" if e["ideal_step_J"] else "")
        )
        print("\n".join(f"wrote {f}" for f in files))
    return 0


def format_solve(s: dict) -> str:
    """The human summary of one solve."""
    g, mesh, sec = s["geometry"], s["mesh"], s["seconds"]
    lines = [
        f"mrdesign fem: {g['name']}, I = {s['current_A']:g} A ({s['ampere_turns_A']:g} ampere-turns), "
        f"P{mesh['order']}, {mesh['elements']} elements, {mesh['dofs']} unknowns",
        "",
        f"{'pole':>4}  {'z span [mm]':>15}  {'mean |B| [T]':>12}  {'est. error':>10}  {'flux Br [T]':>11}  "
        f"{'H [kA/m]':>9}  {'tau_y [kPa]':>11}",
    ]
    for p in s["poles"]:
        za, zb = (1e3 * z for z in p["z_span_m"])
        err = p["mean_B_error_estimate_T"]
        err = "-" if err is None else f"{100 * err / p['mean_B_T']:.3f} %" if p["mean_B_T"] > 0 else "0"
        lines.append(
            f"{p['pole']:>4}  {za:7.2f}..{zb:6.2f}  {p['mean_B_T']:12.4f}  {err:>10}  {p['flux_Br_T']:11.4f}  "
            f"{p['H_A_per_m'] / 1e3:9.1f}  {p['tau_y_Pa'] / 1e3:11.2f}"
        )
    r, z = (1e3 * x for x in s["steel_B_max_at_m"])
    flag = "SATURATED: above" if s["saturated"] else "below"
    lines += [
        "",
        f"steel |B| max   {s['steel_B_max_T']:.3f} T in the {s['steel_B_max_region']} at r = {r:.1f} mm, z = {z:.1f} mm "
        f"({flag} the {s['saturation_threshold_T']:g} T threshold)",
        *(
            [f"core neck {s['core_neck_B_T']:.3f} T, housing wall {s['housing_B_T']:.3f} T (flux / cross-section)"]
            if s["core_neck_B_T"] is not None
            else []
        ),
        f"flux linkage    {s['flux_linkage_Wb']:.4g} Wb"
        + (
            f" (est. error {100 * s['flux_linkage_error_estimate_Wb'] / abs(s['flux_linkage_Wb']):.3f} %)"
            if s["flux_linkage_error_estimate_Wb"] is not None and s["flux_linkage_Wb"]
            else ""
        )
        + f";  L secant {1e3 * s['inductance_secant_H']:.1f} mH, "
        f"incremental {1e3 * s['inductance_incremental_H']:.1f} mH;  energy {1e3 * s['energy_J']:.2f} mJ",
        f"coil            R = {g['coil_resistance_ohm']:.2f} ohm, L/R = {1e3 * s['coil_time_constant_s']:.1f} ms",
        f"Newton          {s['newton']['iterations']} iterations, final relative residual {s['newton']['residuals'][-1]:.1e}",
        f"time            mesh {sec['mesh']:.2f} s, assembly {sec['assembly']:.2f} s, linear solves "
        f"{sec['linear_solve']:.2f} s, error estimate {sec['error_estimate']:.2f} s, total {sec['total']:.2f} s",
        "",
    ]
    lines += [f"wrote {f}" for f in s["files"]]
    return "\n".join(lines)
