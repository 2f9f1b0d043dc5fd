"""Never lose data; never reuse a damaged result (issue 21, items 3 and 4).

A command replaces or removes only files it wrote (its manifest records them with their checksums); an output
that is one of the command's inputs is refused before any work; two commands writing into one folder are
serialised by a lock; a full disk or an output folder on another device is a clear error. Stage folders and sweep
points carry checksums: an edited, deleted or malformed file is reported and computed again, never used.

The pipeline tests run the real run machinery (plan, keys, publication, the no-change check) with quick stand-in
stages that write what the real ones write (``fit/damper.toml``, ``map/force_velocity.csv``, the machine's copy
of the fit), so each case takes a fraction of a second; ``tests/test_pipeline.py`` covers the real stages.
"""

import errno
import json
import os
import shutil
import subprocess
import time
import sys
from pathlib import Path

import pytest

import mrdesign.pipeline.stages as stages
import mrdesign.pipeline.sweep as sweep_mod
from mrdesign.cli import main
from mrdesign.cli.options import check_outputs
from mrdesign.errors import InputError
from mrdesign.integrity import LOCK, output_lock
from mrdesign.io import MANIFEST, check_output_folder, output_set, write_text
from mrdesign.pipeline.memo import unchanged_run
from mrdesign.pipeline.run import Pipeline, plan, run_pipeline
from mrdesign.pipeline.stages import StageOutput
from mrdesign.pipeline.sweep import Sweep, run_sweep

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_pipeline import make_project  # noqa: E402

ALPHA = "alpha_a = 14000.0"


def _fem(ctx, settings, folder):
    write_text(folder / "b_vs_current.csv", "current_A,pole1_mean_B_T\n0,0\n1,0.5\n")
    write_text(folder / "field" / "gap_profile.csv", "z_m,B_T\n0,0.5\n")
    return StageOutput(metrics={"steel_B_max_T": 1.2})


def _map(ctx, settings, folder):
    write_text(folder / "force_velocity.csv", "velocity_m_s,current_A,force_N\n0.1,1,500\n")
    return StageOutput(metrics={"force_on_extension_N": 500.0})


def _fit(ctx, settings, folder):
    write_text(folder / "damper.toml", f"[parameters]\n{ALPHA}\n")
    return StageOutput(metrics={"nrmse_max": 0.05})


def _machine(ctx, settings, folder):
    shutil.copyfile(Path(ctx.stage_dirs["fit"]) / "damper.toml", folder / "damper.toml")  # as the real stage
    return StageOutput(metrics={"off_walking_final_mm": 0.0})


QUICK = {"fem": _fem, "map": _map, "fit": _fit, "machine": _machine}


@pytest.fixture
def quick(monkeypatch):
    """Quick stand-in stages; the list of the stages that ran."""
    ran = []
    for name, function in QUICK.items():

        def counted(ctx, settings, folder, _name=name, _function=function):
            ran.append(_name)
            return _function(ctx, settings, folder)

        monkeypatch.setitem(stages.STAGES, name, counted)
    return ran


@pytest.fixture
def project(tmp_path, quick):
    """A tiny pipeline run once into ``out`` with the quick stages: (pipeline file, out, ran)."""
    path = make_project(tmp_path)
    out = tmp_path / "out"
    run_pipeline(Pipeline.from_toml(path), out)
    assert quick == ["fem", "map", "fit", "machine"]
    quick.clear()
    return path, out, quick


# --- a user's files are never replaced ------------------------------------------------------------------


@pytest.mark.parametrize("stage", ["fem", "map", "fit", "machine", "report"])
def test_run_refuses_to_replace_a_users_own_stage_folder(tmp_path, quick, capsys, stage):
    path = make_project(tmp_path)
    mine = tmp_path / stage / "notes.txt"  # --out . : the user's own folder of that name
    mine.parent.mkdir()
    mine.write_text("my measurements")
    assert main(["run", str(path), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path / stage} exists and holds files mrdesign did not write (notes.txt)" in err
    assert mine.read_text() == "my measurements" and quick == []  # refused before any work
    assert main(["run", str(path), "--out", str(tmp_path), "--dry-run"]) == 2  # a dry run says so too


def test_run_refuses_a_users_report_html_and_files_added_to_a_stage_folder(project, capsys):
    path, out, ran = project
    (out / "fit" / "my-notes.txt").write_text("notes")
    assert main(["run", str(path), "--out", str(out), "--force", "fit"]) == 2
    assert "fit exists and holds files mrdesign did not write (my-notes.txt)" in capsys.readouterr().err
    assert (out / "fit" / "my-notes.txt").read_text() == "notes" and ran == []

    other = path.parent / "elsewhere"
    other.mkdir()
    (other / "report.html").write_text("<p>my own report</p>")
    assert main(["run", str(path), "--out", str(other)]) == 2
    assert "report.html exists and was not written by mrdesign run" in capsys.readouterr().err
    assert (other / "report.html").read_text() == "<p>my own report</p>" and ran == []
    (other / "report.html").unlink()
    (other / "stage-keys.json").write_text("my own keys")
    assert main(["run", str(path), "--out", str(other)]) == 2
    assert "stage-keys.json exists and is not the record of a run" in capsys.readouterr().err
    assert (other / "stage-keys.json").read_text() == "my own keys" and ran == []


def test_a_forged_manifest_cannot_delete_a_users_file(tmp_path):
    out = tmp_path / "out"
    with output_set(out) as outputs:
        write_text(outputs.staging / "a.csv", "a")
    (out / "mine.txt").write_text("the user's")
    (tmp_path / "x").write_text("outside")
    manifest = json.loads((out / MANIFEST).read_text())
    manifest["files"] += ["mine.txt", "../x", ".."]
    manifest["sha256"].update({"mine.txt": "0" * 64, "../x": "0" * 64})
    (out / MANIFEST).write_text(json.dumps(manifest))
    with output_set(out) as outputs:  # a new set without those names: stale ones would be removed
        write_text(outputs.staging / "b.csv", "b")
    assert (out / "mine.txt").read_text() == "the user's" and (tmp_path / "x").read_text() == "outside"
    assert not (out / "a.csv").exists()  # the set's own stale file is removed: its bytes are the recorded ones


def test_an_output_never_overwrites_a_users_file_of_the_same_name(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "modes.csv").write_text("my table")
    with pytest.raises(InputError, match=r"modes.csv exists and holds files mrdesign did not write"):
        with output_set(out) as outputs:
            write_text(outputs.staging / "modes.csv", "new")
    assert (out / "modes.csv").read_text() == "my table"
    assert not [p for p in tmp_path.rglob(".*staging*")]


def test_an_edited_output_of_the_set_is_replaced_but_a_users_edit_of_a_stale_one_is_kept(tmp_path):
    out = tmp_path / "out"
    with output_set(out) as outputs:
        write_text(outputs.staging / "a.csv", "a")
        write_text(outputs.staging / "b.csv", "b")
    (out / "b.csv").write_text("b, annotated by the user")
    with output_set(out) as outputs:
        write_text(outputs.staging / "a.csv", "a2")
    assert (out / "a.csv").read_text() == "a2" and (out / "b.csv").read_text() == "b, annotated by the user"


# --- output = input ---------------------------------------------------------------------------------------


def test_fit_refuses_to_write_over_its_data(tmp_path, capsys):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bad_inputs import tests_csv as _tests_csv

    data = tmp_path / "d.toml"
    data.write_text(_tests_csv())
    before = data.read_bytes()
    assert main(["fit", "--data", str(data), "--out", str(data), "--no-figures"]) == 2
    assert "is the input file given as --data" in capsys.readouterr().err
    assert data.read_bytes() == before


def test_a_command_refuses_an_input_its_output_folder_would_replace(tmp_path, capsys):
    out = tmp_path / "m"
    machine = Path(stages.__file__).parents[1] / "machine" / "data" / "reference-machine.toml"
    with output_set(out) as outputs:  # an earlier command's output, used as an input now
        write_text(outputs.staging / "machine.toml", machine.read_text())
    assert main(["machine", "--modes", "--machine", str(out / "machine.toml"), "--out", str(out)]) == 2
    assert "is an output of an earlier command" in capsys.readouterr().err
    assert (out / "machine.toml").read_text() == machine.read_text() and not (out / "modes.csv").exists()


def test_run_refuses_an_input_inside_a_stage_folder_it_replaces(tmp_path, quick, monkeypatch, capsys):
    path = make_project(tmp_path)

    def fit_with_a_copy(ctx, settings, folder):  # a stage output that a design then names as its material
        shutil.copyfile(tmp_path / "core-steel.csv", folder / "core-steel.csv")
        return _fit(ctx, settings, folder)

    monkeypatch.setitem(stages.STAGES, "fit", fit_with_a_copy)
    out = tmp_path / "out"
    run_pipeline(Pipeline.from_toml(path), out)
    design = tmp_path / "design.toml"
    design.write_text(design.read_text().replace('"core-steel.csv"', '"out/fit/core-steel.csv"'))
    quick.clear()
    assert main(["run", str(path), "--out", str(out)]) == 2  # the design changed: the fit would run again
    err = capsys.readouterr().err
    assert f"the input file {out / 'fit' / 'core-steel.csv'} lies where this run writes its outputs" in err
    assert quick == [] and (out / "fit" / "core-steel.csv").is_file()


# --- integrity of stage folders ----------------------------------------------------------------------------


def test_an_edited_fit_is_not_used_by_a_forced_machine_stage(project, capsys):
    path, out, ran = project
    damper = out / "fit" / "damper.toml"
    damper.write_text(damper.read_text().replace(ALPHA, "alpha_a = 1400000.0"))  # alpha x 100
    assert main(["run", str(path), "--out", str(out), "--force", "machine"]) == 0
    err = capsys.readouterr().err
    assert "fit/ is damaged: damper.toml was changed after it was written" in err
    assert ran == ["fit", "machine"]  # the fit computed again before the machine read it
    assert ALPHA in (out / "machine" / "damper.toml").read_text() and ALPHA in damper.read_text()


def test_a_deleted_map_table_is_noticed_by_the_no_change_check_and_the_dry_run(project, capsys):
    path, out, ran = project
    assert unchanged_run(path, out) is not None
    (out / "map" / "force_velocity.csv").unlink()
    assert unchanged_run(path, out) is None  # the fast path does not vouch for a damaged stage
    assert main(["run", str(path), "--out", str(out), "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert "map/ is damaged: force_velocity.csv is missing" in text and ran == []
    assert main(["run", str(path), "--out", str(out)]) == 0
    assert ran == ["map"] and (out / "map" / "force_velocity.csv").is_file()
    assert not any(p.run for p in plan(Pipeline.from_toml(path), out))


def test_an_edited_report_html_is_written_again(project):
    path, out, ran = project
    (out / "report.html").write_text("<p>edited</p>")
    assert unchanged_run(path, out) is None
    reasons = {p.stage: p.reason for p in plan(Pipeline.from_toml(path), out)}
    assert "report.html was changed" in reasons["report"] and reasons["fit"] == "cached"


MALFORMED = {
    "truncated JSON": lambda p: p.write_text(p.read_text()[: len(p.read_text()) // 2]),
    "wrong types": lambda p: p.write_text(json.dumps({"stage": 5, "key": [1], "components": "x"})),
    "a folder for the file": lambda p: (p.unlink(), p.mkdir()),
    "binary": lambda p: p.write_bytes(bytes(range(256))),
    "empty": lambda p: p.write_text(""),
    "missing keys": lambda p: p.write_text(json.dumps({"stage": p.parent.name})),
}


@pytest.mark.parametrize("damage", MALFORMED, ids=list(MALFORMED))
def test_a_malformed_stage_json_is_reported_and_recomputed(project, capsys, damage):
    path, out, ran = project
    MALFORMED[damage](out / "fit" / "stage.json")
    assert main(["run", str(path), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "fit/ is damaged: stage.json" in err and "Traceback" not in err
    assert ran == ["fit"]
    assert json.loads((out / "fit" / "stage.json").read_text())["stage"] == "fit"


# --- integrity of sweep points -------------------------------------------------------------------------------

SWEEP = """
name = "quick"
[design]
geometry = "design.toml"
[parameters]
"coil.turns" = [150, 200]
"""


@pytest.fixture
def swept(tmp_path, monkeypatch):
    """A two-point sweep run once with a stand-in evaluation (force proportional to the turns)."""
    evaluated = []

    def evaluate(design, evaluate, label="", cache_dir=None):
        evaluated.append(design["coil"]["turns"])
        force = 2.0 * design["coil"]["turns"]
        return {"status": "ok", "error": "", "force_on_N": force, "dynamic_range": force / 100, "seconds": 0.0}

    monkeypatch.setattr(sweep_mod, "evaluate_point", evaluate)
    make_project(tmp_path)
    (tmp_path / "s.toml").write_text(SWEEP)
    out = tmp_path / "out"
    run_sweep(Sweep.from_toml(tmp_path / "s.toml"), out, scheduler="in-process", figures=False)
    evaluated.clear()
    return Sweep.from_toml(tmp_path / "s.toml"), out, evaluated


def _point_file(out, turns):
    for file in sorted((out / "points").glob("*.json")):
        if json.loads(file.read_text())["point"]["coil.turns"] == turns:
            return file
    raise AssertionError(turns)


def test_an_edited_sweep_point_is_not_reported_as_a_result(swept):
    sweep, out, evaluated = swept
    file = _point_file(out, 200)
    data = json.loads(file.read_text())
    data["result"]["force_on_N"] *= 10
    file.write_text(json.dumps(data))
    messages = []
    result = run_sweep(sweep, out, scheduler="in-process", figures=False, progress=messages.append)
    assert evaluated == [200] and result.cached == 1
    assert result.table.set_index("coil.turns")["force_on_N"].to_dict() == {150: 300.0, 200: 400.0}
    assert any(f"points/{file.stem}.json was changed after it was written" in m for m in messages)


POINT_DAMAGE = {
    **{k: v for k, v in MALFORMED.items() if k != "missing keys" and k != "wrong types"},
    "wrong types": lambda p: p.write_text(json.dumps([1, 2, 3])),
    "missing keys": lambda p: p.write_text(json.dumps({"point": {"coil.turns": 150}})),
}


@pytest.mark.parametrize("damage", POINT_DAMAGE, ids=list(POINT_DAMAGE))
def test_a_malformed_sweep_point_is_reported_and_recomputed(swept, damage):
    sweep, out, evaluated = swept
    file = _point_file(out, 150)
    POINT_DAMAGE[damage](file)
    messages = []
    result = run_sweep(sweep, out, scheduler="in-process", figures=False, progress=messages.append)
    assert evaluated == [150] and result.cached == 1 and result.failed == 0
    assert any(f"points/{file.stem}.json" in m and "computing the point again" in m for m in messages)
    assert json.loads(file.read_text())["result"]["force_on_N"] == 300.0


def test_a_folder_of_files_in_place_of_a_point_is_refused_before_any_work(swept):
    sweep, out, evaluated = swept
    file = _point_file(out, 150)
    file.unlink()
    file.mkdir()
    (file / "mine.txt").write_text("the user's")
    with pytest.raises(InputError, match="is a folder holding files where this sweep keeps a point's result"):
        run_sweep(sweep, out, scheduler="in-process", figures=False)
    assert evaluated == [] and (file / "mine.txt").read_text() == "the user's"


# --- one writer at a time ------------------------------------------------------------------------------------

RUNNER = """
import sys, time
sys.path.insert(0, {tests!r})
import mrdesign.pipeline.stages as stages
from mrdesign.cli import main
from mrdesign.cli.options import check_outputs
from test_data_safety import QUICK

def slow(function):
    def stage(ctx, settings, folder):
        time.sleep(0.3)
        return function(ctx, settings, folder)
    return stage

stages.STAGES.update({{name: slow(f) for name, f in QUICK.items()}})
sys.exit(main(["run", sys.argv[1], "--out", sys.argv[2]]))
"""


def test_concurrent_runs_into_one_folder_are_serialised(tmp_path):
    path = make_project(tmp_path)
    out = tmp_path / "out"
    script = RUNNER.format(tests=str(Path(__file__).resolve().parent))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(stages.__file__).parents[2]), str(tmp_path)])}
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", script, str(path), str(out)], stderr=subprocess.PIPE, text=True, env=env
        )
        for _ in range(3)
    ]
    results = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    assert all("Traceback" not in err for _, err in results), results
    codes = sorted(code for code, _ in results)
    assert codes[0] == 0 and set(codes) <= {0, 2}, results
    refused = [err for code, err in results if code == 2]
    assert all("another mrdesign command (pid" in err for err in refused), refused
    assert sum(err.count("fem: running") for _, err in results) == 1  # computed once: the others refused or reused
    assert (out / "report.html").is_file() and not (out / LOCK).exists()
    assert not any(p.run for p in plan(Pipeline.from_toml(path), out))  # what is there is whole


def test_a_held_lock_refuses_a_second_writer(tmp_path):
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from mrdesign.integrity import output_lock\n"
            f"with output_lock({str(tmp_path)!r}):\n    print('held', flush=True); time.sleep(30)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(InputError, match=rf"another mrdesign command \(pid {holder.pid}\) is writing into"):
            with output_set(tmp_path) as outputs:
                write_text(outputs.staging / "a.csv", "a")
    finally:
        holder.kill()
        holder.wait()
    with output_lock(tmp_path), output_lock(tmp_path):  # nested in one process: shared
        pass
    assert not (tmp_path / "a.csv").exists() and not (tmp_path / LOCK).exists()


# --- full disk, another device ------------------------------------------------------------------------------


def test_a_full_disk_in_a_stage_is_a_clear_error_and_keeps_the_previous_stage(project, monkeypatch, capsys):
    path, out, ran = project
    before = (out / "fit" / "damper.toml").read_bytes()

    def full(ctx, settings, folder):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setitem(stages.STAGES, "fit", full)
    assert main(["run", str(path), "--out", str(out), "--force", "fit"]) == 2
    err = capsys.readouterr().err
    assert "no space left on the device" in err and "Traceback" not in err
    assert (out / "fit" / "damper.toml").read_bytes() == before


def test_a_full_disk_while_writing_a_file_is_a_clear_error(tmp_path, monkeypatch):
    real = Path.write_text

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Path, "write_text", full)
    with pytest.raises(InputError, match="no space left on the device"):
        write_text(tmp_path / "a.csv", "a")
    monkeypatch.setattr(Path, "write_text", real)
    assert list(tmp_path.iterdir()) == []  # no temporary file left


def test_too_little_free_space_is_refused_before_the_work(tmp_path, monkeypatch):
    monkeypatch.setattr(shutil, "disk_usage", lambda path: shutil._ntuple_diskusage(10**9, 10**9 - 2**20, 2**20))
    with pytest.raises(InputError, match=r"only 1.0 MiB free on the device of .*; the outputs need at least 50 MiB"):
        check_output_folder(tmp_path / "o")


def _other_device(tmp_path):
    for candidate in ("/dev/shm", os.environ.get("XDG_RUNTIME_DIR") or "/run/user"):
        if os.path.isdir(candidate) and os.access(candidate, os.W_OK):
            if os.stat(candidate).st_dev != os.stat(tmp_path).st_dev:
                return Path(candidate)
    pytest.skip("no writable folder on another file system")


def test_an_out_symlinked_to_another_file_system(tmp_path):
    import tempfile

    target = Path(tempfile.mkdtemp(dir=_other_device(tmp_path), prefix="mrdesign-test-"))
    try:
        link = tmp_path / "out"
        link.symlink_to(target)
        assert main(["machine", "--modes", "--out", str(link)]) == 0
        assert (target / "modes.csv").is_file() and (target / MANIFEST).is_file()
        assert not [p for p in tmp_path.rglob(".*staging*")] + [p for p in target.rglob(".*staging*")]
    finally:
        shutil.rmtree(target, ignore_errors=True)


def test_a_removed_and_recreated_stage_folder_is_not_a_users(project):
    """An empty stage folder holds nothing of the user's: the run fills it."""
    path, out, ran = project
    shutil.rmtree(out / "map")
    (out / "map").mkdir()
    assert main(["run", str(path), "--out", str(out)]) == 0
    assert ran == ["map"]


def test_a_move_across_file_systems_while_publishing_is_a_clear_error(tmp_path, monkeypatch):
    out = tmp_path / "out"
    with output_set(out) as outputs:
        write_text(outputs.staging / "a.csv", "old")
    real = os.replace

    def cross_device(src, dst):
        if ".staging-" in str(src):
            raise OSError(errno.EXDEV, "Invalid cross-device link")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", cross_device)
    with pytest.raises(InputError, match="cannot be moved into place across file systems"):
        with output_set(out) as outputs:
            write_text(outputs.staging / "a.csv", "new")
    monkeypatch.setattr(os, "replace", real)
    assert (out / "a.csv").read_text() == "old"


def test_fit_refuses_to_replace_a_users_file_of_its_output_name_before_any_work(tmp_path, capsys):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bad_inputs import tests_csv as _tests_csv

    (tmp_path / "t.csv").write_text(_tests_csv())
    mine = tmp_path / "damper.toml"
    mine.write_text("[parameters]\n# my hand-made damper\n")
    start = time.perf_counter()
    assert main(["fit", "--data", str(tmp_path / "t.csv"), "--out", str(mine), "--no-figures"]) == 2
    assert "damper.toml exists and was not written by mrdesign" in capsys.readouterr().err
    assert mine.read_text() == "[parameters]\n# my hand-made damper\n" and time.perf_counter() - start < 5
    mine.unlink()
    with output_set(tmp_path, name="damper") as outputs:  # a file an earlier fit wrote is replaced, not refused
        write_text(outputs.staging / "damper.toml", "[parameters]\n")
    check_outputs(files=[(mine, "--out")])
