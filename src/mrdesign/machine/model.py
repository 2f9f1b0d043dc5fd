"""Assembly of the washing-machine model: parameter packing, state layout and the compiled equations of motion.

Bodies: the case (cabinet, index 0, reference point at its centre of mass) and the tub (index 1, reference point at
the origin of the machine frame, on the drum axis). With the ``revolute`` bearing the drum and its unbalance masses
belong to the tub body and turn by the prescribed angle θ(t) (minimal coordinates); with the ``composite`` bearing
the drum is body 2, tied to the tub by constraint equations (`.bearings`).

The state vector, the scalar parameters and the parameter and workspace records are laid out in `.layout`
(per body r, q, v, ω; per damper the Bouc–Wen y, z, u; per foot the LuGre bristles; four work accumulators [J]: work
of the drive, work absorbed by the dampers, by the foot friction, and by all other dissipative elements). The
right-hand side `rhs` reads as its physics: the force elements (`_springs`, `_dampers`,
`_feet`, `_tub_stops`, `_bearing_and_rim`), then the bodies (`_case_accelerations`,
`_tub_loads` and `_revolute_tub` or `_composite_tub_drum`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from ..numba_cache import KERNEL_OPTIONS
from ..damper.boucwen import PACKED_ORDER, BoucWenParameters, damper_rates
from ..errors import InputError
from .bearings import N_COMPOSITE, composite_constraints, radial_bearing
from .bodies import constrained_solve, point_inertia, spatial_solve
from .config import MachineConfig, unbalance_masses
from .forces import foot_normal, hunt_crossley, lugre_rate
from .layout import (
    INLINE,
    CAB_X,
    CASE,
    DAMPER_INSTALLED_LENGTH,
    DAMPER_U,
    DAMPER_Y,
    DAMPER_Z,
    DRUM,
    GEN_SIZE,
    I_BAUM,
    I_BEARING,
    I_BREAK,
    I_CALPHA,
    I_CASE_CG,
    I_CASE_J,
    I_CASE_M,
    I_CB,
    I_CEXP,
    I_CK,
    I_CLEAR_AX,
    I_CLEAR_TC,
    I_CLEAR_TD,
    I_CLIN,
    I_CMU,
    I_CN,
    I_DAMPER,
    I_DRUM_CGZ,
    I_DRUM_JA,
    I_DRUM_M,
    I_DRUM_R,
    I_FIXED,
    I_FLOOR,
    I_FRONT_Z,
    I_G,
    I_KB,
    I_KN,
    I_MUK,
    I_MUS,
    I_PUSH,
    I_REAR_Z,
    I_SIG0,
    I_SIG1,
    I_TD_Z,
    I_TUB_M,
    I_VS,
    N_SCALARS,
    OMEGA,
    POSITION,
    QUATERNION,
    SPIN_OMEGA,
    SPIN_T,
    SPIN_THETA,
    SPRING_FREE_LENGTH,
    SPRING_STIFFNESS,
    TUB,
    TUB_X,
    UNB_ANGLE,
    UNB_MASS,
    UNB_RADIUS,
    UNB_Z,
    VELOCITY,
    WORK_DAMPERS,
    WORK_DRIVE,
    WORK_FRICTION,
    WORK_OTHER,
    Parameters,
    StateLayout,
    Workspace,
    body_omega,
    body_position,
    body_quaternion,
    body_start,
    body_velocity,
    damper_start,
    foot_start,
    set_body_quaternion,
    work_start,
)
from .rotation import Floats, add, cross, dot, mul, quat_rotate_body, rot, scale, sub, tmul

BEARINGS = ("revolute", "composite")
STANDARD_GRAVITY = 9.80665  # m/s^2 (CGPM 1901)
# 1/s: above the tub modes (<= 18 rad/s). Faster constraint dynamics cost steps for little accuracy: at 200 1/s the
# 90 s profile took 19 % more steps, for a tub error against a tight run of 3.0e-9 m instead of 2.4e-9 m (at 0.2 kg
# unbalance 1.0e-9 instead of 3.3e-9 m; benchmarks/machine.py and the closing note of issue 16)
BAUMGARTE_RATE = 50.0
PENETRATION_LIMIT_M = 0.02
"""Deepest contact penetration a run may reach [m]: a foot 20 mm into the floor carries 10 kN on the shipped
5e5 N/m (50 times its static load), a tub stop or drum rim 20 mm into its counterpart 2.8 kN on the shipped
K = 1e6 N/m^1.5 (twice the 0.5 kg unbalance's force at 1000 rpm); beyond it the contact laws are outside their
range and the run stops (`mrdesign.machine.failures.ContactPenetrationError`)."""


@dataclass
class Model:
    """The packed, compiled-ready model of one machine with one bearing model and one damper law.

    Build with `build_model`. ``par`` is the `.layout.Parameters` record the compiled functions take;
    ``layout`` names the blocks of the state vector (`.layout.StateLayout`); ``aux_names`` names the
    auxiliary outputs.
    """

    config: MachineConfig
    bearing: str
    damper: BoucWenParameters | None
    par: Parameters
    layout: StateLayout
    aux_names: list[str] = field(default_factory=list)

    @property
    def n_bodies(self) -> int:
        return self.layout.n_bodies

    @property
    def n_state(self) -> int:
        return self.layout.size

    @property
    def n_dampers(self) -> int:
        return self.layout.n_dampers

    @property
    def n_feet(self) -> int:
        return self.layout.n_feet

    @property
    def offsets(self) -> dict[str, int]:
        """First index of the dampers' internal states, the feet's bristles and the work accumulators."""
        lay = self.layout
        return {"damper": lay.dampers_start, "bristle": lay.bristles_start, "work": lay.work_start}

    @property
    def scales(self) -> np.ndarray:
        """Typical magnitude of each state (absolute tolerance = rtol × scale)."""
        return self.layout.scales()

    @property
    def fixed_cabinet(self) -> bool:
        """True when the cabinet is held still (a rigid rig instead of feet on the floor)."""
        return bool(self.par.scalars[I_FIXED] > 0.5)

    def workspace(self) -> Workspace:
        return make_workspace(self.par.unbalance.shape[0])

    @property
    def state_names(self) -> list[str]:
        """Name of each entry of the state vector (units as in `.layout`)."""
        return self.layout.names()

    def derivative(
        self, t: float, y: ArrayLike, volts: ArrayLike, want_aux: bool = False, at_rest: bool = False
    ) -> tuple[Floats, Floats]:
        """(ẏ, aux) at time ``t`` [s] for command voltages ``volts`` [V] (one per damper).

        ``at_rest=True`` evaluates with the drum held still (no spin speed or acceleration), for statics.
        """
        dy = np.empty(self.n_state)
        aux = np.zeros(len(self.aux_names))
        par = self.par_at_rest() if at_rest else self.par
        rhs(float(t), np.asarray(y, float), dy, par, np.asarray(volts, float), self.workspace(), aux, want_aux)
        return dy, aux

    def par_at_rest(self) -> Parameters:
        """The parameters with the spin profile replaced by a drum at rest at θ = 0."""
        return self.par._replace(spin=np.zeros((1, 3)))

    def energy(self, t: float, y: ArrayLike) -> float:
        """Mechanical energy (kinetic + gravity + elastic) [J]."""
        energy: float = mechanical_energy(float(t), np.asarray(y, float), self.par)
        return energy


def build_model(
    cfg: MachineConfig,
    bearing: str = "revolute",
    damper: BoucWenParameters | None = None,
    fixed_cabinet: bool = False,
    push_rate: float = 0.0,
) -> Model:
    """Pack a machine into a `Model`.

    Parameters
    ----------
    cfg : MachineConfig
        The machine.
    bearing : {"revolute", "composite"}
        Tub–drum bearing model.
    damper : BoucWenParameters, optional
        Bouc–Wen damper law (used when ``cfg.dampers.model == "boucwen"``); default: the shipped Spencer et
        al. (1997) set scaled by ``dampers.force_scale``.
    fixed_cabinet : bool
        Hold the cabinet still at its drawn position (a rigid test rig; the feet carry nothing), e.g. to compare
        the suspension alone with another code.
    push_rate : float
        A horizontal push on the cabinet's centre of mass along +x growing as F = push_rate · t [N/s] (a pull test
        of the foot friction; its work is booked with the drive's).
    """
    if bearing not in BEARINGS:
        raise InputError(f"must be one of {', '.join(BEARINGS)}, got {bearing!r}", field="bearing")
    composite = bearing == "composite"
    P = np.zeros(N_SCALARS)
    P[I_G] = STANDARD_GRAVITY
    cab, feet, tub, drum, brg = cfg.cabinet, cfg.feet, cfg.tub, cfg.drum, cfg.bearings
    P[I_CASE_M] = cab.mass
    P[I_CASE_J : I_CASE_J + 3] = cab.inertia
    P[I_CASE_CG : I_CASE_CG + 3] = cab.cg
    unb = unbalance_masses(cfg)
    # rigid part of the tub body: tub, plus the drum (axisymmetric, centre on the axis) with a revolute bearing
    Jt = np.diag(tub.inertia) + point_inertia(tub.mass, tub.cg)
    Ct = tub.mass * tub.cg
    Mt = tub.mass
    Jd = np.diag(drum.inertia) + point_inertia(drum.mass, drum.cg)
    Cd = drum.mass * drum.cg
    Md = drum.mass
    if composite:
        for m, rad, ang, z in unb:  # the unbalance turns with the drum body
            s = np.array([rad * np.cos(ang), rad * np.sin(ang), z])
            Jd += point_inertia(m, s)
            Cd = Cd + m * s
            Md += m
    else:
        Jt, Ct, Mt = Jt + Jd, Ct + Cd, Mt + Md
    P[I_TUB_M], P[I_DRUM_M] = Mt, Md
    P[I_DRUM_JA] = drum.inertia[2]
    P[I_DRUM_R] = drum.radius
    P[I_DRUM_CGZ] = drum.cg[2]
    P[I_FLOOR] = float(np.min(feet.positions[:, 1]))
    P[I_KN], P[I_CN], P[I_MUS], P[I_MUK] = feet.k_normal, feet.c_normal, feet.mu_static, feet.mu_kinetic
    P[I_SIG0], P[I_SIG1], P[I_VS] = feet.bristle_stiffness, feet.bristle_damping, feet.stribeck_velocity
    P[I_BREAK] = feet.breakaway_fraction
    dmp = cfg.dampers
    P[I_DAMPER] = 1.0 if dmp.model == "boucwen" else 0.0
    P[I_CLIN] = dmp.linear_damping
    con = cfg.contact
    P[I_CK], P[I_CEXP], P[I_CALPHA], P[I_CMU] = con.stiffness, con.exponent, con.hc_alpha, con.friction
    P[I_CLEAR_TC], P[I_CLEAR_TD], P[I_TD_Z] = con.tub_cabinet_clearance, con.tub_drum_clearance, con.tub_drum_z
    P[I_CLEAR_AX] = con.tub_cabinet_axial_clearance
    P[I_FRONT_Z], P[I_REAR_Z], P[I_KB] = brg.front_z, brg.rear_z, brg.radial_stiffness
    # bearing damping from the damping ratio of the drum's radial mode on the bearing stiffness
    P[I_CB] = 2.0 * brg.damping_ratio * np.sqrt(brg.radial_stiffness * drum.mass)
    P[I_BEARING] = 1.0 if composite else 0.0
    P[I_BAUM] = BAUMGARTE_RATE
    P[I_FIXED] = 1.0 if fixed_cabinet else 0.0
    P[I_PUSH] = float(push_rate)
    cg_case = cab.cg
    sp = cfg.springs
    springs = np.column_stack(
        [
            sp.cabinet_nodes - cg_case,
            sp.tub_nodes,
            np.full(len(sp.tub_nodes), sp.stiffness),
            np.full(len(sp.tub_nodes), sp.free_length),
        ]
    )
    dampers = np.column_stack(
        [
            dmp.cabinet_nodes - cg_case,
            dmp.tub_nodes,
            np.linalg.norm(dmp.tub_nodes - dmp.cabinet_nodes, axis=1),
        ]
    )
    feet_b = feet.positions - cg_case
    stations = np.asarray(con.tub_cabinet_z, float)
    spin = spin_table(cfg.spin_profile.t, cfg.spin_profile.rpm)
    if damper is None and dmp.model == "boucwen":
        damper = BoucWenParameters.thesis().scaled(dmp.force_scale)
    bw = damper.packed() if damper is not None else np.zeros(len(PACKED_ORDER))
    par = Parameters(
        P, Jt, Ct, Jd, Cd, unb if not composite else np.zeros((0, 4)), springs, dampers, feet_b, stations, spin, bw
    )
    nb = 3 if composite else 2
    nd, nf, ns = len(dampers), len(feet_b), len(springs)
    aux_names = (
        [f"spring{i + 1}_force_N" for i in range(ns)]
        + [f"damper{i + 1}_{q}" for q in ("stroke_m", "velocity_m_s", "force_N") for i in range(nd)]
        + [f"foot{i + 1}_{q}" for q in ("normal_N", "slip_m_s", "friction_N") for i in range(nf)]
        + [f"tub_cabinet_contact{i + 1}_N" for i in range(len(stations))]
        + ["tub_cabinet_contact_axial_N"]
        + ["bearing_force_N", "tub_drum_contact_N", "drive_torque_Nm"]
        + [f"case_accel_damper{i + 1}_m_s2" for i in range(nd)]
        + ["max_penetration_m", "constraint_violation_m"]
    )
    model_damper = damper if dmp.model == "boucwen" else None
    return Model(cfg, bearing, model_damper, par, StateLayout(nb, nd, nf), aux_names)


def spin_table(t: ArrayLike, rpm: ArrayLike) -> Floats:
    """Rows (t [s], Ω [rad/s], θ [rad]) at the knots of a piecewise-linear speed profile (θ integrated exactly)."""
    times = np.asarray(t, float)
    w = np.asarray(rpm, float) * (2 * np.pi / 60.0)
    theta = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(times))])
    return np.column_stack([times, w, theta])


@njit(**KERNEL_OPTIONS)
def spin_state(spin: Floats, t: float) -> tuple[float, float, float]:
    """Prescribed spin angle [rad], speed [rad/s] and acceleration [rad/s²] at time ``t`` [s]."""
    T, W, TH = SPIN_T, SPIN_OMEGA, SPIN_THETA
    n = spin.shape[0]
    if t >= spin[n - 1, T]:
        tau = t - spin[n - 1, T]
        return spin[n - 1, TH] + spin[n - 1, W] * tau, spin[n - 1, W], 0.0
    k = 0
    while k < n - 2 and t >= spin[k + 1, T]:
        k += 1
    tau = t - spin[k, T]
    acc = (spin[k + 1, W] - spin[k, W]) / (spin[k + 1, T] - spin[k, T])
    return spin[k, TH] + spin[k, W] * tau + 0.5 * acc * tau * tau, spin[k, W] + acc * tau, acc


def make_workspace(n_unbalance: int = 0) -> Workspace:
    """Scratch arrays for the compiled right-hand side (allocated once per integration; see `.Workspace`)."""
    return Workspace(
        np.zeros((16, 16)),
        np.zeros(16),
        np.zeros((N_COMPOSITE, 12)),
        np.zeros(N_COMPOSITE),
        np.zeros(N_COMPOSITE),
        np.zeros(N_COMPOSITE),
        np.zeros((3, 3)),
        np.zeros((3, 3)),
        np.zeros((3, 3)),
        np.zeros((max(n_unbalance, 1), 9)),
    )


N_BODY_EQUATIONS = 2 * GEN_SIZE  # the tub's and the drum's Newton–Euler equations, before the constraints


# ---- kinematics -----------------------------------------------------------------------------------------------------
@njit(**INLINE)
def body_frame(y, b):
    """Body ``b``'s frame in state ``y``: position r [m], velocity v [m/s], body angular velocity ω [rad/s], rotation
    matrix R (row-major 9-tuple) and world angular velocity R ω [rad/s]."""
    r, v, w = body_position(y, b), body_velocity(y, b), body_omega(y, b)
    q = body_quaternion(y, b)
    R = rot(q[0], q[1], q[2], q[3])
    return r, v, w, R, mul(R, w)


@njit(**INLINE)
def _case_and_tub(y):
    """The case's and the tub's frames (`body_frame`), flattened."""
    rc, vc, wc, Rc, Wc = body_frame(y, CASE)
    rt, vt, wt, Rt, Wt = body_frame(y, TUB)
    return rc, vc, wc, Rc, Wc, rt, vt, wt, Rt, Wt


@njit(**KERNEL_OPTIONS)
def _line(row, Rc, rc, Rt, rt):
    """A cabinet-to-tub element (row: cabinet node, tub node in body axes): the two arms, the two world points,
    the length and the unit vector from cabinet to tub."""
    a = mul(Rc, (row[CAB_X], row[CAB_X + 1], row[CAB_X + 2]))
    pb = mul(Rt, (row[TUB_X], row[TUB_X + 1], row[TUB_X + 2]))
    Pa, Pb = add(rc, a), add(rt, pb)
    d = sub(Pb, Pa)
    L = np.sqrt(dot(d, d))
    return a, pb, Pa, Pb, L, scale(1.0 / L, d)


@njit(**KERNEL_OPTIONS)
def _apply(F, Mo, b, rb, point, f):
    """Add the world force ``f`` acting at world ``point`` to body ``b`` (force and moment about its reference)."""
    arm = sub(point, rb)
    m = cross(arm, f)
    for i in range(3):
        F[b, i] += f[i]
        Mo[b, i] += m[i]


@njit(**KERNEL_OPTIONS)
def _stop_friction(mu, fn, vrel, ddot, e):
    """Coulomb friction at a contact, regularised below 1 mm/s of slip: (force on the moving side, slip velocity)."""
    slip = sub(vrel, scale(ddot, e))
    speed = np.sqrt(dot(slip, slip) + 1e-6)
    return scale(-mu * fn / speed, slip), slip


@njit(**KERNEL_OPTIONS)
def _unbalance_kinematics(unb, th, thd, thdd, out):
    """Tub-frame position s, velocity ṡ and acceleration s̈ of each unbalance mass (revolute bearing), rows of 9."""
    for k in range(unb.shape[0]):
        rad, ang, z = unb[k, UNB_RADIUS], unb[k, UNB_ANGLE], unb[k, UNB_Z]
        c, s = np.cos(th + ang), np.sin(th + ang)
        out[k, 0], out[k, 1], out[k, 2] = rad * c, rad * s, z
        out[k, 3], out[k, 4], out[k, 5] = -rad * s * thd, rad * c * thd, 0.0
        out[k, 6], out[k, 7], out[k, 8] = (
            -rad * s * thdd - rad * c * thd * thd,
            rad * c * thdd - rad * s * thd * thd,
            0.0,
        )


@njit(**KERNEL_OPTIONS)
def _tub_mass_properties(P, Jt0, Ct0, unb, ukin, J):
    """Mass [kg], first moment [kg m] and inertia about the tub origin [kg m²] of the tub body (with unbalance)."""
    m = P[I_TUB_M]
    cx, cy, cz = Ct0[0], Ct0[1], Ct0[2]
    for i in range(3):
        for j in range(3):
            J[i, j] = Jt0[i, j]
    for k in range(unb.shape[0]):
        mk = unb[k, UNB_MASS]
        s0, s1, s2 = ukin[k, 0], ukin[k, 1], ukin[k, 2]
        m += mk
        cx += mk * s0
        cy += mk * s1
        cz += mk * s2
        s = (s0, s1, s2)
        ss = s0 * s0 + s1 * s1 + s2 * s2
        for i in range(3):
            for j in range(3):
                J[i, j] += mk * ((ss if i == j else 0.0) - s[i] * s[j])
    return m, (cx, cy, cz)


@njit(**KERNEL_OPTIONS)
def _jmul(J, w):
    return (
        J[0, 0] * w[0] + J[0, 1] * w[1] + J[0, 2] * w[2],
        J[1, 0] * w[0] + J[1, 1] * w[1] + J[1, 2] * w[2],
        J[2, 0] * w[0] + J[2, 1] * w[1] + J[2, 2] * w[2],
    )


@njit(**KERNEL_OPTIONS)
def damper_motion(y, dampers, x_out, xdot_out):
    """Stroke x [m] (from the installed length) and stroke rate ẋ [m/s] of each damper (rows of ``dampers``, as
    packed by `build_model`) in state ``y``."""
    rc, vc, wc, Rc, Wc, rt, vt, wt, Rt, Wt = _case_and_tub(y)
    for i in range(dampers.shape[0]):
        a, pb, Pa, Pb, L, e = _line(dampers[i], Rc, rc, Rt, rt)
        x_out[i] = L - dampers[i, DAMPER_INSTALLED_LENGTH]
        xdot_out[i] = dot(e, sub(add(vt, cross(Wt, pb)), add(vc, cross(Wc, a))))


@njit(**KERNEL_OPTIONS)
def tub_node_motion(y, nodes, p0, disp, vel):
    """World displacement from ``p0`` [m] and velocity [m/s] of tub-fixed points ``nodes`` (body axes) in state ``y``."""
    rt, vt, wt, Rt, Wt = body_frame(y, TUB)
    for i in range(nodes.shape[0]):
        arm = mul(Rt, (nodes[i, 0], nodes[i, 1], nodes[i, 2]))
        v = add(vt, cross(Wt, arm))
        for k in range(3):
            disp[i, k] = rt[k] + arm[k] - p0[i, k]
            vel[i, k] = v[k]


@njit(**KERNEL_OPTIONS)
def sensor_signals(t, y, dy, volts, par, ws, aux, sensing, disp, vel, signals):
    """The signals a sampled controller reads at time ``t`` [s] in state ``y``, one column per damper.

    Rows of ``signals``: stroke [m], stroke rate [m/s], vertical displacement from ``sensing.p0`` [m] and vertical
    velocity [m/s] of each damper's tub node (``sensing.nodes``, body axes), case acceleration along each damper
    [m/s²] and damper force [N] (as in `mrdesign.machine.simulate.Sensors`). ``dy`` (the state's rate),
    ``aux`` (all outputs), ``disp`` and ``vel`` (n, 3) are filled on the way; ``sensing.i_stroke`` and
    ``sensing.i_accel`` index the first damper's stroke and acceleration in ``aux``.
    """
    rhs(t, y, dy, par, volts, ws, aux, True)
    tub_node_motion(y, sensing.nodes, sensing.p0, disp, vel)
    nd = sensing.nodes.shape[0]
    i_stroke, i_accel = sensing.i_stroke, sensing.i_accel
    for i in range(nd):
        signals[0, i] = aux[i_stroke + i]
        signals[1, i] = aux[i_stroke + nd + i]
        signals[2, i] = disp[i, 1]
        signals[3, i] = vel[i, 1]
        signals[4, i] = aux[i_accel + i]
        signals[5, i] = aux[i_stroke + 2 * nd + i]


# ---- force elements (each adds its forces to F, Mo and books its power) ----------------------------------------------
@njit(**INLINE)
def _springs(springs, case, tub, F, Mo, aux, ia, want_aux):
    """Top springs: tension T = k (L − L0) along the line from the cabinet node to the tub node."""
    rc, vc, wc, Rc, Wc = case
    rt, vt, wt, Rt, Wt = tub
    for i in range(springs.shape[0]):
        a, pb, Pa, Pb, L, e = _line(springs[i], Rc, rc, Rt, rt)
        T = springs[i, SPRING_STIFFNESS] * (L - springs[i, SPRING_FREE_LENGTH])
        _apply(F, Mo, TUB, rt, Pb, scale(-T, e))
        _apply(F, Mo, CASE, rc, Pa, scale(T, e))
        if want_aux:
            aux[ia + i] = T


@njit(**INLINE)
def _dampers(y, dy, par, volts, nb, case, tub, F, Mo, aux, ia, want_aux):
    """MR dampers: stroke x = L − L_installed, force F resisting extension (Spencer sign), Bouc–Wen internal states
    (Spencer et al. 1997) or a linear dashpot. Writes the internal states' rates; returns the power absorbed [W]."""
    rc, vc, wc, Rc, Wc = case
    rt, vt, wt, Rt, Wt = tub
    P, dampers, bw = par.scalars, par.dampers, par.boucwen
    nd = dampers.shape[0]
    boucwen = P[I_DAMPER] > 0.5
    power = 0.0
    for i in range(nd):
        a, pb, Pa, Pb, L, e = _line(dampers[i], Rc, rc, Rt, rt)
        va = add(vc, cross(Wc, a))
        vb = add(vt, cross(Wt, pb))
        x = L - dampers[i, DAMPER_INSTALLED_LENGTH]
        xdot = dot(e, sub(vb, va))
        j = damper_start(nb, i)
        if boucwen:
            ydot, zdot, udot, f = damper_rates(bw, y[j + DAMPER_Y], y[j + DAMPER_Z], y[j + DAMPER_U], x, xdot, volts[i])
            dy[j + DAMPER_Y], dy[j + DAMPER_Z], dy[j + DAMPER_U] = ydot, zdot, udot
        else:
            f = P[I_CLIN] * xdot
            dy[j + DAMPER_Y], dy[j + DAMPER_Z], dy[j + DAMPER_U] = 0.0, 0.0, 0.0
        _apply(F, Mo, TUB, rt, Pb, scale(-f, e))
        _apply(F, Mo, CASE, rc, Pa, scale(f, e))
        power += f * xdot
        if want_aux:
            aux[ia + i], aux[ia + nd + i], aux[ia + 2 * nd + i] = x, xdot, f
    return power


@njit(**INLINE)
def _feet(y, dy, par, nb, case, F, Mo, aux, ia, want_aux):
    """Feet on the floor: unilateral Kelvin–Voigt normal force, LuGre friction in the floor plane (bristle states).
    Returns (power of the normal damping [W], power of the friction [W], deepest penetration [m])."""
    rc, vc, wc, Rc, Wc = case
    P, feet = par.scalars, par.feet
    nd, nf = par.dampers.shape[0], feet.shape[0]
    w_other = 0.0
    w_fric = 0.0
    depth = 0.0
    for i in range(nf):
        a = mul(Rc, (feet[i, 0], feet[i, 1], feet[i, 2]))
        Pf = add(rc, a)
        vf = add(vc, cross(Wc, a))
        delta = P[I_FLOOR] - Pf[1]
        depth = max(depth, delta)
        fn, fel = foot_normal(P[I_KN], P[I_CN], delta, -vf[1])
        w_other += (fn - fel) * (-vf[1])
        j = foot_start(nb, nd, i)
        zx, zz = y[j], y[j + 1]
        dzx, dzz = lugre_rate(P[I_MUS], P[I_MUK], P[I_VS], P[I_SIG0], P[I_BREAK], vf[0], vf[2], zx, zz)
        dy[j], dy[j + 1] = dzx, dzz
        ftx = -fn * (P[I_SIG0] * zx + P[I_SIG1] * dzx)
        ftz = -fn * (P[I_SIG0] * zz + P[I_SIG1] * dzz)
        if P[I_MUS] <= 0.0:
            ftx, ftz = 0.0, 0.0
        _apply(F, Mo, CASE, rc, Pf, (ftx, fn, ftz))
        w_fric -= ftx * vf[0] + ftz * vf[2]
        if want_aux:
            aux[ia + i] = fn
            aux[ia + nf + i] = np.sqrt(vf[0] ** 2 + vf[2] ** 2)
            aux[ia + 2 * nf + i] = np.sqrt(ftx**2 + ftz**2)
    return w_other, w_fric, depth


@njit(**INLINE)
def _tub_stops(P, stations, case, tub, F, Mo, aux, ia, want_aux, w_other, depth):
    """Tub–cabinet stops: the tub axis point at each station may not move radially more than the clearance, the tub
    origin not axially more than the axial clearance (Hunt–Crossley normal force, regularised Coulomb friction).
    Returns the updated (dissipated power [W], deepest penetration [m])."""
    rc, vc, wc, Rc, Wc = case
    rt, vt, wt, Rt, Wt = tub
    nst = stations.shape[0]
    for i in range(nst + 1):
        axial = i == nst
        z_st = 0.0 if axial else stations[i]
        Pt = add(rt, mul(Rt, (0.0, 0.0, z_st)))
        sc = (-P[I_CASE_CG], -P[I_CASE_CG + 1], z_st - P[I_CASE_CG + 2])
        u = tmul(Rc, sub(Pt, add(rc, mul(Rc, sc))))
        if axial:
            dist, clear = abs(u[2]), P[I_CLEAR_AX]
        else:
            dist, clear = np.sqrt(u[0] ** 2 + u[1] ** 2), P[I_CLEAR_TC]
        fc = 0.0
        depth = max(depth, dist - clear)
        if dist > clear:
            e = mul(Rc, (0.0, 0.0, 1.0 if u[2] > 0.0 else -1.0) if axial else (u[0] / dist, u[1] / dist, 0.0))
            vrel = sub(add(vt, cross(Wt, sub(Pt, rt))), add(vc, cross(Wc, sub(Pt, rc))))
            ddot = dot(e, vrel)
            fc, fel = hunt_crossley(P[I_CK], P[I_CEXP], P[I_CALPHA], dist - clear, ddot)
            ftan, slip = _stop_friction(P[I_CMU], fc, vrel, ddot, e)
            f_tub = add(scale(-fc, e), ftan)
            _apply(F, Mo, TUB, rt, Pt, f_tub)
            _apply(F, Mo, CASE, rc, Pt, scale(-1.0, f_tub))
            w_other += (fc - fel) * ddot - dot(ftan, slip)
        if want_aux:
            aux[ia + i] = fc
    return w_other, depth


@njit(**INLINE)
def _bearing_and_rim(P, tub, drum, F, Mo, w_other, depth):
    """Composite bearing: the radial front bearing between tub and drum, and the drum rim's contact with the tub
    (Hunt–Crossley, regularised Coulomb friction). Returns the updated (dissipated power [W], deepest penetration
    [m]) and the bearing and rim forces [N]."""
    rt, vt, wt, Rt, Wt = tub
    rd, vd, wd, Rd, Wd = drum
    fb, Pb, eb, db = radial_bearing(rt, Rt, vt, wt, rd, Rd, vd, Wd, P[I_FRONT_Z], P[I_KB], P[I_CB])
    _apply(F, Mo, DRUM, rd, Pb, fb)
    _apply(F, Mo, TUB, rt, Pb, scale(-1.0, fb))
    w_other += db
    f_bearing = np.sqrt(dot(fb, fb))
    f_td = 0.0
    Pr = add(rd, mul(Rd, (0.0, 0.0, P[I_TD_Z])))
    u = tmul(Rt, sub(Pr, rt))
    rad = np.sqrt(u[0] ** 2 + u[1] ** 2)
    depth = max(depth, rad - P[I_CLEAR_TD])
    if rad > P[I_CLEAR_TD]:
        en = mul(Rt, (u[0] / rad, u[1] / rad, 0.0))
        Pc = add(Pr, scale(P[I_DRUM_R], en))  # contact point on the rim
        vrel = sub(add(vd, cross(Wd, sub(Pc, rd))), add(vt, cross(Wt, sub(Pc, rt))))
        ddot = dot(en, vrel)
        f_td, fel = hunt_crossley(P[I_CK], P[I_CEXP], P[I_CALPHA], rad - P[I_CLEAR_TD], ddot)
        vtan = sub(vrel, scale(ddot, en))
        sp = np.sqrt(dot(vtan, vtan) + 1e-6)  # regularised Coulomb friction at the rim (1 mm/s)
        ftan = scale(-P[I_CMU] * f_td / sp, vtan)
        fdrum = add(scale(-f_td, en), ftan)
        _apply(F, Mo, DRUM, rd, Pc, fdrum)
        _apply(F, Mo, TUB, rt, Pc, scale(-1.0, fdrum))
        w_other += (f_td - fel) * ddot - dot(ftan, vtan)
    return w_other, depth, f_bearing, f_td


# ---- the bodies' equations of motion --------------------------------------------------------------------------------
@njit(**INLINE)
def _case_accelerations(P, F, Mo, Rc, wc):
    """Body-frame linear and angular accelerations of the case (Euler's equations about its centre of mass), zero
    when a rigid rig holds it."""
    mcase = P[I_CASE_M]
    Fc = tmul(Rc, (F[CASE, 0], F[CASE, 1], F[CASE, 2]))
    Mc = tmul(Rc, (Mo[CASE, 0], Mo[CASE, 1], Mo[CASE, 2]))
    Jc = (P[I_CASE_J], P[I_CASE_J + 1], P[I_CASE_J + 2])
    Ac = scale(1.0 / mcase, Fc)
    gc = cross(wc, (Jc[0] * wc[0], Jc[1] * wc[1], Jc[2] * wc[2]))
    dwc = ((Mc[0] - gc[0]) / Jc[0], (Mc[1] - gc[1]) / Jc[1], (Mc[2] - gc[2]) / Jc[2])
    if P[I_FIXED] > 0.5:
        Ac = (0.0, 0.0, 0.0)
        dwc = (0.0, 0.0, 0.0)
    return Ac, dwc


@njit(**INLINE)
def _tub_loads(par, ws, tub, grav):
    """Mass properties of the tub body and its body-frame load (applied force and moment with gravity, less the
    centripetal and gyroscopic terms): (m [kg], c [kg m], F [N], M [N m])."""
    rt, vt, wt, Rt, Wt = tub
    F, Mo = ws.forces, ws.moments
    mt, ct = _tub_mass_properties(
        par.scalars, par.tub_inertia, par.tub_moment, par.unbalance, ws.unbalance, ws.tub_inertia
    )
    Rct = mul(Rt, ct)
    gt = cross(Rct, grav)
    for i in range(3):
        F[TUB, i] += mt * grav[i]
        Mo[TUB, i] += gt[i]
    Ft = tmul(Rt, (F[TUB, 0], F[TUB, 1], F[TUB, 2]))
    Mt = tmul(Rt, (Mo[TUB, 0], Mo[TUB, 1], Mo[TUB, 2]))
    Ft = sub(Ft, cross(wt, cross(wt, ct)))
    Mt = sub(Mt, cross(wt, _jmul(ws.tub_inertia, wt)))
    return mt, ct, Ft, Mt


@njit(**INLINE)
def _revolute_tub(par, ws, wt, mt, ct, Ft, Mt, thd, thdd):
    """Revolute bearing: the tub body's accelerations with the relative motion of the unbalance and the drum's spin
    momentum (the drum turns by the prescribed angle), into ``ws.solution[:6]``."""
    unb, ukin = par.unbalance, ws.unbalance
    for k in range(unb.shape[0]):
        mk = unb[k, UNB_MASS]
        s = (ukin[k, 0], ukin[k, 1], ukin[k, 2])
        rel = scale(
            mk,
            add(scale(2.0, cross(wt, (ukin[k, 3], ukin[k, 4], ukin[k, 5]))), (ukin[k, 6], ukin[k, 7], ukin[k, 8])),
        )
        Ft = sub(Ft, rel)
        Mt = sub(Mt, cross(s, rel))
    ja = par.scalars[I_DRUM_JA]
    Mt = sub(Mt, add((0.0, 0.0, ja * thdd), cross(wt, (0.0, 0.0, ja * thd))))
    At_, dwt_ = spatial_solve(mt, ct, ws.tub_inertia, Ft, Mt)
    bvec = ws.solution
    for i in range(3):
        bvec[i], bvec[3 + i] = At_[i], dwt_[i]


@njit(**INLINE)
def _composite_tub_drum(par, ws, tub, drum, mt, ct, Ft, Mt, grav, th, thd, thdd):
    """Composite bearing: tub and drum as two bodies tied by the bearing constraints (Baumgarte-stabilised), solved
    for their accelerations and the constraint multipliers into ``ws.solution``; leaves J ν in ``ws.gamma``."""
    rt, vt, wt, Rt, Wt = tub
    rd, vd, wd, Rd, Wd = drum
    P, Jd0, Cd0 = par.scalars, par.drum_inertia, par.drum_moment
    F, Mo, Mbig, jac, gam, phi, phit = ws.forces, ws.moments, ws.matrix, ws.jacobian, ws.gamma, ws.phi, ws.phi_t
    md = P[I_DRUM_M]
    cd = (Cd0[0], Cd0[1], Cd0[2])
    Rcd = mul(Rd, cd)
    gd = cross(Rcd, grav)
    for i in range(3):
        F[DRUM, i] += md * grav[i]
        Mo[DRUM, i] += gd[i]
    Fd = sub(tmul(Rd, (F[DRUM, 0], F[DRUM, 1], F[DRUM, 2])), cross(wd, cross(wd, cd)))
    Md_ = sub(tmul(Rd, (Mo[DRUM, 0], Mo[DRUM, 1], Mo[DRUM, 2])), cross(wd, _jmul(Jd0, wd)))
    composite_constraints(rt, Rt, vt, Wt, rd, Rd, vd, Wd, P[I_REAR_Z], P[I_FRONT_Z], th, thd, thdd, jac, gam, phi, phit)
    nu_ = (tmul(Rt, vt), wt, tmul(Rd, vd), wd)
    a_b = P[I_BAUM]
    rhs_c = Mbig[0, N_BODY_EQUATIONS : N_BODY_EQUATIONS + N_COMPOSITE]
    for k in range(N_COMPOSITE):
        jv = 0.0
        for blk in range(4):
            for i in range(3):
                jv += jac[k, 3 * blk + i] * nu_[blk][i]
        phidot = jv + phit[k]
        rhs_c[k] = gam[k] - 2.0 * a_b * phidot - a_b * a_b * phi[k]
        gam[k] = jv  # keep J ν for the power of the constraint forces
    q = Mbig[0]
    for i in range(3):
        q[i], q[3 + i], q[6 + i], q[9 + i] = Ft[i], Mt[i], Fd[i], Md_[i]
    constrained_solve(
        mt,
        ct,
        ws.tub_inertia,
        md,
        cd,
        Jd0,
        q,
        jac,
        rhs_c,
        N_COMPOSITE,
        Mbig[1 : 1 + N_COMPOSITE, :],
        Mbig[4:16, 4:8],
        ws.solution,
    )


@njit(**INLINE)
def _revolute_drive(P, unb, ukin, At, dwt, wt, Rt, grav, thdd, want_aux):
    """Revolute bearing: the drive torque, the axial moment the drum assembly needs about the tub axis [N m], and
    (``want_aux``) the magnitude of the force the tub exerts on the drum assembly [N] (drum plus unbalance)."""
    gb = tmul(Rt, grav)
    tau = P[I_DRUM_JA] * (dwt[2] + thdd)
    fbx, fby, fbz = 0.0, 0.0, 0.0
    for k in range(unb.shape[0]):
        mk = unb[k, UNB_MASS]
        s = (ukin[k, 0], ukin[k, 1], ukin[k, 2])
        acc = add(
            add(At, cross(dwt, s)),
            add(
                cross(wt, cross(wt, s)),
                add(
                    scale(2.0, cross(wt, (ukin[k, 3], ukin[k, 4], ukin[k, 5]))),
                    (ukin[k, 6], ukin[k, 7], ukin[k, 8]),
                ),
            ),
        )
        f = scale(mk, sub(acc, gb))
        tau += cross(s, f)[2]
        fbx += f[0]
        fby += f[1]
        fbz += f[2]
    f_bearing = 0.0
    if want_aux:
        sd = (0.0, 0.0, P[I_DRUM_CGZ])
        accd = add(add(At, cross(dwt, sd)), cross(wt, cross(wt, sd)))
        f = scale(P[I_DRUM_M], sub(accd, gb))
        f_bearing = np.sqrt((fbx + f[0]) ** 2 + (fby + f[1]) ** 2 + (fbz + f[2]) ** 2)
    return tau, f_bearing


@njit(**INLINE)
def _orientation_rates(y, dy, nb):
    """ṙ = v and q̇ = ½ q ⊗ (0, ω) of every body."""
    for b in range(nb):
        o = body_start(b)
        for i in range(3):
            dy[o + POSITION + i] = y[o + VELOCITY + i]
        q0, q1, q2, q3 = body_quaternion(y, b)
        p, r, s = body_omega(y, b)
        oq = o + QUATERNION
        dy[oq] = 0.5 * (-q1 * p - q2 * r - q3 * s)
        dy[oq + 1] = 0.5 * (q0 * p + q2 * s - q3 * r)
        dy[oq + 2] = 0.5 * (q0 * r + q3 * p - q1 * s)
        dy[oq + 3] = 0.5 * (q0 * s + q1 * r - q2 * p)


@njit(**INLINE)
def _set_accelerations(dy, b, a, dw):
    """Write body ``b``'s world linear acceleration ``a`` [m/s²] and body angular acceleration ``dw`` [rad/s²]."""
    o = body_start(b)
    for i in range(3):
        dy[o + VELOCITY + i], dy[o + OMEGA + i] = a[i], dw[i]


@njit(**KERNEL_OPTIONS)
def rhs(t, y, dy, par, volts, ws, aux, want_aux):
    """Time derivative ``dy`` of the state ``y`` at time ``t`` [s] for damper commands ``volts`` [V].

    Force elements first (springs, dampers, feet, tub stops, bearing and rim), each adding its forces to the bodies
    and booking its power; then the bodies' equations of motion (case; tub, with the drum as the prescribed rotor
    of the revolute bearing or the constrained drum body of the composite one) and the work accumulators. When
    ``want_aux`` is true, also fills ``aux`` with the element forces and sensor signals named by
    `Model.aux_names`.
    """
    P = par.scalars
    F, Mo, bvec = ws.forces, ws.moments, ws.solution
    composite = P[I_BEARING] > 0.5
    nb = 3 if composite else 2
    nd, nf, ns, nst = par.dampers.shape[0], par.feet.shape[0], par.springs.shape[0], par.stations.shape[0]
    th, thd, thdd = spin_state(par.spin, t)
    grav = (0.0, -P[I_G], 0.0)
    for b in range(3):
        for i in range(3):
            F[b, i] = 0.0
            Mo[b, i] = 0.0
    case = body_frame(y, CASE)
    tub = body_frame(y, TUB)
    drum = body_frame(y, DRUM) if composite else tub
    rc, vc, wc, Rc, Wc = case
    rt, vt, wt, Rt, Wt = tub
    rd, vd, wd, Rd, Wd = drum
    ia = 0  # running index into aux
    _springs(par.springs, case, tub, F, Mo, aux, ia, want_aux)
    ia += ns
    w_damp = _dampers(y, dy, par, volts, nb, case, tub, F, Mo, aux, ia, want_aux)
    ia += 3 * nd
    w_other, w_fric, depth = _feet(y, dy, par, nb, case, F, Mo, aux, ia, want_aux)
    ia += 3 * nf
    w_other, depth = _tub_stops(P, par.stations, case, tub, F, Mo, aux, ia, want_aux, w_other, depth)
    ia += nst + 1
    f_bearing = 0.0
    f_td = 0.0
    if composite:
        w_other, depth, f_bearing, f_td = _bearing_and_rim(P, tub, drum, F, Mo, w_other, depth)
    # gravity, the push test and the equations of motion
    w_drive = 0.0
    for i in range(3):
        F[CASE, i] += P[I_CASE_M] * grav[i]
    if P[I_PUSH] != 0.0:
        F[CASE, 0] += P[I_PUSH] * t
        w_drive += P[I_PUSH] * t * vc[0]
    Ac, dwc = _case_accelerations(P, F, Mo, Rc, wc)
    if not composite:
        _unbalance_kinematics(par.unbalance, th, thd, thdd, ws.unbalance)
    mt, ct, Ft, Mt = _tub_loads(par, ws, tub, grav)
    if composite:
        _composite_tub_drum(par, ws, tub, drum, mt, ct, Ft, Mt, grav, th, thd, thdd)
    else:
        _revolute_tub(par, ws, wt, mt, ct, Ft, Mt, thd, thdd)
    At = (bvec[0], bvec[1], bvec[2])
    dwt = (bvec[3], bvec[4], bvec[5])
    _orientation_rates(y, dy, nb)
    ac = mul(Rc, Ac)
    _set_accelerations(dy, CASE, ac, dwc)
    _set_accelerations(dy, TUB, mul(Rt, At), dwt)
    violation = 0.0
    if composite:
        _set_accelerations(dy, DRUM, mul(Rd, (bvec[6], bvec[7], bvec[8])), (bvec[9], bvec[10], bvec[11]))
        gam, phi = ws.gamma, ws.phi
        for k in range(N_COMPOSITE):
            w_drive -= bvec[N_BODY_EQUATIONS + k] * gam[k]  # power of the constraint forces: the drive does the work
            if k < 3:
                violation = max(violation, abs(phi[k]))
        violation = max(violation, abs(phi[3]) * P[I_DRUM_R])
    else:
        tau, f_bearing = _revolute_drive(P, par.unbalance, ws.unbalance, At, dwt, wt, Rt, grav, thdd, want_aux)
        w_drive += tau * thd
        if want_aux:
            aux[ia + 2] = tau
    A0 = work_start(nb, nd, nf)
    dy[A0 + WORK_DRIVE], dy[A0 + WORK_DAMPERS] = w_drive, w_damp
    dy[A0 + WORK_FRICTION], dy[A0 + WORK_OTHER] = w_fric, w_other
    if want_aux:
        aux[ia] = f_bearing
        aux[ia + 1] = f_td
        if composite:
            aux[ia + 2] = 0.0
            if thd != 0.0:
                aux[ia + 2] = w_drive / thd
        ia += 3
        dWc = mul(Rc, dwc)
        for i in range(nd):
            a, _, _, _, _, e = _line(par.dampers[i], Rc, rc, Rt, rt)
            acc = add(ac, add(cross(dWc, a), cross(Wc, cross(Wc, a))))
            aux[ia + i] = dot(acc, e)
        ia += nd
        aux[ia] = depth
        aux[ia + 1] = violation


@njit(**KERNEL_OPTIONS)
def mechanical_energy(t, y, par):
    """Kinetic energy + gravity potential + elastic energy of springs, feet, stops and bearing [J]."""
    P, Jt0, Ct0, Jd0, Cd0 = par.scalars, par.tub_inertia, par.tub_moment, par.drum_inertia, par.drum_moment
    unb, springs, feet, stations = par.unbalance, par.springs, par.feet, par.stations
    composite = P[I_BEARING] > 0.5
    th, thd, thdd = spin_state(par.spin, t)
    G = P[I_G]
    rc, vc, wc, Rc, Wc = body_frame(y, CASE)
    rt, vt, wt, Rt, Wt = body_frame(y, TUB)
    e = 0.5 * P[I_CASE_M] * dot(vc, vc)
    e += 0.5 * (P[I_CASE_J] * wc[0] ** 2 + P[I_CASE_J + 1] * wc[1] ** 2 + P[I_CASE_J + 2] * wc[2] ** 2)
    e += P[I_CASE_M] * G * rc[1]
    # rigid part of the tub body
    Vt = tmul(Rt, vt)
    ct = (Ct0[0], Ct0[1], Ct0[2])
    e += 0.5 * P[I_TUB_M] * dot(Vt, Vt) + dot(Vt, cross(wt, ct)) + 0.5 * dot(wt, _jmul(Jt0, wt))
    e += G * (P[I_TUB_M] * rt[1] + mul(Rt, ct)[1])
    if composite:
        rd, vd, wd, Rd, Wd = body_frame(y, DRUM)
        Vd = tmul(Rd, vd)
        cd = (Cd0[0], Cd0[1], Cd0[2])
        e += 0.5 * P[I_DRUM_M] * dot(Vd, Vd) + dot(Vd, cross(wd, cd)) + 0.5 * dot(wd, _jmul(Jd0, wd))
        e += G * (P[I_DRUM_M] * rd[1] + mul(Rd, cd)[1])
        Pb = add(rd, mul(Rd, (0.0, 0.0, P[I_FRONT_Z])))
        w = tmul(Rt, sub(Pb, rt))
        e += 0.5 * P[I_KB] * (w[0] ** 2 + w[1] ** 2)
        Pr = add(rd, mul(Rd, (0.0, 0.0, P[I_TD_Z])))
        u = tmul(Rt, sub(Pr, rt))
        delta = np.sqrt(u[0] ** 2 + u[1] ** 2) - P[I_CLEAR_TD]
        if delta > 0.0:
            e += P[I_CK] * delta ** (P[I_CEXP] + 1.0) / (P[I_CEXP] + 1.0)
    else:
        ja = P[I_DRUM_JA]
        e += ja * thd * wt[2] + 0.5 * ja * thd * thd
        for k in range(unb.shape[0]):
            mk, rad, ang, z = unb[k, UNB_MASS], unb[k, UNB_RADIUS], unb[k, UNB_ANGLE], unb[k, UNB_Z]
            c, s = np.cos(th + ang), np.sin(th + ang)
            sk = (rad * c, rad * s, z)
            vel = add(add(Vt, cross(wt, sk)), (-rad * s * thd, rad * c * thd, 0.0))
            e += 0.5 * mk * dot(vel, vel) + mk * G * (rt[1] + mul(Rt, sk)[1])
    for i in range(springs.shape[0]):
        length = _line(springs[i], Rc, rc, Rt, rt)[4]
        e += 0.5 * springs[i, SPRING_STIFFNESS] * (length - springs[i, SPRING_FREE_LENGTH]) ** 2
    for i in range(feet.shape[0]):
        pf = add(rc, mul(Rc, (feet[i, 0], feet[i, 1], feet[i, 2])))
        delta = P[I_FLOOR] - pf[1]
        if delta > 0.0:
            e += 0.5 * P[I_KN] * delta * delta
    for i in range(stations.shape[0] + 1):
        axial = i == stations.shape[0]
        z_st = 0.0 if axial else stations[i]
        Pt = add(rt, mul(Rt, (0.0, 0.0, z_st)))
        sc = (-P[I_CASE_CG], -P[I_CASE_CG + 1], z_st - P[I_CASE_CG + 2])
        u = tmul(Rc, sub(Pt, add(rc, mul(Rc, sc))))
        delta = abs(u[2]) - P[I_CLEAR_AX] if axial else np.sqrt(u[0] ** 2 + u[1] ** 2) - P[I_CLEAR_TC]
        if delta > 0.0:
            e += P[I_CK] * delta ** (P[I_CEXP] + 1.0) / (P[I_CEXP] + 1.0)
    return e


@njit(**INLINE)
def _tub_drum_constraints(t, y, par, ws):
    """The composite bearing's constraints (`.bearings.composite_constraints`) at state ``y`` into ``ws``;
    returns the tub's and the drum's frames."""
    P = par.scalars
    th, thd, thdd = spin_state(par.spin, t)
    tub = body_frame(y, TUB)
    drum = body_frame(y, DRUM)
    rt, vt, wt, Rt, Wt = tub
    rd, vd, wd, Rd, Wd = drum
    composite_constraints(
        rt,
        Rt,
        vt,
        Wt,
        rd,
        Rd,
        vd,
        Wd,
        P[I_REAR_Z],
        P[I_FRONT_Z],
        th,
        thd,
        thdd,
        ws.jacobian,
        ws.gamma,
        ws.phi,
        ws.phi_t,
    )
    return tub, drum


@njit(**KERNEL_OPTIONS)
def project_constraints(t, y, par, ws, iterations):
    """Project positions and velocities of a composite-bearing state onto the constraint manifold (in place).

    Mass-weighted least-change projection (Δν = −M⁻¹Jᵀ(JM⁻¹Jᵀ)⁻¹Φ), iterated on positions, then one step on the
    velocities; returns the largest remaining position violation [m]. No-op (returns 0) for the revolute bearing.
    """
    P = par.scalars
    if P[I_BEARING] < 0.5:
        return 0.0
    bvec, jac, gam, phi, phit = ws.solution, ws.jacobian, ws.gamma, ws.phi, ws.phi_t
    qn = np.empty(4)
    worst = 0.0
    for it in range(iterations + 1):
        tub, drum = _tub_drum_constraints(t, y, par, ws)
        Rt, Rd = tub[3], drum[3]
        worst = max(abs(phi[0]), abs(phi[1]), abs(phi[2]), abs(phi[3]) * P[I_DRUM_R])
        if it == iterations:
            break
        for k in range(N_COMPOSITE):
            gam[k] = -phi[k]
        _projection_solve(par, jac, gam, ws.matrix, bvec)
        dr_t = mul(Rt, (bvec[0], bvec[1], bvec[2]))
        dr_d = mul(Rd, (bvec[6], bvec[7], bvec[8]))
        ot, od = body_start(TUB) + POSITION, body_start(DRUM) + POSITION
        for i in range(3):
            y[ot + i] += dr_t[i]
            y[od + i] += dr_d[i]
        quat_rotate_body(body_quaternion(y, TUB), (bvec[3], bvec[4], bvec[5]), qn)
        set_body_quaternion(y, TUB, qn)
        quat_rotate_body(body_quaternion(y, DRUM), (bvec[9], bvec[10], bvec[11]), qn)
        set_body_quaternion(y, DRUM, qn)
    # velocities: remove the component that violates J ν + Φt = 0
    tub, drum = _tub_drum_constraints(t, y, par, ws)
    rt, vt, wt, Rt, Wt = tub
    rd, vd, wd, Rd, Wd = drum
    nu_ = (tmul(Rt, vt), wt, tmul(Rd, vd), wd)
    for k in range(N_COMPOSITE):
        jv = phit[k]
        for blk in range(4):
            for i in range(3):
                jv += jac[k, 3 * blk + i] * nu_[blk][i]
        gam[k] = -jv
    _projection_solve(par, jac, gam, ws.matrix, bvec)
    dvt = mul(Rt, (bvec[0], bvec[1], bvec[2]))
    dvd = mul(Rd, (bvec[6], bvec[7], bvec[8]))
    ot, od = body_start(TUB), body_start(DRUM)
    for i in range(3):
        y[ot + VELOCITY + i] += dvt[i]
        y[ot + OMEGA + i] += bvec[3 + i]
        y[od + VELOCITY + i] += dvd[i]
        y[od + OMEGA + i] += bvec[9 + i]
    return worst


@njit(**KERNEL_OPTIONS)
def _projection_solve(par, jac, rhs_c, Mbig, out):
    """Least-change correction Δν = −M⁻¹Jᵀ(JM⁻¹Jᵀ)⁻¹(−rhs_c) of tub and drum (body frame) into ``out[:12]``."""
    q = Mbig[0]
    for i in range(N_BODY_EQUATIONS):
        q[i] = 0.0
    P = par.scalars
    constrained_solve(
        P[I_TUB_M],
        par.tub_moment,
        par.tub_inertia,
        P[I_DRUM_M],
        par.drum_moment,
        par.drum_inertia,
        q,
        jac,
        rhs_c,
        N_COMPOSITE,
        Mbig[1 : 1 + N_COMPOSITE, :],
        Mbig[4:16, 4:8],
        out,
    )
