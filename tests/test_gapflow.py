"""Gap-flow models against closed forms and against each other."""

import warnings

import numpy as np
import pytest

from mrdesign.damper import gapflow as gf

ETA, G, W = 0.112, 0.8e-3, 2 * np.pi * 0.0165  # MRF-132DG plastic viscosity, an RD-1005-like gap


def buckingham_flow(P, tau_y, eta=ETA, g=G, w=W):
    """Closed-form Bingham slit flow for a gradient P (Buckingham 1921; Wereley & Pang 1998, eq. 9):
    Q = w P g³/(12η) (1 − 3δ/(2g) + δ³/(2g³)), δ = 2τy/P."""
    d = 2 * tau_y / (P * g)
    return w * P * g**3 / (12 * eta) * (1 - 1.5 * d + 0.5 * d**3)


@pytest.mark.parametrize("tau_y", [1.0e3, 2.0e4, 6.0e4])
def test_exact_bingham_inverts_the_buckingham_relation(tau_y):
    yield_gradient = 2 * tau_y / G
    P = yield_gradient * np.array([1.0001, 1.01, 1.5, 3.0, 30.0, 3000.0])
    Q = buckingham_flow(P, tau_y)
    assert np.allclose(gf.bingham_gradient(Q, tau_y, ETA, W, G), P, rtol=1e-10)
    # and the root satisfies the plug cubic of DESIGN.md §3.2
    a = 12 * ETA * Q / (W * G**3) + 3 * tau_y / G
    assert np.allclose((P**3 - a * P**2 + 4 * tau_y**3 / G**3) / P**3, 0.0, atol=1e-9)
    assert np.all(gf.plug_fraction(Q, tau_y, ETA, W, G) <= 1.0)


def test_bingham_tends_to_newtonian_and_is_odd():
    Q = np.geomspace(1e-7, 1e-3, 9)
    newtonian = gf.newtonian_gradient(Q, ETA, W, G)
    for tau_y in (1e-2, 1e-5):  # viscous dominated, the yield stress adds between 2τy/g and 3τy/g
        excess = gf.bingham_gradient(Q, tau_y, ETA, W, G) - newtonian
        assert np.all(excess > 2 * tau_y / G * (1 - 1e-6)) and np.all(excess < 3 * tau_y / G * (1 + 1e-6))
    assert np.allclose(gf.bingham_gradient(Q, 0.0, ETA, W, G), newtonian, rtol=1e-14)
    assert np.allclose(gf.bingham_gradient(-Q, 3e4, ETA, W, G), -gf.bingham_gradient(Q, 3e4, ETA, W, G))
    assert gf.bingham_gradient(0.0, 3e4, ETA, W, G) == 0.0


def test_herschel_bulkley_reduces_to_bingham_at_m_1():
    Q = np.geomspace(1e-8, 1e-3, 11)
    for tau_y in (0.0, 5e3, 4e4):
        hb = gf.herschel_bulkley_gradient(Q, tau_y, ETA, 1.0, W, G)
        assert np.allclose(hb, gf.bingham_gradient(Q, tau_y, ETA, W, G), rtol=1e-10)


@pytest.mark.parametrize("m", [0.4, 0.7, 1.3])
def test_herschel_bulkley_power_law_limit(m):
    """τy = 0: slit flow of a power-law fluid, q = 2m/(2m+1) (P/K)^(1/m) h^(2+1/m), h = g/2
    (Bird, Armstrong & Hassager, Dynamics of Polymeric Liquids, vol. 1, 2nd ed., 1987, problem 4B.5)."""
    K, h = 0.3, G / 2
    P = np.array([1e5, 1e6, 1e7])
    q = 2 * m / (2 * m + 1) * (P / K) ** (1 / m) * h ** (2 + 1 / m)
    assert np.allclose(gf.herschel_bulkley_gradient(q * W, 0.0, K, m, W, G), P, rtol=1e-9)


def test_shear_thinning_needs_less_pressure_at_high_flow():
    """Same consistency, m < 1: the apparent viscosity falls with shear rate (γ̇ ~ 1e4 1/s here)."""
    Q = 1e-4
    assert gf.herschel_bulkley_gradient(Q, 2e4, ETA, 0.8, W, G) < gf.bingham_gradient(Q, 2e4, ETA, W, G)


def test_approximation_within_3_percent_where_valid():
    """Over the working range of MR dampers, ΔP_τ/ΔP_η = 1…100 (yield dominated, viscous not negligible),
    the c-coefficient approximation of Yang et al. 2002 stays within 3 % of the exact plates (L = L_a)."""
    L, Rm = 0.012, W / (2 * np.pi)
    tau_y = 3e4
    ratio = np.geomspace(1.0, 100.0, 60)  # ΔP_τ/ΔP_η = (2τy L/g) / (12ηQL/(wg³))
    Q = 2 * tau_y / G * W * G**3 / (12 * ETA) / ratio
    exact = gf.bingham_gradient(Q, tau_y, ETA, W, G) * L
    approx = gf.bingham_approximate_drop(Q, tau_y, ETA, W, G, L, L, Rm)
    error = approx / exact - 1
    assert np.max(np.abs(error)) < 0.03
    # outside it the approximation degrades: c -> 2.07 against the exact 2 as the flow stops
    Q_slow = Q[-1] * 1e-3
    slow = (
        gf.bingham_approximate_drop(Q_slow, tau_y, ETA, W, G, L, L, Rm)
        / (gf.bingham_gradient(Q_slow, tau_y, ETA, W, G) * L)
        - 1
    )
    assert 0.03 < slow < 0.035


def test_plate_model_against_exact_annulus():
    """Newtonian annular Poiseuille (Bird, Stewart & Lightfoot, §2.4): the plate model's error is
    second order in g/R_m and about (g/R_m)²/60."""
    errors = np.array([gf.plate_model_error(1.0, r) for r in (0.02, 0.04, 0.08)])
    assert np.allclose(errors, np.array([0.02, 0.04, 0.08]) ** 2 / 60, rtol=0.02)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gf.check_plate_approximation(0.0165, 0.0007)
    with pytest.warns(UserWarning, match="not thin"):
        gf.check_plate_approximation(0.005, 0.002)
