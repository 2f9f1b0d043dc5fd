"""The scripted studies in examples/ run (shortened) and write what they promise."""

import os
import shutil
import subprocess
import sys

import pandas as pd
import pytest

from conftest import ROOT

EXAMPLES = ROOT / "examples"


def run(*command, **env):
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=900, env={**os.environ, **env})
    assert result.returncode == 0, result.stderr[-2000:]
    return result


def test_every_example_is_run_by_this_file():
    """A new script in examples/ needs its test here."""
    text = (ROOT / "tests" / "test_examples.py").read_text()
    for path in EXAMPLES.iterdir():
        if path.suffix in (".py", ".sh"):
            assert f'"{path.name}"' in text, path.name


def test_rd1005_gap_sweep_one_gap(tmp_path):
    """One gap, both accumulator charges: the ratings of the LORD RD-1005-3 bulletin are computed."""
    run(
        sys.executable,
        str(EXAMPLES / "rd1005_gap_sweep.py"),
        "--gaps-mm",
        "0.9",
        "--jobs",
        "1",
        "--out",
        str(tmp_path),
        "--cache",
        str(tmp_path / "cache"),
    )
    table = pd.read_csv(tmp_path / "gap_sweep.csv")
    assert len(table) == 2 and table["gap_m"].to_numpy() == pytest.approx([0.9e-3, 0.9e-3])
    assert (table["tau_y_1A_Pa"] > 1e3).all()  # an energised MR fluid: kPa of yield stress
    # the on-state force at 5 cm/s exceeds the off-state force at four times the velocity (the bulletin's pair)
    assert (table["force_pp_1A_5cm_s_N"] > table["force_pp_0A_20cm_s_N"]).all()
    assert (tmp_path / "gap_sweep.png").stat().st_size > 10_000


def test_machine_walking_study_quick(tmp_path):
    """Two foot frictions over the first 3 s of the spin profile (the --quick smoke run)."""
    run(sys.executable, str(EXAMPLES / "machine_walking_study.py"), "--quick", "--jobs", "1", "--out", str(tmp_path))
    table = pd.read_csv(tmp_path / "walking_study.csv")
    assert len(table) == 2 and table["mu_static"].nunique() == 2
    assert (table["top_speed_walk_mm"] >= 0).all()
    assert (table["min_foot_normal_N"] > 0).all()  # at 3 s the drum turns slowly: no foot lifts
    assert (tmp_path / "walking_study.png").is_file()


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("mrdesign") is None, reason="the mrdesign command is not installed")
def test_case_study_script_shortened(tmp_path):
    """The four comparisons of results/case-study, each 0.3 s long (the washer design fitted into a fresh cache).
    Slow (the design chain); every command in it is also tested on its own in tests/test_case_study.py."""
    run("bash", str(EXAMPLES / "case_study.sh"), str(tmp_path), DURATION="0.3", CACHE=str(tmp_path / "cache"))
    for part in ("spencer-x0.12", "washer-design", "other-laws", "spencer-unscaled"):
        assert (tmp_path / part / "metrics.csv").is_file(), part
