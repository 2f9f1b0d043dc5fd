"""The held-out NRMSE the default fit prints is the error its user will see, also when the damper is not a
modified Bouc-Wen model (issue 22: the printed number was scored against a smoothed motion, 12.5 % printed where
the recorded motion gave 5.0 %).

The record comes from ``lab_mismatch`` (driver and fluid lags, a Bingham/Herschel-Bulkley element behind the
fluid's compressibility and inertia, Stribeck seal friction: not Spencer's equations), 1.2 s of random 0-50 Hz
motion at 3 kHz with the command switched about 40 times a second, recorded with 5 um displacement noise, 1.5 %
force noise, no velocity column and a ringing command channel. The independent score is ``spencer_reference``
(its own RK4 of Spencer's equations, checked here against scipy's LSODA) driven by the recorded x, its
Savitzky-Golay derivative and the clipped recorded command.
"""

import json

import numpy as np
import pytest
import tomllib
from scipy.signal import savgol_filter

import lab_generator as lab
import lab_mismatch
import spencer_reference as ref
from mrdesign.cli import main

SENSORS = lab.Sensors(rate=3000.0, velocity_column=False, command_noise=0.01, command_overshoot=0.43)
HOLDOUT = 0.4


@pytest.fixture(scope="module")
def record():
    return lab_mismatch.run_programme([lab.BroadbandTest("m1", duration=1.2, seed=3)], SENSORS, seed=4)


def _inputs(table):
    t, x, force = (table[c].to_numpy() for c in ("t_s", "x_m", "F_N"))
    xd = savgol_filter(x, 11, 3, deriv=1, delta=1.0 / SENSORS.rate)  # mrdesign's recorded ẋ without a column
    return t, x, xd, np.clip(table["V_V"].to_numpy(), 0.0, 2.25), force


def test_the_reference_rk4_agrees_with_scipy_lsoda(record):
    """The independent scorer's fast integration against scipy's on 0.25 s of the record (Spencer's Table 1)."""
    t, x, xd, v, _ = (a[:750] for a in _inputs(record[0]))
    fast = ref.model_force(ref.PUBLISHED["spencer1997"], t, x, xd, v)
    slow = ref.model_force_scipy(ref.PUBLISHED["spencer1997"], t, x, xd, v)
    assert np.max(np.abs(fast - slow)) < 2e-5 * np.ptp(slow)


def test_the_mismatched_damper_is_not_at_its_noise_floor_and_the_printed_held_out_nrmse_is_the_true_one(
    record, tmp_path, capsys
):
    table, truth = record
    path = tmp_path / "m.csv"
    table.to_csv(path, index=False)
    out = tmp_path / "d.toml"
    argv = ["fit", "--data", str(path), "--holdout", str(HOLDOUT), "--out", str(out), "--no-figures", "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    ((label, printed),) = summary["nrmse_held_out"].items()
    params = {k: float(v) for k, v in tomllib.loads(out.read_text())["parameters"].items()}
    t, x, xd, v, force = _inputs(table)
    t_split = t[0] + (1 - HOLDOUT) * (t[-1] - t[0])
    assert label.startswith("m1 [t > ") and abs(float(label[8:].split()[0]) - t_split) < 1e-3
    model = ref.model_force(params, t, x, xd, v)
    tail = t > t_split
    independent = ref.nrmse(model[tail], force[tail])
    floor = ref.nrmse(truth["m1"]["F_N"].to_numpy()[tail], force[tail])
    assert independent > 1.2 * floor  # a model mismatch: not Spencer's equations, the fit cannot reach the noise
    assert abs(printed / independent - 1) < 0.10, (printed, independent, floor)
