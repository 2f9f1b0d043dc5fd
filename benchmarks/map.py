"""Timing of a full force–velocity map, FEM included, on the shipped default damper (prints figures).

A "full map" is what ``mrdesign map`` computes without a cache: the magnetostatic sweep over 11 currents
(0…2 A, warm-started, plus 0.5 and 1.5 A for the tests), the steady force at 41 velocities for each (−0.25…0.25 m/s) and the five default
virtual tests (1.5 cm, 2.5 Hz, 0…2 A). Each figure is the median of several cold runs (fresh cache);
the last line is the same command with the cache warm.

    python benchmarks/map.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from mrdesign.damper.design import DamperDesign
from mrdesign.damper.hydraulics import MRDamper
from mrdesign.damper.maps import force_velocity_map
from mrdesign.damper.virtual_tests import virtual_test_table

GEOMETRY = Path(__file__).resolve().parents[1] / "geometry" / "rd1005-like.toml"
CURRENTS = np.linspace(0.0, 2.0, 11)
VELOCITIES = np.linspace(-0.25, 0.25, 41)
TEST_CURRENTS = [0.0, 0.5, 1.0, 1.5, 2.0]


def full_map(cache):
    t0 = time.perf_counter()
    design = DamperDesign.from_toml(GEOMETRY)
    damper = MRDamper.from_design(design, np.unique(np.r_[CURRENTS, TEST_CURRENTS]), cache_dir=cache)
    t1 = time.perf_counter()
    table = force_velocity_map(damper, CURRENTS, VELOCITIES)
    t2 = time.perf_counter()
    tests = virtual_test_table(damper, TEST_CURRENTS, [0.015], [2.5])
    t3 = time.perf_counter()
    assert len(table) == 11 * 41 and tests["test"].nunique() == 5
    return {"fem": t1 - t0, "map": t2 - t1, "virtual_tests": t3 - t2, "total": t3 - t0}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    runs = []
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as cache:
            runs.append(full_map(cache))
    median = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    print(f"full map, 11 currents x 41 velocities + 5 virtual tests, cold cache (median of {args.repeat}):")
    print(
        "  FEM sweep {fem:.2f} s, steady map {map:.3f} s, virtual tests {virtual_tests:.2f} s, "
        "total {total:.2f} s".format(**median)
    )
    with tempfile.TemporaryDirectory() as cache:
        full_map(cache)
        warm = full_map(cache)
    print("  warm cache: total {total:.2f} s (FEM table read {fem:.3f} s)".format(**warm))


if __name__ == "__main__":
    main()
