"""The machine kernel against another source tree of mrdesign, in one run: speed and identity of the results.

For each case (bearing × controller off/on/pi) both trees run the same simulation in fresh subprocesses, alternating
tree by tree and repeat by repeat so that the load of a shared machine falls on both alike. Each run warms the
compiled kernels up on a short run first, then times ``simulate`` (process CPU time and wall time); the time
histories (states, auxiliary outputs, commands) of the first repeat are compared element by element. A first run
with empty kernel caches (``NUMBA_CACHE_DIR`` set to a fresh folder) gives each tree's compilation time.

    python benchmarks/machine_kernel.py --before /tmp/old/src [--repeat 3] [--duration 20] [--cases off,on,pi]

``--before`` is the ``src`` folder of the other tree (e.g. ``git archive <commit> src | tar -x -C /tmp/old``); this
tree is the ``src`` folder next to this script.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE_SRC = Path(__file__).resolve().parents[1] / "src"

# one timed run in a subprocess with the tree under test first on the path
_RUN = """
import json, sys, time, numpy as np
from mrdesign.machine.config import MachineConfig
from mrdesign.machine.equilibrium import static_equilibrium
from mrdesign.machine.model import build_model
from mrdesign.machine.simulate import simulate
from mrdesign.control.controllers import Limits
from mrdesign.control.library import make_controller
bearing, case, duration, out = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
cfg = MachineConfig.reference()
model = build_model(cfg, bearing)
cmd = cfg.command
limits = Limits(cmd.v_min, cmd.v_max, 1e-3)
first = time.perf_counter()
def run(d):
    if case == "pi":
        c = make_controller("pi", None, limits)
        return simulate(model, d, controller=c, initial_state=y)
    return simulate(model, d, voltage=cmd.v_max if case == "on" else cmd.v_min, initial_state=y)
y = static_equilibrium(model)
run(0.2)
warm = time.perf_counter() - first
cpu = time.process_time()
r = run(duration)
cpu = time.process_time() - cpu
np.savez(out, states=r.states, aux=r.aux, volts=r.volts)
print(json.dumps({"wall": r.wall_seconds, "cpu": cpu, "steps": r.steps, "rhs": r.rhs_evaluations, "warm": warm}))
"""


def run(src, bearing, case, duration, out, cache_dir=None):
    env = dict(os.environ, PYTHONPATH=str(src))
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    done = subprocess.run(
        [sys.executable, "-c", _RUN, bearing, case, str(duration), str(out)],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode:
        raise RuntimeError(f"{src} {bearing} {case} failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, help="src folder of the other tree")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time per timed run [s]")
    ap.add_argument("--cases", default="off,on,pi")
    ap.add_argument("--bearings", default="revolute,composite")
    ap.add_argument("--no-compile", action="store_true", help="skip the compilation-time runs")
    args = ap.parse_args()
    trees = {"before": Path(args.before).resolve(), "this": HERE_SRC}
    cases = args.cases.split(",")
    bearings = args.bearings.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if not args.no_compile:
            for name, src in trees.items():  # compilation: first run with an empty kernel cache
                rec = run(src, "revolute", "pi", 0.2, tmp / f"c_{name}.npz", cache_dir=tmp / f"cache_{name}")
                print(f"compile+first run (revolute, pi, empty cache): {name:>6} {rec['warm']:6.1f} s", flush=True)
        cpu = {(b, c, n): [] for b in bearings for c in cases for n in trees}
        for rep in range(args.repeat):
            for b in bearings:
                for c in cases:
                    order = list(trees) if rep % 2 == 0 else list(trees)[::-1]
                    for name in order:
                        rec = run(trees[name], b, c, args.duration, tmp / f"{name}_{b}_{c}_{rep}.npz")
                        cpu[b, c, name].append(rec["cpu"])
                        print(
                            f"rep {rep} {b:>9} {c:>3} {name:>6}: cpu {rec['cpu']:6.2f} s, steps {rec['steps']}",
                            flush=True,
                        )
        print("\ncase            before cpu [s]  this cpu [s]  ratio this/before: median  min    max |diff|")
        ratios, mins = [], []
        for b in bearings:
            for c in cases:
                old, new = statistics.median(cpu[b, c, "before"]), statistics.median(cpu[b, c, "this"])
                ratios.append(new / old)
                mins.append(min(cpu[b, c, "this"]) / min(cpu[b, c, "before"]))
                a, z = np.load(tmp / f"before_{b}_{c}_0.npz"), np.load(tmp / f"this_{b}_{c}_0.npz")
                diff = max(float(np.max(np.abs(a[k] - z[k]))) for k in ("states", "aux", "volts"))
                same = all(np.array_equal(a[k], z[k]) for k in ("states", "aux", "volts"))
                print(
                    f"{b:>9} {c:>3}     {old:8.2f}      {new:8.2f}          {new / old:6.3f}  {mins[-1]:6.3f}"
                    f"    {diff:.3g}{' (bit for bit)' if same else ''}"
                )
        geo = [float(np.exp(np.mean(np.log(r)))) for r in (ratios, mins)]
        print(f"\ngeometric mean of the ratios: {geo[0]:.3f} (medians), {geo[1]:.3f} (minima)")


if __name__ == "__main__":
    main()
