"""Every piston topology of the widened parametric family, checked against independent references.

Topologies (all R 16 mm, gap 1 mm, coil depth 4 mm unless said): a 0.5 mm flux bridge over the coil (the
piston of issue 10: poles 6 mm, coil 10 mm), two coils in series (poles 5/8/5 mm, coils 8 mm, no rod),
0.8 mm pole chamfers, a through-rod (rod both sides, 7 mm radius), steel (AISI 1010) end flanges, and a
steel-filled bore (AISI 1010 beyond the piston); three coils (200/300/250 turns) for the sign pattern.

(a) GetDP on the same mesh (tests/getdp_support.py; skipped when getdp is absent), P2 in both codes, mesh
    scale 3 (2 300-2 900 triangles, to keep the run short). Measured |GetDP/mrdesign − 1| (GetDP 3.2.0):

    ===============  ============================  ==============================================
    topology         linear (steel 1000, fluid 5)  nonlinear at 1 A (mrdesign's curves resampled)
                     mean|B|   B̄r      λ, W        mean|B|   B̄r      λ
    ===============  ============================  ==============================================
    bridge           1.8e-5   1.1e-5   1.8e-6      3.2e-5   2.1e-5   8.7e-7   (bridge 1.77 T mean)
    two coils        2.2e-5   8.4e-6   2.4e-5      1.1e-5   8.7e-6   4.4e-6
    chamfer          3.3e-5   1.9e-5   1.2e-4      2.7e-5   1.4e-5   7.8e-5
    through-rod      1.8e-5   1.6e-6   3.5e-5      1.8e-5   5.9e-6   5.4e-6
    steel flanges    1.4e-4   1.3e-4   1.1e-4      2.2e-4   2.1e-4   4.2e-5
    steel bore       1.7e-5   5.3e-7   2.7e-5      1.7e-5   5.2e-6   1.3e-5
    ===============  ============================  ==============================================

    Tolerances 5e-4 on the pole figures and 3e-4 on λ and W (2-3x the largest measured; the chamfer's
    45° edges are straight in (r, z) for mrdesign but in (r², z) for GetDP, hence its larger λ difference),
    ten times below the P1 differences of the two codes (2e-3 to 5e-3, different spaces), so a wrong source,
    sign, turn count, region material or pole-gap weighting fails. Each code's W = λI/2 to 1e-9.
    Reproduce every number of this docstring with ``python tests/test_fem_topologies.py``.

(b) Signs and symmetry (mrdesign, P1 on coarse meshes): with coil 1 wound along +e_φ the poles alternate
    −, +, −, + (outward flux positive), reversing the current reverses every flux, and a mirror-symmetric
    design gives mirror-equal poles (measured 6e-6 to 4e-4 apart on the unsymmetric meshes; tolerance 1e-3).
    The middle pole of a two-coil piston carries the flux of both outer ones, opposite in sign, up to what
    leaks from the piston's ends into the bore: −Φ2/(Φ1 + Φ3) − 1 is 0.023 with an air-filled bore and no
    flanges, 0.085 with flanges, 0.136 with fluid in the bore and 0.176 with a steel bore (nonlinear, 1 A) —
    the test asks for < 0.04 on the first and that order.

(c) Linear iron: W = λ I / 2 and L_incremental = L_secant to 1e-9 (they are computed independently: the
    energy from |B|, λ from the coil sources with their winding senses); Ampère's law around every coil with
    near-ideal steel (μr 1e6, fluid 5): Σ ∫H dr across the pole gaps on either side of the coil = ± N I,
    measured within 1.1e-4 to 2.6e-4 of N I (P2, mesh scale 2; tolerance 1e-3) for every coil of the 1-, 2-
    and 3-coil pistons (the latter with 200/300/250 turns); the flux over each pole face against the
    ideal-gap permeance 2π μ μ0 L / ln(r_o / r_i) times that gap's own drop: 0.983-0.993 (the field sags
    at mid-gap near the face edges), asked to lie in (0.96, 1.0). Flux balance of the poles (nonlinear, 1 A,
    P1, mesh scale 2): |Σ Φ_k| / max |Φ_k| measured 6.7e-3 (bridge), 7.0e-3 (chamfer; both: the rod on one
    side only), 6.8e-2 (steel flanges: flux leaves by the flanges), 6e-6 and 1.4e-4 for the mirror-symmetric
    through-rod and steel-bore pistons; tolerances 1.5e-2, 1.5e-2, 0.1, 1e-3, 1e-3.

(d) Accuracy of the default solve (P2, mesh_scale 1): its error estimate, times 2.5, within the issue's 0.2 %
    for every topology at 1 A (fast); under ``-m slow``, the refinement study itself: the default against P3
    at mesh_scale 0.5, within 0.2 %, and the true error within 2.5x the estimate. The full study, four other
    pistons at five currents, is benchmarks/accuracy.py (results/fem/accuracy.md).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import getdp_support as gs  # noqa: E402

from mrdesign.magnetics.geometry import PistonGeometry  # noqa: E402
from mrdesign.magnetics.fields import element_fields, flux_density_at  # noqa: E402
from mrdesign.magnetics.piston import PistonModel  # noqa: E402
from mrdesign.magnetics.mesh import mesh_geometry  # noqa: E402

MU0 = 4e-7 * np.pi
STEELS = {**PistonGeometry().materials}
BASE = dict(radius=0.016, gap=0.001, pole_lengths=(0.006, 0.006), coil_length=0.010, coil_depth=0.004)
TWO = dict(BASE, pole_lengths=(0.005, 0.008, 0.005), coil_length=0.008)

TOPOLOGIES = {
    "bridge": PistonGeometry(**BASE, bridge_thickness=0.0005, name="bridge"),
    "two_coils": PistonGeometry(**TWO, rod_sides="none", name="two-coils"),
    "chamfer": PistonGeometry(**BASE, chamfer=0.0008, name="chamfer"),
    "through_rod": PistonGeometry(**dict(BASE, rod_radius=0.007), rod_sides="both", name="through-rod"),
    "steel_flanges": PistonGeometry(**BASE, materials={**STEELS, "flange": "AISI 1010"}, name="steel-flanges"),
    "steel_bore": PistonGeometry(**BASE, materials={**STEELS, "chamber": "AISI 1010"}, name="steel-bore"),
}
THREE_COILS = PistonGeometry(
    **dict(TWO, pole_lengths=(0.005, 0.008, 0.008, 0.005)), rod_sides="none", turns=(200, 300, 250), name="three-coils"
)

GETDP_SCALE = 3.0
GETDP_TOL = {"mean_B": 5e-4, "flux_Br": 5e-4, "lambda": 3e-4}
CURRENT = 1.0  # A

needs_getdp = pytest.mark.skipif(gs.getdp_executable() is None, reason="getdp not installed (apt-get install -y getdp)")


def rel(a, b):
    return np.abs(np.asarray(a, dtype=float) / np.asarray(b, dtype=float) - 1.0)


def pole_arrays(result):
    return (
        np.array([p.mean_B_T for p in result.poles]),
        np.array([p.flux_Br_T for p in result.poles]),
        np.array([p.flux_Wb for p in result.poles]),
    )


def alternating(values):
    """Signs −, +, −, ... from the lowest pole (coil 1 wound along +e_φ)."""
    return all(np.sign(v) == (-1) ** (k + 1) for k, v in enumerate(values))


@pytest.fixture(scope="module", autouse=True)
def _linear_test_materials():
    # the linear reference materials are unphysical on purpose (see getdp_support.linear_geometry)
    with gs.unphysical_linear_materials():
        yield


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("topologies")


@pytest.fixture(scope="module")
def getdp_mesh(folder):
    """One MSH 2.2 mesh per topology, at GETDP_SCALE, written on first use."""
    cache = {}

    def get(name):
        if name not in cache:
            msh = folder / f"{name}.msh"
            cache[name] = (mesh_geometry(TOPOLOGIES[name], mesh_scale=GETDP_SCALE, msh_path=msh), msh)
        return cache[name]

    return get


def check_same_mesh(model, piston_mesh):
    mesh = model.piston_mesh.mesh
    assert np.array_equal(mesh.p, piston_mesh.mesh.p) and np.array_equal(mesh.t, piston_mesh.mesh.t)


# --- (a) GetDP on the same mesh ------------------------------------------------------------------------------
@needs_getdp
@pytest.mark.parametrize("name", TOPOLOGIES)
def test_linear_matches_getdp(name, getdp_mesh, folder):
    """Steel μr 1000, fluid μr 5 (linear_geometry: material files mrdesign reads like any user's)."""
    g = TOPOLOGIES[name]
    pm, msh = getdp_mesh(name)
    model = PistonModel(gs.linear_geometry(g, folder / "linear"), order=2, mesh_scale=GETDP_SCALE)
    check_same_mesh(model, pm)
    md = model.solve(CURRENT)
    gd = gs.run_piston(g, msh, CURRENT, case="linear", order=2)
    mean_b, flux_br, _ = pole_arrays(md)
    assert alternating(flux_br) and alternating(gd.flux_Br_T), (flux_br, gd.flux_Br_T)
    assert np.all(rel(gd.mean_B_T, mean_b) < GETDP_TOL["mean_B"]), (mean_b, gd.mean_B_T)
    assert np.all(rel(gd.flux_Br_T, flux_br) < GETDP_TOL["flux_Br"]), (flux_br, gd.flux_Br_T)
    assert rel(gd.flux_linkage_Wb, md.flux_linkage_Wb) < GETDP_TOL["lambda"]
    assert rel(gd.energy_J, md.energy_J) < GETDP_TOL["lambda"]
    assert gd.energy_J == pytest.approx(0.5 * gd.flux_linkage_Wb * CURRENT, rel=1e-9)
    for coil, r_integral in gd.coil_r_integral.items():  # GetDP's axisymmetric measure on each coil
        k = int(coil.split("_")[1]) - 1
        r_out, r_in = g.radius - g.bridge_thickness, g.radius - g.coil_depths[k]
        assert r_integral == pytest.approx(0.5 * (r_out**2 - r_in**2) * g.coil_lengths[k], rel=1e-10)


@needs_getdp
@pytest.mark.parametrize("name", TOPOLOGIES)
def test_nonlinear_matches_getdp(name, getdp_mesh):
    """The design's B-H curves at 1 A; GetDP gets mrdesign's interpolated curves densely resampled, so the
    comparison is of the solvers (the raw-table comparison is in test_getdp_crosscheck.py)."""
    g = TOPOLOGIES[name]
    pm, msh = getdp_mesh(name)
    model = PistonModel(g, order=2, mesh_scale=GETDP_SCALE)
    check_same_mesh(model, pm)
    md = model.solve(CURRENT)
    gd = gs.run_piston(g, msh, CURRENT, case="resampled", order=2)
    assert gd.raw.residuals[-1] <= 1e-10
    mean_b, flux_br, _ = pole_arrays(md)
    assert alternating(flux_br) and alternating(gd.flux_Br_T)
    assert np.all(rel(gd.mean_B_T, mean_b) < GETDP_TOL["mean_B"]), (mean_b, gd.mean_B_T)
    assert np.all(rel(gd.flux_Br_T, flux_br) < GETDP_TOL["flux_Br"]), (flux_br, gd.flux_Br_T)
    assert rel(gd.flux_linkage_Wb, md.flux_linkage_Wb) < GETDP_TOL["lambda"]
    if name == "bridge":  # the comparison covers a saturated bridge: mean 1.77 T, largest element 2.15 T
        b = element_fields(md.solution)["B_abs_T"]
        elems, w = model.piston_mesh.mesh.subdomains["bridge"], md.solution.solver.weight.sum(axis=1)
        assert np.sum(b[elems] * w[elems]) / np.sum(w[elems]) > 1.6 and b[elems].max() > 2.0


@needs_getdp
def test_cad_piston_matches_getdp(folder):
    """The harness takes any piston: the shipped CAD design (bridge-cad.geo, named surfaces, a coil surface
    'winding', pole gaps 'gap_lower'/'gap_upper' that are material regions themselves). Measured at mesh
    scale 3 (1 841 triangles), 1 A: mean |B| 4.4e-5, B̄r 3.5e-5, λ 8.1e-6."""
    from mrdesign.magnetics.geometry import load_piston

    g = load_piston("bridge-cad")
    msh = folder / "bridge-cad.msh"
    pm = mesh_geometry(g, mesh_scale=GETDP_SCALE, msh_path=msh)
    model = PistonModel(g, order=2, mesh_scale=GETDP_SCALE)
    check_same_mesh(model, pm)
    md = model.solve(CURRENT)
    gd = gs.run_piston(g, msh, CURRENT, case="resampled", order=2)
    mean_b, flux_br, _ = pole_arrays(md)
    assert alternating(flux_br) and alternating(gd.flux_Br_T)
    assert np.all(rel(gd.mean_B_T, mean_b) < GETDP_TOL["mean_B"]), (mean_b, gd.mean_B_T)
    assert np.all(rel(gd.flux_Br_T, flux_br) < GETDP_TOL["flux_Br"]), (flux_br, gd.flux_Br_T)
    assert rel(gd.flux_linkage_Wb, md.flux_linkage_Wb) < GETDP_TOL["lambda"]


# --- (b) signs and symmetry ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "geometry", [TOPOLOGIES["bridge"], TOPOLOGIES["two_coils"], THREE_COILS], ids=["one", "two", "three"]
)
def test_pole_fluxes_alternate_and_reverse_with_the_current(geometry):
    model = PistonModel(geometry, order=1, mesh_scale=2.0)
    up, down = model.solve(CURRENT), model.solve(-CURRENT)
    _, _, flux_up = pole_arrays(up)
    _, _, flux_down = pole_arrays(down)
    assert len(flux_up) == geometry.n_coils + 1
    assert alternating(flux_up), flux_up
    assert up.core_flux_Wb > 0  # coil 1 along +e_φ drives its flux up the core
    np.testing.assert_allclose(flux_down, -flux_up, rtol=1e-9)
    np.testing.assert_allclose([p.mean_B_T for p in down.poles], [p.mean_B_T for p in up.poles], rtol=1e-9)
    assert down.flux_linkage_Wb == pytest.approx(-up.flux_linkage_Wb, rel=1e-9)


def two_coil_balance(**changes):
    g = TOPOLOGIES["two_coils"].replace(**changes)
    res = PistonModel(g, order=1, mesh_scale=2.0).solve(CURRENT)
    mean_b, _, flux = pole_arrays(res)
    return mean_b, flux, -flux[1] / (flux[0] + flux[2]) - 1


def test_two_coils_middle_pole_carries_the_outer_ones():
    """Φ2 = −(Φ1 + Φ3) up to the flux that leaves by the piston's ends, which grows with the permeance
    beyond them: air bore without flanges < with flanges < fluid bore < steel bore."""
    leak = {}
    for label, changes in (
        ("air, no flange", dict(flange_length=0.0, materials={**STEELS, "chamber": "air"})),
        ("air", dict(materials={**STEELS, "chamber": "air"})),
        ("fluid", {}),
        ("steel", dict(materials={**STEELS, "chamber": "AISI 1010"})),
    ):
        mean_b, flux, leak[label] = two_coil_balance(**changes)
        assert flux[0] < 0 < flux[1] and flux[2] < 0
        # mirror-symmetric design: outer poles mirror-equal (the mesh is not symmetric)
        assert abs(flux[0] / flux[2] - 1) < 1e-3 and abs(mean_b[0] / mean_b[2] - 1) < 1e-3, (flux, mean_b)
    values = list(leak.values())
    assert 0 < values[0] < 0.04, leak
    assert values == sorted(values), leak


@pytest.mark.parametrize("name", ["through_rod", "steel_bore"])
def test_mirror_symmetric_single_coil(name):
    res = PistonModel(TOPOLOGIES[name], order=1, mesh_scale=2.0).solve(CURRENT)
    mean_b, _, flux = pole_arrays(res)
    assert abs(flux[0] / flux[1] + 1) < 1e-3, flux
    assert abs(mean_b[0] / mean_b[1] - 1) < 1e-3, mean_b


# --- (c) linear iron and flux balance ------------------------------------------------------------------------
ALL = {**TOPOLOGIES, "three_coils": THREE_COILS}


@pytest.mark.parametrize("name", ALL)
def test_linear_energy_equals_half_flux_linkage_times_current(name, folder):
    g = gs.linear_geometry(ALL[name], folder / "linear")
    res = PistonModel(g, order=1, mesh_scale=2.0).solve(CURRENT)
    assert res.energy_J == pytest.approx(0.5 * res.flux_linkage_Wb * CURRENT, rel=1e-9)
    assert res.inductance_incremental_H == pytest.approx(res.inductance_secant_H, rel=1e-9)
    assert res.flux_linkage_Wb > 0


def gap_drops(geometry, result, mu_fluid, n=2001):
    """∫ H_r dr across the gap at the middle of each pole face [A] (outward positive)."""
    r_i, r_o = geometry.radius, geometry.housing_inner_radius
    r = np.linspace(r_i, r_o, n)[1:-1]
    drops = []
    for za, zb in geometry.pole_spans():
        br, _ = flux_density_at(result.solution, np.vstack([r, np.full_like(r, 0.5 * (za + zb))]))
        drops.append(np.trapezoid(br, r) * (r_o - r_i) / (r[-1] - r[0]) / (mu_fluid * MU0))
    return np.array(drops)


@pytest.mark.parametrize("name", [n for n in ALL if n != "bridge"])  # a bridge takes the MMF itself
def test_ampere_law_around_every_coil(name, folder):
    """Near-ideal steel (μr 1e6): the MMF N I of each coil drops across the two pole gaps beside it, and the
    flux over each face matches the ideal-gap permeance times that drop, less the sag at the face edges."""
    geometry, mu = ALL[name], (1e6, 5.0)
    res = PistonModel(gs.linear_geometry(geometry, folder / "ideal", mu=mu), order=2, mesh_scale=2.0).solve(CURRENT)
    drops = gap_drops(geometry, res, mu[1])
    for k, coil in enumerate(geometry.coils()):
        ampere_turns = (drops[k + 1] - drops[k]) / (coil.direction * coil.turns * CURRENT)
        assert abs(ampere_turns - 1) < 1e-3, (coil, ampere_turns)
    _, _, flux = pole_arrays(res)
    r_i, r_o = geometry.radius, geometry.housing_inner_radius
    permeance = np.array([2 * np.pi * mu[1] * MU0 * (zb - za) / np.log(r_o / r_i) for za, zb in geometry.pole_spans()])
    ratio = flux / (permeance * drops)
    assert np.all((0.96 < ratio) & (ratio < 1.0)), ratio


# measured |Σ Φ_k| / max |Φ_k| (P1, mesh scale 2, 1 A) and the tolerance
BALANCE = {
    "bridge": (6.7e-3, 1.5e-2),
    "chamfer": (7.0e-3, 1.5e-2),
    "steel_flanges": (6.8e-2, 0.1),
    "through_rod": (6.4e-6, 1e-3),
    "steel_bore": (1.4e-4, 1e-3),
}


@pytest.mark.parametrize("name", BALANCE)
def test_pole_flux_balance(name):
    res = PistonModel(TOPOLOGIES[name], order=1, mesh_scale=2.0).solve(CURRENT)
    _, _, flux = pole_arrays(res)
    assert abs(flux.sum()) / np.abs(flux).max() < BALANCE[name][1], flux


# --- (d) accuracy of the default solve -------------------------------------------------------------------------
# The target: the default solve (P2, mesh_scale 1) within 0.2 % of a converged mean |B| per pole.
# benchmarks/accuracy.py measures it on four other pistons at 0.1-2 A (results/fem/accuracy.md): largest
# error 0.11 %, and the true error 0.46-2.2x |P3 - P2| on the same mesh (median 1.46; larger ratios only
# where both are below 1e-5 relative). The library's estimate mean_B_error_T is ERROR_SAFETY_FACTOR (2.5)
# times that change, which covers the ratio.
TARGET, ESTIMATE_FACTOR = 2e-3, 1.0


@pytest.mark.parametrize("name", TOPOLOGIES)
def test_default_error_estimate_within_target(name):
    """Every topology at 1 A (the bridge saturated): the default's own (conservative) error estimate is within
    the target. Measured |P3 - P2|: 4e-5 to 3.7e-4 of mean |B| (estimates 2.5x that)."""
    res = PistonModel(TOPOLOGIES[name]).solve(CURRENT, error_estimate=True)
    for pole in res.poles:
        assert ESTIMATE_FACTOR * pole.mean_B_error_T < TARGET * pole.mean_B_T, (pole.mean_B_T, pole.mean_B_error_T)


@pytest.mark.slow
@pytest.mark.parametrize("name", TOPOLOGIES)
def test_default_within_target_of_a_converged_solution(name):
    """Refinement study: the default against P3 at mesh_scale 0.5 (the reference's own error is below 1e-4,
    results/fem/accuracy.md), and the true error against the estimate."""
    g = TOPOLOGIES[name]
    default = PistonModel(g).solve(CURRENT, error_estimate=True)
    reference = PistonModel(g, order=3, mesh_scale=0.5).solve(CURRENT)
    for pole, ref in zip(default.poles, reference.poles):
        true = abs(pole.mean_B_T - ref.mean_B_T)
        assert true < TARGET * ref.mean_B_T, (name, pole.mean_B_T, ref.mean_B_T)
        assert true <= ESTIMATE_FACTOR * pole.mean_B_error_T + 2e-5 * ref.mean_B_T, (name, true, pole.mean_B_error_T)


# --- the measured values of the docstring: python tests/test_fem_topologies.py --------------------------------
def _measure():  # pragma: no cover - a report, not a test
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix="topologies_"))
    print(f"GetDP {gs.getdp_version()}; |GetDP/mrdesign - 1|, P2, mesh scale {GETDP_SCALE:g}, {CURRENT:g} A")
    print(f"{'topology':<15}{'case':<11}{'elements':>9}{'mean|B|':>10}{'B_r':>10}{'lambda':>10}{'energy':>10}")
    for name, g in TOPOLOGIES.items():
        msh = folder / f"{name}.msh"
        pm = mesh_geometry(g, mesh_scale=GETDP_SCALE, msh_path=msh)
        for case in ("linear", "resampled"):
            geometry = gs.linear_geometry(g, folder / "linear") if case == "linear" else g
            md = PistonModel(geometry, order=2, mesh_scale=GETDP_SCALE).solve(CURRENT)
            gd = gs.run_piston(g, msh, CURRENT, case=case, order=2)
            mean_b, flux_br, _ = pole_arrays(md)
            energy = f"{rel(gd.energy_J, md.energy_J):>10.1e}" if gd.energy_J else f"{'':>10}"
            print(
                f"{name:<15}{case:<11}{pm.n_elements:>9}{rel(gd.mean_B_T, mean_b).max():>10.1e}"
                f"{rel(gd.flux_Br_T, flux_br).max():>10.1e}{rel(gd.flux_linkage_Wb, md.flux_linkage_Wb):>10.1e}"
                + energy
            )
    print("\nflux balance |sum Phi| / max |Phi| (P1, mesh scale 2, 1 A):")
    for name in BALANCE:
        _, _, flux = pole_arrays(PistonModel(TOPOLOGIES[name], order=1, mesh_scale=2.0).solve(CURRENT))
        print(f"  {name:<15}{abs(flux.sum()) / np.abs(flux).max():.2e}  (tolerance {BALANCE[name][1]:g})")
    print("\ntwo coils, -Phi2/(Phi1 + Phi3) - 1 and outer-pole mirror difference:")
    for label, changes in (
        ("air, no flange", dict(flange_length=0.0, materials={**STEELS, "chamber": "air"})),
        ("air", dict(materials={**STEELS, "chamber": "air"})),
        ("fluid", {}),
        ("steel", dict(materials={**STEELS, "chamber": "AISI 1010"})),
    ):
        mean_b, flux, leak = two_coil_balance(**changes)
        print(f"  {label:<15}{leak:.4f}   mirror {abs(flux[0] / flux[2] - 1):.1e} {abs(mean_b[0] / mean_b[2] - 1):.1e}")
    for name in ("through_rod", "steel_bore"):
        mean_b, _, flux = pole_arrays(PistonModel(TOPOLOGIES[name], order=1, mesh_scale=2.0).solve(CURRENT))
        print(f"  mirror {name}: {abs(flux[0] / flux[1] + 1):.1e} {abs(mean_b[0] / mean_b[1] - 1):.1e}")
    print("\nAmpere (N I per coil - 1) and flux / (ideal-gap permeance x drop), steel mu_r 1e6, P2, scale 2:")
    for name in [n for n in ALL if n != "bridge"]:
        geometry, mu = ALL[name], (1e6, 5.0)
        res = PistonModel(gs.linear_geometry(geometry, folder / "ideal", mu=mu), order=2, mesh_scale=2.0).solve(CURRENT)
        drops = gap_drops(geometry, res, mu[1])
        amp = [
            (drops[k + 1] - drops[k]) / (c.direction * c.turns * CURRENT) - 1 for k, c in enumerate(geometry.coils())
        ]
        _, _, flux = pole_arrays(res)
        r_i, r_o = geometry.radius, geometry.housing_inner_radius
        perm = np.array([2 * np.pi * mu[1] * MU0 * (zb - za) / np.log(r_o / r_i) for za, zb in geometry.pole_spans()])
        print(f"  {name:<15}ampere {' '.join(f'{a:+.1e}' for a in amp):<30} ratio {np.round(flux / (perm * drops), 4)}")


if __name__ == "__main__":
    _measure()
