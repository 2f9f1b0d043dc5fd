"""Identification from synthetic laboratory programmes (issue 12): bias, held-out error, interval coverage.

The programmes come from the independent Spencer-model generator ``tests/lab_generator.py`` (its own equations
integrated by Radau; not mrdesign's Bouc–Wen code): 12 fitting tests (0, 0.75, 1.5, 2.25 V x 1 Hz/15 mm,
2.5 Hz/10 mm, 5 Hz/5 mm, 3 cycles, 2 kHz, the motion faded in over its first half cycle, the damper starting at
rest) and 5 held-out tests at other voltages, amplitudes and frequencies. Sensors as the issue: 1.5 % force
noise, 5 µm displacement noise with 1 µm quantisation, 0.3 % velocity noise, or no velocity column, or a +20 N
force-cell offset.

    python benchmarks/fit_lab.py [--seeds 20] [--old PATH]   # writes results/fit/lab/

In the offset scenario the new code is told the offset (``--force-offset 20``, a tare reading) and the held-out
prediction adds it; the old code had no such option (its preload absorbed the offset).
``--old PATH`` names a source tree of an earlier mrdesign (e.g. ``git worktree add /tmp/old f362bf6``) whose
``mrdesign fit --data`` runs on the same files for the before/after table.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import lab_generator as lab  # noqa: E402

OUT = ROOT / "results" / "fit" / "lab"
SCENARIOS = {
    "force noise only": lab.Sensors(x_noise=0.0, x_quantum=0.0, v_noise=0.0),
    "x, xdot noise": lab.Sensors(),
    "x noise, no xdot column": lab.Sensors(velocity_column=False),
    "x, xdot noise, +20 N offset": lab.Sensors(f_offset=20.0),
}
LAWS = {"alpha": ("alpha_a", "alpha_b"), "c0": ("c0a", "c0b"), "c1": ("c1a", "c1b")}
TRUE = lab.SPENCER_SI


def law_errors(p: dict) -> dict:
    """Largest relative error of alpha(v), c0(v), c1(v) over 0..2.25 V against the generator's set."""
    v = np.linspace(0, 2.25, 10)
    out = {}
    for law, (a, b) in LAWS.items():
        true = TRUE[a] + TRUE[b] * v
        out[law] = float(np.max(np.abs((p[a] + p[b] * v) / true - 1)))
    return out


def held_out_nrmse(parameter_file, sensors, seed, stated_offset=0.0):
    """NRMSE of the fitted file on the held-out tests (mrdesign's LSODA simulation of the exact rig motion)
    against the measured force (noise included) and against the true force."""
    from mrdesign.damper.boucwen import BoucWenParameters, simulate

    p = BoucWenParameters.from_toml(parameter_file)
    table, truth = lab.run_programme(lab.held_out_programme(), sensors, seed=seed + 1000)
    measured, exact = [], []
    for test in lab.held_out_programme():
        rows = table[table.test == test.name]
        t = rows.t_s.to_numpy()
        sim = simulate(
            p, t, lambda s, test=test: test.motion(s)[0], test.voltage, xdot=lambda s, test=test: test.motion(s)[1]
        )
        keep = t >= 0.1 * t[-1]
        model = sim.F_N.to_numpy()[keep] + stated_offset  # the rig's offset, when the fit was told it
        f = rows.F_N.to_numpy()[keep]
        measured.append(float(np.sqrt(np.mean((model - f) ** 2)) / np.ptp(f)))
        ft = truth[test.name].F_N.to_numpy()[keep] + sensors.f_offset
        exact.append(float(np.sqrt(np.mean((model - ft) ** 2)) / np.ptp(ft)))
    return measured, exact


def run_fit(cmd, cwd, env=None):
    start = time.perf_counter()
    run = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=env)
    return run, time.perf_counter() - start


def one(args):
    """Fit one programme (scenario, seed) with the current code (and the old one); return a row of results."""
    scenario, seed, old = args
    sensors = SCENARIOS[scenario]
    with tempfile.TemporaryDirectory() as tmp:
        table, _ = lab.run_programme(lab.fit_programme(), sensors, seed=seed)
        data = Path(tmp) / "tests.csv"
        table.to_csv(data, index=False)
        row = {"scenario": scenario, "seed": seed}
        for tag, tree in (("new", ROOT), ("old", old)):
            if tree is None:
                continue
            out = Path(tmp) / tag / "damper.toml"
            env = {**os.environ, "PYTHONPATH": str(Path(tree) / "src")}
            stated = sensors.f_offset if (tag == "new" and sensors.f_offset) else 0.0
            extra = ["--force-offset", repr(stated)] if stated else []
            run, seconds = run_fit(
                [
                    sys.executable,
                    "-m",
                    "mrdesign",
                    "fit",
                    "--data",
                    str(data),
                    "--out",
                    str(out),
                    "--json",
                    "--no-figures",
                ]
                + extra,
                tree,
                env,
            )
            row[f"{tag}_exit"] = run.returncode
            row[f"{tag}_seconds"] = seconds
            if run.returncode:
                row[f"{tag}_error"] = run.stderr[-500:]
                continue
            summary = json.loads(run.stdout)
            p = summary["parameters"]
            for law, err in law_errors(p).items():
                row[f"{tag}_{law}_err"] = err
            row[f"{tag}_preload_N"] = p["k1"] * p["x0"]
            row[f"{tag}_x0_m"] = p["x0"]
            row[f"{tag}_k1"] = p["k1"]
            measured, exact = held_out_nrmse(out, sensors, seed, stated)
            row[f"{tag}_heldout_max"] = max(measured)
            row[f"{tag}_heldout_true_max"] = max(exact)
            row[f"{tag}_heldout_above_2pct"] = int(sum(m > 0.02 for m in measured))
            if tag == "new":
                row["new_fit_nrmse_max"] = max(summary["nrmse"].values())
                for name, box in summary["intervals_95"].items():
                    truth = _truth_of(name)
                    if truth is not None:
                        row[f"cover_{name}"] = int(box[0] <= truth <= box[1])
                        row[f"halfwidth_{name}"] = 0.5 * (box[1] - box[0]) / abs(truth)
        return row


def _truth_of(name):
    if name in TRUE:
        return TRUE[name]
    if name == "f0":
        return TRUE["k1"] * TRUE["x0"]
    z_max = (TRUE["A"] / (TRUE["gamma"] + TRUE["beta"])) ** (1 / TRUE["n"])
    for tag, v in (("min", 0.0), ("max", 2.25)):
        if name == f"alpha*z_max(v_{tag})":
            return (TRUE["alpha_a"] + TRUE["alpha_b"] * v) * z_max
    for law, (a, b) in LAWS.items():
        for tag, v in (("min", 0.0), ("max", 2.25)):
            if name == f"{law}(v_{tag})":
                return TRUE[a] + TRUE[b] * v
    return None


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=20, help="programmes of the coverage scenario (default 20)")
    parser.add_argument("--old", default=None, help="source tree of an earlier mrdesign for the before/after table")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--coverage-only", action="store_true", help="only the coverage scenario")
    args = parser.parse_args()
    jobs = [] if args.coverage_only else [(s, 1, args.old) for s in SCENARIOS]
    jobs += [("x, xdot noise", seed, None) for seed in range(1 if args.coverage_only else 2, args.seeds + 1)]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, jobs))
    frame = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    frame.to_csv(OUT / ("coverage.csv" if args.coverage_only else "study.csv"), index=False)
    # before/after table (seed 1 of each scenario)
    lines = [
        "| scenario | code | α err | c0 err | c1 err | preload k1·x0 [N] | x0 [m] | held-out NRMSE max | "
        "held-out > 2 % | fit time [s] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in frame[frame.seed == 1].iterrows():
        for tag in ("old", "new"):
            if f"{tag}_exit" not in r or pd.isna(r.get(f"{tag}_exit")):
                continue
            if r[f"{tag}_exit"]:
                lines.append(f"| {r.scenario} | {tag} | exit {int(r[f'{tag}_exit'])} | | | | | | | |")
                continue
            lines.append(
                f"| {r.scenario} | {tag} | {100 * r[f'{tag}_alpha_err']:.1f} % | "
                f"{100 * r[f'{tag}_c0_err']:.1f} % | {100 * r[f'{tag}_c1_err']:.1f} % | "
                f"{r[f'{tag}_preload_N']:.1f} | {r[f'{tag}_x0_m']:.4g} | "
                f"{100 * r[f'{tag}_heldout_max']:.2f} % | {int(r[f'{tag}_heldout_above_2pct'])}/5 | "
                f"{r[f'{tag}_seconds']:.1f} |"
            )
    cover = frame[frame.scenario == "x, xdot noise"]
    names = [c[len("cover_") :] for c in cover.columns if c.startswith("cover_")]
    lines += [
        "",
        f"Coverage of the 95 % intervals over {len(cover)} noisy programmes (x, xdot noise):",
        "",
        "| quantity | coverage | median half-width (relative) |",
        "|---|---|---|",
    ]
    for n in names:
        lines.append(
            f"| {n} | {int(cover[f'cover_{n}'].sum())}/{len(cover)} | "
            f"{100 * float(cover[f'halfwidth_{n}'].median()):.2f} % |"
        )
    lines += [
        "",
        f"Largest α, c0, c1 error over the {len(cover)} programmes: "
        f"{100 * cover.new_alpha_err.max():.2f} %, {100 * cover.new_c0_err.max():.2f} %, "
        f"{100 * cover.new_c1_err.max():.2f} %; held-out NRMSE (measured force) at most "
        f"{100 * cover.new_heldout_max.max():.2f} %, against the true force "
        f"{100 * cover.new_heldout_true_max.max():.2f} %",
    ]
    text = "\n".join(lines) + "\n"
    (OUT / ("coverage.md" if args.coverage_only else "study.md")).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
