"""Adaptive Runge–Kutta integration of the compiled model, one controller sample interval per call.

Two methods, both with PI step control (Hairer & Wanner II, §IV.2) and the step loop compiled together with the
right-hand side, so a call integrates one sample interval (tens of steps) with no Python overhead:

* `integrate_interval_imex` (default, ``method="ark5"``): the additive pair ARK5(4)8L[2]SA of Kennedy &
  Carpenter (2003), the dampers' Bouc–Wen z states implicit. Those states are stiff — the local eigenvalue −∂ż/∂z
  grows with the stroke rate to about 2.4·10⁴ 1/s at 1000 rpm — so an explicit method runs at its stability limit
  there (h ≈ 1.5·10⁻⁴ s). Taken implicitly (a scalar Newton iteration per damper and stage), the step is set by
  accuracy. The |·| terms of the hysteresis make ż kink where ẋ − ẏ or z change sign; the steps are ended there,
  at a kink predicted by extrapolating the sign functions (most steps then end on it without first crossing it).
* `integrate_interval` (``method="dopri5"``): the explicit Dormand–Prince 5(4) pair of earlier versions.

`integrate_span` splits an interval at the knots of the spin profile (the drive's acceleration jumps there).

References
----------
J.R. Dormand, P.J. Prince, "A family of embedded Runge-Kutta formulae", J. Comput. Appl. Math. 6 (1980) 19-26.
C.A. Kennedy, M.H. Carpenter, "Additive Runge-Kutta schemes for convection-diffusion-reaction equations",
Appl. Numer. Math. 44 (2003) 139-181.
E. Hairer, G. Wanner, Solving Ordinary Differential Equations II, Springer (1996), §IV.2 (PI step control).
"""

from __future__ import annotations

from collections import namedtuple
from typing import Any

import numba
import numpy as np
from numba import njit, types

from ..damper.boucwen import damper_zdot
from ..numba_cache import KERNEL_OPTIONS, compiled
from .layout import DAMPER_U, DAMPER_Y, DAMPER_Z, I_BEARING, I_DAMPER, SPIN_OMEGA, damper_start, normalise_quaternions
from .model import damper_motion, project_constraints, rhs, sensor_signals, spin_state

# Dormand-Prince 5(4) tableau
C2, C3, C4, C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
B1, B3, B4, B5, B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
E1, E3, E4, E5, E6, E7 = 71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40

STATUS_OK, STATUS_MAX_STEPS, STATUS_STEP_TOO_SMALL, STATUS_NOT_FINITE, STATUS_BAD_COMMAND = 0, 1, 2, 3, 4

Solver = namedtuple("Solver", ("atol", "rtol", "n_bodies", "max_steps", "implicit", "projection_iterations"))
"""Integration settings: absolute tolerance per state (array), relative tolerance, number of bodies, largest number
of steps per interval, ``implicit`` (the ARK5 pair with the dampers' z implicit, else explicit Dormand–Prince) and the
position iterations of the composite bearing's constraint projection."""

Samples = namedtuple("Samples", ("first", "stop", "dt", "n_sub"))
"""Output samples ``first`` … ``stop``−1 at t = k·dt [s], each interval integrated (or controlled) in ``n_sub``
parts."""

Recording = namedtuple("Recording", ("states", "aux", "volts", "stats", "errv"))
"""Where a run records: states, auxiliary outputs and commands [V] per output sample; the step counters (accepted,
rejected, right-hand sides, repeated for a kink; int64) and the last step's error ratios per state."""

Control = namedtuple("Control", ("parameters", "memory", "v_min", "v_max"))
"""A compiled control law's parameters (from ``[v_min, v_max, dt, ...]`` of the law) and memory, and the machine's
command range [V] its clipped commands must lie in."""


@njit(**KERNEL_OPTIONS)
def integrate_interval(t0, t1, y, h, par, volts, ws, solver, k1, stats, errv):
    """Integrate ``y`` in place from ``t0`` to ``t1`` [s] at constant damper commands ``volts`` [V].

    Parameters
    ----------
    y : ndarray
        State at t0, overwritten by the state at t1.
    h : float
        Initial step [s] (the last accepted step of the previous interval).
    solver : Solver
        Tolerances, number of bodies and the largest number of steps.
    k1 : ndarray
        Work array of the state size.
    stats : ndarray (4,) int64
        Incremented: accepted steps, rejected steps, right-hand-side evaluations (and, ARK, steps repeated to end on
        a kink that was not predicted).
    errv : ndarray
        Output: per state, the last step's local error estimate over its tolerance [-] (for the diagnosis of a
        failure).

    Returns
    -------
    status : int
        0 on success, else one of the STATUS_* codes (the caller raises).
    h : float
        Proposed next step [s].
    """
    n = y.shape[0]
    atol, rtol, max_steps = solver.atol, solver.rtol, solver.max_steps
    aux = np.zeros(1)
    k2, k3, k4, k5, k6, k7 = (np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n))
    yt = np.empty(n)
    ynew = np.empty(n)
    t = t0
    t_end = t1 - 1e-12 * max(1.0, abs(t1))  # rates at the interval's end are its left limits (see integrate_span)
    rhs(t, y, k1, par, volts, ws, aux, False)
    stats[2] += 1
    err_prev = 1e-4
    steps = 0
    while t < t1:
        if steps >= max_steps:
            return STATUS_MAX_STEPS, h
        last = False
        h_free = h
        if t + h >= t1 - 1e-14 * max(1.0, abs(t1)):
            h = t1 - t
            last = True
        for i in range(n):
            yt[i] = y[i] + h * A21 * k1[i]
        rhs(t + C2 * h, yt, k2, par, volts, ws, aux, False)
        for i in range(n):
            yt[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i])
        rhs(t + C3 * h, yt, k3, par, volts, ws, aux, False)
        for i in range(n):
            yt[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i])
        rhs(t + C4 * h, yt, k4, par, volts, ws, aux, False)
        for i in range(n):
            yt[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i])
        rhs(min(t + C5 * h, t_end), yt, k5, par, volts, ws, aux, False)
        for i in range(n):
            yt[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i])
        rhs(min(t + h, t_end), yt, k6, par, volts, ws, aux, False)
        for i in range(n):
            ynew[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i])
        rhs(min(t + h, t_end), ynew, k7, par, volts, ws, aux, False)
        stats[2] += 6
        err = 0.0
        for i in range(n):
            e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i])
            errv[i] = e / (atol[i] + rtol * max(abs(y[i]), abs(ynew[i])))
            err += errv[i] ** 2
        err = np.sqrt(err / n)
        if not np.isfinite(err):
            if h < 1e-12:
                return STATUS_NOT_FINITE, h
            h *= 0.1
            stats[1] += 1
            continue
        if err <= 1.0:
            t = t1 if last else t + h
            for i in range(n):
                y[i] = ynew[i]
                k1[i] = k7[i]
            normalise_quaternions(y, solver.n_bodies)
            stats[0] += 1
            steps += 1
            # PI controller (Gustafsson): exponents 0.7/5 and 0.4/5
            fac = 0.9 * max(err, 1e-10) ** (-0.14) * err_prev**0.08
            fac = min(4.0, max(0.2, fac))
            err_prev = max(err, 1e-4)
            h = h_free if last and fac >= 1.0 else h * fac
        else:
            stats[1] += 1
            h *= max(0.2, 0.9 * err ** (-0.2))
            if h < 1e-12:
                return STATUS_STEP_TOO_SMALL, h
    return STATUS_OK, h


# Kennedy & Carpenter (2003) ARK5(4)8L[2]SA: explicit (ERK) and L-stable, stiffly accurate ESDIRK tableaux sharing
# c, b and the embedded b̂ (Appl. Numer. Math. 44, 139-181, Table C; the coefficients as published there). Order
# conditions of both tableaux to order 5 (b) and 4 (b̂) hold to round-off (checked in tests/test_machine_integrator.py).
_G = 41.0 / 200.0
ARK_C = np.array(
    [
        0.0,
        41.0 / 100.0,
        2935347310677.0 / 11292855782101.0,
        1426016391358.0 / 7196633302097.0,
        92.0 / 100.0,
        24.0 / 100.0,
        3.0 / 5.0,
        1.0,
    ]
)
ARK_AE = np.zeros((8, 8))
ARK_AI = np.zeros((8, 8))
ARK_AE[1, 0] = 41.0 / 100.0
ARK_AE[2, :2] = (367902744464.0 / 2072280473677.0, 677623207551.0 / 8224143866563.0)
ARK_AE[3, :3] = (1268023523408.0 / 10340822734521.0, 0.0, 1029933939417.0 / 13636558850479.0)
ARK_AE[4, :4] = (
    14463281900351.0 / 6315353703477.0,
    0.0,
    66114435211212.0 / 5879490589093.0,
    -54053170152839.0 / 4284798021562.0,
)
ARK_AE[5, :5] = (
    14090043504691.0 / 34967701212078.0,
    0.0,
    15191511035443.0 / 11219624916014.0,
    -18461159152457.0 / 12425892160975.0,
    -281667163811.0 / 9011619295870.0,
)
ARK_AE[6, :6] = (
    19230459214898.0 / 13134317526959.0,
    0.0,
    21275331358303.0 / 2942455364971.0,
    -38145345988419.0 / 4862620318723.0,
    -1.0 / 8.0,
    -1.0 / 8.0,
)
ARK_AE[7, :7] = (
    -19977161125411.0 / 11928030595625.0,
    0.0,
    -40795976796054.0 / 6384907823539.0,
    177454434618887.0 / 12078138498510.0,
    782672205425.0 / 8267701900261.0,
    -69563011059811.0 / 9646580694205.0,
    7356628210526.0 / 4942186776405.0,
)
ARK_B = np.array(
    [
        -872700587467.0 / 9133579230613.0,
        0.0,
        0.0,
        22348218063261.0 / 9555858737531.0,
        -1143369518992.0 / 8141816002931.0,
        -39379526789629.0 / 19018526304540.0,
        32727382324388.0 / 42900044865799.0,
        _G,
    ]
)
ARK_BHAT = np.array(
    [
        -975461918565.0 / 9796059967033.0,
        0.0,
        0.0,
        78070527104295.0 / 32432590147079.0,
        -548382580838.0 / 3424219808633.0,
        -33438840321285.0 / 15594753105479.0,
        3629800801594.0 / 4656183773603.0,
        4035322873751.0 / 18575991585200.0,
    ]
)
ARK_AI[1, :2] = (_G, _G)
ARK_AI[2, :3] = (41.0 / 400.0, -567603406766.0 / 11931857230679.0, _G)
ARK_AI[3, :4] = (683785636431.0 / 9252920307686.0, 0.0, -110385047103.0 / 1367015193373.0, _G)
ARK_AI[4, :5] = (
    3016520224154.0 / 10081342136671.0,
    0.0,
    30586259806659.0 / 12414158314087.0,
    -22760509404356.0 / 11113319521817.0,
    _G,
)
ARK_AI[5, :6] = (
    218866479029.0 / 1489978393911.0,
    0.0,
    638256894668.0 / 5436446318841.0,
    -1179710474555.0 / 5321154724896.0,
    -60928119172.0 / 8023461067671.0,
    _G,
)
ARK_AI[6, :7] = (
    1020004230633.0 / 5715676835656.0,
    0.0,
    25762820946817.0 / 25263940353407.0,
    -2161375909145.0 / 9755907335909.0,
    -211217309593.0 / 5846859502534.0,
    -4269925059573.0 / 7827059040749.0,
    _G,
)
ARK_AI[7, :] = ARK_B
ARK_STAGES = 8
NEWTON_MAX = 25


@njit(**KERNEL_OPTIONS, inline="always")
def _solve_hysteresis(Yi, base, hg, dampers, bw, xs, xds, nb, nd, atol, switching):
    """Solve the implicit stage equations z = base + hγ ż(z) of the dampers' Bouc–Wen z states in place.

    Newton's method on each damper's scalar equation (ż depends on its own z only, at the stage's explicit body
    and damper states). Also fills ``switching`` with the stage's switching functions (as
    `_switching_functions`; ẋ − ẏ from the last iterate, off by α/(c0 + c1) times the last Newton update, far
    below the 1e-4·atol the iteration ends at). Returns False if an iteration fails to converge.
    """
    damper_motion(Yi, dampers, xs, xds)
    for i in range(nd):
        j = damper_start(nb, i)
        z = Yi[j + DAMPER_Z]
        tol = 1e-4 * atol[j + DAMPER_Z]  # Newton converges quadratically: the error left is far smaller
        ok = False
        for _ in range(NEWTON_MAX):
            zd, dzd, rel = damper_zdot(bw, Yi[j + DAMPER_Y], z, Yi[j + DAMPER_U], xs[i], xds[i])
            g = z - base[i] - hg * zd
            dg = 1.0 - hg * dzd
            if not dg > 0.0:
                return False
            dz = -g / dg
            z += dz
            if abs(dz) <= tol:
                ok = True
                break
        if not ok:
            return False
        Yi[j + DAMPER_Z] = z
        switching[2 * i] = rel
        switching[2 * i + 1] = z
    return True


EVENT_TIME = 2e-7  # s: a kink of the hysteresis is located to this (its error then is far below the tolerance)


ARK_ORDER = np.argsort(ARK_C, kind="stable")  # stages by their abscissa (0, 0.198, 0.24, 0.26, 0.41, 0.6, 0.92, 1)


@njit(**KERNEL_OPTIONS, inline="always")
def _switching_functions(Y, dampers, bw, xs, xds, nb, nd, out):
    """Per damper: the relative velocity ẋ − ẏ and z, whose sign changes are kinks of ż (Bouc–Wen's |·| terms)."""
    damper_motion(Y, dampers, xs, xds)
    for i in range(nd):
        j = damper_start(nb, i)
        out[2 * i] = damper_zdot(bw, Y[j + DAMPER_Y], Y[j + DAMPER_Z], Y[j + DAMPER_U], xs[i], xds[i])[2]
        out[2 * i + 1] = Y[j + DAMPER_Z]


PREDICTION_DT = 1e-7  # s: the step along the state's rate over which the switching functions' rates are taken


@njit(**KERNEL_OPTIONS, inline="always")
def _switching_rates(y, dy, y_ahead, dampers, bw, xs, xds, nb, nd, g, scratch, rates):
    """Rates of the switching functions ``g`` (at ``y``, whose rate is ``dy``): a forward difference over
    PREDICTION_DT along ``dy`` (accurate to about 1e-5 of the rate, ample for a prediction that is checked)."""
    for i in range(y.shape[0]):
        y_ahead[i] = y[i] + PREDICTION_DT * dy[i]
    _switching_functions(y_ahead, dampers, bw, xs, xds, nb, nd, scratch)
    for m in range(2 * nd):
        rates[m] = (scratch[m] - g[m]) / PREDICTION_DT


PREDICTION_SAMPLES = 8  # a predicted step is searched for a sign change at this many points, then bisected


@njit(**KERNEL_OPTIONS, inline="always")
def _cubic(x, c0, c1, c2, c3):
    return c0 + x * (c1 + x * (c2 + x * c3))


@njit(**KERNEL_OPTIONS)
def predicted_crossing(g_prev, s_prev, g_now, s_now, h_last, h):
    """First time τ in (EVENT_TIME, h] [s] at which the cubic Hermite extrapolant of one switching function changes
    sign, or −1.

    The cubic matches the function's values ``g_prev``, ``g_now`` and rates ``s_prev``, ``s_now`` [1/s times its
    unit] at the last step's start (τ = −``h_last``) and end (τ = 0). A step aimed at the predicted kink ends on it
    without first taking the step across it (which is then thrown away); a poor prediction costs no more than that.
    """
    a = (g_prev - g_now + s_now * h_last) / (h_last * h_last)
    b = (s_prev - s_now) / h_last
    c2 = 3.0 * a + b
    c3 = (b + 2.0 * a) / h_last
    if abs(g_now) > h * (abs(s_now) + h * (abs(c2) + h * abs(c3))):
        return -1.0  # |p| cannot fall to zero within h (the usual case: no search)
    lo = EVENT_TIME
    p_lo = _cubic(lo, g_now, s_now, c2, c3)
    for k in range(1, PREDICTION_SAMPLES + 1):
        hi = h * k / PREDICTION_SAMPLES
        if hi <= lo:
            continue
        p_hi = _cubic(hi, g_now, s_now, c2, c3)
        if p_lo * p_hi < 0.0:
            for _ in range(40):  # bisection to far below EVENT_TIME
                if hi - lo <= 0.05 * EVENT_TIME:
                    break
                mid = 0.5 * (lo + hi)
                p_mid = _cubic(mid, g_now, s_now, c2, c3)
                if p_lo * p_mid <= 0.0:
                    hi = mid
                else:
                    lo, p_lo = mid, p_mid
            return 0.5 * (lo + hi)
        lo, p_lo = hi, p_hi
    return -1.0


@njit(**KERNEL_OPTIONS)
def integrate_interval_imex(t0, t1, y, h, par, volts, ws, solver, k1, stats, errv):
    """Integrate ``y`` in place from ``t0`` to ``t1`` [s]: additive Runge–Kutta, the dampers' z states implicit.

    Same arguments, returns and step control as `integrate_interval`. The right-hand side is split into the
    stiff part — the Bouc–Wen hysteretic rates ż of the dampers, whose local eigenvalue −∂ż/∂z reaches 2·10⁴ 1/s at
    top speed — taken by the L-stable ESDIRK tableau, and everything else taken by the explicit tableau of the same
    pair (Kennedy & Carpenter 2003, ARK5(4)8L[2]SA). The implicit stage equations are scalar per damper (Newton on
    z with the analytic ∂ż/∂z), so a stage costs one right-hand side as in an explicit method; the step is then
    set by accuracy, not by the stiff z equation. With linear dampers the split is empty and the pair is explicit.

    References
    ----------
    C.A. Kennedy, M.H. Carpenter, "Additive Runge-Kutta schemes for convection-diffusion-reaction equations",
    Appl. Numer. Math. 44 (2003) 139-181.
    """
    n = y.shape[0]
    atol, rtol, max_steps, nb = solver.atol, solver.rtol, solver.max_steps, solver.n_bodies
    aux = np.zeros(1)
    K = np.empty((ARK_STAGES, n))
    Yi = np.empty(n)
    ynew = np.empty(n)
    est = np.empty(n)
    dampers, bw = par.dampers, par.boucwen
    nd = dampers.shape[0]
    implicit = par.scalars[I_DAMPER] > 0.5 and nd > 0
    base = np.empty(max(nd, 1))
    xs = np.empty(max(nd, 1))
    xds = np.empty(max(nd, 1))
    g0 = np.empty(max(2 * nd, 1))
    g1 = np.empty(max(2 * nd, 1))
    G = np.empty((ARK_STAGES, max(2 * nd, 1)))  # switching functions at the stages
    s0 = np.empty(max(2 * nd, 1))  # their rates at the step's start
    g_last = np.empty(max(2 * nd, 1))  # values and rates at the last step's start (for the kink prediction)
    s_last = np.empty(max(2 * nd, 1))
    y_ahead = np.empty(n)
    h_last = 0.0
    have_pair = False  # g_last, s_last, g0 and s0 hold the ends of the last accepted step, of size h_last
    aiming = False  # the step was shortened to end on a kink
    h_free = h
    have_g0 = False  # g0 and s0 hold the switching functions and their rates at the step's start
    t = t0
    t_end = t1 - 1e-12 * max(1.0, abs(t1))  # rates at the interval's end are its left limits (see integrate_span)
    for i in range(n):
        Yi[i] = y[i]
    rhs(t, y, k1, par, volts, ws, aux, False)
    stats[2] += 1
    err_prev = 1e-4
    steps = 0
    while t < t1:
        if steps >= max_steps:
            return STATUS_MAX_STEPS, h
        last = False
        if not aiming:
            h_free = h
            if have_pair:  # a kink predicted inside the coming step (from the last step's ends): end the step on it
                tau = -1.0
                for m in range(2 * nd):
                    tm = predicted_crossing(g_last[m], s_last[m], g0[m], s0[m], h_last, h)
                    if tm > 0.0 and (tau < 0.0 or tm < tau):
                        tau = tm
                if tau > 0.0 and tau + EVENT_TIME < h:
                    h = tau + 0.5 * EVENT_TIME
                    aiming = True
        if t + h >= t1 - 1e-14 * max(1.0, abs(t1)):
            h = t1 - t
            last = True
        for i in range(n):
            K[0, i] = k1[i]
        if implicit and not have_g0:
            _switching_functions(y, dampers, bw, xs, xds, nb, nd, g0)
            _switching_rates(y, k1, y_ahead, dampers, bw, xs, xds, nb, nd, g0, g1, s0)
            have_g0 = True
        solved = True
        for s in range(1, ARK_STAGES):
            for i in range(n):
                Yi[i] = y[i]
            for j in range(s):
                a = h * ARK_AE[s, j]
                if a != 0.0:
                    for i in range(n):
                        Yi[i] += a * K[j, i]
            if implicit:
                for m in range(nd):
                    jz = damper_start(nb, m) + DAMPER_Z
                    acc = 0.0
                    for j in range(s):
                        acc += ARK_AI[s, j] * K[j, jz]
                    base[m] = y[jz] + h * acc
                    Yi[jz] = base[m] + h * _G * K[s - 1, jz]  # Newton's start: the last stage's rate
                if not _solve_hysteresis(Yi, base, h * _G, dampers, bw, xs, xds, nb, nd, atol, G[s]):
                    solved = False
                    break
            rhs(min(t + ARK_C[s] * h, t_end), Yi, K[s], par, volts, ws, aux, False)
            stats[2] += 1
            if implicit:  # the stage's implicit rate as the stage equation defines it (consistent to round-off)
                for m in range(nd):
                    jz = damper_start(nb, m) + DAMPER_Z
                    K[s, jz] = (Yi[jz] - base[m]) / (h * _G)
        if not solved:  # the stage moved the state so far that the hysteresis has no solution: report that move
            for i in range(n):
                errv[i] = (Yi[i] - y[i]) / (atol[i] + rtol * abs(y[i]))
            stats[1] += 1
            h *= 0.25
            if h < 1e-12:
                return STATUS_STEP_TOO_SMALL, h
            continue
        for i in range(n):
            ynew[i] = y[i]
            est[i] = 0.0
        for j in range(ARK_STAGES):
            a = h * ARK_B[j]
            d = h * (ARK_B[j] - ARK_BHAT[j])
            if a != 0.0 or d != 0.0:
                for i in range(n):
                    ynew[i] += a * K[j, i]
                    est[i] += d * K[j, i]
        err = 0.0
        for i in range(n):
            errv[i] = est[i] / (atol[i] + rtol * max(abs(y[i]), abs(ynew[i])))
            err += errv[i] ** 2
        err = np.sqrt(err / n)
        if not np.isfinite(err):
            if h < 1e-12:
                return STATUS_NOT_FINITE, h
            h *= 0.1
            stats[1] += 1
            continue
        if implicit and h > EVENT_TIME:
            # a switching function changing sign inside the step: end the step on its first crossing instead. The
            # crossing is bracketed by the stage values in the order of their abscissae (which also finds a pair
            # of crossings that leaves the end sign unchanged), located by linear interpolation, and the step is
            # repeated until the crossing lies within EVENT_TIME of the step's end.
            _switching_functions(ynew, dampers, bw, xs, xds, nb, nd, g1)
            theta = 2.0
            for m in range(2 * nd):
                c_prev, g_prev = 0.0, g0[m]
                for q in range(1, ARK_STAGES + 1):
                    if q < ARK_STAGES:
                        c_q, g_q = ARK_C[ARK_ORDER[q]], G[ARK_ORDER[q], m]
                    else:
                        c_q, g_q = 1.0, g1[m]
                    if g_prev * g_q < 0.0:
                        th = c_prev + (c_q - c_prev) * g_prev / (g_prev - g_q)
                        if th * h > EVENT_TIME:
                            theta = min(theta, th)
                            break
                    if g_q != 0.0:
                        c_prev, g_prev = c_q, g_q
            if theta < 1.0 and (1.0 - theta) * h > EVENT_TIME:
                h = theta * h + 0.5 * EVENT_TIME
                aiming = True
                stats[3] += 1
                continue
        if err <= 1.0:
            t = t1 if last else t + h
            for i in range(n):
                y[i] = ynew[i]
            have_pair = False
            if implicit and h > EVENT_TIME:
                for m in range(2 * nd):
                    g_last[m], s_last[m] = g0[m], s0[m]
                    g0[m] = g1[m]
                h_last = h
            else:
                have_g0 = False
            normalise_quaternions(y, solver.n_bodies)
            if not last:  # the next step's first stage (the caller re-evaluates at an interval's start)
                rhs(min(t, t_end), y, k1, par, volts, ws, aux, False)
                stats[2] += 1
                if have_g0:
                    _switching_rates(y, k1, y_ahead, dampers, bw, xs, xds, nb, nd, g0, g1, s0)
                    have_pair = True
            stats[0] += 1
            steps += 1
            fac = 0.9 * max(err, 1e-10) ** (-0.14) * err_prev**0.08
            fac = min(4.0, max(0.2, fac))
            err_prev = max(err, 1e-4)
            if aiming:  # a step cut short to end on a kink: resume the size the controller had chosen
                h = h_free
            elif last:
                h = h_free if fac >= 1.0 else h * fac
            else:
                h = h * fac
            aiming = False
        else:
            stats[1] += 1
            h *= max(0.2, 0.9 * err ** (-0.2))
            aiming = False
            if h < 1e-12:
                return STATUS_STEP_TOO_SMALL, h
    return STATUS_OK, h


@njit(**KERNEL_OPTIONS)
def integrate_span(t0, t1, y, h, par, volts, ws, solver, k1, stats, errv):
    """Integrate from ``t0`` to ``t1`` [s] with the solver's method, split at the knots of the spin profile.

    The drive's acceleration jumps at a knot; a step across one would see the jump inside its stages and lose its
    order (the error control then shrinks the step onto it at the cost of rejected steps). Splitting there makes the
    forcing smooth within every step: each part evaluates its end-point rates as left limits, and the next part starts
    with the right limit. Returns (status, proposed step).
    """
    spin = par.spin
    status = STATUS_OK
    a = t0
    while True:
        b = t1
        for k in range(spin.shape[0]):
            knot = spin[k, 0]
            if a + 1e-12 * max(1.0, abs(a)) < knot < b - 1e-12 * max(1.0, abs(b)):
                b = knot
                break
        if solver.implicit:
            status, h = integrate_interval_imex(a, b, y, h, par, volts, ws, solver, k1, stats, errv)
        else:
            status, h = integrate_interval(a, b, y, h, par, volts, ws, solver, k1, stats, errv)
        if status != STATUS_OK or b >= t1:
            return status, h
        a = b


@njit(**KERNEL_OPTIONS)
def integrate_samples(samples, y, h, par, volts, ws, solver, rec):
    """Advance ``y`` over the output samples at constant commands, recording each sample's state, aux and command.

    Sample k is at t = k·dt [s]; its state, auxiliary outputs and command go to ``rec.states[k]``, ``rec.aux[k]`` and
    ``rec.volts[k]`` before the step to sample k + 1. Compiled as one loop, so a run without a controller has no
    per-sample interpreter cost. Each sample interval is integrated in ``samples.n_sub`` parts, as a controller
    sampled ``n_sub`` times per output sample would split it (so a constant controller's run is reproduced bit for
    bit). With the composite bearing the constraints are projected after every part. Returns (status, index of the
    failed sample or −1, proposed step, largest constraint violation [m]).
    """
    n = y.shape[0]
    k1 = np.empty(n)
    dy = np.empty(n)
    worst = 0.0
    dt, n_sub = samples.dt, samples.n_sub
    for k in range(samples.first, samples.stop):
        t = k * dt
        worst = _record_sample(t, k, y, dy, par, volts, ws, rec, worst)
        for j in range(n_sub):
            status, h, worst = _advance(
                t + j * dt / n_sub, t + (j + 1) * dt / n_sub, y, h, par, volts, ws, solver, k1, rec, worst
            )
            if status != STATUS_OK:
                return status, k, h, worst
    return STATUS_OK, -1, h, worst


@njit(**KERNEL_OPTIONS)
def _record_sample(t, k, y, dy, par, volts, ws, rec, worst):
    """Store the state, the auxiliary outputs and the command of output sample ``k`` at time ``t`` [s]; returns the
    largest constraint violation [m] so far."""
    aux = rec.aux
    rhs(t, y, dy, par, volts, ws, aux[k], True)
    for i in range(y.shape[0]):
        rec.states[k, i] = y[i]
    for i in range(volts.shape[0]):
        rec.volts[k, i] = volts[i]
    return max(worst, aux[k, aux.shape[1] - 1])


@njit(**KERNEL_OPTIONS)
def _advance(ts, te, y, h, par, volts, ws, solver, k1, rec, worst):
    """Integrate from ``ts`` to ``te`` [s] (`integrate_span`), then project a composite bearing's state onto
    its constraints; returns (status, proposed step, largest constraint violation [m] so far)."""
    status, h = integrate_span(ts, te, y, h, par, volts, ws, solver, k1, rec.stats, rec.errv)
    if status == STATUS_OK and par.scalars[I_BEARING] > 0.5:
        worst = max(worst, project_constraints(te, y, par, ws, solver.projection_iterations))
    return status, h, worst


SIGNAL_ROWS = (
    "stroke_m",
    "stroke_velocity_m_s",
    "tub_displacement_y_m",
    "tub_velocity_y_m_s",
    "case_accel_m_s2",
    "damper_force_N",
)
"""Rows of the signal array a compiled control law reads (one column per damper; see `.model.sensor_signals`)."""

LAW_SIGNATURE = types.void(
    types.float64[::1], types.float64[::1], types.float64, types.float64, types.float64[:, ::1], types.float64[::1]
)
"""A compiled sampled control law ``law(par, memory, t, rpm, signals, out)``: its parameters, beginning with the
command range and sample period ``[v_min, v_max, dt, ...]`` ([V], [V], [s]); its memory (updated in place); time
[s]; drum speed [rpm]; the `SIGNAL_ROWS` × dampers array (SI, the law may overwrite it); and ``out``, the raw
command per damper [V] before the clip to [v_min, v_max]."""


def _closed_loop(law, samples, y, h, par, volts, ws, solver, rec, control, sensing):
    """`integrate_samples` with the compiled control ``law`` sampled ``samples.n_sub`` times per output sample.

    At each control sample the law reads the machine's signals (`.model.sensor_signals` with ``sensing``, a
    `.layout.Sensing`); its command, clipped to the law's range [parameters[0], parameters[1]] of
    ``control`` (a `Control`), is held until the next sample; ``rec.volts[k]`` records the command of the first
    sample of output interval k. A command outside the machine's range [control.v_min, control.v_max] [V] (a law
    that does not clip, or NaN) stops the loop with STATUS_BAD_COMMAND, the command left in ``volts``. Returns
    (status, index of the failed sample or −1, proposed step, largest constraint violation [m]).
    """
    n = y.shape[0]
    nd = volts.shape[0]
    k1 = np.empty(n)
    dy = np.empty(n)
    aux_s = np.empty(rec.aux.shape[1])
    signals = np.empty((len(SIGNAL_ROWS), nd))
    disp = np.empty((nd, 3))
    vel = np.empty((nd, 3))
    raw = np.empty(nd)
    rpm_per_rad_s = 30.0 / np.pi
    worst = 0.0
    law_par, memory = control.parameters, control.memory
    lo, hi = law_par[0], law_par[1]
    cmd_lo, cmd_hi = control.v_min, control.v_max
    dt, n_sub = samples.dt, samples.n_sub
    for k in range(samples.first, samples.stop):
        t = k * dt
        worst = _record_sample(t, k, y, dy, par, volts, ws, rec, worst)
        for j in range(n_sub):
            ts = t + j * dt / n_sub
            sensor_signals(ts, y, dy, volts, par, ws, aux_s, sensing, disp, vel, signals)
            law(law_par, memory, ts, spin_state(par.spin, ts)[SPIN_OMEGA] * rpm_per_rad_s, signals, raw)
            for i in range(nd):
                v = raw[i]
                v = lo if v < lo else hi if v > hi else v  # NaN stays NaN and fails the range check below
                if not cmd_lo - 1e-12 <= v <= cmd_hi + 1e-12:
                    volts[i] = v
                    return STATUS_BAD_COMMAND, k, h, worst
                volts[i] = min(max(v, cmd_lo), cmd_hi)
            if j == 0:
                for i in range(nd):
                    rec.volts[k, i] = volts[i]
            status, h, worst = _advance(ts, t + (j + 1) * dt / n_sub, y, h, par, volts, ws, solver, k1, rec, worst)
            if status != STATUS_OK:
                return status, k, h, worst
    return STATUS_OK, -1, h, worst


_CLOSED_LOOPS: dict[tuple, Any] = {}  # the compiled closed loop by its signature


def integrate_closed_loop(law, samples, y, h, par, volts, ws, solver, rec, control, sensing):
    """Run `_closed_loop` (same arguments), compiled for the argument types at the first call.

    The law is a first-class function of `LAW_SIGNATURE`, so one compiled (and disk-cached) loop serves every
    law: the loop is compiled for an explicit signature, as numba types a law passed as an argument by its own
    identity otherwise (a new compilation, not cached, per law).
    """
    rest = (samples, y, h, par, volts, ws, solver, rec, control, sensing)
    sig = (types.FunctionType(LAW_SIGNATURE),) + tuple(numba.typeof(a) for a in rest)
    loop = _CLOSED_LOOPS.get(sig)
    if loop is None:
        from . import KERNEL_SOURCES  # it inlines the model: cached with the other kernels (see the package)

        loop = _CLOSED_LOOPS[sig] = compiled(_closed_loop, sig, KERNEL_SOURCES)
    return loop(law, *rest)
