"""Solution of the Newton systems K x = b, K the symmetric positive definite tangent on a fixed pattern.

Every tangent of a mesh has the same sparsity pattern, so the symbolic analysis of a sparse Cholesky
factorisation (fill-reducing ordering, elimination tree, supernodes) is done once per solver and only
the numeric factorisation is repeated for each Newton step and each current. `CholeskyFactor` is
CHOLMOD's supernodal LLᵀ (through CVXOPT, whose wheels bundle SuiteSparse and OpenBLAS for Linux,
macOS and Windows) with that reuse; the matrix values are passed in place as the lower triangle in
compressed-column order.

Measured on the shipped piston (P2, 22 369 unknowns, 255 353 nonzeros; 2-core x86_64, see
``benchmarks/fem.py``): numeric factorisation 0.016 s after a 0.017 s analysis, against 0.031 s for
QDLDL's numeric refactorisation (non-supernodal LDLᵀ) and 0.090 s for SciPy's SuperLU in symmetric mode,
which redoes its ordering and symbolic work at every call. Solves take 1–2 ms with any of them.

A tangent that is not positive definite (a material whose ν(b²) is not monotone enough, passed through
the API) makes CHOLMOD stop; `TangentSolver` then falls back to an LU factorisation (SuperLU)
for that system rather than failing, and counts it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, ParamSpec, TypeVar

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from cvxopt import cholmod, matrix, spmatrix
from numpy.typing import ArrayLike, NDArray
from threadpoolctl import ThreadpoolController  # type: ignore[import-untyped]  # threadpoolctl ships no type hints

_blas_threads: Any = None  # the ThreadpoolController (untyped), created at the first call

_P = ParamSpec("_P")
_R = TypeVar("_R")


def serial_blas() -> Any:
    """A context in which BLAS libraries run on one thread.

    The solver's BLAS calls are small (vector products, the dense blocks of a 2-D supernodal
    factorisation) and gain nothing from threads; but on a busy machine a multi-threaded BLAS waits for
    its sleeping threads at every call, which measured 6 ms per dot product of 22 000 numbers and more
    than doubled a P2 sweep. The controller is created once (after CVXOPT's own OpenBLAS is loaded).
    """
    global _blas_threads
    if _blas_threads is None:
        _blas_threads = ThreadpoolController()
    return _blas_threads.limit(limits=1, user_api="blas")


def with_serial_blas(function: Callable[_P, _R]) -> Callable[_P, _R]:
    """``function`` run inside `serial_blas` (a decorator)."""

    @functools.wraps(function)
    def wrapper(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        with serial_blas():
            return function(*args, **kwargs)

    return wrapper


class SparseFactor:
    """LU factors (SuperLU, symmetric mode) of a sparse matrix, reusable for several right-hand sides.

    The fallback of `TangentSolver` for a tangent that is not positive definite.

    Parameters
    ----------
    matrix : scipy.sparse matrix
        Square and non-singular (symmetric positive definite in normal use).
    """

    def __init__(self, matrix: Any):
        self._lu = spla.splu(
            matrix.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
        )
        self.shape = matrix.shape

    def solve(self, rhs: ArrayLike) -> NDArray[np.float64]:
        """Solve for one right-hand side (or several, as columns)."""
        x: NDArray[np.float64] = self._lu.solve(np.asarray(rhs, dtype=float))
        return x


class NotPositiveDefinite(ArithmeticError):
    """A numeric Cholesky factorisation met a non-positive pivot."""


class CholeskyFactor:
    """Sparse Cholesky factorisation (CHOLMOD) of SPD matrices that share one sparsity pattern.

    Parameters
    ----------
    indptr, indices : ndarray of int
        The lower triangle of the pattern in compressed-column form (row indices sorted within each
        column; the diagonal present in every column), of an n × n matrix.

    Notes
    -----
    The symbolic analysis runs at the first `factorize`, on the pattern alone, and is kept.
    """

    def __init__(self, indptr: ArrayLike, indices: ArrayLike):
        indptr = np.asarray(indptr, dtype=np.int64)
        self.n = indptr.size - 1
        self.nnz = int(indptr[-1])
        cols = np.repeat(np.arange(self.n), np.diff(indptr))
        # CVXOPT stores an spmatrix in compressed-column order, the order of ``values`` in factorize()
        self._lower = spmatrix(
            matrix(np.ones(self.nnz)),
            matrix(np.asarray(indices, dtype=np.int64)),
            matrix(cols.astype(np.int64)),
            (self.n, self.n),
        )
        self._symbolic: Any = None  # CHOLMOD's symbolic factor (cvxopt is untyped)
        self._valid = False
        self.shape = (self.n, self.n)
        self.analyses = 0  # symbolic analyses done (1 after the first factorisation, and it stays 1)

    def factorize(self, values: ArrayLike) -> None:
        """Numeric factorisation for new values of the lower triangle (compressed-column order).

        Raises
        ------
        NotPositiveDefinite
            If the matrix is not (numerically) positive definite; the previous factors are then invalid.
        """
        array = np.ascontiguousarray(values, dtype=float)
        if array.shape != (self.nnz,):
            raise ValueError(f"expected {self.nnz} values, got {array.shape}")
        self._lower.V = matrix(array)
        if self._symbolic is None:
            self._symbolic = cholmod.symbolic(self._lower)
            self.analyses += 1
        try:
            cholmod.numeric(self._lower, self._symbolic)
        except ArithmeticError as exc:
            self._valid = False
            raise NotPositiveDefinite(f"Cholesky factorisation failed at column {exc}") from None
        self._valid = True

    def solve(self, rhs: ArrayLike) -> NDArray[np.float64]:
        """Solve K x = rhs with the current factors (one right-hand side or several as columns)."""
        if self._symbolic is None or not self._valid:
            raise RuntimeError("no valid factorisation")
        array = np.asarray(rhs, dtype=float)
        b = matrix(array.reshape(self.n, -1))
        cholmod.solve(self._symbolic, b)
        return np.array(b, dtype=float).reshape(array.shape)


class TangentSolver:
    """Factorises and solves the successive SPD tangents of one mesh, on their fixed pattern.

    Parameters
    ----------
    upper : UpperPattern
        The pattern of the tangents (from the solver's scatter).

    Attributes
    ----------
    factorizations : int
        Numeric factorisations so far (Cholesky or LU fallback) [-].
    lu_fallbacks : int
        Of those, LU factorisations of tangents that were not positive definite [-].
    cg_iterations : int
        Conjugate-gradient iterations (only in `refine_solve`) [-].
    """

    def __init__(self, upper: UpperPattern):
        self.upper = upper
        self._cholesky = CholeskyFactor(upper.indptr, upper.indices)
        self._lu: SparseFactor | None = None
        self.factorizations = 0
        self.lu_fallbacks = 0
        self.cg_iterations = 0
        self.has_factor = False

    def factorize(self, upper_values: NDArray[np.float64]) -> None:
        """Factorise the tangent given by the values of its upper triangle (row-compressed order)."""
        self.factorizations += 1
        self.has_factor = False
        try:
            # the upper triangle row by row is the lower triangle column by column
            self._cholesky.factorize(upper_values)
            self._lu = None
        except NotPositiveDefinite:
            self.lu_fallbacks += 1
            self._lu = SparseFactor(self.upper.full(upper_values))
        self.has_factor = True

    def solve(self, rhs: ArrayLike) -> NDArray[np.float64]:
        """Solve with the last factorisation."""
        if not self.has_factor:
            raise RuntimeError("no factorisation")
        return self._lu.solve(rhs) if self._lu is not None else self._cholesky.solve(rhs)

    def refine_solve(
        self, matrix: UpperMatrix, rhs: ArrayLike, rtol: float = 1e-10, max_iterations: int = 10
    ) -> NDArray[np.float64]:
        """Solve ``matrix @ x = rhs`` for a matrix close to the factorised one, by conjugate gradients
        preconditioned with the last factors; the answer is verified, else the matrix is factorised.

        Parameters
        ----------
        matrix : UpperMatrix
            The matrix (its upper-triangle values on the pattern).
        rhs : ndarray
            Right-hand side.
        rtol : float
            Relative residual ‖rhs − K x‖/‖rhs‖ to reach [-].
        max_iterations : int
            CG iterations before the matrix is factorised instead.
        """
        b = np.asarray(rhs, dtype=float)
        norm = np.linalg.norm(b)
        if norm == 0.0:
            return np.zeros_like(b)
        if self.has_factor:
            x = self.solve(b)
            r = b - matrix @ x
            z = self.solve(r)
            p = z.copy()
            rz = r @ z
            for _ in range(max_iterations):
                if np.linalg.norm(r) <= rtol * norm:
                    return x
                self.cg_iterations += 1
                q = matrix @ p
                step = rz / (p @ q)
                x += step * p
                r -= step * q
                z = self.solve(r)
                rz, rz_old = r @ z, rz
                p = z + (rz / rz_old) * p
            if np.linalg.norm(r) <= rtol * norm:
                return x
        self.factorize(matrix.values)
        return self.solve(b)


class UpperPattern:
    """The upper triangle of a symmetric sparsity pattern, row-compressed, and the element scatter into it.

    Parameters
    ----------
    element_dofs : ndarray of int, shape (n_basis, elements)
        Global degrees of freedom of each element.
    free_dofs : ndarray of int
        The unknowns kept (the others are Dirichlet values, dropped).
    n_dofs : int
        Number of global degrees of freedom.

    Notes
    -----
    Element matrices are given for the basis pairs i ≤ j (`pairs`) only: the entry (i, j) of an
    element lands on the upper-triangle slot of its two global unknowns, whatever their order.
    """

    def __init__(self, element_dofs: NDArray[np.int64], free_dofs: NDArray[np.int64], n_dofs: int):
        nb, ne = element_dofs.shape
        index = np.full(n_dofs, -1, dtype=np.int64)
        index[free_dofs] = np.arange(free_dofs.size)
        local = index[element_dofs]
        self.pairs = np.array([(i, j) for i in range(nb) for j in range(i, nb)])
        a, b = local[self.pairs[:, 0]], local[self.pairs[:, 1]]  # (pairs, elements)
        self._keep = ((a >= 0) & (b >= 0)).ravel()
        n = free_dofs.size
        row, col = np.minimum(a, b).ravel()[self._keep], np.maximum(a, b).ravel()[self._keep]
        keys, self._slot = np.unique(row * n + col, return_inverse=True)
        self.n = n
        self.rows = (keys // n).astype(np.int64)
        self.indices = (keys % n).astype(np.int32)
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(self.rows, minlength=n))]).astype(np.int32)
        self.diagonal = self.rows == self.indices
        self.nnz = keys.size

    def assemble(self, pair_matrices: ArrayLike) -> NDArray[np.float64]:
        """Upper-triangle values from element entries of shape (pairs, elements)."""
        weights = np.asarray(pair_matrices).ravel()[self._keep]
        return np.asarray(np.bincount(self._slot, weights=weights, minlength=self.nnz), dtype=np.float64)

    def full(self, values: NDArray[np.float64]) -> sp.csr_matrix:
        """The full symmetric matrix from upper-triangle values."""
        upper = sp.csr_matrix((values, self.indices, self.indptr), shape=(self.n, self.n))
        strict = sp.csr_matrix(
            (np.where(self.diagonal, 0.0, values), self.indices, self.indptr), shape=(self.n, self.n)
        )
        return (upper + strict.T).tocsr()


class UpperMatrix:
    """A symmetric matrix held as its upper-triangle values on an `UpperPattern`; ``@`` multiplies."""

    def __init__(self, pattern: UpperPattern, values: NDArray[np.float64]):
        self.pattern, self.values = pattern, values
        self._upper = sp.csr_matrix((values, pattern.indices, pattern.indptr), shape=(pattern.n, pattern.n))
        self._diag = np.zeros(pattern.n)
        self._diag[pattern.rows[pattern.diagonal]] = values[pattern.diagonal]

    def __matmul__(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        # K x = U x + Uᵀ x − diag(U) x
        product: NDArray[np.float64] = self._upper @ x + self._upper.T @ x - self._diag * x
        return product
