"""Declared, reproducible runs of the whole chain FEM → maps → fit → machine → report, cached per stage.

A pipeline file (TOML, see ``pipelines/washer-case-study.toml``) names the design and the settings of each
stage. Every stage's result lives in its own folder ``<out>/<stage>/`` with a ``stage.json`` that records the
*key* of the inputs it was made from: a SHA-256 over the stage's settings, the contents of the files it reads
(design file, material curves, CAD model, machine and gains files), the package version and the keys of the
stages before it. A stage runs only when no folder with its key exists (or when forced); so a re-run
recomputes only what changed, and an interrupted run resumes after the last finished stage. A stage is built
in a hidden folder beside its target and renamed into place when complete, its manifest recording the checksum
of every file; a folder is reused only while those checksums hold (`plan`), so a file edited, deleted or
damaged since is reported and its stage computed again before a later stage reads it. A run holds the lock of
its output folder, and refuses before any work to replace what no run wrote there (`check_out`).
"""

from __future__ import annotations

import json
import logging
import os
import platform
import time
import warnings
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..errors import InputError
from ..integrity import MANIFEST, file_sha256, json_sha256, output_lock
from ..io import output_set, read_toml, refuse_foreign, write_json
from ..progress import as_progress
from ..quality import (
    FEM_SECONDS_PER_CURRENT,
    FIT_SECONDS_PER_TEST,
    MACHINE_REAL_TIME_FACTOR,
    size_warnings,
)
from ..schema import Choice, Custom, Flag, Number, Problems, Slug, Table, Text, check_table
from .datasheet import TARGET_FIELDS
from .inputs import file_field, grid, grid_field, named_file, resolve_design_file, safe_stem
from .memo import ORDER, finished_stage  # ORDER: the stages, in order; forcing one forces all after it

log = logging.getLogger(__name__)

_DEFAULTS: dict[str, dict[str, Any]] = {
    "fem": {"currents_A": None, "field_current_A": None},
    "map": {
        "currents_A": None,
        "velocities_m_s": "-0.25:0.25:0.0125",
        "test_currents_A": None,
        "amplitudes_m": [0.015],
        "frequencies_Hz": [2.5],
        "reference_velocity_m_s": 0.1,
    },
    "fit": {
        "currents_A": None,
        "amplitudes_m": [0.015, 0.0075],
        "frequencies_Hz": [2.5, 1.0],
        "command": "linearised",
        "seed": 0,
        "max_nfev": 100,
    },
    "machine": {
        "cases": ["off", "on", "pi", "pid"],
        "duration_s": None,
        "bearing": "revolute",
        "machine": None,
        "gains": None,
        "control_rate_Hz": 1000.0,
        "rtol": 1e-7,
        "jobs": 2,
    },
    "report": {"title": None, "targets": {}},
}
_GRIDS = {
    ("fem", "currents_A"),
    ("fem", "field_current_A"),
    ("map", "currents_A"),
    ("map", "velocities_m_s"),
    ("map", "test_currents_A"),
    ("map", "amplitudes_m"),
    ("map", "frequencies_Hz"),
    ("fit", "currents_A"),
    ("fit", "amplitudes_m"),
    ("fit", "frequencies_Hz"),
}
_FILES = {("machine", "machine"), ("machine", "gains")}


@dataclass
class Pipeline:
    """A parsed pipeline file.

    Attributes
    ----------
    path : Path
        The pipeline file.
    name : str
        Name of the run (default: the file's stem).
    design_file : Path
        The damper design file (parametric or CAD).
    settings : dict
        Stage name -> its settings, defaults filled in, grids as lists of floats, files as absolute paths.
    stages : tuple of str
        The stages this pipeline runs, in order (``machine`` only with a ``[machine]`` section).
    accept_poor_fit : bool
        Feed the machine stage a fit the quality gate refuses (``[fit] accept_poor_fit``, or ``--accept``); not
        part of any stage's key.
    warnings : list of str
        What the checks found worth saying before the run (a size that would take hours).
    """

    path: Path
    name: str
    design_file: Path
    settings: dict
    stages: tuple
    accept_poor_fit: bool = False
    warnings: list = field(default_factory=list)

    @classmethod
    def from_toml(cls, path) -> "Pipeline":
        """Read and check a pipeline file and every file it names (design, machine, gains) with its own schema,
        before any work; every problem is reported at once, naming the file, the field and what is allowed
        (`PIPELINE_SCHEMA`)."""
        path = Path(path)
        data = read_toml(path)
        src = str(path)
        problems = Problems(src)
        spec = {
            "name": Slug(default=safe_stem(path)),
            "design": Table(fields={"geometry": Text()}),
            **{stage: Table(fields=fields(path), default={}) for stage, fields in PIPELINE_SCHEMA.items()},
        }
        checked = check_table(data, spec, problems)
        design_file = None
        if "geometry" in checked.get("design", {}):
            try:
                design_file = resolve_design_file(checked["design"]["geometry"], path)
            except InputError as exc:
                problems.extend(exc)
        from ..damper.design import DamperDesign

        dd = named_file(DamperDesign.from_toml, design_file, "design.geometry", problems) if design_file else None
        machine = _check_machine_files(checked.get("machine", {}), problems)
        if dd is None:  # the checks below need the design
            problems.raise_if_any()
        assert dd is not None and design_file is not None  # else [design] had problems, raised above
        settings = {}
        for stage, defaults in _DEFAULTS.items():
            given = checked.get(stage, {})
            settings[stage] = {
                k: given[k]
                if k in given
                else grid(v, src, f"{stage}.{k}")
                if (stage, k) in _GRIDS and v is not None
                else v
                for k, v in defaults.items()
            }
        _fill_currents(
            settings,
            dd.driver.current_max_A,
            problems,
            stage_currents=[
                ("fem", "currents_A"),
                ("map", "currents_A"),
                ("map", "test_currents_A"),
                ("fit", "currents_A"),
            ],
        )
        _check(settings, dd, problems)
        problems.raise_if_any()
        stages = tuple(s for s in ORDER if s != "machine" or "machine" in data)
        accept = bool(checked.get("fit", {}).get("accept_poor_fit", False))
        found = size_warnings(_estimated_seconds(settings, stages, machine), f"pipeline {path}")
        return cls(path, checked["name"], design_file, settings, stages, accept, found)


def _check_machine_files(machine: dict, problems):
    """The machine file of ``[machine]`` (its `MachineConfig`, the reference machine
    when none is named) and its gains file, each checked with its own schema before the first stage."""
    from ..control.library import read_gains
    from ..machine.config import REFERENCE_MACHINE, MachineConfig

    if machine.get("gains"):
        named_file(read_gains, machine["gains"], "machine.gains", problems)
    return named_file(MachineConfig.from_toml, machine.get("machine") or REFERENCE_MACHINE, "machine.machine", problems)


def _estimated_seconds(settings: dict, stages, machine) -> float:
    """Rough computing time of a whole run [s] from the project's benchmarks (`mrdesign.quality`)."""
    fem_currents = {
        round(float(i), 12)
        for stage, key in (
            ("fem", "currents_A"),
            ("map", "currents_A"),
            ("map", "test_currents_A"),
            ("fit", "currents_A"),
        )
        for i in settings[stage][key]
    }
    fit = settings["fit"]
    tests = len(fit["currents_A"]) * len(fit["amplitudes_m"]) * len(fit["frequencies_Hz"])
    seconds = len(fem_currents) * FEM_SECONDS_PER_CURRENT + tests * FIT_SECONDS_PER_TEST
    if "machine" in stages and machine is not None:
        duration = settings["machine"]["duration_s"] or float(machine.spin_profile.t[-1])
        seconds += len(settings["machine"]["cases"]) * duration / MACHINE_REAL_TIME_FACTOR
    return seconds


def _cases(value):
    from ..control.library import NAMES

    if (
        not isinstance(value, list)
        or not value
        or len(set(map(str, value))) != len(value)
        or any(c not in NAMES for c in value)
    ):
        raise InputError(f"must be a list of distinct controller names of {list(NAMES)}, got {value!r}")
    return value


def _stage_fields(stage):
    """The specification of one stage's table; a function of the pipeline file (grids and files name it)."""

    def build(path):
        src = str(path)
        grids = {key: grid_field(src, f"{stage}.{key}") for s, key in _GRIDS if s == stage}
        files = {key: file_field(path) for s, key in _FILES if s == stage}
        return {**grids, **files, **_SCALARS.get(stage, {})}

    return build


_SCALARS: dict[str, dict[str, Any]] = {
    "map": {"reference_velocity_m_s": Number("m/s", low=0, high=10, low_open=True, default=0.1)},
    "fit": {
        "accept_poor_fit": Flag(default=False),  # not in _DEFAULTS: not a setting of the fit (nor of its key)
        "command": Choice(options=("linearised", "as-given"), default="linearised"),
        "seed": Number("-", low=0, high=2**32 - 1, integer=True, default=0),
        "max_nfev": Number("-", low=1, high=100000, integer=True, default=100),
    },
    "machine": {
        "cases": Custom(function=_cases, default=["off", "on", "pi", "pid"]),
        "duration_s": Number("s", low=0, high=3600, low_open=True, default=None),
        "bearing": Choice(options=("revolute", "composite"), default="revolute"),
        "control_rate_Hz": Number("Hz", low=1, high=1e5, default=1000.0),
        "rtol": Number("-", low=1e-12, high=1e-2, default=1e-7),
        "jobs": Number("-", low=1, high=256, integer=True, default=2),
    },
    "report": {"title": Text(default=None), "targets": Table(fields=TARGET_FIELDS, default={})},
}
PIPELINE_SCHEMA = {stage: _stage_fields(stage) for stage in _DEFAULTS}
"""Stage -> a function of the pipeline file's path giving that stage's ``{key: Field}`` (types, units, ranges)."""


def _fill_currents(settings, i_max, problems, stage_currents):
    source = problems.source
    if settings["fem"]["currents_A"] is None:
        settings["fem"]["currents_A"] = grid(list(np.linspace(0.0, i_max, 11)), source, "fem.currents_A")
    if settings["map"]["currents_A"] is None:
        settings["map"]["currents_A"] = list(settings["fem"]["currents_A"])
    if settings["map"]["test_currents_A"] is None:
        settings["map"]["test_currents_A"] = grid(list(np.linspace(0.0, i_max, 5)), source, "map.test_currents_A")
    if settings["fit"]["currents_A"] is None:
        settings["fit"]["currents_A"] = grid(list(np.linspace(0.0, i_max, 5)), source, "fit.currents_A")
    if settings["fem"]["field_current_A"] is None:
        settings["fem"]["field_current_A"] = [float(max(settings["fem"]["currents_A"]))]
    for stage, key in stage_currents + [("fem", "field_current_A")]:
        values = settings[stage][key]
        if min(values) < 0 or max(values) > i_max + 1e-9:
            problems.add(
                f"{stage}.{key}",
                f"currents must lie in [0, {i_max:g}] A (the design's driver range), "
                f"got {min(values):g}..{max(values):g}",
            )
    if len(settings["fem"]["field_current_A"]) != 1:
        problems.add("fem.field_current_A", f"must be one current [A], got {settings['fem']['field_current_A']!r}")
    settings["fem"]["field_current_A"] = settings["fem"]["field_current_A"][0]


def _check(settings, design, problems):
    """Ranges of the grids that depend on the design (the stroke)."""
    half_stroke = design.hydraulics.stroke_m / 2
    for stage, key, lo, hi, unit in (
        ("map", "velocities_m_s", -10.0, 10.0, "m/s"),
        ("map", "amplitudes_m", 1e-6, half_stroke, "m"),
        ("map", "frequencies_Hz", 1e-3, 200.0, "Hz"),
        ("fit", "amplitudes_m", 1e-6, half_stroke, "m"),
        ("fit", "frequencies_Hz", 1e-3, 200.0, "Hz"),
    ):
        values = settings[stage][key]
        if min(values) < lo or max(values) > hi:
            problems.add(f"{stage}.{key}", f"must lie in [{lo:g}, {hi:g}] {unit}, got {min(values):g}..{max(values):g}")


# --- keys ------------------------------------------------------------------------------------------------


def material_files(design_file: Path, piston) -> dict:
    """{part: file} of every material read from a file: user curves and the shipped tables alike."""
    from ..materials.library import DATA, FLUIDS, STEELS

    files = {}
    for part, spec in sorted(piston.materials.items()):
        spec = str(spec)
        if spec in STEELS:
            files[part] = DATA / STEELS[spec]
        elif spec in FLUIDS:
            files[part] = DATA / FLUIDS[spec]
        elif (design_file.parent / spec).is_file():
            files[part] = (design_file.parent / spec).resolve()
    return files


def stage_inputs(pipe: Pipeline) -> dict:
    """{stage: {component: value}}: what each stage's key is made of, before the upstream keys."""
    from ..damper.design import DamperDesign
    from ..gapfield import field_key

    design = DamperDesign.from_toml(pipe.design_file)
    s = pipe.settings
    fem_inputs = {
        "settings": s["fem"],
        "field": field_key(design.piston),
        "later currents": {"map": [s["map"]["currents_A"], s["map"]["test_currents_A"]], "fit": s["fit"]["currents_A"]},
        **{
            f"material file {part}": file_sha256(f)
            for part, f in material_files(pipe.design_file, design.piston).items()
        },
    }
    model_file = getattr(design.piston, "model_file", None)
    if model_file:
        fem_inputs["CAD model file"] = file_sha256(model_file)
    design_hash = file_sha256(pipe.design_file)
    machine = {"settings": s["machine"]}
    for key in ("machine", "gains"):
        if s["machine"][key]:
            machine[f"{key} file"] = file_sha256(s["machine"][key])
    return {
        "fem": fem_inputs,
        "map": {"settings": s["map"], "design file": design_hash},
        "fit": {"settings": s["fit"], "design file": design_hash},
        "machine": machine,
        "report": {"settings": s["report"], "name": pipe.name},
    }


def input_files(pipe: Pipeline) -> dict:
    """{stage: {component: file path}} of the files each stage's key hashes (for the report)."""
    from ..damper.design import DamperDesign

    design = DamperDesign.from_toml(pipe.design_file)
    fem = {f"material file {part}": str(f) for part, f in material_files(pipe.design_file, design.piston).items()}
    model_file = getattr(design.piston, "model_file", None)  # a CAD piston's model
    if model_file:
        fem["CAD model file"] = str(model_file)
    machine = {
        f"{key} file": pipe.settings["machine"][key] for key in ("machine", "gains") if pipe.settings["machine"][key]
    }
    return {
        "fem": fem,
        "map": {"design file": str(pipe.design_file)},
        "fit": {"design file": str(pipe.design_file)},
        "machine": machine,
        "report": {},
    }


def stage_keys(pipe: Pipeline) -> tuple[dict, dict]:
    """({stage: key}, {stage: components}); each key also covers the version and the previous stage's key."""
    inputs = stage_inputs(pipe)
    keys: dict[str, str] = {}
    components: dict[str, dict] = {}
    previous = None
    for stage in pipe.stages:
        comp = {**inputs[stage], "mrdesign version": __version__}
        if previous:
            comp[f"{previous} stage"] = keys[previous]
        if stage == "report":
            comp.update({f"{s} stage": keys[s] for s in pipe.stages if s != "report"})
        # file contents and earlier keys are SHA-256 digests already (so the report shows what sha256sum prints)
        components[stage] = {k: v if _is_digest(v) else _digest(v) for k, v in comp.items()}
        keys[stage] = _digest(components[stage])
        previous = stage
    return keys, components


def _is_digest(value) -> bool:
    return isinstance(value, str) and len(value) == 64 and all(c in "0123456789abcdef" for c in value)


def _digest(value) -> str:
    return json_sha256(value)


# --- plan and run ----------------------------------------------------------------------------------------


@dataclass
class StagePlan:
    """Whether a stage runs, and why."""

    stage: str
    key: str
    run: bool
    reason: str


def plan(pipe: Pipeline, out, force=None) -> list[StagePlan]:
    """What a run would do: for every stage whether it runs and why (nothing is computed).

    A stage folder is reused only when it is whole as written (`mrdesign.pipeline.memo.finished_stage`):
    a file of it deleted, edited or unreadable makes the stage run again, and the reason says which file; so a
    later stage never reads a damaged one.
    """
    out = Path(out)
    if force is not None and force not in pipe.stages:
        raise InputError(
            f"must be one of this pipeline's stages {list(pipe.stages)}, got {force!r}",
            source="command line",
            field="--force",
        )
    keys, components = stage_keys(pipe)
    forced = set(pipe.stages[pipe.stages.index(force) :]) if force else set()
    plans = []
    for stage in pipe.stages:
        record, problem = finished_stage(out / stage, stage)
        if stage in forced:
            reason = "forced" if stage == force else f"forced (after {force})"
        elif problem is not None:
            reason = problem
        elif record is None:
            reason = "first run here: no earlier result to reuse"
        elif record["key"] != keys[stage]:
            old = record["components"]
            changed = [k for k, v in components[stage].items() if old.get(k) != v]
            reason = "changed: " + ", ".join(changed or ["key"])
        else:
            reason = "cached"
        run = reason != "cached"
        plans.append(StagePlan(stage, keys[stage], run, reason))
    return plans


def read_record(folder: Path):
    """The ``stage.json`` of a finished stage folder that is whole as written, or None."""
    folder = Path(folder)
    return finished_stage(folder, folder.name)[0]


def check_out(pipe: Pipeline, out, plans) -> None:
    """Refuse, before any work, a run that would replace what it did not write or one of its own inputs: a stage
    folder that would run but holds files no run recorded (a user's own ``fem/``), a ``report.html`` beside no
    report folder of a run, or an input file inside a folder or at a path the run replaces."""
    from .memo import MEMO, consulted_files

    out = Path(out)
    replaced = [out / p.stage for p in plans if p.run]
    for folder in replaced:
        refuse_foreign(folder)
    html, memo = out / "report.html", out / MEMO
    if "report" in pipe.stages and html.exists() and (not html.is_file() or not (out / "report" / MANIFEST).is_file()):
        raise InputError(
            f"{html} exists and was not written by mrdesign run (no report/ folder of a run beside it); it would be "
            "replaced: move it away or choose another output folder",
            source="command line",
            field="--out",
        )
    if memo.exists() and not _is_memo(memo):
        raise InputError(
            f"{memo} exists and is not the record of a run; it would be replaced: move it away or choose another "
            "output folder",
            source="command line",
            field="--out",
        )
    targets = [Path(os.path.realpath(p)) for p in replaced]
    files = [Path(os.path.realpath(p)) for p in (memo, html)]
    for file in [pipe.path, *consulted_files(pipe)]:
        real = Path(os.path.realpath(file))
        if real in files or any(real.is_relative_to(t) for t in targets):
            raise InputError(
                f"the input file {file} lies where this run writes its outputs ({out}); it would be overwritten: "
                "choose another output folder",
                source="command line",
                field="--out",
            )


@dataclass
class RunResult:
    """What a run did: {stage: "ran" | "cached"}, seconds per stage, the report file."""

    out: Path
    status: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)
    report: Path | None = None


def run_pipeline(pipe: Pipeline, out, force=None, progress=None) -> RunResult:
    """Run the stages that need it (see `plan`) and publish each folder atomically, holding the lock of
    ``out``; what `check_out` refuses is refused before any work.

    Parameters
    ----------
    pipe : Pipeline
    out : path
        Output folder: one sub-folder per stage and ``report.html``.
    force : str, optional
        Recompute this stage and all after it.
    progress : mrdesign.progress.Progress, callable, optional
        Where a line per stage goes (``[2/5] map: running (why)``, ``... done in 12.3 s``) and the stages' long
        steps report (`mrdesign.progress.as_progress`). The stage lines go to the logger
        ``mrdesign.pipeline.run`` at level INFO too.
    """
    out = Path(out)
    progress = as_progress(progress)

    def say(message):  # every message is logged; the caller's progress sees it too
        log.info(message)
        progress.note(message)

    dirs = {s: out / s for s in pipe.stages}
    result = RunResult(out)
    with output_lock(out):  # one run at a time into one folder
        plans = plan(pipe, out, force)
        check_out(pipe, out, plans)
        keys = _run_stages(pipe, out, plans, dirs, result, say, progress)
        if "report" in pipe.stages:
            result.report = out / "report.html"
        from .memo import record

        record(pipe, out, keys)  # lets the next no-change run check its keys without the numerics
    return result


def _is_memo(path: Path) -> bool:
    """Whether ``path`` is a record of a run (`mrdesign.pipeline.memo.record`), however stale."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and {"pipeline", "keys", "files"} <= set(data)


def _run_stages(pipe, out, plans, dirs, result, say, progress=None) -> dict:
    """Run the stages ``plans`` says must run, each published as a whole; the stage keys."""
    from .stages import STAGES, Context

    keys, components = stage_keys(pipe)
    files = input_files(pipe)
    for k, p in enumerate(plans, start=1):
        step = f"[{k}/{len(plans)}] {p.stage}"
        if not p.run:
            result.status[p.stage] = "cached"
            say(f"{step}: cached, unchanged inputs ({p.key[:12]})")
            continue
        say(f"{step}: running ({p.reason})")
        start = time.perf_counter()
        out.mkdir(parents=True, exist_ok=True)
        with output_set(dirs[p.stage], replace=True) as outputs:  # removed if the stage fails or is interrupted
            tmp = outputs.staging
            if p.stage == "report":
                from .report import write_report

                write_report(out, pipe, dirs, tmp)
                report_sha256 = file_sha256(tmp / "report.html")
                found = None
            else:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    context = Context(pipe.design_file, dirs, pipe.accept_poor_fit, progress)
                    found = STAGES[p.stage](context, pipe.settings, tmp)
                found.warnings += [
                    m
                    for m in dict.fromkeys(
                        str(w.message) for w in caught if not issubclass(w.category, DeprecationWarning)
                    )
                    if m not in found.warnings
                ]
            seconds = time.perf_counter() - start
            record = {
                "stage": p.stage,
                "key": p.key,
                "components": components[p.stage],
                "files": files[p.stage],
                "reason": p.reason,
                "seconds": seconds,
                "finished_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "versions": versions(),
                "settings": pipe.settings.get(p.stage, {}),
            }
            if found is not None:
                record.update(
                    metrics=found.metrics, warnings=found.warnings, figures=found.figures, tables=found.tables
                )
            else:  # the report is published beside the stage folders; its record keeps its checksum
                record["report_html_sha256"] = report_sha256
                os.replace(tmp / "report.html", out / "report.html")
            write_json(tmp / "stage.json", record)
        result.status[p.stage] = "ran"
        result.seconds[p.stage] = seconds
        say(f"{step}: done in {seconds:.1f} s")
    return keys


def versions() -> dict:
    """Versions of Python, mrdesign and the libraries the results depend on."""
    from importlib import metadata

    found = {"python": platform.python_version(), "mrdesign": __version__}
    for dist in (
        "numpy",
        "scipy",
        "scikit-fem",
        "gmsh",
        "numba",
        "pandas",
        "matplotlib",
        "dask",
        "distributed",
        "pyarrow",
    ):
        try:
            found[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            pass
    return found
