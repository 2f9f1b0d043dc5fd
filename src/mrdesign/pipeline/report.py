"""``report.html`` of a pipeline run: one self-contained page (figures inlined as PNG data URIs, no scripts
and no network) with the inputs and their hashes, every stage's figures, metrics, tables, warnings and
timings, and the versions the results were made with."""

from __future__ import annotations

import base64
import html
import json
from datetime import datetime, timezone
from pathlib import Path

from ..io import write_text

TITLES = {
    "fem": "Magnetostatics (FEM)",
    "map": "Damper maps and virtual tests",
    "fit": "Bouc–Wen fit",
    "machine": "Washing machine and control",
}

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:2em auto;max-width:1100px;
color:#222;line-height:1.4;padding:0 1em}
h1{border-bottom:2px solid #345;padding-bottom:.2em}h2{margin-top:2em;border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:.6em 0;font-size:.85em}td,th{border:1px solid #ccc;padding:2px 6px;
text-align:right}th{background:#eef}td.l,th.l{text-align:left}
figure{display:inline-block;margin:.5em;vertical-align:top}figure img{max-width:520px;border:1px solid #ddd}
figcaption{font-size:.8em;color:#555}.warn{background:#fff4d6;border-left:4px solid #e0a000;padding:.3em .6em}
.ok{color:#2a7a2a}code{font-size:.85em;background:#f4f4f4;padding:0 .2em}
"""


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
    title = pipe.settings["report"]["title"] or f"mrdesign run: {pipe.name}"
    now = datetime.now(timezone.utc).isoformat(timespec="seconds")
    parts = [
        f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{_e(title)}</title>"
        f"<style>{_CSS}</style></head><body>",
        f"<h1>{_e(title)}</h1>",
        f"<p>Pipeline <code>{_e(pipe.path)}</code>, design <code>{_e(pipe.design_file)}</code>; "
        f"report written {now}.</p>",
    ]
    # every stage's warnings (the quality gates' among them) first, where the reader looks
    warnings = [(s, w) for s, r in records.items() if r for w in r.get("warnings", [])]
    warnings += [(s, "this stage has no finished result") for s, r in records.items() if r is None]
    if warnings:
        parts.append(
            f"<div class='warn' id='warnings'><b>{len(warnings)} warning{'s' if len(warnings) > 1 else ''}</b><ul>"
            + "".join(f"<li>{_e(s)}: {_e(w)}</li>" for s, w in warnings)
            + "</ul></div>"
        )
    else:
        parts.append("<p class='ok' id='warnings'>No warnings.</p>")
    parts.append("<section id='summary'><h2>Summary</h2>")
    parts.append(
        _table(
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
        )
    )
    parts.append("</section>")
    parts.append(
        "<section id='inputs'><h2>Inputs and their hashes</h2><p>Each stage's key is the SHA-256 of "
        "these components (settings, file contents, version, the previous stage's key).</p>"
    )
    for s, r in records.items():
        if r:
            files = r.get("files", {})
            parts.append(
                f"<h3>{_e(s)}</h3>"
                + _table(
                    ["component", "sha256", "file"],
                    [[k, v, files.get(k, "")] for k, v in r["components"].items()],
                    left=3,
                )
            )
    parts.append("</section>")
    for stage, record in records.items():
        parts.append(_stage_section(stage, record, Path(stage_dirs[stage])))
    parts.append(
        "<section id='versions'><h2>Versions</h2>"
        + _table(["package", "version"], [[k, v] for k, v in versions().items()], left=2)
        + "</section>"
    )
    parts.append("</body></html>\n")
    return write_text(Path(folder) / "report.html", "\n".join(parts))


def _stage_section(stage, record, folder: Path) -> str:
    head = f"<section id='stage-{stage}' class='stage'><h2>{_e(TITLES.get(stage, stage))}</h2>"
    if record is None:
        return head + "<p class='warn'>This stage has no finished result.</p></section>"
    parts = [
        head,
        f"<p>Computed {record['finished_utc']} in {record['seconds']:.2f} s "
        f"(key <code>{record['key'][:12]}</code>).</p>",
    ]
    for w in record.get("warnings", []):
        parts.append(f"<p class='warn'>{_e(w)}</p>")
    metrics = record.get("metrics", {})
    if metrics:
        parts.append(_table(["metric", "value"], [[k, _fmt(v)] for k, v in metrics.items()], left=1))
    for name in record.get("figures", []):
        path = folder / name
        if path.is_file():
            data = base64.b64encode(path.read_bytes()).decode()
            parts.append(
                f"<figure><img src='data:image/png;base64,{data}' alt='{_e(name)}'>"
                f"<figcaption>{_e(name)}</figcaption></figure>"
            )
        else:
            parts.append(f"<p class='warn'>figure missing: {_e(name)}</p>")
    for title, rows in record.get("tables", {}).items():
        if rows:
            cols = list(rows[0])
            parts.append(
                f"<h3>{_e(title)}</h3>"
                + _table(
                    cols,
                    [[_fmt(r.get(c)) for c in cols] for r in rows],
                    left=1 if isinstance(rows[0][cols[0]], str) else 0,
                )
            )
    parts.append(
        "<details><summary>settings</summary><pre>"
        + _e(json.dumps(record.get("settings", {}), indent=1))
        + "</pre></details>"
    )
    return "\n".join(parts) + "</section>"


def _table(header, rows, left=0) -> str:
    """An HTML table; the first ``left`` columns left-aligned."""
    cls = lambda i: " class='l'" if i < left else ""  # noqa: E731
    head = "".join(f"<th{cls(i)}>{_e(h)}</th>" for i, h in enumerate(header))
    body = "".join("<tr>" + "".join(f"<td{cls(i)}>{_e(v)}</td>" for i, v in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _fmt(v) -> str:
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _e(text) -> str:
    return html.escape(str(text), quote=True)
