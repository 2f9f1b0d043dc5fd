"""``mrdesign optimize``: damper dimensions that meet force and envelope constraints, best in an objective."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import InputError
from .options import add_quiet_option, check_outputs, progress_printer
from .sweep import add_cluster_options, check_cluster_options


def add_parser(sub):
    """Register the ``optimize`` subcommand."""
    p = sub.add_parser(
        "optimize",
        help="optimal damper design (differential evolution, each generation a batch of Dask tasks)",
        description="Find the design-file values within their bounds that meet "
        "the study's constraints (force at full current, off-state force, envelope, L/R ...) and "
        "minimise or maximise its objective (dynamic range, coil power ...); report the optimum "
        "and each constraint's margin.",
    )
    p.add_argument("study", help="study TOML file, e.g. pipelines/washer-optimize.toml")
    p.add_argument("--out", default=None, help="output folder (default out/<study name>)")
    p.add_argument(
        "--budget",
        type=int,
        default=None,
        metavar="N",
        help="evaluate at most N design points: fewer generations, then a smaller population, than the "
        "study's [search] (to try a study small without editing it)",
    )
    p.add_argument("--maxiter", type=int, default=None, help="generations after the first (overrides [search])")
    p.add_argument("--popsize", type=int, default=None, help="population per variable (overrides [search])")
    add_cluster_options(p)
    p.add_argument(
        "--accept",
        action="store_true",
        help="chain studies: score designs whose fit misfits by more than the quality gate's limit on the machine "
        "(such points fail otherwise)",
    )
    add_quiet_option(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    return p


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit code."""
    from ..io import output_set, read_toml

    check_cluster_options(args)
    if read_toml(args.study).get("kind") == "chain":
        return _run_chain(args)
    from ..pipeline.optimize import Study, optimise, with_search, write_optimum

    study = Study.from_toml(args.study)
    study = with_search(study, _search(args, study))
    if args.accept:
        raise InputError(
            "only for chain studies (kind = 'chain'), whose points fit a damper",
            source="command line",
            field="--accept",
        )
    _print_warnings(study)
    out = Path(args.out or Path("out") / study.name)
    check_outputs(folders=[(out, "--out")], inputs=[(args.study, "study"), (study.design_file, "design.geometry")])
    say = progress_printer(args)
    result = optimise(study, scheduler=args.scheduler, n_workers=args.workers, progress=say)
    with output_set(out) as outputs:
        files = outputs.final(write_optimum(result, study, outputs.staging))
    if args.json:
        print(
            json.dumps(
                {
                    "optimum": result.values,
                    "objective": result.row[study.objective],
                    "margins": result.margins,
                    "evaluations": len(result.evaluations),
                    "seconds": result.seconds,
                    "files": [str(f) for f in files],
                },
                indent=2,
                default=float,
            )
        )
        return 0
    sense = "minimised" if study.sense > 0 else "maximised"
    print(
        f"mrdesign optimize: {study.name}: {len(result.evaluations)} designs in {result.generations} generations, "
        f"{result.seconds:.1f} s; {study.objective} {sense}: {result.row[study.objective]:.4g}"
    )
    _print_optimum(result.values, "constraint margins (relative to the limit; 0 = active):", result.margins, files)
    return 0


def _run_chain(args) -> int:
    """A chain study: design and controller gains together, scored on the machine."""
    from ..io import output_set
    from ..pipeline.chain import ChainStudy, chain_optimise, write_chain_optimum
    from ..pipeline.optimize import write_optimum_design

    study = ChainStudy.from_toml(args.study)
    study.search = _search(args, study)
    study.accept_poor_fit = args.accept
    _print_warnings(study)
    out = Path(args.out or Path("out") / study.name)
    check_outputs(folders=[(out, "--out")], inputs=[(args.study, "study"), (study.design_file, "design.geometry")])
    say = progress_printer(args)
    result = chain_optimise(study, out, scheduler=args.scheduler, n_workers=args.workers, progress=say)
    with output_set(out) as outputs:  # the results as one set (the points' cache in out stays for resumes)
        design = {k: v for k, v in result.values.items() if k in study.design_variables}
        written = write_chain_optimum(result, study, outputs.staging)
        written.append(write_optimum_design(design, study, outputs.staging, f"J = {result.objective:.6g}"))
        from ..pipeline.report_study import write_study_report  # the study's page, as a run's report.html

        written.append(write_study_report(outputs.staging))
        files = outputs.final(written)
    if args.json:
        print(
            json.dumps(
                {
                    "optimum": result.values,
                    "J": result.objective,
                    "margins": result.margins,
                    "evaluations": len(result.evaluations),
                    "seconds": result.seconds,
                    "files": [str(f) for f in files],
                },
                indent=2,
                default=float,
            )
        )
        return 0
    print(
        f"mrdesign optimize: {study.name}: {len(result.evaluations)} points in {result.generations} generations, "
        f"{result.seconds:.1f} s ({result.cpu_seconds:.0f} s CPU in the points); J = {result.objective:.4g} "
        f"(baseline {sum(t['weight'] for t in study.terms.values()):g})"
    )
    _print_optimum(
        result.values,
        "constraint margins of the optimum, re-evaluated without the cache (0 = active):",
        result.margins,
        files,
    )
    return 0


def _search(args, study) -> dict:
    """The study's ``[search]`` with ``--maxiter``/``--popsize`` applied and cut to ``--budget``; says what a budget
    changed."""
    from ..pipeline.optimize import budget_search, evaluations

    try:
        search = budget_search(study.search, len(study.variables), args.budget, args.maxiter, args.popsize)
    except InputError as exc:
        raise InputError(exc.message, source="command line", field=exc.field) from None
    if args.budget is not None and not args.quiet and not args.json:
        print(
            f"mrdesign optimize: budget {args.budget}: popsize {search['popsize']}, maxiter {search['maxiter']}, "
            f"at most {evaluations(search, len(study.variables))} design evaluations",
            file=sys.stderr,
        )
    return search


def _print_warnings(study) -> None:
    """What the study's checks found worth saying before the work (a size that would take hours)."""
    for warning in study.warnings:
        print(f"mrdesign optimize: warning: {warning}", file=sys.stderr)


def _print_optimum(values: dict, title: str, margins: dict, files: list) -> None:
    """The optimum's values, its constraint margins [%] under ``title`` and the files written."""
    for k, v in values.items():
        print(f"  {k} = {v:.6g}")
    print(title)
    for k, v in margins.items():
        print(f"  {k}: {100 * v:+.2f} %")
    print("\n".join(f"wrote {f}" for f in files))
