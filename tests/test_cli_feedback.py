"""What the command line tells its user while it works and when it fails: progress lines with an ETA on stderr
(none under --quiet or --json), errors under --json as one JSON object on stdout, and a Dask run with no worker
left that stops with a clear error instead of waiting for ever."""

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from mrdesign.cli import main
from mrdesign.errors import ConvergenceError, InputError

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
FEM_SWEEP = ["fem", "--sweep", "0:0.5:0.5", "--order", "1", "--no-figures", "--geometry", "rd1005-like"]


def _error_of(stdout: str) -> dict:
    """The error record of a --json run: stdout is exactly one JSON object."""
    record = json.loads(stdout)
    assert set(record) == {"error"}
    return record["error"]


# --- errors under --json ------------------------------------------------------------------------------------


def test_a_usage_error_under_json_is_a_json_object_on_stdout(capsys):
    assert main(["fem", "--order", "5", "--json"]) == 2
    captured = capsys.readouterr()
    error = _error_of(captured.out)
    assert error["kind"] == "usage" and error["field"] == "--order" and error["exit_code"] == 2
    assert error["command"] == "fem" and "invalid choice" in error["message"]
    assert "usage: mrdesign fem" in captured.err and "--order" in captured.err  # the human line is still there


def test_a_missing_required_option_names_it(capsys):
    assert main(["tune", "--json"]) == 2
    error = _error_of(capsys.readouterr().out)
    assert error["kind"] == "usage" and error["field"] == "--controller"


def test_an_input_error_under_json_names_field_source_and_problems(capsys, tmp_path):
    assert main(["sweep", str(tmp_path / "none.toml"), "--workers", "0", "--json"]) == 2
    captured = capsys.readouterr()
    error = _error_of(captured.out)
    assert error == {
        "kind": "input",
        "message": "must be a whole number in [1, 1024], got 0",
        "field": "--workers",
        "source": "command line",
        "problems": [{"field": "--workers", "message": "must be a whole number in [1, 1024], got 0"}],
        "exit_code": 2,
        "command": "sweep",
    }
    assert "--workers" in captured.err


def test_a_file_error_under_json_names_the_file(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[parameters]\n"gap.height" = "wide"\n')
    assert main(["sweep", str(bad), "--json"]) == 2
    error = _error_of(capsys.readouterr().out)
    assert error["kind"] == "input" and error["source"] == str(bad) and error["problems"]
    assert all(p["message"] for p in error["problems"])


def test_without_json_an_error_leaves_stdout_empty(capsys):
    assert main(["sweep", "x.toml", "--workers", "0"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "mrdesign sweep: error: command line: --workers" in captured.err


@pytest.mark.parametrize(
    "raised, code, kind",
    [
        (ConvergenceError("Newton stalled", [1.0, 0.5, 0.49]), 3, "convergence"),
        (KeyboardInterrupt(), 130, "interrupted"),
    ],
)
def test_solver_failures_and_interrupts_keep_their_exit_codes_under_json(monkeypatch, capsys, raised, code, kind):
    import mrdesign.cli.sweep as sweep_command

    def fail(args):
        raise raised

    monkeypatch.setattr(sweep_command, "run", fail)
    assert main(["sweep", "x.toml", "--json"]) == code
    error = _error_of(capsys.readouterr().out)
    assert error["kind"] == kind and error["exit_code"] == code
    if kind == "convergence":
        assert error["residual_history"] == [1.0, 0.5, 0.49]


# --- progress -------------------------------------------------------------------------------------------------


def test_progress_lines_with_an_eta_on_stderr_through_a_pipe(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.run(
        [sys.executable, "-m", "mrdesign", *FEM_SWEEP, "--out", str(tmp_path / "a")],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert "\x1b[" not in proc.stderr  # a pipe: plain lines, no terminal codes
    assert "  FEM rd1005-like ..." in lines
    assert any(line.startswith("  FEM rd1005-like: 1/2 currents (50 %)") and "left" in line for line in lines)
    assert any(line.startswith("  FEM rd1005-like: 2/2 currents (100 %)") for line in lines)
    assert "mrdesign fem sweep" in proc.stdout and "FEM rd1005-like" not in proc.stdout


@pytest.mark.parametrize("flag", ["--quiet", "--json"])
def test_no_progress_under_quiet_or_json(tmp_path, capsys, flag):
    assert main([*FEM_SWEEP, "--out", str(tmp_path / "b"), flag]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    if flag == "--json":
        assert json.loads(captured.out)["points"]  # stdout is the summary alone


# --- Dask without workers ----------------------------------------------------------------------------------------


@pytest.fixture
def empty_cluster():
    """A scheduler with no worker, in this process."""
    from distributed import LocalCluster

    cluster = LocalCluster(n_workers=0, processes=False, protocol="tcp://", dashboard_address=":0", host="127.0.0.1")
    yield cluster
    cluster.close()


def test_a_sweep_with_no_worker_stops_with_a_clear_error(tmp_path, monkeypatch, empty_cluster):
    import mrdesign.pipeline.sweep as sweep_module
    from mrdesign.pipeline.sweep import Sweep, run_sweep
    from test_sweep import make_sweep

    monkeypatch.setattr(sweep_module, "NO_WORKER_TIMEOUT_S", 2.0)
    notes = []
    start = time.monotonic()
    with pytest.raises(InputError, match="no Dask worker connected to tcp://127.0.0.1") as info:
        run_sweep(
            Sweep.from_toml(make_sweep(tmp_path)),
            tmp_path / "out",
            scheduler=empty_cluster.scheduler_address,
            progress=notes.append,
            figures=False,
        )
    assert time.monotonic() - start < 60  # 2 s of patience, not for ever
    assert info.value.field == "scheduler" and "3 of 3 tasks unfinished" in info.value.message
    assert any("no Dask worker connected" in n and "waiting up to 2 s" in n for n in notes)
    assert main(["sweep", str(tmp_path / "sweep.toml"), "--scheduler", empty_cluster.scheduler_address]) == 2


def test_when_every_worker_dies_the_wait_ends_with_an_error(monkeypatch):
    from distributed import Client, LocalCluster

    from mrdesign.pipeline.sweep import watch

    notes, arrived = [], []
    with LocalCluster(
        n_workers=1, processes=False, protocol="tcp://", dashboard_address=":0", host="127.0.0.1"
    ) as cluster:
        with Client(cluster) as client:
            client.wait_for_workers(1, timeout=60)
            quick = client.submit(sum, [1, 2], pure=False)
            slow = client.submit(time.sleep, 20, pure=False)
            quick.result(timeout=60)
            worker = next(iter(cluster.workers.values()))
            # the only worker goes while the slow task runs, without finishing it (as a killed one would)
            threading.Timer(1.0, lambda: cluster.sync(worker.close, executor_wait=False, reason="killed")).start()
            start = time.monotonic()
            with pytest.raises(InputError, match="no Dask worker connected") as info:
                watch(client, [quick, slow], arrived.append, notes.append, timeout_s=2.0)
            assert time.monotonic() - start < 60
    assert arrived == [quick] and "1 of 2 tasks unfinished" in info.value.message
    assert notes[0].startswith("1 Dask worker connected")
    assert any("any more (all of them died or left)" in n for n in notes)
