"""Optimal damper design on the sweep machinery: piston and coil dimensions that meet a force target at full
current and an off-state limit inside an envelope, maximising dynamic range (or minimising coil power, ...).

A study file (TOML, see ``pipelines/washer-optimize.toml``) names the base design, the design-file keys to vary
with their bounds (``"gap.height" = [0.6e-3, 1.2e-3]``; ``integer = ["coil.turns"]`` for whole numbers), the
objective (``maximise = "dynamic_range"`` or ``minimise = "coil_power_on_W"``, any result of
`mrdesign.pipeline.sweep.evaluate_point`) and constraints on those results (``force_on_N = {min = 150}``,
``force_off_N = {max = 15}``, ``outer_radius_m = {max = 0.013}``, ``time_constant_s = {max = 0.015}``).

The search is SciPy's differential evolution with its population evaluated as one batch of Dask tasks per
generation (``workers=`` a mapper that submits every candidate of a generation to the cluster, so the design
points run in parallel like a sweep's). Constraints enter by the feasibility rule: a point that violates any
constraint scores worse than every feasible point, by its summed relative violation. The result reports the
optimum, its results, and each constraint's margin (relative to its limit).

References
----------
Storn, R. & Price, K. (1997) Differential evolution – a simple and efficient heuristic for global
optimization over continuous spaces. J. Global Optim. 11, 341–359.
Deb, K. (2000) An efficient constraint handling method for genetic algorithms. Comput. Methods Appl. Mech.
Eng. 186, 311–338.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError
from ..io import atomic_path, read_toml, toml_text, write_json, write_text
from ..progress import as_progress
from ..quality import FEM_SECONDS_PER_CURRENT, size_warnings
from ..schema import AnyTable, Custom, Number, Problems, Slug, Table, Text, check_table
from .inputs import evaluate_fields, named_file, resolve_design_file, safe_stem

log = logging.getLogger(__name__)

INFEASIBLE = 1e6
"""Score offset of an infeasible point (above any feasible objective, which is scaled to about 1)."""


@dataclass
class Study:
    """A parsed optimisation study (see the module docstring)."""

    path: Path
    name: str
    design_file: Path
    variables: dict  # key -> (low, high)
    integer: tuple
    objective: str
    sense: int  # +1 minimise, -1 maximise
    constraints: dict  # result -> {"min": x} and/or {"max": y}
    evaluate: dict
    search: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)  # found by the checks (a size that would take hours)

    @classmethod
    def from_toml(cls, path) -> "Study":
        """Read and check a study file; every problem is reported at once, naming the file and field."""
        return cls.from_data(read_toml(path), Path(path))

    @classmethod
    def from_data(cls, data: dict, path: Path, objectives=None, apply=None) -> "Study":
        """Check the contents ``data`` of the study file ``path`` (files in it are relative to its folder); every
        problem at once. The design file is checked with its schema, and so is each variable's bound applied to
        it alone by ``apply(base, values, folder)`` (default `point_design`). The
        objective and the constraints must name results of `evaluate_point`
        (`RESULTS`; the objective one of ``objectives`` when given)."""
        from ..damper.design import DamperDesign

        src = str(path)
        problems = Problems(src)
        spec = {
            "name": Slug(default=safe_stem(path)),
            "design": Table(fields={"geometry": Text()}),
            "variables": AnyTable(),
            "integer": Custom(function=_names, default=()),
            "objective": AnyTable(),
            "constraints": AnyTable(default={}),
            "evaluate": Table(fields=evaluate_fields(src), default={}),
            "search": Table(fields=SEARCH_SCHEMA, default={}),
        }
        checked = check_table(data, spec, problems)
        design_file = None
        if "geometry" in checked.get("design", {}):
            try:
                design_file = resolve_design_file(checked["design"]["geometry"], path)
            except InputError as exc:
                problems.extend(exc)
        variables = {}
        for key, bounds in checked.get("variables", {}).items():
            if not valid_bounds(bounds) or "." not in key:
                problems.add(
                    f"variables.{key}",
                    f"must be 'section.key' = [low, high] with low < high finite numbers, got {bounds!r}",
                )
                continue
            variables[key] = (float(bounds[0]), float(bounds[1]))
        if "variables" in checked and not checked["variables"]:
            problems.add("variables", "needs at least one variable")
        integer = tuple(checked.get("integer", ()))
        if variables and any(k not in variables for k in integer):
            problems.add("integer", f"must name variables of {list(variables)}, got {list(integer)!r}")
        design = named_file(DamperDesign.from_toml, design_file, "design.geometry", problems) if design_file else None
        if design is not None and design_file is not None:
            _check_variables(variables, integer, read_toml(design_file), design_file.parent, apply, problems)
        obj = checked.get("objective")
        sense_name = objective = None
        if obj is not None:
            if (
                len(obj) != 1
                or next(iter(obj)) not in ("minimise", "maximise")
                or not isinstance(next(iter(obj.values())), str)
            ):
                problems.add(
                    "objective", "must be a section [objective] with one key: minimise or maximise = 'result name'"
                )
            else:
                sense_name, objective = next(iter(obj.items()))
                allowed = objectives or _results(checked)
                if objective not in allowed:
                    problems.add(
                        f"objective.{sense_name}", f"must name a result of {', '.join(allowed)}; got {objective!r}"
                    )
        constraints = {}
        for name, limits in checked.get("constraints", {}).items():
            if name not in _results(checked):
                problems.add(f"constraints.{name}", f"must name a result of {', '.join(_results(checked))}")
                continue
            if (
                not isinstance(limits, dict)
                or not limits
                or set(limits) - {"min", "max"}
                or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) and v != 0
                    for v in limits.values()
                )
            ):
                problems.add(
                    f"constraints.{name}",
                    f"must be {{min = x}} and/or {{max = y}}, non-zero finite numbers, got {limits!r}",
                )
                continue
            constraints[name] = {k: float(v) for k, v in limits.items()}
        problems.raise_if_any()
        assert design is not None and design_file is not None and objective is not None  # else problems raised above
        ev = {"currents_A": None, "reference_velocity_m_s": 0.1, "map_velocities_m_s": None, **checked["evaluate"]}
        if ev["currents_A"] is None:
            ev["currents_A"] = [0.0, design.driver.current_max_A]
        search = {"popsize": 6, "maxiter": 12, "seed": 0, "tol": 1e-3, "recombination": 0.7, **checked["search"]}
        seconds = evaluations(search, len(variables)) * len(ev["currents_A"]) * FEM_SECONDS_PER_CURRENT
        return cls(
            path,
            checked["name"],
            design_file,
            variables,
            integer,
            objective,
            1 if sense_name == "minimise" else -1,
            constraints,
            ev,
            search,
            size_warnings(seconds, f"study {path}"),
        )


def _check_variables(variables: dict, integer, base: dict, folder: Path, apply, problems: Problems) -> None:
    """Refuse a variable no value of whose range fits the base design: its bounds and their midpoint, each applied
    alone (``apply(base, {key: value}, folder)``, default `point_design`) and
    checked as a design file, all fail (an unknown key, a range beyond the schema's); they are whole numbers for
    an integer variable or a key the base file gives as one (``coil.turns``). A range that is partly infeasible
    is the search's to explore."""
    from .sweep import design_problem, point_design

    apply = apply or point_design
    for key, (low, high) in variables.items():
        section, _, name = key.partition(".")
        whole = key in integer or isinstance(base.get(section, {}).get(name), int)
        values = [int(round(v)) if whole else v for v in (low, (low + high) / 2, high)]
        found = [design_problem(apply(base, {key: v}, folder)) for v in values]
        if all(found):
            problems.add(f"variables.{key}", f"no value of [{low:g}, {high:g}] fits the design: {found[1]}")


def population(popsize: int, n_variables: int) -> int:
    """Points per generation of SciPy's differential evolution as `evolve` calls it [-]: popsize x variables, at
    least 5, rounded up to a power of two (its Sobol' initialisation needs one)."""
    return int(2 ** math.ceil(math.log2(max(5, int(popsize) * max(1, n_variables)))))


def evaluations(search: dict, n_variables: int) -> int:
    """Most points a search evaluates [-]: `population` per generation, the first included (fewer when it
    converges by ``tol`` earlier or whole-number variables repeat a point)."""
    return (int(search["maxiter"]) + 1) * population(search["popsize"], n_variables)


def budget_search(search: dict, n_variables: int, budget=None, maxiter=None, popsize=None) -> dict:
    """The ``[search]`` settings with ``maxiter``/``popsize`` overridden, then cut to at most ``budget`` design
    evaluations (`evaluations`): generations first, down to one after the initial population, then the
    population.

    Parameters
    ----------
    search : dict
        The study's ``[search]`` settings (``popsize``, ``maxiter``, ...).
    n_variables : int
        Number of variables searched [-].
    budget : int, optional
        Most design points to evaluate [-] (``--budget``).
    maxiter, popsize : int, optional
        Generations after the first and population per variable [-] (``--maxiter``, ``--popsize``).

    Raises
    ------
    InputError
        A budget below two generations of the smallest population, naming ``--budget`` and the least allowed.
    """
    out = dict(search)
    for name, value, high in (("maxiter", maxiter, 10000), ("popsize", popsize, 1000)):
        if value is not None:
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= high:
                raise InputError(f"must be a whole number in 1..{high}, got {value!r}", field=f"--{name}")
            out[name] = value
    if budget is None:
        return out
    least = 2 * population(1, n_variables)
    if isinstance(budget, bool) or not isinstance(budget, int) or not least <= budget <= 10_000_000:
        raise InputError(
            f"must be a whole number of design evaluations in {least}..10000000 (two generations of the smallest "
            f"population for {n_variables} variables), got {budget!r}",
            field="--budget",
        )
    if evaluations(out, n_variables) > budget:
        out["maxiter"] = max(1, budget // population(out["popsize"], n_variables) - 1)
    while evaluations(out, n_variables) > budget and out["popsize"] > 1:
        out["popsize"] -= 1
    return out


def with_search(study: Study, search: dict) -> Study:
    """The study with other ``[search]`` settings, its size warnings recomputed for them."""
    seconds = evaluations(search, len(study.variables)) * len(study.evaluate["currents_A"]) * FEM_SECONDS_PER_CURRENT
    return dataclasses.replace(study, search=search, warnings=size_warnings(seconds, f"study {study.path}"))


SEARCH_SCHEMA = {
    "popsize": Number("-", low=1, high=1000, integer=True, default=6),
    "maxiter": Number("-", low=1, high=10000, integer=True, default=12),
    "seed": Number("-", low=0, high=2**32 - 1, integer=True, default=0),
    "tol": Number("-", low=0, high=1, default=1e-3),  # 0: every generation runs (maxiter)
    "recombination": Number("-", low=0, high=1, default=0.7),
}
"""The ``[search]`` table of a study: differential-evolution settings (recombination: crossover probability)."""


def _results(checked: dict) -> tuple:
    """The results a study may constrain or optimise: those of every point (``map_points`` with a map)."""
    from .sweep import RESULTS

    with_map = checked.get("evaluate", {}).get("map_velocities_m_s") is not None
    return RESULTS + (("map_points",) if with_map else ())


def valid_bounds(bounds) -> bool:
    """Whether ``bounds`` is ``[low, high]``, two finite numbers with low < high."""
    return (
        isinstance(bounds, list)
        and len(bounds) == 2
        and all(isinstance(b, (int, float)) and not isinstance(b, bool) and np.isfinite(b) for b in bounds)
        and bounds[0] < bounds[1]
    )


def _names(value):
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise InputError(f"must be a list of variable names, got {value!r}")
    return tuple(value)


def violation(row: dict, constraints: dict) -> float:
    """Summed relative violation of the constraints [-] (0 when all hold; inf for a failed point)."""
    if row.get("status") != "ok":
        return np.inf
    total = 0.0
    for name, limits in constraints.items():
        value = row.get(name, np.nan)
        if not np.isfinite(value):
            return np.inf
        if "min" in limits:
            total += max(0.0, (limits["min"] - value) / abs(limits["min"]))
        if "max" in limits:
            total += max(0.0, (value - limits["max"]) / abs(limits["max"]))
    return total


def margins(row: dict, constraints: dict) -> dict:
    """{constraint: relative margin} (>= 0 holds; 0 is active): (value - min)/|min|, (max - value)/|max|."""
    out = {}
    for name, limits in constraints.items():
        if "min" in limits:
            out[f"{name} >= {limits['min']:g}"] = (row[name] - limits["min"]) / abs(limits["min"])
        if "max" in limits:
            out[f"{name} <= {limits['max']:g}"] = (limits["max"] - row[name]) / abs(limits["max"])
    return out


@dataclass
class OptimumResult:
    """The optimum, its results and margins, and every evaluated point."""

    values: dict
    row: dict
    margins: dict
    evaluations: pd.DataFrame
    generations: int
    seconds: float
    files: list = field(default_factory=list)


def optimise(study: Study, scheduler=None, n_workers=None, evaluator=None, progress=None) -> OptimumResult:
    """Differential evolution over the study's variables, each generation a batch of Dask tasks.

    Parameters
    ----------
    study : Study
    scheduler : str, distributed.Client or None
        As `mrdesign.pipeline.sweep.run_sweep`: None for a local cluster, ``"in-process"``, an address or a Client.
    n_workers : int, optional
        Workers of the local cluster.
    evaluator : callable, optional
        ``evaluator(design_dict, evaluate, label) -> row``; default `mrdesign.pipeline.sweep.evaluate_point`
        (a test may pass a surrogate with a known optimum).
    progress : mrdesign.progress.Progress, callable, optional
        Where the points are counted against the most the search evaluates (with the time left), the Dask
        workers noted and a line per generation (`mrdesign.progress.as_progress`). The lines go to the
        logger ``mrdesign.pipeline.optimize`` at level INFO too.

    Raises
    ------
    InputError
        If no feasible design was found, or no Dask worker is connected for
        `mrdesign.pipeline.sweep.NO_WORKER_TIMEOUT_S` (``field="scheduler"``).
    """
    from .sweep import evaluate_point, point_design

    start = time.perf_counter()
    evaluator = evaluator or evaluate_point
    base = read_toml(study.design_file)
    names = list(study.variables)

    def values_of(x):
        return {k: (int(round(v)) if k in study.integer else float(v)) for k, v in zip(names, x)}

    client, cleanup = optional_client(scheduler, n_workers)

    def run_batch(todo):
        tasks = [
            (
                evaluator,
                (
                    point_design(base, vals, study.design_file.parent),
                    study.evaluate,
                    "design point (" + ", ".join(f"{n} = {v}" for n, v in vals.items()) + ")",
                ),
            )
            for vals in todo
        ]
        return run_tasks(client, tasks, progress)

    try:
        search = evolve(
            [study.variables[k] for k in names],
            [k in study.integer for k in names],
            values_of,
            run_batch,
            lambda row: row[study.objective],
            study.sense,
            study.constraints,
            study.search,
            study.objective,
            progress,
        )
    finally:
        cleanup()
    best, table = best_feasible(search, study.constraints, lambda row: study.sense * row[study.objective], study.path)
    values = {k: best[k] for k in names}
    return OptimumResult(
        values, best, margins(best, study.constraints), table, search.generations, time.perf_counter() - start
    )


@dataclass
class Search:
    """What `evolve` evaluated: {point key: row}, one record per new point, generations, SciPy's answer."""

    memo: dict
    rows: list
    generations: int
    x: dict


def evolve(
    bounds,
    integrality,
    values_of,
    run_batch,
    objective_of,
    sense,
    constraints,
    search,
    label="objective",
    progress=None,
) -> Search:
    """Differential evolution (Storn & Price 1997) with the feasibility rule (Deb 2000), a generation per batch.

    Parameters
    ----------
    bounds : list of (low, high)
        Search coordinates.
    integrality : list of bool
        Whole-number coordinates.
    values_of : callable
        Coordinates -> {variable: value} (the point; equal points are evaluated once).
    run_batch : callable
        List of points -> list of result rows (dicts with ``status``), e.g. one Dask task per point.
    objective_of : callable
        Row -> the objective value (only asked of feasible rows).
    sense : int
        +1 to minimise, -1 to maximise.
    constraints : dict
        As `Study.constraints`, checked on the rows by `violation`.
    search : dict
        ``popsize``, ``maxiter``, ``seed``, ``tol`` and ``recombination`` (the crossover probability) of SciPy's
        ``differential_evolution``.
    label : str
        Name of the objective in the progress lines.
    progress : mrdesign.progress.Progress, callable, optional
        Where the points are counted (against `evaluations`, the most the search takes) and a line per
        generation goes.
    """
    from scipy.optimize import differential_evolution

    progress = as_progress(progress)

    def say(message):  # every message is logged; the caller's progress sees it too
        log.info(message)
        progress.note(message)

    scale = {"value": None}
    memo: dict[str, dict] = {}  # the rows by their values' key
    rows: list[dict] = []
    generation = {"n": 0}

    def score(x):
        row = memo[_key(values_of(x))]
        v = violation(row, constraints)
        if v > 0:
            return INFEASIBLE * (1 + min(v, 1e3))
        if scale["value"] is None:
            scale["value"] = max(abs(objective_of(row)), 1e-300)
        return sense * objective_of(row) / scale["value"]

    def mapper(func, population):
        population = [np.asarray(x, float) for x in population]
        todo = {}
        for x in population:
            vals = values_of(x)
            if _key(vals) not in memo and _key(vals) not in todo:
                todo[_key(vals)] = vals
        for (k, vals), row in zip(todo.items(), run_batch(list(todo.values()))):
            memo[k] = row
            rows.append({"generation": generation["n"], **vals, **{c: v for c, v in row.items() if c != "traceback"}})
        count.advance(len(todo))
        generation["n"] += 1
        feasible = [r for r in memo.values() if violation(r, constraints) == 0]
        best = min((sense * objective_of(r) for r in feasible), default=float("nan")) * sense
        say(
            f"generation {generation['n']}: {len(todo)} new points, {len(feasible)} feasible so far, best "
            f"{label} = {best:.4g}"
        )
        return [func(x) for x in population]

    most = evaluations(search, len(bounds))
    with progress.task(f"optimise: points (at most {most})", total=most, unit="points") as count:
        res = differential_evolution(
            score,
            bounds,
            workers=mapper,
            updating="deferred",
            polish=False,
            integrality=integrality,
            popsize=int(search["popsize"]),
            maxiter=int(search["maxiter"]),
            seed=int(search["seed"]),
            tol=float(search["tol"]),
            recombination=float(search.get("recombination", 0.7)),
            init="sobol",
        )
    assert _key(values_of(res.x)) in memo  # the optimiser's own answer was evaluated too
    return Search(memo, rows, generation["n"], values_of(res.x))


def best_feasible(search: Search, constraints: dict, rank, source) -> tuple[dict, pd.DataFrame]:
    """(the feasible record of least ``rank(row)``, the table of every record); an error if none is feasible."""
    table = pd.DataFrame(search.rows)
    feasible = table[[violation(r, constraints) == 0 for r in table.to_dict(orient="records")]]
    if feasible.empty:
        raise InputError(
            "no evaluated design meets the constraints; widen the bounds or relax a limit",
            source=str(source),
            field="constraints",
        )
    ranks = [rank(r) for r in feasible.to_dict(orient="records")]
    return feasible.iloc[int(np.argmin(ranks))].to_dict(), table


def run_tasks(client, tasks: list, progress=None) -> list:
    """Results of ``[(function, args)]``: here one after the other (client None), or as Dask tasks, watched
    for workers (`mrdesign.pipeline.sweep.watch`: the workers noted, an error if none is left); a task's
    exception is raised."""
    if client is None:
        return [function(*args) for function, args in tasks]
    from .sweep import watch

    futures = [client.submit(function, *args, pure=False) for function, args in tasks]
    watch(client, futures, lambda future: None, progress)
    return [future.result() for future in futures]


def _key(values: dict) -> str:
    return json.dumps(values, sort_keys=True)


def optional_client(scheduler, n_workers):
    """(Dask client or None, cleanup) for a scheduler spec as in `mrdesign.pipeline.sweep.run_sweep`: None for
    ``"in-process"`` (`run_tasks` then runs the tasks here, one after the other), else
    `mrdesign.pipeline.sweep.connect`."""
    if scheduler == "in-process":
        return None, lambda: None
    from .sweep import connect

    return connect(scheduler, n_workers)


def optimum_design(values: dict, study) -> dict:
    """The design-file contents of the optimum: the study's base design with ``values`` set (its material and
    CAD files made absolute, so the file works from any folder), named ``<study>-optimum``."""
    from .sweep import point_design

    data = point_design(read_toml(study.design_file), values, study.design_file.parent)
    data["name"] = f"{study.name}-optimum"[:80]
    return data


def write_optimum_design(values: dict, study, out, summary: str = "") -> Path:
    """``optimum.toml``: the optimum as a design file (`optimum_design`), for ``mrdesign fem --geometry`` and
    every other command that takes a design.

    Parameters
    ----------
    values : dict
        The optimum's design-file values, ``{"section.key": value}`` (controller gains left out).
    study : Study or ChainStudy
        Gives ``name`` and the base ``design_file``.
    out : path
        Output folder.
    summary : str
        A line on what the optimum achieves, written as a comment at the top.
    """
    header = (
        f"# The optimum of study {study.name} (mrdesign optimize): {Path(study.design_file).name} with\n"
        + "".join(f"#   {k} = {v:.6g}\n" for k, v in values.items())
        + (f"# {summary}\n" if summary else "")
    )
    return write_text(Path(out) / "optimum.toml", header + toml_text(optimum_design(values, study)))


def write_optimum(result: OptimumResult, study: Study, out) -> list:
    """``optimum.json`` (values, results, margins), ``optimum.toml`` (the optimum as a design file),
    ``evaluations.parquet``, ``optimize.png`` and ``report.html``."""
    out = Path(out)
    with atomic_path(out / "evaluations.parquet") as tmp:
        result.evaluations.to_parquet(tmp, index=False, engine="pyarrow")
    data = {
        "name": study.name,
        "design": str(study.design_file),
        "objective": study.objective,
        "sense": "minimise" if study.sense > 0 else "maximise",
        "constraints": study.constraints,
        "variables": {k: list(v) for k, v in study.variables.items()},
        "optimum": result.values,
        "results": {k: v for k, v in result.row.items() if isinstance(v, (int, float, str, bool))},
        "margins": result.margins,
        "evaluations": int(len(result.evaluations)),
        "generations": result.generations,
        "seconds": result.seconds,
    }
    files = [
        out / "evaluations.parquet",
        write_json(out / "optimum.json", data),
        write_optimum_design(result.values, study, out, f"{study.objective} = {result.row[study.objective]:.6g}"),
    ]

    fig = plot_optimum(result, study)
    with atomic_path(out / "optimize.png") as tmp:
        fig.savefig(tmp, dpi=110)
    files.append(out / "optimize.png")
    from .report_study import write_study_report  # the study's page, as a run's report.html

    files.append(write_study_report(out))
    return files


def plot_optimum(result: OptimumResult, study: Study):
    """The figure of a search, in engineering units (mm, ms): the evaluated designs over the first two variables
    coloured by the objective, the best feasible objective per generation, and one panel per constraint (its
    result against the objective, the limit drawn, the allowed side shaded); the optimum starred in each."""
    from matplotlib.figure import Figure, SubFigure

    from .sweep_plots import axis

    t = result.evaluations
    ok = np.array([violation(r, study.constraints) == 0 for r in t.to_dict(orient="records")], dtype=bool)
    names = list(study.variables)
    x = names[0]
    y = names[1] if len(names) > 1 else study.objective
    (xlabel, xs), (ylabel, ys), (olabel, os) = axis(x), axis(y), axis(study.objective)
    n = len(study.constraints)
    fig = Figure(figsize=(11, 8.5 if n else 4.2), layout="constrained")
    top: Figure | SubFigure = fig
    bottom: SubFigure | None = None
    if n:
        top, bottom = fig.subfigures(2, 1, height_ratios=[1, 0.9], squeeze=False)[:, 0]
    axes = top.subplots(1, 2)
    star = {"marker": "*", "color": "red", "ms": 15, "mec": "darkred", "ls": "none", "zorder": 5}
    axes[0].scatter(t[x][~ok] * xs, t[y][~ok] * ys, s=12, c="0.75", label="infeasible")
    sc = axes[0].scatter(t[x][ok] * xs, t[y][ok] * ys, s=18, c=t[study.objective][ok] * os, label="feasible")
    optimum_y = result.values.get(y, result.row[study.objective])
    axes[0].plot([result.values[x] * xs], [optimum_y * ys], label="optimum", **star)
    top.colorbar(sc, ax=axes[0], label=olabel)
    axes[0].set(xlabel=xlabel, ylabel=ylabel, title="evaluated designs")
    axes[0].legend(fontsize=7)
    best = (
        t[ok].groupby("generation")[study.objective].max().cummax()
        if study.sense < 0
        else t[ok].groupby("generation")[study.objective].min().cummin()
    )
    axes[1].plot(best.index + 1, best.values * os, "o-")
    axes[1].set(xlabel="generation", ylabel=f"best feasible {olabel}", title="convergence")
    for ax in axes:
        ax.grid(alpha=0.3)
    if bottom is not None:  # the constraints' panels
        panels = np.atleast_1d(bottom.subplots(1, n))
        for ax, (name, limits) in zip(panels, study.constraints.items()):
            clabel, cs = axis(name)
            ax.scatter(t[study.objective][~ok] * os, t[name][~ok] * cs, s=10, c="0.75")
            ax.scatter(t[study.objective][ok] * os, t[name][ok] * cs, s=14, c="C0")
            ax.plot([result.row[study.objective] * os], [result.row[name] * cs], **star)
            low, high = ax.get_ylim()
            for side, limit in limits.items():
                ax.axhline(limit * cs, color="C3", ls="--", lw=1.2)
                ax.axhspan(*((limit * cs, high) if side == "min" else (low, limit * cs)), color="C2", alpha=0.08)
            ax.set_ylim(min(low, *(v * cs for v in limits.values())), max(high, *(v * cs for v in limits.values())))
            unit = clabel.rpartition("[")[2].rstrip("]") if clabel.endswith("]") else ""
            bounds = " and ".join(f"{'≥' if s == 'min' else '≤'} {v * cs:g} {unit}" for s, v in limits.items())
            ax.set(xlabel=olabel, ylabel=clabel, title=f"constraint: {bounds}")
            ax.title.set_fontsize(9)
            ax.grid(alpha=0.3)
        bottom.suptitle("constraints (dashed: the limit; shaded: allowed; grey: infeasible designs)", fontsize=9)
    fig.suptitle(f"{study.name}: {'maximise' if study.sense < 0 else 'minimise'} {olabel}", fontsize=10)
    return fig
