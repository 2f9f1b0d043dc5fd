"""Hostile input to every command: classify each outcome (issue 13).

Feeds a representative list of bad inputs — malformed and wrong-typed TOML, out-of-range, non-finite and
unit-typo values in the machine, damper, gains, pipeline, sweep and study files, bad test CSVs, UTF-16,
Latin-1 and binary files, folders for files, absurd options — to the ``mrdesign`` commands, each as its own
subprocess in a fresh temporary folder, and classifies the outcome:

- ``clear``: exit 2 with one ``error:`` message and no traceback (what every case here should give);
- ``traceback``: a Python traceback;
- ``hang``: still running at the timeout (the input was accepted and the work went on, or it never ends);
- ``exit 0``: accepted, a result written from bad input;
- ``exit N``: any other exit code;
- ``correct``: a case whose right answer is a result (``expect="ok"``: a good CAD export, a safe re-run) ran
  with exit 0 and passed its check;
- ``unsafe``: the case's check found harm whatever the exit code: a command of the file ran, a file was
  written outside the output folder, a user's file was lost or changed, or a result is silently wrong.

Cases of the later categories live in ``benchmarks/bad_inputs_<topic>.py``, each module with its own
``cases()``; they are collected here after the built-in ones.

Usage::

    python benchmarks/bad_inputs.py [--timeout 60] [--jobs 3] [--json results.json] [--only SUBSTRING]

The table printed groups the cases by category. Run it against another checkout by putting its ``src`` first
on ``PYTHONPATH``. ``tests/test_bad_inputs.py`` runs the cases marked fast in-process and fails on any
traceback or any case that is not a clear error.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Callable

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "src" / "mrdesign"
MACHINE = (DATA / "machine" / "data" / "reference-machine.toml").read_text()
DAMPER = (DATA / "damper" / "data" / "spencer1997.toml").read_text()
GAINS = (DATA / "control" / "data" / "gains.toml").read_text()
PIPELINE = (ROOT / "pipelines" / "washer-case-study.toml").read_text().replace('"../geometry/washer.toml"', '"washer"')
SWEEP = (ROOT / "pipelines" / "washer-gap-turns.toml").read_text().replace('"../geometry/washer.toml"', '"washer"')
MSWEEP = (ROOT / "pipelines" / "unbalance-sweep.toml").read_text()
STUDY = (ROOT / "pipelines" / "washer-optimize.toml").read_text().replace('"../geometry/washer.toml"', '"washer"')


def tests_csv(rows=400, column_edit=None) -> str:
    """A plausible measured-test table (two sinusoidal tests), optionally with one column's cells edited."""
    import math

    lines = ["test,t_s,x_m,F_N,V_V"]
    for test, volts in (("a", 0.0), ("b", 2.0)):
        for i in range(rows // 2):
            t = i * 0.002
            x = 0.01 * math.sin(2 * math.pi * 2.5 * t)
            f = (300 + 400 * volts) * math.tanh(50 * 0.157 * math.cos(2 * math.pi * 2.5 * t))
            lines.append(f"{test},{t!r},{x!r},{f!r},{volts!r}")
    text = "\n".join(lines) + "\n"
    return column_edit(text) if column_edit else text


def edit_once(text, old, new) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


@dataclass
class Case:
    """One hostile input: the command line (``{d}`` is the case's folder) and the files it needs."""

    category: str
    name: str
    argv: list
    files: dict = field(default_factory=dict)  # name -> str (UTF-8) or bytes; a name ending in "/" is a folder
    fast: bool = True  # refused before any work: the in-process test runs it
    expect: str = "clear"  # "clear": a clear error (exit 2); "ok": a correct result (exit 0)
    # after the run: check(folder, returncode, stderr) -> None, or what harm was found (a marker file a
    # command wrote, a user's file lost, a wrong number)
    check: Callable[[Path, int, str], str | None] | None = None

    def materialise(self, folder: Path) -> list:
        for name, content in self.files.items():
            path = folder / name
            if name.endswith("/"):
                path.mkdir(parents=True, exist_ok=True)
            elif isinstance(content, bytes):
                path.write_bytes(content)
            else:
                path.write_text(content)
        return [a.replace("{d}", str(folder)) for a in self.argv]


UTF16 = "name = 'x'\n".encode("utf-16")
LATIN1 = "# caf\xe9\n[parameters]\n".encode("latin-1")
BINARY = bytes(range(256)) * 4


def _toml_cases(category, option, base, command, edits, extra=(), out="--out"):
    """Cases of one TOML input: each edit of the base file, plus the non-text and misplaced-file cases."""
    cases = []
    argv = [*command, option, "{d}/f.toml", *extra, out, "{d}/o"] if option else None
    for name, (old, new) in edits.items():
        text = base + new if old is None else edit_once(base, old, new)
        a = argv or [*command, "{d}/f.toml", *extra, out, "{d}/o"]
        cases.append(Case(category, name, a, {"f.toml": text}))
    a = argv or [*command, "{d}/f.toml", *extra, out, "{d}/o"]
    for name, content in (
        ("UTF-16 file", UTF16),
        ("Latin-1 file", LATIN1),
        ("binary file", BINARY),
        ("empty file", ""),
        ("malformed TOML", "[section\nkey = = 1\n"),
    ):
        cases.append(Case(category, name, a, {"f.toml": content}))
    cases.append(Case(category, "folder for the file", [x.replace("{d}/f.toml", "{d}/dir") for x in a], {"dir/": None}))
    cases.append(Case(category, "missing file", [x.replace("{d}/f.toml", "{d}/none.toml") for x in a]))
    return cases


MACHINE_EDITS = {
    "mass as text": ("mass = 22.0", 'mass = "heavy"'),
    "negative mass": ("mass = 22.0", "mass = -22.0"),
    "NaN mass": ("mass = 22.0", "mass = nan"),
    "inf stiffness": ("k_normal = 5.0e5", "k_normal = inf"),
    "cabinet size in mm": ("size = [0.60, 0.85, 0.58]", "size = [600, 850, 580]"),
    "tub mass in g": ("mass = 49.5", "mass = 49500.0"),
    "integer above 2^63": ("mass = 22.0", "mass = 99999999999999999999999"),
    "unknown key": ("[tub]", "[tub]\ncolour = 'white'"),
    "unknown section": (None, "\n[motor]\npower = 1\n"),
    "negative rpm": ("rpm = [0.0, 93.0, 93.0, 1000.0, 1000.0]", "rpm = [0.0, 93.0, -93.0, 1000.0, 1000.0]"),
    "rpm typo 1e6": ("rpm = [0.0, 93.0, 93.0, 1000.0, 1000.0]", "rpm = [0.0, 93.0, 93.0, 1e6, 1e6]"),
    "spin profile 1e9 s": ("t = [0.0, 10.0, 20.0, 60.0, 90.0]", "t = [0.0, 10.0, 20.0, 60.0, 1e9]"),
    "empty spin profile": ("t = [0.0, 10.0, 20.0, 60.0, 90.0]", "t = []"),
    "feet positions 2-D": ("positions = [[0.27, -0.47, 0.25],", "positions = [[0.27, -0.47],"),
    "damper model number": ('model = "boucwen"', "model = 5"),
    "friction 100": ("mu_static = 0.4", "mu_static = 100.0"),
    "unbalance list of text": ("mass = 0.5 ", "mass = ['a', 'b'] "),
    "clearance 0": ("tub_cabinet_clearance = 0.028", "tub_cabinet_clearance = 0.0"),
    "section as number": ("[command]\nv_min = 0.0\nv_max = 2.25", "command = 3"),
    "bool for number": ("mass = 22.0", "mass = true"),
}
DAMPER_EDITS = {
    "negative c0a": ("c0a = 2100.0", "c0a = -1.0"),
    "c0a in N s/cm typo": ("c0a = 2100.0", "c0a = 2.1e10"),
    "n = 50": ("n = 2.0", "n = 50.0"),
    "eta NaN": ("eta = 190.0", "eta = nan"),
    "gamma text": ("gamma = 3.63e6", "gamma = 'big'"),
    "alpha_a inf": ("alpha_a = 14000.0", "alpha_a = inf"),
    "unknown key": ("A = 301.0", "A = 301.0\nB = 1.0"),
    "missing k0": ("k0 = 4690.0", ""),
    "v_max 1e6": ("v_max = 2.25", "v_max = 1e6"),
    "v_max below v_min": ("v_max = 2.25", "v_max = -1.0"),
    "x0 and f0": ("x0 = 0.143", "x0 = 0.143\nf0 = 71.5"),
    "unknown section": (None, "\n[extra]\na = 1\n"),
    "parameters as list": ("[parameters]", "parameters = [1]\n[parametersx]"),
}
GAINS_EDITS = {
    "kp text": ("kp = 314.0", 'kp = "x"'),
    "negative ki": ("ki = 18.85", "ki = -1.0"),
    "kp inf": ("kp = 314.0", "kp = inf"),
    "unknown signal": ('signal = "stroke"\nsetpoint = 0.000587', 'signal = "foo"\nsetpoint = 0.000587'),
    "unknown key": ("ki = 18.85", "ki = 18.85\ngain = 3.0"),
    "setpoint 1e3 (mm for m)": ("setpoint = 0.000587", "setpoint = 587.0"),
    "unknown section": (None, "\n[fuzzy]\nkp = 1\n"),
    "section as number": (None, "\n[x]\n"),
}
PIPELINE_EDITS = {
    "unknown key": ("jobs = 2", "jobs = 2\nspeed = 3"),
    "seed -1": ("seed = 0", "seed = -1"),
    "jobs 0": ("jobs = 2", "jobs = 0"),
    "jobs text": ("jobs = 2", "jobs = 'two'"),
    "frequency 2500 Hz": ("frequencies_Hz = [2.5]", "frequencies_Hz = [2500.0]"),
    "name with ..": ('name = "washer-case-study"', 'name = "../../elsewhere"'),
    "name as number": ('name = "washer-case-study"', "name = 5"),
    "unknown case": ('cases = ["off", "on", "pi", "pid"]', 'cases = ["off", "warp"]'),
    "duration 1e9 s": ("# duration_s = 90", "duration_s = 1e9"),
    "rtol 1": ('bearing = "revolute"\n# duration_s', 'rtol = 1.0\nbearing = "revolute"\n# duration_s'),
    "zero grid step": ('velocities_m_s = "-0.25:0.25:0.0125"', 'velocities_m_s = "-0.25:0.25:0"'),
    "grid of 1e9 points": ('velocities_m_s = "-0.25:0.25:0.0125"', 'velocities_m_s = "0:1:1e-9"'),
    "NaN current": ("test_currents_A = [0.0, 0.5, 1.0]", "test_currents_A = [0.0, nan]"),
    "current 1000 A": ("test_currents_A = [0.0, 0.5, 1.0]", "test_currents_A = [0.0, 1000.0]"),
    "unknown design": ('geometry = "washer"', 'geometry = "no-such-design"'),
    "design as number": ('geometry = "washer"', "geometry = 5"),
    "control rate 0": ("jobs = 2", "jobs = 2\ncontrol_rate_Hz = 0.0"),
    "max_nfev 1e12": ("seed = 0", "seed = 0\nmax_nfev = 1000000000000"),
}
SWEEP_EDITS = {
    "combine unknown": ("[parameters]", 'combine = "cross"\n[parameters]'),
    "empty parameters": (
        '"gap.height" = [0.0006, 0.0007, 0.0008, 0.0009, 0.0010, 0.0011]   # m\n"coil.turns" = [150, 200, 250, 300]',
        "",
    ),
    "parameter not a list": ('"coil.turns" = [150, 200, 250, 300]', '"coil.turns" = 150'),
    "reference velocity -1": ("reference_velocity_m_s = 0.1", "reference_velocity_m_s = -1.0"),
    "unknown kind": ('name = "washer-gap-turns"', 'name = "washer-gap-turns"\nkind = "x"'),
    "name with /": ('name = "washer-gap-turns"', 'name = "a/../../b"'),
    "currents 1e6 A": ("currents_A = [0.0, 1.0]", "currents_A = [0.0, 1e6]"),
    "grid of 1e12 points": (
        '"coil.turns" = [150, 200, 250, 300]',
        "\n".join(f'"coil.x{i}" = [{", ".join(["1"] * 40)}]' for i in range(8)),
    ),
}
MSWEEP_EDITS = {
    "duration -1": ('bearing = "revolute"', 'bearing = "revolute"\nduration_s = -1.0'),
    "bearing unknown": ('bearing = "revolute"', 'bearing = "ball"'),
    "unknown controller": ('controller = ["off", "on", "pi"]', 'controller = ["off", "warp"]'),
    "rtol text": ('bearing = "revolute"', 'bearing = "revolute"\nrtol = "tight"'),
}
STUDY_EDITS = {
    "bounds reversed": ('"gap.height" = [0.0006, 0.0012]', '"gap.height" = [0.0012, 0.0006]'),
    "bounds NaN": ('"gap.height" = [0.0006, 0.0012]', '"gap.height" = [nan, 0.0012]'),
    "popsize 0": ("[search]", "[search]\npopsize_x = 1"),
    "objective unknown": ("[objective]", "[objectivex]"),
    "constraint below": ("force_on_N = {min = 150.0}", "force_on_N = {below = 150.0}"),
    "name with ..": ('name = "washer-optimize"', 'name = "../x"'),
}


def _cell(row, column, value):
    """An edit of a test table: data row ``row`` (from 1), ``column``, set to the text ``value``."""

    def edit(text):
        lines = text.splitlines()
        cols = lines[0].split(",")
        cells = lines[row].split(",")
        cells[cols.index(column)] = value
        lines[row] = ",".join(cells)
        return "\n".join(lines) + "\n"

    return edit


def _column(column, value):
    """An edit of a test table: every data row's ``column`` set to the text ``value``."""

    def edit(text):
        lines = text.splitlines()
        k = lines[0].split(",").index(column)
        rows = [line.split(",") for line in lines[1:]]
        return "\n".join([lines[0]] + [",".join(r[:k] + [value] + r[k + 1 :]) for r in rows]) + "\n"

    return edit


CSV_EDITS = {
    "missing column": lambda t: (
        "\n".join(",".join(row.split(",")[:3] + row.split(",")[4:]) for row in t.splitlines()) + "\n"
    ),
    "text in F_N": _cell(5, "F_N", "abc"),
    "NaN force in every row": _column("F_N", "nan"),  # one empty or NaN cell is a dropout, left out
    "inf time": _cell(3, "t_s", "inf"),
    "time backwards": _cell(4, "t_s", "0.001"),
    "negative voltage": lambda t: t.replace(",2.0\n", ",-2.0\n"),
    "force 1e12 N": _cell(9, "F_N", "1e12"),
    "empty test id": _cell(11, "test", ""),
    "header only": lambda t: t.splitlines()[0] + "\n",
    "two samples": lambda t: "\n".join(t.splitlines()[:3]) + "\n",
    "unknown separator": lambda t: t.replace(",", "|"),
}


def cases() -> list:
    """Every case, in category order."""
    out = []
    out += _toml_cases("machine file", "--machine", MACHINE, ["machine", "--modes"], MACHINE_EDITS)
    out += _toml_cases("damper file", "--damper", DAMPER, ["machine", "--modes"], DAMPER_EDITS)
    out += _toml_cases(
        "gains file", "--gains", GAINS, ["machine", "--controller", "pi", "--duration", "0.2"], GAINS_EDITS
    )
    out += _toml_cases("pipeline file", None, PIPELINE, ["run"], PIPELINE_EDITS, extra=["--dry-run"])
    out += _toml_cases("sweep file", None, SWEEP, ["sweep"], SWEEP_EDITS, extra=["--scheduler", "in-process"])
    out += [
        c
        for c in _toml_cases(
            "machine sweep file", None, MSWEEP, ["sweep"], MSWEEP_EDITS, extra=["--scheduler", "in-process"]
        )
    ][: len(MSWEEP_EDITS)]
    out += _toml_cases("study file", None, STUDY, ["optimize"], STUDY_EDITS, extra=["--scheduler", "in-process"])
    fit = ["fit", "--data", "{d}/t.csv", "--out", "{d}/o/d.toml"]
    for name, edit in CSV_EDITS.items():
        out.append(Case("test CSV", name, fit, {"t.csv": tests_csv(column_edit=edit)}))
    for name, content in (
        ("UTF-16 CSV", tests_csv().encode("utf-16")),
        ("Latin-1 CSV", LATIN1),
        ("binary CSV", BINARY),
        ("empty CSV", ""),
    ):
        out.append(Case("test CSV", name, fit, {"t.csv": content}))
    out.append(
        Case("test CSV", "folder for the CSV", ["fit", "--data", "{d}/dir", "--out", "{d}/o/d.toml"], {"dir/": None})
    )
    m = ["machine"]
    options = [
        ("machine --duration 1e7", m + ["--duration", "1e7"]),
        ("machine --duration -1", m + ["--duration", "-1"]),
        ("machine --duration nan", m + ["--duration", "nan"]),
        ("machine --output-rate 1e9", m + ["--output-rate", "1e9", "--duration", "1"]),
        ("machine --output-rate 0", m + ["--output-rate", "0", "--duration", "1"]),
        ("machine --control-rate 0", m + ["--controller", "pi", "--control-rate", "0", "--duration", "1"]),
        ("machine --control-rate 1e9", m + ["--controller", "pi", "--control-rate", "1e9", "--duration", "1"]),
        ("machine --seed -1", m + ["--controller", "pi", "--seed", "-1", "--duration", "1"]),
        ("machine --delay -1", m + ["--controller", "pi", "--delay", "-1", "--duration", "1"]),
        ("machine --jobs 0", m + ["--compare", "off,on", "--jobs", "0", "--duration", "1"]),
        ("machine --rtol 10", m + ["--rtol", "10", "--duration", "1"]),
        ("machine --voltage nan", m + ["--voltage", "nan", "--duration", "1"]),
        ("machine --voltage 1e3", m + ["--voltage", "1e3", "--duration", "1"]),
        ("machine --out an existing file", m + ["--duration", "1", "--out", "{d}/file"]),
        ("machine --out unwritable", m + ["--duration", "1", "--out", "/proc/mrdesign-out"]),
        ("machine --noise text", m + ["--controller", "pi", "--noise", "stroke_m=abc", "--duration", "1"]),
        ("fit --seed -1", ["fit", "--data", "{d}/t.csv", "--seed", "-1", "--out", "{d}/o/d.toml"]),
        ("fit --settle 5", ["fit", "--data", "{d}/t.csv", "--settle", "5", "--out", "{d}/o/d.toml"]),
        ("fit --eta 0", ["fit", "--data", "{d}/t.csv", "--eta", "0", "--out", "{d}/o/d.toml"]),
        ("fit --max-nfev 0", ["fit", "--data", "{d}/t.csv", "--max-nfev", "0", "--out", "{d}/o/d.toml"]),
        ("fit --current-max -1", ["fit", "--data", "{d}/t.csv", "--current-max", "-1", "--out", "{d}/o/d.toml"]),
        ("fit --out an existing file", ["fit", "--data", "{d}/t.csv", "--out", "{d}/file"]),  # was: a folder (0.1)
        ("fit --out unwritable", ["fit", "--data", "{d}/t.csv", "--out", "/proc/mrdesign/d.toml"]),
        ("fit --cache an existing file", ["fit", "--cache", "{d}/file", "--out", "{d}/o/d.toml"]),
        ("tune --budget 0", ["tune", "--controller", "pi", "--budget", "0", "--out", "{d}/g.toml"]),
        ("tune --weight nan", ["tune", "--controller", "pi", "--weight", "nan", "--out", "{d}/g.toml"]),
        ("tune --seed -1", ["tune", "--controller", "pi", "--seed", "-1", "--budget", "1", "--out", "{d}/g.toml"]),
        ("tune --duration 1e9", ["tune", "--controller", "pi", "--duration", "1e9", "--out", "{d}/g.toml"]),
        ("tune --out unwritable", ["tune", "--controller", "pi", "--budget", "1", "--out", "/proc/m/g.toml"]),
        ("run --out an existing file", ["run", "{d}/p.toml", "--out", "{d}/file"]),
        ("sweep --workers 0", ["sweep", "{d}/s.toml", "--workers", "0", "--out", "{d}/o"]),
        ("sweep --out an existing file", ["sweep", "{d}/s.toml", "--scheduler", "in-process", "--out", "{d}/file"]),
        (
            "optimize --out an existing file",
            ["optimize", "{d}/st.toml", "--scheduler", "in-process", "--out", "{d}/file"],
        ),
        ("fem --out an existing file", ["fem", "--out", "{d}/file"]),
        ("map --cache an existing file", ["map", "--cache", "{d}/file", "--out", "{d}/o"]),
    ]
    files = {
        "t.csv": tests_csv(),
        "file": "a file, not a folder\n",
        "p.toml": PIPELINE,
        "s.toml": SWEEP,
        "st.toml": STUDY,
    }
    for name, argv in options:
        out.append(Case("command-line option", name, argv, dict(files)))
    return out + topic_cases()


def topic_cases() -> list:
    """The cases of every ``bad_inputs_<topic>.py`` beside this file, in name order."""
    import importlib

    here = Path(__file__).resolve().parent
    if str(here) not in sys.path:
        sys.path.insert(0, str(here))
    found = []
    for module in sorted(here.glob("bad_inputs_*.py")):
        found += importlib.import_module(module.stem).cases()
    return found


def classify(returncode, stderr: str, timed_out: bool, expect: str = "clear", harm: str | None = None) -> str:
    """The outcome class of one run (see the module docstring); ``harm`` is what the case's check found."""
    if harm:
        return "unsafe"
    if timed_out:
        return "hang"
    if "Traceback (most recent call last)" in stderr:
        return "traceback"
    if returncode == 2 and "error" in stderr:
        return "clear"
    if returncode == 0 and expect == "ok":
        return "correct"
    return f"exit {returncode}"


def run_case(case: Case, timeout: float) -> dict:
    """Run one case as a subprocess in a fresh folder; its outcome, time and the last line of stderr."""
    with tempfile.TemporaryDirectory(prefix="mrdesign-bad-") as tmp:
        argv = case.materialise(Path(tmp))
        start = time.perf_counter()
        env = {**os.environ, "PYTHONWARNINGS": "ignore", "MPLBACKEND": "Agg"}
        try:
            proc = subprocess.run(
                [sys.executable, "-m", "mrdesign", *argv],
                cwd=tmp,
                capture_output=True,
                text=True,
                timeout=timeout,
                env=env,
                errors="replace",
            )
            code, err, timed_out = proc.returncode, proc.stderr, False
        except subprocess.TimeoutExpired as exc:
            code, timed_out = None, True
            err = exc.stderr.decode(errors="replace") if isinstance(exc.stderr, bytes) else (exc.stderr or "")
        harm = case.check(Path(tmp), code, err) if case.check else None
    lines = [line for line in err.strip().splitlines() if line.strip()]
    return {
        "category": case.category,
        "case": case.name,
        "outcome": classify(code, err, timed_out, case.expect, harm),
        "seconds": round(time.perf_counter() - start, 2),
        "message": harm or (lines[-1][:300] if lines else ""),
    }


def table(results: list) -> str:
    """The outcome counts per category as a Markdown table."""
    kinds = ["clear", "correct", "unsafe", "traceback", "hang", "exit 0"]
    other = sorted({r["outcome"] for r in results} - set(kinds))
    header = ["category", "tried", *kinds, *other]
    rows = []
    for category in dict.fromkeys(r["category"] for r in results):
        counts = Counter(r["outcome"] for r in results if r["category"] == category)
        rows.append([category, str(sum(counts.values())), *(str(counts.get(k, 0)) for k in kinds + other)])
    counts = Counter(r["outcome"] for r in results)
    rows.append(["**all**", str(len(results)), *(str(counts.get(k, 0)) for k in kinds + other)])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds before a case counts as a hang")
    parser.add_argument("--jobs", type=int, default=3, help="cases run at once")
    parser.add_argument("--json", default=None, help="write every outcome to this JSON file")
    parser.add_argument("--only", default=None, help="only the cases whose category or name contains this")
    args = parser.parse_args(argv)
    todo = [c for c in cases() if not args.only or args.only in c.category or args.only in c.name]
    with ThreadPoolExecutor(args.jobs) as pool:
        results = list(pool.map(lambda c: run_case(c, args.timeout), todo))
    for r in results:
        if r["outcome"] not in ("clear", "correct"):
            print(f"{r['outcome']:>10}  {r['category']}: {r['case']} ({r['seconds']} s)  {r['message']}")
    print()
    print(table(results))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
