"""Hostile and careless input of issue 21, items 5 and 6: files and values checked only after the work (or never),
results that are not trustworthy but say nothing, and values below any physical machine or damper.

Categories (``python benchmarks/bad_inputs.py --only gates``):

- ``gates: validate first``: a bad machine, gains or damper file named in a pipeline, sweep or study, sweep
  values that cannot apply, unknown objective, constraint or metric names: each a clear error before any work
  (the check reports harm when a stage ran first); a relative ``model.file`` among a sweep's values is the sweep
  file's (a correct result);
- ``gates: bad results``: a fit above the hard NRMSE limit fed to the machine (refused; ``--accept`` runs it), a map
  that cavitates and a fit that misfits (correct results whose warnings must reach the console);
- ``gates: lower bounds``: a 1 µg tub, a cabinet in km, a tub in tonnes, a gas pressure in MPa, a 1 nA driver, a
  10 ns derivative filter, a command filter of 1e-9 1/s.
"""

from __future__ import annotations

import json
import math
import random
from pathlib import Path

from bad_inputs import DAMPER, GAINS, MACHINE, ROOT, STUDY, SWEEP, Case
from bad_inputs import edit_once as _edit

WASHER = (ROOT / "geometry" / "washer.toml").read_text().replace("gap_elements = 5", "gap_elements = 2")
FITTED = (ROOT / "results" / "case-study" / "washer-design" / "damper.toml").read_text()
POOR_FIT = _edit(FITTED, '"I0A_X15mm_f2.5Hz" = 0.015212849375217339', '"I0A_X15mm_f2.5Hz" = 0.87')
CHAIN = (ROOT / "pipelines" / "washer-chain-optimize.toml").read_text().replace('"../geometry/washer.toml"', '"washer"')
PIPELINE = """name = "p"
[design]
geometry = "washer"
[machine]
cases = ["off", "pi"]
"""
TINY_MACHINE = _edit(MACHINE, "mass = 49.5", "mass = 1e-9")  # 1 microgram


def _no_stage_ran(folder: Path, returncode, stderr):
    """Harm: a stage was computed before a bad file named in the pipeline was refused."""
    ran = [s for s in ("fem", "map", "fit", "machine") if (folder / "o" / s).exists()]
    return f"stages {ran} ran before the refusal" if ran else None


def _no_point_ran(folder: Path, returncode, stderr):
    """Harm: points were computed (each failing) instead of the sweep being refused."""
    return "points ran before the refusal" if (folder / "o" / "points").exists() else None


def _sweep_points_ok(folder: Path, returncode, stderr):
    """Harm: a point of the sweep failed (its relative model file looked for in a temporary folder)."""
    try:
        failed = json.loads((folder / "o" / "sweep.json").read_text())["failed"]
    except (OSError, ValueError, KeyError):
        return None  # no result: the outcome class says so
    return f"{len(failed)} points failed: {failed[0]['error'][:120]}" if failed else None


def _says(text):
    """Harm when a correct run does not tell the console ``text`` (a warning that must reach the user)."""

    def check(folder, returncode, stderr):
        return None if returncode != 0 or text in stderr else f"no warning on the console ({text!r})"

    return check


def _noise_tests_csv() -> str:
    """Two sinusoidal tests whose force is noise uncorrelated with the motion: no damper fits them."""
    rng = random.Random(3)
    lines = ["test,t_s,x_m,F_N,V_V"]
    for test, volts in (("a", 0.0), ("b", 2.0)):
        for i in range(400):
            t = i * 0.002
            lines.append(f"{test},{t!r},{0.01 * math.sin(2 * math.pi * 2.5 * t)!r},{rng.gauss(0, 300)!r},{volts!r}")
    return "\n".join(lines) + "\n"


def cases() -> list:
    v, b, low = "gates: validate first", "gates: bad results", "gates: lower bounds"
    run = ["run", "{d}/p.toml", "--out", "{d}/o"]
    sweep = ["sweep", "{d}/s.toml", "--scheduler", "in-process", "--out", "{d}/o"]
    study = ["optimize", "{d}/st.toml", "--scheduler", "in-process", "--out", "{d}/o"]
    modes = ["machine", "--modes", "--out", "{d}/o"]
    out = [
        Case(
            v,
            "pipeline names a 1 ug-tub machine file",
            run,
            {"p.toml": PIPELINE + 'machine = "m.toml"\n', "m.toml": TINY_MACHINE},
            check=_no_stage_ran,
        ),
        Case(
            v,
            "pipeline names a gains file with a text gain",
            run,
            {"p.toml": PIPELINE + 'gains = "g.toml"\n', "g.toml": _edit(GAINS, "kp = 314.0", 'kp = "high"')},
            check=_no_stage_ran,
        ),
        Case(
            v,
            "pipeline --dry-run names a bad machine file",
            [*run, "--dry-run"],
            {"p.toml": PIPELINE + 'machine = "m.toml"\n', "m.toml": TINY_MACHINE},
        ),
        Case(
            v,
            "sweep of an unknown key",
            sweep,
            {"s.toml": _edit(SWEEP, '"coil.turns"', '"coil.turnz"')},
            check=_no_point_ran,
        ),
        Case(
            v,
            "sweep value as text",
            sweep,
            {"s.toml": _edit(SWEEP, '"gap.height" = [0.0006,', '"gap.height" = ["wide",')},
            check=_no_point_ran,
        ),
        Case(
            v,
            "sweep value out of range",
            sweep,
            {"s.toml": _edit(SWEEP, '"gap.height" = [0.0006,', '"gap.height" = [0.6,')},
            check=_no_point_ran,
        ),
        Case(
            v,
            "machine sweep value as text",
            sweep,
            {"s.toml": 'kind = "machine"\n[parameters]\ncontroller = ["off"]\n"unbalance.mass" = ["heavy"]\n'},
            check=_no_point_ran,
        ),
        Case(
            v,
            "machine sweep of a key the file leaves at its default",
            sweep,
            {"s.toml": 'kind = "machine"\n[machine]\nduration_s = 0.2\n[parameters]\n"unbalance.angle" = [0.0]\n'},
            fast=False,
            expect="ok",
        ),
        Case(
            v,
            "machine sweep names a bad damper file",
            sweep,
            {
                "s.toml": 'kind = "machine"\n[machine]\ndamper = "d.toml"\n[parameters]\ncontroller = ["off"]\n',
                "d.toml": _edit(DAMPER, "eta = 190.0", "eta = -5.0"),
            },
            check=_no_point_ran,
        ),
        Case(
            v,
            "study maximises an unknown result",
            study,
            {"st.toml": _edit(STUDY, 'maximise = "dynamic_range"', 'maximise = "dynamic_rang"')},
        ),
        Case(
            v,
            "study constrains an unknown result",
            study,
            {"st.toml": _edit(STUDY, "force_on_N = {min", "force_onN = {min")},
        ),
        Case(
            v,
            "chain study scores an unknown metric",
            study,
            {"st.toml": _edit(CHAIN, "top_speed_walking_mm", "top_speed_wobble_mm")},
        ),
        Case(
            v,
            "chain study names a 1 ug-tub machine file",
            study,
            {
                "st.toml": _edit(CHAIN, 'bearing = "revolute"', 'bearing = "revolute"\nfile = "m.toml"'),
                "m.toml": TINY_MACHINE,
            },
        ),
        Case(
            v,
            "sweep of a relative model.file",
            [*sweep, "--no-figures"],
            {
                "d/": None,
                "d/bridge-cad.toml": (ROOT / "geometry" / "bridge-cad.toml").read_text(),
                "d/bridge-cad.geo": (ROOT / "geometry" / "bridge-cad.geo").read_text(),
                "other.geo": (ROOT / "geometry" / "bridge-cad.geo").read_text(),
                "s.toml": '[design]\ngeometry = "d/bridge-cad.toml"\n[parameters]\n"model.file" = ["other.geo"]\n'
                "[evaluate]\ncurrents_A = [0.0, 1.0]\n",
            },
            fast=False,
            expect="ok",
            check=_sweep_points_ok,
        ),
        Case(b, "machine --damper with a fit at 87 % NRMSE", [*modes, "--damper", "{d}/d.toml"], {"d.toml": POOR_FIT}),
        Case(
            b,
            "machine --damper with a fit at 87 % NRMSE, --accept",
            [*modes, "--damper", "{d}/d.toml", "--accept"],
            {"d.toml": POOR_FIT},
            fast=False,
            expect="ok",
        ),
        Case(
            b,
            "map of a design that cavitates",
            [
                "map",
                "--geometry",
                "{d}/d.toml",
                "--currents",
                "0,1",
                "--velocities=-0.25:0.25:0.25",
                "--test-currents",
                "1",
                "--no-response-time",
                "--no-figures",
                "--out",
                "{d}/o",
            ],
            {"d.toml": _edit(WASHER, "gas_pressure_Pa = 0.8e6", "gas_pressure_Pa = 1.1e5")},
            fast=False,
            expect="ok",
            check=_says("cavitates"),
        ),
        Case(
            b,
            "fit of tests no damper explains",
            ["fit", "--data", "{d}/t.csv", "--no-figures", "--out", "{d}/o"],
            {"t.csv": _noise_tests_csv()},
            fast=False,
            expect="ok",
            check=_says("misfit by more than"),
        ),
        Case(low, "tub of 1 ug", [*modes, "--machine", "{d}/m.toml"], {"m.toml": TINY_MACHINE}),
        Case(
            low,
            "tub in tonnes",
            [*modes, "--machine", "{d}/m.toml"],
            {"m.toml": _edit(MACHINE, "mass = 49.5", "mass = 0.0495")},
        ),
        Case(
            low,
            "cabinet size in km",
            [*modes, "--machine", "{d}/m.toml"],
            {"m.toml": _edit(MACHINE, "size = [0.60, 0.85, 0.58]", "size = [0.0006, 0.00085, 0.00058]")},
        ),
        Case(
            low,
            "spring of 1 mN/m",
            [*modes, "--machine", "{d}/m.toml"],
            {"m.toml": _edit(MACHINE, "stiffness = 9000.0", "stiffness = 0.009")},
        ),
        Case(
            low,
            "design gas pressure in MPa",
            ["map", "--geometry", "{d}/d.toml", "--out", "{d}/o"],
            {"d.toml": _edit(WASHER, "gas_pressure_Pa = 0.8e6", "gas_pressure_Pa = 0.8")},
        ),
        Case(
            low,
            "design driver of 1 nA",
            ["map", "--geometry", "{d}/d.toml", "--out", "{d}/o"],
            {"d.toml": _edit(WASHER, "current_max_A = 1.0", "current_max_A = 1e-9")},
        ),
        Case(
            low,
            "damper command filter of 1e-9 1/s",
            [*modes, "--damper", "{d}/d.toml"],
            {"d.toml": _edit(DAMPER, "eta = 190.0", "eta = 1e-9")},
        ),
        Case(
            low,
            "derivative filter of 10 ns",
            ["machine", "--controller", "pid", "--gains", "{d}/g.toml", "--duration", "0.2", "--out", "{d}/o"],
            {"g.toml": _edit(GAINS, "derivative_filter_s = 0.005", "derivative_filter_s = 1e-8")},
        ),
    ]
    return out
