"""Synthetic laboratory test programmes from an independent implementation of the Spencer et al. (1997) model.

This module deliberately does not import mrdesign's Bouc–Wen code (``mrdesign.damper.boucwen``,
``mrdesign.fit``): the damper equations are written out again here from the paper,

    F  = c1 ẏ + k1 (x − x0)
    ẏ  = (α z + c0 ẋ + k0 (x − y)) / (c0 + c1)
    ż  = −γ |ẋ − ẏ| z |z|^(n−1) − β (ẋ − ẏ) |z|^n + A (ẋ − ẏ)
    u̇  = −η (u − v),   α, c0, c1 linear in u,

and integrated by scipy's Radau (implicit Runge–Kutta of order 5, Hairer & Wanner) with its own finite-difference
Jacobian, at a tight tolerance, with the exact (analytic) motion of the rig and its command, and sampled at the
rig's rate. The "rig" then adds what a laboratory adds: displacement noise and quantisation (LVDT/encoder) and
a zero offset, velocity noise (or no velocity column), force-cell noise and offset, and a transient at the
start (the damper is at rest when the motion begins, the motion fades in over its first half cycle).

Reference: B.F. Spencer Jr., S.J. Dyke, M.K. Sain, J.D. Carlson, "Phenomenological model for magnetorheological
dampers", J. Eng. Mech. 123(3) (1997) 230-238 (equations and Table 1; Table 1 converted to SI below).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

# Spencer et al. (1997) Table 1 (N, cm, s, V) converted to SI by hand: N s/cm -> x100 N s/m, N/cm -> x100 N/m,
# cm -> x0.01 m, cm^-2 -> x1e4 m^-2.
SPENCER_SI = {
    "c0a": 2100.0,
    "c0b": 350.0,
    "k0": 4690.0,
    "c1a": 28300.0,
    "c1b": 295.0,
    "k1": 500.0,
    "x0": 0.143,
    "alpha_a": 14000.0,
    "alpha_b": 69500.0,
    "gamma": 3.63e6,
    "beta": 3.63e6,
    "A": 301.0,
    "n": 2.0,
    "eta": 190.0,
}


def spencer_rhs(p, x, xd, v):
    """The right-hand side (ẏ, ż, u̇) and force of Spencer's model as a function of the states, written out
    (``eta_fall`` in ``p``: the filter falls at that rate, the asymmetric extension)."""
    a_a, a_b, c0a, c0b, c1a, c1b = p["alpha_a"], p["alpha_b"], p["c0a"], p["c0b"], p["c1a"], p["c1b"]
    k0, k1, x0, gam, bet, aa, n, eta = p["k0"], p["k1"], p["x0"], p["gamma"], p["beta"], p["A"], p["n"], p["eta"]

    def rhs(state):
        y, z, u = state
        alpha = a_a + a_b * u
        c0 = c0a + c0b * u
        c1 = c1a + c1b * u
        ydot = (alpha * z + c0 * xd + k0 * (x - y)) / (c0 + c1)
        r = xd - ydot
        zdot = -gam * abs(r) * z * abs(z) ** (n - 1) - bet * r * abs(z) ** n + aa * r
        udot = -(eta if v >= u else p.get("eta_fall", eta)) * (u - v)
        return (ydot, zdot, udot), c1 * ydot + k1 * (x - x0)

    return rhs


@dataclass
class LabTest:
    """One rig test: a sinusoid of ``amplitude`` [m] at ``frequency`` [Hz], a command schedule.

    ``steps`` is a list of (time [s], voltage [V]) at which the command jumps (the command starts at ``voltage``).
    """

    name: str
    frequency: float
    amplitude: float
    voltage: float
    cycles: float = 3.0
    steps: list = field(default_factory=list)
    fade_in: bool = True

    @property
    def duration(self) -> float:
        """Length of the test [s]."""
        return self.cycles / self.frequency

    def command(self, t):
        v = np.full(np.shape(t), self.voltage, dtype=float)
        for ts, vs in self.steps:
            v = np.where(np.asarray(t) >= ts, vs, v)
        return v

    def motion_scalar(self, t):
        """Displacement [m] and velocity [m/s] at one time, plain floats (the integrator's inner loop)."""
        w = 2 * math.pi * self.frequency
        s, c = math.sin(w * t), math.cos(w * t)
        tr = 0.5 / self.frequency
        if not self.fade_in or t >= tr:
            return self.amplitude * s, self.amplitude * w * c
        ph = math.pi * max(t, 0.0) / tr
        env, denv = 0.5 * (1 - math.cos(ph)), 0.5 * math.pi / tr * math.sin(ph)
        return self.amplitude * env * s, self.amplitude * (denv * s + env * w * c)

    def motion(self, t):
        """Displacement [m] and velocity [m/s] of the rig (exact)."""
        w = 2 * np.pi * self.frequency
        t = np.asarray(t, dtype=float)
        s, c = np.sin(w * t), np.cos(w * t)
        if not self.fade_in:
            return self.amplitude * s, self.amplitude * w * c
        tr = 0.5 / self.frequency  # a half-cycle cosine fade-in of the amplitude
        env = np.where(t < tr, 0.5 * (1 - np.cos(np.pi * np.clip(t, 0, tr) / tr)), 1.0)
        denv = np.where(t < tr, 0.5 * np.pi / tr * np.sin(np.pi * np.clip(t, 0, tr) / tr), 0.0)
        return self.amplitude * env * s, self.amplitude * (denv * s + env * w * c)


def true_force(test: LabTest, t, p=SPENCER_SI, rtol=1e-8, method="Radau"):
    """Noise-free force [N] of the damper ``p`` at the sample times ``t`` (Radau, exact motion and command)."""
    t = np.asarray(t, dtype=float)
    breaks = [t[0]] + sorted(ts for ts, _ in test.steps if t[0] < ts < t[-1]) + [t[-1]]
    state = np.array([test.motion(t[0])[0], 0.0, float(test.command(t[0]))])
    force = np.empty_like(t)
    atol = [1e-10, 1e-10, 1e-10]
    for a, b in zip(breaks[:-1], breaks[1:]):  # the integrator restarts at every command step
        v = float(test.command(np.nextafter(a, np.inf)))

        def f(s, q, v=v):
            x, xd = test.motion_scalar(s)
            return spencer_rhs(p, x, xd, v)(q)[0]

        inside = (t >= a) & (t <= b) if b == breaks[-1] else (t >= a) & (t < b)
        sol = solve_ivp(
            f,
            (a, b),
            state,
            method=method,
            t_eval=t[inside],
            rtol=rtol,
            atol=atol,
            dense_output=True,
            max_step=0.25 / test.frequency / 10,
        )
        assert sol.success, sol.message
        for k, s in zip(np.flatnonzero(inside), np.reshape(sol.y, (3, -1)).T):
            force[k] = spencer_rhs(p, *test.motion_scalar(t[k]), v)(s)[1]
        state = sol.sol(b)
    return force


@dataclass(frozen=True)
class Sensors:
    """What the rig's sensors add. Noise levels as in the issue: 5 µm displacement noise, 1 µm quantisation,
    0.3 % velocity noise (of the test's peak velocity), 1.5 % force noise (of the test's peak force)."""

    rate: float = 2000.0
    x_noise: float = 5e-6
    x_quantum: float = 1e-6
    x_offset: float = 0.0
    v_noise: float = 0.003
    f_noise: float = 0.015
    f_offset: float = 0.0
    velocity_column: bool = True
    command_noise: float = 0.0  # V
    command_overshoot: float = 0.0  # V, the ringing at every switch (measured_command)


def run_programme(tests, sensors: Sensors = Sensors(), p=SPENCER_SI, seed=0, rtol=1e-8, method="Radau"):
    """A test table (columns test, t_s, x_m, [xdot_m_s,] F_N, V_V) as a rig would record it, and the truths.

    ``method`` is scipy's integrator: Radau, or LSODA for the long broadband records (7x faster there; the two
    agree to 1.4e-7 of the force range at rtol 1e-9 on a 0.5 s broadband record with 20 command switches).

    Returns
    -------
    table : pandas.DataFrame
    truth : dict  test name -> DataFrame with the exact t_s, x_m, xdot_m_s, F_N, V_V
    """
    rng = np.random.default_rng(seed)
    frames, truth = [], {}
    for test in tests:
        n = int(round(test.duration * sensors.rate)) + 1
        t = np.arange(n) / sensors.rate
        x, xd = test.motion(t)
        force = true_force(test, t, p, rtol, method)
        v = test.command(t)
        truth[test.name] = pd.DataFrame({"t_s": t, "x_m": x, "xdot_m_s": xd, "F_N": force, "V_V": v})
        frames.append(recorded_frame(test.name, t, x, xd, force, v, sensors, rng))
    return pd.concat(frames, ignore_index=True), truth


def recorded_frame(name, t, x, xd, force, v, sensors: Sensors, rng) -> pd.DataFrame:
    """One test as the rig's sensors record its exact motion, force and command (noise, quantisation, offsets)."""
    n = t.size
    xm = x + sensors.x_offset + rng.normal(0, sensors.x_noise, n)
    if sensors.x_quantum:
        xm = sensors.x_quantum * np.round(xm / sensors.x_quantum)
    frame = {"test": name, "t_s": t, "x_m": xm}
    if sensors.velocity_column:
        frame["xdot_m_s"] = xd + rng.normal(0, sensors.v_noise * np.abs(xd).max(), n)
    frame["F_N"] = force + sensors.f_offset + rng.normal(0, sensors.f_noise * np.abs(force).max(), n)
    if sensors.command_noise or sensors.command_overshoot:
        frame["V_V"] = measured_command(t, v, rng, sensors.command_noise, sensors.command_overshoot)
    else:
        frame["V_V"] = v
    return pd.DataFrame(frame)


# The programme: 12 fitting tests, 0-2.25 V, 0.5-1.5 cm, 1-5 Hz; held-out tests at other amplitudes,
# frequencies and voltages.
FIT_SINES = ((1.0, 0.015), (2.5, 0.010), (5.0, 0.005))
FIT_VOLTAGES = (0.0, 0.75, 1.5, 2.25)
HELD_OUT = ((1.5, 0.0125, 0.375), (3.0, 0.0075, 1.125), (4.0, 0.006, 1.875), (2.0, 0.012, 2.25), (3.5, 0.008, 0.0))


def fit_programme(cycles=3.0):
    return [LabTest(f"fit_{v:g}V_{f:g}Hz_{1e3 * a:g}mm", f, a, v, cycles) for v in FIT_VOLTAGES for f, a in FIT_SINES]


def held_out_programme(cycles=3.0):
    return [LabTest(f"held_{v:g}V_{f:g}Hz_{1e3 * a:g}mm", f, a, v, cycles) for f, a, v in HELD_OUT]


def step_programme():
    """Command steps within a 2.5 Hz, 1 cm test (how labs measure response time): 0 -> 2.25 -> 0.75 V, and
    2.25 -> 0 -> 1.5 V, steps placed at different phases of the stroke and between samples (a recorded step is
    located only to within a sample interval: 0.5 ms at 2 kHz is ~10 % of 1/η)."""
    return [
        LabTest("step_up_down", 2.5, 0.010, 0.0, 3.0, steps=[(0.53037, 2.25), (0.93021, 0.75)]),
        LabTest("step_down_up", 2.5, 0.010, 2.25, 3.0, steps=[(0.47011, 0.0), (0.87029, 1.5)]),
    ]


@dataclass
class BroadbandTest:
    """A characterisation record as labs publish them (issue 22): a random displacement of ``bandwidth`` [Hz]
    (a sum of sines of random phase, flat in velocity from 0.5 Hz to the bandwidth, scaled to ``amplitude`` [m]
    peak), the command switched at random between 0 and ``v_on`` [V] about ``switch_rate`` times a second.

    It offers the interface of :class:`LabTest` that :func:`true_force` and :func:`run_programme` use.
    """

    name: str
    duration: float = 2.0
    amplitude: float = 0.006
    bandwidth: float = 50.0
    v_on: float = 2.25
    switch_rate: float = 40.0
    seed: int = 0
    components: int = 60
    fade_in: bool = True

    def __post_init__(self):
        rng = np.random.default_rng(self.seed)
        self._f = np.sort(rng.uniform(0.5, self.bandwidth, self.components))
        self._phase = rng.uniform(0, 2 * np.pi, self.components)
        self._amp = 1.0 / self._f  # a flat velocity spectrum
        t = np.linspace(0, self.duration, int(200 * self.duration * self.bandwidth))
        self._amp *= self.amplitude / np.max(np.abs(self._raw(t)[0]))
        gaps = rng.exponential(1.0 / self.switch_rate, int(3 * self.switch_rate * self.duration) + 10)
        times = np.cumsum(gaps)
        times = times[times < self.duration]
        self.steps = [(float(s), self.v_on * (k % 2 == 0)) for k, s in enumerate(times)]
        self.frequency = self.bandwidth  # the integrator's step limit (true_force) follows the fastest motion
        self.voltage = 0.0

    def _raw(self, t):
        arg = 2 * np.pi * np.multiply.outer(np.asarray(t, dtype=float), self._f) + self._phase
        return np.sin(arg) @ self._amp, np.cos(arg) @ (2 * np.pi * self._f * self._amp)

    def command(self, t):
        v = np.zeros(np.shape(t))
        for ts, vs in self.steps:
            v = np.where(np.asarray(t) >= ts, vs, v)
        return v

    def motion(self, t):
        """Displacement [m] and velocity [m/s] (exact); faded in over the first 0.1 s."""
        t = np.asarray(t, dtype=float)
        x, xd = self._raw(t)
        if not self.fade_in:
            return x, xd
        tr = 0.1
        env = np.where(t < tr, 0.5 * (1 - np.cos(np.pi * np.clip(t, 0, tr) / tr)), 1.0)
        denv = np.where(t < tr, 0.5 * np.pi / tr * np.sin(np.pi * np.clip(t, 0, tr) / tr), 0.0)
        return env * x, denv * x + env * xd

    def motion_scalar(self, t):
        """:meth:`motion` at one time, plain floats (the integrator's inner loop)."""
        x, xd = self._raw(t)
        if not self.fade_in or t >= 0.1:
            return float(x), float(xd)
        ph = math.pi * max(t, 0.0) / 0.1
        env, denv = 0.5 * (1 - math.cos(ph)), 0.5 * math.pi / 0.1 * math.sin(ph)
        return float(env * x), float(denv * x + env * xd)


def measured_command(t, v, rng, noise=0.01, overshoot=0.43, settle=1.5e-3):
    """A command channel as a DAQ records it: every switch rings (a damped oscillation of ``overshoot`` [V]
    decaying over ``settle`` [s], so it dips below 0 and rises above the top level) and noise [V] on top."""
    measured = v + rng.normal(0, noise, t.size)
    edges = np.flatnonzero(np.diff(v) != 0) + 1
    for k in edges:
        jump = v[k] - v[k - 1]
        s = t[k:] - t[k]
        ring = overshoot * np.sign(jump) * np.exp(-s / (settle / 3)) * np.cos(2 * np.pi * s / settle)
        ring[s > 3 * settle] = 0.0
        measured[k:] += ring * (np.abs(jump) > 0)
    return measured


def with_faults(table, saturate_N=None, spikes=(), held=(), gap=None, seed=0):
    """A recorded test table with sensor faults added (issue 22), and the times [s] each fault covers.

    ``saturate_N``: the load cell clips at +-this full scale; ``spikes``: (time [s], column, size) single-sample
    outliers; ``held``: (start [s], stop [s], column) spans where the channel holds its last value (a dropout);
    ``gap``: (start [s], stop [s]) samples missing from the record.
    """
    out = table.copy()
    t = out["t_s"].to_numpy()
    if saturate_N is not None:
        out["F_N"] = np.clip(out["F_N"], -saturate_N, saturate_N)
    for ts, column, size in spikes:
        k = int(np.argmin(np.abs(t - ts)))
        out.loc[out.index[k], column] += size
    for a, b, column in held:
        inside = (t >= a) & (t < b)
        k = int(np.flatnonzero(inside)[0])
        out.loc[inside, column] = out[column].iloc[k - 1]
    if gap is not None:
        out = out[(t < gap[0]) | (t >= gap[1])].reset_index(drop=True)
    return out


def sines_record(truth, seed, duration=1.5, rate=3000.0, motion_lag_s=0.0, noise=0.01):
    """A broadband record of the damper ``truth`` from the independent model (tests/spencer_reference.py, RK4 to
    1e-5 of the force range): x a sum of 12 sines of 2-45 Hz (+-6 mm), the command switched between 0 and 2.25 V
    at random about 40 times a second, ``noise`` force noise (of its range); no velocity column, the mrdesign
    test-table columns. ``motion_lag_s`` [s]: the x channel records the motion that late (a transducer's signal
    conditioning delay), x_recorded(t) = x(t - lag), exactly (the sines evaluated there)."""
    import spencer_reference

    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / rate)
    freq, phase = rng.uniform(2.0, 45.0, 12), rng.uniform(0, 2 * np.pi, 12)
    amp = 1.5e-3 / np.sqrt(freq / 10.0)

    def motion(at):
        arg = 2 * np.pi * freq[:, None] * at + phase[:, None]
        return np.sum(amp[:, None] * np.sin(arg), axis=0), np.sum(
            (amp * 2 * np.pi * freq)[:, None] * np.cos(arg), axis=0
        )

    x, xdot = motion(t)
    switches = np.sort(rng.uniform(0, duration, int(40 * duration)))
    v = 2.25 * (np.searchsorted(switches, t) % 2)
    force = spencer_reference.model_force(truth, t, x, xdot, v)
    force = force + noise * np.ptp(force) * rng.standard_normal(t.size)
    x_recorded = motion(t - motion_lag_s)[0] if motion_lag_s else x
    return pd.DataFrame({"test": f"rec{seed}", "t_s": t, "x_m": x_recorded, "F_N": force, "V_V": v})
