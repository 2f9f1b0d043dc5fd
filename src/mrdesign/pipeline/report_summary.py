"""What the damper does for the machine, from the controller comparison: the headline table (one column per law)
and the summary sentences that open ``report.html``. Numbers and text only, no HTML.

The input is the comparison's long table (rows of case, window, metric, value; ``machine/metrics.csv`` as
`mrdesign.control.compare.metrics` writes it); the first case is the reference the changes are taken against
(passive-off in the shipped pipelines).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

LAW_NAMES = {"off": "passive-off (0 V)", "on": "passive-on (full command)", "pi": "PI", "pid": "PID"}
"""How the report names the shipped control laws; any other is shown by its controller name."""

UNITS = {"mm": "mm", "m_s2": "m/s²", "N": "N", "V": "V", "J": "J"}


@dataclass(frozen=True)
class Headline:
    """One row of the headline table: what, in which unit, and the value per law (None: not computed)."""

    quantity: str
    unit: str
    values: dict

    def cell(self, case: str, reference: str) -> str:
        """The value of ``case`` with its change against ``reference`` (the reference's own cell has none)."""
        value = self.values.get(case)
        if value is None or not math.isfinite(value):
            return "n/a"
        text = number(value)
        if case != reference:
            change = change_text(value, self.values.get(reference))
            text += f" ({change})" if change else ""
        return text


def law_name(case: str) -> str:
    """The reader's name of a control law."""
    return LAW_NAMES.get(case, case)


def _under(case: str) -> str:
    """A law in a sentence: "with the damper off", "under PI"."""
    return {"off": "with the damper off", "on": "with it fully on"}.get(case, f"under {law_name(case)}")


def number(value: float) -> str:
    """A value to three significant digits, without exponents in the range a reader meets here."""
    if isinstance(value, int) and not isinstance(value, bool):
        return f"{value:,}"
    if value == 0:
        return "0"
    if not math.isfinite(value):
        return str(value)
    if 1e-3 <= abs(value) < 1e9:
        rounded = float(f"{value:.3g}")
        digits = max(0, 2 - int(math.floor(math.log10(abs(rounded)))))
        return f"{rounded:,.{digits}f}"
    return f"{value:.3g}"


def change_text(value, reference) -> str:
    """The change of ``value`` against ``reference``: "−48 %", or "×16" for a growth beyond three times ("" when
    the reference is zero or missing, where a ratio means nothing)."""
    if reference is None or value is None or not (math.isfinite(reference) and math.isfinite(value)):
        return ""
    if reference == 0:
        return ""
    ratio = value / reference
    if ratio >= 3:
        return f"×{number(ratio)}"
    return f"{100 * (ratio - 1):+.0f} %".replace("-", "−")


def _by_case(rows) -> dict:
    """{case: {(window, metric): value}} of the long table, cases in their order."""
    found: dict = {}
    for row in rows:
        found.setdefault(str(row["case"]), {})[(str(row["window"]), str(row["metric"]))] = float(row["value"])
    return found


def cases_of(rows) -> list[str]:
    """The cases of the long table in their order (the first is the reference)."""
    return list(_by_case(rows))


def headline(rows, summaries: dict | None = None) -> list[Headline]:
    """The headline table: tub excursion through resonance, case acceleration and damper force at top speed,
    walking, coil energy and the mean command, per law. Rows whose metrics the table lacks are left out.

    With the cases' machine summaries (``{case: summary}``, ``machine/summary_<case>.json``) it also shows the
    whole run's largest case acceleration along a damper and largest walking distance: the quantities the quality
    gates and the design targets judge (`mrdesign.pipeline.datasheet.run_values`), under the targets' words."""
    from .datasheet import CASE_ACCELERATION_RUN, TUB_RESONANCE, WALKING_RUN, run_values

    data = _by_case(rows)

    def pick(window, pattern, combine=max, scale=1.0):
        values = {}
        for case, metrics in data.items():
            found = [v for (w, m), v in metrics.items() if (window is None or w == window) and re.fullmatch(pattern, m)]
            values[case] = scale * combine(found) if found else None
        return values

    specs = [
        (TUB_RESONANCE, "mm", "resonance", r"tub_rel_total_peak_mm"),
        ("tub excursion relative to the case at top speed, peak", "mm", "top_speed", r"tub_rel_total_peak_mm"),
        ("case acceleration along a damper at top speed, peak", "m/s²", "top_speed", r"case_accel_damper\d+_peak_m_s2"),
        ("case acceleration along a damper at top speed, RMS", "m/s²", "top_speed", r"case_accel_damper\d+_rms_m_s2"),
        ("force of a damper on the case at top speed, peak", "N", "top_speed", r"damper_force_peak_N"),
        (
            "case acceleration along a damper through resonance, peak",
            "m/s²",
            "resonance",
            r"case_accel_damper\d+_peak_m_s2",
        ),
    ]
    table = [Headline(q, u, pick(w, p)) for q, u, w, p in specs]
    run = run_values(summaries or {})
    if run:  # the gates' quantities, over the whole run
        accel = {c: run.get(c, {}).get("case_acceleration_max_m_s2") for c in data}
        table.append(Headline(CASE_ACCELERATION_RUN, "m/s²", accel))
        walk = {c: run.get(c, {}).get("walking_max_m") for c in data}
        table.append(Headline(WALKING_RUN, "mm", {c: None if v is None else 1e3 * v for c, v in walk.items()}))
    else:  # the walking at each window's end: the run's is the largest
        table.append(Headline("walking of the case on the floor, end of run", "mm", pick(None, r"walking_mm")))
    table.append(Headline("coil energy, resonance and top-speed windows", "J", pick(None, r"coil_energy_J", sum)))
    table.append(Headline("mean command at top speed", "V", pick("top_speed", r"command_mean_V")))
    return [h for h in table if any(v is not None for v in h.values.values())]


def _row(table, start):
    return next((h for h in table if h.quantity.startswith(start)), None)


def _best(h: Headline) -> str:
    finite = {c: v for c, v in h.values.items() if v is not None and math.isfinite(v)}
    return min(finite, key=finite.__getitem__) if finite else ""


def _each(h: Headline, reference: str, cases) -> str:
    """ "17.4 mm passive-off, 12.9 mm passive-on (−26 %), …" of one headline row."""
    parts = []
    for case in cases:
        value = h.values.get(case)
        if value is None or not math.isfinite(value):
            continue
        change = change_text(value, h.values.get(reference)) if case != reference else ""
        parts.append(f"{number(value)} {h.unit}" + (f" ({change})" if change else "") + f" {_under(case)}")
    return ", ".join(parts)


def summary_sentences(rows, summaries: dict | None = None) -> list[str]:
    """The sentences that open the report: what each law does through resonance and at top speed, the walking
    and the coil energy, each with its change against the reference law (``summaries`` as `headline`)."""
    table = headline(rows, summaries)
    cases = cases_of(rows)
    if not table or not cases:
        return []
    ref = cases[0]
    sentences = []
    tub = _row(table, "tub excursion relative to the case through resonance")
    if tub:
        sentences.append(
            f"Through resonance the tub swings up to {_each(tub, ref, cases)} (peak relative to the case); "
            f"it swings least {_under(_best(tub))}."
        )
    acc, force = _row(table, "case acceleration along a damper at top speed, peak"), _row(table, "force of a damper")
    if acc:
        text = f"At top speed the case accelerates along a damper at up to {_each(acc, ref, cases)}"
        if force:
            text += f"; a damper pushes on it with up to {_each(force, ref, cases)}"
        sentences.append(text + f"; the case shakes least {_under(_best(acc))}.")
    walk = _row(table, "walking")
    if walk:
        most = "at most " if walk.quantity.endswith("largest over the run") else ""
        sentences.append(f"The case walks {most}{_each(walk, ref, cases)} on the floor over the run.")
    energy = _row(table, "coil energy")
    if energy:
        used = {c: v for c, v in energy.values.items() if v}
        sentences.append(
            "The coils take "
            + ", ".join(f"{number(v)} J {_under(c)}" for c, v in used.items())
            + " over the resonance and top-speed windows."
        )
    return sentences


def metric_label(metric: str) -> tuple[str, str]:
    """(words, unit) of a comparison metric name: ``case_accel_damper1_rms_m_s2`` -> ("case acceleration along
    damper 1, RMS", "m/s²")."""
    unit = ""
    for suffix, shown in sorted(UNITS.items(), key=lambda kv: -len(kv[0])):
        if metric.endswith("_" + suffix):
            metric, unit = metric[: -len(suffix) - 1], shown
            break
    words = metric.replace("tub_rel_", "tub relative to the case, ").replace(
        "case_accel_damper", "case acceleration along damper "
    )
    words = re.sub(r"_(peak|rms)$", lambda m: ", " + ("peak" if m.group(1) == "peak" else "RMS"), words)
    words = words.replace("_", " ").replace("  ", " ")
    return words.strip(), unit
