"""Semi-active controllers for MR dampers, sampled at a fixed rate (the simulator holds the output).

Every controller is called once per sample with the sensor readings a real machine could have — the
fields of :class:`mrdesign.machine.simulate.Sensors`: ``t``, ``drum_speed_rpm``, ``stroke_m`` and
``stroke_velocity_m_s`` (per damper), ``tub_displacement_m`` and ``tub_velocity_m_s`` (per damper
attachment, world x, y, z), ``case_accel_m_s2`` and, for force feedback, ``damper_force_N`` — and returns
one command voltage per damper, always within [v_min, v_max] (an MR damper can only dissipate: its command
cannot be negative, and the driver accepts 0…2.25 V).

Controllers keep their internal state (integrators, filters) between calls; ``reset()`` clears it.
Motion signals are measured from the first reading after a reset, as a displacement sensor is zeroed with
the machine at rest (its static stroke depends on the load and the accumulator force).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

V_MAX = 2.25
"""Largest command voltage of the Spencer et al. 1997 damper [V]."""

SIGNALS = ("stroke", "stroke_velocity", "tub_displacement", "tub_velocity")
"""Motion a feedback controller may act on, per damper: the damper's stroke [m] or its rate [m/s], or the
magnitude of the tub attachment's displacement [m] or velocity [m/s]."""


@dataclass(frozen=True)
class Limits:
    """Command range [V] and sample period [s] shared by all controllers."""

    v_min: float = 0.0
    v_max: float = V_MAX
    dt: float = 1e-3

    def __post_init__(self):
        if not (np.isfinite(self.v_min) and np.isfinite(self.v_max) and 0 <= self.v_min < self.v_max):
            raise InputError(f"need 0 <= v_min < v_max [V], got {self.v_min!r}, {self.v_max!r}", source="controller",
                             field="v_max")
        if not (np.isfinite(self.dt) and 0 < self.dt <= 0.1):
            raise InputError(f"sample period must be in (0, 0.1] s, got {self.dt!r}", source="controller",
                             field="dt")

    def clip(self, volts):
        """The command clipped to the range v_min…v_max [V]."""
        return np.clip(volts, self.v_min, self.v_max)


def motion(sensors, signal: str) -> np.ndarray:
    """The per-damper motion ``signal`` (one of :data:`SIGNALS`) as a signed scalar per damper.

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


class Controller(ABC):
    """Base class: a sampled controller with limits; subclasses implement ``command(sensors)``."""

    name = "controller"

    def __init__(self, limits: Limits = Limits()):
        self.limits = limits
        self._zero = {}

    def reset(self):
        """Clear the internal state (integrators, filters, memories, sensor zeros)."""
        self._zero = {}

    def measure(self, sensors, signal: str) -> np.ndarray:
        """The motion ``signal`` per damper relative to its first reading since the last reset."""
        y = motion(sensors, signal)
        zero = self._zero.setdefault(signal, y.copy())
        return y - zero

    @abstractmethod
    def command(self, sensors) -> np.ndarray:
        """The raw command [V] per damper, before the clip to the command range."""

    def __call__(self, sensors) -> np.ndarray:
        return self.limits.clip(self.command(sensors))


class Passive(Controller):
    """A constant command: ``passive-off`` at 0 V, ``passive-on`` at 2.25 V."""

    def __init__(self, voltage: float, limits: Limits = Limits()):
        super().__init__(limits)
        if not (limits.v_min <= voltage <= limits.v_max):
            raise InputError(f"must lie in {limits.v_min:g}…{limits.v_max:g} V, got {voltage!r}",
                             source="controller", field="voltage")
        self.voltage = float(voltage)
        self.name = f"passive {voltage:g} V"

    def command(self, sensors):
        return np.full(len(sensors.stroke_m), self.voltage)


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
        Motion fed back (:data:`SIGNALS`).
    setpoint : float
        Vibration level below which no damping is asked for [unit of the signal].
    derivative_filter_s : float
        Time constant of the derivative filter [s].
    """

    def __init__(self, kp, ki, kd=0.0, signal="stroke", setpoint=0.0, derivative_filter_s=5e-3,
                 limits: Limits = Limits()):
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

    def reset(self):
        super().reset()
        self.integral = None
        self.filtered = None

    def command(self, sensors):
        error = np.abs(self.measure(sensors, self.signal)) - self.setpoint
        dt, lim = self.limits.dt, self.limits
        if self.integral is None:
            self.integral = np.zeros_like(error)
            self.filtered = error.copy()
        previous = self.filtered
        self.filtered = previous + dt / (self.tf + dt) * (error - previous)
        derivative = (self.filtered - previous) / dt
        unclipped = self.kp * error + self.ki * self.integral + self.kd * derivative
        pushing_out = ((unclipped >= lim.v_max) & (error > 0)) | ((unclipped <= lim.v_min) & (error < 0))
        self.integral = np.where(pushing_out, self.integral, self.integral + error * dt)
        if self.ki > 0:
            self.integral = np.clip(self.integral, lim.v_min / self.ki, lim.v_max / self.ki)
        return unclipped  # this sample's output uses the integral up to the previous sample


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
        Motion fed back (:data:`SIGNALS`).
    leak_s : float
        Time constant of the integrator's leak [s].
    integral_limit : float
        Bound of the integral [unit s].
    """

    name = "PI clipped-optimal"

    def __init__(self, kp, ki, signal="stroke_velocity", leak_s=1.0, integral_limit=1.0, limits: Limits = Limits()):
        super().__init__(limits)
        if signal not in SIGNALS:
            raise InputError(f"unknown signal {signal!r}; allowed: {SIGNALS}", source="controller", field="signal")
        self.kp, self.ki, self.signal = float(kp), float(ki), signal
        self.leak, self.bound = float(leak_s), float(integral_limit)
        self.reset()

    def reset(self):
        super().reset()
        self.integral = None

    def command(self, sensors):
        y = self.measure(sensors, self.signal)
        if getattr(sensors, "damper_force_N", None) is None:
            raise InputError("the clipped-optimal law needs the measured damper force (sensors.damper_force_N)",
                             source="controller", field="damper_force_N")
        f = np.asarray(sensors.damper_force_N, dtype=float)
        if self.integral is None:
            self.integral = np.zeros_like(y)
        dt = self.limits.dt
        self.integral = np.clip(self.integral * (1 - dt / self.leak) + y * dt, -self.bound, self.bound)
        demand = -(self.kp * y + self.ki * self.integral)
        return np.where((demand - f) * f > 0, self.limits.v_max, self.limits.v_min)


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

    def __init__(self, mode="on-off", gain=20.0, limits: Limits = Limits()):
        super().__init__(limits)
        if mode not in ("on-off", "continuous"):
            raise InputError(f"must be 'on-off' or 'continuous', got {mode!r}", source="controller", field="mode")
        if not (np.isfinite(gain) and gain > 0):
            raise InputError(f"must be a finite number > 0 [V s/m], got {gain!r}", source="controller", field="gain")
        self.mode, self.gain = mode, float(gain)
        self.name = f"skyhook {mode}"

    def command(self, sensors):
        v_abs = self.measure(sensors, "tub_velocity")
        v_rel = self.measure(sensors, "stroke_velocity")
        engaged = v_abs * v_rel > 0
        wanted = self.limits.v_max if self.mode == "on-off" else self.gain * np.abs(v_abs)
        return np.where(engaged, wanted, self.limits.v_min)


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

    def __init__(self, band_rpm=(60.0, 300.0), v_in=V_MAX, v_out=0.0, hysteresis_rpm=5.0, limits: Limits = Limits()):
        super().__init__(limits)
        low, high = (float(x) for x in band_rpm)
        if not (0 <= low < high):
            raise InputError(f"need 0 <= low < high [rpm], got {band_rpm!r}", source="controller", field="band_rpm")
        self.low, self.high, self.margin = low, high, float(hysteresis_rpm)
        self.v_in, self.v_out = float(v_in), float(v_out)
        self.reset()

    def reset(self):
        super().reset()
        self.inside = False

    def command(self, sensors):
        rpm = float(sensors.drum_speed_rpm)
        if self.inside:
            self.inside = self.low - self.margin <= rpm <= self.high + self.margin
        else:
            self.inside = self.low + self.margin <= rpm <= self.high - self.margin
        return np.full(len(sensors.stroke_m), self.v_in if self.inside else self.v_out)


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

    def __init__(self, threshold_m=0.004, v_in=V_MAX, v_out=0.0, decay_s=0.5, release=0.7, limits: Limits = Limits()):
        super().__init__(limits)
        if not (threshold_m > 0 and 0 < release <= 1 and decay_s > 0):
            raise InputError("need threshold_m > 0, decay_s > 0 and 0 < release <= 1", source="controller",
                             field="threshold_m")
        self.threshold, self.v_in, self.v_out = float(threshold_m), float(v_in), float(v_out)
        self.decay, self.release = float(decay_s), float(release)
        self.reset()

    def reset(self):
        super().reset()
        self.envelope = None
        self.on = None

    def command(self, sensors):
        amplitude = np.abs(self.measure(sensors, "stroke"))
        if self.envelope is None:
            self.envelope = amplitude.copy()
            self.on = np.zeros(amplitude.shape, dtype=bool)
        self.envelope = np.maximum(amplitude, self.envelope * np.exp(-self.limits.dt / self.decay))
        self.on = np.where(self.on, self.envelope > self.release * self.threshold, self.envelope > self.threshold)
        return np.where(self.on, self.v_in, self.v_out)
