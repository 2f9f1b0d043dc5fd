"""Spikes are glitches of a sensor, not the signal's own sharp turns or ringing (issue 22).

On the NEES-2012-1158 white-noise records of Spencer's damper the spike detector excluded 101 and 32 samples
that were the damper's force: a force rising 300 N a sample to a peak, a force ringing -1115, -1008, -1103 N
after a command switch (benchmarks/fit_measured.py, results/fit/measured/README.md).
"""

import numpy as np

from mrdesign.fit.faults import spikes

RATE = 3000.0  # [Hz]
T = np.arange(6000) / RATE
SMOOTH = 1000.0 * np.sin(2 * np.pi * 3.0 * T) + 300.0 * np.sin(2 * np.pi * 17.0 * T)  # [N]


def flagged(y):
    found = spikes(T, y, "F_N")
    return sorted(int(round(a * RATE)) for fault in found for a, _ in fault.spans)


def test_isolated_glitches_are_found_where_they_are_even_at_the_ends():
    y = SMOOTH.copy()
    at = [1, 1234, 4321, T.size - 2]
    y[at] += [150.0, -200.0, 150.0, -150.0]
    assert flagged(y) == at


def test_a_sharp_turn_and_ringing_are_the_signal():
    y = SMOOTH.copy()
    # a V-shaped turn: the force falls 90 N a sample to -1057 N and rises again (as at 4.0 s of ranran_50)
    turn = np.arange(-6, 7)
    y[2000 + turn] += -1057.0 + 90.0 * np.abs(turn) - SMOOTH[2000]
    # ringing near the Nyquist frequency after a step, decaying over ten samples (as at 0.79 s of ranran_50)
    k = np.arange(12)
    y[3000 + k] += 100.0 * (-1.0) ** k * np.exp(-k / 6)
    assert flagged(y) == []
    y[5000] += 200.0  # a glitch beside them is still found
    assert flagged(y) == [5000]
