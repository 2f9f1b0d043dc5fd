"""Time integration of the machine over its spin profile, with an optional sampled controller.

The run starts from static equilibrium at rest. The dampers' command voltages are held constant between samples
(zero-order hold); a controller, if given, is called at a fixed rate with the sensor signals of that instant and
returns the next command. Between samples the compiled adaptive integrator (`.integrator`) advances the state;
with the composite bearing the positions and velocities are projected back onto the constraints after each sample.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .equilibrium import static_equilibrium
from .failures import ContactPenetrationError, IntegrationError, StepSizeCollapseError
from .integrator import (
    STATUS_BAD_COMMAND,
    STATUS_OK,
    STATUS_STEP_TOO_SMALL,
    Control,
    Recording,
    Samples,
    Solver,
    integrate_closed_loop,
    integrate_samples,
    integrate_span,
)
from .layout import TUB, TUB_NODE, Sensing
from .model import PENETRATION_LIMIT_M, Model, project_constraints, rhs, tub_node_motion
from .modes import steady_spin_state

DEFAULT_RTOL = 1e-6  # errors against a tight run below those of rtol 1e-7 with the earlier explicit integrator (benchmarks/machine.py)
METHODS = ("ark5", "dopri5")
"""Integrators: ``ark5``, the additive Runge–Kutta pair with the dampers' stiff z states implicit and their kinks
located (default); ``dopri5``, the explicit Dormand–Prince pair (the integrator of earlier versions)."""
DEFAULT_OUTPUT_RATE = 200.0  # Hz: 12 samples per revolution at 1000 rpm
DEFAULT_CONTROL_RATE = 1000.0  # Hz
PROJECTION_ITERATIONS = 2


@dataclass
class Sensors:
    """Signals a controller may read at a sample instant (all SI; arrays have one entry per damper).

    Attributes
    ----------
    t : float
        Time [s].
    drum_speed_rpm : float
        Prescribed drum speed [rpm].
    stroke_m, stroke_velocity_m_s : ndarray
        Damper stroke from the installed length [m] and its rate [m/s] (tub relative to case at the damper).
    tub_displacement_m, tub_velocity_m_s : ndarray (n, 3)
        World displacement from static equilibrium [m] and velocity [m/s] of the tub attachment of each damper.
    case_accel_m_s2 : ndarray
        Acceleration of the case at each damper's cabinet node along the damper axis [m/s²].
    damper_force_N : ndarray
        Damper force [N] (> 0 resists extension), as a load cell in the damper's line would read it.
    """

    t: float
    drum_speed_rpm: float
    stroke_m: np.ndarray
    stroke_velocity_m_s: np.ndarray
    tub_displacement_m: np.ndarray
    tub_velocity_m_s: np.ndarray
    case_accel_m_s2: np.ndarray
    damper_force_N: np.ndarray


Controller = Callable[[Sensors], np.ndarray]


@dataclass
class SimulationResult:
    """Time histories of one run: states and auxiliary outputs at the output samples."""

    model: Model
    t: np.ndarray
    states: np.ndarray
    aux: np.ndarray
    volts: np.ndarray
    initial_state: np.ndarray
    rtol: float
    wall_seconds: float
    steps: int
    rejected: int
    rhs_evaluations: int
    max_violation_m: float = 0.0
    energy: np.ndarray = field(default_factory=lambda: np.empty(0))  # mechanical energy at each sample [J]

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return float(self.t[-1] - self.t[0]) / self.wall_seconds if self.wall_seconds > 0 else np.inf

    def aux_column(self, name) -> np.ndarray:
        return self.aux[:, self.model.aux_names.index(name)]


def simulate(
    model: Model,
    duration: float,
    voltage=0.0,
    controller: Controller | None = None,
    rtol=DEFAULT_RTOL,
    output_rate=DEFAULT_OUTPUT_RATE,
    control_rate=DEFAULT_CONTROL_RATE,
    initial_state=None,
    progress: Callable[[float, float], None] | None = None,
    max_steps_per_interval=200000,
    method="ark5",
    restart_rate=None,
):
    """Integrate the machine for ``duration`` [s] from static equilibrium.

    Parameters
    ----------
    model : Model
        From `mrdesign.machine.model.build_model`.
    duration : float
        Simulated time [s] > 0.
    voltage : float or array
        Constant command voltage of every damper [V] (ignored when a controller is given).
    controller : callable, optional
        ``controller(sensors) -> volts`` called at ``control_rate`` [Hz]; the result is held until the next sample.
        A controller with a compiled law (``controller.compiled_law(n_dampers)`` returning ``(law, parameters,
        memory)``, see `.integrator.LAW_SIGNATURE`; the shipped controllers have one) runs inside the compiled
        loop instead, with the same commands as its Python calls would give.
    rtol : float
        Relative tolerance of the integrator (absolute tolerances are rtol × the typical state magnitudes).
    output_rate : float
        Sampling rate of the stored histories [Hz]; must divide ``control_rate`` when a controller is used.
    initial_state : ndarray, optional
        Start state (default: static equilibrium at the first command).
    progress : callable, optional
        ``progress(t, duration)`` called about 100 times during the run.
    method : {"ark5", "dopri5"}
        Integrator (`METHODS`).
    restart_rate : float, optional
        Without a controller: end the integration intervals at this rate [Hz] (a multiple of ``output_rate``), as a
        controller sampled at that rate would; the run then equals a constant controller's bit for bit.

    Raises
    ------
    InputError
        On a bad duration, rate, tolerance or command voltage.
    StepSizeCollapseError
        If the step size falls below 1e-12 s (with the time, step, state and the states of largest error).
    ContactPenetrationError
        If a contact sinks deeper than `.model.PENETRATION_LIMIT_M` into its counterpart.
    IntegrationError
        If the integrator cannot advance otherwise (too many steps in one interval, a non-finite state). All three
        are `mrdesign.errors.ConvergenceError`.
    """
    duration = _positive(duration, "duration", "s")
    output_rate = _positive(output_rate, "output_rate", "Hz")
    if not 1e-12 <= rtol <= 1e-2:
        raise InputError(f"must be in [1e-12, 1e-2], got {rtol!r}", field="rtol")
    if method not in METHODS:
        raise InputError(f"must be one of {', '.join(METHODS)}, got {method!r}", field="method")
    nd = model.n_dampers
    cmd = model.config.command
    volts = _checked_volts(np.broadcast_to(np.asarray(voltage, float), (nd,)).copy(), cmd)
    n_sub = 1
    if controller is not None or restart_rate is not None:
        rate = control_rate if controller is not None else restart_rate
        ratio = _positive(rate, "control_rate", "Hz") / output_rate
        n_sub = int(round(ratio))
        if n_sub < 1 or abs(ratio - n_sub) > 1e-9:
            raise InputError(
                f"must be an integer multiple of output_rate = {output_rate:g} Hz, got {control_rate!r}",
                field="control_rate",
            )
    dt_out = 1.0 / output_rate
    n_out = int(np.floor(duration * output_rate + 1e-9)) + 1
    start = time.perf_counter()
    if initial_state is None:
        y = static_equilibrium(model, volts)
        rpm0 = float(model.config.spin_rpm(0.0))
        if rpm0 > 0:  # a profile that starts at speed: the drum is already turning (no impulsive start)
            y = steady_spin_state(model, y, rpm0)
    else:
        y = np.array(initial_state, float)
    y0 = y.copy()
    ws = model.workspace()
    solver = Solver(
        rtol * model.scales,
        float(rtol),
        model.n_bodies,
        int(max_steps_per_interval),
        method == "ark5",
        PROJECTION_ITERATIONS,
    )
    stats = np.zeros(4, dtype=np.int64)
    errv = np.zeros(model.n_state)
    k1 = np.empty(model.n_state)
    states = np.empty((n_out, model.n_state))
    aux = np.empty((n_out, len(model.aux_names)))
    volts_hist = np.empty((n_out, nd))
    rec = Recording(states, aux, volts_hist, stats, errv)
    dy = np.empty(model.n_state)
    h = 1e-5
    worst = 0.0
    next_report = 0.0
    sensor_ref = _SensorReference(model, y0) if controller is not None else None
    compiled = getattr(controller, "compiled_law", None)
    compiled = compiled(nd) if compiled is not None else None
    if controller is None or compiled is not None:
        # one compiled loop per chunk of samples (chunks only to report progress)
        chunks = np.linspace(0, n_out - 1, 101 if progress is not None else 2).round().astype(int)
        for k0, k1_ in zip(chunks[:-1], chunks[1:]):
            if progress is not None:
                progress(k0 * dt_out, duration)
            samples = Samples(int(k0), int(k1_), dt_out, n_sub)
            if compiled is None:
                status, k_fail, h, w = integrate_samples(samples, y, h, model.par, volts, ws, solver, rec)
            else:
                law, law_par, memory = compiled
                assert sensor_ref is not None  # a compiled law is a controller's
                control = Control(law_par, memory, float(cmd.v_min), float(cmd.v_max))
                status, k_fail, h, w = integrate_closed_loop(
                    law, samples, y, h, model.par, volts, ws, solver, rec, control, sensor_ref.sensing
                )
            worst = max(worst, w)
            _check_penetration(model, states, aux, k0, k1_ if status == STATUS_OK else k_fail + 1, dt_out)
            if status == STATUS_BAD_COMMAND:
                _checked_volts(volts, cmd)
            if status != STATUS_OK:
                _failed(model, status, k_fail * dt_out, h, states[k_fail], errv)
        k = n_out - 1
        rhs(k * dt_out, y, dy, model.par, volts, ws, aux[k], True)
        states[k] = y
        worst = max(worst, aux[k, -1])
        volts_hist[k] = volts
        _check_penetration(model, states, aux, k, k + 1, dt_out)
    for k in range(n_out if controller is not None and compiled is None else 0):
        assert controller is not None and sensor_ref is not None  # this loop runs a Python controller only
        t = k * dt_out
        rhs(t, y, dy, model.par, volts, ws, aux[k], True)
        states[k] = y
        worst = max(worst, aux[k, -1])
        _check_penetration(model, states, aux, k, k + 1, dt_out)
        if k == n_out - 1:
            volts_hist[k] = volts
            break
        for j in range(n_sub):
            ts = t + j * dt_out / n_sub
            volts = _checked_volts(np.asarray(controller(sensor_ref.sensors(ts, y, volts, ws)), float), cmd)
            if j == 0:
                volts_hist[k] = volts
            te = t + (j + 1) * dt_out / n_sub
            status, h = integrate_span(ts, te, y, h, model.par, volts, ws, solver, k1, stats, errv)
            if status != STATUS_OK:
                _failed(model, status, ts, h, states[k], errv)
            if model.bearing == "composite":
                worst = max(worst, project_constraints(te, y, model.par, ws, PROJECTION_ITERATIONS))
        if progress is not None and t >= next_report:
            progress(t, duration)
            next_report += duration / 100.0
    wall = time.perf_counter() - start
    if progress is not None:
        progress(duration, duration)
    t_out = np.arange(n_out) * dt_out
    result = SimulationResult(
        model, t_out, states, aux, volts_hist, y0, rtol, wall, int(stats[0]), int(stats[1]), int(stats[2]), worst
    )
    result.energy = np.array([model.energy(ti, yi) for ti, yi in zip(t_out, states)])
    return result


def _failed(model, status, t, h, state, errv):
    """Raise the error of a failed integration status with the state at the start of the failed sample."""
    reason = {1: "too many steps in one sample interval", 2: "step size below 1e-12 s", 3: "non-finite state"}[status]
    kind = StepSizeCollapseError if status == STATUS_STEP_TOO_SMALL else IntegrationError
    raise kind(reason, t, h, state, model.state_names, errv)


def _check_penetration(model, states, aux, k0, k1, dt):
    """Raise `ContactPenetrationError` at the first of the samples k0 … k1−1 whose deepest contact
    penetration exceeds the limit."""
    depth = aux[k0:k1, -2]
    bad = np.flatnonzero(depth > PENETRATION_LIMIT_M)
    if bad.size:
        k = k0 + int(bad[0])
        raise ContactPenetrationError(k * dt, depth[bad[0]], PENETRATION_LIMIT_M, states[k], model.state_names)


def _positive(value, name, unit):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InputError(f"must be a number > 0 [{unit}], got {value!r}", field=name) from None
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"must be a finite number > 0 [{unit}], got {value!r}", field=name)
    return value


def _checked_volts(volts, cmd):
    lo, hi = cmd.v_min, cmd.v_max
    values = volts.tolist() if volts.ndim == 1 else None
    # plain comparisons (NaN fails them): this runs at the control rate, where numpy's per-call cost would dominate
    if values is None or not all(lo - 1e-12 <= v <= hi + 1e-12 for v in values):
        raise InputError(
            f"command voltages must be in [{lo:g}, {hi:g}] V (a controller clips "
            f"its own output), got {volts.tolist()!r}",
            field="voltage",
        )
    return np.array([min(max(v, lo), hi) for v in values])


class _SensorReference:
    """Computes `Sensors` from a state, relative to the start state."""

    def __init__(self, model: Model, y0):
        from .rotation import matrices

        self.model = model
        self._matrices = matrices
        lay = model.layout
        self.nodes = np.ascontiguousarray(model.par.dampers[:, TUB_NODE])
        Rt = matrices(y0[lay.quaternion(TUB)])[0]
        self.p0 = y0[lay.position(TUB)] + self.nodes @ Rt.T
        names = model.aux_names
        nd = model.n_dampers
        self.i_stroke = names.index("damper1_stroke_m")
        self.i_acc = names.index("case_accel_damper1_m_s2")
        self.sensing = Sensing(self.nodes, self.p0, self.i_stroke, self.i_acc)
        self.nd = nd
        self.aux = np.zeros(len(names))
        self.dy = np.empty(model.n_state)
        self.disp = np.empty((nd, 3))
        self.vel = np.empty((nd, 3))
        sp = model.config.spin_profile
        self.spin_t, self.spin_rpm = np.asarray(sp.t, float), np.asarray(sp.rpm, float)

    def sensors(self, t, y, volts, ws) -> Sensors:
        m = self.model
        rhs(t, y, self.dy, m.par, volts, ws, self.aux, True)
        tub_node_motion(y, self.nodes, self.p0, self.disp, self.vel)
        nd, i = self.nd, self.i_stroke
        a = self.aux
        return Sensors(
            t=t,
            drum_speed_rpm=float(np.interp(t, self.spin_t, self.spin_rpm)),
            stroke_m=a[i : i + nd].copy(),
            stroke_velocity_m_s=a[i + nd : i + 2 * nd].copy(),
            tub_displacement_m=self.disp.copy(),
            tub_velocity_m_s=self.vel.copy(),
            case_accel_m_s2=a[self.i_acc : self.i_acc + nd].copy(),
            damper_force_N=a[i + 2 * nd : i + 3 * nd].copy(),
        )
