"""``report.html`` of a design study, the same kind of page as a run's: a sweep (``sweep.json``, ``sweep.parquet``,
``sweep.png``) or an optimisation (``optimum.json``, ``evaluations.parquet``, ``optimize.png``), read from the files
the study wrote into its folder.

Reading order: the summary in sentences and one headline table (the best points of a sweep; the optimum's values,
results and constraint margins, each pass or fail), every failed point and every point's warnings with the cause the
evaluation gave, the figures full width with sentence captions, the whole table folded, and the study's settings
and the versions in an appendix at the end. Design-file lengths are shown in mm, results in engineering units.
"""

from __future__ import annotations

import json
import math
from datetime import datetime, timezone
from pathlib import Path

from ..io import write_text
from .report_html import e, page_start, engineering, figure, table
from .report_summary import number

_LENGTH_KEYS = ("height", "length", "radius", "depth", "thickness", "wall", "extension", "diameter", "chamfer")


def parameter_text(key: str, value) -> tuple[str, str]:
    """(label with unit, value) of a design-file key and its value: lengths [m] in mm, others as given."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        leaf = key.rsplit(".", 1)[-1]
        if any(word in leaf for word in _LENGTH_KEYS) and isinstance(value, float):
            return f"{key} [mm]", number(1e3 * value)
        return key, number(value)
    return key, str(value)


def write_study_report(folder, title: str | None = None) -> Path:
    """Write ``report.html`` into a sweep's or an optimisation's output folder from the files it holds.

    Parameters
    ----------
    folder : path
        The study's output folder (``sweep.json`` or ``optimum.json`` in it).
    title : str, optional
        Page title (default: the study's name).

    Returns
    -------
    Path
        The report written.
    """
    import pandas as pd

    folder = Path(folder)
    if (folder / "optimum.json").is_file() and isinstance(
        json.loads((folder / "optimum.json").read_text()).get("objective"), dict
    ):
        data = json.loads((folder / "optimum.json").read_text())
        kind = "chain optimisation"
        evaluations = folder / "evaluations.parquet"
        points = pd.read_parquet(evaluations) if evaluations.is_file() else None
        from .report_chain import chain_body

        body = chain_body(data, points, folder)
        figures = [("chain-optimize.png", _CHAIN_CAPTION)]
    elif (folder / "optimum.json").is_file():
        data = json.loads((folder / "optimum.json").read_text())
        kind = "optimisation"
        evaluations = folder / "evaluations.parquet"
        points = pd.read_parquet(evaluations) if evaluations.is_file() else None
        body = _optimum(data, points)
        figures = [("optimize.png", _OPTIMUM_CAPTION.format(objective=data.get("objective", "the objective")))]
    elif (folder / "sweep.json").is_file():
        data = json.loads((folder / "sweep.json").read_text())
        kind = "sweep"
        path = folder / "sweep.parquet"
        points = pd.read_parquet(path) if path.is_file() else None
        body = _sweep(data, points)
        first = next(iter(data.get("parameters") or {"the first parameter": 0}))
        figures = [("sweep.png", _SWEEP_CAPTION.format(parameter=first))]
    else:
        raise FileNotFoundError(f"{folder} holds neither sweep.json nor optimum.json")
    name = data.get("name", folder.name)
    title = title or f"mrdesign {kind}: {name}"
    now = datetime.now(timezone.utc).isoformat(timespec="seconds")
    parts = [
        *page_start(title),
        f"<p class='sub'>Design <code>{e(Path(str(data.get('design', ''))).name)}</code>, report written {now}; "
        "settings and versions in the <a href='#appendix'>appendix</a>.</p>",
        *body,
        "<section id='figures'><h2>Figures</h2>",
        *(figure(folder / n, c) for n, c in figures if (folder / n).is_file()),
        "" if any((folder / n).is_file() for n, _ in figures) else "<p>This study wrote no figures.</p>",
        "</section>",
    ]
    if points is not None and len(points):
        shown = [c for c in points.columns if c not in ("key", "traceback")]
        rows = [[_cell(c, r.get(c)) for c in shown] for r in points.to_dict(orient="records")]
        labels = [parameter_text(c, 0.0)[0] if "." in c else engineering(c, 0.0)[0] for c in shown]
        parts.append(
            f"<section id='points'><h2>Every point</h2><details><summary>{len(points)} rows</summary>"
            + table(labels, rows)
            + "</details></section>"
        )
    parts.append(_appendix(data))
    parts.append("</body></html>\n")
    return write_text(folder / "report.html", "\n".join(parts))


_SWEEP_CAPTION = (
    "Force at full current and off [N], dynamic range [-] and coil L/R [ms] (a machine sweep: peak tub displacements "
    "[mm], walking [mm] and peak damper force [N]) against {parameter}, one line per value of the other parameters."
)
_CHAIN_CAPTION = (
    "The baseline (grey) and the optimum (red) on the machine file's full spin profile: the tub's displacement "
    "relative to the case [mm], the walking of the case [mm] and the mean damper command [V] against time [s]; "
    "bottom right, the objective's terms on that profile relative to the baseline."
)
_OPTIMUM_CAPTION = (
    "Left: every evaluated design over the first two variables, feasible ones coloured by {objective}, infeasible "
    "grey, the optimum starred. Right: the best feasible {objective} per generation of the differential evolution."
)


def _cell(column, value) -> str:
    if "." in column:
        return parameter_text(column, value)[1]
    if isinstance(value, float) and math.isnan(value):
        return ""
    return engineering(column, value)[1] if isinstance(value, (int, float)) else str(value)


def _sweep(data, points) -> list[str]:
    parameters = list(data.get("parameters") or {})
    failed = data.get("failed") or []
    n = data.get("points", 0 if points is None else len(points))
    sentences = [
        f"{n} points of {', '.join(parameters) or 'the design'}; {n - len(failed)} evaluated, {len(failed)} failed."
    ]
    parts = ["<section id='summary'><h2>Summary</h2>"]
    best = data.get("largest_dynamic_range")
    if best:
        where = ", ".join(" = ".join(parameter_text(k, best[k])) for k in parameters if k in best)
        sentences.append(
            f"The largest dynamic range, {number(best['dynamic_range'])}, is at point {best['point']} ({where})."
        )
    parts.append("<p>" + " ".join(e(s) for s in sentences) + "</p>")
    ok = points[points["status"] == "ok"] if points is not None and "status" in points else None
    if ok is not None and len(ok):
        sort = "dynamic_range" if "dynamic_range" in ok else None
        top = ok.sort_values(sort, ascending=False).head(8) if sort else ok.head(8)
        results = [
            c
            for c in (
                "dynamic_range",
                "force_on_N",
                "force_off_N",
                "time_constant_s",
                "coil_power_on_W",
                "steel_B_max_T",
            )
            + ("tub_rel_vertical_peak_mm", "tub_rel_lateral_peak_mm", "walking_final_mm", "max_damper_force_N")
            if c in top
        ]
        header = ["point", *(parameter_text(p, 0.0)[0] for p in parameters), *(engineering(c, 0.0)[0] for c in results)]
        rows = [
            [str(r["point"]), *(_cell(p, r[p]) for p in parameters), *(_cell(c, r[c]) for c in results)]
            for r in top.to_dict(orient="records")
        ]
        caption = "largest dynamic range first" if sort else "in order"
        parts.append(f"<p class='sub'>The best points, {caption}:</p>" + table(header, rows, cls="wide"))
    parts.append("</section>")
    parts.append(_problems(failed, points))
    return parts


def _problems(failed, points) -> str:
    """Every failed point with its error and every point's warnings."""
    rows = [[str(f.get("point")), "failed", str(f.get("error", ""))] for f in failed]
    if points is not None and "warnings" in points:
        for r in points.to_dict(orient="records"):
            text = r.get("warnings")
            if isinstance(text, str) and text:
                rows.append([str(r.get("point", "")), "warning", text])
    if not rows:
        return "<section id='warnings'><h2>Warnings</h2><p class='ok'>Every point evaluated without a warning.</p></section>"
    return (
        f"<section id='warnings'><h2>Warnings</h2><p>{len(rows)} point(s) failed or warned; the cause as the evaluation "
        "gave it.</p>" + table(["point", "", "cause"], rows, left=3, cls="wide") + "</section>"
    )


def _optimum(data, points) -> list[str]:
    objective, sense = data.get("objective", "?"), data.get("sense", "?")
    results = data.get("results") or {}
    values = data.get("optimum") or {}
    margins = data.get("margins") or {}
    label, shown = engineering(objective, results.get(objective, float("nan")))
    where = ", ".join(" = ".join(parameter_text(k, v)) for k, v in values.items())
    sentences = [
        f"The optimum ({sense} {label}) is {shown} at {where}, after {data.get('evaluations', '?')} evaluations in "
        f"{data.get('generations', '?')} generations."
    ]
    constraints = data.get("constraints") or {}
    if constraints:
        active = [k for k, m in margins.items() if isinstance(m, (int, float)) and abs(m) < 0.01]
        active = [k.replace("<=", "≤").replace(">=", "≥") for k in active]
        sentences.append(
            f"{len(constraints)} constraint(s)"
            + (f"; active (within 1 %): {', '.join(active)}" if active else "; none active")
            + "."
        )
    parts = ["<section id='summary'><h2>Summary</h2>", "<p>" + " ".join(e(s) for s in sentences) + "</p>"]
    rows = [[parameter_text(k, v)[0], "variable", parameter_text(k, v)[1], ""] for k, v in values.items()]
    for name, bounds in constraints.items():
        value = results.get(name)
        lbl, txt = engineering(name, value if isinstance(value, (int, float)) else float("nan"))
        signs = {"min": "≥", "max": "≤"}
        limit = ", ".join(f"{signs.get(k, k)} {engineering(name, v)[1]}" for k, v in bounds.items())
        # the study writes one margin per bound, keyed "name >= bound" / "name <= bound"
        found = [m for k, m in margins.items() if k.split(" ")[0] == name and isinstance(m, (int, float))]
        verdict = ""
        if found:
            worst = min(found)
            verdict = f"{'pass' if worst >= 0 else 'FAIL'}, margin {100 * worst:+.1f} %"
        rows.append([lbl, f"constraint {limit}", txt, verdict])
    for name in ("dynamic_range", "force_on_N", "force_off_N", "time_constant_s", "coil_power_on_W", "steel_B_max_T"):
        if name in results and name not in constraints:
            label, text = engineering(name, results[name])
            rows.append([label, "result", text, ""])
    parts.append(table(["quantity", "role", "value", "check"], rows, left=2, cls="wide", last_left=True))
    parts.append("</section>")
    warn = results.get("warnings")
    parts.append(
        _problems([], None)
        if not warn
        else "<section id='warnings'><h2>Warnings</h2>"
        + table(["", "cause"], [["optimum", warn]], left=2)
        + "</section>"
    )
    return parts


def _appendix(data) -> str:
    from .run import versions

    shown = {k: v for k, v in data.items() if k not in ("results", "failed")}
    return (
        "<section id='appendix'><h2>Appendix: settings and versions</h2><pre>"
        + e(json.dumps(shown, indent=1, default=str))
        + "</pre>"
        + table(["package", "version"], [[k, v] for k, v in versions().items()], left=2)
        + "</section>"
    )
