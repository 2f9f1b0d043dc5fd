"""``mrdesign machine``: the washing machine's vibration over its spin profile, or its modes (``--modes``)."""

from __future__ import annotations

import argparse
import json
import sys
import time

from ..errors import InputError
from ..quality import FIT_NRMSE_REFUSE, check_fit_for_machine
from .constants import BEARINGS, CONTROLLERS, DEFAULT_RTOL
from .constants import DEFAULT_OUTPUT_RATE_HZ as DEFAULT_OUTPUT_RATE
from .options import add_quiet_option, as_options, check_outputs, input_files


def add_parser(sub):
    """Register the ``machine`` subcommand."""
    p = sub.add_parser(
        "machine",
        help="3-D washing-machine vibration over a spin profile (or its modes)",
        description="Simulate the case, tub and drum of a front-loading washing machine on its "
        "feet over the spin profile of the machine file, with two dampers at a constant command "
        "voltage; write time histories, figures and a summary. --modes does the linearised modal "
        "analysis instead.",
    )
    p.add_argument("--machine", default=None, help="machine TOML file (default: the shipped reference machine)")
    which = p.add_mutually_exclusive_group()
    which.add_argument(
        "--damper",
        default=None,
        help="Bouc-Wen parameter file (default: the shipped Spencer 1997 set x dampers.force_scale)",
    )
    which.add_argument(
        "--geometry",
        default=None,
        help="damper design file: FEM -> maps -> virtual tests -> fit (reused from --cache when "
        "the same design was fitted before), and its dampers in the machine",
    )
    p.add_argument("--cache", default="out/cache", help="cache of FEM tables and fitted dampers (default out/cache)")
    p.add_argument("--voltage", type=float, default=0.0, help="constant damper command voltage [V] (default 0)")
    p.add_argument(
        "--controller",
        choices=CONTROLLERS,
        default=None,
        help="semi-active controller sampled at --control-rate instead of a constant voltage",
    )
    p.add_argument(
        "--compare",
        default=None,
        metavar="A,B,...",
        help=f"run these controllers side by side (of {', '.join(CONTROLLERS)}), e.g. off,on,pi,pid; "
        "writes the case-study figures and the metrics table",
    )
    p.add_argument("--gains", default=None, help="controller gains TOML (default: the shipped control/data/gains.toml)")
    p.add_argument("--control-rate", type=float, default=1000.0, help="controller sampling rate [Hz] (default 1000)")
    p.add_argument(
        "--noise",
        default=None,
        metavar="FIELD=SIGMA,...",
        help="sensor noise standard deviations, e.g. stroke_m=1e-4,case_accel_m_s2=0.05 (SI units)",
    )
    p.add_argument("--delay", type=int, default=0, help="sensor delay [controller samples] (default 0)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")
    p.add_argument("--jobs", type=int, default=2, help="cases run in parallel with --compare (default 2)")
    p.add_argument(
        "--duration", type=float, default=None, help="simulated time [s] (default: to the end of the spin profile)"
    )
    p.add_argument("--bearing", choices=BEARINGS, default="revolute", help="tub-drum bearing model (default revolute)")
    p.add_argument("--modes", action="store_true", help="linearised modal analysis about static equilibrium only")
    p.add_argument(
        "--rtol", type=float, default=DEFAULT_RTOL, help=f"integrator relative tolerance (default {DEFAULT_RTOL:g})"
    )
    p.add_argument(
        "--output-rate",
        type=float,
        default=DEFAULT_OUTPUT_RATE,
        help=f"sampling rate of the time histories [Hz] (default {DEFAULT_OUTPUT_RATE:g})",
    )
    p.add_argument(
        "--accept",
        action="store_true",
        help=f"run with a fitted damper whose worst test misfits by more than {100 * FIT_NRMSE_REFUSE:g} %% NRMSE "
        "(refused otherwise)",
    )
    p.add_argument("--compress", action="store_true", help="write time_history.csv.gz instead of .csv")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--out", default="out/machine", help="output folder (default out/machine)")
    add_quiet_option(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    return p


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit code."""
    import numpy as np

    from ..control.compare import Case, check_case, machine_of, prepare, run_case
    from ..damper.fitted import FittedDamper
    from ..fit.chain import fitted_damper
    from ..io import output_set
    from ..machine.config import check_run_options
    from ..machine.outputs import write_modes, write_run
    from ..progress import ConsoleProgress

    cfg = machine_of(args.machine)
    controlled = bool(args.compare or args.controller)
    with as_options(
        {
            "duration_s": "--duration",
            "output_rate_Hz": "--output-rate",
            "control_rate_Hz": "--control-rate",
            "delay_samples": "--delay",
            "voltage_V": "--voltage",
        }
    ):
        check_run_options(
            duration_s=float(cfg.spin_profile.t[-1]) if args.duration is None else args.duration,
            output_rate_Hz=args.output_rate,
            rtol=args.rtol,
            voltage_V=args.voltage,
            **(
                dict(control_rate_Hz=args.control_rate, seed=args.seed, delay_samples=args.delay, jobs=args.jobs)
                if controlled
                else {}
            ),
        )
    _check_no_ignored_options(args, controlled)
    if args.damper:  # a fit too poor to describe the damper is not simulated unless accepted (mrdesign.quality)
        check_fit_for_machine(args.damper, accept=args.accept)
    check_outputs(
        folders=[(args.out, "--out"), (args.cache if args.geometry else None, "--cache")], inputs=input_files(args)
    )
    if (args.damper or args.geometry) and cfg.dampers.model != "boucwen":
        raise InputError(
            "needs dampers.model = 'boucwen' in the machine file",
            source="command line",
            field="--damper" if args.damper else "--geometry",
        )
    progress = None if args.json or args.quiet else ConsoleProgress()
    damper = FittedDamper.of(args.damper)
    if args.geometry:  # the design chain, as md.fit_design runs it
        damper = fitted_damper(args.geometry, args.cache, progress=progress)
        check_fit_for_machine(damper, accept=args.accept, field="--geometry")
    if controlled:
        return run_controlled(args, cfg, damper, progress)
    cmd = cfg.command
    if not (np.isfinite(args.voltage) and cmd.v_min <= args.voltage <= cmd.v_max):
        raise InputError(
            f"must be in [{cmd.v_min:g}, {cmd.v_max:g}] V, got {args.voltage!r}",
            source="command line",
            field="--voltage",
        )
    start = time.perf_counter()
    case = Case(
        machine=cfg,
        damper=damper,
        bearing=args.bearing,
        duration_s=args.duration,
        rtol=args.rtol,
        voltage_V=args.voltage,
        output_rate_Hz=args.output_rate,
    )
    if args.modes:
        modes = prepare(case, modes=True).modes
        assert modes is not None  # prepare(modes=True) computes them
        rows = modes.table(cfg.spin_profile.t, cfg.spin_profile.rpm)
        with output_set(args.out) as outputs:
            files = outputs.final(write_modes(rows, outputs.staging, modes.damped_table()))
        if args.json:
            print(
                json.dumps({"modes": rows, "damped": modes.damped_table(), "files": [str(f) for f in files]}, indent=2)
            )
        else:
            print(format_modes(rows, cfg.source, args.bearing, modes.damped_table()))
            print("\n".join(f"wrote {f}" for f in files))
        return 0
    check_case(case)
    table, summary = run_case(case, progress)
    with output_set(args.out) as outputs:
        files = write_run(
            table, summary, outputs.staging, case.config.n_dampers, compress=args.compress, figures=not args.no_figures
        )
        mode_files = write_modes(summary["modes"], outputs.staging, summary["damped_modes_small_amplitude"])
        files = outputs.final(files + mode_files)
    summary["files"] = [str(f) for f in files]
    summary["seconds_total"] = time.perf_counter() - start
    print(json.dumps(summary, indent=2, default=float) if args.json else format_run(summary))
    _print_warnings({"": summary})
    return 0


# options that only a sampled controller uses, with their defaults
_CONTROLLER_OPTIONS = {"noise": None, "delay": 0, "seed": 0, "gains": None, "control_rate": 1000.0, "jobs": 2}


def _check_no_ignored_options(args, controlled: bool) -> None:
    """Refuse an option the run would silently ignore (sensor noise on a passive run, a voltage under a controller)."""
    if controlled:
        if args.voltage != 0.0:
            raise InputError(
                "a controller sets the command: --voltage is for passive runs", source="command line", field="--voltage"
            )
        return
    for name, default in _CONTROLLER_OPTIONS.items():
        if getattr(args, name) != default:
            option = "--" + name.replace("_", "-")
            raise InputError(
                "only with --controller or --compare (a constant --voltage has no controller to use it)",
                source="command line",
                field=option,
            )


def run_controlled(args, cfg, damper, progress) -> int:
    """``--controller`` (one run) or ``--compare`` (several, side by side, with the metrics table)."""
    from ..control.compare import Case, check_case, compare_cases, markdown, run_case
    from ..control.outputs import write_comparison
    from ..io import output_set
    from ..machine.outputs import write_run

    start = time.perf_counter()
    names = [n.strip() for n in args.compare.split(",")] if args.compare else [args.controller]
    unknown = [n for n in names if n not in CONTROLLERS]
    if unknown or len(set(names)) != len(names) or not names:
        raise InputError(
            f"must be distinct names of {', '.join(CONTROLLERS)}, got {args.compare!r}",
            source="command line",
            field="--compare",
        )
    if args.jobs < 1 or args.delay < 0:
        field = "--jobs" if args.jobs < 1 else "--delay"
        raise InputError(
            "must be a whole number >= " + ("1" if field == "--jobs" else "0"), source="command line", field=field
        )
    cases = [
        Case(
            name,
            machine=cfg,
            damper=damper,
            bearing=args.bearing,
            duration_s=args.duration,
            gains=args.gains,
            control_rate_Hz=args.control_rate,
            noise=parse_noise(args.noise),
            delay_samples=args.delay,
            seed=args.seed,
            rtol=args.rtol,
        )
        for name in names
    ]
    if not args.compare:
        check_case(cases[0])
        table, summary = run_case(cases[0], progress)
        with output_set(args.out) as outputs:
            n = cases[0].config.n_dampers
            files = write_run(table, summary, outputs.staging, n, compress=args.compress, figures=not args.no_figures)
            files = outputs.final(files)
        summary["files"] = [str(f) for f in files]
        summary["seconds_total"] = time.perf_counter() - start
        print(json.dumps(summary, indent=2, default=float) if args.json else format_run(summary))
        _print_warnings({"": summary})
        return 0
    compared = compare_cases(cases, jobs=args.jobs, progress=progress)
    machine = args.machine or "the shipped reference machine"
    if args.geometry:
        what = f"fitted from {args.geometry} (damper.toml here)"
    else:
        what = args.damper or f"shipped Spencer 1997 set x {cfg.dampers.force_scale}"
    header = compared.header(machine, what)
    with output_set(args.out) as outputs:
        files = outputs.final(write_comparison(outputs.staging, compared, header, figures=not args.no_figures))
    seconds = time.perf_counter() - start
    if args.json:
        print(
            json.dumps(
                {
                    "metrics": compared.metrics.to_dict(orient="records"),
                    "warnings": {name: summary["warnings"] for name, (_, summary) in compared.runs.items()},
                    "seconds_total": seconds,
                    "files": [str(f) for f in files],
                },
                indent=2,
                default=float,
            )
        )
    else:
        print(header + markdown(compared.metrics))
        print(f"{len(names)} runs in {seconds:.1f} s")
        print("\n".join(f"wrote {f}" for f in files))
    _print_warnings({name: summary for name, (_, summary) in compared.runs.items()})
    return 0


def _print_warnings(summaries: dict) -> None:
    """The quality gates' warnings of each run (``{case name or "": summary}``) on stderr."""
    for name, summary in summaries.items():
        for warning in summary.get("warnings", []):
            print(f"mrdesign machine: warning: {name + ': ' if name else ''}{warning}", file=sys.stderr)


def parse_noise(text):
    """{sensor field: standard deviation} from ``FIELD=SIGMA,...`` (empty for None)."""
    if not text:
        return {}
    noise = {}
    for item in text.split(","):
        key, _, value = item.partition("=")
        try:
            noise[key.strip()] = float(value)
        except ValueError:
            raise InputError(
                f"must be FIELD=SIGMA,... with numbers, got {item!r}", source="command line", field="--noise"
            ) from None
    return noise


def format_modes(rows, source, bearing, damped=()) -> str:
    """The human tables of the undamped modes and of the small-amplitude damped eigenvalues."""
    lines = [
        f"mrdesign machine --modes: {source}, {bearing} bearing, linearised about static equilibrium",
        "",
        f"{'mode':>4}  {'f [Hz]':>8}  {'rpm':>7}  {'crossed at [s]':>16}  motion",
    ]
    for r in rows:
        times = ", ".join(f"{x:.1f}" for x in r.get("crossing_times_s", [])) or "-"
        lines.append(f"{r['mode']:>4}  {r['frequency_hz']:8.3f}  {r['crossing_rpm']:7.1f}  {times:>16}  {r['motion']}")
    if damped:
        lines += [
            "",
            "small-amplitude damped eigenvalues (dampers in their pre-yield regime):",
            "  " + ", ".join(f"{d['damped_frequency_hz']:.2f} Hz (zeta {d['damping_ratio']:.2f})" for d in damped),
        ]
    return "\n".join(lines + [""])


def format_run(s) -> str:
    """The human summary of a run."""
    it = s["integration"]
    lines = [
        f"mrdesign machine: {s['machine']}, {s['bearing']} bearing, {s['damper']} at {s['voltage_V']} V, "
        f"{s['duration_s']:g} s simulated in {it['wall_s']:.1f} s ({it['real_time_factor']:.1f}x real time, "
        f"{it['steps']} steps, rtol {it['rtol']:g})",
        "",
    ]
    for key, block in s["displacements"].items():
        lines.append(f"{key.replace('_', ' ')} ({block['t_start_s']:.1f}-{block['t_end_s']:.1f} s): peak / RMS [mm]")
        for body in ("tub", "case"):
            parts = [
                f"{n} {block[f'{body}_{n}_peak_mm']:6.2f} / {block[f'{body}_{n}_rms_mm']:5.2f}"
                for n in ("lateral", "vertical", "horizontal")
            ]
            lines.append(f"  {body:4}  " + "   ".join(parts))
    w, e = s["walking"], s["energy"]
    lines += [
        "",
        f"max damper force {', '.join(f'{f:.1f}' for f in s['max_damper_force_N'])} N; max spring "
        f"{s['max_spring_force_N']:.1f} N; max bearing {s['max_bearing_force_N']:.1f} N; contacts tub-cabinet "
        f"{s['max_tub_cabinet_contact_N']:.1f} N, tub-drum {s['max_tub_drum_contact_N']:.1f} N",
        f"walking: final {w['final_distance_mm']:.2f} mm (max {w['max_distance_mm']:.2f} mm), rotation "
        f"{w['final_rotation_deg']:.3f} deg (max {w['max_rotation_deg']:.3f} deg); min foot load "
        f"{s['min_foot_normal_N']:.1f} N",
        f"energy: drive {e['work_drive_J']:.1f} J = change {e['energy_change_J']:.1f} J + dampers "
        f"{e['work_dampers_J']:.1f} J + friction {e['work_friction_J']:.2f} J + other {e['work_other_J']:.2f} J"
        f" (residual {e['balance_relative']:.1e} relative)",
        f"constraint violation max {s['max_constraint_violation_m']:.1e} m",
        "",
    ]
    lines += [f"wrote {f}" for f in s["files"]]
    return "\n".join(lines)
