"""Identification of the modified Bouc–Wen parameters (Spencer et al. 1997) from damper tests.

Stages
------
0. (`mrdesign.fit.testdata`, `mrdesign.fit.motion`) Each test's imposed motion is estimated from its
   measured displacement, so that the model is driven by one smooth, consistent x(t), ẋ(t) and the force is
   fitted as its output (output error): noise in the recorded x and ẋ no longer biases the parameters.
1. Per command level (constant-command tests), a global search (scipy differential evolution, vectorised over
   the population) over the five parameters that shape the loop, with the force scale, accumulator stiffness and
   force offset solved by linear least squares inside the objective (variable projection: at a constant
   command, multiplying α, c0, c1 and k0 by one factor multiplies c1·ẏ by it and leaves ẏ unchanged). Then a
   bounded nonlinear least-squares polish (scipy.optimize.least_squares).
2. The linear laws α(u), c0(u), c1(u) in the command voltage from the per-level values (the command of a test
   given as a coil current comes through the driver model), the shared parameters from the per-level medians.
3. A joint bounded least-squares refinement over all tests, constant-command and varying (steps, ramps), of
   α_a, α_b, c0a, c0b, c1a, c1b, k0, γ, β and, when some test's command varies, the command filter η; the
   accumulator stiffness k1 and the force constants (one per test by default, or one for all) are projected
   out linearly. The preload f0 = k1·x0 is minus the mean constant, plus a sensor offset when one is stated.
4. Uncertainty (`mrdesign.fit.uncertainty`): 95 % intervals from a per-test jackknife and a moving-block
   bootstrap (both linearised at the optimum), of the parameters and of the combinations the tests identify
   (α·z_max, the yield force); the Jacobian's standard errors, correlations and sensitivities.
5. A check of the fast integrator on a grid twice as fine (it replaces the LSODA simulation of every test,
   which took 36–75 % of the time).
6. The score (`score`): every test, and every held-out test or part (`split_holdout`), simulated with
   the final parameters driven by its *recorded* motion and compared with its recorded force, whatever motion
   the fit was driven by: the NRMSE a user checking the parameters on the same records sees.

What the tests cannot determine is fixed and reported: A (the force depends on α z only, and the scaling
z → s z, α → α/s, A → s A, γ, β → γ/s^(n−1), β/s^(n−1) leaves it unchanged), the exponent n, the filter η
without command steps, the slopes of the laws when every test has the same command, and the split of the
constant force into preload and force-sensor offset (both are one constant: no motion separates them).

Residuals are weighted per test by 1 / (peak-to-peak force · sqrt(points)), so the cost is the sum of the tests'
squared NRMSE and every test counts alike whatever its force level.

References
----------
B.F. Spencer Jr., S.J. Dyke, M.K. Sain, J.D. Carlson, J. Eng. Mech. 123(3) (1997) 230-238.
G.H. Golub, V. Pereyra, "Separable nonlinear least squares: the variable projection method and its
applications", Inverse Problems 19 (2003) R1-R26.
R. Storn, K. Price, "Differential evolution", J. Global Optim. 11 (1997) 341-359.
B. Efron, C. Stein, "The jackknife estimate of variance", Ann. Statist. 9(3) (1981) 586-596.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution, least_squares

from ..damper.boucwen import N_RANGE, BoucWenParameters
from ..damper.electrics import COMMAND_MAX_V, CurrentDriver, linearising_driver
from ..errors import ConvergenceError, FitConvergenceError, InputError
from ..magnetics.linalg import with_serial_blas
from ..progress import as_progress
from .grid import MAX_STEPS, MIN_STEPS, START_SUBSTEPS, TestGrid, build_grid, command_nodes
from .simulator import LAW_ORDER, simulate_command
from . import uncertainty
from .skew import MIN_GAIN, broadband, minimise_lag, retimed
from .testdata import recorded

log = logging.getLogger(__name__)


LEVEL_NAMES = ("alpha", "c0", "c1", "k0", "k1", "x0", "gamma", "beta")
FIXED_NOTES = {
    "A": "fixed: only alpha*z enters the force, and z -> s z, alpha -> alpha/s, A -> s A, gamma, beta -> "
    "gamma/s^(n-1), beta/s^(n-1) leaves every force unchanged (structurally non-identifiable)",
    "n": "fixed (Spencer et al. 1997 use n = 2)",
    "eta": "not identifiable from constant-command tests; kept from the prior parameter set (tests with command "
    "steps identify it)",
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
    coarse_resolution, level_resolution, fine_resolution : float
        Time steps per half stroke at peak velocity for the global search, the per-level polish and the joint
        fit (the joint fit needs the finest: at 250 its integration error biased α by 2 %, at 600 by 0.5 %).
    popsize, maxiter : int
        Differential-evolution population factor and generations.
    max_nfev : int
        Largest number of residual evaluations of each least-squares stage (beyond its Jacobians).
    tolerance : float
        ftol, xtol and gtol of the least-squares stages (the data are noisy: tighter buys nothing).
    seed : int
        Seed of the global search (the result is reproducible).
    filter : str
        ``asymmetric`` (default): when the tests' commands both rise and fall, a command filter that falls at
        its own η_fall is fitted too and kept if it earns its place (`choose_filter`: held-out error, else BIC);
        ``symmetric``: Spencer's filter, one η (see `mrdesign.damper.boucwen`).
    slew : bool
        With tests whose command varies, also fit a filter whose rate is limited (u̇ within ±slew_rate, a current
        driver's V_supply/L) on top of the filter chosen above, and keep it if it earns its place (`choose_filter`).
    motion_lag : float or None
        Lag [s] of the motion channels (x, ẋ) behind the force and the command (`mrdesign.fit.skew`): a number
        states it (0: the channels as recorded), None identifies it from broadband tests and keeps it if it lowers
        the held-out NRMSE (else the fit's) by more than 1 %.
    command : str
        ``as-given``: the tests' command voltages as they are; ``linearised``: the tests' coil currents
        mapped onto 0…v_max through a calibrated driver whose command makes the hysteretic force α z_max of
        the per-level fits grow linearly (see `mrdesign.damper.electrics.linearising_driver`), so
        that Spencer's linear laws hold although the steel saturates.
    """

    n: float = 2.0
    A: float = 301.0
    eta: float = 190.0
    settle_fraction: float = 0.1
    coarse_resolution: float = 40.0
    fine_resolution: float = 600.0
    level_resolution: float = 250.0
    popsize: int = 10
    maxiter: int = 40
    max_nfev: int = 100
    tolerance: float = 1e-6
    seed: int = 0
    command: str = "as-given"
    offsets: str = "per-test"
    identify_eta: bool = True
    filter: str = "asymmetric"
    slew: bool = True
    motion_lag: float | None = None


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
    nrmse: dict  # test -> NRMSE of the final parameters driven by the recorded motion, against the recorded force
    nrmse_fast: dict  # test -> NRMSE of the final parameters on the fit's grid (the motion it was fitted to)
    identifiability: dict
    cost_history: list
    seconds: dict = field(default_factory=dict)
    records: list = field(default_factory=list)  # the tests as fitted (commands linearised if asked)
    driver: object = None  # the calibrated driver of a linearised command, else None
    intervals: dict = field(default_factory=dict)  # 95 % intervals, see mrdesign.fit.uncertainty
    integration_error: dict = field(default_factory=dict)  # test -> NRMSE between the fit grid and a 2x finer one
    warnings: list = field(default_factory=list)
    curves: dict = field(default_factory=dict)  # test -> (t [s], model force [N]) at its samples: the scored model
    force: dict = field(default_factory=dict)  # preload, sensor offset, per-test constants
    eta_identified: bool = False
    nrmse_fit_motion: dict = field(default_factory=dict)  # test -> NRMSE with the motion fitted to (check grid)
    nrmse_held_out: dict = field(default_factory=dict)  # held-out part -> NRMSE (recorded motion), see split_holdout
    exponent: dict = field(default_factory=dict)  # what freeing the fixed n would do (exponent_check)
    filter_selection: dict = field(default_factory=dict)  # the command filter's form, and why (choose_filter)
    motion_lag: dict = field(default_factory=dict)  # the motion channels' lag removed before the fit, and why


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
    total = A / z_max**n
    return alpha, c0, k0, (1.0 - th[4]) * total, th[4] * total


def _project(ydot, grid: TestGrid, k1_min):
    """Weighted linear least squares of F ≈ c1·ẏ + k1·x + f0 for every lane; k1 >= k1_min.

    ``ydot`` has shape (steps + 1, lanes, tests). Returns c1, k1, f0 (each (lanes,)) and the weighted residuals
    (steps + 1, lanes, tests).
    """
    w2 = grid.weight**2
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
    ydot = grid.internal_velocity(lane(alpha), lane(c0), 1.0, lane(k0), lane(gamma), lane(beta), options.A, options.n)
    c1, k1, f0, res = _project(ydot, grid, k1_min)
    res = np.where(np.isfinite(res), res, 1e3)
    res[:, c1 <= 0] = 1e3  # a negative force scale is not a damper
    return np.moveaxis(res, 1, 2)[grid.weight > 0], (c1, k1, f0)


SEARCH_SECONDS = 3.0


def fit_level(records, options: FitOptions = FitOptions()) -> LevelFit:
    """Stage 1: identify one command level's parameters from its tests (global search, then polish; of a test
    longer than ``SEARCH_SECONDS`` [s] its first part)."""
    start = time.perf_counter()
    # a long record (broadband: 12 s at 3 kHz) holds far more than a start for the joint fit needs: the search
    # and the polish see its first SEARCH_SECONDS only
    records = [_head(r, r.t <= r.t[0] + SEARCH_SECONDS) if r.duration > SEARCH_SECONDS else r for r in records]
    velocity, stroke = _level_scales(records)
    coarse = build_grid(records, options.coarse_resolution, options.settle_fraction)
    force_scale = max(float(np.max(np.abs(r.force))) for r in records)
    k1_min = 1e-9 * force_scale / stroke

    def cost(theta_batch):
        res, _ = _level_residuals(np.atleast_2d(theta_batch.T).T, coarse, velocity, stroke, options, k1_min)
        return np.sum(res**2, axis=0)

    de = differential_evolution(
        cost,
        THETA_BOUNDS,
        popsize=options.popsize,
        maxiter=options.maxiter,
        tol=1e-3,
        seed=options.seed,
        polish=False,
        vectorized=True,
        updating="deferred",
        init="sobol",
    )
    fine = build_grid(records, options.level_resolution, options.settle_fraction)
    history: list[float] = []
    lo, hi = np.array(THETA_BOUNDS).T

    def batch(lanes):
        return _level_residuals(lanes, fine, velocity, stroke, options, k1_min)[0]

    theta0 = np.clip(de.x, lo + 1e-9, hi - 1e-9)
    ls = _least_squares(batch, theta0, (lo, hi), options, history)
    _check_converged(ls, history, f"Bouc-Wen fit at {records[0].voltage:g} V")
    res, (c1, k1, f0) = _level_residuals(ls.x[:, None], fine, velocity, stroke, options, k1_min)
    alpha, c0, k0, gamma, beta = (float(np.ravel(a)[0]) for a in _decode(ls.x, velocity, stroke, options.A, options.n))
    c1, k1, f0 = float(c1[0]), float(k1[0]), float(f0[0])
    values = {
        "alpha": alpha * c1,
        "c0": c0 * c1,
        "c1": c1,
        "k0": k0 * c1,
        "k1": k1,
        "x0": -f0 / k1,
        "gamma": gamma,
        "beta": beta,
    }
    nrmse = _nrmse_per_test(res[:, 0], fine)
    return LevelFit(
        records[0].voltage,
        records[0].current,
        [r.name for r in records],
        values,
        nrmse,
        de.nit,
        history,
        time.perf_counter() - start,
    )


def _least_squares(batch, x0, bounds, options: FitOptions, history: list):
    """Bounded least squares of the residuals ``batch(lanes)`` (points, lanes) of parameter sets (parameters,
    lanes): each evaluation simulates its point alone, and the forward-difference Jacobian's perturbed points
    are simulated in one batch when least squares asks for it, after an accepted step (a rejected step costs
    one lane, not a Jacobian: a quarter of the joint fits' simulations). The cost of every evaluation is
    appended to ``history``."""
    last: dict[bytes, np.ndarray] = {}

    def residual(x):
        res = batch(x[:, None])[:, 0]
        history.append(float(np.sum(res**2)))
        last.clear()
        last[x.tobytes()] = res
        return res

    def jacobian(x):
        base = last[x.tobytes()] if x.tobytes() in last else residual(x)
        lanes = np.repeat(x[:, None], x.size, axis=1)
        h = 1e-6 * np.maximum(1.0, np.abs(x))
        lanes[np.arange(x.size), np.arange(x.size)] += h
        return (batch(lanes) - base[:, None]) / h[None, :]

    return least_squares(
        residual,
        x0,
        jac=jacobian,
        bounds=bounds,
        max_nfev=options.max_nfev,
        x_scale=1.0,
        ftol=options.tolerance,
        xtol=options.tolerance,
        gtol=options.tolerance,
    )


def _nrmse_per_test(weighted_residual, grid):
    """NRMSE per test from the weighted residual vector of one lane."""
    keep = grid.weight > 0
    full = np.zeros(grid.weight.shape)
    full[keep] = weighted_residual
    return np.sqrt(np.sum(full**2, axis=0))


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
    raise FitConvergenceError(
        f"{what} did not converge ({ls.message}); best weighted sum of squared NRMSE "
        f"{best:.3e} after {ls.nfev} evaluations",
        history=history[-20:],
    )


# --------------------------------------------------------------------------------------------------------------
# stage 2: linear laws in the command voltage


def fit_levels(records, options: FitOptions, progress=None, say=None) -> list:
    """Stage 1 for every command level of ``records`` (the constant-command tests; without any, every test at its
    mean command: a rough start), counted on ``progress`` with a line per level through ``say``."""
    stage1 = [r for r in records if not r.varying] or [dataclasses.replace(r, command=None) for r in records]
    groups = group_by_command(stage1)
    levels = []
    with as_progress(progress).task("fit: command levels", total=len(groups), unit="levels") as task:
        for group in groups:
            level = fit_level(group, options)
            levels.append(level)
            if say is not None:
                say(
                    f"level {level.voltage:g} V: {len(group)} test(s), NRMSE "
                    f"{', '.join(f'{100 * e:.2f} %' for e in level.nrmse)}, {level.seconds:.1f} s"
                )
            task.advance()
    return levels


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
    per_level = {
        "alpha": np.array(
            [
                lv.values["alpha"] * (z_max(lv.values["gamma"], lv.values["beta"]) / common if rescale else 1.0)
                for lv in levels
            ]
        )
    }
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
# stage 3: joint refinement (output error over all tests, command filter and force constants included)

NONLINEAR_NAMES = (
    "alpha_a", "alpha_b", "c0a", "c0b", "c1a", "c1b", "k0", "gamma", "beta", "eta", "eta_fall", "slew_rate"
)  # fmt: skip
SLOPES = ("alpha_b", "c0b", "c1b")


@dataclass
class JointProblem:
    """The joint least-squares problem: which parameters are free, their scales and bounds, the grid."""

    grid: TestGrid
    names: tuple  # free nonlinear parameters, in NONLINEAR_NAMES order
    fixed: dict  # nonlinear parameters held fixed (name -> value)
    scale: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    k1_min: float
    groups: np.ndarray  # force-constant group of every test (per test: 0..tests-1; common: all 0)
    options: FitOptions

    def laws(self, lanes):
        """(lanes, 12) parameter rows in `LAW_ORDER` from scaled free parameters (free, lanes); a filter
        whose fall is not free falls at its rise's rate, one whose slew rate is not free has no limit (Spencer's
        model)."""
        rows = np.empty((lanes.shape[1], len(LAW_ORDER)))
        for k, name in enumerate(LAW_ORDER):
            if name in self.names:
                i = self.names.index(name)
                rows[:, k] = lanes[i] * self.scale[i]
            elif name == "eta_fall":
                rows[:, k] = rows[:, LAW_ORDER.index("eta")]
            elif name == "slew_rate":
                rows[:, k] = np.inf
            else:
                rows[:, k] = self.fixed[name]
        return rows

    def dynamic_force(self, lanes, grid=None):
        """c1(u)·ẏ on the grid, (points, lanes, tests), and u."""
        grid = grid or self.grid
        laws = self.laws(lanes)
        ydot, u = simulate_command(laws, self.options.A, self.options.n, grid.x, grid.xdot, grid.command, grid.h)
        c1 = laws[:, 4][None, :, None] + laws[:, 5][None, :, None] * u
        return c1 * ydot, u

    def project(self, dyn, grid=None):
        """The linear parameters k1 (>= k1_min) and the force constant of each group, per lane, by weighted least
        squares of F − c1(u)·ẏ ≈ k1·x + c_group (variable projection); returns k1 (lanes,), c (lanes, groups)."""
        grid = grid or self.grid
        w2 = grid.weight**2
        target = grid.force[:, None, :] - dyn
        g = self.groups
        ngroups = int(g.max()) + 1
        member = (g[None, :] == np.arange(ngroups)[:, None]).astype(float)  # (groups, tests)
        sw = member @ np.sum(w2, axis=0)  # (groups,)
        xbar = member @ np.sum(w2 * grid.x, axis=0) / sw  # (groups,)
        tbar = np.einsum("kt,klt->lt", w2, target) @ member.T / sw  # (lanes, groups)
        xc = grid.x - xbar[g][None, :]
        sxx = float(np.sum(w2 * xc**2))
        sxt = np.einsum("kt,klt->l", w2 * xc, target - tbar[:, g][None, :, :])
        k1 = np.maximum(sxt / sxx if sxx > 0 else np.zeros_like(sxt), self.k1_min)
        c = tbar - k1[:, None] * xbar[None, :]
        return k1, c

    def residuals(self, lanes, linear=None, grid=None):
        """Weighted residuals (points, lanes); ``linear`` = (k1, c) fixes the linear parameters (else projected)."""
        grid = grid or self.grid
        dyn, _ = self.dynamic_force(lanes, grid)
        if linear is None:
            k1, c = self.project(dyn, grid)
        else:
            k1 = np.full(lanes.shape[1], linear[0])
            c = np.broadcast_to(np.asarray(linear[1], dtype=float), (lanes.shape[1], int(self.groups.max()) + 1))
        model = dyn + k1[None, :, None] * grid.x[:, None, :] + c[:, self.groups][None, :, :]
        res = (model - grid.force[:, None, :]) * grid.weight[:, None, :]
        res = np.where(np.isfinite(res), res, 1e3)
        return np.moveaxis(res, 1, 2)[grid.weight > 0], (k1, c)


def joint_problem(
    records,
    start,
    options: FitOptions,
    free_eta: bool,
    free_slopes: bool,
    per_test_offsets: bool,
    free_fall=False,
    free_slew=False,
) -> tuple:
    grid = build_grid(records, options.fine_resolution, options.settle_fraction)
    stroke = max(0.5 * float(np.ptp(r.x)) for r in records)
    force_scale = max(float(np.ptp(r.force)) for r in records)
    k1_min = 1e-9 * force_scale / stroke
    names = tuple(
        n
        for n in NONLINEAR_NAMES
        if (n != "eta" or free_eta)
        and (n != "eta_fall" or (free_eta and free_fall))
        and (n != "slew_rate" or (free_eta and free_slew))
        and (n not in SLOPES or free_slopes)
    )
    fixed = {"eta": options.eta, **{n: 0.0 for n in SLOPES}}
    fixed = {k: v for k, v in fixed.items() if k not in names}
    values = {**start, "eta": start.get("eta", options.eta)}
    values["eta_fall"] = start.get("eta_fall", values["eta"])
    if not np.isfinite(values.get("slew_rate", np.inf)):  # a limit the filter meets after a full-range step
        span = max(float(np.ptp(np.concatenate([r.command_samples() for r in records]))), 1e-6)
        values["slew_rate"] = 0.5 * values["eta"] * span
    scale = np.array([abs(values[k]) or 1.0 for k in names])
    for a, b in (("alpha_a", "alpha_b"), ("c0a", "c0b"), ("c1a", "c1b")):  # a zero slope scaled like its law
        if b in names:
            scale[names.index(b)] = max(scale[names.index(b)], 0.1 * scale[names.index(a)])
    lower = np.array([0.0] * len(names))
    upper = np.full(len(names), np.inf)
    for k, name in enumerate(names):
        if name in ("c0a", "c1a"):
            lower[k] = 1e-6 * max(values["c1a"], 1.0)
        if name in ("eta", "eta_fall"):
            lower[k], upper[k] = 1.0, 1e5
        if name == "slew_rate":
            lower[k], upper[k] = 1e-3, 1e9
    groups = np.arange(len(records)) if per_test_offsets else np.zeros(len(records), dtype=int)
    problem = JointProblem(grid, names, fixed, scale, lower, upper, k1_min, groups, options)
    q0 = np.clip(np.array([values[k] for k in names]) / scale, lower / scale + 1e-12, upper / scale - 1e-12)
    return problem, q0


def _good_enough(run, limit=0.02):
    """A converged joint run whose worst test NRMSE is below ``limit``."""
    ls, history, problem = run
    try:
        _check_converged(ls, history, "")
    except ConvergenceError:
        return False
    res, _ = problem.residuals(ls.x[:, None])
    return float(np.max(_nrmse_per_test(res[:, 0], problem.grid))) < limit


def fit_joint(
    records,
    levels,
    options: FitOptions = FitOptions(),
    free_eta=False,
    free_slopes=True,
    per_test_offsets=True,
    free_fall=False,
    free_slew=False,
    start=None,
):
    """Stage 3: all parameters over all tests, from the linear laws of stage 2 (from the rescaled per-level α;
    if that does not converge to every test within 2 % NRMSE, also from the raw one, and the better wins), or
    from ``start`` (nonlinear parameters by name, e.g. an earlier joint optimum) alone.

    Returns the problem, the scaled optimum q, the linear parameters (k1, constants) and the cost history.
    """
    runs: list[Any] = []
    readings = (True, False) if start is None else (True,)  # with a given start the reading is not used
    for rescale in readings:  # two readings of the per-level α (see linear_laws)
        if runs and _good_enough(runs[0]):
            break  # the rescaled start converged to a fit at the level of the per-level fits: no second start
        values = linear_laws(levels, options, rescale) if start is None else start
        problem, q0 = joint_problem(
            records, values, options, free_eta, free_slopes, per_test_offsets, free_fall, free_slew
        )
        history: list[float] = []

        lo, hi = problem.lower / problem.scale, problem.upper / problem.scale
        ls = _least_squares(lambda lanes, problem=problem: problem.residuals(lanes)[0], q0, (lo, hi), options, history)
        runs.append((ls, history, problem))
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
    ls, history, problem = min(converged, key=lambda run: run[0].cost)
    lo = problem.lower / problem.scale
    q = np.where(ls.x - lo <= 1e-9, lo, ls.x)  # a parameter on its bound sits exactly there
    _, (k1, c) = problem.residuals(q[:, None])
    return problem, q, (float(k1[0]), c[0].copy()), history


def full_jacobian(problem: JointProblem, q, linear):
    """Jacobian of the weighted residuals in SI units with respect to (free nonlinear..., k1, constants...) at
    the optimum, the linear parameters held (forward differences in the nonlinear ones, analytic in the linear)."""
    k1, c = linear
    lanes = np.repeat(q[:, None], q.size + 1, axis=1)
    h = 1e-6 * np.maximum(1.0, np.abs(q))
    lanes[np.arange(q.size), np.arange(1, q.size + 1)] += h
    res, _ = problem.residuals(lanes, linear=(k1, c))
    jac_n = (res[:, 1:] - res[:, :1]) / h[None, :] / problem.scale[None, :]
    grid = problem.grid
    keep = grid.weight > 0
    col_k1 = (grid.weight * grid.x)[keep]
    ngroups = int(problem.groups.max()) + 1
    test_of_row = np.broadcast_to(np.arange(grid.n_tests)[None, :], grid.weight.shape)[keep]
    cols_c = np.zeros((col_k1.size, ngroups))
    cols_c[np.arange(col_k1.size), problem.groups[test_of_row]] = grid.weight[keep]
    return np.column_stack([jac_n, col_k1, cols_c]), res[:, 0], test_of_row


EXPONENT_STEP = 0.05  # dn of the finite difference of the residuals in the Bouc-Wen exponent
EXPONENT_WARN_SHIFT = 0.2  # warn when the data point to an n this far from the fixed one [-], every test agreeing


def exponent_check(problem: JointProblem, q, linear, jacobian, residual, test_of_row) -> dict:
    """What freeing the fixed Bouc–Wen exponent n would do: a score test at the optimum.

    The residuals' derivative in n is taken at constant z_max = (A/(γ+β))^(1/n) (γ and β rescaled together),
    so it is the change of the loop's shape, not of its size; projected off the span of the fitted parameters'
    Jacobian, one Gauss–Newton step gives the n the data point to (on synthetic programmes: 1.40 for a true
    1.5, 2.43 for 2.5, 1.99 for 2.0, fitted with n = 2), the fraction of the squared error it would remove, the
    same step per test, and the jackknife standard error of the step over the tests.

    Returns
    -------
    dict
        ``n`` fixed, ``n_suggested``, ``n_std_error`` and ``n_suggested_per_test`` [-]; ``cost_gain``: predicted
        fraction of the squared error removed [-].
    """
    n = problem.options.n
    lanes = q[:, None].copy()
    sum_gb = sum(problem.laws(lanes)[0, LAW_ORDER.index(k)] for k in ("gamma", "beta"))
    z_max = (problem.options.A / sum_gb) ** (1.0 / n)
    factor = problem.options.A / z_max ** (n + EXPONENT_STEP) / sum_gb  # (gamma+beta) at n + dn, same z_max
    shifted = dataclasses.replace(
        problem,
        options=dataclasses.replace(problem.options, n=n + EXPONENT_STEP),
        fixed={k: v * factor if k in ("gamma", "beta") else v for k, v in problem.fixed.items()},
    )
    for k in ("gamma", "beta"):
        if k in problem.names:
            lanes[problem.names.index(k)] *= factor
    res_n, _ = shifted.residuals(lanes, linear=linear)
    d = (res_n[:, 0] - residual) / EXPONENT_STEP
    d_perp = d - jacobian @ np.linalg.lstsq(jacobian, d, rcond=None)[0]
    tests = int(test_of_row.max()) + 1
    slope = np.bincount(test_of_row, d_perp * residual, tests)
    curvature = np.bincount(test_of_row, d_perp**2, tests)
    cost = float(residual @ residual)
    if not (curvature.sum() > 0 and cost > 0):
        return {"n": n, "n_suggested": n, "n_std_error": float("inf"), "cost_gain": 0.0, "n_suggested_per_test": []}
    step = -slope.sum() / curvature.sum()
    std_error = float("inf")
    if tests >= 3:
        loo = -(slope.sum() - slope) / np.maximum(curvature.sum() - curvature, 1e-300)
        std_error = float(np.sqrt((tests - 1) / tests * np.sum((loo - loo.mean()) ** 2)))
    gain = slope.sum() ** 2 / curvature.sum() / cost
    per_test = -slope / np.maximum(curvature, 1e-300)
    return {
        "n": n,
        "n_suggested": n + float(step),
        "n_std_error": std_error,
        "cost_gain": float(gain),
        "n_suggested_per_test": (n + per_test).tolist(),
    }


def exponent_warning(check: dict) -> str | None:
    """The warning of `exponent_check` when the data point away from the fixed n — by at least
    `EXPONENT_WARN_SHIFT`, every test on the same side (a true n = 1.5: four tests at 1.28-1.83) — else None.
    """
    shift, per_test = check["n_suggested"] - check["n"], np.asarray(check["n_suggested_per_test"]) - check["n"]
    if abs(shift) < EXPONENT_WARN_SHIFT or not np.all(np.sign(per_test) == np.sign(shift)):
        return None
    suggested = float(np.clip(check["n_suggested"], *N_RANGE))
    low, high = (float(np.clip(f(check["n_suggested_per_test"]), *N_RANGE)) for f in (np.min, np.max))
    return (
        f"the Bouc-Wen exponent is fixed at n = {check['n']:g} but the data point to n of about {suggested:.2g} "
        f"({low:.2g}-{high:.2g} test by test; freeing n would remove about {100 * check['cost_gain']:.2g} % of "
        f"the squared error of the fit): alpha, gamma and beta trade against n (a true n = 1.5 fitted with n = 2 "
        f"gave alpha 7-9 % low), so refit with --exponent {suggested:.2g} and keep it only if the held-out error "
        f"falls (on measured records it often does not: the model form, not n, limits the fit)"
    )


def identifiability(
    names, values, jacobian, residual, options: FitOptions, k1_floor: float = 0.0, fixed_notes=None
) -> dict:
    """Sensitivities, Jacobian standard errors and correlations of the joint parameters at the optimum.

    Parameters
    ----------
    names : sequence of str
        Parameter names of the Jacobian's columns.
    values : dict
        Parameters (SI).
    jacobian : ndarray, shape (points, parameters)
        ∂(weighted residual)/∂(parameter) in SI units.
    residual : ndarray
        Weighted residuals at the optimum.
    k1_floor : float
        Lower bound of k1 in the fit [N/m] (k1 there counts as "at its bound").

    Returns
    -------
    dict
        ``sensitivity_per_percent`` (change of the root of the cost per 1 % change of each parameter),
        ``relative_std_error`` (from σ²(JᵀJ)⁻¹ with σ² the residual variance: it assumes independent residuals and
        understates the uncertainty when they are correlated; the jackknife intervals do not), ``correlation``
        (matrix, in ``names`` order), the list ``poorly_identifiable`` (relative standard error > 10 % or on a
        bound) with a reason for each, the ``correlated_pairs`` (|correlation| > 0.95) and the notes on the fixed
        parameters.
    """
    names = list(names)
    p = np.array([values[k] for k in names])
    magnitude = np.where(np.abs(p) > 0, np.abs(p), 1.0)
    jr = jacobian * magnitude[None, :]
    dof = max(residual.size - p.size, 1)
    sigma2 = float(np.sum(residual**2)) / dof
    gram = np.einsum("ij,ik->jk", jr, jr)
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
    sensitivity = 0.01 * np.sqrt(np.diag(gram))
    poor, pairs = [], []
    for i, name in enumerate(names):
        if name.startswith("constant"):
            continue
        if (p[i] == 0.0 and name != "f0") or (name == "k1" and p[i] <= k1_floor):
            poor.append({"parameter": name, "reason": "at its lower bound (no evidence for a larger value)"})
        elif not std[i] <= 0.1:
            j = int(np.argmax(np.where(np.arange(p.size) == i, 0.0, np.abs(corr[i]))))
            poor.append(
                {
                    "parameter": name,
                    "reason": f"relative standard error {100 * std[i]:.3g} % (largest "
                    f"|correlation| {abs(corr[i, j]):.3f}, with {names[j]})",
                }
            )
        for j in range(i + 1, p.size):
            if abs(corr[i, j]) > 0.95 and not names[j].startswith("constant"):
                pairs.append({"parameters": [name, names[j]], "correlation": float(corr[i, j])})
    notes = dict(FIXED_NOTES if fixed_notes is None else fixed_notes)
    return {
        "parameters": names,
        "sensitivity_per_percent": dict(zip(names, sensitivity.tolist())),
        "relative_std_error": dict(zip(names, std.tolist())),
        "correlation": corr.tolist(),
        "collinearity_index": float(1.0 / np.sqrt(max(w.min(), 1e-300))),
        "poorly_identifiable": poor,
        "correlated_pairs": pairs,
        "fixed": {
            k: {"value": getattr(options, k) if k in ("A", "n", "eta") else 0.0, "note": v} for k, v in notes.items()
        },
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
    if any(r.varying for r in records):
        raise InputError(
            "a linearised command needs constant-current tests (a test's current varies); fit the "
            "commands as given instead (FitOptions.command = 'as-given')",
            field="I_A",
        )
    driver = base_driver or CurrentDriver()
    ordered = sorted(levels, key=lambda lv: lv.current)
    force = [
        lv.values["alpha"] * (options.A / (lv.values["gamma"] + lv.values["beta"])) ** (1 / options.n) for lv in ordered
    ]
    driver = linearising_driver([lv.current for lv in ordered], force, driver)
    command = {round(lv.voltage, 9): float(driver.voltage(lv.current)) for lv in ordered}
    records = [dataclasses.replace(r, voltage=command[round(r.voltage, 9)]) for r in records]
    levels = [dataclasses.replace(lv, voltage=command[round(lv.voltage, 9)]) for lv in ordered]
    return records, levels, driver


def falls_and_rises(records, fraction=0.05) -> bool:
    """Whether the commands of ``records`` both rise and fall by more than ``fraction`` of their span between
    samples or over a test (what identifies a filter's two rates)."""
    rises = falls = False
    for r in records:
        v = r.command_samples()
        span = float(np.ptp(v))
        if span <= 0:
            continue
        d = np.diff(v)
        rises |= bool(np.any(d > fraction * span)) or bool(np.argmax(v) > np.argmin(v))
        falls |= bool(np.any(d < -fraction * span)) or bool(np.argmax(v) < np.argmin(v))
    return rises and falls


def group_by_command(records) -> list:
    """Tests grouped by command voltage (within 1e-9 V), in increasing voltage; a varying-command test is a
    group of its own."""
    groups: dict[Any, list[Any]] = {}
    for r in records:
        key = (round(r.voltage, 9), r.name if r.varying else "")
        groups.setdefault(key, []).append(r)
    return [groups[k] for k in sorted(groups)]


def settled(record, settle_fraction):
    """Mask of the samples of a test that count in its error (after the settling part)."""
    return (record.t - record.t[0]) >= settle_fraction * record.duration


SCORE_TOLERANCE = 1e-2  # of a test's force range: the scored model's change when its grid is halved, at most
SCORE_DOUBLINGS = 3  # the most times the scoring grid is refined beyond its first to meet SCORE_TOLERANCE


def scored_force(parameters: BoucWenParameters, k1, constant, record) -> np.ndarray:
    """The model force [N] at a test's samples, driven by its recorded motion and command: the model `score`
    scores and the figures draw.

    The model is the fitted one with the test's own force constant ``constant`` [N] (the preload and the sensor
    offset) and accumulator stiffness ``k1`` [N/m], its command filter as fitted (one η or a fall rate of its
    own), simulated by the fast integrator over the whole test on a grid of twice the fit's finest resolution,
    refined (up to `SCORE_DOUBLINGS` times) until halving it moves the force by at most `SCORE_TOLERANCE` of its
    range (RMS): a stiff fitted hysteresis is scored as it is, not as a coarse grid integrates it. x and ẋ are
    linear between the samples, a command jump read as a step (`mrdesign.fit.grid.command_nodes`).
    """
    r = recorded(record)
    half_stroke, peak = 0.5 * float(np.ptp(r.x)), float(np.max(np.abs(r.xdot)))
    steps = int(np.clip(2 * FitOptions.fine_resolution * r.duration * peak / half_stroke, MIN_STEPS, 2 * MAX_STEPS))
    laws = np.array([[getattr(parameters, name) for name in LAW_ORDER]])

    def on_grid(steps):
        grid = build_grid([r], 0.0, 0.0, steps=steps, linear=True)  # the samples as they are, nothing between
        ydot, u = simulate_command(laws, parameters.A, parameters.n, grid.x, grid.xdot, grid.command, grid.h)
        force = (laws[0, 4] + laws[0, 5] * u[:, 0, 0]) * ydot[:, 0, 0] + k1 * grid.x[:, 0] + constant
        return np.interp(r.t, grid.t[:, 0], force)

    coarse, fine = on_grid(steps // 2), on_grid(steps)
    span = float(np.ptp(r.force))
    for _ in range(SCORE_DOUBLINGS):
        if np.sqrt(np.mean((fine - coarse) ** 2)) <= SCORE_TOLERANCE * span:
            break
        steps *= 2
        coarse, fine = fine, on_grid(steps)
    return fine


def score(parameters: BoucWenParameters, k1, constant, record, settle_fraction, t_from=None, force=None) -> float:
    """NRMSE of the model (`scored_force`, or ``force`` [N] at the samples if given) against a test's recorded
    force; the error counts after the settling part, or from ``t_from`` [s] (a held-out part: the model's state
    there comes from the motion and command before it, not from the force), at the valid samples only.
    """
    model = scored_force(parameters, k1, constant, record) if force is None else force
    keep = settled(record, settle_fraction) if t_from is None else record.t > t_from
    if record.valid is not None:
        keep &= record.valid
    return nrmse(model[keep], record.force[keep])


MIN_SAMPLES_FIT = 50  # the fewest samples a test's fitted part may keep


def split_holdout(records, fraction=0.0, tests=()):
    """Records to fit and parts to score only: whole tests named in ``tests``, and of every other test the last
    ``fraction`` of its duration (its first part is fitted).

    Returns
    -------
    fit : list of DamperRecord
    held_out : list of (DamperRecord, float or None)
        The whole record and the time [s] after which it is scored (None: a whole test, after its settling part).
    """
    names = {r.name for r in records}
    unknown = [t for t in tests if t not in names]
    if unknown:
        raise InputError(
            f"no test {unknown[0]!r} to hold out; the tests are {', '.join(sorted(names))}", field="holdout_tests"
        )
    if not 0.0 <= fraction < 0.9:
        raise InputError(f"must be in [0, 0.9), got {fraction!r}", field="holdout")
    held: list[tuple[Any, float | None]] = [(r, None) for r in records if r.name in tests]
    fit = []
    for r in records:
        if r.name in tests:
            continue
        if fraction > 0:
            t_split = float(r.t[0] + (1.0 - fraction) * r.duration)
            head = r.t <= t_split
            if head.sum() < MIN_SAMPLES_FIT:
                raise InputError(
                    f"test {r.name!r}: holding out {100 * fraction:g} % leaves {int(head.sum())} samples to fit "
                    f"(at least {MIN_SAMPLES_FIT})",
                    field="holdout",
                )
            held.append((r, t_split))
            r = _head(r, head)
        fit.append(r)
    if not fit:
        raise InputError("every test is held out: none is left to fit", field="holdout_tests")
    return fit, held


def _head(record, keep):
    """The record's samples where ``keep`` (a leading run) holds."""
    arrays = {
        k: getattr(record, k)[keep]
        for k in ("t", "x", "xdot", "force", "command", "x_measured", "xdot_measured", "valid")
        if getattr(record, k) is not None
    }
    return dataclasses.replace(record, **arrays)


@with_serial_blas  # least squares' SVDs of tall Jacobians (40 000 x 14): 9 ms on one thread, 40-140 ms on two
def identify(
    records,
    options: FitOptions = FitOptions(),
    v_range=(0.0, COMMAND_MAX_V),
    progress=None,
    base_driver=None,
    force_offset=None,
    per_test_offsets=None,
    sensor_offset_warning=True,
    held_out_tests=(),
) -> FitResult:
    """Identify the Bouc–Wen parameters of a damper from its tests (constant commands, steps or ramps).

    Parameters
    ----------
    records : list of DamperRecord
        The tests (see `mrdesign.fit.testdata`).
    options : FitOptions
        Identification settings.
    v_range : tuple of float
        Command range (v_min, v_max) [V] of the fitted damper (the driver's).
    progress : mrdesign.progress.Progress, callable, optional
        Where the command levels are counted (with the time left) and a one-line note goes after each stage
        (`mrdesign.progress.as_progress`). The notes go to the logger ``mrdesign.fit.identify`` at
        level INFO too.
    base_driver : CurrentDriver, optional
        Range and supply of the driver to calibrate for ``options.command = "linearised"`` (default: the
        project's driver over ``v_range``).
    force_offset : float, optional
        The force sensor's offset [N] if known (a tare reading): it is subtracted from the fitted constant
        force to give the preload. Without it the preload is the fitted constant itself and the report says
        that a sensor offset would be in it (the two are one constant force: no test can separate them).
    per_test_offsets : bool, optional
        Fit one force constant per test (a force cell re-zeroed or drifting between tests; the preload is
        then their mean) or one for all; default ``options.offsets``.
    sensor_offset_warning : bool
        Warn that an unstated sensor offset is in the preload (measured tests; not for virtual ones).
    held_out_tests : sequence of (DamperRecord, float or None)
        Tests (or their parts after a time [s]) not fitted, only scored (see `split_holdout`).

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
        command = r.command_samples()
        if not (v_range[0] - 1e-9 <= command.min() and command.max() <= v_range[1] + 1e-9):
            raise InputError(
                f"test {r.name!r}: command {r.voltage:g} V outside the driver range {v_range[0]:g}..{v_range[1]:g} V",
                field="V_V",
            )
    per_test = options.offsets == "per-test" if per_test_offsets is None else bool(per_test_offsets)
    held_out_tests = list(held_out_tests or ())
    lag_info: dict = {}
    if options.motion_lag is not None:  # stated: the motion re-timed before anything is fitted
        records = [retimed(r, options.motion_lag) for r in records]
        held_out_tests = [(retimed(r, options.motion_lag), t) for r, t in held_out_tests]
        lag_info = {"lag_s": float(options.motion_lag), "how": "stated (0: the channels as recorded)"}

    progress = as_progress(progress)

    def say(message):  # every message is logged; the caller's progress sees it too
        log.info(message)
        progress.note(message)

    warnings = [note for r in records for note in r.notes]  # what was done to the data: fitted and held out
    warnings += [note for r, _ in held_out_tests for note in r.notes if note not in warnings]
    seconds = {}
    t0 = time.perf_counter()
    constant = [r for r in records if not r.varying]
    varying = [r for r in records if r.varying]
    levels = fit_levels(records, options, progress, say)
    seconds["per_level"] = time.perf_counter() - t0
    driver = None
    if options.command == "linearised":
        records, levels, driver = linearise_command(records, levels, options, base_driver)
        say(
            "linearised command: "
            + ", ".join(f"{i:g} A -> {v:.3f} V" for i, v in zip(driver.calibration_A, driver.calibration_V))
        )
    elif options.command != "as-given":
        raise InputError(f"must be 'as-given' or 'linearised', got {options.command!r}", field="command")
    commands = np.concatenate([r.command_samples() for r in records])
    free_slopes = bool(np.ptp(commands) > 1e-6 * max(v_range[1], 1.0))
    free_eta = bool(varying) and options.identify_eta
    free_fall = free_eta and options.filter == "asymmetric" and falls_and_rises(varying)
    notes = dict(FIXED_NOTES)
    if free_eta:
        notes.pop("eta")
    if not free_slopes:
        for name in SLOPES:
            notes[name] = "fixed at 0: every test has the same command, so the command dependence is unidentified"
        warnings.append(
            f"all {len(records)} test(s) at one command ({commands[0]:g} V): the command dependence of "
            "the damper (alpha_b, c0b, c1b) is unidentified; the file holds flat laws (slopes 0) valid "
            "at that command only"
        )
    amplitudes = {round(0.5 * float(np.ptp(r.x)), 4) for r in constant}  # to 0.1 mm
    if constant and not varying and (len(records) < 3 or len(amplitudes) == 1):
        warnings.append(
            f"a thin programme ({len(records)} test(s), {len(amplitudes)} amplitude(s)): the command slopes, k0 "
            "and k1 rest on little evidence (two tests or one amplitude left c1b and k1 off by 50-150 % on "
            "synthetic data without a remark); test at two or more amplitudes and three or more commands"
        )
    if len(records) == 1:
        warnings.append(
            "a single test: the interval estimates need at least three tests (Jacobian standard errors only)"
            + ("" if held_out_tests else "; no held-out check of the model (--holdout, --holdout-tests)")
        )
    t1 = time.perf_counter()
    offset_stated = force_offset is not None
    offset = float(force_offset) if offset_stated else 0.0
    with progress.task(f"fit: joint refinement over {len(records)} tests"):
        joint = fit_joint(records, levels, options, free_eta, free_slopes, per_test)
    if options.motion_lag is None:
        if any(broadband(r) for r in records):
            with progress.task("fit: the lag of the motion channels"):
                joint, records, held_out_tests, lag_info = identify_lag(
                    joint,
                    records,
                    held_out_tests,
                    levels,
                    options,
                    free_eta,
                    free_slopes,
                    per_test,
                    (offset, v_range),
                    relevel=(lambda moved: fit_levels(moved, options)) if options.command == "as-given" else None,
                )
            say(lag_info["reason"])
            if lag_info["lag_s"]:
                warnings.append(lag_info["reason"])
        else:
            lag_info = {
                "lag_s": 0.0,
                "how": "not identified: no broadband test (at one frequency a lag is a phase the loop shape absorbs)",
            }
    selection = {}
    candidates = {"symmetric": joint}
    if free_fall:  # the filter's fall rate: kept only if it earns its place (held-out error, else BIC)
        with progress.task("fit: joint refinement with the filter's fall rate free"):
            both = fit_joint(
                records,
                levels,
                options,
                free_eta,
                free_slopes,
                per_test,
                free_fall=True,
                start=joint_values(joint[0], joint[1]),  # from Spencer's optimum: one more parameter to move
            )
        candidates["asymmetric"] = both
    if free_eta and options.slew:  # a slew-rate limit on the filter kept so far, from its optimum
        base, kept = joint, "symmetric"
        if free_fall:
            base, first = choose_filter(candidates, records, held_out_tests, options, offset, v_range)
            kept = first["chosen"]
        with progress.task("fit: joint refinement with a slew-rate limit"):
            candidates["slew-limited"] = fit_joint(
                records,
                levels,
                options,
                free_eta,
                free_slopes,
                per_test,
                free_fall=kept == "asymmetric",
                free_slew=True,
                start=joint_values(base[0], base[1]),
            )
    if len(candidates) > 1:
        joint, selection = choose_filter(candidates, records, held_out_tests, options, offset, v_range)
        say(selection["reason"])
    problem, q, (k1, constants), history = joint
    seconds["joint"] = time.perf_counter() - t1
    values = dict(problem.fixed)
    values.update({name: float(q[i] * problem.scale[i]) for i, name in enumerate(problem.names)})
    f0 = offset - float(np.mean(constants))  # preload k1*x0 (the force at x = 0 is -f0 plus the sensor offset)
    if not offset_stated and sensor_offset_warning:
        warnings.append(
            f"the fitted constant force ({-f0:+.4g} N at x = 0) is the accumulator preload plus any "
            "force-sensor offset: no motion can separate the two. It is written as the preload "
            "f0 = k1*x0 assuming a tared sensor; state the sensor's offset (force_offset) if it is not"
        )
    parameters = joint_parameters(problem, q, k1, constants, offset, options, v_range)
    say(
        f"joint fit: {len(problem.names) + 1 + constants.size} parameters over {len(records)} tests, "
        f"{seconds['joint']:.1f} s"
    )

    # check: the same model on a grid twice as fine (the error of the fast integrator) at every test
    t3 = time.perf_counter()
    fine_steps = problem.grid.x.shape[0] - START_SUBSTEPS
    check_grid = build_grid(records, 0.0, options.settle_fraction, steps=2 * fine_steps)
    dyn_fine, _ = problem.dynamic_force(q[:, None])
    dyn_check, u_check = problem.dynamic_force(q[:, None], check_grid)
    model_check = dyn_check[:, 0] + k1 * check_grid.x + constants[problem.groups][None, :]
    model_fine = dyn_fine[:, 0] + k1 * problem.grid.x + constants[problem.groups][None, :]
    errors, fast, integration, curves = {}, {}, {}, {}
    for j, r in enumerate(records):
        keep_c = check_grid.weight[:, j] > 0
        keep_f = problem.grid.weight[:, j] > 0
        errors[r.name] = nrmse(model_check[keep_c, j], check_grid.force[keep_c, j])
        fast[r.name] = nrmse(model_fine[keep_f, j], problem.grid.force[keep_f, j])
        ref = np.interp(problem.grid.t[keep_f, j], check_grid.t[:, j], model_check[:, j])
        integration[r.name] = float(
            np.sqrt(np.mean((model_fine[keep_f, j] - ref) ** 2)) / np.ptp(problem.grid.force[keep_f, j])
        )
    # the integration error of the fit's grid (Richardson, second order: 4/3 of its difference to the grid
    # twice as fine) at the fit's uniform points, which the finer grid contains
    idx = np.arange(START_SUBSTEPS + 1, problem.grid.x.shape[0])
    disc = np.zeros_like(problem.grid.x)
    disc[idx] = 4.0 / 3.0 * (model_fine[idx] - model_check[2 * idx - (START_SUBSTEPS - 1)])
    constant_of = dict(zip((r.name for r in records), constants[problem.groups].tolist()))
    curves = {r.name: (r.t, scored_force(parameters, k1, constant_of[r.name], r)) for r in records}
    scored = {
        r.name: score(parameters, k1, constant_of[r.name], r, options.settle_fraction, force=curves[r.name][1])
        for r in records
    }
    held_out = {}
    for r, t_from in held_out_tests or ():
        constant = constant_of.get(r.name, float(np.mean(constants)))
        label = r.name if t_from is None else f"{r.name} [t > {t_from:.6g} s]"
        held_out[label] = score(parameters, k1, constant, r, options.settle_fraction, t_from)
    if held_out:
        say("held-out NRMSE (recorded motion): " + ", ".join(f"{k} {100 * v:.2f} %" for k, v in held_out.items()))
    seconds["check"] = time.perf_counter() - t3
    # uncertainty: Jacobian at the optimum, per-test jackknife and block bootstrap
    t2 = time.perf_counter()
    jac, res0, test_of_row = full_jacobian(problem, q, (k1, constants))
    names = list(problem.names) + ["k1"] + [f"constant[{i}]" for i in range(constants.size)]
    theta = np.r_[[values[n] for n in problem.names], k1, constants]
    stroke = max(0.5 * float(np.ptp(r.x)) for r in records)
    force_scale = max(float(np.ptp(r.force)) for r in records)
    ident_values = dict(zip(names, theta.tolist()))
    ident = identifiability(
        names, ident_values, jac, res0, options, k1_floor=1.0001e-9 * force_scale / stroke, fixed_notes=notes
    )
    exponent = exponent_check(problem, q, (k1, constants), jac, res0, test_of_row)
    if (note := exponent_warning(exponent)) is not None:
        warnings.append(note)
    disc_residual = (disc * problem.grid.weight)[problem.grid.weight > 0]
    timing_residual = _step_timing_residual(problem, q, (k1, constants), res0, records)
    intervals = _intervals(problem, theta, jac, res0, test_of_row, records, offset, disc_residual, timing_residual)
    seconds["uncertainty"] = time.perf_counter() - t2

    seconds["total"] = time.perf_counter() - t0
    result = FitResult(parameters, levels, scored, fast, ident, history, seconds, records, driver)
    result.nrmse_fit_motion = errors
    result.nrmse_held_out = held_out
    result.intervals = intervals
    result.integration_error = integration
    result.warnings = warnings
    result.curves = curves
    result.force = {
        "preload_f0_N": f0,
        "force_offset_N": offset,
        "force_offset_stated": offset_stated,
        "per_test_constants": per_test,
        "constant_N": dict(zip((r.name for r in records), constants[problem.groups].tolist())),
    }
    result.eta_identified = free_eta
    result.exponent = exponent
    result.filter_selection = selection
    result.motion_lag = lag_info
    return result


def _fit_cost(run) -> float:
    """The weighted sum of squared residuals of a joint run (the sum of its tests' squared NRMSE)."""
    problem, q, linear, _ = run
    res, _ = problem.residuals(q[:, None], linear=linear)
    return float(np.sum(res[:, 0] ** 2))


def held_out_nrmse(run, records, held_out_tests, options: FitOptions, offset, v_range) -> float:
    """The mean held-out NRMSE of a joint run's model (each held-out test with its own force constant if it was
    fitted in part, else the mean constant)."""
    problem, q, (k1, constants), _ = run
    parameters = joint_parameters(problem, q, k1, constants, offset, options, v_range)
    constant_of = dict(zip((r.name for r in records), constants[problem.groups].tolist()))
    mean_constant = float(np.mean(constants))
    scores = [
        score(parameters, k1, constant_of.get(r.name, mean_constant), r, options.settle_fraction, t_from)
        for r, t_from in held_out_tests
    ]
    return float(np.mean(scores))


REFINE_STEP_S = 0.25e-3  # [s] the refinement's first step either side of the rough lag
REFINE_ROUNDS = 3  # whole identifications redone while the refined lag moves by a refinement step or more
PROBE_S = -0.5e-3  # [s] where the identification is redone when the trial fits find no lag (at -1 ms it missed -0.7)


def identify_lag(joint, records, held_out_tests, levels, options, free_eta, free_slopes, per_test, scoring, relevel):
    """The lag of the motion channels behind force and command (`mrdesign.fit.skew`), from Spencer's joint fit.

    A joint fit started from the optimum without lag stays near it (on records of the independent model whose x
    lags by 1 ms it found 0.74 ms and missed the damper; a force channel 0.7 ms late it missed): the trial fits
    from there (`minimise_lag`, from ±1 ms) only locate a lag roughly, and when they find none the whole
    identification is redone once at `PROBE_S` (``relevel``: the per-level global searches from the re-timed records;
    skipped if None). Then the identification is redone at the rough lag and the lag refined by trial fits from
    that optimum, ±0.25 ms around it, again from the refined lag while it moves by 0.25 ms or more (at most
    `REFINE_ROUNDS`). A trial fit that does not converge counts as no candidate. The lag of the lowest cost is
    kept if it lowers the mean held-out NRMSE, or without held-out data the fit's NRMSE, by more than `MIN_GAIN`.

    Returns the joint run, records and held-out tests to go on with (re-timed if the lag is kept) and a dict:
    lag_s (0 if not kept), identified_s, the cost profile, the scores that decided and a sentence ``reason``.
    """
    offset, v_range = scoring
    runs = {0.0: joint}
    fresh: dict = {}  # lag -> the per-level fits of the identification redone with the motion re-timed by it

    def trials(levels, start):
        def cost(lag):
            moved = [retimed(r, lag) for r in records]
            try:
                runs[lag] = fit_joint(moved, levels, options, free_eta, free_slopes, per_test, start=start)
            except ConvergenceError:
                return np.inf
            return _fit_cost(runs[lag])

        return cost

    def redone(lag):  # the whole identification with the motion re-timed by ``lag``: its cost
        runs.pop(lag, None)  # a warm trial's run at this lag is replaced, or gone if this one fails
        fresh[lag] = relevel([retimed(r, lag) for r in records])
        return trials(fresh[lag], None)(lag)

    cost0 = _fit_cost(joint)
    lag, profile = minimise_lag(trials(levels, joint_values(joint[0], joint[1])), known={0.0: cost0}, evaluations=4)
    if relevel is not None:
        if lag == 0.0:  # none found from the optimum without lag: a force channel later than the motion, once
            profile[PROBE_S] = redone(PROBE_S)
            lag = min(profile, key=lambda k: profile[k])
        for _ in range(REFINE_ROUNDS if lag != 0.0 else 0):
            centre = lag
            if lag not in fresh:
                profile[lag] = redone(lag)
            if lag not in runs:  # the identification at the rough lag did not converge: no lag
                lag = 0.0
                break
            refined = trials(fresh[lag], joint_values(runs[lag][0], runs[lag][1]))
            lag, near = minimise_lag(
                refined, known={lag: _fit_cost(runs[lag])}, centre=lag, step_s=REFINE_STEP_S, evaluations=4
            )
            profile |= near
            if abs(lag - centre) < REFINE_STEP_S - 1e-12:  # bracketed within a step of the redone identification
                break
    moved = [retimed(r, lag) for r in records]
    moved_held = [(retimed(r, lag), t) for r, t in held_out_tests]
    final = runs[lag]
    tests = len(records)
    if held_out_tests:
        basis = "mean held-out NRMSE"
        before = held_out_nrmse(joint, records, held_out_tests, options, offset, v_range)
        after = held_out_nrmse(final, moved, moved_held, options, offset, v_range)
    else:
        basis = "fit NRMSE (RMS over the tests)"
        before, after = np.sqrt(cost0 / tests), np.sqrt(profile[lag] / tests)
    keep = bool(after < (1.0 - MIN_GAIN) * before)
    dt = float(np.median(np.diff(records[0].t)))
    size = f"{1e3 * lag:.3g} ms ({lag / dt:.2g} samples)"
    scores = f"{basis} {100 * after:.2f} % against {100 * before:.2f} % with the channels as recorded"
    if keep:
        reason = (
            f"the motion channels lag the force and the command by {size}: removed before the fit ({scores}); "
            f"the parameters describe the damper without it, so a check of this model against these records must "
            f"drive it with x(t + {1e3 * lag:.3g} ms) (a transducer's signal conditioning delays its signal: a "
            "two-pole low-pass at 250 Hz by 0.9 ms)"
        )
    else:
        reason = f"motion channels' lag: none removed (the best, {size}, gives {scores}: less than 1 % better)"
    info = {
        "lag_s": lag if keep else 0.0,
        "how": "identified" if keep else "identified, not kept",
        "identified_s": lag,
        "basis": basis,
        "nrmse_with_lag": float(after),
        "nrmse_as_recorded": float(before),
        "profile_nrmse": {
            f"{1e3 * k:.4g} ms": float(np.sqrt(v / tests)) for k, v in sorted(profile.items()) if np.isfinite(v)
        },
        "reason": reason,
    }
    if not keep:
        return joint, records, held_out_tests, info
    return final, moved, moved_held, info


def joint_values(problem: JointProblem, q) -> dict:
    """The nonlinear parameters (free and fixed) of a joint optimum, by name (SI)."""
    values = dict(problem.fixed)
    values.update({name: float(q[i] * problem.scale[i]) for i, name in enumerate(problem.names)})
    return values


def joint_parameters(problem: JointProblem, q, k1, constants, offset, options: FitOptions, v_range):
    """The `BoucWenParameters` of a joint optimum (the preload f0 = offset − mean force constant)."""
    values = joint_values(problem, q)
    f0 = offset - float(np.mean(constants))
    spencer = {k: values[k] for k in ("alpha_a", "alpha_b", "c0a", "c0b", "c1a", "c1b", "k0", "gamma", "beta")}
    return BoucWenParameters(
        **spencer,
        k1=k1,
        x0=f0 / k1,
        A=options.A,
        n=options.n,
        eta=values["eta"],
        eta_fall=values.get("eta_fall"),
        slew_rate=values.get("slew_rate"),
        v_min=v_range[0],
        v_max=v_range[1],
    )


def choose_filter(candidates: dict, records, held_out_tests, options: FitOptions, offset, v_range) -> tuple:
    """The joint fit to keep of ``{"symmetric": run, "asymmetric": run, "slew-limited": run}`` (runs of
    `fit_joint`, any of the last two may be missing; each extends the one before it), and why.

    Going from the simplest form up, a richer form replaces the kept one if it earns its extra parameter: with
    held-out data, a mean held-out NRMSE lower by more than 1 %; without, a lower Bayesian information criterion
    N ln(S) + p ln(N) over the N scored samples of the fitted tests, S the fit's sum of squared normalised
    residuals.
    """
    summary, kept_parameters = {}, {}
    n = sum(int(np.count_nonzero(settled(r, options.settle_fraction))) for r in records)
    for name, (problem, q, (k1, constants), _) in candidates.items():
        res, _ = problem.residuals(q[:, None], linear=(k1, constants))
        parameters = joint_parameters(problem, q, k1, constants, offset, options, v_range)
        kept_parameters[name] = parameters
        entry = {"cost": float(np.sum(res[:, 0] ** 2)), "parameters": len(problem.names)}
        entry["bic"] = float(n * np.log(max(entry["cost"], 1e-300)) + entry["parameters"] * np.log(n))
        if held_out_tests:
            entry["held_out_nrmse"] = held_out_nrmse(
                candidates[name], records, held_out_tests, options, offset, v_range
            )
        entry["eta_per_s"] = float(parameters.eta)
        entry["eta_fall_per_s"] = float(parameters.eta_fall)
        if np.isfinite(parameters.slew_rate):
            entry["slew_rate_V_s"] = float(parameters.slew_rate)
        summary[name] = entry
    names = list(candidates)
    keep, hows = names[0], []
    for name in names[1:]:
        richer, kept = summary[name], summary[keep]
        if held_out_tests:
            better = richer["held_out_nrmse"] < 0.99 * kept["held_out_nrmse"]
            hows.append(
                f"{name}: held-out NRMSE {100 * richer['held_out_nrmse']:.2f} % against {100 * kept['held_out_nrmse']:.2f} % {keep}"
            )
        else:
            better = richer["bic"] < kept["bic"]
            hows.append(f"{name}: BIC {richer['bic'] - kept['bic']:+.4g} against {keep} over {n} samples")
        if better:
            keep = name
    kept = kept_parameters[keep]
    reason = f"command filter: {keep}, eta = {kept.eta:.4g} 1/s"
    if kept.eta_fall != kept.eta:
        reason += f", falls at eta_fall = {kept.eta_fall:.4g} 1/s"
    if np.isfinite(kept.slew_rate):
        reason += f", rate limited to {kept.slew_rate:.4g} V/s"
    reason += " (" + "; ".join(hows) + ")"
    return candidates[keep], {"chosen": keep, "reason": reason, "candidates": summary}


def _step_timing_residual(problem: JointProblem, q, linear, residual, records):
    """The change of the weighted residuals if every command step happened half a sample before the sample that
    shows it (an analog step between samples, on average) instead of at it (a digital command): None without
    steps. The data cannot tell the two apart, so the intervals hold both readings."""
    grid = problem.grid
    columns, moved = [], False
    for j, r in enumerate(records):
        t, v = r.t, r.command_samples()
        nodes = command_nodes(t, v, lead=0.5)
        moved |= nodes[0].size > t.size  # a step was found
        columns.append(np.interp(grid.t[:, j], *nodes))
    if not moved:
        return None
    shifted = dataclasses.replace(grid, command=np.column_stack(columns))
    res, _ = problem.residuals(q[:, None], linear=linear, grid=shifted)
    return res[:, 0] - residual


def _intervals(problem, theta, jac, res0, test_of_row, records, offset, disc_residual, timing_residual=None):
    """95 % intervals (`mrdesign.fit.uncertainty.intervals`) over the tests' command range."""
    commands = (min(r.command_samples().min() for r in records), max(r.command_samples().max() for r in records))
    return uncertainty.intervals(
        theta,
        jac,
        res0,
        test_of_row,
        problem.groups,
        problem.names,
        problem.fixed,
        offset,
        problem.options.A,
        problem.options.n,
        commands,
        uncertainty.gauss_newton_shift(jac, -disc_residual),  # exact integration removes the error estimate
        len(records),
        None if timing_residual is None else uncertainty.gauss_newton_shift(jac, timing_residual),
    )
