"""Meshing a piston (`Piston`) with gmsh and handing it to scikit-fem.

The result is a triangular mesh in (r, z) [m] whose ``subdomains`` and ``boundaries`` carry the gmsh physical
groups by name: a `skfem.MeshTri` (straight-sided triangles) when every curve of the model is a
straight line, and a `CurvedMesh` (quadratic, isoparametric triangles) when the model has curved edges
(arcs, splines of a CAD model). There gmsh's second-order mesh puts the mid-edge node of every element edge on
a curve onto the curve itself, so the elements follow the drawn boundary to O(h³) instead of cutting its arcs
by chords (a fillet of radius ρ meshed with chords of length h loses a sliver of depth about h²/8ρ all along
it, an error that no higher polynomial order on the same mesh can see). Straight-edged models keep affine
triangles: a quadratic geometry there would only cost time.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from types import FrameType
from typing import Any

import numpy as np
import skfem
from numpy.typing import NDArray
from skfem.mapping import MappingIsoparametric

from ..integrity import StrPath

from ..errors import InputError
from .geometry import Piston

_Handler = Callable[[int, FrameType | None], Any] | int | None
"""A Python signal handler, as `signal.getsignal` returns it."""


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
        n: int = self.mesh.t.shape[1]
        return n

    @property
    def curved(self) -> bool:
        """True for a mesh of quadratic (curved, isoparametric) triangles."""
        return isinstance(self.mesh, CurvedMesh)


CURVE_ELEMENTS = 24
"""Elements per full turn on a curved edge of the model (one per 15° of arc): a 90° fillet gets at least six,
however coarse the size field around it [-]."""


CORNER_SIZE = 0.015
"""Element size at a corner of the model near the gap (the pole edges), relative to the gap height [-]. The
field is singular at a steel corner (|B| ~ d^(λ−1), λ about 2/3 at a right-angled pole edge), and on the
default size rule 90 % of the P3 − P2 error energy sat in the 26 elements around the four pole edges of a
1 mm-gap piston: the flux linkage converged only like h² (0.16 % low at P2) and the pole field with it."""
CORNER_GROWTH = 0.5
"""Growth of the element size per unit distance away from such a corner [-]: geometric grading, a few
layers of elements per decade of distance."""


class CurvedMesh(skfem.MeshTri2):  # type: ignore[misc, unused-ignore]  # scikit-fem ships no type hints (strict)
    """Quadratic triangles (`skfem.MeshTri2`, isoparametric P2 geometry) whose ``element_finder`` works:
    scikit-fem's quadratic meshes have none. Points are located in the straight-sided triangles of the same
    vertices, then, where that triangle or a neighbour has a curved edge, in whichever of them the inverse of
    the quadratic mapping puts them."""

    def _mapping(self) -> _CurvedMapping:
        if not hasattr(self, "_cached_mapping"):
            self._cached_mapping = _CurvedMapping(self, self.elem(), self.bndelem)
        return self._cached_mapping

    def element_finder(self, mapping: Any = None) -> Callable[[NDArray[np.float64], NDArray[np.float64]], Any]:
        mapping = self._mapping() if mapping is None else mapping
        nv = int(self.t.max()) + 1
        straight = skfem.MeshTri(np.ascontiguousarray(self.doflocs[:, :nv]), self.t).element_finder()
        # an element is curved where a mid-edge node lies off the chord's midpoint
        mids = self.doflocs[:, nv + self.t2f]  # (2, 3 edges, elements)
        edges = self.refdom.facets  # the order of t2f's rows
        chord = np.stack([0.5 * (self.doflocs[:, self.t[a]] + self.doflocs[:, self.t[b]]) for a, b in edges], axis=1)
        size = np.linalg.norm(self.doflocs[:, self.t[1]] - self.doflocs[:, self.t[0]], axis=0)
        curved = np.linalg.norm(mids - chord, axis=0).max(axis=0) > 1e-9 * size
        both = self.f2t[:, self.t2f]  # the two elements of each element's facets: (2, 3, elements), -1 outside
        own = np.arange(self.t.shape[1])
        neighbours = np.where(both[0] == own, both[1], both[0])  # (3, elements), -1 on the outline

        def finder(x: NDArray[np.float64], y: NDArray[np.float64]) -> Any:
            cells = straight(x, y)
            for k in range(cells.size):
                near = [int(cells[k]), *(int(c) for c in neighbours[:, cells[k]] if c >= 0)]
                if not curved[near].any():
                    continue
                point = np.array([[x[k]], [y[k]]])
                for c in near:
                    try:
                        local = mapping.invF(point[:, :, None], tind=np.array([c]))[:, 0, 0]
                    except ValueError:  # far outside that element
                        continue
                    if local.min() >= -1e-10 and local.sum() <= 1 + 1e-10:
                        cells[k] = c
                        break
            return cells

        return finder


class _CurvedMapping(MappingIsoparametric):  # type: ignore[misc, unused-ignore]  # skfem has no type hints (strict)
    """The quadratic mapping, with an inverse that works for every element: Newton from the straight-sided
    triangle's (affine) inverse, unclipped. scikit-fem's starts at (0.5, 0.5) and clips to the unit square,
    which fails to converge on strongly curved elements and outside the element."""

    def invF(
        self, x: NDArray[np.float64], tind: Any = None, newton_max_iters: int = 30, newton_tol: float = 1e-10
    ) -> NDArray[np.float64]:
        # (the tolerance is on reference coordinates: round-off of r, z [m] over a 10 µm element is ~1e-12)
        mesh = self.mesh
        tind = np.arange(mesh.t.shape[1]) if tind is None else np.asarray(tind)
        v = mesh.doflocs[:, mesh.t[:, tind]]  # (2, 3 vertices, elements)
        d1, d2 = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
        det = d1[0] * d2[1] - d1[1] * d2[0]
        inverse = np.array([[d2[1], -d2[0]], [-d1[1], d1[0]]]) / det  # (2, 2, elements)
        X: NDArray[np.float64] = np.einsum("ije,jek->iek", inverse, x - v[:, 0][:, :, None])
        for _ in range(newton_max_iters):
            step = np.einsum("ijkl,jkl->ikl", self.invDF(X, tind), x - self.F(X, tind))
            X = X + step
            if np.abs(step).max() < newton_tol:
                return X
        if np.abs(step).max() < 1e-8:  # stalled at the round-off floor of a tiny element
            return X
        raise ValueError(f"the inverse of the curved elements' mapping did not converge in {newton_max_iters} steps")


@contextlib.contextmanager
def gmsh_session() -> Iterator[Any]:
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


def _restore(handlers: dict[int, _Handler]) -> None:
    for signum, handler in handlers.items():
        signal.signal(signum, handler)


def _signal_handlers() -> dict[int, _Handler]:
    """Python's handlers of the termination signals (empty outside the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT) if signal.getsignal(s) is not None}


def mesh_geometry(
    geometry: Piston, mesh_scale: float = 1.0, msh_path: StrPath | None = None, curved: str | bool = "auto"
) -> PistonMesh:
    """Mesh ``geometry`` with triangles: straight-sided ones, or curved (quadratic) ones where the model has
    curved edges.

    Parameters
    ----------
    geometry : Piston
        The design, parametric or from CAD.
    mesh_scale : float
        Factor on all target element sizes (< 1 refines) [-].
    msh_path : str or Path, optional
        Also write the mesh in gmsh's MSH 2.2 format (integer physical tags; readable by GetDP).
    curved : {"auto", True, False}
        Quadratic triangles whose edges on the model's curves follow them: ``"auto"`` when the model has a
        curve that is not a straight line (`CURVE_ELEMENTS` per turn on those), False for straight-sided
        triangles always (chords on arcs; for comparisons), True for quadratic ones always.

    Returns
    -------
    PistonMesh
    """
    start = time.perf_counter()
    with gmsh_session() as gmsh:
        gmsh.option.setNumber("Mesh.Algorithm", 6)  # Frontal-Delaunay: well-shaped triangles
        try:
            geometry.build_gmsh_model(mesh_scale)
            _grade_corners(gmsh, geometry, mesh_scale)
            arcs = _curved_curves(gmsh)
            if arcs:  # resolve the arcs however coarse the size field around them
                gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", CURVE_ELEMENTS)
            gmsh.model.mesh.generate(2)
            quadratic = bool(arcs) if curved == "auto" else bool(curved)
            if quadratic:
                gmsh.model.mesh.setOrder(2)  # mid-edge nodes on the curves they belong to
        except Exception as exc:  # gmsh raises plain Exceptions with its last error
            raise InputError(
                f"gmsh could not build or mesh the design ({exc}); check for parts far thinner than the others",
                source=geometry.source or geometry.name,
            ) from None
        mesh = _to_skfem(gmsh, quadratic)
        if msh_path is not None:
            gmsh.option.setNumber("Mesh.MshFileVersion", 2.2)
            gmsh.write(str(msh_path))
    return PistonMesh(mesh=mesh, seconds=time.perf_counter() - start)


def _grade_corners(gmsh: Any, geometry: Piston, mesh_scale: float) -> None:
    """Refine the mesh towards the model's points near the gap (within a gap height of its inner wall and
    ends: the pole edges, a bridge's corners), from `CORNER_SIZE` × the gap height there, growing by
    `CORNER_GROWTH` per unit distance; combined with the model's own size field by taking the smaller."""
    r_wall, gap = geometry.radius, geometry.gap
    z0, z1 = geometry.gap_extent()
    points = []
    for _, tag in gmsh.model.getEntities(0):
        r, z, _ = gmsh.model.getValue(0, tag, [])
        if 0 < r < r_wall + gap / 2 and z0 - gap <= z <= z1 + gap:
            points.append(tag)
    field_ = gmsh.model.mesh.field
    background = _background_field(field_)
    if not points or background is None:
        return
    h_corner = mesh_scale * CORNER_SIZE * gap
    distance = field_.add("Distance")
    field_.setNumbers(distance, "PointsList", points)
    graded = field_.add("MathEval")
    field_.setString(graded, "F", f"{h_corner!r} + {CORNER_GROWTH!r} * F{distance}")
    capped = field_.add("Min")  # the grading only ever refines: at most the model's own size
    field_.setNumbers(capped, "FieldsList", [background, graded])
    field_.setAsBackgroundMesh(capped)


def _background_field(field_: Any) -> int | None:
    """The model's size field: the one field no other combines (gmsh has no call that returns it)."""
    tags = [int(t) for t in field_.list()]
    used: set[int] = set()
    for tag in tags:
        if field_.getType(tag) in ("Min", "Max"):
            used.update(int(t) for t in field_.getNumbers(tag, "FieldsList"))
    top = [t for t in tags if t not in used]
    return top[0] if len(top) == 1 else None


def _curved_curves(gmsh: Any) -> list[int]:
    """Tags of the model's curves that are not straight lines."""
    return [tag for _, tag in gmsh.model.getEntities(1) if gmsh.model.getType(1, tag) != "Line"]


def _to_skfem(gmsh: Any, quadratic: bool = False) -> skfem.MeshTri:
    """Convert the current gmsh 2-D mesh and its physical groups into a scikit-fem mesh (a `CurvedMesh`
    from a second-order gmsh mesh with ``quadratic``)."""
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    _, elem_tags, elem_nodes = gmsh.model.mesh.getElements(2)
    per = 6 if quadratic else 3
    tri_tags, all_nodes = elem_tags[0], elem_nodes[0].reshape(-1, per)
    tri_nodes = all_nodes[:, :3]
    # Renumber the vertices that triangles use, 0..n-1 (mid-edge nodes are placed by facet below).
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

    subdomains: dict[str, NDArray[np.int64]] = {}
    boundary_edges: dict[str, NDArray[np.int64]] = {}
    for dim, ptag in gmsh.model.getPhysicalGroups():
        name = gmsh.model.getPhysicalName(dim, ptag)
        members: list[Any] = []  # element indices (dim 2) or arrays of edge vertices (dim 1)
        for entity in gmsh.model.getEntitiesForPhysicalGroup(dim, ptag):
            _, etags, enodes = gmsh.model.mesh.getElements(dim, entity)
            if dim == 2:
                members.extend(elem_index[int(e)] for e in etags[0])
            else:  # line elements: their two end vertices (a second-order line's third node is its middle)
                members.append(lookup[enodes[0].reshape(-1, 3 if quadratic else 2)[:, :2]])
        if dim == 2:
            subdomains[name] = np.sort(np.array(members, dtype=np.int64))
        else:
            boundary_edges[name] = np.vstack(members)

    mesh = skfem.MeshTri(p, t)
    if quadratic:
        mesh = _quadratic(mesh, lookup[tri_nodes], xyz[np.searchsorted(tag_sorted, all_nodes[:, 3:].ravel()), :2])
    facet_id = {tuple(f): i for i, f in enumerate(np.sort(mesh.facets, axis=0).T)}
    boundaries = {
        name: np.array([facet_id[tuple(sorted(e))] for e in edges], dtype=np.int64)
        for name, edges in boundary_edges.items()
    }
    return mesh.with_subdomains(subdomains).with_boundaries(boundaries)


def _quadratic(mesh: skfem.MeshTri, vertices: NDArray[np.int64], mid_nodes: NDArray[np.float64]) -> CurvedMesh:
    """The quadratic mesh of ``mesh``'s triangles with gmsh's mid-edge nodes: ``vertices`` (elements × 3) the
    vertex indices of each triangle in gmsh's order, ``mid_nodes`` (elements × 3, 2) [m] the nodes on its edges
    (0, 1), (1, 2), (2, 0) (scikit-fem sorts each triangle's vertices, so they are matched by facet)."""
    nv: int = mesh.p.shape[1]
    doflocs = np.zeros((2, nv + mesh.facets.shape[1]))
    doflocs[:, :nv] = mesh.p

    def key(a: NDArray[np.int64], b: NDArray[np.int64]) -> NDArray[np.int64]:
        return np.minimum(a, b) * nv + np.maximum(a, b)

    facet_keys = key(mesh.facets[0], mesh.facets[1])
    order = np.argsort(facet_keys)
    mids = mid_nodes.reshape(-1, 3, 2)
    for k, (a, b) in enumerate(((0, 1), (1, 2), (2, 0))):
        facet = order[np.searchsorted(facet_keys, key(vertices[:, a], vertices[:, b]), sorter=order)]
        doflocs[:, nv + facet] = mids[:, k].T  # scikit-fem numbers P2 facet dofs after the vertices, by facet
    # An element whose Jacobian changes sign is folded over: it happens in the cusp where an arc meets a line
    # tangentially (a fillet's end against the gap's straight wall: three 20 um elements of the filleted test
    # piston, sagitta 5e-8 m against a thickness below 1e-8 m). Their edges are straightened (the chord's
    # midpoint), which moves the boundary by that sagitta there; checked at the nodes and centroid.
    nodes = np.array([[0, 1, 0, 0.5, 0.5, 0, 1 / 3], [0, 0, 1, 0, 0.5, 0.5, 1 / 3]])
    chords = np.stack([0.5 * (mesh.p[:, mesh.t[a]] + mesh.p[:, mesh.t[b]]) for a, b in mesh.refdom.facets], axis=1)
    for _ in range(3):
        curved = CurvedMesh(doflocs, mesh.t)
        det = curved._mapping().detDF(nodes)  # (elements, points)
        folded = np.flatnonzero(det.min(axis=1) * det.max(axis=1) <= 0)
        if not folded.size:
            return curved
        doflocs = doflocs.copy()
        doflocs[:, nv + mesh.t2f[:, folded]] = chords[:, :, folded]
    raise InputError(
        f"{folded.size} curved elements of the mesh stay folded over after straightening (an arc much tighter "
        "than the elements around it); refine the mesh (mesh_scale) or soften the arc"
    )
