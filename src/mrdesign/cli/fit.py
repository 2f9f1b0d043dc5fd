"""``mrdesign fit``: identify the modified Bouc–Wen parameters of a damper from virtual or measured tests."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ..errors import InputError
from ..fit.chain import design_tests
from ..fit.identify import FitOptions
from ..fit.report import format_summary
from ..fit.testdata import file_hash, read_test_table
from ..fit.workflow import fit_table
from .fem import DEFAULT_GEOMETRY
from .map import parse_grid


def add_parser(sub):
    """Register the ``fit`` subcommand."""
    p = sub.add_parser("fit", help="modified Bouc-Wen parameters from virtual tests of a design or measured tests",
                       description="Identify the Spencer et al. (1997) modified Bouc-Wen parameters: per command "
                       "level a global search and a bounded least-squares polish, then the linear laws in the "
                       "command voltage and a joint refinement. Either from the virtual tests of a damper design "
                       "(FEM -> maps -> virtual tests, --geometry) or from a measured-test table (--data).")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--geometry", help=f"damper design file for virtual tests (default {DEFAULT_GEOMETRY})")
    src.add_argument("--data", help="CSV of measured tests: test, t_s, x_m, F_N, V_V or I_A [, xdot_m_s]")
    p.add_argument("--currents", default=None, help="virtual-test coil currents [A] (default: five from 0 to the "
                   "driver's largest, 0,0.5,1,1.5,2 for the shipped design)")
    p.add_argument("--amplitudes", default="0.015,0.0075", help="virtual-test amplitudes [m] (default 0.015,0.0075)")
    p.add_argument("--frequencies", default="2.5,1", help="virtual-test frequencies [Hz] (default 2.5,1)")
    p.add_argument("--cache", default="out/cache", help="FEM cache folder (default out/cache; 'none' disables)")
    p.add_argument("--out", default="out/fit/damper.toml", help="parameter file to write (default out/fit/damper.toml); "
                   "summary and figures go beside it")
    p.add_argument("--current-max", type=float, default=None,
                   help="--data with I_A: the driver's coil current at v_max [A] (default: the project driver's, "
                   "2 A at 2.25 V)")
    p.add_argument("--settle", type=float, default=FitOptions.settle_fraction,
                   help=f"part of each test left out of the fit [-], 0..0.9 (default {FitOptions.settle_fraction:g})")
    p.add_argument("--eta", type=float, default=FitOptions.eta,
                   help=f"command-filter frequency eta to record [1/s] (not identifiable from constant-command "
                   f"tests; default {FitOptions.eta:g}, Spencer et al. 1997)")
    p.add_argument("--seed", type=int, default=FitOptions.seed, help="seed of the global search (default 0)")
    p.add_argument("--voltage-law", choices=("linearised", "as-given"), default=None,
                   help="linearised: map the tests' coil currents onto 0..v_max through a calibrated driver that "
                   "makes the hysteretic force linear in the command, so Spencer's linear laws hold through "
                   "saturation (needs I_A); as-given: the commands as they are (default: linearised with "
                   "--geometry, as-given with --data)")
    p.add_argument("--max-nfev", type=int, default=FitOptions.max_nfev,
                   help=f"residual evaluations per least-squares stage (default {FitOptions.max_nfev})")
    p.add_argument("--no-figures", action="store_true", help="skip the overlay figures")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    return p


def options_from(args) -> FitOptions:
    """Fit options from the command line; errors name the option."""
    if not 0 <= args.settle < 0.9:
        raise InputError(f"must be in [0, 0.9), got {args.settle!r}", source="command line", field="--settle")
    if not (args.eta > 0 and args.eta < 1e7):
        raise InputError(f"must be a number in (0, 1e7) 1/s, got {args.eta!r}", source="command line", field="--eta")
    if args.max_nfev < 1:
        raise InputError(f"must be >= 1, got {args.max_nfev!r}", source="command line", field="--max-nfev")
    command = args.voltage_law or ("as-given" if args.data else "linearised")
    return FitOptions(settle_fraction=args.settle, eta=args.eta, seed=args.seed, max_nfev=args.max_nfev,
                      command=command)


def virtual_tests(args, say):
    """FEM -> maps -> virtual tests of a design file: the table, its driver and the source metadata."""
    path = Path(args.geometry or DEFAULT_GEOMETRY)
    currents = parse_grid(args.currents, "--currents", "A") if args.currents else None
    amplitudes = parse_grid(args.amplitudes, "--amplitudes", "m")
    frequencies = parse_grid(args.frequencies, "--frequencies", "Hz")
    cache = None if args.cache == "none" else Path(args.cache)
    table, driver, source = design_tests(path, currents, amplitudes, frequencies, cache_dir=cache)
    say(f"virtual tests: {table['test'].nunique()} tests of {path}")
    return table, driver, source


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit code."""
    start = time.perf_counter()
    options = options_from(args)
    say = (lambda m: None) if args.json else (lambda m: print(f"  {m}", file=sys.stderr))
    stages = {}
    if args.data:
        table = read_test_table(args.data)
        driver = None
        if args.current_max is not None:
            from ..damper.electrics import CurrentDriver

            try:
                driver = CurrentDriver(current_max_A=args.current_max)
            except InputError as exc:
                raise InputError(exc.message, source="command line", field="--current-max") from None
        source = {"kind": "measured tests", "file": str(args.data), "file_sha256": file_hash(args.data)}
    else:
        table, driver, source = virtual_tests(args, say)
    stages["tests"] = time.perf_counter() - start
    result, metadata, files = fit_table(table, args.out, source, driver=driver, options=options,
                                        figures=not args.no_figures, progress=say)
    stages["fit"] = result.seconds["total"]
    stages["total"] = time.perf_counter() - start
    if args.json:
        print(json.dumps({"parameters": result.parameters.to_dict(), "nrmse": result.nrmse,
                          "poorly_identifiable": metadata["poorly_identifiable"], "seconds": stages,
                          "files": [str(f) for f in files]}, indent=2, default=float))
    else:
        print(format_summary(result, metadata))
        print(f"\nstages: tests {stages['tests']:.1f} s, fit {stages['fit']:.1f} s, total {stages['total']:.1f} s")
        print("\n".join(f"wrote {f}" for f in files))
    return 0
