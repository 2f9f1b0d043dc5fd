"""Nonlinear axisymmetric magnetostatics in the A_φ form, on scikit-fem.

The unknown is the azimuthal vector potential A = A_φ(r, z) [Wb/m], with B_r = −∂A/∂z and
B_z = ∂A/∂r + A/r. With C(v) = (−∂z v, ∂r v + v/r) (the curl of v e_φ), the weak form per radian is

    R(A; v) = ∫ ν(|B|²) B·C(v) r dr dz − ∫ J v r dr dz = 0   for all v,  A = 0 on the axis and far away,

and Newton's tangent is ∫ [ν C(u)·C(v) + 2 ν′(|B|²) (B·C(u)) (B·C(v))] r dr dz. Unlike the scalar
r-weighted Laplacian it keeps the A/r term, and a uniform axial field (A = B r / 2) is exactly
representable by first-order elements, so P1 already gives a correct B in saturated steel.

R is the gradient of the energy functional Π(A) = ∫ w(|B|²) r dr dz − ∫ J A r dr dz, which is strictly
convex for monotone B-H curves; the tangent, its Hessian, is symmetric positive definite. Newton's step
is therefore a descent direction of Π, and the line search looks for the minimum of Π along it (a zero
of the directional derivative R·d) instead of backtracking on ‖R‖, whose long tails of halved steps are
what slowed saturating designs from a zero start.

scikit-fem supplies the mesh, the Lagrange basis and the quadrature. The operators are assembled here
from the basis curls C(φ_i) at the quadrature points, kept from the start: B at the quadrature points
is one sparse product with A, the residual one with its transpose, and the tangent's element matrices
one batched matrix product per Newton step, summed into the upper triangle of a pattern fixed once
(`UpperPattern`), on which the Cholesky analysis is reused.

A P2 solve without a starting guess first solves P1 on the same mesh (a quarter of the unknowns, about
four times cheaper per Newton step), which does the damped global phase of Newton; P2 then mostly needs
its fast tail. There, once a step has cut the residual tenfold, chord steps reuse the last factorisation
(a solve and a residual instead of a tangent and a factorisation) for as long as they keep doing so.
Measured in ``benchmarks/fem.py``.

The solver is pure numerics: arrays and scikit-fem objects in, arrays out; no printing or files.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import scipy.sparse as sp
import skfem
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError, NewtonDivergenceError
from ..materials import LinearMaterial
from .linalg import TangentSolver, UpperMatrix, UpperPattern, serial_blas

ELEMENTS = {1: skfem.ElementTriP1, 2: skfem.ElementTriP2, 3: skfem.ElementTriP3}
# Quadrature: 3 points for P1, 6 for P2 and 12 for P3 (used for error estimates), all with positive
# weights (a rule with a negative weight can make the discrete tangent indefinite and stall Newton).
INTORDER = {1: 2, 2: 4, 3: 6}

START_STRATEGIES = ("auto", "zero", "p1")
# Line search: accept a step length α once |R(A + α d)·d| ≤ LINE_SEARCH_TOL |R(A)·d| (a strong-Wolfe
# curvature condition on Π); at most LINE_SEARCH_TRIALS residuals per Newton step; steps up to
# MAX_STEP_LENGTH (the first tangent from a zero field can undershoot as well as overshoot).
LINE_SEARCH_TOL = 0.25
LINE_SEARCH_TRIALS = 10
MAX_STEP_LENGTH = 8.0
# Tolerance of the P1 solve that starts P2: its answer differs from P2's by the P1 discretisation error
# (~1 %), so a tighter one buys nothing. Measured (P2 from P1 on the shipped piston and on the 0.5 mm bridge
# piston, 0.1-2 A): 1e-2 saves 1-2 P1 steps against 1e-4 with the same P2 factorisations and P2 steps equal
# or fewer; the converged pole |B| agree to 2e-12 relative.
P1_START_RTOL = 1e-2
# Chord steps: after a full step that cut the residual by a factor CHORD_CONTRACTION or more, below
# CHORD_BELOW, the next step reuses the last factorisation (one solve and one residual instead of a
# tangent assembly and a factorisation, about a sixth of the cost for P2); the tangent is factorised
# afresh as soon as a step contracts less. Measured on the shipped piston (P2, CPU time): 0.1 saves
# 14 % of a solve at 1 A and 6 % of a sweep against none; 0.25 saves less (long chord tails).
CHORD_CONTRACTION = 0.1
CHORD_BELOW = 1e-2
# CG iterations preconditioned with the last Newton factorisation for dA/dI before K itself is factorised:
# past about four, a fresh factorisation (0.016 s for P2) costs less than the iterations (0.003 s each).
INCREMENTAL_CG_ITERATIONS = 4


class MagneticMaterial(Protocol):
    """What the solver uses of a material (`mrdesign.materials.BHCurve`, `LinearMaterial` or one of the
    caller's): the reluctivity ν(b²) [m/H], its derivative dν/d(b²) [m/(H T²)] and the energy density
    w(b²) [J/m³], each at flux densities squared b² [T²]. A material may also offer ``nu_dnu_db2(b2)``, the
    first two at once (as `BHCurve` does, from one evaluation of its curve), which the tangent then uses."""

    def nu(self, b2: ArrayLike) -> NDArray[np.float64]: ...

    def dnu_db2(self, b2: ArrayLike) -> NDArray[np.float64]: ...

    def energy_density(self, b2: ArrayLike) -> NDArray[np.float64]: ...


@dataclass
class NewtonReport:
    """What the Newton iteration did.

    Attributes
    ----------
    residuals : list of float
        Relative residual norm ‖R‖/‖F‖ before each step, and after the last one [-].
    step_lengths : list of float
        Line-search step length of each Newton step [-].
    newton_steps : list of bool
        For each step, True if it factorised the tangent at the current iterate (a Newton step), False
        for a chord step with the previous factorisation.
    factorizations, cg_iterations : int
        Numeric factorisations of the tangent, and preconditioned CG iterations [-].
    residual_evaluations : int
        Residual assemblies, line-search trials included [-].
    start : str
        Where Newton started: ``"given"`` (``A0``), ``"zero"`` or ``"p1"`` (a P1 solve on the same mesh).
    start_iterations : int
        Newton steps of that P1 solve [-].
    seconds_start : float
        Wall time of the P1 start [s] (part of ``seconds_total``).
    seconds_assembly, seconds_linear_solve, seconds_total : float
        Wall time in assembly (tangents and residuals), in sparse factorisations/solves, and in all of
        `Solver.solve` [s].
    """

    residuals: list[float] = field(default_factory=list)
    step_lengths: list[float] = field(default_factory=list)
    newton_steps: list[bool] = field(default_factory=list)
    factorizations: int = 0
    cg_iterations: int = 0
    residual_evaluations: int = 0
    start: str = "zero"
    start_iterations: int = 0
    seconds_start: float = 0.0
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
    factorization : int, optional
        Serial number of the solver's last factorisation when this solve ended (that of the tangent at its
        last Newton step), which `Solver.incremental_response` reuses while it is still the current one.
    """

    basis: skfem.CellBasis
    A: NDArray[np.float64]
    current_density: NDArray[np.float64]
    report: NewtonReport
    solver: "Solver"
    factorization: int | None = None

    def flux_density(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(B_r, B_z) at the quadrature points, each of shape (elements, points) [T]."""
        return self.solver.flux_density(self.A)

    def potential_at(self, points: ArrayLike) -> NDArray[np.float64]:
        """A_φ [Wb/m] at points given as an array of shape (2, n) of (r, z) [m]."""
        values: NDArray[np.float64] = self.basis.probes(np.asarray(points, dtype=float)) @ self.A
        return values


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
        Polynomial order of the Lagrange elements: 1, 2, or 3 (used for error estimates).

    Attributes
    ----------
    chord : bool
        Allow chord steps (reuse of the last factorisation once Newton contracts fast); False gives
        plain Newton with a factorisation at every step, e.g. to observe its quadratic convergence.
    """

    def __init__(
        self,
        mesh: Any,
        materials: Mapping[str, MagneticMaterial],
        dirichlet: Sequence[str] = ("axis", "far"),
        order: int = 1,
    ):
        if order not in ELEMENTS:
            raise InputError(f"must be one of {sorted(ELEMENTS)}, got {order!r}", field="order")
        self.order = order
        self.basis = skfem.Basis(mesh, ELEMENTS[order](), intorder=INTORDER[order])
        n_el = mesh.t.shape[1]
        self._material_map = dict(materials)
        self._dirichlet_names = tuple(dirichlet)
        self.materials = list(materials.values())
        self.material_index = np.full(n_el, -1)
        for k, name in enumerate(materials):
            if name not in mesh.subdomains:
                raise InputError(
                    f"no subdomain {name!r} in the mesh (has {sorted(mesh.subdomains)})", field="materials"
                )
            elems = mesh.subdomains[name]
            if np.any(self.material_index[elems] >= 0):
                raise InputError(f"subdomain {name!r} overlaps another material region", field="materials")
            self.material_index[elems] = k
        if np.any(self.material_index < 0):
            raise InputError(f"{np.sum(self.material_index < 0)} elements have no material", field="materials")
        self._groups = [np.flatnonzero(self.material_index == k) for k in range(len(self.materials))]
        # For Newton: the reluctivity of linear materials once, and the regions of each nonlinear
        # material object merged (one curve evaluation per steel, however many regions it fills).
        self._linear_nu = np.zeros(n_el)
        merged: dict[int, tuple[MagneticMaterial, list[NDArray[np.int64]]]] = {}
        for mat, elems in zip(self.materials, self._groups):
            if isinstance(mat, LinearMaterial):
                self._linear_nu[elems] = mat.nu(np.zeros(1))[0]
            else:
                merged.setdefault(id(mat), (mat, []))[1].append(elems)
        self._nonlinear = [(mat, np.sort(np.concatenate(parts))) for mat, parts in merged.values()]
        missing = [name for name in dirichlet if name not in mesh.boundaries]
        if missing:
            raise InputError(f"no boundary {missing} in the mesh", field="dirichlet")
        self.dirichlet_dofs = self.basis.get_dofs(list(dirichlet)).all()
        self.free_dofs = self.basis.complement_dofs(self.dirichlet_dofs)
        # r and z at the quadrature points, shape (elements, points) [m]
        self.radius, self.height = np.asarray(self.basis.global_coordinates())
        # C(phi_i) = (-d phi_i/dz, d phi_i/dr + phi_i/r) at the quadrature points: (basis, 2, elements, points)
        self._curl = np.array(
            [[-phi.grad[1], phi.grad[0] + np.asarray(phi) / self.radius] for phi, *_ in self.basis.basis]
        )
        self.weight = self.basis.dx * self.radius  # r dr dz of each quadrature point [m^3]
        self._dofs = self.basis.element_dofs
        nb, _, ne, nq = self._curl.shape
        # B at the quadrature points as one sparse product: rows (component, element, point), columns dofs
        self._to_b = sp.csr_matrix(
            (
                self._curl.transpose(1, 2, 3, 0).ravel(),
                np.broadcast_to(self._dofs.T[None, :, None, :], (2, ne, nq, nb)).ravel(),
                np.arange(0, 2 * ne * nq * nb + 1, nb),
            ),
            shape=(2 * ne * nq, self.n_dofs),
        )
        # the source ∫ J φ_i r dr dz as one sparse product with J at the quadrature points
        values = np.array([np.asarray(phi) * self.weight for phi, *_ in self.basis.basis])  # (basis, el, pt)
        self._source = sp.csr_matrix(
            (
                values.ravel(),
                (
                    np.broadcast_to(self._dofs[:, :, None], values.shape).ravel(),
                    np.broadcast_to(np.arange(ne * nq).reshape(ne, nq), values.shape).ravel(),
                ),
            ),
            shape=(self.n_dofs, ne * nq),
        )
        self._pattern = UpperPattern(self._dofs, self.free_dofs, self.n_dofs)
        self._curl_cols = tuple(np.ascontiguousarray(self._curl[:, k].transpose(1, 2, 0)) for k in range(2))
        self._pair_index = self._pattern.pairs[:, 0] * nb + self._pattern.pairs[:, 1]
        i, j = self._pattern.pairs.T  # C_i·C_j per element, pair and point: (elements, pairs, points)
        self._curl_products = np.ascontiguousarray(
            (self._curl[i, 0] * self._curl[j, 0] + self._curl[i, 1] * self._curl[j, 1]).transpose(1, 0, 2)
        )
        self.linear_solver = TangentSolver(self._pattern)
        self._p1: Solver | None = None  # P1 solver on the same mesh, built at the first P2 solve that starts from it
        self.chord = True

    @property
    def n_dofs(self) -> int:
        """Number of degrees of freedom, boundary ones included."""
        n: int = self.basis.N
        return n

    # --- fields and material evaluation ----------------------------------------------------------------
    def flux_density(self, A: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(B_r, B_z) [T] at quadrature points, arrays of shape (elements, points)."""
        b = (self._to_b @ np.asarray(A, dtype=float)).reshape(2, *self.radius.shape)
        return b[0], b[1]

    def material_fields(self, b2: NDArray[np.float64], *methods: str) -> list[NDArray[np.float64]]:
        """Evaluate material methods (e.g. ``"nu"``) on b² [T²] at the quadrature points, region by region."""
        out = [np.empty_like(b2) for _ in methods]
        for mat, elems in zip(self.materials, self._groups):
            for arr, method in zip(out, methods):
                arr[elems] = getattr(mat, method)(b2[elems])
        return out

    def _nu(self, b2: NDArray[np.float64]) -> NDArray[np.float64]:
        """ν(b²) at the quadrature points [m/H]."""
        nu = np.repeat(self._linear_nu[:, None], b2.shape[1], axis=1)
        for mat, elems in self._nonlinear:
            nu[elems] = mat.nu(b2[elems])
        return nu

    def _nu_dnu(self, b2: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """ν(b²) [m/H] and dν/d(b²) [m/(H T²)] at the quadrature points."""
        nu = np.repeat(self._linear_nu[:, None], b2.shape[1], axis=1)
        dnu = np.zeros_like(b2)
        for mat, elems in self._nonlinear:
            part = b2[elems]
            both = getattr(mat, "nu_dnu_db2", None)  # one curve evaluation for both (BHCurve has it)
            nu[elems], dnu[elems] = both(part) if both is not None else (mat.nu(part), mat.dnu_db2(part))
        return nu, dnu

    def load_vector(self, current_density: ArrayLike) -> NDArray[np.float64]:
        """Source vector ∫ J v r [A] for a current density [A/m²] per element, shape (elements,), or at
        the quadrature points, shape (elements, points)."""
        j = np.asarray(current_density, dtype=float)
        if j.ndim == 1:
            j = j[:, None]
        load: NDArray[np.float64] = self._source @ np.broadcast_to(j, self.radius.shape).ravel()
        return load

    def residual(self, A: NDArray[np.float64], load: NDArray[np.float64]) -> NDArray[np.float64]:
        """Residual R(A) = ∫ ν B·C(φ_i) r − load of the weak form, per radian, on all dofs."""
        br, bz = self.flux_density(A)
        h = self._nu(br**2 + bz**2) * self.weight  # ν r dr dz: R = Σ_q h B·C(φ_i)
        r: NDArray[np.float64] = self._to_b.T @ np.concatenate([(h * br).ravel(), (h * bz).ravel()]) - load
        return r

    def _tangent_values(self, A: NDArray[np.float64]) -> NDArray[np.float64]:
        """The tangent at A as the values of its upper triangle on the fixed pattern."""
        br, bz = self.flux_density(A)
        nu, dnu = self._nu_dnu(br**2 + bz**2)
        a, d = nu * self.weight, 2.0 * dnu * self.weight
        # element entry (i, j) = Σ_q a (C_i·C_j) + d (B·C_i)(B·C_j), the first with the products C_i·C_j
        # kept per point, the second as a small matrix product per element; both batched over elements
        ne = a.shape[0]
        local = np.matmul(self._curl_products, a[:, :, None])[:, :, 0]  # (elements, pairs)
        c0, c1 = self._curl_cols
        bc = br[:, :, None] * c0 + bz[:, :, None] * c1  # B·C_j, (elements, points, basis)
        local += np.matmul(bc.transpose(0, 2, 1), d[:, :, None] * bc).reshape(ne, -1)[:, self._pair_index]
        return self._pattern.assemble(local.T)

    def tangent(self, A: NDArray[np.float64]) -> sp.csr_matrix:
        """Newton tangent at A on the free dofs (symmetric positive definite for monotone curves)."""
        return self._pattern.full(self._tangent_values(A))

    def energy(self, A: NDArray[np.float64]) -> float:
        """Stored magnetic energy 2π ∫ w(|B|) r dr dz [J]."""
        br, bz = self.flux_density(A)
        (w,) = self.material_fields(br**2 + bz**2, "energy_density")
        return 2 * np.pi * float(np.sum(w * self.weight))

    # --- Newton ------------------------------------------------------------------------------------------
    def solve(
        self,
        current_density: ArrayLike,
        A0: ArrayLike | None = None,
        rtol: float = 1e-8,
        max_iter: int = 40,
        start: str = "auto",
    ) -> FieldSolution:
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
        start : {"auto", "zero", "p1"}
            Without ``A0``: start from A = 0, or (P2 only) from the P1 solution on the same mesh;
            ``"auto"`` is ``"p1"`` for P2 and ``"zero"`` for P1.

        Raises
        ------
        ConvergenceError
            With the residual history, if ``max_iter`` steps do not reach ``rtol``, or the line search
            finds no lower energy, or the residual is not finite.
        """
        with serial_blas():
            return self._solve(current_density, A0, rtol, max_iter, start)

    def _solve(
        self, current_density: ArrayLike, A0: ArrayLike | None, rtol: float, max_iter: int, start: str
    ) -> FieldSolution:
        clock = time.perf_counter()
        report = NewtonReport()
        free = self.free_dofs
        J = np.asarray(current_density, dtype=float)
        if J.shape not in (self.radius.shape, self.radius.shape[:1]) or not np.all(np.isfinite(J)):
            raise InputError(
                f"must be finite, of shape {self.radius.shape[:1]} or {self.radius.shape}", field="current_density"
            )
        if start not in START_STRATEGIES:
            raise InputError(f"must be one of {START_STRATEGIES}, got {start!r}", field="start")
        load = self.load_vector(J)
        scale = float(np.linalg.norm(load[free]))
        if scale == 0.0:
            report.residuals.append(0.0)
            report.start = "given" if A0 is not None else "zero"
            report.seconds_total = time.perf_counter() - clock
            return FieldSolution(self.basis, np.zeros(self.n_dofs), J, report, self)
        if A0 is not None:
            A, report.start = np.array(A0, dtype=float), "given"
        elif self.order == 2 and start in ("auto", "p1"):
            A = self._p1_start(J, report)
        else:
            A, report.start = np.zeros(self.n_dofs), "zero"
        A[self.dirichlet_dofs] = 0.0
        factorizations, cg = self.linear_solver.factorizations, self.linear_solver.cg_iterations

        t = time.perf_counter()
        R = self.residual(A, load)
        report.residual_evaluations += 1
        report.seconds_assembly += time.perf_counter() - t
        res = np.linalg.norm(R[free]) / scale
        report.residuals.append(res)
        reuse = False  # a chord step next (the last factorisation reused); see CHORD_CONTRACTION
        while not res <= rtol:  # also catches a NaN residual
            if not np.isfinite(res):
                raise NewtonDivergenceError(
                    "the residual is not finite (a material returned NaN or inf?)", report.residuals
                )
            if report.iterations >= max_iter:
                raise NewtonDivergenceError(f"Newton did not reach rtol={rtol:g} in {max_iter} steps", report.residuals)
            chord = reuse and self.linear_solver.has_factor
            if not chord:
                t = time.perf_counter()
                values = self._tangent_values(A)
                report.seconds_assembly += time.perf_counter() - t
            t = time.perf_counter()
            if not chord:
                self.linear_solver.factorize(values)
            step = np.zeros_like(A)
            step[free] = self.linear_solver.solve(-R[free])
            report.seconds_linear_solve += time.perf_counter() - t
            t = time.perf_counter()
            alpha, R = line_search(lambda x: self.residual(x, load), A, step, R, free, scale, report)
            report.seconds_assembly += time.perf_counter() - t
            A = A + alpha * step
            res, previous = np.linalg.norm(R[free]) / scale, res
            report.step_lengths.append(alpha)
            report.residuals.append(res)
            report.newton_steps.append(not chord)
            reuse = self.chord and alpha == 1.0 and res <= CHORD_CONTRACTION * previous and res <= CHORD_BELOW
        report.factorizations = self.linear_solver.factorizations - factorizations
        report.cg_iterations = self.linear_solver.cg_iterations - cg
        report.seconds_total = time.perf_counter() - clock
        return FieldSolution(self.basis, A, J, report, self, factorization=self.linear_solver.factorizations)

    def _p1_start(self, J: NDArray[np.float64], report: NewtonReport) -> NDArray[np.float64]:
        """P2 starting guess: the P1 solution on the same mesh (to a loose tolerance), as a P2 field."""
        t = time.perf_counter()
        if self._p1 is None:
            self._p1 = Solver(self.basis.mesh, self._material_map, self._dirichlet_names, order=1)
            self._p1_to_p2 = p1_to_p2(self._p1.basis, self.basis)
        j = J if J.ndim == 1 else np.sum(J * self.weight, axis=1) / np.sum(self.weight, axis=1)
        try:
            p1 = self._p1.solve(j, rtol=P1_START_RTOL)
        except NewtonDivergenceError:  # P2 from zero can still succeed
            report.start, report.seconds_start = "zero", time.perf_counter() - t
            return np.zeros(self.n_dofs)
        report.start, report.start_iterations = "p1", p1.report.iterations
        report.seconds_start = time.perf_counter() - t
        p2: NDArray[np.float64] = self._p1_to_p2 @ p1.A
        return p2

    def incremental_response(self, solution: FieldSolution, dload: ArrayLike) -> NDArray[np.float64]:
        """dA for a load increment ``dload`` at the converged state: the linearised problem K dA = dF.

        K is the tangent at ``solution.A``. While the last factorisation is still the one this solve made
        (of the tangent one Newton step before convergence, or a few chord steps before), it preconditions
        conjugate gradients on K (two to four iterations on the shipped piston); otherwise (another solve in
        between, or no Newton step) K itself is factorised. Either way the answer is verified to a relative
        residual of 1e-10, CG falling back to a factorisation of K after `INCREMENTAL_CG_ITERATIONS`.

        Parameters
        ----------
        solution : FieldSolution
            A converged state of this solver.
        dload : ndarray
            Load increment on all dofs, e.g. `load_vector` of the current density per ampere [A].

        Returns
        -------
        ndarray
            dA on all dofs (zero on the Dirichlet ones) [Wb/m per unit of the load increment].
        """
        free = self.free_dofs
        linear = self.linear_solver
        # the last factorisation is close to K only if this solve made it (chord steps since are fine:
        # they contracted the residual by CHORD_CONTRACTION or more, so it is within that of K)
        fresh = solution.factorization == linear.factorizations and any(solution.report.newton_steps)
        with serial_blas():
            K = UpperMatrix(self._pattern, self._tangent_values(solution.A))
            dA = np.zeros(self.n_dofs)
            if not fresh:  # stale (another solve since, or none made here): the exact tangent, factorised
                linear.factorize(K.values)
            dA[free] = linear.refine_solve(
                K, np.asarray(dload, dtype=float)[free], max_iterations=INCREMENTAL_CG_ITERATIONS
            )
        return dA


def line_search(
    residual: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    A: NDArray[np.float64],
    step: NDArray[np.float64],
    R: NDArray[np.float64],
    free: NDArray[np.int64],
    scale: float,
    report: NewtonReport,
) -> tuple[float, NDArray[np.float64]]:
    """Step length α along the Newton direction ``step`` and the residual there.

    ``residual(A)`` is the gradient of a convex energy Π on all dofs (``R`` its value at ``A``), ``free``
    the dofs it acts on, ``scale`` the norm that makes it relative (‖load‖) and ``report`` the
    `NewtonReport` that counts residual evaluations and receives the last residual on failure.

    Looks for the minimum of the energy Π along the step, where the directional derivative
    g(α) = R(A + α step)·step, negative at 0, changes sign: α = 1 first, then secant steps on g,
    bracketing once a positive g is seen (g increases with α: Π is convex). Non-finite residuals
    count as overshoot. When the tangent is not positive definite (g(0) ≥ 0, possible only with a
    non-monotone material), it backtracks on ‖R‖ instead.
    """
    norm = np.linalg.norm(R[free])
    d = step[free]
    g0 = float(R[free] @ d)

    def evaluate(alpha: float) -> tuple[NDArray[np.float64], float]:
        R_try = residual(A + alpha * step)
        report.residual_evaluations += 1
        return R_try, float(R_try[free] @ d)

    if not g0 < 0:  # not a descent direction of Π: backtrack on the residual norm
        alpha = 1.0
        while True:
            R_try, _ = evaluate(alpha)
            norm_try = np.linalg.norm(R_try[free])
            if norm_try <= (1 - 1e-4 * alpha) * norm or alpha < 1e-3:
                break
            alpha *= 0.5
        if not norm_try < norm:
            report.residuals.append(norm_try / scale)
            raise NewtonDivergenceError("line search found no decrease of the residual (stagnation)", report.residuals)
        return alpha, R_try

    lo, g_lo = 0.0, g0  # largest α known to be short of the minimum
    R_lo: NDArray[np.float64] | None = None
    hi: float | None = None  # smallest α known to be past it (g > 0, or not finite)
    g_hi: float | None = None
    alpha = 1.0
    for _ in range(LINE_SEARCH_TRIALS):
        R_try, g = evaluate(alpha)
        if np.isfinite(g) and abs(g) <= LINE_SEARCH_TOL * abs(g0):
            return alpha, R_try
        if np.isfinite(g) and g < 0:
            lo, g_lo, R_lo = alpha, g, R_try
        else:
            hi, g_hi = alpha, (g if np.isfinite(g) else None)
        if hi is None:  # still short of the minimum: extrapolate by the secant, at most 4x
            slope = (g_lo - g0) / lo
            guess = lo - g_lo / slope if slope > 0 else 4 * lo
            alpha = min(max(guess, 1.5 * lo), 4 * lo, MAX_STEP_LENGTH)
            if alpha <= lo:  # at the largest step allowed
                assert R_lo is not None  # lo > 0 here: a step short of the minimum was evaluated
                return lo, R_lo
        elif g_hi is None:  # past a non-finite point: bisect
            alpha = 0.5 * (lo + hi)
        else:  # bracketed: secant (regula falsi), kept off the ends
            guess = lo - g_lo * (hi - lo) / (g_hi - g_lo)
            alpha = min(max(guess, lo + 0.1 * (hi - lo)), hi - 0.1 * (hi - lo))
    if R_lo is not None:  # the longest step known to lower the energy
        return lo, R_lo
    report.residuals.append(np.linalg.norm(R_try[free]) / scale)
    reason = (
        "the residual is not finite (a material returned NaN or inf?)"
        if not np.isfinite(g)
        else "no lower energy along the Newton step (stagnation)"
    )
    raise NewtonDivergenceError(f"line search failed: {reason}", report.residuals)


def p1_to_p2(p1: skfem.CellBasis, p2: skfem.CellBasis) -> sp.csr_matrix:
    """Interpolation of a P1 field into P2 on the same mesh: vertex values, and edge means at mid-edges
    (exact on curved, isoparametric elements too: both fields are polynomials of the reference coordinates).

    Parameters
    ----------
    p1, p2 : skfem.CellBasis
        Lagrange P1 and P2 bases on one mesh.
    """
    mesh = p1.mesh
    vertex = p1.nodal_dofs[0]
    n_v, n_f = vertex.size, mesh.facets.shape[1]  # (mesh.p of a quadratic mesh holds its mid-edge nodes too)
    rows = np.concatenate([p2.nodal_dofs[0], p2.facet_dofs[0], p2.facet_dofs[0]])
    cols = np.concatenate([vertex, vertex[mesh.facets[0]], vertex[mesh.facets[1]]])
    vals = np.concatenate([np.ones(n_v), np.full(2 * n_f, 0.5)])
    return sp.csr_matrix((vals, (rows, cols)), shape=(p2.N, p1.N))
