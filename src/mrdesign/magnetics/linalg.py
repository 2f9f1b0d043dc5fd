"""Solution of the Newton systems K x = b, K the symmetric positive definite tangent.

Direct: SciPy's SuperLU in symmetric mode (diagonal pivots, minimum-degree ordering of Kᵀ+K), which
halves the fill of its default (COLAMD, partial pivoting). Measured on a 20 000-unknown P2 piston
(2-core machine): 0.13–0.17 s per factorisation, against 0.18–0.22 s for MKL PARDISO through pypardiso
(unsymmetric mode) — not worth its 700 MB of libraries.

Reuse: successive tangents of one Newton iteration, or of a current sweep, differ little, so
:class:`TangentSolver` keeps the last factors and solves a new system by conjugate gradients
preconditioned with them — a few triangular solves instead of a factorisation. When CG does not reach
its tolerance within a few iterations, the new tangent is factorised and becomes the preconditioner.
The answer is the same to the CG tolerance, far below Newton's.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla


class SparseFactor:
    """LU factors of a sparse symmetric positive definite matrix, reusable for several right-hand sides.

    Parameters
    ----------
    matrix : scipy.sparse matrix
        Square, symmetric positive definite.
    """

    def __init__(self, matrix):
        self._lu = spla.splu(matrix.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                             options={"SymmetricMode": True})
        self.shape = matrix.shape

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Solve for one right-hand side (or several, as columns)."""
        return self._lu.solve(np.asarray(rhs, dtype=float))


class TangentSolver:
    """Solves successive SPD systems, reusing the last factorisation as a CG preconditioner.

    Parameters
    ----------
    rtol : float
        Relative residual ‖b − K x‖/‖b‖ that a CG solve must reach [-].
    max_cg_iterations : int
        CG iterations allowed before the matrix is factorised instead.

    Attributes
    ----------
    factorizations, cg_iterations : int
        Counters, for reports and benchmarks.
    """

    def __init__(self, rtol: float = 1e-11, max_cg_iterations: int = 12):
        self.rtol = rtol
        self.max_cg_iterations = max_cg_iterations
        self.factorizations = 0
        self.cg_iterations = 0
        self._factor = None

    def solve(self, matrix, rhs: np.ndarray) -> np.ndarray:
        """Solve ``matrix @ x = rhs``."""
        rhs = np.asarray(rhs, dtype=float)
        if self._factor is not None and self._factor.shape == matrix.shape and self.max_cg_iterations > 0:
            count = [0]

            def counted(_):
                count[0] += 1

            preconditioner = spla.LinearOperator(matrix.shape, matvec=self._factor.solve, dtype=float)
            x, info = spla.cg(matrix, rhs, rtol=self.rtol, atol=0.0, maxiter=self.max_cg_iterations,
                              M=preconditioner, callback=counted)
            self.cg_iterations += count[0]
            # accept only a verified answer (one matrix product), whatever CG's flag says
            if info == 0 and np.linalg.norm(rhs - matrix @ x) <= 10 * self.rtol * np.linalg.norm(rhs):
                return x
        self._factor = SparseFactor(matrix)
        self.factorizations += 1
        return self._factor.solve(rhs)
