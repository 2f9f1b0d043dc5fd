"""Where the default fit stops: broadband records of a damper that is not a modified Bouc-Wen (issue 22).

Two records of ``--duration`` seconds at 3 kHz from ``tests/lab_mismatch.py`` (a current driver's second-order
lag, a fluid response lag, a Bingham/Herschel-Bulkley element behind the fluid's compressibility and inertia,
Stribeck seal friction; random 0-50 Hz displacement of +-6 mm, the command switched at random between 0 and
2.25 V about 40 times a second), recorded with the sensors of ``benchmarks/fit_broadband.py``: 5 um
displacement noise, 1 um quantisation, 1.5 % force noise, no velocity column, the command as a DAQ measures it
(ringing by 0.43 V at every switch). ``mrdesign fit --data`` runs on the first record with its last half held out
(``--holdout 0.5``) and the second held out whole (``--holdout-tests r2``), with default options and with each
option set of ``--variants``. Each parameter file is scored by the independent Spencer model of
``benchmarks/fit_measured.py`` (compiled RK4 on the recorded x, its Savitzky-Golay derivative and the clipped
recorded command). Printed: the held-out NRMSE printed by the fit and the independent one on the same window,
their ratio, and the noise floor (the generator's noise-free force against the recorded one).

    python benchmarks/fit_mismatch.py [--duration 12] [--variants "--motion as-recorded;--exponent 1.5"]
        [--cache DIR] [--json results/fit/mismatch/results.json]
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))
import fit_measured as fm  # noqa: E402
import lab_generator as lab  # noqa: E402
import lab_mismatch  # noqa: E402
from spencer_reference import model_force, nrmse  # noqa: E402

SENSORS = lab.Sensors(rate=3000.0, velocity_column=False, command_noise=0.01, command_overshoot=0.43)
VARIANTS = "--motion as-recorded;--filter symmetric;--exponent 1.5;--exponent 1.2"
HOLDOUT = 0.5


def records(duration: float, cache: Path | None):
    """The two recorded tables and their noise-free forces (generated, or read from ``cache``)."""
    name = f"mismatch_{duration:g}s.csv"
    if cache is not None and (cache / name).exists():
        both = pd.read_csv(cache / name)
        return both.drop(columns="F_true_N"), both["F_true_N"].to_numpy()
    tests = [lab.BroadbandTest("r1", duration=duration, seed=11), lab.BroadbandTest("r2", duration=duration, seed=12)]
    start = time.perf_counter()
    table, truth = lab_mismatch.run_programme(tests, SENSORS, seed=7)
    print(f"generated 2 x {duration:g} s at 3 kHz in {time.perf_counter() - start:.0f} s")
    true_force = np.concatenate([truth[n]["F_N"].to_numpy() for n in ("r1", "r2")])
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
        table.assign(F_true_N=true_force).to_csv(cache / name, index=False)
    return table, true_force


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=12.0, help="length of each record [s]")
    parser.add_argument("--variants", default=VARIANTS, help="option sets besides the default, ';'-separated")
    parser.add_argument("--cache", type=Path, default=None, help="folder to keep the generated records in")
    parser.add_argument("--json", type=Path, default=None, help="write every figure here")
    args = parser.parse_args()
    table, true_force = records(args.duration, args.cache)
    cols = {n: fm.si_columns(table[table["test"] == n]) for n in ("r1", "r2")}
    truth = dict(zip(("r1", "r2"), np.split(true_force, [int((table["test"] == "r1").sum())])))
    t1 = cols["r1"]["t"]
    splits = {"r1": float(t1[0] + (1 - HOLDOUT) * (t1[-1] - t1[0]))}
    floor = {}
    for n, c in cols.items():
        for window, mask in fm.windows(c["t"], splits.get(n)).items():
            floor[(n, window)] = nrmse(truth[n][mask], c["F"][mask])
    rows, report = [], {"floor": {" | ".join(k): v for k, v in floor.items()}, "runs": {}}
    variants = [""] + [v.strip() for v in args.variants.split(";") if v.strip()]
    with tempfile.TemporaryDirectory() as tmp:
        for k, variant in enumerate(variants):
            summary, path, wall = fm.run_fit(table, ["r2"], HOLDOUT, shlex.split(variant), Path(tmp) / str(k))
            p = fm.fitted_parameters(path)
            printed = summary.get("nrmse_held_out", {})
            printed_tail = next(v for key, v in printed.items() if key.startswith("r1 ["))
            scores = {}
            for n, c in cols.items():
                model = model_force(p, c["t"], c["x"], c["xdot"], c["V"])
                for window, mask in fm.windows(c["t"], splits.get(n)).items():
                    scores[(n, window)] = nrmse(model[mask], c["F"][mask])
            tail, whole = scores[("r1", "held-out part")], scores[("r2", fm.PRINTED_WINDOW)]
            label = variant or "default"
            rows.append(
                f"| {label} | {100 * printed_tail:.2f} % | {100 * tail:.2f} % | {printed_tail / tail:.3f} | "
                f"{100 * printed['r2']:.2f} % | {100 * whole:.2f} % | {printed['r2'] / whole:.3f} | "
                f"{100 * scores[('r2', 'held out (whole record)')]:.2f} % | {wall:.0f} |"
            )
            report["runs"][label] = {
                "printed_held_out": printed,
                "independent": {" | ".join(key): v for key, v in scores.items()},
                "wall_s": wall,
                "parameters": p,
            }
            print(rows[-1], flush=True)
    head = (
        "| options | printed r1 tail | independent r1 tail | ratio | printed r2 | independent r2 | ratio | "
        "independent r2 after 0.5 s | fit wall [s] |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    )
    print("\n" + head + "\n" + "\n".join(rows))
    print(
        "noise floor (noise-free generator force against the recorded one): "
        + ", ".join(f"{n} {w}: {100 * v:.2f} %" for (n, w), v in floor.items())
    )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
