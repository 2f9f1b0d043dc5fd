"""Identification from broadband characterisation records (issue 22): speed, held-out error, the printed error.

Two 12 s records at 3 kHz of the same damper (Spencer et al. 1997 Table 1) come from the independent generator
``tests/lab_generator.py`` (``BroadbandTest``: random 0-50 Hz displacement of +-6 mm, the command switched at
random between 0 and 2.25 V about 40 times a second; scipy LSODA at rtol 1e-9 on its own equations), recorded
with 5 um displacement noise and 1 um quantisation, 1.5 % force noise, no velocity column and the command as a
DAQ measures it (ringing by 0.43 V at every switch: -0.5..2.8 V). ``mrdesign fit --data`` runs with default
options on the first record, the second held out (``--holdout-tests``).

The fitted parameter file is then scored independently: the generator's equations integrated by scipy (LSODA)
driven by the recorded x and its Savitzky-Golay derivative (cubic, 11 samples: what mrdesign calls the recorded
velocity of a table without one), both linear between the samples, and the clipped recorded command, NRMSE =
RMS(model - measured) / peak-to-peak measured after 0.5 s, as the issue measures it. The generator's own
parameters scored the same way are the floor (the error of the true model on these noisy records).

    python benchmarks/fit_broadband.py [--old PATH]     # writes results/fit/broadband/

``--old PATH`` names a source tree of an earlier mrdesign whose ``mrdesign fit`` runs on the same files (with the
command clipped to 0..2.25 V by hand if it refuses the measured one).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.signal import savgol_filter

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import lab_generator as lab  # noqa: E402

OUT = ROOT / "results" / "fit" / "broadband"
SENSORS = lab.Sensors(rate=3000.0, velocity_column=False, command_noise=0.01, command_overshoot=0.43)
SCORED_FROM_S = 0.5


def independent_nrmse(p: dict, rows) -> float:
    """NRMSE of the parameter set ``p`` on one recorded test, by the generator's equations (see the docstring)."""
    t, x, force = (rows[c].to_numpy() for c in ("t_s", "x_m", "F_N"))
    xd = savgol_filter(x, 11, 3, deriv=1, delta=1.0 / SENSORS.rate)  # mrdesign's definition of the recorded ẋ
    v = np.clip(rows["V_V"].to_numpy(), 0.0, 2.25)

    def rhs(s, q):
        k = min(max(int((s - t[0]) * SENSORS.rate), 0), t.size - 2)
        w = (s - t[k]) / (t[k + 1] - t[k])
        xs, xds, vs = ((1 - w) * a[k] + w * a[k + 1] for a in (x, xd, v))
        return lab.spencer_rhs(p, xs, xds, vs)(q)[0]

    sol = solve_ivp(
        rhs,
        (t[0], t[-1]),
        [x[0], 0.0, v[0]],
        method="LSODA",
        t_eval=t,
        rtol=1e-7,
        atol=1e-10,
        max_step=1.0 / SENSORS.rate,
    )
    model = np.array([lab.spencer_rhs(p, x[k], xd[k], v[k])(sol.y[:, k])[1] for k in range(t.size)])
    keep = t >= t[0] + SCORED_FROM_S
    return float(np.sqrt(np.mean((model[keep] - force[keep]) ** 2)) / np.ptp(force[keep]))


def fitted_parameters(path: Path) -> dict:
    data = tomllib.loads(path.read_text())["parameters"]
    p = {k: float(v) for k, v in data.items()}
    if "f0" in p:
        p["x0"] = p.pop("f0") / p["k1"]
    return p


def run_fit(src: Path, data: Path, out: Path) -> tuple:
    env = {**os.environ, "PYTHONPATH": str(src)}
    argv = [sys.executable, "-m", "mrdesign", "fit", "--data", str(data), "--out", str(out), "--no-figures", "--json"]
    start = time.perf_counter()
    proc = subprocess.run(argv + ["--holdout-tests", "r2"], capture_output=True, text=True, env=env)
    if proc.returncode == 2 and "holdout" in proc.stderr:  # an older tree: no held-out option, fit r1 alone
        one = data.with_name("r1.csv")
        one.write_text("".join(line for i, line in enumerate(data.open()) if i == 0 or line.startswith("r1,")))
        start = time.perf_counter()
        proc = subprocess.run(argv[:5] + [str(one)] + argv[6:], capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        return None, wall, proc.stderr.strip().splitlines()[-1]
    summary = json.loads(proc.stdout)
    return summary, wall, ""


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", default=None, help="source tree of an earlier mrdesign for the before column")
    args = parser.parse_args()
    tests = [lab.BroadbandTest("r1", duration=12.0, seed=11), lab.BroadbandTest("r2", duration=12.0, seed=12)]
    start = time.perf_counter()
    table, _ = lab.run_programme(tests, SENSORS, seed=7, rtol=1e-9, method="LSODA")
    print(f"generated 2 x 12 s at 3 kHz in {time.perf_counter() - start:.0f} s")
    rows = {name: table[table.test == name] for name in ("r1", "r2")}
    results = {"floor (generator's parameters)": {n: independent_nrmse(lab.SPENCER_SI, r) for n, r in rows.items()}}
    trees = {"this tree": ROOT / "src"} | ({"old": Path(args.old) / "src"} if args.old else {})
    report = {}
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "records.csv"
        table.to_csv(data, index=False)
        for label, src in trees.items():
            summary, wall, error = run_fit(src, data, Path(tmp) / label.replace(" ", "_") / "d.toml")
            if summary is None and "V_V" in error:  # the old tree refuses the measured command: clip it by hand
                clipped = Path(tmp) / "clipped.csv"
                table.assign(V_V=table.V_V.clip(0.0, 2.25)).to_csv(clipped, index=False)
                summary, wall, error = run_fit(src, clipped, Path(tmp) / label.replace(" ", "_") / "d.toml")
                error = "refused the measured command (" + error + "); clipped by hand: " + ("ok" if summary else error)
            if summary is None:
                report[label] = {"error": error}
                continue
            p = fitted_parameters(Path(summary["files"][0]))
            results[label] = {n: independent_nrmse(p, r) for n, r in rows.items()}
            report[label] = {
                "wall_s": wall,
                "fit_s": summary["seconds"]["fit"],
                "printed_nrmse": summary["nrmse"],
                "printed_held_out_nrmse": summary.get("nrmse_held_out", {}),
                "note": error,
            }
    OUT.mkdir(parents=True, exist_ok=True)
    lines = [
        "| parameters | r1 (fitted) | r2 (held out) | printed r1 | printed r2 | fit [s] | command wall [s] |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for label, scores in results.items():
        info = report.get(label, {})
        printed = info.get("printed_nrmse", {}).get("r1")
        held = info.get("printed_held_out_nrmse", {}).get("r2")
        cells = [
            f"{100 * scores['r1']:.2f} %",
            f"{100 * scores['r2']:.2f} %",
            f"{100 * printed:.2f} %" if printed is not None else "-",
            f"{100 * held:.2f} %" if held is not None else "-",
            f"{info['fit_s']:.1f}" if "fit_s" in info else "-",
            f"{info['wall_s']:.1f}" if "wall_s" in info else "-",
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    text = "\n".join(lines)
    print(text)
    for label, info in report.items():
        if info.get("note") or info.get("error"):
            print(f"{label}: {info.get('note') or info.get('error')}")
    (OUT / "results.json").write_text(json.dumps({"independent_nrmse": results, "runs": report}, indent=2) + "\n")
    (OUT / "table.md").write_text(text + "\n")


if __name__ == "__main__":
    main()
