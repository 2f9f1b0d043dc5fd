"""An instant command line: ``--help`` imports no numerical package, and the values its help shows are the library's."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mrdesign.cli import SUBCOMMANDS
from mrdesign.cli import constants as c

SRC = Path(__file__).resolve().parents[1] / "src"
NUMERICAL = ("numpy", "scipy", "matplotlib", "pandas", "skfem", "gmsh", "numba", "dask", "distributed", "rich")
"""Packages ``--help`` must not import (rich too: it is for progress, which help has none of)."""

PROBE = """
import contextlib, io, json, sys
from mrdesign.cli import main
with contextlib.redirect_stdout(io.StringIO()) as out:
    code = main(sys.argv[1:])
print(json.dumps({"code": code, "text": out.getvalue(), "modules": sorted(sys.modules)}))
"""


def _imports_of(*argv):
    """(exit code, stdout text, modules imported) of ``mrdesign *argv`` in a fresh interpreter."""
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, env=env, timeout=120, check=True
    )
    found = json.loads(proc.stdout.splitlines()[-1])
    return found["code"], found["text"], {m.split(".")[0] for m in found["modules"]}


@pytest.mark.parametrize("argv", [("--help",), ("--version",), *((name, "--help") for name in SUBCOMMANDS)])
def test_help_imports_no_numerical_package(argv):
    code, text, modules = _imports_of(*argv)
    assert code == 0 and text.strip()
    assert not modules & set(NUMERICAL), f"mrdesign {' '.join(argv)} imported {sorted(modules & set(NUMERICAL))}"


def test_top_level_help_lists_every_command():
    _, text, _ = _imports_of("--help")
    assert all(name in text for name in SUBCOMMANDS)


def test_the_values_shown_in_help_are_the_library_values():
    from mrdesign.control.library import NAMES
    from mrdesign.control.tune import COST, METHODS, TUNABLE
    from mrdesign.fit.identify import FitOptions
    from mrdesign.fit.testdata import DATA_BOUNDS
    from mrdesign.machine.model import BEARINGS
    from mrdesign.machine.simulate import DEFAULT_OUTPUT_RATE, DEFAULT_RTOL
    from mrdesign.magnetics import geometry, piston
    from mrdesign.pipeline.memo import ORDER

    assert c.STAGES == ORDER
    assert (c.MAX_CURRENT_A, c.DEFAULT_ORDER, c.SATURATION_WARNING_T) == (
        piston.MAX_CURRENT,
        piston.DEFAULT_ORDER,
        piston.SATURATION_WARNING,
    )
    assert c.DESIGNS.resolve() == geometry.DESIGNS.resolve() and c.shipped_designs() == geometry.shipped_designs()
    assert c.CONTROLLERS == NAMES and c.BEARINGS == BEARINGS
    assert (c.DEFAULT_RTOL, c.DEFAULT_OUTPUT_RATE_HZ) == (DEFAULT_RTOL, DEFAULT_OUTPUT_RATE)
    options = FitOptions()
    assert (c.FIT_SETTLE_FRACTION, c.FIT_ETA_PER_S, c.FIT_SEED, c.FIT_MAX_NFEV) == (
        options.settle_fraction,
        options.eta,
        options.seed,
        options.max_nfev,
    )
    assert (c.FIT_EXPONENT_N, c.FIT_FILTER) == (options.n, options.filter)
    assert c.MAX_COMMAND_V == DATA_BOUNDS["V_V"][0]
    assert c.TUNABLE_CONTROLLERS == tuple(TUNABLE) and c.TUNE_METHODS == METHODS and c.TUNE_COST == COST
    assert c.TUNE_BOUNDS == c.tune_bounds_text(TUNABLE)
