"""An independent implementation of the modified Bouc-Wen model of Spencer et al. (1997), to score fits with.

It imports nothing from mrdesign. Spencer, Dyke, Sain, Carlson, "Phenomenological model for magnetorheological
dampers", J. Eng. Mech. 123(3) (1997) 230-238:

    F = c1 ẏ + k1 (x - x0);  ẏ = (α z + c0 ẋ + k0 (x - y)) / (c0 + c1);
    ż = -γ |ẋ - ẏ| z |z|^(n-1) - β (ẋ - ẏ) |z|^n + A (ẋ - ẏ);  u̇ = -η (u - v);  α, c0, c1 = a + b u,

with the asymmetric command filter's fall rate ``eta_fall`` when a parameter set has one, the filter's rate held
within ±``slew_rate`` [V/s] when a set has one (u̇ = clip(-η (u - v), -r, r): a driver's slew limit), and the
preload written
either as x0 [m] or as mrdesign writes it, f0 = k1 x0 [N]. Two integrations: scipy's LSODA (`model_force_scipy`,
the reference; slow: a python right-hand side and a kink of the inputs at every sample) and a compiled classic
Runge-Kutta of order 4 (`model_force`) with fixed substeps inside each sample interval, where the inputs are
linear (no kink inside a step), the substeps doubled until the force changes by less than 1e-5 of its range. On
2 s of the NEES record ranran_50 the two agree to 1.2e-6 of the force range (Spencer's Table 1 set; 4.7e-7 for a
fitted set).
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.integrate import solve_ivp

# Spencer, Dyke, Sain, Carlson, "Phenomenological model for magnetorheological dampers", J. Eng. Mech. 123(3)
# (1997) 230-238, Table 1, converted here to SI (N s/cm x100, N/cm x100, cm x0.01, cm^-2 x1e4).
PUBLISHED = {
    "spencer1997": {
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
}
MODEL_KEYS = set(PUBLISHED["spencer1997"]) | {"eta_fall", "slew_rate", "f0", "v_min", "v_max"}


def hysteretic_force(p: dict, v: float) -> float:
    """alpha(v) z_max [N] with z_max = (A / (gamma + beta))^(1/n): the hysteretic force a fit identifies (alpha,
    gamma and beta alone trade against each other), at command ``v`` [V]."""
    return (p["alpha_a"] + p["alpha_b"] * v) * (p["A"] / (p["gamma"] + p["beta"])) ** (1 / p["n"])


def _law_vector(p: dict) -> np.ndarray:
    unknown = set(p) - MODEL_KEYS
    if unknown:
        raise ValueError(f"parameter set has model terms this scorer does not implement: {sorted(unknown)}")
    f_const = -p["f0"] if "f0" in p else -p["k1"] * p["x0"]  # mrdesign writes the preload f0 = k1 x0
    keys = ("alpha_a", "alpha_b", "c0a", "c0b", "c1a", "c1b", "k0", "k1", "gamma", "beta", "A", "n", "eta")
    return np.array([p[k] for k in keys] + [p.get("eta_fall", p["eta"]), f_const, p.get("slew_rate", np.inf)], float)


@numba.njit(cache=True)
def _rates(y, z, u, xs, xds, vs, law):
    a_a, a_b, c0a, c0b, c1a, c1b, k0, _, gam, bet, big_a, n, eta_up, eta_down, _, slew = law
    c = c0a + c0b * u + c1a + c1b * u
    yd = ((a_a + a_b * u) * z + (c0a + c0b * u) * xds + k0 * (xs - y)) / c
    r = xds - yd
    az = abs(z)
    zd = -gam * abs(r) * z * az ** (n - 1.0) - bet * r * az**n + big_a * r
    ud = -(eta_up if vs >= u else eta_down) * (u - vs)
    if ud > slew:
        ud = slew
    elif ud < -slew:
        ud = -slew
    return yd, zd, ud


@numba.njit(cache=True)
def _rk4(t, x, xd, v, law, substeps):
    y, z, u = x[0], 0.0, v[0]
    out = np.empty((t.size, 3))
    out[0, 0], out[0, 1], out[0, 2] = y, z, u
    for k in range(t.size - 1):
        h = (t[k + 1] - t[k]) / substeps
        dx, dd, dv = x[k + 1] - x[k], xd[k + 1] - xd[k], v[k + 1] - v[k]
        for j in range(substeps):
            w0, wm, w1 = j / substeps, (j + 0.5) / substeps, (j + 1.0) / substeps
            a1, b1, c1 = _rates(y, z, u, x[k] + w0 * dx, xd[k] + w0 * dd, v[k] + w0 * dv, law)
            xm, dm, vm = x[k] + wm * dx, xd[k] + wm * dd, v[k] + wm * dv
            a2, b2, c2 = _rates(y + 0.5 * h * a1, z + 0.5 * h * b1, u + 0.5 * h * c1, xm, dm, vm, law)
            a3, b3, c3 = _rates(y + 0.5 * h * a2, z + 0.5 * h * b2, u + 0.5 * h * c2, xm, dm, vm, law)
            a4, b4, c4 = _rates(
                y + h * a3, z + h * b3, u + h * c3, x[k] + w1 * dx, xd[k] + w1 * dd, v[k] + w1 * dv, law
            )
            y += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            z += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            u += h / 6.0 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
        out[k + 1, 0], out[k + 1, 1], out[k + 1, 2] = y, z, u
    return out


def _force(states, x, xd, law):
    a_a, a_b, c0a, c0b, c1a, c1b, k0, k1 = law[:8]
    y, z, u = states.T
    yd = ((a_a + a_b * u) * z + (c0a + c0b * u) * xd + k0 * (x - y)) / (c0a + c0b * u + c1a + c1b * u)
    return (c1a + c1b * u) * yd + k1 * x + law[14]


def model_force(p: dict, t, x, xd, v, tolerance=1e-5) -> np.ndarray:
    """Force [N] of the model ``p`` at the times ``t`` [s], driven by x [m], ẋ [m/s] and the command v [V]
    (linear between the samples), from rest (y = x, z = 0, u = v) at t[0]: compiled RK4 (see above)."""
    law = _law_vector(p)
    substeps, previous = 8, None
    while True:
        force = _force(_rk4(t, x, xd, v, law, substeps), x, xd, law)
        if previous is not None and np.all(np.isfinite(force)):
            if np.max(np.abs(force - previous)) <= tolerance * np.ptp(force):
                return force
        if substeps >= 512:
            raise RuntimeError(f"RK4 did not settle at {substeps} substeps per sample")
        previous, substeps = force, 2 * substeps


def model_force_scipy(p: dict, t, x, xd, v) -> np.ndarray:
    """The same force by scipy's LSODA (rtol 1e-8, steps no longer than a sample): the reference `model_force` is checked against (tests/test_fit_mismatch.py)."""
    law = _law_vector(p)
    rate = (t.size - 1) / (t[-1] - t[0])

    def rhs(s, q):
        k = min(max(int((s - t[0]) * rate), 0), t.size - 2)
        while k > 0 and t[k] > s:
            k -= 1
        while k < t.size - 2 and t[k + 1] < s:
            k += 1
        w = (s - t[k]) / (t[k + 1] - t[k])
        xs, xds, vs = ((1 - w) * a[k] + w * a[k + 1] for a in (x, xd, v))
        return _rates(q[0], q[1], q[2], xs, xds, vs, law)

    opts = dict(method="LSODA", t_eval=t, rtol=1e-8, atol=[1e-11, 1e-10, 1e-9], max_step=1.0 / rate)
    sol = solve_ivp(rhs, (t[0], t[-1]), [x[0], 0.0, v[0]], **opts)
    if not sol.success:
        raise RuntimeError(f"independent integration failed: {sol.message}")
    return _force(sol.y.T, x, xd, law)


def nrmse(model, measured) -> float:
    """RMS(model - measured) / peak-to-peak measured [-] (issue 22's measure)."""
    return float(np.sqrt(np.mean((model - measured) ** 2)) / np.ptp(measured))
