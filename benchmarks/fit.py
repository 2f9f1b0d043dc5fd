"""Timing of the Bouc-Wen identification stages (prints figures; not part of the test run).

1. Synthetic: the published Spencer et al. (1997) set, 0/0.75/1.5/2.25 V x (2.5 Hz 1.5 cm, 1 Hz 1 cm), 2 % noise.
2. ``mrdesign fit --data`` end to end on a laboratory programme (issue 12: 12 tests, 0-2.25 V, 0.5-1.5 cm,
   1-5 Hz, 3 cycles, 2 kHz, x/xdot/force noise, from the independent generator tests/lab_generator.py;
   target <= 15 s), and with ``--old PATH`` the same command of an earlier source tree in the same run.
3. The full ``mrdesign fit`` of the default geometry: FEM -> maps -> virtual tests -> fit (target <= 60 s).

Run: python benchmarks/fit.py [--old PATH] [--repeat 3] [--skip-geometry]
"""

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mrdesign.damper.boucwen import BoucWenParameters, simulate
from mrdesign.fit.identify import FitOptions, identify
from mrdesign.fit.simulator import simulate_constant_command
from mrdesign.fit.testdata import DamperRecord

ROOT = Path(__file__).resolve().parents[1]


def synthetic_records():
    p = BoucWenParameters.thesis()
    rng = np.random.default_rng(7)
    records = []
    for v in (0.0, 0.75, 1.5, 2.25):
        for f, amplitude in ((2.5, 0.015), (1.0, 0.010)):
            w = 2 * np.pi * f
            t = np.linspace(0, 2.5 / f, int(2500 / f) + 1)
            sim = simulate(
                p,
                t,
                lambda s, a=amplitude, w=w: a * np.sin(w * s),
                v,
                xdot=lambda s, a=amplitude, w=w: a * w * np.cos(w * s),
            )
            force = sim.F_N.to_numpy()
            records.append(
                DamperRecord(
                    f"{v}V_{f}Hz",
                    t,
                    sim.x_m.to_numpy(),
                    sim.xdot_m_s.to_numpy(),
                    force + rng.normal(0, 0.02 * np.abs(force).max(), force.size),
                    v,
                    None,
                    "table",
                )
            )
    return records


def lab_programme(folder):
    sys.path.insert(0, str(ROOT / "tests"))
    import lab_generator as lab

    table, _ = lab.run_programme(lab.fit_programme(), lab.Sensors(), seed=1)
    path = Path(folder) / "lab_tests.csv"
    table.to_csv(path, index=False)
    return path, len(table)


def time_cli(tree, data, out, repeat):
    """Wall-clock and CPU seconds of ``python -m mrdesign fit --data`` (figures included) from a source tree.

    The CPU time (user + system of the child) is the better figure on a shared, loaded machine, where the wall
    clock also counts the time other processes hold the cores.
    """
    env = {**os.environ, "PYTHONPATH": str(Path(tree) / "src")}
    times, cpu = [], []
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        run = subprocess.run(
            [sys.executable, "-m", "mrdesign", "fit", "--data", str(data), "--out", str(out)],
            cwd=tree,
            capture_output=True,
            text=True,
            env=env,
        )
        times.append(time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
        if run.returncode:
            print(run.stderr[-1500:])
            break
    stage = [line for line in run.stdout.splitlines() if line.startswith("mrdesign fit:")]
    return times, cpu, stage[0] if stage else ""


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--old", default=None, help="source tree of an earlier mrdesign to time on the same data")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--skip-geometry", action="store_true")
    args = parser.parse_args()
    p = BoucWenParameters.thesis()
    steps, lanes, tests = 2000, 75, 8
    x = np.tile(0.015 * np.sin(np.linspace(0, 5 * np.pi, steps + 1))[:, None], (1, tests))
    xd = np.gradient(x, 1e-3, axis=0)
    alpha = np.full((lanes, tests), p.alpha_a)
    simulate_constant_command(alpha, p.c0a, p.c1a, p.k0, p.gamma, p.beta, p.A, 2.0, x, xd, 1e-3)  # compile / load
    start = time.perf_counter()
    simulate_constant_command(alpha, p.c0a, p.c1a, p.k0, p.gamma, p.beta, p.A, 2.0, x, xd, 1e-3)
    elapsed = time.perf_counter() - start
    print(
        f"fast simulator: {lanes} x {tests} lanes x {steps} steps in {1e3 * elapsed:.1f} ms "
        f"({1e9 * elapsed / (lanes * tests * steps):.0f} ns per lane-step)"
    )

    start = time.perf_counter()
    records = synthetic_records()
    print(f"synthetic tests (LSODA): {len(records)} tests in {time.perf_counter() - start:.2f} s")
    result = identify(records, FitOptions(), progress=lambda m: print("  " + m))
    s = result.seconds
    print(
        f"synthetic identification: per level {s['per_level']:.2f} s, joint {s['joint']:.2f} s, "
        f"check {s['check']:.2f} s, total {s['total']:.2f} s; max NRMSE {100 * max(result.nrmse.values()):.2f} %"
    )

    with tempfile.TemporaryDirectory() as tmp:
        data, rows = lab_programme(tmp)
        print(f"lab programme: 12 tests, {rows} samples at 2 kHz (x, xdot and force noise)")
        results = {}
        for tag, tree in (("new", ROOT), ("old", args.old)):
            if tree is None:
                continue
            times, cpu, stage = time_cli(tree, data, Path(tmp) / tag / "damper.toml", args.repeat)
            results[tag] = (float(np.median(times)), float(np.median(cpu)))
            print(
                f"  {tag}: mrdesign fit --data end to end (figures included): wall median {results[tag][0]:.1f} s "
                f"of {', '.join(f'{t:.1f}' for t in times)} s; CPU median {results[tag][1]:.1f} s of "
                f"{', '.join(f'{t:.1f}' for t in cpu)} s; load average {os.getloadavg()[0]:.1f} on "
                f"{os.cpu_count()} cores\n    {stage}"
            )
        if len(results) == 2:
            print(
                f"  new / old = {results['new'][0] / results['old'][0]:.2f} (wall), "
                f"{results['new'][1] / results['old'][1]:.2f} (CPU)"
            )
        if args.skip_geometry:
            return
        start = time.perf_counter()
        cmd = [sys.executable, "-m", "mrdesign", "fit", "--out", f"{tmp}/damper.toml", "--cache", f"{tmp}/cache"]
        run = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        elapsed = time.perf_counter() - start
        tail = [line for line in run.stdout.splitlines() if line.startswith(("mrdesign fit:", "stages:"))]
        print(f"mrdesign fit (default geometry, cold FEM cache, end to end): {elapsed:.1f} s, exit {run.returncode}")
        print("  " + "\n  ".join(tail))
        if run.returncode:
            print(run.stderr[-2000:])


if __name__ == "__main__":
    main()
