"""Transient magnetics on the shipped default piston: the time of a 50 ms step at the default accuracy (P2,
default mesh), adaptive and on fixed grids, the convergence of the rise times in the time step and the mesh,
and the energy balance of each run.

    python benchmarks/transient.py [--fixed-only | --quick] [--drive regulator|current|voltage]

Prints one line per run: steps (rejected), window, wall and CPU time, Newton iterations, the 63 % / 90 % times
of the coil current and of pole 1's mean |B| (against the static end state where the code measures so, else
against the window's end), and the energy balance's relative residual. ``--fixed-only`` runs only the fixed
grids, through calls that earlier versions have too (to measure "before" in the same session). ``--quick`` runs
only the 50 ms adaptive step of the targets (<= 10 s on two idle cores) and, in the same session, the median CPU time of
one P2 magnetostatic solve at 1 A (target <= 0.3 s), and prints their ratio: on a loaded machine the ratio is the
figure to compare (10 s / 0.3 s = 33 solves).
"""

from __future__ import annotations

import argparse
import time

from mrdesign.magnetics.geometry import load_piston
from mrdesign.magnetics.piston import PistonModel
from mrdesign.magnetics.transient import Drive, step_response


def run(model, drive, duration=0.05, **kwargs):
    wall, cpu = time.perf_counter(), time.process_time()
    response = step_response(model, drive, duration, **kwargs)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    summary = response.summary()
    rt = summary["rise_times_s"]
    rejected = summary.get("rejected_steps", {"error": 0, "newton": 0})
    residual = summary["energy_balance_J"].get("relative_residual", float("nan"))
    print(
        f"{kwargs.get('steps') or 'adapt':>5} {summary['steps']:5d} {rejected['error'] + rejected['newton']:4d} "
        f"{1e3 * response.history.t_s[-1]:7.1f} {wall:8.2f} {cpu:8.2f} {summary['newton_iterations']:6d}  "
        f"{1e3 * rt['current_t63_s']:7.3f} {1e3 * rt['current_t90_s']:7.3f} {1e3 * rt['pole1_mean_B_t63_s']:7.3f} "
        f"{1e3 * rt['pole1_mean_B_t90_s']:7.3f}  {residual:+.1e}",
        flush=True,
    )


def quick(geometry, drive, repeat=5):
    """The 50 ms adaptive step (window only) and the median CPU time of one P2 solve, in one session."""
    model = PistonModel(geometry)
    model.solve(1.0)  # lazy set-up
    cpu = []
    for _ in range(repeat):
        c = time.process_time()
        model.solve(1.0)
        cpu.append(time.process_time() - c)
    solve_cpu = sorted(cpu)[repeat // 2]
    print(f"# one P2 solve at 1 A: median CPU {solve_cpu:.3f} s of {repeat} (min {min(cpu):.3f} s)")
    wall, c = time.perf_counter(), time.process_time()
    run(model, drive, extend=False)
    wall, c = time.perf_counter() - wall, time.process_time() - c
    print(f"# 50 ms step: {wall:.2f} s wall, {c:.2f} s CPU = {c / solve_cpu:.1f} P2 solves (target <= 33)")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fixed-only", action="store_true", help="only the fixed grids (any version)")
    parser.add_argument("--quick", action="store_true", help="the 50 ms adaptive step and one P2 solve, their ratio")
    parser.add_argument("--drive", default="regulator", choices=("regulator", "current", "voltage"))
    args = parser.parse_args(argv)
    geometry = load_piston("rd1005-like")
    R = geometry.coil_resistance
    drive = Drive(args.drive, current_A=1.0, voltage_V=R, supply_voltage_V=12.0, resistance_ohm=R)
    print(f"{args.drive} step 0 -> 1 A (12 V supply), 50 ms asked")
    print(
        f"{'grid':>5} {'steps':>5} {'rej':>4} {'T [ms]':>7} {'wall [s]':>8} {'CPU [s]':>8} {'Newton':>6}  "
        f"{'i t63':>7} {'i t90':>7} {'B t63':>7} {'B t90':>7}  [ms]  balance"
    )
    if args.quick:
        quick(geometry, drive)
        return
    for scale in (1.0, 0.7):
        start = time.perf_counter()
        model = PistonModel(geometry, mesh_scale=scale)
        print(f"# mesh scale {scale}: {model.solver.n_dofs} P2 unknowns, set-up {time.perf_counter() - start:.2f} s")
        grids = (30, 60, 120, 240) if scale == 1.0 else (60,)
        for steps in grids:
            run(model, drive, steps=steps)
        if args.fixed_only:
            continue
        run(model, drive, extend=False)  # adaptive, the 50 ms window only
        if scale == 1.0:
            run(model, drive)  # adaptive, extended until settled
            run(model, drive, time_tolerance=1e-6)  # a tight reference


if __name__ == "__main__":
    main()
