"""report.html as an engineering report (issue 23, item 1): the summary and the headline table first, the data
sheet with the piston drawing and the design targets, the per-law panels, every warning with its cause, and the
provenance at the end. The stage folders here are built as a run publishes them (records and manifests), with
figures drawn by the project's own plotting functions; a headless Chromium measures the layout (skipped without
it)."""

import json
from html import escape, unescape
import re
import shutil
import subprocess
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from browser_support import CHROMIUM, CHROMIUM_FLAGS

from mrdesign.cli import main
from mrdesign.errors import InputError
from mrdesign.io import output_set
from mrdesign.magnetics.drawing import diameters_mm
from mrdesign.magnetics.geometry import PistonGeometry
from mrdesign.pipeline.datasheet import check_targets, machine_values
from mrdesign.pipeline.report import write_report
from mrdesign.pipeline.report_summary import change_text, headline, summary_sentences
from mrdesign.pipeline.run import Pipeline
from mrdesign.plotting import save_figure, subplots

ROOT = Path(__file__).resolve().parents[1]
WASHER = ROOT / "geometry" / "washer.toml"
CASES = ("off", "on", "pi", "pid")
# the case study's comparison as results/washer-case-study/metrics.md had it before this change (resonance: tub
# relative to the case; top speed: case acceleration along damper 1 and 2, damper force; walking per window)
COMPARISON = {
    ("resonance", "tub_rel_total_peak_mm"): (17.44, 12.88, 9.085, 10.12),
    ("resonance", "case_accel_damper1_peak_m_s2"): (0.7268, 0.1433, 1.264, 0.4304),
    ("resonance", "walking_mm"): (0.009523, 0.002048, 0.01404, 0.0144),
    ("resonance", "coil_energy_J"): (0.0, 151.1, 5.942, 3.967),
    ("top_speed", "tub_rel_total_peak_mm"): (2.801, 3.56, 4.978, 3.694),
    ("top_speed", "case_accel_damper1_peak_m_s2"): (0.7875, 10.69, 10.61, 10.9),
    ("top_speed", "case_accel_damper2_peak_m_s2"): (0.6337, 14.84, 15.0, 14.24),
    ("top_speed", "damper_force_peak_N"): (41.24, 211.9, 212.6, 194.8),
    ("top_speed", "walking_mm"): (0.006283, 84.22, 3.06, 40.87),
    ("top_speed", "coil_energy_J"): (0.0, 203.1, 168.2, 167.7),
    ("top_speed", "command_mean_V"): (0.0, 2.25, 2.06, 2.046),
}
WARNINGS = {
    "fit": ["accumulator x0 = 8.58e+05 m, beyond any damper (|x0| <= 1 m): k1 is not identified"],
    "machine": [
        "on: the case walks 84.3 mm on the floor (limit 10 mm): the suspension transmits enough force",
        "pid: the case accelerates at 17.5 m/s^2 (1.8 g) along a damper (limit 1 g: its feet unload)",
    ],
}


# the whole run's largest case acceleration along a damper [m/s²] and walking [mm] per case, as the machine summaries
# (summary_<case>.json) give them to the quality gates: never below the windows' values above (pid's 17.5 and on's
# 84.3 are the warnings' numbers; the spin-up between the windows shakes pid's case hardest)
RUN = {"off": (0.80, 0.0095), "on": (15.1, 84.3), "pi": (15.3, 3.1), "pid": (17.5, 40.9)}


def summaries():
    return {
        case: {
            "duration_s": 90.0,
            "windows": {
                "resonance": {"t_start_s": 3.0, "t_end_s": 24.9},
                "top_speed": {"t_start_s": 60.0, "t_end_s": None},
            },
            "max_case_accel_along_damper_m_s2": [0.5 * accel, accel],
            "walking": {"max_distance_mm": walk, "final_distance_mm": walk},
        }
        for case, (accel, walk) in RUN.items()
    }


def comparison_rows():
    return [
        {"case": case, "window": w, "metric": m, "value": v}
        for (w, m), values in COMPARISON.items()
        for case, v in zip(CASES, values)
    ]


def test_change_against_passive_off_reads_as_a_percentage_or_a_factor():
    assert change_text(9.085, 17.44) == "−48 %"  # 9.085/17.44 − 1 = −0.479
    assert change_text(12.88, 17.44) == "−26 %"
    assert change_text(14.84, 0.6337) == "×23.4"  # 14.84/0.6337 = 23.42: not "+2242 %"
    assert change_text(84.22, 0.006283) == "×13,400"  # 13 404: not "+1.34e+06 %"
    assert change_text(0.1433, 0.7268) == "−80 %"  # 0.1433/0.7268 − 1 = −0.803
    assert change_text(151.1, 0.0) == ""  # no ratio against zero


def test_headline_table_has_one_column_per_law_and_the_summary_says_what_the_damper_does():
    rows = comparison_rows()
    table = {h.quantity: h for h in headline(rows)}
    tub = table["tub excursion relative to the case through resonance, peak"]
    assert list(tub.values) == list(CASES) and tub.cell("pi", "off") == "9.09 (−48 %)"
    acc = table["case acceleration along a damper at top speed, peak"]
    assert acc.values == {"off": 0.7875, "on": 14.84, "pi": 15.0, "pid": 14.24}  # the larger of the two dampers
    walk = table["walking of the case on the floor, end of run"]  # no summaries: the window ends
    assert walk.values["on"] == 84.22  # the run's walking is the largest window end's
    energy = table["coil energy, resonance and top-speed windows"]
    assert energy.values["pi"] == pytest.approx(5.942 + 168.2)
    text = " ".join(summary_sentences(rows))
    assert "Through resonance the tub swings up to 17.4 mm with the damper off" in text
    assert "9.09 mm (−48 %) under PI" in text and "it swings least under PI" in text
    assert "the case shakes least with the damper off" in text
    assert "84.2 mm (×8,840) with it fully on" in text  # 84.22 / 0.009523 (the reference's larger window end)


def test_design_targets_pass_or_fail_per_law():
    targets = {"tub_excursion_max_m": 0.012, "case_acceleration_max_m_s2": 9.80665, "force_on_min_N": 150}
    machine = machine_values(comparison_rows(), summaries())
    checked = {c["key"]: c for c in check_targets(targets, {"force_on_min_N": 142.0}, machine)}
    tub = checked["tub_excursion_max_m"]["results"]
    assert tub["off"] == (pytest.approx(17.44), False) and tub["pi"] == (pytest.approx(9.085), True)
    assert tub["on"][1] is False and tub["pid"][1] is True  # 12.88 > 12, 10.12 <= 12
    assert checked["tub_excursion_max_m"]["window"] == "resonance"
    acc = checked["case_acceleration_max_m_s2"]["results"]
    assert [acc[c][1] for c in CASES] == [True, False, False, False]
    assert acc["pid"][0] == pytest.approx(17.5)  # the gate's whole-run peak, not the top-speed window's 14.24
    # at 16 m/s² the window's 14.24 would pass pid; the whole run's 17.5, the number the gate warns of, fails it
    acc16 = check_targets({"case_acceleration_max_m_s2": 16.0}, {}, machine)[0]["results"]
    assert acc16["pi"] == (pytest.approx(15.3), True) and acc16["pid"] == (pytest.approx(17.5), False)
    walk = check_targets({"walking_max_m": 0.010}, {}, machine)[0]
    assert walk["window"] == "run" and walk["results"]["on"] == (pytest.approx(84.3), False)
    # without the summaries the whole-run targets are not computed, never judged on a window instead
    assert check_targets({"walking_max_m": 0.01}, {}, machine_values(comparison_rows()))[0]["results"]["on"] == (
        None,
        None,
    )
    assert checked["force_on_min_N"]["results"] == {"damper": (142.0, False)}
    assert check_targets({"stroke_min_m": 0.05}, {}, {})[0]["results"] == {"damper": (None, None)}


def test_targets_in_the_pipeline_file_are_validated_all_at_once(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(
        '[design]\ngeometry = "washer"\n[report.targets]\nforce_on_min_N = 100\nwalking_max_m = -1\n'
        "stroke_min_m = 50\ncolour = 3\n"
    )
    with pytest.raises(InputError) as err:
        Pipeline.from_toml(path)
    text = str(err.value)
    assert "3 problems" in text
    assert "report.targets.colour: unknown key" in text
    assert "report.targets.stroke_min_m: must be a number in (0, 2] m, got 50" in text  # 50 m: mm given as m
    assert "report.targets.walking_max_m: must be a number in (0, 10] m" in text
    path.write_text('[design]\ngeometry = "washer"\n[report.targets]\nforce_on_min_N = 100\n')
    assert Pipeline.from_toml(path).settings["report"]["targets"] == {"force_on_min_N": 100}


def test_the_drawing_dimensions_the_design_file():
    g = PistonGeometry.from_toml(WASHER)
    # geometry/washer.toml's own comments: a 20.8 mm bore, a 6 mm rod, outer diameter 2 (9.5 + 0.9 + 2.6) = 26 mm
    assert diameters_mm(g) == pytest.approx({"housing": 26.0, "bore": 20.8, "poles": 19.0, "core": 13.0, "rod": 6.0})
    assert "rod" not in diameters_mm(g.replace(rod_sides="none"))


# --- a run's stage folders, as a run publishes them ----------------------------------------------------------------


def publish(folder: Path, record: dict, files=()):
    """A stage folder with its record and manifest; ``files``: (name, writer(path)) written into it first."""
    with output_set(folder, replace=True) as outputs:
        for name, write in files:
            target = outputs.staging / name
            target.parent.mkdir(parents=True, exist_ok=True)
            write(target)
        (outputs.staging / "stage.json").write_text(json.dumps(record))


def record(stage, metrics=None, figures=(), warnings=(), tables=None):
    return {
        "stage": stage,
        "key": f"{stage:0<64}"[:64],
        "components": {"settings": "0" * 64},
        "files": {},
        "finished_utc": "2026-01-01T00:00:00+00:00",
        "seconds": 1.0,
        "settings": {"field_current_A": 1.0},
        "metrics": metrics or {},
        "figures": list(figures),
        "warnings": list(warnings),
        "tables": tables or {},
    }


def three_panels(path):
    """A figure of the size of the fit's and the virtual tests' (three panels, 13 × 4 in)."""
    fig, axes = subplots(1, 3, figsize=(13, 4))
    for ax in axes:
        ax.plot([0, 1], [0, 1])
    fig.savefig(path, dpi=130)


def one_panel(path):
    fig, ax = subplots(figsize=(6, 4))
    ax.plot([0, 1], [1, 0])
    save_figure(fig, path)


def panels(column):
    """The per-law panels of a quantity, drawn by the machine stage's own function from short histories."""
    from mrdesign.control.figures import plot_panels

    t = np.linspace(0, 2, 200)
    runs = {c: (pd.DataFrame({"t_s": t, column: (k + 1) * 1e-3 * np.sin(9 * t)}), {}) for k, c in enumerate(CASES)}
    return lambda path: plot_panels(runs, column, column, path)


def fit_summary(path):
    path.write_text(
        json.dumps(
            {
                "parameters": {"alpha_a": 1337.0, "k1": 2.3e-5, "x0": 8.58e5, "n": 2.0, "v_min": 0.0, "v_max": 2.25},
                "preload_f0_N": 20.1,
                "intervals": {
                    "method": "per-test jackknife",
                    "values": {"alpha_a": {"value": 1337.0, "low": 960.3, "high": 1700.9}},
                },
                "identifiability": {
                    "relative_std_error": {"alpha_a": 0.015, "k1": 3.66e5},
                    "fixed": {"n": {"note": "(Spencer et al. 1997 use n = 2)"}},
                    "poorly_identifiable": [{"parameter": "k1", "reason": "at its lower bound"}],
                },
            }
        )
    )


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    out = tmp / "out"
    dirs = {s: out / s for s in ("fem", "map", "fit", "machine")}
    fem_metrics = {"coil_resistance_ohm": 3.39, "inductance_secant_at_max_H": 0.012, "current_max_A": 1.0}
    fem_metrics["pole1_tau_y_at_max_Pa"] = 25130.0
    publish(dirs["fem"], record("fem", fem_metrics, ["b_vs_current.png"]), [("b_vs_current.png", one_panel)])
    map_metrics = {
        "reference_velocity_m_s": 0.1,
        "current_on_A": 1.0,
        "force_on_extension_N": 143.0,
        "force_on_compression_N": -182.0,
        "force_off_extension_N": -9.0,
        "force_off_compression_N": -30.0,
        "dynamic_range_at_reference": 15.5,
    }
    publish(dirs["map"], record("map", map_metrics, ["virtual_tests.png"]), [("virtual_tests.png", three_panels)])
    fit_metrics = {"nrmse_max": 0.036, "nrmse_mean": 0.025, "tests": 20, "force_t90_after_command_step_s": 0.0117}
    publish(
        dirs["fit"],
        record("fit", fit_metrics, ["damper_1.000V.png"], WARNINGS["fit"]),
        [("damper_1.000V.png", three_panels), ("damper_summary.json", fit_summary)],
    )
    table = pd.DataFrame(comparison_rows())
    columns = ("tub_lateral_m", "tub_vertical_m", "tub_horizontal_m", "case_accel_damper1_m_s2")
    publish(
        dirs["machine"],
        record("machine", {}, ["tub_lateral.png"], WARNINGS["machine"]),
        [("metrics.csv", lambda p: table.to_csv(p, index=False)), ("tub_lateral.png", one_panel)]
        + [(f"summary_{c}.json", lambda p, s=s: p.write_text(json.dumps(s))) for c, s in summaries().items()]
        + [(f"{c[:-2] if c.endswith('_m') else c[:-5]}_panels.png", panels(c)) for c in columns],
    )
    targets = {"tub_excursion_max_m": 0.012, "force_on_min_N": 150, "case_acceleration_max_m_s2": 16.0}
    settings = {"report": {"title": "Washer", "targets": targets}}
    pipe = SimpleNamespace(name="r", path=tmp / "p.toml", design_file=WASHER, settings=settings)
    return write_report(out, pipe, dirs, out), dirs


def test_report_reading_order_and_content(report):
    path, _ = report
    html = path.read_text()
    order = ["id='top-warnings'", "id='summary'", "id='headline'", "id='datasheet'", "id='targets'"]
    order += ["id='time-histories'", "id='warnings'", "id='stage-fem'", "id='stage-fit'", "id='appendix'"]
    at = [html.index(k) for k in order]
    assert at == sorted(at), order
    assert html.index("sha256") > html.index("id='appendix'")  # hashes only in the appendix
    for stage, warnings in WARNINGS.items():  # every stage's warnings at the top, above the summary
        for w in warnings:
            assert html.index(f"<b>{stage}</b>: {escape(w)}") < html.index("id='summary'")
    section = html[html.index("<section id='warnings'>") : html.index("id='stage-fem'")]
    for stage, warnings in WARNINGS.items():  # and each again in the warnings section, in full
        assert all(f"<td class='l'>{stage}</td><td class='l'>{escape(w)}" in section for w in warnings)
    # tub <= 12 mm: off 17.4 and on 12.9 fail, pi 9.09 and pid 10.1 pass; on-state >= 150 N: 143 N fails;
    # case acceleration <= 16 m/s² over the whole run: off, on, pi pass, pid (17.5) fails
    assert "5 of 9 checks pass, 4 fail" in html
    assert "Ø20.8 bore" not in html  # the drawing is an image, its numbers are in the sheet
    assert "20.8 mm" in html and "25.1 kPa" in html and "3.54 ms" in html  # bore; τy; L/R = 12 mH / 3.39 Ω
    assert "not determined (standard error 36,600,000 % of the value); at its lower bound" in html
    assert "960 … 1,700" in html  # alpha_a's interval, rounded to three digits
    assert "poorly determined (95 % interval ±27.7 % of the value)" in html  # (1700.9 − 960.3) / 2 / 1337


def test_a_stage_warning_reaches_the_console_and_the_report_top(report, tmp_path, monkeypatch, capsys):
    import mrdesign.pipeline.run as run_module

    _, dirs = report
    out = dirs["fit"].parent

    def fake_run(pipe, out_, force=None, progress=None):  # the run's stages as they finished
        return run_module.RunResult(Path(out_), status={s: "cached" for s in dirs})

    monkeypatch.setattr(run_module, "run_pipeline", fake_run)
    (tmp_path / "p.toml").write_text('[design]\ngeometry = "washer"\n')
    assert main(["run", str(tmp_path / "p.toml"), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    for stage, warnings in WARNINGS.items():
        for w in warnings:
            assert f"mrdesign run: warning: {stage}: {w}" in err


FLAGS = [*CHROMIUM_FLAGS, "--hide-scrollbars", "--window-size=1280,900"]
# appended to a copy of the report only (the report has no script): after the load event, write layout facts into
# the DOM, which --dump-dom prints
PROBE = """<script>window.addEventListener('load', function () {
  var lines = ['viewport ' + window.innerWidth + 'x' + window.innerHeight];
  var column = document.getElementById('summary').getBoundingClientRect().width;
  lines.push('column ' + column);
  ['summary', 'headline', 'datasheet', 'time-histories', 'warnings', 'targets'].forEach(function (id) {
    var e = document.getElementById(id);
    if (e) { var r = e.getBoundingClientRect(); lines.push('box ' + id + ' ' + r.top + ' ' + r.bottom); } });
  document.querySelectorAll('img').forEach(function (im) {
    lines.push('img ' + im.alt + ' ' + im.naturalWidth + ' ' + im.naturalHeight + ' '
               + im.getBoundingClientRect().width + ' ' + (im.closest('details') ? 'folded' : 'open')); });
  var out = document.createElement('pre'); out.id = 'probe';
  out.textContent = '\\n' + lines.join('\\n') + '\\n'; document.body.appendChild(out); });</script>"""


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on the PATH (Debian: apt-get install -y chromium)")
def test_report_layout_in_headless_chromium(report, tmp_path):
    path, _ = report
    html = path.read_text()
    assert "http://" not in html and "https://" not in html and "<script" not in html  # offline, self-contained
    probe = tmp_path / "probe.html"
    probe.write_text(html.replace("</body>", PROBE + "</body>"))
    flags = FLAGS + [f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000"]
    dom = subprocess.run(
        [CHROMIUM, *flags, "--dump-dom", probe.as_uri()], capture_output=True, text=True, timeout=60
    ).stdout
    facts = dom[dom.index('<pre id="probe">') :]
    column = float(re.search(r"^column (\S+)$", facts, re.M).group(1))
    boxes = {m[0]: (float(m[1]), float(m[2])) for m in re.findall(r"^box (\S+) (\S+) (\S+)$", facts, re.M)}
    images = [
        (m[0], int(m[1]), int(m[2]), float(m[3]), m[4])
        for m in re.findall(r"^img (\S+) (\d+) (\d+) (\S+) (\w+)$", facts, re.M)
    ]
    # the first viewport (1280 x 900) holds the summary and the whole headline table
    assert boxes["summary"][0] < 900 and boxes["headline"][1] <= 900, boxes
    assert {"datasheet", "time-histories", "warnings", "targets"} <= set(boxes)
    names = {name for name, *_ in images}
    assert {"piston_drawing.png", "tub_lateral_panels.png", "case_accel_damper1_panels.png"} <= names
    assert all(w > 100 and h > 100 for _, w, h, _, _ in images)  # every PNG decoded
    wide = [(name, shown) for name, w, h, shown, state in images if w / h > 2.5 and state == "open"]
    assert {"virtual_tests.png", "damper_1.000V.png"} <= {name for name, _ in wide}
    assert all(shown >= column - 2 for _, shown in wide), (column, wide)  # three panels: the whole column
    panels_ = [(name, shown) for name, _, _, shown, state in images if name.endswith("_panels.png") and state == "open"]
    assert len(panels_) == 4 and all(shown >= column - 2 for _, shown in panels_)


def test_a_sweep_gets_the_same_kind_of_page(tmp_path):
    from mrdesign.pipeline.report_study import write_study_report

    points = pd.DataFrame(
        {
            "point": [0, 1, 2],
            "gap.height": [0.0007, 0.0009, 0.0011],
            "coil.turns": [200, 200, 200],
            "status": ["ok", "ok", "error"],
            "error": ["", "", "InputError: the coil does not fit its groove"],
            "force_on_N": [180.0, 143.0, float("nan")],
            "force_off_N": [-12.0, -9.3, float("nan")],
            "dynamic_range": [15.0, 15.5, float("nan")],
            "time_constant_s": [0.0101, 0.0098, float("nan")],
            "warnings": ["", "the rebound chamber cavitates at 2 map points", ""],
            "key": ["a", "b", "c"],
        }
    )
    points.to_parquet(tmp_path / "sweep.parquet", index=False)
    summary = {
        "name": "gap",
        "kind": "design",
        "design": str(WASHER),
        "points": 3,
        "failed": [{"point": 2, "error": "InputError: the coil does not fit its groove"}],
        "parameters": {"gap.height": [0.0007, 0.0009, 0.0011], "coil.turns": [200]},
        "largest_dynamic_range": {"point": 1, "dynamic_range": 15.5, "gap.height": 0.0009, "coil.turns": 200},
    }
    (tmp_path / "sweep.json").write_text(json.dumps(summary))
    one_panel(tmp_path / "sweep.png")
    html = write_study_report(tmp_path).read_text()
    at = [html.index(k) for k in ("id='summary'", "id='warnings'", "id='figures'", "id='points'", "id='appendix'")]
    assert at == sorted(at)
    assert "3 points of gap.height, coil.turns; 2 evaluated, 1 failed." in html
    assert "The largest dynamic range, 15.5, is at point 1 (gap.height [mm] = 0.900, coil.turns = 200)." in html
    assert "InputError: the coil does not fit its groove" in html[: html.index("id='figures'")]
    assert "the rebound chamber cavitates at 2 map points" in html[: html.index("id='figures'")]
    assert "<td>9.80</td>" in html  # L/R in ms in the best-points table


def test_an_optimisation_gets_the_same_kind_of_page(tmp_path):
    from mrdesign.pipeline.report_study import write_study_report

    shipped = ROOT / "results" / "washer-optimize"
    shutil.copyfile(shipped / "optimum.json", tmp_path / "optimum.json")
    html = write_study_report(tmp_path).read_text()
    data = json.loads((shipped / "optimum.json").read_text())
    margin = data["margins"]["outer_radius_m <= 0.013"]  # the active constraint of the shipped study
    assert f"pass, margin {100 * margin:+.1f} %" in html and abs(margin) < 0.01
    assert "active (within 1 %): outer_radius_m ≤ 0.013" in html
    assert f"gap.height [mm] = {1e3 * data['optimum']['gap.height']:.3f}" in html
    assert "This study wrote no figures." in html


def test_a_cad_piston_gets_a_data_sheet_without_a_drawing():
    from mrdesign.damper.design import DamperDesign
    from mrdesign.magnetics.drawing import can_draw
    from mrdesign.pipeline.datasheet import datasheet

    cad = DamperDesign.from_toml(ROOT / "geometry" / "bridge-cad.toml")
    assert not can_draw(cad.piston) and can_draw(PistonGeometry.from_toml(WASHER))
    sheet = {e.quantity: e for e in datasheet(cad, {})}
    assert "poles" not in sheet and "coil resistance R" in sheet  # no section parameters, but its coil and bore
    assert sheet["bore (cylinder inner diameter)"].value == pytest.approx(2e3 * cad.piston.housing_inner_radius)


def test_a_target_is_judged_on_the_number_the_headline_and_the_gate_show(report):
    path, _ = report
    html = path.read_text()

    def cells(table_html, words):
        row = re.search(r"<tr><td class='l'>" + re.escape(words) + r"[^<]*</td>(.*?)</tr>", table_html)
        assert row, words
        return re.findall(r"<td[^>]*>(.*?)</td>", row.group(1))

    head = html[html.index("id='headline'") : html.index("</table>", html.index("id='headline'"))]
    targets = html[html.index("id='targets'") :]
    targets = targets[: targets.index("</section>")]
    words = "case acceleration along a damper over the whole run, peak"
    shown = [re.sub(r" \(.*\)$", "", c) for c in cells(head, words)]  # the value without its change
    judged = cells(targets, words)  # window, target, then one cell per law: value, unit, pass/fail
    assert judged[0] == "whole run, 0–90 s" and judged[1] == "≤ 16.0 m/s²"
    assert [re.sub(r" m/s².*", "", c) for c in judged[2:]] == shown == ["0.800", "15.1", "15.3", "17.5"]
    assert "FAIL" in judged[-1] and all("pass" in c for c in judged[2:-1])
    assert "pid: the case accelerates at 17.5 m/s^2" in html  # the gate's warning: the same number
    tub = cells(targets, "tub excursion relative to the case through resonance, peak")
    assert tub[0] == "resonance passage, 3–24.9 s"
    assert [
        re.sub(r" \(.*\)$", "", c) for c in cells(head, "tub excursion relative to the case through resonance, peak")
    ] == [re.sub(r" mm.*", "", c) for c in tub[2:]]


def test_a_chain_study_gets_the_same_kind_of_page(tmp_path):
    from mrdesign.pipeline.report_study import write_study_report

    shipped = ROOT / "results" / "washer-chain-optimize"
    for name in ("optimum.json", "evaluations.parquet", "comparison.csv", "chain-optimize.png"):
        shutil.copyfile(shipped / name, tmp_path / name)
    data = json.loads((shipped / "optimum.json").read_text())
    data["design"] = str(WASHER)  # the base design, wherever the test runs
    (tmp_path / "optimum.json").write_text(json.dumps(data))
    html = unescape(write_study_report(tmp_path).read_text())
    order = ["id='summary'", "id='optimum'", "id='comparison'", "id='convergence'", "id='datasheet'"]
    order += ["id='warnings'", "id='figures'", "id='points'", "id='appendix'"]
    at = [html.index(k) for k in order]
    assert at == sorted(at), order
    assert (
        f"is J = {data['J_optimum']:.3g} on the search's spin profile (42.9 s), against 2.25 for the baseline" in html
    )
    assert f"gap.height [mm] = {1e3 * data['optimum']['gap.height']:.3f}" in html  # 0.845 mm
    # the results README: 64 points, 32 through the whole chain, 25 stopped at a constraint, 7 failed
    assert "64 points in 4 generations: 32 through the whole chain (FEM, maps, fit, machine), 25 stopped" in html
    assert "7 failed" in html and html.count("<td class='l'>failed</td>") == 7
    margin = data["margins"]["outer_radius_m <= 0.013"]  # +0.42 %: the nearly active envelope
    assert f"pass</span>, margin {100 * margin:+.1f} % (active)" in html
    assert "active (within 1 %): outer radius ≤ 13.0 mm" in html
    # the convergence read from the points ends at the optimum optimum.json names
    rows = re.findall(r"<tr><td>(\d)</td><td>16</td><td>\d+</td><td>[^<]*</td><td>([^<]*)</td></tr>", html)
    assert [g for g, _ in rows] == ["1", "2", "3", "4"] and rows[-1][1] == f"{data['J_optimum']:.3g}"
    # kp and ki in the lowest tenth of their log ranges (the README: ki near its lower bound)
    assert "In the outer 10 % of its range: gains.kp (lower bound), gains.ki (lower bound)" in html
    sheet = html[html.index("id='datasheet'") : html.index("id='warnings'")]
    assert "optimum_drawing.png" in sheet and "4.05 Ω" in sheet and "3.39 Ω" in sheet  # the re-check; the baseline
    bore = 2e3 * (0.0095 + data["optimum"]["gap.height"])  # bore = 2 (pole radius + gap): 20.7 mm
    assert f"{bore:.3g} mm" in sheet and "1 × 239" in sheet and "2 × 4.21 / 4.21 mm" in sheet
    assert "On the full spin profile" in html and "−59 %" in html  # J 2.25 -> 0.927 with the full-profile scales


def test_mrdesign_optimize_writes_a_chain_study_its_page(tmp_path, monkeypatch):
    import mrdesign.pipeline.chain as chain

    shipped = ROOT / "results" / "washer-chain-optimize"
    data = json.loads((shipped / "optimum.json").read_text())
    data["design"] = str(WASHER)

    def fake_search(study, out, **kwargs):  # the shipped study's result, without its 26 minutes
        return SimpleNamespace(
            values=data["optimum"], objective=data["J_optimum"], margins=data["margins"], evaluations=[0] * 64,
            seconds=1.0, generations=4, cpu_seconds=1.0,
        )  # fmt: skip

    def fake_write(result, study, out):
        for name in ("evaluations.parquet", "comparison.csv", "chain-optimize.png"):
            shutil.copyfile(shipped / name, out / name)
        (out / "optimum.json").write_text(json.dumps(data))
        return [out / "optimum.json"]

    monkeypatch.setattr(chain, "chain_optimise", fake_search)
    monkeypatch.setattr(chain, "write_chain_optimum", fake_write)
    out = tmp_path / "out"
    study = ROOT / "pipelines" / "washer-chain-optimize.toml"
    assert main(["optimize", str(study), "--out", str(out), "--quiet"]) == 0
    html = unescape((out / "report.html").read_text())
    assert "mrdesign chain optimisation: washer-chain-optimize" in html and "id='convergence'" in html
