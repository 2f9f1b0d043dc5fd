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
    """The right-hand side (ẏ, ż, u̇) and force of Spencer's model as a function of the states, written out."""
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
        udot = -eta * (u - v)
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


def true_force(test: LabTest, t, p=SPENCER_SI, rtol=1e-8):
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
            method="Radau",
            t_eval=t[inside],
            rtol=rtol,
            atol=atol,
            dense_output=True,
            max_step=0.25 / test.frequency / 10,
        )
        assert sol.success, sol.message
        for k, s in zip(np.flatnonzero(inside), sol.y.T):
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


def run_programme(tests, sensors: Sensors = Sensors(), p=SPENCER_SI, seed=0, rtol=1e-8):
    """A test table (columns test, t_s, x_m, [xdot_m_s,] F_N, V_V) as a rig would record it, and the truths.

    Returns
    -------
    table : pandas.DataFrame
    truth : dict  test name -> DataFrame with the exact t_s, x_m, xdot_m_s, F_N, V_V
    """
    rng = np.random.default_rng(seed)
    frames, truth = [], {}
    for test in tests:
        n = int(round(test.cycles / test.frequency * sensors.rate)) + 1
        t = np.arange(n) / sensors.rate
        x, xd = test.motion(t)
        force = true_force(test, t, p, rtol)
        v = test.command(t)
        truth[test.name] = pd.DataFrame({"t_s": t, "x_m": x, "xdot_m_s": xd, "F_N": force, "V_V": v})
        xm = x + sensors.x_offset + rng.normal(0, sensors.x_noise, n)
        if sensors.x_quantum:
            xm = sensors.x_quantum * np.round(xm / sensors.x_quantum)
        frame = {"test": test.name, "t_s": t, "x_m": xm}
        if sensors.velocity_column:
            frame["xdot_m_s"] = xd + rng.normal(0, sensors.v_noise * np.abs(xd).max(), n)
        frame["F_N"] = force + sensors.f_offset + rng.normal(0, sensors.f_noise * np.abs(force).max(), n)
        frame["V_V"] = v
        frames.append(pd.DataFrame(frame))
    return pd.concat(frames, ignore_index=True), truth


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
