"""Semi-active controllers for MR dampers, sampled at a fixed rate (the simulator holds the output).

Every controller is called once per sample with the sensor readings a real machine could have — the
fields of `mrdesign.machine.simulate.Sensors`: ``t``, ``drum_speed_rpm``, ``stroke_m`` and
``stroke_velocity_m_s`` (per damper), ``tub_displacement_m`` and ``tub_velocity_m_s`` (per damper
attachment, world x, y, z), ``case_accel_m_s2`` and, for force feedback, ``damper_force_N`` — and returns
one command voltage per damper, always within [v_min, v_max] (an MR damper can only dissipate: its command
cannot be negative, and the driver accepts 0…2.25 V).

Controllers keep their internal state (integrators, filters) between calls; ``reset()`` clears it.
Motion signals are measured from the first reading after a reset, as a displacement sensor is zeroed with
the machine at rest (its static stroke depends on the load and the accumulator force).

Each shipped law is one compiled function of plain floats (`LAW_SIGNATURE`): a call from Python and the
simulator's compiled closed loop (`mrdesign.machine.simulate.simulate`, which runs the whole sampled
loop without returning to the interpreter when the controller offers `Controller.compiled_law`) run the
same code, so both give the same commands to the last bit. The law's memory (sensor zeros, integrators, filters)
is one float array, laid out as ``[4 zero flags | 4 × n zeros | the law's own states]``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..machine.integrator import LAW_SIGNATURE, SIGNAL_ROWS
from ..damper.electrics import COMMAND_MAX_V
from ..numba_cache import KERNEL_OPTIONS, compiled, guard

if TYPE_CHECKING:
    from ..machine.simulate import Sensors

Floats = NDArray[np.float64]
"""An array of float64 values."""
Law = Callable[[Floats, Floats, float, float, Floats, Floats], None]
"""A sampled control law ``law(par, memory, t, rpm, signals, out)`` (`LAW_SIGNATURE` when compiled)."""

V_MAX = COMMAND_MAX_V
"""Largest command voltage of the Spencer et al. 1997 damper [V]."""

SIGNALS = ("stroke", "stroke_velocity", "tub_displacement", "tub_velocity")
"""Motion a feedback controller may act on, per damper: the damper's stroke [m] or its rate [m/s], or the
magnitude of the tub attachment's displacement [m] or velocity [m/s]."""

ROW_ACCEL, ROW_FORCE = 4, 5  # rows of SIGNAL_ROWS: case acceleration along each damper, damper force
HEADER = 4  # zero flags, one per motion signal; then the zeros (4 × n dampers); then the law's own memory


@dataclass(frozen=True)
class Limits:
    """Command range [V] and sample period [s] shared by all controllers."""

    v_min: float = 0.0
    v_max: float = V_MAX
    dt: float = 1e-3

    def __post_init__(self) -> None:
        if not (np.isfinite(self.v_min) and np.isfinite(self.v_max) and 0 <= self.v_min < self.v_max):
            raise InputError(
                f"need 0 <= v_min < v_max [V], got {self.v_min!r}, {self.v_max!r}", source="controller", field="v_max"
            )
        if not (np.isfinite(self.dt) and 0 < self.dt <= 0.1):
            raise InputError(f"sample period must be in (0, 0.1] s, got {self.dt!r}", source="controller", field="dt")

    def clip(self, volts: ArrayLike) -> Floats:
        """The command clipped to the range v_min…v_max [V]."""
        clipped: Floats = np.clip(volts, self.v_min, self.v_max)
        return clipped


def motion(sensors: Sensors, signal: str) -> Floats:
    """The per-damper motion ``signal`` (one of `SIGNALS`) as a signed scalar per damper.

    Stroke and its rate are signed (extension positive); the tub attachment's displacement and velocity are
    their vertical components (y up), the direction the near-vertical dampers act in.
    """
    if signal == "stroke":
        return np.asarray(sensors.stroke_m, dtype=float)
    if signal == "stroke_velocity":
        return np.asarray(sensors.stroke_velocity_m_s, dtype=float)
    if signal == "tub_displacement":
        return np.asarray(sensors.tub_displacement_m, dtype=float)[:, 1]
    if signal == "tub_velocity":
        return np.asarray(sensors.tub_velocity_m_s, dtype=float)[:, 1]
    raise InputError(f"unknown signal {signal!r}; allowed: {SIGNALS}", source="controller", field="signal")


@njit(**KERNEL_OPTIONS)
def _measured(state: Floats, signals: Floats, row: int, n: int) -> None:
    """Write into ``signals[row]`` the motion relative to its first reading since the reset (zeroing it then)."""
    if state[row] == 0.0:
        for i in range(n):
            state[HEADER + row * n + i] = signals[row, i]
        state[row] = 1.0
    for i in range(n):
        signals[row, i] -= state[HEADER + row * n + i]


guard(_measured)  # its cache entry loads through the guard too (the laws inline it)


def _signals(sensors: Sensors, needs_force: bool = False) -> Floats:
    """The `SIGNAL_ROWS` array of a `Sensors`-like reading."""
    n = len(sensors.stroke_m)
    out = np.zeros((len(SIGNAL_ROWS), n))
    out[0] = sensors.stroke_m
    out[1] = sensors.stroke_velocity_m_s
    out[2] = np.asarray(sensors.tub_displacement_m, dtype=float)[:, 1]
    out[3] = np.asarray(sensors.tub_velocity_m_s, dtype=float)[:, 1]
    if getattr(sensors, "case_accel_m_s2", None) is not None:
        out[ROW_ACCEL] = sensors.case_accel_m_s2
    force = getattr(sensors, "damper_force_N", None)
    if force is not None:
        out[ROW_FORCE] = force
    elif needs_force:
        raise InputError(
            "the clipped-optimal law needs the measured damper force (sensors.damper_force_N)",
            source="controller",
            field="damper_force_N",
        )
    return out


_COMPILED: dict[Law, Any] = {}
"""The compiled laws (numba dispatchers), by law function."""


def law_kernel(law: Law) -> Any:
    """The compiled form (`LAW_SIGNATURE`) of a law function, compiled (or loaded from the cache) at its first
    use, so importing the controllers costs nothing."""
    if law not in _COMPILED:
        _COMPILED[law] = compiled(law, LAW_SIGNATURE)
    return _COMPILED[law]


class Controller:
    """Base class: a sampled controller with limits; subclasses implement ``command(sensors)``.

    A subclass may instead give a law (a numba-compilable function of `LAW_SIGNATURE`) as the class attribute
    ``law`` with its parameters from ``law_parameters()`` and the size of its own memory from ``memory_size(n)``;
    ``command`` then runs that law compiled, and the simulator runs it inside its compiled loop.
    """

    name = "controller"
    law: ClassVar[staticmethod[[Floats, Floats, float, float, Floats, Floats], None] | None] = None
    needs_force = False

    def __init__(self, limits: Limits = Limits()):
        self.limits = limits
        self._zero: dict[str, Floats] = {}
        self._state: Floats | None = None

    def reset(self) -> None:
        """Clear the internal state (integrators, filters, memories, sensor zeros)."""
        self._zero = {}
        self._state = None

    def measure(self, sensors: Sensors, signal: str) -> Floats:
        """The motion ``signal`` per damper relative to its first reading since the last reset."""
        y = motion(sensors, signal)
        zero = self._zero.setdefault(signal, y.copy())
        return y - zero

    def law_parameters(self) -> list[float]:
        """The law's own parameters (after v_min, v_max [V] and dt [s]) in the order its compiled law reads them."""
        return []

    def memory_size(self, n: int) -> int:
        """Floats of the law's own memory for ``n`` dampers."""
        return 0

    def compiled_law(self, n: int) -> tuple[Any, Floats, Floats] | None:
        """(law, parameters, memory) for ``n`` dampers, or None for a controller without a compiled law.

        The memory array is the controller's own: a run that advances it leaves the controller where a run of
        Python calls would.
        """
        if self.law is None:
            return None
        if self._state is None or self._state.size != HEADER + 4 * n + self.memory_size(n):
            self._state = np.zeros(HEADER + 4 * n + self.memory_size(n))
        lim = self.limits
        par = np.array([lim.v_min, lim.v_max, lim.dt] + [float(p) for p in self.law_parameters()])
        return law_kernel(self.law), par, self._state

    def command(self, sensors: Sensors) -> Floats:
        """The raw command [V] per damper, before the clip to the command range."""
        if self.law is None:
            raise TypeError(f"{type(self).__name__} has no compiled law and does not override command()")
        signals = _signals(sensors, self.needs_force)
        kernel = self.compiled_law(signals.shape[1])
        assert kernel is not None  # there is a law
        law, par, state = kernel
        out = np.empty(signals.shape[1])
        law(par, state, float(sensors.t), float(sensors.drum_speed_rpm), signals, out)
        return out

    def _memory(self, k: int, n_fields: int = 1) -> Floats | None:
        """View of field ``k`` of the law's own memory (one value per damper), or None before the first call."""
        if self._state is None:
            return None
        n = (self._state.size - HEADER - self.memory_size(0)) // (4 + n_fields)
        base = HEADER + 4 * n + self.memory_size(0) + k * n
        return self._state[base : base + n]

    def __call__(self, sensors: Sensors) -> Floats:
        return self.limits.clip(self.command(sensors))


def _passive_law(par: Floats, state: Floats, t: float, rpm: float, signals: Floats, out: Floats) -> None:
    for i in range(out.shape[0]):
        out[i] = par[3]


class Passive(Controller):
    """A constant command: ``passive-off`` at 0 V, ``passive-on`` at 2.25 V."""

    law = staticmethod(_passive_law)

    def __init__(self, voltage: float, limits: Limits = Limits()):
        super().__init__(limits)
        if not (limits.v_min <= voltage <= limits.v_max):
            raise InputError(
                f"must lie in {limits.v_min:g}…{limits.v_max:g} V, got {voltage!r}",
                source="controller",
                field="voltage",
            )
        self.voltage = float(voltage)
        self.name = f"passive {voltage:g} V"

    def law_parameters(self) -> list[float]:
        return [self.voltage]


_SIGNAL_INDEX = {name: k for k, name in enumerate(SIGNALS)}


def _pid_law(par: Floats, state: Floats, t: float, rpm: float, signals: Floats, out: Floats) -> None:
    """par: v_min, v_max, dt, kp, ki, kd, signal row, setpoint, tf; memory: started, integral (n), filtered (n)."""
    v_min, v_max, dt, kp, ki, kd, setpoint, tf = par[0], par[1], par[2], par[3], par[4], par[5], par[7], par[8]
    row = int(par[6])
    n = out.shape[0]
    _measured(state, signals, row, n)
    m = HEADER + 4 * n
    started = state[m] != 0.0
    state[m] = 1.0
    for i in range(n):
        error = abs(signals[row, i]) - setpoint
        ii, fi = m + 1 + i, m + 1 + n + i
        if not started:
            state[ii] = 0.0
            state[fi] = error
        previous = state[fi]
        state[fi] = previous + dt / (tf + dt) * (error - previous)
        derivative = (state[fi] - previous) / dt
        unclipped = kp * error + ki * state[ii] + kd * derivative
        pushing_out = (unclipped >= v_max and error > 0) or (unclipped <= v_min and error < 0)
        if not pushing_out:
            state[ii] += error * dt
        if ki > 0:
            state[ii] = min(max(state[ii], v_min / ki), v_max / ki)
        out[i] = unclipped  # this sample's output uses the integral up to the previous sample


class PIDVoltage(Controller):
    """PI(D) of the vibration level, output directly as the command voltage, with anti-windup.

    The error is the rectified motion above a setpoint, e = |y| − r per damper (positive when the tub moves
    more than allowed), so the command rises while the vibration exceeds r and falls back to v_min when it
    does not. v = Kp e + Ki ∫e dt + Kd de/dt (derivative of a first-order filtered error, time constant
    ``derivative_filter_s``), clipped to [v_min, v_max]. Anti-windup by conditional integration: the
    integrator does not integrate an error that would drive a saturated output further into saturation,
    and is clamped so that Ki∫e alone never exceeds the command range (Åström & Hägglund, Advanced PID
    Control, 2006, §3.5).

    Parameters
    ----------
    kp : float
        Proportional gain [V per unit of the signal].
    ki : float
        Integral gain [V/(unit s)].
    kd : float
        Derivative gain [V s/unit]; 0 makes it a PI controller.
    signal : str
        Motion fed back (`SIGNALS`).
    setpoint : float
        Vibration level below which no damping is asked for [unit of the signal].
    derivative_filter_s : float
        Time constant of the derivative filter [s].
    """

    law = staticmethod(_pid_law)

    def __init__(
        self,
        kp: float,
        ki: float,
        kd: float = 0.0,
        signal: str = "stroke",
        setpoint: float = 0.0,
        derivative_filter_s: float = 5e-3,
        limits: Limits = Limits(),
    ):
        super().__init__(limits)
        for label, value in (("kp", kp), ("ki", ki), ("kd", kd), ("setpoint", setpoint)):
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"must be a finite number >= 0, got {value!r}", source="controller", field=label)
        if signal not in SIGNALS:
            raise InputError(f"unknown signal {signal!r}; allowed: {SIGNALS}", source="controller", field="signal")
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)
        self.signal, self.setpoint, self.tf = signal, float(setpoint), float(derivative_filter_s)
        self.name = "PID" if kd > 0 else "PI"
        self.reset()

    def law_parameters(self) -> list[float]:
        return [self.kp, self.ki, self.kd, _SIGNAL_INDEX[self.signal], self.setpoint, self.tf]

    def memory_size(self, n: int) -> int:
        return 1 + 2 * n

    @property
    def integral(self) -> Floats | None:
        """The error integral per damper [unit s] (None before the first call)."""
        return self._memory(0, 2)

    @property
    def filtered(self) -> Floats | None:
        """The filtered error per damper [unit] (None before the first call)."""
        return self._memory(1, 2)


def _clipped_optimal_law(par: Floats, state: Floats, t: float, rpm: float, signals: Floats, out: Floats) -> None:
    """par: v_min, v_max, dt, kp, ki, signal row, leak [s], bound; memory: started, integral (n)."""
    v_min, v_max, dt, kp, ki, leak, bound = par[0], par[1], par[2], par[3], par[4], par[6], par[7]
    row = int(par[5])
    n = out.shape[0]
    _measured(state, signals, row, n)
    m = HEADER + 4 * n
    if state[m] == 0.0:
        state[m] = 1.0
        for i in range(n):
            state[m + 1 + i] = 0.0
    for i in range(n):
        y = signals[row, i]
        f = signals[ROW_FORCE, i]
        integral = min(max(state[m + 1 + i] * (1 - dt / leak) + y * dt, -bound), bound)
        state[m + 1 + i] = integral
        demand = -(kp * y + ki * integral)
        out[i] = v_max if (demand - f) * f > 0 else v_min


class PIForceClippedOptimal(Controller):
    """PI force demand followed by the clipped-optimal voltage law (Dyke, Spencer, Sain & Carlson 1996).

    The desired force opposes the tub motion, f_c = −(Kp y + Ki ∫y dt) per damper (y signed, so f_c has the
    sign a damper force must have to reduce it), and the command is v = V_max H[(f_c − f) f] with f the
    measured damper force: full voltage while the damper force is smaller than demanded and of the same
    sign, otherwise v_min. The integrator is a leaky one (time constant ``leak_s``) so that a slow drift of
    y does not wind it up; it is also clamped to ±``integral_limit``.

    Parameters
    ----------
    kp : float
        Force per unit of the signal [N/unit].
    ki : float
        Force per unit of its integral [N/(unit s)].
    signal : str
        Motion fed back (`SIGNALS`).
    leak_s : float
        Time constant of the integrator's leak [s].
    integral_limit : float
        Bound of the integral [unit s].
    """

    name = "PI clipped-optimal"
    law = staticmethod(_clipped_optimal_law)
    needs_force = True

    def __init__(
        self,
        kp: float,
        ki: float,
        signal: str = "stroke_velocity",
        leak_s: float = 1.0,
        integral_limit: float = 1.0,
        limits: Limits = Limits(),
    ):
        super().__init__(limits)
        if signal not in SIGNALS:
            raise InputError(f"unknown signal {signal!r}; allowed: {SIGNALS}", source="controller", field="signal")
        self.kp, self.ki, self.signal = float(kp), float(ki), signal
        self.leak, self.bound = float(leak_s), float(integral_limit)
        self.reset()

    def law_parameters(self) -> list[float]:
        return [self.kp, self.ki, _SIGNAL_INDEX[self.signal], self.leak, self.bound]

    def memory_size(self, n: int) -> int:
        return 1 + n

    @property
    def integral(self) -> Floats | None:
        """The leaky integral of the signal per damper [unit s] (None before the first call)."""
        return self._memory(0, 1)


def _skyhook_law(par: Floats, state: Floats, t: float, rpm: float, signals: Floats, out: Floats) -> None:
    """par: v_min, v_max, dt, continuous (0/1), gain [V s/m]."""
    n = out.shape[0]
    _measured(state, signals, 3, n)  # tub velocity
    _measured(state, signals, 1, n)  # stroke velocity
    for i in range(n):
        v_abs, v_rel = signals[3, i], signals[1, i]
        wanted = par[4] * abs(v_abs) if par[3] > 0.5 else par[1]
        out[i] = wanted if v_abs * v_rel > 0 else par[0]


class Skyhook(Controller):
    """Skyhook damping (Karnopp, Crosby & Harwood 1974), on–off or continuous.

    The ideal skyhook force −c v_abs (v_abs the tub's absolute vertical velocity at the damper) can be
    produced by a damper only when v_abs and the damper's relative velocity v_rel (stroke rate) have the same
    sign. On–off: v_max then, v_min otherwise. Continuous: v = gain·|v_abs| then, which asks for a force
    growing with the absolute velocity.

    Parameters
    ----------
    mode : str
        ``on-off`` or ``continuous``.
    gain : float
        Command per absolute velocity for ``continuous`` [V s/m].
    """

    law = staticmethod(_skyhook_law)

    def __init__(self, mode: str = "on-off", gain: float = 20.0, limits: Limits = Limits()):
        super().__init__(limits)
        if mode not in ("on-off", "continuous"):
            raise InputError(f"must be 'on-off' or 'continuous', got {mode!r}", source="controller", field="mode")
        if not (np.isfinite(gain) and gain > 0):
            raise InputError(f"must be a finite number > 0 [V s/m], got {gain!r}", source="controller", field="gain")
        self.mode, self.gain = mode, float(gain)
        self.name = f"skyhook {mode}"

    def law_parameters(self) -> list[float]:
        return [1.0 if self.mode == "continuous" else 0.0, self.gain]


def _speed_scheduled_law(par: Floats, state: Floats, t: float, rpm: float, signals: Floats, out: Floats) -> None:
    """par: v_min, v_max, dt, low, high, margin [rpm], v_in, v_out [V]; memory: inside (0/1)."""
    low, high, margin = par[3], par[4], par[5]
    n = out.shape[0]
    m = HEADER + 4 * n
    if state[m] > 0.5:
        inside = low - margin <= rpm <= high + margin
    else:
        inside = low + margin <= rpm <= high - margin
    state[m] = 1.0 if inside else 0.0
    for i in range(n):
        out[i] = par[6] if inside else par[7]


class SpeedScheduled(Controller):
    """High damping while the drum speed is in the resonance band, low outside it.

    Above resonance a stiff damper transmits more of the unbalance force to the case, so the command drops
    once the drum has passed the band (a ``hysteresis_rpm`` margin avoids chattering on the band edges).

    Parameters
    ----------
    band_rpm : tuple of float
        Drum speeds (low, high) of the resonance band [rpm].
    v_in, v_out : float
        Commands inside and outside the band [V].
    hysteresis_rpm : float
        Margin on the band edges [rpm].
    """

    name = "speed scheduled"
    law = staticmethod(_speed_scheduled_law)

    def __init__(
        self,
        band_rpm: tuple[float, float] = (60.0, 300.0),
        v_in: float = V_MAX,
        v_out: float = 0.0,
        hysteresis_rpm: float = 5.0,
        limits: Limits = Limits(),
    ):
        super().__init__(limits)
        low, high = (float(x) for x in band_rpm)
        if not (0 <= low < high):
            raise InputError(f"need 0 <= low < high [rpm], got {band_rpm!r}", source="controller", field="band_rpm")
        self.low, self.high, self.margin = low, high, float(hysteresis_rpm)
        self.v_in, self.v_out = float(v_in), float(v_out)
        self.reset()

    def law_parameters(self) -> list[float]:
        return [self.low, self.high, self.margin, self.v_in, self.v_out]

    def memory_size(self, n: int) -> int:
        return 1

    @property
    def inside(self) -> bool:
        """Whether the last reading was inside the band."""
        return self._state is not None and bool(self._state[-1] > 0.5)


def _vibration_scheduled_law(par: Floats, state: Floats, t: float, rpm: float, signals: Floats, out: Floats) -> None:
    """par: v_min, v_max, dt, threshold [m], v_in, v_out [V], decay [s], release; memory: started, envelope (n),
    on (n)."""
    dt, threshold, v_in, v_out, decay, release = par[2], par[3], par[4], par[5], par[6], par[7]
    n = out.shape[0]
    _measured(state, signals, 0, n)
    m = HEADER + 4 * n
    started = state[m] != 0.0
    state[m] = 1.0
    fade = np.exp(-dt / decay)
    for i in range(n):
        amplitude = abs(signals[0, i])
        ei, oi = m + 1 + i, m + 1 + n + i
        if not started:
            state[ei] = amplitude
            state[oi] = 0.0
        state[ei] = max(amplitude, state[ei] * fade)
        on = state[ei] > (release * threshold if state[oi] > 0.5 else threshold)
        state[oi] = 1.0 if on else 0.0
        out[i] = v_in if on else v_out


class VibrationScheduled(Controller):
    """Damping switched on by the vibration level: a peak-hold envelope of |stroke| above a threshold.

    The envelope follows a new peak at once and decays with ``decay_s``; the command is v_in while it
    exceeds ``threshold_m`` (released below ``release`` × threshold), v_out otherwise.

    Parameters
    ----------
    threshold_m : float
        Stroke amplitude that switches the damping on [m].
    v_in, v_out : float
        Commands with the damping on and off [V].
    decay_s : float
        Decay time of the envelope [s].
    release : float
        Fraction of the threshold below which the damping switches off again [-].
    """

    name = "vibration scheduled"
    law = staticmethod(_vibration_scheduled_law)

    def __init__(
        self,
        threshold_m: float = 0.004,
        v_in: float = V_MAX,
        v_out: float = 0.0,
        decay_s: float = 0.5,
        release: float = 0.7,
        limits: Limits = Limits(),
    ):
        super().__init__(limits)
        if not (threshold_m > 0 and 0 < release <= 1 and decay_s > 0):
            raise InputError(
                "need threshold_m > 0, decay_s > 0 and 0 < release <= 1", source="controller", field="threshold_m"
            )
        self.threshold, self.v_in, self.v_out = float(threshold_m), float(v_in), float(v_out)
        self.decay, self.release = float(decay_s), float(release)
        self.reset()

    def law_parameters(self) -> list[float]:
        return [self.threshold, self.v_in, self.v_out, self.decay, self.release]

    def memory_size(self, n: int) -> int:
        return 1 + 2 * n

    @property
    def envelope(self) -> Floats | None:
        """The peak-hold envelope of |stroke| per damper [m] (None before the first call)."""
        return self._memory(0, 2)
