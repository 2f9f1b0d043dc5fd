"""Identification from laboratory-like data (issue 12): noisy motion, command steps, units, offsets, intervals.

Reference data come from ``lab_generator`` (an independent implementation of Spencer et al. 1997, integrated
by Radau, with the rig's sensors), never from the code under test; the analytic references are named next to
each tolerance.
"""

import dataclasses

import numpy as np
import pandas as pd
import pytest

import lab_generator as lab
from mrdesign.cli import main
from mrdesign.damper.boucwen import BoucWenParameters, simulate
from mrdesign.errors import InputError
from mrdesign.fit.grid import build_grid, command_nodes
from mrdesign.fit import plots
from mrdesign.fit.identify import FitOptions, group_by_command, identify, nrmse, score
from mrdesign.fit.identify import scored_force as score_force
from mrdesign.fit.motion import estimate_motion
from mrdesign.fit.simulator import LAW_ORDER, simulate_command
from mrdesign.fit.testdata import read_test_table, records_from_table, validate_table
from mrdesign.fit.uncertainty import jackknife
from mrdesign.plotting import subplots

TRUE = lab.SPENCER_SI
THESIS = BoucWenParameters.thesis()
TRUE_PARAMETERS = BoucWenParameters(**TRUE, v_min=0.0, v_max=2.25)  # the generator's set as the package's type


def law(p, name, v):
    a, b = {"alpha": ("alpha_a", "alpha_b"), "c0": ("c0a", "c0b"), "c1": ("c1a", "c1b")}[name]
    return p[a] + p[b] * v


def small_programme(cycles=2.0):
    """Four tests: 0 and 2.25 V x (2.5 Hz, 10 mm) and (5 Hz, 5 mm), faded in, damper starting at rest."""
    return [
        lab.LabTest(f"{v:g}V_{f:g}Hz", f, a, v, cycles) for v in (0.0, 2.25) for f, a in ((2.5, 0.010), (5.0, 0.005))
    ]


@pytest.fixture(scope="module")
def noisy_table():
    """The issue's sensors: 5 µm x noise, 1 µm quantisation, 0.3 % velocity noise, 1.5 % force noise, +20 N."""
    table, truth = lab.run_programme(small_programme(), lab.Sensors(f_offset=20.0), seed=3)
    return table, truth


def test_generator_agrees_with_the_production_model():
    """Two independent implementations of the same equations (lab_generator: Radau on its own right-hand side;
    mrdesign: LSODA with the analytic Jacobian), exact motion, a command step: agree to 1e-5 of the force range."""
    test = lab.LabTest("step", 2.5, 0.010, 0.0, 1.0, steps=[(0.21037, 2.25)])
    t = np.arange(801) / 2000.0
    reference = lab.true_force(test, t)
    sim = simulate(
        THESIS,
        t,
        lambda s: test.motion(s)[0],
        lambda s: test.command(s),
        xdot=lambda s: test.motion(s)[1],
        rtol=1e-9,
        max_step=2e-4,
    )
    assert np.max(np.abs(sim.F_N.to_numpy() - reference)) < 1e-5 * np.ptp(reference)


def test_motion_estimate_of_a_noisy_quantised_sine():
    """A 2.5 Hz, 10 mm sine with 5 µm noise and 1 µm quantisation: the periodic model recovers the analytic
    x and ẋ = Xω cos ωt to far below the noise (5 µm, and the 0.3 % velocity noise a rig would add)."""
    rng = np.random.default_rng(1)
    t = np.arange(2401) / 2000.0
    w = 2 * np.pi * 2.5
    x = 1e-6 * np.round((0.010 * np.sin(w * t) + rng.normal(0, 5e-6, t.size)) / 1e-6)
    est = estimate_motion(t, x)
    assert "periodic" in est.method and est.frequency == pytest.approx(2.5, rel=1e-4)
    assert np.max(np.abs(est.x - 0.010 * np.sin(w * t))) < 1.5e-6
    assert np.max(np.abs(est.xdot - 0.010 * w * np.cos(w * t))) < 1e-3 * 0.010 * w
    assert est.noise_rms == pytest.approx(5e-6, rel=0.15)  # from the MAD of second differences


def test_motion_estimate_with_a_fade_in_and_a_non_periodic_motion():
    """Fade-in: the periodic model is used only after it, the local polynomial before (error within 1 % of the
    peak velocity everywhere). A chirp is not periodic: the broadband estimate (unfiltered without noise), accurate."""
    test = lab.LabTest("fade", 2.5, 0.010, 0.0, 3.0)
    t = np.arange(2401) / 2000.0
    x, xd = test.motion(t)
    est = estimate_motion(t, x + np.random.default_rng(2).normal(0, 2e-6, t.size))
    assert 0.15 < est.periodic_from <= 0.5  # the fade lasts 0.2 s
    assert np.max(np.abs(est.xdot - xd)) < 0.01 * np.abs(xd).max()
    phase = 2 * np.pi * (1.0 * t + 2.0 * t**2)  # 1 Hz rising at 4 Hz/s
    chirp, chirp_rate = 0.01 * np.sin(phase), 0.01 * np.cos(phase) * 2 * np.pi * (1.0 + 4.0 * t)
    est = estimate_motion(t, chirp)
    assert "broadband" in est.method and "periodic model" not in est.method
    assert np.max(np.abs(est.xdot - chirp_rate)[20:-20]) < 2e-3 * np.abs(chirp_rate).max()


@pytest.mark.parametrize("v", [0.0, 2.25])
def test_fast_simulator_with_a_command_step_against_lsoda(v):
    """The ROS2 simulator with the exactly filtered command against LSODA at rtol 1e-9 through a command step
    (both read the sampled command the same way: :func:`mrdesign.fit.grid.command_nodes`)."""
    test = lab.LabTest("s", 2.5, 0.010, v, 1.0, steps=[(0.2103, 2.25 - v)], fade_in=False)
    t = np.arange(801) / 2000.0
    x, xd = test.motion(t)
    record = records_from_table(
        pd.DataFrame({"test": "s", "t_s": t, "x_m": x, "xdot_m_s": xd, "F_N": np.cos(t), "V_V": test.command(t)}),
        motion="as-recorded",
    )[0]
    grid = build_grid([record], 600, 0.0)
    laws = [
        [
            THESIS.alpha_a,
            THESIS.alpha_b,
            THESIS.c0a,
            THESIS.c0b,
            THESIS.c1a,
            THESIS.c1b,
            THESIS.k0,
            THESIS.gamma,
            THESIS.beta,
            THESIS.eta,
        ]
    ]
    ydot, u = simulate_command(laws, THESIS.A, THESIS.n, grid.x, grid.xdot, grid.command, grid.h)
    force = (THESIS.c1a + THESIS.c1b * u[:, 0, 0]) * ydot[:, 0, 0] + THESIS.k1 * (grid.x[:, 0] - THESIS.x0)
    ref = simulate(
        THESIS,
        grid.t[:, 0],
        lambda s: test.motion(s)[0],
        lambda s: np.interp(s, *command_nodes(t, test.command(t))),
        xdot=lambda s: test.motion(s)[1],
        rtol=1e-9,
        max_step=2e-4,
    ).F_N.to_numpy()
    assert nrmse(force, ref) < 1e-3


def test_noisy_motion_no_longer_biases_the_fit(noisy_table):
    """Errors in variables: with the issue's sensor noise, fitting the recorded x, ẋ biases α by tens of % (this
    is the failure the test guards against: it must show here), the estimated motion brings α, c0, c1 within
    10 % of the generator's set (Spencer et al. 1997 Table 1). The +20 N sensor offset, stated, is kept out
    of the preload k1·x0 = 71.5 N."""
    table, truth = noisy_table
    validate_table(table)
    options = FitOptions(maxiter=25)
    raw = identify(records_from_table(table, motion="as-recorded"), options, force_offset=20.0)
    est = identify(records_from_table(table), options, force_offset=20.0)
    p_raw, p_est = raw.parameters.to_dict(), est.parameters.to_dict()
    worst_raw = max(abs(law(p_raw, n, v) / law(TRUE, n, v) - 1) for n in ("alpha", "c0", "c1") for v in (0, 2.25))
    assert worst_raw > 0.15
    for name in ("alpha", "c0", "c1"):
        for v in (0.0, 2.25):
            assert law(p_est, name, v) == pytest.approx(law(TRUE, name, v), rel=0.10), (name, v)
    assert est.force["preload_f0_N"] == pytest.approx(TRUE["k1"] * TRUE["x0"], abs=3.0)
    assert est.exponent["n_suggested"] == pytest.approx(TRUE["n"], abs=0.2)  # the generator's n = 2 is kept
    assert not any("exponent" in w for w in est.warnings)
    # scored with the motion fitted to, the fit is at the noise level; with the recorded (noisy) motion its
    # printed NRMSE is what the generator's own parameters score there, within 10 %
    assert max(est.nrmse_fit_motion.values()) < 0.02
    records = records_from_table(table)
    floor = {r.name: score(TRUE_PARAMETERS, TRUE["k1"], est.force["constant_N"][r.name], r, 0.1) for r in records}
    for name, value in est.nrmse.items():
        assert value <= 1.1 * floor[name], (name, value, floor[name])
    # the intervals hold their estimate (their coverage of the truth is measured on 20 programmes of 12 tests by
    # benchmarks/fit_lab.py; four tests are too few for it)
    truth = {
        "alpha(v_max)": law(TRUE, "alpha", 2.25),
        "c0(v_max)": law(TRUE, "c0", 2.25),
        "c1(v_max)": law(TRUE, "c1", 2.25),
        "alpha(v_min)": law(TRUE, "alpha", 0.0),
        "f0": TRUE["k1"] * TRUE["x0"],
        "k1": TRUE["k1"],
    }
    for name, value in truth.items():
        box = est.intervals["values"][name]
        assert box["low"] <= box["value"] <= box["high"]
        if name != "k1":  # k1 (7.5 N over the stroke) is not identified by four tests: its interval says so
            assert box["high"] - box["low"] < 0.2 * abs(value), (name, box)  # the others are not vacuous


def test_command_steps_identify_eta():
    """Two step tests (0 -> 2.25 -> 0.75 V, 2.25 -> 0 -> 1.5 V) beside constant tests at 0 and 2.25 V identify
    the command filter (generator: η = 190 1/s) within 10 %, from a start at 60 1/s."""
    tests = [lab.LabTest(f"{v:g}V", 2.5, 0.010, v, 2.0) for v in (0.0, 2.25)] + lab.step_programme()
    table, _ = lab.run_programme(tests, lab.Sensors(), seed=4)
    result = identify(records_from_table(table), FitOptions(eta=60.0, maxiter=25))
    assert result.eta_identified
    assert result.parameters.eta == pytest.approx(TRUE["eta"], rel=0.10)
    assert "eta" not in result.identifiability["fixed"]
    assert result.filter_selection["chosen"] == "symmetric"  # the generator's filter falls as it rises
    assert max(result.nrmse_fit_motion.values()) < 0.02


def test_jackknife_step_is_the_exact_leave_one_test_out_solution_of_a_linear_problem():
    """For a linear least-squares problem the Gauss–Newton step from the optimum is exact: the linearised per-test
    jackknife must equal refitting without each test (ordinary least squares)."""
    rng = np.random.default_rng(5)
    tests, rows = 5, 40
    test_of_row = np.repeat(np.arange(tests), rows)
    a = np.column_stack([rng.normal(size=tests * rows), rng.normal(size=tests * rows), np.ones(tests * rows)])
    y = a @ np.array([1.0, -2.0, 0.5]) + rng.normal(0, 0.1, tests * rows)
    theta = np.linalg.lstsq(a, y, rcond=None)[0]
    steps = jackknife(a, a @ theta - y, test_of_row, groups=np.zeros(tests, dtype=int), n_theta_nonlinear=1)
    for j in range(tests):
        keep = test_of_row != j
        exact = np.linalg.lstsq(a[keep], y[keep], rcond=None)[0]
        np.testing.assert_allclose(theta + steps[j], exact, rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------------------------------------------------------
# units and formats


def sine_table(**scale):
    """One SI test table (2.5 Hz, 10 mm; force of a few hundred N; 1.2 A command)."""
    t = np.arange(1001) / 2000.0
    w = 2 * np.pi * 2.5
    return pd.DataFrame(
        {
            "test": "a",
            "t_s": t,
            "x_m": 0.01 * np.sin(w * t),
            "xdot_m_s": 0.01 * w * np.cos(w * t),
            "F_N": 800 * np.tanh(np.cos(w * t) / 0.1),
            "I_A": 1.2,
        }
    )


@pytest.mark.parametrize(
    "column, factor, likely",
    [
        ("x_m", 1e3, "mm"),
        ("F_N", 1e-3, "kN"),
        ("t_s", 1e3, "ms"),
        ("xdot_m_s", 1e2, "cm/s"),
        ("xdot_m_s", 1e3, "mm/s"),
        ("I_A", 1e3, "mA"),
    ],
)
def test_data_in_other_units_exit_2_naming_file_column_and_unit(tmp_path, capsys, column, factor, likely):
    table = sine_table()
    table[column] *= factor
    if column == "x_m":
        table["xdot_m_s"] *= factor  # a file in mm throughout
    path = tmp_path / "tests.csv"
    table.to_csv(path, index=False)
    assert main(["fit", "--data", str(path), "--out", str(tmp_path / "d.toml")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and column in err and likely in err and "--units" in err
    assert not (tmp_path / "d.toml").exists()


def test_stated_units_suffixes_and_a_unit_row_convert_to_si(tmp_path):
    """mm/kN/ms/mm/s/mA stated three ways (bare DAQ names with --units, unit suffixes, bare names with a unit row)
    read back as the SI table (factors exact powers of ten)."""
    si = sine_table()
    scaled = si.assign(
        t_s=si.t_s * 1e3, x_m=si.x_m * 1e3, xdot_m_s=si.xdot_m_s * 1e3, F_N=si.F_N * 1e-3, I_A=si.I_A * 1e3
    )
    a = tmp_path / "a.csv"
    bare = {"t_s": "t", "x_m": "x", "xdot_m_s": "xdot", "F_N": "F", "I_A": "I"}  # a DAQ header without units
    scaled.rename(columns=bare).to_csv(a, index=False)
    by_option = read_test_table(a, units={"t": "ms", "x": "mm", "xdot": "mm/s", "F": "kN", "I": "mA"})
    b = tmp_path / "b.csv"
    scaled.rename(columns={"t_s": "t_ms", "x_m": "x_mm", "xdot_m_s": "xdot_mm_s", "F_N": "F_kN", "I_A": "I_mA"}).to_csv(
        b, index=False
    )
    by_suffix = read_test_table(b)
    c = tmp_path / "c.csv"
    c.write_text("test,t,x,xdot,F,I\n-,ms,mm,mm/s,kN,mA\n" + scaled.to_csv(index=False, header=False))
    by_row = read_test_table(c)
    for table in (by_option, by_suffix, by_row):
        for col in ("t_s", "x_m", "xdot_m_s", "F_N", "I_A"):
            np.testing.assert_allclose(table[col].to_numpy(), si[col].to_numpy(), rtol=1e-12, atol=1e-15)
    assert by_row.attrs["units"]["x"] == "mm"


@pytest.mark.parametrize("sep, decimal", [(";", ","), ("\t", "."), (";", ".")])
def test_separators_are_detected(tmp_path, sep, decimal):
    si = sine_table()
    path = tmp_path / "tests.csv"
    si.to_csv(path, index=False, sep=sep, decimal=decimal)
    table = read_test_table(path)
    np.testing.assert_allclose(table["F_N"].to_numpy(), si["F_N"].to_numpy(), rtol=1e-12)


def test_a_command_outside_the_range_names_the_option_and_a_single_test_fits_with_a_warning(tmp_path, capsys):
    """A 0-5 V driver: refused without --command-range (file, column, option named), fitted with it; one test
    leaves the command dependence unidentified, which the run says."""
    test = lab.LabTest("one", 2.5, 0.010, 4.0, 2.0)
    table, _ = lab.run_programme([test], lab.Sensors(), seed=6)
    path = tmp_path / "five_volt.csv"
    table.to_csv(path, index=False)
    out = tmp_path / "d.toml"
    assert main(["fit", "--data", str(path), "--out", str(out), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "V_V" in err and "--command-range" in err
    assert (
        main(["fit", "--data", str(path), "--out", str(out), "--no-figures", "--command-range", "0:5", "--json"]) == 0
    )
    err = capsys.readouterr().err
    assert "command dependence" in err and "unidentified" in err
    fitted = BoucWenParameters.from_toml(out)
    assert (fitted.v_min, fitted.v_max) == (0.0, 5.0)
    assert fitted.alpha_b == 0.0
    section = out.read_text().split("[parameters]")[1].split("[command]")[0]
    assert "\nf0 = " in section and "\nx0 = " not in section
    assert main(["fit", "--data", str(path), "--out", str(out), "--command-range", "5:0"]) == 2


def test_parameter_file_preload_is_backward_compatible(tmp_path):
    """Files with x0 (every earlier file) still read; f0 = k1·x0 is the alternative; both, or f0 with k1 = 0,
    are refused naming the key."""
    p = THESIS.to_dict()
    body = "\n".join(f"{k} = {v!r}" for k, v in p.items() if k not in ("v_min", "v_max", "x0"))
    old = tmp_path / "old.toml"
    old.write_text(f"[parameters]\n{body}\nx0 = {p['x0']!r}\n")
    new = tmp_path / "new.toml"
    new.write_text(f"[parameters]\n{body}\nf0 = 71.5\n")
    assert BoucWenParameters.from_toml(old) == THESIS
    q = BoucWenParameters.from_toml(new)
    assert q.k1 * q.x0 == pytest.approx(71.5, rel=1e-12) and q.x0 == pytest.approx(0.143, rel=1e-12)
    both = tmp_path / "both.toml"
    both.write_text(f"[parameters]\n{body}\nf0 = 71.5\nx0 = 0.1\n")
    with pytest.raises(InputError, match="not both"):
        BoucWenParameters.from_toml(both)
    zero = tmp_path / "zero.toml"
    zero.write_text(f"[parameters]\n{body.replace('k1 = 500.0', 'k1 = 0.0')}\nf0 = 71.5\n")
    with pytest.raises(InputError, match="k1 > 0") as err:
        BoucWenParameters.from_toml(zero)
    assert err.value.field == "parameters.k1"


def test_a_step_between_two_samples_is_read_as_a_step():
    """A jump of the command from rest is a zero-order hold at the sample where the new value appears; a slow
    ramp and noise stay linear."""
    t = np.arange(6) * 1e-3
    nodes_t, nodes_v = command_nodes(t, np.array([0.0, 0.0, 0.0, 2.25, 2.25, 2.25]))
    assert np.interp(2.999e-3, nodes_t, nodes_v) == 0.0  # the old value up to the new sample
    assert np.interp(3e-3, nodes_t, nodes_v) == 2.25
    t_ramp = np.arange(30) * 1e-3
    ramp = np.clip(np.linspace(-0.5, 2.75, 30), 0.0, 2.25)  # from rest, 0.11 V a sample: 5 % of the span
    assert np.array_equal(command_nodes(t_ramp, ramp)[0], t_ramp)  # a ramp is not a step


def test_command_steps_at_samples_identify_eta_without_a_half_sample_bias():
    """Steps that happen at a sample (a digitally generated command, 1 kHz logging) with η = 100 1/s: read as
    ramps between the samples, the fit gave η = 93.5 1/s (the response starts half a sample early: η·h/2 = 5 %);
    read as steps, within 3 % (the generator's η is the reference)."""
    rate, eta = 1000.0, 100.0
    at_sample = lambda s: round(s * rate) / rate  # noqa: E731
    tests = [lab.LabTest(f"{v:g}V", 2.5, 0.010, v, 2.0) for v in (0.0, 2.25)] + [
        lab.LabTest("up", 2.5, 0.010, 0.0, 3.0, steps=[(at_sample(0.53037), 2.25), (at_sample(0.93021), 0.75)]),
        lab.LabTest("down", 2.5, 0.010, 2.25, 3.0, steps=[(at_sample(0.47011), 0.0), (at_sample(0.87029), 1.5)]),
    ]
    table, _ = lab.run_programme(tests, lab.Sensors(rate=rate), p={**lab.SPENCER_SI, "eta": eta}, seed=4)
    result = identify(records_from_table(table), FitOptions(eta=60.0, maxiter=25))
    assert result.parameters.eta == pytest.approx(eta, rel=0.03)


def test_a_fixed_exponent_the_data_contradict_is_flagged():
    """The generator's damper with n = 1.5 (γ, β rescaled to Spencer's z_max) fitted with n fixed at 2: α comes
    out several % low; the score test at the optimum points to n ≈ 1.4 and the fit says so."""
    z_max = (TRUE["A"] / (TRUE["gamma"] + TRUE["beta"])) ** 0.5
    factor = TRUE["A"] / z_max**1.5 / (TRUE["gamma"] + TRUE["beta"])
    p = {**TRUE, "n": 1.5, "gamma": TRUE["gamma"] * factor, "beta": TRUE["beta"] * factor}
    table, _ = lab.run_programme(small_programme(), lab.Sensors(), p=p, seed=3)
    result = identify(records_from_table(table), FitOptions(maxiter=25))
    assert result.exponent["n_suggested"] == pytest.approx(1.5, abs=0.2)
    assert any("fixed at n = 2 but the data point to n of about 1." in w for w in result.warnings)


def test_a_filter_that_falls_faster_than_it_rises_is_identified(tmp_path, monkeypatch):
    """The generator's damper with the asymmetric filter (rises at 120 1/s, falls at 500 1/s; its own equations,
    Radau) under command steps up and down between samples at 5 kHz: Spencer's single η misfits the falls, the
    default fit finds both rates within 10 % (a step is located to within a sample, 0.2 ms: 10 % of 1/500 s)."""
    p = {**TRUE, "eta": 120.0, "eta_fall": 500.0}
    tests = [lab.LabTest(f"{v:g}V", 2.5, 0.010, v, 2.0) for v in (0.0, 2.25)] + lab.step_programme()
    table, _ = lab.run_programme(tests, lab.Sensors(rate=5000.0), p=p, seed=4)
    records = records_from_table(table)
    asymmetric = identify(records, FitOptions(eta=60.0, maxiter=25))
    symmetric = identify(records, FitOptions(eta=60.0, maxiter=25, filter="symmetric"))
    assert asymmetric.parameters.eta == pytest.approx(120.0, rel=0.10)
    assert asymmetric.parameters.eta_fall == pytest.approx(500.0, rel=0.10)
    assert asymmetric.filter_selection["chosen"] == "asymmetric"
    steps = [r.name for r in records if r.varying]
    assert max(asymmetric.nrmse_fit_motion[s] for s in steps) < 0.8 * max(symmetric.nrmse_fit_motion[s] for s in steps)
    assert_figures_draw_the_scored_model(asymmetric, tmp_path, monkeypatch)


def assert_figures_draw_the_scored_model(result, folder, monkeypatch):
    """The overlay figures draw the model the fit scored (`scored_force`: recorded motion, the chosen filter, the
    test's force constant; its NRMSE is the printed one), and Spencer's single η (the filter the fit did not
    choose) drawn instead would differ visibly."""
    figures = []

    def capture(*args, **kwargs):
        fig, axes = subplots(*args, **kwargs)
        figures.append(fig)
        return fig, axes

    monkeypatch.setattr(plots, "subplots", capture)
    plots.plot_all_levels(result.records, result.parameters, folder, 0.1, curves=result.curves)
    groups = group_by_command(result.records)
    assert len(figures) == len(groups)
    for fig, group in zip(figures, groups):
        lines = fig.axes[0].lines  # per test: the measured dots, then the model line (then the legend's proxies)
        for k, r in enumerate(group):
            model = lines[2 * k + 1]
            samples = np.isin(r.t, model.get_xdata())
            constant = result.force["constant_N"][r.name]
            scored = score_force(result.parameters, result.parameters.k1, constant, r)
            assert score(result.parameters, result.parameters.k1, constant, r, 0.1) == pytest.approx(
                result.nrmse[r.name], rel=1e-9
            )
            np.testing.assert_allclose(model.get_ydata(), scored[samples], rtol=0, atol=1e-9 * np.ptp(r.force))
            if r.varying:
                spencer = dataclasses.replace(result.parameters, eta_fall=None)
                other = score_force(spencer, spencer.k1, constant, r)[samples]
                assert np.max(np.abs(other - model.get_ydata())) > 0.01 * np.ptp(r.force)


def test_the_fit_simulator_filters_a_slew_limited_command_exactly():
    """The fit's filter step for u' = clip(eta (v - u), -r, r) with v linear between samples against the same ODE
    integrated by explicit Euler at 4000 substeps per sample (first order: its own error ~1e-5 V here): a step up
    and a step down between samples at 3 kHz, each first at the limit (r = 200 V/s against eta 2.25 V = 675 V/s)
    and then in the exponential lag. (With eta_fall != eta the fit takes the rate of the step's end over the one
    step in which v crosses u: 5e-4 V off here, the asymmetric filter's approximation, not the limit's.)"""
    h = 1.0 / 3000.0
    v = np.where((np.arange(61) > 5) & (np.arange(61) <= 40), 2.25, 0.0)
    eta, eta_fall, slew = 300.0, 300.0, 200.0
    laws = [[*(getattr(THESIS, k) for k in LAW_ORDER[:9]), eta, eta_fall, slew]]
    zeros = np.zeros((v.size, 1))
    _, u = simulate_command(laws, THESIS.A, THESIS.n, zeros, zeros, v[:, None], np.full((v.size - 1, 1), h))
    ref, state, sub = [0.0], 0.0, 4000
    for k in range(v.size - 1):
        for i in range(sub):
            vs = v[k] + (v[k + 1] - v[k]) * (i + 0.5) / sub
            rate = (eta if vs >= state else eta_fall) * (vs - state)
            state += h / sub * min(max(rate, -slew), slew)
        ref.append(state)
    np.testing.assert_allclose(u[:, 0, 0], ref, atol=5e-5)
    assert 2.25 - slew / eta < u[40, 0, 0] < 2.25  # the rise went past the limit into the lag before the fall
