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


@njit(cache=True)
def spatial_mass(mass, c, J, M, row0):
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


@njit(cache=True)
def inertia_about(mass_points, positions, J_out):
    """Add Σ m (|s|² I − s sᵀ) of point masses to ``J_out`` (3, 3) [kg m²]."""
    for k in range(mass_points.shape[0]):
        m = mass_points[k]
        s = positions[k]
        s2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
        for i in range(3):
            for j in range(3):
                J_out[i, j] += m * ((s2 if i == j else 0.0) - s[i] * s[j])


@njit(cache=True)
def solve_dense(A, b, n):
    """Solve A[:n, :n] x = b[:n] in place by Gaussian elimination with partial pivoting; x is left in ``b``.

    ``A`` is overwritten. Small systems only (n <= 20): the tub (6), or the constrained tub–drum pair (16).
    """
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big, p = abs(A[i, k]), i
        if p != k:
            for j in range(n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
            b[k], b[p] = b[p], b[k]
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            f = A[i, k] * inv
            if f != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
                b[i] -= f * b[k]
    for k in range(n - 1, -1, -1):
        s = b[k]
        for j in range(k + 1, n):
            s -= A[k, j] * b[j]
        b[k] = s / A[k, k]


def point_inertia(mass, s) -> np.ndarray:
    """Inertia [kg m²] of a point mass ``mass`` [kg] at ``s`` [m] about the origin, (3, 3)."""
    s = np.asarray(s, float)
    return mass * (np.dot(s, s) * np.eye(3) - np.outer(s, s))
