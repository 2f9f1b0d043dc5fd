"""Cross-check of mrdesign's magnetostatic FEM against GetDP on the same gmsh mesh.

GetDP (Debian package ``getdp``) solves the same axisymmetric problem with its own assembly, its own
function space and its own interpolation of the B-H curves (see tests/getdp_support.py); the tests compare
the flux-defined mean radial flux density over each pole, the volume-mean |B| over each pole gap and the
coil flux linkage, formed the same way from A_φ. (Every other topology of the parametric family is
cross-checked in test_fem_topologies.py.)

Tolerances, from what was measured on the first rd1005-like design, kept as tests/data/rd1005-1mm-gap.toml
(10 077 triangles since the family was widened, 10 103 before; 1 A, GetDP 3.2.0):

========================  =================  ====================  ===================  =========
case                      pole B̄r            pole mean |B|         flux linkage         tolerance
                          |rel. diff.|       |rel. diff.|          |rel. diff.|
========================  =================  ====================  ===================  =========
linear, P1                2.6e-3             2.7e-3                2.4e-3               5e-3
linear, P2                4.8e-5             1.4e-6                3.1e-6               3e-4, 1e-4
nonlinear (Akima), P1     9.6e-4             1.1e-3                8.9e-4               5e-3
nonlinear (Akima), P2     4.5e-5             2.2e-5                5.2e-6               3e-4, 1e-4
========================  =================  ====================  ===================  =========

The P1 differences are discretisation differences, not round-off: mrdesign's P1 space is A_φ linear in
(r, z), GetDP's (``VolAxiSqu``) is r·A_φ linear in (r², z). They shrink under refinement like a P1 error
(linear case, pole 1: 2.6e-3, 9.1e-4, 2.6e-4 at mesh_scale 1, 0.5, 0.25), and the two P2 solutions agree to
~1e-7 on the finer meshes. The interpolation of the curves adds little at 1 A: GetDP's Akima spline of
ν(b²) through the raw points against the same GetDP run on mrdesign's PCHIP curve resampled densely
differs by 2e-5 (InterpolationLinear of ν(b²) would shift B̄r by −0.3 %). So 5e-3 for P1 is about twice the
measured difference, and the P2 tolerances are a few times the measured ones while still 10× tighter than
the P1 differences: a change of mrdesign's assembly, source, sign or post-processing by more than a few
parts in 10⁴ fails the P2 checks. On the shipped 0.7 mm-gap design the steel reaches 2 T at 1 A, where the
two codes' interpolations of the 1018 curve part: there P2 differs by 4.4e-4, which is curve, not solver.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import getdp_support as gs  # noqa: E402

from mrdesign.magnetics.geometry import PistonGeometry  # noqa: E402
from mrdesign.magnetics.piston import PistonModel  # noqa: E402
from mrdesign.magnetics.mesh import mesh_geometry  # noqa: E402

pytestmark = pytest.mark.skipif(gs.getdp_executable() is None, reason="getdp not installed (apt-get install -y getdp)")

GEOMETRY = Path(__file__).resolve().parent / "data" / "rd1005-1mm-gap.toml"
CURRENT = 1.0  # A

# (order, tolerance on pole B̄r, tolerance on flux linkage), relative
LINEAR_TOL = [(1, 5e-3, 5e-3), (2, 3e-4, 1e-4)]
NONLINEAR_TOL = [(1, 5e-3, 5e-3), (2, 3e-4, 1e-4)]


@pytest.fixture(scope="module", autouse=True)
def _linear_test_materials():
    # the linear reference materials are unphysical on purpose (see getdp_support.linear_geometry)
    with gs.unphysical_linear_materials():
        yield


@pytest.fixture(scope="module")
def piston(tmp_path_factory):
    g = PistonGeometry.from_toml(GEOMETRY)
    msh = tmp_path_factory.mktemp("getdp") / "piston.msh"
    pm = mesh_geometry(g, mesh_scale=1.0, msh_path=msh)
    return g, pm, msh


@pytest.fixture(scope="module")
def models(piston):
    g, pm, _ = piston
    return {order: PistonModel(g, order=order) for order in (1, 2)}


def rel(a, b):
    return np.abs(np.asarray(a) / np.asarray(b) - 1.0)


def test_same_mesh_and_axisymmetric_measure(piston, models, tmp_path):
    """Both codes see the same triangles, GetDP's VolAxiSqu integrals are ∫ r dr dz per radian, and the problem
    file has LF line endings only (no CR)."""
    g, pm, msh = piston
    for model in models.values():
        mesh = model.piston_mesh.mesh
        assert np.array_equal(mesh.p, pm.mesh.p) and np.array_equal(mesh.t, pm.mesh.t)
    tags = gs.physical_names(msh)
    assert set(g.region_materials()) | set(g.pole_groups()) | set(gs.DIRICHLET_GROUPS) <= set(tags)
    assert gs.region_areas(msh)["coil_1"] == pytest.approx(g.coil_area, rel=1e-12)
    res = gs.run_piston(g, msh, CURRENT, case="linear", workdir=tmp_path)
    pro = (tmp_path / "magsta.pro").read_bytes()
    assert b"\r" not in pro and pro.count(b"\n") > 100
    rc, rp = g.core_radius, g.radius
    expected = 0.5 * (rp**2 - rc**2) * g.coil_length  # coil rectangle r in [rc, rp], length coil_length
    assert res.coil_r_integral["coil_1"] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("order, tol_br, tol_lam", LINEAR_TOL)
def test_linear_matches_getdp(piston, tmp_path, order, tol_br, tol_lam):
    """Steel μr = 1000, fluid μr = 5: only the discretisations differ."""
    g, pm, msh = piston
    _, br_md, lam_md, energy_md = gs.mrdesign_linear(g, pm.mesh, order=order, current=CURRENT)
    # the same through PistonModel, with linear material files
    model = PistonModel(gs.linear_geometry(g, tmp_path), order=order)
    result = model.solve(CURRENT)
    np.testing.assert_allclose([p.flux_Br_T for p in result.poles], br_md, rtol=1e-9)
    assert result.flux_linkage_Wb == pytest.approx(lam_md, rel=1e-9)
    gd = gs.run_piston(g, msh, CURRENT, case="linear", order=order)
    br_gd, lam_gd = gd.flux_Br_T, gd.flux_linkage_Wb
    assert br_md[0] < 0 < br_md[1]  # the two poles carry the flux in opposite directions
    assert np.all(rel(br_gd, br_md) < tol_br), (br_md, br_gd)
    mean_b = [p.mean_B_T for p in result.poles]
    assert np.all(rel(gd.mean_B_T, mean_b) < tol_br), (mean_b, gd.mean_B_T)
    assert rel(lam_gd, lam_md) < tol_lam, (lam_md, lam_gd)
    # linear: W = λ I / 2 in both codes
    assert energy_md == pytest.approx(0.5 * lam_md * CURRENT, rel=1e-9)
    assert gd.energy_J == pytest.approx(0.5 * lam_gd * CURRENT, rel=1e-9)


@pytest.mark.parametrize("order, tol_br, tol_lam", NONLINEAR_TOL)
def test_nonlinear_matches_getdp(piston, models, order, tol_br, tol_lam):
    """AISI 1018 and MRF-132DG curves at 1 A; GetDP interpolates the raw table points itself."""
    g, _, msh = piston
    result = models[order].solve(CURRENT)
    br_md = np.array([p.flux_Br_T for p in result.poles])
    gd = gs.run_piston(g, msh, CURRENT, case="nonlinear", order=order)
    assert gd.raw.residuals[-1] <= 1e-10 and gd.raw.iterations <= 20
    assert np.all(rel(gd.flux_Br_T, br_md) < tol_br), (br_md, gd.flux_Br_T)
    mean_b = [p.mean_B_T for p in result.poles]
    assert np.all(rel(gd.mean_B_T, mean_b) < tol_br), (mean_b, gd.mean_B_T)
    assert rel(gd.flux_linkage_Wb, result.flux_linkage_Wb) < tol_lam, (result.flux_linkage_Wb, gd.flux_linkage_Wb)


def test_benchmark_core_runs_on_the_bridge_variant(tmp_path):
    """benchmarks/getdp_compare.py --bridge crashed at once (its variant's name failed the design-name check);
    its core, on the bridge piston at P1, gives the same pole |B| in both codes (P1 differences ~1e-3)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import getdp_compare

    g = getdp_compare.bridge_variant(PistonGeometry.from_toml(GEOMETRY))
    assert g.bridge_thickness == 0.0005 and g.gap == 0.001
    pm = mesh_geometry(g, mesh_scale=1.0, msh_path=tmp_path / "piston.msh")
    rows = getdp_compare.compare(g, pm.mesh, tmp_path / "piston.msh", CURRENT, repeat=1, orders=(1,))
    md, gd = rows
    assert (md["code"], gd["code"]) == ("mrdesign", "GetDP") and min(md["wall"]) > 0 and min(gd["wall"]) > 0
    assert np.all(rel(gd["mean_b"], md["mean_b"]) < 5e-3), (md["mean_b"], gd["mean_b"])


@pytest.mark.slow
def test_the_transient_reference_is_getdps(tmp_path):
    """The converged reference of tests/test_transient_reference.py (0.25 A) is what GetDP gives: the finest mesh of
    benchmarks/getdp_transient.py (P1, mesh_scale 0.5, 25 250 triangles, adaptive BDF2 at local error 1e-3,
    mrdesign's curves resampled) rerun here; about 2-5 min. How that reference is converged is said there."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import getdp_transient
    import test_transient_reference as ref

    current = 0.25
    rise_ms, eddy_mJ, curves = ref.REFERENCE[("current", current)]
    triangles, _, rise_s, eddy_J, got_curves = getdp_transient.getdp_times(
        getdp_transient.geometry(), 0.5, current, ref.WINDOW_S, 1e-3, tmp_path, "resampled"
    )
    assert triangles == 25250
    np.testing.assert_allclose(1e3 * rise_s, rise_ms, rtol=2e-3)
    assert 1e3 * eddy_J == pytest.approx(eddy_mJ, rel=2e-3)
    np.testing.assert_allclose(got_curves, curves, atol=2e-3)
    assert ref.SAMPLE_TIMES_S == getdp_transient.SAMPLE_TIMES_S and ref.MESH_SCALE == 8.0


# --- magnetodynamics in the default run: a coarse mesh, P1, GetDP's own adaptive BDF2 ------------------------------
FAST_MESH_SCALE = 8.0
FAST_CASES = [("voltage", 1.0, 0.12, 0.01)]
"""(drive, current the drive settles to [A], window [s], tolerance on the rise times [-]): windows past every
90 % time of the case; the tolerances from what is measured (see the test)."""


def _fast_geometry():
    # coarse on purpose (2126 triangles): two elements across the gap, the outer boundary at twice the housing
    return PistonGeometry.from_toml(GEOMETRY).replace(gap_elements=2, far_factor=2.0)


def _step_times(t, b, psi, b_end, psi_end):
    from mrdesign.magnetics.transient import rise_time

    return np.array(
        [rise_time(t, b, f, b_end) for f in (0.63, 0.9)] + [rise_time(t, psi, f, psi_end) for f in (0.63, 0.9)]
    )


@pytest.fixture(scope="module")
def fast_runs(tmp_path_factory):
    """GetDP's runs of the four cases and its static end states, in parallel threads (each a getdp subprocess)."""
    from concurrent.futures import ThreadPoolExecutor

    g = _fast_geometry()
    msh = tmp_path_factory.mktemp("getdp_fast") / "piston.msh"
    mesh_geometry(g, mesh_scale=FAST_MESH_SCALE, msh_path=msh)
    resistance = g.coil_resistance

    def dynamic(case):
        kind, current, window, _ = case
        return gs.run_piston_step(
            g,
            msh,
            current,
            window,
            1e-6,
            method="gear2",
            lte_tolerance=1e-2,
            rtol=1e-7,
            voltage_V=current * resistance if kind == "voltage" else None,
            resistance_ohm=resistance,
            timeout=900,
        )

    with ThreadPoolExecutor(max_workers=len(FAST_CASES)) as pool:
        steps = list(pool.map(dynamic, FAST_CASES))
        currents = sorted({current for _, current, *_ in FAST_CASES})
        statics = dict(zip(currents, pool.map(lambda i: gs.run_piston(g, msh, i, order=1), currents)))
    return g, dict(zip(FAST_CASES, steps)), statics


@pytest.mark.parametrize("case", FAST_CASES, ids=[f"{k}-{i:g}A" for k, i, *_ in FAST_CASES])
def test_step_matches_getdp_magnetodynamics(fast_runs, case):
    """Nonlinear B-H (AISI 1018, MRF-132DG), P1 on one coarse mesh (2126 triangles) in both codes: mrdesign's
    adaptive BDF2 against GetDP's adaptive BDF2 (``TimeLoopAdaptive`` with ``Gear_2``, its own step control); ideal
    current steps, and a voltage step V = R_c x 1 A through the coil's resistance (in GetDP the coil is a stranded
    conductor whose current is a global unknown under GetDP's own circuit equation). Each code's rise times are
    measured against its own static end state, over the same window; the eddy energy is GetDP's sum of P_n h_n with
    its backward-difference dA/dt (its trapezoid is 4-5 % high at these steps).

    GetDP's time discretisation is converged for the rise times: its local-error tolerance 1e-2, 1e-3, 1e-4 (115,
    209, 365 steps at 1 A) moves them by < 0.04 %. Measured (mrdesign against GetDP; 63 % and 90 % times of pole
    1's mean |B|, then of psi; the largest difference of the |B|, psi and current curves normalised by their end
    values; the eddy energy over the window):

    =========  =====================================  ======  ======
    case       rise times                             curves  eddy
    =========  =====================================  ======  ======
    0.25 A     -1.62 %, -1.84 %, -1.47 %, -2.11 %     0.33 %  -0.44 %
    1 A        -0.76 %, -1.13 %, -0.81 %, -0.93 %     0.17 %  +0.06 %
    2 A        -0.21 %, -0.03 %, -0.30 %, -0.25 %     0.11 %  -0.08 %
    V = R_c    -0.53 %, -0.62 %, -0.47 %, -0.54 %     0.20 %  +0.62 %
    =========  =====================================  ======  ======

    The voltage step's current at 0.12 s agrees to 5e-6 (0.98602 A in both). Only the voltage step runs here now
    (GetDP's circuit equation, the cheapest of the four): at 0.25 and 1 A two things separate the codes on this mesh,
    GetDP's own interpolation of the raw B-H points (Akima of nu(b^2), nu(0) = nu(b_1): +1.6 % in GetDP's 90 % times
    at 0.25 A against the same run on mrdesign's curves) and the two P1 spaces (A_phi linear in (r, z) here, r A_phi
    linear in (r^2, z) in GetDP). All four steps are checked to 1 % against a reference converged in mesh and time
    step instead (tests/test_transient_reference.py, from benchmarks/getdp_transient.py; the slow
    `test_the_transient_reference_is_getdps` reruns GetDP's side of it at 0.25 A).
    """
    from mrdesign.magnetics.transient import Drive, step_response

    g, steps, statics = fast_runs
    kind, current, window, rise_tol = case
    theirs, static = steps[case], statics[current]
    model = PistonModel(g, order=1, mesh_scale=FAST_MESH_SCALE)
    R = g.coil_resistance
    if kind == "voltage":
        drive = Drive("voltage", voltage_V=current * R, resistance_ohm=R)
    else:
        drive = Drive("current", current_A=current)
    ours = step_response(model, drive, window, extend=False)
    h = ours.history
    mine = _step_times(
        h.t_s, ours.pole_mean_B_T[:, 0], h.flux_linkage_Wb, ours.end_pole_mean_B_T[0], ours.end_flux_linkage_Wb
    )
    ref = _step_times(
        theirs.t_s, theirs.mean_B_T[:, 0], theirs.flux_linkage_Wb, static.mean_B_T[0], static.flux_linkage_Wb
    )
    assert np.all(np.isfinite(ref)) and np.all(np.abs(mine / ref - 1) < rise_tol), (mine, ref)
    t = theirs.t_s[1:]
    pairs = [
        (ours.pole_mean_B_T[:, 0] / ours.end_pole_mean_B_T[0], theirs.mean_B_T[1:, 0] / static.mean_B_T[0]),
        (h.flux_linkage_Wb / ours.end_flux_linkage_Wb, theirs.flux_linkage_Wb[1:] / static.flux_linkage_Wb),
        (h.current_A / current, theirs.current_A[1:] / current),
    ]
    deviations = [float(np.max(np.abs(np.interp(t, h.t_s, a) - b))) for a, b in pairs]
    assert max(deviations) < 0.01, deviations
    assert float(np.sum(h.eddy_energy_J)) == pytest.approx(theirs.eddy_J, rel=0.01)
    if kind == "voltage":  # the circuit: the same current at the end of the window, positive, below V/R
        assert 0 < theirs.current_A[-1] < current and h.current_A[-1] == pytest.approx(theirs.current_A[-1], rel=1e-3)
