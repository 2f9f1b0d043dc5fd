"""The machine checked against an independent multibody engine, MuJoCo (skipped when it is not installed).

The same bodies, springs with their preload, linear dampers, unbalance and drum speed are rebuilt from the machine
file in MuJoCo (``tests/machine_mujoco.py``), started from mrdesign's static equilibrium and integrated with MuJoCo's
Runge–Kutta 4. Reference values are MuJoCo's results; the 1 % bound is the issue's acceptance criterion.
"""

import numpy as np
import pytest

from machine_support import reference
from mrdesign.machine.equilibrium import static_equilibrium
from mrdesign.machine.model import build_model
from mrdesign.machine.simulate import simulate

mujoco = pytest.importorskip("mujoco")
from machine_mujoco import MujocoMachine, harmonic_amplitude  # noqa: E402

DAMPING = 400.0  # N s/m per damper (the machine file's linear damper)


def _suspension(rpm):
    """The reference machine with linear dampers, a 0.6 kg unbalance, its stops out of reach and the drum at a
    constant ``rpm``."""
    cfg = reference().replace("dampers", model="linear", linear_damping=DAMPING)
    cfg = cfg.replace("contact", tub_cabinet_clearance=1.0).replace("unbalance", mass=0.6)
    return cfg.replace("spin_profile", t=[0.0, 1000.0], rpm=[rpm, rpm])


@pytest.mark.parametrize("rpm, regime", [(40.0, "below"), (72.0, "at"), (400.0, "above")])
def test_steady_tub_response_matches_mujoco(rpm, regime):
    """Cabinet held, drum at constant speed: the tub's steady amplitudes at the drum frequency agree within 1 %.

    40 rpm is below the suspension modes (1.1-3.4 Hz, mrdesign machine --modes), 72 rpm at the lateral swing mode
    (the tub swings 12 mm: large rotations of the spring and damper lines), 400 rpm above them all.
    """
    cfg = _suspension(rpm)
    model = build_model(cfg, "revolute", fixed_cabinet=True)
    y0 = static_equilibrium(model)
    duration, rate = 10.0, 400.0
    ours = simulate(model, duration, initial_state=y0, output_rate=rate)
    engine = MujocoMachine(cfg, DAMPING, fixed_cabinet=True)
    engine.start(y0, rpm)
    t, tub, _ = engine.run(duration, 1.0 / rate)
    omega = rpm * np.pi / 30.0
    window = ours.t >= duration - 4.0
    a = np.array([harmonic_amplitude(ours.t[window], ours.states[window, 13 + i], omega) for i in range(3)])
    b = np.array([harmonic_amplitude(t[window], tub[window, i], omega) for i in range(3)])
    big = a > 1e-4  # components above 0.1 mm (the others are a few µm, compared absolutely)
    assert np.all(np.abs(a[big] / b[big] - 1.0) < 0.01), (a, b)
    assert np.all(np.abs(a - b) < 1e-5), (a, b)
    if regime == "at":
        assert 0.010 <= a.max() <= 0.020  # the nonlinear, large-amplitude case the check is for
    # the whole history, transient included, follows MuJoCo's to a small fraction of the amplitude
    assert np.max(np.abs(ours.states[:, 13:16] - tub)) < 0.01 * a.max()


def test_walking_onset_force_matches_mujoco():
    """The free-standing machine pushed sideways with a slowly growing force starts to slide (1 mm) at the same
    force in both codes, within what their friction laws allow.

    mrdesign: elasto-plastic LuGre, μs = 0.4, μk = 0.3, breakaway at half the sliding deflection (so it creeps a little
    from half the friction limit on), compliant feet; MuJoCo: a Coulomb cone with μ = μs on soft contacts. The
    Coulomb value is μs·W; both lie within 5 % of it and of each other (measured: 0.99 and 1.03 μs W).
    """
    cfg = reference().replace("dampers", model="linear", linear_damping=DAMPING)
    cfg = cfg.replace("spin_profile", t=[0.0, 1000.0], rpm=[0.0, 0.0])
    mu, W = cfg.feet.mu_static, cfg.total_mass * 9.80665
    rate = 0.2 * mu * W  # N/s: 1.2 μs W after 6 s
    model = build_model(cfg, "revolute", push_rate=rate)
    y0 = static_equilibrium(model)
    ours = simulate(model, 6.0, initial_state=y0, output_rate=1000.0)
    slid = ours.states[:, 0] - y0[0] > 1e-3
    assert slid.any()
    f_ours = rate * ours.t[np.argmax(slid)] / (mu * W)

    engine = MujocoMachine(cfg, DAMPING, fixed_cabinet=False, friction=mu)
    engine.start(y0, 0.0)
    body = mujoco.mj_name2id(engine.model, mujoco.mjtObj.mjOBJ_BODY, "cabinet")
    d, per = engine.data, int(round(1e-3 / engine.model.opt.timestep))
    x0, f_engine = d.qpos[engine.cab_q], None
    while d.time < 6.0:
        d.xfrc_applied[body, 0] = rate * d.time
        for _ in range(per):
            mujoco.mj_step(engine.model, d)
        if d.qpos[engine.cab_q] - x0 > 1e-3:
            f_engine = rate * d.time / (mu * W)
            break
    assert f_engine is not None
    assert abs(f_ours - 1.0) < 0.05 and abs(f_engine - 1.0) < 0.05
    assert abs(f_ours / f_engine - 1.0) < 0.05
