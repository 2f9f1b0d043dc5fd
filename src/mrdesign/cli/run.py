"""``mrdesign run``: the whole chain of a pipeline file, each stage cached under a hash of its inputs."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .constants import STAGES as ORDER


def add_parser(sub):
    """Register the ``run`` subcommand."""
    p = sub.add_parser(
        "run",
        help="run a pipeline file: FEM -> maps -> fit -> machine -> report.html, cached per stage",
        description="Run the stages of a pipeline file (pipelines/*.toml). Each "
        "stage's result is kept under a hash of its inputs (settings, file contents, version, "
        "earlier stages), so a re-run recomputes only what changed and an interrupted run resumes.",
    )
    p.add_argument("pipeline", help="pipeline TOML file, e.g. pipelines/washer-case-study.toml")
    p.add_argument("--out", default=None, help="output folder (default out/<pipeline name>)")
    p.add_argument(
        "--force",
        choices=ORDER,
        default=None,
        metavar="STAGE",
        help=f"recompute this stage and all after it ({', '.join(ORDER)})",
    )
    p.add_argument("--dry-run", action="store_true", help="print what would run and why, compute nothing")
    p.add_argument(
        "--accept",
        action="store_true",
        help="feed the machine stage a fit whose worst test misfits by more than the quality gate's limit "
        "(README: quality gates; as accept_poor_fit = true in [fit])",
    )
    p.add_argument(  # as options.add_quiet_option, which is not imported here: a no-change re-run stays light
        "--quiet", action="store_true", help="no progress lines on stderr (the summary is still printed)"
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    return p


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit code."""
    from ..pipeline.memo import unchanged_run

    start = time.perf_counter()
    if args.force is None:
        found = unchanged_run(args.pipeline, args.out)  # standard library only: no numerics imported
        if found is not None:
            return _print_unchanged(args, *found, start)
    from ..pipeline.run import Pipeline, check_out, plan, run_pipeline
    from .options import check_outputs, progress_printer

    pipe = Pipeline.from_toml(args.pipeline)
    pipe.accept_poor_fit = pipe.accept_poor_fit or args.accept
    for warning in pipe.warnings:  # found by the checks, before any work
        print(f"mrdesign run: warning: {warning}", file=sys.stderr)
    out = Path(args.out or Path("out") / pipe.name)
    if not args.dry_run:
        check_outputs(folders=[(out, "--out")])
    if args.dry_run:
        plans = plan(pipe, out, args.force)
        check_out(pipe, out, plans)  # what the run would refuse, the dry run refuses too
        if args.json:
            print(
                json.dumps(
                    [{"stage": p.stage, "run": p.run, "reason": p.reason, "key": p.key} for p in plans], indent=2
                )
            )
        else:
            print(f"mrdesign run --dry-run: {pipe.name} -> {out}")
            for p in plans:
                print(f"  {p.stage:8} {'RUN ' if p.run else 'skip'}  {p.reason}  [{p.key[:12]}]")
        return 0
    say = progress_printer(args)
    result = run_pipeline(pipe, out, force=args.force, progress=say)
    total = time.perf_counter() - start
    if args.json:
        print(
            json.dumps(
                {
                    "out": str(out),
                    "status": result.status,
                    "seconds": result.seconds,
                    "seconds_total": total,
                    "report": str(result.report),
                    "warnings": _stage_warnings(out, result.status),
                },
                indent=2,
            )
        )
    else:
        ran = [s for s, v in result.status.items() if v == "ran"]
        print(
            f"mrdesign run: {pipe.name}: ran {', '.join(ran) or 'nothing'}; cached "
            f"{', '.join(s for s, v in result.status.items() if v == 'cached') or 'nothing'}; {total:.1f} s"
        )
        if result.report:
            print(f"wrote {result.report}")
        _print_stage_warnings(out, result.status)
    return 0


def _print_stage_warnings(out: Path, stages) -> None:
    for stage, warnings in _stage_warnings(out, stages).items():
        for warning in warnings:
            print(f"mrdesign run: warning: {stage}: {warning}", file=sys.stderr)


def _stage_warnings(out: Path, stages) -> dict:
    """{stage: its warnings} of the finished stages (the quality gates' among them), from their ``stage.json``
    (read with the standard library: a no-change re-run stays light)."""
    found = {}
    for stage in stages:
        try:
            warnings = json.loads((out / stage / "stage.json").read_text()).get("warnings")
        except (OSError, ValueError, AttributeError):
            continue
        if isinstance(warnings, list) and warnings:
            found[stage] = [str(w) for w in warnings]
    return found


def _print_unchanged(args, out: Path, name: str, keys: dict, start: float) -> int:
    """What a run or a dry run prints when every stage is finished under its current key."""
    if args.dry_run:
        if args.json:
            print(
                json.dumps(
                    [{"stage": s, "run": False, "reason": "cached", "key": k} for s, k in keys.items()], indent=2
                )
            )
        else:
            print(f"mrdesign run --dry-run: {name} -> {out}")
            for stage, key in keys.items():
                print(f"  {stage:8} skip  cached  [{key[:12]}]")
        return 0
    report = out / "report.html" if "report" in keys else None
    total = time.perf_counter() - start
    if args.json:
        print(
            json.dumps(
                {
                    "out": str(out),
                    "status": {s: "cached" for s in keys},
                    "seconds": {},
                    "seconds_total": total,
                    "report": str(report),
                    "warnings": _stage_warnings(out, keys),
                },
                indent=2,
            )
        )
        return 0
    for stage, key in keys.items() if not args.quiet else ():
        print(f"  {stage}: cached ({key[:12]})", file=sys.stderr, flush=True)
    print(f"mrdesign run: {name}: ran nothing; cached {', '.join(keys)}; {total:.1f} s")
    if report:
        print(f"wrote {report}")
    _print_stage_warnings(out, keys)
    return 0
