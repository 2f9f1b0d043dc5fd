"""Reads one CAD model in a process of its own (started by `mrdesign.magnetics.cad_import`; not imported).

Usage: ``python cad_worker.py MODEL CPU_SECONDS MEMORY_BYTES``, run in an empty folder that holds only the copy of
the model and ``points.json`` (faces named by a point inside them). It limits its own CPU time, memory and file
sizes first, then reads the model with gmsh (OpenCASCADE for STEP/IGES/BREP: healed, fragmented so that touching
parts share their edges, the length unit taken from the file and converted to metres), checks that the named
surfaces tile one connected domain, and writes the flattened model (``model.xao``: BREP geometry with its named
groups; ``model.geo_unrolled`` for a built-in-kernel .geo) and ``result.json`` (the survey, or the error). It
imports nothing of mrdesign, so it starts fast and the package's state is out of the model's reach.
"""

import json
import re
import sys
from typing import Any

Named = dict[str, list[int]]
"""Named surfaces of the model: region name -> gmsh surface tags."""


def _limit(cpu_seconds: int, memory_bytes: int) -> None:
    try:
        import resource
    except ImportError:  # not POSIX: the wall-clock timeout of the parent still holds
        return
    for kind, value in (
        (resource.RLIMIT_CPU, cpu_seconds),
        (resource.RLIMIT_AS, memory_bytes),
        (resource.RLIMIT_FSIZE, 512 * 2**20),  # no file the model could write may fill the disk
        (resource.RLIMIT_CORE, 0),
    ):
        try:
            resource.setrlimit(kind, (value, value))
        except (ValueError, OSError):
            pass


class ModelError(Exception):
    """A problem of the model, reported to the parent as an input error (``field`` names the design key)."""

    def __init__(self, message: str, field: str | None = None):
        super().__init__(message)
        self.field = field


def _load(gmsh: Any, model: str, points: dict[str, list[list[float]]]) -> Named:
    """Read the model; return the named surfaces (name -> surface tags), made 2-D physical groups. ``points``
    names the faces of a STEP/IGES/BREP model that contain them (name -> list of (r, z) [m])."""
    if model.lower().endswith(".geo"):
        try:
            gmsh.merge(model)
        except Exception as exc:
            raise ModelError(f"gmsh could not read the model: {exc}") from None
        from_geo: Named = {}
        for dim, tag in gmsh.model.getPhysicalGroups(2):
            from_geo[gmsh.model.getPhysicalName(dim, tag)] = [
                int(t) for t in gmsh.model.getEntitiesForPhysicalGroup(dim, tag)
            ]
        _check_disjoint(from_geo)
        return from_geo
    gmsh.option.setNumber("Geometry.OCCImportLabels", 1)
    gmsh.option.setString("Geometry.OCCTargetUnit", "M")  # OCC converts from the unit the file states
    try:
        gmsh.model.occ.importShapes(model)
        gmsh.model.occ.synchronize()
    except Exception as exc:
        raise ModelError(f"OpenCASCADE could not read the model: {exc}") from None
    surfaces = gmsh.model.getEntities(2)
    if not surfaces:
        raise ModelError("the model has no surfaces (draw the r-z half plane as faces)")
    # heal (small edges, degenerate faces), then fragment: parts that touch get shared edges, overlaps are cut
    gmsh.model.occ.healShapes(sewFaces=False, makeSolids=False)
    gmsh.model.occ.synchronize()
    surfaces = gmsh.model.getEntities(2)
    labels = {t: gmsh.model.getEntityName(2, t).split("/")[-1] for _, t in surfaces}  # as healing left them
    if len(surfaces) > 1:
        _, pieces = gmsh.model.occ.fragment(surfaces[:1], surfaces[1:])
        gmsh.model.occ.synchronize()
    else:
        pieces = [surfaces]
    owners: dict[int, set[str]] = {}
    for (_, tag), out in zip(surfaces, pieces):
        for _, piece in out:
            owners.setdefault(piece, set()).add(labels.get(tag, ""))
    named: Named = {}
    for name, where in points.items():
        for r, z in where:
            inside = [t for t, _ in owners.items() if gmsh.model.isInside(2, t, [r, z, 0.0])]
            if len(inside) != 1:
                why = "lies in no face of the model" if not inside else "lies on an edge between faces"
                raise ModelError(f"the point ({r:g}, {z:g}) m {why}", field=f"model.points.{name}")
            owners[inside[0]] = {name}  # the design's word over the file's label
    for piece, names in sorted(owners.items()):
        names.discard("")
        if len(names) > 1:
            area = gmsh.model.occ.getMass(2, piece)
            raise ModelError(
                f"the surfaces {sorted(names)} overlap (a common area of {area:.3g} m^2): every point of the "
                "model must belong to one named surface",
                field="regions",
            )
        if names:
            named.setdefault(names.pop(), []).append(piece)
    for name, tags in named.items():
        gmsh.model.addPhysicalGroup(2, tags, name=name)
    return named


def _check_disjoint(named: Named) -> None:
    seen: dict[int, str] = {}
    for name, tags in named.items():
        for tag in tags:
            if tag in seen and seen[tag] != name:
                raise ModelError(f"surface {tag} is in both {seen[tag]!r} and {name!r}", field="regions")
            seen[tag] = name


def _check_domain(gmsh: Any, named: Named) -> None:
    """One connected domain, every surface named: else the field is wrong without any error."""
    surfaces = [t for _, t in gmsh.model.getEntities(2)]
    if not surfaces:
        raise ModelError("the model has no surfaces")
    if not named:
        raise ModelError(
            "the model has no named surfaces (Physical Surface in a .geo; part labels or [model.points] for "
            "STEP/IGES/BREP)"
        )
    in_group = {t for tags in named.values() for t in tags}
    unnamed = [t for t in surfaces if t not in in_group]
    if unnamed:
        raise ModelError(
            f"{len(unnamed)} surface(s) of the model belong to no named region (surface tags {unnamed[:10]}): "
            "name every surface, the air around the piston too",
            field="regions",
        )
    # connected through shared edges (union-find over the surfaces)
    parent = {t: t for t in surfaces}

    def root(t: int) -> int:
        while parent[t] != t:
            parent[t] = parent[parent[t]]
            t = parent[t]
        return t

    by_curve: dict[int, int] = {}
    for t in surfaces:
        for _, c in gmsh.model.getBoundary([(2, t)], combined=False, oriented=False):
            other = by_curve.setdefault(abs(c), t)
            parent[root(t)] = root(other)
    parts: dict[int, set[str]] = {}
    for name, tags in named.items():
        for t in tags:
            parts.setdefault(root(t), set()).add(name)
    if len(parts) > 1:
        listed = "; ".join(", ".join(sorted(p)) for p in sorted(parts.values(), key=sorted))
        raise ModelError(
            f"the model is {len(parts)} separate parts that share no edge ({listed}): the field would stop at "
            "every gap between them; draw the parts touching (fragmented, with shared interfaces)",
            field="regions",
        )


def _survey(gmsh: Any, named: Named) -> dict[str, dict[str, Any]]:
    """Bounding box (r0, r1, z0, z1) [m], area [m^2] and area-weighted mean radius [m] of each named region,
    from a coarse default mesh (straight edges: the box is exact; OCC's own boxes carry a tolerance)."""
    import numpy as np

    # mesh sizes the model asks for (at its points, or an option the scan did not see) do not rule the survey
    for option, value in (
        ("Mesh.MeshSizeFromPoints", 0),
        ("Mesh.MeshSizeFromCurvature", 0),
        ("Mesh.MeshSizeExtendFromBoundary", 1),
        ("Mesh.MeshSizeMin", 0),
        ("Mesh.MeshSizeMax", 1e22),
        ("Mesh.MeshSizeFactor", 1),
        ("Mesh.Algorithm", 6),
    ):
        gmsh.option.setNumber(option, value)
    gmsh.model.mesh.generate(2)
    node_tags, xyz, _ = gmsh.model.mesh.getNodes()
    index = np.zeros(int(node_tags.max()) + 1, dtype=np.int64)
    index[node_tags] = np.arange(node_tags.size)
    xy = xyz.reshape(-1, 3)[:, :2]
    found: dict[str, dict[str, Any]] = {}
    for name, tags in named.items():
        area = moment = 0.0
        corners = []
        for tag in tags:
            for etype, nodes in zip(*gmsh.model.mesh.getElements(2, tag)[::2]):
                n = gmsh.model.mesh.getElementProperties(etype)[3]
                p = xy[index[nodes.astype(np.int64)].reshape(-1, n)[:, :3]]
                d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
                a = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
                area += a.sum()
                moment += (a * p[:, :, 0].mean(axis=1)).sum()
                corners.append(p.reshape(-1, 2))
        if not corners or area <= 0:
            raise ModelError(f"the region {name!r} has no area", field="regions")
        pts = np.concatenate(corners)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        found[name] = {
            "box": [float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])],
            "area": float(area),
            "mean_radius": float(moment / area),
        }
    return found


def main(argv: list[str]) -> int:
    model, cpu_seconds, memory_bytes = argv[1], int(argv[2]), int(argv[3])
    with open("points.json") as fh:
        points = json.load(fh)
    _limit(cpu_seconds, memory_bytes)
    import gmsh

    result: dict[str, Any] = {"ok": False, "error": "the reader stopped without a result", "field": None, "line": None}
    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("model")
        named = _load(gmsh, model, points)
        if gmsh.model.getEntities(3):
            raise ModelError("the model has volumes: draw the r-z half plane (r = x, z = y) as surfaces")
        _check_domain(gmsh, named)
        # OpenCASCADE models as BREP with their groups; built-in-kernel ones as gmsh's flattened script
        flat = "model.xao" if gmsh.model.occ.getEntities(2) else "model.geo_unrolled"
        gmsh.write(flat)
        result = {"ok": True, "flat": flat, "surfaces": _survey(gmsh, named)}
    except ModelError as exc:
        result = {"ok": False, "error": str(exc), "field": exc.field}
    except Exception as exc:  # gmsh raises plain Exceptions with its last error
        result = {"ok": False, "error": f"gmsh failed on the model: {exc}", "field": None}
    finally:
        gmsh.finalize()
    if not result["ok"]:
        line = re.search(r"line (\d+)", result["error"])
        result["line"] = int(line.group(1)) if line else None
    with open("result.json", "w") as fh:
        json.dump(result, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
