"""Adaptive explicit Runge–Kutta integration of the compiled model (Dormand–Prince 5(4), PI step control).

The whole step loop is compiled together with the right-hand side, so a call integrates one controller sample
interval (typically 1 ms, tens of steps) with no Python overhead. The Bouc–Wen states are stiff (local eigenvalues
up to about 2·10⁴ s⁻¹ at top speed) but not enough to pay for an implicit method: the explicit pair simply runs at
its stability limit there (step ≈ 1.5·10⁻⁴ s), which the error controller finds by itself, and accurately resolves
the 16.7 Hz unbalance and the 40-110 Hz contact and bearing modes everywhere else.

References
----------
J.R. Dormand, P.J. Prince, "A family of embedded Runge-Kutta formulae", J. Comput. Appl. Math. 6 (1980) 19-26.
E. Hairer, G. Wanner, Solving Ordinary Differential Equations II, Springer (1996), §IV.2 (PI step control).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .model import rhs

# Dormand-Prince 5(4) tableau
C2, C3, C4, C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
B1, B3, B4, B5, B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
E1, E3, E4, E5, E6, E7 = 71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40

STATUS_OK, STATUS_MAX_STEPS, STATUS_STEP_TOO_SMALL, STATUS_NOT_FINITE = 0, 1, 2, 3


@njit(cache=True)
def integrate_interval(t0, t1, y, h, par, volts, ws, atol, rtol, n_bodies, max_steps, k1, stats):
    """Integrate ``y`` in place from ``t0`` to ``t1`` [s] at constant damper commands ``volts`` [V].

    Parameters
    ----------
    y : ndarray
        State at t0, overwritten by the state at t1.
    h : float
        Initial step [s] (the last accepted step of the previous interval).
    atol : ndarray
        Absolute tolerance per state; ``rtol`` relative tolerance.
    k1 : ndarray
        Work array of the state size.
    stats : ndarray (4,) int64
        Incremented: accepted steps, rejected steps, right-hand-side evaluations.

    Returns
    -------
    status : int
        0 on success, else one of the STATUS_* codes (the caller raises).
    h : float
        Proposed next step [s].
    """
    n = y.shape[0]
    aux = np.zeros(1)
    k2, k3, k4, k5, k6, k7 = (np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n))
    yt = np.empty(n)
    ynew = np.empty(n)
    t = t0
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
        rhs(t + C5 * h, yt, k5, par, volts, ws, aux, False)
        for i in range(n):
            yt[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i])
        rhs(t + h, yt, k6, par, volts, ws, aux, False)
        for i in range(n):
            ynew[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i])
        rhs(t + h, ynew, k7, par, volts, ws, aux, False)
        stats[2] += 6
        err = 0.0
        for i in range(n):
            e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i])
            sc = atol[i] + rtol * max(abs(y[i]), abs(ynew[i]))
            err += (e / sc) ** 2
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
            for b in range(n_bodies):  # keep the quaternions unit (drift is of the order of the local error)
                o = 13 * b + 3
                s = np.sqrt(y[o] ** 2 + y[o + 1] ** 2 + y[o + 2] ** 2 + y[o + 3] ** 2)
                for i in range(4):
                    y[o + i] /= s
            stats[0] += 1
            steps += 1
            # PI controller (Gustafsson): exponents 0.7/5 and 0.4/5
            fac = 0.9 * max(err, 1e-10) ** (-0.14) * err_prev ** 0.08
            fac = min(4.0, max(0.2, fac))
            err_prev = max(err, 1e-4)
            h = h_free if last and fac >= 1.0 else h * fac
        else:
            stats[1] += 1
            h *= max(0.2, 0.9 * err ** (-0.2))
            if h < 1e-12:
                return STATUS_STEP_TOO_SMALL, h
    return STATUS_OK, h
