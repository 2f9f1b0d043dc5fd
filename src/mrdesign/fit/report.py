"""Output of an identification: the parameter file (TOML, with metadata) and the summary (text and JSON)."""

from __future__ import annotations

import datetime as _dt
import math

from .. import __version__
from ..damper.boucwen import FIELDS
from ..damper.fitted import FittedDamper
from ..io import write_json, write_text
from .identify import FitResult


def parameter_file_text(result: FitResult, metadata: dict) -> str:
    """The fitted damper as a TOML parameter file that `FittedDamper.from_toml` reads back (written by
    `mrdesign.damper.fitted.FittedDamper.toml_text`, the one parameter-file writer)."""
    return FittedDamper.recorded(result.parameters, metadata).toml_text()


def _key_name(name: str) -> str:
    return name.replace("[", "_").replace("]", "")


def _number(value):
    """A float for TOML/JSON, or the text "inf" (not identifiable at all)."""
    return float(value) if math.isfinite(value) else "inf"


def fit_metadata(result: FitResult, source: dict, driver: dict, options) -> dict:
    """Metadata recorded with the parameters: data source and hash, driver, fit errors, date, version."""
    ident = result.identifiability
    return {
        "created_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "mrdesign_version": __version__,
        "source": source,
        "driver": driver,
        "nrmse_definition": "RMS(model - measured) / peak-to-peak measured force, per test, after the first "
        f"{options.settle_fraction:g} of each test",
        "nrmse": dict(result.nrmse),
        "nrmse_max": max(result.nrmse.values()),
        "nrmse_scored_with": "the recorded motion (x as recorded, xdot the table's or the Savitzky-Golay "
        "derivative of x, both linear between the samples, re-timed by motion_lag_s: x(t + motion_lag_s)) and the "
        "recorded force, whatever motion was fitted",
        "nrmse_held_out": dict(result.nrmse_held_out),
        "motion_lag_s": float(result.motion_lag.get("lag_s", 0.0)),
        "motion_lag": {k: v for k, v in result.motion_lag.items() if k != "lag_s"},
        "accumulator_force_N": -result.parameters.k1 * result.parameters.x0,
        "preload_f0_N": result.parameters.k1 * result.parameters.x0,
        "force_offset_N": result.force.get("force_offset_N", 0.0),
        "force_offset_note": (
            "stated (force_offset)"
            if result.force.get("force_offset_stated")
            else "assumed 0 N: a force-sensor offset cannot be told from the preload by any motion "
            "(both are one constant force); the preload holds any offset of a sensor that was "
            "not tared"
        ),
        "force_constants_N": result.force.get("constant_N", {}),
        "force_constants": "per test" if result.force.get("per_test_constants") else "common",
        "eta_identified": bool(result.eta_identified),
        "warnings": list(result.warnings),
        "motion": {r.name: r.velocity_source for r in result.records},
        "intervals_method": result.intervals.get("method") or "none",
        "intervals_95": {k: [v["low"], v["high"]] for k, v in result.intervals.get("values", {}).items()},
        "integration_error_nrmse": dict(result.integration_error),
        "fixed": {k: v["note"] for k, v in ident["fixed"].items()},
        "poorly_identifiable": [f"{d['parameter']}: {d['reason']}" for d in ident["poorly_identifiable"]],
        "correlated_pairs": [
            f"{a}/{b}: {r['correlation']:+.3f}" for r in ident["correlated_pairs"] for a, b in [r["parameters"]]
        ],
        "relative_std_error": {_key_name(k): _number(v) for k, v in ident["relative_std_error"].items()},
        "levels": {
            f"{lv.voltage:.6g} V": {
                **{k: float(v) for k, v in lv.values.items() if k != "x0"},
                "f0": float(lv.values["k1"] * lv.values["x0"]),
                "current_A": lv.current if lv.current is not None else "n/a",
                "tests": lv.tests,
            }
            for lv in result.levels
        },
        "options": {
            k: getattr(options, k)
            for k in (
                "settle_fraction",
                "coarse_resolution",
                "fine_resolution",
                "popsize",
                "maxiter",
                "max_nfev",
                "tolerance",
                "seed",
                "offsets",
                "level_resolution",
                "filter",
                "slew",
                "n",
            )
        },
    }


def write_parameter_file(path, result: FitResult, metadata: dict):
    """Write the parameter file atomically; return its path."""
    return write_text(path, parameter_file_text(result, metadata))


def summary(result: FitResult, metadata: dict) -> dict:
    """The machine-readable summary (what ``--json`` prints and ``fit_summary.json`` holds)."""
    ident = result.identifiability
    ident = {**ident, "relative_std_error": {k: _number(v) for k, v in ident["relative_std_error"].items()}}
    return {
        "parameters": result.parameters.to_dict(),
        "preload_f0_N": metadata["preload_f0_N"],
        "force_offset_N": metadata["force_offset_N"],
        "intervals": result.intervals,
        "warnings": result.warnings,
        "nrmse": result.nrmse,
        "nrmse_held_out": result.nrmse_held_out,
        "nrmse_fit_motion": result.nrmse_fit_motion,
        "exponent_check": result.exponent,
        "filter_selection": result.filter_selection,
        "motion_lag": result.motion_lag,
        "nrmse_fit_grid": result.nrmse_fast,
        "integration_error_nrmse": result.integration_error,
        "levels": metadata["levels"],
        "identifiability": ident,
        "seconds": result.seconds,
        "source": metadata["source"],
        "driver": metadata["driver"],
        "motion": metadata["motion"],
    }


def write_summary(path, data: dict):
    return write_json(path, data)


def format_summary(result: FitResult, metadata: dict) -> str:
    """The human summary printed by ``mrdesign fit``."""
    p = result.parameters
    ident = result.identifiability
    s = result.seconds
    intervals = result.intervals.get("values", {})
    lines = [
        f"mrdesign fit: {len(result.nrmse)} tests at {len(result.levels)} command level(s), "
        f"{s['total']:.1f} s (per level {s['per_level']:.1f} s, joint {s['joint']:.1f} s, uncertainty "
        f"{s.get('uncertainty', 0.0):.1f} s, check {s['check']:.1f} s)",
        "",
        f"{'parameter':>10}  {'value':>12}  {'unit':<10} {'95 % interval':>27} {'rel. std err':>12} "
        f"{'sensitivity':>11}",
    ]
    shown = [n for n in ident["parameters"] if not n.startswith("constant")]
    for name in shown + ["f0"]:
        value, unit = (p.k1 * p.x0, "N") if name == "f0" else (getattr(p, name), FIELDS[name][0])
        err = ident["relative_std_error"].get(name, float("nan"))
        box = intervals.get(name)
        interval = f"[{box['low']:11.5g}, {box['high']:11.5g}]" if box else f"{'':27}"
        rel = (
            f"{'at bound':>12}"
            if value == 0 and name != "f0"
            else (f"{100 * err:11.1f}%" if math.isfinite(err) else f"{'none':>12}")
        )
        sens = ident["sensitivity_per_percent"].get(name)
        lines.append(
            f"{name:>10}  {value:12.5g}  {unit:<10} {interval:>27} "
            + rel
            + (f" {100 * sens:10.3f}%" if sens is not None else "")
        )
    lines.append(f"{'x0':>10}  {p.x0:12.5g}  {'m':<10} {'= f0/k1':>27}")
    for name in ident["fixed"]:
        lines.append(f"{name:>10}  {getattr(p, name):12.5g}  {FIELDS[name][0]:<10} {'fixed':>27}")
    combinations = ("alpha*z_max(v_min)", "alpha*z_max(v_max)", "F_yield(v_min)", "F_yield(v_max)")
    for name in ("alpha(v_min)", "alpha(v_max)", "c0(v_min)", "c0(v_max)", "c1(v_min)", "c1(v_max)") + combinations:
        if name in intervals:
            box = intervals[name]
            lines.append(f"{name:>18}{box['value']:12.5g}  [{box['low']:11.5g}, {box['high']:11.5g}]")
    lines += [
        "",
        f"intervals: {result.intervals.get('method')}",
        f"f0 = k1*x0 is the accumulator preload; force-sensor offset {metadata['force_offset_N']:g} N "
        f"({metadata['force_offset_note']})",
        "sensitivity: change of the root of the summed squared NRMSE for a 1 % change of the parameter",
        "alpha*z_max [N]: the hysteretic force, z_max = (A/(gamma + beta))^(1/n); the tests identify it, while alpha "
        "alone trades against gamma and beta (judge alpha by it); F_yield [N] = c1*alpha*z_max/(c0 + c1): the "
        "force intercept of the post-yield branch",
        "",
        "level     alpha [N/m]   c0 [N s/m]   c1 [N s/m]  (per-level fit; the laws above are the joint fit)",
    ]
    for lv in result.levels:
        lines.append(f"{lv.voltage:5.3g} V  {lv.values['alpha']:12.5g} {lv.values['c0']:12.5g} {lv.values['c1']:12.5g}")
    worst = max(result.integration_error.values()) if result.integration_error else float("nan")
    lines += [
        "",
        "test NRMSE (RMS error / peak-to-peak force after the settling part, the model driven by the recorded "
        "motion; in brackets with the motion fitted to, on a grid twice as fine as the fit's, whose integration "
        f"error is at most {100 * worst:.2f} %):",
    ]
    motion = {r.name: r.velocity_source for r in result.records}
    for name, e in result.nrmse.items():
        fitted = result.nrmse_fit_motion.get(name, float("nan"))
        lines.append(f"  {name:<32} {100 * e:6.2f} %  ({100 * fitted:.2f} %; motion: {motion.get(name, '?')})")
    if result.nrmse_held_out:
        lines += ["", "held-out NRMSE (not fitted; recorded motion, recorded force):"]
        lines += [f"  {name:<32} {100 * e:6.2f} %" for name, e in result.nrmse_held_out.items()]
    if result.motion_lag.get("reason"):  # the motion channels' lag: removed or not, and the scores that decided
        lines += ["", result.motion_lag["reason"]]
    if result.filter_selection:  # which command-filter form was kept, and the scores that chose it
        lines += ["", result.filter_selection["reason"]]
    lines += ["", "poorly identifiable from these tests:"]
    lines += [f"  {d['parameter']}: {d['reason']}" for d in ident["poorly_identifiable"]] or ["  none"]
    lines += [f"  {k} {v['note']}" for k, v in ident["fixed"].items()]
    if ident["correlated_pairs"]:
        lines += [
            "",
            "strongly correlated (|r| > 0.95): "
            + ", ".join(
                f"{a}/{b} {r['correlation']:+.3f}" for r in ident["correlated_pairs"] for a, b in [r["parameters"]]
            ),
        ]
    if result.warnings:
        lines += [""] + [f"warning: {w}" for w in result.warnings]
    return "\n".join(lines)
