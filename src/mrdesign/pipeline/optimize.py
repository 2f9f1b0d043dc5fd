"""Optimal damper design on the sweep machinery: piston and coil dimensions that meet a force target at full
current and an off-state limit inside an envelope, maximising dynamic range (or minimising coil power, ...).

A study file (TOML, see ``pipelines/washer-optimize.toml``) names the base design, the design-file keys to vary
with their bounds (``"gap.height" = [0.6e-3, 1.2e-3]``; ``integer = ["coil.turns"]`` for whole numbers), the
objective (``maximise = "dynamic_range"`` or ``minimise = "coil_power_on_W"``, any result of
:func:`mrdesign.pipeline.sweep.evaluate_point`) and constraints on those results (``force_on_N = {min = 150}``,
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

import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError
from ..io import atomic_path, read_toml, write_json
from ..plotting import subplots
from ..quality import FEM_SECONDS_PER_CURRENT, size_warnings
from ..schema import AnyTable, Custom, Number, Problems, Slug, Table, Text, check_table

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
        it alone by ``apply(base, values, folder)`` (default :func:`~mrdesign.pipeline.sweep.point_design`). The
        objective and the constraints must name results of :func:`~mrdesign.pipeline.sweep.evaluate_point`
        (:data:`~mrdesign.pipeline.sweep.RESULTS`; the objective one of ``objectives`` when given)."""
        from ..damper.design import DamperDesign
        from .run import _design_file, _grid, _named_file, _safe_stem

        src = str(path)
        problems = Problems(src)
        spec = {
            "name": Slug(default=_safe_stem(path)),
            "design": Table(fields={"geometry": Text()}),
            "variables": AnyTable(),
            "integer": Custom(function=_names, default=()),
            "objective": AnyTable(),
            "constraints": AnyTable(default={}),
            "evaluate": Table(
                fields={
                    "currents_A": Custom(function=lambda v: _grid(v, src, "evaluate.currents_A"), default=None),
                    "reference_velocity_m_s": Number("m/s", low=0, high=10, low_open=True, default=0.1),
                    "map_velocities_m_s": Custom(
                        function=lambda v: _grid(v, src, "evaluate.map_velocities_m_s"), default=None
                    ),
                },
                default={},
            ),
            "search": Table(fields=SEARCH_SCHEMA, default={}),
        }
        checked = check_table(data, spec, problems)
        design_file = None
        if "geometry" in checked.get("design", {}):
            try:
                design_file = _design_file(checked["design"]["geometry"], path)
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
        design = _named_file(DamperDesign.from_toml, design_file, "design.geometry", problems) if design_file else None
        if design is not None:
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
    alone (``apply(base, {key: value}, folder)``, default :func:`~mrdesign.pipeline.sweep.point_design`) and
    checked as a design file, all fail (an unknown key, a range beyond the schema's); they are whole numbers for
    an integer variable or a key the base file gives as one (``coil.turns``). A range that is partly infeasible
    is the search's to explore."""
    from .sweep import _design_problem, point_design

    apply = apply or point_design
    for key, (low, high) in variables.items():
        section, _, name = key.partition(".")
        whole = key in integer or isinstance(base.get(section, {}).get(name), int)
        values = [int(round(v)) if whole else v for v in (low, (low + high) / 2, high)]
        found = [_design_problem(apply(base, {key: v}, folder)) for v in values]
        if all(found):
            problems.add(f"variables.{key}", f"no value of [{low:g}, {high:g}] fits the design: {found[1]}")


def evaluations(search: dict, n_variables: int) -> int:
    """Most points a search evaluates [-]: SciPy's population (popsize x variables) per generation, the first
    included."""
    return (int(search["maxiter"]) + 1) * int(search["popsize"]) * n_variables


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
        As :func:`mrdesign.pipeline.sweep.run_sweep`: None for a local cluster, ``"in-process"``, an address or a Client.
    n_workers : int, optional
        Workers of the local cluster.
    evaluator : callable, optional
        ``evaluator(design_dict, evaluate, label) -> row``; default :func:`mrdesign.pipeline.sweep.evaluate_point`
        (a test may pass a surrogate with a known optimum).
    progress : callable, optional
        Called with one line per generation.
        The same messages go to the logger ``mrdesign.pipeline.optimize`` at level INFO.
    """
    from .sweep import evaluate_point, point_design

    start = time.perf_counter()
    evaluator = evaluator or evaluate_point
    base = read_toml(study.design_file)
    names = list(study.variables)

    def values_of(x):
        return {k: (int(round(v)) if k in study.integer else float(v)) for k, v in zip(names, x)}

    client, cleanup = _client(scheduler, n_workers)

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
        return run_tasks(client, tasks)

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
    """What :func:`evolve` evaluated: {point key: row}, one record per new point, generations, SciPy's answer."""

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
        As :attr:`Study.constraints`, checked on the rows by :func:`violation`.
    search : dict
        ``popsize``, ``maxiter``, ``seed``, ``tol`` and ``recombination`` (the crossover probability) of SciPy's
        ``differential_evolution``.
    label : str
        Name of the objective in the progress lines.
    progress : callable, optional
        Called with one line per generation.
    """
    from scipy.optimize import differential_evolution

    def say(message):  # every message is logged; the caller's callback sees it too
        log.info(message)
        if progress is not None:
            progress(message)

    scale = {"value": None}
    memo, rows, generation = {}, [], {"n": 0}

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
        generation["n"] += 1
        feasible = [r for r in memo.values() if violation(r, constraints) == 0]
        best = min((sense * objective_of(r) for r in feasible), default=float("nan")) * sense
        say(
            f"generation {generation['n']}: {len(todo)} new points, {len(feasible)} feasible so far, best "
            f"{label} = {best:.4g}"
        )
        return [func(x) for x in population]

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


def run_tasks(client, tasks: list) -> list:
    """Results of ``[(function, args)]``: here one after the other (client None), or as Dask tasks."""
    if client is None:
        return [function(*args) for function, args in tasks]
    return client.gather([client.submit(function, *args, pure=False) for function, args in tasks])


def _key(values: dict) -> str:
    return json.dumps(values, sort_keys=True)


def _client(scheduler, n_workers):
    """(client or None, cleanup) for a scheduler spec as in :func:`mrdesign.pipeline.sweep.run_sweep`."""
    if scheduler == "in-process":
        return None, lambda: None
    from .sweep import connect

    return connect(scheduler, n_workers)


def write_optimum(result: OptimumResult, study: Study, out) -> list:
    """``optimum.json`` (values, results, margins), ``evaluations.parquet`` and ``optimize.png``."""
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
    files = [out / "evaluations.parquet", write_json(out / "optimum.json", data)]

    t = result.evaluations
    ok = np.array([violation(r, study.constraints) == 0 for r in t.to_dict(orient="records")])
    names = list(study.variables)
    fig, axes = subplots(1, 2, figsize=(10, 4))
    x = names[0]
    y = names[1] if len(names) > 1 else study.objective
    axes[0].scatter(t[x][~ok], t[y][~ok], s=12, c="0.7", label="infeasible")
    sc = axes[0].scatter(t[x][ok], t[y][ok], s=16, c=t[study.objective][ok], label="feasible")
    axes[0].plot([result.values[x]], [result.values.get(y, result.row[study.objective])], "r*", ms=14, label="optimum")
    fig.colorbar(sc, ax=axes[0], label=study.objective)
    axes[0].set(xlabel=x, ylabel=y)
    axes[0].legend(fontsize=7)
    best = (
        t[ok].groupby("generation")[study.objective].agg("max" if study.sense < 0 else "min").cummax()
        if study.sense < 0
        else t[ok].groupby("generation")[study.objective].min().cummin()
    )
    axes[1].plot(best.index + 1, best.values, "o-")
    axes[1].set(xlabel="generation", ylabel=f"best feasible {study.objective}")
    for ax in axes:
        ax.grid(alpha=0.3)
    with atomic_path(out / "optimize.png") as tmp:
        fig.savefig(tmp, dpi=110)
    files.append(out / "optimize.png")
    return files
