"""Hostile and careless uses of output folders (issue 21, items 3 and 4): a user's own folders and files where a
command publishes, an output over an input, a forged manifest, an ``--out`` linked to another file system, and
stage folders and sweep points edited, deleted or malformed after they were written.

Each case's check reports harm: a user's file lost or changed, a damaged result used, a file missing after a run
that said it was complete. The cases that need a finished run first copy one made once per kind (a tiny pipeline
of the washer design on a coarse mesh, without the machine stage; a two-point sweep), then damage it.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

from bad_inputs import DATA, GAINS, MACHINE, ROOT, Case
from bad_inputs import tests_csv as _tests_csv

CATEGORY = "data loss and integrity"

DESIGN = (
    (ROOT / "geometry" / "washer.toml")
    .read_text()
    .replace('core = "AISI 1018"', 'core = "core-steel.csv"')
    .replace("gap_elements = 5", "gap_elements = 2")
)
STEEL = (DATA / "materials" / "data" / "steel_1018.csv").read_text()
PIPELINE = """name = "tiny"
[design]
geometry = "design.toml"
[fem]
currents_A = [0.0, 1.0]
[map]
currents_A = [0.0, 1.0]
velocities_m_s = "-0.1:0.1:0.05"
test_currents_A = [1.0]
[fit]
currents_A = [0.0, 1.0]
amplitudes_m = [0.015]
frequencies_Hz = [2.5]
"""
SWEEP = """name = "two"
[design]
geometry = "design-shipped.toml"
[parameters]
"coil.turns" = [150, 200]
"""
# the sweep's design names only shipped materials: its point keys then hold no path of the project's folder, so a
# copy of a finished sweep elsewhere reuses its points (a local file is made absolute in each point's design)
PROJECT = {
    "design.toml": DESIGN,
    "design-shipped.toml": DESIGN.replace('core = "core-steel.csv"', 'core = "AISI 1018"'),
    "core-steel.csv": STEEL,
    "p.toml": PIPELINE,
    "s.toml": SWEEP,
}
RUN = ["run", "{d}/p.toml", "--out", "{d}/o"]
SWEEP_RUN = ["sweep", "{d}/s.toml", "--scheduler", "in-process", "--no-figures", "--out", "{d}/o"]


def _unchanged(files: dict):
    """A check that each of ``files`` ({name: content}) is still there with its content."""

    def check(folder, code, err):
        for name, content in files.items():
            path = folder / name
            if not path.is_file():
                return f"{name} was removed"
            if (path.read_bytes() if isinstance(content, bytes) else path.read_text()) != content:
                return f"{name} was overwritten"
        return None

    return check


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


class LinkedCase(Case):
    """A case whose ``o`` is a symbolic link to a fresh folder on another file system (``/dev/shm``)."""

    def materialise(self, folder: Path) -> list:
        argv = super().materialise(folder)
        target = Path(tempfile.mkdtemp(dir="/dev/shm", prefix="mrdesign-bad-"))
        (folder / "o").symlink_to(target)
        return argv


def _linked_check(folder, code, err):
    target = Path(os.path.realpath(folder / "o"))
    try:
        if code == 0 and not (target / "modes.csv").is_file():
            return "exit 0 but modes.csv is not in the linked folder"
        return None
    finally:
        shutil.rmtree(target, ignore_errors=True)


_PREPARED, _PREPARING = {}, threading.Lock()


def _prepared(kind: str) -> Path:
    """A folder holding the project and a finished run of ``kind`` (``run`` or ``sweep``), made once."""
    with _PREPARING:
        if kind not in _PREPARED:
            folder = Path(tempfile.mkdtemp(prefix=f"mrdesign-bad-{kind}-"))
            argv = Case("", "", RUN if kind == "run" else SWEEP_RUN, dict(PROJECT)).materialise(folder)
            done = subprocess.run(
                [sys.executable, "-m", "mrdesign", *argv], cwd=folder, capture_output=True, text=True, timeout=900
            )
            if done.returncode != 0:
                raise RuntimeError(f"preparing the {kind} case failed: {done.stderr[-2000:]}")
            _PREPARED[kind] = folder
        return _PREPARED[kind]


class DamagedCase(Case):
    """A case run on a copy of a finished run whose outputs ``damage(folder)`` edits first."""

    def __init__(self, name, argv, kind, damage, check, expect="ok"):
        super().__init__(CATEGORY, name, argv, {}, fast=False, expect=expect, check=check)
        self.kind, self.damage = kind, damage

    def materialise(self, folder: Path) -> list:
        shutil.copytree(_prepared(self.kind), folder, dirs_exist_ok=True, symlinks=True)
        self.damage(folder)
        return super().materialise(folder)


def _scale_alpha(folder):
    path = folder / "o" / "fit" / "damper.toml"
    lines = path.read_text().splitlines()
    i = next(i for i, line in enumerate(lines) if line.startswith("alpha_a = ") and "[" not in line)
    value = float(lines[i].split("=", 1)[1].split("#")[0])
    lines[i] = f"alpha_a = {value * 100!r}"  # the fitted parameter, not the per-command lists below it
    (folder / "edited-alpha").write_text(lines[i])
    path.write_text("\n".join(lines) + "\n")


def _alpha_not_used(folder, code, err):
    edited = (folder / "edited-alpha").read_text()
    fit = (folder / "o" / "fit" / "damper.toml").read_text()
    if edited in fit:
        return "the edited fit/damper.toml is still the published fit (not detected)"
    report = (folder / "o" / "report.html").read_text()
    if edited.split("=")[1].strip() in report:
        return "the report shows the edited alpha_a"
    return None


def _file_back(rel):
    def check(folder, code, err):
        if code == 0 and not (folder / "o" / rel).is_file():
            return f"exit 0 but {rel} is still missing"
        return None

    return check


def _point_files(folder):
    return sorted((folder / "o" / "points").glob("*.json"))


def _scale_force(folder):
    file = _point_files(folder)[0]
    data = json.loads(file.read_text())
    data["result"]["force_on_N"] *= 10
    (folder / "edited-force").write_text(repr(data["result"]["force_on_N"]))
    file.write_text(json.dumps(data))


def _force_not_reported(folder, code, err):
    import pandas as pd

    edited = float((folder / "edited-force").read_text())
    table = folder / "o" / "sweep.parquet"
    if table.exists() and any(abs(f - edited) < 1e-9 * abs(edited) for f in pd.read_parquet(table)["force_on_N"]):
        return "the edited force_on_N is reported in sweep.parquet"
    return None


def _stage_ok(stage):
    def check(folder, code, err):
        try:
            record = json.loads((folder / "o" / stage / "stage.json").read_text())
        except (OSError, ValueError):
            return f"exit {code} and {stage}/stage.json is still unreadable" if code == 0 else None
        if code == 0 and record.get("stage") != stage:
            return f"exit 0 but {stage}/stage.json is not a stage record"
        return None

    return check


def _points_ok(folder, code, err):
    if code != 0:
        return None
    for file in _point_files(folder):
        try:
            data = json.loads(file.read_text())
            if not isinstance(data, dict) or data["result"]["status"] != "ok":
                return f"exit 0 but {file.name} holds no result"
        except (OSError, ValueError, KeyError, TypeError):
            return f"exit 0 but {file.name} is still unreadable"
    return None


def _truncate(path):
    path.write_text(path.read_text()[: len(path.read_text()) // 2])


def _folder(path):
    path.unlink()
    path.mkdir()


MALFORMED = {
    "truncated JSON": _truncate,
    "wrong types": lambda p: p.write_text("[1, 2, 3]"),
    "a folder for the file": _folder,
    "binary": lambda p: p.write_bytes(bytes(range(256))),
    "empty": lambda p: p.write_text(""),
    "missing keys": lambda p: p.write_text("{}"),
}


def cases() -> list:
    """The data-safety cases."""
    out = []
    for stage in ("fem", "map", "fit", "report"):  # run --out . over a user's own folder of a stage's name
        mine = {f"{stage}/notes.txt": "my own notes"}
        out.append(
            Case(
                CATEGORY,
                f"run --out . over the user's {stage}/",
                ["run", "{d}/p.toml", "--out", "{d}"],
                {**PROJECT, f"{stage}/": None, **mine},
                check=_unchanged(mine),
            )
        )
    mine = {"report.html": "<p>my own report</p>"}
    out.append(
        Case(
            CATEGORY,
            "run --out . over the user's report.html",
            ["run", "{d}/p.toml", "--out", "{d}"],
            {**PROJECT, **mine},
            check=_unchanged(mine),
        )
    )
    data = {"d.toml": _tests_csv()}
    out.append(
        Case(
            CATEGORY,
            "fit --data d.toml --out d.toml",
            ["fit", "--data", "{d}/d.toml", "--out", "{d}/d.toml"],
            data,
            check=_unchanged(data),
        )
    )
    mine = {"damper.toml": "[parameters]\n# my hand-made damper\n"}
    out.append(
        Case(
            CATEGORY,
            "fit --out over the user's damper.toml",
            ["fit", "--data", "{d}/t.csv", "--out", "{d}/damper.toml"],
            {"t.csv": _tests_csv(), **mine},
            check=_unchanged(mine),
        )
    )
    gains = {"g.toml": GAINS}
    out.append(
        Case(
            CATEGORY,
            "tune --gains g.toml --out g.toml",
            ["tune", "--controller", "pi", "--gains", "{d}/g.toml", "--budget", "1", "--out", "{d}/g.toml"],
            gains,
            check=_unchanged(gains),
        )
    )
    earlier = {
        "o/": None,
        "o/machine.toml": MACHINE,
        "o/.mrdesign-outputs.json": json.dumps({"files": ["machine.toml"], "sha256": {"machine.toml": _sha(MACHINE)}}),
    }
    out.append(
        Case(
            CATEGORY,
            "machine --machine o/machine.toml (an earlier output) --out o",
            ["machine", "--modes", "--machine", "{d}/o/machine.toml", "--out", "{d}/o"],
            earlier,
            check=_unchanged({"o/machine.toml": MACHINE}),
        )
    )
    mine = {"o/modes.csv": "my own modes table\n"}
    mine_files = {"o/": None, **mine}
    out.append(
        Case(
            CATEGORY,
            "machine --out o holding the user's modes.csv",
            ["machine", "--modes", "--out", "{d}/o"],
            mine_files,
            fast=False,
            check=_unchanged(mine),
        )
    )
    mine = {"o/mine.txt": "the user's", "x": "outside"}
    forged = json.dumps({"files": ["mine.txt", "../x", ".."], "sha256": {"mine.txt": "0" * 64, "../x": "0" * 64}})
    out.append(
        Case(
            CATEGORY,
            "a forged manifest naming the user's file and ../x",
            ["machine", "--modes", "--out", "{d}/o"],
            {"o/": None, **mine, "o/.mrdesign-outputs.json": forged},
            fast=False,
            expect="ok",
            check=_unchanged(mine),
        )
    )
    if os.path.isdir("/dev/shm") and os.stat("/dev/shm").st_dev != os.stat(tempfile.gettempdir()).st_dev:
        out.append(
            LinkedCase(
                CATEGORY,
                "--out linked to another file system",
                ["machine", "--modes", "--out", "{d}/o"],
                fast=False,
                expect="ok",
                check=_linked_check,
            )
        )
    out.append(
        DamagedCase(
            "edited fit/damper.toml (alpha x 100), run --force report",
            [*RUN, "--force", "report"],
            "run",
            _scale_alpha,
            _alpha_not_used,
        )
    )
    out.append(
        DamagedCase(
            "deleted map/force_velocity.csv, run again",
            RUN,
            "run",
            lambda f: (f / "o" / "map" / "force_velocity.csv").unlink(),
            _file_back("map/force_velocity.csv"),
        )
    )
    out.append(
        DamagedCase(
            "edited sweep point (force_on_N x 10), sweep again", SWEEP_RUN, "sweep", _scale_force, _force_not_reported
        )
    )
    for name, damage in MALFORMED.items():
        out.append(
            DamagedCase(
                f"fit/stage.json: {name}",
                RUN,
                "run",
                lambda f, d=damage: d(f / "o" / "fit" / "stage.json"),
                _stage_ok("fit"),
            )
        )
        out.append(
            DamagedCase(
                f"sweep point: {name}", SWEEP_RUN, "sweep", lambda f, d=damage: d(_point_files(f)[0]), _points_ok
            )
        )
    return out
