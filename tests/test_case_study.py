"""The controller comparison on the reference machine through the resonance passage, and its command line."""

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT

from mrdesign.cli import main
from mrdesign.control.compare import Case, metrics, run_cases

RESONANCE_END_S = 26.0  # the resonance window of the reference machine ends at 24.9 s (modes 0.58-2.83 Hz)


@pytest.fixture(scope="module")
def resonance_runs():
    """Passive-off, passive-on and PI over the resonance passage, shipped damper (Spencer 1997 set x 0.12)."""
    return run_cases([Case(name, duration_s=RESONANCE_END_S) for name in ("off", "on", "pi")], jobs=2)


def value(table, case, metric, window="resonance"):
    rows = table[(table.case == case) & (table.window == window) & (table.metric == metric)]
    return float(rows["value"].iloc[0])


def test_passive_on_reduces_the_tub_motion_through_resonance(resonance_runs):
    """More damping lowers the tub's RMS motion in every direction and its vertical and horizontal peaks
    through the resonance passage; it dissipates less, because the energised dampers stick more of the time
    (which is why the lateral peak, of a mode the stuck dampers stiffen, is not among the checks)."""
    table = metrics(resonance_runs)
    for direction in ("lateral", "vertical", "horizontal"):
        assert value(table, "on", f"tub_{direction}_rms_mm") < value(table, "off", f"tub_{direction}_rms_mm")
    for direction in ("vertical", "horizontal"):
        assert value(table, "on", f"tub_{direction}_peak_mm") < 0.8 * value(table, "off", f"tub_{direction}_peak_mm")
    assert value(table, "on", "damper_dissipation_J") < value(table, "off", "damper_dissipation_J")


def test_pi_lies_between_the_passive_cases(resonance_runs):
    """The PI commands damping only while the stroke exceeds its setpoint: its vertical tub motion lies
    between passive-off's and passive-on's, at a fraction of passive-on's coil energy, with its command
    inside 0..2.25 V and varying."""
    table = metrics(resonance_runs)
    off, on, pi = (value(table, c, "tub_vertical_rms_mm") for c in ("off", "on", "pi"))
    assert 0.9 * on < pi < 0.95 * off
    assert 0 < value(table, "pi", "coil_energy_J") < 0.5 * value(table, "on", "coil_energy_J")
    assert 0 < value(table, "pi", "command_peak_V") <= 2.25
    volts = resonance_runs["pi"][0].filter(regex="_voltage_V$").to_numpy()
    assert volts.min() >= 0.0 and volts.max() <= 2.25
    assert len(np.unique(np.round(volts, 6))) > 10  # a varying command, not a passive one


def test_sampled_control_with_noise_is_repeatable():
    """On-off skyhook switches on the signs of measured velocities, so sensor noise changes its commands;
    with the same seed the whole run repeats exactly."""
    noise = {"stroke_velocity_m_s": 2e-3, "tub_velocity_m_s": 2e-3}
    case = Case("skyhook", duration_s=3.0, noise=noise, delay_samples=2, seed=4)
    first, second = run_cases([case], jobs=1), run_cases([case], jobs=1)
    pd.testing.assert_frame_equal(first["skyhook"][0], second["skyhook"][0])
    other = run_cases([Case("skyhook", duration_s=3.0, noise=noise, delay_samples=2, seed=5)], jobs=1)
    assert not first["skyhook"][0]["damper1_voltage_V"].equals(other["skyhook"][0]["damper1_voltage_V"])


def test_machine_compare_command(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(["machine", "--compare", "off,skyhook", "--duration", "4", "--out", str(out), "--jobs", "1"])
    assert code == 0
    assert "| metric | off | skyhook |" in capsys.readouterr().out
    table = pd.read_csv(out / "metrics.csv")
    assert set(table["case"]) == {"off", "skyhook"}
    for name in (
        "metrics.md",
        "tub_vertical.png",
        "tub_vertical_panels.png",
        "case_accel_damper1.png",
        "summary_skyhook.json",
    ):
        assert (out / name).exists()
    assert main(["machine", "--compare", "off,fuzzy", "--duration", "2", "--out", str(out)]) == 2
    assert "--compare" in capsys.readouterr().err
    assert main(["machine", "--controller", "pi", "--noise", "stroke_m=abc", "--duration", "2", "--out", str(out)]) == 2
    assert "--noise" in capsys.readouterr().err


def test_design_chain_fits_once_and_the_api_and_cli_compare_alike(tmp_path, monkeypatch, capsys):
    """``mrdesign machine --geometry``: FEM -> maps -> virtual tests -> fit, then reused from the cache; and
    ``md.compare(damper=md.fit_design(d))`` gives the metrics of ``mrdesign machine --geometry d --compare``, coil
    energy included: both take the design's coil and driver from the one FittedDamper."""
    import json

    import mrdesign as md
    from mrdesign.damper.fitted import FittedDamper
    from mrdesign.fit import chain

    washer = ROOT / "geometry" / "washer.toml"
    damper = chain.fitted_damper(washer, tmp_path)
    assert isinstance(damper, FittedDamper)
    assert damper.parameters.alpha(2.25) > damper.parameters.alpha(0.0)

    def no_fit(*args, **kwargs):
        raise AssertionError("refitted a design that is in the cache")

    monkeypatch.setattr(chain, "fit_table", no_fit)
    assert chain.fitted_damper(washer, tmp_path) == damper
    # 4 s: the resonance window of the reference machine opens at 3.0 s, so it holds a second of each run
    api = md.compare(
        damper=md.fit_design(washer, cache_dir=tmp_path), controllers=("off", "on"), duration_s=4.0, jobs=1
    )
    argv = ["machine", "--geometry", str(washer), "--cache", str(tmp_path), "--compare", "off,on", "--duration", "4"]
    capsys.readouterr()
    assert main([*argv, "--jobs", "1", "--out", str(tmp_path / "run"), "--no-figures", "--json"]) == 0
    cli = pd.DataFrame(json.loads(capsys.readouterr().out)["metrics"])
    mine = api.metrics.reset_index(drop=True)
    assert len(mine) > 20 and list(cli.columns) == list(mine.columns)
    pd.testing.assert_frame_equal(cli, mine, check_exact=True)  # JSON floats are exact (repr round trip)
    # the coil energy is the design's coil, R I_max^2 per damper while passive-on holds v_max (trapezoid of a
    # constant over the window's samples), not the RD-1005-3's 5 ohm
    design = md.load_design(washer)
    t = api.runs["on"].table["t_s"].to_numpy()
    window = api.runs["on"].summary["windows"]["resonance"]
    inside = t[(t >= window["t_start_s"]) & (t <= min(window["t_end_s"], t[-1]))]
    expected = 2 * design.piston.coil_resistance * design.driver.current_max_A**2 * (inside[-1] - inside[0])
    energy = mine[(mine.case == "on") & (mine.window == "resonance") & (mine.metric == "coil_energy_J")]["value"]
    assert float(energy.iloc[0]) == pytest.approx(expected, rel=1e-9)
    assert design.piston.coil_resistance != pytest.approx(5.0, rel=0.05)
    assert (tmp_path / "run" / "damper.toml").is_file()  # the damper beside the results it made


def test_tub_motion_relative_to_the_case(resonance_runs):
    """Without walking (resonance passage), the tub seen from the case is the difference of the two world-frame
    displacements up to the case's small rotations (about 1e-4 rad over a 0.05 m lever)."""
    table = resonance_runs["on"][0]
    for direction in ("lateral", "vertical", "horizontal"):
        difference = table[f"tub_{direction}_m"] - table[f"case_{direction}_m"]
        assert np.max(np.abs(table[f"tub_rel_{direction}_m"] - difference)) < 2e-5
        assert np.abs(table[f"tub_rel_{direction}_m"]).max() > 1e-4  # and it is not zero
    assert table["tub_rel_vertical_m"].iloc[0] == 0.0
