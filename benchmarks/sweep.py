"""Parallel efficiency of ``mrdesign sweep``: a 24-point geometry sweep (FEM + force-velocity map per point) of
the washer damper (gap height x coil turns, ``pipelines/washer-gap-turns.toml`` with a map of 21 velocities at
each of 3 currents) on a dask.distributed LocalCluster of 1 and of 2 worker processes (one thread each).

Each run starts from an empty output folder (no cached points). Reported: the wall time of the sweep with the
cluster already up (the points only), the cluster's start-up time, the sums of the points' own wall and CPU
times, the workers' occupancy (sum of point wall times / (n T_n): what Dask's scheduling loses) and the
parallel efficiency E = T1 / (n T_n). On a machine shared with other jobs E also contains their load (the
points' own wall times grow while their CPU times do not); the occupancy does not.

    python benchmarks/sweep.py [--workers 1,2] [--out results/sweep/benchmark.txt]

``--kind machine``: a small machine sweep instead (controller off/on x three unbalance masses, a short spin-up, the
shipped washer fit as the damper file), in-process and on a LocalCluster of each ``--workers``, after one warm-up
point (the simulator compiled and cached); with the time one read of the damper file costs, which a point no longer
pays since the sweep passes the FittedDamper object. Run it with each tree's code on the path to compare them:

    PYTHONPATH=/path/to/other/src python benchmarks/sweep.py --kind machine --out /tmp/other.txt
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from distributed import Client, LocalCluster

from mrdesign.io import write_text
from mrdesign.pipeline.sweep import Sweep, run_sweep

ROOT = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--out", default=str(ROOT / "results" / "sweep" / "benchmark.txt"))
    parser.add_argument("--kind", choices=("design", "machine"), default="design")
    parser.add_argument("--duration", type=float, default=2.0, help="spin-up of a machine point [s]")
    parser.add_argument("--repeat", type=int, default=1, help="in-process runs of the machine sweep")
    args = parser.parse_args()
    if args.kind == "machine":
        return machine_sweep(args)
    sweep = Sweep.from_toml(ROOT / "pipelines" / "washer-gap-turns.toml")
    sweep.evaluate["currents_A"] = [0.0, 0.5, 1.0]
    sweep.evaluate["map_velocities_m_s"] = [round(-0.25 + 0.025 * k, 12) for k in range(21)]
    lines = [
        f"benchmarks/sweep.py: {len(sweep.points())}-point sweep of {sweep.design_file.name} "
        f"({', '.join(sweep.parameters)}), FEM at {sweep.evaluate['currents_A']} A + a 21-velocity map per point; "
        f"{os.cpu_count()} cores, load average before: {os.getloadavg()[0]:.1f}"
    ]
    times, cpu_times = {}, {}
    for n in (int(x) for x in args.workers.split(",")):
        t0 = time.perf_counter()
        cluster = LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
        )
        client = Client(cluster)
        startup = time.perf_counter() - t0
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            result = run_sweep(sweep, tmp, scheduler=client, figures=False)
            wall = time.perf_counter() - t0
        client.close()
        cluster.close()
        work = float(result.table["seconds"].sum())
        cpu = float(result.table["cpu_seconds"].sum())
        times[n] = wall
        cpu_times[n] = cpu / (work / (n * wall))  # CPU seconds the points needed, per busy fraction
        lines.append(
            f"{n} worker(s): {wall:6.1f} s for the points (cluster start-up {startup:.1f} s); sum of point "
            f"wall times {work:.1f} s, of their CPU times {cpu:.1f} s; workers busy {work / (n * wall):.0%} "
            f"of the time; {result.failed} failed; load average after {os.getloadavg()[0]:.1f}"
        )
    if 1 in times:
        for n, t in times.items():
            if n > 1:
                lines.append(
                    f"parallel efficiency on {n} workers: T1 / ({n} T{n}) = {times[1] / (n * t):.2f} "
                    f"(speed-up {times[1] / t:.2f}); from the points' CPU times and the occupancy (what "
                    f"it would be with a core per worker): {cpu_times[1] / cpu_times[n]:.2f}"
                )
    text = "\n".join(lines) + "\n"
    print(text, end="")
    write_text(args.out, text)


MACHINE_SWEEP = """
name = "bench-machine"
kind = "machine"
[machine]
damper = "{damper}"
duration_s = {duration}
[parameters]
controller = ["off", "on"]
"unbalance.mass" = [0.3, 0.5, 0.8]
"""


def machine_sweep(args):
    import mrdesign
    from mrdesign.damper.fitted import FittedDamper

    damper = ROOT / "results" / "fit" / "washer.toml"
    reads = 50
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(reads):
        FittedDamper.from_toml(damper)
    read_ms, read_cpu_ms = (1e3 * (time.perf_counter() - t0) / reads, 1e3 * (time.process_time() - c0) / reads)
    lines = [
        f"benchmarks/sweep.py --kind machine: mrdesign from {Path(mrdesign.__file__).parent}; 6 points (controller "
        f"off/on x unbalance 0.3/0.5/0.8 kg), {args.duration:g} s spin-up each, damper {damper.name}; "
        f"{os.cpu_count()} cores, load average before: {os.getloadavg()[0]:.1f}",
        f"one read of the damper file (FittedDamper.from_toml, mean of {reads}): {read_ms:.2f} ms wall, "
        f"{read_cpu_ms:.2f} ms CPU",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "sweep.toml").write_text(MACHINE_SWEEP.format(damper=damper, duration=args.duration))
        sweep = Sweep.from_toml(tmp / "sweep.toml")
        warm = Sweep.from_toml(tmp / "sweep.toml")
        warm.parameters = {"controller": ["off"], "unbalance.mass": [0.3]}
        run_sweep(warm, tmp / "warm-up", scheduler="in-process", figures=False)  # compiles the simulator once
        runs = ["in-process"] * args.repeat + [int(x) for x in args.workers.split(",") if x]
        for k, n in enumerate(runs):
            cluster = client = None
            if n != "in-process":
                cluster = LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
                )
                client = Client(cluster)
            t0 = time.perf_counter()
            result = run_sweep(sweep, tmp / f"run{k}", scheduler=client or "in-process", figures=False)
            wall = time.perf_counter() - t0
            if client is not None:
                client.close()
                cluster.close()
            work = float(result.table["seconds"].sum())
            cpu = float(result.table["cpu_seconds"].sum())
            where = "in-process" if n == "in-process" else f"{n} worker(s)"
            lines.append(
                f"{where}: {wall:6.2f} s for the sweep; per point {work / len(result.table):.3f} s wall, "
                f"{cpu / len(result.table):.3f} s CPU; {result.failed} failed; load average after "
                f"{os.getloadavg()[0]:.1f}"
            )
    text = "\n".join(lines) + "\n"
    print(text, end="")
    write_text(args.out, text)


if __name__ == "__main__":
    main()
