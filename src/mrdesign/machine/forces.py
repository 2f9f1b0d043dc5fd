"""Force-element laws (compiled): linear spring, Spencer Bouc–Wen damper, Kelvin–Voigt foot, LuGre friction,
Hunt–Crossley contact. Each returns forces and the elastic part, so the model can book the absorbed power.

References
----------
B.F. Spencer Jr., S.J. Dyke, M.K. Sain, J.D. Carlson, J. Eng. Mech. 123(3) (1997) 230-238 (modified Bouc–Wen).
C. Canudas de Wit, H. Olsson, K.J. Åström, P. Lischinsky, IEEE Trans. Autom. Control 40(3) (1995) 419-425 (LuGre).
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
def lugre_rate(mu_s, mu_k, v_stribeck, sigma0, vx, vz, zx, zz):
    """LuGre bristle rate ż = v − σ0 |v| z / g(v), g = μk + (μs − μk) exp(−(|v|/vs)²), in the floor plane.

    Returns (ż_x, ż_z) [m/s]; zero when friction is switched off (μs = 0).
    """
    if mu_s <= 0.0:
        return 0.0, 0.0
    speed = np.sqrt(vx * vx + vz * vz)
    g = mu_k + (mu_s - mu_k) * np.exp(-(speed / v_stribeck) ** 2)
    k = sigma0 * speed / g
    return vx - k * zx, vz - k * zz


def spring_energy(stiffness, free_length, length):
    """Elastic energy ½ k (L − L0)² of a linear spring [J]."""
    return 0.5 * stiffness * (length - free_length) ** 2
