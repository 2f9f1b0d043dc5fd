"""``mrdesign optimize`` on a problem with a known optimum: a linear-iron magnetic-circuit surrogate of the
damper whose optimum lies where two constraints are active by construction.

Surrogate (iron reluctance neglected, Ampère's law over the two pole gaps in series): B = mu0 N I / (2 g);
a linear fluid tau_y = kappa B; the yield force of Bingham plates F_on = A_a 2 tau_y L_a / g (the sizing formula
of the README's washer damper), so F_on = a N / g^2 with a = A_a kappa mu0 I L_a; the viscous off-state force
F_off = c / g^3 (Newtonian slit flow, 12 eta L Q / (w g^3)); the coil power P = R I^2 with R proportional to N.
Minimising P subject to F_on >= F_t and F_off <= F_lim: the off-state limit fixes g* = (c / F_lim)^(1/3), and
the least N meeting the force is N* = F_t g*^2 / a.
"""

import numpy as np
import pytest

from mrdesign.errors import InputError
from mrdesign.io import read_toml
from mrdesign.pipeline.optimize import (
    Study,
    budget_search,
    evaluations,
    margins,
    optimise,
    population,
    violation,
    with_search,
)

MU0 = 4e-7 * np.pi
A_A, KAPPA, L_A, I_MAX = 3.1e-4, 2e5, 8e-3, 1.0  # m^2, Pa/T, m, A
A = A_A * KAPPA * MU0 * I_MAX * L_A
F_T, F_LIM, C = 150.0, 10.0, 10.0 * 0.8e-3**3
G_STAR = (C / F_LIM) ** (1 / 3)
N_STAR = F_T * G_STAR**2 / A
OHM_PER_TURN = 3.386 / 200  # the washer coil's resistance per turn [ohm]

STUDY = """
name = "surrogate"
[design]
geometry = "washer"
[variables]
"gap.height" = [0.0004, 0.0015]
"coil.turns" = [50, 600]
[objective]
minimise = "coil_power_on_W"
[constraints]
force_on_N = {min = 150.0}
force_off_N = {max = 10.0}
[search]
popsize = 15
maxiter = 150
seed = 1
tol = 1e-8
"""


def surrogate(design, evaluate, label):
    g, n = design["gap"]["height"], design["coil"]["turns"]
    return {
        "status": "ok",
        "force_on_N": A * n / g**2,
        "force_off_N": C / g**3,
        "coil_power_on_W": OHM_PER_TURN * n * I_MAX**2,
    }


def test_finds_the_known_optimum(tmp_path):
    (tmp_path / "study.toml").write_text(STUDY)
    study = Study.from_toml(tmp_path / "study.toml")
    result = optimise(study, scheduler="in-process", evaluator=surrogate)
    assert 0.8e-3 == pytest.approx(G_STAR) and 100 < N_STAR < 500  # the optimum is inside the bounds
    assert result.values["gap.height"] == pytest.approx(G_STAR, rel=5e-3)
    assert result.values["coil.turns"] == pytest.approx(N_STAR, rel=1e-2)
    # margins recomputed from the surrogate at the reported optimum, by hand: both constraints active
    g, n = result.values["gap.height"], result.values["coil.turns"]
    f_on, f_off = A * n / g**2, C / g**3
    assert result.margins["force_on_N >= 150"] == pytest.approx((f_on - F_T) / F_T, abs=1e-12)
    assert result.margins["force_off_N <= 10"] == pytest.approx((F_LIM - f_off) / F_LIM, abs=1e-12)
    assert all(0 <= m < 0.02 for m in result.margins.values())
    assert result.row["coil_power_on_W"] == pytest.approx(OHM_PER_TURN * N_STAR, rel=1e-2)


def test_integer_turns_and_feasibility_rule(tmp_path):
    (tmp_path / "study.toml").write_text(
        STUDY.replace('name = "surrogate"', 'name = "surrogate"\ninteger = ["coil.turns"]')
    )
    result = optimise(Study.from_toml(tmp_path / "study.toml"), scheduler="in-process", evaluator=surrogate)
    assert float(result.values["coil.turns"]).is_integer()
    assert result.values["coil.turns"] == pytest.approx(np.ceil(N_STAR), abs=2)
    row = {"status": "ok", "force_on_N": 120.0, "force_off_N": 12.0}
    cons = {"force_on_N": {"min": 150.0}, "force_off_N": {"max": 10.0}}
    assert violation(row, cons) == pytest.approx(0.2 + 0.2)
    assert margins(row, cons) == pytest.approx({"force_on_N >= 150": -0.2, "force_off_N <= 10": -0.2})
    assert violation({"status": "error"}, cons) == np.inf


def test_bad_study_files(tmp_path):
    path = tmp_path / "study.toml"
    for text, field in (
        (STUDY.replace("[0.0004, 0.0015]", "[0.0015, 0.0004]"), "variables.gap.height"),
        (STUDY.replace('minimise = "coil_power_on_W"', 'lowest = "x"'), "objective"),
        (STUDY.replace("{max = 10.0}", "{below = 10.0}"), "constraints.force_off_N"),
    ):
        path.write_text(text)
        with pytest.raises(InputError) as err:
            Study.from_toml(path)
        assert err.value.field == field and err.value.source == str(path)


def test_evaluations_counts_what_scipy_evaluates(tmp_path):
    """`evaluations` against the evaluator's own count: with tol = 0 every generation runs, and continuous
    variables never repeat a point, so the two must agree exactly (SciPy rounds a Sobol' population up to a
    power of two: popsize 3 x 2 variables = 6 -> 8 points a generation)."""
    (tmp_path / "study.toml").write_text(
        STUDY.replace("popsize = 15", "popsize = 3").replace("maxiter = 150", "maxiter = 4").replace("1e-8", "0")
    )
    study = Study.from_toml(tmp_path / "study.toml")
    calls = []
    optimise(study, scheduler="in-process", evaluator=lambda *a: calls.append(1) or surrogate(*a))
    assert population(3, 2) == 8
    assert len(calls) == evaluations(study.search, 2) == 5 * 8


def test_a_budget_cuts_generations_then_the_population(tmp_path):
    search = {"popsize": 15, "maxiter": 150, "seed": 1, "tol": 0.0}
    assert evaluations(search, 2) == 151 * 32
    cut = budget_search(search, 2, budget=100)
    assert cut["popsize"] == 15 and cut["maxiter"] == 2 and evaluations(cut, 2) <= 100  # 3 x 32 = 96
    small = budget_search(search, 2, budget=20)
    # the largest popsize of the least population: 4 x 2 variables = 8 points, 2 generations = 16
    assert small["maxiter"] == 1 and small["popsize"] == 4 and evaluations(small, 2) == 16
    assert budget_search(search, 2, maxiter=3, popsize=2) == {**search, "maxiter": 3, "popsize": 2}
    with pytest.raises(InputError) as err:
        budget_search(search, 2, budget=15)  # two generations of the least population (8) are 16
    assert err.value.field == "--budget" and "16" in str(err.value)
    (tmp_path / "study.toml").write_text(STUDY.replace("tol = 1e-8", "tol = 0"))
    study = Study.from_toml(tmp_path / "study.toml")
    result = optimise(with_search(study, cut), scheduler="in-process", evaluator=surrogate)
    assert len(result.evaluations) <= 100 and result.generations == 3


def test_optimize_budget_on_the_command_line_and_the_optimum_as_a_design_file(tmp_path, monkeypatch):
    """``mrdesign optimize --budget`` (the points by the surrogate, so the test is fast) writes ``optimum.toml``,
    which ``mrdesign fem --geometry`` reads back with the optimum's values."""
    import json

    from mrdesign.cli import main
    from mrdesign.pipeline import sweep

    monkeypatch.setattr(sweep, "evaluate_point", surrogate)
    (tmp_path / "study.toml").write_text(
        STUDY.replace('name = "surrogate"', 'name = "surrogate"\ninteger = ["coil.turns"]')
    )
    out = tmp_path / "out"
    args = ["optimize", str(tmp_path / "study.toml"), "--scheduler", "in-process", "--out", str(out), "--quiet"]
    assert main([*args, "--budget", "12"]) == 2  # below two generations of the least population
    assert main([*args, "--budget", "40"]) == 0
    optimum = json.loads((out / "optimum.json").read_text())
    assert optimum["evaluations"] <= 40
    design = read_toml(out / "optimum.toml")
    assert design["gap"]["height"] == optimum["optimum"]["gap.height"]
    assert design["coil"]["turns"] == optimum["optimum"]["coil.turns"]
    assert design["name"] == "surrogate-optimum"
    fem = tmp_path / "fem"
    assert main(["fem", "--geometry", str(out / "optimum.toml"), "--order", "1", "--no-error-estimate",
                 "--no-figures", "--out", str(fem), "--json"]) == 0  # fmt: skip
    solved = json.loads((fem / "fem.json").read_text())
    geometry = solved["geometry"]
    assert geometry["name"] == "surrogate-optimum"
    assert geometry["gap_m"] == optimum["optimum"]["gap.height"]
    assert geometry["turns"] == [optimum["optimum"]["coil.turns"]]


def test_a_chain_optimum_is_written_as_a_design_file_too(tmp_path):
    """``mrdesign optimize`` on a chain study writes the optimum's design keys (not its gains) as ``optimum.toml``,
    a design file every command reads (`write_optimum_design` with a `ChainStudy`)."""
    from test_chain_optimize import STUDY as CHAIN_STUDY

    from mrdesign.damper.design import DamperDesign
    from mrdesign.pipeline.chain import ChainStudy
    from mrdesign.pipeline.optimize import write_optimum_design

    (tmp_path / "study.toml").write_text(CHAIN_STUDY)
    study = ChainStudy.from_toml(tmp_path / "study.toml")
    # one number for a list-valued key sets every entry, as the chain's points read it
    path = write_optimum_design({"gap.height": 0.00105, "piston.pole_lengths": 0.004}, study, tmp_path, "J = 0.9")
    design = DamperDesign.from_toml(path)
    assert design.piston.gap == 0.00105 and design.piston.name == "surrogate-chain-optimum"
    assert all(length == 0.004 for length in design.piston.pole_lengths) and len(design.piston.pole_lengths) > 1
    assert "gains" not in read_toml(path) and "J = 0.9" in path.read_text()
