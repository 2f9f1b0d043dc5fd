"""Whole-chain optimisation: the damper's design and its controller's gains together, scored on the machine.

A chain study file (TOML, ``kind = "chain"``, see ``pipelines/washer-chain-optimize.toml``) names a base design
file and its variables, split by name: design-file keys (``"gap.height"``, ``"coil.turns"``; a list-valued key
such as ``"piston.pole_lengths"`` given one number sets every entry) and gains of one controller
(``"gains.kp"``, ``"gains.ki"`` of the ``[gains] controller`` section of a gains file). Each point is

1. the design's own results (`mrdesign.pipeline.sweep.evaluate_point`: FEM at the study's currents, steady
   force off and on, coil, envelope), checked against the ``[constraints]``; a design that violates one stops
   here (the feasibility rule ranks it by its violation alone, so the chain below is never needed for it);
2. the design chain FEM → maps → virtual tests → Bouc–Wen fit (`mrdesign.fit.chain.fitted_damper`), cached
   under a key of the design alone (piston, materials, hydraulics, driver, fit settings), so every gain setting
   of one design reuses the same fit and FEM; the `FittedDamper` a design's first points made is handed, as the
   object, to its later points and to the final comparison (no cached fit is read again);
3. the washing machine with those dampers under the controller with the point's gains, over the study's spin
   profile (`mrdesign.control.compare.run_case`), and the comparison metrics of
   `mrdesign.control.compare.metrics` per window (``resonance``, ``top_speed`` and the whole ``run``).

The objective is a weighted sum of machine metrics, each divided by its scale,

    J = sum_k w_k m_k / s_k,

with ``[objective.terms]`` giving for each term the metric (``"<window>_<metric>"``, e.g.
``resonance_tub_rel_total_peak_mm``), its weight w_k [-] and its scale s_k in the metric's unit, or
``"baseline"`` for the value of the baseline (the base design with the gains file's own gains) on the same
profile, so that J(baseline) = sum_k w_k. The search is that of `mrdesign.pipeline.optimize` (differential
evolution, one batch of Dask tasks per generation, Deb's feasibility rule). Gains may be searched in log
coordinates (``log = ["gains.kp", ...]``).

After the search the optimum's design results are computed again from nothing (FEM solved anew, no cache) and
its constraint margins taken from that independent evaluation; then the optimum and the baseline run the
machine file's own (full) spin profile and are compared on the same metrics.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError
from ..schema import OMIT, AnyTable, Choice, Custom, Number, Problems, Table, Text, check_table
from ..fit.chain import DEFAULT_AMPLITUDES_M, DEFAULT_FREQUENCIES_HZ, DEFAULT_LEVELS
from ..damper.fitted import FittedDamper
from ..io import atomic_path, read_toml, write_csv, write_json, write_text
from ..plotting import subplots
from ..quality import FIT_SECONDS_PER_TEST, MACHINE_REAL_TIME_FACTOR, check_fit_for_machine, size_warnings
from .optimize import best_feasible, evaluations, evolve, margins, optional_client, run_tasks, valid_bounds, violation

log = logging.getLogger(__name__)

FIT_TESTS = DEFAULT_LEVELS * len(DEFAULT_AMPLITUDES_M) * len(DEFAULT_FREQUENCIES_HZ)
"""Virtual tests of a point's fit (`mrdesign.fit.chain.fitted_damper`)."""
GAIN_PREFIX = "gains."
"""Variables named ``gains.<key>`` are gains of the controller; all others are design-file keys."""
WINDOWS = ("resonance", "top_speed", "run")
"""Windows of the machine metrics: the summary's two and the whole run."""


def metric_names(n_dampers: int) -> tuple:
    """The metrics `mrdesign.control.compare.metrics` gives per window, for a machine of ``n_dampers``."""
    from ..control.compare import QUANTITIES

    names = []
    for column in QUANTITIES:
        names += [f"{column[:-2]}_peak_mm", f"{column[:-2]}_rms_mm"]
    for i in range(1, n_dampers + 1):
        names += [f"case_accel_damper{i}_peak_m_s2", f"case_accel_damper{i}_rms_m_s2"]
    names += [f"{body}_total_peak_mm" for body in ("tub", "case", "tub_rel")]
    return (
        *names,
        "damper_force_peak_N",
        "command_peak_V",
        "command_mean_V",
        "damper_dissipation_J",
        "coil_energy_J",
        "walking_mm",
    )


MACHINE_KEYS = {"file": None, "spin_profile": None, "bearing": "revolute", "rtol": 1e-6, "control_rate_Hz": 1000.0}


def _kind(value):
    if value != "chain":
        raise ValueError("a chain study has kind = 'chain'")
    return value


def _names(value) -> tuple:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ValueError("must be a list of variable names")
    return tuple(value)


def _controller(value) -> str:
    from ..control.library import NAMES

    if value not in NAMES[2:]:
        raise ValueError(f"must be a controller with gains of {list(NAMES[2:])}")
    return value


def _spin_profile(value) -> dict:
    t, rpm = (value.get(k) if isinstance(value, dict) else None for k in ("t", "rpm"))
    numbers = all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in [*(t or []), *(rpm or [])]
    )
    if not (
        isinstance(t, list)
        and isinstance(rpm, list)
        and set(value) == {"t", "rpm"}
        and numbers
        and len(t) == len(rpm) >= 2
        and all(b > a for a, b in zip(t, t[1:]))
        and min(rpm) >= 0
        and t[0] == 0
    ):
        raise ValueError("must be {t = [0, ...] increasing [s], rpm = [...] >= 0 [rpm]} of equal length")
    return value


def _term(metric: str, spec, metrics) -> dict:
    """A term ``{weight, scale}`` of the objective; ``metrics``: the metric names, or None when the machine file
    could not be read to know them. Raises ValueError saying what is allowed."""
    if metrics is not None and not any(metric.startswith(w + "_") and metric[len(w) + 1 :] in metrics for w in WINDOWS):
        raise ValueError(
            f"must be '<window>_<metric>' with a window of {list(WINDOWS)} and a metric of {', '.join(metrics)}"
        )
    weight, scale = (spec.get("weight"), spec.get("scale", "baseline")) if isinstance(spec, dict) else (None, None)
    positive = [weight] + ([scale] if scale != "baseline" else [])
    if (
        not isinstance(spec, dict)
        or set(spec) - {"weight", "scale"}
        or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0 for v in positive
        )
    ):
        raise ValueError(f"must be {{weight = w > 0, scale = s > 0 or 'baseline'}}, got {spec!r}")
    return {"weight": float(spec["weight"]), "scale": scale if scale == "baseline" else float(spec["scale"])}


_GIVEN = Custom(function=lambda value: value, default=OMIT)
CHAIN_SCHEMA = {
    "name": _GIVEN,
    "kind": Custom(function=_kind),
    "design": _GIVEN,
    "variables": AnyTable(),
    "integer": Custom(function=_names, default=()),
    "log": Custom(function=_names, default=()),
    "gains": Table(
        fields={"controller": Custom(function=_controller, default="pi"), "file": Text(max_length=4096, default=OMIT)},
        default={"controller": "pi"},
    ),
    "objective": Table(fields={"terms": AnyTable()}),
    "constraints": _GIVEN,
    "evaluate": _GIVEN,
    "machine": Table(
        fields={
            "file": Text(max_length=4096, default=OMIT),
            "spin_profile": Custom(function=_spin_profile, default=OMIT),
            "bearing": Choice(options=("revolute", "composite"), default=OMIT),
            "rtol": Number(low=1e-12, high=1e-2, default=OMIT),
            "control_rate_Hz": Number("Hz", low=1.0, high=1e5, default=OMIT),
        },
        default={},
    ),
    "search": _GIVEN,
}
"""A chain study file; the parts an ordinary study has (name, design, constraints, evaluate, search) are checked
by `mrdesign.pipeline.optimize.Study.from_data`."""


@dataclass
class ChainStudy:
    """A parsed chain study (see the module docstring).

    Attributes
    ----------
    design_variables, gain_variables : dict
        ``key -> (low, high)`` in the variable's unit; gain keys without the ``gains.`` prefix.
    log : tuple
        Variables searched in log coordinates (full names).
    controller : str
        The controller whose gains are varied.
    gains_file : Path
        The gains file of the baseline and of every gain not varied.
    terms : dict
        ``metric -> {"weight": w, "scale": s or "baseline"}``.
    machine : dict
        ``file`` (machine TOML), ``spin_profile`` (``{"t": [...], "rpm": [...]}`` for the search, or None for
        the file's own), ``bearing``, ``rtol``, ``control_rate_Hz``.
    """

    path: Path
    name: str
    design_file: Path
    design_variables: dict
    gain_variables: dict
    integer: tuple
    log: tuple
    controller: str
    gains_file: Path
    terms: dict
    constraints: dict
    evaluate: dict
    machine: dict
    search: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)  # found by the checks (a size that would take hours)
    accept_poor_fit: bool = False  # score designs whose fit the quality gate refuses (mrdesign optimize --accept)

    @property
    def variables(self) -> dict:
        """Every variable by its full name (gains with the ``gains.`` prefix), design first."""
        return {**self.design_variables, **{GAIN_PREFIX + k: v for k, v in self.gain_variables.items()}}

    @classmethod
    def from_toml(cls, path) -> "ChainStudy":
        """Read and check a chain study file; every problem of the file (and of the files it names) at once, each
        naming the file and field."""
        from ..control.library import DEFAULT_GAINS, read_gains
        from ..machine.config import REFERENCE_MACHINE, MachineConfig
        from .optimize import Study

        path = Path(path)
        data = read_toml(path)
        src = str(path)
        problems = Problems(src)
        named = []  # errors of the files the study names: one that is all there is, raised as it is

        def read(reader, file, field):
            try:
                return reader(file)
            except InputError as exc:
                named.append(exc)
                problems.add(field, str(exc))
                return None

        checked = check_table(data, CHAIN_SCHEMA, problems)
        given = checked.get("variables", {})
        # the design part (design file, variables, constraints, evaluation, search) as an ordinary study reads it
        plain = {k: v for k, v in data.items() if k in ("name", "design", "constraints", "evaluate", "search")}
        plain["variables"] = {k: v for k, v in given.items() if not k.startswith(GAIN_PREFIX)}
        plain["objective"] = {"minimise": "chain_cost"}
        plain["integer"] = [k for k in checked.get("integer", ()) if k in plain["variables"]]  # checked as rounded
        gains_given = {k[len(GAIN_PREFIX) :]: v for k, v in given.items() if k.startswith(GAIN_PREFIX)}
        if "variables" in checked and (not plain["variables"] or not gains_given):
            problems.add(
                "variables",
                "needs design variables ('gap.height' = [low, high], ...) and gain variables "
                "('gains.kp' = [low, high], ...)",
            )
        study = None
        try:
            study = Study.from_data(plain, path, objectives=("chain_cost",), apply=apply_design)
        except InputError as exc:  # its "no variables" is said above, for both kinds
            problems.items += [p for p in exc.problems if p[0] != "variables" or plain["variables"]]
        # the gains of the controller, each variable a key of its section in the gains file
        spec = checked.get("gains", {"controller": "pi"})
        controller = spec.get("controller")  # None: refused above
        gains_file = (path.parent / spec["file"]).resolve() if "file" in spec else DEFAULT_GAINS
        section = None
        if not gains_file.is_file():
            problems.add("gains.file", f"file not found: {gains_file}")
        elif controller is not None:
            gains = read(read_gains, gains_file, "gains.file")
            section = None if gains is None else gains.get(controller)
            if gains is not None and section is None:
                problems.add("gains.controller", f"no [{controller}] section in {gains_file}")
        gain_variables = {}
        for key, bounds in gains_given.items():
            if not valid_bounds(bounds) or (section is not None and key not in section):
                problems.add(
                    f"variables.{GAIN_PREFIX}{key}",
                    f"must be [low, high] with low < high, for a key of [{controller}] in "
                    f"{gains_file.name} ({sorted(section or ())})",
                )
                continue
            gain_variables[key] = (float(bounds[0]), float(bounds[1]))
        integer, log = tuple(checked.get("integer", ())), tuple(checked.get("log", ()))
        for name, chosen in (("integer", integer), ("log", log)):
            if given and any(k not in given for k in chosen):
                problems.add(name, f"must name variables of {list(given)}, got {list(chosen)}")
        if any(k in given and valid_bounds(given[k]) and given[k][0] <= 0 for k in log):
            problems.add("log", "log coordinates need bounds > 0")
        # the machine: its file checked with its schema before any work, the spin profile of the search
        machine = {**MACHINE_KEYS, **checked.get("machine", {})}
        machine["file"] = str((path.parent / machine["file"]).resolve()) if machine["file"] else str(REFERENCE_MACHINE)
        config = read(MachineConfig.from_toml, machine["file"], "machine.file")
        terms: dict[str, dict | None] = {}  # None: a term refused (said in problems)
        metrics = metric_names(config.n_dampers) if config is not None else None
        for metric, term in checked.get("objective", {}).get("terms", {}).items():
            try:
                terms[metric] = _term(metric, term, metrics)
            except ValueError as exc:
                problems.add(f"objective.terms.{metric}", str(exc))
                terms[metric] = None
        if "objective" in checked and not terms:
            problems.add(
                "objective", "must be a section [objective.terms]: metric = {weight = w, scale = s or 'baseline'}"
            )
        if len(named) == len(problems.items) == 1:
            raise named[0]
        problems.raise_if_any()
        assert study is not None  # a study that could not be read has its problems raised above
        profile = machine["spin_profile"]
        duration = profile["t"][-1] if profile else float(config.spin_profile.t[-1])
        per_point = FIT_TESTS * FIT_SECONDS_PER_TEST + duration / MACHINE_REAL_TIME_FACTOR
        variables = {**study.variables, **{GAIN_PREFIX + k: v for k, v in gain_variables.items()}}
        seconds = evaluations(study.search, len(variables)) * per_point
        warnings = size_warnings(seconds, f"chain study {path}")  # the design results of a point are cheaper
        return cls(
            path,
            study.name,
            study.design_file,
            study.variables,
            gain_variables,
            integer,
            log,
            controller,
            gains_file,
            terms,
            study.constraints,
            study.evaluate,
            machine,
            study.search,
            warnings,
        )

    def split(self, values: dict) -> tuple[dict, dict]:
        """({design key: value}, {gain key: value}) of a point's values by full name."""
        design = {k: v for k, v in values.items() if not k.startswith(GAIN_PREFIX)}
        gains = {k[len(GAIN_PREFIX) :]: v for k, v in values.items() if k.startswith(GAIN_PREFIX)}
        return design, gains


def apply_design(base: dict, values: dict, base_dir: Path) -> dict:
    """The design-file contents of a point (`mrdesign.pipeline.sweep.point_design`)."""
    from .sweep import point_design

    return point_design(base, values, base_dir)


def gains_section(gains_file, controller: str, values: dict) -> dict:
    """The controller's section of ``gains_file`` with ``values`` set (plain numbers)."""
    section = dict(read_toml(gains_file)[controller])
    section.update({k: float(v) for k, v in values.items()})
    return section


def term_scales(terms: dict, baseline: dict) -> dict:
    """The scale s_k of every term: its number, or the baseline row's value where it says ``"baseline"``."""
    return {m: (baseline[m] if spec["scale"] == "baseline" else spec["scale"]) for m, spec in terms.items()}


def objective_value(row: dict, terms: dict, scales: dict) -> float:
    """J = sum_k w_k m_k / s_k [-] of a row of machine metrics; ``scales`` gives s_k for every term."""
    return float(sum(spec["weight"] * row[metric] / scales[metric] for metric, spec in terms.items()))


def machine_config(machine: dict, full_profile: bool = False):
    """The `mrdesign.machine.config.MachineConfig` of a study's ``machine`` settings (`ChainStudy.machine`): its
    file with the search's spin profile, or the file's own (full) profile with ``full_profile``."""
    from ..machine.config import MachineConfig
    from .sweep import point_design

    base = read_toml(machine["file"])
    profile = None if full_profile else machine["spin_profile"]
    values = {} if profile is None else {"spin_profile.t": list(profile["t"]), "spin_profile.rpm": list(profile["rpm"])}
    return MachineConfig(point_design(base, values, Path(machine["file"]).parent), source=str(machine["file"]))


def machine_metrics(damper, controller: str, gains: dict, settings: dict) -> dict:
    """Machine metrics of one fitted damper and one gains section: ``<window>_<metric>`` for the windows of
    `WINDOWS` and the metrics of `mrdesign.control.compare.metrics` (``tub_rel_total_peak_mm``,
    ``damper_force_peak_N``, ``walking_mm``, ``coil_energy_J``, ...), over ``settings["machine"]`` (the study's
    spin profile unless ``settings["full_profile"]``); the coil energy with the damper's own driver and coil.
    The machine is ``settings["machine_configs"]["search"]`` (or ``["full"]``) when the caller built it once
    (`machine_config`), else it is read here."""
    from ..control.compare import Case, electrics_of, metrics, run_case

    mc = settings["machine"]
    full = bool(settings.get("full_profile"))
    machine = settings.get("machine_configs", {}).get("full" if full else "search") or machine_config(mc, full)
    case = Case(
        controller,
        machine=machine,
        damper=damper,
        gains={controller: gains},
        bearing=mc["bearing"],
        rtol=float(mc["rtol"]),
        control_rate_Hz=float(mc["control_rate_Hz"]),
    )
    table, summary = run_case(case)
    summary = {**summary, "windows": {**summary["windows"], "run": {"t_start_s": 0.0, "t_end_s": None}}}
    driver, resistance, _ = electrics_of(case.fitted)
    table_m = metrics({"case": (table, summary)}, driver, resistance)
    row = {f"{r.window}_{r.metric}": float(r.value) for r in table_m.itertuples()}
    row["duration_s"] = float(table["t_s"].iloc[-1])
    if settings.get("keep_history"):
        row["history"] = table[
            [
                "t_s",
                "drum_speed_rpm",
                "tub_rel_lateral_m",
                "tub_rel_vertical_m",
                "tub_rel_horizontal_m",
                "case_walk_m",
                *[c for c in table.columns if c.endswith("_voltage_V")],
            ]
        ]
    return row


def chain_point(design: dict, gains: dict, settings: dict, label: str = "chain point", damper=None) -> dict:
    """One point of the chain: the design's results, and if it meets the constraints its machine metrics.

    Parameters
    ----------
    design : dict
        Design-file contents (`apply_design`).
    gains : dict
        The controller's gains section (`gains_section`).
    settings : dict
        ``evaluate`` (as `mrdesign.pipeline.sweep.evaluate_point`), ``constraints``, ``controller``,
        ``machine`` (`ChainStudy.machine`), ``cache_dir`` (FEM and fits, shared by all points), optionally
        ``machine_configs`` (`machine_metrics`).
    label : str
        Names the point in messages.
    damper : FittedDamper, optional
        This design's fitted damper, when an earlier point made it (`chain_optimise` passes it on): used as it
        is, neither fitted nor read from the cache again.

    Returns
    -------
    dict: the design results (``force_on_N``, ``outer_radius_m``, ...), ``machine_run`` (whether the machine
    ran), ``fit_from_cache`` (the fit was not made at this point: read from the cache or passed in), the machine
    metrics ``<window>_<metric>`` when it ran, ``damper_file`` (the cached parameter file) and ``damper`` (the
    `FittedDamper` object, for the caller to pass on; not a result), ``status``, ``error``, ``seconds``,
    ``cpu_seconds`` (the whole point) [s].
    """
    import traceback

    from ..fit.chain import fitted_damper
    from .sweep import evaluate_point, point_damper_design

    start, cpu = time.perf_counter(), time.process_time()
    file = None
    row = evaluate_point(design, settings["evaluate"], label, cache_dir=settings["cache_dir"])
    row["machine_run"], row["fit_from_cache"] = False, False
    if row["status"] == "ok" and violation(row, settings["constraints"]) == 0:
        try:
            said: list[str] = []
            passed = damper is not None
            if not passed:
                damper = fitted_damper(point_damper_design(design, label), settings["cache_dir"], progress=said.append)
            # a fit too poor to describe the damper is not scored on the machine unless accepted (mrdesign.quality)
            check_fit_for_machine(
                damper, accept=settings.get("accept_poor_fit", False), field="fit", how="mrdesign optimize --accept"
            )
            row["fit_from_cache"] = passed or any("from the cache" in m for m in said)
            row["damper_file"] = str(damper.file)  # the cached parameter file, for the record
            row["damper"] = damper
            row.update(machine_metrics(damper, settings["controller"], gains, settings))
            row["machine_run"] = True
        except Exception as exc:  # a failing point records why (its temporary file named by its label), and goes on
            message = str(exc).replace(str(file), label) if file else str(exc)
            row.update(
                status="error", error=f"{type(exc).__name__}: {message}", traceback=traceback.format_exc(limit=3)
            )
    row["seconds"] = time.perf_counter() - start
    row["cpu_seconds"] = time.process_time() - cpu
    return row


@dataclass
class ChainResult:
    """The optimum of a chain study, its independent re-check, the baseline, and every evaluated point."""

    values: dict
    row: dict
    objective: float
    terms: dict
    scales: dict
    baseline: dict
    recheck: dict
    margins: dict
    margins_search: dict
    evaluations: pd.DataFrame
    generations: int
    seconds: float
    cpu_seconds: float
    comparison: pd.DataFrame | None = None
    histories: dict = field(default_factory=dict)


def chain_optimise(
    study: ChainStudy, out, scheduler=None, n_workers=None, evaluator=None, recheck=None, compare=True, progress=None
) -> ChainResult:
    """Optimise the design and gains of ``study`` together; see the module docstring.

    Parameters
    ----------
    study : ChainStudy
    out : path
        Output folder; ``cache/`` there holds the FEM tables and fitted dampers of every design.
    scheduler, n_workers
        As `mrdesign.pipeline.optimize.optimise`.
    evaluator : callable, optional
        ``evaluator(design_dict, gains_section, settings, label) -> row``; default `chain_point`.
    recheck : callable, optional
        ``recheck(design_dict, evaluate, label) -> row`` of the optimum's design results for its margins,
        computed again from nothing; default `mrdesign.pipeline.sweep.evaluate_point` without a cache.
    compare : bool
        Run the optimum and the baseline on the machine file's full spin profile and compare them.
    progress : callable, optional
        Called with one-line messages; the same messages go to the logger ``mrdesign.pipeline.chain`` at level
        INFO (those of the search to ``mrdesign.pipeline.optimize``).
    """
    from .sweep import evaluate_point

    start = time.perf_counter()

    def say(message):  # every message is logged; the caller's callback sees it too
        log.info(message)
        if progress is not None:
            progress(message)

    evaluator = evaluator or chain_point
    recheck = recheck or evaluate_point
    out = Path(out)
    base = read_toml(study.design_file)
    names = list(study.variables)
    settings = {
        "evaluate": study.evaluate,
        "constraints": study.constraints,
        "controller": study.controller,
        "machine": study.machine,
        "cache_dir": str((out / "cache").resolve()),
        "accept_poor_fit": study.accept_poor_fit,
        "machine_configs": {"search": machine_config(study.machine)},  # read once, shipped with every point
    }
    fits: dict[str, FittedDamper] = {}  # design -> its FittedDamper, made (or read from the cache) by its first point

    def design_of(values):
        design = apply_design(base, study.split(values)[0], study.design_file.parent)
        return design, json.dumps(design, sort_keys=True)

    def keep_fit(values, row):
        """The row without its damper object (rows are tables); the object kept for the design's later points."""
        damper = row.pop("damper", None)
        if damper is not None:
            fits.setdefault(design_of(values)[1], damper)
        return row

    def values_of(x):
        vals = {}
        for k, v in zip(names, x):
            v = math.exp(v) if k in study.log else v
            vals[k] = int(round(v)) if k in study.integer else float(v)
        return vals

    def task(values, label):
        design, key = design_of(values)
        args = (design, gains_section(study.gains_file, study.controller, study.split(values)[1]), settings, label)
        return evaluator, args + ((fits[key],) if key in fits else ())  # the fit passed on, not read again

    client, cleanup = optional_client(scheduler, n_workers)
    try:
        base_gains = {k: float(read_toml(study.gains_file)[study.controller][k]) for k in study.gain_variables}
        base_values = {
            **{k: _base_value(base, k) for k in study.design_variables},
            **{GAIN_PREFIX + k: v for k, v in base_gains.items()},
        }
        say(f"baseline: {study.design_file.name} with the gains of {study.gains_file.name} [{study.controller}]")
        baseline = keep_fit(base_values, run_tasks(client, [task(base_values, "baseline")])[0])
        if baseline["status"] != "ok" or not baseline["machine_run"]:
            why = baseline.get("error") or margins(baseline, study.constraints)
            raise InputError(
                f"the baseline does not evaluate or violates the constraints ({why})",
                source=str(study.path),
                field="design",
            )
        scales = term_scales(study.terms, baseline)
        if not all(np.isfinite(s) and s > 0 for s in scales.values()):
            raise InputError(
                f"a baseline scale is not > 0: {scales}; give a number instead",
                source=str(study.path),
                field="objective.terms",
            )

        def run_batch(todo):
            labels = ["chain point (" + ", ".join(f"{n} = {v:.6g}" for n, v in vals.items()) + ")" for vals in todo]
            rows = run_tasks(client, [task(vals, label) for vals, label in zip(todo, labels)])
            rows = [keep_fit(vals, r) for vals, r in zip(todo, rows)]
            for r in rows:
                if r.get("machine_run"):
                    r["chain_cost"] = objective_value(r, study.terms, scales)
            return rows

        bounds = [
            tuple(math.log(b) for b in study.variables[k]) if k in study.log else study.variables[k] for k in names
        ]
        search = evolve(
            bounds,
            [k in study.integer for k in names],
            values_of,
            run_batch,
            lambda row: row["chain_cost"],
            1,
            study.constraints,
            study.search,
            "J",
            progress,
        )
        best, table = best_feasible(search, study.constraints, lambda row: row["chain_cost"], study.path)
        values = {k: best[k] for k in names}
        design_values, gain_values = study.split(values)
        optimum_design = apply_design(base, design_values, study.design_file.parent)
        say("optimum: design results computed again without the cache, for the margins")
        fresh = recheck(optimum_design, study.evaluate, "optimum (re-check)")
        comparison, histories = None, {}
        if compare:
            say("the optimum and the baseline on the full spin profile")
            full = {
                **settings,
                "full_profile": True,
                "keep_history": True,
                "machine_configs": {"full": machine_config(study.machine, full_profile=True)},
            }
            dampers = [fits.get(design_of(v)[1]) for v in (base_values, values)]  # the objects the search made
            dampers = [d or FittedDamper.from_toml(r["damper_file"]) for d, r in zip(dampers, (baseline, best))]
            gains = [gains_section(study.gains_file, study.controller, g) for g in ({}, gain_values)]
            tasks = [(machine_metrics, (d, study.controller, g, full)) for d, g in zip(dampers, gains)]
            runs = dict(zip(("baseline", "optimum"), run_tasks(client, tasks)))
            histories = {k: r.pop("history") for k, r in runs.items()}
            comparison = comparison_table(runs, study, scales)
    finally:
        cleanup()
    rows = [baseline, *search.memo.values()]
    return ChainResult(
        values=values,
        row=best,
        objective=float(best["chain_cost"]),
        terms={m: best[m] for m in study.terms},
        scales=scales,
        baseline=baseline,
        recheck=fresh,
        margins=margins(fresh, study.constraints) if fresh.get("status") == "ok" else {},
        margins_search=margins(best, study.constraints),
        evaluations=table,
        generations=search.generations,
        seconds=time.perf_counter() - start,
        cpu_seconds=float(sum(r.get("cpu_seconds", 0.0) for r in rows)),
        comparison=comparison,
        histories=histories,
    )


def _base_value(base: dict, key: str):
    section, _, name = key.partition(".")
    value = base.get(section, {}).get(name)
    if isinstance(value, list):  # one number for all entries: the base value when they are equal
        if len(set(value)) != 1:
            raise InputError(
                f"the base design's entries differ ({value}); one variable sets all of them", field=f"variables.{key}"
            )
        value = value[0]
    return value


COMPARED = (
    "resonance_tub_rel_total_peak_mm",
    "resonance_tub_total_peak_mm",
    "resonance_case_accel_damper1_rms_m_s2",
    "top_speed_damper_force_peak_N",
    "top_speed_case_accel_damper1_rms_m_s2",
    "top_speed_walking_mm",
    "top_speed_tub_rel_total_peak_mm",
    "run_coil_energy_J",
    "run_damper_force_peak_N",
    "run_walking_mm",
)


def comparison_table(runs: dict, study: ChainStudy, scales: dict) -> pd.DataFrame:
    """Baseline and optimum on the full profile: one row per metric (the objective's terms first), the change,
    and J on the full profile with the search's scales."""
    metrics_ = list(dict.fromkeys([*study.terms, *COMPARED]))
    rows = []
    for m in metrics_:
        b, o = runs["baseline"].get(m, np.nan), runs["optimum"].get(m, np.nan)
        rows.append(
            {
                "metric": m,
                "baseline": b,
                "optimum": o,
                "change_pct": 100 * (o / b - 1) if np.isfinite(b) and b != 0 else np.nan,
                "in_objective": m in study.terms,
                "weight": study.terms.get(m, {}).get("weight", np.nan),
            }
        )
    full = term_scales(study.terms, runs["baseline"])
    for label, s in (
        ("J, scales of the search (reduced profile)", scales),
        ("J, scales of the baseline on the full profile", full),
    ):
        b, o = objective_value(runs["baseline"], study.terms, s), objective_value(runs["optimum"], study.terms, s)
        rows.append(
            {
                "metric": label,
                "baseline": b,
                "optimum": o,
                "change_pct": 100 * (o / b - 1),
                "in_objective": False,
                "weight": np.nan,
            }
        )
    return pd.DataFrame(rows)


def write_chain_optimum(result: ChainResult, study: ChainStudy, out) -> list:
    """``optimum.json``, ``evaluations.parquet``, ``comparison.csv``/``.md`` and ``chain-optimize.png``."""
    out = Path(out)
    table = result.evaluations.drop(columns=[c for c in ("traceback",) if c in result.evaluations])
    with atomic_path(out / "evaluations.parquet") as tmp:
        table.to_parquet(tmp, index=False, engine="pyarrow")

    def plain(d):
        return {
            k: portable(v.item() if isinstance(v, np.generic) else v)
            for k, v in d.items()
            if isinstance(v, (int, float, str, bool, np.generic))
        }

    fits = table[table["machine_run"]]
    data = {
        "name": study.name,
        "design": portable(study.design_file),
        "controller": study.controller,
        "gains_file": portable(study.gains_file),
        "variables": {k: list(v) for k, v in study.variables.items()},
        "log": list(study.log),
        "integer": list(study.integer),
        "objective": {"J": "sum of weight * metric / scale", "terms": study.terms, "scales": result.scales},
        "constraints": study.constraints,
        "machine": {**study.machine, "file": portable(study.machine["file"])},
        "search": study.search,
        "optimum": result.values,
        "J_optimum": result.objective,
        "terms_optimum": result.terms,
        "J_baseline": objective_value(result.baseline, study.terms, result.scales),
        "margins": result.margins,
        "margins_recheck_minus_search": {k: result.margins[k] - result.margins_search[k] for k in result.margins},
        "margins_search": result.margins_search,
        "results": plain(result.row),
        "recheck": plain(result.recheck),
        "baseline": plain(result.baseline),
        "evaluations": int(len(table)),
        "designs_fitted": int(fits["damper_file"].nunique()) if "damper_file" in fits else 0,
        "machine_runs": int(len(fits)),
        "fits_from_cache": int(fits["fit_from_cache"].sum()) if "fit_from_cache" in fits else 0,
        "generations": result.generations,
        "seconds": result.seconds,
        "cpu_seconds_points": result.cpu_seconds,
    }
    files = [out / "evaluations.parquet", write_json(out / "optimum.json", data)]
    if result.comparison is not None:
        files.append(write_csv(out / "comparison.csv", result.comparison))
        files.append(write_text(out / "comparison.md", comparison_markdown(result.comparison)))
        files.append(plot_comparison(result, study, out / "chain-optimize.png"))
    return files


def portable(value):
    """A path under the working folder as a path relative to it (results name no machine's folders); any other
    value as it is."""
    if isinstance(value, (str, Path)) and Path(value).is_absolute():
        try:
            return Path(value).resolve().relative_to(Path.cwd().resolve()).as_posix()
        except ValueError:
            return str(value)
    return value


def comparison_markdown(table: pd.DataFrame) -> str:
    """The full-profile comparison as a Markdown table."""
    lines = [
        "| metric | hand-sized washer, shipped gains | optimum | change | weight in J |",
        "| --- | --- | --- | --- | --- |",
    ]
    for r in table.itertuples():
        change = f"{r.change_pct:+.0f} %" if np.isfinite(r.change_pct) else ""
        weight = f"{r.weight:g}" if np.isfinite(r.weight) else ""
        lines.append(f"| {r.metric} | {r.baseline:.4g} | {r.optimum:.4g} | {change} | {weight} |")
    return "\n".join(lines) + "\n"


def plot_comparison(result: ChainResult, study: ChainStudy, path) -> Path:
    """Tub excursion, walking and command over the full profile, the objective's terms, and J per generation."""
    fig, axes = subplots(2, 2, figsize=(12, 7.5))
    for name, color in (("baseline", "0.45"), ("optimum", "C3")):
        h = result.histories.get(name)
        if h is None:
            continue
        rel = 1e3 * np.sqrt(sum(h[f"tub_rel_{d}_m"] ** 2 for d in ("lateral", "vertical", "horizontal")))
        axes[0, 0].plot(h["t_s"], rel, color=color, lw=0.5, label=name)
        axes[0, 1].plot(h["t_s"], 1e3 * h["case_walk_m"], color=color, label=name)
        volts = h.filter(regex=r"_voltage_V$").mean(axis=1)
        axes[1, 0].plot(h["t_s"], volts, color=color, lw=0.5, label=name)
    axes[0, 0].set(xlabel="t [s]", ylabel="|tub displacement relative to the case| [mm]")
    axes[0, 1].set(xlabel="t [s]", ylabel="walking [mm]")
    axes[1, 0].set(xlabel="t [s]", ylabel="mean damper command [V]")
    c = result.comparison
    if c is not None:
        terms = c[c["in_objective"]]
        x = np.arange(len(terms))
        axes[1, 1].bar(x - 0.2, terms["baseline"] / terms["baseline"], 0.4, color="0.6", label="baseline")
        axes[1, 1].bar(x + 0.2, terms["optimum"] / terms["baseline"], 0.4, color="C3", label="optimum")
        axes[1, 1].set_xticks(x, [m.replace("_", " ") for m in terms["metric"]], rotation=20, ha="right", fontsize=7)
        axes[1, 1].set(ylabel="full profile, relative to the baseline")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{study.name}: optimum against the hand-sized design (full spin profile)", fontsize=10)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return Path(path)


__all__ = [
    "ChainResult",
    "ChainStudy",
    "apply_design",
    "chain_optimise",
    "chain_point",
    "comparison_table",
    "gains_section",
    "machine_metrics",
    "objective_value",
    "term_scales",
    "write_chain_optimum",
]
