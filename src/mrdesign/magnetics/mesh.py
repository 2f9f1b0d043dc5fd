"""Meshing a piston (:class:`~mrdesign.magnetics.geometry.Piston`) with gmsh and handing it to scikit-fem.

The result is a :class:`skfem.MeshTri` in (r, z) [m] whose ``subdomains`` and ``boundaries`` carry the
gmsh physical groups by name.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from dataclasses import dataclass

import numpy as np
import skfem

from ..errors import InputError
from .geometry import Piston


@dataclass
class PistonMesh:
    """A triangular mesh of the r–z half plane with named regions.

    Attributes
    ----------
    mesh : skfem.MeshTri
        Nodes in (r, z) [m]; ``mesh.subdomains`` maps group name → element indices, ``mesh.boundaries``
        maps ``axis`` and ``far`` → facet indices.
    seconds : float
        Wall time spent in gmsh [s].
    """

    mesh: skfem.MeshTri
    seconds: float

    @property
    def n_elements(self) -> int:
        """Number of triangles."""
        return self.mesh.t.shape[1]


@contextlib.contextmanager
def gmsh_session():
    """Initialise gmsh quietly for the duration of a block and finalise it afterwards."""
    import gmsh

    handlers = _signal_handlers()
    gmsh.initialize(interruptible=False)
    # gmsh installs C-level handlers of its own for SIGTERM and others, which end the process without a word:
    # Python's go back at once, so a signal while gmsh works is handled (the CLI's one-line message, exit 130)
    # as soon as the gmsh call returns
    _restore(handlers)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("mrdesign")
        yield gmsh
    finally:
        gmsh.finalize()
        _restore(handlers)


def _restore(handlers: dict):
    for signum, handler in handlers.items():
        signal.signal(signum, handler)


def _signal_handlers() -> dict:
    """Python's handlers of the termination signals (empty outside the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT) if signal.getsignal(s) is not None}


def mesh_geometry(geometry: Piston, mesh_scale: float = 1.0, msh_path=None) -> PistonMesh:
    """Mesh ``geometry`` with first-order triangles.

    Parameters
    ----------
    geometry : Piston
        The design, parametric or from CAD.
    mesh_scale : float
        Factor on all target element sizes (< 1 refines) [-].
    msh_path : str or Path, optional
        Also write the mesh in gmsh's MSH 2.2 format (integer physical tags; readable by GetDP).

    Returns
    -------
    PistonMesh
    """
    start = time.perf_counter()
    with gmsh_session() as gmsh:
        gmsh.option.setNumber("Mesh.Algorithm", 6)  # Frontal-Delaunay: well-shaped triangles
        try:
            geometry.build_gmsh_model(mesh_scale)
            gmsh.model.mesh.generate(2)
        except Exception as exc:  # gmsh raises plain Exceptions with its last error
            raise InputError(
                f"gmsh could not build or mesh the design ({exc}); check for parts far thinner than the others",
                source=geometry.source or geometry.name,
            ) from None
        mesh = _to_skfem(gmsh)
        if msh_path is not None:
            gmsh.option.setNumber("Mesh.MshFileVersion", 2.2)
            gmsh.write(str(msh_path))
    return PistonMesh(mesh=mesh, seconds=time.perf_counter() - start)


def _to_skfem(gmsh) -> skfem.MeshTri:
    """Convert the current gmsh 2-D mesh and its physical groups into a scikit-fem mesh."""
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    _, elem_tags, elem_nodes = gmsh.model.mesh.getElements(2)
    tri_tags, tri_nodes = elem_tags[0], elem_nodes[0].reshape(-1, 3)
    # Renumber the nodes that triangles use, 0..n-1.
    used = np.unique(tri_nodes)
    lookup = np.full(int(node_tags.max()) + 1, -1, dtype=np.int64)
    lookup[used] = np.arange(used.size)
    order = np.argsort(node_tags)
    xyz = coords.reshape(-1, 3)[order]
    tag_sorted = node_tags[order]
    p = xyz[np.searchsorted(tag_sorted, used), :2].T.copy()
    t = lookup[tri_nodes].T.copy()
    # Counter-clockwise orientation, which scikit-fem expects for positive Jacobians.
    d = p[:, t[1]] - p[:, t[0]], p[:, t[2]] - p[:, t[0]]
    clockwise = d[0][0] * d[1][1] - d[0][1] * d[1][0] < 0
    t[1, clockwise], t[2, clockwise] = t[2, clockwise], t[1, clockwise].copy()
    elem_index = {int(tag): i for i, tag in enumerate(tri_tags)}

    subdomains, boundary_edges = {}, {}
    for dim, ptag in gmsh.model.getPhysicalGroups():
        name = gmsh.model.getPhysicalName(dim, ptag)
        members = []
        for entity in gmsh.model.getEntitiesForPhysicalGroup(dim, ptag):
            _, etags, enodes = gmsh.model.mesh.getElements(dim, entity)
            if dim == 2:
                members.extend(elem_index[int(e)] for e in etags[0])
            else:
                members.append(lookup[enodes[0].reshape(-1, 2)])
        if dim == 2:
            subdomains[name] = np.sort(np.array(members, dtype=np.int64))
        else:
            boundary_edges[name] = np.vstack(members)

    mesh = skfem.MeshTri(p, t)
    facet_id = {tuple(f): i for i, f in enumerate(np.sort(mesh.facets, axis=0).T)}
    boundaries = {
        name: np.array([facet_id[tuple(sorted(e))] for e in edges], dtype=np.int64)
        for name, edges in boundary_edges.items()
    }
    return mesh.with_subdomains(subdomains).with_boundaries(boundaries)
