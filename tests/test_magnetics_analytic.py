"""Verification of the axisymmetric A_φ solver against exact and independent reference solutions.

1. Manufactured solutions on the unit square (linear and nonlinear reluctivity): observed convergence
   rates of the r-weighted L2 error of A and of the energy-norm error of B under uniform refinement,
   and quadratic convergence of Newton's method.
2. A thick rectangular coil in air: on-axis B_z against the closed form, and off-axis (B_r, B_z)
   against a sum of circular current loops (complete elliptic integrals).
3. A linear iron-cored coil: discrete energy identity W = ½ λ I and W ∝ I².
"""

from __future__ import annotations

import numpy as np
import pytest
import skfem
from scipy.special import ellipe, ellipk

from mrdesign.magnetics import Solver
from mrdesign.materials import MU0, LinearMaterial

PI = np.pi


# ------------------------------------------------------------------------------------------------------
# 1. Manufactured solutions
# ------------------------------------------------------------------------------------------------------
# A(r, z) = p(r) sin(πz) with p = r (1 − r²): zero on the whole boundary of [0, 1]², odd in r (so it
# is the trace of a smooth 3-D field), and
#   B_r = −∂A/∂z = −π p cos(πz),   B_z = ∂A/∂r + A/r = q sin(πz),  q = p′ + p/r = 2 − 4 r².
# For constant ν = 1, J = −(∂²A/∂r² + (1/r)∂A/∂r − A/r² + ∂²A/∂z²); with p″ = −6r:
#   p″ + p′/r − p/r² = −6r + (1/r − 3r) − (1/r − r) = −8r,  so  J = (8r + π² p) sin(πz)   (hand derivation).


class UnitReluctivity:
    """ν = 1 (dimensionless test units)."""

    def nu(self, b2):
        return np.ones_like(np.asarray(b2, dtype=float))

    def dnu_db2(self, b2):
        return np.zeros_like(np.asarray(b2, dtype=float))

    def energy_density(self, b2):
        return 0.5 * np.asarray(b2, dtype=float)


class QuadraticReluctivity:
    """ν(b²) = ν0 (1 + c b²): H = ν0 (B + c |B|² B), strictly monotone; w = ∫ H dB = ν0 (b²/2 + c b⁴/4)."""

    def __init__(self, nu0, c):
        self.nu0, self.c = nu0, c

    def nu(self, b2):
        return self.nu0 * (1.0 + self.c * np.asarray(b2, dtype=float))

    def dnu_db2(self, b2):
        return np.full_like(np.asarray(b2, dtype=float), self.nu0 * self.c)

    def energy_density(self, b2):
        b2 = np.asarray(b2, dtype=float)
        return self.nu0 * (0.5 * b2 + 0.25 * self.c * b2**2)


def exact_field(r, z):
    """Manufactured A and its B = curl(A e_φ) (derivatives by hand, see the header comment)."""
    p, q = r * (1 - r**2), 2 - 4 * r**2
    return p * np.sin(PI * z), -PI * p * np.cos(PI * z), q * np.sin(PI * z)


def source_linear(r, z):
    """J for ν = 1 (hand derivation above)."""
    return (8 * r + PI**2 * r * (1 - r**2)) * np.sin(PI * z)


def source_nonlinear(r, z, nu0, c):
    """J = (curl H)_φ = ∂(ν B_r)/∂z − ∂(ν B_z)/∂r for ν = ν0 (1 + c b²), expanded by the product rule:
    J = ν (∂B_r/∂z − ∂B_z/∂r) + ν0 c (B_r ∂b²/∂z − B_z ∂b²/∂r), with ∂B_r/∂z − ∂B_z/∂r = (π² p + 8r) sin(πz),
    ∂b²/∂z = 2π sin cos (q² − π² p²),  ∂b²/∂r = 2π² p p′ cos² + 2 q q′ sin²,  p′ = 1 − 3r², q′ = −8r.
    (Checked against central differences in test_nonlinear_source_matches_finite_differences.)"""
    s, co = np.sin(PI * z), np.cos(PI * z)
    p, dp = r * (1 - r**2), 1 - 3 * r**2
    q, dq = 2 - 4 * r**2, -8 * r
    br, bz = -PI * p * co, q * s
    b2 = br**2 + bz**2
    db2_dz = 2 * PI * s * co * (q**2 - PI**2 * p**2)
    db2_dr = 2 * PI**2 * p * dp * co**2 + 2 * q * dq * s**2
    return nu0 * ((1 + c * b2) * (PI**2 * p + 8 * r) * s + c * (br * db2_dz - bz * db2_dr))


def unit_square(level):
    """init_symmetric (criss-cross) unit square refined `level` times (h ∝ 2^-level); axis r = 0, far = rest."""
    mesh = skfem.MeshTri.init_symmetric().refined(level)
    return mesh.with_subdomains({"all": lambda x: x[0] > -1.0}).with_boundaries(
        {"axis": lambda x: np.isclose(x[0], 0.0), "far": lambda x: ~np.isclose(x[0], 0.0)}
    )


def manufactured_errors(sol, order):
    """(‖A − A_h‖, ‖B − B_h‖) with the r weight, ∫ (·)² r dr dz, on a quadrature well above the solver's."""
    basis = skfem.Basis(sol.basis.mesh, type(sol.basis.elem)(), intorder=2 * order + 4)
    a = basis.interpolate(sol.A)  # a DiscreteField: the array is A_h, a.grad its gradient
    r, z = np.asarray(basis.global_coordinates())
    A, br, bz = exact_field(r, z)
    a_h = np.asarray(a)
    br_h, bz_h = -a.grad[1], a.grad[0] + a_h / r
    w = r * basis.dx
    l2 = np.sqrt(np.sum((A - a_h) ** 2 * w))
    energy = np.sqrt(np.sum(((br - br_h) ** 2 + (bz - bz_h) ** 2) * w))
    return l2, energy


def refinement_study(material, source, order, levels, chord=True):
    errors, solutions = [], []
    for level in levels:
        solver = Solver(unit_square(level), {"all": material}, dirichlet=("axis", "far"), order=order)
        solver.chord = chord  # False: plain Newton, a factorisation at every step
        sol = solver.solve(source(solver.radius, solver.height), rtol=1e-12)
        errors.append(manufactured_errors(sol, order))
        solutions.append(sol)
    errors = np.array(errors)
    rates = np.log2(errors[:-1] / errors[1:])  # h halves at each level
    return errors, rates, solutions


# Theoretical rates for Lagrange P_k: L2 k + 1, energy k (the Cartesian a priori estimates carry over to
# the r-weighted spaces for smooth axisymmetric solutions; B. Mercier, G. Raugel, RAIRO Anal. Numér. 16
# (1982), finite elements in (r, z) for axisymmetric problems).
LEVELS = {1: range(3, 7), 2: range(2, 6)}


@pytest.mark.parametrize("order", [1, 2])
def test_manufactured_linear_rates(order):
    errors, rates, _ = refinement_study(UnitReluctivity(), source_linear, order, LEVELS[order])
    # measured: P1 (levels 3–6) L2 rates 1.98 1.99 2.00, energy 0.99 1.00 1.00;
    #           P2 (levels 2–5) L2 rates 2.97 2.99 2.99, energy 1.98 1.99 2.00
    assert np.all(np.diff(errors, axis=0) < 0)
    assert rates[-1, 0] == pytest.approx(order + 1, abs=0.15)
    assert rates[-1, 1] == pytest.approx(order, abs=0.15)
    # absolute level on the finest mesh, (L2, energy): P1 (3.0e-5, 9.9e-3), P2 (9.3e-7, 2.8e-4)
    assert errors[-1, 1] < {1: 1.2e-2, 2: 3.5e-4}[order]


def test_nonlinear_source_matches_finite_differences():
    nu0, c = 1.0, 1.0
    rng = np.random.default_rng(1)
    r, z = rng.uniform(0.05, 0.95, 20), rng.uniform(0.05, 0.95, 20)
    d = 1e-5

    def h_field(r, z):
        _, br, bz = exact_field(r, z)
        nu = QuadraticReluctivity(nu0, c).nu(br**2 + bz**2)
        return nu * br, nu * bz

    fd = ((h_field(r, z + d)[0] - h_field(r, z - d)[0]) - (h_field(r + d, z)[1] - h_field(r - d, z)[1])) / (2 * d)
    assert np.max(np.abs(fd - source_nonlinear(r, z, nu0, c))) < 1e-6 * np.max(np.abs(fd))


@pytest.mark.parametrize("order", [1, 2])
def test_manufactured_nonlinear_rates_and_quadratic_newton(order):
    nu0, c = 1.0, 1.0  # |B| reaches 2 on the axis, so ν varies between 1 and 5 over the domain
    errors, rates, solutions = refinement_study(
        QuadraticReluctivity(nu0, c), lambda r, z: source_nonlinear(r, z, nu0, c), order, LEVELS[order], chord=False
    )
    # measured: P1 rates L2 1.97 1.99 2.00, energy 0.99 1.00 1.00; P2 L2 2.95 2.99 2.99, energy 2.00 2.00 2.00
    assert rates[-1, 0] == pytest.approx(order + 1, abs=0.15)
    assert rates[-1, 1] == pytest.approx(order, abs=0.15)

    # Newton on the finest mesh; measured P1 from zero: 1, 2.9, 0.68, 6.9e-2, 1.0e-3, 5.9e-7, 3.5e-13
    # (6 steps, first step length 0.34 from the energy line search); P2 from the P1 start on the same
    # mesh: 0.86, 1.5e-3, 1.3e-6, 1.4e-12, 6.3e-14
    report = solutions[-1].report
    res = np.array(report.residuals)
    assert res[-1] <= 1e-12
    assert report.iterations <= 12
    # asymptotic pairs: r_k already small, r_{k+1} still above the round-off floor (~6e-14 here)
    pairs = [(a, b) for a, b in zip(res[:-1], res[1:]) if a < 1e-2 and b > 2e-13]
    assert len(pairs) >= 2
    for a, b in pairs:
        assert b <= 10.0 * a**2  # measured C = r_{k+1}/r_k² ≈ 0.55–1.0
    a, b = pairs[0]
    assert np.log(b) / np.log(a) >= 1.8  # measured 1.99 (P1), 1.98 (P2)


# ------------------------------------------------------------------------------------------------------
# 2. Thick coil in air
# ------------------------------------------------------------------------------------------------------
A1, A2, LEN, J0 = 0.010, 0.020, 0.020, 1.0e6  # coil inner/outer radius, length [m]; current density [A/m²]


def graded_axis(h, fine_end, far, growth):
    """Nodes 0, h, …, fine_end (uniform), then steps h·g, h·g², … scaled so that the last node is `far`."""
    uniform = np.linspace(0.0, fine_end, int(round(fine_end / h)) + 1)
    steps = [h * growth]
    while fine_end + sum(steps) < far:
        steps.append(steps[-1] * growth)
    tail = fine_end + np.cumsum(steps) * (far - fine_end) / sum(steps)
    return np.concatenate([uniform, tail])


def coil_mesh(h, far, growth=1.15, fine_end=0.030, core=None):
    """Graded tensor-product mesh of [0, far] × [−far, far]: uniform spacing h on [0, 30 mm] ×
    [−30 mm, 30 mm] (so the coil edges r = 10, 20 mm, z = ±10 mm are mesh lines), then geometric growth.
    `core` = (radius, half length) adds an iron core subdomain."""
    r = graded_axis(h, fine_end, far, growth)
    zp = graded_axis(h, fine_end, far, growth)
    z = np.concatenate([-zp[:0:-1], zp])
    mesh = skfem.MeshTri.init_tensor(r, z)

    def in_coil(x):
        return (x[0] > A1) & (x[0] < A2) & (np.abs(x[1]) < LEN / 2)

    def in_core(x):
        return (x[0] < core[0]) & (np.abs(x[1]) < core[1]) if core else np.zeros(x.shape[1], bool)

    regions = {"coil": in_coil, "air": lambda x: ~in_coil(x) & ~in_core(x)}
    if core:
        regions["core"] = in_core
    return mesh.with_subdomains(regions).with_boundaries(
        {"axis": lambda x: np.abs(x[0]) < 1e-12, "far": lambda x: np.abs(x[0]) >= 1e-12}
    )


def coil_solution(h, far, order=2):
    mesh = coil_mesh(h, far)
    solver = Solver(mesh, {"coil": LinearMaterial(1.0), "air": LinearMaterial(1.0)}, order=order)
    J = np.zeros(mesh.t.shape[1])
    J[mesh.subdomains["coil"]] = J0
    return solver.solve(J)


def bz_axis_exact(z):
    """On-axis B_z of a uniform thick solenoid: the on-axis loop field μ0 I a²/(2 (a² + z²)^{3/2})
    integrated over r′ ∈ [a1, a2] and z′ ∈ [−L/2, L/2] (the standard closed form; at z = 0 it is
    D. B. Montgomery, Solenoid Magnet Design (Wiley, 1969), B0 = J a1 F(α, β) with the field factor F).
    Cross-checked against the loop sum in test_coil_reference_formulas_agree."""

    def term(u):
        return u * np.log((A2 + np.hypot(A2, u)) / (A1 + np.hypot(A1, u)))

    return MU0 * J0 / 2 * (term(z + LEN / 2) - term(z - LEN / 2))


def loop_field(a, current, r, z):
    """(B_r, B_z) of a circular loop of radius a at z = 0 carrying `current`, at (r, z), r > 0.
    J. Simpson, J. Lane, C. Immer, R. Youngquist, "Simple analytic expressions for the magnetic field of
    a circular current loop", NASA Kennedy Space Center (2001), the expressions for B_ρ and B_z; cf.
    W. R. Smythe, Static and Dynamic Electricity (the loop field in complete elliptic integrals).
    There k² = 1 − α²/β²; scipy's ellipk/ellipe take the parameter m = k²."""
    rho2 = r**2 + z**2
    alpha2 = a**2 + rho2 - 2 * a * r
    beta2 = a**2 + rho2 + 2 * a * r
    beta = np.sqrt(beta2)
    m = 1.0 - alpha2 / beta2
    K, E = ellipk(m), ellipe(m)
    C = MU0 * current / PI
    bz = C / (2 * alpha2 * beta) * ((a**2 - rho2) * E + alpha2 * K)
    br = C * z / (2 * alpha2 * beta * r) * ((a**2 + rho2) * E - alpha2 * K)
    return br, bz


def coil_field_by_loops(r, z, n=16, panels=8):
    """B of the thick coil at points (r, z) outside it: loops of current J dr′ dz′ summed with composite
    Gauss–Legendre quadrature (panels × panels cells of n × n points) over the cross-section."""
    x, w = np.polynomial.legendre.leggauss(n)
    r, z = np.asarray(r, float).ravel(), np.asarray(z, float).ravel()
    br, bz = np.zeros_like(r), np.zeros_like(r)
    r_edges, z_edges = np.linspace(A1, A2, panels + 1), np.linspace(-LEN / 2, LEN / 2, panels + 1)
    for r0, r1 in zip(r_edges[:-1], r_edges[1:]):
        rq, wr = (r0 + r1) / 2 + (r1 - r0) / 2 * x, (r1 - r0) / 2 * w
        for z0, z1 in zip(z_edges[:-1], z_edges[1:]):
            zq, wz = (z0 + z1) / 2 + (z1 - z0) / 2 * x, (z1 - z0) / 2 * w
            a = rq[:, None, None]
            current = (J0 * wr[:, None] * wz[None, :])[..., None]
            dbr, dbz = loop_field(a, current, r[None, None, :], z[None, None, :] - zq[None, :, None])
            br += dbr.sum(axis=(0, 1))
            bz += dbz.sum(axis=(0, 1))
    return br, bz


def axis_bz_from_potential(sol, z, r0):
    """On-axis B_z from A near the axis. In the current-free bore A(r, z) = r/2·B0(z) − r³/16·B0″(z) + O(r⁵)
    (power series of a solution of curl curl(A e_φ) = 0 regular at r = 0), so f(r) = 2A(r, z)/r =
    B0 − r² B0″/8 + O(r⁴) is the mean B_z over the disk of radius r (flux / area, exact for the FE field).
    Richardson extrapolation of f(r0), f(2 r0) removes the r² term: B0 ≈ (4 f(r0) − f(2 r0)) / 3."""

    def f(r):
        return 2 * sol.potential_at(np.vstack([np.full_like(z, r), z])) / r

    return (4 * f(r0) - f(2 * r0)) / 3


Z_AXIS = np.array([0.0, 0.005, LEN / 2, -LEN / 2, 0.015, 0.020, -0.030, 0.040])  # [m]
# Off-axis targets outside the winding (bore, ends, outside, near a corner) [m]
OFF_AXIS = np.array(
    [[0.005, 0.015], [0.015, 0.015], [0.025, 0.012], [0.008, 0.005], [0.030, 0.030], [0.005, -0.012], [0.022, -0.011]]
).T

_CACHE = {}


def cached_coil(h, far):
    if (h, far) not in _CACHE:
        _CACHE[(h, far)] = coil_solution(h, far)
    return _CACHE[(h, far)]


def test_coil_reference_formulas_agree():
    # The loop sum at r → 0 must reproduce the closed form; the loop quadrature must be converged at the
    # off-axis comparison points.
    bz_loops = coil_field_by_loops(np.full_like(Z_AXIS, 1e-9), Z_AXIS)[1]
    np.testing.assert_allclose(bz_loops, bz_axis_exact(Z_AXIS), rtol=1e-12)
    coarse = np.array(coil_field_by_loops(*OFF_AXIS))
    fine = np.array(coil_field_by_loops(*OFF_AXIS, n=24, panels=12))
    np.testing.assert_allclose(coarse, fine, rtol=1e-10)


def test_coil_mesh_resolves_the_winding():
    mesh = coil_mesh(0.5e-3, 1.0)
    basis = skfem.Basis(mesh, skfem.ElementTriP1(), intorder=2)
    area = np.sum(basis.dx[mesh.subdomains["coil"]])
    assert area == pytest.approx((A2 - A1) * LEN, rel=1e-12)  # coil edges are mesh lines


def test_coil_domain_truncation_is_negligible():
    # Move the far boundary from 1 m (25 × the coil diameter) to 2 m at h = 1 mm. The image effect of
    # A = 0 there falls off like (size/R)³, so the error at R = 1 m is ≈ 1/7 of this change.
    # measured: max change 0.010 % on the axis (at z = 40 mm, where B_z is smallest), 0.006 % in A off axis
    near, far = cached_coil(1e-3, 1.0), cached_coil(1e-3, 2.0)
    bz_near = axis_bz_from_potential(near, Z_AXIS, 1e-3)
    bz_far = axis_bz_from_potential(far, Z_AXIS, 1e-3)
    assert np.max(np.abs(bz_near / bz_far - 1)) < 5e-4
    a_near, a_far = near.potential_at(OFF_AXIS), far.potential_at(OFF_AXIS)  # A off the axis
    assert np.max(np.abs(a_near / a_far - 1)) < 5e-4


def test_coil_on_axis_field_matches_closed_form():
    sol = cached_coil(0.5e-3, 1.0)  # P2, h = 0.5 mm near the coil, far boundary at 1 m
    assert sol.report.residuals[-1] < 1e-9
    bz = axis_bz_from_potential(sol, Z_AXIS, 0.5e-3)  # r0 = h and 2h are mesh lines
    exact = bz_axis_exact(Z_AXIS)  # closed form above; 7.066 mT at z = 0, 5.029 mT at z = ±L/2
    deviation = bz / exact - 1
    # measured: |deviation| ≤ 0.002 % for |z| ≤ 30 mm, 0.027 % at z = 40 mm (B_z = 0.40 mT)
    # (plain 2A/r at r = 0.5 mm, without the extrapolation: ≤ 0.042 %)
    assert np.max(np.abs(deviation)) < 5e-3
    # mesh convergence: h = 1 mm differs by ≤ 0.044 % (at z = 40 mm), ≤ 0.005 % for |z| ≤ 30 mm
    coarse = axis_bz_from_potential(cached_coil(1e-3, 1.0), Z_AXIS, 1e-3)
    assert np.max(np.abs(coarse / bz - 1)) < 1e-3


def test_coil_off_axis_field_matches_loop_sum():
    sol = cached_coil(0.5e-3, 1.0)
    solver = sol.solver
    br_h, bz_h = sol.flux_density()
    # The solver's own B at the quadrature points of the element nearest to each target point,
    # compared with the loop sum evaluated at exactly those quadrature points.
    dist = (solver.radius[..., None] - OFF_AXIS[0]) ** 2 + (solver.height[..., None] - OFF_AXIS[1]) ** 2
    elements = np.unravel_index(np.argmin(dist.reshape(-1, OFF_AXIS.shape[1]), axis=0), solver.radius.shape)[0]
    r, z = solver.radius[elements], solver.height[elements]
    br_ref, bz_ref = coil_field_by_loops(r, z)
    br_ref, bz_ref = br_ref.reshape(r.shape), bz_ref.reshape(r.shape)
    # both components are a sizeable part of |B| at every point (≥ 12.6 %), so per-component relative
    # deviations are meaningful (they are amplified where a component is small)
    b_ref = np.hypot(br_ref, bz_ref)
    assert np.min(np.minimum(np.abs(br_ref), np.abs(bz_ref)) / b_ref) > 0.1
    vector_dev = np.hypot(br_h[elements] - br_ref, bz_h[elements] - bz_ref) / b_ref
    dev_r = br_h[elements] / br_ref - 1
    dev_z = bz_h[elements] / bz_ref - 1
    # measured: |B_h − B|/|B| ≤ 0.12 %; per component ≤ 0.12 % (B_r) and ≤ 0.43 % (B_z, at (22, −11) mm,
    # 2 mm from the coil corner, where B_z is only 19 % of |B|)
    assert np.max(vector_dev) < 5e-3
    assert np.max(np.abs(dev_r)) < 1e-2
    assert np.max(np.abs(dev_z)) < 1e-2


# ------------------------------------------------------------------------------------------------------
# 3. Linear iron-cored coil: energy identity
# ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("order", [1, 2])
def test_linear_iron_core_energy_identity(order):
    mesh = coil_mesh(1e-3, 0.5, core=(0.008, 0.015))  # μr = 1000 core r < 8 mm, |z| < 15 mm
    solver = Solver(
        mesh,
        {"coil": LinearMaterial(1.0), "core": LinearMaterial(1000.0, name="iron"), "air": LinearMaterial(1.0)},
        order=order,
    )
    J = np.zeros(mesh.t.shape[1])
    J[mesh.subdomains["coil"]] = J0
    energies = []
    for scale in (1.0, 2.0):
        sol = solver.solve(scale * J)
        load = solver.load_vector(scale * J)
        energy = solver.energy(sol.A)
        flux_current = 2 * PI * load @ sol.A  # λ I = 2π ∫ J A r dr dz
        # For linear ν, W = ½ Aᵀ K A and K A = F exactly up to the solve residual (≤ 1e-9 relative).
        # measured: W/(½ λ I) − 1 = 0 (P1), −1.3e-13 (P2); W = 0.990 mJ (P1), 1.002 mJ (P2) at J = 1 A/mm²
        assert energy == pytest.approx(0.5 * flux_current, rel=1e-6)
        energies.append(energy)
    assert energies[1] == pytest.approx(4.0 * energies[0], rel=1e-9)  # measured: exactly 4.0

    # the core raises the stored energy well above the air-cored coil's (measured ratio 2.59 P1, 2.62 P2)
    air = Solver(
        mesh, {"coil": LinearMaterial(1.0), "core": LinearMaterial(1.0), "air": LinearMaterial(1.0)}, order=order
    )
    assert energies[0] > 1.2 * air.energy(air.solve(J).A)
