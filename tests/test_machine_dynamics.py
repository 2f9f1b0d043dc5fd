"""Dynamics of the nonlinear model against its linearisation and against hand calculations: free-vibration
frequencies, forced response to a small unbalance, and walking on the floor."""

import numpy as np
import pytest

from mrdesign.machine.equilibrium import displaced, static_equilibrium
from mrdesign.machine.model import STANDARD_GRAVITY, build_model
from mrdesign.machine.modes import modal_analysis, unbalance_response
from mrdesign.machine.simulate import simulate
from mrdesign.machine.summary import relative_rotation, time_history

from machine_support import conservative, reference, symmetric


def generalised_coordinates(result):
    """Displacement (world) and rotation vector (body) of every body from the start state, (n, 6 n_bodies)."""
    S, y0 = result.states, result.initial_state
    out = []
    for b in range(result.model.n_bodies):
        o = 13 * b
        out += [S[:, o : o + 3] - y0[o : o + 3], relative_rotation(S[:, o + 3 : o + 7], y0[o + 3 : o + 7])]
    return np.hstack(out)


def spectral_peak(x, rate):
    """Frequency [Hz] of the largest FFT peak of ``x`` (Hann window, 16x zero padding, parabolic interpolation of
    the log magnitude around the peak bin)."""
    x = (x - x.mean()) * np.hanning(len(x))
    n = 16 * len(x)
    mag = np.abs(np.fft.rfft(x, n))
    k = int(np.argmax(mag[1:])) + 1
    a, b, c = np.log(mag[k - 1 : k + 2])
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
        result = simulate(
            model, 12.0, initial_state=displaced(model, y_eq, 1e-5 * shape, bristles_follow=True), output_rate=rate
        )
        q = generalised_coordinates(result)[:, int(np.argmax(np.abs(shape)))]
        assert spectral_peak(q, rate) == pytest.approx(f, rel=0.01), modes.labels[k]
    # the suspension modes lie where the reference machine file expects them (swing ~1.1-1.4 Hz, bounce 2.7-3.4)
    labels = dict(zip(modes.labels, modes.frequencies_hz))
    assert 1.0 < labels["tub x lateral" if bearing == "revolute" else "drum x lateral + tub x lateral"] < 1.4


@pytest.mark.parametrize(
    "bearing, speeds", [("revolute", (45.0, 100.0, 165.0, 250.0, 400.0)), ("composite", (100.0, 165.0, 400.0, 1000.0))]
)
def test_forced_response_matches_linear_frequency_response(bearing, speeds):
    # 20 g unbalance, linear dampers, friction off (so that nothing but geometry is nonlinear); the run starts at
    # speed (with the composite bearing the drum body is already turning)
    base = reference().replace("dampers", model="linear", linear_damping=1000.0)
    base = base.replace("feet", mu_static=0.0, mu_kinetic=0.0).replace("unbalance", mass=0.02)
    for rpm in speeds:
        cfg = base.replace("spin_profile", t=[0.0, 100.0], rpm=[rpm, rpm])
        model = build_model(cfg, bearing)
        y_eq = static_equilibrium(model)
        X = unbalance_response(model, build_model(cfg.replace("unbalance", mass=0.0), bearing), y_eq, rpm)
        result = simulate(model, 40.0, output_rate=200.0 if rpm < 500 else 500.0)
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
    masses = np.array([cfg.cabinet.mass, cfg.tub.mass + cfg.drum.mass])
    v_com = (masses[0] * result.states[:, 7] + masses[1] * result.states[:, 20]) / masses.sum()
    window = (result.t >= 0.02) & (result.t <= 0.09)
    slip = time_history(result).filter(regex=r"^foot\d+_slip_m_s$").to_numpy()[window]
    assert slip.min() > 0.03  # m/s: every foot slides throughout, far above the 0.01 m/s Stribeck velocity
    slope = np.polyfit(result.t[window], v_com[window], 1)[0]
    assert slope == pytest.approx(-0.1 * STANDARD_GRAVITY, rel=0.01)
    # the case sticks again about v0 / (mu g) = 0.2 s after the push (the tub swings on)
    assert abs(result.states[-1, 7]) < 0.01


def test_balanced_pair_of_masses_cancels_the_unbalance_response():
    # two equal masses at opposite angles in one plane: no resultant force or moment (static and dynamic balance),
    # so the tub stays still; the same two masses on one side double the single-mass response (linear, small)
    base = reference().replace("dampers", model="linear", linear_damping=1000.0)
    base = base.replace("feet", mu_static=0.0, mu_kinetic=0.0).replace(
        "spin_profile", t=[0.0, 100.0], rpm=[400.0, 400.0]
    )
    amplitude = {}
    for name, angles in (("balanced", [0.0, np.pi]), ("same side", [0.0, 0.0]), ("single", [0.0])):
        n = len(angles)
        cfg = base.replace("unbalance", mass=[0.01] * n, radius=[0.25] * n, z=[0.1] * n, angle=angles)
        result = simulate(build_model(cfg, "revolute"), 12.0)
        late = result.t >= 8.0
        amplitude[name] = np.ptp(result.states[late, 13]) / 2
    assert amplitude["balanced"] < 1e-3 * amplitude["single"]
    assert amplitude["same side"] == pytest.approx(2 * amplitude["single"], rel=0.02)


def test_tub_dropped_on_its_stops_rebounds_like_the_hunt_crossley_oscillator():
    # the tub hangs on springs of 1 mN/m (so it falls), the case is fixed (1e6 kg on 1e12 N/m feet): the tub drops
    # the 28 mm clearance onto both stops at v = sqrt(2 g c) and rebounds; the rebound speed must equal that of the
    # one-degree-of-freedom Hunt-Crossley oscillator m x'' = -m g + 2 K d^n (1 + 3/2 alpha d') solved by scipy
    from scipy.integrate import solve_ivp

    from mrdesign.machine.equilibrium import nominal_state

    K, alpha, n, clearance = 1e9, 0.2, 1.5, 0.028
    cfg = reference().replace("unbalance", mass=0.0).replace("springs", stiffness=1e-3)
    cfg = cfg.replace("dampers", model="linear", linear_damping=0.0)
    cfg = cfg.replace("cabinet", mass=1e6, inertia=[1e6, 1e6, 1e6]).replace("feet", k_normal=1e12, c_normal=0.0)
    cfg = cfg.replace("contact", stiffness=K, hc_alpha=alpha, exponent=n, tub_cabinet_clearance=clearance)
    cfg = cfg.replace("spin_profile", t=[0.0, 10.0], rpm=[0.0, 0.0])
    model = build_model(cfg, "revolute")
    y = nominal_state(model)
    y[1] -= cfg.total_mass * STANDARD_GRAVITY / (4 * 1e12)  # the case at rest on its feet
    result = simulate(model, 0.12, initial_state=y, output_rate=20000.0)
    touching = np.nonzero(result.aux_column("tub_cabinet_contact1_N") > 0)[0]
    v_in, v_out = result.states[touching[0] - 1, 21], result.states[touching[-1] + 1, 21]
    assert v_in == pytest.approx(-np.sqrt(2 * STANDARD_GRAVITY * clearance), rel=1e-3)
    mass = cfg.tub.mass + cfg.drum.mass

    def oscillator(t, s):
        d = -s[0] - clearance
        force = max(K * d**n * (1 - 1.5 * alpha * s[1]), 0.0) if d > 0 else 0.0
        return [s[1], -STANDARD_GRAVITY + 2 * force / mass]

    def touch(t, s):
        return -s[0] - clearance

    ref = solve_ivp(
        oscillator, (0, 0.12), [0.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-14, events=touch, max_step=1e-4
    )
    v_ref_in, v_ref_out = ref.y_events[0][:2, 1]
    assert -v_out / v_in == pytest.approx(-v_ref_out / v_ref_in, rel=2e-3)
    assert 0.8 < -v_out / v_in < 0.95  # a real loss: the coefficient of restitution of this contact law


def test_small_amplitude_decay_with_boucwen_dampers_matches_damped_eigenvalue():
    # the lowest damped eigenvalue of the small-amplitude system (dampers' internal states included, pre-yield)
    # against a 1 um free decay of the nonlinear model started on that complex mode (fitted damped sinusoid)
    from scipy.optimize import curve_fit

    from mrdesign.machine.modes import constraint_basis, small_amplitude_system

    cfg = reference().replace("spin_profile", t=[0.0, 100.0], rpm=[0.0, 0.0])
    model = build_model(cfg, "revolute")
    y_eq = static_equilibrium(model)
    basis = constraint_basis(model, y_eq)
    lam, vecs = np.linalg.eig(small_amplitude_system(model, y_eq, basis))
    # oscillating modes only: the system also has a repeated zero eigenvalue, which the eigensolver may return as a
    # pair of order ±1e-16 i depending on the last bit of the matrix (it does with the single Bouc-Wen kernel)
    k = min(np.nonzero(lam.imag > 1e-9 * np.abs(lam).max())[0], key=lambda i: lam[i].imag)
    m, o = basis.shape[1], model.offsets["damper"]
    v = vecs[:, k].real / np.abs(vecs[:12, k]).max() * 1e-6
    dq, dv = basis @ v[:m], basis @ v[m : 2 * m]
    y0 = displaced(model, y_eq, dq, bristles_follow=True)
    for b in range(2):
        y0[13 * b + 7 : 13 * b + 13] = dv[6 * b : 6 * b + 6]
    y0[o : o + 6 : 3] = y_eq[o : o + 6 : 3] + v[2 * m : 2 * m + 2]
    y0[o + 1 : o + 6 : 3] = y_eq[o + 1 : o + 6 : 3] + v[2 * m + 2 :]
    result = simulate(model, 10.0, initial_state=y0)
    i = int(np.argmax(np.abs(dq[6:9])))  # the tub's dominant translation
    x = result.states[:, 13 + i] - y_eq[13 + i]

    def decay(t, s, w, a, b):
        return np.exp(s * t) * (a * np.cos(w * t) + b * np.sin(w * t))

    s, w, _, _ = curve_fit(decay, result.t, x, p0=[lam[k].real, lam[k].imag, x[0], 0.0])[0]
    assert w == pytest.approx(lam[k].imag, rel=1e-3) and s == pytest.approx(lam[k].real, rel=1e-2)
    assert 0.03 < -lam[k].real / abs(lam[k]) < 0.2  # the dampers do damp it


def test_tub_thrown_at_the_back_panel_rebounds_and_the_stop_friction_takes_its_impulse():
    """Axial stop with friction: the tub, hanging in equilibrium on its springs (cabinet held), is thrown at the back
    panel at 0.5 m/s with 0.1 m/s sideways; the run without friction is the baseline for the sideways change. An elastic contact (alpha = 0) returns the axial speed exactly (energy); Coulomb friction
    takes mu times the normal impulse 2 m v_n from the sideways momentum while the contact slides throughout
    (Stronge, Impact Mechanics, 2000, ch. 4): the sideways speed drops by 2 mu v_n."""
    v_n, v_t, mu = 0.5, 0.1, 0.05
    runs = {}
    for friction in (0.0, mu):
        cfg = reference().replace("unbalance", mass=0.0).replace("dampers", model="linear", linear_damping=0.0)
        cfg = cfg.replace("contact", stiffness=1e8, hc_alpha=0.0, friction=friction, tub_cabinet_axial_clearance=0.01)
        cfg = cfg.replace("spin_profile", t=[0.0, 10.0], rpm=[0.0, 0.0])
        model = build_model(cfg, "revolute", fixed_cabinet=True)
        y = static_equilibrium(model)
        y[20], y[22] = v_t, -v_n
        result = simulate(model, 0.045, initial_state=y, output_rate=50000.0)
        touching = np.nonzero(result.aux_column("tub_cabinet_contact_axial_N") > 0)[0]
        assert len(touching) > 10 and touching[-1] < len(result.t) - 2
        before, after = result.states[touching[0] - 1], result.states[touching[-1] + 1]
        runs[friction] = (before, after)
    (b0, a0), (b1, a1) = runs[0.0], runs[mu]
    assert a0[22] == pytest.approx(-b0[22], rel=1e-4)  # elastic: the axial speed comes back
    assert a1[22] == pytest.approx(-b1[22], rel=1e-3)
    loss = (b1[20] - a1[20]) - (b0[20] - a0[20])  # the sideways loss friction adds
    assert loss == pytest.approx(2 * mu * v_n, rel=0.02)
