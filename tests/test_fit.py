"""Identification of Bouc-Wen parameters (mrdesign.fit) and ``mrdesign fit --data``."""

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mrdesign.cli import main
from mrdesign.damper.boucwen import BoucWenParameters, simulate
from mrdesign.errors import FitConvergenceError, InputError
from mrdesign.fit.grid import build_grid
from mrdesign.fit.identify import FitOptions, identify, nrmse
from mrdesign.fit.simulator import simulate_constant_command
from mrdesign.fit.testdata import DamperRecord, read_test_table, records_from_table, validate_table

THESIS = BoucWenParameters.thesis()
VOLTAGES = (0.0, 0.75, 1.5, 2.25)  # Spencer et al. (1997) identification levels
SINES = ((2.5, 0.015), (1.0, 0.010))  # (frequency [Hz], amplitude [m]); the first is the paper's test


def sine_test(p, v, frequency, amplitude, cycles=2.5, rate=1000.0):
    """Noise-free force of damper ``p`` for a sinusoidal test, sampled at ``rate`` [Hz]."""
    w = 2 * np.pi * frequency
    t = np.linspace(0, cycles / frequency, int(cycles / frequency * rate) + 1)
    return simulate(p, t, lambda s: amplitude * np.sin(w * s), v, xdot=lambda s: amplitude * w * np.cos(w * s))


@pytest.fixture(scope="module")
def synthetic():
    """Tests of the published set with 2 % noise (sigma = 2 % of each test's peak force), and the truth."""
    rng = np.random.default_rng(7)
    records, truth = [], {}
    for v in VOLTAGES:
        for f, amplitude in SINES:
            sim = sine_test(THESIS, v, f, amplitude)
            force = sim.F_N.to_numpy()
            noisy = force + rng.normal(0.0, 0.02 * np.abs(force).max(), force.size)
            name = f"{v}V_{f}Hz"
            records.append(
                DamperRecord(
                    name, sim.t_s.to_numpy(), sim.x_m.to_numpy(), sim.xdot_m_s.to_numpy(), noisy, v, None, "table"
                )
            )
            truth[name] = force
    return records, truth


@pytest.fixture(scope="module")
def identified(synthetic):
    records, _ = synthetic
    return identify(records, FitOptions())


@pytest.mark.parametrize("v", [0.0, 2.25])
def test_fast_simulator_agrees_with_lsoda(v):
    """The fixed-step ROS2 simulator inside the objective against solve_ivp, and its error falls with the step."""
    sim = sine_test(THESIS, v, 2.5, 0.015)
    record = DamperRecord(
        "t", sim.t_s.to_numpy(), sim.x_m.to_numpy(), sim.xdot_m_s.to_numpy(), sim.F_N.to_numpy(), v, None, "table"
    )
    errors = []
    for resolution in (60, 250):
        grid = build_grid([record], resolution, 0.1)
        ydot = simulate_constant_command(
            THESIS.alpha(v),
            THESIS.c0(v),
            THESIS.c1(v),
            THESIS.k0,
            THESIS.gamma,
            THESIS.beta,
            THESIS.A,
            THESIS.n,
            grid.x,
            grid.xdot,
            grid.h,
        )
        force = THESIS.c1(v) * ydot[:, 0] + THESIS.k1 * (grid.x[:, 0] - THESIS.x0)
        reference = simulate(THESIS, grid.t[:, 0], grid.x[:, 0], v, xdot=grid.xdot[:, 0], rtol=1e-9).F_N.to_numpy()
        keep = grid.weight[:, 0] > 0
        errors.append(nrmse(force[keep], reference[keep]))
    assert errors[1] < 2e-3  # the fine grid of the polish and the joint fit
    assert errors[1] < errors[0] / 3


def test_identifies_the_published_set_from_noisy_tests(synthetic, identified):
    """Identifiability: published set + 2 % noise -> force NRMSE < 2 %, alpha, c0, c1 within 10 % (issue 4)."""
    records, truth = synthetic
    q = identified.parameters
    assert max(identified.nrmse.values()) < 0.02
    for r in records:  # against the noise-free truth the fit is far better than the noise
        sim = simulate(q, r.t, r.x, r.voltage, xdot=r.xdot)
        keep = (r.t - r.t[0]) >= 0.1 * r.duration
        assert nrmse(sim.F_N.to_numpy()[keep], truth[r.name][keep]) < 0.005
    for v in VOLTAGES:
        for law in ("alpha", "c0", "c1"):
            assert getattr(q, law)(v) == pytest.approx(getattr(THESIS, law)(v), rel=0.10), (law, v)
    assert -q.k1 * q.x0 == pytest.approx(-THESIS.k1 * THESIS.x0, rel=0.05)  # the accumulator force
    poor = {d["parameter"] for d in identified.identifiability["poorly_identifiable"]}
    assert {"alpha_a", "alpha_b", "c0a", "c1a", "f0"}.isdisjoint(poor)
    assert set(identified.identifiability["fixed"]) == {"A", "n", "eta"}  # no command steps: eta not seen


def test_a_single_command_level_leaves_the_voltage_slopes_unidentifiable(synthetic):
    """With one command level the slopes of the laws carry no information: they are fixed at 0 and the output
    says so (fixed, with a warning naming them)."""
    records, _ = synthetic
    result = identify([r for r in records if r.voltage == 1.5], FitOptions())
    assert {"alpha_b", "c0b", "c1b"} <= set(result.identifiability["fixed"])
    assert (result.parameters.alpha_b, result.parameters.c0b, result.parameters.c1b) == (0.0, 0.0, 0.0)
    assert any("command dependence" in w and "unidentified" in w for w in result.warnings)
    assert max(result.nrmse.values()) < 0.02


def test_the_fixed_a_is_structurally_unidentifiable():
    """The reason reported for fixing A: z -> s z with alpha/s, s A, gamma/s, beta/s (n = 2) gives the same force."""
    s = 3.7
    q = THESIS.replace(
        alpha_a=THESIS.alpha_a / s,
        alpha_b=THESIS.alpha_b / s,
        A=THESIS.A * s,
        gamma=THESIS.gamma / s,
        beta=THESIS.beta / s,
    )
    a, b = sine_test(THESIS, 1.5, 2.5, 0.015, cycles=1), sine_test(q, 1.5, 2.5, 0.015, cycles=1)
    np.testing.assert_allclose(b.F_N, a.F_N, atol=1e-4 * np.abs(a.F_N).max())
    np.testing.assert_allclose(b.z_m, s * a.z_m, atol=1e-4 * s * THESIS.z_max)


def test_identifiability_correlation_matrix_is_consistent(identified):
    corr = np.array(identified.identifiability["correlation"])
    n = len(identified.identifiability["parameters"])  # 9 nonlinear, k1 and one force constant per test
    assert corr.shape == (n, n) == (10 + len(identified.records), 10 + len(identified.records))
    np.testing.assert_allclose(np.diag(corr), 1.0, atol=1e-9)
    np.testing.assert_allclose(corr, corr.T, atol=1e-12)
    assert np.all(np.abs(corr) <= 1 + 1e-9)


def test_non_convergence_raises_with_the_best_residual(synthetic):
    records, _ = synthetic
    with pytest.raises(FitConvergenceError, match="best weighted sum of squared NRMSE") as err:
        identify(records[:2], FitOptions(max_nfev=1, maxiter=1, popsize=3))
    assert err.value.history


def write_table(path, records, command="V_V", velocity=True):
    rows = []
    for r in records:
        frame = {
            "test": r.name,
            "t_s": r.t,
            "x_m": r.x,
            "F_N": r.force,
            command: r.voltage if command == "V_V" else r.current,
        }
        if velocity:
            frame["xdot_m_s"] = r.xdot
        rows.append(pd.DataFrame(frame))
    pd.concat(rows).to_csv(path, index=False)
    return path


def good_table():
    t = np.linspace(0, 0.4, 41)
    return pd.DataFrame(
        {"test": "a", "t_s": t, "x_m": 0.01 * np.sin(2 * np.pi * 2.5 * t), "F_N": np.cos(t), "V_V": 1.0}
    )


@pytest.mark.parametrize(
    "edit, field, message",
    [
        (lambda d: d.drop(columns="F_N"), "F_N", "missing column"),
        (lambda d: d.drop(columns="V_V"), "V_V", "missing the command column"),
        # (an empty cell is a dropout, left out: tests/test_table_formats.py; an infinite value is refused)
        (lambda d: d.assign(x_m=d.x_m.where(d.index != 5, np.inf)), "x_m", "data row 6"),
        (lambda d: d.assign(t_s=d.t_s.where(d.index != 9, 0.0)), "t_s", "data row 10"),
        (lambda d: d.assign(test=["a"] * 20 + ["b"] * 10 + ["a"] * 11), "test", "contiguous"),
    ],
)
def test_bad_tables_are_rejected_naming_column_and_row(tmp_path, edit, field, message):
    path = tmp_path / "tests.csv"
    edit(good_table()).to_csv(path, index=False)
    with pytest.raises(InputError, match=message) as err:
        read_test_table(path)
    assert err.value.field == field
    assert err.value.source == str(path)


def test_currents_become_commands_through_the_driver():
    from mrdesign.damper.electrics import CurrentDriver

    table = good_table().drop(columns="V_V").assign(I_A=0.8)
    validate_table(table)
    driver = CurrentDriver()
    (record,) = records_from_table(table, driver=driver)
    assert record.voltage == pytest.approx(float(driver.voltage(0.8)))
    assert record.current == 0.8
    assert "Savitzky" in record.velocity_source
    # the derived velocity of a sampled sine (Savitzky-Golay) against the analytic one
    w = 2 * np.pi * 2.5
    np.testing.assert_allclose(record.xdot[5:-5], 0.01 * w * np.cos(w * record.t[5:-5]), rtol=0, atol=2e-3 * 0.01 * w)


def test_cli_fit_data_writes_a_loadable_parameter_file(tmp_path, synthetic):
    records, _ = synthetic
    data = write_table(tmp_path / "tests.csv", [r for r in records if r.voltage in (0.0, 2.25)])
    out = tmp_path / "out" / "damper.toml"  # --out names the folder; the file is damper.toml in it
    assert main(["fit", "--data", str(data), "--out", str(out.parent), "--json"]) == 0
    fitted = BoucWenParameters.from_toml(out)
    assert fitted.alpha(2.25) == pytest.approx(THESIS.alpha(2.25), rel=0.1)
    text = out.read_text()
    for key in ("file_sha256", "nrmse", "mrdesign_version", "created_utc", "poorly_identifiable", "driver"):
        assert key in text
    assert (tmp_path / "out" / "damper_0.000V.png").stat().st_size > 0
    assert (tmp_path / "out" / "damper_2.250V.png").stat().st_size > 0
    assert (tmp_path / "out" / "damper_summary.json").exists()


def test_cli_fit_exit_codes(tmp_path, synthetic, capsys):
    bad = tmp_path / "bad.csv"
    good_table().drop(columns="x_m").to_csv(bad, index=False)
    assert main(["fit", "--data", str(bad), "--out", str(tmp_path / "d.toml")]) == 2
    assert "x_m" in capsys.readouterr().err
    records, _ = synthetic
    data = write_table(tmp_path / "tests.csv", records[:2])
    assert main(["fit", "--data", str(data), "--out", str(tmp_path / "d.toml"), "--max-nfev", "1", "--no-figures"]) == 3
    assert not (tmp_path / "d.toml").exists()


def test_cli_fit_geometry_runs_fem_maps_virtual_tests_and_fit(tmp_path):
    """``mrdesign fit --geometry``: the shipped design end to end on a small test set (two currents)."""
    out = tmp_path / "damper.toml"
    geometry = Path(__file__).resolve().parents[1] / "geometry" / "rd1005-like.toml"
    code = main(
        [
            "fit",
            "--geometry",
            str(geometry),
            "--currents",
            "0,2",
            "--amplitudes",
            "0.015",
            "--frequencies",
            "2.5",
            "--eta",  # stated: the transient step response (the default, tens of seconds) is tested elsewhere
            "300",
            "--cache",
            str(tmp_path / "cache"),
            "--out",
            str(out),
            "--no-figures",
            "--json",
        ]
    )
    assert code == 0
    fitted = BoucWenParameters.from_toml(out)
    assert fitted.alpha(fitted.v_max) > fitted.alpha(fitted.v_min)  # the energised damper is stronger
    text = out.read_text()
    assert "geometry_sha256" in text and "virtual tests" in text
    assert fitted.eta == 300.0 and 'method = "stated"' in text  # where eta came from is recorded


def test_linearised_command_recovers_a_saturating_damper():
    """Truth: the published set driven by u = 2.25 tanh(I/0.8 A)/tanh(2.5), a damper whose field saturates
    with current. Tests given by current (a linear driver's V = 2.25 I/2 A alongside) cannot be fitted by
    laws linear in that V, but the linearising calibration maps each current back onto u: the calibrated
    voltages match u(I) and the fit error drops to the level of the noise-free published set."""
    currents = (0.0, 0.5, 1.0, 2.0)
    rng = np.random.default_rng(11)
    records, true_u = [], {}
    for current in currents:
        u = 2.25 * np.tanh(current / 0.8) / np.tanh(2.0 / 0.8)
        true_u[current] = u
        for f, amplitude in SINES:
            sim = sine_test(THESIS, u, f, amplitude)
            force = sim.F_N.to_numpy()
            noisy = force + rng.normal(0.0, 0.005 * np.abs(force).max(), force.size)
            records.append(
                DamperRecord(
                    f"{current}A_{f}Hz",
                    sim.t_s.to_numpy(),
                    sim.x_m.to_numpy(),
                    sim.xdot_m_s.to_numpy(),
                    noisy,
                    2.25 * current / 2.0,
                    current,
                    "table",
                )
            )
    linear = identify(records, FitOptions(command="as-given"))
    linearised = identify(records, FitOptions(command="linearised"))
    assert max(linearised.nrmse.values()) < 0.02
    assert max(linearised.nrmse.values()) < 0.5 * max(linear.nrmse.values())
    calibration = dict(zip(linearised.driver.calibration_A, linearised.driver.calibration_V))
    for current, u in true_u.items():
        assert calibration[current] == pytest.approx(u, abs=0.05 * 2.25)
    assert {r.voltage for r in linearised.records} == set(calibration.values())
    with pytest.raises(InputError, match="coil current of every test"):
        identify([dataclasses.replace(r, current=None) for r in records], FitOptions(command="linearised"))
