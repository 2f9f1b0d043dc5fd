"""Timing of the magnetostatic stage (prints figures; not a test).

1. The shipped default piston at 1 A from a zero field, P1 and P2 on the default mesh: gmsh meshing,
   solver set-up, Newton (with the P1 start of P2 where the solver makes one), its steps, numeric
   factorisations and residual assemblies, the post-processing (incremental inductance included).
2. The 11-current sweep 0..2 A with warm starts, mesh included.
3. A harder case: a piston with a 0.5 mm steel bridge over the coil (gap 1 mm), which saturates first
   and made the earlier Newton take 29 steps from zero; each current from zero.
4. A CAD piston with rounded pole edges (tests/data/filleted-cad.toml): P2 on curved (isoparametric) elements
   and on straight-sided ones (the arcs cut by chords), the cost of the curved geometry.
5. The sparse factorisations available on the P2 tangent (CHOLMOD through CVXOPT as used, QDLDL and
   SciPy's SuperLU when importable).

Wall times; each is the minimum and the median of ``--repeat`` runs (the minimum is the figure least
disturbed by other work on the machine). The same script runs on an older checkout for a before/after
comparison in one session: ``PYTHONPATH=/path/to/old/src python benchmarks/fem.py``.

    python benchmarks/fem.py [--repeat 5] [--skip-bridge] [--skip-curved] [--skip-linalg]
"""

from __future__ import annotations

import argparse
import inspect
import statistics
import time
from pathlib import Path

import numpy as np

from mrdesign.magnetics.geometry import PistonGeometry
from mrdesign.magnetics.piston import PistonModel

ROOT = Path(__file__).resolve().parents[1]
GEOMETRY = next(
    p
    for p in (
        ROOT / "src" / "mrdesign" / "data" / "designs" / "rd1005-like.toml",
        ROOT / "geometry" / "rd1005-like.toml",
    )
    if p.exists()
)


def stats(values):
    return min(values), statistics.median(values)


def timed(repeat, fn):
    """Run ``fn`` ``repeat`` times; (list of wall times, last result)."""
    times, out = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return times, out


def one_solve(geometry, order, repeat, current=1.0):
    """Cold solves (from zero) of one model; the model set-up and meshing timed once."""
    start = time.perf_counter()
    model = PistonModel(geometry, order=order)
    built = time.perf_counter() - start
    model.solve(current)  # first call: lazy set-up (e.g. the P1 solver of the P2 start)
    newton, post, total, cpu = [], [], [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        res = model.solve(current)
        total.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
        # the Newton loop, plus a P1 pre-solve that an older PistonModel did outside the solver
        newton.append(res.newton.seconds_total + getattr(res, "seconds_initial_guess", 0.0))
        post.append(res.seconds_post)
    n = res.newton
    p1_steps = getattr(n, "start_iterations", 0)
    return {
        "mesh": model.piston_mesh.seconds,
        "setup": built - model.piston_mesh.seconds,
        "newton": stats(newton),
        "post": stats(post),
        "total": stats(total),
        "cpu": stats(cpu),
        "iterations": n.iterations,
        "p1_steps": p1_steps,
        "factorizations": n.factorizations,
        "residuals": getattr(n, "residual_evaluations", None),
        "elements": res.n_elements,
        "dofs": res.n_dofs,
        "mean_B": res.poles[0].mean_B_T,
    }


def sweep(geometry, order, repeat):
    cpu = []

    def run():
        c = time.process_time()
        model = PistonModel(geometry, order=order)
        out = model.sweep(np.linspace(0.0, 2.0, 11))
        cpu.append(time.process_time() - c)
        return out

    times, results = timed(repeat, run)
    return {
        "total": stats(times),
        "cpu": stats(cpu),
        "iterations": sum(r.newton.iterations for r in results),
        "factorizations": sum(r.newton.factorizations for r in results),
        "newton": sum(r.newton.seconds_total for r in results),
        "post": sum(r.seconds_post for r in results),
    }


def bridge_geometry(geometry):
    """The default with a 1 mm gap and a 0.5 mm steel cover over the coil (None if not expressible)."""
    try:
        return geometry.replace(gap=0.001, bridge_thickness=0.0005, name="bridge-0.5mm")
    except Exception:  # an older geometry schema without bridges
        return None


def linalg_choice(geometry, repeat):
    """Factorisation times of one P2 tangent by the sparse Cholesky/LU codes importable here."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    model = PistonModel(geometry, order=2)
    solver = model.solver
    K = solver.tangent(model.solve(1.0).solution.A).tocsc()
    b = np.ones(K.shape[0])
    rows = []
    try:
        from mrdesign.magnetics.linalg import CholeskyFactor

        upper = sp.triu(K).tocsr()
        upper.sort_indices()
        chol = CholeskyFactor(upper.indptr, upper.indices)
        t0 = time.perf_counter()
        chol.factorize(upper.data)
        first = time.perf_counter() - t0
        times, _ = timed(repeat, lambda: chol.factorize(upper.data))
        solve, x = timed(repeat, lambda: chol.solve(b))
        rows.append(("CHOLMOD (CVXOPT), analysis kept", first, min(times), min(solve), x))
    except ImportError:
        pass
    try:
        import qdldl

        t0 = time.perf_counter()
        q = qdldl.Solver(K)
        first = time.perf_counter() - t0
        times, _ = timed(repeat, lambda: q.update(K))
        solve, x = timed(repeat, lambda: q.solve(b))
        rows.append(("QDLDL, update()", first, min(times), min(solve), x))
    except ImportError:
        pass
    times, lu = timed(
        repeat, lambda: spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    )
    solve, x = timed(repeat, lambda: lu.solve(b))
    rows.append(("SuperLU symmetric mode (no reuse)", min(times), min(times), min(solve), x))
    return K, b, rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--skip-bridge", action="store_true")
    parser.add_argument("--skip-curved", action="store_true")
    parser.add_argument("--skip-linalg", action="store_true")
    args = parser.parse_args()
    geometry = PistonGeometry.from_toml(GEOMETRY)
    PistonModel(geometry, order=1).solve(1.0)  # warm up imports and caches
    import mrdesign

    print(f"mrdesign from {Path(mrdesign.__file__).parent}")
    print(f"shipped default {geometry.name}, I = 1 A from A = 0; [s] as min / median of {args.repeat}\n")
    print(
        f"{'':4}{'elements':>9}{'unknowns':>9}{'mesh':>7}{'setup':>7}{'Newton min/med':>16}{'steps':>6}"
        f"{'(P1)':>5}{'fact':>5}{'resid':>6}{'post':>7}{'solve+post':>12}{'(CPU)':>8}{'pole-1 |B| [T]':>15}"
    )
    for order in (1, 2):
        m = one_solve(geometry, order, args.repeat)
        print(
            f"P{order:<3}{m['elements']:9d}{m['dofs']:9d}{m['mesh']:7.3f}{m['setup']:7.3f}"
            f"{m['newton'][0]:8.3f}/{m['newton'][1]:.3f}{m['iterations']:6d}{m['p1_steps']:5d}"
            f"{m['factorizations']:5d}{m['residuals'] if m['residuals'] is not None else '-':>6}"
            f"{m['post'][0]:7.3f}{m['total'][0]:12.3f}{m['cpu'][0]:8.3f}{m['mean_B']:15.5f}"
        )
    print("\n11-current sweep 0..2 A, warm starts, mesh and model set-up included:")
    for order in (1, 2):
        s = sweep(geometry, order, max(1, args.repeat // 2))
        print(
            f"  P{order}: {s['total'][0]:.2f} s (median {s['total'][1]:.2f}, CPU {s['cpu'][0]:.2f}); "
            f"{s['iterations']} Newton steps, "
            f"{s['factorizations']} factorisations; Newton {s['newton']:.2f} s, post {s['post']:.2f} s"
        )

    bridge = None if args.skip_bridge else bridge_geometry(geometry)
    if bridge is not None:
        print(f"\nharder case {bridge.name}: gap 1 mm, 0.5 mm steel bridge over the coil; each current from zero")
        for order in (1, 2):
            model = PistonModel(bridge, order=order)
            model.solve(0.1)
            for current in (0.25, 0.5, 1.0, 2.0):
                c = time.process_time()
                times, res = timed(max(1, args.repeat // 2), lambda model=model, current=current: model.solve(current))
                c = (time.process_time() - c) / max(1, args.repeat // 2)
                n = res.newton
                print(
                    f"  P{order} {current:4.2f} A: {min(times):.3f} s (CPU {c:.3f}), {n.iterations} steps "
                    f"(+{getattr(n, 'start_iterations', 0)} P1), {n.factorizations} factorisations, "
                    f"pole-1 |B| {res.poles[0].mean_B_T:.4f} T"
                )

    filleted = ROOT / "tests" / "data" / "filleted-cad.toml"
    if not args.skip_curved and filleted.exists():
        from mrdesign.magnetics.geometry import load_piston

        cad = load_piston(filleted)
        print(f"\nCAD piston with rounded pole edges ({cad.name}), P2 at 1 A from A = 0:")
        variants = [("curved", "auto"), ("chords", False)]
        if "curved" not in inspect.signature(PistonModel).parameters:  # an older tree: chords only
            variants = [("as meshed", None)]
        for label, curved in variants:
            start = time.perf_counter()
            model = PistonModel(cad, order=2) if curved is None else PistonModel(cad, order=2, curved=curved)
            built = time.perf_counter() - start
            model.solve(1.0)
            times, res = timed(args.repeat, lambda m=model: m.solve(1.0))
            newton = res.newton.seconds_total
            print(
                f"  {label:9} {res.n_elements} elements, set-up {built - model.piston_mesh.seconds:.3f} s, "
                f"solve {min(times):.3f} s (Newton {newton:.3f} s, {res.newton.iterations} steps), "
                f"pole |B| {' '.join(f'{p.mean_B_T:.5f}' for p in res.poles)} T, psi {res.flux_linkage_Wb:.6f} Wb"
            )

    if not args.skip_linalg:
        K, b, rows = linalg_choice(geometry, args.repeat)
        print(
            f"\nsparse factorisation of the P2 tangent ({K.shape[0]} unknowns, {K.nnz} nonzeros), min of {args.repeat}:"
        )
        print(f"  {'':36}{'first':>8}{'numeric':>9}{'solve':>8}{'rel. residual':>15}")
        for name, first, numeric, solve, x in rows:
            err = np.linalg.norm(K @ x - b) / np.linalg.norm(b)
            print(f"  {name:36}{first:8.4f}{numeric:9.4f}{solve:8.4f}{err:15.1e}")


if __name__ == "__main__":
    main()
