"""Tub–drum bearing models (compiled).

``revolute``: the drum turns about the tub's z axis by the prescribed spin angle θ(t); it is part of the tub body
(minimal coordinates: no constraint equations, no drift).

``composite``: the drum is a free body, tied to the tub by the composite pair of the case-study thesis, written as
constraint equations with Lagrange multipliers in the Nikravesh form [M Jᵀ; J 0][ν̇; λ] = [Q; γ]:

* translational-spherical joint at the rear bearing: the drum's rear point stays on the tub axis (2 equations);
* planar-universal joint at the front bearing: the drum's front point stays in the tub's bearing plane (1 equation);
* the driving constraint: the drum's x axis makes the angle θ(t) with the tub's x axis about the tub axis (1).

This leaves the drum its two tilts about the rear point, held by the radial bearing force at the front bearing
(stiffness and damping) and by the tub–drum contact when the clearance closes. Baumgarte stabilisation
(γ − 2aΦ̇ − a²Φ) keeps the drift small between the coordinate projections done after each step.

References
----------
P.E. Nikravesh, Computer-Aided Analysis of Mechanical Systems, Prentice Hall (1988), ch. 6-7 (constraints,
Euler parameters) and §7.4 (Baumgarte stabilisation).
J. Baumgarte, Comput. Methods Appl. Mech. Eng. 1 (1972) 1-16.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..numba_cache import KERNEL_OPTIONS

from .rotation import Floats, Mat3, Vec3, Vector, add, cross, dot, mul, scale, sub, tmul

N_COMPOSITE = 4  # constraint equations of the composite pair (3) and the drive (1)


@njit(**KERNEL_OPTIONS)
def _axis_point_row(n: Vec3, d: Vec3, rho_d: Vec3, Rt: Mat3, Rd: Mat3, row: Floats) -> None:
    """Jacobian row of φ = n·d in the body-frame velocities (A_t, ω_t, A_d, ω_d) of tub and drum."""
    a = tmul(Rt, scale(-1.0, n))
    b = tmul(Rt, cross(n, d))
    c = tmul(Rd, n)
    e = tmul(Rd, cross(rho_d, n))
    for i in range(3):
        row[i], row[3 + i], row[6 + i], row[9 + i] = a[i], b[i], c[i], e[i]


@njit(**KERNEL_OPTIONS)
def composite_constraints(
    rt: Vector,
    Rt: Mat3,
    vt: Vector,
    Wt: Vector,
    rd: Vector,
    Rd: Mat3,
    vd: Vector,
    Wd: Vector,
    rear_z: float,
    front_z: float,
    th: float,
    thd: float,
    thdd: float,
    jac: Floats,
    gamma: Floats,
    phi: Floats,
    phi_t: Floats,
) -> None:
    """Constraint values, Jacobian and acceleration right-hand side of the composite bearing and the drive.

    Parameters
    ----------
    rt, vt, rd, vd : 3-tuples
        World positions [m] and velocities [m/s] of the tub and drum reference points.
    Rt, Rd : 9-tuples
        Body-to-world rotation matrices; ``Wt``, ``Wd`` world angular velocities [rad/s].
    rear_z, front_z : float
        Axial positions of the rear and front bearing points [m].
    th, thd, thdd : float
        Prescribed spin angle [rad], speed [rad/s] and acceleration [rad/s²].
    jac : ndarray (4, 12)
        Output: ∂Φ̇/∂ν for ν = (A_t, ω_t, A_d, ω_d) (body-frame linear and angular velocities).
    gamma, phi, phi_t : ndarray (4,)
        Output: γ = Φ̈ − Jν̇ with opposite sign (velocity-quadratic terms), Φ [m or -], and ∂Φ/∂t.
    """
    ez = (0.0, 0.0, 1.0)
    # point constraints: rear point on the tub axis (n = tub x, tub y), front point in the tub plane (n = tub z)
    for k in range(3):
        p = (0.0, 0.0, rear_z) if k < 2 else (0.0, 0.0, front_z)
        basis = (1.0, 0.0, 0.0) if k == 0 else (0.0, 1.0, 0.0) if k == 1 else ez
        n = mul(Rt, basis)
        rho_d = mul(Rd, p)
        d = sub(add(rd, rho_d), rt)
        dd = sub(add(vd, cross(Wd, rho_d)), vt)
        ndot = cross(Wt, n)
        phi[k] = dot(n, d) - (front_z if k == 2 else 0.0)
        phi_t[k] = 0.0
        gamma[k] = -(dot(cross(Wt, ndot), d) + 2.0 * dot(ndot, dd) + dot(n, cross(Wd, cross(Wd, rho_d))))
        _axis_point_row(n, d, rho_d, Rt, Rd, jac[k])
    # driving constraint: a·m = 0 with a the drum x axis, m = Rt (−sin θ, cos θ, 0)
    s, c = np.sin(th), np.cos(th)
    a = mul(Rd, (1.0, 0.0, 0.0))
    m = mul(Rt, (-s, c, 0.0))
    mp = mul(Rt, (-c, -s, 0.0))
    adot = cross(Wd, a)
    mdot = add(cross(Wt, m), scale(thd, mp))
    mpdot = sub(cross(Wt, mp), scale(thd, m))
    phi[3] = dot(a, m)
    phi_t[3] = thd * dot(a, mp)
    gamma[3] = -(
        dot(cross(Wd, adot), m)
        + 2.0 * dot(adot, mdot)
        + dot(a, cross(Wt, mdot))
        + thdd * dot(a, mp)
        + thd * dot(a, mpdot)
    )
    b = tmul(Rt, cross(m, a))
    e = tmul(Rd, cross(a, m))
    for i in range(3):
        jac[3, i], jac[3, 3 + i], jac[3, 6 + i], jac[3, 9 + i] = 0.0, b[i], 0.0, e[i]


@njit(**KERNEL_OPTIONS)
def radial_bearing(
    rt: Vector,
    Rt: Mat3,
    vt: Vector,
    wt: Vector,
    rd: Vector,
    Rd: Mat3,
    vd: Vector,
    Wd: Vector,
    station_z: float,
    stiffness: float,
    damping: float,
) -> tuple[Vec3, Vec3, float, float]:
    """Radial spring-damper between the drum's axis point at ``station_z`` and the tub axis.

    Returns the world force on the drum (3-tuple) [N], the world application point, the elastic energy [J] and the
    dissipated power [W]. The deflection w⊥ is measured in the tub frame, so the spin does not load the damper.
    """
    P = add(rd, mul(Rd, (0.0, 0.0, station_z)))
    vP = add(vd, cross(Wd, mul(Rd, (0.0, 0.0, station_z))))
    w = tmul(Rt, sub(P, rt))
    wdot = sub(tmul(Rt, sub(vP, vt)), cross(wt, w))
    fx = -stiffness * w[0] - damping * wdot[0]
    fy = -stiffness * w[1] - damping * wdot[1]
    f = mul(Rt, (fx, fy, 0.0))
    energy = 0.5 * stiffness * (w[0] ** 2 + w[1] ** 2)
    dissipation = damping * (wdot[0] ** 2 + wdot[1] ** 2)
    return f, P, energy, dissipation
