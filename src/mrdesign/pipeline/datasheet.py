"""The data sheet of a pipeline's damper and its design targets: numbers, units and pass/fail, no HTML.

The sheet gathers what an engineer asks of a damper first — bore, gap, poles, turns, coil resistance and
inductance, L/R, response time, the command filter's η, stroke, gas charge, the on- and off-state force at the
rating velocity and the dynamic range — from the design file and the finished stages' records (``stage.json``
metrics), in engineering units (mm, mH, ms, bar). A quantity a stage did not compute is left out, not guessed.

Design targets are the pipeline file's ``[report.targets]`` (`TARGET_FIELDS`), checked here against the
sheet and against every machine case's results. A machine target is judged on one quantity, the one the
report's headline table shows under the same words (`Target.quantity`) and, where there is one, the one its
quality gate judges (`mrdesign.quality.machine_warnings`): the tub excursion on the resonance passage's peak
(``machine/metrics.csv``), the case acceleration and the walking on their largest values over the whole run
(``machine/summary_<case>.json``, as the gates), so a number and its pass or fail never differ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..schema import OMIT, Number


@dataclass(frozen=True)
class Entry:
    """One line of the data sheet: what, its value in ``unit``, and where it comes from."""

    quantity: str
    value: float | str
    unit: str
    note: str = ""

    def text(self) -> str:
        """The value with its unit, numbers to 3 significant digits."""
        if isinstance(self.value, str):
            return self.value
        if not math.isfinite(self.value):
            return "n/a"
        return f"{self.value:.3g} {self.unit}".rstrip()


@dataclass(frozen=True)
class Target:
    """One design target: its key, what it bounds, the bound in the sheet's unit and how to read it."""

    key: str
    quantity: str
    unit: str
    scale: float  # SI value of the target times scale = the value in ``unit``
    upper: bool  # True: the result must not exceed the bound; False: it must reach it
    machine: bool  # checked per machine case rather than on the damper
    window: str = ""  # machine targets: the part of the run judged, "resonance" or "run" (`WINDOW_WORDS`)


TUB_RESONANCE = "tub excursion relative to the case through resonance, peak"
CASE_ACCELERATION_RUN = "case acceleration along a damper over the whole run, peak"
WALKING_RUN = "walking of the case on the floor, largest over the run"
"""The machine targets' quantities, in the words of the headline table's rows that show them."""
WINDOW_WORDS = {"resonance": "resonance passage", "top_speed": "top speed", "run": "whole run"}
"""The parts of a run a machine quantity is taken over, as the report names them."""

TARGETS = {
    t.key: t
    for t in (
        Target(
            "force_on_min_N",
            "on-state force at the rating velocity (smaller of the two directions)",
            "N",
            1,
            False,
            False,
        ),
        Target(
            "force_off_max_N",
            "off-state force at the rating velocity (larger of the two directions)",
            "N",
            1,
            True,
            False,
        ),
        Target("dynamic_range_min", "dynamic range at the rating velocity", "", 1, False, False),
        Target("response_time_max_s", "force response time t90 after a command step", "ms", 1e3, True, False),
        Target("time_constant_max_s", "coil time constant L/R", "ms", 1e3, True, False),
        Target("outer_diameter_max_m", "outer diameter of the cylinder", "mm", 1e3, True, False),
        Target("stroke_min_m", "stroke", "mm", 1e3, False, False),
        Target("coil_power_max_W", "coil power at full current", "W", 1, True, False),
        Target("tub_excursion_max_m", TUB_RESONANCE, "mm", 1e3, True, True, "resonance"),
        Target("case_acceleration_max_m_s2", CASE_ACCELERATION_RUN, "m/s²", 1, True, True, "run"),
        Target("walking_max_m", WALKING_RUN, "mm", 1e3, True, True, "run"),
    )
}
"""The targets a pipeline file may set in ``[report.targets]``, by key (SI units in the key names)."""

_LIMITS = {  # physical bounds of each target's value, so that a unit typo is caught
    "force_on_min_N": ("N", 1e5),
    "force_off_max_N": ("N", 1e5),
    "dynamic_range_min": ("-", 1e4),
    "response_time_max_s": ("s", 10.0),
    "time_constant_max_s": ("s", 10.0),
    "outer_diameter_max_m": ("m", 2.0),
    "stroke_min_m": ("m", 2.0),
    "coil_power_max_W": ("W", 1e4),
    "tub_excursion_max_m": ("m", 1.0),
    "case_acceleration_max_m_s2": ("m/s²", 1e4),
    "walking_max_m": ("m", 10.0),
}
TARGET_FIELDS = {
    key: Number(unit, low=0, high=high, low_open=True, default=OMIT) for key, (unit, high) in _LIMITS.items()
}
"""Schema of ``[report.targets]`` (`mrdesign.schema`): every key optional, positive, physically bounded."""


def _metric(records: dict, stage: str, name: str):
    value = ((records.get(stage) or {}).get("metrics") or {}).get(name)
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def datasheet(design, records: dict) -> list[Entry]:
    """The data sheet of a damper from its design and the finished stages' records.

    Parameters
    ----------
    design : DamperDesign or None
        The design (None when its file cannot be read: the sheet then holds the stages' numbers only).
    records : dict
        Stage -> its ``stage.json`` record (None for a stage without a finished result).

    Returns
    -------
    list of Entry
        In reading order: geometry, coil and electrics, hydraulics, forces.
    """
    sheet: list[Entry] = []
    add = lambda *args: sheet.append(Entry(*args))  # noqa: E731
    piston = design.piston if design is not None else None
    from ..magnetics.geometry import PistonGeometry

    parametric = isinstance(piston, PistonGeometry)  # a CAD piston has no section parameters
    if piston is not None:
        add("bore (cylinder inner diameter)", 2e3 * piston.housing_inner_radius, "mm")
        if hasattr(piston, "housing_outer_radius"):
            add("cylinder outer diameter", 2e3 * piston.housing_outer_radius, "mm")
        if hasattr(piston, "gap"):
            add("gap (radial)", 1e3 * piston.gap, "mm")
        if parametric:
            add(
                "poles",
                f"{len(piston.pole_lengths)} × " + " / ".join(f"{1e3 * p:.3g}" for p in piston.pole_lengths) + " mm",
                "",
            )
            add(
                "coil groove, axial length × radial depth",
                " / ".join(f"{1e3 * a:.3g} × {1e3 * r:.3g}" for a, r in zip(piston.coil_lengths, piston.coil_depths))
                + " mm",
                "",
                "coil_length (axial) × coil_depth (radial, from the pole radius inwards)",
            )
            add("piston length", 1e3 * piston.piston_length, "mm")
            add("coils, turns", f"{piston.n_coils} × " + " / ".join(str(n) for n in piston.coil_turns), "")
            add("wire diameter", 1e3 * piston.wire_diameter, "mm", f"fill factor {100 * piston.fill_factor:.0f} %")
        add("rod diameter", 2e3 * piston.rod_radius, "mm")
    resistance = _metric(records, "fem", "coil_resistance_ohm")
    if resistance is None and piston is not None:
        resistance = float(piston.coil_resistance)
    inductance = _metric(records, "fem", "inductance_secant_at_max_H")
    current = _metric(records, "fem", "current_max_A")
    if resistance is not None:
        add("coil resistance R", resistance, "Ω", "at 20 °C")
    if inductance is not None:
        add("coil inductance L (secant)", 1e3 * inductance, "mH", f"at {current:g} A" if current is not None else "")
    if inductance is not None and resistance:
        add("time constant L/R", 1e3 * inductance / resistance, "ms")
    if resistance is not None and current is not None:
        add("coil power at full current I²R", current**2 * resistance, "W", f"at {current:g} A")
    t90 = _metric(records, "fit", "force_t90_after_command_step_s")
    if t90 is not None:
        add("response time t90 of the force", 1e3 * t90, "ms", "after a full command step (eddy currents included)")
    eta = _metric(records, "fit", "eta_from_step_response_per_s")
    if eta is not None:
        add("command filter η (Bouc–Wen)", eta, "1/s", "from the step response")
    taus = sorted(
        (k, v) for k, v in ((records.get("fem") or {}).get("metrics") or {}).items() if k.endswith("_tau_y_at_max_Pa")
    )
    if taus:
        add("yield stress τy at full current", " / ".join(f"{v / 1e3:.3g}" for _, v in taus) + " kPa", "", "per pole")
    b_steel = _metric(records, "fem", "steel_B_max_T")
    if b_steel is not None:
        add("largest flux density in the steel", b_steel, "T")
    if design is not None:
        h = design.hydraulics
        add("stroke", 1e3 * h.stroke_m, "mm", f"±{0.5e3 * h.stroke_m:.3g} mm about mid-stroke")
        add("gas charge", h.gas_pressure_Pa / 1e5, "bar", f"absolute, {h.gas_volume_m3 * 1e6:.3g} cm³ at mid-stroke")
        add("seal friction", h.friction_N, "N")
    v_ref = _metric(records, "map", "reference_velocity_m_s")
    at = f"at {v_ref:g} m/s" if v_ref is not None else ""
    on = [_metric(records, "map", f"force_on_{d}_N") for d in ("extension", "compression")]
    off = [_metric(records, "map", f"force_off_{d}_N") for d in ("extension", "compression")]
    i_on = _metric(records, "map", "current_on_A")
    if None not in on:
        add("on-state force (extension / compression)", f"{on[0]:+.0f} / {on[1]:+.0f} N", "", _at(at, f"{i_on:g} A"))
    if None not in off:
        add("off-state force (extension / compression)", f"{off[0]:+.0f} / {off[1]:+.0f} N", "", _at(at, "0 A"))
    elif off[0] is not None:
        add("off-state force (extension)", f"{off[0]:+.0f} N", "", _at(at, "0 A"))
    ratio = _metric(records, "map", "dynamic_range_at_reference")
    if ratio is not None:
        add("dynamic range", ratio, "", _at(at, "gas force taken out"))
    return sheet


def _at(*parts) -> str:
    return ", ".join(p for p in parts if p)


def damper_values(design, records: dict) -> dict:
    """{target key: the damper's value in SI} of the damper targets this run computed."""
    values = {}
    on = [_metric(records, "map", f"force_on_{d}_N") for d in ("extension", "compression")]
    off = [_metric(records, "map", f"force_off_{d}_N") for d in ("extension", "compression")]
    if None not in on:
        values["force_on_min_N"] = min(abs(f) for f in on)
    if None not in off:
        values["force_off_max_N"] = max(abs(f) for f in off)
    ratio = _metric(records, "map", "dynamic_range_at_reference")
    if ratio is not None:
        values["dynamic_range_min"] = ratio
    t90 = _metric(records, "fit", "force_t90_after_command_step_s")
    if t90 is not None:
        values["response_time_max_s"] = t90
    inductance, resistance = (
        _metric(records, "fem", "inductance_secant_at_max_H"),
        _metric(records, "fem", "coil_resistance_ohm"),
    )
    if inductance is not None and resistance:
        values["time_constant_max_s"] = inductance / resistance
    current = _metric(records, "fem", "current_max_A")
    if current is not None and resistance is not None:
        values["coil_power_max_W"] = current**2 * resistance
    if design is not None:
        if hasattr(design.piston, "housing_outer_radius"):
            values["outer_diameter_max_m"] = 2 * design.piston.housing_outer_radius
        values["stroke_min_m"] = design.hydraulics.stroke_m
    return values


def run_values(summaries: dict) -> dict:
    """{case: {"case_acceleration_max_m_s2", "walking_max_m": value in SI}}: the whole run's largest case
    acceleration along a damper and largest walking distance, from each case's machine summary
    (`mrdesign.machine.summary.summarise`, ``machine/summary_<case>.json``), the numbers the quality gates judge."""
    found: dict = {}
    for case, summary in (summaries or {}).items():
        slot = found.setdefault(case, {})
        accel = summary.get("max_case_accel_along_damper_m_s2")
        if isinstance(accel, list) and accel and all(isinstance(a, (int, float)) for a in accel):
            slot["case_acceleration_max_m_s2"] = float(max(accel))
        walk = (summary.get("walking") or {}).get("max_distance_mm")
        if isinstance(walk, (int, float)):
            slot["walking_max_m"] = float(walk) / 1e3
    return found


def machine_values(metrics_rows, summaries: dict | None = None) -> dict:
    """{case: {target key: value in SI}} of the machine targets: the tub excursion from the comparison's long
    table (rows of case, window, metric, value; ``machine/metrics.csv``), its resonance passage's peak; the case
    acceleration and the walking over the whole run from the cases' summaries (`run_values`), left out (not
    computed) without them rather than taken over another window."""
    found: dict = {}
    for row in metrics_rows:
        case, window, metric, value = row["case"], row["window"], row["metric"], float(row["value"])
        slot = found.setdefault(case, {})
        if window == "resonance" and metric == "tub_rel_total_peak_mm":
            slot["tub_excursion_max_m"] = value / 1e3
    for case, values in run_values(summaries or {}).items():
        found.setdefault(case, {}).update(values)
    return found


def check_targets(targets: dict, damper: dict, machine: dict) -> list[dict]:
    """Every target with its value(s) and pass/fail.

    Parameters
    ----------
    targets : dict
        ``[report.targets]``: key -> bound [SI].
    damper : dict
        `damper_values`.
    machine : dict
        `machine_values`.

    Returns
    -------
    list of dict
        ``key``, ``quantity``, ``unit``, ``bound`` (in ``unit``), ``upper``, ``window`` (machine targets: the part
        of the run judged, a key of `WINDOW_WORDS`; else "") and ``results``: {case or "damper": (value in
        ``unit`` or None when not computed, passed or None)}.
    """
    rows = []
    for key, bound in targets.items():
        t = TARGETS[key]
        sources = (
            {case: values.get(key) for case, values in machine.items()} if t.machine else {"damper": damper.get(key)}
        )
        results = {}
        for who, value in sources.items():
            if value is None or not math.isfinite(value):
                results[who] = (None, None)
            else:
                results[who] = (value * t.scale, value <= bound if t.upper else value >= bound)
        rows.append(
            {
                "key": key,
                "quantity": t.quantity,
                "unit": t.unit,
                "bound": bound * t.scale,
                "upper": t.upper,
                "window": t.window,
                "results": results,
            }
        )
    return rows
