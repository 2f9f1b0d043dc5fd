"""The machine's integrators: the additive Runge–Kutta tableau and what its implicit hysteresis buys."""

import numpy as np
import pytest

from machine_support import reference, spin_profile_fast
from mrdesign.machine.equilibrium import static_equilibrium
from mrdesign.machine.integrator import ARK_AE, ARK_AI, ARK_B, ARK_BHAT, ARK_C, EVENT_TIME, predicted_crossing
from mrdesign.machine.model import build_model
from mrdesign.machine.simulate import simulate


def _conditions(b, A, c, order):
    """Residuals of the Runge–Kutta order conditions up to ``order`` (Butcher trees, Hairer-Nørsett-Wanner I §II.2)."""
    r = [b.sum() - 1, b @ c - 1 / 2, b @ c**2 - 1 / 3, b @ A @ c - 1 / 6]
    if order >= 4:
        r += [b @ c**3 - 1 / 4, (b * c) @ A @ c - 1 / 8, b @ A @ c**2 - 1 / 12, b @ A @ A @ c - 1 / 24]
    if order >= 5:
        r += [
            b @ c**4 - 1 / 5,
            (b * c**2) @ A @ c - 1 / 10,
            b @ (A @ c) ** 2 - 1 / 20,
            (b * c) @ A @ c**2 - 1 / 15,
            b @ A @ c**3 - 1 / 20,
            (b * c) @ A @ A @ c - 1 / 30,
            b @ A @ (c * (A @ c)) - 1 / 40,
            b @ A @ A @ c**2 - 1 / 60,
            b @ A @ A @ A @ c - 1 / 120,
        ]
    return np.abs(r)


@pytest.mark.parametrize("A", [ARK_AE, ARK_AI], ids=["explicit", "implicit"])
def test_ark_tableau_has_its_published_orders(A):
    """Kennedy & Carpenter (2003) ARK5(4)8L[2]SA: both tableaux of order 5 with b, 4 with the embedded b̂; rows sum to c;
    the ESDIRK is stiffly accurate (last row = b) with the diagonal 41/200."""
    assert np.max(np.abs(A.sum(axis=1) - ARK_C)) < 1e-14
    assert np.max(_conditions(ARK_B, A, ARK_C, 5)) < 1e-13
    assert np.max(_conditions(ARK_BHAT, A, ARK_C, 4)) < 1e-13
    assert np.max(_conditions(ARK_BHAT, A, ARK_C, 5)) > 1e-5  # b̂ is a genuine lower-order estimate
    if A is ARK_AI:
        assert np.array_equal(A[-1], ARK_B) and np.all(np.diag(A)[1:] == 41 / 200)


def test_implicit_hysteresis_takes_fewer_steps_at_the_same_solution():
    """A spin-up to 600 rpm with the Bouc–Wen dampers: the additive pair and the explicit Dormand–Prince pair give the
    same tub motion (both against each other at rtol 1e-10), and at the same tolerance the explicit pair, limited by
    the stiff z equation, needs far more steps."""
    cfg = spin_profile_fast(reference(), rpm_top=600.0, t_top=4.0, t_end=6.0)
    model = build_model(cfg, "revolute")
    y0 = static_equilibrium(model)
    tight = simulate(model, 6.0, initial_state=y0, rtol=1e-10, method="dopri5")
    ark_tight = simulate(model, 6.0, initial_state=y0, rtol=1e-10)
    assert np.max(np.abs(ark_tight.states[:, 13:16] - tight.states[:, 13:16])) < 1e-9
    ark = simulate(model, 6.0, initial_state=y0, rtol=1e-7)
    dopri = simulate(model, 6.0, initial_state=y0, rtol=1e-7, method="dopri5")
    assert np.max(np.abs(ark.states[:, 13:16] - tight.states[:, 13:16])) < 3e-8
    assert ark.steps < 0.6 * dopri.steps


@pytest.mark.parametrize("phase", [0.3, 1.1, 2.0, 2.9])
def test_kink_prediction_finds_the_next_zero_of_a_sine(phase):
    """The cubic Hermite extrapolant from a step's two ends puts the next zero of sin(ωt) where it is (analytic
    zero at t = (π − phase)/ω ahead) to far below EVENT_TIME, at the step sizes of the 1000 rpm spin (ωh ≈ 0.06)."""
    omega, h = 2 * np.pi * 16.7, 6e-4  # 1000 rpm forcing, the ARK step there
    t_zero = (np.pi - phase) / omega  # first zero of sin(phase + ω t) for t > 0
    t0 = t_zero - 0.7 * h  # the step now starting has the zero 0.7 h ahead
    g = lambda t: np.sin(phase + omega * t)  # noqa: E731
    s = lambda t: omega * np.cos(phase + omega * t)  # noqa: E731
    tau = predicted_crossing(g(t0 - h), s(t0 - h), g(t0), s(t0), h, h)
    assert abs(tau - 0.7 * h) < 0.05 * EVENT_TIME
    # no zero within the coming step: no prediction
    t0 = t_zero - 1.5 * h
    assert predicted_crossing(g(t0 - h), s(t0 - h), g(t0), s(t0), h, h) == -1.0
