"""Coverage of the fit's 95 % intervals on independent synthetic programmes (issue 22 item 7).

Every programme comes from the independent generator ``tests/lab_generator.py`` (its own Spencer et al. 1997
equations integrated by scipy, not mrdesign's code), with the rig's sensors (5 um displacement noise, 1 um
quantisation, 0.3 % velocity noise, 1.5 % force noise) and its own seed:

- ``sines``: four constant-command tests, 0 and 2.25 V x (2.5 Hz, 10 mm) and (5 Hz, 5 mm), 2 cycles, 2 kHz;
- ``small``: the same programme of a small damper (Spencer's set with alpha, c0, c1, k0 scaled by 0.3, gamma/beta
  = 1/3 at Spencer's z_max);
- ``steps``: constant tests at 0 and 2.25 V and two command-step tests (eta identified);
- ``broadband``: one 3 s record at 3 kHz, random 0-50 Hz displacement of +-6 mm, the command switched at
  random between 0 and 2.25 V about 40 times a second, no velocity column (a single test: no jackknife).

``mrdesign fit --data FILE --json --no-figures`` runs on each, with the source tree(s) named, and the script
counts how often each 95 % interval holds the generator's value (the parameters, the preload k1*x0, and the
combinations: alpha, c0, c1, alpha*z_max and the yield force c1*alpha*z_max/(c0 + c1) at 0 and 2.25 V).

    python benchmarks/fit_coverage.py [--seeds 5] [--kinds sines,small,steps,broadband] [--old TREE]
                                      [--workers 1]          # writes results/fit/coverage/

With ``--old TREE`` (e.g. a worktree of main) the single-record programmes are fitted by that tree too (its
Jacobian standard errors): the before column; with three tests or more the old tree's intervals are the per-test
jackknife, which this tree computes too (``intervals.values.*.jackknife``), so the before column is read from the
same fit. Every programme's rows go to ``results/fit/coverage/runs/`` as it finishes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import lab_generator as lab  # noqa: E402

OUT = ROOT / "results" / "fit" / "coverage"
TRUE = lab.SPENCER_SI
SMALL = {
    **TRUE,
    **{k: 0.3 * TRUE[k] for k in ("alpha_a", "alpha_b", "c0a", "c0b", "c1a", "c1b", "k0")},
    # gamma/beta = 1/3 with Spencer's gamma + beta (the same z_max)
    "gamma": 0.25 * (TRUE["gamma"] + TRUE["beta"]),
    "beta": 0.75 * (TRUE["gamma"] + TRUE["beta"]),
}
COMMANDS = (0.0, 2.25)


def sines(cycles=2.0):
    return [lab.LabTest(f"{v:g}V_{f:g}Hz", f, a, v, cycles) for v in COMMANDS for f, a in ((2.5, 0.010), (5.0, 0.005))]


def programme(kind: str, seed: int):
    """(table, parameters of the generator) of one programme."""
    if kind == "sines":
        return lab.run_programme(sines(), lab.Sensors(), seed=seed)[0], TRUE
    if kind == "small":
        return lab.run_programme(sines(), lab.Sensors(), p=SMALL, seed=seed)[0], SMALL
    if kind == "steps":
        tests = [lab.LabTest(f"{v:g}V", 2.5, 0.010, v, 2.0) for v in COMMANDS] + lab.step_programme()
        return lab.run_programme(tests, lab.Sensors(), seed=seed)[0], TRUE
    if kind == "broadband":
        test = lab.BroadbandTest("bb", duration=3.0, seed=100 + seed)
        sensors = lab.Sensors(rate=3000.0, velocity_column=False)
        return lab.run_programme([test], sensors, seed=seed, rtol=1e-9, method="LSODA")[0], TRUE
    raise ValueError(kind)


def truths(p: dict) -> dict:
    """The generator's value of every reported quantity."""
    out = {k: p[k] for k in ("alpha_a", "alpha_b", "c0a", "c0b", "c1a", "c1b", "k0", "k1", "gamma", "beta", "eta")}
    out["f0"] = p["k1"] * p["x0"]
    z_max = (p["A"] / (p["gamma"] + p["beta"])) ** (1 / p["n"])
    for v, tag in zip(COMMANDS, ("min", "max")):
        alpha, c0, c1 = (p[a] + p[b] * v for a, b in (("alpha_a", "alpha_b"), ("c0a", "c0b"), ("c1a", "c1b")))
        out[f"alpha(v_{tag})"], out[f"c0(v_{tag})"], out[f"c1(v_{tag})"] = alpha, c0, c1
        out[f"alpha*z_max(v_{tag})"] = alpha * z_max
        out[f"F_yield(v_{tag})"] = c1 * alpha * z_max / (c0 + c1)
    return out


def one(job):
    kind, seed, trees = job
    table, p = programme(kind, seed)
    truth = truths(p)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "tests.csv"
        table.to_csv(data, index=False)
        for label, tree in trees.items():
            if label == "old" and table.test.nunique() >= 3:
                continue  # with three tests or more its intervals are this tree's per-test jackknife (below)
            out = Path(tmp) / label / "d.toml"
            env = {**os.environ, "PYTHONPATH": str(Path(tree) / "src")}
            argv = [sys.executable, "-m", "mrdesign", "fit", "--data", str(data), "--out", str(out)]
            start = time.perf_counter()
            run = subprocess.run(argv + ["--json", "--no-figures"], capture_output=True, text=True, env=env)
            row = {"kind": kind, "seed": seed, "tree": label, "seconds": time.perf_counter() - start}
            if run.returncode:
                row["error"] = run.stderr.strip().splitlines()[-1] if run.stderr.strip() else str(run.returncode)
                rows.append(row)
                continue
            summary = json.loads(run.stdout)
            row["method"] = summary.get("intervals_method")
            boxes = {label: summary["intervals_95"]}
            if label != "old" and table.test.nunique() >= 3:  # the jackknife alone: the old tree's intervals
                values = json.loads(out.with_name("d_summary.json").read_text())["intervals"]["values"]
                boxes["old"] = {k: v["jackknife"] for k, v in values.items() if "jackknife" in v}
            for tag, intervals in boxes.items():
                entry = dict(row, tree=tag)
                for name, box in intervals.items():
                    if name in truth and box[0] is not None and box[1] is not None:
                        entry[f"cover:{name}"] = int(box[0] <= truth[name] <= box[1])
                        entry[f"width:{name}"] = (box[1] - box[0]) / abs(truth[name]) if truth[name] else math.nan
                rows.append(entry)
    (OUT / "runs").mkdir(parents=True, exist_ok=True)
    for tag in {r["tree"] for r in rows}:
        mine = [r for r in rows if r["tree"] == tag]
        (OUT / "runs" / f"{kind}_{seed}_{tag.replace(' ', '_')}.json").write_text(json.dumps(mine, indent=1) + "\n")
    return rows


def table_of(rows, quantities):
    trees = sorted({r["tree"] for r in rows})
    kinds = sorted({r["kind"] for r in rows})
    lines = ["| quantity | " + " | ".join(f"{k} ({t})" for t in trees for k in kinds) + " |"]
    lines.append("|---" * (1 + len(trees) * len(kinds)) + "|")
    for q in quantities:
        cells = []
        for t in trees:
            for k in kinds:
                hits = [r[f"cover:{q}"] for r in rows if r["tree"] == t and r["kind"] == k and f"cover:{q}" in r]
                widths = sorted(
                    r[f"width:{q}"] for r in rows if r["tree"] == t and r["kind"] == k and f"width:{q}" in r
                )
                cells.append(f"{sum(hits)}/{len(hits)} ({100 * widths[len(widths) // 2]:.2g} %)" if hits else "-")
        lines.append(f"| {q} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--kinds", default="sines,small,steps,broadband")
    parser.add_argument("--old", default=None, help="source tree of an earlier mrdesign (the before column)")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--tabulate", action="store_true", help="only tabulate the rows in results/fit/coverage/runs")
    args = parser.parse_args()
    trees = {"this tree": str(ROOT)} | ({"old": args.old} if args.old else {})
    jobs = [(k, s, trees) for k in args.kinds.split(",") for s in range(1, args.seeds + 1)]
    start = time.perf_counter()
    if not args.tabulate:
        with ProcessPoolExecutor(args.workers) as pool:
            list(pool.map(one, jobs))
    rows = [row for f in sorted((OUT / "runs").glob("*.json")) for row in json.loads(f.read_text())]
    rows = [r for r in rows if r["kind"] in args.kinds.split(",") and r["seed"] <= args.seeds]
    quantities = list(truths(TRUE))
    text = (
        f"Coverage of the 95 % intervals (hits/programmes, median relative width), {args.seeds} seeds per kind, "
        f"{time.perf_counter() - start:.0f} s\n\n" + table_of(rows, quantities)
    )
    errors = [r for r in rows if "error" in r]
    for r in errors:
        text += f"\n{r['tree']} {r['kind']} seed {r['seed']}: {r['error']}"
    print(text)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "rows.json").write_text(json.dumps(rows, indent=1) + "\n")
    (OUT / "coverage.md").write_text(text + "\n")


if __name__ == "__main__":
    main()
