"""Magnetostatics of the shipped piston: consistency identities, Newton convergence, saturation, refinement."""

import numpy as np
import pytest

from mrdesign.errors import InputError
from mrdesign.materials import LinearMaterial
from mrdesign.magnetics import Solver
from mrdesign.magnetics.piston import PistonModel
from mrdesign.magnetics.mesh import mesh_geometry


def _linear_solver(geometry, mu_iron=1000.0, mu_fluid=5.0):
    mesh = mesh_geometry(geometry).mesh
    iron, fluid, air = LinearMaterial(mu_iron), LinearMaterial(mu_fluid), LinearMaterial(1.0)
    materials = {
        "core": iron,
        "coil_1": air,
        "flange": air,
        "fluid_gap": fluid,
        "fluid_chamber": fluid,
        "housing": iron,
        "rod": iron,
        "air": air,
    }
    solver = Solver(mesh, materials, order=1)
    coil = np.zeros(mesh.t.shape[1])
    coil[mesh.subdomains["coil_1"]] = geometry.turns / geometry.coil_area  # J per ampere [A/m^2]
    return solver, coil


def _flux_from_b(solution, radii, z):
    """Axial flux 2*pi*int B_z r dr over r in radii at height z, by Gauss-Legendre from point values of B."""
    x, w = np.polynomial.legendre.leggauss(200)
    r0, r1 = radii
    r = 0.5 * (r1 - r0) * x + 0.5 * (r1 + r0)
    h = 1e-7  # B_z = (1/r) d(rA)/dr from central differences of the probed potential
    a_plus = solution.potential_at(np.vstack([r + h, np.full_like(r, z)])) * (r + h)
    a_minus = solution.potential_at(np.vstack([r - h, np.full_like(r, z)])) * (r - h)
    bz = (a_plus - a_minus) / (2 * h) / r
    return 2 * np.pi * 0.5 * (r1 - r0) * np.sum(w * bz * r)


def test_linear_energy_equals_half_flux_linkage_times_current(default_geometry):
    solver, coil = _linear_solver(default_geometry)
    for current in (0.5, 2.0):
        sol = solver.solve(coil * current)
        flux_linkage = 2 * np.pi * (solver.load_vector(coil) @ sol.A)  # lambda = 2 pi (N/A_c) int A r
        assert solver.energy(sol.A) == pytest.approx(0.5 * flux_linkage * current, rel=1e-8)
    w1, w2 = (solver.energy(solver.solve(coil * i).A) for i in (1.0, 3.0))
    assert w2 / w1 == pytest.approx(9.0, rel=1e-8)  # linear: W proportional to I^2


def test_linear_flux_continuity_core_gap_housing(default_geometry):
    g = default_geometry
    solver, coil = _linear_solver(g)
    sol = solver.solve(coil)
    z = g.z_levels()
    zc, rm = 0.5 * (z[2] + z[3]), g.mid_gap_radius
    A = lambda r, zz: float(sol.potential_at(np.array([[r], [zz]]))[0])  # noqa: E731
    core = 2 * np.pi * g.core_radius * A(g.core_radius, zc)
    # the same flux by integrating B_z over the core neck: the potential-based flux is not a shortcut
    assert _flux_from_b(sol, (0.0, g.core_radius), zc) == pytest.approx(core, rel=2e-3)
    # everything that rises in the core crosses the gap cylinder r = r_m above the coil mid-plane
    gap = 2 * np.pi * rm * (A(rm, zc) - A(rm, z[5] + g.housing_extension))
    housing = (
        2
        * np.pi
        * (
            g.housing_outer_radius * A(g.housing_outer_radius, zc)
            - g.housing_inner_radius * A(g.housing_inner_radius, zc)
        )
    )
    assert abs(gap - core) / core < 0.01
    # and returns through the cylinder wall; the rest (~1 %) leaks axially through the coil and the
    # fluid beside it, a parallel path of 10 mm at mu_r 5 against 2 x 1 mm gaps
    assert 0 < (core + housing) / core < 0.015


def test_newton_converges_quadratically(default_model):
    """Order log r_k / log r_(k-1) over the asymptotic range. The monotone B-H splines are C¹, not C²,
    so elements whose |B| crosses a knot (many, with the steel at 2 T) keep it slightly below 2:
    measured 1.67–1.75 on the shipped 0.7 mm-gap design at 1 A, 2.0–2.8 on the 1 mm one."""
    default_model.solver.chord = False  # plain Newton: a factorisation at every step
    try:
        res = default_model.solve(1.0)
    finally:
        default_model.solver.chord = True
    r = np.array(res.newton.residuals)
    assert r[-1] < 1e-8 and res.newton.iterations <= 12
    tail = [k for k in range(1, len(r)) if r[k - 1] < 1e-2]
    assert tail, "no iterations in the asymptotic range"
    orders = [np.log(r[k]) / np.log(r[k - 1]) for k in tail]
    assert min(orders) > 1.6, f"residual history {r}"
    assert all(a == 1.0 for a, rr in zip(res.newton.step_lengths, r) if rr < 1e-2)


def test_flux_density_rises_monotonically_and_saturates(default_model):
    currents = np.arange(0.0, 3.01, 0.5)
    results = default_model.sweep(currents)
    b = np.array([abs(r.poles[0].flux_Br_T) for r in results])
    assert b[0] == 0.0 and np.all(np.diff(b) > 0)
    assert np.all(np.diff(np.diff(b)) < 0)  # each half-ampere adds less
    l_inc = np.array([r.inductance_incremental_H for r in results])
    assert np.all(np.diff(l_inc) < 0)
    assert l_inc[-1] < 0.4 * l_inc[0]
    assert not results[1].saturated and results[-1].saturated
    assert results[-1].steel_B_max_T > 1.6


def test_warm_started_sweep_equals_cold_solves(default_model):
    warm = default_model.sweep([0.5, 1.0, 1.5])
    cold = default_model.solve(1.5)
    assert warm[-1].poles[0].flux_Br_T == pytest.approx(cold.poles[0].flux_Br_T, rel=1e-6)
    assert warm[-1].newton.iterations < cold.newton.iterations


def test_energy_and_inductance_are_consistent_at_saturation(default_model):
    i, di = 1.5, 0.01
    lo, mid, hi = (default_model.solve(x) for x in (i - di, i, i + di))
    # dW/d(lambda) = I: the stored energy is consistent with the flux linkage in the nonlinear regime
    assert (hi.energy_J - lo.energy_J) / (hi.flux_linkage_Wb - lo.flux_linkage_Wb) == pytest.approx(i, rel=1e-4)
    # incremental inductance from the Newton tangent equals d(lambda)/dI by finite differences
    fd = (hi.flux_linkage_Wb - lo.flux_linkage_Wb) / (2 * di)
    assert mid.inductance_incremental_H == pytest.approx(fd, rel=1e-4)
    assert mid.inductance_secant_H == pytest.approx(mid.flux_linkage_Wb / i)
    assert mid.inductance_incremental_H < mid.inductance_secant_H


def test_symmetric_piston_has_equal_poles(default_geometry):
    symmetric = default_geometry.replace(materials={**default_geometry.materials, "rod": "MRF-132DG"})
    res = PistonModel(symmetric).solve(1.0)
    b1, b2 = (p.flux_Br_T for p in res.poles)
    assert b1 < 0 < b2  # flux leaves through one pole and returns through the other
    assert abs(b1 + b2) / b2 < 2e-3
    assert res.poles[0].mean_B_T == pytest.approx(res.poles[1].mean_B_T, rel=2e-3)


def test_mesh_refinement_changes_gap_field_by_less_than_half_a_percent(default_geometry):
    def gap_b(order, scale):
        return abs(PistonModel(default_geometry, order=order, mesh_scale=scale).solve(1.0).poles[0].flux_Br_T)

    p1 = [gap_b(1, s) for s in (1.0, 0.7, 0.5)]
    assert abs(p1[2] - p1[1]) / p1[2] < 0.005
    p2 = [gap_b(2, s) for s in (1.0, 0.7)]
    assert abs(p2[1] - p2[0]) / p2[1] < 0.001
    # every P1 mesh (gmsh meshes are not nested, so the change need not shrink monotonically) is within
    # 0.5 % of the finest P2 value
    assert max(abs(b - p2[1]) for b in p1) / p2[1] < 0.005


@pytest.mark.slow
def test_deep_refinement_study(default_geometry):
    values = [
        abs(PistonModel(default_geometry, order=2, mesh_scale=s).solve(1.0).poles[0].flux_Br_T)
        for s in (1.0, 0.5, 0.35)
    ]
    assert abs(values[2] - values[1]) / values[2] < 0.001


def test_bad_current_is_rejected(default_model):
    for bad in (float("nan"), float("inf"), 25.0, "one"):
        with pytest.raises(InputError, match="current"):
            default_model.solve(bad)


class _BrokenMaterial:
    """A material that fails above 0.1 T, to check that the solver never reports such a state as solved."""

    def nu(self, b2):
        return np.where(b2 < 0.01, 1 / (4e-7 * np.pi), np.nan)

    def dnu_db2(self, b2):
        return np.zeros_like(b2)

    def energy_density(self, b2):
        return 0.5 * b2 / (4e-7 * np.pi)


def test_solver_reports_failure_with_its_residual_history(default_geometry):
    from mrdesign.errors import NewtonDivergenceError

    solver, coil = _linear_solver(default_geometry)
    broken = Solver(
        solver.basis.mesh,
        {
            **{
                k: LinearMaterial(1.0)
                for k in solver.basis.mesh.subdomains
                if k not in ("pole_gap_1", "pole_gap_2", "core")
            },
            "core": _BrokenMaterial(),
        },
        order=1,
    )
    with pytest.raises(NewtonDivergenceError, match="relative residual history") as err:
        broken.solve(coil * 5.0)
    assert len(err.value.history) >= 2 and err.value.history[0] == 1.0
    with pytest.raises(NewtonDivergenceError, match="did not reach"):
        solver.solve(coil, max_iter=0, rtol=1e-30)


@pytest.mark.parametrize("order", [1, 2])
def test_tangent_is_the_derivative_of_the_residual(default_geometry, order):
    # Jacobian check in the saturated state: central differences of R along a random direction
    model = PistonModel(default_geometry, order=order)
    solver = model.solver
    state = model.solve(2.0).solution
    load = solver.load_vector(state.current_density)
    rng = np.random.default_rng(1)
    direction = np.zeros(solver.n_dofs)
    direction[solver.free_dofs] = rng.standard_normal(solver.free_dofs.size) * np.abs(state.A).max() * 1e-2
    # 1e-5: on the mesh graded towards the pole edges, the random direction moves B in the smallest elements
    # across breakpoints of the B-H interpolation at 1e-4 (relative error 3.2e-6 at P1; 4.9e-9 at 1e-5)
    eps = 1e-5
    fd = (solver.residual(state.A + eps * direction, load) - solver.residual(state.A - eps * direction, load)) / (
        2 * eps
    )
    exact = solver.tangent(state.A) @ direction[solver.free_dofs]
    assert np.linalg.norm(fd[solver.free_dofs] - exact) / np.linalg.norm(exact) < 1e-6


def test_tangent_matches_a_generic_scikit_fem_form(default_geometry):
    # the hand-vectorised assembly against scikit-fem's own BilinearForm of the same weak form
    from skfem import BilinearForm

    model = PistonModel(default_geometry, order=2)
    solver = model.solver
    A = model.solve(1.5).solution.A
    br, bz = solver.flux_density(A)
    nu, dnu = solver.material_fields(br**2 + bz**2, "nu", "dnu_db2")

    @BilinearForm
    def tangent(u, v, w):
        r = w.x[0]
        cu = (-u.grad[1], u.grad[0] + u / r)
        cv = (-v.grad[1], v.grad[0] + v / r)
        bcu, bcv = w.br * cu[0] + w.bz * cu[1], w.br * cv[0] + w.bz * cv[1]
        return (w.nu * (cu[0] * cv[0] + cu[1] * cv[1]) + 2 * w.dnu * bcu * bcv) * r

    K = tangent.assemble(solver.basis, nu=nu, dnu=dnu, br=br, bz=bz)
    free = solver.free_dofs
    diff = solver.tangent(A) - K[free][:, free]
    assert abs(diff).max() < 1e-12 * abs(K).max()


def test_gap_profile_agrees_with_the_flux_defined_pole_field(default_model):
    # pointwise B from basis gradients, averaged over each pole face, against the two-point flux definition
    result = default_model.solve(1.0)
    profile = default_model.gap_profile(result, n=2001)
    for k, pole in enumerate(result.poles, start=1):
        over = profile[profile["pole"] == k]
        assert over["B_r_T"].mean() == pytest.approx(pole.flux_Br_T, rel=5e-3)
    # beyond the poles the field falls: half a gap height away from the pole edges (nearer, the singular edge
    # field, which the mesh graded towards the edges resolves, can exceed 0.9 of it: 0.63 T at 77 um, P1)
    edges = np.array([z for pole in result.poles for z in pole.z_span_m])
    distance = np.abs(profile["z_m"].to_numpy()[:, None] - edges[None, :]).min(axis=1)
    outside = profile[(profile["pole"] == 0) & (distance > 0.5 * default_model.geometry.gap)]
    assert outside["B_abs_T"].max() < 0.9 * min(abs(p.flux_Br_T) for p in result.poles)


@pytest.mark.parametrize(
    "changes",
    [
        {"gap": 0.0005, "gap_elements": 4},
        {"gap": 0.002, "pole_lengths": (0.003, 0.009)},
        {"flange_length": 0.0, "housing_extension": 0.005},
        {"coil_depth": 0.008, "coil_length": 0.016, "turns": 900, "radius": 0.02, "housing_wall": 0.005},
    ],
)
def test_varied_designs_mesh_and_solve(default_geometry, changes):
    geometry = default_geometry.replace(**changes)
    model = PistonModel(geometry)
    lo, hi = model.sweep([0.5, 1.5])
    for res in (lo, hi):
        assert res.newton.residuals[-1] < 1e-8
        assert res.poles[0].flux_Br_T < 0 < res.poles[1].flux_Br_T
        # most of the core flux crosses the poles' gap: a sane magnetic circuit
        assert abs(res.poles[1].flux_Wb) / abs(res.core_flux_Wb) > 0.5
    assert abs(hi.poles[0].flux_Br_T) > abs(lo.poles[0].flux_Br_T)
    assert hi.inductance_incremental_H < lo.inductance_incremental_H


def test_reused_factors_give_the_direct_answer(default_geometry):
    # a sweep reuses one Cholesky analysis over all Newton steps and currents, and solves dA/dI by CG
    # preconditioned with the last Newton factor; a fresh model's cold solve and SuperLU on the tangent
    # must give the same fields
    import scipy.sparse.linalg as spla

    warm_model = PistonModel(default_geometry)
    warm = warm_model.sweep([0.5, 1.0, 1.5])[-1]
    linear = warm_model.solver.linear_solver
    assert warm.newton.start == "given" and linear.factorizations > 3 and linear._cholesky.analyses == 1
    direct = PistonModel(default_geometry).solve(1.5)
    np.testing.assert_allclose(warm.solution.A, direct.solution.A, rtol=0, atol=1e-7 * np.abs(direct.solution.A).max())
    solver = warm_model.solver
    free = solver.free_dofs
    reference = spla.spsolve(solver.tangent(warm.solution.A).tocsc(), warm_model._unit_load[free])
    np.testing.assert_allclose(warm.dA_dI[free], reference, rtol=0, atol=1e-9 * np.abs(reference).max())


def test_outer_boundary_is_far_enough(default_geometry):
    # A = 0 at 5x the device size (the default) against 20x: the truncation must not show in the gap field
    near, far = (PistonModel(default_geometry.replace(far_factor=f)).solve(1.0) for f in (5.0, 20.0))
    assert near.poles[0].flux_Br_T == pytest.approx(far.poles[0].flux_Br_T, rel=2e-4)  # measured 6e-5
    assert near.flux_linkage_Wb == pytest.approx(far.flux_linkage_Wb, rel=2e-4)


def test_flux_linkage_error_estimate_bounds_its_true_error():
    # the flux linkage had no error estimate (and is 0.03-0.16 % low at P2 on the default mesh rule): it gets the
    # pole field's, ERROR_SAFETY_FACTOR x its change one order up on the same mesh. Reference: P3 on a mesh
    # refined 2x. Measured at 0.25 / 1 A: true error -3.0e-3 / -2.4e-3 (against P3 refined 4x: -3.4e-3 /
    # -2.6e-3, the reference itself -4e-4 / -1.7e-4 off), estimates 5.4e-3 / 4.5e-3. On the 1 mm-gap test
    # piston at the default mesh, against P3 at 0.35x (a run, not a test): true error -1.6e-3 / -9.3e-4 /
    # -2.6e-4 at 0.25 / 1 / 2 A, estimates 2.6e-3 / 1.9e-3 / 4.9e-4.
    from pathlib import Path

    from mrdesign.magnetics.geometry import PistonGeometry

    g = PistonGeometry.from_toml(Path(__file__).parent / "data" / "rd1005-1mm-gap.toml")
    coarse = PistonModel(g, order=2, mesh_scale=2.0)
    reference = PistonModel(g, order=3, mesh_scale=1.0)
    for current in (0.25, 1.0):
        result = coarse.solve(current, error_estimate=True)
        exact = reference.solve(current).flux_linkage_Wb
        true = abs(result.flux_linkage_Wb - exact)
        estimate = result.flux_linkage_error_Wb
        assert true <= estimate <= 10 * true, (current, true / exact, estimate / exact)
        summary = result.summary()
        assert summary["inductance_secant_error_estimate_H"] == pytest.approx(estimate / current)
