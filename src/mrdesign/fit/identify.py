"""Identification of the modified Bouc–Wen parameters (Spencer et al. 1997) from constant-command tests.

Stages
------
1. Per command level (per coil current), a global search (scipy differential evolution, vectorised over the
   population) over the five parameters that shape the loop, with the force scale, accumulator stiffness and
   force offset solved by linear least squares inside the objective (variable projection: at a constant
   command, multiplying α, c0, c1 and k0 by one factor multiplies c1·ẏ by it and leaves ẏ unchanged). Then a
   bounded nonlinear least-squares polish (scipy.optimize.least_squares) on a finer time grid.
2. The linear laws α(u), c0(u), c1(u) in the command voltage from the per-level values (the command of a test
   given as a coil current comes through the driver model), the shared parameters from the per-level medians.
3. A joint bounded least-squares refinement of all eleven parameters over all tests, the Jacobian at its
   optimum giving sensitivities, standard errors and correlations.

What the tests cannot determine is fixed and reported: A (the force depends on α z only, and the scaling
z → s z, α → α/s, A → s A, γ, β → γ/s^(n−1), β/s^(n−1) leaves it unchanged), the exponent n, and the filter η (no
information in constant-command tests).

Residuals are weighted per test by 1 / (peak-to-peak force · sqrt(points)), so the cost is the sum of the tests'
squared NRMSE and every test counts alike whatever its force level.

References
----------
B.F. Spencer Jr., S.J. Dyke, M.K. Sain, J.D. Carlson, J. Eng. Mech. 123(3) (1997) 230-238.
G.H. Golub, V. Pereyra, "Separable nonlinear least squares: the variable projection method and its
applications", Inverse Problems 19 (2003) R1-R26.
R. Storn, K. Price, "Differential evolution", J. Global Optim. 11 (1997) 341-359.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import differential_evolution, least_squares

from ..damper.boucwen import BoucWenParameters, simulate
from ..damper.electrics import CurrentDriver, linearising_driver
from ..errors import ConvergenceError, InputError
from .grid import TestGrid, build_grid

# Parameters the joint stage identifies, in this order: Spencer's, except that the accumulator enters as its
# stiffness k1 and its force f0 = -k1*x0 (x0 = -f0/k1 afterwards), because a small k1 would otherwise need a
# huge x0 for the same force offset and the two would be hopelessly ill-conditioned.
JOINT_NAMES = ("alpha_a", "alpha_b", "c0a", "c0b", "c1a", "c1b", "k0", "k1", "f0", "gamma", "beta")
LEVEL_NAMES = ("alpha", "c0", "c1", "k0", "k1", "x0", "gamma", "beta")
FIXED_NOTES = {
    "A": "fixed: only alpha*z enters the force, and z -> s z, alpha -> alpha/s, A -> s A, gamma, beta -> "
         "gamma/s^(n-1), beta/s^(n-1) leaves every force unchanged (structurally non-identifiable)",
    "n": "fixed (Spencer et al. 1997 use n = 2)",
    "eta": "not identifiable from constant-command tests; kept from the prior parameter set",
}


@dataclass(frozen=True)
class FitOptions:
    """Settings of the identification.

    Parameters
    ----------
    n, A, eta : float
        Fixed Bouc–Wen exponent [-], shape parameter A [-] and command-filter frequency η [1/s].
    settle_fraction : float
        Part of each test left out of the residual (unknown initial state of the measurement) [-].
    coarse_resolution, fine_resolution : float
        Time steps per half stroke at peak velocity for the global search and the polish / joint fit.
    popsize, maxiter : int
        Differential-evolution population factor and generations.
    max_nfev : int
        Largest number of residual evaluations of each least-squares stage (beyond its Jacobians).
    tolerance : float
        ftol, xtol and gtol of the least-squares stages (the data are noisy: tighter buys nothing).
    seed : int
        Seed of the global search (the result is reproducible).
    command : str
        ``as-given``: the tests' command voltages as they are; ``linearised``: the tests' coil currents
        mapped onto 0…v_max through a calibrated driver whose command makes the hysteretic force α z_max of
        the per-level fits grow linearly (see :func:`mrdesign.damper.electrics.linearising_driver`), so
        that Spencer's linear laws hold although the steel saturates.
    """

    n: float = 2.0
    A: float = 301.0
    eta: float = 190.0
    settle_fraction: float = 0.1
    coarse_resolution: float = 40.0
    fine_resolution: float = 250.0
    popsize: int = 10
    maxiter: int = 40
    max_nfev: int = 100
    tolerance: float = 1e-6
    seed: int = 0
    command: str = "as-given"


@dataclass
class LevelFit:
    """Result of stage 1 for one command level."""

    voltage: float
    current: float | None
    tests: list
    values: dict  # LEVEL_NAMES -> value (SI)
    nrmse: np.ndarray  # per test, fast simulator on the fine grid
    de_generations: int
    cost_history: list
    seconds: float


@dataclass
class FitResult:
    """The identified damper and everything needed to judge it."""

    parameters: BoucWenParameters
    levels: list
    nrmse: dict  # test -> NRMSE of the final parameters (Radau simulation at the data samples)
    nrmse_fast: dict  # test -> NRMSE of the final parameters with the fast fixed-step simulator
    identifiability: dict
    cost_history: list
    seconds: dict = field(default_factory=dict)
    records: list = field(default_factory=list)  # the tests as fitted (commands linearised if asked)
    driver: object = None  # the calibrated driver of a linearised command, else None


# --------------------------------------------------------------------------------------------------------------
# stage 1: one command level


def _level_scales(records):
    velocity = max(float(np.max(np.abs(r.xdot))) for r in records)
    stroke = max(0.5 * float(np.ptp(r.x)) for r in records)
    return velocity, stroke


# theta: log10(F_h / (c1 V)), log10(c0 / c1), log10(k0 / (c1 w)), log10(ds / X), rho = beta / (gamma + beta)
# with F_h = alpha z_max the hysteretic force, ds = z_max / A the relative displacement over which z turns,
# V, X, w = V/X the tests' velocity, stroke and frequency scales.
THETA_BOUNDS = [(-4.0, 0.5), (-4.0, 1.0), (-6.0, 0.5), (-5.0, -0.3), (0.0, 1.0)]


def _decode(theta, velocity, stroke, A, n):
    """Loop-shape parameters relative to c1 = 1: alpha/c1, c0/c1, k0/c1 [1/s], gamma, beta [1/m^n]."""
    th = [np.asarray(t, dtype=float) for t in theta]
    omega = velocity / stroke
    z_max = A * stroke * 10.0 ** th[3]
    alpha = velocity * 10.0 ** th[0] / z_max
    c0 = 10.0 ** th[1]
    k0 = omega * 10.0 ** th[2]
    total = A / z_max ** n
    return alpha, c0, k0, (1.0 - th[4]) * total, th[4] * total


def _project(ydot, grid: TestGrid, k1_min):
    """Weighted linear least squares of F ≈ c1·ẏ + k1·x + f0 for every lane; k1 >= k1_min.

    ``ydot`` has shape (steps + 1, lanes, tests). Returns c1, k1, f0 (each (lanes,)) and the weighted residuals
    (steps + 1, lanes, tests).
    """
    w2 = grid.weight ** 2
    x = grid.x[:, None, :]
    force = grid.force[:, None, :]
    cols = [ydot, np.broadcast_to(x, ydot.shape), np.ones_like(ydot)]
    gram = np.empty(ydot.shape[1:2] + (3, 3))
    rhs = np.empty(ydot.shape[1:2] + (3,))
    for i in range(3):
        rhs[:, i] = np.einsum("kt,klt->l", w2, cols[i] * force)
        for j in range(i, 3):
            gram[:, i, j] = gram[:, j, i] = np.einsum("kt,klt,klt->l", w2, cols[i], cols[j])
    with np.errstate(all="ignore"):
        coef = np.linalg.solve(gram + 1e-300 * np.eye(3), rhs[..., None])[..., 0]
        low = coef[:, 1] < k1_min  # k1 on its bound: solve for c1, f0 with k1 = k1_min
        if np.any(low):
            g2 = gram[low][:, [0, 2]][:, :, [0, 2]]
            r2 = rhs[low][:, [0, 2]] - k1_min * gram[low][:, [0, 2], 1]
            c2 = np.linalg.solve(g2 + 1e-300 * np.eye(2), r2[..., None])[..., 0]
            coef[low] = np.column_stack([c2[:, 0], np.full(low.sum(), k1_min), c2[:, 1]])
    c1, k1, f0 = coef.T
    model = c1[None, :, None] * ydot + k1[None, :, None] * x + f0[None, :, None]
    return c1, k1, f0, (model - force) * grid.weight[:, None, :]


def _level_residuals(theta_batch, grid, velocity, stroke, options, k1_min):
    """Weighted residuals (points, lanes) and the projected (c1, k1, f0) for a batch of theta (5, lanes)."""
    alpha, c0, k0, gamma, beta = _decode(theta_batch, velocity, stroke, options.A, options.n)
    lane = lambda a: np.asarray(a)[:, None]  # noqa: E731  (lanes, 1) against (tests,)
    ydot = grid.internal_velocity(lane(alpha), lane(c0), 1.0, lane(k0), lane(gamma), lane(beta), options.A,
                                  options.n)
    c1, k1, f0, res = _project(ydot, grid, k1_min)
    res = np.where(np.isfinite(res), res, 1e3)
    res[:, c1 <= 0] = 1e3  # a negative force scale is not a damper
    return np.moveaxis(res, 1, 2)[grid.weight > 0], (c1, k1, f0)


def _batched_jacobian(residual_batch, p, step):
    """Forward-difference Jacobian, all perturbed points simulated in one batch."""
    lanes = np.repeat(p[:, None], p.size + 1, axis=1)
    h = step * np.maximum(1.0, np.abs(p))
    lanes[np.arange(p.size), np.arange(1, p.size + 1)] += h
    res = residual_batch(lanes)
    return (res[:, 1:] - res[:, :1]) / h[None, :], res[:, 0]


def fit_level(records, options: FitOptions = FitOptions()) -> LevelFit:
    """Stage 1: identify one command level's parameters from its tests (global search, then polish)."""
    start = time.perf_counter()
    velocity, stroke = _level_scales(records)
    coarse = build_grid(records, options.coarse_resolution, options.settle_fraction)
    force_scale = max(float(np.max(np.abs(r.force))) for r in records)
    k1_min = 1e-9 * force_scale / stroke

    def cost(theta_batch):
        res, _ = _level_residuals(np.atleast_2d(theta_batch.T).T, coarse, velocity, stroke, options, k1_min)
        return np.sum(res ** 2, axis=0)

    de = differential_evolution(cost, THETA_BOUNDS, popsize=options.popsize, maxiter=options.maxiter, tol=1e-3,
                                seed=options.seed, polish=False, vectorized=True, updating="deferred",
                                init="sobol")
    fine = build_grid(records, options.fine_resolution, options.settle_fraction)
    history = []
    lo, hi = np.array(THETA_BOUNDS).T

    def batch(lanes):
        res, _ = _level_residuals(lanes, fine, velocity, stroke, options, k1_min)
        history.extend(np.sum(res ** 2, axis=0)[:1].tolist())
        return res

    theta0 = np.clip(de.x, lo + 1e-9, hi - 1e-9)
    ls = _least_squares(batch, theta0, (lo, hi), options)
    _check_converged(ls, history, f"Bouc-Wen fit at {records[0].voltage:g} V")
    res, (c1, k1, f0) = _level_residuals(ls.x[:, None], fine, velocity, stroke, options, k1_min)
    alpha, c0, k0, gamma, beta = (float(np.ravel(a)[0]) for a in _decode(ls.x, velocity, stroke, options.A,
                                                                          options.n))
    c1, k1, f0 = float(c1[0]), float(k1[0]), float(f0[0])
    values = {"alpha": alpha * c1, "c0": c0 * c1, "c1": c1, "k0": k0 * c1, "k1": k1, "x0": -f0 / k1,
              "gamma": gamma, "beta": beta}
    nrmse = _nrmse_per_test(res[:, 0], fine)
    return LevelFit(records[0].voltage, records[0].current, [r.name for r in records], values, nrmse, de.nit,
                    history, time.perf_counter() - start)


def _least_squares(batch, x0, bounds, options: FitOptions):
    """Bounded least squares whose residual and forward-difference Jacobian come from one batched call."""
    cache = {}

    def evaluate(x):
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = _batched_jacobian(batch, x, 1e-6)
        return cache[key]

    return least_squares(lambda x: evaluate(x)[1], x0, jac=lambda x: evaluate(x)[0], bounds=bounds,
                         max_nfev=options.max_nfev, x_scale=1.0, ftol=options.tolerance, xtol=options.tolerance,
                         gtol=options.tolerance)


def _nrmse_per_test(weighted_residual, grid):
    """NRMSE per test from the weighted residual vector of one lane."""
    keep = grid.weight > 0
    full = np.zeros(grid.weight.shape)
    full[keep] = weighted_residual
    return np.sqrt(np.sum(full ** 2, axis=0))


def _check_converged(ls, history, what):
    """Raise ConvergenceError unless least squares met its tolerances or the cost had stopped falling.

    Noisy tests make ftol hard to meet exactly; a cost that changed by less than 0.1 % over the last ten
    evaluations is stationary for any practical purpose.
    """
    finite = np.all(np.isfinite(ls.x)) and np.isfinite(ls.cost)
    recent = history[-10:]
    stationary = len(recent) == 10 and (max(recent) - min(recent)) <= 1e-3 * min(recent)
    if finite and (ls.status > 0 or stationary):
        return
    best = min(history) if history else float("nan")
    raise ConvergenceError(f"{what} did not converge ({ls.message}); best weighted sum of squared NRMSE "
                           f"{best:.3e} after {ls.nfev} evaluations", history=history[-20:])


# --------------------------------------------------------------------------------------------------------------
# stage 2: linear laws in the command voltage


def linear_laws(levels, options: FitOptions = FitOptions(), rescale: bool = True) -> dict:
    """Initial values of the eleven joint parameters from the per-level fits.

    The joint set has one γ and β, so one saturation amplitude z_max = (A/(γ + β))^(1/n). With ``rescale``
    each level's α is first brought to it, α_k z_max,k / z_max, which keeps the level's hysteretic force
    α z_max (the levels trade α against γ + β freely, so their raw α need not be comparable).
    """
    v = np.array([lv.voltage for lv in levels])
    start = {}
    for name in ("k0", "k1", "gamma", "beta"):
        start[name] = float(np.median([lv.values[name] for lv in levels]))

    def z_max(gamma, beta):
        return (options.A / (gamma + beta)) ** (1 / options.n)

    common = z_max(start["gamma"], start["beta"])
    per_level = {"alpha": np.array([lv.values["alpha"] * (z_max(lv.values["gamma"], lv.values["beta"]) / common
                                                          if rescale else 1.0) for lv in levels])}
    for name in ("c0", "c1"):
        per_level[name] = np.array([lv.values[name] for lv in levels])
    for name, (a, b) in {"alpha": ("alpha_a", "alpha_b"), "c0": ("c0a", "c0b"), "c1": ("c1a", "c1b")}.items():
        values = per_level[name]
        if np.ptp(v) > 0:
            slope, intercept = np.polyfit(v, values, 1)
        else:
            slope, intercept = 0.0, float(values.mean())
        if slope < 0:  # the laws must not fall with the command (MR yield stress grows with field)
            slope, intercept = 0.0, float(values.mean())
        start[a], start[b] = max(intercept, 0.05 * float(values.min())), float(slope)
    start["f0"] = float(np.median([-lv.values["k1"] * lv.values["x0"] for lv in levels]))
    return start


# --------------------------------------------------------------------------------------------------------------
# stage 3: joint refinement


def _joint_bounds(start, k1_min):
    lo = {k: 0.0 for k in JOINT_NAMES}
    lo["f0"] = -np.inf
    lo["k1"] = k1_min
    lo["c0a"] = lo["c1a"] = 1e-6 * max(start["c1a"], 1.0)
    return np.array([lo[k] for k in JOINT_NAMES]), np.full(len(JOINT_NAMES), np.inf)


def _joint_residuals(lanes, grid, scale, options):
    """Weighted residuals (points, lanes) for scaled joint parameter vectors (11, lanes)."""
    p = {k: (lanes[i] * scale[i])[:, None] for i, k in enumerate(JOINT_NAMES)}
    v = grid.voltage[None, :]
    c1 = p["c1a"] + p["c1b"] * v
    ydot = grid.internal_velocity(p["alpha_a"] + p["alpha_b"] * v, p["c0a"] + p["c0b"] * v, c1, p["k0"],
                                  p["gamma"], p["beta"], options.A, options.n)
    force = c1 * ydot + p["k1"] * grid.x[:, None, :] + p["f0"]
    res = (force - grid.force[:, None, :]) * grid.weight[:, None, :]
    res = np.where(np.isfinite(res), res, 1e3)
    return np.moveaxis(res, 1, 2)[grid.weight > 0]


def fit_joint(records, levels, options: FitOptions = FitOptions()):
    """Stage 3: all parameters over all tests, from the linear laws of stage 2.

    Returns the parameter dictionary, the scaled Jacobian at the optimum, the optimum residuals and the cost
    history.
    """
    grid = build_grid(records, options.fine_resolution, options.settle_fraction)
    stroke = max(0.5 * float(np.ptp(r.x)) for r in records)
    force_scale = max(float(np.ptp(r.force)) for r in records)
    k1_min = 1e-9 * force_scale / stroke

    def prepare(start):
        scale = np.array([abs(start[k]) or 1.0 for k in JOINT_NAMES])
        for pair in (("alpha_a", "alpha_b"), ("c0a", "c0b"), ("c1a", "c1b")):  # a zero slope scaled like its law
            i, j = JOINT_NAMES.index(pair[0]), JOINT_NAMES.index(pair[1])
            scale[j] = max(scale[j], 0.1 * scale[i])
        start["k1"] = max(start["k1"], 10 * k1_min)
        scale[JOINT_NAMES.index("k1")] = max(abs(start["k1"]), 1e-3 * force_scale / stroke)
        scale[JOINT_NAMES.index("f0")] = max(abs(start["f0"]), 1e-2 * force_scale)
        lo, hi = _joint_bounds(start, k1_min)
        q0 = np.clip(np.array([start[k] for k in JOINT_NAMES]) / scale, lo / scale + 1e-12, hi)
        cost = float(np.sum(_joint_residuals(q0[:, None], grid, scale, options)[:, 0] ** 2))
        return cost, q0, scale, lo, hi

    def solve(start):
        _, q0, scale, lo, hi = prepare(start)
        history = []

        def batch(lanes):
            res = _joint_residuals(lanes, grid, scale, options)
            history.append(float(np.sum(res[:, 0] ** 2)))
            return res

        ls = _least_squares(batch, q0, (lo / scale, hi), options)
        return ls, history, batch, scale, lo

    # two readings of the per-level α (see linear_laws) start two refinements; the better converged one wins
    runs = [solve(linear_laws(levels, options, rescale)) for rescale in (True, False)]
    converged = []
    for run in runs:
        try:
            _check_converged(run[0], run[1], "joint Bouc-Wen fit over all command levels")
            converged.append(run)
        except ConvergenceError:
            pass
    if not converged:  # report the run that came closest
        best = min(runs, key=lambda run: min(run[1]) if run[1] else np.inf)
        _check_converged(best[0], best[1], "joint Bouc-Wen fit over all command levels (both starts)")
    ls, history, batch, scale, lo = min(converged, key=lambda run: run[0].cost)
    q = np.where(ls.x - lo / scale <= 1e-9, lo / scale, ls.x)  # a parameter on its bound sits exactly there
    values = dict(zip(JOINT_NAMES, (q * scale).tolist()))
    values["k1"] = max(values["k1"], k1_min)
    jacobian, res = _batched_jacobian(batch, q, 1e-6)
    return values, jacobian / scale[None, :], res, grid, history, ls


def identifiability(values, jacobian, residual, options: FitOptions, k1_floor: float = 0.0) -> dict:
    """Sensitivities, standard errors and correlations of the joint parameters at the optimum.

    Parameters
    ----------
    values : dict
        Joint parameters (SI).
    jacobian : ndarray, shape (points, 11)
        ∂(weighted residual)/∂(parameter) in SI units.
    residual : ndarray
        Weighted residuals at the optimum.
    k1_floor : float
        Lower bound of k1 in the fit [N/m] (k1 there counts as "at its bound").

    Returns
    -------
    dict
        ``sensitivity`` (change of the root of the cost per 1 % change of each parameter), ``relative_std_error``
        (from σ²(JᵀJ)⁻¹ with σ² the residual variance), ``correlation`` (matrix, in JOINT_NAMES order), the list
        ``poorly_identifiable`` (relative standard error > 10 % or on a bound) with a reason for each, the
        ``correlated_pairs`` (|correlation| > 0.95) and the notes on the fixed parameters.
    """
    p = np.array([values[k] for k in JOINT_NAMES])
    # relative parameters where the value is not zero; a parameter at zero is perturbed by its own unit
    magnitude = np.where(np.abs(p) > 0, np.abs(p), 1.0)
    jr = jacobian * magnitude[None, :]
    dof = max(residual.size - p.size, 1)
    sigma2 = float(np.sum(residual ** 2)) / dof
    gram = jr.T @ jr
    # normalise the columns so the eigen-analysis sees directions, not units; a (near-)null direction makes
    # every parameter that takes part in it unidentifiable (infinite variance), which a pseudo-inverse would hide
    norm = np.sqrt(np.clip(np.diag(gram), 1e-300, None))
    w, vec = np.linalg.eigh(gram / np.outer(norm, norm))
    null = w <= 1e-10 * w.max()
    inv = (vec[:, ~null] / w[~null]) @ vec[:, ~null].T
    cov = sigma2 * inv / np.outer(norm, norm)
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    std[np.any(np.abs(vec[:, null]) > 0.1, axis=1)] = np.inf
    d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    corr = np.clip(cov / np.outer(d, d), -1.0, 1.0)
    sensitivity = 0.01 * np.linalg.norm(jr, axis=0)
    poor, pairs = [], []
    for i, name in enumerate(JOINT_NAMES):
        if p[i] == 0.0 or (name == "k1" and p[i] <= k1_floor):
            poor.append({"parameter": name, "reason": "at its lower bound (no evidence for a larger value)"})
        elif not std[i] <= 0.1:
            j = int(np.argmax(np.where(np.arange(p.size) == i, 0.0, np.abs(corr[i]))))
            poor.append({"parameter": name, "reason": f"relative standard error {100 * std[i]:.3g} % (largest "
                                                      f"|correlation| {abs(corr[i, j]):.3f}, with {JOINT_NAMES[j]})"})
        for j in range(i + 1, p.size):
            if abs(corr[i, j]) > 0.95:
                pairs.append({"parameters": [name, JOINT_NAMES[j]], "correlation": float(corr[i, j])})
    return {
        "parameters": list(JOINT_NAMES),
        "sensitivity_per_percent": dict(zip(JOINT_NAMES, sensitivity.tolist())),
        "relative_std_error": dict(zip(JOINT_NAMES, std.tolist())),
        "correlation": corr.tolist(),
        "collinearity_index": float(1.0 / np.sqrt(max(w.min(), 1e-300))),
        "poorly_identifiable": poor,
        "correlated_pairs": pairs,
        "fixed": {k: {"value": getattr(options, k), "note": v} for k, v in FIXED_NOTES.items()},
    }


# --------------------------------------------------------------------------------------------------------------
# the whole identification


def nrmse(model, measured) -> float:
    """RMS of the force error over the peak-to-peak measured force [-]."""
    measured = np.asarray(measured, dtype=float)
    return float(np.sqrt(np.mean((np.asarray(model) - measured) ** 2)) / np.ptp(measured))


def linearise_command(records, levels, options: FitOptions, base_driver=None):
    """Re-command the tests through a linearising driver; return (records, levels, driver).

    Every level must come from tests at one coil current, 0 A among them; the hysteretic force of level k is
    α_k z_max,k with z_max = (A/(γ + β))^(1/n), the amplitude the evolutionary variable saturates at.
    """
    if any(lv.current is None for lv in levels):
        raise InputError("a linearised command needs the coil current of every test (an I_A column)", field="I_A")
    driver = base_driver or CurrentDriver()
    ordered = sorted(levels, key=lambda lv: lv.current)
    force = [lv.values["alpha"] * (options.A / (lv.values["gamma"] + lv.values["beta"])) ** (1 / options.n)
             for lv in ordered]
    driver = linearising_driver([lv.current for lv in ordered], force, driver)
    command = {round(lv.voltage, 9): float(driver.voltage(lv.current)) for lv in ordered}
    records = [dataclasses.replace(r, voltage=command[round(r.voltage, 9)]) for r in records]
    levels = [dataclasses.replace(lv, voltage=command[round(lv.voltage, 9)]) for lv in ordered]
    return records, levels, driver


def group_by_command(records) -> list:
    """Tests grouped by command voltage (within 1e-9 V), in increasing voltage."""
    groups = {}
    for r in records:
        groups.setdefault(round(r.voltage, 9), []).append(r)
    return [groups[k] for k in sorted(groups)]


def settled(record, settle_fraction):
    """Mask of the samples of a test that count in its error (after the settling part)."""
    return (record.t - record.t[0]) >= settle_fraction * record.duration


def identify(records, options: FitOptions = FitOptions(), v_range=(0.0, 2.25), progress=None,
             base_driver=None) -> FitResult:
    """Identify the Bouc–Wen parameters of a damper from constant-command tests.

    Parameters
    ----------
    records : list of DamperRecord
        The tests (see :mod:`mrdesign.fit.testdata`).
    options : FitOptions
        Identification settings.
    v_range : tuple of float
        Command range (v_min, v_max) [V] of the fitted damper (the driver's).
    progress : callable, optional
        Called with a one-line message after each stage.
    base_driver : CurrentDriver, optional
        Range and supply of the driver to calibrate for ``options.command = "linearised"`` (default: the
        project's driver over ``v_range``).

    Returns
    -------
    FitResult

    Raises
    ------
    InputError
        If there are no tests or a command lies outside ``v_range``.
    ConvergenceError
        If a least-squares stage does not converge (with the best residual found).
    """
    if not records:
        raise InputError("no tests to fit", field="test")
    for r in records:
        if not v_range[0] <= r.voltage <= v_range[1]:
            raise InputError(f"test {r.name!r}: command {r.voltage:g} V outside the driver range "
                             f"{v_range[0]:g}..{v_range[1]:g} V", field="V_V")
    say = progress or (lambda message: None)
    seconds = {}
    t0 = time.perf_counter()
    levels = []
    for group in group_by_command(records):
        level = fit_level(group, options)
        levels.append(level)
        say(f"level {level.voltage:g} V: {len(group)} test(s), NRMSE "
            f"{', '.join(f'{100 * e:.2f} %' for e in level.nrmse)}, {level.seconds:.1f} s")
    seconds["per_level"] = time.perf_counter() - t0
    driver = None
    if options.command == "linearised":
        records, levels, driver = linearise_command(records, levels, options, base_driver)
        say("linearised command: " + ", ".join(f"{i:g} A -> {v:.3f} V"
                                                 for i, v in zip(driver.calibration_A, driver.calibration_V)))
    elif options.command != "as-given":
        raise InputError(f"must be 'as-given' or 'linearised', got {options.command!r}", field="command")
    t1 = time.perf_counter()
    values, jacobian, residual, grid, history, _ = fit_joint(records, levels, options)
    seconds["joint"] = time.perf_counter() - t1
    spencer = {k: v for k, v in values.items() if k != "f0"}
    spencer["x0"] = -values["f0"] / values["k1"]
    parameters = BoucWenParameters(**spencer, A=options.A, n=options.n, eta=options.eta, v_min=v_range[0],
                                   v_max=v_range[1])
    fast = dict(zip((r.name for r in records), _nrmse_per_test(residual, grid).tolist()))
    say(f"joint fit: {len(JOINT_NAMES)} parameters over {len(records)} tests, {seconds['joint']:.1f} s")
    t2 = time.perf_counter()
    errors = {}
    for r in records:
        sim = simulate(parameters, r.t, r.x, r.voltage, xdot=r.xdot)
        keep = settled(r, options.settle_fraction)
        errors[r.name] = nrmse(sim.F_N.to_numpy()[keep], r.force[keep])
    seconds["check"] = time.perf_counter() - t2
    force_scale = max(float(np.ptp(r.force)) for r in records)
    stroke = max(0.5 * float(np.ptp(r.x)) for r in records)
    ident = identifiability(values, jacobian, residual, options, k1_floor=1.0001e-9 * force_scale / stroke)
    seconds["total"] = time.perf_counter() - t0
    return FitResult(parameters, levels, errors, fast, ident, history, seconds, records, driver)
