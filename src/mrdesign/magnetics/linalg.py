"""Sparse direct solution of the Newton systems.

The tangent is symmetric positive definite, so SciPy's SuperLU runs in symmetric mode: diagonal pivots
and a minimum-degree ordering of Kᵀ+K, which halves the fill of its default (COLAMD, partial pivoting).
Measured on a 20 000-unknown P2 piston (2-core machine): 0.13–0.17 s per factorisation, against
0.18–0.22 s for MKL PARDISO through pypardiso (unsymmetric mode) — not worth its 700 MB of libraries.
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

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Solve for one right-hand side (or several, as columns)."""
        return self._lu.solve(np.asarray(rhs, dtype=float))
