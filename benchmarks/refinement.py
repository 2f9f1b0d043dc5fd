"""Mesh-refinement study of the shipped default at 1 A (prints a table; writes results/fem/refinement.csv).

For P1 and P2 on meshes whose target element sizes are scaled by 1, 0.7, 0.5 and 0.35, the mean radial gap
flux density of each pole, the flux linkage and the wall time; the last column is the change of pole 1
against the finest P2 mesh.

    python benchmarks/refinement.py [--out results/fem/refinement.csv]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import pandas as pd

from mrdesign.magnetics.geometry import load_piston
from mrdesign.io import write_csv
from mrdesign.magnetics.piston import PistonModel

ROOT = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "results" / "fem" / "refinement.csv"))
    args = parser.parse_args()
    geometry = load_piston("rd1005-like")
    rows = []
    for order in (1, 2):
        for scale in (1.0, 0.7, 0.5, 0.35):
            start = time.perf_counter()
            res = PistonModel(geometry, order=order, mesh_scale=scale).solve(1.0)
            rows.append(
                {
                    "order": order,
                    "mesh_scale": scale,
                    "elements": res.n_elements,
                    "dofs": res.n_dofs,
                    "pole1_mean_B_T": res.poles[0].mean_B_T,
                    "pole2_mean_B_T": res.poles[1].mean_B_T,
                    "flux_linkage_Wb": res.flux_linkage_Wb,
                    "newton_iterations": res.newton.iterations,
                    "seconds": time.perf_counter() - start,
                }
            )
    table = pd.DataFrame(rows)
    reference = table["pole1_mean_B_T"].iloc[-1]
    table["pole1_change_vs_finest_P2"] = table["pole1_mean_B_T"] / reference - 1
    print(table.to_string(index=False, float_format=lambda x: f"{x:.6g}"))
    write_csv(args.out, table)
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
