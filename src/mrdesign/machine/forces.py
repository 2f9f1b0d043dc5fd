"""Force-element laws (compiled): linear spring, Spencer Bouc–Wen damper, Kelvin–Voigt foot, elasto-plastic LuGre friction,
Hunt–Crossley contact. Each returns forces and the elastic part, so the model can book the absorbed power.

References
----------
B.F. Spencer Jr., S.J. Dyke, M.K. Sain, J.D. Carlson, J. Eng. Mech. 123(3) (1997) 230-238 (modified Bouc–Wen).
C. Canudas de Wit, H. Olsson, K.J. Åström, P. Lischinsky, IEEE Trans. Autom. Control 40(3) (1995) 419-425 (LuGre);
P. Dupont, V. Hayward, B. Armstrong, F. Altpeter, IEEE Trans. Autom. Control 47(5) (2002) 787-792 (elasto-plastic).
K.H. Hunt, F.R.E. Crossley, J. Appl. Mech. 42(2) (1975) 440-445; H.M. Lankarani, P.E. Nikravesh, J. Mech. Des.
112(3) (1990) 369-376 (contact with hysteresis damping).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Order of the Bouc–Wen parameters in the compiled parameter vector (names as in mrdesign.damper.boucwen).
BOUCWEN_ORDER = ("c0a", "c0b", "k0", "c1a", "c1b", "k1", "x0", "alpha_a", "alpha_b", "gamma", "beta", "A", "n", "eta")


@njit(cache=True)
def boucwen_rates(bw, y, z, u, x, xdot, v):
    """Spencer et al. (1997) modified Bouc–Wen model: (ẏ [m/s], ż [m/s], u̇ [V/s], F [N]).

    ``bw`` holds the parameters in :data:`BOUCWEN_ORDER`; F > 0 resists a positive (extending) piston velocity.
    Same equations as :func:`mrdesign.damper.boucwen.state_rates` (checked to round-off by the tests).
    """
    c0 = bw[0] + bw[1] * u
    c1 = bw[3] + bw[4] * u
    alpha = bw[7] + bw[8] * u
    ydot = (alpha * z + c0 * xdot + bw[2] * (x - y)) / (c0 + c1)
    rel = xdot - ydot
    az = abs(z)
    n = bw[12]
    if n == 2.0:  # the published exponent: avoid pow in the hot loop
        zdot = -bw[9] * abs(rel) * z * az - bw[10] * rel * az * az + bw[11] * rel
    else:
        zdot = -bw[9] * abs(rel) * z * az ** (n - 1.0) - bw[10] * rel * az ** n + bw[11] * rel
    udot = -bw[13] * (u - v)
    force = c1 * ydot + bw[5] * (x - bw[6])
    return ydot, zdot, udot, force


@njit(cache=True)
def boucwen_zdot(bw, y, z, u, x, xdot):
    """ż [m/s] of the Spencer et al. (1997) model and its partial derivative ∂ż/∂z [1/s] at fixed x, ẋ, y, u.

    The derivative counts the dependence of the relative velocity ẋ − ẏ on z through ẏ; it is what an implicit
    treatment of the (stiff) z equation needs (:mod:`.integrator`).
    """
    c = bw[0] + bw[1] * u + bw[3] + bw[4] * u
    alpha = bw[7] + bw[8] * u
    ydot = (alpha * z + (bw[0] + bw[1] * u) * xdot + bw[2] * (x - y)) / c
    rel = xdot - ydot
    drel = -alpha / c
    az = abs(z)
    n = bw[12]
    sr = 1.0 if rel > 0.0 else -1.0 if rel < 0.0 else 0.0
    sz = 1.0 if z > 0.0 else -1.0 if z < 0.0 else 0.0
    if n == 2.0:
        p1, p0 = az, z * az          # |z|^(n-1), z |z|^(n-1)
        pn = az * az                 # |z|^n
        dp0, dpn = 2.0 * az, 2.0 * z  # d(z|z|^(n-1))/dz, d(|z|^n)/dz
    else:
        p1 = az ** (n - 1.0)
        p0 = z * p1
        pn = az * p1
        dp0 = n * p1
        dpn = n * p1 * sz
    zdot = -bw[9] * abs(rel) * p0 - bw[10] * rel * pn + bw[11] * rel
    dzdot = (-bw[9] * (sr * drel * p0 + abs(rel) * dp0) - bw[10] * (drel * pn + rel * dpn) + bw[11] * drel)
    return zdot, dzdot


@njit(cache=True)
def boucwen_relative_velocity(bw, y, z, u, x, xdot):
    """ẋ − ẏ [m/s]: the rate that drives the hysteretic variable z; where it changes sign, ż has a kink."""
    c0 = bw[0] + bw[1] * u
    ydot = ((bw[7] + bw[8] * u) * z + c0 * xdot + bw[2] * (x - y)) / (c0 + bw[3] + bw[4] * u)
    return xdot - ydot


@njit(cache=True)
def hunt_crossley(stiffness, exponent, alpha, delta, delta_dot):
    """Contact force F = K δⁿ (1 + 3/2 α δ̇) for penetration δ > 0 [m], never pulling; returns (F, K δⁿ) [N]."""
    if delta <= 0.0:
        return 0.0, 0.0
    elastic = stiffness * delta ** exponent
    force = elastic * (1.0 + 1.5 * alpha * delta_dot)
    return max(force, 0.0), elastic


@njit(cache=True)
def foot_normal(stiffness, damping, delta, delta_dot):
    """Kelvin–Voigt floor contact F = k δ + c δ̇ for δ > 0 [m], unilateral (lift-off, never pulling);
    returns (F, k δ) [N]."""
    if delta <= 0.0:
        return 0.0, 0.0
    elastic = stiffness * delta
    return max(elastic + damping * delta_dot, 0.0), elastic


@njit(cache=True)
def lugre_rate(mu_s, mu_k, v_stribeck, sigma0, breakaway, vx, vz, zx, zz):
    """Elasto-plastic LuGre bristle rate in the floor plane: ż = v − α(z, v) σ0 |v| z / g(v),
    g = μk + (μs − μk) exp(−(|v|/vs)²).

    α = 0 while the bristle is within its breakaway deflection z_ba = ``breakaway`` · g/σ0 or unloading (z·v ≤ 0),
    rising smoothly to 1 at the sliding deflection z_ss = g/σ0 (Dupont et al. 2002): below breakaway the contact is a
    pure spring, so an oscillating load smaller than the friction limit does not make the machine creep (the plain
    LuGre model, α ≡ 1, drifts under such loads). Returns (ż_x, ż_z) [m/s]; zero when friction is off (μs = 0).

    References
    ----------
    P. Dupont, V. Hayward, B. Armstrong, F. Altpeter, "Single state elastoplastic friction models", IEEE Trans.
    Autom. Control 47(5) (2002) 787-792.
    """
    if mu_s <= 0.0:
        return 0.0, 0.0
    speed = np.sqrt(vx * vx + vz * vz)
    g = mu_k + (mu_s - mu_k) * np.exp(-(speed / v_stribeck) ** 2)
    z_ss = g / sigma0
    z_ba = breakaway * z_ss
    zn = np.sqrt(zx * zx + zz * zz)
    if zx * vx + zz * vz <= 0.0 or zn <= z_ba:
        alpha = 0.0
    elif zn >= z_ss:
        alpha = 1.0
    else:
        alpha = 0.5 * np.sin(np.pi * (zn - 0.5 * (z_ss + z_ba)) / (z_ss - z_ba)) + 0.5
    k = alpha * sigma0 * speed / g
    return vx - k * zx, vz - k * zz


def spring_energy(stiffness, free_length, length):
    """Elastic energy ½ k (L − L0)² of a linear spring [J]."""
    return 0.5 * stiffness * (length - free_length) ** 2
