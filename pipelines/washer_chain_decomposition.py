"""What the whole-chain optimum owes to its design and to its gains: the full spin profile with the two crossed
combinations (the optimum's damper with the shipped PI gains; the hand-sized damper with the optimum's gains),
beside the two runs of the comparison, on the objective's metrics.

Run after ``mrdesign optimize pipelines/washer-chain-optimize.toml`` (reads out/washer-chain-optimize/optimum.json
and the fitted dampers in its cache): python pipelines/washer_chain_decomposition.py
Writes results/washer-chain-optimize/decomposition.md.
"""

import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from mrdesign.io import write_text
from mrdesign.pipeline.chain import ChainStudy, gains_section, machine_metrics, objective_value, term_scales

ROOT = Path(__file__).resolve().parents[1]


def run(args):
    damper, gains, settings = args
    start = time.process_time()
    row = machine_metrics(damper, "pi", gains, settings)
    row.pop("history", None)
    return row, time.process_time() - start


def main():
    study = ChainStudy.from_toml(ROOT / "pipelines" / "washer-chain-optimize.toml")
    found = json.loads((ROOT / "out" / study.name / "optimum.json").read_text())
    _, gain_values = study.split(found["optimum"])
    shipped = gains_section(study.gains_file, "pi", {})
    tuned = gains_section(study.gains_file, "pi", gain_values)
    full = {"machine": study.machine, "full_profile": True}
    hand, best = (ROOT / found[k]["damper_file"] for k in ("baseline", "results"))  # repo-relative or absolute
    cases = {
        "hand-sized damper, shipped gains": (hand, shipped),
        "hand-sized damper, optimum gains": (hand, tuned),
        "optimum damper, shipped gains": (best, shipped),
        "optimum damper, optimum gains": (best, tuned),
    }
    with ProcessPoolExecutor(max_workers=2) as pool:
        rows = dict(zip(cases, pool.map(run, [(d, g, full) for d, g in cases.values()])))
    base = rows["hand-sized damper, shipped gains"][0]
    scales = term_scales(study.terms, base)  # the full-profile baseline: J(baseline) = sum of weights
    lines = [
        f"Full spin profile of {Path(study.machine['file']).name}; J = sum of weight * metric / (hand-sized "
        "design with shipped gains, full profile); weights "
        + ", ".join(f"{m} {t['weight']:g}" for m, t in study.terms.items())
        + ".",
        "",
        "| case | " + " | ".join(study.terms) + " | J | CPU [s] |",
        "|---" * (len(study.terms) + 3) + "|",
    ]
    for name, (row, cpu) in rows.items():
        lines.append(
            f"| {name} | "
            + " | ".join(f"{row[m]:.4g}" for m in study.terms)
            + f" | {objective_value(row, study.terms, scales):.3f} | {cpu:.1f} |"
        )
    out = write_text(ROOT / "results" / study.name / "decomposition.md", "\n".join(lines) + "\n")
    print(out.read_text())


if __name__ == "__main__":
    main()
