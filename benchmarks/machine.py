"""Real-time factor of the washing-machine simulator, its error against a tight-tolerance run, and the speed-up over
an earlier version measured in the same run (prints figures).

For each bearing model: the default run (the reference machine's 90 s spin profile to 1000 rpm, Bouc–Wen dampers at
0 V, default integrator and tolerance) timed after a warm-up that compiles the kernel; runs at rtol 1e-7 and 1e-5; and a
tight-tolerance reference run with the other integrator (explicit Dormand–Prince at rtol 1e-10), against which each
run's error is given: the largest difference of the tub and case displacement histories, and of the summary's peak
and RMS tub displacements. Then the four-case comparison ``mrdesign machine --compare off,on,pi,pid`` (two at a
time, as the command runs it) without its figures, and with them: wall time, and the CPU time of all its processes
(on a shared machine wall time also counts the other processes' share).

``--before SRC`` times the same runs with another source tree of mrdesign (its ``src`` folder, e.g. an older
checkout: ``git archive <commit> src | tar -x -C /tmp/old``) in subprocesses, interleaved with this version's runs
so that the load of a shared machine falls on both alike, and reports the ratios.

    python benchmarks/machine.py [--repeat 3] [--duration 90] [--before /tmp/old/src]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mrdesign.machine.config import MachineConfig, with_unbalance
from mrdesign.machine.equilibrium import static_equilibrium
from mrdesign.machine.model import build_model
from mrdesign.machine.modes import modal_analysis
from mrdesign.machine.simulate import DEFAULT_RTOL, simulate
from mrdesign.machine.summary import summarise, time_history

FINE_RTOL, COARSE_RTOL, TIGHT_RTOL = 1e-7, 1e-5, 1e-10

# run in a subprocess with the other source tree first on the path: the default run of one bearing, timed
_BEFORE_RUN = """
import json, sys, time, numpy as np
from mrdesign.machine.config import MachineConfig, with_unbalance
from mrdesign.machine.equilibrium import static_equilibrium
from mrdesign.machine.model import build_model
from mrdesign.machine.simulate import simulate
bearing, duration, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]
model = build_model(MachineConfig.reference(), bearing)
y = static_equilibrium(model)
simulate(model, 0.5, initial_state=y)
cpu = time.process_time()
r = simulate(model, duration, initial_state=y)
cpu = time.process_time() - cpu
np.save(out, r.states)
print(json.dumps({"wall": r.wall_seconds, "cpu": cpu, "steps": r.steps, "rhs": r.rhs_evaluations, "rtol": r.rtol}))
"""

_COMPARE = """
import sys, time
from mrdesign.cli import main
t = time.perf_counter()
code = main(["machine", "--compare", "off,on,pi,pid", "--out", sys.argv[1]] + sys.argv[2:])
print("WALL", time.perf_counter() - t)
"""


def timed(*args, **kwargs):
    """simulate(...) and the process CPU time it took [s] (on a shared machine CPU time is what the code costs;
    wall time also counts the other processes' share)."""
    cpu = time.process_time()
    result = simulate(*args, **kwargs)
    return result, time.process_time() - cpu


def errors(result, reference, modes):
    """Largest displacement differences [m] and largest summary difference [mm] against the reference run."""
    tub = np.max(np.abs(result.states[:, 13:16] - reference.states[:, 13:16]))
    case = np.max(np.abs(result.states[:, 0:3] - reference.states[:, 0:3]))
    a = summarise(result, time_history(result), modes)["displacements"]
    b = summarise(reference, time_history(reference), modes)["displacements"]
    summary = max(abs(a[w][k] - b[w][k]) for w in b for k in b[w] if k.startswith("tub_") and k.endswith("_mm"))
    return tub, case, summary


def _python(src, code, *args):
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(Path(src).resolve()) + os.pathsep + env.get("PYTHONPATH", "")
    done = subprocess.run(
        [sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, env=env, check=True
    )
    return done.stdout


def before_run(src, bearing, duration, tmp):
    path = Path(tmp) / f"before_{bearing}.npy"
    info = json.loads(_python(src, _BEFORE_RUN, bearing, duration, path).strip().splitlines()[-1])
    info["states"] = np.load(path)
    return info


def _children_cpu():
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def compare_wall(src, tmp, figures=True):
    """Wall time of the four-case comparison [s] and the CPU time of its whole process tree [s]."""
    out = Path(tmp) / f"compare_{'old' if src else 'new'}_{figures}"
    extra = [] if figures else ["--no-figures"]
    cpu = _children_cpu()
    text = _python(src, _COMPARE, out, *extra)
    cpu = _children_cpu() - cpu
    return float([line for line in text.splitlines() if line.startswith("WALL")][-1].split()[1]), cpu


OTHER_CASES = (
    ("unbalance 0.2 kg", 0.2, 0.0),
    ("unbalance 1.0 kg", 1.0, 0.0),
    ("1 V", None, 1.0),
    ("2.25 V", None, 2.25),
)


def other_cases(cfg, duration):
    """× real time and error against a tight run of each bearing on :data:`OTHER_CASES` (label, unbalance [kg] or
    None for the shipped one, command [V])."""
    print("other cases (default integrator and rtol; errors against each case's own dopri5 rtol 1e-10 run):")
    for bearing in ("revolute", "composite"):
        for label, mass, volts in OTHER_CASES:
            model = build_model(cfg if mass is None else with_unbalance(cfg, mass), bearing)
            y_eq = static_equilibrium(model, np.full(model.n_dampers, volts))
            run, cpu = timed(model, duration, voltage=volts, initial_state=y_eq)
            reference, _ = timed(model, duration, voltage=volts, rtol=TIGHT_RTOL, initial_state=y_eq, method="dopri5")
            tub = np.max(np.abs(run.states[:, 13:16] - reference.states[:, 13:16]))
            case = np.max(np.abs(run.states[:, 0:3] - reference.states[:, 0:3]))
            print(
                f"{bearing:>10} {label:>17}: {cpu:6.2f} s CPU, {duration / cpu:6.1f}x real time, {run.steps:7d} steps, "
                f"tub err {tub:.2e} m, case err {case:.2e} m",
                flush=True,
            )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--duration", type=float, default=90.0)
    parser.add_argument(
        "--before",
        default=None,
        metavar="SRC",
        help="source folder of another mrdesign version to time in the same run",
    )
    parser.add_argument("--no-compare", action="store_true", help="skip the four-case comparison")
    parser.add_argument(
        "--other-cases",
        action="store_true",
        help="also time four cases the defaults were not tuned on (unbalance 0.2 and 1.0 kg; 1 V and 2.25 V), each "
        "against its own tight-tolerance run",
    )
    args = parser.parse_args()
    cfg = MachineConfig.reference()
    print(
        f"machine simulator benchmark: {cfg.source}, {args.duration:g} s of the spin profile, "
        f"{os.cpu_count()} cores, load average at start {os.getloadavg()[0]:.1f}"
    )
    if args.before:
        print(f"before: {args.before} (timed in subprocesses, interleaved with this version's runs)")
    print("x real time and us/rhs from CPU time (the load of other processes does not count); wall time beside")
    print(
        f"{'bearing':>10} {'method':>7} {'rtol':>7} {'cpu [s]':>8} {'wall [s]':>9} {'x real time':>11} {'steps':>8} "
        f"{'rhs evals':>10} {'us/rhs':>7} {'tub err [m]':>12} {'case err [m]':>12} {'peak/RMS err [mm]':>17} "
        f"{'violation [m]':>13}"
    )
    ratios = []
    with tempfile.TemporaryDirectory() as tmp:
        for bearing in ("revolute", "composite"):
            model = build_model(cfg, bearing)
            y_eq = static_equilibrium(model)
            modes = modal_analysis(model, y_eq)
            simulate(model, 0.5, initial_state=y_eq)  # compile (numba caches it on disk after the first run)
            simulate(model, 0.5, initial_state=y_eq, method="dopri5")
            cpus, walls, old_cpus, old_walls = [], [], [], []
            old = None
            for _ in range(args.repeat):
                default, cpu = timed(model, args.duration, initial_state=y_eq)
                cpus.append(cpu)
                walls.append(default.wall_seconds)
                if args.before:
                    old = before_run(args.before, bearing, args.duration, tmp)
                    old_cpus.append(old["cpu"])
                    old_walls.append(old["wall"])
            cpu, wall = statistics.median(cpus), statistics.median(walls)
            reference, ref_cpu = timed(model, args.duration, rtol=TIGHT_RTOL, initial_state=y_eq, method="dopri5")
            fine, fine_cpu = timed(model, args.duration, rtol=FINE_RTOL, initial_state=y_eq)
            coarse, coarse_cpu = timed(model, args.duration, rtol=COARSE_RTOL, initial_state=y_eq)
            rows = [
                ("default", default, cpu, wall),
                ("finer", fine, fine_cpu, fine.wall_seconds),
                ("coarse", coarse, coarse_cpu, coarse.wall_seconds),
                ("reference", reference, ref_cpu, reference.wall_seconds),
            ]
            for label, res, c, w in rows:
                tub, case, summ = errors(res, reference, modes) if res is not reference else (0.0, 0.0, 0.0)
                print(
                    f"{bearing:>10} {('ark5' if res is not reference else 'dopri5'):>7} {res.rtol:7.0e} {c:8.2f} "
                    f"{w:9.2f} {args.duration / c:11.1f} {res.steps:8d} {res.rhs_evaluations:10d} "
                    f"{1e6 * c / res.rhs_evaluations:7.2f} {tub:12.2e} {case:12.2e} {summ:17.2e} "
                    f"{res.max_violation_m:13.1e}   {label}"
                )
            if old is not None:
                c_old, w_old = statistics.median(old_cpus), statistics.median(old_walls)
                tub = np.max(np.abs(old["states"][:, 13:16] - reference.states[:, 13:16]))
                case = np.max(np.abs(old["states"][:, 0:3] - reference.states[:, 0:3]))
                print(
                    f"{bearing:>10} {'before':>7} {old['rtol']:7.0e} {c_old:8.2f} {w_old:9.2f} "
                    f"{args.duration / c_old:11.1f} {old['steps']:8d} {old['rhs']:10d} "
                    f"{1e6 * c_old / old['rhs']:7.2f} {tub:12.2e} {case:12.2e} {'':>17} {'':>13}   "
                    "before (default of that version)"
                )
                ratios.append(
                    f"{bearing}: {c_old / cpu:.2f}x less CPU time than before ({c_old:.2f} s -> {cpu:.2f} s; "
                    f"median walls {w_old:.2f} s -> {wall:.2f} s)"
                )
        if args.other_cases:
            other_cases(cfg, args.duration)
        if not args.no_compare:
            compare_wall(None, tmp, False)  # warm-up: the closed loop and the control laws compiled and cached
            for figures in (False, True):
                for _ in range(args.repeat):
                    load = os.getloadavg()[0]
                    new, new_cpu = compare_wall(None, tmp, figures)
                    line = (
                        f"four-case comparison {'with' if figures else 'without'} figures: {new:.1f} s wall, "
                        f"{new_cpu:.1f} s CPU (all processes)"
                    )
                    if args.before:
                        old, old_cpu = compare_wall(args.before, tmp, figures)
                        line += (
                            f"; before: {old:.1f} s wall, {old_cpu:.1f} s CPU ({old / new:.2f}x wall, "
                            f"{old_cpu / new_cpu:.2f}x CPU)"
                        )
                    print(line + f", load average {load:.1f} at its start", flush=True)
    for r in ratios:
        print(r)
    print(f"load average at end {os.getloadavg()[0]:.1f}")
    print(
        f"targets: >= 100x real time (revolute) and >= 50x (composite) at rtol = {DEFAULT_RTOL:g}, today's accuracy; "
        "four-case comparison <= 10 s"
    )


if __name__ == "__main__":
    main()
