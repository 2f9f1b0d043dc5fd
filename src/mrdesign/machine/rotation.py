"""Singularity-free orientation: unit quaternions q = (w, x, y, z), compiled with numba.

A body's orientation is the rotation matrix R(q) from body to world coordinates; its angular velocity ω is kept in
body coordinates, so q̇ = ½ q ⊗ (0, ω). Quaternions have no gimbal lock, so the drum can turn thousands of times;
the integrator renormalises q after each step (the drift of |q| is of the order of the local error).

References
----------
P.E. Nikravesh, Computer-Aided Analysis of Mechanical Systems, Prentice Hall (1988), ch. 6 (Euler parameters).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from ..numba_cache import KERNEL_OPTIONS

Floats = NDArray[np.float64]
"""An array of float64 values (a state, a parameter table, a scratch array of a kernel)."""
Vec3 = tuple[float, float, float]
"""A 3-vector as the compiled kernels pass it (a tuple: no heap allocation)."""
Quat = tuple[float, float, float, float]
"""A quaternion (w, x, y, z) as a tuple."""
Mat3 = tuple[float, float, float, float, float, float, float, float, float]
"""A 3 × 3 matrix as a row-major 9-tuple."""
Vector = Vec3 | Floats
"""A 3-vector, as a tuple or an array of 3."""


@njit(**KERNEL_OPTIONS)
def quat_to_matrix(q: Quat | Floats, out: Floats) -> None:
    """Write the body-to-world rotation matrix of the unit quaternion ``q`` (w, x, y, z) into ``out`` (3, 3)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    out[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    out[0, 1] = 2.0 * (x * y - w * z)
    out[0, 2] = 2.0 * (x * z + w * y)
    out[1, 0] = 2.0 * (x * y + w * z)
    out[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    out[1, 2] = 2.0 * (y * z - w * x)
    out[2, 0] = 2.0 * (x * z - w * y)
    out[2, 1] = 2.0 * (y * z + w * x)
    out[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(**KERNEL_OPTIONS)
def quat_rate(q: Quat | Floats, omega_body: Vector, out: Floats) -> None:
    """q̇ = ½ q ⊗ (0, ω) for the body angular velocity ``omega_body`` [rad/s]; written into ``out`` (4,)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    p, r, s = omega_body[0], omega_body[1], omega_body[2]
    out[0] = 0.5 * (-x * p - y * r - z * s)
    out[1] = 0.5 * (w * p + y * s - z * r)
    out[2] = 0.5 * (w * r + z * p - x * s)
    out[3] = 0.5 * (w * s + x * r - y * p)


@njit(**KERNEL_OPTIONS)
def quat_multiply(a: Quat | Floats, b: Quat | Floats, out: Floats) -> None:
    """Hamilton product ``out = a ⊗ b``."""
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]


@njit(**KERNEL_OPTIONS)
def quat_rotate_body(q: Quat | Floats, phi: Vector, out: Floats) -> None:
    """``out = q ⊗ exp(φ/2)``: turn the orientation ``q`` by the body-frame rotation vector ``phi`` [rad]."""
    angle = np.sqrt(phi[0] ** 2 + phi[1] ** 2 + phi[2] ** 2)
    d = np.empty(4)
    d[0] = np.cos(0.5 * angle)
    scale = 0.5 if angle < 1e-8 else np.sin(0.5 * angle) / angle
    d[1], d[2], d[3] = scale * phi[0], scale * phi[1], scale * phi[2]
    quat_multiply(q, d, out)
    n = np.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    for i in range(4):
        out[i] /= n


def rotation_vector(q: ArrayLike) -> Floats:
    """The rotation vector [rad] (axis × angle, |angle| <= π) of the unit quaternion ``q``; shape (..., 3)."""
    p = np.asarray(q, dtype=float)
    p = np.where(p[..., :1] < 0, -p, p)  # the shorter of the two equivalent rotations
    s = np.linalg.norm(p[..., 1:], axis=-1)
    angle = 2.0 * np.arctan2(s, p[..., 0])
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    vectors: Floats = p[..., 1:] * scale[..., None]
    return vectors


def matrices(q: ArrayLike) -> Floats:
    """Rotation matrices of quaternions ``q`` of shape (n, 4), as (n, 3, 3) (plain numpy, for post-processing)."""
    qs = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.empty((len(qs), 3, 3))
    for i in range(len(qs)):
        quat_to_matrix(qs[i], out[i])
    return out


# --- small fixed-size algebra on tuples (no heap allocation inside the compiled right-hand side) ---


@njit(**KERNEL_OPTIONS)
def rot(q0: float, q1: float, q2: float, q3: float) -> Mat3:
    """Body-to-world rotation matrix of a unit quaternion as a row-major 9-tuple."""
    return (
        1.0 - 2.0 * (q2 * q2 + q3 * q3),
        2.0 * (q1 * q2 - q0 * q3),
        2.0 * (q1 * q3 + q0 * q2),
        2.0 * (q1 * q2 + q0 * q3),
        1.0 - 2.0 * (q1 * q1 + q3 * q3),
        2.0 * (q2 * q3 - q0 * q1),
        2.0 * (q1 * q3 - q0 * q2),
        2.0 * (q2 * q3 + q0 * q1),
        1.0 - 2.0 * (q1 * q1 + q2 * q2),
    )


@njit(**KERNEL_OPTIONS)
def mul(R: Mat3, v: Vector) -> Vec3:
    """R v for a row-major 9-tuple R and a 3-tuple v."""
    return (
        R[0] * v[0] + R[1] * v[1] + R[2] * v[2],
        R[3] * v[0] + R[4] * v[1] + R[5] * v[2],
        R[6] * v[0] + R[7] * v[1] + R[8] * v[2],
    )


@njit(**KERNEL_OPTIONS)
def tmul(R: Mat3, v: Vector) -> Vec3:
    """Rᵀ v for a row-major 9-tuple R and a 3-tuple v."""
    return (
        R[0] * v[0] + R[3] * v[1] + R[6] * v[2],
        R[1] * v[0] + R[4] * v[1] + R[7] * v[2],
        R[2] * v[0] + R[5] * v[1] + R[8] * v[2],
    )


@njit(**KERNEL_OPTIONS)
def cross(a: Vector, b: Vector) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(**KERNEL_OPTIONS)
def dot(a: Vector, b: Vector) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(**KERNEL_OPTIONS)
def add(a: Vector, b: Vector) -> Vec3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(**KERNEL_OPTIONS)
def sub(a: Vector, b: Vector) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(**KERNEL_OPTIONS)
def scale(s: float, a: Vector) -> Vec3:
    return (s * a[0], s * a[1], s * a[2])
