"""mrdesign tune: the cost on the resonance passage, the bounded search, the gains file it writes, bad input."""

import json

import numpy as np
import pytest

from mrdesign.cli import main
from mrdesign.control.compare import Case, run_case
from mrdesign.control.library import DEFAULT_GAINS, make_controller
from mrdesign.control.tune import (
    TUNABLE,
    Plant,
    cost,
    from_unit,
    passage_measures,
    replace_section,
    section_values,
    to_unit,
    tune,
    tuned_gains_text,
)
from mrdesign.errors import InputError
from mrdesign.io import read_toml

SHORT = 6.0  # s: the window (from 3.0 s) is cut to 3 s, enough for the controllers to act and quick to run


@pytest.fixture(scope="module")
def plant():
    return Plant()


def test_passive_off_costs_one_plus_w_through_an_independent_run(plant):
    """J(off) = 1 + W by construction; here the off run is repeated through compare.run_case, so this also
    checks that the reused model gives the same run as a freshly built one, to the last bit."""
    reference = plant.measures("off", SHORT)
    table, summary = run_case(Case("off", duration_s=SHORT, rtol=plant.rtol))
    assert summary["windows"]["resonance"]["t_start_s"] == plant.window["t_start_s"]
    assert summary["windows"]["resonance"]["t_end_s"] == plant.window["t_end_s"]
    again = passage_measures(table, plant.window)
    for weight in (0.0, 0.5, 1.0, 3.0):
        assert cost(again, reference, weight) == 1.0 + weight
    # the measures themselves, from the columns: peak |d_tub| and pooled RMS about the mean
    t = table["t_s"].to_numpy()
    sel = (t >= plant.window["t_start_s"]) & (t <= SHORT)
    d = np.sqrt(sum(table[f"tub_{n}_m"].to_numpy()[sel] ** 2 for n in ("lateral", "vertical", "horizontal")))
    a = np.concatenate(
        [
            table[c].to_numpy()[sel] - table[c].to_numpy()[sel].mean()
            for c in ("case_accel_damper1_m_s2", "case_accel_damper2_m_s2")
        ]
    )
    assert again["tub_peak_m"] == pytest.approx(d.max(), rel=1e-14)
    assert again["case_accel_rms_m_s2"] == pytest.approx(np.sqrt(np.mean(a**2)), rel=1e-12)
    assert 1e-5 < again["tub_peak_m"] < 0.05


def test_tuning_is_deterministic_and_never_ends_above_the_start():
    runs = [
        tune("vibration-scheduled", duration=SHORT, budget=4, seed=3, method="differential-evolution", references=())
        for _ in range(2)
    ]
    assert runs[0].history == runs[1].history and runs[0].section == runs[1].section
    r = runs[0]
    assert r.evaluations == 4 == len(r.history)
    start = read_toml(DEFAULT_GAINS)["vibration-scheduled"]
    assert r.history[0][0] == {"threshold_m": start["threshold_m"], "decay_s": start["decay_s"], "v_in": start["v_in"]}
    assert r.start["cost"] == r.history[0][1]
    assert r.best["cost"] == min(j for _, j in r.history) <= r.start["cost"]
    for values, _ in r.history:  # every trial inside its bounds
        assert all(g.low <= values[g.label] <= g.high for g in TUNABLE["vibration-scheduled"])
    assert len({tuple(v.values()) for v, _ in r.history}) == 4  # a search, not the start four times


def test_cli_writes_a_loadable_gains_file_that_reproduces_the_cost(tmp_path, capsys):
    out = tmp_path / "tuned.toml"
    code = main(
        [
            "tune",
            "--controller",
            "pi",
            "--duration",
            str(SHORT),
            "--budget",
            "4",
            "--weight",
            "0.5",
            "--method",
            "nelder-mead",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    summary = json.loads(out.with_suffix(".json").read_text())
    assert summary["evaluations"] == 4 and summary["weight"] == 0.5
    assert summary["best"]["cost"] <= summary["start"]["cost"]
    assert "passive-off" in capsys.readouterr().out
    shipped, written = read_toml(DEFAULT_GAINS), read_toml(out)
    assert {k: v for k, v in written.items() if k != "pi"} == {k: v for k, v in shipped.items() if k != "pi"}
    assert written["pi"] == {**shipped["pi"], **summary["best"]["gains"]}
    pi = make_controller("pi", out)
    assert (pi.kp, pi.ki, pi.setpoint) == tuple(summary["best"]["gains"][k] for k in ("kp", "ki", "setpoint"))
    # the written file through the comparison's own path scores the reported cost
    window = summary["window"]
    off = passage_measures(run_case(Case("off", duration_s=SHORT))[0], window)
    tuned = passage_measures(run_case(Case("pi", duration_s=SHORT, gains=str(out)))[0], window)
    assert cost(tuned, off, 0.5) == summary["best"]["cost"]


def test_a_list_entry_is_tuned_in_place():
    """speed-scheduled tunes both band edges of band_rpm; the section written keeps it a two-element list."""
    r = tune("speed-scheduled", duration=4.0, budget=3, method="nelder-mead", references=())
    band = r.section["band_rpm"]
    assert r.evaluations == 3 and len(band) == 2 and 10.0 <= band[0] <= 90.0 < 100.0 <= band[1] <= 400.0
    start = read_toml(DEFAULT_GAINS)["speed-scheduled"]  # the first evaluation is the file's start
    assert r.history[0][0] == {
        "band_rpm[0]": start["band_rpm"][0],
        "band_rpm[1]": start["band_rpm"][1],
        "v_in": start["v_in"],
    }
    text = tuned_gains_text(r, DEFAULT_GAINS.read_text(), str(DEFAULT_GAINS))
    import tomllib

    assert tomllib.loads(text)["speed-scheduled"] == {**read_toml(DEFAULT_GAINS)["speed-scheduled"], **r.section}


def test_replace_section_keeps_everything_else():
    text = (
        '# header comment\n[a]\nx = 1.0  # unit\ny = "s#tring"\n\n[b]  # second\nx = 2.0\nz = [1.0, 2.0]  # pair\n'
        "\n[c]\nx = 3\n"
    )
    new = replace_section(text, "b", {"x": 2.5, "z": [1.0, 4.0], "w": 0.25}, note="test")
    assert new.startswith('# header comment\n[a]\nx = 1.0  # unit\ny = "s#tring"\n\n[b]  # second\n')
    assert "x = 2.5\nz = [1.0, 4.0]  # pair\n" in new and new.endswith("w = 0.25\n\n[c]\nx = 3\n")
    import tomllib

    parsed = tomllib.loads(new)
    assert parsed["b"] == {"x": 2.5, "z": [1.0, 4.0], "w": 0.25} and parsed["a"] == {"x": 1.0, "y": "s#tring"}
    assert replace_section(new, "b", parsed["b"], note="again").count("# tuned by mrdesign tune") == 1
    relabelled = replace_section(text, "b", {"x": 2.0, "z": [1.0, 5.0]}, comments={"z": "new", "x": "unused"})
    assert "[b]  # second\nx = 2.0\nz = [1.0, 5.0]  # new\n" in relabelled  # x unchanged: its line stays
    with pytest.raises(InputError, match="no \\[d\\] table"):
        replace_section(text, "d", {"x": 1.0})


def test_bounds_table_holds_the_shipped_start_and_the_controllers_accept_its_corners(tmp_path):
    shipped = read_toml(DEFAULT_GAINS)
    for name, gains in TUNABLE.items():
        assert all(0 < g.low < g.high for g in gains)
        start = section_values(shipped[name], gains)
        assert all(g.low <= v <= g.high for g, v in zip(gains, start)), name
        assert np.allclose(from_unit(to_unit(start, gains), gains), start, rtol=1e-12)
        for corner in (np.zeros(len(gains)), np.ones(len(gains))):
            section = dict(shipped[name])
            for g, v in zip(gains, from_unit(corner, gains)):
                if g.index is None:
                    section[g.key] = float(v)
                else:
                    section[g.key] = list(section[g.key])
                    section[g.key][g.index] = float(v)
            file = tmp_path / f"{name}.toml"
            file.write_text(replace_section(DEFAULT_GAINS.read_text(), name, section))
            make_controller(name, file)  # raises on a gain the controller rejects
    assert np.array_equal(from_unit([-1.0, 2.0], TUNABLE["pi-force"]), [50.0, 1e6])


@pytest.mark.parametrize(
    "argv, field",
    [
        (["--controller", "fuzzy"], "--controller"),
        (["--controller", "on"], "--controller"),
        (["--controller", "pi", "--budget", "0"], "--budget"),
        (["--controller", "pi", "--weight", "-1"], "--weight"),
        (["--controller", "pi", "--weight", "nan"], "--weight"),
        (["--controller", "pi", "--method", "annealing"], "--method"),
        (["--controller", "pi", "--out", "gains.txt"], "--out"),
        (["--controller", "pi", "--duration", "2"], "--duration"),  # ends before the window (3.0 s) starts
    ],
)
def test_bad_options_exit_2_naming_the_option(argv, field, tmp_path, capsys):
    assert main(["tune", *argv, "--out", str(tmp_path / "g.toml")] if "--out" not in argv else ["tune", *argv]) == 2
    assert field in capsys.readouterr().err
    assert not (tmp_path / "g.toml").exists()


def test_a_gains_file_without_the_section_is_an_input_error(tmp_path, capsys):
    gains = tmp_path / "gains.toml"
    gains.write_text("[pid]\nkp = 1.0\nki = 1.0\nkd = 1.0\n")
    with pytest.raises(InputError, match="no \\[pi\\] section") as info:
        tune("pi", gains, budget=1)
    assert info.value.source == str(gains) and info.value.field == "pi"
    assert main(["tune", "--controller", "pi", "--gains", str(gains), "--out", str(tmp_path / "o.toml")]) == 2
    assert str(gains) in capsys.readouterr().err  # the file, not a flag: library errors name no CLI option
    gains.write_text("[pi]\nkp = 1.0\n")  # no start for ki and setpoint
    with pytest.raises(InputError, match="ki, setpoint"):
        tune("pi", gains, budget=1)
    assert main(["tune", "--controller", "pi", "--gains", str(tmp_path / "none.toml")]) == 2


def test_every_simulation_of_the_tuner_goes_through_the_comparison_run_path(monkeypatch):
    from mrdesign.control import compare

    cases, real = [], compare.simulate_setup

    def counted(setup, progress=None):
        cases.append(setup.case)
        return real(setup, progress)

    monkeypatch.setattr(compare, "simulate_setup", counted)
    r = tune("pi", duration=SHORT, budget=2, method="nelder-mead", references=("on",))
    assert [c.controller for c in cases] == ["off", "on", "pi", "pi"] and r.evaluations == 2
    assert all(c.duration_s == SHORT and c.rtol == 1e-7 for c in cases)
    start = {g.key: read_toml(DEFAULT_GAINS)["pi"][g.key] for g in TUNABLE["pi"]}
    assert {k: cases[2].gains["pi"][k] for k in start} == start  # the first trial is the file's start point
