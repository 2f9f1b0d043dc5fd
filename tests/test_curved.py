"""Curved boundaries and the flux linkage's accuracy (issue 24, items 4 and 5).

A CAD piston with rounded pole edges (tests/data/filleted-cad.geo: quarter-circle fillets of 0.5, 1, 1.5 and
2 mm at the four pole corners along the gap) is meshed with quadratic, isoparametric triangles whose edges on
the arcs follow them; straight-edged models keep affine triangles. Reference values: closed-form areas of the
drawing, linear functions (which isoparametric P2 reproduces exactly), and P3 solves on finer meshes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import skfem

from mrdesign.magnetics.geometry import PistonGeometry, load_piston
from mrdesign.magnetics.mesh import CurvedMesh, mesh_geometry
from mrdesign.magnetics.piston import PistonModel

DATA = Path(__file__).parent / "data"
FILLETS_M = (0.0005, 0.001, 0.0015, 0.002)  # the radii drawn in filleted-cad.geo
R, POLE, NECK, COIL = 0.016, 0.006, 0.012, 0.010  # pole radius, pole length, neck radius, coil length there


@pytest.fixture(scope="module")
def filleted():
    return load_piston(DATA / "filleted-cad.toml")


def _areas(mesh):
    basis = skfem.Basis(mesh, skfem.ElementTriP2(), intorder=4)
    return {name: float(basis.dx[elems].sum()) for name, elems in mesh.subdomains.items()}


def test_curved_elements_follow_the_fillets(filleted):
    # areas against the drawing's closed form: each fillet rounds off (1 - pi/4) rho^2 of a pole corner
    rounded = sum((1 - math.pi / 4) * rho**2 for rho in FILLETS_M)
    core = 2 * R * POLE + NECK * COIL - rounded
    curved = mesh_geometry(filleted)
    chords = mesh_geometry(filleted, curved=False)
    assert curved.curved and isinstance(curved.mesh, CurvedMesh) and not chords.curved
    a, b = _areas(curved.mesh), _areas(chords.mesh)
    # measured: curved 1.2e-5 and 6e-8, chords 2.0e-2 and 1.1e-4 (a coarse survey mesh's 0.36)
    assert a["fillets"] == pytest.approx(rounded, rel=1e-4)
    assert a["core"] == pytest.approx(core, rel=1e-6)
    assert abs(b["fillets"] / rounded - 1) > 5e-3
    # the mid-edge nodes of the edges between the core and the fillets lie on the arcs: at rho from the centre
    mesh = curved.mesh
    region = np.full(mesh.t.shape[1], -1)
    region[mesh.subdomains["core"]], region[mesh.subdomains["fillets"]] = 0, 1
    left, right = mesh.f2t
    arc = (right >= 0) & (region[left] >= 0) & (region[np.maximum(right, 0)] >= 0)
    arc &= region[left] != region[np.maximum(right, 0)]
    mids = mesh.doflocs[:, mesh.t.max() + 1 + np.flatnonzero(arc)]
    za, zb, zc, zd = -0.011, -0.005, 0.005, 0.011  # the pole faces' ends; fillet centres at rho from both sides
    centres = [(R - FILLETS_M[0], za + FILLETS_M[0]), (R - FILLETS_M[1], zb - FILLETS_M[1])]
    centres += [(R - FILLETS_M[2], zc + FILLETS_M[2]), (R - FILLETS_M[3], zd - FILLETS_M[3])]
    distance = np.min([np.abs(np.hypot(mids[0] - r, mids[1] - z) - rho) for (r, z), rho in zip(centres, FILLETS_M)], 0)
    assert mids.shape[1] >= 4 * 6  # CURVE_ELEMENTS: at least six edges on a quarter circle
    # on the arcs to round-off, but for the few edges straightened in the cusps where an arc meets the gap's wall
    # tangentially (folded elements otherwise; measured: 3 edges, 4.8e-8 m off)
    assert np.sum(distance > 1e-9 * R) <= 4
    assert distance.max() < 1e-7


def test_straight_models_keep_affine_triangles(default_geometry):
    # isoparametric elements only where a curve needs them: a parametric piston costs what it did
    mesh = mesh_geometry(default_geometry).mesh
    assert type(mesh) is skfem.MeshTri
    assert PistonModel(default_geometry, order=1).solver.basis.mapping.__class__.__name__ == "MappingAffine"


def test_points_are_found_in_curved_elements(filleted):
    # linear functions are reproduced exactly by isoparametric P2: probing one at points in the curved
    # elements' bulges (between the chord and the arc) gives its value only if the right element is found
    mesh = mesh_geometry(filleted).mesh
    basis = skfem.Basis(mesh, skfem.ElementTriP2())
    nv = mesh.t.max() + 1
    p = mesh.doflocs
    chords = np.stack([0.5 * (p[:, mesh.t[a]] + p[:, mesh.t[b]]) for a, b in ((0, 1), (1, 2), (0, 2))], axis=1)
    bulge = np.linalg.norm(p[:, nv + mesh.t2f] - chords, axis=0)  # (3 edges, elements)
    edge, elems = np.nonzero(bulge > 1e-9)
    assert elems.size > 20
    # the reference point 95 % of the way from the centroid to the curved edge's middle
    middles = np.array([[0.5, 0.0], [0.5, 0.5], [0.0, 0.5]])[edge]
    local = (0.05 / 3 + 0.95 * middles).T
    points = np.array([basis.mapping.F(local[:, [k], None], tind=np.array([e]))[:, 0, 0] for k, e in enumerate(elems)])
    f = lambda r, z: 3.0 * r - 2.0 * z + 0.01  # noqa: E731
    dofs = f(*p)  # P2 Lagrange dofs sit at the doflocs
    assert basis.probes(points.T) @ dofs == pytest.approx(f(*points.T), abs=1e-12)


def test_curved_field_error_is_bounded_by_its_estimate(filleted):
    # coarse meshes (mesh_scale 2) against P3 on the default mesh: the P3-on-the-same-mesh estimate bounds the
    # error of the curved P2 solve, in pole |B| and in the flux linkage; cut by chords, the error is larger.
    # Measured at 1 A, relative: curved pole errors -9.2e-6 / -2.0e-6 (estimates 2.1e-5 / 1.0e-5), flux linkage
    # -2.3e-5 (5.5e-5); chords -5.0e-4 / -6.1e-4 (estimates 3.3e-5 / 2.1e-5: blind to the geometry), -7.4e-4.
    reference = PistonModel(filleted, order=3).solve(1.0)
    curved = PistonModel(filleted, mesh_scale=2.0).solve(1.0, error_estimate=True)
    chords = PistonModel(filleted, mesh_scale=2.0, curved=False).solve(1.0, error_estimate=True)
    for pole, ref in zip(curved.poles, reference.poles):
        assert abs(pole.mean_B_T - ref.mean_B_T) <= pole.mean_B_error_T
    assert abs(curved.flux_linkage_Wb - reference.flux_linkage_Wb) <= curved.flux_linkage_error_Wb
    chord_error = max(abs(p.mean_B_T / r.mean_B_T - 1) for p, r in zip(chords.poles, reference.poles))
    curved_error = max(abs(p.mean_B_T / r.mean_B_T - 1) for p, r in zip(curved.poles, reference.poles))
    assert chord_error > 2 * curved_error, (chord_error, curved_error)


def test_flux_linkage_of_a_straight_piston_converges_at_the_pole_edges():
    # the mesh is graded towards the pole edges (where the field is singular): P2 on the default mesh rule
    # within 0.05 % of P3 on a mesh refined 1.4x, the estimate at or above the difference. Measured -8.9e-5 /
    # -1.4e-5 at 0.25 / 1 A (estimates 1.8e-4 / 3.4e-5; before the grading -1.6e-3 / -9.3e-4). The reference
    # is itself 1.7e-5 / 2.9e-7 from the Richardson-extrapolated P3 at 0.7/0.5/0.35 (benchmarks/refinement.py).
    g = PistonGeometry.from_toml(DATA / "rd1005-1mm-gap.toml")
    reference = PistonModel(g, order=3, mesh_scale=0.7)
    default = PistonModel(g)
    for current in (0.25, 1.0):
        result = default.solve(current, error_estimate=True)
        exact = reference.solve(current).flux_linkage_Wb
        true = abs(result.flux_linkage_Wb - exact)
        assert true <= 5e-4 * exact, (current, true / exact)
        assert true <= result.flux_linkage_error_Wb, (current, true / exact, result.flux_linkage_error_Wb / exact)
