"""``mrdesign fit``: identify the modified Bouc–Wen parameters of a damper from virtual or measured tests."""

from __future__ import annotations

from typing import Any

import argparse
import json
import sys
import time
from pathlib import Path

from ..errors import InputError
from .constants import (
    FIT_ETA_PER_S,
    FIT_EXPONENT_N,
    FIT_FILTER,
    FIT_MAX_NFEV,
    FIT_SEED,
    FIT_SETTLE_FRACTION,
    MAX_COMMAND_V,
)
from .fem import DEFAULT_GEOMETRY
from .map import parse_grid
from .options import add_quiet_option, as_options, check_outputs, input_files, output_file, progress_printer


def add_parser(sub):
    """Register the ``fit`` subcommand."""
    p = sub.add_parser(
        "fit",
        help="modified Bouc-Wen parameters from virtual tests of a design or measured tests",
        description="Identify the Spencer et al. (1997) modified Bouc-Wen parameters: per command "
        "level a global search and a bounded least-squares polish, then the linear laws in the "
        "command voltage and a joint refinement. Either from the virtual tests of a damper design "
        "(FEM -> maps -> virtual tests, --geometry) or from a measured-test table (--data).",
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument("--geometry", help=f"damper design file for virtual tests (default {DEFAULT_GEOMETRY})")
    src.add_argument(
        "--data",
        help="CSV of measured tests: test, t_s, x_m, F_N, V_V or I_A [, xdot_m_s] (without test: one record; "
        "headers such as 'Force (kN)' read as F_kN); separator , ; or tab (detected); units other than SI by "
        "column suffix (x_mm, F_kN, t_ms, ...), a unit row under the header, or --units; empty cells are a "
        "dropout (left out as missing samples)",
    )
    p.add_argument(
        "--currents",
        default=None,
        help="virtual-test coil currents [A] (default: five from 0 to the "
        "driver's largest, 0,0.5,1,1.5,2 for the shipped design)",
    )
    p.add_argument("--amplitudes", default="0.015,0.0075", help="virtual-test amplitudes [m] (default 0.015,0.0075)")
    p.add_argument("--frequencies", default="2.5,1", help="virtual-test frequencies [Hz] (default 2.5,1)")
    p.add_argument("--cache", default="out/cache", help="FEM cache folder (default out/cache; 'none' disables)")
    p.add_argument(
        "--out",
        default="out/fit",
        help="output folder (default out/fit): damper.toml, the summary and the figures; a path ending in .toml "
        "names the parameter file instead, the rest goes beside it",
    )
    p.add_argument(
        "--current-max",
        type=float,
        default=None,
        help="--data with I_A: the driver's coil current at v_max [A] (default: the project driver's, 2 A at 2.25 V)",
    )
    p.add_argument(
        "--units",
        default=None,
        help="--data: units of the table's quantities, e.g. t=ms,x=mm,xdot=mm/s,F=kN,I=mA (t: s, ms; x: m, "
        "cm, mm, um; xdot: m/s, cm/s, mm/s; F: N, kN; V: V, mV; I: A, mA). A stated unit also switches "
        "off the plausibility check of that column",
    )
    p.add_argument(
        "--command-range",
        default=None,
        help="--data: the driver's command range v_min:v_max [V] (default 0:2.25, Spencer et al. 1997)",
    )
    p.add_argument(
        "--force-offset",
        type=float,
        default=None,
        help="--data: the force sensor's known offset [N] (a tare reading), taken out of the preload; "
        "without it the fitted constant force counts as preload (the two cannot be told apart)",
    )
    p.add_argument(
        "--offsets",
        choices=("per-test", "common"),
        default=None,
        help="one force constant per test (a load cell re-zeroed between tests) or one for all "
        "(default: per-test with --data, common for virtual tests, which have no sensor)",
    )
    p.add_argument(
        "--motion",
        choices=("estimated", "as-recorded"),
        default="estimated",
        help="estimated (default): each test's motion estimated from x (harmonic model, consistent x and "
        "xdot: noisy x/xdot do not bias the fit); as-recorded: the table's x and xdot as they are",
    )
    p.add_argument(
        "--holdout",
        type=float,
        default=0.0,
        help="the last part of every test kept out of the fit and scored: the held-out NRMSE is printed, "
        "written and in the report [-], 0..0.9 (default 0: none)",
    )
    p.add_argument(
        "--holdout-tests",
        default=None,
        help="--data: tests kept out of the fit entirely and scored, comma-separated test ids",
    )
    p.add_argument(
        "--settle",
        type=float,
        default=FIT_SETTLE_FRACTION,
        help=f"part of each test left out of the fit [-], 0..0.9 (default {FIT_SETTLE_FRACTION:g})",
    )
    p.add_argument(
        "--eta",
        type=float,
        default=None,
        help="command-filter frequency eta [1/s]: recorded when all tests have a constant command, the "
        "start of its identification when some have steps or ramps (default: with --geometry the design's own, "
        "from its transient step response, as the pipeline and `machine --geometry` use; with --data "
        f"{FIT_ETA_PER_S:g}, Spencer et al. 1997)",
    )
    p.add_argument(
        "--exponent",
        type=float,
        default=FIT_EXPONENT_N,
        help=f"Bouc-Wen exponent n, held fixed [-], 1..20 (default {FIT_EXPONENT_N:g}, Spencer et al. 1997; the fit "
        "warns when the data point to another n)",
    )
    p.add_argument(
        "--filter",
        choices=("asymmetric", "symmetric"),
        default=FIT_FILTER,
        help="command filter: asymmetric (default) identifies the rate at which it falls (eta_fall) beside the "
        "one at which it rises (eta) when the tests' commands rise and fall; symmetric: Spencer's single eta",
    )
    p.add_argument(
        "--motion-lag",
        default="auto",
        help="--data: lag of the motion channels (x, xdot) behind the force and the command [s], a delay of their "
        "signal conditioning, removed before the fit: auto (default) identifies it from broadband tests and keeps "
        "it if it lowers the held-out (else the fit's) NRMSE by more than 1 %%; a number states it, -0.05..0.05; "
        "0 takes the channels as recorded",
    )
    p.add_argument("--seed", type=int, default=FIT_SEED, help="seed of the global search (default 0)")
    p.add_argument(
        "--voltage-law",
        choices=("linearised", "as-given"),
        default=None,
        help="linearised: map the tests' coil currents onto 0..v_max through a calibrated driver that "
        "makes the hysteretic force linear in the command, so Spencer's linear laws hold through "
        "saturation (needs I_A); as-given: the commands as they are (default: linearised with "
        "--geometry, as-given with --data)",
    )
    p.add_argument(
        "--max-nfev",
        type=int,
        default=FIT_MAX_NFEV,
        help=f"residual evaluations per least-squares stage (default {FIT_MAX_NFEV})",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the overlay figures")
    add_quiet_option(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    return p


def options_from(args):
    """Fit options from the command line (a `mrdesign.fit.identify.FitOptions`); errors name the option."""
    from ..fit.identify import FitOptions
    from ..fit.workflow import check_fit_options

    with as_options(
        {
            "settle_fraction": "--settle",
            "current_max_A": "--current-max",
            "force_offset_N": "--force-offset",
            "holdout": "--holdout",
            "n": "--exponent",
            "motion_lag_s": "--motion-lag",
        }
    ):
        text = str(args.motion_lag).strip()
        lag: Any = None
        if text.lower() != "auto":
            try:
                lag = float(text)
            except ValueError:
                lag = text  # named by check_fit_options below
        check_fit_options(
            holdout=args.holdout,
            settle_fraction=args.settle,
            eta=args.eta,
            n=args.exponent,
            seed=args.seed,
            max_nfev=args.max_nfev,
            current_max_A=args.current_max,
            force_offset_N=args.force_offset,
            motion_lag_s=lag,
        )
    command = args.voltage_law or ("as-given" if args.data else "linearised")
    return FitOptions(
        settle_fraction=args.settle,
        eta=FitOptions.eta if args.eta is None else args.eta,
        n=args.exponent,
        filter=args.filter,
        seed=args.seed,
        max_nfev=args.max_nfev,
        command=command,
        offsets=args.offsets or ("per-test" if args.data else "common"),
        motion_lag=None if lag is None else float(lag),
    )


def command_range(text):
    """``"0:5"`` -> (0.0, 5.0) [V], or an InputError naming --command-range."""
    import numpy as np

    try:
        lo, hi = (float(p) for p in str(text).split(":"))
    except ValueError:
        raise InputError(
            f"expected v_min:v_max in volts, e.g. 0:5, got {text!r}", source="command line", field="--command-range"
        ) from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi <= MAX_COMMAND_V):
        raise InputError(
            f"need 0 <= v_min < v_max <= {MAX_COMMAND_V:g} V (a damper driver's command), got {text!r}",
            source="command line",
            field="--command-range",
        )
    return lo, hi


def virtual_test_settings(args) -> dict:
    """The virtual tests of ``--geometry`` from the command line: the design and its test grids."""
    return {
        "design": args.geometry or DEFAULT_GEOMETRY,
        "currents": parse_grid(args.currents, "--currents", "A") if args.currents else None,
        "amplitudes": parse_grid(args.amplitudes, "--amplitudes", "m"),
        "frequencies": parse_grid(args.frequencies, "--frequencies", "Hz"),
    }


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit code."""
    import numpy as np

    from ..fit.chain import fit_virtual_tests
    from ..fit.report import format_summary
    from ..fit.testdata import parse_units, read_test_table
    from ..fit.workflow import fit_table
    from ..integrity import file_sha256
    from ..io import output_set
    from ..progress import as_progress

    start = time.perf_counter()
    options = options_from(args)
    out = output_file(args.out, "damper.toml")
    check_outputs(
        folders=[(None if args.data or args.cache == "none" else args.cache, "--cache")],
        files=[(out, "--out")],
        inputs=input_files(args),
    )
    say = as_progress(progress_printer(args))
    stages = {}
    notes = []
    if args.data:
        units = parse_units(args.units) if args.units else None
        table = read_test_table(args.data, units=units)
        driver = None
        if args.current_max is not None or args.command_range is not None:
            from ..damper.electrics import COMMAND_MAX_V, CurrentDriver

            lo, hi = command_range(args.command_range) if args.command_range else (0.0, COMMAND_MAX_V)
            try:
                driver = CurrentDriver(
                    current_max_A=args.current_max or CurrentDriver.current_max_A, v_min=lo, v_max=hi
                )
            except InputError as exc:
                raise InputError(exc.message, source="command line", field="--current-max") from None
        if (
            driver is not None  # built from --command-range
            and "I_A" in table.columns
            and "V_V" not in table.columns
            and args.command_range
            and not args.current_max
        ):
            notes.append(
                f"the table gives coil currents (I_A) and --command-range {args.command_range} states the command "
                f"range, but not the current at v_max: the driver's default ({driver.current_max_A:g} A at "
                f"{driver.v_max:g} V) maps the currents onto it (is the range in amperes? state --current-max)"
            )
        source = {
            "kind": "measured tests",
            "file": str(args.data),
            "file_sha256": file_sha256(args.data),
            "units": table.attrs.get("units", {}),
            "separator": table.attrs.get("separator", ","),
        }
    else:
        for option in ("units", "command_range", "force_offset", "holdout_tests"):
            if getattr(args, option) is not None:
                raise InputError("only with --data", source="command line", field="--" + option.replace("_", "-"))
        virtual = virtual_test_settings(args)
    stages["tests"] = time.perf_counter() - start
    if args.force_offset is not None and not np.isfinite(args.force_offset):
        raise InputError(
            f"must be a finite force [N], got {args.force_offset!r}", source="command line", field="--force-offset"
        )
    common = dict(figures=not args.no_figures, progress=say, motion=args.motion, holdout=args.holdout, warnings=notes)
    with output_set(out.parent, name=out.stem) as outputs:  # the file and those beside it, as one set
        if args.data:
            result, metadata, files = fit_table(
                table,
                outputs.staging / out.name,
                source,
                driver=driver,
                options=options,
                force_offset=args.force_offset,
                holdout_tests=tuple(filter(None, (t.strip() for t in (args.holdout_tests or "").split(",")))),
                **common,
            )
        else:  # the design chain's own identification: eta from the step response unless --eta states it
            result, metadata, files = fit_virtual_tests(
                virtual["design"],
                outputs.staging / out.name,
                virtual["currents"],
                virtual["amplitudes"],
                virtual["frequencies"],
                options=options,
                eta_per_s=args.eta,
                cache_dir=None if args.cache == "none" else Path(args.cache),
                step_cache_dir=None if args.cache == "none" else Path(args.cache),
                **common,
            )
    files = outputs.final(files)
    for warning in result.warnings:
        print(f"mrdesign fit: warning: {warning}", file=sys.stderr)
    stages["fit"] = result.seconds["total"]
    if not args.data:  # the virtual tests and the step response ran inside the design chain's fit
        stages["tests"] = time.perf_counter() - start - stages["fit"]
    stages["total"] = time.perf_counter() - start
    if args.json:
        print(
            json.dumps(
                {
                    "parameters": result.parameters.to_dict(),
                    "preload_f0_N": metadata["preload_f0_N"],
                    "force_offset_N": metadata["force_offset_N"],
                    "nrmse": result.nrmse,
                    "nrmse_held_out": result.nrmse_held_out,
                    "intervals_95": metadata["intervals_95"],
                    "warnings": result.warnings,
                    "poorly_identifiable": metadata["poorly_identifiable"],
                    "seconds": stages,
                    "files": [str(f) for f in files],
                },
                indent=2,
                default=float,
            )
        )
    else:
        print(format_summary(result, metadata))
        print(f"\nstages: tests {stages['tests']:.1f} s, fit {stages['fit']:.1f} s, total {stages['total']:.1f} s")
        print("\n".join(f"wrote {f}" for f in files))
    return 0
