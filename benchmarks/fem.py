"""Timing of the magnetostatic stage on the shipped default piston (prints figures; not a test).

Measures, for P1 at the default mesh (gap B within 0.5 % of the refined P2 value, see
tests/test_piston_fem.py) and for P2 on the same mesh: gmsh meshing, solver set-up, assembly, sparse
factorisations/solves, Newton iterations and the total of one cold nonlinear solve at 1 A, then an
11-point current sweep 0..2 A with warm starts. Each figure is the median of several repetitions.
For P2, "Newton" includes the P1 solve on the same mesh that starts it; "assembly" and "linear" are the
P2 iterations' own.

    python benchmarks/fem.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as spla

from mrdesign.geometry import PistonGeometry
from mrdesign.magnetics.piston import PistonModel

GEOMETRY = Path(__file__).resolve().parents[1] / "geometry" / "rd1005-like.toml"


def median_of(repeat, fn):
    values = [fn() for _ in range(repeat)]
    return {key: statistics.median(v[key] for v in values) for key in values[0]}


def one_solve(geometry, order):
    start = time.perf_counter()
    model = PistonModel(geometry, order=order)
    built = time.perf_counter()
    result = model.solve(1.0)
    end = time.perf_counter()
    return {"mesh": result.seconds_mesh, "setup": built - start - result.seconds_mesh,
            "assembly": result.newton.seconds_assembly, "linear": result.newton.seconds_linear_solve,
            "newton": result.newton.seconds_total + result.seconds_initial_guess, "post": result.seconds_post,
            "iterations": result.newton.iterations, "total": end - start,
            "B1": abs(result.poles[0].mean_Br_T), "elements": result.n_elements, "dofs": result.n_dofs}


def sweep(geometry, order):
    start = time.perf_counter()
    model = PistonModel(geometry, order=order)
    results = model.sweep(np.linspace(0.0, 2.0, 11))
    return {"total": time.perf_counter() - start,
            "iterations": sum(r.newton.iterations for r in results)}


def factorisation_choice(geometry):
    """SuperLU in symmetric mode (what the solver uses) against SuperLU's default, on a P2 tangent."""
    model = PistonModel(geometry, order=2)
    solver = model.solver
    Kff = solver.tangent(model.solve(1.0).solution.A).tocsc()
    timings = {}
    for name, kwargs in (("symmetric mode, MMD(AᵀA+A)", dict(permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                                           options={"SymmetricMode": True})),
                         ("default, COLAMD", {})):
        t = time.perf_counter()
        lu = spla.splu(Kff, **kwargs)
        timings[name] = (time.perf_counter() - t, lu.L.nnz + lu.U.nnz)
    return Kff.shape[0], timings


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    geometry = PistonGeometry.from_toml(GEOMETRY)
    PistonModel(geometry).solve(1.0)  # warm up imports and caches
    print(f"shipped default {geometry.name}, I = 1 A, median of {args.repeat} runs [s]\n")
    header = f"{'':4} {'elements':>8} {'unknowns':>8} {'mesh':>6} {'setup':>6} {'assembly':>8} {'linear':>7} " \
             f"{'Newton':>6} {'its':>3} {'post':>5} {'total':>6} {'gap B1 [T]':>10}"
    print(header)
    for order in (1, 2):
        m = median_of(args.repeat, lambda: one_solve(geometry, order))
        print(f"P{order:<3} {m['elements']:8.0f} {m['dofs']:8.0f} {m['mesh']:6.3f} {m['setup']:6.3f} "
              f"{m['assembly']:8.3f} {m['linear']:7.3f} {m['newton']:6.3f} {m['iterations']:3.0f} "
              f"{m['post']:5.3f} {m['total']:6.3f} {m['B1']:10.5f}")
    print("\n11-point sweep 0..2 A, warm starts (mesh included):")
    for order in (1, 2):
        s = median_of(max(1, args.repeat // 2), lambda: sweep(geometry, order))
        print(f"  P{order}: {s['total']:.2f} s in all, {s['iterations']:.0f} Newton iterations")
    n, timings = factorisation_choice(geometry)
    print(f"\nSuperLU on the P2 tangent ({n} unknowns):")
    for name, (seconds, fill) in timings.items():
        print(f"  {name:28} {seconds:6.3f} s, fill {fill:,}")


if __name__ == "__main__":
    main()
