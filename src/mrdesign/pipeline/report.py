"""``report.html`` of a pipeline run: an engineering report on one self-contained page (figures inlined as PNG
data URIs, no scripts and no network).

Reading order, as a damper engineer reads it: the warnings in one line each and the summary — what the damper
does for the machine, in sentences and one headline table with a column per control law; the design's data sheet
(a dimensioned drawing of the piston, the key numbers, the pipeline's design targets checked); the time histories
per law (the case study's figures); every warning with its cause and what to change; each stage's figures full
width with sentence captions, its numbers in engineering units, the fit with units, intervals and
identifiability in words; and the provenance (keys, hashes, paths, settings, versions) in an appendix at the end.

The stage folders are read by the file names the stages write (``machine/metrics.csv`` or the record's
``metrics`` table, ``machine/*_panels.png``, ``fit/damper_summary.json``); a file that is not there leaves its
part out with a note, never the report unwritten.
"""

from __future__ import annotations

import csv
import json
import math
import re
from datetime import datetime, timezone
from pathlib import Path

from ..io import write_text
from .datasheet import TARGETS, WINDOW_WORDS, check_targets, damper_values, datasheet, machine_values
from .report_html import e, page_start, engineering, figure, figure_data, table
from .report_summary import cases_of, headline, law_name, metric_label, number, summary_sentences

TITLES = {
    "fem": "Magnetostatics (FEM)",
    "map": "Damper maps and virtual tests",
    "fit": "Bouc–Wen fit",
    "machine": "Washing machine and control",
}


def write_report(out, pipe, stage_dirs: dict, folder) -> Path:
    """Write ``report.html`` into ``folder`` from the finished stage folders of a run.

    Parameters
    ----------
    out : path
        The run's output folder (for relative names only).
    pipe : mrdesign.pipeline.run.Pipeline
    stage_dirs : dict
        Stage -> its published folder (with ``stage.json``).
    folder : path
        Where to write ``report.html``.
    """
    from .run import read_record, versions

    records = {s: read_record(d) for s, d in stage_dirs.items() if s != "report"}
    dirs = {s: Path(d) for s, d in stage_dirs.items()}
    settings = getattr(pipe, "settings", {}) or {}
    report_settings = settings.get("report", {}) or {}
    title = report_settings.get("title") or f"mrdesign run: {pipe.name}"
    design, design_problem = _design(pipe.design_file)
    rows = _machine_rows(records.get("machine"), dirs.get("machine"))
    summaries = _machine_summaries(records.get("machine"), dirs.get("machine"))
    warnings = stage_warnings(records)
    now = datetime.now(timezone.utc).isoformat(timespec="seconds")
    parts = [
        *page_start(title),
        f"<p class='sub'>Design <code>{e(Path(str(pipe.design_file)).name)}</code>, pipeline "
        f"<code>{e(Path(str(pipe.path)).name)}</code>, report written {now}; paths, hashes and versions in the "
        "<a href='#appendix'>appendix</a>.</p>",
        _top_warnings(warnings),
        _summary(records, design, rows, summaries, report_settings.get("targets") or {}),
        _datasheet_section(
            records, design, design_problem, rows, summaries, report_settings.get("targets") or {}, folder
        ),
        _time_histories(records.get("machine"), dirs.get("machine")),
        _warnings_section(warnings),
    ]
    for stage in ("fem", "map", "fit", "machine"):
        if stage in records:
            parts.append(_stage_section(stage, records[stage], dirs[stage], rows))
    parts.append(_appendix(pipe, records, versions()))
    parts.append("</body></html>\n")
    return write_text(Path(folder) / "report.html", "\n".join(p for p in parts if p))


# --- reading the stages ------------------------------------------------------------------------------------------


def _design(design_file):
    """(the design, None) or (None, why it could not be read)."""
    from ..damper.design import DamperDesign
    from ..errors import InputError

    try:
        return DamperDesign.from_toml(design_file), None
    except (InputError, OSError, ValueError) as exc:
        return None, str(exc)


def _machine_rows(record, folder) -> list:
    """The comparison's long table (case, window, metric, value): ``metrics.csv`` if the machine stage wrote it,
    else the record's ``metrics`` table; [] without a machine stage."""
    if record is None or folder is None:
        return []
    path = Path(folder) / "metrics.csv"
    if path.is_file():
        with path.open(newline="") as f:
            rows = [r for r in csv.DictReader(f) if {"case", "window", "metric", "value"} <= set(r)]
        if rows:
            return [r for r in rows if _finite(r["value"])]
    table = (record.get("tables") or {}).get("metrics") or []
    return [r for r in table if isinstance(r, dict) and {"case", "window", "metric", "value"} <= set(r)]


def _machine_summaries(record, folder) -> dict:
    """{case: its machine summary} (``summary_<case>.json``, `mrdesign.machine.summary.summarise`), the whole run's
    numbers the quality gates judge; {} without a machine stage or its files."""
    if record is None or folder is None:
        return {}
    found = {}
    for path in sorted(Path(folder).glob("summary_*.json")):
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(data, dict):
            found[path.stem[len("summary_") :]] = data
    return found


def _window_text(window: str, summaries: dict) -> str:
    """A machine target's window in words, with its times from the machine summaries: "resonance passage,
    3.0–24.9 s"."""
    words = WINDOW_WORDS.get(window, window)
    first: dict = next(iter(summaries.values()), {}) if summaries else {}
    if window == "run" and isinstance(first.get("duration_s"), (int, float)):
        return f"{words}, 0–{first['duration_s']:.3g} s"
    span = (first.get("windows") or {}).get(window) or {}
    start, end = span.get("t_start_s"), span.get("t_end_s")
    if isinstance(start, (int, float)):
        end = end if isinstance(end, (int, float)) else first.get("duration_s")
        return f"{words}, {start:.3g}–{end:.3g} s" if isinstance(end, (int, float)) else f"{words}, from {start:.3g} s"
    return words


def _finite(text) -> bool:
    try:
        return math.isfinite(float(text))
    except (TypeError, ValueError):
        return False


def stage_warnings(records: dict) -> list[tuple[str, str]]:
    """(stage, warning) of every stage, the quality gates' among them; a stage without a finished result is one."""
    found = [(s, str(w)) for s, r in records.items() if r for w in r.get("warnings", [])]
    found += [(s, "this stage has no finished result") for s, r in records.items() if r is None]
    return found


# --- the first screen --------------------------------------------------------------------------------------------


def _top_warnings(warnings) -> str:
    if not warnings:
        return "<p class='ok' id='top-warnings-none'>No stage raised a warning.</p>"
    items = "".join(f"<li title='{e(w)}'><b>{e(s)}</b>: {e(w)}</li>" for s, w in warnings)
    n = len(warnings)
    return (
        f"<div id='top-warnings'><b>{n} warning{'s' if n > 1 else ''}</b> (cause and what to change: "
        f"<a href='#warnings'>Warnings</a>)<ul>{items}</ul></div>"
    )


def _summary(records, design, rows, summaries, targets) -> str:
    parts = ["<section id='summary'><h2>Summary</h2>"]
    damper = _damper_sentence(records, design)
    if damper:
        parts.append(f"<p>{e(damper)}</p>")
    if targets:
        parts.append(f"<p id='targets-verdict'>{_targets_verdict(targets, design, records, rows, summaries)}</p>")
    sentences = summary_sentences(rows, summaries)
    if sentences:
        parts.append("<ul class='findings'>" + "".join(f"<li>{e(s)}</li>" for s in sentences) + "</ul>")
        parts.append(_headline_table(rows, summaries))
    elif "machine" in records:
        parts.append("<p class='warn'>The machine stage has no comparison table: no case study to summarise.</p>")
    else:
        parts.append("<p>This pipeline has no machine stage: the damper's numbers are in the data sheet below.</p>")
    parts.append("</section>")
    return "\n".join(parts)


def _damper_sentence(records, design) -> str:
    m = (records.get("map") or {}).get("metrics") or {}
    f = (records.get("fit") or {}).get("metrics") or {}
    fem = (records.get("fem") or {}).get("metrics") or {}
    bits = []
    if design is not None:
        p = design.piston
        what = f"The damper ({2e3 * p.housing_inner_radius:.3g} mm bore"
        if hasattr(p, "gap"):
            what += f", {1e3 * p.gap:.3g} mm gap"
        if hasattr(p, "coil_turns"):
            what += f", {sum(p.coil_turns)} turns"
        bits.append(what + f", {1e3 * design.hydraulics.stroke_m:.3g} mm stroke)")
    else:
        bits.append("The damper")
    if all(k in m for k in ("force_on_extension_N", "force_on_compression_N", "force_off_extension_N")):
        bits.append(
            f"gives {m['force_on_extension_N']:+.0f} / {m['force_on_compression_N']:+.0f} N at "
            f"{m['reference_velocity_m_s']:g} m/s and {m['current_on_A']:g} A against "
            f"{m['force_off_extension_N']:+.0f} / {m.get('force_off_compression_N', float('nan')):+.0f} N off"
            + (f" (dynamic range {m['dynamic_range_at_reference']:.3g})" if "dynamic_range_at_reference" in m else "")
        )
    t90 = f.get("force_t90_after_command_step_s")
    if isinstance(t90, (int, float)):
        bits.append(f"reaches 90 % of a force step {1e3 * t90:.3g} ms after the command")
    if "coil_resistance_ohm" in fem:
        bits.append(f"with a {fem['coil_resistance_ohm']:.3g} Ω coil")
    if len(bits) == 1:
        return ""
    return bits[0] + " " + ", ".join(bits[1:]) + "."


def _headline_table(rows, summaries) -> str:
    cases = cases_of(rows)
    ref = cases[0]
    header = "".join(f"<th>{e(law_name(c))}</th>" for c in cases)
    body = "".join(
        f"<tr><td class='l'>{e(h.quantity)} [{e(h.unit)}]</td>"
        + "".join(f"<td>{e(h.cell(c, ref))}</td>" for c in cases)
        + "</tr>"
        for h in headline(rows, summaries)
    )
    return (
        f"<table id='headline' class='wide'><tr><th class='l'>per control law (change against "
        f"{e(law_name(ref))})</th>{header}</tr>{body}</table>"
    )


# --- data sheet and targets --------------------------------------------------------------------------------------


def _datasheet_section(records, design, problem, rows, summaries, targets, folder) -> str:
    parts = ["<section id='datasheet'><h2>Data sheet</h2>"]
    if design is None:
        parts.append(
            f"<p class='warn'>The design file could not be read ({e(problem)}): numbers from the stages only.</p>"
        )
    parts.append("<div class='sheet'>")
    if design is not None:
        parts.append(_drawing(design.piston, folder))
    sheet = datasheet(design, records)
    if sheet:
        parts.append(
            table(
                ["quantity", "value", "note"], [[e.quantity, e.text(), e.note] for e in sheet], left=1, last_left=True
            )
        )
    parts.append("</div>")
    parts.append(_targets(targets, design, records, rows, summaries))
    parts.append("</section>")
    return "\n".join(parts)


def _drawing(piston, folder) -> str:
    from ..magnetics.drawing import can_draw, draw_piston

    if not can_draw(piston):
        return (
            "<p>CAD piston: it has no parameters to dimension; its regions and field are in the FEM figures "
            "(<a href='#stage-fem'>Magnetostatics</a>).</p>"
        )
    path = Path(folder) / "piston_drawing.png"
    draw_piston(piston, path)
    data = path.read_bytes()
    path.unlink()  # the report holds it; the folder keeps only report.html
    return figure_data(
        data,
        "piston_drawing.png",
        f"Section of the {piston.name} piston in its cylinder through the axis, dimensions in mm: steel grey, "
        "coil hatched copper, MR fluid amber, non-magnetic flanges light grey.",
    )


def _targets_verdict(targets, design, records, rows, summaries) -> str:
    """One sentence: how many target checks pass, and which fail (HTML)."""
    checked = check_targets(targets, damper_values(design, records), machine_values(rows, summaries))
    results = [(c, who, ok) for c in checked for who, (_, ok) in c["results"].items()]
    failed = [(c, who) for c, who, ok in results if ok is False]
    passed = sum(1 for _, _, ok in results if ok)
    text = f"Design targets: {passed} of {len(results)} checks pass"
    if failed:
        names: dict = {}
        for c, who in failed:
            names.setdefault(c["quantity"].split(" (")[0], []).append("" if who == "damper" else law_name(who))
        shown = "; ".join(
            f"{q}" + (f" ({', '.join(w for w in who if w)})" if any(who) else "") for q, who in names.items()
        )
        text += f"; failing: {shown}"
    return e(text + ".") + " <a href='#targets'>Targets</a>"


def _targets(targets, design, records, rows, summaries) -> str:
    if not targets:
        keys = ", ".join(TARGETS)
        return (
            "<h3 id='targets'>Design targets</h3><p>The pipeline file sets none. A <code>[report.targets]</code> "
            f"table checks them here, pass or fail (keys: {e(keys)}).</p>"
        )
    checked = check_targets(targets, damper_values(design, records), machine_values(rows, summaries))
    damper = [c for c in checked if not TARGETS[c["key"]].machine]
    machine = [c for c in checked if TARGETS[c["key"]].machine]
    failed = sum(1 for c in checked for _, ok in c["results"].values() if ok is False)
    missing = sum(1 for c in checked for _, ok in c["results"].values() if ok is None)
    total = sum(len(c["results"]) for c in checked)
    parts = [
        "<h3 id='targets'>Design targets</h3>",
        f"<p>{total - failed - missing} of {total} checks pass"
        + (f", {failed} fail" if failed else "")
        + (f", {missing} not computed by this run" if missing else "")
        + " (the pipeline file's <code>[report.targets]</code>).</p>",
    ]

    def verdict(result, unit):
        value, ok = result  # (value, passed), passed None: not computed
        if ok is None:
            return "not computed"
        mark = "<span class='pass'>pass</span>" if ok else "<span class='fail'>FAIL</span>"
        return f"{e(number(value))} {e(unit)} {mark}"

    def bound(c):
        return f"{'≤' if c['upper'] else '≥'} {number(c['bound'])} {c['unit']}".rstrip()

    if damper:
        body = "".join(
            f"<tr><td class='l'>{e(c['quantity'])}</td><td>{e(bound(c))}</td>"
            f"<td>{verdict(c['results']['damper'], c['unit'])}</td></tr>"
            for c in damper
        )
        parts.append(
            f"<table class='wide targets'><tr><th class='l'>damper</th><th>target</th><th>this design</th></tr>{body}</table>"
        )
    if machine:
        cases = list(dict.fromkeys(case for c in machine for case in c["results"]))
        head = "".join(f"<th>{e(law_name(c))}</th>" for c in cases)
        body = "".join(
            f"<tr><td class='l'>{e(c['quantity'])}</td><td class='l'>{e(_window_text(c['window'], summaries))}</td>"
            f"<td>{e(bound(c))}</td>"
            + "".join(f"<td>{verdict(c['results'].get(case, (None, None)), c['unit'])}</td>" for case in cases)
            + "</tr>"
            for c in machine
        )
        parts.append(
            "<p>Each machine target is judged on the number shown beside it, the same quantity as the headline "
            "table's row of the same words; the case acceleration and the walking over the whole run, as the quality "
            "gates (the warnings) judge them.</p>"
            f"<table class='wide targets'><tr><th class='l'>in the machine</th><th class='l'>window</th><th>target</th>"
            f"{head}</tr>{body}</table>"
        )
    return "\n".join(parts)


# --- time histories ----------------------------------------------------------------------------------------------

_PANELS = [  # the case study's figures: the tub's displacements and the case's acceleration along each damper
    ("tub_lateral_panels.png", "Lateral displacement of the tub [mm]"),
    ("tub_vertical_panels.png", "Vertical displacement of the tub [mm]"),
    ("tub_horizontal_panels.png", "Horizontal (front–back) displacement of the tub [mm]"),
]


def _time_histories(record, folder) -> str:
    if record is None or folder is None:
        return ""
    folder = Path(folder)
    panels = sorted(p.name for p in folder.glob("*_panels.png"))
    if not panels:
        return "<section id='time-histories'><h2>Time histories per law</h2><p class='warn'>The machine stage wrote no panels.</p></section>"
    main = [(n, c) for n, c in _PANELS if n in panels]
    main += [
        (n, f"Acceleration of the case along damper {n[len('case_accel_damper') : -len('_panels.png')]} [m/s²]")
        for n in panels
        if n.startswith("case_accel_damper")
    ]
    shown = {n for n, _ in main}
    parts = [
        "<section id='time-histories'><h2>Time histories per law</h2>",
        "<p>Over the whole spin profile, one panel per control law on shared axes: the tub's displacement in the "
        "three directions and the case's acceleration along each damper (the case study's figures).</p>",
    ]
    for name, what in main:
        frame = " In the floor's frame: a case that walks carries the tub with it." if name.startswith("tub") else ""
        parts.append(figure(folder / name, f"{what} against time [s], one panel per law on shared axes.{frame}"))
    rest = [n for n in panels if n not in shown]
    overlays = sorted(p.name for p in folder.glob("*.png") if not p.name.endswith("_panels.png"))
    if rest or overlays:
        parts.append(
            "<details><summary>more time histories: the case's displacements, the tub relative to the case, "
            "running-peak envelopes of all laws on one axis</summary>"
        )
        for name in rest:
            words, _ = metric_label(name[: -len("_panels.png")] + "_mm")
            parts.append(figure(folder / name, f"{words.capitalize()} [mm] against time [s], one panel per law."))
        for name in overlays:
            words, _ = metric_label(name[: -len(".png")] + ("_m_s2" if "accel" in name else "_mm"))
            parts.append(
                figure(folder / name, f"Running peak of |{words}| over 1 s, all laws on one axis; drum speed dotted.")
            )
        parts.append("</details>")
    parts.append("</section>")
    return "\n".join(parts)


# --- warnings ----------------------------------------------------------------------------------------------------

_HINTS = [  # what to change, for warnings whose text does not say it (those of mrdesign.quality do)
    (
        "saturated",
        "the steel carries more flux than it can, so more current adds little yield stress: widen the core neck "
        "(smaller [piston] coil_depth) or the housing wall, or accept the saturation knowingly",
    ),
    (
        "no finished result",
        "the stage failed or was interrupted: run the pipeline again; mrdesign run prints the stage's error",
    ),
]


def _warnings_section(warnings) -> str:
    if not warnings:
        return "<section id='warnings'><h2>Warnings</h2><p class='ok'>No stage raised a warning.</p></section>"
    rows = []
    for stage, text in warnings:
        hint = next((h for key, h in _HINTS if key in text), "")
        rows.append(
            f"<tr><td class='l'>{e(stage)}</td><td class='l'>{e(text)}"
            + (f"<br><i>What to change:</i> {e(hint)}" if hint else "")
            + "</td></tr>"
        )
    return (
        "<section id='warnings'><h2>Warnings</h2><p>Every warning of every stage, with its cause and what to change "
        "(the thresholds: <code>mrdesign/quality.py</code>).</p>"
        f"<table class='wide'><tr><th class='l'>stage</th><th class='l'>warning</th></tr>{''.join(rows)}</table>"
        "</section>"
    )


# --- the stages --------------------------------------------------------------------------------------------------


def _stage_section(stage, record, folder: Path, rows) -> str:
    head = f"<section id='stage-{stage}' class='stage'><h2>{e(TITLES.get(stage, stage))}</h2>"
    if record is None:
        return head + "<p class='warn'>This stage has no finished result.</p></section>"
    parts = [head]
    metrics = record.get("metrics", {})
    if stage == "fit":
        parts.append(_fit_parameters(folder, record))
    elif stage == "machine":
        parts.append(_comparison(rows))
    if metrics and stage != "machine":
        shown = [engineering(k, v) for k, v in metrics.items()]
        parts.append(
            "<details><summary>all numbers of this stage</summary>"
            + table(["quantity", "value"], shown, left=1)
            + "</details>"
        )
    figures = [n for n in record.get("figures", []) if stage != "machine"]
    for name in figures:
        parts.append(figure(folder / name, _caption(stage, name, record), name))
    if stage != "machine":
        for title, found in record.get("tables", {}).items():
            if found and title != "fitted parameters":
                cols = list(found[0])
                labels = [engineering(c, 0.0)[0] for c in cols]
                shown = [[engineering(c, r.get(c))[1] for c in cols] for r in found]
                parts.append(
                    f"<details><summary>{e(title)}</summary>"
                    + table(labels, shown, left=1 if isinstance(found[0][cols[0]], str) else 0)
                    + "</details>"
                )
    parts.append(
        f"<p class='sub'>Computed {e(record.get('finished_utc', ''))} in {record.get('seconds', float('nan')):.1f} s.</p>"
    )
    return "\n".join(parts) + "</section>"


def _caption(stage, name, record) -> str:
    s = record.get("settings", {})
    if name.endswith("fem_field.png"):
        return (
            f"Flux lines and the magnitude of the flux density |B| [T] in the piston's r–z half plane at "
            f"{_g(s.get('field_current_A'))} A (r and z in mm)."
        )
    if name == "b_vs_current.png":
        return "Mean radial flux density in the gap over each pole [T] and the fluid's yield stress [kPa] against coil current [A]."
    if name.endswith("gap_profile.png"):
        return f"Flux density along the gap at mid-gap radius [T] against z [mm] at {_g(s.get('field_current_A'))} A; pole faces shaded."
    if name == "force_velocity.png":
        return "Steady force [N] against piston velocity [m/s] at each coil current (extension positive)."
    if name == "virtual_tests.png":
        return (
            "Virtual sinusoidal tests: force [N] against time [s], displacement [mm] and velocity [cm/s] at the test "
            "currents."
        )
    level = re.fullmatch(r".*_(\d+(?:\.\d+)?)V\.png", name)
    if stage == "fit" and level:
        return (
            f"The fitted Bouc–Wen model (lines) against the virtual tests (dots) at a command of {level.group(1)} V: "
            "force [N] against time [s], displacement [mm] and velocity [m/s]."
        )
    return name


def _g(value) -> str:
    return f"{value:g}" if isinstance(value, (int, float)) else "?"


def _fit_parameters(folder: Path, record) -> str:
    """The fitted parameters with units, 95 % intervals and what the tests determine, in words."""
    from ..damper.boucwen import FIELDS

    path = folder / "damper_summary.json"
    m = record.get("metrics", {})
    parts = []
    if "nrmse_max" in m:
        mean = f"{100 * m['nrmse_mean']:.2g} % on average and " if "nrmse_mean" in m else ""
        parts.append(
            f"<p>{m.get('tests', '?')} virtual tests fitted; the model misfits them by {mean}"
            f"{100 * m['nrmse_max']:.2g} % at worst (RMS error over the peak-to-peak force).</p>"
        )
    try:
        s = json.loads(path.read_text())
    except (OSError, ValueError):
        return "\n".join(parts) + "<p class='warn'>No fit summary (damper_summary.json) to show the parameters.</p>"
    params = s.get("parameters", {})
    ident = s.get("identifiability", {})
    rse = ident.get("relative_std_error", {})
    intervals = (s.get("intervals") or {}).get("values", {})
    fixed = ident.get("fixed", {})
    poor = {
        d.get("parameter"): d.get("reason", "") for d in ident.get("poorly_identifiable", []) if isinstance(d, dict)
    }
    rows = []
    for name, value in params.items():
        if name in ("v_min", "v_max") or not isinstance(value, (int, float)):
            continue
        unit = FIELDS.get(name, ("", ""))[0]
        box = intervals.get(name)
        interval = f"{number(box['low'])} … {number(box['high'])}" if isinstance(box, dict) else ""
        words = _determined(name, rse.get(name), fixed, poor, params, box)
        eta, t90 = m.get("eta_from_step_response_per_s"), m.get("force_t90_after_command_step_s")
        if name in ("eta", "eta_fall") and isinstance(eta, (int, float)) and math.isclose(eta, value, rel_tol=1e-6):
            words = "fixed, not fitted: from the design's transient step response" + (
                f" (force 90 % in {1e3 * t90:.3g} ms)" if isinstance(t90, (int, float)) else ""
            )
        rows.append([name, number(value), unit, interval, words])
    f0 = s.get("preload_f0_N")
    if isinstance(f0, (int, float)):
        box = intervals.get("f0")
        rows.append(
            [
                "f0 = k1·x0",
                number(f0),
                "N",
                f"{number(box['low'])} … {number(box['high'])}" if isinstance(box, dict) else "",
                "determined: the accumulator preload (what the tests see of the accumulator)",
            ]
        )
    for name in ("alpha*z_max(v_min)", "alpha*z_max(v_max)"):
        box = intervals.get(name)
        if isinstance(box, dict):
            rows.append(
                [
                    name,
                    number(box["value"]),
                    "N",
                    f"{number(box['low'])} … {number(box['high'])}",
                    f"the hysteretic force {'off' if 'v_min' in name else 'at full command'}: judge α by it",
                ]
            )
    parts.append(
        "<h3>Fitted parameters</h3><p>Modified Bouc–Wen model of Spencer et al. (J. Eng. Mech. 123(3), 1997, "
        "230–238); 95 % intervals by "
        + e((s.get("intervals") or {}).get("method") or "no interval method (too few tests)")
        + ".</p>"
    )
    parts.append(
        table(
            ["parameter", "value", "unit", "95 % interval", "what the tests determine"],
            rows,
            left=1,
            cls="wide params",
            last_left=True,
        )
    )
    return "\n".join(parts)


def _determined(name, rse, fixed, poor, params, box=None) -> str:
    """A parameter's identifiability in words: by its 95 % interval where there is one (jackknife and block
    bootstrap: the real scatter), else by its standard error; with the fit's reason when it names one."""
    if name in fixed:
        note = fixed[name].get("note", "") if isinstance(fixed[name], dict) else str(fixed[name])
        note = re.sub(r"^fixed:?\s*", "", note).strip()
        if note.startswith("(") and note.endswith(")"):
            note = note[1:-1]
        return "fixed, not fitted" + (f": {note}" if note else "")
    if name == "x0":
        return "not a result: x0 = f0/k1, meaningless while k1 is not determined" if "k1" in poor else "f0/k1"
    reason = poor.get(name, "")
    why = re.search(r"largest \|correlation\| [^)]*", reason)
    extra = f"; {why.group(0)}" if why else (f"; {reason}" if reason and "standard error" not in reason else "")
    value = params.get(name)
    if isinstance(box, dict) and isinstance(value, (int, float)) and value != 0:
        spread = 0.5 * (box["high"] - box["low"]) / abs(value)
        size = f"95 % interval ±{number(100 * spread)} % of the value"
        if spread > 1:
            return f"not determined ({size})" + extra
        if spread > 0.1 or name in poor:
            return f"poorly determined ({size})" + extra
        return f"determined ({size})" + extra
    if rse == "inf" or (isinstance(rse, (int, float)) and not math.isfinite(rse)):
        return "not determined by these tests" + extra
    if isinstance(rse, (int, float)):
        size = f"standard error {number(100 * rse)} % of the value"
        if rse > 1:
            return f"not determined ({size})" + extra
        if name in poor or rse > 0.1:
            return f"poorly determined ({size})" + extra
        return f"determined ({size})" + extra
    return f"poorly determined: {reason}" if reason else ""


def _comparison(rows) -> str:
    """The full comparison per window: metrics down, one column per law (value and change)."""
    if not rows:
        return "<p class='warn'>No comparison table (metrics.csv) in the machine stage.</p>"
    cases = cases_of(rows)
    ref = cases[0]
    values: dict = {}
    for r in rows:
        values.setdefault(str(r["window"]), {}).setdefault(str(r["metric"]), {})[str(r["case"])] = float(r["value"])
    parts = [
        f"<p>Every metric of the comparison, per window of the spin profile; changes against {e(law_name(ref))} "
        "(also in <code>machine/metrics.md</code>).</p>"
    ]
    from .report_summary import Headline

    for window, metrics in values.items():
        head = "".join(f"<th>{e(law_name(c))}</th>" for c in cases)
        body = []
        for metric, per_case in metrics.items():
            words, unit = metric_label(metric)
            h = Headline(words, unit, per_case)
            body.append(
                f"<tr><td class='l'>{e(words)}"
                + (f" [{e(unit)}]" if unit else "")
                + "</td>"
                + "".join(f"<td>{e(h.cell(c, ref))}</td>" for c in cases)
                + "</tr>"
            )
        parts.append(
            f"<details><summary>{e(window.replace('_', ' '))}: {len(metrics)} metrics</summary>"
            f"<table class='wide'><tr><th class='l'>metric</th>{head}</tr>{''.join(body)}</table></details>"
        )
    return "\n".join(parts)


# --- appendix: provenance ----------------------------------------------------------------------------------------


def _appendix(pipe, records, versions) -> str:
    parts = [
        "<section id='appendix'><h2>Appendix: provenance</h2>",
        f"<p>Pipeline <code>{e(pipe.path)}</code>, design <code>{e(pipe.design_file)}</code>. Each stage's key is "
        "the SHA-256 of the components below (settings, file contents, version, the previous stage's key); a stage "
        "runs again only when its key changes.</p>",
        "<section id='inputs'>",
        table(
            ["stage", "key", "computed", "seconds", "warnings"],
            [
                [
                    s,
                    (r or {}).get("key", "")[:12],
                    (r or {}).get("finished_utc", "-"),
                    f"{(r or {}).get('seconds', float('nan')):.2f}",
                    len((r or {}).get("warnings", [])),
                ]
                for s, r in records.items()
            ],
            left=3,
        ),
    ]
    for s, r in records.items():
        if r:
            files = r.get("files", {})
            parts.append(
                f"<h3>{e(s)}: inputs and their hashes</h3>"
                + table(
                    ["component", "sha256", "file"],
                    [[k, v, files.get(k, "")] for k, v in r.get("components", {}).items()],
                    left=3,
                )
                + "<details><summary>settings</summary><pre>"
                + e(json.dumps(r.get("settings", {}), indent=1))
                + "</pre></details>"
            )
    parts.append("</section><section id='versions'><h3>Versions</h3>")
    parts.append(table(["package", "version"], [[k, v] for k, v in versions.items()], left=2))
    parts.append("</section></section>")
    return "\n".join(parts)
