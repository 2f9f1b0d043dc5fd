"""Energy conservation with damping, friction and drive off; the energy balance with them on; constraint drift of
the composite bearing. References: for a conservative system dE/dt = 0 exactly; with the drive on, the work of the
drive (torque x speed, or the power of the driving constraint's multiplier) must equal the change of mechanical
energy plus the work absorbed by the dampers, friction, contacts and bearing damping."""

import numpy as np
import pytest

from mrdesign.machine.equilibrium import static_equilibrium
from mrdesign.machine.model import build_model
from mrdesign.machine.simulate import simulate

from machine_support import conservative, kick, reference, spin_profile_fast


@pytest.mark.parametrize("bearing", ["revolute", "composite"])
def test_energy_is_conserved_without_damping_friction_and_drive(bearing):
    model = build_model(conservative(), bearing)
    y_eq = static_equilibrium(model)
    y0 = kick(model, y_eq, v=(0.06, 0.04, 0.03), w=(0.25, 0.15, 0.2))
    vibration = model.energy(0.0, y0) - model.energy(0.0, y_eq)
    assert vibration > 0.3  # J: a real swing of the tub, several mm (clear of the 28 mm stops)
    result = simulate(model, 10.0, initial_state=y0)
    drift = np.max(np.abs(result.energy - result.energy[0])) / vibration
    assert drift < 1e-6
    # the tub did swing in the case: the check is not on a system at rest (with friction off, the whole machine
    # also drifts on the floor with the momentum of the kick)
    assert np.ptp(result.states[:, 13] - result.states[:, 0]) > 5e-3
    assert result.max_violation_m < 1e-8


@pytest.mark.parametrize("bearing", ["revolute", "composite"])
def test_energy_balance_closes_with_drive_dampers_and_friction(bearing):
    model = build_model(spin_profile_fast(reference()), bearing)  # 0 -> 600 rpm in 6 s, Bouc-Wen dampers at 0 V
    result = simulate(model, 10.0)
    work = result.states[-1, model.offsets["work"] :]
    drive, absorbed = work[0], work[1:].sum()
    change = result.energy[-1] - result.energy[0]
    assert drive > 1000.0 and work[1] > 10.0  # J: the drive spins the drum up, the dampers absorb work
    assert abs(drive - change - absorbed) / drive < 0.01
    # the books close far better than the 1 % asked: the integrator's accuracy, not a tuning of the check
    assert abs(drive - change - absorbed) / drive < 1e-4


def test_drive_work_equals_spin_energy_for_a_balanced_drum_on_a_rigid_suspension():
    # no unbalance: the drive spins up the drum, W = 1/2 J_axial Omega^2 (hand calculation), plus the little the
    # reaction torque puts into rolling the tub on its suspension (of order 1e-6 of it)
    cfg = spin_profile_fast(reference()).replace("unbalance", mass=0.0)
    model = build_model(cfg, "revolute")
    result = simulate(model, 10.0)
    omega = 600 * np.pi / 30
    assert result.states[-1, model.offsets["work"]] == pytest.approx(0.5 * 0.55 * omega**2, rel=1e-4)


def test_composite_bearing_constraints_hold_over_a_spin_up():
    model = build_model(spin_profile_fast(reference(), rpm_top=1000.0, t_top=4.0, t_end=6.0), "composite")
    result = simulate(model, 6.0)
    assert result.max_violation_m < 1e-8
    # the drum really is carried by the constraints: it turned with the prescribed angle
    from mrdesign.machine.rotation import matrices

    Rt, Rd = matrices(np.vstack([result.states[-1, 16:20], result.states[-1, 29:33]]))
    rel = Rt.T @ Rd
    angle = np.arctan2(rel[1, 0], rel[0, 0])
    theta = model.par[10][-1, 2] + model.par[10][-1, 1] * (6.0 - 6.0)
    assert np.cos(angle - theta) == pytest.approx(1.0, abs=1e-6)


def test_energy_balance_closes_when_the_drum_rubs_on_the_tub():
    # a front bearing so soft (1e4 N/m) that the drum sags onto the tub (12 mm clearance) and rubs at the rim
    # (Hunt-Crossley contact with Coulomb friction, mu = 0.1) while it spins up to 300 rpm: the drive must pay for
    # the rubbing through the driving constraint's multiplier, and the books must still close
    cfg = spin_profile_fast(reference(), rpm_top=300.0, t_top=2.0, t_end=4.0).replace("bearings", radial_stiffness=1e4)
    model = build_model(cfg, "composite")
    result = simulate(model, 4.0)
    work = result.states[-1, model.offsets["work"] :]
    change = result.energy[-1] - result.energy[0]
    assert result.aux_column("tub_drum_contact_N").max() > 100.0  # N: the rim does touch
    assert work[3] > 50.0  # J: contact, friction and bearing damping absorb a good part of the drive's work
    assert abs(work[0] - change - work[1:].sum()) / work[0] < 1e-4
    assert result.max_violation_m < 1e-8
