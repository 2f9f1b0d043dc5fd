"""The modified Bouc-Wen damper model (Spencer et al. 1997): parameters, state equations and simulation."""

import math

import numpy as np
import pytest

from mrdesign.damper.boucwen import FIELDS, BoucWenParameters, simulate, state_jacobian, state_rates
from mrdesign.errors import InputError

# Spencer, Dyke, Sain, Carlson, J. Eng. Mech. 123(3) (1997) 230-238, Table 1, in N, cm, s, V.
SPENCER_TABLE1_CGS = {
    "c0a": 21.0,
    "c0b": 3.50,
    "k0": 46.9,
    "c1a": 283.0,
    "c1b": 2.95,
    "k1": 5.00,
    "x0": 14.3,
    "alpha_a": 140.0,
    "alpha_b": 695.0,
    "gamma": 363.0,
    "beta": 363.0,
    "A": 301.0,
    "n": 2.0,
    "eta": 190.0,
}
CM_TO_SI = {
    "c0a": 100,
    "c0b": 100,
    "k0": 100,
    "c1a": 100,
    "c1b": 100,
    "k1": 100,
    "x0": 0.01,
    "alpha_a": 100,
    "alpha_b": 100,
    "gamma": 1e4,
    "beta": 1e4,
    "A": 1,
    "n": 1,
    "eta": 1,
}

OMEGA, AMPLITUDE = 2 * np.pi * 2.5, 0.015  # the paper's identification test: 2.5 Hz, 1.5 cm


def sine(t):
    return AMPLITUDE * np.sin(OMEGA * t)


def sine_rate(t):
    return AMPLITUDE * OMEGA * np.cos(OMEGA * t)


def test_thesis_set_is_spencer_table_1_in_si():
    p = BoucWenParameters.thesis()
    for name, value in SPENCER_TABLE1_CGS.items():
        assert getattr(p, name) == pytest.approx(value * CM_TO_SI[name], rel=1e-12), name
    assert (p.v_min, p.v_max) == (0.0, 2.25)
    assert p.k1 * p.x0 == pytest.approx(71.5)  # the constant accumulator force quoted with the set


def write_set(tmp_path, text):
    path = tmp_path / "damper.toml"
    path.write_text(text)
    return path


def thesis_text(**override):
    values = {**BoucWenParameters.thesis().to_dict(), **override}
    lines = ["[parameters]"] + [f"{k} = {v!r}" for k, v in values.items() if k not in ("v_min", "v_max")]
    lines += ["[command]", f"v_min = {values['v_min']!r}", f"v_max = {values['v_max']!r}"]
    return "\n".join(lines) + "\n"


def test_from_toml_round_trip(tmp_path):
    p = BoucWenParameters.from_toml(write_set(tmp_path, thesis_text() + "[metadata]\nnote = 'x'\n"))
    assert p == BoucWenParameters.thesis()


@pytest.mark.parametrize(
    "text, field",
    [
        (thesis_text().replace("k0 = 4690.0\n", ""), "parameters.k0"),
        (thesis_text().replace("[command]", "bogus = 1.0\n[command]"), "parameters.bogus"),
        (thesis_text(c0a=-1.0), "parameters.c0a"),
        (thesis_text(n=0.5), "parameters.n"),
        (thesis_text(eta=0.0), "parameters.eta"),
        (thesis_text().replace("A = 301.0", "A = 'big'"), "parameters.A"),
        (thesis_text(v_max=-1.0), "command.v_max"),
        (thesis_text(gamma=0.0, beta=-1.0), "beta"),
        (thesis_text() + "[extra]\na = 1\n", "extra"),
    ],
)
def test_from_toml_rejects_bad_files(tmp_path, text, field):
    with pytest.raises(InputError) as err:
        BoucWenParameters.from_toml(write_set(tmp_path, text))
    assert err.value.field == field


def test_scaled_multiplies_the_force_for_the_same_motion():
    p = BoucWenParameters.thesis()
    q = p.scaled(0.12)
    assert (q.x0, q.gamma, q.beta, q.A, q.n, q.eta) == (p.x0, p.gamma, p.beta, p.A, p.n, p.eta)
    t = np.linspace(0, 0.4, 401)
    a = simulate(p, t, sine, 1.5, xdot=sine_rate)
    b = simulate(q, t, sine, 1.5, xdot=sine_rate)
    np.testing.assert_allclose(b.F_N, 0.12 * a.F_N, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(b.z_m, a.z_m, rtol=1e-5, atol=1e-9)
    with pytest.raises(InputError):
        p.scaled(0.0)


def test_state_rates_are_elementwise_and_check_the_command():
    p = BoucWenParameters.thesis()
    y, z, u, x, xd, v = (
        np.array(a) for a in ([0.0, 1e-3], [2e-3, -5e-3], [0.2, 2.0], [4e-3, -1e-2], [0.1, -0.2], [0.0, 2.25])
    )
    arrays = state_rates(p, y, z, u, x, xd, v)
    for i in range(2):
        scalars = state_rates(p, float(y[i]), float(z[i]), float(u[i]), float(x[i]), float(xd[i]), float(v[i]))
        np.testing.assert_allclose([a[i] for a in arrays], scalars, rtol=1e-14)
    for bad in (2.3, -0.1, math.nan, np.array([1.0, 2.5])):
        with pytest.raises(InputError) as err:
            state_rates(p, 0.0, 0.0, 0.0, 0.0, 0.1, bad)
        assert err.value.field == "v"


@pytest.mark.parametrize("z", [3e-3, -6e-3, 1e-4])
@pytest.mark.parametrize("xdot", [0.15, -0.05])
def test_jacobian_matches_central_differences(z, xdot):
    p = BoucWenParameters.thesis()
    q0, x, v = np.array([1e-3, z, 1.1]), 4e-3, 1.4
    jac = state_jacobian(p, *q0, x, xdot)
    for j in range(3):
        h = 1e-6 * max(abs(q0[j]), 1e-3)
        e = np.zeros(3)
        e[j] = h
        fd = np.array(state_rates(p, *(q0 + e), x, xdot, v)[:3]) - np.array(state_rates(p, *(q0 - e), x, xdot, v)[:3])
        np.testing.assert_allclose(jac[:, j], fd / (2 * h), rtol=1e-6, atol=1e-6 * np.abs(jac).max())


def test_production_integrator_matches_an_independent_explicit_integration():
    """Production integrator (LSODA, analytic Jacobian) against DOP853 at tight tolerance, 2.25 V, one cycle."""
    p = BoucWenParameters.thesis()
    t = np.linspace(0, 0.4, 801)
    prod = simulate(p, t, sine, 2.25, xdot=sine_rate)
    ref = simulate(p, t, sine, 2.25, xdot=sine_rate, method="DOP853", rtol=1e-11, max_step=1e-4)
    scale = np.abs(ref.F_N).max()
    assert np.abs(prod.F_N - ref.F_N).max() < 1e-4 * scale


def test_simulate_accepts_sampled_histories_and_rejects_bad_ones():
    p = BoucWenParameters.thesis()
    t = np.linspace(0, 0.4, 2001)
    from_samples = simulate(p, t, sine(t), np.full(t.size, 0.75))
    from_functions = simulate(p, t, sine, lambda s: 0.75, xdot=sine_rate)
    assert list(from_samples.columns) == ["t_s", "x_m", "xdot_m_s", "F_N", "y_m", "z_m", "u_V", "v_V"]
    np.testing.assert_allclose(from_samples.F_N, from_functions.F_N, atol=2e-3 * np.abs(from_functions.F_N).max())
    with pytest.raises(InputError, match="increase"):
        simulate(p, t[::-1], sine, 0.0, xdot=sine_rate)
    with pytest.raises(InputError) as err:
        simulate(p, t, sine(t), 3.0)
    assert err.value.field == "v"
    assert set(FIELDS) - {"slew_rate"} == set(p.to_dict())  # no slew limit: the optional field is left out
    assert set(FIELDS) == set(p.replace(slew_rate=300.0).to_dict())


@pytest.fixture(scope="module")
def spencer_loops():
    """The paper's identification test, 2.5 Hz and 1.5 cm, at its four voltages; the third cycle (steady)."""
    p = BoucWenParameters.thesis()
    period = 0.4
    t = np.linspace(0, 3 * period, 3 * 800 + 1)
    loops = {}
    for v in (0.0, 0.75, 1.5, 2.25):
        df = simulate(p, t, sine, v, xdot=sine_rate)
        loops[v] = df[df.t_s >= 2 * period - 1e-12].reset_index(drop=True)
    return loops


def test_published_identification_test_force_levels(spencer_loops):
    """Peak forces of the 2.5 Hz, 1.5 cm test rise with the command, from about 0.5 kN at 0 V to about 1.6 kN at
    2.25 V (half peak-to-peak), the range of the force-time panels of Spencer et al. (1997), which report roughly
    +-0.7 kN ... +-1.5 kN; the bands here are wide because the levels are read from the paper's figures."""
    half_range = {v: 0.5 * np.ptp(df.F_N) for v, df in spencer_loops.items()}
    assert 400 < half_range[0.0] < 800
    assert 1300 < half_range[2.25] < 1800
    levels = [half_range[v] for v in (0.0, 0.75, 1.5, 2.25)]
    assert np.all(np.diff(levels) > 0)
    # alpha, c0 and c1 are linear in u, so equal voltage steps give nearly equal force steps
    steps = np.diff(levels)
    assert steps.max() < 1.1 * steps.min()


def test_published_identification_test_loop_shapes(spencer_loops):
    """Loop features Spencer et al. (1997) describe for the modified model: the accumulator offset, odd
    symmetry, the roll-off of the force at low velocity, hysteresis in the force-velocity loop, and a nearly
    rectangular force-displacement loop when energised."""
    p = BoucWenParameters.thesis()
    offset = -p.k1 * p.x0  # -71.5 N
    for v, df in spencer_loops.items():
        f, x, xd = df.F_N.to_numpy() - offset, df.x_m.to_numpy(), df.xdot_m_s.to_numpy()
        acc = -(OMEGA**2) * x  # acceleration of the sine
        peak = 0.5 * np.ptp(f)
        assert np.mean(f[:-1]) == pytest.approx(0.0, abs=0.02 * peak)
        half = (len(f) - 1) // 2  # half a period later the motion is mirrored, so is the force
        np.testing.assert_allclose(f[half:-1], -f[:half], atol=0.04 * peak)
        if v >= 0.75:  # roll-off: at the stroke ends (zero velocity) the force has already fallen
            assert abs(f[np.argmin(np.abs(xd))]) < 0.25 * peak
        # hysteresis: at +5 cm/s the decelerating branch carries more force than the accelerating one
        near = np.abs(xd - 0.05)
        decelerating = f[np.argmin(np.where(acc < 0, near, np.inf))]
        accelerating = f[np.argmin(np.where(acc > 0, near, np.inf))]
        assert decelerating - accelerating > 0.05 * peak
        if v == 2.25:  # flat top: nearly the peak force across the middle of the stroke
            assert abs(f[np.argmin(np.abs(x))]) > 0.9 * peak


def test_command_filter_follows_its_analytic_step_response():
    """u' = -eta (u - v): a 0 -> 2.25 V step gives u = 2.25 (1 - exp(-eta t)) whatever the piston does."""
    p = BoucWenParameters.thesis()
    t = np.linspace(0, 0.03, 301)
    df = simulate(p, t, sine, lambda s: 2.25, xdot=sine_rate, state0=(0.0, 0.0, 0.0))
    np.testing.assert_allclose(df.u_V, 2.25 * (1 - np.exp(-p.eta * t)), atol=1e-5)
    # the force follows the filtered command: it rises with it over the first few time constants
    assert df.F_N.iloc[-1] > df.F_N.iloc[10]


def test_asymmetric_filter_rises_at_eta_and_falls_at_eta_fall(tmp_path):
    """The extension u' = -eta_fall (u - v) while v < u: 2.25 -> 0 V gives u = 2.25 exp(-eta_fall t), a rise
    still 1 - exp(-eta t); a file without eta_fall is Spencer's model (eta_fall = eta)."""
    p = BoucWenParameters.thesis().replace(eta_fall=600.0)
    t = np.linspace(0, 0.02, 201)
    down = simulate(p, t, sine, lambda s: 0.0, xdot=sine_rate, state0=(0.0, 0.0, 2.25))
    np.testing.assert_allclose(down.u_V, 2.25 * np.exp(-600.0 * t), atol=1e-5)
    up = simulate(p, t, sine, lambda s: 2.25, xdot=sine_rate, state0=(0.0, 0.0, 0.0))
    np.testing.assert_allclose(up.u_V, 2.25 * (1 - np.exp(-p.eta * t)), atol=1e-5)
    assert state_rates(p, 0.0, 0.0, 1.0, 0.0, 0.0, 0.5)[2] == pytest.approx(-600.0 * 0.5)
    assert state_rates(p, 0.0, 0.0, 1.0, 0.0, 0.0, 1.5)[2] == pytest.approx(p.eta * 0.5)
    assert BoucWenParameters.thesis().eta_fall == BoucWenParameters.thesis().eta


def test_slew_limited_filter_ramps_at_its_rate_then_lags_at_eta(tmp_path):
    """The extension u' = clip(-eta (u - v), -r, r): a 0 -> 2.25 V step with r = 150 V/s < eta 2.25 V = 427.5 V/s
    gives the ramp u = r t until eta (2.25 - u) = r, at u* = 2.25 - r/eta and t* = u*/r, then the lag
    u = 2.25 - (r/eta) exp(-eta (t - t*)) (the analytic solution of the clipped linear ODE); a parameter file
    round-trips the limit, and one without it has none (Spencer's model)."""
    r = 150.0
    p = BoucWenParameters.thesis().replace(slew_rate=r)
    t = np.linspace(0, 0.03, 601)
    up = simulate(p, t, sine, lambda s: 2.25, xdot=sine_rate, state0=(0.0, 0.0, 0.0), rtol=1e-9)
    u_star = 2.25 - r / p.eta
    t_star = u_star / r
    exact = np.where(t < t_star, r * t, 2.25 - r / p.eta * np.exp(-p.eta * (t - t_star)))
    np.testing.assert_allclose(up.u_V, exact, atol=1e-4)
    assert state_rates(p, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0)[2] == pytest.approx(-r)  # -eta*2 = -380 V/s, clipped
    assert state_rates(p, 0.0, 0.0, 2.0, 0.0, 0.0, 1.9)[2] == pytest.approx(-p.eta * 0.1)  # within the limit
    assert state_jacobian(p, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0)[2, 2] == 0.0
    assert np.isinf(BoucWenParameters.thesis().slew_rate)
    file = tmp_path / "slew.toml"
    values = {k: v for k, v in p.to_dict().items() if k not in ("v_min", "v_max")}
    file.write_text("[parameters]\n" + "\n".join(f"{k} = {v!r}" for k, v in values.items()) + "\n")
    assert BoucWenParameters.from_toml(file).slew_rate == r
    file.write_text(file.read_text().replace(f"slew_rate = {r!r}", "slew_rate = 0.0"))
    with pytest.raises(InputError) as err:
        BoucWenParameters.from_toml(file)
    assert err.value.field == "parameters.slew_rate" or "slew_rate" in str(err.value)


def _published(p, y, z, u, x, xdot, v):
    """Spencer et al. (1997), eqs. (5)-(10), written out here on their own, for a check of the compiled kernel."""
    alpha, c0, c1 = p.alpha_a + p.alpha_b * u, p.c0a + p.c0b * u, p.c1a + p.c1b * u
    ydot = (alpha * z + c0 * xdot + p.k0 * (x - y)) / (c0 + c1)
    r = xdot - ydot
    zdot = -p.gamma * abs(r) * z * abs(z) ** (p.n - 1) - p.beta * r * abs(z) ** p.n + p.A * r
    return ydot, zdot, -p.eta * (u - v), c1 * ydot + p.k1 * (x - p.x0)


@pytest.mark.parametrize("n", [2.0, 1.5, 3.0])
def test_compiled_kernel_is_the_published_model(n):
    """The one compiled kernel (used by state_rates, the fit's simulator and the machine) against the equations as
    published, at the published exponent n = 2 (the kernel's power-free branch) and at two others."""
    p = BoucWenParameters.thesis().replace(n=n)
    rng = np.random.default_rng(4)
    for _ in range(200):
        y, z, x = rng.normal(0, 5e-3, 3)
        u, v = rng.uniform(0, 2.25, 2)
        xdot = rng.normal(0, 0.3)
        assert state_rates(p, y, z, u, x, xdot, v) == pytest.approx(
            _published(p, y, z, u, x, xdot, v), rel=1e-12, abs=1e-12
        )


def test_the_machine_simulates_the_slew_limited_filter():
    """The machine's dampers run the fitted form: switched on from rest with a slew limit of 20 V/s (eta 2.25 V =
    427.5 V/s would be faster), each damper's filtered command is the ramp u = 20 t [V] (analytic) up to 0.1 s."""
    from mrdesign.machine.config import MachineConfig
    from mrdesign.machine.equilibrium import static_equilibrium
    from mrdesign.machine.model import build_model
    from mrdesign.machine.simulate import simulate

    cfg = MachineConfig.reference()
    damper = BoucWenParameters.thesis().scaled(0.12).replace(slew_rate=20.0)
    model = build_model(cfg, "revolute", damper=damper)
    run = simulate(model, 0.1, voltage=cfg.command.v_max, initial_state=static_equilibrium(model))
    u = run.states[:, model.layout.damper("u")]  # the filtered command of every damper
    assert u.shape[1] == model.layout.n_dampers >= 2
    np.testing.assert_allclose(u, 20.0 * run.t[:, None] * np.ones_like(u), atol=1e-9)
