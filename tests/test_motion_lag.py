"""The lag of the motion channels behind force and command (mrdesign.fit.skew, issue 22): found, removed, said.

Records come from the independent model (tests/spencer_reference.py through ``lab_generator.sines_record``) with
the displacement channel recording the motion exactly ``lag`` late, as a transducer's signal conditioning does
(a two-pole low-pass at 250 Hz delays by 0.9 ms; on the NEES records of Spencer's prototype damper the fit finds
1.3 ms, and the accelerometer on the same actuator leads the displacement's second derivative by 0.8 ms).
"""

import multiprocessing
import tomllib

import numpy as np
import pandas as pd
import pytest

import lab_generator as lab
import numba
import spencer_reference
from spencer_reference import hysteretic_force
from mrdesign.cli import main
from mrdesign.fit.identify import FitOptions, identify, split_holdout
from mrdesign.fit.simulator import LAW_ORDER, simulate_command, simulate_constant_command, threads
from mrdesign.fit.skew import MAX_LAG_S, broadband, minimise_lag, retimed
from mrdesign.fit.testdata import records_from_table

TRUE = lab.SPENCER_SI
NOISE = 0.01  # the records' force noise, RMS / peak-to-peak of the noise-free force: the NRMSE floor
LAG = 1.0e-3  # [s]


def test_retimed_moves_the_motion_earlier_and_keeps_the_force_clock():
    t = np.linspace(0.0, 1.0, 3001)
    w = 2 * np.pi * 7.0
    table = pd.DataFrame({"test": "s", "t_s": t, "x_m": 0.005 * np.sin(w * t), "F_N": np.cos(w * t), "V_V": 1.0})
    record = records_from_table(table, motion="as-recorded", faults=False)[0]
    moved = retimed(record, 1.2e-3)
    inner = t < 1.0 - 1.2e-3
    assert np.max(np.abs(moved.x[inner] - 0.005 * np.sin(w * (t[inner] + 1.2e-3)))) < 1e-6 * 0.005
    assert np.array_equal(moved.force, record.force) and np.array_equal(moved.t, record.t)
    assert moved.valid is not None and not moved.valid[-1] and moved.valid[inner].all()
    assert retimed(record, 0.0) is record


@pytest.mark.parametrize("true_lag", [1.3e-3, -2.2e-3, 0.0])
def test_the_lag_search_finds_the_minimum_of_a_profile(true_lag):
    calls = []

    def cost(lag):
        calls.append(lag)
        return 1.0 + ((lag - true_lag) / 1e-3) ** 2

    lag, profile = minimise_lag(cost, known={0.0: cost(0.0)})
    assert lag == pytest.approx(true_lag, abs=0.1e-3) and len(profile) <= 5
    far, _ = minimise_lag(lambda lag: (lag - 0.02) ** 2)  # beyond the bound: the bound
    assert far == pytest.approx(MAX_LAG_S)


def test_only_broadband_records_are_searched():
    t = np.arange(0.0, 2.0, 1 / 2000)
    sine = pd.DataFrame({"test": "s", "t_s": t, "x_m": 0.01 * np.sin(2 * np.pi * 2 * t), "F_N": 0.0, "V_V": 1.0})
    sine["F_N"] = 1e3 * np.cos(2 * np.pi * 2 * t)
    assert not broadband(records_from_table(sine, faults=False)[0])
    assert broadband(records_from_table(lab.sines_record(TRUE, 1), faults=False)[0])


@pytest.fixture(scope="module")
def lagged_fit(tmp_path_factory):
    """``mrdesign fit`` with default options on a record whose x channel lags by 1 ms, another held out."""
    folder = tmp_path_factory.mktemp("lag")
    table = pd.concat([lab.sines_record(TRUE, s, motion_lag_s=LAG) for s in (1, 2)], ignore_index=True)
    table.to_csv(folder / "records.csv", index=False)
    out = folder / "damper.toml"
    argv = ["fit", "--data", str(folder / "records.csv"), "--holdout-tests", "rec2", "--out", str(out), "--no-figures"]
    assert main(argv + ["--quiet"]) == 0
    return table, out


def test_a_motion_channel_recorded_late_is_found_removed_and_said(lagged_fit):
    """The lag within 0.1 ms, the damper within 10 % (alpha as alpha z_max), the held-out NRMSE at the noise floor
    (as recorded, without the lag: well above it); the parameter file says the lag first and records it."""
    table, out = lagged_fit
    text = out.read_text()
    data = tomllib.loads(text)
    meta = data["metadata"]
    assert meta["motion_lag_s"] == pytest.approx(LAG, abs=0.1e-3)
    assert "motion channels lagged" in text.split("[parameters]")[0]
    assert any("lag" in w for w in meta["warnings"])
    p = {k: float(v) for k, v in data["parameters"].items()}
    for v in (0.0, 2.25):
        assert hysteretic_force(p, v) == pytest.approx(hysteretic_force(TRUE, v), rel=0.10), v
        for a, b in (("c0a", "c0b"), ("c1a", "c1b")):
            assert p[a] + p[b] * v == pytest.approx(TRUE[a] + TRUE[b] * v, rel=0.10), (a, v)
    assert meta["nrmse_held_out"]["rec2"] < 1.15 * NOISE
    assert meta["motion_lag"]["nrmse_as_recorded"] > 1.3 * meta["motion_lag"]["nrmse_with_lag"]


def test_the_printed_held_out_nrmse_is_what_an_independent_scorer_sees_with_the_recorded_lag(lagged_fit):
    """The independent model (tests/spencer_reference.py) driven by the held-out record's x re-timed by the file's
    lag (numpy's own interpolation of x and of its central difference) scores within 10 % of the printed NRMSE."""
    table, out = lagged_fit
    data = tomllib.loads(out.read_text())
    lag = data["metadata"]["motion_lag_s"]
    rows = table[table.test == "rec2"]
    t, x = rows.t_s.to_numpy(), rows.x_m.to_numpy()
    xdot = np.gradient(x, t)
    at = np.clip(t + lag, t[0], t[-1])
    p = {k: float(v) for k, v in data["parameters"].items()}
    model = spencer_reference.model_force(p, t, np.interp(at, t, x), np.interp(at, t, xdot), rows.V_V.to_numpy())
    scored = (t >= t[0] + 0.1 * (t[-1] - t[0])) & (t + lag <= t[-1])
    force = rows.F_N.to_numpy()[scored]
    err = model[scored] - force
    independent = np.sqrt(np.mean((err - err.mean()) ** 2)) / np.ptp(force)  # the held-out test's own force zero
    assert data["metadata"]["nrmse_held_out"]["rec2"] == pytest.approx(independent, rel=0.10)


def test_channels_recorded_together_keep_no_lag():
    """The same damper without a lag: the search's best lag is within 0.1 ms of none and none is removed."""
    table = pd.concat([lab.sines_record(TRUE, s) for s in (1, 2)], ignore_index=True)
    fit, held = split_holdout(records_from_table(table), tests=("rec2",))
    result = identify(fit, FitOptions(slew=False, filter="symmetric"), held_out_tests=held)
    assert result.motion_lag["lag_s"] == 0.0, result.motion_lag["reason"]
    assert abs(result.motion_lag["identified_s"]) < 0.1e-3
    assert not any("lag" in w for w in result.warnings)


def test_a_stated_lag_is_removed_without_a_search():
    table = lab.sines_record(TRUE, 1, motion_lag_s=LAG)
    result = identify(records_from_table(table), FitOptions(motion_lag=LAG, slew=False, filter="symmetric"))
    assert result.motion_lag == {"lag_s": LAG, "how": "stated (0: the channels as recorded)"}
    assert result.nrmse["rec1"] < 1.15 * NOISE


def test_lanes_simulated_on_several_threads_are_the_lanes_simulated_alone(monkeypatch):
    """The lag search's trial fits simulate the lanes of their Jacobians and populations on all cores, a slice of
    lanes per thread (here 3 threads for 7 lanes, whatever the machine): every lane bit for bit as alone."""
    monkeypatch.setattr(numba.config, "NUMBA_NUM_THREADS", 3)
    assert threads() == 3
    t = np.linspace(0.0, 0.2, 601)[:, None] * np.ones(2)
    x, xdot = 0.005 * np.sin(2 * np.pi * 15 * t), 0.005 * 2 * np.pi * 15 * np.cos(2 * np.pi * 15 * t)
    v, h = 2.25 * (np.sin(2 * np.pi * 40 * t) > 0), np.diff(t, axis=0)
    base = np.array([TRUE[name] for name in LAW_ORDER[:10]])
    laws = base * np.linspace(0.7, 1.3, 7)[:, None]
    ydot, u = simulate_command(laws, TRUE["A"], TRUE["n"], x, xdot, v, h)
    for lane, law in enumerate(laws):
        alone = simulate_command(law[None, :], TRUE["A"], TRUE["n"], x, xdot, v, h)
        assert np.array_equal(ydot[:, lane], alone[0][:, 0]) and np.array_equal(u[:, lane], alone[1][:, 0])
    alpha = TRUE["alpha_a"] * np.linspace(0.5, 1.5, 14).reshape(7, 2)  # (lanes, tests)
    shape = [TRUE[k] for k in ("c0a", "c1a", "k0", "gamma", "beta", "A", "n")]
    together = simulate_constant_command(alpha, *shape[:5], shape[5], shape[6], x, xdot, h)
    for lane in range(7):
        alone = simulate_constant_command(alpha[lane], *shape[:5], shape[5], shape[6], x, xdot, h)
        assert np.array_equal(together[:, lane], alone)


def _simulate_in_child(queue, laws, x, xdot, v, h):
    queue.put(simulate_command(laws, TRUE["A"], TRUE["n"], x, xdot, v, h)[0])


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="no fork on this platform")
def test_a_forked_process_simulates_on_threads_of_its_own():
    """A process forked after the fit's threads started (a process pool of the machine comparison) has none of
    them: it starts its own instead of waiting for ever on its parent's (which it did before the at-fork reset)."""
    t = np.linspace(0.0, 0.1, 301)[:, None]
    x, xdot, v, h = 0.005 * np.sin(60 * t), 0.3 * np.cos(60 * t), 1.0 + 0 * t, np.diff(t, axis=0)
    laws = np.array([TRUE[name] for name in LAW_ORDER[:10]]) * np.linspace(0.8, 1.2, 6)[:, None]
    here = simulate_command(laws, TRUE["A"], TRUE["n"], x, xdot, v, h)[0]  # the threads exist now
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_simulate_in_child, args=(queue, laws, x, xdot, v, h))
    child.start()
    try:
        there = queue.get(timeout=60)  # before join: a child blocks until its queue is read
    finally:
        child.join(5)
        if child.is_alive():
            child.kill()
    assert child.exitcode == 0 and np.array_equal(there, here)
