"""One vocabulary across the commands: --out is the output folder, --no-figures skips the figures of every
command that draws, --quiet silences the progress of every command that reports it, --json prints the summary."""

import re

import pytest
from conftest import DEFAULT_GEOMETRY

from mrdesign.cli import main

DRAWS = {"fem", "map", "fit", "machine", "sweep"}
REPORTS_PROGRESS = {"fem", "map", "fit", "machine", "tune", "run", "sweep", "optimize"}


def _help(argv, capsys):
    assert main([*argv, "--help"]) == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("name", sorted(DRAWS | REPORTS_PROGRESS))
def test_every_command_takes_the_shared_options(name, capsys):
    options = set(re.findall(r"(?<![\w-])--[a-z][a-z-]*", _help([name], capsys)))
    assert {"--out", "--json"} <= options
    assert ("--no-figures" in options) == (name in DRAWS)
    assert ("--quiet" in options) == (name in REPORTS_PROGRESS)


def test_no_other_command_was_missed(capsys):
    listed = re.findall(r"^    ([a-z]+) ", _help([], capsys), flags=re.M)  # the COMMAND list of the help
    assert set(listed) == DRAWS | REPORTS_PROGRESS


def test_fem_sweep_without_figures_and_quietly(tmp_path, capsys):
    out = tmp_path / "sweep"
    argv = ["fem", "--sweep", "0:1:1", "--order", "1", "--geometry", str(DEFAULT_GEOMETRY), "--out", str(out)]
    assert main([*argv, "--no-figures", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and "mrdesign fem sweep" in captured.out  # the summary, no progress lines
    assert (out / "b_vs_current.csv").exists() and not list(out.glob("*.png"))
    assert main(argv) == 0
    assert "Newton" in capsys.readouterr().err and (out / "b_vs_current.png").exists()


def test_map_without_figures(tmp_path):
    out = tmp_path / "map"
    argv = ["map", "--currents", "0,1", "--velocities=-0.1:0.1:0.1", "--test-currents", "1", "--out", str(out)]
    assert main([*argv, "--cache", str(tmp_path / "cache"), "--no-figures", "--no-response-time"]) == 0
    assert (out / "force_velocity.csv").exists() and not list(out.glob("*.png"))


def test_tune_out_is_a_folder_or_a_toml_file(tmp_path, capsys):
    argv = ["tune", "--controller", "pi", "--budget", "1", "--duration", "6", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "t")]) == 0
    assert (tmp_path / "t" / "gains.toml").exists() and (tmp_path / "t" / "gains.json").exists()
    assert capsys.readouterr().err == ""
    assert main([*argv, "--out", str(tmp_path / "mine.toml")]) == 0
    assert (tmp_path / "mine.toml").exists() and (tmp_path / "mine.json").exists()
    assert main([*argv, "--out", str(tmp_path / "gains.txt")]) == 2  # a mistyped file name, not a new folder
    assert "--out: must be a folder or a .toml file" in capsys.readouterr().err
