"""Parameter studies of a damper design on dask.distributed: one tidy table of every point.

A design sweep file (TOML, see ``pipelines/washer-gap-turns.toml``) names a base design file, the design-file keys
to vary (``"gap.height" = [...]``, ``"coil.turns" = [...]``; every combination, or paired with ``combine =
"zip"``) and what to evaluate at each point: the FEM at the currents given, the steady force at a reference
velocity off and at full current, the dynamic range, the coil's resistance, inductance and L/R, and
optionally the full force–velocity map. A machine sweep (``kind = "machine"``, see
``pipelines/unbalance-sweep.toml``) varies ``controller`` and machine-file keys (``"unbalance.mass"``, ...) and runs
the machine at each point (`evaluate_machine_point`).

Each point is a pure function of its inputs (`evaluate_point`), so the points run as tasks on a Dask
cluster: a ``LocalCluster`` of processes (one per core) by default, or any scheduler by its address. A point
that fails records its error and the sweep goes on. Every finished point is written at once to
``<out>/points/<key>.json`` (its key a hash of the design file's and materials' contents, the point's values,
the evaluation settings and the version) with a checksum of its content, so a killed sweep resumes from the
points it had, and a point file edited or damaged since is reported and computed again, never used
(`read_point`). One sweep at a time writes into an output folder (a lock).
"""

from __future__ import annotations

import itertools
import json
import logging
import os
import time
import traceback
import warnings
import weakref
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import __version__, cache
from ..errors import InputError
from ..integrity import json_sha256, output_lock
from ..io import atomic_path, json_ready, output_set, read_toml, write_json
from ..progress import as_progress
from ..quality import FEM_SECONDS_PER_CURRENT, MACHINE_REAL_TIME_FACTOR, size_warnings
from ..schema import AnyTable, Choice, Number, Problems, Slug, Table, Text, check_table
from .inputs import evaluate_fields, file_field, named_file, resolve_design_file, safe_stem

log = logging.getLogger(__name__)

_EVALUATE = {"currents_A": None, "reference_velocity_m_s": 0.1, "map_velocities_m_s": None}
MAX_POINTS = 100000
"""Largest number of points of a sweep grid."""


def _machine_fields(sweep_path: Path) -> dict:
    """The ``[machine]`` table of a machine sweep: files relative to the sweep file, run settings."""
    return {
        "file": file_field(sweep_path, default=None),
        "damper": file_field(sweep_path, default=None),
        "duration_s": Number("s", low=0, high=3600, low_open=True, default=None),
        "bearing": Choice(options=("revolute", "composite"), default="revolute"),
        "rtol": Number("-", low=1e-12, high=1e-2, default=1e-7),
    }


@dataclass
class Sweep:
    """A parsed sweep file.

    Attributes
    ----------
    path : Path
    name : str
    design_file : Path
        The base design file.
    parameters : dict
        Design-file key (``section.key``) -> list of values.
    combine : str
        ``grid`` (every combination) or ``zip`` (the i-th value of each).
    evaluate : dict
        ``currents_A`` (FEM currents, default 0 and the driver's largest), ``reference_velocity_m_s``,
        ``map_velocities_m_s`` (optional: a force–velocity map at every current per point).
    """

    path: Path
    name: str
    design_file: Path | None
    parameters: dict
    combine: str = "grid"
    evaluate: dict = field(default_factory=dict)
    kind: str = "design"
    machine: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)

    @classmethod
    def from_toml(cls, path) -> "Sweep":
        """Read and check a sweep file, the files it names and every value of every parameter (each applied to
        the base file and checked with that file's schema) before any point runs; every problem is reported at
        once, naming the file and field. File names among the values are relative to the sweep file."""
        path = Path(path)
        data = read_toml(path)
        src = str(path)
        problems = Problems(src)
        kind = data.get("kind", "design")
        spec = {
            "name": Slug(default=safe_stem(path)),
            "kind": Choice(options=("design", "machine"), default="design"),
            "parameters": AnyTable(),
            "combine": Choice(options=("grid", "zip"), default="grid"),
        }
        if kind == "machine":
            spec["machine"] = Table(fields=_machine_fields(path), default={})
        else:
            spec["design"] = Table(fields={"geometry": Text()})
            spec["evaluate"] = Table(fields=evaluate_fields(src), default={})
        checked = check_table(data, spec, problems)
        params = checked.get("parameters")
        if params is not None and not params:
            problems.add(
                "parameters", 'needs a section [parameters] of keys to vary, e.g. "gap.height" = [0.7e-3, 0.9e-3]'
            )
        params = {key: _resolve_files(key, values, path.parent) for key, values in (params or {}).items()}
        for key, values in params.items():
            if not isinstance(values, list) or not values:
                problems.add(f"parameters.{key}", f"must be a non-empty list of values, got {values!r}")
        lists = [v for v in params.values() if isinstance(v, list) and v]
        combine = checked.get("combine", "grid")
        if combine == "zip" and len({len(v) for v in lists}) > 1:
            problems.add("combine", "with combine = 'zip' every parameter needs as many values")
        elif combine == "grid" and lists and np.prod([float(len(v)) for v in lists]) > MAX_POINTS:
            problems.add(
                "parameters",
                f"the grid has {np.prod([float(len(v)) for v in lists]):.3g} points; at most "
                f"{MAX_POINTS} (use combine = 'zip' or fewer values)",
            )
        if kind == "machine":
            return cls._machine_sweep(path, checked, params, problems)
        design_file = None
        if "geometry" in checked.get("design", {}):
            try:
                design_file = resolve_design_file(checked["design"]["geometry"], path)
            except InputError as exc:
                problems.extend(exc)
        if design_file is None:
            problems.raise_if_any()
        assert design_file is not None  # else [design] had problems, raised above
        from ..damper.design import DamperDesign

        base = read_toml(design_file)
        dd = named_file(DamperDesign.from_toml, design_file, "design.geometry", problems)
        if dd is None:
            problems.raise_if_any()
        for key in params:
            section, _, name = key.partition(".")
            if not name or not isinstance(base.get(section, {}), dict):
                problems.add(f"parameters.{key}", "must be 'section.key' of the design file, e.g. 'gap.height'")
        usable = _checkable(params, problems)
        if usable:
            _check_values(
                usable,
                cls(path, "", design_file, usable, combine).points(),
                lambda values: design_problem(point_design(base, values, design_file.parent, path.parent)),
                problems,
            )
        ev = {**_EVALUATE, **checked.get("evaluate", {})}
        i_max = dd.driver.current_max_A
        if ev["currents_A"] is None:
            ev["currents_A"] = [0.0, float(i_max)]
        if min(ev["currents_A"]) < 0 or len(ev["currents_A"]) < 2 or max(ev["currents_A"]) > i_max + 1e-9:
            problems.add(
                "evaluate.currents_A",
                f"needs at least two currents in [0, {i_max:g}] A (the lowest is the "
                f"off state, the highest full current), got {ev['currents_A']!r}",
            )
        problems.raise_if_any()
        sweep = cls(path, checked["name"], design_file, dict(params), combine, ev)
        seconds = len(sweep.points()) * len(ev["currents_A"]) * FEM_SECONDS_PER_CURRENT
        sweep.warnings = size_warnings(seconds, f"sweep {path}")
        return sweep

    @classmethod
    def _machine_sweep(cls, path: Path, checked: dict, params: dict, problems: Problems) -> "Sweep":
        """A sweep of machine scenarios: ``controller`` and machine-file keys (``unbalance.mass`` ...)."""
        from ..control.library import NAMES
        from ..damper.fitted import FittedDamper
        from ..machine.config import REFERENCE_MACHINE, SCHEMA, MachineConfig

        settings = {
            "file": None,
            "damper": None,
            "duration_s": None,
            "bearing": "revolute",
            "rtol": 1e-7,
            **checked.get("machine", {}),
        }
        settings["file"] = settings["file"] or str(REFERENCE_MACHINE)
        machine = named_file(MachineConfig.from_toml, settings["file"], "machine.file", problems)
        if settings["damper"]:
            named_file(FittedDamper.from_toml, settings["damper"], "machine.damper", problems)
        if machine is None:
            problems.raise_if_any()
        base = read_toml(settings["file"])
        for key, values in params.items():
            if key == "controller":
                if not isinstance(values, list) or any(v not in NAMES for v in values):
                    problems.add("parameters.controller", f"must be names of {list(NAMES)}, got {values!r}")
                continue
            section, _, name = key.partition(".")
            if name not in SCHEMA.get(section, {}):
                problems.add(
                    f"parameters.{key}",
                    "must be 'controller' or 'section.key' of the machine file, e.g. 'unbalance.mass'",
                )
        usable = _checkable({k: v for k, v in params.items() if k != "controller"}, problems)
        if usable:
            folder = Path(settings["file"]).parent
            points = cls(path, "", None, usable, checked.get("combine", "grid")).points()
            _check_values(usable, points, lambda v: _machine_problem(point_design(base, v, folder)), problems)
        problems.raise_if_any()
        sweep = cls(path, checked["name"], None, dict(params), checked.get("combine", "grid"), {}, "machine", settings)
        duration = settings["duration_s"] or float(machine.spin_profile.t[-1])
        sweep.warnings = size_warnings(len(sweep.points()) * duration / MACHINE_REAL_TIME_FACTOR, f"sweep {path}")
        return sweep

    def points(self) -> list[dict]:
        """Every point as {parameter: value}, in order."""
        names = list(self.parameters)
        combos: Iterable[tuple]
        if self.combine == "zip":
            combos = zip(*self.parameters.values())
        else:
            combos = itertools.product(*self.parameters.values())
        return [dict(zip(names, c)) for c in combos]


# --- the checks before any point ---------------------------------------------------------------------------

FILE_KEYS = ("model.file", "materials.", "regions.")
"""Parameters whose values may name files (a CAD model, a material curve): relative to the sweep file."""


def _resolve_files(key: str, values, folder: Path):
    """``values`` of parameter ``key`` with relative file names made absolute against the sweep file's folder (a
    material that is not a file there, such as a library name, is kept)."""
    if not isinstance(values, list) or not any(key == k or (k.endswith(".") and key.startswith(k)) for k in FILE_KEYS):
        return values
    return [
        str((folder / v).resolve())
        if isinstance(v, str) and not Path(v).is_absolute() and (key == "model.file" or (folder / v).is_file())
        else v
        for v in values
    ]


def _checkable(params: dict, problems: Problems) -> dict:
    """The parameters whose values can be checked: lists, with no problem of their own or of the whole grid."""
    flagged = {f for f, _ in problems.items}
    if flagged & {"parameters", "combine"}:
        return {}
    return {k: v for k, v in params.items() if isinstance(v, list) and v and f"parameters.{k}" not in flagged}


CHECK_EVERY_POINT = 5000
"""Largest grid whose every point is checked before the sweep (about 2 ms a point); larger grids check each value
with the base file's other values only."""


def _check_values(params: dict, points: list, problem_of, problems: Problems) -> None:
    """Refuse each parameter value that cannot apply: it fails the base file's checks when set alone (the other
    keys as the base has them), and no point of the grid with it passes (``problem_of(values) -> message or
    None`` checks a whole point file). A value that fails only with some others is left to those points to
    record. A parameter whose values all fail alike is one problem."""
    passing = [problem_of(p) is None for p in points] if len(points) <= CHECK_EVERY_POINT else None
    for key, values in params.items():
        failures: dict[str, list] = {}  # message -> the values refused with it
        for value in values:
            message = problem_of({key: value})
            rescued = passing is not None and any(ok for p, ok in zip(points, passing) if p[key] == value)
            if message and not rescued:
                failures.setdefault(message, []).append(value)
        for message, bad in failures.items():
            which = "" if len(bad) == len(values) else f"value{'s' if len(bad) > 1 else ''} {bad!r}: "
            problems.add(f"parameters.{key}", which + message)


def design_problem(design: dict) -> str | None:
    """Why a point's design-file contents are refused (`DamperDesign.from_toml`), or None."""
    from ..damper.design import DamperDesign

    try:
        DamperDesign.from_dict(design, _POINT, "point", model_folder=_model_folder(design))
    except InputError as exc:  # the message without the point's stand-in name (the caller names the parameter)
        return str(exc).replace(f"{_POINT}: ", "").replace(_POINT, "the point")
    return None


_POINT = "<point>"
"""Stands for a checked point in messages while its design is built from its contents."""


def point_damper_design(design: dict, label: str = "sweep point"):
    """The `mrdesign.damper.design.DamperDesign` of a point's design-file contents (`point_design`),
    named ``label`` in messages."""
    from ..damper.design import DamperDesign

    return DamperDesign.from_dict(design, label, design.get("name", "point"), model_folder=_model_folder(design))


def _model_folder(design: dict) -> Path | None:
    """The folder of a point's CAD model, which `point_design` made absolute after checking that it lies in
    the folder of the file that names it (None for a parametric design)."""
    model = design.get("model", {}).get("file") if isinstance(design.get("model"), dict) else None
    return Path(model).parent if isinstance(model, str) and Path(model).is_absolute() else None


def _machine_problem(machine: dict) -> str | None:
    """Why a point's machine-file contents are refused (`MachineConfig`), or None."""
    from ..machine.config import MachineConfig

    try:
        MachineConfig(machine, source="")
    except InputError as exc:
        return str(exc)
    return None


# --- one point ---------------------------------------------------------------------------------------------


def point_design(base: dict, values: dict, base_dir: Path, values_dir: Path | None = None) -> dict:
    """The design-file contents of one point: ``base`` with ``values`` set; relative material and CAD files
    made absolute (the point's file is written elsewhere). A list-valued key given one number sets every entry
    (``piston.pole_lengths = 0.004``: every pole 4 mm).

    A CAD model must lie in the folder of the file that names it: ``base_dir`` (the base design's) for the
    design's own ``model.file``, ``values_dir`` (the sweep or study file's, default ``base_dir``) when a
    swept value sets it."""
    data = json.loads(json.dumps(base))
    model_dir = Path(values_dir if values_dir is not None and "model.file" in values else base_dir).resolve()
    for section in ("materials", "regions"):
        for key, spec in data.get(section, {}).items():
            if isinstance(spec, str) and (base_dir / spec).is_file():
                data[section][key] = str((base_dir / spec).resolve())
    for key, value in values.items():
        section, _, name = key.partition(".")
        old = data.get(section, {}).get(name)
        data.setdefault(section, {})[name] = (
            [value] * len(old) if isinstance(old, list) and not isinstance(value, list) else value
        )
    if isinstance(data.get("model"), dict) and isinstance(data["model"].get("file"), str):
        model = (model_dir / data["model"]["file"]).resolve()
        if not model.is_relative_to(model_dir):
            raise InputError(
                f"must be a file in the folder of the file that names it, {model_dir} (no '..', absolute path or "
                f"symlink out of it), got {data['model']['file']!r}",
                field="model.file",
            )
        data["model"]["file"] = str(model)
    return data


RESULTS = (
    "force_on_N",
    "force_on_compression_N",
    "force_off_N",
    "gas_force_N",
    "dynamic_range",
    "cavitating_on",
    "mean_B_on_T",
    "steel_B_max_T",
    "coil_resistance_ohm",
    "inductance_on_H",
    "time_constant_s",
    "coil_power_on_W",
    "outer_radius_m",
    "piston_length_m",
    "seconds",
    "cpu_seconds",
)
"""The numerical results of `evaluate_point` (with map velocities also ``map_points``): what a study may
constrain or optimise."""


def evaluate_point(design: dict, evaluate: dict, label: str = "sweep point", cache_dir=None) -> dict:
    """FEM and steady force of one design; a dict of results, or of the error if it failed.

    Parameters
    ----------
    design : dict
        Design-file contents (see `point_design`).
    evaluate : dict
        ``currents_A`` [A], ``reference_velocity_m_s`` [m/s], ``map_velocities_m_s`` [m/s] or None.
    label : str
        Names the point in errors and warnings (instead of its temporary file).
    cache_dir : path, optional
        FEM cache folder (`mrdesign.gapfield.gap_field`); None solves every current afresh.

    Returns
    -------
    dict with ``status`` (``ok`` or ``error``), ``error``, ``seconds`` and, when ok: ``force_on_N`` and
    ``force_off_N`` (extension, at the reference velocity, highest and lowest current), ``force_on_compression_N``,
    ``dynamic_range`` ((F_on - F_gas)/(F_off - F_gas)), ``gas_force_N``, ``mean_B_on_T`` (pole 1),
    ``steel_B_max_T``, ``coil_resistance_ohm``, ``inductance_on_H``, ``time_constant_s``, ``coil_power_on_W``
    (R I_max^2), ``outer_radius_m`` (housing) and ``piston_length_m`` (flanges included; parametric pistons)
    and, with map velocities, ``map_points``;
    ``warnings``: the library's warnings for this design, joined; ``seconds``, ``cpu_seconds``: its wall and
    CPU time [s].
    """
    start, cpu = time.perf_counter(), time.process_time()
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        row, file = _evaluate(design, evaluate, label, cache_dir)
    texts = dict.fromkeys(
        str(w.message).replace(str(file), label) if file else str(w.message)
        for w in seen
        if not issubclass(w.category, DeprecationWarning)
    )
    row["warnings"] = "; ".join(texts)
    row["seconds"] = time.perf_counter() - start
    row["cpu_seconds"] = time.process_time() - cpu
    return row


def _evaluate(design, evaluate, label, cache_dir=None):
    """(row, temporary design file) of `evaluate_point`, errors caught into the row."""
    file = None  # the point is passed as its contents, not a file: messages name it by ``label``
    try:
        from ..damper.hydraulics import MRDamper
        from ..damper.maps import force_velocity_map

        dd = point_damper_design(design, label)
        currents = np.asarray(evaluate["currents_A"], float)
        damper = MRDamper.from_design(dd, currents, cache_dir=cache_dir)
        v = float(evaluate["reference_velocity_m_s"])
        i_on, i_off = float(currents.max()), float(currents.min())
        on = damper.steady_force(0.0, np.array([-v, v]), i_on)
        off = damper.steady_force(0.0, np.array([-v, v]), i_off)
        gas = float(-damper.rod_area_m2 * (dd.hydraulics.gas_pressure_Pa - 101325.0))
        poles = damper.field.poles
        top = poles[np.isclose(poles["current_A"], i_on)]
        resistance = float(dd.piston.coil_resistance)
        inductance = float(top["inductance_secant_H"].iloc[0])
        row = {
            "status": "ok",
            "error": "",
            "force_on_N": float(on.force_N[1]),
            "force_on_compression_N": float(on.force_N[0]),
            "force_off_N": float(off.force_N[1]),
            "gas_force_N": gas,
            "dynamic_range": float((on.force_N[1] - gas) / (off.force_N[1] - gas)),
            "cavitating_on": bool(on.cavitating.any()),
            "mean_B_on_T": float(top["mean_B_T"].iloc[0]),
            "steel_B_max_T": float(poles["steel_B_max_T"].max()),
            "coil_resistance_ohm": resistance,
            "inductance_on_H": inductance,
            "time_constant_s": inductance / resistance,
            "coil_power_on_W": resistance * i_on**2,
            "outer_radius_m": float(dd.piston.housing_outer_radius)
            if hasattr(dd.piston, "housing_outer_radius")
            else float("nan"),
            "piston_length_m": float(getattr(dd.piston, "piston_length", float("nan"))),
        }
        if evaluate.get("map_velocities_m_s"):
            table = force_velocity_map(damper, currents, evaluate["map_velocities_m_s"])
            row["map_points"] = int(len(table))
    except Exception as exc:  # a failing point records why and the sweep goes on
        message = str(exc).replace(str(file), label) if file else str(exc)
        row = {
            "status": "error",
            "error": f"{type(exc).__name__}: {message}",
            "traceback": traceback.format_exc(limit=3),
        }
    return row, file


def evaluate_machine_point(machine: dict, controller: str, settings: dict, label: str = "sweep point") -> dict:
    """One machine run (`mrdesign.control.compare.run_case`); its key results, or its error.

    Parameters
    ----------
    machine : dict
        Machine-file contents.
    controller : str
        Controller name.
    settings : dict
        ``damper`` (a `mrdesign.damper.fitted.FittedDamper`, its parameter file, or None for the machine file's
        own), ``duration_s`` [s], ``bearing``, ``rtol`` [-].

    Returns
    -------
    dict with ``status``, ``error``, per direction the peak tub displacement relative to the case over the run
    (``tub_rel_<dir>_peak_mm``) and through the resonance passage if the run reaches it
    (``resonance_tub_<dir>_peak_mm``, as the machine summary gives it), ``walking_final_mm``,
    ``walking_max_mm``, ``max_damper_force_N``, ``seconds``, ``cpu_seconds``.
    """
    from ..control.compare import Case, run_case
    from ..machine.config import MachineConfig

    start, cpu = time.perf_counter(), time.process_time()
    file = None  # the machine is passed as its contents, not a file: messages name it by ``label``
    try:
        table, summary = run_case(
            Case(
                controller,
                machine=MachineConfig(machine, source=label),
                damper=settings["damper"],
                bearing=settings["bearing"],
                duration_s=settings["duration_s"],
                rtol=float(settings["rtol"]),
            )
        )
        row: dict[str, Any] = {"status": "ok", "error": ""}
        for d in ("lateral", "vertical", "horizontal"):
            row[f"tub_rel_{d}_peak_mm"] = float(1e3 * np.abs(table[f"tub_rel_{d}_m"]).max())
            block = summary["displacements"].get("resonance")
            row[f"resonance_tub_{d}_peak_mm"] = float(block[f"tub_{d}_peak_mm"]) if block else float("nan")
        row.update(
            walking_final_mm=float(summary["walking"]["final_distance_mm"]),
            walking_max_mm=float(summary["walking"]["max_distance_mm"]),
            max_damper_force_N=float(max(summary["max_damper_force_N"])),
        )
    except Exception as exc:  # a failing point records why and the sweep goes on
        message = str(exc).replace(str(file), label) if file else str(exc)
        row = {"status": "error", "error": f"{type(exc).__name__}: {message}"}
    row["seconds"] = time.perf_counter() - start
    row["cpu_seconds"] = time.process_time() - cpu
    return row


# --- the sweep --------------------------------------------------------------------------------------------


def point_key(design: dict, evaluate: dict, material_hashes: dict) -> str:
    """Hash of a point's inputs: its design contents, the material files' contents, settings, version."""
    return cache.key({"design": design, "evaluate": evaluate, "materials": material_hashes, "version": __version__}, 20)


@dataclass
class SweepResult:
    """The table of a sweep and what the run did."""

    table: pd.DataFrame
    computed: int
    cached: int
    failed: int
    seconds: float
    files: list = field(default_factory=list)


def run_sweep(sweep: Sweep, out, scheduler=None, n_workers=None, progress=None, figures=True) -> SweepResult:
    """Evaluate every point not already in ``<out>/points`` and write the table and figures.

    Parameters
    ----------
    sweep : Sweep
    out : path
        Output folder: ``points/``, ``sweep.parquet``, ``sweep.json`` and the summary figures.
    scheduler : str, distributed.Client or None
        None: a ``LocalCluster`` of ``n_workers`` processes (default one per core, one thread each);
        ``"in-process"``: the points one after the other in this process, no Dask; an address
        (``tcp://host:port``): that cluster's scheduler; or a connected ``Client``.
    n_workers : int, optional
        Workers of the local cluster.
    progress : mrdesign.progress.Progress, callable, optional
        Where the points are counted (with the time left), the Dask workers connected and each finished point
        noted (`mrdesign.progress.as_progress`). The notes go to the logger ``mrdesign.pipeline.sweep`` at
        level INFO too.

    Raises
    ------
    InputError
        If no scheduler answers, or no Dask worker is connected for `NO_WORKER_TIMEOUT_S` (none started,
        or all of them died): ``field="scheduler"``.
    """
    start = time.perf_counter()
    out = Path(out)
    progress = as_progress(progress)

    def say(message):  # every message is logged; the caller's progress sees it too
        log.info(message)
        progress.note(message)

    with output_lock(out):  # one sweep at a time into one folder
        return _run_locked(sweep, out, scheduler, n_workers, say, figures, start, progress)


def _run_locked(sweep, out, scheduler, n_workers, say, figures, start, progress) -> SweepResult:
    points = sweep.points()
    tasks, keys = _tasks(sweep, points)
    folder = out / "points"
    results, todo = {}, []
    for i, key in enumerate(keys):
        row, problem = read_point(folder / f"{key}.json", points[i])
        if problem is not None:
            say(f"points/{key}.json {problem}: computing the point again")
            _clear_folder(folder / f"{key}.json")  # before any work: a folder in the way, removed or refused
        if row is None:
            todo.append(i)
        else:
            results[i] = row
    cached = len(results)
    if cached:
        say(f"{cached} of {len(points)} points from {folder}")

    def finished(i, row, task):
        results[i] = row
        body = json_ready({"point": points[i], "result": row})
        write_json(folder / f"{keys[i]}.json", {**body, "sha256": json_sha256(body)})
        state = "ok" if row["status"] == "ok" else f"FAILED ({row['error']})"
        values = ", ".join(f"{k}={v}" for k, v in points[i].items())
        say(f"[{len(results)}/{len(points)}] {values}: {state}, {row['seconds']:.1f} s")
        task.advance()

    if todo:
        with progress.task(f"sweep {sweep.name}", total=len(todo), unit="points") as task:
            if scheduler == "in-process":
                for i in todo:
                    function, args = tasks[i]
                    finished(i, function(*args), task)
            else:
                tasks = [(i, *tasks[i]) for i in todo]
                _run_distributed(scheduler, n_workers, tasks, lambda i, row: finished(i, row, task), progress)
    table = sweep_table(points, [results[i] for i in range(len(points))], keys)
    with output_set(out) as outputs:  # the table, summary and figures as one set (points/ stays for resumes)
        files = outputs.final(write_sweep(table, outputs.staging, sweep, figures=figures))
    failed = int((table["status"] != "ok").sum())
    return SweepResult(table, len(todo), cached, failed, time.perf_counter() - start, files)


POINT_STATUS = ("ok", "error")


def read_point(path: Path, point: dict) -> tuple[dict | None, str | None]:
    """``(result, None)`` of a point file whole as written for ``point``; ``(None, what is wrong)`` of one that is
    not (edited: its checksum differs; malformed: not JSON, not a point record, another point's); ``(None, None)``
    when there is none. A point file is ``{"point", "result", "sha256"}``, the checksum over the first two."""
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        return None, None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):  # a folder, unreadable, binary, empty, truncated
        return None, "is not a readable JSON file"
    if not isinstance(data, dict) or set(data) != {"point", "result", "sha256"}:
        return None, "is not a point record (it needs point, result and sha256)"
    if data["sha256"] != json_sha256({"point": data["point"], "result": data["result"]}):
        return None, "was changed after it was written (its checksum differs)"
    result = data["result"]
    if data["point"] != json_ready(point):
        return None, "is the record of another point"
    if not (isinstance(result, dict) and result.get("status") in POINT_STATUS and isinstance(result.get("error"), str)):
        return None, "holds no valid result"
    return result, None


def _clear_folder(path: Path) -> None:
    """Make room for a point file where an empty folder is (a file that was replaced by one); a folder holding
    files is not ours to remove."""
    if path.is_dir() and not path.is_symlink():
        try:
            path.rmdir()
        except OSError:
            raise InputError(
                "is a folder holding files where this sweep keeps a point's result: move it away", source=str(path)
            ) from None


def _tasks(sweep: Sweep, points: list) -> tuple[list, list]:
    """([(function, args)] and [key] per point): what each point runs, and the hash of its inputs."""
    from ..integrity import file_sha256
    from .run import material_files

    if sweep.kind == "machine":
        from ..damper.fitted import FittedDamper

        base = read_toml(sweep.machine["file"])
        damper = {"damper": file_sha256(sweep.machine["damper"])} if sweep.machine["damper"] else {}
        # the damper read once, here: every point gets the object (Dask pickles it), none reads the file again
        fitted = FittedDamper.from_toml(sweep.machine["damper"]) if sweep.machine["damper"] else None
        settings = {**sweep.machine, "damper": fitted}
        tasks: list[tuple[Callable[..., dict], tuple]] = []
        keys: list[str] = []
        for p in points:
            values = {k: v for k, v in p.items() if k != "controller"}
            machine = point_design(base, values, Path(sweep.machine["file"]).parent)
            controller = p.get("controller", "off")
            tasks.append((evaluate_machine_point, (machine, controller, settings, _label(p))))
            keys.append(point_key(machine, {**sweep.machine, "controller": controller}, damper))
        return tasks, keys
    from ..damper.design import DamperDesign

    assert sweep.design_file is not None  # a design sweep names its design file
    base = read_toml(sweep.design_file)
    materials = {
        k: file_sha256(f)
        for k, f in material_files(sweep.design_file, DamperDesign.from_toml(sweep.design_file).piston).items()
    }
    designs = [point_design(base, p, sweep.design_file.parent, sweep.path.parent) for p in points]
    tasks = [(evaluate_point, (d, sweep.evaluate, _label(p))) for d, p in zip(designs, points)]
    return tasks, [point_key(d, sweep.evaluate, materials) for d in designs]


def _run_distributed(scheduler, n_workers, tasks, finished, progress=None):
    """Submit the points to a Dask cluster and hand each result to ``finished`` as it arrives."""
    client, cleanup = connect(scheduler, n_workers)
    try:
        futures = {
            client.submit(function, *args, pure=False, key=f"mrdesign-point-{i}-{time.time_ns()}"): i
            for i, function, args in tasks
        }

        def arrived(future):
            try:
                row = future.result()
            except Exception as exc:  # a worker died or the task could not run: record it, go on
                row = {"status": "error", "error": f"{type(exc).__name__}: {exc}", "seconds": float("nan")}
            finished(futures[future], row)

        watch(client, list(futures), arrived, progress)
    finally:
        cleanup()


NO_WORKER_TIMEOUT_S = 60.0
"""How long a sweep or an optimisation waits with no Dask worker connected (none started yet, or all died)
before it stops with an error [s]."""
WATCH_INTERVAL_S = 1.0
"""How often the scheduler is asked how many workers it has while results are awaited [s]."""
_workers_seen: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # client -> workers last noted


def workers_connected(client) -> int:
    """The number of workers the scheduler of ``client`` has now (asked of the scheduler, not a cached view)."""
    return len(client.nthreads())


def watch(client, futures, arrived, progress=None, timeout_s=None) -> None:
    """Wait for Dask ``futures``, calling ``arrived(future)`` as each finishes, and keep an eye on the workers.

    The number of workers connected is noted at the start and whenever it changes; with none, a note says how
    long it waits, and after ``timeout_s`` (default `NO_WORKER_TIMEOUT_S`) without any worker the unfinished
    futures are cancelled and an `mrdesign.errors.InputError` (``field="scheduler"``) says so, instead
    of waiting for ever.
    """
    from distributed import wait

    progress = as_progress(progress)
    timeout_s = NO_WORKER_TIMEOUT_S if timeout_s is None else timeout_s
    address = getattr(client.scheduler, "address", None) or "the scheduler"
    pending, alone_since = set(futures), None
    workers = _workers_seen.get(client)  # noted once per client, not again for every batch of an optimisation
    while pending:
        now = workers_connected(client)
        if now != workers:
            if now:
                progress.note(f"{now} Dask worker{'s' if now != 1 else ''} connected to {address}")
            else:
                progress.note(
                    f"no Dask worker connected to {address}"
                    + (" any more (all of them died or left)" if workers else "")
                    + f": waiting up to {timeout_s:g} s for one (start one with: dask worker {address})"
                )
            workers = _workers_seen[client] = now
        if now:
            alone_since = None
        elif alone_since is None:
            alone_since = time.monotonic()
        elif time.monotonic() - alone_since > timeout_s:
            client.cancel(list(pending))
            raise InputError(
                f"no Dask worker connected to {address} for {timeout_s:g} s ({len(pending)} of {len(futures)} "
                "tasks unfinished; finished points are kept for a resume): start workers (dask worker "
                f"{address}), or run without --scheduler for a local cluster",
                field="scheduler",
            )
        try:
            done, _ = wait(list(pending), timeout=WATCH_INTERVAL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:  # none finished within the interval: look at the workers again
            continue
        for future in done:
            pending.discard(future)
            arrived(future)


def connect(scheduler, n_workers=None, timeout_s=10.0):
    """(Dask client, cleanup) for a scheduler spec: None for a local cluster of ``n_workers`` processes (one per
    core by default), an address such as ``tcp://host:8786`` (answering within ``timeout_s`` [s]), or a Client
    (left open by the cleanup).

    Raises
    ------
    InputError
        If no scheduler answers at the address (``field="scheduler"``).
    """
    from distributed import Client, LocalCluster

    if scheduler is None:
        cluster = LocalCluster(
            n_workers=n_workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            host="127.0.0.1",
        )
        client = Client(cluster)
        return client, lambda: (client.close(), cluster.close())
    if isinstance(scheduler, str):
        try:
            client = Client(scheduler, timeout=f"{timeout_s:g}s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:  # no answer, or an address Dask refuses
            raise InputError(
                f"no Dask scheduler answers at {scheduler!r} ({exc}); start one (dask scheduler) or give its "
                "address as tcp://HOST:PORT",
                field="scheduler",
            ) from None
        return client, client.close
    return scheduler, lambda: None


def _label(point: dict) -> str:
    return "sweep point (" + ", ".join(f"{k} = {v}" for k, v in point.items()) + ")"


def sweep_table(points, rows, keys) -> pd.DataFrame:
    """One tidy row per point: ``point``, the parameters, ``status``, ``error``, the results, ``key``."""
    records = []
    for i, (p, r, k) in enumerate(zip(points, rows, keys)):
        rec = {"point": i, **p, **{c: v for c, v in r.items() if c != "traceback"}, "key": k}
        records.append(rec)
    table = pd.DataFrame.from_records(records)
    table["error"] = table["error"].fillna("") if "error" in table else ""
    return table


def write_sweep(table: pd.DataFrame, out, sweep: Sweep, figures=True) -> list:
    """``sweep.parquet`` (pyarrow), ``sweep.json`` (the failures and the best points) and the figures."""
    out = Path(out)
    with atomic_path(out / "sweep.parquet") as tmp:
        table.to_parquet(tmp, index=False, engine="pyarrow")
    ok = table[table["status"] == "ok"]
    summary = {
        "name": sweep.name,
        "kind": sweep.kind,
        "design": str(sweep.design_file),
        "machine": sweep.machine,
        "points": int(len(table)),
        "failed": [{"point": int(r.point), "error": r.error} for r in table[table["status"] != "ok"].itertuples()],
        "parameters": sweep.parameters,
        "evaluate": sweep.evaluate,
    }
    if len(ok) and sweep.kind == "design":
        best = ok.loc[ok["dynamic_range"].idxmax()]
        summary["largest_dynamic_range"] = {
            "point": int(best["point"]),
            "dynamic_range": float(best["dynamic_range"]),
            **{k: best[k] for k in sweep.parameters},
        }
    files = [out / "sweep.parquet", write_json(out / "sweep.json", summary)]
    if figures and len(ok):
        from .sweep_plots import plot_sweep

        files += plot_sweep(ok, list(sweep.parameters), out, kind=sweep.kind)
    from .report_study import write_study_report  # the study's page, as a run's report.html

    files.append(write_study_report(out))
    return files
