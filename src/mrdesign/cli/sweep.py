"""``mrdesign sweep``: a parameter study of a damper design on dask.distributed."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..errors import InputError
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
    if args.scheduler not in (None, "in-process"):
        check_scheduler_address(args.scheduler)


SCHEDULER_SCHEMES = ("tcp", "tls")
"""Address schemes of a remote Dask scheduler that mrdesign connects to (``inproc`` exists only inside one
process; ``ucx`` and ``ws`` need extra packages)."""


def check_scheduler_address(address: str) -> str:
    """Refuse a ``--scheduler`` that is not ``tcp://HOST:PORT`` (or ``tls://``): scheme, host and port checked with
    the standard library, before Dask is imported. IPv6 hosts go in brackets: ``tcp://[::1]:8786``."""
    from urllib.parse import urlsplit

    def refuse(why):
        raise InputError(
            f"{why}; give an address like tcp://127.0.0.1:8786 (IPv6: tcp://[::1]:8786) or 'in-process', "
            f"got {address!r}",
            source="command line",
            field="--scheduler",
        )

    try:
        parts = urlsplit(address)
        port = parts.port
    except ValueError as exc:  # unbalanced IPv6 brackets, a port that is not a number in 0..65535
        refuse(f"not a valid address ({exc})")
    if parts.scheme not in SCHEDULER_SCHEMES:
        refuse(f"the scheme must be one of {list(SCHEDULER_SCHEMES)}, not {parts.scheme or 'missing'!r}")
    if not parts.hostname:
        refuse("the host is missing")
    if port is None or not 1 <= port <= 65535:
        refuse("the port must be a number in 1..65535")
    if parts.path not in ("", "/") or parts.query or parts.fragment or parts.username or parts.password:
        refuse("only tcp://HOST:PORT is allowed, without path, query or user")
    return address


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit code."""
    from ..pipeline.sweep import Sweep, run_sweep

    check_cluster_options(args)
    sweep = Sweep.from_toml(args.sweep)
    for warning in sweep.warnings:  # found by the checks, before any point
        print(f"mrdesign sweep: warning: {warning}", file=sys.stderr)
    out = Path(args.out or Path("out") / sweep.name)
    inputs = [(args.sweep, "sweep"), *([(sweep.design_file, "design.geometry")] if sweep.design_file else [])]
    check_outputs(folders=[(out, "--out")], inputs=inputs)
    say = progress_printer(args)
    result = run_sweep(
        sweep, out, scheduler=args.scheduler, n_workers=args.workers, progress=say, figures=not args.no_figures
    )
    summary: dict[str, Any] = {
        "points": len(result.table),
        "computed": result.computed,
        "cached": result.cached,
        "failed": result.failed,
        "seconds": result.seconds,
        "files": [str(f) for f in result.files],
        "warnings": sweep.warnings
        + (
            [f"{result.failed} of {len(result.table)} points failed (their errors: sweep.json)"]
            if result.failed
            else []
        ),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"mrdesign sweep: {sweep.name}: {summary['points']} points ({result.computed} computed, "
            f"{result.cached} from the cache, {result.failed} failed) in {result.seconds:.1f} s"
        )
        print("\n".join(f"wrote {f}" for f in result.files))
        if result.failed:
            print(f"mrdesign sweep: warning: {summary['warnings'][-1]}", file=sys.stderr)
    return 0
