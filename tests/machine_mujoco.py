"""The reference machine rebuilt in MuJoCo (an independent multibody engine) for the cross-check tests.

Written from the machine file alone, not from mrdesign's equations: the tub is a free body, the drum a child body on
a hinge about the tub axis driven at constant speed by a stiff velocity servo, the unbalance a point mass on the
drum; the top springs are spatial tendons with stiffness and free length (so they carry their preload), the dampers
spatial tendons with linear damping. Both act along the line between their two sites, as in mrdesign. The cabinet is
either the world (fixed) or a free body standing on four foot spheres on a floor plane with MuJoCo's soft contacts
(MuJoCo's time-constant form, ``solref = (τ, 1)``, critically damped; the direct stiffness form ``(−k, −c)`` makes
MuJoCo's friction creep under any tangential load, about 0.1 mm/s at a quarter of the friction limit, which would
walk the machine at any speed) and its elliptic Coulomb friction cone.

MuJoCo integrates with its classic Runge–Kutta 4 at a fixed step.

References
----------
E. Todorov, T. Erez, Y. Tassa, "MuJoCo: A physics engine for model-based control", IROS 2012, 5026-5033.
MuJoCo documentation, "Modeling" (tendons, actuators, solver parameters), mujoco.readthedocs.io.
"""

from __future__ import annotations

import numpy as np

CONTACT_TIME = 0.005  # s: time constant of MuJoCo's soft foot contact, critically damped (the feet's ~50 Hz bounce)
SPIN_GAIN = 3000.0  # N m s/rad: velocity servo of the drum (speed error = drive torque / gain, about 1e-3 rad/s)


def _v(a):
    return " ".join(f"{float(x):.12g}" for x in np.ravel(a))


def machine_xml(cfg, damping, fixed_cabinet=True, timestep=2.5e-4, foot_radius=0.01, friction=None):
    """MJCF text of the machine ``cfg`` with linear dampers of ``damping`` [N s/m] each."""
    cab, tub, drum, sp, dm, unb, feet = (
        cfg.cabinet,
        cfg.tub,
        cfg.drum,
        cfg.springs,
        cfg.dampers,
        cfg.unbalance,
        cfg.feet,
    )
    g = 9.80665
    masses = np.atleast_1d(unb.mass)
    radii = np.broadcast_to(np.atleast_1d(unb.radius), masses.shape)
    angles = np.broadcast_to(np.atleast_1d(unb.angle), masses.shape)
    zs = np.broadcast_to(np.atleast_1d(unb.z), masses.shape)
    unbalance = "".join(
        f'<body name="unbalance{i}" pos="{_v([r * np.cos(a), r * np.sin(a), z])}">'
        f'<inertial pos="0 0 0" mass="{m:.12g}" diaginertia="1e-9 1e-9 1e-9"/></body>'
        for i, (m, r, a, z) in enumerate(zip(masses, radii, angles, zs))
        if m > 0
    )
    tub_sites = "".join(f'<site name="ts{i}" pos="{_v(p)}"/>' for i, p in enumerate(sp.tub_nodes))
    tub_sites += "".join(f'<site name="td{i}" pos="{_v(p)}"/>' for i, p in enumerate(dm.tub_nodes))
    cg = np.asarray(cab.cg, float)
    cab_sites = "".join(
        f'<site name="cs{i}" pos="{_v(np.asarray(p) - (0 if fixed_cabinet else cg))}"/>'
        for i, p in enumerate(sp.cabinet_nodes)
    )
    cab_sites += "".join(
        f'<site name="cd{i}" pos="{_v(np.asarray(p) - (0 if fixed_cabinet else cg))}"/>'
        for i, p in enumerate(dm.cabinet_nodes)
    )
    tub_body = (
        f'<body name="tub" pos="0 0 0"><freejoint name="tub"/>'
        f'<inertial pos="{_v(tub.cg)}" mass="{tub.mass:.12g}" diaginertia="{_v(tub.inertia)}"/>'
        f"{tub_sites}"
        f'<body name="drum" pos="0 0 0"><joint name="spin" type="hinge" axis="0 0 1" pos="0 0 0"/>'
        f'<inertial pos="{_v(drum.cg)}" mass="{drum.mass:.12g}" diaginertia="{_v(drum.inertia)}"/>'
        f"{unbalance}</body></body>"
    )
    impratio, noslip = 1.0, 0
    if fixed_cabinet:
        world = cab_sites + tub_body
        floor = ""
    else:
        mu = feet.mu_static if friction is None else friction
        impratio, noslip = 10.0, 50  # stiff friction cone and the no-slip pass: no creep while sticking
        foot_geoms = "".join(
            f'<geom name="foot{i}" type="sphere" size="{foot_radius}" pos="{_v(np.asarray(p) - cg + [0, foot_radius, 0])}" '
            f'mass="0" friction="{mu:.6g} 0 0" solref="{CONTACT_TIME:.6g} 1"/>'
            for i, p in enumerate(feet.positions)
        )
        floor_y = float(np.min(np.asarray(feet.positions)[:, 1]))
        floor = (
            f'<geom name="floor" type="plane" size="5 5 0.1" pos="0 {floor_y:.12g} 0" '
            f'zaxis="0 1 0" friction="{mu:.6g} 0 0" solref="{CONTACT_TIME:.6g} 1"/>'
        )
        world = (
            floor + f'<body name="cabinet" pos="{_v(cg)}"><freejoint name="cabinet"/>'
            f'<inertial pos="0 0 0" mass="{cab.mass:.12g}" diaginertia="{_v(cab.inertia)}"/>'
            f"{foot_geoms}{cab_sites}</body>" + tub_body
        )
    springs = "".join(
        f'<spatial name="spring{i}" stiffness="{sp.stiffness:.12g}" '
        f'springlength="{sp.free_length:.12g}"><site site="cs{i}"/><site site="ts{i}"/></spatial>'
        for i in range(len(sp.tub_nodes))
    )
    dampers = "".join(
        f'<spatial name="damper{i}" damping="{damping:.12g}"><site site="cd{i}"/><site site="td{i}"/></spatial>'
        for i in range(len(dm.tub_nodes))
    )
    contact = '<contact><exclude body1="cabinet" body2="tub"/></contact>' if not fixed_cabinet else ""
    return (
        f'<mujoco model="washing machine"><compiler angle="radian"/>'
        f'<option timestep="{timestep:.12g}" integrator="RK4" gravity="0 {-g:.12g} 0" cone="elliptic" impratio="{impratio:.6g}" noslip_iterations="{noslip}"/>'
        f"<worldbody>{world}</worldbody>{contact}<tendon>{springs}{dampers}</tendon>"
        f'<actuator><velocity name="drive" joint="spin" kv="{SPIN_GAIN:.12g}"/></actuator></mujoco>'
    )


class MujocoMachine:
    """A MuJoCo model of the machine, started from a state of mrdesign's (tub pose; cabinet pose if free)."""

    def __init__(self, cfg, damping, fixed_cabinet=True, timestep=2.5e-4, friction=None):
        import mujoco

        self.mj = mujoco
        self.model = mujoco.MjModel.from_xml_string(
            machine_xml(cfg, damping, fixed_cabinet, timestep, friction=friction)
        )
        self.data = mujoco.MjData(self.model)
        self.fixed = fixed_cabinet
        self.tub_q = self.model.jnt_qposadr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "tub")]
        self.tub_v = self.model.jnt_dofadr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "tub")]
        spin = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "spin")
        self.spin_q, self.spin_v = self.model.jnt_qposadr[spin], self.model.jnt_dofadr[spin]
        if not fixed_cabinet:
            cab = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "cabinet")
            self.cab_q, self.cab_v = self.model.jnt_qposadr[cab], self.model.jnt_dofadr[cab]

    def start(self, y, rpm):
        """Set the state from mrdesign's state vector ``y`` (at rest) with the drum turning at ``rpm``."""
        d = self.data
        d.qpos[:] = 0.0
        d.qvel[:] = 0.0
        d.qpos[self.tub_q : self.tub_q + 7] = y[13:20]
        if not self.fixed:
            d.qpos[self.cab_q : self.cab_q + 7] = y[0:7]
        self.set_speed(rpm)
        d.qvel[self.spin_v] = rpm * 2 * np.pi / 60
        self.mj.mj_forward(self.model, d)

    def set_speed(self, rpm):
        self.data.ctrl[0] = rpm * 2 * np.pi / 60

    def run(self, duration, sample_dt, speed=None):
        """Step for ``duration`` [s]; sample every ``sample_dt`` [s]: times, tub positions (n, 3), cabinet positions."""
        m, d = self.model, self.data
        per = int(round(sample_dt / m.opt.timestep))
        n = int(round(duration / sample_dt))
        t, tub, cab = np.empty(n + 1), np.empty((n + 1, 3)), np.empty((n + 1, 3))
        t0 = d.time
        for k in range(n + 1):
            t[k] = d.time - t0
            tub[k] = d.qpos[self.tub_q : self.tub_q + 3]
            cab[k] = d.qpos[self.cab_q : self.cab_q + 3] if not self.fixed else 0.0
            if k == n:
                break
            if speed is not None:
                self.set_speed(speed(d.time))
            for _ in range(per):
                self.mj.mj_step(m, d)
        return t, tub, cab


def harmonic_amplitude(t, x, omega):
    """Amplitude of the component of ``x(t)`` at the angular frequency ``omega`` [rad/s] (least squares with a mean)."""
    A = np.column_stack([np.cos(omega * t), np.sin(omega * t), np.ones_like(t)])
    coef = np.linalg.lstsq(A, x, rcond=None)[0]
    return float(np.hypot(coef[0], coef[1]))
