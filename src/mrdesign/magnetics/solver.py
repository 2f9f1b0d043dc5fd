"""Nonlinear axisymmetric magnetostatics in the A_φ form, on scikit-fem.

The unknown is the azimuthal vector potential A = A_φ(r, z) [Wb/m], with B_r = −∂A/∂z and
B_z = ∂A/∂r + A/r. With C(v) = (−∂z v, ∂r v + v/r) (the curl of v e_φ), the weak form per radian is

    R(A; v) = ∫ ν(|B|²) B·C(v) r dr dz − ∫ J v r dr dz = 0   for all v,  A = 0 on the axis and far away,

and Newton's tangent is ∫ [ν C(u)·C(v) + 2 ν′(|B|²) (B·C(u)) (B·C(v))] r dr dz. Unlike the scalar
r-weighted Laplacian it keeps the A/r term, and a uniform axial field (A = B r / 2) is exactly
representable by first-order elements, so P1 already gives a correct B in saturated steel.

scikit-fem supplies the mesh, the Lagrange basis and the quadrature. The nonlinear operator is assembled
here from the basis curls C(φ_i) at the quadrature points, kept from the start, with one vectorised
pass over all elements per Newton step and a precomputed scatter into the free–free CSR matrix: five
times faster than a generic form assembly for P2, and the operator that Newton calls most.

The solver is pure numerics: arrays and scikit-fem objects in, arrays out; no printing or files.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import skfem
from skfem import Functional, LinearForm

from ..errors import ConvergenceError, InputError
from .linalg import TangentSolver

ELEMENTS = {1: skfem.ElementTriP1, 2: skfem.ElementTriP2, 3: skfem.ElementTriP3}
# Quadrature: 3 points for P1, 6 for P2 and 12 for P3 (used for error estimates), all with positive
# weights (a rule with a negative weight can make the discrete tangent indefinite and stall Newton).
INTORDER = {1: 2, 2: 4, 3: 6}


@LinearForm
def _source(v, w):
    return w.j * v * w.x[0]


@Functional
def _energy(w):
    return w.energy * w.x[0]


class _FreeScatter:
    """Sums element matrices of shape (n_basis, n_basis, elements) into a CSR matrix on the free dofs.

    The sparsity pattern and the slot of every element entry are computed once.
    """

    def __init__(self, element_dofs, free_dofs, n_dofs):
        nb, ne = element_dofs.shape
        index = np.full(n_dofs, -1, dtype=np.int64)
        index[free_dofs] = np.arange(free_dofs.size)
        local = index[element_dofs]
        rows = np.broadcast_to(local[:, None, :], (nb, nb, ne)).ravel()
        cols = np.broadcast_to(local[None, :, :], (nb, nb, ne)).ravel()
        self._keep = (rows >= 0) & (cols >= 0)
        n = free_dofs.size
        keys, self._slot = np.unique(rows[self._keep] * n + cols[self._keep], return_inverse=True)
        self._indices = (keys % n).astype(np.int32)
        self._indptr = np.concatenate([[0], np.cumsum(np.bincount(keys // n, minlength=n))]).astype(np.int32)
        self.shape = (n, n)

    def __call__(self, element_matrices) -> sp.csr_matrix:
        data = np.bincount(self._slot, weights=element_matrices.ravel()[self._keep],
                           minlength=self._indices.size)
        return sp.csr_matrix((data, self._indices, self._indptr), shape=self.shape)


@dataclass
class NewtonReport:
    """What the Newton iteration did.

    Attributes
    ----------
    residuals : list of float
        Relative residual norm ‖R‖/‖F‖ before each step, and after the last one [-].
    step_lengths : list of float
        Line-search step length of each Newton step [-].
    factorizations, cg_iterations : int
        Sparse factorisations, and preconditioned CG iterations that replaced others [-].
    seconds_assembly, seconds_linear_solve, seconds_total : float
        Wall time in assembly, in sparse factorisations/solves, and in all of :meth:`Solver.solve` [s].
    """

    residuals: list = field(default_factory=list)
    step_lengths: list = field(default_factory=list)
    factorizations: int = 0
    cg_iterations: int = 0
    seconds_assembly: float = 0.0
    seconds_linear_solve: float = 0.0
    seconds_total: float = 0.0

    @property
    def iterations(self) -> int:
        """Number of Newton steps taken."""
        return len(self.step_lengths)


@dataclass
class FieldSolution:
    """A converged vector potential and what is needed to evaluate it.

    Attributes
    ----------
    basis : skfem.CellBasis
        The finite-element basis on the (r, z) mesh [m].
    A : ndarray
        Degrees of freedom of A_φ [Wb/m].
    current_density : ndarray
        Azimuthal current density per element [A/m²].
    report : NewtonReport
        Convergence history and timings.
    solver : Solver
        The solver that produced it (for tangents, energies and further solves).
    """

    basis: skfem.CellBasis
    A: np.ndarray
    current_density: np.ndarray
    report: NewtonReport
    solver: "Solver"

    def flux_density(self):
        """(B_r, B_z) at the quadrature points, each of shape (elements, points) [T]."""
        return self.solver.flux_density(self.A)

    def potential_at(self, points):
        """A_φ [Wb/m] at points given as an array of shape (2, n) of (r, z) [m]."""
        return self.basis.probes(np.asarray(points, dtype=float)) @ self.A


class Solver:
    """Nonlinear axisymmetric magnetostatic solver on a fixed mesh.

    Parameters
    ----------
    mesh : skfem.MeshTri
        Triangular mesh of the r–z half plane (r ≥ 0) [m], with named ``subdomains`` and ``boundaries``.
    materials : dict
        Subdomain name → material with ``nu(b2)``, ``dnu_db2(b2)`` and ``energy_density(b2)``. The named
        subdomains must cover every element exactly once.
    dirichlet : sequence of str
        Boundary names where A = 0 (the axis and the far boundary).
    order : int
        Polynomial order of the Lagrange elements, 1 or 2.
    """

    def __init__(self, mesh, materials, dirichlet=("axis", "far"), order=1):
        if order not in ELEMENTS:
            raise InputError(f"must be one of {sorted(ELEMENTS)}, got {order!r}", field="order")
        self.order = order
        self.basis = skfem.Basis(mesh, ELEMENTS[order](), intorder=INTORDER[order])
        n_el = mesh.t.shape[1]
        self.materials = list(materials.values())
        self.material_index = np.full(n_el, -1)
        for k, name in enumerate(materials):
            if name not in mesh.subdomains:
                raise InputError(f"no subdomain {name!r} in the mesh (has {sorted(mesh.subdomains)})",
                                 field="materials")
            elems = mesh.subdomains[name]
            if np.any(self.material_index[elems] >= 0):
                raise InputError(f"subdomain {name!r} overlaps another material region", field="materials")
            self.material_index[elems] = k
        if np.any(self.material_index < 0):
            raise InputError(f"{np.sum(self.material_index < 0)} elements have no material", field="materials")
        self._groups = [np.flatnonzero(self.material_index == k) for k in range(len(self.materials))]
        missing = [name for name in dirichlet if name not in mesh.boundaries]
        if missing:
            raise InputError(f"no boundary {missing} in the mesh", field="dirichlet")
        self.dirichlet_dofs = self.basis.get_dofs(list(dirichlet)).all()
        self.free_dofs = self.basis.complement_dofs(self.dirichlet_dofs)
        # r and z at the quadrature points, shape (elements, points) [m]
        self.radius, self.height = np.asarray(self.basis.global_coordinates())
        # C(phi_i) = (-d phi_i/dz, d phi_i/dr + phi_i/r) at the quadrature points: (basis, 2, elements, points)
        self._curl = np.array([[-phi.grad[1], phi.grad[0] + np.asarray(phi) / self.radius]
                               for phi, *_ in self.basis.basis])
        self.weight = self.basis.dx * self.radius  # r dr dz of each quadrature point [m^3]
        self._dofs = self.basis.element_dofs
        self._scatter = _FreeScatter(self._dofs, self.free_dofs, self.n_dofs)
        self.linear_solver = TangentSolver()

    @property
    def n_dofs(self) -> int:
        """Number of degrees of freedom, boundary ones included."""
        return self.basis.N

    # --- fields and material evaluation ----------------------------------------------------------------
    def flux_density(self, A):
        """(B_r, B_z) [T] at quadrature points, arrays of shape (elements, points)."""
        br, bz = np.einsum("ie,icen->cen", np.asarray(A)[self._dofs], self._curl)
        return br, bz

    def material_fields(self, b2, *methods):
        """Evaluate material methods (e.g. ``"nu"``) on b² [T²] at the quadrature points, region by region."""
        out = [np.empty_like(b2) for _ in methods]
        for mat, elems in zip(self.materials, self._groups):
            for arr, method in zip(out, methods):
                arr[elems] = getattr(mat, method)(b2[elems])
        return out

    def load_vector(self, current_density):
        """Source vector ∫ J v r [A] for a current density [A/m²] per element, shape (elements,), or at
        the quadrature points, shape (elements, points)."""
        j = np.asarray(current_density, dtype=float)
        if j.ndim == 1:
            j = j[:, None]
        return _source.assemble(self.basis, j=np.broadcast_to(j, self.radius.shape))

    def _b_dot_curl(self, A):
        """B·C(φ_i) at the quadrature points, (basis, elements, points), and b² [T²]."""
        br, bz = self.flux_density(A)
        return br * self._curl[:, 0] + bz * self._curl[:, 1], br**2 + bz**2

    def residual(self, A, load):
        """Residual R(A) = ∫ ν B·C(φ_i) r − load of the weak form, per radian, on all dofs."""
        b_curl, b2 = self._b_dot_curl(A)
        (nu,) = self.material_fields(b2, "nu")
        local = np.sum(nu * self.weight * b_curl, axis=-1)
        return np.bincount(self._dofs.ravel(), weights=local.ravel(), minlength=self.n_dofs) - load

    def tangent(self, A) -> sp.csr_matrix:
        """Newton tangent at A on the free dofs (symmetric positive definite for monotone curves)."""
        b_curl, b2 = self._b_dot_curl(A)
        nu, dnu = self.material_fields(b2, "nu", "dnu_db2")
        a, d = nu * self.weight, 2.0 * dnu * self.weight
        c = self._curl
        nb = c.shape[0]
        local = np.empty((nb, nb, c.shape[2]))
        for i in range(nb):
            for j in range(i, nb):
                local[i, j] = np.sum(a * (c[i, 0] * c[j, 0] + c[i, 1] * c[j, 1]) + d * b_curl[i] * b_curl[j],
                                     axis=-1)
                local[j, i] = local[i, j]
        return self._scatter(local)

    def energy(self, A):
        """Stored magnetic energy 2π ∫ w(|B|) r dr dz [J]."""
        br, bz = self.flux_density(A)
        (w,) = self.material_fields(br**2 + bz**2, "energy_density")
        return 2 * np.pi * _energy.assemble(self.basis, energy=w)

    # --- Newton ------------------------------------------------------------------------------------------
    def solve(self, current_density, A0=None, rtol=1e-8, max_iter=40) -> FieldSolution:
        """Solve for A given the per-element azimuthal current density.

        Parameters
        ----------
        current_density : ndarray
            J_φ [A/m²] per element, shape (elements,), or at the quadrature points ``solver.radius``
            refers to, shape (elements, points).
        A0 : ndarray, optional
            Initial guess (warm start), e.g. the solution at a neighbouring current [Wb/m].
        rtol : float
            Converged when ‖R‖ ≤ rtol ‖F‖ on the free degrees of freedom [-].
        max_iter : int
            Newton steps allowed.

        Raises
        ------
        ConvergenceError
            With the residual history, if ``max_iter`` steps do not reach ``rtol``.
        """
        start = time.perf_counter()
        report = NewtonReport()
        free = self.free_dofs
        J = np.asarray(current_density, dtype=float)
        if J.shape not in (self.radius.shape, self.radius.shape[:1]) or not np.all(np.isfinite(J)):
            raise InputError(f"must be finite, of shape {self.radius.shape[:1]} or {self.radius.shape}",
                             field="current_density")
        load = self.load_vector(J)
        scale = np.linalg.norm(load[free])
        A = np.zeros(self.n_dofs) if A0 is None else np.array(A0, dtype=float)
        A[self.dirichlet_dofs] = 0.0
        if scale == 0.0:
            report.residuals.append(0.0)
            report.seconds_total = time.perf_counter() - start
            return FieldSolution(self.basis, np.zeros(self.n_dofs), J, report, self)

        t = time.perf_counter()
        R = self.residual(A, load)
        report.seconds_assembly += time.perf_counter() - t
        res = np.linalg.norm(R[free]) / scale
        report.residuals.append(res)
        while not res <= rtol:  # also catches a NaN residual
            if not np.isfinite(res):
                raise ConvergenceError("the residual is not finite (a material returned NaN or inf?)",
                                       report.residuals)
            if report.iterations >= max_iter:
                raise ConvergenceError(f"Newton did not reach rtol={rtol:g} in {max_iter} steps",
                                       report.residuals)
            t = time.perf_counter()
            K = self.tangent(A)
            report.seconds_assembly += time.perf_counter() - t
            t = time.perf_counter()
            counts = self.linear_solver.factorizations, self.linear_solver.cg_iterations
            step = np.zeros_like(A)
            step[free] = self.linear_solver.solve(K, -R[free])
            report.factorizations += self.linear_solver.factorizations - counts[0]
            report.cg_iterations += self.linear_solver.cg_iterations - counts[1]
            report.seconds_linear_solve += time.perf_counter() - t
            # Backtracking line search on the residual norm (Armijo form).
            t = time.perf_counter()
            alpha = 1.0
            while True:
                R_try = self.residual(A + alpha * step, load)
                res_try = np.linalg.norm(R_try[free]) / scale
                if res_try <= (1 - 1e-4 * alpha) * res or alpha < 1e-3:
                    break
                alpha *= 0.5
            report.seconds_assembly += time.perf_counter() - t
            if not res_try < res:
                report.residuals.append(res_try)
                raise ConvergenceError("line search found no decrease of the residual (stagnation)",
                                       report.residuals)
            A, R, res = A + alpha * step, R_try, res_try
            report.step_lengths.append(alpha)
            report.residuals.append(res)
        report.seconds_total = time.perf_counter() - start
        return FieldSolution(self.basis, A, J, report, self)

    def incremental_response(self, solution: FieldSolution, dload):
        """dA for a load increment ``dload`` at the converged state: the linearised problem K dA = dF."""
        free = self.free_dofs
        dA = np.zeros(self.n_dofs)
        dA[free] = self.linear_solver.solve(self.tangent(solution.A), dload[free])
        return dA
