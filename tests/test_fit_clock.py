"""Rounded time stamps (issue 22): a DAQ export that prints t to five significant digits is a uniform clock.

On the NEES-2012-1158 white-noise records of Spencer's damper (t printed to five significant digits, no velocity
column) the rounding was read as an irregular clock, the velocity differentiated over the rounded times carried it
as 10-15 % noise, and the fit printed 19.5 % for parameters an independent model scores at 3.6 %
(benchmarks/fit_measured.py, results/fit/measured/README.md).
"""

import numpy as np
import pandas as pd

from mrdesign.fit.faults import printed_clock, printed_digit
from mrdesign.fit.testdata import records_from_table, validate_table

RATE = 3000.0  # [Hz], the sample rate of the NEES records
TRUE_T = np.arange(28_500) / RATE + 0.0005  # 9.5 s: below 10 s five significant digits resolve 0.1 ms < 1/RATE


def printed(t, digits=5):
    """The times as a CSV printed with ``digits`` significant digits reads them back."""
    return np.array([float(f"{v:.{digits}g}") for v in t])


def test_the_last_printed_digit_of_a_value():
    # by hand: 12.346 ends at the thousandths, 0.12345 at 1e-5, 3.0 at the units; pi has no last digit in 12
    assert np.array_equal(printed_digit([12.346, 0.12345, 3.0, np.pi]), [1e-3, 1e-5, 1.0, 0.0])


def test_a_rounded_uniform_clock_is_read_as_the_clock_it_rounds():
    rounded = printed(TRUE_T)
    assert np.ptp(np.diff(rounded)) > 0.25 / RATE  # the intervals of the file jump by 30 %
    t, note = printed_clock(rounded)
    assert np.max(np.abs(t - TRUE_T)) < 0.5e-4  # within half the coarsest printed digit of the true clock
    assert abs(np.mean(np.diff(t)) * RATE - 1) < 1e-5
    assert np.ptp(np.diff(t)) < 1e-12
    assert "rounded" in note and "3 kHz" in note


def test_a_clock_irregular_beyond_its_rounding_is_kept_as_recorded():
    jittered = printed(TRUE_T + np.random.default_rng(1).normal(0, 2e-5, TRUE_T.size))  # 6 % of an interval
    missing = printed(np.delete(TRUE_T, 5000))  # one sample lost
    for t in (jittered, missing):
        kept, note = printed_clock(t)
        assert note is None and np.array_equal(kept, t)
    exact, note = printed_clock(TRUE_T)
    assert note is None and np.array_equal(exact, TRUE_T)


def test_velocity_from_rounded_stamps_is_the_velocity_of_the_motion():
    # a two-tone piston motion with its velocity by hand; no velocity column, as in the NEES files
    omega = 2 * np.pi * np.array([3.0, 11.0])
    amplitude = np.array([4e-3, 1e-3])  # [m]
    x = np.sin(np.outer(TRUE_T, omega)) @ amplitude
    xdot = np.cos(np.outer(TRUE_T, omega)) @ (amplitude * omega)
    table = pd.DataFrame(
        {"test": "white", "t_s": printed(TRUE_T), "x_m": x, "F_N": 500.0 * xdot / np.abs(xdot).max(), "V_V": 0.0}
    )
    validate_table(table)
    record = records_from_table(table, motion="as-recorded", faults=False)[0]
    inner = slice(20, -20)  # the derivative's end windows are one-sided
    error = np.sqrt(np.mean((record.xdot[inner] - xdot[inner]) ** 2)) / np.sqrt(np.mean(xdot**2))
    assert error < 1e-3
    assert any("rounded" in note for note in record.notes)
