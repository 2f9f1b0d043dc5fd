"""The lag of the motion channels behind the force and the command: a property of the measurement chain.

A displacement transducer's signal conditioning (an LVDT's demodulator and its low-pass filter) delays the motion
it reports, and a load-cell amplifier with another filter delays the force by another amount: a two-pole
Butterworth low-pass of cut-off f_c delays the content well below f_c by √2 / (2π f_c), 0.9 ms at 250 Hz. Driven
by motion recorded that much late, a damper model sees its force answer motion that has not happened yet, a
phase lead no MR damper has, and the fit can mimic it only by bending the hysteresis: on the NEES white-noise
records of Spencer's prototype damper (NEES-2012-1158) the fit drove k0 and β to zero and held out 3.1 % NRMSE,
against 2.4 % with the motion re-timed by 1.0 ms; the accelerometer on the same actuator leads the displacement's
second derivative by 0.8 ms, independently of any damper model.

The lag is identified from broadband tests (a periodic test at one frequency gives a phase the loop shape
absorbs), reported, and removed from the records before the damper is fitted (`retimed`): the parameters describe
the damper, and a model checked against the same records must be driven by the motion re-timed by the same lag,
x(t + lag), as mrdesign scores it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from .motion import estimate_motion
from .testdata import DamperRecord

MAX_LAG_S = 5e-3  # [s] the largest lag searched: ten times a 250 Hz conditioner's delay
FIRST_STEP_S = 1e-3  # [s] the search's first step either side of no lag
LAG_TOLERANCE_S = 0.1e-3  # [s] the search stops when its bracket is this narrow
MIN_GAIN = 0.01  # a lag is kept if it lowers the NRMSE by more than this fraction


def broadband(record: DamperRecord) -> bool:
    """True if a test's recorded motion is broadband (random displacement; `mrdesign.fit.motion.estimate_motion`
    says so), the tests that identify a channel lag."""
    if record.velocity_source.startswith(("broadband", "periodic")):  # the fit's motion estimate said it
        return record.velocity_source.startswith("broadband")
    x = record.x if record.x_measured is None else record.x_measured
    return record.t.size >= 64 and estimate_motion(record.t, x).method.startswith("broadband")


def retimed(record: DamperRecord, lag_s: float) -> DamperRecord:
    """The test with its motion channels moved ``lag_s`` [s] earlier: x(t) and ẋ(t) become the recorded
    x(t + lag) and ẋ(t + lag) (the cubic Hermite spline of the samples, as the fit's grid reads them); force and
    command keep their clock. Samples whose t + lag falls outside the record keep the edge value and no longer
    count (``valid`` False)."""
    if lag_s == 0.0:
        return record
    t = record.t
    shifted = np.clip(t + lag_s, t[0], t[-1])
    inside = (t + lag_s >= t[0]) & (t + lag_s <= t[-1])

    def moved(x, xdot):
        spline = CubicHermiteSpline(t, x, xdot)
        return spline(shifted), spline(shifted, 1)

    x, xdot = moved(record.x, record.xdot)
    measured = {}
    if record.x_measured is not None and record.xdot_measured is not None:
        measured["x_measured"], measured["xdot_measured"] = moved(record.x_measured, record.xdot_measured)
    valid = inside if record.valid is None else inside & record.valid
    return dataclasses.replace(record, x=x, xdot=xdot, valid=valid, **measured)


def _vertex(points) -> float | None:
    """The minimum of the parabola through three (lag, cost) points of increasing lag; None if it opens down (or
    fewer than three finite points are given)."""
    if len(points) < 3 or not all(np.isfinite(f) for _, f in points):
        return None
    (a, fa), (b, fb), (c, fc) = points
    curvature = ((fc - fb) / (c - b) - (fb - fa) / (b - a)) / (c - a)
    if curvature <= 0:
        return None
    slope = (fb - fa) / (b - a) - curvature * (a + b)  # cost = curvature lag^2 + slope lag + const
    return -0.5 * slope / curvature


def minimise_lag(
    cost, known=None, centre=0.0, step_s=FIRST_STEP_S, bound_s=MAX_LAG_S, tolerance_s=LAG_TOLERANCE_S, evaluations=5
):
    """The lag in [-bound_s, bound_s] [s] that minimises ``cost(lag)``, by parabolic steps.

    From ``centre`` and ``centre`` ± ``step_s`` (``known``: lag -> cost already taken), each step evaluates the minimum of the
    parabola through the best lag and its neighbours. While the best lag is the outermost one the step goes
    outward, by at least ``step_s`` and at most four, until the bound. The search stops when the best lag's
    neighbours are within 2 ``tolerance_s`` or after ``evaluations`` costs.

    Returns
    -------
    lag : float
        The best lag evaluated [s].
    profile : dict
        lag [s] -> cost of every evaluation.
    """
    profile: dict = dict(known or {})

    def at(lag):
        lag = float(np.clip(lag, -bound_s, bound_s))
        if lag not in profile:
            profile[lag] = float(cost(lag))

    for lag in (centre, centre - step_s, centre + step_s):
        at(lag)
    for _ in range(4 * evaluations):  # each pass adds a lag, unless it falls on one (then the next pass differs)
        if len(profile) >= evaluations:
            break
        lags = sorted(profile)
        i = min(range(len(lags)), key=lambda k: profile[lags[k]])
        best = lags[i]
        if i in (0, len(lags) - 1):  # no bracket yet: outward
            if abs(best) >= bound_s:
                break
            out = -1.0 if i == 0 else 1.0
            three = lags[:3] if i == 0 else lags[-3:]
            vertex = _vertex([(lag, profile[lag]) for lag in three])
            reach = out * (vertex - best) if vertex is not None else 2 * step_s
            at(best + out * float(np.clip(reach, step_s, 4 * step_s)))
            continue
        left, right = lags[i - 1], lags[i + 1]
        if right - left <= 2 * tolerance_s:
            break
        trial = _vertex([(left, profile[left]), (best, profile[best]), (right, profile[right])])
        if trial is None or not left < trial < right or min(abs(trial - lag) for lag in lags) < 0.5 * tolerance_s:
            trial = 0.5 * (best + (left if best - left > right - best else right))  # split the wider side
        at(trial)
    return min(profile, key=lambda lag: profile[lag]), profile
