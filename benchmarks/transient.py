"""Transient magnetics on the shipped default piston: the time of a 50 ms regulator step at the default
accuracy (P2, default mesh), and the convergence of the rise times in the time step and the mesh.

    python benchmarks/transient.py

Prints one line per run: steps, mesh scale, wall time, Newton iterations, factorisations and the 63 % /
90 % times of the coil current and of pole 1's mean |B|.
"""

from __future__ import annotations

import time

from mrdesign.magnetics.geometry import load_piston
from mrdesign.magnetics.piston import PistonModel
from mrdesign.magnetics.transient import Drive, TransientSolver, element_conductivity, step_response


def run(model, geometry, steps, duration=0.05):
    drive = Drive("regulator", current_A=1.0, supply_voltage_V=12.0, resistance_ohm=geometry.coil_resistance)
    start = time.perf_counter()
    response = step_response(model, drive, duration, steps=steps)
    seconds = time.perf_counter() - start
    rt = response.rise_times()
    return seconds, int(response.history.newton_iterations.sum()), rt


def main():
    geometry = load_piston("rd1005-like")
    print(
        f"{'steps':>5} {'mesh':>5} {'wall [s]':>8} {'Newton':>6}  {'i t63':>7} {'i t90':>7} {'B t63':>7} {'B t90':>7}  [ms]"
    )
    for scale in (1.0, 0.7):
        start = time.perf_counter()
        model = PistonModel(geometry, mesh_scale=scale)
        print(f"# mesh scale {scale}: {model.solver.n_dofs} P2 unknowns, set-up {time.perf_counter() - start:.2f} s")
        for steps in (30, 60, 120, 240) if scale == 1.0 else (60,):
            seconds, iterations, rt = run(model, geometry, steps)
            print(
                f"{steps:5d} {scale:5.2f} {seconds:8.2f} {iterations:6d}  {1e3 * rt['current_t63_s']:7.3f} "
                f"{1e3 * rt['current_t90_s']:7.3f} {1e3 * rt['pole1_mean_B_t63_s']:7.3f} "
                f"{1e3 * rt['pole1_mean_B_t90_s']:7.3f}"
            )
    model = PistonModel(geometry)
    solver = TransientSolver(model.solver, model.turns_density, element_conductivity(model))
    print(f"# conducting mass matrix: {solver.mass_values.size} pattern entries")


if __name__ == "__main__":
    main()
