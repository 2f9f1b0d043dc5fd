"""The machine's integrators: the additive Runge–Kutta tableau and what its implicit hysteresis buys."""

import numpy as np
import pytest

from machine_support import reference, spin_profile_fast
from mrdesign.machine.equilibrium import static_equilibrium
from mrdesign.machine.integrator import ARK_AE, ARK_AI, ARK_B, ARK_BHAT, ARK_C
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
