"""Refinement study: the default solve (P2, mesh_scale 1) against a converged reference, pole |B| and flux linkage.

For each design and current: the default solve with its error estimate (``mean_B_error_T``,
``flux_linkage_error_Wb``), and P3 on successively refined meshes (mesh_scale 0.7, 0.5, 0.35 by default; the
meshes are curved where the model is, and graded towards the pole edges like the default's). The reference is
the Richardson extrapolation of the last three P3 values with their observed order p (for non-nested meshes
whose changes shrink monotonically, 0.5 ≤ p ≤ 8), else the finest value; its own uncertainty ``ref_u`` is the
size of the extrapolation step (or the last change where there is none). The true error of the default is
``default − reference``; ``bounded`` says whether the estimate is at or above it, ``within_5e-4`` whether it is
within 0.05 %. With a CAD model that has curved edges, ``--chords`` adds the default solve on straight-sided
triangles (the geometry cut by chords), the error the curved elements remove.

Coil time constant τ = L/R and secant inductance L = ψ/I carry ψ's relative error and estimate.

    python benchmarks/refinement.py [--designs rd1005-like tests/data/filleted-cad.toml ...] [--currents 0.25 1 2]
        [--scales 0.7 0.5 0.35] [--chords] [--out results/fem/refinement.csv] [--md results/fem/refinement.md]

Runs on an earlier tree too (``PYTHONPATH=/old/src``), for a before/after comparison in one session.
"""

from __future__ import annotations

import argparse
import inspect
import time
from pathlib import Path

import numpy as np
import pandas as pd

from mrdesign.io import write_csv, write_text
from mrdesign.magnetics.geometry import load_piston
from mrdesign.magnetics.piston import PistonModel

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ["rd1005-like", str(ROOT / "tests" / "data" / "rd1005-1mm-gap.toml"), "bridge-cad"]
FILLETED = ROOT / "tests" / "data" / "filleted-cad.toml"
if FILLETED.exists():
    DESIGNS.append(str(FILLETED))


def richardson(values, scales):
    """(reference, its uncertainty, observed order or None) from values on meshes of the given scales."""
    f1, f2, f3 = values[-3:]
    h1, h2, h3 = scales[-3:]
    d1, d2 = f2 - f1, f3 - f2
    if d1 != 0 and d2 != 0 and np.sign(d1) == np.sign(d2) and abs(d2) < abs(d1):
        # order p from d2/d1 = (h3^p - h2^p) / (h2^p - h1^p), solved by bisection
        def mismatch(p):
            return (h3**p - h2**p) / (h2**p - h1**p) - d2 / d1

        lo, hi = 0.5, 8.0
        if mismatch(lo) * mismatch(hi) < 0:
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if mismatch(lo) * mismatch(mid) > 0 else (lo, mid)
            p = 0.5 * (lo + hi)
            step = d2 * h3**p / (h2**p - h3**p)
            return f3 + step, abs(step), p
    return f3, abs(d2), None


def model(geometry, order, scale, curved="auto"):
    if "curved" in inspect.signature(PistonModel).parameters:
        return PistonModel(geometry, order=order, mesh_scale=scale, curved=curved)
    return PistonModel(geometry, order=order, mesh_scale=scale)


def study(spec, currents, scales, chords):
    geometry = load_piston(spec)
    name = geometry.name
    resistance = geometry.coil_resistance
    start = time.perf_counter()
    default = model(geometry, 2, 1.0)
    results = {"default": [default.solve(i, error_estimate=True) for i in currents]}
    curved = bool(getattr(default.piston_mesh, "curved", False))
    if chords and curved:
        straight = model(geometry, 2, 1.0, curved=False)
        results["chords"] = [straight.solve(i, error_estimate=True) for i in currents]
    seconds_default = time.perf_counter() - start
    references = []
    for scale in scales:
        t = time.perf_counter()
        ref_model = model(geometry, 3, scale)
        references.append(ref_model.sweep(currents))
        print(f"  {name}: P3 at mesh_scale {scale}: {references[-1][0].n_elements} elements, "
              f"{time.perf_counter() - t:.0f} s", flush=True)  # fmt: skip
    rows = []
    for k, current in enumerate(currents):
        quantities = [(f"pole{j + 1}_B_T", lambda r, j=j: r.poles[j].mean_B_T,
                       lambda r, j=j: r.poles[j].mean_B_error_T) for j in range(len(results["default"][k].poles))]  # fmt: skip
        quantities.append(("flux_linkage_Wb", lambda r: r.flux_linkage_Wb, lambda r: r.flux_linkage_error_Wb))
        for quantity, value, estimate in quantities:
            ref_values = [value(refs[k]) for refs in references]
            ref, ref_u, order = richardson(ref_values, scales)
            for variant, res in results.items():
                r = res[k]
                true = value(r) - ref
                est = estimate(r)
                rows.append(
                    {
                        "design": name,
                        "curved_mesh": curved if variant == "default" else False,
                        "variant": variant,
                        "current_A": current,
                        "quantity": quantity,
                        "elements": r.n_elements,
                        "value": value(r),
                        "reference": ref,
                        "ref_u_rel": ref_u / abs(ref),
                        "ref_order": order,
                        "ref_P3_values": " ".join(f"{v:.9g}" for v in ref_values),
                        "true_error_rel": true / abs(ref),
                        "estimate_rel": None if est is None else est / abs(ref),
                        "bounded": None if est is None else bool(est >= abs(true)),
                        "within_5e-4": bool(abs(true) <= 5e-4 * abs(ref)),
                    }
                )
    for variant, res in results.items():
        for r in res:
            tau = r.inductance_secant_H / resistance if r.current_A else float("nan")
            print(f"  {name} {variant} {r.current_A:g} A: L = {r.inductance_secant_H * 1e3:.4f} mH, "
                  f"tau = {tau * 1e3:.4f} ms", flush=True)  # fmt: skip
    print(f"  {name}: default solves {seconds_default:.1f} s, study {time.perf_counter() - start:.0f} s", flush=True)
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--designs", nargs="+", default=DESIGNS)
    parser.add_argument("--currents", nargs="+", type=float, default=[0.25, 1.0, 2.0])
    parser.add_argument("--scales", nargs="+", type=float, default=[0.7, 0.5, 0.35])
    parser.add_argument("--chords", action="store_true", help="also the default on straight-sided triangles")
    parser.add_argument("--out", default=str(ROOT / "results" / "fem" / "refinement.csv"))
    parser.add_argument("--md", default=str(ROOT / "results" / "fem" / "refinement.md"))
    args = parser.parse_args()
    if len(args.scales) < 3:
        parser.error("--scales needs at least three mesh scales")
    rows = []
    for spec in args.designs:
        rows += study(spec, args.currents, args.scales, args.chords)
    table = pd.DataFrame(rows)
    show = table.drop(columns=["ref_P3_values"])
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        print(show.to_string(index=False, float_format=lambda x: f"{x:.3g}"))
    default = table[table["variant"] == "default"]
    for quantity in ("pole", "flux_linkage"):
        part = default[default["quantity"].str.startswith(quantity)]
        ratio = np.abs(part["true_error_rel"]) / part["estimate_rel"]
        print(f"\n{quantity}: largest |true error| {np.abs(part['true_error_rel']).max():.2e} (rel), "
              f"true/estimate {ratio.min():.2f}..{ratio.max():.2f}, all bounded: {bool(part['bounded'].all())}, "
              f"largest reference uncertainty {part['ref_u_rel'].max():.1e}")  # fmt: skip
    write_csv(args.out, table)
    write_text(args.md, markdown(table, args))
    print(f"\nwrote {args.out} and {args.md}")


def markdown(table, args) -> str:
    """The study as a Markdown page: how it was made, and one row per design, current, quantity and variant."""
    lines = [
        "# Refinement study: the default solve against converged references",
        "",
        f"Written by `benchmarks/refinement.py` ({', '.join(sorted(set(table['design'])))}; currents "
        f"{', '.join(f'{c:g}' for c in args.currents)} A). Default: P2 at mesh_scale 1 with its error estimate. "
        f"Reference: P3 at mesh_scale {', '.join(f'{s:g}' for s in args.scales)}, Richardson-extrapolated with the "
        "observed order where the changes shrink monotonically, else the finest (`ref u`: the extrapolation step or "
        "the last change, relative). `chords`: the default on straight-sided triangles (a CAD model's arcs cut by "
        "chords). Errors relative to the reference; `bounded`: estimate ≥ |error|.",
        "",
        "| design | variant | I [A] | quantity | elements | error | estimate | ref u | bounded | within 0.05 % |",
        "| --- | --- | ---: | --- | ---: | ---: | ---: | ---: | --- | --- |",
    ]
    for _, r in table.iterrows():
        est = "" if r["estimate_rel"] is None or r["estimate_rel"] != r["estimate_rel"] else f"{r['estimate_rel']:.1e}"
        lines.append(
            f"| {r['design']} | {r['variant']} | {r['current_A']:g} | {r['quantity']} | {r['elements']} | "
            f"{r['true_error_rel']:+.1e} | {est} | {r['ref_u_rel']:.0e} | {r['bounded']} | {r['within_5e-4']} |"
        )
    default = table[table["variant"] == "default"]
    lines += ["", "## Summary", ""]
    for quantity, label in (("pole", "pole mean |B|"), ("flux_linkage", "flux linkage (and L, L/R)")):
        part = default[default["quantity"].str.startswith(quantity)]
        ratio = np.abs(part["true_error_rel"]) / part["estimate_rel"]
        lines.append(
            f"- Default, {label}: largest |error| {np.abs(part['true_error_rel']).max():.1e}, error/estimate "
            f"{ratio.min():.2f}–{ratio.max():.2f}, bounded everywhere: {bool(part['bounded'].all())}; largest "
            f"reference uncertainty {part['ref_u_rel'].max():.0e}."
        )
    chords = table[table["variant"] == "chords"]
    if len(chords):
        ratio = np.abs(chords["true_error_rel"]) / chords["estimate_rel"]
        lines.append(
            f"- On chords: largest |error| {np.abs(chords['true_error_rel']).max():.1e}, error/estimate "
            f"{ratio.min():.1f}–{ratio.max():.1f} (the estimate one order up on the same mesh cannot see the geometry)."
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
