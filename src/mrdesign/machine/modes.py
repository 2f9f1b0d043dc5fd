"""Linearised modal analysis about static equilibrium, and the linear response to a rotating unbalance.

The compiled equations of motion are differentiated numerically (central differences) in the generalised
coordinates q (6 per body: world translation [m], body rotation vector [rad]) and velocities: q̈ ≈ A_k q + A_c q̇.
With the composite bearing the analysis is restricted to the null space of the constraint Jacobian (in which the
Baumgarte terms are of second order and drop out of the central differences). Feet are sticking (LuGre bristle
springs), Bouc–Wen dampers contribute their static stiffness k1 to A_k and their instantaneous viscous part
c0 c1/(c0 + c1) to A_c; the undamped modes come from A_k alone, the damped ones from the first-order system.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from .bearings import composite_constraints
from .equilibrium import displaced
from .layout import CASE, DRUM, GEN_SIZE, I_FRONT_Z, I_REAR_Z, TUB
from .layout import Parameters, StateLayout
from .model import Model, rhs
from .rotation import Floats, matrices

Complexes = NDArray[np.complex128]
"""An array of complex amplitudes."""

DOF_NAMES = ("x lateral", "y vertical", "z axial", "rot x (pitch)", "rot y (yaw)", "rot z (roll)")
BODY_NAMES = ("case", "tub", "drum")
ROTATION_ARM = 0.3  # m: weighs rotations against translations when naming a mode's dominant motion


@dataclass
class Linearisation:
    """q̈ = A_k q + A_c q̇ in the coordinates ``basis`` @ q_r (all 6 per body when there are no constraints)."""

    stiffness: np.ndarray  # A_k [1/s²]
    damping: np.ndarray  # A_c [1/s]
    basis: np.ndarray  # (6 n_bodies, n) orthonormal
    spin_rpm: float


@dataclass
class ModalResult:
    """Undamped modes (frequency [Hz], mode shape in the full generalised coordinates) and the damped eigenvalues
    of the complete small-amplitude system (with the dampers' internal states)."""

    frequencies_hz: np.ndarray
    shapes: np.ndarray  # (6 n_bodies, n_modes), largest weighted component = 1
    labels: list[str]
    damped_frequencies_hz: np.ndarray  # all oscillatory eigenvalues, ascending
    damping_ratios: np.ndarray

    def table(self, spin_t: ArrayLike | None = None, spin_rpm: ArrayLike | None = None) -> list[dict[str, Any]]:
        """One dict per undamped mode with the spin speed [rpm] and profile times [s] at which the unbalance
        crosses it."""
        rows: list[dict[str, Any]] = []
        for i, f in enumerate(self.frequencies_hz):
            row: dict[str, Any] = {
                "mode": i + 1,
                "frequency_hz": float(f),
                "crossing_rpm": float(60.0 * f),
                "motion": self.labels[i],
            }
            if spin_t is not None and spin_rpm is not None:
                row["crossing_times_s"] = crossing_times(spin_t, spin_rpm, 60.0 * f)
            rows.append(row)
        return rows

    def damped_table(self) -> list[dict[str, float]]:
        """The small-amplitude damped eigenvalues: damped frequency [Hz] and damping ratio [-]."""
        return [
            {"damped_frequency_hz": float(f), "damping_ratio": float(z)}
            for f, z in zip(self.damped_frequencies_hz, self.damping_ratios)
        ]


def constant_spin(model: Model, rpm: float, theta0: float = 0.0) -> Parameters:
    """Model parameters with the spin profile replaced by a constant speed ``rpm`` from θ = ``theta0`` at t = 0."""
    par: Parameters = model.par._replace(spin=np.array([[0.0, rpm * np.pi / 30.0, theta0]]))
    return par


def generalised_accelerations(
    model: Model,
    par: Parameters,
    y_eq: Floats,
    dq: Floats,
    dv: Floats,
    t: float = 0.0,
    volts: Floats | None = None,
) -> Floats:
    """Accelerations (6 per body) at the state ``y_eq`` displaced by ``dq`` with generalised velocities ``dv``."""
    y = displaced(model, y_eq, dq, bristles_follow=True)
    model.layout.set_generalised_velocities(y, dv)
    dy = np.empty(model.n_state)
    aux = np.zeros(len(model.aux_names))
    command = np.zeros(model.n_dampers) if volts is None else volts
    rhs(t, y, dy, par, command, model.workspace(), aux, False)
    return model.layout.generalised_rates(dy)


def constraint_basis(model: Model, y_eq: Floats) -> Floats:
    """Orthonormal basis of the generalised displacements that keep the constraints (identity if none)."""
    n = GEN_SIZE * model.n_bodies
    if model.bearing != "composite":
        return np.eye(n)
    jac, _, Rt, Rd = _composite_at_rest(model, y_eq)
    basis: Floats = scipy.linalg.null_space(_generalised_jacobian(model.layout, jac, Rt, Rd))
    return basis


def _composite_at_rest(model: Model, y: Floats) -> tuple[Floats, Floats, Floats, Floats]:
    """(constraint Jacobian (4, 12), violations phi (4,), tub and drum rotation matrices) of the composite
    bearing at the positions of state ``y``, the bodies at rest."""
    lay, P = model.layout, model.par.scalars
    jac, gam, phi, phit = np.zeros((4, 12)), np.zeros(4), np.zeros(4), np.zeros(4)
    Rt, Rd = matrices(np.vstack([y[lay.quaternion(TUB)], y[lay.quaternion(DRUM)]]))
    zero = (0.0, 0.0, 0.0)
    composite_constraints(
        tuple(y[lay.position(TUB)]),
        tuple(Rt.ravel()),
        zero,
        zero,
        tuple(y[lay.position(DRUM)]),
        tuple(Rd.ravel()),
        zero,
        zero,
        P[I_REAR_Z],
        P[I_FRONT_Z],
        0.0,
        0.0,
        0.0,
        jac,
        gam,
        phi,
        phit,
    )
    return jac, phi, Rt, Rd


def _generalised_jacobian(lay: StateLayout, jac: Floats, Rt: Floats, Rd: Floats) -> Floats:
    """The constraint Jacobian ``jac`` (columns: tub linear, tub angular, drum linear, drum angular, body axes) in
    the generalised coordinates (world translations, body rotation vectors) of all bodies."""
    J = np.zeros((jac.shape[0], GEN_SIZE * lay.n_bodies))
    for k, (b, R) in enumerate(((TUB, Rt), (DRUM, Rd))):
        lin, ang = jac[:, 6 * k : 6 * k + 3], jac[:, 6 * k + 3 : 6 * k + 6]
        J[:, lay.generalised(b, "translation")] = lin @ R.T  # body-frame linear columns to world translations
        J[:, lay.generalised(b, "rotation")] = ang
    return J


def linearise(
    model: Model, y_eq: Floats, spin_rpm: float = 0.0, step_q: float = 1e-7, step_v: float = 1e-6
) -> Linearisation:
    """Central-difference linearisation of the accelerations about the equilibrium state ``y_eq``.

    ``spin_rpm`` > 0 linearises with the drum turning at that constant speed (gyroscopic terms of the drum's spin
    in A_c); the unbalance is part of the model, so for a response analysis pass a model without it.
    """
    if model.bearing == "composite" and spin_rpm != 0.0:
        raise InputError(
            "the composite bearing is linearised at rest only (the spinning drum needs world-frame "
            "rotations: see unbalance_response)",
            field="spin_rpm",
        )
    par = constant_spin(model, spin_rpm)
    N = constraint_basis(model, y_eq)
    n = GEN_SIZE * model.n_bodies
    zero = np.zeros(n)
    Ak = np.empty((n, N.shape[1]))
    Ac = np.empty((n, N.shape[1]))
    for j in range(N.shape[1]):
        d = N[:, j]
        Ak[:, j] = (
            generalised_accelerations(model, par, y_eq, step_q * d, zero)
            - generalised_accelerations(model, par, y_eq, -step_q * d, zero)
        ) / (2 * step_q)
        Ac[:, j] = (
            generalised_accelerations(model, par, y_eq, zero, step_v * d)
            - generalised_accelerations(model, par, y_eq, zero, -step_v * d)
        ) / (2 * step_v)
    return Linearisation(N.T @ Ak, N.T @ Ac, N, float(spin_rpm))


def modal_analysis(model: Model, y_eq: Floats) -> ModalResult:
    """Undamped natural frequencies and mode shapes, and damped frequencies and damping ratios, at rest."""
    lin = linearise(model, y_eq)
    vals, vecs = np.linalg.eig(lin.stiffness)
    omega2 = -vals.real
    order = np.argsort(omega2)
    omega2, vecs = omega2[order], vecs[:, order].real
    keep = omega2 > 1e-6  # drop rigid-body (zero-frequency) motions, e.g. a case free to slide when mu = 0
    omega2, vecs = omega2[keep], vecs[:, keep]
    freqs = np.sqrt(omega2) / (2 * np.pi)
    shapes = lin.basis @ vecs
    weights = np.tile(np.r_[np.ones(3), np.full(3, ROTATION_ARM)], model.n_bodies)
    labels: list[str] = []
    for k in range(shapes.shape[1]):
        w = np.abs(shapes[:, k]) * weights
        i = int(np.argmax(w))
        shapes[:, k] /= shapes[i, k] * weights[i]
        top = [j for j in np.argsort(w)[::-1][:2] if w[j] > 0.3 * w[i]]
        labels.append(" + ".join(f"{BODY_NAMES[j // 6]} {DOF_NAMES[j % 6]}" for j in top))
    lam = np.linalg.eigvals(small_amplitude_system(model, y_eq, lin.basis))
    lam = lam[lam.imag > 1e-6]
    lam = lam[np.argsort(lam.imag)]
    return ModalResult(freqs, shapes, labels, lam.imag / (2 * np.pi), -lam.real / np.abs(lam))


def small_amplitude_system(model: Model, y_eq: Floats, basis: Floats, step: float = 1e-7) -> Floats:
    """First-order system matrix of small motions about rest: states (q_r, q̇_r) in ``basis`` plus each Bouc–Wen
    damper's internal y [m] and z [m] (their linearisation at z = 0: ż = A (ẋ − ẏ), the pre-yield regime).

    Small amplitudes only: a Bouc–Wen damper then acts as a stiff pre-yield spring αA in series with its dashpots,
    far more damping than at working amplitudes where z saturates.
    """
    m = basis.shape[1]
    boucwen = model.damper is not None
    nd = model.n_dampers if boucwen else 0
    lay = model.layout
    dy_, dz_ = lay.damper("y"), lay.damper("z")
    size = 2 * m + 2 * nd

    def derivative(s: Floats) -> Floats:
        dq, dv = basis @ s[:m], basis @ s[m : 2 * m]
        y = displaced(model, y_eq, dq, bristles_follow=True)
        lay.set_generalised_velocities(y, dv)
        if boucwen:
            y[dy_] = y_eq[dy_] + s[2 * m : 2 * m + nd]
            y[dz_] = y_eq[dz_] + s[2 * m + nd :]
        dy = np.empty(model.n_state)
        rhs(
            0.0,
            y,
            dy,
            model.par_at_rest(),
            np.zeros(model.n_dampers),
            model.workspace(),
            np.zeros(len(model.aux_names)),
            False,
        )
        out: Floats = np.r_[s[m : 2 * m], basis.T @ lay.generalised_rates(dy)]
        if boucwen:
            out = np.r_[out, dy[dy_], dy[dz_]]
        return out

    A = np.empty((size, size))
    for j in range(size):
        e = np.zeros(size)
        e[j] = step
        A[:, j] = (derivative(e) - derivative(-e)) / (2 * step)
    return A


def crossing_times(t: ArrayLike, rpm: ArrayLike, target: float) -> list[float]:
    """Times [s] at which the piecewise-linear speed profile (t [s], rpm) passes ``target`` [rpm]."""
    times, speeds = np.asarray(t, float), np.asarray(rpm, float)
    out: list[float] = []
    for k in range(len(times) - 1):
        a, b = speeds[k], speeds[k + 1]
        if a != b and min(a, b) <= target <= max(a, b):
            out.append(float(times[k] + (target - a) / (b - a) * (times[k + 1] - times[k])))
    return out


def unbalance_forcing(model: Model, model_without: Model, y_eq: Floats, rpm: float) -> Complexes:
    """Complex amplitude F̂ of the generalised acceleration the unbalance adds at constant speed ``rpm``, such that
    the forcing is Re(F̂ e^{iθ(t)}): evaluated at θ = 0, π/2, π, 3π/2 (exact for the first harmonic)."""
    n = GEN_SIZE * model.n_bodies
    zero = np.zeros(n)
    f = []
    for th in (0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi):
        a = generalised_accelerations(model, constant_spin(model, rpm, th), y_eq, zero, zero)
        b = generalised_accelerations(model_without, constant_spin(model_without, rpm, th), y_eq, zero, zero)
        f.append(a - b)
    cos_part = 0.5 * (f[0] - f[2])
    sin_part = 0.5 * (f[1] - f[3])
    forcing: Complexes = cos_part - 1j * sin_part
    return forcing


def unbalance_response(model: Model, model_without: Model, y_eq: Floats, rpm: float) -> Complexes:
    """Steady-state complex amplitude of the generalised coordinates (6 per body) under the rotating unbalance of
    ``model`` at constant speed ``rpm``, from the linearisation of ``model_without`` (same machine, no unbalance)
    at that speed: X̂ = (−Ω² I − iΩ A_c − A_k)⁻¹ F̂.

    With the composite bearing the drum spins as a free body; its perturbation is then described by a world-frame
    rotation vector φ (so that the linear system is time-invariant for an axisymmetric drum), with φ̇ = δΩ + Ω₀ × φ,
    and the constrained first-order system is solved on the null space of the position and velocity constraints.
    For the composite bearing the drum's rotation entries of the result are world-frame.
    """
    if model.bearing == "composite":
        return _composite_unbalance_response(model, model_without, y_eq, rpm)
    lin = linearise(model_without, y_eq, spin_rpm=rpm)
    omega = rpm * np.pi / 30.0
    F = lin.basis.T @ unbalance_forcing(model, model_without, y_eq, rpm)
    n = lin.stiffness.shape[0]
    X = np.linalg.solve(-(omega**2) * np.eye(n) - 1j * omega * lin.damping - lin.stiffness, F)
    response: Complexes = lin.basis @ X
    return response


def steady_spin_state(model: Model, y_eq: Floats, rpm: float) -> Floats:
    """The state ``y_eq`` with the drum already turning at ``rpm`` (composite bearing: the drum body's angular
    velocity; revolute: nothing to change, the spin is prescribed), for runs that start at speed."""
    if model.bearing != "composite":
        return np.array(y_eq, float)
    n = GEN_SIZE * model.n_bodies
    return _spinning_state(model, y_eq, np.zeros(n), np.zeros(n), rpm)


def _spinning_state(model: Model, y_eq: Floats, dq: Floats, dv: Floats, rpm: float, theta: float = 0.0) -> Floats:
    """State of a composite-bearing model with the drum spinning steadily at ``rpm`` (angle ``theta``), displaced by
    ``dq`` and with velocities ``dv`` (drum rotation and angular velocity as world-frame vectors)."""
    from .rotation import quat_multiply

    lay = model.layout
    drum_lin, drum_rot = lay.generalised(DRUM, "translation"), lay.generalised(DRUM, "rotation")
    base = np.zeros(len(dq))
    base[: drum_lin.start] = dq[: drum_lin.start]  # case and tub
    y = displaced(model, y_eq, base, bristles_follow=True)
    spin = np.array([np.cos(theta / 2), 0.0, 0.0, np.sin(theta / 2)])
    q_eq = np.empty(4)
    quat_multiply(y_eq[lay.quaternion(DRUM)].copy(), spin, q_eq)
    phi = dq[drum_rot]
    angle = np.linalg.norm(phi)
    half = np.r_[np.cos(angle / 2), (np.sin(angle / 2) / angle if angle > 0 else 0.5) * phi]
    q = np.empty(4)
    quat_multiply(half, q_eq, q)
    y[lay.position(DRUM)] = y_eq[lay.position(DRUM)] + dq[drum_lin]
    y[lay.quaternion(DRUM)] = q / np.linalg.norm(q)
    for b in (CASE, TUB):
        y[lay.velocity(b)] = dv[lay.generalised(b, "translation")]
        y[lay.angular_velocity(b)] = dv[lay.generalised(b, "rotation")]
    Rd = matrices(y[lay.quaternion(DRUM)])[0]
    spin_axis = matrices(y_eq[lay.quaternion(DRUM)])[0][:, 2]  # the steady spin Ω₀ is about the drum axis at rest
    y[lay.velocity(DRUM)] = dv[drum_lin]
    y[lay.angular_velocity(DRUM)] = Rd.T @ (rpm * np.pi / 30.0 * spin_axis + dv[drum_rot])
    return y


def _spinning_accelerations(model: Model, par: Parameters, y: Floats) -> Floats:
    dy = np.empty(model.n_state)
    rhs(0.0, y, dy, par, np.zeros(model.n_dampers), model.workspace(), np.zeros(len(model.aux_names)), False)
    lay = model.layout
    acc = lay.generalised_rates(dy)
    rot = lay.generalised(DRUM, "rotation")
    acc[rot] = matrices(y[lay.quaternion(DRUM)])[0] @ acc[rot]  # the drum's angular acceleration in world axes
    return acc


def _composite_unbalance_response(
    model: Model, model_without: Model, y_eq: Floats, rpm: float, step: float = 1e-7
) -> Complexes:
    lay = model.layout
    omega = rpm * np.pi / 30.0
    n = GEN_SIZE * model.n_bodies
    Rd_eq = matrices(y_eq[lay.quaternion(DRUM)])[0]
    axis = omega * Rd_eq[:, 2]
    K1 = np.zeros((n, n))
    rot = lay.generalised(DRUM, "rotation")
    K1[rot, rot] = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    zero = np.zeros(n)

    def constraints(dq: Floats) -> Floats:
        return _composite_at_rest(model, _spinning_state(model_without, y_eq, dq, zero, rpm))[1]

    Jq = np.column_stack([(constraints(step * e) - constraints(-step * e)) / (2 * step) for e in np.eye(n)])
    C = np.block([[Jq, np.zeros_like(Jq)], [Jq @ K1, Jq]])
    B = scipy.linalg.null_space(C)
    par0 = constant_spin(model_without, rpm)
    G = np.empty((2 * n, B.shape[1]))
    for j in range(B.shape[1]):
        d = B[:, j]
        plus = _spinning_accelerations(
            model_without, par0, _spinning_state(model_without, y_eq, step * d[:n], step * d[n:], rpm)
        )
        minus = _spinning_accelerations(
            model_without, par0, _spinning_state(model_without, y_eq, -step * d[:n], -step * d[n:], rpm)
        )
        G[:n, j] = K1 @ d[:n] + d[n:]
        G[n:, j] = (plus - minus) / (2 * step)
    f = []
    for th in (0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi):
        a = _spinning_accelerations(
            model, constant_spin(model, rpm, th), _spinning_state(model, y_eq, zero, zero, rpm, th)
        )
        b = _spinning_accelerations(
            model_without,
            constant_spin(model_without, rpm, th),
            _spinning_state(model_without, y_eq, zero, zero, rpm, th),
        )
        f.append(a - b)
    forcing = 0.5 * (f[0] - f[2]) - 0.5j * (f[1] - f[3])
    Fr = B.T @ G
    Z = np.linalg.solve(1j * omega * np.eye(Fr.shape[0]) - Fr, B.T @ np.r_[np.zeros(n), forcing])
    response: Complexes = (B @ Z)[:n]
    return response
