"""``mrdesign tune``: optimise a controller's gains on the washing machine's resonance passage."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import InputError
from .constants import TUNABLE_CONTROLLERS, TUNE_BOUNDS, TUNE_COST, TUNE_METHODS
from .options import add_quiet_option, as_options, check_outputs, input_files, output_file, progress_printer


def add_parser(sub):
    """Register the ``tune`` subcommand."""
    p = sub.add_parser(
        "tune",
        help="optimise a controller's gains on the resonance passage",
        description="Tune the gains of one controller by bounded optimisation in log-gain space, "
        f"each cost evaluation one simulation of the machine. Cost: {TUNE_COST} (so passive-off scores "
        "1 + W). Writes the gains file with only that controller's section replaced, and a JSON "
        f"summary beside it. Tuned gains and bounds: {TUNE_BOUNDS}.",
    )
    p.add_argument("--controller", required=True, help=f"controller to tune: {', '.join(TUNABLE_CONTROLLERS)}")
    p.add_argument("--machine", default=None, help="machine TOML file (default: the shipped reference machine)")
    p.add_argument("--damper", default=None, help="Bouc-Wen parameter file (default: the machine file's damper)")
    p.add_argument(
        "--gains",
        default=None,
        help="gains file with the start values (default: the shipped "
        "control/data/gains.toml); its other sections are copied to --out unchanged",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated time of each evaluation [s] (default: the end of the resonance passage + 0.5 s)",
    )
    p.add_argument(
        "--weight",
        type=float,
        default=0.1,
        help="W, the weight of the RMS case acceleration against the peak tub displacement (default "
        "0.1: with W = 1 the passage's case acceleration, which full damping removes, makes "
        "passive-on the optimum)",
    )
    p.add_argument(
        "--budget",
        type=int,
        default=30,
        help="simulations of the tuned controller allowed, the start included (default 30); passive-off and "
        "passive-on cost one more each",
    )
    p.add_argument(
        "--method", default=TUNE_METHODS[0], help=f"optimiser: {', '.join(TUNE_METHODS)} (default {TUNE_METHODS[0]})"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of differential-evolution's population (default 0)")
    p.add_argument(
        "--out",
        default="out/tune",
        help="output folder (default out/tune): gains.toml and its summary gains.json; a path ending in .toml "
        "names the gains file instead, the summary goes beside it",
    )
    add_quiet_option(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    return p


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit code."""
    from ..control.library import DEFAULT_GAINS
    from ..control.tune import COST, check_options, tune, tuned_gains_text
    from ..io import output_set, write_json, write_text

    out = output_file(args.out, "gains.toml")
    if args.gains and not Path(args.gains).is_file():
        raise InputError("file not found", source=str(args.gains), field="--gains")
    gains_path = Path(args.gains) if args.gains else DEFAULT_GAINS
    with as_options({}):
        check_options(args.controller, args.weight, args.budget, args.method, args.seed, args.duration)
    check_outputs(files=[(out, "--out")], inputs=input_files(args))

    progress = progress_printer(args)
    if progress is not None:
        print(f"mrdesign tune {args.controller}: {COST}, W = {args.weight:g}", file=sys.stderr)
    with as_options({}):  # the library names its parameters: controller -> --controller, ...
        result = tune(
            args.controller,
            gains_path,
            machine=args.machine,
            damper=args.damper,
            duration=args.duration,
            weight=args.weight,
            budget=args.budget,
            seed=args.seed,
            method=args.method,
            progress=progress,
        )
    with output_set(out.parent, name=out.stem) as outputs:
        staged = outputs.staging / out.name
        files = outputs.final(
            [
                write_text(staged, tuned_gains_text(result, gains_path.read_text(), args.gains or "shipped gains")),
                write_json(
                    staged.with_suffix(".json"),
                    {
                        **result.summary(),
                        "gains_file": args.gains or "shipped",
                        "machine": args.machine,
                        "damper": args.damper,
                    },
                ),
            ]
        )
    if args.json:
        print(json.dumps({**result.summary(), "files": [str(f) for f in files]}, indent=2, default=float))
    else:
        print(format_result(result))
        print("\n".join(f"wrote {f}" for f in files))
    return 0


def format_result(r) -> str:
    """The human summary of a tuning."""
    from ..control.tune import COST, TUNABLE

    w = r.window
    lines = [
        f"mrdesign tune {r.controller}: {COST}, W = {r.weight:g}",
        f"resonance passage {w['t_start_s']:.2f}-{min(w['t_end_s'], r.duration_s):.2f} s "
        f"({w['rpm_band'][0]:.0f}-{w['rpm_band'][1]:.0f} rpm), {r.duration_s:g} s simulated per evaluation",
        "",
        f"{'case':<14} {'J':>7} {'peak tub [mm]':>14} {'RMS case accel [m/s2]':>22}",
    ]
    rows = [("passive-off", 1.0 + r.weight, r.reference["off"])]
    rows += [(f"passive-{k}", v["cost"], v) for k, v in r.reference.items() if k != "off"]
    rows += [("start", r.start["cost"], r.start), ("tuned", r.best["cost"], r.best)]
    for name, j, m in rows:
        lines.append(f"{name:<14} {j:7.4f} {1e3 * m['tub_peak_m']:14.3f} {m['case_accel_rms_m_s2']:22.4f}")
    lines += [
        "",
        f"{r.evaluations} evaluations ({r.method}, budget {r.budget}, seed {r.seed}"
        + (f", {r.failures} failed" if r.failures else "")
        + f"), {r.wall_s:.1f} s wall",
        "gains:",
    ]
    for g in TUNABLE[r.controller]:
        lines.append(
            f"  {g.label:<12} {r.start['gains'][g.label]:>11.5g} -> {r.best['gains'][g.label]:<11.5g} "
            f"{g.unit}  (bounds {g.low:g}-{g.high:g})"
        )
    return "\n".join(lines + [""])
