"""Time of the controller tuner (``mrdesign.control.tune.tune``) and its results, against an earlier version measured
in the same run (prints figures).

One tuning (default: ``pi`` on the reference machine, 6 s of the spin profile, a budget of 6 simulations,
Nelder-Mead, no reference controllers) is timed after a warm-up that compiles the kernels, in a subprocess per run
so that each starts alike. ``--before SRC`` times the same tuning with another source tree of mrdesign (its ``src``
folder, e.g. ``git archive <commit> src | tar -x -C /tmp/old``), interleaved with this version's runs so that the
load of a shared machine falls on both alike, and says whether both evaluated the same gains to the same costs.

    python benchmarks/tune.py [--repeat 3] [--controller pi] [--duration 6] [--budget 6] [--before /tmp/old/src]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

_RUN = """
import json, sys, time
from mrdesign.control.tune import tune
controller, duration, budget = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
options = dict(duration=duration, method="nelder-mead", references=())
tune(controller, budget=1, **options)  # warm-up: compile the kernels (numba caches them on disk)
wall, cpu = time.perf_counter(), time.process_time()
r = tune(controller, budget=budget, **options)
wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
print(json.dumps({"wall": wall, "cpu": cpu, "history": r.history, "best": r.best["cost"]}))
"""

SRC = Path(__file__).resolve().parents[1] / "src"


def run(src: Path, args) -> dict:
    """One timed tuning with the mrdesign of ``src`` in a fresh process."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    command = [sys.executable, "-c", _RUN, args.controller, str(args.duration), str(args.budget)]
    out = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--controller", default="pi")
    parser.add_argument("--duration", type=float, default=6.0)
    parser.add_argument("--budget", type=int, default=6)
    parser.add_argument("--before", default=None, metavar="SRC", help="src folder of another mrdesign version")
    args = parser.parse_args()
    print(
        f"tuner benchmark: {args.controller}, {args.duration:g} s, budget {args.budget}, Nelder-Mead; "
        f"{os.cpu_count()} cores, load average at start {os.getloadavg()[0]:.1f}"
    )
    versions = {"this": SRC} | ({"before": Path(args.before)} if args.before else {})
    runs = {name: [] for name in versions}
    for _ in range(args.repeat):
        for name, src in versions.items():
            runs[name].append(run(src, args))
    print(f"{'version':>8} {'cpu [s] median':>15} {'wall [s] median':>16} {'best J':>10}  cpu of each run [s]")
    for name, rs in runs.items():
        cpu = statistics.median(r["cpu"] for r in rs)
        wall = statistics.median(r["wall"] for r in rs)
        each = ", ".join(f"{r['cpu']:.2f}" for r in rs)
        print(f"{name:>8} {cpu:15.2f} {wall:16.2f} {rs[0]['best']:10.6f}  {each}")
    if args.before:
        this, before = runs["this"][0], runs["before"][0]
        same = this["history"] == before["history"]
        ratio = statistics.median(r["cpu"] for r in runs["this"]) / statistics.median(r["cpu"] for r in runs["before"])
        print(f"this / before CPU time: {ratio:.3f}; same gains and costs evaluated: {same}")


if __name__ == "__main__":
    main()
