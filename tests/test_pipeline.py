"""``mrdesign run``: per-stage caching checked by counting what actually executes, not by timings.

The counters wrap the library functions the stages call (every FEM solve goes through
``PistonModel.solve``, every identification through ``fit_table`` as the design chain calls it
(``fit.chain.fit_virtual_tests``), every machine case through ``control.compare.run_case``), so a stage that claims to be cached but computes is caught.
"""

import json
import shutil
from pathlib import Path

import pytest

from mrdesign.progress import LineProgress

from browser_support import CHROMIUM, CHROMIUM_FLAGS

import mrdesign.control.compare as compare
import mrdesign.fit.chain as fit_chain
import mrdesign.pipeline.stages as stages
from mrdesign.cli import main
from mrdesign.errors import InputError
from mrdesign.magnetics.piston import PistonModel
from mrdesign.materials.library import DATA
from mrdesign.pipeline.run import Pipeline, plan, run_pipeline

ROOT = Path(__file__).resolve().parents[1]

# The fit's programme is the smallest that determines the fit (three commands, two amplitudes): with two tests
# the fit landed on 16 % NRMSE here and on 98 % with the oldest supported libraries (a quality gate refused it).
PIPELINE = """
name = "tiny"
[design]
geometry = "design.toml"
[fem]
currents_A = [0.0, 1.0]
[map]
currents_A = [0.0, 1.0]
velocities_m_s = "-0.1:0.1:0.05"
test_currents_A = [1.0]
[fit]
currents_A = [0.0, 0.5, 1.0]
amplitudes_m = [0.015, 0.0075]
frequencies_Hz = [2.5]
max_nfev = 100
[machine]
cases = ["off"]
duration_s = 0.3
jobs = 1
"""


def make_project(tmp_path: Path) -> Path:
    """A copy of the washer design on a coarse mesh, its core and housing from a local B-H file."""
    text = (ROOT / "geometry" / "washer.toml").read_text()
    text = text.replace('core = "AISI 1018"', 'core = "core-steel.csv"').replace("gap_elements = 5", "gap_elements = 2")
    assert "core-steel.csv" in text and "gap_elements = 2" in text
    (tmp_path / "design.toml").write_text(text)
    shutil.copyfile(DATA / "steel_1018.csv", tmp_path / "core-steel.csv")
    (tmp_path / "tiny.toml").write_text(PIPELINE)
    return tmp_path / "tiny.toml"


class Counters(dict):
    """Counts of FEM solves, fits and machine cases as they really happen (wrapping the library calls)."""

    def __init__(self, monkeypatch):
        super().__init__(fem_solves=0, fits=0, machine_cases=0)
        monkeypatch.setattr(PistonModel, "solve", self._counting("fem_solves", PistonModel.solve))
        monkeypatch.setattr(fit_chain, "fit_table", self._counting("fits", fit_chain.fit_table))
        monkeypatch.setattr(compare, "run_case", self._counting("machine_cases", compare.run_case))

    def _counting(self, name, fn):
        def wrapper(*args, **kwargs):
            self[name] += 1
            return fn(*args, **kwargs)

        return wrapper


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    """The tiny pipeline run once from nothing (shared: FEM, map, fit, machine, report)."""
    tmp = tmp_path_factory.mktemp("pipeline")
    path = make_project(tmp)
    with pytest.MonkeyPatch.context() as mp:
        counts = Counters(mp)
        lines = []
        result = run_pipeline(Pipeline.from_toml(path), tmp / "out", progress=LineProgress(lines.append))
    return path, result, dict(counts), lines


def test_first_run_then_nothing(first_run, monkeypatch):
    path, result, counts, _ = first_run
    assert Pipeline.from_toml(path).stages == ("fem", "map", "fit", "machine", "report")
    assert set(result.status.values()) == {"ran"}
    # FEM: each current of the run (0, 0.5 and 1 A) once, plus the flux plot at 1 A; later stages read its table
    assert counts == {"fem_solves": 4, "fits": 1, "machine_cases": 1}
    out = result.out
    assert (out / "report.html").is_file() and (out / "fit" / "damper.toml").is_file()
    assert (out / "machine" / "damper.toml").read_text() == (out / "fit" / "damper.toml").read_text()
    assert not list(out.glob(".*"))  # no partial or old folders left

    counters = Counters(monkeypatch)
    second = run_pipeline(Pipeline.from_toml(path), out)
    assert set(second.status.values()) == {"cached"} and counters == {"fem_solves": 0, "fits": 0, "machine_cases": 0}


def test_every_long_stage_of_a_run_reports_progress(first_run):
    """The machine stage ran silently for minutes in `mrdesign run` (issue 23): each long stage reports a task."""
    lines = first_run[3]
    for k, stage in ((1, "fem"), (3, "fit"), (4, "machine")):
        start = lines.index(f"[{k}/5] {stage}: running (first run here: no earlier result to reuse)")
        end = next(i for i, line in enumerate(lines) if line.startswith(f"[{k}/5] {stage}: done"))
        counted = [line for line in lines[start:end] if line.endswith("left") and "%" in line]  # task lines, ETA
        assert counted, (stage, lines[start:end])


HEAVY = ("numpy", "pandas", "scipy", "skfem", "numba", "matplotlib", "gmsh", "dask", "distributed", "pyarrow")


def test_no_change_rerun_checks_keys_without_numerics(first_run, tmp_path):
    """A second ``mrdesign run`` with nothing changed decides from file digests alone (no numerical import);
    any changed byte of a file the keys read, or a stage folder under another key, sends it to the full check."""
    import subprocess
    import sys

    from mrdesign.pipeline.memo import consulted_files, unchanged_run

    path, result, _, _ = first_run
    out = result.out
    probe = (
        "import sys; from mrdesign.cli import main; code = main(['run', sys.argv[1], '--out', sys.argv[2]]); "
        f"print('HEAVY', sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r})); sys.exit(code)"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe, str(path), str(out)], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    assert "ran nothing" in done.stdout and "HEAVY []" in done.stdout, done.stdout
    assert unchanged_run(path, out)[2] == {
        s: json.loads((out / s / "stage.json").read_text())["key"] for s in Pipeline.from_toml(path).stages
    }
    files = consulted_files(Pipeline.from_toml(path))
    assert {"core-steel.csv", "design.toml", "tiny.toml", "mrf132dg.toml", "mrf132dg.csv"} <= {
        Path(f).name for f in files
    }

    # a copy elsewhere with one changed byte in the B-H file: the record no longer vouches for the keys
    for name in ("design.toml", "core-steel.csv", "tiny.toml"):
        shutil.copyfile(path.parent / name, tmp_path / name)
    shutil.copytree(out, tmp_path / "out")
    copy, copy_out = tmp_path / "tiny.toml", tmp_path / "out"
    memo = json.loads((copy_out / "stage-keys.json").read_text())
    memo["pipeline"] = str(copy.resolve())
    memo["files"] = {f.replace(str(path.parent), str(tmp_path)): d for f, d in memo["files"].items()}
    (copy_out / "stage-keys.json").write_text(json.dumps(memo))
    assert unchanged_run(copy, copy_out) is not None  # the relocated record holds for identical bytes
    steel = tmp_path / "core-steel.csv"
    steel.write_text(steel.read_text() + "\n")
    assert unchanged_run(copy, copy_out) is None
    shutil.copyfile(path.parent / "core-steel.csv", steel)
    record = json.loads((copy_out / "fit" / "stage.json").read_text())
    (copy_out / "fit" / "stage.json").write_text(json.dumps({**record, "key": "0" * 64}))
    assert unchanged_run(copy, copy_out) is None  # a stage folder from another run
    (copy_out / "fit" / "stage.json").write_text(json.dumps(record))
    (copy_out / "report.html").unlink()
    assert unchanged_run(copy, copy_out) is None


def test_changes_recompute_what_follows(first_run, tmp_path, monkeypatch):
    src, _, _, _ = first_run
    for name in ("design.toml", "core-steel.csv"):
        shutil.copyfile(src.parent / name, tmp_path / name)
    shutil.copytree(src.parent / "out", tmp_path / "out")
    path, out = tmp_path / "tiny.toml", tmp_path / "out"
    path.write_text(PIPELINE[: PIPELINE.index("[machine]")])  # without the machine: fem, map, fit, report
    counters = Counters(monkeypatch)
    assert [p.run for p in plan(Pipeline.from_toml(path), out)] == [False, False, False, True]  # report lists stages

    # only the hydraulics change (friction): the FEM stays, everything after it runs
    design = tmp_path / "design.toml"
    design.write_text(design.read_text().replace("friction_N = 5.0", "friction_N = 6.0"))
    dry = {p.stage: p for p in plan(Pipeline.from_toml(path), out)}
    assert not dry["fem"].run and dry["map"].run and "design file" in dry["map"].reason
    run = run_pipeline(Pipeline.from_toml(path), out)
    assert run.status == {"fem": "cached", "map": "ran", "fit": "ran", "report": "ran"}
    assert counters == {"fem_solves": 0, "fits": 1, "machine_cases": 0}

    # one material file changes (a point of its B-H curve): FEM and everything after it must run ...
    steel = tmp_path / "core-steel.csv"
    lines = steel.read_text().splitlines()
    h, b = lines[-1].split(",")
    lines[-1] = f"{h},{float(b) * 1.01:.6g}"
    steel.write_text("\n".join(lines) + "\n")
    dry = plan(Pipeline.from_toml(path), out)
    assert all(p.run for p in dry) and "material file core" in dry[0].reason

    # ... and a run killed in the fit resumes there: FEM and map are not computed again
    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setitem(stages.STAGES, "fit", killed)
    with pytest.raises(KeyboardInterrupt):
        run_pipeline(Pipeline.from_toml(path), out)
    assert counters == {"fem_solves": 4, "fits": 1, "machine_cases": 0}
    monkeypatch.setitem(stages.STAGES, "fit", stages.fit_stage)
    resumed = run_pipeline(Pipeline.from_toml(path), out)
    assert resumed.status == {"fem": "cached", "map": "cached", "fit": "ran", "report": "ran"}
    assert counters == {"fem_solves": 4, "fits": 2, "machine_cases": 0}
    assert not list(out.glob(".*"))  # the half-built fit folder is gone

    # --force fit: the fit and what follows, nothing before
    forced = run_pipeline(Pipeline.from_toml(path), out, force="fit")
    assert forced.status == {"fem": "cached", "map": "cached", "fit": "ran", "report": "ran"}
    assert counters == {"fem_solves": 4, "fits": 3, "machine_cases": 0}
    assert json.loads((out / "fit" / "stage.json").read_text())["reason"] == "forced"
    assert not any(p.run for p in plan(Pipeline.from_toml(path), out))


def test_cli_dry_run_and_bad_input(tmp_path, capsys):
    path = make_project(tmp_path)
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert all(f"{s}" in text for s in ("fem", "map", "fit", "machine", "report")) and "first run here" in text
    assert not (tmp_path / "out").exists()  # a dry run writes nothing

    bad = tmp_path / "bad.toml"
    bad.write_text(PIPELINE.replace("currents_A = [0.0, 1.0]\n[map]", "currents_A = [0.0, 1.5]\n[map]"))
    with pytest.raises(InputError) as err:
        Pipeline.from_toml(bad)
    assert err.value.field == "fem.currents_A" and "[0, 1] A" in err.value.message
    assert main(["run", str(bad), "--dry-run"]) == 2
    assert "bad.toml: fem.currents_A" in capsys.readouterr().err
    bad.write_text(PIPELINE.replace("jobs = 1", "jobs = 1\nspeed = 3"))
    assert main(["run", str(bad), "--dry-run"]) == 2
    assert "machine.speed" in capsys.readouterr().err


def test_shipped_pipeline_parses():
    pipe = Pipeline.from_toml(ROOT / "pipelines" / "washer-case-study.toml")
    assert pipe.design_file.name == "washer.toml"
    assert pipe.settings["machine"]["cases"] == ["off", "on", "pi", "pid"]
    assert pipe.settings["fem"]["currents_A"][-1] == 1.0 and len(pipe.settings["fem"]["currents_A"]) == 11


# appended to a copy of the report only (the report itself has no script): after the load event, write each
# image's decoded size and each section's id into the DOM, which --dump-dom then prints
PROBE = """<script>window.addEventListener('load', function () {
  var out = document.createElement('pre'); out.id = 'probe';
  var lines = [];
  document.querySelectorAll('img').forEach(function (im) {
    lines.push('img ' + im.alt + ' ' + (im.complete ? im.naturalWidth : -1) + 'x' + im.naturalHeight); });
  document.querySelectorAll('section').forEach(function (s) { lines.push('section ' + s.id); });
  out.textContent = '\\n' + lines.join('\\n') + '\\n'; document.body.appendChild(out); });</script>"""


def test_report_renders_in_headless_chromium(first_run, tmp_path):
    import re
    import subprocess

    out = first_run[1].out
    html = (out / "report.html").read_text()
    assert "http://" not in html and "https://" not in html and "<script" not in html  # offline, self-contained
    figures = []
    for stage in ("fem", "map", "fit", "machine"):
        record = json.loads((out / stage / "stage.json").read_text())
        assert record["figures"] and f"id='stage-{stage}'" in html
        figures += record["figures"]
    if CHROMIUM is None:
        pytest.skip("no chromium on the PATH (Debian: apt-get install -y chromium)")
    probe = tmp_path / "probe.html"
    probe.write_text(html.replace("</body>", PROBE + "</body>"))
    flags = CHROMIUM_FLAGS + [f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000"]
    dom = subprocess.run(
        [CHROMIUM, *flags, "--dump-dom", probe.as_uri()], capture_output=True, text=True, timeout=120
    ).stdout
    images = re.findall(r"^img (\S+) (-?\d+)x(\d+)$", dom, flags=re.M)
    sections = re.findall(r"^section (\S+)$", dom, flags=re.M)
    assert set(figures) <= {name for name, _, _ in images}  # and the piston drawing and the per-law panels
    assert all(int(w) > 100 and int(h) > 100 for _, w, h in images)  # every PNG decoded to its real size
    assert {"summary", "inputs", "versions", *(f"stage-{s}" for s in ("fem", "map", "fit", "machine"))} <= set(sections)
    shot = tmp_path / "report.png"
    subprocess.run(
        [CHROMIUM, *flags, "--window-size=1280,2400", f"--screenshot={shot}", (out / "report.html").as_uri()],
        capture_output=True,
        timeout=120,
    )
    assert shot.stat().st_size > 20000
    shutil.copyfile(shot, out.parent / "report-screenshot.png")  # kept beside the run for a person to look at
