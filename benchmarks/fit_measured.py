"""The default fit on measured MR-damper records, scored by an independent implementation of the model (issue 22).

Give it one or more measured broadband records (not shipped: never commit data you may not redistribute). The
first is fitted by ``mrdesign fit --data`` with default options and its last ``--holdout`` part held out; the
others are held out whole (``--holdout-tests``). The fitted parameter file is then scored by an independent
implementation of the modified Bouc-Wen model of Spencer et al. (1997), ``tests/spencer_reference.py`` (it
imports nothing from mrdesign; a compiled RK4 checked against scipy's LSODA): driven by the recorded x and ẋ (the
record's velocity column, else the cubic 11-sample Savitzky-Golay derivative of x) and the recorded command
clipped to the driver's range, all linear between the samples, the motion re-timed by the lag of the motion
channels the fit removed (``motion_lag_s`` in the file's metadata: x(t + lag), ẋ(t + lag), cubic splines). NRMSE = RMS(model - measured) / peak-to-peak
measured, as issue 22 measures it (after the first 0.5 s of a record; a held-out tail from its split time, the
model state carried through the part before it). Scored too: the published parameter set of the damper
(``--published spencer1997``: Spencer et al. 1997 Table 1, the damper of the NEES records below).

Readable formats: a mrdesign test table (``test, t_s, x_m, F_N, V_V ...``, any of its unit suffixes), or the
converted files of the NEES white-noise characterisation tests of Spencer and Dyke's prototype damper
(S.J. Dyke, "Prototype MR damper characterization tests using white noise", NEES-2012-1158, DesignSafe-CI,
doi:10.4231/D3V11VM6X): columns ``t`` [s], ``D`` [cm], ``F`` [N], ``Y`` (command) [V], ``V`` [cm/s], ``A``.
Samples where the force sits at a flat top (a saturated load cell, within 0.05 % of the record's extreme for
more than ``SATURATION_RUN`` samples in a row) are left out of the independent score and reported, and so are
the samples with the piston against an end stop (`stroke_end_contact`: the rule mrdesign.fit.faults states,
written out again here on the record's own velocity channel).

    python benchmarks/fit_measured.py ranran_50_converted.csv ransim_u_converted.csv [--holdout 0.5]
        [--fit-args "--motion as-recorded"] [--no-velocity] [--uniform-clock] [--parameters FILE] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.interpolate import CubicSpline
from scipy.signal import savgol_filter

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from spencer_reference import PUBLISHED, model_force  # noqa: E402

SCORED_FROM_S = 0.5  # issue 22: the first 0.5 s of a record (the model's start from rest) are not scored
SATURATION_RUN = 20  # samples in a row at a flat top make a saturated stretch
WORST_WINDOW_S = 0.5  # [s] the residual probe's window: the held-out stretch holding the most squared residual
V_RANGE = (0.0, 2.25)  # the driver's nominal command range [V] (Spencer et al. 1997)


# ---------------------------------------------------------------------------------------------------- records
def read_record(path: Path, use_velocity: bool, uniform_clock: bool = False) -> pd.DataFrame:
    """A measured record as a mrdesign test table in SI (``test`` = the file's stem).

    ``uniform_clock``: the times replaced by a uniform grid over the same span (the NEES converted files print t
    with five significant digits, so above 10 s the intervals read 0.3 or 0.4 ms at a 3004.8 Hz clock)."""
    raw = pd.read_csv(path)
    raw = raw.loc[:, [c for c in raw.columns if not str(c).startswith("Unnamed")]]
    name = path.stem.replace("_converted", "")
    if {"t", "D", "F", "Y"} <= set(raw.columns):  # NEES-2012-1158 converted: D [cm], V [cm/s], F [N], Y [V]
        table = pd.DataFrame(
            {
                "test": name,
                "t_s": raw["t"].to_numpy(float),
                "x_m": 1e-2 * raw["D"].to_numpy(float),
                "F_N": raw["F"].to_numpy(float),
                "V_V": raw["Y"].to_numpy(float),
            }
        )
        if use_velocity and "V" in raw.columns:
            table["xdot_m_s"] = 1e-2 * raw["V"].to_numpy(float)
        if uniform_clock:
            t = table["t_s"].to_numpy()
            table["t_s"] = np.linspace(t[0], t[-1], t.size)
        return table
    if "test" in raw.columns:  # already a mrdesign table; its unit suffixes are mrdesign's business
        return raw.assign(test=raw["test"].astype(str))
    raise SystemExit(f"{path}: neither a mrdesign test table nor a NEES-2012-1158 converted record")


def si_columns(table: pd.DataFrame) -> dict:
    """t [s], x [m], ẋ [m/s] (recorded, or the mrdesign definition when absent), F [N], v [V] of one test."""
    scale = {"t_s": 1, "t_ms": 1e-3, "x_m": 1, "x_cm": 1e-2, "x_mm": 1e-3, "F_N": 1, "F_kN": 1e3}
    scale |= {"V_V": 1, "V_mV": 1e-3, "xdot_m_s": 1, "xdot_cm_s": 1e-2, "xdot_mm_s": 1e-3}
    got = {}
    for col, factor in scale.items():
        if col in table.columns:
            got[col.split("_")[0]] = factor * table[col].to_numpy(float)
    t = got["t"]
    if "xdot" not in got:
        got["xdot"] = savgol_filter(got["x"], 11, 3, deriv=1, delta=float(np.mean(np.diff(t))))
    got["V"] = np.clip(got["V"], *V_RANGE)
    return got


def saturated(force) -> np.ndarray:
    """Samples in flat tops at the record's extremes (a load cell at its full scale)."""
    bad = np.zeros(force.size, bool)
    for extreme in (force.max(), force.min()):
        at = np.abs(force - extreme) <= 5e-4 * np.ptp(force)
        edges = np.flatnonzero(np.diff(np.r_[0, at.astype(int), 0]))
        for a, b in zip(edges[::2], edges[1::2]):
            if b - a >= SATURATION_RUN:
                bad[a:b] = True
    return bad


def accelerometer_lead(path: Path):
    """How much the displacement channel lags the accelerometer of a NEES record [s], by no damper model: the lag
    that maximises the correlation of the ``A`` column with the second derivative of ``D`` (cubic Savitzky-Golay,
    31 samples), to a fraction of a sample (a parabola through the peak); None for other files."""
    raw = pd.read_csv(path)
    if not {"t", "D", "A"} <= set(raw.columns):
        return None
    t, d, a = (raw[c].to_numpy(float) for c in ("t", "D", "A"))
    dt = (t[-1] - t[0]) / (t.size - 1)
    dd = savgol_filter(d, 31, 3, deriv=2, delta=dt)
    a, dd = (a - a.mean()) / a.std(), (dd - dd.mean()) / dd.std()
    lags = np.arange(-30, 31)
    corr = np.array([np.mean(dd[30 + k : dd.size - 30 + k] * a[30 : a.size - 30]) for k in lags])
    i = int(np.argmax(corr))
    shift = (
        0.5 * (corr[i - 1] - corr[i + 1]) / (corr[i - 1] - 2 * corr[i] + corr[i + 1]) if 0 < i < lags.size - 1 else 0
    )
    return float((lags[i] + shift) * dt), float(corr[i])


STROKE_END_BAND = 0.05  # share of the x range at either end of a record where an end stop can hold the piston
CONTACT_FACTOR = 1.5  # a stop's force: over this many times the damper's force envelope at that speed
CONTACT_SAMPLES = 5  # ... at this many samples of a run at the stroke's end, at least


def stroke_end_contact(x, xdot, force, usable) -> np.ndarray:
    """Samples with the piston against an end stop: the runs of samples within ``STROKE_END_BAND`` of the x range
    from the record's largest (or smallest) x holding ``CONTACT_SAMPLES`` samples whose |F| exceeds
    ``CONTACT_FACTOR`` times the damper's force envelope at their speed |ẋ|. The envelope is a Bingham line
    F_y + c |ẋ| from the ``usable`` samples away from both ends: in 20 speed bins of equal counts the 99th
    percentile of |F|, c the least-squares slope over the faster 10 bins, F_y the least intercept that keeps
    every bin under the line."""
    span = np.ptp(x[usable])
    top, bottom = x >= x[usable].max() - STROKE_END_BAND * span, x <= x[usable].min() + STROKE_END_BAND * span
    inner = usable & ~top & ~bottom
    speed = np.abs(xdot)
    groups = np.array_split(np.flatnonzero(inner)[np.argsort(speed[inner])], 20)
    middle = np.array([np.median(speed[g]) for g in groups])
    level = np.array([np.percentile(np.abs(force[g]), 99.0) for g in groups])
    slope = max(np.polyfit(middle[10:], level[10:], 1)[0], 0.0)
    beyond = usable & (np.abs(force) > CONTACT_FACTOR * (np.max(level - slope * middle) + slope * speed))
    contact = np.zeros(force.size, bool)
    for end in (top, bottom):
        edges = np.flatnonzero(np.diff(np.r_[0, end.astype(int), 0]))
        for a, b in zip(edges[::2], edges[1::2]):
            if beyond[a:b].sum() >= CONTACT_SAMPLES:
                contact[a:b] = True
    return contact


def spans(t, mask) -> str:
    """The runs of ``mask`` as time spans [s], as text."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return ", ".join(f"{t[a]:.3f}-{t[b - 1]:.3f} s" for a, b in zip(edges[::2], edges[1::2])) or "none"


# ------------------------------------------------------------------------------------------------------- fit
def fitted_parameters(path: Path) -> dict:
    """The model of a mrdesign parameter file, in this scorer's terms (``motion_lag_s``: the lag of the motion
    channels the fit removed, from its metadata; 0 if none)."""
    data = tomllib.loads(path.read_text())
    p = {k: float(v) for k, v in data["parameters"].items() if isinstance(v, (int, float))}
    p["motion_lag_s"] = float(data.get("metadata", {}).get("motion_lag_s", 0.0))
    return p


def damper(p: dict) -> dict:
    """The damper model's parameters of a set (without the record's motion lag)."""
    return {k: v for k, v in p.items() if k != "motion_lag_s"}


def retime(cols: dict, lag: float) -> dict:
    """The record with x and ẋ moved ``lag`` [s] earlier: x(t + lag), ẋ(t + lag) (scipy's not-a-knot cubic
    spline of each; held at the last sample past the end)."""
    if not lag:
        return cols
    t = cols["t"]
    at = np.clip(t + lag, t[0], t[-1])
    return {**cols, "x": CubicSpline(t, cols["x"])(at), "xdot": CubicSpline(t, cols["xdot"])(at)}


def run_fit(table: pd.DataFrame, held_tests, holdout: float, extra, tmp: Path):
    tmp.mkdir(parents=True, exist_ok=True)
    data = tmp / "records.csv"
    table.to_csv(data, index=False)
    out = tmp / "fit" / "damper.toml"
    argv = [sys.executable, "-m", "mrdesign", "fit", "--data", str(data), "--out", str(out), "--no-figures", "--json"]
    if holdout > 0:
        argv += ["--holdout", f"{holdout:g}"]
    if held_tests:
        argv += ["--holdout-tests", ",".join(held_tests)]
    argv += list(extra)
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    start = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"mrdesign fit failed ({proc.returncode}): {proc.stderr.strip()[-2000:]}")
    summary = json.loads(proc.stdout)
    written = out.with_name(f"{out.stem}_summary.json")  # the full summary: the filter candidates and their scores
    if written.exists():
        full = json.loads(written.read_text())
        summary["filter_selection"] = full.get("filter_selection", {})
        summary["motion_lag"] = full.get("motion_lag", {})
    return summary, out, wall


PRINTED_WINDOW = "held out, after its first 10 % (the printed window)"


def windows(t, t_split, settle=0.1):
    """The scored windows of one record: its fitted part and held-out tail, or all of it (t_split None) after
    0.5 s and after the fit's settling part ``settle`` of its duration (where mrdesign scores a held-out test)."""
    start = t >= t[0] + SCORED_FROM_S
    if t_split is None:
        return {"held out (whole record)": start, PRINTED_WINDOW: t >= t[0] + settle * (t[-1] - t[0])}
    return {"fitted part": start & (t <= t_split), "held-out part": t > t_split}


def residual_probes(p: dict, records: dict, fitted_name: str, t_split) -> list:
    """Where the model of ``p`` misses, as lines of text: the share of the squared residual in the first
    milliseconds after a command switch, and the held-out NRMSE after adding an inertia term m ẍ whose mass is
    least-squares fitted to the residual of the fitted part only (ẍ: cubic Savitzky-Golay, 21 samples), a force
    the modified Bouc-Wen model lacks (the moving mass between load cell and fluid, or the fluid's inertia: Yang
    et al., J. Eng. Mech. 130(9) (2004) 1107-1114). Also the 0.5 s of each held-out window that holds the most
    squared residual (an event no damper model follows, e.g. the piston at its stroke end) and the NRMSE without
    it: a short event with large forces raises the peak-to-peak normaliser and can flatter the NRMSE."""
    lines, residuals, accel = [], {}, {}
    records = {name: retime(c, p.get("motion_lag_s", 0.0)) for name, c in records.items()}
    for name, c in records.items():
        residuals[name] = c["F"] - model_force(damper(p), c["t"], c["x"], c["xdot"], c["V"])
        accel[name] = savgol_filter(c["x"], 21, 3, deriv=2, delta=float(np.mean(np.diff(c["t"]))))
        on = c["V"] > 0.5 * V_RANGE[1]
        switches = c["t"][1:][on[1:] != on[:-1]]
        since = c["t"] - switches[np.clip(np.searchsorted(switches, c["t"], "right") - 1, 0, None)]
        since[c["t"] < switches[0]] = np.inf
        keep = (c["t"] >= c["t"][0] + SCORED_FROM_S) & ~c["left_out"]
        sse = residuals[name][keep] ** 2
        early = since[keep] < 0.015
        lines.append(
            f"{name}: {100 * early.mean():.0f} % of the samples lie within 15 ms of a command switch "
            f"({len(switches) / (c['t'][-1] - c['t'][0]):.0f} switches/s) and hold {100 * sse[early].sum() / sse.sum():.0f} % "
            f"of the squared residual"
        )
    c = records[fitted_name]
    part = (c["t"] >= c["t"][0] + SCORED_FROM_S) & (c["t"] <= (t_split if t_split is not None else np.inf))
    a, r = accel[fitted_name][part], residuals[fitted_name][part]
    mass = float(a @ (r - r.mean()) / (a @ a))
    for name, c2 in records.items():
        after = c2["t"] > t_split if name == fitted_name and t_split is not None else c2["t"] >= c2["t"][0] + 0.5
        if name == fitted_name and t_split is None:
            continue
        m = after & ~c2["left_out"]
        before, with_mass = residuals[name][m], residuals[name][m] - mass * accel[name][m]
        lines.append(
            f"{name} (held out): NRMSE {100 * np.sqrt(np.mean(before**2)) / np.ptp(c2['F'][m]):.2f} % -> "
            f"{100 * np.sqrt(np.mean(with_mass**2)) / np.ptp(c2['F'][m]):.2f} % with an inertia term m = {mass:.2f} kg "
            "fitted to the residual of the fitted part"
        )
        tt, sq = c2["t"][m], before**2
        first = np.searchsorted(tt, tt + WORST_WINDOW_S)  # the window [tt[i], tt[i] + 0.5 s) ends before first[i]
        cumulative = np.r_[0.0, np.cumsum(sq)]
        i = int(np.argmax(cumulative[first] - cumulative[: tt.size]))
        rest = np.ones(tt.size, bool)
        rest[i : first[i]] = False
        x_in = c2["x"][m][i : first[i]]
        lines.append(
            f"{name} (held out): its worst {WORST_WINDOW_S} s, {tt[i]:.2f}..{tt[first[i] - 1]:.2f} s (x "
            f"{1e3 * x_in.min():.1f}..{1e3 * x_in.max():.1f} mm, F {c2['F'][m][i : first[i]].min():.0f}.."
            f"{c2['F'][m][i : first[i]].max():.0f} N), holds {100 * sq[~rest].sum() / sq.sum():.0f} % of the squared "
            f"residual; NRMSE without it {100 * np.sqrt(np.mean(before[rest] ** 2)) / np.ptp(c2['F'][m][rest]):.2f} %"
        )
    return lines


def score_sets(sets: dict, records: dict, splits: dict) -> dict:
    """NRMSE of every parameter set on every window of every record (independent model), with the force zero as
    the file has it and with each record's own (its mean residual removed: a load cell re-zeroed per record, as
    the fit's per-test force constants allow)."""
    scores = {"as written": {}, "offset-free": {}}
    for label, p in sets.items():
        for name, cols in records.items():
            cols = retime(cols, p.get("motion_lag_s", 0.0))
            model = model_force(damper(p), cols["t"], cols["x"], cols["xdot"], cols["V"])
            ok = ~cols["left_out"]
            for window, mask in windows(cols["t"], splits.get(name)).items():
                m = mask & ok
                err = model[m] - cols["F"][m]
                for kind, e in (("as written", err), ("offset-free", err - err.mean())):
                    scores[kind][(label, name, window)] = float(np.sqrt(np.mean(e**2)) / np.ptp(cols["F"][m]))
    return scores


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("records", nargs="+", type=Path, help="measured records; the first is fitted")
    parser.add_argument("--holdout", type=float, default=0.5, help="held-out tail of the fitted record [-]")
    parser.add_argument("--fit-args", default="", help="extra mrdesign fit options, e.g. '--motion as-recorded'")
    parser.add_argument("--no-velocity", action="store_true", help="drop a recorded velocity column")
    parser.add_argument("--uniform-clock", action="store_true", help="NEES files: times on a uniform grid")
    parser.add_argument("--published", default="spencer1997", choices=sorted(PUBLISHED))
    parser.add_argument("--parameters", type=Path, default=None, help="score this parameter file, no fit")
    parser.add_argument("--json", type=Path, default=None, help="write every figure here")
    args = parser.parse_args()

    tables = [read_record(p, not args.no_velocity, args.uniform_clock) for p in args.records]
    table = pd.concat(tables, ignore_index=True)
    names = list(dict.fromkeys(table["test"]))
    fitted_name, others = names[0], names[1:]
    records = {n: si_columns(table[table["test"] == n]) for n in names}
    for n, cols in records.items():  # the samples the independent score leaves out, on the record as recorded
        sat = saturated(cols["F"])
        contact = stroke_end_contact(cols["x"], cols["xdot"], cols["F"], ~sat)
        cols["left_out"] = sat | contact
        print(
            f"{n}: {cols['t'].size} samples, {cols['t'][-1] - cols['t'][0]:.2f} s, x {1e3 * cols['x'].min():.2f}.."
            f"{1e3 * cols['x'].max():.2f} mm, F {cols['F'].min():.0f}..{cols['F'].max():.0f} N, left out of the "
            f"independent score: saturated force {int(sat.sum())} samples, stroke-end contact {int(contact.sum())} "
            f"({spans(cols['t'], contact)}), together {int(cols['left_out'].sum())}"
        )
    for path in args.records:
        lead = accelerometer_lead(path)
        if lead is not None:
            print(
                f"{path.stem}: the displacement channel lags the accelerometer by {1e3 * lead[0]:.2f} ms "
                f"(correlation {lead[1]:.2f} of A with the second derivative of D; no damper model)"
            )
    if args.parameters is not None:  # a fit made before: its summary beside it, if any
        summary_path = args.parameters.with_name(args.parameters.stem + "_summary.json")
        summary = json.loads(summary_path.read_text()) if summary_path.exists() else {"seconds": {}}
        fitted, parameter_text, wall = fitted_parameters(args.parameters), args.parameters.read_text(), 0.0
    else:
        with tempfile.TemporaryDirectory() as tmp:
            summary, path, wall = run_fit(table, others, args.holdout, shlex.split(args.fit_args), Path(tmp))
            fitted, parameter_text = fitted_parameters(path), path.read_text()
    t_fit = records[fitted_name]["t"]
    splits = {fitted_name: float(t_fit[0] + (1 - args.holdout) * (t_fit[-1] - t_fit[0]))} if args.holdout else {}
    sets = {"default fit": fitted, f"published ({args.published})": PUBLISHED[args.published]}
    if fitted["motion_lag_s"]:  # what a scorer that ignores the lag would see
        sets["default fit, channels as recorded"] = {**fitted, "motion_lag_s": 0.0}
    print(f"mrdesign fit {args.fit_args or '(default options)'}: {wall:.1f} s wall, fit {summary['seconds']}")
    print(f"printed NRMSE (fitted part): {summary.get('nrmse')}")
    print(f"printed held-out NRMSE: {summary.get('nrmse_held_out')}")
    faults = [w for w in summary.get("warnings", []) if "found and excluded from the fit" in w]
    print("the fit's exclusions:", "\n  ".join([""] + faults) if faults else "none reported")
    print("fitted:", {k: f"{v:.4g}" for k, v in fitted.items()})
    if summary.get("motion_lag", {}).get("reason"):
        print(f"\n{summary['motion_lag']['reason']}")
        print("lag profile (fit NRMSE):", summary["motion_lag"].get("profile_nrmse"))
    selection = summary.get("filter_selection") or {}
    if selection:
        print(f"\n{selection['reason']}")
        print("| command filter | parameters | held-out NRMSE (mean, printed) | BIC |\n| --- | --- | --- | --- |")
        for form, entry in selection["candidates"].items():
            held = entry.get("held_out_nrmse")
            print(
                f"| {form}{' (chosen)' if form == selection['chosen'] else ''} | {entry['parameters']} | "
                + (f"{100 * held:.2f} %" if held is not None else "-")
                + f" | {entry['bic']:.6g} |"
            )
    results = {}
    for kind, scores in score_sets(sets, records, splits).items():
        results[kind] = {" | ".join(k): v for k, v in scores.items()}
        head = "force zero: " + (
            "each record's own (mean residual removed)" if kind == "offset-free" else "as in the file"
        )
        print(f"\nindependent NRMSE, {head}")
        print("| parameters | record | window | NRMSE |\n| --- | --- | --- | --- |")
        for (label, name, window), v in scores.items():
            print(f"| {label} | {name} | {window} | {100 * v:.2f} % |")
    print("\nwhere the fitted model misses:")
    probes = residual_probes(fitted, records, fitted_name, splits.get(fitted_name))
    print("\n".join(probes))
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "records": [str(p) for p in args.records],
                    "fit_args": args.fit_args,
                    "wall_s": wall,
                    "printed": {"nrmse": summary.get("nrmse"), "held_out": summary.get("nrmse_held_out")},
                    "filter_selection": selection,
                    "fitted": fitted,
                    "independent": results,
                    "probes": probes,
                    "parameter_file": parameter_text,
                },
                indent=2,
            )
            + "\n"
        )


if __name__ == "__main__":
    main()
