"""Pressure-driven flow of an MR fluid through the annular gap of a piston, treated as parallel plates.

All functions take the volume flow ``Q`` [m³/s] through a gap of height ``g`` [m] and width ``w`` [m]
(the perimeter 2πR_m of an annulus of mean radius R_m) and return pressure gradients [Pa/m] or drops [Pa].
They are vectorised over ``Q`` and the yield stress ``tau_y`` [Pa], and odd in ``Q``; at ``Q = 0`` the
gradient is 0 (the fluid is at rest, the pressure anywhere within the yield band).

Models
------
- Newtonian (off state): plane Poiseuille flow, dP/dx = 12 η Q / (w g³).
- Bingham plastic, exact: the plug of thickness δ = 2τy/P′ moves rigidly; P′ is the root of the cubic
  P′³ − (12ηQ/(w g³) + 3τy/g) P′² + 4τy³/g³ = 0 with 0 < δ ≤ g (Phillips 1969; Wereley & Pang 1998,
  Smart Mater. Struct. 7, 732–743, eq. 10).
- Engineering approximation: ΔP = 12ηQL/(w g³) + c τy L_a/g, c = 2.07 + 12Qη/(12Qη + 0.8πR_m g² τy)
  (Yang, Spencer, Carlson & Sain 2002, "Large-scale MR fluid dampers: modeling and dynamic performance
  considerations", Eng. Struct. 24, 309–323).
- Herschel–Bulkley, τ = τy + K|γ̇|^m (shear thinning for m < 1; Bingham at m = 1, K = η). The flow rate
  per unit width at a gradient G follows in closed form by integrating the wall-to-plug shear rate
  (Wang & Gordaninejad 1999, J. Intell. Mater. Syst. Struct. 10, 601–608, in the slit limit):
  q = 2 K^(−1/m) / G² · [S^(2+1/m)/(2+1/m) + τy S^(1+1/m)/(1+1/m)], S = G g/2 − τy ≥ 0,
  inverted for G by a bracketing root finder.

The annulus is treated as plates, which holds for g ≪ R_m; `plate_model_error` gives the error of
that approximation for Newtonian flow against the exact annular Poiseuille solution, and
`check_plate_approximation` warns when g/R_m > 0.1.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import elementwise

MAX_GAP_TO_RADIUS = 0.1
"""Largest gap height / mean radius for which the annulus is treated as plates without a warning [-]."""


def _odd(Q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    Q = np.asarray(Q, dtype=np.float64)
    return np.sign(Q), np.abs(Q)


def newtonian_gradient(Q: ArrayLike, eta: float, w: float, g: float) -> NDArray[np.float64]:
    """Pressure gradient of Newtonian plane Poiseuille flow, 12 η Q / (w g³) [Pa/m].

    Parameters
    ----------
    Q : array_like
        Volume flow [m³/s].
    eta : float
        Viscosity [Pa s].
    w, g : float
        Gap width (perimeter) and height [m].
    """
    return 12.0 * eta * np.asarray(Q, dtype=np.float64) / (w * g**3)


def plug_fraction(Q: ArrayLike, tau_y: ArrayLike, eta: float, w: float, g: float) -> NDArray[np.float64]:
    """Plug thickness as a fraction of the gap, δ/g [-] (1 when the fluid is at rest).

    With ε = g²τy/(6ηq), q = |Q|/w, the plug cubic becomes φ(d) = ε(1 − 3d/2 + d³/2) − d = 0 for
    d = δ/g in [0, 1]. φ is decreasing and convex there with φ(0) = ε ≥ 0 and φ(1) = −1, so Newton's
    method from d = 0 converges monotonically, also for τy → 0 (d → 0, Newtonian) and q → 0 (d → 1).

    Parameters
    ----------
    Q : array_like
        Volume flow [m³/s].
    tau_y : array_like
        Yield stress [Pa] (broadcast with ``Q``).
    eta : float
        Plastic viscosity [Pa s].
    w, g : float
        Gap width (perimeter) and height [m].
    """
    q = np.abs(np.asarray(Q, dtype=np.float64)) / w
    q, tau_y = np.broadcast_arrays(q, np.asarray(tau_y, dtype=np.float64))
    flowing = q > 0
    eps = np.where(flowing, g**2 * tau_y / (6.0 * eta * np.where(flowing, q, 1.0)), 0.0)
    d = np.zeros_like(eps)
    for _ in range(100):
        # factored forms: 1 - 3d/2 + d³/2 = (1 - d)²(1 + d/2) keeps precision near d = 1
        step = (eps * (1 - d) ** 2 * (1 + d / 2) - d) / (-1.5 * eps * (1 - d) * (1 + d) - 1)
        d = d - step
        if np.all(np.abs(step) <= 1e-14 * np.maximum(d, 1e-300)):
            break
    else:  # pragma: no cover - monotone Newton on a convex function; < 40 steps in practice
        raise RuntimeError("plug cubic did not converge")
    return np.where(flowing, d, 1.0)


def bingham_gradient(Q: ArrayLike, tau_y: ArrayLike, eta: float, w: float, g: float) -> NDArray[np.float64]:
    """Pressure gradient [Pa/m] of Bingham-plastic flow between plates, exact.

    From the plug fraction d = δ/g, P′ = 12ηQ/(w g³) / ((1 − d)²(1 + d/2)) (Buckingham's slit relation),
    which equals 2τy/δ and is the root of the plug cubic of the module docstring. The parameters are
    those of `plug_fraction`.
    """
    d = plug_fraction(Q, tau_y, eta, w, g)
    Q = np.asarray(Q, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = newtonian_gradient(Q, eta, w, g) / ((1 - d) ** 2 * (1 + d / 2))
    return np.where(Q != 0, p, 0.0)


def herschel_bulkley_flow(G: ArrayLike, tau_y: ArrayLike, K: float, m: float, g: float) -> NDArray[np.float64]:
    """Flow per unit width q [m²/s] of a Herschel–Bulkley fluid between plates at gradient G [Pa/m].

    Parameters
    ----------
    G : array_like
        Pressure gradient magnitude [Pa/m].
    tau_y : array_like
        Yield stress [Pa].
    K : float
        Consistency [Pa s^m].
    m : float
        Flow index [-] (1 for Bingham).
    g : float
        Gap height [m].
    """
    G = np.asarray(G, dtype=np.float64)
    tau_y = np.asarray(tau_y, dtype=np.float64)
    S = np.maximum(G * g / 2.0 - tau_y, 0.0)
    n = 1.0 / m
    with np.errstate(divide="ignore", invalid="ignore"):
        q = 2.0 * K**-n / G**2 * (S ** (2 + n) / (2 + n) + tau_y * S ** (1 + n) / (1 + n))
    return np.where(G > 0, q, 0.0)


def herschel_bulkley_gradient(
    Q: ArrayLike, tau_y: ArrayLike, K: float, m: float, w: float, g: float
) -> NDArray[np.float64]:
    """Pressure gradient [Pa/m] of Herschel–Bulkley flow between plates for a volume flow Q [m³/s].

    The flow q(G) grows monotonically from 0 at G = 2τy/g, so G is bracketed between the yield gradient
    and a gradient at which the plug-free (τy = 0) power-law flow already exceeds q, shifted by it.

    Parameters
    ----------
    Q : array_like
        Volume flow [m³/s].
    tau_y : array_like
        Yield stress [Pa].
    K : float
        Consistency [Pa s^m].
    m : float
        Flow index [-], 0 < m ≤ 2.
    w, g : float
        Gap width (perimeter) and height [m].
    """
    if not (0 < m <= 2):
        raise ValueError(f"flow index m must be in (0, 2], got {m!r}")
    sign, q = _odd(Q)
    q, tau_y = np.broadcast_arrays(q / w, np.asarray(tau_y, dtype=np.float64))
    flowing = q > 0
    q_safe = np.where(flowing, q, 1.0)
    lo = 2.0 * tau_y / g  # the yield gradient: no flow below it
    # Power-law gradient that alone carries q (τy = 0): q = 2 K^(-1/m) (g/2)^(2+1/m) G^(1/m) / (2+1/m).
    g_power = K * (q_safe * (2 + 1 / m) / (2 * (g / 2) ** (2 + 1 / m))) ** m

    def excess(G: ArrayLike, qq: NDArray[np.float64], ty: NDArray[np.float64]) -> NDArray[np.float64]:
        return herschel_bulkley_flow(G, ty, K, m, g) - qq

    bracket = elementwise.bracket_root(excess, lo + g_power, xmin=lo, args=(q_safe, tau_y))
    res = elementwise.find_root(excess, bracket.bracket, args=(q_safe, tau_y), tolerances=dict(xrtol=1e-13, xatol=0.0))
    if not np.all(res.success):
        raise RuntimeError("Herschel-Bulkley gradient: root not found")
    return sign * np.where(flowing, res.x, 0.0)


def bingham_approximate_drop(
    Q: ArrayLike,
    tau_y: ArrayLike,
    eta: float,
    w: float,
    g: float,
    length: float,
    active_length: float,
    mean_radius: float,
) -> NDArray[np.float64]:
    """Pressure drop [Pa] by the engineering approximation ΔP = 12ηQL/(wg³) + c τy L_a / g.

    c = 2.07 + 12Qη / (12Qη + 0.8πR_m g² τy), which runs from 2.07 (yield dominated) to 3.07
    (viscous dominated); Yang et al. 2002, eq. 6.

    Parameters
    ----------
    Q : array_like
        Volume flow [m³/s].
    tau_y : array_like
        Yield stress in the active length [Pa].
    eta : float
        Plastic viscosity [Pa s].
    w, g : float
        Gap width (perimeter) and height [m].
    length, active_length : float
        Total gap length L and the length L_a under the poles [m].
    mean_radius : float
        Mean radius of the annulus R_m [m].
    """
    sign, q = _odd(Q)
    tau_y = np.asarray(tau_y, dtype=np.float64)
    viscous = 12.0 * eta * q
    with np.errstate(invalid="ignore", divide="ignore"):
        c = 2.07 + np.where(viscous > 0, viscous / (viscous + 0.8 * np.pi * mean_radius * g**2 * tau_y), 0.0)
    drop = newtonian_gradient(q, eta, w, g) * length + c * tau_y * active_length / g
    return sign * np.where(q > 0, drop, 0.0)


def annulus_newtonian_gradient(Q: ArrayLike, eta: float, r_inner: float, r_outer: float) -> NDArray[np.float64]:
    """Exact pressure gradient [Pa/m] of Newtonian Poiseuille flow in an annulus (Bird et al., §2.4).

    Q = πG/(8η) · [(R₂⁴ − R₁⁴) − (R₂² − R₁²)² / ln(R₂/R₁)].
    """
    conductance: float = (
        np.pi / (8 * eta) * ((r_outer**4 - r_inner**4) - (r_outer**2 - r_inner**2) ** 2 / np.log(r_outer / r_inner))
    )
    return np.asarray(Q, dtype=np.float64) / conductance


def plate_model_error(mean_radius: float, g: float) -> float:
    """Relative error of the parallel-plate gradient against the exact annulus, Newtonian flow [-].

    Positive when the plate model overestimates the pressure drop.
    """
    r1, r2 = mean_radius - g / 2, mean_radius + g / 2
    plate = newtonian_gradient(1.0, 1.0, 2 * np.pi * mean_radius, g)
    return float(plate / annulus_newtonian_gradient(1.0, 1.0, r1, r2) - 1.0)


def check_plate_approximation(mean_radius: float, g: float, source: str = "gap") -> float:
    """Warn when g ≪ R_m does not hold (g/R_m > 0.1); return the Newtonian plate-model error [-].

    The Newtonian error is small even at g/R_m = 0.5 (0.4 %), but the plug of a yield-stress fluid
    shifts toward the outer wall in a thick annulus, which the plate model cannot represent.
    """
    error = plate_model_error(mean_radius, g)
    if g / mean_radius > MAX_GAP_TO_RADIUS:
        warnings.warn(
            f"{source}: gap/mean radius = {g / mean_radius:.3f} > {MAX_GAP_TO_RADIUS}: the annulus "
            f"is not thin, the parallel-plate flow model is approximate (Newtonian error "
            f"{100 * error:+.2f} %, larger with a yield stress)",
            stacklevel=2,
        )
    return error
