"""Design sweep behind the RD-1005-like piston: gap height and accumulator charge against the datasheet.

For each gap height (the housing wall grows with it so the body stays 41.4 mm) the FEM gives the pole
yield stresses at 0 and 1 A; the steady force then gives the two LORD RD-1005-3 ratings — peak-to-peak
force at 5 cm/s and 1 A (≥ 2224 N) and at 20 cm/s and 0 A (≤ 667 N) — once with the accumulator charge
that Spencer et al.'s k1·x0 implies (0.91 MPa gauge) and once with the shipped 2.5 MPa.

    python examples/rd1005_gap_sweep.py [--out results/map] [--cache out/cache] [--jobs 2] [--gaps-mm 0.5,0.9]

Writes ``gap_sweep.csv`` and ``gap_sweep.png``. Designs run in parallel processes (``--jobs``).
"""

from __future__ import annotations

import argparse
import dataclasses
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from mrdesign.damper.design import DamperDesign, Hydraulics  # noqa: E402
from mrdesign.damper.hydraulics import MRDamper  # noqa: E402
from mrdesign.io import atomic_path, write_csv  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "geometry" / "rd1005-like.toml"
GAPS_M = np.arange(0.5, 1.21, 0.1) * 1e-3
BODY_RADIUS_M = 0.0207
SPENCER_CHARGE = Hydraulics()  # the default accumulator: Spencer's k1 x0 = 71.5 N, k1 = 500 N/m
RD1005_PP_1A_MIN, RD1005_PP_0A_MAX = 2224.0, 667.0  # N, LORD RD-1005-3 bulletin


def rate(gap_m: float, cache) -> list[dict]:
    """The two ratings of the design with this gap, for both accumulator charges."""
    shipped = DamperDesign.from_toml(DESIGN)
    piston = shipped.piston.replace(gap=gap_m, housing_wall=BODY_RADIUS_M - shipped.piston.radius - gap_m)
    rows = []
    for label, hydraulics in (("Spencer k1 x0 (0.91 MPa)", SPENCER_CHARGE), ("shipped 2.5 MPa", shipped.hydraulics)):
        hydraulics = dataclasses.replace(
            hydraulics, stroke_m=shipped.hydraulics.stroke_m, friction_N=shipped.hydraulics.friction_N
        )
        damper = MRDamper.from_design(DamperDesign(piston, hydraulics, shipped.driver), [0.0, 1.0], cache_dir=cache)
        on = damper.steady_force(0.0, np.array([-0.05, 0.05]), 1.0)
        off = damper.steady_force(0.0, np.array([-0.20, 0.20]), 0.0)
        tau = damper.field.pole_yield_stress(1.0)
        rows.append(
            {
                "gap_m": gap_m,
                "accumulator": label,
                "tau_y_1A_Pa": float(tau.mean()),
                "force_pp_1A_5cm_s_N": float(np.ptp(on.force_N)),
                "cavitating_1A": bool(on.cavitating.any()),
                "force_pp_0A_20cm_s_N": float(np.ptp(off.force_N)),
            }
        )
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "results" / "map"))
    parser.add_argument("--cache", default=str(ROOT / "out" / "cache"))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--gaps-mm", help="gap heights [mm], comma-separated (default 0.5..1.2 by 0.1)")
    args = parser.parse_args()
    gaps = GAPS_M if args.gaps_mm is None else [1e-3 * float(g) for g in args.gaps_mm.split(",")]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        table = pd.DataFrame([row for rows in pool.map(rate, gaps, [args.cache] * len(gaps)) for row in rows])
    out = Path(args.out)
    write_csv(out / "gap_sweep.csv", table)

    fig, ax = plt.subplots(figsize=(6.5, 4.2), constrained_layout=True)
    for label, rows in table.groupby("accumulator"):
        ax.plot(rows["gap_m"] * 1e3, rows["force_pp_1A_5cm_s_N"], "o-", label=f"1 A, 5 cm/s — {label}")
    off = table[table["accumulator"] == table["accumulator"].iloc[0]]
    ax.plot(off["gap_m"] * 1e3, off["force_pp_0A_20cm_s_N"], "s--", color="grey", label="0 A, 20 cm/s")
    ax.axhline(RD1005_PP_1A_MIN, color="C3", lw=0.8)
    ax.axhline(RD1005_PP_0A_MAX, color="grey", lw=0.8)
    ax.text(0.5, RD1005_PP_1A_MIN, " bulletin: > 2224 N", va="bottom", fontsize=7)
    ax.text(0.5, RD1005_PP_0A_MAX, " bulletin: < 667 N", va="bottom", fontsize=7)
    ax.set(xlabel="gap height [mm]", ylabel="peak-to-peak force [N]", title="RD-1005-like piston: gap sweep")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    with atomic_path(out / "gap_sweep.png") as tmp:
        fig.savefig(tmp, dpi=150)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))


if __name__ == "__main__":
    main()
