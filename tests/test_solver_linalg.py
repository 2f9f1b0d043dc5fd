"""The linear algebra of the magnetostatic Newton solver, and the speed-ups built on it.

References are independent of the code under test: SciPy's sparse LU (SuperLU) for the linear systems,
the manufactured solution of tests/test_magnetics_analytic.py for the nonlinear problem, and central
differences of full nonlinear solves for the incremental response.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import skfem

from mrdesign.magnetics import Solver
from mrdesign.magnetics.linalg import CholeskyFactor, NotPositiveDefinite, TangentSolver, UpperMatrix, UpperPattern

from test_magnetics_analytic import QuadraticReluctivity, source_nonlinear, unit_square


@pytest.mark.parametrize("order", [1, 2, 3])
def test_load_vector_matches_a_scikit_fem_linear_form(order):
    # the precomputed source map against scikit-fem's own assembly of ∫ J v r dr dz
    from skfem import LinearForm

    @LinearForm
    def source(v, w):
        return w.j * v * w.x[0]

    solver = Solver(unit_square(2), {"all": QuadraticReluctivity(1.0, 1.0)}, order=order)
    j_points = source_nonlinear(solver.radius, solver.height, 1.0, 1.0)
    j_elements = np.random.default_rng(6).uniform(-1, 1, j_points.shape[0])
    for j, full in ((j_points, j_points), (j_elements, np.broadcast_to(j_elements[:, None], j_points.shape))):
        reference = source.assemble(solver.basis, j=full)
        np.testing.assert_allclose(solver.load_vector(j), reference, rtol=0, atol=1e-14 * np.abs(reference).max())


def _pattern_and_matrix(shift, seed=0):
    """A P1 stiffness-like pattern on a small mesh and an SPD matrix on it: graph Laplacian + shift·I
    with random positive edge weights (symmetric; SPD for shift > 0)."""
    mesh = skfem.MeshTri.init_symmetric().refined(3)
    dofs = mesh.t
    free = np.arange(mesh.p.shape[1])
    pattern = UpperPattern(dofs, free, free.size)
    rng = np.random.default_rng(seed)
    weights = rng.uniform(0.5, 2.0, size=(pattern.pairs.shape[0], dofs.shape[1]))
    diagonal = pattern.pairs[:, 0] == pattern.pairs[:, 1]
    weights[~diagonal] *= -1.0 / 3.0  # off-diagonal couplings, diagonally dominant rows
    values = pattern.assemble(weights)
    values[pattern.diagonal] += shift
    return pattern, values


def test_upper_pattern_rebuilds_the_full_symmetric_matrix():
    pattern, values = _pattern_and_matrix(shift=1.0)
    full = pattern.full(values)
    assert abs(full - full.T).max() == 0.0
    upper = sp.triu(full).tocsr()
    upper.sort_indices()
    np.testing.assert_array_equal(upper.indptr, pattern.indptr)
    np.testing.assert_array_equal(upper.indices, pattern.indices)
    x = np.random.default_rng(2).standard_normal(pattern.n)
    np.testing.assert_allclose(UpperMatrix(pattern, values) @ x, full @ x, rtol=1e-13, atol=1e-13)


def test_cholesky_with_a_kept_analysis_matches_lu_for_new_values():
    pattern, values = _pattern_and_matrix(shift=0.5)
    factor = CholeskyFactor(pattern.indptr, pattern.indices)
    rhs = np.random.default_rng(3).standard_normal(pattern.n)
    for scale in (1.0, 3.0):  # second factorisation: same pattern, new values, analysis reused
        new = values * scale
        new[pattern.diagonal] += scale**2  # not a multiple of the first matrix
        factor.factorize(new)
        reference = spla.spsolve(pattern.full(new).tocsc(), rhs)
        np.testing.assert_allclose(factor.solve(rhs), reference, rtol=1e-10, atol=1e-12)
    assert factor.analyses == 1
    # several right-hand sides as columns
    block = np.column_stack([rhs, 2 * rhs])
    np.testing.assert_allclose(factor.solve(block)[:, 1], 2 * factor.solve(rhs), rtol=1e-12)


def test_indefinite_tangent_is_refused_by_cholesky_and_solved_by_lu():
    pattern, values = _pattern_and_matrix(shift=0.5)
    values = values.copy()
    values[np.flatnonzero(pattern.diagonal)[5]] = -50.0  # one strongly negative pivot: indefinite
    with pytest.raises(NotPositiveDefinite):
        CholeskyFactor(pattern.indptr, pattern.indices).factorize(values)
    solver = TangentSolver(pattern)
    solver.factorize(values)
    assert solver.lu_fallbacks == 1
    rhs = np.ones(pattern.n)
    np.testing.assert_allclose(solver.solve(rhs), spla.spsolve(pattern.full(values).tocsc(), rhs), rtol=1e-10)


def test_refine_solve_is_verified_whatever_the_preconditioner():
    pattern, values = _pattern_and_matrix(shift=0.5)
    rhs = np.random.default_rng(4).standard_normal(pattern.n)
    solver = TangentSolver(pattern)
    solver.factorize(values)
    close = values * (1 + 1e-3 * np.random.default_rng(5).uniform(-1, 1, values.size))
    far = values.copy()
    far[pattern.diagonal] *= 10.0
    for target in (close, far):
        before = solver.factorizations
        x = solver.refine_solve(UpperMatrix(pattern, target), rhs, rtol=1e-10, max_iterations=4)
        full = pattern.full(target)
        assert np.linalg.norm(full @ x - rhs) <= 1e-9 * np.linalg.norm(rhs)
        refactorised = solver.factorizations - before
        # a 0.1 % perturbation is solved by CG on the old factors; a tenfold diagonal is factorised
        assert refactorised == (0 if target is close else 1)


LEVEL = 4


def _manufactured(order, c=1.0):
    solver = Solver(unit_square(LEVEL), {"all": QuadraticReluctivity(1.0, c)}, dirichlet=("axis", "far"), order=order)
    return solver, source_nonlinear(solver.radius, solver.height, 1.0, c)


@pytest.mark.parametrize("order", [1, 2])
def test_chord_steps_and_plain_newton_agree(order):
    solver, J = _manufactured(order)
    fast = solver.solve(J, rtol=1e-11)
    solver.chord = False
    plain = solver.solve(J, rtol=1e-11)
    assert all(plain.report.newton_steps) and plain.report.factorizations == plain.report.iterations
    assert not all(fast.report.newton_steps)  # chord steps were taken
    assert fast.report.factorizations < plain.report.factorizations
    np.testing.assert_allclose(fast.A, plain.A, rtol=0, atol=1e-9 * np.abs(plain.A).max())


def test_p1_start_of_p2_reaches_the_same_solution_as_a_zero_start():
    solver, J = _manufactured(2, c=5.0)  # ν varies 1…21: a strongly nonlinear problem
    from_p1 = solver.solve(J, rtol=1e-11)
    from_zero = solver.solve(J, rtol=1e-11, start="zero")
    assert from_p1.report.start == "p1" and from_p1.report.start_iterations > 0
    assert from_zero.report.start == "zero"
    np.testing.assert_allclose(from_p1.A, from_zero.A, rtol=0, atol=1e-9 * np.abs(from_zero.A).max())
    p1 = Solver(solver.basis.mesh, {"all": QuadraticReluctivity(1.0, 5.0)}, order=1)
    with pytest.raises(Exception, match="start"):
        p1.solve(J[:, :1].ravel(), start="p3")


@pytest.mark.parametrize("order", [1, 2])
def test_incremental_response_is_the_derivative_of_the_solution(order):
    # dA/ds for the load s·F from the last factorisation (CG-verified) against central differences of
    # two full nonlinear solves at s = 1 ± h
    solver, J = _manufactured(order)
    state = solver.solve(J, rtol=1e-12)
    h = 1e-4
    plus, minus = (solver.solve(J * (1 + e), rtol=1e-12).A for e in (h, -h))
    fd = (plus - minus) / (2 * h)
    solver.solve(J, rtol=1e-12)  # the last factorisation is again that of this state
    dA = solver.incremental_response(state, solver.load_vector(J))
    assert np.linalg.norm(dA - fd) / np.linalg.norm(fd) < 1e-6  # differences: O(h²) ≈ 1e-8
