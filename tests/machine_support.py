"""Shared variants of the reference machine for the machine tests."""

import numpy as np

from mrdesign.machine.config import MachineConfig


def reference():
    return MachineConfig.reference()


def symmetric(cfg=None, damper_model=None):
    """The reference machine made mirror-symmetric about x = 0 and z = 0: dampers moved into the springs' plane
    z = 0, no unbalance mass. Its static sag is then purely vertical and its bounce mode decouples."""
    cfg = cfg or reference()
    d = cfg.dampers
    nodes_c, nodes_t = d.cabinet_nodes.copy(), d.tub_nodes.copy()
    nodes_c[:, 2] = 0.0
    nodes_t[:, 2] = 0.0
    cfg = cfg.replace(
        "dampers", cabinet_nodes=nodes_c, tub_nodes=nodes_t, **({"model": damper_model} if damper_model else {})
    )
    return cfg.replace("unbalance", mass=0.0)


def conservative(cfg=None, rpm=0.0):
    """Damping, friction and drive switched off: linear dampers with c = 0, no foot damping or friction, no contact
    or bearing damping, drum at a constant ``rpm`` (0: the drive does no work)."""
    cfg = cfg or reference()
    cfg = cfg.replace("dampers", model="linear", linear_damping=0.0)
    cfg = cfg.replace("feet", c_normal=0.0, mu_static=0.0, mu_kinetic=0.0, bristle_damping=0.0)
    cfg = cfg.replace("contact", hc_alpha=0.0, friction=0.0)
    cfg = cfg.replace("bearings", damping_ratio=0.0)
    return cfg.replace("spin_profile", t=[0.0, 1000.0], rpm=[rpm, rpm])


def kick(model, y, v=(0.05, 0.03, 0.02), w=(0.2, 0.1, 0.15)):
    """A copy of state ``y`` with the tub (and drum) given a translational [m/s] and angular [rad/s] velocity."""
    y = y.copy()
    for b in range(1, model.n_bodies):
        y[13 * b + 7 : 13 * b + 10] += v
        y[13 * b + 10 : 13 * b + 13] += w
    if model.n_bodies == 3:  # the drum moves with the tub: same velocity of coincident points
        y[33:36] = y[20:23]
        y[36:39] = y[23:26]
    return y


def spin_profile_fast(cfg, rpm_top=600.0, t_top=6.0, t_end=10.0):
    return cfg.replace("spin_profile", t=[0.0, t_top, t_end], rpm=[0.0, rpm_top, rpm_top])


__all__ = ["reference", "symmetric", "conservative", "kick", "spin_profile_fast", "np"]
