"""Force-element laws (compiled): linear spring, Kelvin–Voigt foot, elasto-plastic LuGre friction, Hunt–Crossley
contact. Each returns forces and the elastic part, so the model can book the absorbed power. The dampers' Spencer
Bouc–Wen law is the damper stage's own kernel (`mrdesign.damper.boucwen.damper_rates`).

References
----------
C. Canudas de Wit, H. Olsson, K.J. Åström, P. Lischinsky, IEEE Trans. Autom. Control 40(3) (1995) 419-425 (LuGre);
P. Dupont, V. Hayward, B. Armstrong, F. Altpeter, IEEE Trans. Autom. Control 47(5) (2002) 787-792 (elasto-plastic).
K.H. Hunt, F.R.E. Crossley, J. Appl. Mech. 42(2) (1975) 440-445; H.M. Lankarani, P.E. Nikravesh, J. Mech. Des.
112(3) (1990) 369-376 (contact with hysteresis damping).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..numba_cache import KERNEL_OPTIONS


@njit(**KERNEL_OPTIONS)
def hunt_crossley(
    stiffness: float, exponent: float, alpha: float, delta: float, delta_dot: float
) -> tuple[float, float]:
    """Contact force F = K δⁿ (1 + 3/2 α δ̇) for penetration δ > 0 [m], never pulling; returns (F, K δⁿ) [N]."""
    if delta <= 0.0:
        return 0.0, 0.0
    elastic = stiffness * delta**exponent
    force = elastic * (1.0 + 1.5 * alpha * delta_dot)
    return max(force, 0.0), elastic


@njit(**KERNEL_OPTIONS)
def foot_normal(stiffness: float, damping: float, delta: float, delta_dot: float) -> tuple[float, float]:
    """Kelvin–Voigt floor contact F = k δ + c δ̇ for δ > 0 [m], unilateral (lift-off, never pulling);
    returns (F, k δ) [N]."""
    if delta <= 0.0:
        return 0.0, 0.0
    elastic = stiffness * delta
    return max(elastic + damping * delta_dot, 0.0), elastic


@njit(**KERNEL_OPTIONS)
def lugre_rate(
    mu_s: float,
    mu_k: float,
    v_stribeck: float,
    sigma0: float,
    breakaway: float,
    vx: float,
    vz: float,
    zx: float,
    zz: float,
) -> tuple[float, float]:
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
    zn = np.sqrt(zx * zx + zz * zz)
    if zx * vx + zz * vz <= 0.0 or zn <= breakaway * min(mu_s, mu_k) / sigma0:
        return vx, vz  # α = 0, known without g (g >= min(μs, μk)): the usual case of a standing foot
    speed = np.sqrt(vx * vx + vz * vz)
    g = mu_k + (mu_s - mu_k) * np.exp(-((speed / v_stribeck) ** 2))
    z_ss = g / sigma0
    z_ba = breakaway * z_ss
    if zn <= z_ba:
        alpha = 0.0
    elif zn >= z_ss:
        alpha = 1.0
    else:
        alpha = 0.5 * np.sin(np.pi * (zn - 0.5 * (z_ss + z_ba)) / (z_ss - z_ba)) + 0.5
    k = alpha * sigma0 * speed / g
    return vx - k * zx, vz - k * zz


def spring_energy(stiffness: float, free_length: float, length: float) -> float:
    """Elastic energy ½ k (L − L0)² of a linear spring [J]."""
    return 0.5 * stiffness * (length - free_length) ** 2
