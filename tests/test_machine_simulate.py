"""The sampled-controller interface: zero-order hold at the control rate, the sensor signals, the Bouc–Wen command
filter integrated with the bodies, and bad controller outputs."""

import numpy as np
import pytest

from mrdesign.errors import InputError
from mrdesign.machine.model import build_model
from mrdesign.machine.simulate import simulate

from machine_support import reference, spin_profile_fast


def test_step_command_is_held_and_filtered():
    model = build_model(spin_profile_fast(reference()), "revolute")
    calls = []

    def step_at_one_second(sensors):
        calls.append(sensors)
        return np.full(2, 2.25 if sensors.t >= 1.0 - 1e-12 else 0.0)

    result = simulate(model, 1.5, controller=step_at_one_second, control_rate=1000.0, output_rate=200.0)
    times = np.array([s.t for s in calls])
    assert len(times) == 1500 and np.allclose(np.diff(times), 1e-3)
    # Spencer et al. (1997) command filter u' = -eta (u - v), eta = 190 1/s: u = 2.25 (1 - exp(-eta (t - 1)))
    o = model.offsets["damper"]
    late = result.t > 1.0
    expected = 2.25 * (1 - np.exp(-190.0 * (result.t[late] - 1.0)))
    assert np.allclose(result.states[late, o + 2], expected, atol=1e-6)
    assert np.all(result.states[~late, o + 2] == 0.0)
    # the sensors are the machine's own signals
    s = calls[-1]
    assert s.drum_speed_rpm == pytest.approx(600 * s.t / 6.0)
    assert s.stroke_m.shape == (2,) and s.tub_displacement_m.shape == (2, 3) and s.damper_force_N.shape == (2,)
    assert np.all(np.abs(s.tub_displacement_m) < 0.02) and np.all(np.abs(s.case_accel_m_s2) < 50.0)
    assert np.all(result.volts[result.t >= 1.0] == 2.25)


def test_constant_controller_reproduces_constant_voltage():
    model = build_model(spin_profile_fast(reference()), "composite")
    a = simulate(model, 3.0, voltage=1.0)
    b = simulate(model, 3.0, controller=lambda s: np.array([1.0, 1.0]))
    assert np.max(np.abs(a.states[:, 13:16] - b.states[:, 13:16])) < 1e-7  # m: same run, other step sequence


def test_controller_output_out_of_range_is_an_error():
    model = build_model(reference(), "revolute")
    with pytest.raises(InputError, match=r"in \[0, 2.25\] V"):
        simulate(model, 0.1, controller=lambda s: np.array([3.0, 0.0]))
    with pytest.raises(InputError, match="integer multiple"):
        simulate(model, 0.1, controller=lambda s: np.zeros(2), control_rate=300.0, output_rate=200.0)


def test_compiled_control_loop_gives_the_python_loop_bit_for_bit():
    """A shipped controller runs inside the compiled loop; wrapped in a Python function it runs through the
    interpreter, one call per sample. Both are the same law and must give identical commands and states."""
    from mrdesign.control.controllers import Limits, PIDVoltage, Skyhook

    model = build_model(spin_profile_fast(reference()), "composite")
    for make in (
        lambda: PIDVoltage(kp=400.0, ki=2000.0, kd=1.0, limits=Limits(dt=1e-3)),
        lambda: Skyhook("continuous", gain=50.0, limits=Limits(dt=1e-3)),
    ):
        compiled, interpreted = make(), make()
        a = simulate(model, 2.0, controller=compiled)
        b = simulate(model, 2.0, controller=lambda s, law=interpreted: law(s))
        assert 0.0 < a.volts.max() and np.array_equal(a.volts, b.volts) and np.array_equal(a.states, b.states)
        if isinstance(compiled, PIDVoltage):  # the compiled run leaves the controller's memory where the calls do
            assert np.array_equal(compiled.integral, interpreted.integral) and np.any(compiled.integral > 0)


def test_compiled_law_outside_the_machine_command_range_is_an_error():
    from mrdesign.control.controllers import Limits, Passive

    model = build_model(reference(), "revolute")
    with pytest.raises(InputError, match=r"in \[0, 2.25\] V"):
        simulate(model, 0.1, controller=Passive(3.0, Limits(v_max=3.0)))
