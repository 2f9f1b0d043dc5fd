"""A fast fixed-step simulator of the Spencer Bouc–Wen model for many parameter sets and tests at once.

The identification evaluates the model for whole populations of parameter sets (differential evolution,
finite-difference Jacobians), so one compiled loop runs over all (parameter set, test) lanes. At a constant
command the filtered command u equals v and the states are (y, z) only (`simulate_constant_command`); with a
varying command (steps, ramps) u is integrated exactly for a command linear over each step and enters the (y, z)
step as an input (`simulate_command`). The model's equations are the damper stage's compiled kernel
(`mrdesign.damper.boucwen.hysteresis_jacobian`), compiled into these loops. The equations are stiff (local
eigenvalues ~1e4 1/s), so the step is the L-stable linearly implicit two-stage Rosenbrock method ROS2, which is
second order for any approximation of the Jacobian (a W-method), so the inputs may be evaluated at the step ends
without their time derivatives. It is checked against `mrdesign.damper.boucwen.simulate` (Radau) in the
tests. The lanes are independent: the compiled loops release the GIL and a call shares its lanes among
`threads` threads (numba's thread count: the cores the process may use, or NUMBA_NUM_THREADS), each lane's
result bit for bit the same on any number of threads.

References
----------
J.G. Verwer, E.J. Spee, J.G. Blom, W. Hundsdorfer, "A second-order Rosenbrock method applied to photochemical
dispersion problems", SIAM J. Sci. Comput. 20(4) (1999) 1456-1480.
B.F. Spencer Jr., S.J. Dyke, M.K. Sain, J.D. Carlson, J. Eng. Mech. 123(3) (1997) 230-238.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numba import njit

from ..damper import boucwen
from ..damper.boucwen import hysteresis_jacobian
from ..numba_cache import KERNEL_OPTIONS, guard, kernel_cache

GAMMA_ROS2 = 1.0 + 1.0 / np.sqrt(2.0)
KERNEL_SOURCES = (Path(__file__), Path(boucwen.__file__))  # the loops inline the damper's Bouc–Wen kernel
MAX_THREADS = 8  # the most threads the lanes are shared among (the Jacobians have 6-15 lanes)
_pools: dict[int, ThreadPoolExecutor] = {}  # thread count -> its pool, made at the first use
if hasattr(os, "register_at_fork"):  # a forked process has none of its parent's threads: its own pools then
    os.register_at_fork(after_in_child=_pools.clear)


def threads() -> int:
    """The number of threads the lanes of one simulation are shared among: numba's thread count (the cores this
    process may use, or the environment's NUMBA_NUM_THREADS), at most `MAX_THREADS`."""
    config: Any = numba.config  # its settings come from the environment at run time: not in numba's stubs
    return max(1, min(int(config.NUMBA_NUM_THREADS), MAX_THREADS))


def _over_lanes(run, lanes: int) -> None:
    """``run(lane_slice)`` for consecutive slices of ``lanes`` lanes, one per thread (`threads`).

    The compiled loops release the GIL (nogil) and every lane is independent of the others, so the lanes of a
    population or of a finite-difference Jacobian simulate on all cores, with the results of one thread bit for
    bit (each lane is the same sequence of operations wherever it runs)."""
    count = min(threads(), lanes)
    if count <= 1:
        run(slice(0, lanes))
        return
    if count not in _pools:
        _pools[count] = ThreadPoolExecutor(count, "mrdesign-fit")
    pool = _pools[count]
    edges = np.linspace(0, lanes, count + 1).round().astype(int)
    for future in [pool.submit(run, slice(a, b)) for a, b in zip(edges[:-1], edges[1:])]:
        future.result()


def _ros2_lanes(alpha, c0, c1, k0, gamma, beta, A, n, x, xdot, h, y0, out):
    g = 1.0 + 1.0 / np.sqrt(2.0)
    lanes, tests = alpha.shape
    steps = h.shape[1]
    for lane in range(lanes):
        for j in range(tests):
            a, b0, b1, s0, gm, bt, aa = (
                alpha[lane, j],
                c0[lane, j],
                c1[lane, j],
                k0[lane, j],
                gamma[lane, j],
                beta[lane, j],
                A[lane, j],
            )
            y = y0[lane, j]
            z = 0.0
            for k in range(steps):
                hk = h[j, k]
                gh = g * hk
                ydot, zdot, j11, j12, j21, j22 = hysteresis_jacobian(
                    a, b0, b1, s0, gm, bt, aa, n, y, z, x[j, k], xdot[j, k]
                )
                out[lane, j, k] = ydot
                # W = I - g h J, solved by Cramer's rule
                w11, w12, w21, w22 = 1.0 - gh * j11, -gh * j12, -gh * j21, 1.0 - gh * j22
                inv_det = 1.0 / (w11 * w22 - w12 * w21)
                k1y = (w22 * ydot - w12 * zdot) * inv_det
                k1z = (w11 * zdot - w21 * ydot) * inv_det
                ydot2, zdot2, _, _, _, _ = hysteresis_jacobian(
                    a, b0, b1, s0, gm, bt, aa, n, y + hk * k1y, z + hk * k1z, x[j, k + 1], xdot[j, k + 1]
                )
                r2y, r2z = ydot2 - 2.0 * k1y, zdot2 - 2.0 * k1z
                k2y = (w22 * r2y - w12 * r2z) * inv_det
                k2z = (w11 * r2z - w21 * r2y) * inv_det
                y += hk * (1.5 * k1y + 0.5 * k2y)
                z += hk * (1.5 * k1z + 0.5 * k2z)
            out[lane, j, steps] = hysteresis_jacobian(a, b0, b1, s0, gm, bt, aa, n, y, z, x[j, steps], xdot[j, steps])[
                0
            ]


def simulate_constant_command(alpha, c0, c1, k0, gamma, beta, A, n, x, xdot, h, y0=None):
    """Internal velocity ẏ on each test's time grid, for arrays of parameter sets.

    Parameters
    ----------
    alpha, c0, c1, k0, gamma, beta, A : ndarray or float
        Bouc–Wen parameters at each test's command [N/m], [N s/m], [N s/m], [N/m], [1/m²], [1/m²], [-];
        broadcastable to the lane shape (sets, tests) (or (tests,)).
    n : float
        Bouc–Wen exponent, common to all lanes.
    x, xdot : ndarray, shape (steps + 1, tests)
        Piston displacement [m] and velocity [m/s] on each test's grid.
    h : ndarray, shape (steps, tests)
        Time steps of each test's grid [s].
    y0 : ndarray, optional
        Initial y [m] per lane; default x at the first grid point (z starts at 0).

    Returns
    -------
    ndarray, shape (steps + 1, sets, tests) (or (steps + 1, tests) for parameters of shape (tests,))
        ẏ [m/s] at every grid point; the force is c1·ẏ + k1·(x − x0).
    """
    x = np.asarray(x, dtype=float)
    tests = x.shape[1]
    params = [np.asarray(a, dtype=float) for a in (alpha, c0, c1, k0, gamma, beta, A)]
    shape = np.broadcast_shapes(*(a.shape for a in params), (tests,))
    flat = [np.ascontiguousarray(np.broadcast_to(a, shape).reshape(-1, tests)) for a in params]
    start = x[0] if y0 is None else y0
    y_init = np.ascontiguousarray(np.broadcast_to(np.asarray(start, dtype=float), shape).reshape(-1, tests))
    steps = np.broadcast_to(np.asarray(h, dtype=float), (x.shape[0] - 1, tests))
    # time-contiguous per test inside the loop (the loop runs along time)
    out = np.empty((flat[0].shape[0], tests, x.shape[0]))
    x_t, xdot_t = np.ascontiguousarray(x.T), np.ascontiguousarray(np.asarray(xdot, dtype=float).T)
    h_t = np.ascontiguousarray(steps.T)
    alpha_, c0_, c1_, k0_, gamma_, beta_, A_ = flat
    _over_lanes(
        lambda s: _ros2_lanes(
            alpha_[s], c0_[s], c1_[s], k0_[s], gamma_[s], beta_[s], A_[s], float(n), x_t, xdot_t, h_t, y_init[s], out[s]
        ),
        out.shape[0],
    )
    return np.moveaxis(out, 2, 0).reshape((x.shape[0],) + shape)


def _filter_step(u, v0, v1, h, eta, slew):
    """u after one step h [s] of u̇ = clip(η (v − u), −r, r) [V/s] with v linear from v0 to v1 [V], exactly: the
    error e = v − u runs at the limit (ė = v̇ ∓ r, linear in time) while η|e| > r, else relaxes exponentially
    towards v̇/η; each phase change within the step is located in closed form (r = inf: the plain filter)."""
    slope = (v1 - v0) / h
    t = 0.0
    e = v0 - u
    if eta * abs(e) > slew:  # at the limit from the start of the step
        s = 1.0 if e > 0.0 else -1.0
        de = slope - s * slew  # ė at the limit
        if s * de >= 0.0:
            return u + s * slew * h  # |e| does not shrink: at the limit all step long
        t = (slew / eta - s * e) / (s * de)  # η |e(t)| = r
        if t >= h:
            return u + s * slew * h
        u += s * slew * t
    rest = h - t
    vt = v0 + slope * t
    u_next = v1 - slope / eta + (u - vt + slope / eta) * np.exp(-eta * rest)
    if abs(slope) > slew and eta * abs(v1 - u_next) > slew:  # a command ramp faster than r: the limit reached
        s = 1.0 if slope > 0.0 else -1.0
        t_in = -np.log((s * slew - slope) / (eta * (vt - u) - slope)) / eta
        return vt + slope * t_in - s * slew / eta + s * slew * (rest - t_in)
    return u_next


def _ros2_command_lanes(laws, A, n, x, xdot, v, h, y0, u0, out_ydot, out_u):
    """ROS2 over (lane, test) with a time-varying command filtered exactly: u̇ = −η (u − v), v linear per step,
    η = eta while the command is above u at the step's end (rising), else eta_fall, and u̇ within ±slew_rate
    (`_filter_step`, exact too).

    ``laws`` has shape (lanes, 12): alpha_a, alpha_b, c0a, c0b, c1a, c1b, k0, gamma, beta, eta, eta_fall, slew_rate.
    """
    g = 1.0 + 1.0 / np.sqrt(2.0)
    lanes = laws.shape[0]
    tests, steps = h.shape
    for lane in range(lanes):
        aa, ab, c0a, c0b, c1a, c1b, k0, gm, bt, eta_rise, eta_fall, slew = (
            laws[lane, 0],
            laws[lane, 1],
            laws[lane, 2],
            laws[lane, 3],
            laws[lane, 4],
            laws[lane, 5],
            laws[lane, 6],
            laws[lane, 7],
            laws[lane, 8],
            laws[lane, 9],
            laws[lane, 10],
            laws[lane, 11],
        )
        for j in range(tests):
            y = y0[j]
            z = 0.0
            u = u0[j]
            for k in range(steps):
                hk = h[j, k]
                gh = g * hk
                # the filter, exact for a command linear over the step
                eta = eta_rise if v[j, k + 1] >= u else eta_fall
                u_next = _filter_step(u, v[j, k], v[j, k + 1], hk, eta, slew)
                ydot, zdot, j11, j12, j21, j22 = hysteresis_jacobian(
                    aa + ab * u, c0a + c0b * u, c1a + c1b * u, k0, gm, bt, A, n, y, z, x[j, k], xdot[j, k]
                )
                out_ydot[lane, j, k] = ydot
                out_u[lane, j, k] = u
                w11, w12, w21, w22 = 1.0 - gh * j11, -gh * j12, -gh * j21, 1.0 - gh * j22
                inv_det = 1.0 / (w11 * w22 - w12 * w21)
                k1y = (w22 * ydot - w12 * zdot) * inv_det
                k1z = (w11 * zdot - w21 * ydot) * inv_det
                ydot2, zdot2, _, _, _, _ = hysteresis_jacobian(
                    aa + ab * u_next,
                    c0a + c0b * u_next,
                    c1a + c1b * u_next,
                    k0,
                    gm,
                    bt,
                    A,
                    n,
                    y + hk * k1y,
                    z + hk * k1z,
                    x[j, k + 1],
                    xdot[j, k + 1],
                )
                r2y, r2z = ydot2 - 2.0 * k1y, zdot2 - 2.0 * k1z
                k2y = (w22 * r2y - w12 * r2z) * inv_det
                k2z = (w11 * r2z - w21 * r2y) * inv_det
                y += hk * (1.5 * k1y + 0.5 * k2y)
                z += hk * (1.5 * k1z + 0.5 * k2z)
                u = u_next
            out_ydot[lane, j, steps] = hysteresis_jacobian(
                aa + ab * u, c0a + c0b * u, c1a + c1b * u, k0, gm, bt, A, n, y, z, x[j, steps], xdot[j, steps]
            )[0]
            out_u[lane, j, steps] = u


with kernel_cache(KERNEL_SOURCES):  # cached with the sources they inline, read through the corrupt-entry guard
    _filter_step = guard(njit(**KERNEL_OPTIONS)(_filter_step))
    _ros2_lanes = guard(njit(**KERNEL_OPTIONS, nogil=True)(_ros2_lanes))  # nogil: lanes on all cores (_over_lanes)
    _ros2_command_lanes = guard(njit(**KERNEL_OPTIONS, nogil=True)(_ros2_command_lanes))

LAW_ORDER = ("alpha_a", "alpha_b", "c0a", "c0b", "c1a", "c1b", "k0", "gamma", "beta", "eta", "eta_fall", "slew_rate")


def simulate_command(laws, A, n, x, xdot, v, h, u0=None):
    """Internal velocity ẏ and filtered command u on each test's grid, for many parameter sets at once.

    Parameters
    ----------
    laws : ndarray, shape (sets, 12)
        Per set: alpha_a [N/m], alpha_b [N/(m V)], c0a [N s/m], c0b [N s/(m V)], c1a [N s/m], c1b [N s/(m V)],
        k0 [N/m], gamma [1/m²], beta [1/m²], eta and eta_fall [1/s], slew_rate [V/s] (`LAW_ORDER`; a set of 10
        is Spencer's model: eta_fall = eta and no slew limit; a set of 11 has no slew limit).
    A, n : float
        Bouc–Wen shape parameter [-] and exponent [-].
    x, xdot, v : ndarray, shape (steps + 1, tests)
        Piston displacement [m], velocity [m/s] and command voltage [V] on each test's grid (the command
        linear between grid points).
    h : ndarray, shape (steps, tests)
        Time steps [s].
    u0 : ndarray, optional
        Initial filtered command per test [V]; default the command at the first grid point (settled).

    Returns
    -------
    ydot, u : ndarray, shape (steps + 1, sets, tests)
        ẏ [m/s] and u [V]; the force is (c1a + c1b u)·ẏ + k1·(x − x0).
    """
    laws = np.atleast_2d(np.asarray(laws, dtype=float))
    if laws.shape[1] == len(LAW_ORDER) - 2:  # Spencer's filter: it falls as it rises
        laws = np.column_stack([laws, laws[:, -1]])
    if laws.shape[1] == len(LAW_ORDER) - 1:  # no slew limit
        laws = np.column_stack([laws, np.full(laws.shape[0], np.inf)])
    laws = np.ascontiguousarray(laws)
    x = np.asarray(x, dtype=float)
    steps, tests = x.shape[0] - 1, x.shape[1]
    v = np.asarray(v, dtype=float)
    u_init = np.ascontiguousarray(v[0] if u0 is None else np.broadcast_to(u0, (tests,)), dtype=float)
    hh = np.ascontiguousarray(np.broadcast_to(np.asarray(h, dtype=float), (steps, tests)).T)
    out_y = np.empty((laws.shape[0], tests, steps + 1))
    out_u = np.empty_like(out_y)
    x_t, xdot_t = np.ascontiguousarray(x.T), np.ascontiguousarray(np.asarray(xdot, dtype=float).T)
    v_t, y_init = np.ascontiguousarray(v.T), np.ascontiguousarray(x[0])
    _over_lanes(
        lambda s: _ros2_command_lanes(
            laws[s], float(A), float(n), x_t, xdot_t, v_t, hh, y_init, u_init, out_y[s], out_u[s]
        ),
        laws.shape[0],
    )
    return np.moveaxis(out_y, 2, 0), np.moveaxis(out_u, 2, 0)
