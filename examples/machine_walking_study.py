"""How far the reference machine walks at top speed, against foot friction, foot stiffness and unbalance.

Passive-on (2.25 V, the case that walks in the case study) over the 90 s spin profile; one parameter varied at a
time about the shipped machine (foot friction μs with μk = 0.75 μs as shipped, foot normal stiffness with the foot
damping scaled to keep its damping ratio, unbalance mass), plus a friction × unbalance grid. For each run: the
floor-plane distance the feet's centroid moves during the top-speed window (60-90 s), the turn of the case about the
vertical, the smallest foot load (0 = a foot lifts), and whether the case hops. Writes
``results/machine/walking_study.csv`` and ``walking_study.png``.

    python examples/machine_walking_study.py [--out results/machine] [--jobs 2] [--quick]

``--quick`` (what the test runs): two friction values over the first 3 s, the walk measured over 1-3 s.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

TOP_SPEED = (60.0, 90.0)  # s: the profile's top-speed window
FRICTION = (0.2, 0.3, 0.4, 0.5, 0.6)
STIFFNESS = (1e5, 2.5e5, 5e5, 1e6, 2e6)  # N/m per foot
UNBALANCE = (0.25, 0.5, 0.75, 1.0)  # kg


def run(params, duration_s=90.0, window_s=TOP_SPEED):
    from mrdesign.machine.config import MachineConfig
    from mrdesign.machine.equilibrium import static_equilibrium
    from mrdesign.machine.model import build_model
    from mrdesign.machine.simulate import simulate
    from mrdesign.machine.summary import time_history

    mu, k, m_u, study = params
    cfg = MachineConfig.reference()
    feet = cfg.feet
    c = feet.c_normal * np.sqrt(k / feet.k_normal)  # same damping ratio of the foot contact
    cfg = cfg.replace("feet", mu_static=mu, mu_kinetic=0.75 * mu, k_normal=k, c_normal=c)
    cfg = cfg.replace("unbalance", mass=m_u)
    model = build_model(cfg, "revolute")
    y0 = static_equilibrium(model, [2.25, 2.25])
    result = simulate(model, duration_s, voltage=2.25, initial_state=y0)
    table = time_history(result)
    t = table["t_s"].to_numpy()
    a, b = (np.searchsorted(t, x) for x in window_s)
    b = min(b, len(t) - 1)
    walk = np.hypot(
        table["case_walk_x_m"].iloc[b] - table["case_walk_x_m"].iloc[a],
        table["case_walk_z_m"].iloc[b] - table["case_walk_z_m"].iloc[a],
    )
    turn = np.degrees(table["case_heading_rad"].iloc[b] - table["case_heading_rad"].iloc[a])
    normal = table.filter(regex=r"^foot\d+_normal_N$").to_numpy()[a : b + 1]
    return {
        "study": study,
        "mu_static": mu,
        "k_normal_N_m": k,
        "unbalance_kg": m_u,
        "top_speed_walk_mm": 1e3 * walk,
        "top_speed_turn_deg": turn,
        "min_foot_normal_N": float(normal.min()),
        "lift_off_fraction": float(np.mean(normal.min(axis=1) <= 0.0)),
        "wall_s": result.wall_seconds,
    }


def cases():
    mu0, k0, m0 = 0.4, 5e5, 0.5
    out = [(mu, k0, m0, "friction") for mu in FRICTION]
    out += [(mu0, k, m0, "stiffness") for k in STIFFNESS]
    out += [(mu0, k0, m, "unbalance") for m in UNBALANCE]
    out += [(mu, k0, m, "friction x unbalance") for mu in FRICTION for m in UNBALANCE]
    return out


def figure(table, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True, sharey=True)
    for ax, (study, key, label, log) in zip(
        axes,
        (
            ("friction", "mu_static", "foot friction μs [-]", False),
            ("stiffness", "k_normal_N_m", "foot stiffness [N/m]", True),
            ("unbalance", "unbalance_kg", "unbalance [kg]", False),
        ),
    ):
        part = table[table["study"] == study]
        ax.plot(part[key], part["top_speed_walk_mm"], "o-")
        ax.set(xlabel=label, xscale="log" if log else "linear")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("walk during 30 s at 1000 rpm [mm]")
    fig.suptitle(
        "Reference machine, passive-on (2.25 V): top-speed walking, one parameter varied at a time "
        "(shipped: μs = 0.4, 5e5 N/m, 0.5 kg)",
        fontsize=9,
    )
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/machine")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="two cases over 3 s (a smoke run)")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    todo = cases()
    duration, window = 90.0, TOP_SPEED
    if args.quick:
        todo, duration, window = [c for c in todo if c[3] == "friction"][:2], 3.0, (1.0, 3.0)
    unique = list(dict.fromkeys((mu, k, m) for mu, k, m, _ in todo))
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        params = [(mu, k, m, "") for mu, k, m in unique]
        done = dict(zip(unique, pool.map(run, params, [duration] * len(params), [window] * len(params))))
    rows = [{**done[(mu, k, m)], "study": study} for mu, k, m, study in todo]
    table = pd.DataFrame(rows)
    table.to_csv(out / "walking_study.csv", index=False, float_format="%.6g")
    figure(table, out / "walking_study.png")
    print(table.drop(columns="wall_s").to_string(index=False))


if __name__ == "__main__":
    main()
