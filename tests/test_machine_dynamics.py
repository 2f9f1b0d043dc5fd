"""Dynamics of the nonlinear model against its linearisation and against hand calculations: free-vibration
frequencies, forced response to a small unbalance, and walking on the floor."""

import numpy as np
import pytest

from mrdesign.machine.equilibrium import displaced, static_equilibrium
from mrdesign.machine.model import STANDARD_GRAVITY, build_model
from mrdesign.machine.modes import modal_analysis, unbalance_response
from mrdesign.machine.simulate import simulate
from mrdesign.machine.summary import _relative_rotation, time_history

from machine_support import conservative, reference, symmetric


def generalised_coordinates(result):
    """Displacement (world) and rotation vector (body) of every body from the start state, (n, 6 n_bodies)."""
    S, y0 = result.states, result.initial_state
    out = []
    for b in range(result.model.n_bodies):
        o = 13 * b
        out += [S[:, o:o + 3] - y0[o:o + 3], _relative_rotation(S[:, o + 3:o + 7], y0[o + 3:o + 7])]
    return np.hstack(out)


def spectral_peak(x, rate):
    """Frequency [Hz] of the largest FFT peak of ``x`` (Hann window, 16x zero padding, parabolic interpolation of
    the log magnitude around the peak bin)."""
    x = (x - x.mean()) * np.hanning(len(x))
    n = 16 * len(x)
    mag = np.abs(np.fft.rfft(x, n))
    k = int(np.argmax(mag[1:])) + 1
    a, b, c = np.log(mag[k - 1:k + 2])
    return (k + 0.5 * (a - c) / (a - 2 * b + c)) * rate / n


@pytest.mark.parametrize("bearing", ["revolute", "composite"])
def test_free_vibration_spectrum_matches_linearised_modes(bearing):
    # undamped machine (feet sticking through their bristle springs); each mode excited alone by a 10 um shape
    cfg = conservative().replace("feet", mu_static=0.4, mu_kinetic=0.3)
    model = build_model(cfg, bearing)
    y_eq = static_equilibrium(model)
    modes = modal_analysis(model, y_eq)
    assert len(modes.frequencies_hz) == (12 if bearing == "revolute" else 14)
    rate = 400.0
    for k, f in enumerate(modes.frequencies_hz):
        shape = modes.shapes[:, k]
        result = simulate(model, 12.0, initial_state=displaced(model, y_eq, 1e-5 * shape, bristles_follow=True),
                          output_rate=rate)
        q = generalised_coordinates(result)[:, int(np.argmax(np.abs(shape)))]
        assert spectral_peak(q, rate) == pytest.approx(f, rel=0.01), modes.labels[k]
    # the suspension modes lie where the reference machine file expects them (swing ~1.1-1.4 Hz, bounce 2.7-3.4)
    labels = dict(zip(modes.labels, modes.frequencies_hz))
    assert 1.0 < labels["tub x lateral" if bearing == "revolute" else "drum x lateral + tub x lateral"] < 1.4


def test_forced_response_matches_linear_frequency_response():
    # 20 g unbalance, linear dampers, friction off (so that nothing but geometry is nonlinear)
    base = reference().replace("dampers", model="linear", linear_damping=1000.0)
    base = base.replace("feet", mu_static=0.0, mu_kinetic=0.0).replace("unbalance", mass=0.02)
    for rpm in (45.0, 100.0, 165.0, 250.0, 400.0):
        cfg = base.replace("spin_profile", t=[0.0, 100.0], rpm=[rpm, rpm])
        model = build_model(cfg, "revolute")
        y_eq = static_equilibrium(model)
        X = unbalance_response(model, build_model(cfg.replace("unbalance", mass=0.0), "revolute"), y_eq, rpm)
        result = simulate(model, 40.0)
        omega = rpm * np.pi / 30
        late = result.t >= 20.0  # the start transient of the lightly damped roll mode has died out
        t = result.t[late]
        basis = np.column_stack([np.cos(omega * t), np.sin(omega * t), np.ones_like(t)])
        for j, name in ((13, "lateral"), (14, "vertical")):
            c = np.linalg.lstsq(basis, result.states[late, j], rcond=None)[0]
            if abs(X[j - 7]) > 1e-5:  # m: skip the near-zero vertical response at 45 rpm
                assert np.hypot(c[0], c[1]) == pytest.approx(abs(X[j - 7]), rel=0.02), (rpm, name)


def _walk(mu_static, mu_kinetic):
    cfg = reference().replace("feet", mu_static=mu_static, mu_kinetic=mu_kinetic)
    cfg = cfg.replace("spin_profile", t=[0.0, 5.0, 100.0], rpm=[0.0, 600.0, 600.0])
    result = simulate(build_model(cfg, "revolute"), 12.0)
    table = time_history(result)
    return table["case_walk_m"].max(), np.degrees(table["case_heading_rad"].abs().max())


def test_machine_walks_on_a_slippery_floor():
    distance, rotation = _walk(0.02, 0.015)
    assert distance > 3e-3 and rotation > 0.3  # m, deg: it slides and turns


def test_machine_stands_on_a_grippy_floor():
    distance, rotation = _walk(0.4, 0.3)
    # below the LuGre pre-sliding deflection mu_s / sigma0 = 0.2 mm: the feet never slide
    assert distance < 0.4 / 2000.0 and rotation < 0.01


def test_sliding_machine_decelerates_at_mu_g():
    # the whole machine pushed sideways at v0 = 0.2 m/s on a floor with mu = 0.1: while all feet slide, the floor's
    # only horizontal force is mu times the weight, so the centre of mass decelerates at mu g (Coulomb's law and
    # the momentum theorem, hand calculation); very stiff linear dampers (1e5 N s/m) keep the case sliding along.
    # The dampers are moved into the springs' plane z = 0 so that the tub's pull does not turn the case.
    cfg = symmetric(reference().replace("feet", mu_static=0.1, mu_kinetic=0.1), damper_model="linear")
    cfg = cfg.replace("dampers", linear_damping=1e5)
    cfg = cfg.replace("spin_profile", t=[0.0, 10.0], rpm=[0.0, 0.0])
    model = build_model(cfg, "revolute")
    y = static_equilibrium(model)
    y[7] = y[20] = 0.2
    result = simulate(model, 0.3, initial_state=y, output_rate=1000.0)
    masses = np.array([cfg["cabinet"]["mass"], cfg["tub"]["mass"] + cfg["drum"]["mass"]])
    v_com = (masses[0] * result.states[:, 7] + masses[1] * result.states[:, 20]) / masses.sum()
    window = (result.t >= 0.02) & (result.t <= 0.09)
    slip = time_history(result).filter(regex=r"^foot\d+_slip_m_s$").to_numpy()[window]
    assert slip.min() > 0.03  # m/s: every foot slides throughout, far above the 0.01 m/s Stribeck velocity
    slope = np.polyfit(result.t[window], v_com[window], 1)[0]
    assert slope == pytest.approx(-0.1 * STANDARD_GRAVITY, rel=0.01)
    # the case sticks again about v0 / (mu g) = 0.2 s after the push (the tub swings on)
    assert abs(result.states[-1, 7]) < 0.01
