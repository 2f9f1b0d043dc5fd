"""95 % intervals of an identified damper: per-test jackknife and a moving-block bootstrap, on the parameters and
on the combinations the tests identify.

Two resampling units, both linearised at the optimum (one Gauss–Newton step per replicate, from the Jacobian of
the weighted residuals; no refit):

- the *test* (a per-test jackknife): tests are the independent units of a programme, and leaving one out shows
  what varies between tests (a sensor re-zeroed, drift, the programme's design). It needs three tests or more.
- the *block of time* within a test (a multiplier bootstrap of contiguous blocks, the block length set by the
  residuals' own autocorrelation): the residuals of a test are correlated in time (model error, the noise of
  the motion estimate, the command filter), so treating samples as independent, as the Jacobian's standard
  errors do, makes intervals far too narrow on a single long record.

Each quantity's interval is the union of the two (the jackknife's only with three tests or more): either unit
alone misses what the other sees. The intervals are centred on the estimate corrected for the fast integrator's
error and widened by that correction (see `intervals`).

Besides the raw parameters the intervals cover the combinations the data fix where the raw parameters trade
against each other: the hysteretic force α·z_max (z_max = (A/(γ + β))^(1/n), the amplitude z saturates at; α
alone trades against γ and β) and the yield force F_y = c1·α·z_max/(c0 + c1) (the force intercept of the
post-yield branch at steady velocity: ẏ = (α z_max + c0 ẋ)/(c0 + c1) once z has saturated), at the command
range's ends, and the preload.

References
----------
B. Efron, C. Stein, "The jackknife estimate of variance", Ann. Statist. 9(3) (1981) 586-596.
H.R. Künsch, "The jackknife and the bootstrap for general stationary observations", Ann. Statist. 17(3) (1989)
1217-1241 (the moving-block bootstrap).
R.Y. Liu, "Bootstrap procedures under some non-i.i.d. models", Ann. Statist. 16(4) (1988) 1696-1708 (the
multiplier, or wild, bootstrap).
H. Flyvbjerg, H.G. Petersen, "Error estimates on averages of correlated data", J. Chem. Phys. 91(1) (1989)
461-466 (blocks grown until the variance stops growing).
K.-Y. Liang, S.L. Zeger, "Longitudinal data analysis using generalized linear models", Biometrika 73(1) (1986)
13-22 (the cluster-robust covariance the block bootstrap estimates).
B.F. Spencer Jr., S.J. Dyke, M.K. Sain, J.D. Carlson, J. Eng. Mech. 123(3) (1997) 230-238 (the model).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.stats import t as student

LEVEL = 0.95
BOOTSTRAP_DRAWS = 400
MIN_BLOCKS_PER_TEST = 4  # the longest blocks: a quarter of a test
MIN_BLOCKS = 12  # and at least this many blocks over all tests (a single record: twelve)
BLOCK_FACTOR = 2.0  # block length over the lag at which the residuals' autocorrelation has fallen below 1/e
BOOTSTRAP_SEED = 20261224


def t_quantile(dof) -> float:
    """Two-sided `LEVEL` quantile of Student's t with ``dof`` degrees of freedom (at least 1)."""
    return float(student.ppf(0.5 + LEVEL / 2, max(dof, 1)))


def jackknife(jacobian, residual, test_of_row, groups, n_theta_nonlinear):
    """Linearised per-test jackknife: the Gauss–Newton step from the optimum without each test's rows.

    Parameters
    ----------
    jacobian : ndarray, shape (rows, parameters)
        ∂(weighted residual)/∂(parameter) at the optimum, columns (nonlinear..., k1, constants...).
    residual : ndarray, shape (rows,)
        Weighted residuals at the optimum.
    test_of_row : ndarray of int, shape (rows,)
        The test each row belongs to.
    groups : ndarray of int, shape (tests,)
        The force-constant group of every test.
    n_theta_nonlinear : int
        Number of nonlinear columns (before k1).

    Returns
    -------
    ndarray, shape (tests, parameters)
        The leave-one-out parameter steps in SI, NaN for the constant of the left-out test's own group when that
        group has no other test. Normal equations per test (einsum, no threaded BLAS).
    """
    tests = int(test_of_row.max()) + 1
    out = np.full((tests, jacobian.shape[1]), np.nan)
    grams = np.stack(
        [np.einsum("ij,ik->jk", jacobian[test_of_row == j], jacobian[test_of_row == j]) for j in range(tests)]
    )
    grads = np.stack(
        [np.einsum("ij,i->j", jacobian[test_of_row == j], residual[test_of_row == j]) for j in range(tests)]
    )
    gram, grad = grams.sum(axis=0), grads.sum(axis=0)
    for j in range(tests):
        cols = np.ones(jacobian.shape[1], dtype=bool)
        g = groups[j]
        if np.sum(groups == g) == 1:  # its constant has no other test
            cols[n_theta_nonlinear + 1 + g] = False
        gj = (gram - grams[j])[np.ix_(cols, cols)]
        bj = (grad - grads[j])[cols]
        out[j, cols] = -_solve_normal(gj, bj)
    return out


def _solve_normal(gram, rhs):
    """(gram)⁺ rhs, rhs of shape (parameters,) or (parameters, k), with the columns normalised first (the
    parameters' units differ by many decades)."""
    norm = np.sqrt(np.clip(np.diag(gram), 1e-300, None))
    inverse = np.linalg.pinv(gram / np.outer(norm, norm), rcond=1e-12, hermitian=True)
    scale = norm if np.ndim(rhs) == 1 else norm[:, None]
    return (inverse @ (rhs / scale)) / scale


def correlation_length(residual) -> int:
    """The lag [rows] at which the autocorrelation of a residual sequence first falls below 1/e (at least 1)."""
    r = np.asarray(residual, dtype=float) - np.mean(residual)
    n = r.size
    if n < 4 or not np.any(r):
        return 1
    spectrum = np.fft.rfft(r, 2 * n)
    acf = np.fft.irfft(spectrum * np.conj(spectrum))[:n]
    acf /= acf[0]
    below = np.flatnonzero(acf < np.exp(-1.0))
    return int(below[0]) if below.size else n


def time_blocks(test_of_row, blocks_per_test: int) -> np.ndarray:
    """Block index of every row: each test cut into ``blocks_per_test`` contiguous blocks of time (fewer if it
    has fewer rows), numbered across tests. The rows of a test are in time order."""
    block_of_row = np.empty(test_of_row.size, dtype=int)
    start = 0
    for j in range(int(test_of_row.max()) + 1):
        rows = np.flatnonzero(test_of_row == j)
        count = max(1, min(blocks_per_test, rows.size))
        block_of_row[rows] = start + (np.arange(rows.size) * count) // rows.size
        start += count
    return block_of_row


def block_counts(test_of_row, residual) -> list:
    """The numbers of blocks per test to try, from blocks `BLOCK_FACTOR` times the residuals' correlation
    length (`correlation_length`, the shortest test's) down by halves to `MIN_BLOCKS_PER_TEST` (and at least
    `MIN_BLOCKS` blocks in all).

    The residuals hold white sensor noise and a smaller part correlated over much longer times (model error,
    the motion estimate's noise), which dominates the parameters' uncertainty but not the autocorrelation: so
    the block length is not taken from the autocorrelation alone but grown until the variance stops growing
    (the blocking method of Flyvbjerg & Petersen), and the largest variance is kept.
    """
    tests = int(test_of_row.max()) + 1
    fewest = max(MIN_BLOCKS_PER_TEST, int(np.ceil(MIN_BLOCKS / tests)))
    most = min(
        np.count_nonzero(test_of_row == j) / (BLOCK_FACTOR * correlation_length(residual[test_of_row == j]))
        for j in range(tests)
    )
    counts = [fewest]
    while 2 * counts[-1] <= most:
        counts.append(2 * counts[-1])
    return counts[::-1]


def block_bootstrap(jacobian, residual, block_of_row, draws=BOOTSTRAP_DRAWS, seed=BOOTSTRAP_SEED):
    """Parameter steps of a multiplier (wild) bootstrap over blocks, linearised at the optimum.

    Every replicate weighs each block's score g_b = J_bᵀ r_b by an independent Rademacher sign w_b and takes the
    Gauss–Newton step δ = −(JᵀJ)⁺ Σ_b w_b g_b; the steps' covariance is the cluster-robust (sandwich)
    covariance (JᵀJ)⁻¹ (Σ_b g_b g_bᵀ) (JᵀJ)⁻¹ with the blocks as clusters, which allows for any correlation
    within a block.

    Returns
    -------
    ndarray, shape (draws, parameters)
        The steps in the Jacobian's units (scaled by sqrt(B/(B − 1)) for B blocks, the small-sample correction).
    """
    blocks = int(block_of_row.max()) + 1
    scores = np.zeros((blocks, jacobian.shape[1]))
    np.add.at(scores, block_of_row, jacobian * residual[:, None])
    gram = np.einsum("ij,ik->jk", jacobian, jacobian)
    signs = np.random.default_rng(seed).choice((-1.0, 1.0), size=(draws, blocks))
    steps = -_solve_normal(gram, (signs @ scores).T).T
    return steps * np.sqrt(blocks / max(blocks - 1, 1))


def gauss_newton_shift(jacobian, residual_change):
    """The parameter change [SI] a change of the weighted residuals at the optimum causes, one Gauss–Newton step
    −(JᵀJ)⁺Jᵀ Δr: on an exact integrator (Δr minus the fast integrator's Richardson error estimate), or with
    another reading of the data."""
    gram = np.einsum("ij,ik->jk", jacobian, jacobian)
    return -_solve_normal(gram, np.einsum("ij,i->j", jacobian, residual_change))


def block_half_widths(jacobian, residual, test_of_row, theta, derive, draws=BOOTSTRAP_DRAWS):
    """Standard errors and `LEVEL` half-widths of the quantities ``derive(theta)`` (a dict) from the moving-block
    bootstrap at every block length of `block_counts`: per quantity the widest (t with blocks − 1 degrees of
    freedom times the replicates' standard deviation).

    Returns
    -------
    se, half : dict
        Quantity -> standard error and half-width (units of the quantity).
    blocks : list of int
        The numbers of blocks tried.
    """
    estimate = derive(theta)
    se, half, tried = {k: 0.0 for k in estimate}, {k: 0.0 for k in estimate}, []
    for count in block_counts(test_of_row, residual):
        block_of_row = time_blocks(test_of_row, count)
        blocks = int(block_of_row.max()) + 1
        tried.append(blocks)
        t_block = t_quantile(blocks - 1)
        boot = [derive(theta + d) for d in block_bootstrap(jacobian, residual, block_of_row, draws)]
        for name in estimate:
            samples = _finite([d[name] for d in boot])
            sd = float(np.std(samples)) if samples.size > 1 else float("inf")
            if t_block * sd > half[name]:
                se[name], half[name] = sd, t_block * sd
    return se, half, tried


def derived_quantities(vec, names, fixed, offset, A, n, commands) -> dict:
    """The reported quantities of a joint parameter vector (free nonlinear..., k1, constants...) [SI].

    The free parameters themselves, k1, the preload f0 = offset − mean constant [N], and at each of the commands
    ``commands`` = (v_min, v_max) [V]: α, c0, c1, the hysteretic force α·z_max [N] and the yield force
    F_y = c1 α z_max/(c0 + c1) [N].
    """
    nn = len(names)
    p = dict(fixed)
    p.update(dict(zip(names, vec[:nn])))
    out = dict(zip(names, (float(v) for v in vec[:nn])))
    out["k1"] = float(vec[nn])
    out["f0"] = offset - float(np.nanmean(vec[nn + 1 :]))
    total = p["gamma"] + p["beta"]  # a replicate may leave gamma + beta <= 0: no z_max then
    z_max = (A / total) ** (1.0 / n) if total > 0 else float("nan")
    for v, tag in zip(commands, ("min", "max")):
        alpha = p["alpha_a"] + p["alpha_b"] * v
        c0, c1 = p["c0a"] + p["c0b"] * v, p["c1a"] + p["c1b"] * v
        out[f"alpha(v_{tag})"] = alpha
        out[f"alpha*z_max(v_{tag})"] = alpha * z_max
        out[f"F_yield(v_{tag})"] = c1 * alpha * z_max / (c0 + c1)
        out[f"c0(v_{tag})"] = c0
        out[f"c1(v_{tag})"] = c1
    return out


def _finite(samples):
    samples = np.asarray(samples, dtype=float)
    samples = samples[np.isfinite(samples)]
    return samples


def intervals(
    theta, jacobian, residual, test_of_row, groups, names, fixed, offset, A, n, commands, shift, n_tests, timing=None
) -> dict:
    """95 % intervals of `derived_quantities` from the per-test jackknife and the moving-block bootstrap.

    Parameters
    ----------
    theta : ndarray
        Joint parameters at the optimum in SI (free nonlinear..., k1, constants...).
    jacobian, residual, test_of_row, groups
        As for `jackknife`.
    names : sequence of str
        Free nonlinear parameter names; ``fixed`` the fixed ones (name -> value).
    offset : float
        Stated force-sensor offset [N].
    A, n : float
        Bouc–Wen shape parameter and exponent [-].
    commands : (float, float)
        The command range of the tests (v_min, v_max) [V].
    shift : ndarray
        The parameter change the fast integrator's error causes (one Gauss–Newton step on its Richardson
        estimate): every interval is centred on θ + shift and widened by the change, hypot(t·se, |Δ|), so it
        holds the estimate and allows for a correction that is itself only an estimate.
    n_tests : int
        Number of fitted tests.
    timing : ndarray, optional
        The parameter change if the command steps happened half a sample before the samples that show them
        (`mrdesign.fit.identify`): the data cannot tell a digital step (at its sample) from an analog one
        (between samples), so every interval holds the intervals about both readings (a step read half a sample
        late biased η by +3.7 % on a 3 kHz broadband record).

    Returns
    -------
    dict
        ``method``, ``level``, ``commands_V``, ``blocks`` and ``values``: quantity -> value, std_error (the larger
        of the two), low, high, integration_shift, and the two intervals separately (``jackknife``, ``block``).
    """
    nn = len(names)

    def derive(vec):
        return derived_quantities(vec, names, fixed, offset, A, n, commands)

    estimate = derive(theta)
    moved = derive(theta + shift)
    other = derive(theta + shift + timing) if timing is not None else moved
    block_se, block_half, tried = block_half_widths(jacobian, residual, test_of_row, theta, derive)
    loo, t_jack = None, None
    if n_tests >= 3:
        loo = [derive(theta + np.nan_to_num(s)) for s in jackknife(jacobian, residual, test_of_row, groups, nn)]
        t_jack = t_quantile(n_tests - 1)
    method = (
        f"moving-block bootstrap (linearised, {BOOTSTRAP_DRAWS} Rademacher-weighted replicates; blocks of time "
        f"from {BLOCK_FACTOR:g}x the residuals' correlation length up, {tried[0]} to {tried[-1]} "
        f"blocks, the widest interval kept; Student t with blocks - 1 degrees of freedom)"
    )
    if loo is not None:
        method = (
            f"union of a per-test jackknife (linearised, {n_tests} tests, Student t with {n_tests - 1} degrees of "
            f"freedom) and a {method}"
        )
    method += "; centred on the estimate corrected for the fast integrator's error (Richardson) and widened by it"
    if timing is not None:
        method += (
            "; with command steps, the intervals about both readings of a step (at its sample, half a sample before)"
        )
    values = {}
    for name, value in estimate.items():
        centre = float(moved[name])
        allowance = abs(centre - value)
        entry: dict[str, Any] = {"value": float(value), "integration_shift": centre - float(value)}
        lo_c, hi_c = sorted((centre, float(other[name]) if np.isfinite(other[name]) else centre))
        if timing is not None:
            entry["step_timing_shift"] = float(other[name]) - centre
        half = float(np.hypot(block_half[name], allowance))
        entry["block"] = [lo_c - half, hi_c + half]
        boxes = [(block_se[name], half)]
        if loo is not None and t_jack is not None:  # both set together, with three tests or more
            samples = _finite([d[name] for d in loo])
            if samples.size > 1:
                se = float(np.sqrt((samples.size - 1) / samples.size * np.sum((samples - samples.mean()) ** 2)))
            else:
                se = float("inf")
            half_j = float(np.hypot(t_jack * se, allowance))
            entry["jackknife"] = [lo_c - half_j, hi_c + half_j]
            boxes.append((se, half_j))
        se, half = max(boxes, key=lambda b: b[1])
        entry.update({"std_error": se, "low": lo_c - half, "high": hi_c + half})
        values[name] = entry
    info = {"blocks_tried": tried}
    return {
        "method": method,
        "level": LEVEL,
        "commands_V": [float(v) for v in commands],
        "blocks": info,
        "values": values,
    }
