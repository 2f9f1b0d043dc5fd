"""Field arrays of a solved piston on the mesh vertices and elements, for plots and ParaView files."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .solver import FieldSolution


def vertex_potential(solution: FieldSolution) -> NDArray[np.float64]:
    """A_φ at the mesh vertices [Wb/m] (for P2, the vertex degrees of freedom)."""
    values: NDArray[np.float64] = solution.A[solution.basis.nodal_dofs[0]]
    return values


def element_mean(basis: Any, values: ArrayLike) -> NDArray[np.float64]:
    """Area-weighted mean over each triangle of values at the quadrature points, shape (elements, points)."""
    means: NDArray[np.float64] = np.sum(np.asarray(values) * basis.dx, axis=1) / np.sum(basis.dx, axis=1)
    return means


def element_fields(solution: FieldSolution) -> dict[str, NDArray[np.float64]]:
    """Element means of B_r, B_z and |B| [T] (area-weighted over each triangle)."""
    br, bz = solution.flux_density()
    basis = solution.basis
    return {
        "B_r_T": element_mean(basis, br),
        "B_z_T": element_mean(basis, bz),
        "B_abs_T": element_mean(basis, np.sqrt(br**2 + bz**2)),
    }


def flux_density_at(solution: FieldSolution, points: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(B_r, B_z) [T] at arbitrary points, shape (2, n) of (r, z) [m] with r > 0, from the basis gradients
    in the element that contains each point."""
    basis = solution.basis
    rz = np.asarray(points, dtype=float)
    cells = basis.mesh.element_finder(mapping=basis.mapping)(*rz)
    local = basis.mapping.invF(rz[:, :, np.newaxis], tind=cells)
    a = solution.A[basis.element_dofs[:, cells]]  # (basis functions, points)
    value: Any = 0.0  # Σ_k a_k φ_k at the points, an array after the first term
    grad: Any = 0.0  # and its gradient
    for k in range(basis.Nbfun):
        phi = basis.elem.gbasis(basis.mapping, local, k, tind=cells)[0]
        value = value + a[k] * np.asarray(phi)[:, 0]
        grad = grad + a[k] * phi.grad[:, :, 0]
    return -grad[1], grad[0] + value / rz[0]


def region_boundaries(mesh: Any, names: list[str]) -> NDArray[np.float64]:
    """Segments between elements of different regions (and on the domain's outline), shape (n, 2, 2)
    of ((r, z), (r, z)) [m], for drawing the regions of ``names``."""
    ids = region_ids(mesh, names)
    left, right = mesh.f2t
    inner = right >= 0
    differ = np.ones(left.size, bool)
    differ[inner] = ids[left[inner]] != ids[right[inner]]
    segments: NDArray[np.float64] = np.transpose(mesh.p[:, mesh.facets[:, differ]], (2, 1, 0))
    return segments


def region_ids(mesh: Any, names: list[str]) -> NDArray[np.int_]:
    """Index into ``names`` of the region of every element (-1 where none)."""
    ids = np.full(mesh.t.shape[1], -1)
    for k, name in enumerate(names):
        if name in mesh.subdomains:
            ids[mesh.subdomains[name]] = k
    return ids
