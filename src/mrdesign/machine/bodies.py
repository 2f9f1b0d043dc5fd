"""Rigid-body mass properties and Newton–Euler equations in body coordinates (compiled).

A body's reference point O need not be its centre of mass: with first moment c = Σ m s [kg m] and inertia J about
O [kg m²] (body frame), the Newton–Euler equations in body coordinates read

    m A − [c]× ω̇ = F − ω × (ω × c)
    [c]× A + J ω̇ = M_O − ω × (J ω)

with A = Rᵀ a the acceleration of O and F, M_O the applied force and moment about O in body coordinates. The
6×6 matrix is symmetric positive definite; the bodies are assembled block-diagonally.

References
----------
R. Featherstone, Rigid Body Dynamics Algorithms, Springer (2008), §2.14 (spatial inertia about a point).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from ..numba_cache import KERNEL_OPTIONS
from .rotation import Floats, Vec3, Vector

SpatialFactor = tuple[float, float, float, float, float, float, float, float, float, float, float]
"""What `spatial_factor` keeps of a body: 1/m, the first moment c, the cofactors of J_G and 1/det J_G."""


@njit(**KERNEL_OPTIONS)
def spatial_mass(mass: float, c: Vector, J: Floats, M: Floats, row0: int) -> None:
    """Write the 6×6 body-frame mass matrix of a body into ``M[row0:row0+6, row0:row0+6]``.

    ``c`` is the first moment (3,) [kg m] and ``J`` the inertia about the reference point (3, 3) [kg m²].
    """
    for i in range(6):
        for j in range(6):
            M[row0 + i, row0 + j] = 0.0
    for i in range(3):
        M[row0 + i, row0 + i] = mass
        for j in range(3):
            M[row0 + 3 + i, row0 + 3 + j] = J[i, j]
    # −[c]× in the (linear, angular) block and [c]× in the (angular, linear) block
    cx, cy, cz = c[0], c[1], c[2]
    skew = ((0.0, -cz, cy), (cz, 0.0, -cx), (-cy, cx, 0.0))
    for i in range(3):
        for j in range(3):
            M[row0 + i, row0 + 3 + j] = -skew[i][j]
            M[row0 + 3 + i, row0 + j] = skew[i][j]


@njit(**KERNEL_OPTIONS)
def inertia_about(mass_points: Floats, positions: Floats, J_out: Floats) -> None:
    """Add Σ m (|s|² I − s sᵀ) of point masses to ``J_out`` (3, 3) [kg m²]."""
    for k in range(mass_points.shape[0]):
        m = mass_points[k]
        s = positions[k]
        s2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
        for i in range(3):
            for j in range(3):
                J_out[i, j] += m * ((s2 if i == j else 0.0) - s[i] * s[j])


@njit(**KERNEL_OPTIONS)
def solve_spd(A: Floats, b: Floats, n: int) -> None:
    """Solve A[:n, :n] x = b[:n] for a symmetric positive definite A by Cholesky factorisation; x is left in ``b``.

    Only the lower triangle of ``A`` is read, and it is overwritten by the factor. Small systems only (the Schur
    complement of the constrained tub–drum pair, n = 4).
    """
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        d = np.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(n):  # L w = b
        s = b[i]
        for k in range(i):
            s -= A[i, k] * b[k]
        b[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):  # Lᵀ x = w
        s = b[i]
        for k in range(i + 1, n):
            s -= A[k, i] * b[k]
        b[i] = s / A[i, i]


def point_inertia(mass: float, s: ArrayLike) -> Floats:
    """Inertia [kg m²] of a point mass ``mass`` [kg] at ``s`` [m] about the origin, (3, 3)."""
    r = np.asarray(s, float)
    inertia: Floats = mass * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    return inertia


@njit(**KERNEL_OPTIONS)
def spatial_factor(mass: float, c: Vector, J: Floats) -> SpatialFactor:
    """The parts of `spatial_solve` that depend on the body only (mass [kg], first moment ``c`` [kg m], inertia
    ``J`` about the reference point [kg m²]): 1/m, c, and the cofactors of J_G with 1/det J_G. Factor once, then
    `spatial_apply` solves for any number of loads (the constrained pair has five per body)."""
    cx, cy, cz = c[0], c[1], c[2]
    im = 1.0 / mass
    a00 = J[0, 0] - (cy * cy + cz * cz) * im
    a11 = J[1, 1] - (cx * cx + cz * cz) * im
    a22 = J[2, 2] - (cx * cx + cy * cy) * im
    a01 = J[0, 1] + cx * cy * im
    a02 = J[0, 2] + cx * cz * im
    a12 = J[1, 2] + cy * cz * im
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    idet = 1.0 / (a00 * c00 + a01 * c01 + a02 * c02)
    return im, cx, cy, cz, c00, c01, c02, c11, c12, c22, idet


@njit(**KERNEL_OPTIONS)
def spatial_apply(S: SpatialFactor, f: Vector, mo: Vector) -> tuple[Vec3, Vec3]:
    """(A, ω̇) of a body factored by `spatial_factor` under force ``f`` [N] and moment ``mo`` [N m] (body frame)."""
    im, cx, cy, cz, c00, c01, c02, c11, c12, c22, idet = S
    r0 = mo[0] - (cy * f[2] - cz * f[1]) * im
    r1 = mo[1] - (cz * f[0] - cx * f[2]) * im
    r2 = mo[2] - (cx * f[1] - cy * f[0]) * im
    w0 = (c00 * r0 + c01 * r1 + c02 * r2) * idet
    w1 = (c01 * r0 + c11 * r1 + c12 * r2) * idet
    w2 = (c02 * r0 + c12 * r1 + c22 * r2) * idet
    A = ((f[0] + cy * w2 - cz * w1) * im, (f[1] + cz * w0 - cx * w2) * im, (f[2] + cx * w1 - cy * w0) * im)
    return A, (w0, w1, w2)


@njit(**KERNEL_OPTIONS)
def spatial_solve(mass: float, c: Vector, J: Floats, f: Vector, mo: Vector) -> tuple[Vec3, Vec3]:
    """Solve the Newton–Euler equations of one body for (A, ω̇) in body coordinates.

    Block elimination of the spatial mass matrix: ω̇ = J_G⁻¹ (M_O − c × f / m) with J_G = J + [c]×[c]× / m the inertia
    about the centre of mass (symmetric positive definite, solved by cofactors), then A = (f + c × ω̇) / m. The
    velocity-quadratic terms are already in ``f`` and ``mo``. Same result as the 6×6 system, at a tenth of the cost.

    Parameters
    ----------
    mass : float
        Mass [kg].
    c : 3-tuple or ndarray
        First moment about the reference point [kg m].
    J : ndarray (3, 3)
        Inertia about the reference point [kg m²].
    f, mo : 3-tuples
        Force [N] and moment about the reference point [N m], body frame.
    """
    return spatial_apply(spatial_factor(mass, c, J), f, mo)


@njit(**KERNEL_OPTIONS)
def constrained_solve(
    mt: float,
    ct: Vector,
    Jt: Floats,
    md: float,
    cd: Vector,
    Jd: Floats,
    q: Floats,
    jac: Floats,
    rhs_c: Floats,
    n_c: int,
    S: Floats,
    Y: Floats,
    out: Floats,
) -> None:
    """Accelerations and multipliers of two bodies tied by ``n_c`` constraints: [M Jᵀ; J 0][ν̇; λ] = [q; rhs_c].

    Schur complement on the block-diagonal mass matrix (two `spatial_solve` blocks): a0 = M⁻¹q,
    Y = M⁻¹Jᵀ, (J Y) λ = J a0 − rhs_c, ν̇ = a0 − Y λ. ``q`` holds (f_t, m_t, f_d, m_d) (12,), ``jac`` the rows
    ∂Φ̇/∂ν (n_c, 12); ``S`` (≥ n_c × n_c) and ``Y`` (≥ 12 × n_c) are scratch; ``out`` receives (ν̇ (12), λ (n_c)).
    """
    St, Sd = spatial_factor(mt, ct, Jt), spatial_factor(md, cd, Jd)
    At, wt = spatial_apply(St, (q[0], q[1], q[2]), (q[3], q[4], q[5]))
    Ad, wd = spatial_apply(Sd, (q[6], q[7], q[8]), (q[9], q[10], q[11]))
    for i in range(3):
        out[i], out[3 + i], out[6 + i], out[9 + i] = At[i], wt[i], Ad[i], wd[i]
    for k in range(n_c):
        a1, w1 = spatial_apply(St, (jac[k, 0], jac[k, 1], jac[k, 2]), (jac[k, 3], jac[k, 4], jac[k, 5]))
        a2, w2 = spatial_apply(Sd, (jac[k, 6], jac[k, 7], jac[k, 8]), (jac[k, 9], jac[k, 10], jac[k, 11]))
        for i in range(3):
            Y[i, k], Y[3 + i, k], Y[6 + i, k], Y[9 + i, k] = a1[i], w1[i], a2[i], w2[i]
    lam = out[12 : 12 + n_c]
    for k in range(n_c):
        s = -rhs_c[k]
        for j in range(12):
            s += jac[k, j] * out[j]
        lam[k] = s
        for m in range(k + 1):  # S = J M⁻¹ Jᵀ is symmetric positive definite: its lower triangle suffices
            acc = 0.0
            for j in range(12):
                acc += jac[k, j] * Y[j, m]
            S[k, m] = acc
    solve_spd(S, lam, n_c)
    for j in range(12):
        acc = 0.0
        for k in range(n_c):
            acc += Y[j, k] * lam[k]
        out[j] -= acc
