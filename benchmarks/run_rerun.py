"""Time a no-change re-run of ``mrdesign run`` (target <= 2 s) and list what it imports.

The pipeline's output folder must be complete already (run it once). Each repetition is a fresh interpreter,
``python -m mrdesign run PIPELINE``; wall and CPU time (user + system of the child) are reported as medians of
``--repeat`` runs, and ``python -X importtime`` of one more run gives the import time of the heaviest top-level
packages. ``--old PATH`` times the same command of another source tree (its ``src/`` on ``PYTHONPATH``) in the
same session, interleaved, so both see the same machine load.

``--full-check`` removes the run's ``stage-keys.json`` before each run, so the keys are computed from the parsed
design and materials (what the first re-run after an edit of the package does).

Run: python benchmarks/run_rerun.py [--old PATH] [--repeat 5] [--full-check]
                                     [--pipeline pipelines/washer-case-study.toml]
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
HEAVY = ("numpy", "pandas", "scipy", "skfem", "numba", "matplotlib", "gmsh", "dask", "distributed", "pyarrow")


def one_run(src: Path, pipeline: str, importtime: bool = False, full_check: bool = False):
    """(wall s, CPU s, stderr) of one fresh ``python -m mrdesign run`` with ``src`` first on the path."""
    if full_check:
        for memo in (ROOT / "out").glob("*/stage-keys.json"):
            memo.unlink()
    env = {**os.environ, "PYTHONPATH": str(src)}
    cmd = [sys.executable, *(["-X", "importtime"] if importtime else []), "-m", "mrdesign", "run", pipeline]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{done.stderr}")
    if "ran nothing" not in done.stdout:
        raise SystemExit(f"not a no-change run (run the pipeline once first):\n{done.stdout}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, done.stderr


def imports(stderr: str):
    """({package: import time of its own modules [s]}, total [s]) from ``-X importtime`` output (self times,
    which are exclusive, summed per top-level package name)."""
    found, total = {}, 0.0
    for line in stderr.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        self_us, _, name = line[len("import time:") :].split("|")
        top = name.strip().split(".")[0]
        found[top] = found.get(top, 0.0) + int(self_us) / 1e6
        total += int(self_us) / 1e6
    return found, total


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", type=Path, default=None, help="another source tree to time in the same session")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--pipeline", default="pipelines/washer-case-study.toml")
    parser.add_argument("--full-check", action="store_true", help="remove the key record before each run")
    args = parser.parse_args()
    trees = {"this tree": ROOT / "src"}
    if args.old:
        trees = {"old tree": args.old.resolve() / "src", **trees}
    times = {name: [] for name in trees}
    for _ in range(args.repeat):
        for name, src in trees.items():
            wall, cpu, _ = one_run(src, args.pipeline, full_check=args.full_check)
            times[name].append((wall, cpu))
    load = os.getloadavg()[0]
    print(
        f"no-change re-run of mrdesign run {args.pipeline}{' (full key check)' if args.full_check else ''}; "
        f"median of {args.repeat}; load average {load:.1f}"
    )
    for name, src in trees.items():
        wall = statistics.median(w for w, _ in times[name])
        cpu = statistics.median(c for _, c in times[name])
        found, total = imports(one_run(src, args.pipeline, importtime=True, full_check=args.full_check)[2])
        heavy = {k: v for k, v in found.items() if k in HEAVY and v > 0}
        print(
            f"{name} ({src}): wall {wall:.2f} s, CPU {cpu:.2f} s (runs: "
            + ", ".join(f"{w:.2f}" for w, _ in times[name])
            + f" s); imports {total:.2f} s"
        )
        print(
            "  heavy packages imported: "
            + (", ".join(f"{k} {v:.2f} s" for k, v in sorted(heavy.items(), key=lambda kv: -kv[1])) or "none")
        )
    if args.old:
        old, new = (statistics.median(c for _, c in times[n]) for n in trees)
        print(f"CPU time ratio this/old: {new / old:.2f}")


if __name__ == "__main__":
    main()
