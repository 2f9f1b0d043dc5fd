"""Static equilibrium against a hand calculation, the machine's dampers against the damper module, and the
tub's bounce mode against the single-degree-of-freedom formula."""

import numpy as np
import pytest
from scipy.optimize import brentq

from mrdesign.damper.boucwen import BoucWenParameters, state_rates
from mrdesign.machine.equilibrium import static_equilibrium
from mrdesign.machine.model import STANDARD_GRAVITY, build_model
from mrdesign.machine.modes import modal_analysis

from machine_support import reference, symmetric

G = STANDARD_GRAVITY


def hand_sag(cfg, damper):
    """Vertical displacement of the case [m] and tub [m] by hand: the case sinks W/(4 k) on its four feet; the tub
    settles where the two springs' and two dampers' vertical forces carry its weight (the damper's static force is
    its accumulator force k1 (x - x0), Spencer et al. 1997). One scalar equation, solved by bisection."""
    sink = cfg.total_mass * G / (4 * cfg.feet.k_normal)
    sp, dm = cfg.springs, cfg.dampers
    weight = (cfg.tub.mass + cfg.drum.mass) * G

    def vertical_force(dy):
        total = 0.0
        for a, b in zip(sp.cabinet_nodes, sp.tub_nodes):
            d = (b + [0, dy, 0]) - (a - [0, sink, 0])
            L = np.linalg.norm(d)
            total -= sp.stiffness * (L - sp.free_length) * d[1] / L
        for a, b in zip(dm.cabinet_nodes, dm.tub_nodes):
            d = (b + [0, dy, 0]) - (a - [0, sink, 0])
            L = np.linalg.norm(d)
            x = L - np.linalg.norm(b - a)
            total -= damper.k1 * (x - damper.x0) * d[1] / L
        return total - weight

    return -sink, brentq(vertical_force, -0.1, 0.1, xtol=1e-14)


@pytest.mark.parametrize("bearing", ["revolute", "composite"])
def test_static_sag_matches_hand_calculation(bearing):
    cfg = symmetric()
    model = build_model(cfg, bearing)
    y = static_equilibrium(model)
    case_dy, tub_dy = hand_sag(cfg, model.damper)
    assert y[1] - cfg.cabinet.cg[1] == pytest.approx(case_dy, abs=1e-10)
    assert y[14] == pytest.approx(tub_dy, abs=1e-9)
    # mirror symmetry: no sideways or axial motion, no rotation. With the composite bearing the drum tilts on
    # its front bearing spring under its own weight (343 N, 69 um at 0.08 m from the rear joint: 8.6e-4 rad),
    # which shifts the tub axially by a second-order amount, L theta^2 / 2 ~ 1e-7 m.
    tol = 1e-10 if bearing == "revolute" else 2e-7
    assert np.max(np.abs(y[[0, 2, 13, 15]] - np.r_[cfg.cabinet.cg[[0, 2]], 0, 0])) < tol
    assert np.max(np.abs(y[17:20])) < tol
    # sanity of the numbers: the springs carry most of the weight; the 0.12-scaled accumulator (8.6 N each) the rest
    assert -0.01 < tub_dy < 0.0


def test_accumulator_preload_enters_the_equilibrium():
    cfg = symmetric()
    with_acc = static_equilibrium(build_model(cfg, "revolute"))[14]
    without = static_equilibrium(build_model(cfg, "revolute", BoucWenParameters.thesis().scaled(0.12).replace(x0=0.0)))[
        14
    ]
    # 2 dampers x k1 x0 = 2 x 8.58 N pushing up, against about 2 x 9 kN/m x cos^2 of vertical spring stiffness
    assert with_acc - without == pytest.approx(2 * 60.0 * 0.143 * 0.936 / 18000, rel=0.1)


def test_machine_dampers_are_the_damper_modules_law():
    """The rates of the machine's damper states and its damper forces are those of damper.boucwen.state_rates at
    the stroke and stroke rate the machine reports: parameters packed, signs and command wired as the damper stage
    has them (the machine's damper is the Spencer model scaled by dampers.force_scale)."""
    cfg = reference()
    model = build_model(cfg, "revolute")
    p = BoucWenParameters.thesis().scaled(cfg.dampers.force_scale)
    y0 = static_equilibrium(model)
    rng = np.random.default_rng(1)
    o, nd = model.offsets["damper"], model.n_dampers
    names = model.aux_names
    for _ in range(20):
        y = y0.copy()
        y[20:26] += rng.normal(0, 0.2, 6)  # tub velocity and rate of turn
        y[o : o + 3 * nd] += rng.normal(0, 3e-3, 3 * nd)  # damper y, z, u
        volts = rng.uniform(0, 2.25, nd)
        dy, aux = model.derivative(rng.uniform(0, 90), y, volts, want_aux=True)
        for i in range(nd):
            x = aux[names.index(f"damper{i + 1}_stroke_m")]
            xdot = aux[names.index(f"damper{i + 1}_velocity_m_s")]
            ref = state_rates(p, *y[o + 3 * i : o + 3 * i + 3], x, xdot, volts[i])
            got = (*dy[o + 3 * i : o + 3 * i + 3], aux[names.index(f"damper{i + 1}_force_N")])
            assert got == pytest.approx(ref, rel=1e-13, abs=1e-12)


def test_bounce_mode_matches_hand_formula():
    # a case so heavy and stiffly supported that it is ground; linear dampers add no stiffness
    cfg = symmetric(damper_model="linear")
    cfg = cfg.replace("cabinet", mass=1e6, inertia=[1e6, 1e6, 1e6]).replace("feet", k_normal=1e12)
    model = build_model(cfg, "revolute")
    y = static_equilibrium(model)
    modes = modal_analysis(model, y)
    bounce = [f for f, label in zip(modes.frequencies_hz, modes.labels) if label == "tub y vertical"]
    assert len(bounce) == 1
    # hand: each spring along unit e with tension T adds k e_y^2 + (T / L)(1 - e_y^2) to the vertical stiffness
    sp = cfg.springs
    k_vert = 0.0
    for a, b in zip(sp.cabinet_nodes, sp.tub_nodes):
        d = b + [0, y[14], 0] - (a + [0, y[1] - cfg.cabinet.cg[1], 0])
        L = np.linalg.norm(d)
        ey = d[1] / L
        T = sp.stiffness * (L - sp.free_length)
        k_vert += sp.stiffness * ey**2 + T / L * (1 - ey**2)
    f_hand = np.sqrt(k_vert / (cfg.tub.mass + cfg.drum.mass)) / (2 * np.pi)
    assert bounce[0] == pytest.approx(f_hand, rel=1e-4)
    assert 2.0 < f_hand < 3.5  # the reference file expects bounce at 2.7-3.4 Hz
