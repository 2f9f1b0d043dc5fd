"""Real-time factor of the washing-machine simulator and the error of coarse runs (prints figures).

For each bearing model: the default run (the reference machine's 90 s spin profile to 1000 rpm, Bouc–Wen dampers at
0 V, default tolerance) timed after a warm-up that compiles the kernel; then the same run at a coarse tolerance
and a tight-tolerance reference run, and the error of each against the reference: the largest difference of the
tub and case displacement histories, and of the summary's peak and RMS tub displacements.

    python benchmarks/machine.py [--repeat 3] [--duration 90]
"""

from __future__ import annotations

import argparse
import os
import statistics

import numpy as np

from mrdesign.machine.config import MachineConfig
from mrdesign.machine.equilibrium import static_equilibrium
from mrdesign.machine.model import build_model
from mrdesign.machine.modes import modal_analysis
from mrdesign.machine.simulate import DEFAULT_RTOL, simulate
from mrdesign.machine.summary import summarise, time_history

COARSE_RTOL, TIGHT_RTOL = 1e-5, 1e-9


def run(model, y_eq, duration, rtol):
    return simulate(model, duration, rtol=rtol, initial_state=y_eq)


def errors(result, reference, modes):
    """Largest displacement differences [m] and largest summary difference [mm] against the reference run."""
    tub = np.max(np.abs(result.states[:, 13:16] - reference.states[:, 13:16]))
    case = np.max(np.abs(result.states[:, 0:3] - reference.states[:, 0:3]))
    a = summarise(result, time_history(result), modes)["displacements"]
    b = summarise(reference, time_history(reference), modes)["displacements"]
    summary = max(abs(a[w][k] - b[w][k]) for w in b for k in b[w] if k.startswith("tub_") and k.endswith("_mm"))
    return tub, case, summary


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--duration", type=float, default=90.0)
    args = parser.parse_args()
    cfg = MachineConfig.reference()
    print(f"machine simulator benchmark: {cfg.source}, {args.duration:g} s of the spin profile, "
          f"{os.cpu_count()} cores")
    print(f"{'bearing':>10} {'rtol':>7} {'wall [s]':>9} {'x real time':>11} {'steps':>8} {'rhs evals':>10} "
          f"{'us/rhs':>7} {'tub err [m]':>12} {'case err [m]':>12} {'peak/RMS err [mm]':>17} {'violation [m]':>13}")
    for bearing in ("revolute", "composite"):
        model = build_model(cfg, bearing)
        y_eq = static_equilibrium(model)
        modes = modal_analysis(model, y_eq)
        simulate(model, 0.5, initial_state=y_eq)  # compile (numba caches it on disk after the first run)
        walls = []
        for _ in range(args.repeat):
            default = run(model, y_eq, args.duration, DEFAULT_RTOL)
            walls.append(default.wall_seconds)
        wall = statistics.median(walls)
        reference = run(model, y_eq, args.duration, TIGHT_RTOL)
        coarse = run(model, y_eq, args.duration, COARSE_RTOL)
        for label, res, w in (("default", default, wall), ("coarse", coarse, coarse.wall_seconds),
                              ("reference", reference, reference.wall_seconds)):
            tub, case, summ = errors(res, reference, modes) if res is not reference else (0.0, 0.0, 0.0)
            print(f"{bearing:>10} {res.rtol:7.0e} {w:9.2f} {args.duration / w:11.1f} {res.steps:8d} "
                  f"{res.rhs_evaluations:10d} {1e6 * w / res.rhs_evaluations:7.2f} {tub:12.2e} {case:12.2e} "
                  f"{summ:17.2e} {res.max_violation_m:13.1e}   {label}")
    print(f"target: >= 5x real time for both bearings at the default tolerance rtol = {DEFAULT_RTOL:g}")


if __name__ == "__main__":
    main()
