"""Mesh and time-step convergence of the nonlinear transient, mrdesign against GetDP: the converged reference of
tests/test_transient_reference.py.

    python benchmarks/getdp_transient.py [--currents 0.25,1] [--scales 2,1,0.5] [--p2-scales 8,2,1,0.5]
                                         [--window 0.06] [--lte 1e-3] [--curve resampled|nonlinear]

Needs ``getdp`` on PATH. The piston is tests/data/rd1005-1mm-gap.toml with the cross-check's settings (two
elements across the gap at mesh_scale 1, the outer boundary at twice the housing): the problem is fixed, only
``mesh_scale`` changes, halving every element size from one mesh to the next (below mesh_scale 2; above it the
geometry's own features set the sizes). For each ideal current step and each mesh, GetDP P1 (its own function
space, r A_phi linear in (r^2, z); adaptive BDF2 at local error ``--lte``; by default on mrdesign's B-H curves,
densely resampled) and mrdesign at P1 and P2 (adaptive BDF2, its default error control) each measure the 63 % /
90 % times of pole 1's mean |B| and of psi against their own static end state on that mesh, over the same window.

Printed: one line per code, order and mesh (triangles, wall time, the four rise times, the eddy energy); GetDP's
finest-mesh eddy energy and its |B| / |B|_end and psi / psi_end at a few times, with how much the last refinement
moved them; every run's largest curve difference, eddy energy and rise times against GetDP's finest mesh. The
observed changes are not monotone enough for a Richardson extrapolation (GetDP's t63 at 0.25 A: 4.167, 4.172,
4.150 ms), so the reference is the finest mesh and its uncertainty the last refinement's change.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import getdp_support as gs  # noqa: E402

from mrdesign.magnetics.geometry import PistonGeometry  # noqa: E402
from mrdesign.magnetics.mesh import mesh_geometry  # noqa: E402
from mrdesign.magnetics.piston import PistonModel  # noqa: E402
from mrdesign.magnetics.transient import Drive, rise_time, step_response  # noqa: E402

GEOMETRY = ROOT / "tests" / "data" / "rd1005-1mm-gap.toml"
LABELS = ("B t63", "B t90", "psi t63", "psi t90")


def geometry() -> PistonGeometry:
    """The cross-check's piston: two elements across the gap at mesh_scale 1, the outer boundary at twice the
    housing (as tests/test_getdp_crosscheck.py's magnetodynamic runs)."""
    return PistonGeometry.from_toml(GEOMETRY).replace(gap_elements=2, far_factor=2.0)


def times(t, b, psi, b_end, psi_end) -> np.ndarray:
    """63 % and 90 % times of |B| then of psi against the given end values [s]."""
    return np.array(
        [rise_time(t, b, f, b_end) for f in (0.63, 0.9)] + [rise_time(t, psi, f, psi_end) for f in (0.63, 0.9)]
    )


SAMPLE_TIMES_S = (0.5e-3, 1e-3, 2e-3, 5e-3, 10e-3, 20e-3, 40e-3)
"""Times at which the normalised curves are printed [s]."""


def curves(t, b, psi) -> np.ndarray:
    """|B| / |B|_end and psi / psi_end at `SAMPLE_TIMES_S`, linear between the saved steps [-]."""
    return np.array([np.interp(SAMPLE_TIMES_S, t, b), np.interp(SAMPLE_TIMES_S, t, psi)])


def drive(g, current, voltage=False) -> Drive:
    """An ideal current step to ``current`` [A], or a voltage step R_c x ``current`` through the coil's resistance."""
    R = g.coil_resistance
    return Drive("voltage", voltage_V=current * R, resistance_ohm=R) if voltage else Drive("current", current_A=current)


def mrdesign_times(g, scale, order, current, window, voltage=False):
    """(triangles, wall [s], rise times [s], eddy energy [J], curves) of mrdesign's step response."""
    model = PistonModel(g, order=order, mesh_scale=scale)
    start = time.perf_counter()
    r = step_response(model, drive(g, current, voltage), window, extend=False)
    wall = time.perf_counter() - start
    h = r.history
    return (
        model.piston_mesh.mesh.t.shape[1],
        wall,
        times(h.t_s, r.pole_mean_B_T[:, 0], h.flux_linkage_Wb, r.end_pole_mean_B_T[0], r.end_flux_linkage_Wb),
        float(np.sum(h.eddy_energy_J)),
        curves(h.t_s, r.pole_mean_B_T[:, 0] / r.end_pole_mean_B_T[0], h.flux_linkage_Wb / r.end_flux_linkage_Wb),
    )


def getdp_times(g, scale, current, window, lte=1e-3, folder=None, case="nonlinear", voltage=False):
    """As `mrdesign_times`, GetDP's (P1, adaptive BDF2 at local error ``lte``, curves ``case``)."""
    R = g.coil_resistance
    msh = Path(folder) / f"piston-{scale:g}.msh"
    pm = mesh_geometry(g, mesh_scale=scale, msh_path=msh)
    start = time.perf_counter()
    static = gs.run_piston(g, msh, current, order=1, case=case)
    step = gs.run_piston_step(
        g,
        msh,
        current,
        window,
        1e-6,
        case=case,
        method="gear2",
        lte_tolerance=lte,
        rtol=1e-7,
        timeout=3600,
        voltage_V=current * R if voltage else None,
        resistance_ohm=R,
    )
    wall = time.perf_counter() - start
    return (
        pm.mesh.t.shape[1],
        wall,
        times(step.t_s, step.mean_B_T[:, 0], step.flux_linkage_Wb, static.mean_B_T[0], static.flux_linkage_Wb),
        step.eddy_J,
        curves(step.t_s, step.mean_B_T[:, 0] / static.mean_B_T[0], step.flux_linkage_Wb / static.flux_linkage_Wb),
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--currents", default="0.25,1", help="ideal current steps [A]; vI for a voltage step R_c x I (twice the window)"
    )
    parser.add_argument("--scales", default="2,1,0.5", help="mesh scales of the P1 runs")
    parser.add_argument("--p2-scales", default="8,2,1,0.5", help="mesh scales of mrdesign's P2 runs")
    parser.add_argument("--window", type=float, default=0.06, help="window [s]")
    parser.add_argument("--lte", type=float, default=1e-3, help="GetDP's local-error tolerance")
    parser.add_argument(
        "--curve",
        default="resampled",
        choices=("resampled", "nonlinear"),
        help="GetDP's B-H curves: mrdesign's, densely resampled, or GetDP's Akima of nu(b^2) through the raw points",
    )
    args = parser.parse_args(argv)
    g = geometry()
    scales = [float(s) for s in args.scales.split(",")]
    p2_scales = [float(s) for s in args.p2_scales.split(",") if s]
    folder = tempfile.mkdtemp(prefix="getdp_transient_")
    try:
        for spec in args.currents.split(","):
            study(g, float(spec.lstrip("v")), scales, p2_scales, args, folder, voltage=spec.startswith("v"))
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def study(g, current, scales, p2_scales, args, folder, voltage=False):
    """The refinement study of one step (see the module docstring), printed."""
    window = 2 * args.window if voltage else args.window
    what = f"voltage step R_c x {current:g} A" if voltage else f"ideal current step 0 -> {current:g} A"
    print(f"\n# {what}, {1e3 * window:g} ms window", flush=True)
    print(
        f"{'code':9} {'P':>1} {'scale':>5} {'tri':>6} {'wall s':>7}  "
        + " ".join(f"{x:>8}" for x in LABELS)
        + "  [ms]   eddy [mJ]"
    )
    runs = {}

    def show(code, order, scale, row):
        print(
            f"{code:9} {order:1d} {scale:5g} {row[0]:6d} {row[1]:7.1f}  "
            + " ".join(f"{1e3 * x:8.4f}" for x in row[2])
            + f"  {1e3 * row[3]:9.5f}",
            flush=True,
        )
        runs.setdefault((code, order), []).append(row)

    for scale in scales:
        show("GetDP", 1, scale, getdp_times(g, scale, current, window, args.lte, folder, args.curve, voltage))
        show("mrdesign", 1, scale, mrdesign_times(g, scale, 1, current, window, voltage))
    for scale in p2_scales:
        show("mrdesign", 2, scale, mrdesign_times(g, scale, 2, current, window, voltage))
    gd = runs[("GetDP", 1)]
    print(
        "# GetDP on the finest mesh: the eddy energy "
        f"{1e3 * gd[-1][3]:.5f} mJ ({100 * (gd[-1][3] / gd[-2][3] - 1):+.3f} % from the mesh before); "
        "curves / end value at t [ms] = " + ", ".join(f"{1e3 * x:g}" for x in SAMPLE_TIMES_S)
    )
    for name, k in (("|B|", 0), ("psi", 1)):
        print(
            f"  {name:4} "
            + " ".join(f"{x:.5f}" for x in gd[-1][4][k])
            + f"   (largest change from the mesh before {np.max(np.abs(gd[-1][4][k] - gd[-2][4][k])):.5f})"
        )
    for key, rows in runs.items():
        for scale, row in zip(scales if key[1] == 1 else p2_scales, rows):
            print(
                f"{key[0]:9} {key[1]:1d} {scale:5g}  curves vs GetDP finest: largest difference "
                f"{np.max(np.abs(row[4] - gd[-1][4])):.5f}, eddy {100 * (row[3] / gd[-1][3] - 1):+.3f} %"
            )
    ref = gd[-1][2]
    print("# rise times against GetDP on the finest mesh [%]:")
    for key, rows in runs.items():
        for scale, row in zip(scales if key[1] == 1 else p2_scales, rows):
            print(
                f"{key[0]:9} {key[1]:1d} {scale:5g}  "
                + " ".join(f"{100 * (x / r - 1):+8.3f}" for x, r in zip(row[2], ref))
            )


if __name__ == "__main__":
    main()
