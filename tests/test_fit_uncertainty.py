"""Intervals of the identification (`mrdesign.fit.uncertainty`): coverage where the truth is known.

The references are exact by construction: linear least-squares problems whose true parameters are chosen, with
noise whose correlation in time is chosen (a first-order autoregressive process), so the coverage of an interval
is counted over replicates, not asserted from the code under test. The coverage on synthetic damper programmes
(independent generator, the full fit) is measured by benchmarks/fit_coverage.py.
"""

import numpy as np
import pytest

from mrdesign.fit.grid import command_nodes
from mrdesign.fit.uncertainty import (
    block_counts,
    block_half_widths,
    correlation_length,
    derived_quantities,
    t_quantile,
    time_blocks,
)


def ar1(rng, n, phi, sigma):
    """A stationary first-order autoregressive sequence, e_k = phi e_(k-1) + w_k, standard deviation sigma."""
    w = rng.normal(0.0, sigma * np.sqrt(1 - phi**2), n)
    e = np.empty(n)
    e[0] = rng.normal(0.0, sigma)
    for k in range(1, n):
        e[k] = phi * e[k - 1] + w[k]
    return e


def test_time_blocks_are_contiguous_and_cover_every_test():
    test_of_row = np.repeat([0, 1, 2], [10, 7, 30])
    blocks = time_blocks(test_of_row, 4)
    assert blocks.max() + 1 == 12
    for j in range(3):
        b = blocks[test_of_row == j]
        assert np.all(np.diff(b) >= 0) and np.unique(b).size == 4  # contiguous in time, four per test
    assert np.intersect1d(blocks[test_of_row == 0], blocks[test_of_row == 1]).size == 0


def test_correlation_length_of_an_autoregressive_sequence():
    """The autocorrelation of an AR(1) sequence is phi^k: it falls below 1/e at k = -1/ln(phi) (20 for 0.951)."""
    e = ar1(np.random.default_rng(1), 200_000, 0.951, 1.0)
    assert correlation_length(e) == pytest.approx(-1.0 / np.log(0.951), abs=2)
    assert correlation_length(np.random.default_rng(2).normal(size=5000)) == 1  # white noise: one sample


def test_block_intervals_cover_under_correlated_noise_where_independent_ones_do_not():
    """A line fitted to 2000 samples whose noise is white (1.0) plus a small AR(1) part (phi = 0.95, 0.6;
    correlated over ~20 samples, the longest blocks 167): the 95 % block-bootstrap intervals of the slope and of a
    nonlinear combination hold the truth in 88-100 % of 120 replicates; the textbook intervals, which assume
    independent residuals, in fewer than 60 % (the failure the block bootstrap is there for: it must show here).
    With a correlation as long as a tenth of the record (phi = 0.99) the blocks are too short and the block
    intervals hold it in 84 %: the method needs records much longer than the residuals' correlation."""
    rng = np.random.default_rng(7)
    n, reps = 2000, 120
    s = np.linspace(0.0, 1.0, n)
    a = np.column_stack([np.ones(n), s])  # the Jacobian of the residual a theta - y
    truth = np.array([1.0, 2.0])
    test_of_row = np.zeros(n, dtype=int)

    def derive(vec):
        return {"slope": vec[1], "ratio": vec[1] / vec[0]}

    exact = derive(truth)
    hits_block = {k: 0 for k in exact}
    hits_iid = 0
    for _ in range(reps):
        y = a @ truth + rng.normal(size=n) + ar1(rng, n, 0.95, 0.6)
        theta = np.linalg.lstsq(a, y, rcond=None)[0]
        residual = a @ theta - y
        _, half, tried = block_half_widths(a, residual, test_of_row, theta, derive, draws=200)
        estimate = derive(theta)
        for k in exact:
            hits_block[k] += abs(estimate[k] - exact[k]) <= half[k]
        cov = residual @ residual / (n - 2) * np.linalg.inv(a.T @ a)
        hits_iid += abs(theta[1] - truth[1]) <= t_quantile(n - 2) * np.sqrt(cov[1, 1])
    assert tried[-1] == 12 and tried[0] > 100  # from short blocks to twelve over the single record
    for k, hits in hits_block.items():
        assert 0.88 * reps <= hits <= reps, (k, hits)
    assert hits_iid < 0.6 * reps


def test_block_counts_stop_at_four_per_test_and_twelve_in_all():
    rng = np.random.default_rng(3)
    assert block_counts(np.repeat(np.arange(5), 4000), rng.normal(size=20000))[-1] == 4
    assert block_counts(np.zeros(4000, dtype=int), rng.normal(size=4000))[-1] == 12


def test_derived_quantities_of_spencers_set():
    """Spencer et al. (1997) Table 1 in SI (alpha_a 14000 N/m, c0a 2100 N s/m, c1a 28300 N s/m, gamma = beta
    = 3.63e6 1/m^2, A = 301, n = 2): z_max = sqrt(301/7.26e6) = 6.4389e-3 m, so alpha z_max = 90.145 N at 0 V
    and the yield force c1 alpha z_max/(c0 + c1) = 83.918 N (hand calculation)."""
    names = ("alpha_a", "alpha_b", "c0a", "c0b", "c1a", "c1b", "k0", "gamma", "beta")
    vec = np.array([14000.0, 69500.0, 2100.0, 350.0, 28300.0, 295.0, 4690.0, 3.63e6, 3.63e6, 500.0, -71.5])
    out = derived_quantities(vec, names, {"eta": 190.0}, 0.0, 301.0, 2.0, (0.0, 2.25))
    assert out["alpha*z_max(v_min)"] == pytest.approx(90.145, rel=1e-4)
    assert out["F_yield(v_min)"] == pytest.approx(83.918, rel=1e-4)
    assert out["f0"] == pytest.approx(71.5)
    assert out["c1(v_max)"] == pytest.approx(28300.0 + 2.25 * 295.0)


def test_a_step_read_half_a_sample_early():
    """The other reading of a command step the intervals hold: the new value from half a sample before the sample
    that shows it (an analog step between samples, on average), against the zero-order hold at that sample."""
    t = np.arange(6) * 1e-3
    v = np.array([0.0, 0.0, 0.0, 2.25, 2.25, 2.25])
    held, early = command_nodes(t, v), command_nodes(t, v, lead=0.5)
    assert np.interp(2.6e-3, *held) == 0.0 and np.interp(2.6e-3, *early) == 2.25
    assert np.interp(2.4e-3, *early) == 0.0
    np.testing.assert_array_equal(np.interp(t, *early), v)  # the samples themselves are unchanged
