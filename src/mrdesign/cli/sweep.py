"""``mrdesign sweep``: a parameter study of a damper design on dask.distributed."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import InputError
from ..pipeline.sweep import Sweep, run_sweep
from .options import add_quiet_option, check_outputs, progress_printer


def add_parser(sub):
    """Register the ``sweep`` subcommand."""
    p = sub.add_parser(
        "sweep",
        help="design parameter study (FEM + steady force per point) on dask.distributed",
        description="Evaluate every point of a sweep file (pipelines/*-sweep.toml) as a Dask task: "
        "the FEM at the given currents, the force off and at full current, the dynamic range and "
        "the coil. One tidy Parquet table and summary figures; a failing point records its error; "
        "finished points are kept, so a killed sweep resumes.",
    )
    p.add_argument("sweep", help="sweep TOML file")
    p.add_argument("--out", default=None, help="output folder (default out/<sweep name>)")
    add_cluster_options(p)
    p.add_argument("--no-figures", action="store_true", help="skip the summary figures")
    add_quiet_option(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    return p


def add_cluster_options(p):
    """``--scheduler`` and ``--workers``, shared by the commands that run on Dask."""
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="address of a running Dask scheduler, or 'in-process' for no Dask (default: a local "
        "cluster of processes, one per core)",
    )
    p.add_argument("--workers", type=int, default=None, help="workers of the local cluster (default one per core)")


def check_cluster_options(args):
    """Validate ``--scheduler`` and ``--workers`` before any work."""
    if args.workers is not None and not 1 <= args.workers <= 1024:
        raise InputError(
            f"must be a whole number in [1, 1024], got {args.workers!r}", source="command line", field="--workers"
        )
    if args.scheduler not in (None, "in-process") and "://" not in args.scheduler:
        raise InputError(
            f"must be an address like tcp://127.0.0.1:8786 or 'in-process', got {args.scheduler!r}",
            source="command line",
            field="--scheduler",
        )


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit code."""
    check_cluster_options(args)
    sweep = Sweep.from_toml(args.sweep)
    out = Path(args.out or Path("out") / sweep.name)
    inputs = [(args.sweep, "sweep"), *([(sweep.design_file, "design.geometry")] if sweep.design_file else [])]
    check_outputs(folders=[(out, "--out")], inputs=inputs)
    say = progress_printer(args)
    result = run_sweep(
        sweep, out, scheduler=args.scheduler, n_workers=args.workers, progress=say, figures=not args.no_figures
    )
    summary = {
        "points": len(result.table),
        "computed": result.computed,
        "cached": result.cached,
        "failed": result.failed,
        "seconds": result.seconds,
        "files": [str(f) for f in result.files],
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"mrdesign sweep: {sweep.name}: {summary['points']} points ({result.computed} computed, "
            f"{result.cached} from the cache, {result.failed} failed) in {result.seconds:.1f} s"
        )
        print("\n".join(f"wrote {f}" for f in result.files))
    return 0
