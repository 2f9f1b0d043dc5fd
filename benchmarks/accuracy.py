"""Accuracy of the default FEM solve on pistons nobody tuned on (issue 10: within 0.2 % at every current).

For each piston below (none of them a shipped design) and each of 5 currents from 0.1 A to deep saturation,
the volume-weighted mean |B| over each pole gap (``PoleResult.mean_B_T``) of

- the default solve: ``PistonModel(geometry)`` (P2, mesh_scale 1), with ``error_estimate=True``
  (its ``mean_B_error_T``: ERROR_SAFETY_FACTOR × |P3 on the same mesh − P2|);
- P1 on the same mesh, for comparison;
- the reference: P3 at mesh_scale 0.35 (about 6x the elements, 13x the unknowns of the default);
- a check of the reference: P3 at mesh_scale 0.5. |P3(0.5) − P3(0.35)| bounds the reference's own error:
  if the error falls like h^p with p >= 1 from scale 0.5 to 0.35, the error left at 0.35 is at most
  r^p / (1 − r^p) <= 2.33x that difference (r = 0.7); the table reports this bound ("ref_bound").
  P3 at mesh_scale 0.7 is solved too and reported (``p3_07_rel``), showing the P3 sequence settle.

Every sweep is warm-started from the tangent prediction of the previous current; the answers are those of
a solve from zero to Newton's tolerance (relative residual 1e-8). The machine this ran on was shared
(load 9 on 2 cores), so wall times are not meaningful here (see benchmarks/fem.py for speed).

    python benchmarks/accuracy.py [--jobs 2] [--pistons bridge-16,two-coil-12,big-25] [--cache DIR]

prints the table and writes results/fem/accuracy.csv and results/fem/accuracy.md. Each piston's rows are
cached in ``--cache`` (default out/accuracy-cache) as they are obtained, so an interrupted run resumes.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from mrdesign.magnetics.geometry import PistonGeometry
from mrdesign.magnetics.fields import element_fields
from mrdesign.magnetics.piston import PistonModel

ROOT = Path(__file__).resolve().parents[1]
CURRENTS = (0.1, 0.25, 0.5, 1.0, 2.0)  # A
TARGET = 0.002  # the 0.2 %
REFERENCE = (3, 0.35)  # (order, mesh_scale)
CHECK = (3, 0.5)
BOUND = 0.7 / (1 - 0.7)  # error left at 0.35 <= BOUND x |P3(0.5) - P3(0.35)| if it falls at least like h

STEELS = {
    "core": "AISI 1018",
    "housing": "AISI 1018",
    "rod": "AISI 1018",
    "flange": "stainless 316",
    "fluid": "MRF-132DG",
}
PISTONS = {
    # The piston issue 10 names: R 16 mm, gap 1 mm, poles 6 mm, coil 10 mm, a 0.5 mm steel bridge over the
    # coil; 400 turns of 0.28 mm wire (800 A-turns at 2 A: the bridge and the core neck saturate).
    "bridge-16": PistonGeometry(
        radius=0.016,
        gap=0.001,
        pole_lengths=(0.006, 0.006),
        coil_length=0.010,
        coil_depth=0.004,
        bridge_thickness=0.0005,
        flange_length=0.002,
        rod_radius=0.005,
        housing_wall=0.0037,
        turns=400,
        wire_diameter=0.00028,
        name="bridge-16",
    ),
    # Two coils in series (alternating sense), three poles 4/7/4 mm, open grooves, a smaller piston.
    "two-coil-12": PistonGeometry(
        radius=0.012,
        gap=0.0008,
        pole_lengths=(0.004, 0.007, 0.004),
        coil_length=0.007,
        coil_depth=0.0035,
        flange_length=0.0015,
        rod_radius=0.004,
        housing_wall=0.003,
        turns=320,
        wire_diameter=0.00025,
        name="two-coil-12",
    ),
    # A big piston: R 25 mm, gap 1.5 mm, 10 mm poles with 1 mm chamfers, a through-rod, 1000 turns.
    "big-25": PistonGeometry(
        radius=0.025,
        gap=0.0015,
        pole_lengths=(0.010, 0.010),
        coil_length=0.014,
        coil_depth=0.006,
        chamfer=0.001,
        flange_length=0.003,
        rod_radius=0.008,
        rod_sides="both",
        housing_wall=0.005,
        housing_extension=0.03,
        turns=1000,
        wire_diameter=0.0003,
        name="big-25",
    ),
    # Two bridged coils, steel end flanges, no rod: every option at once.
    "two-bridge-14": PistonGeometry(
        radius=0.014,
        gap=0.0009,
        pole_lengths=(0.005, 0.009, 0.005),
        coil_length=0.008,
        coil_depth=0.004,
        bridge_thickness=0.0004,
        chamfer=0.0005,
        flange_length=0.002,
        rod_sides="none",
        housing_wall=0.0035,
        turns=300,
        wire_diameter=0.00028,
        materials={**STEELS, "flange": "AISI 1010"},
        name="two-bridge-14",
    ),
}


def describe(g) -> str:
    mm = lambda x: f"{x * 1e3:g}"  # noqa: E731
    parts = [
        f"R {mm(g.radius)} mm, gap {mm(g.gap)} mm, poles {'/'.join(mm(p) for p in g.pole_lengths)} mm",
        f"{g.n_coils} coil{'s' if g.n_coils > 1 else ''} {mm(g.coil_lengths[0])} x {mm(g.coil_depths[0])} mm, "
        f"{'/'.join(str(n) for n in g.coil_turns)} turns",
    ]
    if g.bridge_thickness:
        parts.append(f"bridge {mm(g.bridge_thickness)} mm")
    if g.chamfer:
        parts.append(f"chamfer {mm(g.chamfer)} mm")
    parts.append(f"rod {g.rod_sides}" + (f" r {mm(g.rod_radius)} mm" if g.rod_sides != "none" else ""))
    parts.append(f"flanges {mm(g.flange_length)} mm {g.materials['flange']}")
    return ", ".join(parts)


KINDS = {"default": (2, 1.0), "p1": (1, 1.0), "reference": REFERENCE, "check": CHECK, "p3_07": (3, 0.7)}


def cache_key(kind) -> str:
    order, scale = KINDS[kind]
    return f"P{order}-scale{scale:g}" + ("-estimate" if kind == "default" else "")


def run_task(task):
    """One (piston, kind) sweep over CURRENTS, warm-started from the tangent prediction of the previous
    current (the converged answers are those of solves from zero, to Newton's tolerance 1e-8).

    Returns (piston, kind, per-current records, seconds)."""
    name, kind = task
    g = PISTONS[name]
    order, scale = KINDS[kind]
    start = time.perf_counter()
    model = PistonModel(g) if kind == "default" else PistonModel(g, order=order, mesh_scale=scale)
    records, previous = [], None
    for current in CURRENTS:
        A0 = None if previous is None else previous.solution.A + (current - previous.current_A) * previous.dA_dI
        res = model.solve(current, A0=A0, error_estimate=(kind == "default"))
        record = {
            "mean_B_T": [p.mean_B_T for p in res.poles],
            "estimate_T": [p.mean_B_error_T for p in res.poles],
            "steel_B_max_T": res.steel_B_max_T,
            "steel_B_max_region": res.steel_B_max_region,
            "elements": res.n_elements,
            "dofs": res.n_dofs,
            "newton": res.newton.iterations,
            "bridge_B_max_T": None,
        }
        if "bridge" in model.piston_mesh.mesh.subdomains:
            b = element_fields(res.solution)["B_abs_T"]
            record["bridge_B_max_T"] = float(b[model.piston_mesh.mesh.subdomains["bridge"]].max())
        records.append(record)
        previous = res
    return name, kind, records, time.perf_counter() - start


def rows_of(name, runs):
    """Table rows of one piston from its four sweeps."""
    rows = []
    for k, current in enumerate(CURRENTS):
        d, q, ref, chk, p3 = (runs[kind][k] for kind in ("default", "p1", "reference", "check", "p3_07"))
        for j, b in enumerate(d["mean_B_T"]):
            b_ref, b_chk = ref["mean_B_T"][j], chk["mean_B_T"][j]
            true, est = b - b_ref, d["estimate_T"][j]
            rows.append(
                {
                    "piston": name,
                    "current_A": current,
                    "pole": j + 1,
                    "steel_B_max_T": d["steel_B_max_T"],
                    "steel_B_max_region": d["steel_B_max_region"],
                    "bridge_B_max_T": d["bridge_B_max_T"],
                    "ref_mean_B_T": b_ref,
                    "ref_check_rel": (b_chk - b_ref) / b_ref,
                    "ref_bound_rel": BOUND * abs(b_chk - b_ref) / b_ref,
                    "p3_07_rel": (p3["mean_B_T"][j] - b_ref) / b_ref,
                    "default_mean_B_T": b,
                    "default_error_rel": true / b_ref,
                    "p1_mean_B_T": q["mean_B_T"][j],
                    "p1_error_rel": (q["mean_B_T"][j] - b_ref) / b_ref,
                    "estimate_T": est,
                    "true_error_T": true,
                    "true_over_estimate": abs(true) / est if est else float("nan"),
                    "default_elements": d["elements"],
                    "reference_elements": ref["elements"],
                    "reference_dofs": ref["dofs"],
                }
            )
    return rows


def markdown(table, seconds, reused=None) -> str:
    lines = [
        "# Accuracy of the default FEM solve (P2, mesh_scale 1) on pistons not among the shipped designs",
        "",
        "Written by `benchmarks/accuracy.py`. Quantity: the volume-weighted (r dr dz) mean |B| over each pole",
        f"gap (`mean_B_T`). Reference: P3 at mesh_scale {REFERENCE[1]}; its check: P3 at mesh_scale {CHECK[1]} "
        "(`ref Δ` = P3(0.5)/P3(0.35) − 1; if the error falls at least like h from 0.5 to 0.35, the reference's "
        "own error is below 2.33 |ref Δ|, the `ref bound`). Errors are signed, relative to the reference. "
        "`P3 0.7 Δ` = P3(0.7)/P3(0.35) − 1. `estimate` is the default solve's `mean_B_error_T` (2.5 × |P3 − P2| on the same mesh); `true/est` the "
        "ratio of the true error to it (< 1: the estimate is conservative).",
        *(
            [
                "",
                f"The reference columns (`ref mean B`, `ref Δ`, `P3 0.7 Δ`) are read from an earlier run ({reused}), "
                "not recomputed: P3 on meshes of that day, solutions of the same problem whose own error bound is "
                "the `ref bound` of that run; the default and P1 columns are today's, on today's meshes. The wall "
                "times are this run's (default and P1 only).",
            ]
            if reused
            else []
        ),
        "",
        "## Pistons",
        "",
    ]
    for name in table["piston"].unique():
        g = PISTONS[name]
        sub = table[table.piston == name]
        lines.append(
            f"- **{name}**: {describe(g)}; default mesh {int(sub.default_elements.iloc[0])} triangles, "
            f"reference {int(sub.reference_elements.iloc[0])} (P3); wall time {seconds.get(name, float('nan')):.0f} s."
        )
    worst = table.loc[table.default_error_rel.abs().idxmax()]
    previous = (table.p3_07_rel - table.ref_check_rel).abs()  # P3(0.7) - P3(0.5), relative
    successive = (table.ref_check_rel.abs() / previous).where(previous > 2e-5).to_numpy(dtype=float)
    big = table[table.default_error_rel.abs() > 1e-4]
    q = float(np.median(successive[np.isfinite(successive)]))
    ok = bool((table.default_error_rel.abs() < TARGET).all())
    lines += [
        "",
        "## Summary",
        "",
        f"- Default (P2, mesh_scale 1): largest |error| {abs(worst.default_error_rel) * 100:.3f} % "
        f"({worst.piston}, {worst.current_A:g} A, pole {int(worst.pole)}); "
        + (
            "**within the 0.2 % target at every current and pole.**"
            if ok
            else f"**misses the 0.2 % target at {int((table.default_error_rel.abs() >= TARGET).sum())} of {len(table)} points.**"
        ),
        f"- P1 on the same mesh: largest |error| {table.p1_error_rel.abs().max() * 100:.3f} %.",
        f"- Reference: largest |P3(0.5)/P3(0.35) − 1| = {table.ref_check_rel.abs().max():.1e}, "
        f"bound on its own error {table.ref_bound_rel.max():.1e} (vs the 2e-3 target).",
        f"- The P3 sequence settles: the change from mesh_scale 0.5 to 0.35 is a median {q:.2f}x the change "
        f"from 0.7 to 0.5 (error ~ h^p, p about {np.log(q) / np.log(0.7):.1f}), so the error left at 0.35 is "
        f"about {q / (1 - q):.1f}x the last change: at most {q / (1 - q) * table.ref_check_rel.abs().max():.1e}, "
        "inside the bound.",
        f"- Error estimate: true/estimate from {table.true_over_estimate.min():.2f} to "
        f"{table.true_over_estimate.max():.2f} (median {table.true_over_estimate.median():.2f})"
        + (
            f"; where the error exceeds 0.01 % {big.true_over_estimate.min():.2f} to {big.true_over_estimate.max():.2f}"
            if len(big)
            else "; the error exceeds 0.01 % nowhere"
        )
        + f". The estimate is at or above the true error at {int((table.true_over_estimate <= 1).sum())} of "
        f"{len(table)} points"
        + (
            f" (the others below {table.default_error_rel.abs()[table.true_over_estimate > 1].max():.1e} relative)."
            if (table.true_over_estimate > 1).any()
            else "."
        )
        + (
            f" The default's largest error ({table.default_error_rel.abs().max():.1e}) is below the reference's own "
            f"error bound ({table.ref_bound_rel.max():.1e}): the table bounds the default's error by about that "
            "much, but the true errors and their ratios to the estimate are not resolved by this reference."
            if table.default_error_rel.abs().max() < table.ref_bound_rel.max()
            else ""
        ),
        "",
        "## Table",
        "",
        "| piston | I [A] | pole | steel max [T] | ref mean B [T] | P3 0.7 Δ | ref Δ | default err % | P1 err % | "
        "estimate [T] | true err [T] | true/est |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for _, r in table.iterrows():
        steel = f"{r.steel_B_max_T:.2f}" + (f" (bridge {r.bridge_B_max_T:.2f})" if pd.notna(r.bridge_B_max_T) else "")
        lines.append(
            f"| {r.piston} | {r.current_A:g} | {int(r.pole)} | {steel} | {r.ref_mean_B_T:.5f} | "
            f"{r.p3_07_rel:+.1e} | {r.ref_check_rel:+.1e} | {r.default_error_rel * 100:+.4f} | {r.p1_error_rel * 100:+.3f} | "
            f"{r.estimate_T:.2e} | {r.true_error_T:+.2e} | {r.true_over_estimate:.2f} |"
        )
    return "\n".join(lines) + "\n"


def references_from(csv_path, names) -> dict:
    """{piston: {kind: records}} of the reference, check and P3-0.7 sweeps, rebuilt from an earlier accuracy.csv
    (its ref_mean_B_T, ref_check_rel, p3_07_rel, reference_elements and reference_dofs columns)."""
    old = pd.read_csv(csv_path)
    out = {}
    for name in names:
        sub = old[old.piston == name]
        if sorted(sub.current_A.unique()) != sorted(CURRENTS):
            raise SystemExit(f"{csv_path}: no rows for {name} at every current of {CURRENTS}")
        kinds = {"reference": [], "check": [], "p3_07": []}
        for current in CURRENTS:
            rows = sub[sub.current_A == current].sort_values("pole")
            ref = rows.ref_mean_B_T.to_numpy()
            common = {"elements": int(rows.reference_elements.iloc[0]), "dofs": int(rows.reference_dofs.iloc[0])}
            kinds["reference"].append({"mean_B_T": list(ref), **common})
            kinds["check"].append({"mean_B_T": list(ref * (1 + rows.ref_check_rel.to_numpy())), **common})
            kinds["p3_07"].append({"mean_B_T": list(ref * (1 + rows.p3_07_rel.to_numpy())), **common})
        out[name] = kinds
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pistons", default=",".join(PISTONS))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--cache", default=str(ROOT / "out" / "accuracy-cache"))
    parser.add_argument("--out", default=str(ROOT / "results" / "fem"))
    parser.add_argument(
        "--reference-from",
        metavar="CSV",
        help="read the P3 reference, check and 0.7 columns from an earlier accuracy.csv instead of solving them "
        "(they take nearly all of the 30 min of CPU); the default and P1 columns are solved",
    )
    args = parser.parse_args(argv)
    names = args.pistons.split(",")
    cache = Path(args.cache)
    cache.mkdir(parents=True, exist_ok=True)
    runs, seconds, todo = {name: {} for name in names}, {name: 0.0 for name in names}, []
    reused = None
    if args.reference_from:
        reused = f"`{args.reference_from}` as it was before this run, see its git history"
        for name, kinds in references_from(args.reference_from, names).items():
            runs[name].update(kinds)
    for kind in ("reference", "check", "p3_07", "default", "p1"):  # longest first
        for name in names:
            f = cache / f"{name}.{cache_key(kind)}.json"
            if kind in runs[name]:
                continue
            if f.exists():
                data = json.loads(f.read_text())
                runs[name][kind] = data["records"]
                seconds[name] += data["seconds"]
            else:
                todo.append((name, kind))
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for name, kind, records, s in pool.map(run_task, todo):
            runs[name][kind] = records
            seconds[name] += s
            (cache / f"{name}.{cache_key(kind)}.json").write_text(json.dumps({"records": records, "seconds": s}))
            print(f"{name} {kind}: {s:.0f} s", flush=True)
    table = pd.DataFrame([r for name in names for r in rows_of(name, runs[name])])
    show = table[
        [
            "piston",
            "current_A",
            "pole",
            "steel_B_max_T",
            "ref_mean_B_T",
            "ref_check_rel",
            "default_error_rel",
            "p1_error_rel",
            "estimate_T",
            "true_error_T",
            "true_over_estimate",
        ]
    ]
    print(show.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "accuracy.csv", index=False)
    (out / "accuracy.md").write_text(markdown(table, seconds, reused))
    print(f"\nwrote {out / 'accuracy.csv'} and {out / 'accuracy.md'}")


if __name__ == "__main__":
    main()
