"""The body of a chain study's ``report.html`` (`mrdesign.pipeline.chain`: a damper design and its controller's
gains searched together, every point scored on the machine), read from the files the study wrote: ``optimum.json``,
``evaluations.parquet`` and, when the optimum and the baseline ran the full spin profile, ``comparison.csv``.

Reading order: the optimum in sentences; one table of the optimum (its variables within their ranges, the
objective's terms and the constraints with their margins from the re-check without the cache, each pass or fail);
the full-profile comparison against the baseline; the convergence per generation (table and figure); the optimum
design's data sheet beside the baseline's, with its section drawing; every failed point with its cause.
`mrdesign.pipeline.report_study` puts it into the page (figures, every point, appendix).
"""

from __future__ import annotations

import io
import math
from pathlib import Path

from .datasheet import datasheet
from .report_html import e, figure_data, table
from .report_study import parameter_text
from .report_summary import change_text, metric_label, number

GAIN_PREFIX = "gains."
"""Variables named ``gains.<key>`` are the controller's gains (as `mrdesign.pipeline.chain` names them)."""
AT_BOUND = 0.10
"""A variable within this fraction of its range [-] (in its search coordinates) from a bound is said to sit on it."""
ACTIVE = 0.01
"""A constraint whose relative margin [-] is below this is active (as the design optimisation's page says)."""

_GAIN_UNITS = {"kp": "V/m", "ki": "V/(m s)", "kd": "V s/m"}  # the PI/PID gains on the stroke error [m]


def _variable(key, value) -> tuple[str, str]:
    """(label with unit, value text) of a chain variable: design keys in mm where lengths, gains with their unit."""
    if key.startswith(GAIN_PREFIX):
        unit = _GAIN_UNITS.get(key[len(GAIN_PREFIX) :], "")
        return (f"{key} [{unit}]" if unit else key), number(value)
    return parameter_text(key, value)


def _position(value, bounds, log) -> float:
    """Where ``value`` lies in ``bounds`` (0 the lower, 1 the upper), in the search's coordinates."""
    low, high = (math.log(b) for b in bounds) if log else bounds
    x = math.log(value) if log else value
    return (x - low) / (high - low) if high > low else 0.5


def _metric_words(name: str) -> tuple[str, str]:
    """(words, unit) of a chain metric ``<window>_<metric>``: ``top_speed_walking_mm`` -> ("walking of the case at
    the end of the top-speed window", "mm")."""
    for window, said, end in (
        ("resonance_", "through resonance", "the resonance passage"),
        ("top_speed_", "at top speed", "the top-speed window (the run's end)"),
        ("run_", "over the whole run", "the run"),
    ):
        if name.startswith(window):
            metric = name[len(window) :]
            if metric == "walking_mm":  # the walking distance at the window's end, not its largest
                return f"walking of the case at the end of {end}", "mm"
            words, unit = metric_label(metric)
            return f"{words}, {said}", unit
    return metric_label(name)


def _result(name, value) -> tuple[str, str]:
    """(label with unit, value text) of a design result (``force_on_N``, ``outer_radius_m`` ...), in the words and
    units of the study figures (`mrdesign.pipeline.sweep_plots.axis`)."""
    from .sweep_plots import axis

    label, scale = axis(name)
    return label, number(scale * value) if isinstance(value, (int, float)) and math.isfinite(value) else "n/a"


def _bound_words(key: str) -> str:
    """A margin's key (``outer_radius_m <= 0.013``) in words and engineering units: "outer radius ≤ 13.0 mm"."""
    name, _, rest = key.partition(" ")
    sign, _, bound = rest.partition(" ")
    label, text = _result(name, float(bound)) if bound else (name, "")
    unit = label.rpartition("[")[2].rstrip("]") if label.endswith("]") else ""
    label = label.rpartition(" [")[0] if unit else label
    return f"{label} {sign.replace('<=', '≤').replace('>=', '≥')} {text} {unit if unit != '-' else ''}".strip()


def chain_body(data: dict, points, folder) -> list[str]:
    """The sections of a chain study's page, above its figures (HTML)."""
    parts = [_summary(data, points, Path(folder))]
    parts.append(_comparison(Path(folder)))
    parts.append(_convergence(data, points))
    parts.append(_datasheet(data, Path(folder)))
    parts.append(_failures(points))
    return [p for p in parts if p]


def _counts(points) -> dict:
    if points is None or not len(points):
        return {}
    ok = points["status"] == "ok" if "status" in points else None
    chained = points["machine_run"].fillna(False).astype(bool) if "machine_run" in points else None
    found = {"points": len(points)}
    if ok is not None:
        found["failed"] = int((~ok).sum())
    if ok is not None and chained is not None:
        found["chained"] = int(chained.sum())
        found["stopped"] = int((ok & ~chained).sum())
    return found


def _summary(data, points, folder) -> str:
    optimum = data.get("optimum") or {}
    terms = (data.get("objective") or {}).get("terms") or {}
    where = ", ".join(" = ".join(_variable(k, v)) for k, v in optimum.items())
    n = _counts(points)
    profile = (data.get("machine") or {}).get("spin_profile") or {}
    duration = f" ({number(profile['t'][-1])} s)" if profile.get("t") else ""
    sentences = [
        f"The optimum of J = Σ w·m/s over {len(terms)} machine metrics (minimised) is J = "
        f"{number(data.get('J_optimum', float('nan')))} on the search's spin profile{duration}, against "
        f"{number(data.get('J_baseline', float('nan')))} for the baseline ({Path(str(data.get('design', ''))).name} "
        f"with the gains file's {str(data.get('controller', '')).upper()} gains), at {where}."
    ]
    if n:
        sentences.append(
            f"{n['points']} points in {data.get('generations', '?')} generations"
            + (
                f": {n['chained']} through the whole chain (FEM, maps, fit, machine), {n['stopped']} stopped at a "
                f"violated constraint, {n['failed']} failed"
                if "chained" in n
                else ""
            )
            + "."
        )
    log = set(data.get("log") or [])
    bounds = data.get("variables") or {}
    edge = []
    for k, v in optimum.items():
        if k in bounds and isinstance(v, (int, float)):
            at = _position(v, bounds[k], k in log)
            if at < AT_BOUND or at > 1 - AT_BOUND:
                edge.append(f"{k} ({'lower' if at < 0.5 else 'upper'} bound)")
    if edge:
        sentences.append(
            f"In the outer {100 * AT_BOUND:g} % of its range: {', '.join(edge)}; the search may want it beyond, a "
            "wider range would tell."
        )
    margins = data.get("margins") or {}
    if margins:
        failed = [_bound_words(k) for k, m in margins.items() if isinstance(m, (int, float)) and m < 0]
        active = [_bound_words(k) for k, m in margins.items() if isinstance(m, (int, float)) and 0 <= m < ACTIVE]
        sentences.append(
            f"{len(margins)} constraint(s), checked on the optimum's design evaluated again without the cache: "
            + (f"violated: {', '.join(failed)}" if failed else "all met")
            + (f"; active (within {100 * ACTIVE:g} %): {', '.join(active)}" if active else "; none active")
            + "."
        )
    comparison = _read_comparison(folder)
    if comparison is not None:
        full = [r for r in comparison if r["metric"].startswith("J, scales of the baseline")]
        if full:
            r = full[0]
            sentences.append(
                f"On the machine file's full spin profile J goes from {number(r['baseline'])} to "
                f"{number(r['optimum'])} ({change_text(r['optimum'], r['baseline'])}) with the baseline's "
                "full-profile values as scales."
            )
    text = "".join(f"<p>{e(s)}</p>" for s in sentences)
    return "<section id='summary'><h2>Summary</h2>" + text + _optimum_table(data) + "</section>"


def _optimum_table(data) -> str:
    """Variables, objective terms and constraints of the optimum in one table (HTML)."""
    optimum, bounds, log = data.get("optimum") or {}, data.get("variables") or {}, set(data.get("log") or [])
    rows = []
    for k, v in optimum.items():
        label, text = _variable(k, v)
        check = ""
        if k in bounds:
            low, high = (_variable(k, b)[1] for b in bounds[k])
            at = _position(v, bounds[k], k in log)
            check = f"range {low} … {high}{' (log)' if k in log else ''}; at {100 * at:.0f} % of it"
        rows.append([label, "variable", text, check])
    objective = data.get("objective") or {}
    scales = objective.get("scales") or {}
    found = data.get("terms_optimum") or {}
    for name, spec in (objective.get("terms") or {}).items():
        words, unit = _metric_words(name)
        value, scale = found.get(name), scales.get(name)
        weight = spec.get("weight", float("nan")) if isinstance(spec, dict) else float("nan")
        shown = f"{number(value)} {unit}".strip() if isinstance(value, (int, float)) else "n/a"
        note = (
            f"weight {number(weight)}, scale {number(scale)} {unit}".rstrip() if isinstance(scale, (int, float)) else ""
        )
        if isinstance(value, (int, float)) and isinstance(scale, (int, float)) and scale:
            note += f" (baseline's; optimum {change_text(value, scale)})"
        rows.append([words, "objective term", shown, note])
    rows.append(
        [
            "J = Σ w·m/s",
            "objective",
            number(data.get("J_optimum", float("nan"))),
            f"baseline {number(data.get('J_baseline', float('nan')))}",
        ]
    )
    results = data.get("recheck") or data.get("results") or {}
    margins = data.get("margins") or {}
    signs = {"min": "≥", "max": "≤"}
    for name, limits in (data.get("constraints") or {}).items():
        value = results.get(name)
        label, text = _result(name, value)
        limit = ", ".join(f"{signs.get(s, s)} {_result(name, b)[1]}" for s, b in limits.items())
        own = [m for k, m in margins.items() if k.split(" ")[0] == name and isinstance(m, (int, float))]
        verdict = ""
        if own:
            worst = min(own)
            verdict = (
                f"<span class='{'pass' if worst >= 0 else 'fail'}'>{'pass' if worst >= 0 else 'FAIL'}</span>, "
                f"margin {100 * worst:+.1f} %" + (" (active)" if 0 <= worst < ACTIVE else "")
            )
        rows.append([label, f"constraint {limit}", text, verdict])
    head = "".join(
        f"<th{' class=l' if i in (0, 1, 3) else ''}>{h}</th>"
        for i, h in enumerate(["quantity", "role", "value", "check"])
    )
    body = "".join(
        f"<tr><td class='l'>{e(q)}</td><td class='l'>{e(r)}</td><td>{e(v)}</td><td class='l'>"
        + (c if c.startswith("<span") else e(c))
        + "</td></tr>"
        for q, r, v, c in rows
    )
    return f"<table id='optimum' class='wide'><tr>{head}</tr>{body}</table>"


def _read_comparison(folder):
    path = folder / "comparison.csv"
    if not path.is_file():
        return None
    import csv

    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    out = []
    for r in rows:
        try:
            out.append({**r, "baseline": float(r["baseline"]), "optimum": float(r["optimum"])})
        except (KeyError, ValueError):
            continue
    return out


def _comparison(folder) -> str:
    rows = _read_comparison(folder)
    if not rows:
        return (
            "<section id='comparison'><h2>On the full spin profile</h2><p>The study wrote no comparison "
            "(comparison.csv): the optimum and the baseline did not run the full profile.</p></section>"
        )
    body = []
    for r in rows:
        name = r["metric"]
        words, unit = (name, "") if name.startswith("J,") else _metric_words(name)
        weight = r.get("weight", "")
        weight = number(float(weight)) if weight not in ("", "nan") and math.isfinite(float(weight)) else ""
        body.append(
            [
                f"{words} [{unit}]" if unit else words,
                number(r["baseline"]),
                number(r["optimum"]),
                change_text(r["optimum"], r["baseline"]),
                weight,
            ]
        )
    return (
        "<section id='comparison'><h2>On the full spin profile</h2><p>The baseline and the optimum on the machine "
        "file's own spin profile (the search ran a shorter one); the objective's terms first.</p>"
        + table(["metric", "baseline", "optimum", "change", "weight in J"], body, left=1, cls="wide")
        + "</section>"
    )


def _convergence(data, points) -> str:
    if points is None or "generation" not in points or "chain_cost" not in points:
        return ""
    from .sweep_plots import plot_convergence

    rows, best = [], math.inf
    for generation, part in points.groupby("generation"):
        costs = part["chain_cost"].dropna()
        low = float(costs.min()) if len(costs) else math.inf
        best = min(best, low)
        rows.append(
            [
                str(int(generation) + 1),
                str(len(part)),
                str(len(costs)),
                number(low) if math.isfinite(low) else "",
                number(best) if math.isfinite(best) else "",
            ]
        )
    fig = plot_convergence(
        points, "chain_cost", "J [-]", baseline=data.get("J_baseline"), variables=data.get("variables") or {},
        log=data.get("log") or [], optimum=data.get("optimum") or {},
    )  # fmt: skip
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    caption = (
        "Left: J of every point scored on the machine [-] per generation (the baseline dashed; points stopped at a "
        "constraint or failed have no J), the best so far as a line. Right: where the optimum's variables lie in "
        "their ranges (0: the lower bound, 1: the upper; log-searched ones in log coordinates)."
    )
    return (
        "<section id='convergence'><h2>Convergence</h2>"
        + table(
            [
                "generation (1: the start)",
                "points",
                "scored on the machine",
                "best J of the generation",
                "best J so far",
            ],
            rows,
        )
        + figure_data(buffer.getvalue(), "convergence.png", caption)
        + "</section>"
    )


def _design(data, folder):
    """(optimum design, baseline design, why not) of a chain study: the base design with the optimum's design
    variables set as the points had them (`mrdesign.pipeline.chain.apply_design`: one number for a list-valued key
    sets every entry)."""
    from ..damper.design import DamperDesign
    from ..errors import InputError
    from ..io import read_toml
    from .chain import apply_design

    base_file = Path(str(data.get("design", "")))
    try:
        baseline = DamperDesign.from_toml(base_file)
        values = {k: v for k, v in (data.get("optimum") or {}).items() if not k.startswith(GAIN_PREFIX)}
        contents = apply_design(read_toml(base_file), values, base_file.parent)
        contents["name"] = "optimum"  # the drawing's title: the study's name is the page's
        optimum = DamperDesign.from_dict(contents, str(base_file), "optimum")
    except (InputError, OSError, ValueError) as exc:
        return None, None, str(exc)
    return optimum, baseline, ""


def study_records(results: dict) -> dict:
    """The design results of a study's point (`mrdesign.pipeline.sweep.evaluate_point`) as the stage records the
    data sheet reads (``{"fem": {"metrics": ...}, "map": {...}}``)."""

    def num(name):
        value = results.get(name)
        return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None

    fem, mapped = {}, {}
    r, power = num("coil_resistance_ohm"), num("coil_power_on_W")
    for key, name in (
        ("coil_resistance_ohm", "coil_resistance_ohm"),
        ("inductance_secant_at_max_H", "inductance_on_H"),
    ):
        if num(name) is not None:
            fem[key] = num(name)
    if num("steel_B_max_T") is not None:
        fem["steel_B_max_T"] = num("steel_B_max_T")
    if r and power is not None:
        fem["current_max_A"] = math.sqrt(power / r)  # P = I² R at full current
        mapped["current_on_A"] = fem["current_max_A"]
    for key, name in (
        ("force_on_extension_N", "force_on_N"),
        ("force_on_compression_N", "force_on_compression_N"),
        ("force_off_extension_N", "force_off_N"),
        ("dynamic_range_at_reference", "dynamic_range"),
    ):
        if num(name) is not None:
            mapped[key] = num(name)
    return {"fem": {"metrics": fem}, "map": {"metrics": mapped}}


def _datasheet(data, folder) -> str:
    from ..magnetics.drawing import can_draw, draw_piston

    optimum, baseline, problem = _design(data, folder)
    head = "<section id='datasheet'><h2>Data sheet of the optimum</h2>"
    if optimum is None:
        return head + f"<p class='warn'>The optimum's design could not be rebuilt ({e(problem)}).</p></section>"
    sheet = datasheet(optimum, study_records(data.get("recheck") or data.get("results") or {}))
    base = {x.quantity: x for x in datasheet(baseline, study_records(data.get("baseline") or {}))}
    rows = [[x.quantity, x.text(), base[x.quantity].text() if x.quantity in base else "", x.note] for x in sheet]
    parts = [
        head,
        "<p>The optimum's design file (the base design with the optimum's design variables; the gains are the "
        "controller's, not the damper's) beside the baseline's, the forces at the study's reference velocity and "
        "full current, from the re-check without the cache.</p>",
        "<div class='sheet two'>",
    ]
    if can_draw(optimum.piston):
        path = folder / ".optimum_drawing.png"
        try:
            draw_piston(optimum.piston, path)
            drawing = path.read_bytes()
        finally:
            path.unlink(missing_ok=True)  # the page holds it
        parts.append(
            figure_data(
                drawing,
                "optimum_drawing.png",
                "Section of the optimum piston in its cylinder through the axis, dimensions in mm: steel grey, "
                "coil hatched copper, MR fluid amber, non-magnetic flanges light grey.",
            )
        )
    parts.append(table(["quantity", "optimum", "baseline", "note"], rows, left=1, last_left=True))
    parts.append("</div></section>")
    return "\n".join(parts)


def _failures(points) -> str:
    if points is None or "status" not in points:
        return ""
    bad = points[points["status"] != "ok"]
    warned = points[points["warnings"].fillna("").astype(str) != ""] if "warnings" in points else points.iloc[:0]
    rows = [[str(i), "failed", str(r.get("error", ""))] for i, r in bad.iterrows()]
    rows += [[str(i), "warning", str(r.get("warnings", ""))] for i, r in warned.iterrows()]
    if not rows:
        return "<section id='warnings'><h2>Warnings</h2><p class='ok'>Every point evaluated without a warning.</p></section>"
    return (
        f"<section id='warnings'><h2>Warnings</h2><p>{len(bad)} point(s) failed and {len(warned)} warned; the cause "
        "as the evaluation gave it (a failed point ranks below every other, so the search went on).</p>"
        + table(["row", "", "cause"], rows, left=3, cls="wide")
        + "</section>"
    )
