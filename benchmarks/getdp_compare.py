"""mrdesign against GetDP on the same mesh and Newton tolerance: timings, Newton steps, pole fields.

Run:  python benchmarks/getdp_compare.py [--repeat 5] [--geometry FILE] [--current 1.0] [--bridge]

Needs ``getdp`` on PATH (Debian: apt-get install -y getdp). Both codes solve on the same gmsh mesh (written
once as MSH 2.2 for GetDP; mesh generation is not timed), from a zero field, to the same relative residual
(1e-8, ‖b − K(x) x‖ ≤ rtol ‖b‖ in GetDP's loop, ‖R‖ ≤ rtol ‖F‖ in mrdesign's). Each solve is repeated;
the minimum and the median are printed, in wall time and in CPU time (the process's own for mrdesign,
the child process's for GetDP: figures that other work on a shared machine disturbs less).

- mrdesign: ``PistonModel.solve`` — Newton (the P1 start of P2 included) and the post-processing (the
  incremental inductance, pole means, fluxes);
- GetDP: its Resolution (assembly + MUMPS factorisations, wall time measured inside GetDP), and the
  whole ``getdp`` process (start-up, reading the mesh, pre- and post-processing).

The speed ratio is GetDP's Resolution over mrdesign's whole solve, as in the issue's targets.
"""

from __future__ import annotations

import argparse
import re
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import getdp_support as gs  # noqa: E402

from mrdesign.magnetics.geometry import PistonGeometry  # noqa: E402
from mrdesign.magnetics.piston import PistonModel  # noqa: E402
from mrdesign.magnetics.mesh import mesh_geometry  # noqa: E402

RTOL = 1e-8


def child_cpu():
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def bridge_variant(geometry: PistonGeometry) -> PistonGeometry:
    """The harder case: a 1 mm gap and a 0.5 mm steel bridge over the coil (a valid design name)."""
    return geometry.replace(gap=0.001, bridge_thickness=0.0005, name=f"{geometry.name}_bridge-0.5mm")


def compare(g: PistonGeometry, mesh, msh: Path, current: float, repeat: int, orders=(1, 2)) -> list[dict]:
    """Solve ``g`` with both codes on one mesh (``mesh``, skfem, written to ``msh`` for GetDP), ``repeat`` times
    per code and order: one row of timings and pole fields each."""
    rows = []
    for order in orders:
        model = PistonModel(g, order=order)
        if not np.array_equal(model.piston_mesh.mesh.t, mesh.t):
            raise RuntimeError("mrdesign meshed differently")
        model.solve(current)  # lazy set-up (the P1 solver of the P2 start), not timed
        wall, cpu = [], []
        for _ in range(repeat):
            w, c = time.perf_counter(), time.process_time()
            res = model.solve(current)
            wall.append(time.perf_counter() - w)
            cpu.append(time.process_time() - c)
        n = res.newton
        steps = f"{n.iterations}+{getattr(n, 'start_iterations', 0)}P1" if order == 2 else f"{n.iterations}"
        rows.append(
            dict(
                code="mrdesign",
                order=order,
                dofs=res.n_dofs,
                wall=wall,
                cpu=cpu,
                it=steps,
                fact=n.factorizations,
                br=np.array([p.flux_Br_T for p in res.poles]),
                mean_b=np.array([p.mean_B_T for p in res.poles]),
                lam=res.flux_linkage_Wb,
            )
        )
        wall, cpu, whole = [], [], []
        for _ in range(repeat):
            c = child_cpu()
            out = gs.run_piston(g, msh, current, case="nonlinear", order=order, rtol=RTOL)
            cpu.append(child_cpu() - c)
            wall.append(out.raw.seconds_solve)
            whole.append(out.raw.seconds_total)
        m = re.search(r"System 1/1: (\d+) Dofs", out.raw.log)
        rows.append(
            dict(
                code="GetDP",
                order=order,
                dofs=int(m.group(1)) if m else -1,
                wall=wall,
                cpu=cpu,
                whole=whole,
                it=str(out.raw.iterations),
                fact=out.raw.iterations,
                br=np.asarray(out.flux_Br_T),
                mean_b=np.asarray(out.mean_B_T),
                lam=out.flux_linkage_Wb,
            )
        )
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--geometry", default=str(ROOT / "src" / "mrdesign" / "data" / "designs" / "rd1005-like.toml"))
    parser.add_argument("--current", type=float, default=1.0, help="coil current [A]")
    parser.add_argument("--repeat", type=int, default=5, help="solves per code and order")
    parser.add_argument(
        "--bridge", action="store_true", help="the harder case: gap 1 mm and a 0.5 mm steel bridge over the coil"
    )
    args = parser.parse_args(argv)
    if gs.getdp_executable() is None:
        sys.exit("getdp is not on PATH (Debian: apt-get install -y getdp)")

    g = PistonGeometry.from_toml(args.geometry)
    if args.bridge:
        g = bridge_variant(g)
    work = Path(tempfile.mkdtemp(prefix="getdp_compare_"))
    msh = work / "piston.msh"
    pm = mesh_geometry(g, mesh_scale=1.0, msh_path=msh)
    print(
        f"geometry {g.name} ({args.geometry}), I = {args.current:g} A, GetDP {gs.getdp_version()}, "
        f"rtol {RTOL:g} for both"
    )
    print(f"mesh: {pm.n_elements} triangles, {pm.mesh.p.shape[1]} nodes (gmsh {pm.seconds:.2f} s, not timed)")
    print()

    rows = compare(g, pm.mesh, msh, args.current, args.repeat)
    print(
        f"{args.repeat} solves each; times [s] min / median; GetDP dofs exclude the Dirichlet nodes; "
        "d = GetDP/mrdesign - 1"
    )
    head = (
        f"{'code':<9}{'order':>5}{'dofs':>7}{'wall':>15}{'CPU':>15}{'steps':>8}{'fact':>5}"
        f"{'pole-1 |B|':>11}{'d|B|1':>10}{'dBr1':>10}{'dlambda':>10}"
    )
    print(head)
    print("-" * len(head))
    ref = {}
    for row in rows:
        cells = ["", "", ""]
        if row["code"] == "mrdesign":
            ref[row["order"]] = row
        else:
            r0 = ref[row["order"]]
            cells = [
                f"{row['mean_b'][0] / r0['mean_b'][0] - 1:+.1e}",
                f"{row['br'][0] / r0['br'][0] - 1:+.1e}",
                f"{row['lam'] / r0['lam'] - 1:+.1e}",
            ]
        w, c = (min(row["wall"]), statistics.median(row["wall"])), (min(row["cpu"]), statistics.median(row["cpu"]))
        print(
            f"{row['code']:<9}{'P' + str(row['order']):>5}{row['dofs']:>7}{w[0]:>8.3f}/{w[1]:<6.3f}"
            f"{c[0]:>8.3f}/{c[1]:<6.3f}{row['it']:>8}{row['fact']:>5}{row['mean_b'][0]:>11.5f}"
            + "".join(f"{x:>10}" for x in cells)
        )
    print()
    for order in (1, 2):
        md, gd = ref[order], next(r for r in rows if r["code"] == "GetDP" and r["order"] == order)
        print(
            f"P{order}: GetDP Resolution / mrdesign solve = {min(gd['wall']) / min(md['wall']):.1f}x (wall, "
            f"min), {statistics.median(gd['wall']) / statistics.median(md['wall']):.1f}x (wall, median), "
            f"{min(gd['cpu']) / min(md['cpu']):.1f}x (CPU, whole getdp process); whole getdp process "
            f"{min(gd['whole']):.2f} s wall"
        )


if __name__ == "__main__":
    main()
