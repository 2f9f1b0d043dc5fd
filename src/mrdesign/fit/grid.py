"""The tests of one identification on a common number of time steps, so they simulate in one vectorised loop.

Each test gets its own uniform step, chosen so that the piston moves at most a fraction 1/resolution of its
half stroke per step (the Bouc–Wen loop turns over a small relative displacement, so this is the quantity the
accuracy depends on), and a geometrically refined first interval, because the model starts at rest (z = 0)
and its start-up transient is much faster than anything later in the loop. All tests share the largest step
count. Forces are compared on this grid (the measured force linearly interpolated; no more points than the test
has samples), with the first
``settle_fraction`` of every test left out so that the unknown initial state of a measurement does not bias
the fit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from ..errors import InputError
from .simulator import simulate_constant_command

STEP_FRACTION = 0.1  # of a test's command span: a jump between two samples larger than this, from rest, is a step
START_SUBSTEPS = 24
MIN_STEPS = 200
MAX_STEPS = 40000


@dataclass(frozen=True, eq=False)
class TestGrid:
    """Tests resampled on a common number of steps.

    Attributes
    ----------
    t, x, xdot, force : ndarray, shape (steps + 1, tests)
        Time [s], displacement [m], velocity [m/s] and measured force [N] on each test's grid.
    h : ndarray, shape (steps, tests)
        Time steps [s].
    weight : ndarray, shape (steps + 1, tests)
        Residual weights: 0 in the settling part, else 1 / (force range · sqrt(points)), so the weighted sum of
        squares is the sum over tests of NRMSE² (NRMSE = RMS error / peak-to-peak force of the test).
    voltage : ndarray, shape (tests,)
        Command of each test [V] (a varying command: its time average).
    command : ndarray, shape (steps + 1, tests)
        Command voltage on each test's grid [V] (linear between the samples).
    """

    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    force: np.ndarray
    h: np.ndarray
    weight: np.ndarray
    voltage: np.ndarray
    command: np.ndarray

    @property
    def n_tests(self) -> int:
        return self.x.shape[1]

    def internal_velocity(self, alpha, c0, c1, k0, gamma, beta, A, n):
        """ẏ [m/s] on the grid, shape (steps + 1, lanes..., tests), parameters broadcast to (lanes..., tests)."""
        return simulate_constant_command(alpha, c0, c1, k0, gamma, beta, A, n, self.x, self.xdot, self.h)


def command_nodes(t, v, lead: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (times [s], voltages [V]) of a sampled command, to interpolate linearly between.

    Between samples the command is linear, except across a step: a jump between two samples by more than
    `STEP_FRACTION` of the test's command span, from a command at rest (the increment before it below a
    quarter of the jump). A step is read as a zero-order hold — the old value up to the sample where the new
    one appears, as a logged digital command changes at its sample — instead of a ramp over the sample
    interval, which would start the damper's response half a sample early and bias the command filter's η low
    by η·h/2 (5 % at 1 kHz and 100 1/s). An analog command that stepped between two samples is located to within
    that interval either way; ``lead`` places the steps that fraction of the sample interval before the sample
    (0.5: an analog step, on average; the fit's intervals allow for either reading).
    """
    t, v = np.asarray(t, dtype=float), np.asarray(v, dtype=float)
    span = float(np.ptp(v))
    if t.size < 3 or span <= 0:
        return t, v
    jump = np.diff(v)
    before = np.r_[0.0, jump[:-1]]
    step = (np.abs(jump) > STEP_FRACTION * span) & (np.abs(before) < 0.25 * np.abs(jump))
    k = np.flatnonzero(step) + 1  # samples where a new value appears
    if k.size == 0:
        return t, v
    h = t[k] - t[k - 1]
    at = t[k] - lead * h
    if lead == 0.0:
        return np.insert(t, k, at - 1e-9 * h), np.insert(v, k, v[k - 1])
    # the new value from ``at`` on: nodes (at - eps, old), (at, new) between samples k - 1 and k
    times = np.insert(t, np.repeat(k, 2), np.column_stack([at - 1e-9 * h, at]).ravel())
    values = np.insert(v, np.repeat(k, 2), np.column_stack([v[k - 1], v[k]]).ravel())
    return times, values


def build_grid(
    records, resolution: float, settle_fraction: float, steps: int | None = None, linear: bool = False
) -> TestGrid:
    """Resample ``records`` (`DamperRecord`) on a common step count.

    Parameters
    ----------
    resolution : float
        Steps per half stroke at the largest velocity of each test (accuracy knob; ~40 gives a few % force
        error, ~125 about 0.5 %).
    settle_fraction : float
        Part of each test left out of the residual, 0 <= settle_fraction < 0.9.
    steps : int, optional
        Number of uniform steps instead of the one ``resolution`` gives (a grid exactly twice as fine as another
        one, whose uniform points it then contains).
    linear : bool
        Interpolate x and ẋ linearly between the samples instead of by the cubic Hermite spline of (x, ẋ). For a
        recorded, noisy motion: the spline's slope between samples carries the raw noise of x's differences
        (5 um at 3 kHz: 30 mm/s), which the model, turning over ~20 um, follows.
    """
    if not 0 <= settle_fraction < 0.9:
        raise InputError(f"must be in [0, 0.9), got {settle_fraction!r}", field="settle_fraction")
    counts = []
    for r in records:
        half_stroke = 0.5 * float(np.ptp(r.x))
        peak_velocity = float(np.max(np.abs(r.xdot)))
        if half_stroke <= 0 or peak_velocity <= 0:
            raise InputError(f"test {r.name!r}: the piston does not move", field="x_m")
        counts.append(r.duration * resolution * peak_velocity / half_stroke)
    if steps is None:
        steps = int(np.clip(np.ceil(max(counts)), MIN_STEPS, MAX_STEPS))
    # common normalised time: the first uniform interval split geometrically
    tau = np.linspace(0.0, 1.0, steps + 1)
    tau = np.r_[0.0, tau[1] * np.geomspace(1e-3, 1.0, START_SUBSTEPS), tau[2:]]
    # residuals no denser than the data: the fine grid is for the integration, not for the comparison
    stride = max(1, tau.size // max(r.t.size for r in records))
    on_stride = np.arange(tau.size) % stride == 0
    columns: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "x", "xdot", "force", "weight", "command")}
    for r in records:
        t = r.t[0] + tau * r.duration
        if linear:
            x_grid, xdot_grid = np.interp(t, r.t, r.x), np.interp(t, r.t, r.xdot)
        else:
            spline = CubicHermiteSpline(r.t, r.x, r.xdot)  # the same motion the Radau simulation sees
            x_grid, xdot_grid = spline(t), spline(t, 1)
        force = np.interp(t, r.t, r.force)
        keep = ((t - r.t[0]) >= settle_fraction * r.duration) & on_stride
        counted = (r.t - r.t[0]) >= settle_fraction * r.duration
        if r.valid is not None:  # sensor faults: grid points next to a faulty sample do not count
            keep &= np.interp(t, r.t, r.valid.astype(float)) >= 1.0
            counted &= r.valid
        span = float(np.ptp(r.force[counted]))
        if span <= 0:
            raise InputError(f"test {r.name!r}: the force does not vary", field="F_N")
        columns["t"].append(t)
        columns["x"].append(x_grid)
        columns["xdot"].append(xdot_grid)
        columns["force"].append(force)
        columns["command"].append(np.interp(t, *command_nodes(r.t, r.command_samples())))
        columns["weight"].append(keep / (span * np.sqrt(keep.sum())))
    arrays = {k: np.column_stack(v) for k, v in columns.items()}
    return TestGrid(h=np.diff(arrays["t"], axis=0), voltage=np.array([r.voltage for r in records]), **arrays)
