"""Sampled semi-active controllers: limits, anti-windup, the switching laws, sensing."""

from dataclasses import dataclass, field

import numpy as np
import pytest

from mrdesign.control.controllers import (
    Limits,
    Passive,
    PIDVoltage,
    PIForceClippedOptimal,
    Skyhook,
    SpeedScheduled,
    VibrationScheduled,
)
from mrdesign.control.library import NAMES, make_controller
from mrdesign.control.sensing import Sensed
from mrdesign.errors import InputError

DT = 1e-3


@dataclass
class FakeSensors:
    """The fields of mrdesign.machine.simulate.Sensors, two dampers."""

    t: float = 0.0
    drum_speed_rpm: float = 0.0
    stroke_m: np.ndarray = field(default_factory=lambda: np.zeros(2))
    stroke_velocity_m_s: np.ndarray = field(default_factory=lambda: np.zeros(2))
    tub_displacement_m: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    tub_velocity_m_s: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    case_accel_m_s2: np.ndarray = field(default_factory=lambda: np.zeros(2))
    damper_force_N: np.ndarray = None


def zeroed(controller):
    """The controller after its first reading, the machine at rest (sensors are zeroed there)."""
    controller(FakeSensors())
    return controller


def random_sensors(rng, scale):
    return FakeSensors(
        t=rng.uniform(0, 90),
        drum_speed_rpm=rng.uniform(0, 1000),
        stroke_m=scale * rng.standard_normal(2),
        stroke_velocity_m_s=scale * rng.standard_normal(2),
        tub_displacement_m=scale * rng.standard_normal((2, 3)),
        tub_velocity_m_s=scale * rng.standard_normal((2, 3)),
        case_accel_m_s2=scale * rng.standard_normal(2),
        damper_force_N=1e3 * scale * rng.standard_normal(2),
    )


@pytest.mark.parametrize("name", NAMES)
def test_every_shipped_controller_stays_within_0_to_2_25_V(name):
    rng = np.random.default_rng(7)
    controller = make_controller(name, limits=Limits(dt=DT))
    for scale in (1e-4, 1e-2, 1.0, 1e3):
        for _ in range(300):
            v = controller(random_sensors(rng, scale))
            assert v.shape == (2,) and np.all((v >= 0.0) & (v <= 2.25))


def test_the_clip_is_what_keeps_the_command_in_range():
    """The raw law exceeds the range; the controller's output is exactly the clipped value."""
    pi = zeroed(PIDVoltage(kp=1000.0, ki=0.0, limits=Limits(dt=DT)))
    big = FakeSensors(stroke_m=np.array([0.01, -0.02]))
    assert np.all(pi.command(big) > 2.25)  # 10 V and 20 V asked for
    assert np.array_equal(pi(big), [2.25, 2.25])
    low = zeroed(PIDVoltage(kp=1000.0, ki=0.0, setpoint=0.01, limits=Limits(dt=DT)))
    assert np.all(low.command(FakeSensors()) < 0) and np.array_equal(low(FakeSensors()), [0.0, 0.0])


def test_pi_integrates_a_constant_error_exactly_before_saturation():
    kp, ki, e = 100.0, 500.0, 1e-3
    pi = zeroed(PIDVoltage(kp=kp, ki=ki, limits=Limits(dt=DT)))
    s = FakeSensors(stroke_m=np.array([e, -e]))
    for k in range(200):  # v_k = kp e + ki e k dt (the integral is updated after the output)
        assert pi(s) == pytest.approx(np.full(2, kp * e + ki * e * k * DT), rel=1e-12)


def test_anti_windup_bounds_the_integral_and_releases_at_once():
    kp, ki = 100.0, 500.0
    pi = zeroed(PIDVoltage(kp=kp, ki=ki, limits=Limits(dt=DT)))
    large = FakeSensors(stroke_m=np.full(2, 0.05))  # 5 V proportional part alone: saturated
    for _ in range(10000):  # 10 s of saturation
        assert np.all(pi(large) == 2.25)
    assert np.all(pi.integral <= 2.25 / ki + 1e-15)  # would be 0.5 m s without anti-windup
    calm = FakeSensors(stroke_m=np.zeros(2), tub_displacement_m=np.zeros((2, 3)))
    # the vibration stops: a wound-up integrator (0.5 m s * 500 = 250 V) would hold 2.25 V for ~50 s;
    # with anti-windup the integral has not grown while saturated, so the command is below the limit now
    assert np.all(pi(calm) < 2.25)


def test_sensors_are_zeroed_at_the_first_reading():
    """A static stroke offset (the tub sagging on its springs) asks for no damping; motion about it does."""
    pi = PIDVoltage(kp=1000.0, ki=0.0, limits=Limits(dt=DT))
    offset = FakeSensors(stroke_m=np.array([0.004, -0.003]))
    assert np.array_equal(pi(offset), [0.0, 0.0])
    assert pi(FakeSensors(stroke_m=np.array([0.005, -0.003]))) == pytest.approx([1.0, 0.0])
    pi.reset()  # a reset zeroes the sensors again
    assert np.array_equal(pi(FakeSensors(stroke_m=np.array([0.005, -0.003]))), [0.0, 0.0])


def test_pid_derivative_follows_a_ramp():
    kd, slope, tf = 2.0, 0.1, 5e-3  # error rising at 0.1 m/s
    pid = PIDVoltage(kp=0.0, ki=0.0, kd=kd, derivative_filter_s=tf, limits=Limits(dt=DT))
    for k in range(200):  # 40 filter time constants
        v = pid(FakeSensors(stroke_m=np.full(2, slope * k * DT)))
    assert v == pytest.approx(np.full(2, kd * slope), rel=1e-6)


def test_clipped_optimal_law_table():
    """v = V_max H[(f_c − f) f], f_c = −(kp y + ki ∫y); Dyke et al. 1996."""
    law = PIForceClippedOptimal(kp=1000.0, ki=0.0, limits=Limits(dt=DT))
    law(FakeSensors(damper_force_N=np.zeros(2)))  # zeroed at rest
    y = np.array([0.1, 0.1])  # demand f_c = -100 N on both
    cases = np.array([-50.0, -150.0])  # |f| below / above the demand, same sign
    assert np.array_equal(law(FakeSensors(stroke_velocity_m_s=y, damper_force_N=cases)), [2.25, 0.0])
    assert np.array_equal(
        law(FakeSensors(stroke_velocity_m_s=y, damper_force_N=np.array([50.0, 0.0]))), [0.0, 0.0]
    )  # opposite sign, or no force at all
    with pytest.raises(InputError, match="damper_force_N"):
        law(FakeSensors(stroke_velocity_m_s=y))


def test_skyhook_switches_on_equal_signs():
    on_off = zeroed(Skyhook(limits=Limits(dt=DT)))
    s = FakeSensors(stroke_velocity_m_s=np.array([0.1, -0.1]), tub_velocity_m_s=np.array([[0, 0.2, 0], [0, 0.2, 0]]))
    assert np.array_equal(on_off(s), [2.25, 0.0])
    continuous = zeroed(Skyhook("continuous", gain=5.0, limits=Limits(dt=DT)))
    assert continuous(s) == pytest.approx([1.0, 0.0])


def test_speed_schedule_with_hysteresis():
    sched = SpeedScheduled(band_rpm=(60, 300), hysteresis_rpm=5, limits=Limits(dt=DT))
    commands = [sched(FakeSensors(drum_speed_rpm=rpm))[0] for rpm in (0, 62, 66, 303, 306, 300, 200)]
    assert commands == [0.0, 0.0, 2.25, 2.25, 0.0, 0.0, 2.25]


def test_vibration_schedule_envelope():
    sched = zeroed(VibrationScheduled(threshold_m=0.004, decay_s=0.1, release=0.5, limits=Limits(dt=DT)))
    assert sched(FakeSensors(stroke_m=np.array([0.005, 0.001])))[0] == 2.25
    assert sched(FakeSensors())[1] == 0.0
    # after the peak the envelope decays as exp(-t/0.1 s): below 0.5 * 4 mm after 0.1 ln(2.5) = 92 ms
    outputs = [sched(FakeSensors())[0] for _ in range(120)]
    assert outputs[85] == 2.25 and outputs[95] == 0.0


def test_sensed_is_deterministic_and_delays_by_whole_samples():
    rng = np.random.default_rng(3)
    readings = [random_sensors(rng, 0.01) for _ in range(50)]

    def run(controller):
        controller.reset()
        return np.array([controller(s) for s in readings])

    noisy = Sensed(PIDVoltage(kp=300.0, ki=100.0, limits=Limits(dt=DT)), noise={"stroke_m": 1e-3}, seed=5)
    assert np.array_equal(run(noisy), run(noisy))
    other = Sensed(PIDVoltage(kp=300.0, ki=100.0, limits=Limits(dt=DT)), noise={"stroke_m": 1e-3}, seed=6)
    assert not np.array_equal(run(noisy), run(other))
    plain = run(PIDVoltage(kp=300.0, ki=0.0, limits=Limits(dt=DT)))
    delayed = run(Sensed(PIDVoltage(kp=300.0, ki=0.0, limits=Limits(dt=DT)), delay_samples=3))
    assert np.array_equal(delayed[3:], plain[:-3])
    with pytest.raises(InputError, match="unknown sensor"):
        Sensed(Passive(0.0), noise={"thermometer": 1.0})


def test_bad_controller_inputs(tmp_path):
    with pytest.raises(InputError, match="unknown controller .fuzzy."):
        make_controller("fuzzy")
    with pytest.raises(InputError, match="voltage"):
        Passive(3.0)
    with pytest.raises(InputError, match="kp"):
        PIDVoltage(kp=-1.0, ki=0.0)
    bad = tmp_path / "gains.toml"
    bad.write_text("[pi]\nkp = 1.0\nki = 1.0\ngain = 3.0\n")
    with pytest.raises(InputError, match="unknown key; allowed in \\[pi\\]") as err:
        make_controller("pi", bad)
    assert err.value.field == "pi.gain" and err.value.source == str(bad)


def synthetic_run(amplitude_m, volts, duration=10.0, rate=1000.0):
    """A time history with a known sinusoidal tub motion and a constant command on two dampers."""
    import pandas as pd

    from mrdesign.control.compare import QUANTITIES

    t = np.arange(int(duration * rate) + 1) / rate
    wave = np.sin(2 * np.pi * 5.0 * t)  # 5 Hz: whole periods in each window below
    cols = {
        "t_s": t,
        "drum_speed_rpm": 300.0 * np.ones_like(t),
        "case_walk_m": 1e-4 * t / duration,
        "work_dampers_J": 3.0 * t,
    }
    for c in QUANTITIES:
        cols[c] = amplitude_m * wave
    for i in (1, 2):
        cols[f"case_accel_damper{i}_m_s2"] = 0.5 * wave
        cols[f"damper{i}_force_N"] = 100.0 * wave
        cols[f"damper{i}_voltage_V"] = np.full_like(t, volts)
    windows = {"resonance": {"t_start_s": 2.0, "t_end_s": 6.0}, "top_speed": {"t_start_s": 6.0, "t_end_s": None}}
    return pd.DataFrame(cols), {"windows": windows}


def test_metrics_of_known_signals():
    from mrdesign.control.compare import markdown, metrics

    runs = {"off": synthetic_run(0.004, 0.0), "on": synthetic_run(0.002, 2.25)}
    table = metrics(runs, coil_resistance_ohm=5.0)
    get = table.set_index(["case", "window", "metric"])
    assert get.loc[("off", "resonance", "tub_vertical_peak_mm"), "value"] == pytest.approx(4.0, rel=1e-6)
    assert get.loc[("off", "resonance", "tub_vertical_rms_mm"), "value"] == pytest.approx(4.0 / np.sqrt(2), rel=1e-3)
    assert get.loc[("on", "top_speed", "tub_vertical_peak_mm"), "change_pct"] == pytest.approx(-50.0, rel=1e-6)
    # 2.25 V -> 2 A in each of two 5-ohm coils for the 4 s of the window: 2 * 5 * 4 * 4 = 160 J
    assert get.loc[("on", "resonance", "coil_energy_J"), "value"] == pytest.approx(160.0, rel=1e-9)
    assert get.loc[("off", "resonance", "damper_dissipation_J"), "value"] == pytest.approx(12.0, rel=1e-9)
    assert get.loc[("on", "resonance", "command_peak_V"), "value"] == 2.25
    text = markdown(table)
    assert "### resonance" in text and "| tub_vertical_peak_mm | 4 | 2 (-50 %) |" in text
