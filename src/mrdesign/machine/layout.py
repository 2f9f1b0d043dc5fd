"""Where everything lives in the machine model's arrays: the state vector, the scalar parameters, the parameter and
workspace records, and the rows of the element tables. Every other module indexes through the names defined here.

State vector (`StateLayout`): per body (case, tub, drum with the composite bearing) position r [m] (world),
unit quaternion q, velocity v [m/s] (world) and angular velocity ω [rad/s] (body axes); then per damper the Bouc–Wen
internal states y [m], z [m], u [V] (unused by linear dampers); per foot the LuGre bristle deflection in the floor
plane (x, z) [m]; then the four work accumulators [J] of `ACCUMULATORS`.

Generalised coordinates (statics, modes): 6 per body, translation [m] (world) then rotation vector [rad] (body).

The compiled kernels read the offsets as module constants (numba freezes them at compilation) and the blocks
through the small helpers below, which LLVM inlines; the Python side uses the slices of `StateLayout`.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numba import njit

from ..numba_cache import KERNEL_OPTIONS, KernelOptions
from .rotation import Floats, Quat, Vec3


class InlineOptions(KernelOptions):
    """`KERNEL_OPTIONS` with numba's ``inline`` option."""

    inline: Literal["never", "always"]


INLINE: InlineOptions = {**KERNEL_OPTIONS, "inline": "always"}
"""Options of the small accessors and stage helpers: inlined into their callers in numba's own IR (left to LLVM,
the calls across the new functions cost the machine 30 % of its speed; benchmarks/machine_kernel.py)."""


def _offsets(fields: Iterable[tuple[str, int]]) -> dict[str, int]:
    """Offsets of consecutive fields ``(name, size)``, and the total under ``"size"``."""
    out: dict[str, int] = {}
    at = 0
    for name, size in fields:
        out[name] = at
        at += size
    out["size"] = at
    return out


# ---- the state vector --------------------------------------------------------------------------------------------
BODIES = ("case", "tub", "drum")
CASE, TUB, DRUM = 0, 1, 2
BODY_FIELDS = (("position", 3), ("quaternion", 4), ("velocity", 3), ("angular_velocity", 3))
_BODY = _offsets(BODY_FIELDS)
POSITION, QUATERNION, VELOCITY, OMEGA = (_BODY[name] for name, _ in BODY_FIELDS)
BODY_SIZE = _BODY["size"]
BODY_COMPONENTS = ("x", "y", "z", "q0", "q1", "q2", "q3", "vx", "vy", "vz", "wx", "wy", "wz")

DAMPER_FIELDS = ("y", "z", "u")
DAMPER_Y, DAMPER_Z, DAMPER_U = range(len(DAMPER_FIELDS))
DAMPER_SIZE = len(DAMPER_FIELDS)

FOOT_FIELDS = ("x", "z")  # bristle deflection in the floor plane
FOOT_SIZE = len(FOOT_FIELDS)

ACCUMULATORS = ("work_drive_J", "work_dampers_J", "work_friction_J", "work_other_J")
WORK_DRIVE, WORK_DAMPERS, WORK_FRICTION, WORK_OTHER = range(len(ACCUMULATORS))
N_ACC = len(ACCUMULATORS)

GEN_SIZE = 6  # generalised coordinates per body: translation (3), then rotation vector (3)

# typical magnitudes (absolute tolerance = rtol × scale)
BODY_SCALES = (0.01,) * 3 + (1.0,) * 4 + (0.1,) * 3 + (1.0,) * 3  # m, -, m/s, rad/s
DAMPER_SCALES = (0.01, 0.01, 1.0)  # m, m, V
FOOT_SCALE = 1e-3  # m
WORK_SCALE = 100.0  # J


@dataclass(frozen=True)
class StateLayout:
    """The blocks of the state vector of a machine with ``n_bodies`` bodies, ``n_dampers`` dampers and ``n_feet``
    feet, as slices (``y[layout.position(TUB)]``, ``states[:, layout.work()]``)."""

    n_bodies: int
    n_dampers: int
    n_feet: int

    @property
    def dampers_start(self) -> int:
        return BODY_SIZE * self.n_bodies

    @property
    def bristles_start(self) -> int:
        return self.dampers_start + DAMPER_SIZE * self.n_dampers

    @property
    def work_start(self) -> int:
        return self.bristles_start + FOOT_SIZE * self.n_feet

    @property
    def size(self) -> int:
        return self.work_start + N_ACC

    def body(self, b: int) -> slice:
        """All 13 states of body ``b``."""
        return slice(BODY_SIZE * b, BODY_SIZE * (b + 1))

    def _field(self, b: int, start: int, size: int) -> slice:
        o = BODY_SIZE * b + start
        return slice(o, o + size)

    def position(self, b: int) -> slice:
        return self._field(b, POSITION, 3)

    def quaternion(self, b: int) -> slice:
        return self._field(b, QUATERNION, 4)

    def velocity(self, b: int) -> slice:
        return self._field(b, VELOCITY, 3)

    def angular_velocity(self, b: int) -> slice:
        return self._field(b, OMEGA, 3)

    def damper(self, field: str) -> slice:
        """One internal state (``"y"``, ``"z"`` or ``"u"``) of every damper, in damper order."""
        o = self.dampers_start + DAMPER_FIELDS.index(field)
        return slice(o, o + DAMPER_SIZE * self.n_dampers, DAMPER_SIZE)

    def dampers(self) -> slice:
        return slice(self.dampers_start, self.bristles_start)

    def bristles(self) -> slice:
        """The bristle deflections of all feet, (x, z) per foot."""
        return slice(self.bristles_start, self.work_start)

    def work(self) -> slice:
        return slice(self.work_start, self.size)

    def views(self) -> dict[str, slice]:
        """Every named field of the state: {name: slice}; together they cover the state exactly once."""
        out: dict[str, slice] = {}
        for b in range(self.n_bodies):
            for name, _ in BODY_FIELDS:
                out[f"{BODIES[b]}_{name}"] = getattr(self, name)(b)
        for f in DAMPER_FIELDS:
            out[f"damper_{f}"] = self.damper(f)
        out["bristles"] = self.bristles()
        out["work"] = self.work()
        return out

    def names(self) -> list[str]:
        """Name of each entry of the state vector (units as in the module docstring)."""
        names = [f"{BODIES[b]}_{q}" for b in range(self.n_bodies) for q in BODY_COMPONENTS]
        names += [f"damper{i + 1}_{q}" for i in range(self.n_dampers) for q in DAMPER_FIELDS]
        names += [f"foot{i + 1}_bristle_{q}" for i in range(self.n_feet) for q in FOOT_FIELDS]
        return names + list(ACCUMULATORS)

    def scales(self) -> Floats:
        """Typical magnitude of each state (absolute tolerance = rtol × scale)."""
        return np.array(
            list(BODY_SCALES) * self.n_bodies
            + list(DAMPER_SCALES) * self.n_dampers
            + [FOOT_SCALE] * (FOOT_SIZE * self.n_feet)
            + [WORK_SCALE] * N_ACC
        )

    def generalised_rates(self, dy: Floats) -> Floats:
        """The accelerations in ``dy`` (a state's rate) as generalised rates: per body the world linear [m/s²], then
        the body angular acceleration [rad/s²]."""
        out = np.empty(GEN_SIZE * self.n_bodies)
        for b in range(self.n_bodies):
            out[self.generalised(b, "translation")] = dy[self.velocity(b)]
            out[self.generalised(b, "rotation")] = dy[self.angular_velocity(b)]
        return out

    def set_generalised_velocities(self, y: Floats, dv: Floats) -> None:
        """Write the generalised velocities ``dv`` (6 per body: world linear [m/s], body angular [rad/s]) into the
        state ``y`` (in place)."""
        for b in range(self.n_bodies):
            y[self.velocity(b)] = dv[self.generalised(b, "translation")]
            y[self.angular_velocity(b)] = dv[self.generalised(b, "rotation")]

    def generalised(self, b: int, part: str) -> slice:
        """``"translation"`` or ``"rotation"`` of body ``b`` in the generalised coordinates (6 per body)."""
        o = GEN_SIZE * b + (0 if part == "translation" else 3)
        return slice(o, o + 3)


# ---- compiled accessors (offsets of the blocks for nb bodies, nd dampers) -------------------------------------------
@njit(**INLINE)
def body_start(b: int) -> int:
    return BODY_SIZE * b


@njit(**INLINE)
def damper_start(nb: int, i: int) -> int:
    """Index of damper ``i``'s first internal state (y)."""
    return BODY_SIZE * nb + DAMPER_SIZE * i


@njit(**INLINE)
def foot_start(nb: int, nd: int, i: int) -> int:
    """Index of foot ``i``'s bristle deflection x."""
    return BODY_SIZE * nb + DAMPER_SIZE * nd + FOOT_SIZE * i


@njit(**INLINE)
def work_start(nb: int, nd: int, nf: int) -> int:
    return BODY_SIZE * nb + DAMPER_SIZE * nd + FOOT_SIZE * nf


@njit(**INLINE)
def vec3(y: Floats, i: int) -> Vec3:
    return (y[i], y[i + 1], y[i + 2])


@njit(**INLINE)
def body_position(y: Floats, b: int) -> Vec3:
    return vec3(y, BODY_SIZE * b + POSITION)


@njit(**INLINE)
def body_velocity(y: Floats, b: int) -> Vec3:
    return vec3(y, BODY_SIZE * b + VELOCITY)


@njit(**INLINE)
def body_omega(y: Floats, b: int) -> Vec3:
    """Angular velocity in body axes [rad/s]."""
    return vec3(y, BODY_SIZE * b + OMEGA)


@njit(**INLINE)
def body_quaternion(y: Floats, b: int) -> Quat:
    o = BODY_SIZE * b + QUATERNION
    return (y[o], y[o + 1], y[o + 2], y[o + 3])


@njit(**INLINE)
def set_body_quaternion(y: Floats, b: int, q: Quat | Floats) -> None:
    o = BODY_SIZE * b + QUATERNION
    for i in range(4):
        y[o + i] = q[i]


@njit(**INLINE)
def normalise_quaternions(y: Floats, nb: int) -> None:
    """Scale each body's quaternion to unit length (integration drift is of the order of the local error)."""
    for b in range(nb):
        o = BODY_SIZE * b + QUATERNION
        s = np.sqrt(y[o] ** 2 + y[o + 1] ** 2 + y[o + 2] ** 2 + y[o + 3] ** 2)
        for i in range(4):
            y[o + i] /= s


# ---- the scalar parameter vector P (Parameters.scalars) ---------------------------------------------------------
SCALAR_FIELDS = (
    ("gravity", 1),  # m/s²
    ("case_mass", 1),  # kg
    ("case_inertia", 3),  # kg m², principal, about the case's centre of mass
    ("tub_mass", 1),  # kg, tub body (with the drum and unbalance for the revolute bearing)
    ("drum_axial_inertia", 1),  # kg m²
    ("drum_mass", 1),  # kg
    ("floor_height", 1),  # m
    ("foot_stiffness", 1),  # N/m
    ("foot_damping", 1),  # N s/m
    ("mu_static", 1),
    ("mu_kinetic", 1),
    ("bristle_stiffness", 1),  # 1/m (LuGre σ0 per unit normal force)
    ("bristle_damping", 1),  # s/m
    ("stribeck_velocity", 1),  # m/s
    ("boucwen", 1),  # 1: Bouc–Wen dampers, 0: linear
    ("linear_damping", 1),  # N s/m
    ("contact_stiffness", 1),  # N/m^exponent
    ("contact_exponent", 1),
    ("contact_alpha", 1),  # s/m (Hunt–Crossley)
    ("contact_friction", 1),
    ("tub_cabinet_clearance", 1),  # m, radial
    ("tub_drum_clearance", 1),  # m
    ("tub_drum_z", 1),  # m
    ("bearing_front_z", 1),  # m
    ("bearing_rear_z", 1),  # m
    ("bearing_stiffness", 1),  # N/m
    ("bearing_damping", 1),  # N s/m
    ("composite", 1),  # 1: composite bearing, 0: revolute
    ("baumgarte_rate", 1),  # 1/s
    ("drum_radius", 1),  # m
    ("case_cg", 3),  # m, world, as drawn
    ("drum_cg_z", 1),  # m
    ("breakaway_fraction", 1),
    ("fixed_cabinet", 1),  # 1: the cabinet is held still
    ("push_rate", 1),  # N/s
    ("tub_cabinet_axial_clearance", 1),  # m
)
SCALAR_OFFSETS = _offsets(SCALAR_FIELDS)
N_SCALARS = SCALAR_OFFSETS["size"]
I_G = SCALAR_OFFSETS["gravity"]
I_CASE_M = SCALAR_OFFSETS["case_mass"]
I_CASE_J = SCALAR_OFFSETS["case_inertia"]
I_TUB_M = SCALAR_OFFSETS["tub_mass"]
I_DRUM_JA = SCALAR_OFFSETS["drum_axial_inertia"]
I_DRUM_M = SCALAR_OFFSETS["drum_mass"]
I_FLOOR = SCALAR_OFFSETS["floor_height"]
I_KN = SCALAR_OFFSETS["foot_stiffness"]
I_CN = SCALAR_OFFSETS["foot_damping"]
I_MUS = SCALAR_OFFSETS["mu_static"]
I_MUK = SCALAR_OFFSETS["mu_kinetic"]
I_SIG0 = SCALAR_OFFSETS["bristle_stiffness"]
I_SIG1 = SCALAR_OFFSETS["bristle_damping"]
I_VS = SCALAR_OFFSETS["stribeck_velocity"]
I_DAMPER = SCALAR_OFFSETS["boucwen"]
I_CLIN = SCALAR_OFFSETS["linear_damping"]
I_CK = SCALAR_OFFSETS["contact_stiffness"]
I_CEXP = SCALAR_OFFSETS["contact_exponent"]
I_CALPHA = SCALAR_OFFSETS["contact_alpha"]
I_CMU = SCALAR_OFFSETS["contact_friction"]
I_CLEAR_TC = SCALAR_OFFSETS["tub_cabinet_clearance"]
I_CLEAR_TD = SCALAR_OFFSETS["tub_drum_clearance"]
I_TD_Z = SCALAR_OFFSETS["tub_drum_z"]
I_FRONT_Z = SCALAR_OFFSETS["bearing_front_z"]
I_REAR_Z = SCALAR_OFFSETS["bearing_rear_z"]
I_KB = SCALAR_OFFSETS["bearing_stiffness"]
I_CB = SCALAR_OFFSETS["bearing_damping"]
I_BEARING = SCALAR_OFFSETS["composite"]
I_BAUM = SCALAR_OFFSETS["baumgarte_rate"]
I_DRUM_R = SCALAR_OFFSETS["drum_radius"]
I_CASE_CG = SCALAR_OFFSETS["case_cg"]
I_DRUM_CGZ = SCALAR_OFFSETS["drum_cg_z"]
I_BREAK = SCALAR_OFFSETS["breakaway_fraction"]
I_FIXED = SCALAR_OFFSETS["fixed_cabinet"]
I_PUSH = SCALAR_OFFSETS["push_rate"]
I_CLEAR_AX = SCALAR_OFFSETS["tub_cabinet_axial_clearance"]

# ---- rows of the element tables ----------------------------------------------------------------------------------
# springs: cabinet node (3, relative to the case's centre of mass, world axes as drawn), tub node (3, tub axes),
# stiffness [N/m], free length [m]; dampers: the two nodes, installed length [m]; feet: position (3); unbalance:
# mass [kg], radius [m], angle [rad], axial position [m]; spin: t [s], Ω [rad/s], θ [rad]
CABINET_NODE, TUB_NODE = slice(0, 3), slice(3, 6)
CAB_X, TUB_X = 0, 3  # first column of each node
SPRING_STIFFNESS, SPRING_FREE_LENGTH = 6, 7
DAMPER_INSTALLED_LENGTH = 6
UNB_MASS, UNB_RADIUS, UNB_ANGLE, UNB_Z = 0, 1, 2, 3
SPIN_T, SPIN_OMEGA, SPIN_THETA = 0, 1, 2

Parameters = namedtuple(
    "Parameters",
    (
        "scalars",  # P (N_SCALARS,): named by the I_* offsets
        "tub_inertia",  # (3, 3) kg m² about the tub origin, rigid part of the tub body
        "tub_moment",  # (3,) kg m, its first moment
        "drum_inertia",  # (3, 3) kg m² drum body (composite bearing)
        "drum_moment",  # (3,) kg m
        "unbalance",  # (n, 4) unbalance masses turning with the prescribed angle (revolute bearing)
        "springs",  # (ns, 8)
        "dampers",  # (nd, 7)
        "feet",  # (nf, 3) foot positions relative to the case's centre of mass
        "stations",  # (n,) axial stations of the tub-cabinet stops [m]
        "spin",  # (k, 3) spin table
        "boucwen",  # packed Bouc–Wen parameters (mrdesign.damper.boucwen.PACKED_ORDER)
    ),
)
"""The parameter record the compiled kernels take (a tuple to numba: reading a field costs nothing)."""

Workspace = namedtuple(
    "Workspace",
    (
        "matrix",  # (16, 16) the constrained system (row 0: the right-hand side of the bodies' equations)
        "solution",  # (16,) its solution: body-frame accelerations, then the constraint multipliers
        "jacobian",  # (N_COMPOSITE, 12) constraint Jacobian
        "gamma",  # (N_COMPOSITE,) constraint acceleration terms
        "phi",  # (N_COMPOSITE,) constraint violations
        "phi_t",  # (N_COMPOSITE,) their explicit time derivatives
        "forces",  # (3, 3) world force on each body [N]
        "moments",  # (3, 3) world moment about each body's reference point [N m]
        "tub_inertia",  # (3, 3) inertia of the tub body with the unbalance [kg m²]
        "unbalance",  # (n, 9) tub-frame position, velocity, acceleration of each unbalance mass
    ),
)
"""Scratch arrays of the compiled right-hand side (allocated once per integration)."""

Sensing = namedtuple("Sensing", ("nodes", "p0", "i_stroke", "i_accel"))
"""What a compiled controller's sensors need: each damper's tub node (body axes) and its world position at the
reference state [m], and the index in the auxiliary outputs of the first damper's stroke and case acceleration."""
