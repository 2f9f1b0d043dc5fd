"""Field arrays of a solved piston on the mesh vertices and elements, for plots and ParaView files."""

from __future__ import annotations

import numpy as np

from .solver import FieldSolution


def vertex_potential(solution: FieldSolution) -> np.ndarray:
    """A_φ at the mesh vertices [Wb/m] (for P2, the vertex degrees of freedom)."""
    return solution.A[solution.basis.nodal_dofs[0]]


def element_mean(basis, values) -> np.ndarray:
    """Area-weighted mean over each triangle of values at the quadrature points, shape (elements, points)."""
    return np.sum(np.asarray(values) * basis.dx, axis=1) / np.sum(basis.dx, axis=1)


def element_fields(solution: FieldSolution) -> dict[str, np.ndarray]:
    """Element means of B_r, B_z and |B| [T] (area-weighted over each triangle)."""
    br, bz = solution.flux_density()
    basis = solution.basis
    return {
        "B_r_T": element_mean(basis, br),
        "B_z_T": element_mean(basis, bz),
        "B_abs_T": element_mean(basis, np.sqrt(br**2 + bz**2)),
    }


def flux_density_at(solution: FieldSolution, points) -> tuple[np.ndarray, np.ndarray]:
    """(B_r, B_z) [T] at arbitrary points, shape (2, n) of (r, z) [m] with r > 0, from the basis gradients
    in the element that contains each point."""
    basis = solution.basis
    points = np.asarray(points, dtype=float)
    cells = basis.mesh.element_finder(mapping=basis.mapping)(*points)
    local = basis.mapping.invF(points[:, :, np.newaxis], tind=cells)
    a = solution.A[basis.element_dofs[:, cells]]  # (basis functions, points)
    value, grad = 0.0, 0.0
    for k in range(basis.Nbfun):
        phi = basis.elem.gbasis(basis.mapping, local, k, tind=cells)[0]
        value = value + a[k] * np.asarray(phi)[:, 0]
        grad = grad + a[k] * phi.grad[:, :, 0]
    return -grad[1], grad[0] + value / points[0]


def region_boundaries(mesh, names) -> np.ndarray:
    """Segments between elements of different regions (and on the domain's outline), shape (n, 2, 2)
    of ((r, z), (r, z)) [m], for drawing the regions of ``names``."""
    ids = region_ids(mesh, names)
    left, right = mesh.f2t
    inner = right >= 0
    differ = np.ones(left.size, bool)
    differ[inner] = ids[left[inner]] != ids[right[inner]]
    return np.transpose(mesh.p[:, mesh.facets[:, differ]], (2, 1, 0))


def region_ids(mesh, names) -> np.ndarray:
    """Index into ``names`` of the region of every element (-1 where none)."""
    ids = np.full(mesh.t.shape[1], -1)
    for k, name in enumerate(names):
        if name in mesh.subdomains:
            ids[mesh.subdomains[name]] = k
    return ids
