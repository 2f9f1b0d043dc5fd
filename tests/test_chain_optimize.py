"""Whole-chain optimisation (design and controller gains together, scored on the machine).

1. A surrogate chain with a known optimum: the design results are a force that falls with the gap,
   F_on = a / g^2 (the yield force over the gap, as the README's sizing formula scales), so F_on >= F_t bounds
   the gap by g* = sqrt(a / F_t); the machine metrics are the resonance excursion R = R0 (1 + ln(kp / kp0)^2),
   minimal at the gain kp0, the walking W = W0 g0 / g, which falls with the gap (less off-state force), and a
   constant coil energy. So the optimum is g = g* (the force constraint active by construction) and kp = kp0,
   and J = sum w m / s composed by hand must equal the reported one.
2. The real design chain's cache: two points with one design and different gains fit once and solve the FEM
   once (execution counts of the real FEM and of the fit), a second design fits again.
3. One real chain point, FEM to machine, and a gain change on it served from the fit cache.
"""

import math
import shutil
from pathlib import Path

import pytest

import mrdesign.fit.chain as fit_chain
import mrdesign.pipeline.chain as chain
from mrdesign.errors import InputError
from mrdesign.io import read_toml
from mrdesign.magnetics.piston import PistonModel
from mrdesign.pipeline.chain import ChainStudy, apply_design, chain_optimise, chain_point, gains_section

ROOT = Path(__file__).resolve().parents[1]
F_T, G_STAR = 150.0, 1.0e-3  # N, m
A_F = F_T * G_STAR**2  # N m^2
KP0, R0, W0, G0 = 100.0, 8.0, 20.0, 0.9e-3  # V/m, mm, mm, m
WEIGHTS = {"resonance_tub_rel_total_peak_mm": 1.0, "top_speed_walking_mm": 0.5, "run_coil_energy_J": 0.25}

STUDY = """
name = "surrogate-chain"
kind = "chain"
log = ["gains.kp"]
[design]
geometry = "washer"
[variables]
"gap.height" = [0.0006, 0.0015]
"gains.kp" = [10.0, 1000.0]
[gains]
controller = "pi"
[objective.terms]
resonance_tub_rel_total_peak_mm = {weight = 1.0, scale = "baseline"}
top_speed_walking_mm = {weight = 0.5, scale = "baseline"}
run_coil_energy_J = {weight = 0.25, scale = 4.0}
[constraints]
force_on_N = {min = 150.0}
[search]
popsize = 12
maxiter = 80
seed = 3
tol = 1e-9
"""


def design_results(design):
    g = design["gap"]["height"]
    return {"status": "ok", "error": "", "force_on_N": A_F / g**2}


def machine(g, kp):
    return {
        "resonance_tub_rel_total_peak_mm": R0 * (1 + math.log(kp / KP0) ** 2),
        "top_speed_walking_mm": W0 * G0 / g,
        "run_coil_energy_J": 3.0,
    }


def surrogate(design, gains, settings, label):
    # the split: the design file gets the design keys only, the gains section the gains only
    assert "gains" not in design and set(gains) >= {"kp", "ki", "setpoint"} and "gap" not in gains
    assert gains["ki"] == read_toml(ROOT / "src/mrdesign/control/data/gains.toml")["pi"]["ki"]  # not varied: kept
    row = design_results(design)
    row["machine_run"] = row["force_on_N"] >= settings["constraints"]["force_on_N"]["min"]
    if row["machine_run"]:
        row.update(machine(design["gap"]["height"], gains["kp"]))
    return row


def test_surrogate_chain_finds_the_known_optimum(tmp_path):
    (tmp_path / "study.toml").write_text(STUDY)
    study = ChainStudy.from_toml(tmp_path / "study.toml")
    assert study.design_variables == {"gap.height": (0.0006, 0.0015)} and study.gain_variables == {"kp": (10.0, 1000.0)}
    rechecked = []

    def recheck(design, evaluate, label):
        rechecked.append(design["gap"]["height"])
        return {**design_results(design), "rechecked": True}

    result = chain_optimise(
        study, tmp_path / "out", scheduler="in-process", evaluator=surrogate, recheck=recheck, compare=False
    )
    g, kp = result.values["gap.height"], result.values["gains.kp"]
    assert g == pytest.approx(G_STAR, rel=2e-3) and kp == pytest.approx(KP0, rel=2e-2)
    # objective composition by hand: baseline scales (the washer's 0.9 mm gap, the shipped kp = 314) and a fixed one
    base = machine(0.9e-3, 314.0)
    expected = (
        machine(g, kp)["resonance_tub_rel_total_peak_mm"] / base["resonance_tub_rel_total_peak_mm"]
        + 0.5 * machine(g, kp)["top_speed_walking_mm"] / base["top_speed_walking_mm"]
        + 0.25 * 3.0 / 4.0
    )
    assert result.objective == pytest.approx(expected, rel=1e-12)
    assert result.scales == pytest.approx(
        {**{k: base[k] for k in WEIGHTS if k != "run_coil_energy_J"}, "run_coil_energy_J": 4.0}
    )
    assert chain.objective_value(result.baseline, study.terms, result.scales) == pytest.approx(1 + 0.5 + 0.25 * 0.75)
    # the margins come from the independent re-evaluation of the optimum's design, not from the search's row
    assert rechecked == [g] and result.recheck["rechecked"]
    assert result.margins == pytest.approx({"force_on_N >= 150": (A_F / g**2 - F_T) / F_T}, abs=1e-12)
    assert 0 <= result.margins["force_on_N >= 150"] < 5e-3  # active by construction
    assert result.margins == pytest.approx(result.margins_search, abs=1e-12)
    # infeasible points never ran the machine; every feasible one did
    table = result.evaluations
    assert (table["machine_run"] == (table["force_on_N"] >= F_T)).all() and (~table["machine_run"]).any()
    files = chain.write_chain_optimum(result, study, tmp_path / "out")
    assert {f.name for f in files} == {"optimum.json", "evaluations.parquet"}


def test_bad_chain_study_files(tmp_path):
    path = tmp_path / "study.toml"
    for change, field in (
        (('"gains.kp" = [10.0, 1000.0]', ""), "variables"),
        (('"gains.kp"', '"gains.kq"'), "variables.gains.kq"),
        (("resonance_tub_rel", "middle_tub_rel"), "objective.terms.middle_tub_rel_total_peak_mm"),
        (("weight = 0.5", "weight = -1"), "objective.terms.top_speed_walking_mm"),
        (('controller = "pi"', 'controller = "on"'), "gains.controller"),
        (('kind = "chain"', 'kind = "design"'), "kind"),
        (("[search]", "[machine]\nrtol = 1.0\n[search]"), "machine.rtol"),
        (("[search]", "[machine]\nspin_profile = {t = [0, 5, 4], rpm = [0, 9, 9]}\n[search]"), "machine.spin_profile"),
    ):
        path.write_text(STUDY.replace(*change))
        with pytest.raises(InputError) as err:
            ChainStudy.from_toml(path)
        assert err.value.field == field, (change, err.value)


def test_design_chain_cache_is_reused_across_gains(tmp_path, monkeypatch):
    """Execution counts: the real FEM (PistonModel.solve) and the fit (fit_virtual_tests: the virtual tests, the step
    response and the identification, replaced by a cheap stand-in) run once per design, the machine once per point."""
    counts = {"fem": 0, "tests": 0, "fits": 0, "machine": []}
    solve = PistonModel.solve

    def counting_solve(self, *args, **kwargs):
        counts["fem"] += 1
        return solve(self, *args, **kwargs)

    def fake_fit(design, out, **kwargs):  # the virtual tests, the step response and the identification
        counts["tests"] += 1
        counts["fits"] += 1
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(ROOT / "results" / "fit" / "washer.toml", out)

    def fake_machine(damper, controller, gains, settings):
        counts["machine"].append((damper.file, gains["kp"]))  # the FittedDamper read from the fit cache
        return {"resonance_tub_rel_total_peak_mm": gains["kp"]}

    monkeypatch.setattr(PistonModel, "solve", counting_solve)
    monkeypatch.setattr(fit_chain, "fit_virtual_tests", fake_fit)
    monkeypatch.setattr(chain, "machine_metrics", fake_machine)
    base = read_toml(ROOT / "geometry" / "washer.toml")
    base["mesh"]["gap_elements"] = 2  # a coarse mesh: the counts, not the field, are tested
    design = apply_design(base, {"gap.height": 0.0008}, ROOT / "geometry")
    settings = {
        "evaluate": {"currents_A": [0.0, 1.0], "reference_velocity_m_s": 0.1, "map_velocities_m_s": None},
        "constraints": {"force_on_N": {"min": 50.0}},
        "controller": "pi",
        "machine": {},
        "cache_dir": str(tmp_path / "cache"),
    }
    gains = read_toml(ROOT / "src/mrdesign/control/data/gains.toml")["pi"]
    rows = [chain_point(design, {**gains, "kp": kp}, settings) for kp in (100.0, 300.0)]
    assert all(r["status"] == "ok" and r["machine_run"] for r in rows), rows
    assert counts["fem"] == 2 and counts["tests"] == 1 and counts["fits"] == 1  # FEM at 0 and 1 A, one fit
    assert [r["fit_from_cache"] for r in rows] == [False, True]
    assert counts["machine"] == [(rows[0]["damper_file"], 100.0), (rows[0]["damper_file"], 300.0)]
    other = chain_point(apply_design(base, {"gap.height": 0.00085}, ROOT / "geometry"), gains, settings)
    assert counts["fem"] == 4 and counts["fits"] == 2 and other["damper_file"] != rows[0]["damper_file"]
    # a design that misses a constraint stops before the chain: no fit, no machine
    weak = chain_point(design, gains, {**settings, "constraints": {"force_on_N": {"min": 1e4}}})
    assert not weak["machine_run"] and counts["fits"] == 2 and len(counts["machine"]) == 3
    assert gains_section(ROOT / "src/mrdesign/control/data/gains.toml", "pi", {"kp": 5})["kp"] == 5.0


def test_one_real_chain_point_and_its_cached_gain_change(tmp_path):
    """The real chain on the washer design (coarse mesh, a 3 s spin-up): FEM, maps, virtual tests, step response,
    fit, machine with PI; then other gains on the same design: the fit from the cache, the machine again.
    About 20 s on two cores (60 s with other jobs holding the load at 9)."""
    base = read_toml(ROOT / "geometry" / "washer.toml")
    base["mesh"]["gap_elements"] = 2
    design = apply_design(base, {"gap.height": 0.0008}, ROOT / "geometry")
    from mrdesign.machine.config import REFERENCE_MACHINE

    settings = {
        "evaluate": {"currents_A": [0.0, 1.0], "reference_velocity_m_s": 0.1, "map_velocities_m_s": None},
        "constraints": {"force_on_N": {"min": 100.0}},
        "controller": "pi",
        "cache_dir": str(tmp_path),
        "machine": {
            "file": str(REFERENCE_MACHINE),
            "spin_profile": {"t": [0.0, 3.0], "rpm": [0.0, 60.0]},
            "bearing": "revolute",
            "rtol": 1e-6,
            "control_rate_Hz": 1000.0,
        },
    }
    gains = read_toml(ROOT / "src/mrdesign/control/data/gains.toml")["pi"]
    first = chain_point(design, gains, settings)
    second = chain_point(design, {**gains, "kp": 3 * gains["kp"]}, settings)
    for row in (first, second):
        assert row["status"] == "ok" and row["machine_run"], row.get("error")
        assert row["duration_s"] == pytest.approx(3.0) and row["run_tub_rel_total_peak_mm"] > 0
        assert math.isfinite(row["run_coil_energy_J"]) and row["run_damper_force_peak_N"] > 0
    assert not first["fit_from_cache"] and second["fit_from_cache"] and second["damper_file"] == first["damper_file"]
    assert second["cpu_seconds"] < 0.5 * first["cpu_seconds"]  # the gain change costs the machine run alone
    assert second["run_coil_energy_J"] != first["run_coil_energy_J"]  # the gains reached the controller


def test_every_problem_of_a_chain_study_is_reported_at_once(tmp_path):
    path = tmp_path / "study.toml"
    text = STUDY.replace('"gains.kp" = [10.0, 1000.0]', '"gains.kq" = [10.0, 1000.0]\n"gap.colour" = [1, 2]')
    text = text.replace("weight = 0.5", "weight = -1").replace("[search]", "[machine]\nrtol = 1.0\n[search]")
    path.write_text("colour = 'red'\n" + text.replace('log = ["gains.kp"]', 'log = ["gains.kp"]\ninteger = "all"'))
    with pytest.raises(InputError) as err:
        ChainStudy.from_toml(path)
    assert [f for f, _ in err.value.problems] == [
        "colour",
        "integer",
        "machine.rtol",
        "variables.gap.colour",
        "variables.gains.kq",
        "log",
        "objective.terms.top_speed_walking_mm",
    ]
    message = str(err.value)
    assert f"{path}: machine.rtol: must be a number in [1e-12, 0.01], got 1.0" in message
    assert "integer: must be a list of variable names, got 'all'" in message
    assert "variables.gains.kq: must be [low, high] with low < high, for a key of [pi] in gains.toml" in message
    assert "log: must name variables of ['gap.height', 'gains.kq', 'gap.colour'], got ['gains.kp']" in message
    assert "top_speed_walking_mm: must be {weight = w > 0, scale = s > 0 or 'baseline'}, got {'weight': -1" in message


def test_the_optimiser_passes_each_designs_fit_on(tmp_path, monkeypatch):
    """A design's FittedDamper, made (or read from the cache) by its first point, is handed as the object to its
    later points and to the full-profile comparison, never read from a file again. A whole-number design variable
    over three values makes the designs repeat; the evaluator stands in for the chain (it records what it was
    given) and the comparison's machine run records its dampers."""
    import dataclasses

    from mrdesign.damper.fitted import FittedDamper

    made, given = {}, []  # turns -> the object its first point made; (turns, the object a point was given)

    def evaluator(design, gains, settings, label, damper=None):
        turns = design["coil"]["turns"]
        given.append((turns, damper))
        if damper is None:
            damper = made.setdefault(turns, dataclasses.replace(FittedDamper.thesis(), provenance={"turns": turns}))
        row = {"status": "ok", "error": "", "force_on_N": 1e3, "machine_run": True, "damper": damper}
        return {**row, **machine(0.9e-3, gains["kp"])}

    compared = []

    def fake_machine(damper, controller, gains, settings):
        compared.append(damper)
        return {**machine(0.9e-3, gains["kp"]), "history": None}

    reads = []
    monkeypatch.setattr(FittedDamper, "from_toml", classmethod(lambda cls, path: reads.append(path)))
    monkeypatch.setattr(chain, "machine_metrics", fake_machine)
    text = STUDY.replace('"gap.height" = [0.0006, 0.0015]', '"coil.turns" = [199, 201]')
    text = text.replace('log = ["gains.kp"]', 'log = ["gains.kp"]\ninteger = ["coil.turns"]')
    (tmp_path / "study.toml").write_text(text.replace("maxiter = 80", "maxiter = 3"))
    study = ChainStudy.from_toml(tmp_path / "study.toml")
    result = chain_optimise(
        study, tmp_path / "out", scheduler="in-process", evaluator=evaluator, recheck=lambda *a: {"status": "error"}
    )
    assert len(given) > 10 and set(made) == {199, 200, 201}
    # the points of a design in the batch that first meets it fit (a batch runs at once); every later one gets the
    # object that fit made
    for turns in made:
        passed = [d for t, d in given if t == turns]
        fitted = passed.index(next(d for d in passed if d is not None))
        assert fitted >= 1 and all(d is made[turns] for d in passed[fitted:]), turns
    assert [d for t, d in given if t == 200][:2] == [None, made[200]]  # the baseline fits alone, in its own batch
    assert compared[0] is made[200] and compared[1] is made[result.values["coil.turns"]]  # baseline, optimum
    assert reads == [] and "damper" not in result.evaluations  # no file read; the objects stay out of the table
    assert "damper" not in result.baseline


def test_a_fit_passed_on_scores_as_the_cached_fit(tmp_path, monkeypatch):
    """The machine metrics of a point given its design's FittedDamper equal, to the last bit, those of the point that
    read the fit from the cache (a real 1 s machine run of the shipped washer fit, the fit itself a copy of it), and
    the point given the object reads no parameter file."""
    from mrdesign.damper.fitted import FittedDamper
    from mrdesign.machine.config import REFERENCE_MACHINE

    def fake_fit(design, out, **kwargs):
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(ROOT / "results" / "fit" / "washer.toml", out)

    monkeypatch.setattr(fit_chain, "fit_virtual_tests", fake_fit)
    base = read_toml(ROOT / "geometry" / "washer.toml")
    base["mesh"]["gap_elements"] = 2
    design = apply_design(base, {"gap.height": 0.0008}, ROOT / "geometry")
    machine_settings = {
        "file": str(REFERENCE_MACHINE),
        "spin_profile": {"t": [0.0, 1.0], "rpm": [0.0, 30.0]},
        "bearing": "revolute",
        "rtol": 1e-6,
        "control_rate_Hz": 1000.0,
    }
    settings = {
        "evaluate": {"currents_A": [0.0, 1.0], "reference_velocity_m_s": 0.1, "map_velocities_m_s": None},
        "constraints": {"force_on_N": {"min": 50.0}},
        "controller": "pi",
        "cache_dir": str(tmp_path),
        "machine": machine_settings,
    }
    gains = read_toml(ROOT / "src/mrdesign/control/data/gains.toml")["pi"]
    from_cache = chain_point(design, gains, settings)
    assert from_cache["status"] == "ok" and from_cache["machine_run"], from_cache.get("error")
    damper = from_cache.pop("damper")
    assert damper.file == from_cache["damper_file"]  # the cache's copy of the shipped fit
    assert damper.parameters == FittedDamper.from_toml(ROOT / "results" / "fit" / "washer.toml").parameters
    reads = []
    real = FittedDamper.from_toml.__func__
    monkeypatch.setattr(FittedDamper, "from_toml", classmethod(lambda cls, p: reads.append(p) or real(cls, p)))
    with_configs = {**settings, "machine_configs": {"search": chain.machine_config(machine_settings)}}
    passed = chain_point(design, gains, with_configs, damper=damper)
    assert passed.pop("damper") is damper and reads == []
    metrics = [k for k in from_cache if k.startswith(("resonance_", "top_speed_", "run_"))]
    assert len(metrics) > 30 and all(passed[k] == from_cache[k] for k in metrics)
    assert passed["fit_from_cache"] and passed["damper_file"] == from_cache["damper_file"]
