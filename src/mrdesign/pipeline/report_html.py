"""The HTML pieces every mrdesign report page shares: the style, escaping, tables, inlined figures and metric
names in engineering units. No numerics and no reading of results: the pages (`.report`,
`.report_study`) do that."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from .report_summary import number

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:1.2em auto;max-width:1080px;
color:#222;line-height:1.4;padding:0 1em;font-size:15px}
h1{font-size:1.55em;margin:.2em 0 .1em}h2{margin-top:1.8em;border-bottom:1px solid #ccc;font-size:1.25em}
h3{font-size:1.05em;margin:1.2em 0 .3em}
p.sub{color:#555;margin:0 0 .6em;font-size:.85em}
table{border-collapse:collapse;margin:.5em 0;font-size:.87em}td,th{border:1px solid #ccc;padding:2px 7px;
text-align:right;vertical-align:top}th{background:#eef}td.l,th.l{text-align:left}
table.wide{width:100%}
figure{margin:1em 0;width:100%}figure img{width:100%;height:auto;border:1px solid #ddd;display:block}
figcaption{font-size:.85em;color:#444;margin-top:.3em}
figure.narrow img{width:auto;max-width:min(100%,640px)}
table.params td:nth-child(3),table.params td:nth-child(4){white-space:nowrap}
#top-warnings{background:#fff4d6;border-left:4px solid #e0a000;padding:.25em .6em;margin:.4em 0;font-size:.85em}
#top-warnings ul{margin:.1em 0;padding-left:1.2em;max-height:11em;overflow-y:auto}
#top-warnings li{white-space:nowrap;overflow:hidden;text-overflow:ellipsis}
.warn{background:#fff4d6;border-left:4px solid #e0a000;padding:.3em .6em}
.ok{color:#2a7a2a}.fail{color:#b00020;font-weight:600}.pass{color:#2a7a2a}
#summary p{margin:.4em 0}ul.findings{margin:.3em 0;padding-left:1.2em}ul.findings li{margin:.15em 0}
code{font-size:.85em;background:#f4f4f4;padding:0 .2em}
details{margin:.6em 0}summary{cursor:pointer;color:#345}
.sheet{display:flex;gap:1.2em;align-items:flex-start;flex-wrap:wrap}.sheet figure{flex:1 1 560px;margin:0}
.sheet table{flex:1 1 380px;margin:0}.sheet td:nth-child(2){white-space:nowrap}
table.targets td:not(.l){white-space:nowrap}
.sheet.two figure{flex:1 1 440px}.sheet.two table{flex:1 1 600px}.sheet.two td:nth-child(3){white-space:nowrap}
"""


_UNIT_SUFFIXES = [  # name suffix -> (scale, unit shown), longest first
    ("_per_s", 1.0, "1/s"),
    ("_m_s2", 1.0, "m/s²"),
    ("_m_s", 1.0, "m/s"),
    ("_ohm", 1.0, "Ω"),
    ("_Pa", 1e-3, "kPa"),
    ("_mm", 1.0, "mm"),
    ("_pct", 1.0, "%"),
    ("_Hz", 1.0, "Hz"),
    ("_H", 1e3, "mH"),
    ("_T", 1.0, "T"),
    ("_A", 1.0, "A"),
    ("_N", 1.0, "N"),
    ("_V", 1.0, "V"),
    ("_W", 1.0, "W"),
    ("_J", 1.0, "J"),
    ("_s", 1e3, "ms"),
    ("_m", 1e3, "mm"),
]


def engineering(name, value):
    """(label with unit, value text) of a metric named with its SI unit: ``pole1_tau_y_at_max_Pa`` 2.513e4 ->
    ("pole 1 τy at full current [kPa]", "25.1")."""
    label, scale, unit = str(name), 1.0, ""
    for suffix, s, u in _UNIT_SUFFIXES:
        if label.endswith(suffix):
            label, scale, unit = label[: -len(suffix)], s, u
            break
    if label.endswith("_seconds"):
        label, unit = label[: -len("_seconds")], "s"
    label = re.sub(r"pole(\d+)", r"pole \1", label).replace("tau_y", "τy").replace("_at_max", " at full current")
    label = label.replace("mean_B", "mean |B|").replace("_", " ")
    text = number(scale * value) if isinstance(value, (int, float)) and not isinstance(value, bool) else str(value)
    return f"{label} [{unit}]" if unit else label, text


def figure(path: Path, caption: str, name: str | None = None) -> str:
    """A figure from a file, full width; ``name`` (default the file's) is its ``alt`` text."""
    if not path.is_file():
        return f"<p class='warn'>figure missing: {e(name or path.name)}</p>"
    return figure_data(path.read_bytes(), name or path.name, caption)


def figure_data(data: bytes, name: str, caption: str) -> str:
    """A figure inlined as a PNG data URI, the page column wide; a portrait one (a flux plot) at most 640 px wide,
    where the full column would make it taller than a screen."""
    encoded = base64.b64encode(data).decode()
    narrow = ""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) >= 24:  # IHDR: width and height, big-endian
        width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
        narrow = " class='narrow'" if height and width < height else ""
    return (
        f"<figure{narrow}><img src='data:image/png;base64,{encoded}' alt='{e(name)}'>"
        f"<figcaption>{e(caption)}</figcaption></figure>"
    )


def table(header, rows, left=0, cls="", last_left=False) -> str:
    """An HTML table; the first ``left`` columns (and the last, with ``last_left``) left-aligned."""
    n = len(header)

    def c(i):
        return " class='l'" if i < left or (last_left and i == n - 1) else ""

    head = "".join(f"<th{c(i)}>{e(h)}</th>" for i, h in enumerate(header))
    body = "".join("<tr>" + "".join(f"<td{c(i)}>{e(v)}</td>" for i, v in enumerate(r)) + "</tr>" for r in rows)
    return f"<table{f' class={chr(39)}{cls}{chr(39)}' if cls else ''}><tr>{head}</tr>{body}</table>"


def e(text) -> str:
    return html.escape(str(text), quote=True)


def page_start(title: str) -> list[str]:
    """The opening of a report page: the document head with the shared style, and the title."""
    return [
        f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{e(title)}</title>"
        f"<style>{CSS}</style></head><body>",
        f"<h1>{e(title)}</h1>",
    ]
