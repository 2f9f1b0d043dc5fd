"""The nonlinear transient against a reference converged in mesh and time step: ideal current steps of 0.25, 1 and
2 A and a voltage step R_c x 1 A through the coil's resistance (twice the window), on the GetDP cross-check's piston
(tests/data/rd1005-1mm-gap.toml, two elements across the gap at mesh_scale 1, the outer boundary at twice the
housing), mrdesign at P2 on the coarse mesh (mesh_scale 8, 2126 triangles).

The reference is GetDP 3.2.0's magnetodynamics (tests/getdp_support.py: its own assembly, function space and time
integration), printed by ``python benchmarks/getdp_transient.py`` (2026-12-25):

- its B-H curves are mrdesign's (AISI 1018, MRF-132DG), densely resampled (getdp_support's ``resampled`` case).
  GetDP's Akima interpolation of nu(b^2) through the raw table points with nu(0) = nu(b_1) is another curve at low
  field: at 0.25 A it moves GetDP's own 90 % times by +1.6 % (scale 2, local error 1e-3: B t90 23.668 ms with the
  raw points, 23.302 ms resampled), which was most of the 0.25 A difference the earlier cross-check put down to the
  space discretisation;
- converged in time: GetDP's adaptive BDF2 (``TimeLoopAdaptive``, ``Gear_2``) at local error 1e-3; 1e-4 moves
  the rise times by < 0.1 % (scale 2, 0.25 A, raw points: 4.1807/4.1805, 23.668/23.672, 4.3175/4.3186, 24.415/24.437
  ms); mrdesign's own time tolerance at 5e-6 instead of its default 5e-5 moves its rise times by <= 0.11 %;
- converged in the mesh: P1 on three meshes, every target element size halved (mesh_scale 2, 1, 0.5: 4442, 9079,
  25 250 triangles); the values below are the finest. The last refinement moved the rise times by 0.03-0.54 % at 0.25 A
  (4.1721 -> 4.1495 ms, the largest), 0.01-0.15 % at 1 A, 0.07-0.20 % at 2 A and 0.06-0.20 % for the voltage step,
  the curves by 0.24 % of the end value at most and the eddy energy by 0.02-0.16 %. (Not monotone enough for a
  Richardson extrapolation: GetDP's t63 at 0.25 A went 4.167, 4.172, 4.150 ms.) mrdesign's P2 on the same three
  meshes moves by < 0.1 %, and its P1 approaches the reference as the mesh is refined (at 0.25 A, B t90 -0.79 %,
  -0.38 %, -0.09 %). Each code measures against its own static end state on its mesh.

mrdesign at P2 on the coarse mesh against this reference (measured with this test's runs, 0.6-1.5 s of stepping
each):

=========  ====================================  ======  ======
case       rise times: B t63, t90, psi t63, t90  curves  eddy
=========  ====================================  ======  ======
0.25 A     -0.43 %, +0.00 %, -0.32 %, +0.08 %    0.31 %  +0.13 %
1 A        -0.11 %, +0.01 %, +0.01 %, +0.07 %    0.06 %  +0.10 %
2 A        -0.15 %, -0.07 %, -0.04 %, -0.05 %    0.04 %  +0.08 %
V = R_c    +0.04 %, +0.17 %, +0.09 %, +0.30 %    0.06 %  -0.03 %
=========  ====================================  ======  ======

(curves: the largest difference of |B| / |B|_end and psi / psi_end at the sample times.) So the issue's 1 % holds
with the reference's own mesh uncertainty (<= 0.54 %) inside it. The test needs no GetDP: the numbers are
GetDP's, the run is mrdesign's; tests/test_getdp_crosscheck.py's slow `test_the_transient_reference_is_getdps`
reruns GetDP's finest mesh at 0.25 A.
"""

from pathlib import Path

import numpy as np
import pytest

from mrdesign.magnetics.geometry import PistonGeometry
from mrdesign.magnetics.piston import PistonModel
from mrdesign.magnetics.transient import Drive, rise_time, step_response

GEOMETRY = Path(__file__).resolve().parent / "data" / "rd1005-1mm-gap.toml"
MESH_SCALE = 8.0
WINDOW_S = 0.06
SAMPLE_TIMES_S = (0.5e-3, 1e-3, 2e-3, 5e-3, 10e-3, 20e-3, 40e-3)

REFERENCE = {
    # (drive, current it settles to [A]): (63 % / 90 % times of pole 1's mean |B|, then of psi [ms]; eddy energy
    # over the window [mJ]; |B| / |B|_end and psi / psi_end at SAMPLE_TIMES_S). GetDP 3.2.0, P1, mesh_scale 0.5
    # (25 250 triangles), adaptive BDF2 at local error 1e-3, mrdesign's curves resampled: benchmarks/getdp_transient.py
    # --currents 0.25,1,2,v1, 2026-12-25.
    ("current", 0.25): (
        (4.1495, 23.3459, 4.2867, 24.0646),
        6.65004,
        (
            (0.28906, 0.38432, 0.49773, 0.66422, 0.78447, 0.88229, 0.94900),
            (0.28682, 0.38042, 0.49249, 0.65827, 0.77908, 0.87838, 0.94698),
        ),
    ),
    ("current", 1.0): (
        (4.2382, 19.2474, 4.8434, 21.3975),
        86.05886,
        (
            (0.27090, 0.36541, 0.48278, 0.66359, 0.79846, 0.90471, 0.96713),
            (0.25680, 0.34556, 0.45786, 0.63651, 0.77586, 0.89095, 0.96165),
        ),
    ),
    ("current", 2.0): (
        (3.1302, 13.2409, 3.9632, 15.5368),
        268.41340,
        (
            (0.30546, 0.41088, 0.53884, 0.72656, 0.85658, 0.94898, 0.99202),
            (0.27586, 0.37093, 0.49086, 0.67977, 0.82343, 0.93410, 0.98941),
        ),
    ),
    ("voltage", 1.0): (
        (26.2302, 62.6933, 28.2005, 66.3349),
        16.98402,
        (
            (0.01925, 0.03815, 0.07469, 0.17535, 0.31836, 0.53288, 0.77711),
            (0.01820, 0.03581, 0.06984, 0.16399, 0.29922, 0.50684, 0.75484),
        ),
    ),
}


@pytest.fixture(scope="module")
def model():
    g = PistonGeometry.from_toml(GEOMETRY).replace(gap_elements=2, far_factor=2.0)
    return PistonModel(g, order=2, mesh_scale=MESH_SCALE)


@pytest.mark.parametrize("case", sorted(REFERENCE), ids=[f"{k}-{i:g}A" for k, i in sorted(REFERENCE)])
def test_step_matches_the_converged_reference(model, case):
    """Rise times within 1 %, the |B| and psi curves within 1 % of their end values, the eddy energy within 1 %."""
    kind, current = case
    rise_ms, eddy_mJ, curves = REFERENCE[case]
    R = model.geometry.coil_resistance
    if kind == "voltage":  # a voltage step R_c x I through the coil's resistance, over twice the window
        drive, window = Drive("voltage", voltage_V=current * R, resistance_ohm=R), 2 * WINDOW_S
    else:
        drive, window = Drive("current", current_A=current), WINDOW_S
    r = step_response(model, drive, window, extend=False)
    h = r.history
    b = r.pole_mean_B_T[:, 0] / r.end_pole_mean_B_T[0]
    psi = h.flux_linkage_Wb / r.end_flux_linkage_Wb
    mine = [rise_time(h.t_s, b, f, 1.0) for f in (0.63, 0.9)] + [rise_time(h.t_s, psi, f, 1.0) for f in (0.63, 0.9)]
    np.testing.assert_allclose(1e3 * np.array(mine), rise_ms, rtol=0.01)
    deviation = np.abs(np.array([np.interp(SAMPLE_TIMES_S, h.t_s, b), np.interp(SAMPLE_TIMES_S, h.t_s, psi)]) - curves)
    assert deviation.max() < 0.01, deviation
    assert 1e3 * float(np.sum(h.eddy_energy_J)) == pytest.approx(eddy_mJ, rel=0.01)
