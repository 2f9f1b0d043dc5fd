"""mrdesign against GetDP on the shipped default piston at 1 A: timings, Newton iterations, pole B̄r.

Run:  /work/venv/bin/python benchmarks/getdp_compare.py [--repeat 3] [--geometry FILE] [--current 1.0]

Needs ``getdp`` on PATH (Debian: apt-get install -y getdp). Both codes solve on the same gmsh mesh (written
once as MSH 2.2 for GetDP); mesh generation is not timed. Each solve is repeated and the median wall time
is reported:

- mrdesign: ``PistonModel.solve`` (Newton + its post-processing, which includes one extra factorisation for
  the incremental inductance), and in brackets the Newton loop alone;
- GetDP: its Resolution (assembly + MUMPS factorisations, timed inside GetDP), and in brackets the whole
  ``getdp`` process (start-up, reading the mesh, pre-processing, post-processing).
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import getdp_support as gs  # noqa: E402

from mrdesign.geometry import PistonGeometry  # noqa: E402
from mrdesign.magnetics.piston import PistonModel  # noqa: E402
from mrdesign.mesh import mesh_geometry  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--geometry", default=str(ROOT / "geometry" / "rd1005-like.toml"))
    parser.add_argument("--current", type=float, default=1.0, help="coil current [A]")
    parser.add_argument("--repeat", type=int, default=3, help="solves per code and order (median reported)")
    args = parser.parse_args(argv)
    if gs.getdp_executable() is None:
        sys.exit("getdp is not on PATH (Debian: apt-get install -y getdp)")

    g = PistonGeometry.from_toml(args.geometry)
    work = Path(tempfile.mkdtemp(prefix="getdp_compare_"))
    msh = work / "piston.msh"
    pm = mesh_geometry(g, mesh_scale=1.0, msh_path=msh)
    n_nodes = pm.mesh.p.shape[1]
    print(f"geometry {g.name} ({args.geometry}), I = {args.current:g} A, GetDP {gs.getdp_version()}")
    print(f"mesh: {pm.n_elements} triangles, {n_nodes} nodes (gmsh {pm.seconds:.2f} s, not timed below)")
    print()

    rows = []
    for order in (1, 2):
        model = PistonModel(g, order=order)
        assert np.array_equal(model.piston_mesh.mesh.t, pm.mesh.t), "mrdesign meshed differently"
        times, newton = [], []
        for _ in range(args.repeat):
            start = time.perf_counter()
            res = model.solve(args.current)
            times.append(time.perf_counter() - start)
            newton.append(res.newton.seconds_total)
        br = np.array([p.mean_Br_T for p in res.poles])
        rows.append(dict(code="mrdesign", order=order, dofs=res.n_dofs, t=statistics.median(times),
                         t2=statistics.median(newton), it=res.newton.iterations, br=br,
                         lam=res.flux_linkage_Wb))
        times, total = [], []
        for _ in range(args.repeat):
            gd, br_gd, lam_gd = gs.run_case(g, msh, args.current, case="nonlinear", order=order)
            times.append(gd.seconds_solve)
            total.append(gd.seconds_total)
        m = re.search(r"System 1/1: (\d+) Dofs", gd.log)
        n_free = int(m.group(1)) if m else -1
        rows.append(dict(code="GetDP", order=order, dofs=n_free, t=statistics.median(times),
                         t2=statistics.median(total), it=gd.iterations, br=br_gd, lam=lam_gd))

    head = (f"{'code':<9}{'order':>5}{'dofs':>8}{'solve [s]':>10}{'(other)':>9}{'Newton':>8}"
            f"{'B1 [T]':>11}{'B2 [T]':>11}{'dB1':>10}{'dB2':>10}{'lambda [Wb]':>13}{'dlambda':>10}")
    print(f"median of {args.repeat} solves; GetDP Newton without line search, mrdesign with; d = GetDP/mrdesign - 1")
    print("(other) = mrdesign Newton loop alone / GetDP whole process; GetDP dofs exclude the Dirichlet nodes")
    print(head)
    print("-" * len(head))
    ref = {}
    for row in rows:
        if row["code"] == "mrdesign":
            ref[row["order"]] = row
            d1 = d2 = dl = ""
        else:
            r0 = ref[row["order"]]
            d1, d2 = (f"{x:+.2e}" for x in row["br"] / r0["br"] - 1)
            dl = f"{row['lam'] / r0['lam'] - 1:+.2e}"
        print(f"{row['code']:<9}{'P' + str(row['order']):>5}{row['dofs']:>8}{row['t']:>10.3f}{row['t2']:>9.3f}"
              f"{row['it']:>8}{row['br'][0]:>11.5f}{row['br'][1]:>11.5f}{d1:>10}{d2:>10}"
              f"{row['lam']:>13.6f}{dl:>10}")

    # Where the differences come from (single runs, not timed).
    print()
    print("differences by cause, pole 1 B̄r and lambda, GetDP/mrdesign - 1 on the same mesh:")
    print(f"{'case':<50}{'P1 dB1':>11}{'P1 dlam':>11}{'P2 dB1':>11}{'P2 dlam':>11}")
    cases = [("linear (steel mu_r 1000, fluid 5)", dict(case="linear")),
             ("nonlinear, Akima nu(b^2) on the raw points", dict(case="nonlinear")),
             ("nonlinear, Akima on mrdesign's curve resampled", dict(case="resampled")),
             ("nonlinear, InterpolationLinear on raw points", dict(case="nonlinear", interpolation="Linear"))]
    for label, kw in cases:
        cells = []
        for order in (1, 2):
            if kw["case"] == "linear":
                _, br_md, lam_md, _ = gs.mrdesign_linear(g, pm.mesh, order=order, current=args.current)
            else:
                r0 = ref[order]
                br_md, lam_md = r0["br"], r0["lam"]
            _, br_gd, lam_gd = gs.run_case(g, msh, args.current, order=order, **kw)
            cells += [br_gd[0] / br_md[0] - 1, lam_gd / lam_md - 1]
        print(f"{label:<50}" + "".join(f"{c:>+11.2e}" for c in cells))


if __name__ == "__main__":
    main()
