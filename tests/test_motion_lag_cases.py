"""The motion-channel lag's re-timing for a force channel later than the motion (a negative lag, issue 22).

benchmarks/fit_lag.py runs the whole search on such records (-0.7 ms); this cheap check covers what every trial
of the search does with a negative lag: x(t + lag) reads the motion earlier, so the first samples have no motion
to read and must not count, the force keeps its clock. The reference is the analytic sine.
"""

import numpy as np
import pandas as pd

from mrdesign.fit.skew import retimed
from mrdesign.fit.testdata import records_from_table


def test_a_negative_lag_moves_the_motion_later_and_drops_the_first_samples():
    rate, lag = 3000.0, -0.7e-3  # [Hz], [s]: the force channel 2.1 samples later than the motion
    t = np.arange(0.0, 1.0, 1.0 / rate)
    w = 2 * np.pi * 7.0
    table = pd.DataFrame({"test": "s", "t_s": t, "x_m": 0.005 * np.sin(w * t), "F_N": np.cos(w * t), "V_V": 1.0})
    record = records_from_table(table, motion="as-recorded", faults=False)[0]
    moved = retimed(record, lag)
    inner = t + lag >= t[0]
    assert np.max(np.abs(moved.x[inner] - 0.005 * np.sin(w * (t[inner] + lag)))) < 1e-6 * 0.005
    assert np.max(np.abs(moved.xdot[inner] - 0.005 * w * np.cos(w * (t[inner] + lag)))) < 1e-3 * 0.005 * w
    assert np.array_equal(moved.force, record.force) and np.array_equal(moved.t, record.t)
    assert moved.valid is not None
    assert not moved.valid[: int(np.ceil(-lag * rate))].any() and moved.valid[inner].all()
