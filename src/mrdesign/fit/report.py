"""Output of an identification: the parameter file (TOML, with metadata) and the summary (text and JSON)."""

from __future__ import annotations

import datetime as _dt
import math

from .. import __version__
from ..damper.boucwen import FIELDS, MODEL_FIELDS
from ..io import write_json, write_text
from .identify import JOINT_NAMES, FitResult


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        value = float(value)
        if not math.isfinite(value):
            return '"nan"' if math.isnan(value) else ('"inf"' if value > 0 else '"-inf"')
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def _toml_table(lines, name, table):
    scalars = {k: v for k, v in table.items() if not isinstance(v, dict)}
    lines.append(f"\n[{name}]")
    lines.extend(f"{_key(k)} = {_toml_value(v)}" for k, v in scalars.items())
    for key, sub in table.items():
        if isinstance(sub, dict):
            _toml_table(lines, f"{name}.{_key(key)}", sub)


def _key(key) -> str:
    key = str(key)
    return key if key.replace("_", "").replace("-", "").isalnum() else _toml_value(key)


def parameter_file_text(result: FitResult, metadata: dict) -> str:
    """The fitted damper as a TOML parameter file that :meth:`BoucWenParameters.from_toml` reads back."""
    p = result.parameters.to_dict()
    lines = ["# Modified Bouc-Wen damper model (Spencer et al., J. Eng. Mech. 123(3) (1997) 230-238),",
             "# identified by mrdesign fit. Units: SI (see the comment on each value).", "", "[parameters]"]
    lines += [f"{k} = {p[k]!r}  # {FIELDS[k][0]}" for k in MODEL_FIELDS]
    lines += ["", "[command]", f"v_min = {p['v_min']!r}  # V", f"v_max = {p['v_max']!r}  # V"]
    _toml_table(lines, "metadata", metadata)
    return "\n".join(lines) + "\n"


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
        "accumulator_force_N": -result.parameters.k1 * result.parameters.x0,
        "fixed": {k: v["note"] for k, v in ident["fixed"].items()},
        "poorly_identifiable": [f"{d['parameter']}: {d['reason']}" for d in ident["poorly_identifiable"]],
        "correlated_pairs": [f"{a}/{b}: {r['correlation']:+.3f}" for r in ident["correlated_pairs"]
                             for a, b in [r["parameters"]]],
        "relative_std_error": {k: _number(v) for k, v in ident["relative_std_error"].items()},
        "levels": {f"{lv.voltage:.6g} V": {**{k: float(v) for k, v in lv.values.items()},
                                           "current_A": lv.current if lv.current is not None else "n/a",
                                           "tests": lv.tests}
                   for lv in result.levels},
        "options": {k: getattr(options, k) for k in ("settle_fraction", "coarse_resolution", "fine_resolution",
                                                     "popsize", "maxiter", "max_nfev", "tolerance", "seed")},
    }


def write_parameter_file(path, result: FitResult, metadata: dict):
    """Write the parameter file atomically; return its path."""
    return write_text(path, parameter_file_text(result, metadata))


def summary(result: FitResult, metadata: dict) -> dict:
    """The machine-readable summary (what ``--json`` prints and ``fit_summary.json`` holds)."""
    ident = result.identifiability
    ident = {**ident, "relative_std_error": {k: _number(v) for k, v in ident["relative_std_error"].items()}}
    return {"parameters": result.parameters.to_dict(), "nrmse": result.nrmse, "nrmse_fast_simulator":
            result.nrmse_fast, "levels": metadata["levels"], "identifiability": ident,
            "seconds": result.seconds, "source": metadata["source"], "driver": metadata["driver"]}


def write_summary(path, data: dict):
    return write_json(path, data)


def format_summary(result: FitResult, metadata: dict) -> str:
    """The human summary printed by ``mrdesign fit``."""
    p = result.parameters
    ident = result.identifiability
    lines = [f"mrdesign fit: {len(result.nrmse)} tests at {len(result.levels)} command level(s), "
             f"{result.seconds['total']:.1f} s (per level {result.seconds['per_level']:.1f} s, joint "
             f"{result.seconds['joint']:.1f} s, check {result.seconds['check']:.1f} s)", "",
             f"{'parameter':>9}  {'value':>12}  {'unit':<10} {'rel. std err':>12} {'sensitivity':>12}"]
    for name in JOINT_NAMES:
        value, unit = (-p.k1 * p.x0, "N") if name == "f0" else (getattr(p, name), FIELDS[name][0])
        err = ident["relative_std_error"][name]
        shown = f"{'at bound':>12}" if value == 0 else (f"{100 * err:11.1f}%" if math.isfinite(err) else
                                                           f"{'none':>12}")
        lines.append(f"{name:>9}  {value:12.5g}  {unit:<10} " + shown
                     + f" {100 * ident['sensitivity_per_percent'][name]:11.3f}%")
    lines.append(f"{'x0':>9}  {p.x0:12.5g}  {'m':<10} {'= -f0/k1':>12}")
    for name in ("A", "n", "eta"):
        lines.append(f"{name:>9}  {getattr(p, name):12.5g}  {FIELDS[name][0]:<10} {'fixed':>12}")
    lines += ["", "f0 = -k1*x0 is the constant accumulator force; sensitivity: change of the root of the summed "
              "squared NRMSE for a 1 % change of the parameter", "", "level     alpha [N/m]   c0 [N s/m]   "
              "c1 [N s/m]  (per-level fit; the laws above are the joint fit)"]
    for lv in result.levels:
        lines.append(f"{lv.voltage:5.3g} V  {lv.values['alpha']:12.5g} {lv.values['c0']:12.5g} "
                     f"{lv.values['c1']:12.5g}")
    lines += ["", "test NRMSE (RMS error / peak-to-peak force, LSODA simulation at the data samples):"]
    lines += [f"  {name:<32} {100 * e:6.2f} %" for name, e in result.nrmse.items()]
    lines += ["", "poorly identifiable from these tests:"]
    lines += [f"  {d['parameter']}: {d['reason']}" for d in ident["poorly_identifiable"]] or ["  none"]
    lines += [f"  {k} {v['note']}" for k, v in ident["fixed"].items()]
    if ident["correlated_pairs"]:
        lines += ["", "strongly correlated (|r| > 0.95): " + ", ".join(
            f"{a}/{b} {r['correlation']:+.3f}" for r in ident["correlated_pairs"] for a, b in [r["parameters"]])]
    return "\n".join(lines)
