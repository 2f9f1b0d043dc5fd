"""Time the command line's start: ``mrdesign --help``, ``--version`` and ``mrdesign <cmd> --help`` (targets 0.3 s and
0.5 s), this tree against another one in the same run.

Each repetition is a fresh interpreter, ``python -m mrdesign ARGS`` with a source tree's ``src/`` first on
``PYTHONPATH``; the trees alternate command by command, so both see the same machine load. Wall and CPU time
(user + system of the child) are medians of ``--repeat`` runs; a bare ``python -c pass`` is timed the same way as
the floor no command can go below. The ratio old / new of the wall times is printed per command.

Run: python benchmarks/cli_startup.py --old PATH_OF_ANOTHER_CHECKOUT [--repeat 7]
"""

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = [
    ("--help",),
    ("--version",),
    *((name, "--help") for name in ("fem", "map", "machine", "fit", "tune", "run", "sweep", "optimize")),
]


def one_run(src, argv):
    """(wall s, CPU s) of one fresh ``python -m mrdesign *argv`` (or ``python -c pass`` for argv None)."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    cmd = [sys.executable, "-c", "pass"] if argv is None else [sys.executable, "-m", "mrdesign", *argv]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, check=argv is not None)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", required=True, help="the other source tree (a checkout holding src/mrdesign)")
    parser.add_argument("--repeat", type=int, default=7, help="runs per command and tree (default 7)")
    args = parser.parse_args()
    trees = {"old": Path(args.old) / "src", "new": ROOT / "src"}
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    print(f"old: {trees['old']}\nnew: {trees['new']}\n")
    floor = [one_run(trees["new"], None) for _ in range(args.repeat)]
    print(f"{'python -c pass':<22} wall {statistics.median(w for w, _ in floor):.3f} s")
    print(f"\n{'command':<22} {'old wall':>9} {'old CPU':>8} {'new wall':>9} {'new CPU':>8} {'old/new':>8}  target")
    for argv in COMMANDS:
        times = {k: [] for k in trees}
        for _ in range(args.repeat):
            for name, src in trees.items():  # alternating: the same load for both
                times[name].append(one_run(src, argv))
        med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in times.items()}
        target = 0.3 if len(argv) == 1 else 0.5
        print(
            f"{' '.join(argv):<22} {med['old'][0]:9.3f} {med['old'][1]:8.3f} {med['new'][0]:9.3f} {med['new'][1]:8.3f} "
            f"{med['old'][0] / med['new'][0]:8.1f}  {target:g} s {'met' if med['new'][0] <= target else 'MISSED'}"
        )


if __name__ == "__main__":
    main()
