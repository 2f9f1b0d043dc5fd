"""Whole output sets (issue 13): a command publishes its outputs together, so a failed or interrupted run
leaves the previous set intact and complete, and no hidden staging folder outlives it."""

import json
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from mrdesign.cli import main
from mrdesign.io import MANIFEST, output_set, write_text


def _hidden(*folders):
    return [
        p
        for f in folders
        if f.exists()
        for p in f.iterdir()
        if p.name.startswith(".") and p.name != MANIFEST and not p.name.endswith(".outputs.json")
    ]


def _write_set(folder, names, text):
    with output_set(folder) as outputs:
        for name in names:
            write_text(outputs.staging / name, text)


def test_a_set_replaces_the_previous_one_and_keeps_foreign_files(tmp_path):
    out = tmp_path / "out"
    _write_set(out, ["a.csv", "b.csv"], "old")
    (out / "mine.txt").write_text("the user's")
    _write_set(out, ["a.csv", "c.csv"], "new")
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["a.csv", "c.csv", "mine.txt"]
    assert (out / "a.csv").read_text() == "new" and (out / "mine.txt").read_text() == "the user's"
    assert json.loads((out / MANIFEST).read_text())["files"] == ["a.csv", "c.csv"]
    assert not _hidden(out, tmp_path)


def test_a_failure_mid_write_leaves_the_previous_set(tmp_path):
    out = tmp_path / "out"
    _write_set(out, ["a.csv", "b.csv"], "old")
    with pytest.raises(RuntimeError):
        with output_set(out) as outputs:
            write_text(outputs.staging / "a.csv", "new")
            raise RuntimeError("disk full")
    assert [(out / n).read_text() for n in ("a.csv", "b.csv")] == ["old", "old"]
    assert not _hidden(out, tmp_path)


def test_named_sets_share_a_folder(tmp_path):
    for stem in ("one", "two"):
        with output_set(tmp_path, name=stem) as outputs:
            write_text(outputs.staging / f"{stem}.toml", stem)
            write_text(outputs.staging / f"{stem}_report.txt", stem)
    with output_set(tmp_path, name="one") as outputs:  # a rerun of one without its report
        write_text(outputs.staging / "one.toml", "again")
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) == [
        "one.toml",
        "two.toml",
        "two_report.txt",
    ]
    assert not _hidden(tmp_path)


def test_replace_swaps_a_whole_folder(tmp_path):
    out = tmp_path / "stage"
    with output_set(out, replace=True) as outputs:
        write_text(outputs.staging / "old.csv", "old")
    with output_set(out, replace=True) as outputs:
        write_text(outputs.staging / "new.csv", "new")
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "new.csv"]
    assert not _hidden(tmp_path)


def test_a_staging_folder_of_a_killed_process_is_removed(tmp_path):
    stale = tmp_path / ".out.staging-999999999-abc"  # no such process
    stale.mkdir()
    _write_set(tmp_path / "out", ["a.csv"], "x")
    assert not stale.exists()


def test_sigterm_mid_write_leaves_the_previous_set(tmp_path):
    out = tmp_path / "out"
    names = [f"f{i:03d}.txt" for i in range(200)]
    _write_set(out, names, "old")
    script = textwrap.dedent(f"""
        import sys, time
        from mrdesign.cli import terminate_as_interrupt
        from mrdesign.io import output_set, write_text
        terminate_as_interrupt()
        try:
            with output_set({str(out)!r}) as outputs:
                for name in {names!r}:
                    write_text(outputs.staging / name, "new")
                    print(name, flush=True)
                    time.sleep(0.02)
        except KeyboardInterrupt:
            sys.exit(130)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    for _ in range(20):  # well inside the writing
        proc.stdout.readline()
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert all((out / n).read_text() == "old" for n in names)
    assert not _hidden(out, tmp_path)


def test_a_command_failing_mid_write_keeps_its_previous_outputs(tmp_path, monkeypatch, capsys):
    out = tmp_path / "modes"
    assert main(["machine", "--modes", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    import mrdesign.machine.outputs as machine_outputs  # the command imports it when it runs

    real = machine_outputs.write_modes

    def failing(rows, folder, damped):
        real(rows, folder, damped)  # every file written into the staging folder, then a failure
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(machine_outputs, "write_modes", failing)
    assert main(["machine", "--modes", "--out", str(out)]) == 2  # a full disk is a clear error, not a traceback
    assert "no space left on the device" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not _hidden(out, tmp_path)


def test_sigterm_during_a_command_keeps_its_previous_outputs(tmp_path):
    out = tmp_path / "machine"
    assert main(["machine", "--duration", "0.5", "--no-figures", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    proc = subprocess.Popen(
        [sys.executable, "-m", "mrdesign", "machine", "--duration", "60", "--no-figures", "--out", str(out)],
        stderr=subprocess.PIPE,
        text=True,
    )
    line = ""
    while "%" not in line and line is not None:  # the first progress line with a share done: the run is under way
        line = proc.stderr.readline() or None
    assert line is not None and "%" in line, line
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not _hidden(out, tmp_path)
