"""The motion-channel lag search (mrdesign.fit.skew, issue 22) on cases it was not designed on.

The search was designed on one case: a broadband record of Spencer et al.'s (1997, Table 1) damper from the
independent model, 1 ms lag of the x channel, 3 kHz, 1 % force noise. Here every case is a pair of records
from the independent generators (``tests/lab_generator.py``: ``sines_record`` through
``tests/spencer_reference.py``, which import nothing from mrdesign), ``rec1`` fitted and ``rec2`` held out, with
default options through the command line, ``mrdesign fit --data FILE --holdout-tests rec2`` (in process):

- the lag of the x channel: 0, +0.3, +1, +2.5, +4 ms and -0.7 ms (the force channel later than the motion);
- with 1 ms: the sample rate 1 kHz and 5 kHz; the force noise 0.5 % and 3 %; 5 um displacement noise;
- with 1 ms: a small damper (Spencer's alpha, c0, c1, k0 times 0.3, n = 1.5, gamma/beta = 1/3 at Spencer's
  z_max: fitted with mrdesign's default n = 2) and a slew-limited command filter (eta 300 1/s, 250 V/s);
- a periodic programme (four constant-command sine tests fitted, one at another frequency, amplitude and
  command held out, 5 um displacement noise and 1 um quantisation) of 3 cycles per test with no lag and with
  1 ms: the lag is not searched there by design; and of 2 cycles per test, with no lag and with 1 ms.

Every fitted parameter file is scored on the held-out record by the independent model
(``spencer_reference.model_force``, or its LSODA integration where a fitted set is too stiff for the
fixed-step RK4 to settle) driven by the recorded x re-timed by the file's ``motion_lag_s``, x(t + lag),
and its Savitzky-Golay derivative (cubic, 11 samples, as mrdesign derives a velocity), both by cubic splines of
the samples, and the recorded command, with the file's preload; NRMSE = RMS(model - measured) / peak-to-peak
measured, after the first 10 % of the record and where t + lag lies inside it, as mrdesign prints it. The floor is
the generator's own parameters scored the same way with the true lag. The identified combinations are alpha z_max
(z_max = (A / (gamma + beta))^(1/n)), c0 and c1 at 0 and 2.25 V, against the generator's.

Flags: the lag the file applies wrong by more than 0.1 ms; a lag kept on lag-free data; the held-out NRMSE above
1.2 times the floor.

    python benchmarks/fit_lag.py [--duration 1.5] [--cases NAME,NAME] [--json PATH]

Cases run one after another (each fit uses the machine's cores); wall times include the first case's compiles.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.interpolate import CubicSpline
from scipy.signal import savgol_filter

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import lab_generator as lab  # noqa: E402
import spencer_reference  # noqa: E402

TRUE = lab.SPENCER_SI
V_ENDS = (0.0, 2.25)  # [V] the commands of the records: the ends of the laws
SETTLE = 0.1  # the part of a record mrdesign leaves out of its score
LAG_TOLERANCE_S = 0.1e-3
FLOOR_FACTOR = 1.2


def _small_damper() -> dict:
    """Spencer's set with the force terms times 0.3 and n = 1.5, gamma/beta = 1/3, z_max kept (as the
    small damper of benchmarks/fit_coverage.py and the n = 1.5 damper of tests/test_fit_lab.py)."""
    z_max = (TRUE["A"] / (TRUE["gamma"] + TRUE["beta"])) ** 0.5
    total = TRUE["A"] / z_max**1.5  # gamma + beta with n = 1.5 and the same z_max
    scaled = {k: 0.3 * TRUE[k] for k in ("alpha_a", "alpha_b", "c0a", "c0b", "c1a", "c1b", "k0")}
    return {**TRUE, **scaled, "n": 1.5, "gamma": 0.25 * total, "beta": 0.75 * total}


SMALL = _small_damper()
SLEW = {**TRUE, "eta": 300.0, "slew_rate": 250.0}  # tests/test_fit_real.py's slew-limited driver


@dataclass(frozen=True)
class Case:
    name: str
    lag_s: float = 1.0e-3
    rate: float = 3000.0
    noise: float = 0.01  # force noise, RMS over the noise-free force's peak-to-peak
    x_noise: float = 0.0  # [m] RMS displacement noise
    x_quantum: float = 0.0  # [m] displacement quantisation
    cycles: float = 0.0  # the periodic programme's cycles per test; 0: the broadband pair of records
    truth: dict = field(default_factory=lambda: TRUE)


PERIODIC_SENSORS = {"x_noise": 5e-6, "x_quantum": 1e-6}  # lab_generator.Sensors' displacement channel
CASES = [
    Case("lag 0", lag_s=0.0),
    Case("lag +0.3 ms", lag_s=0.3e-3),
    Case("lag +1 ms (designed on)"),
    Case("lag +2.5 ms", lag_s=2.5e-3),
    Case("lag +4 ms", lag_s=4e-3),
    Case("lag -0.7 ms", lag_s=-0.7e-3),
    Case("1 kHz", rate=1000.0),
    Case("1 kHz, lag 0", rate=1000.0, lag_s=0.0),
    Case("5 kHz", rate=5000.0),
    Case("force noise 0.5 %", noise=0.005),
    Case("force noise 3 %", noise=0.03),
    Case("x noise 5 um", x_noise=5e-6),
    Case("small damper, n 1.5", truth=SMALL),
    Case("slew-limited filter", truth=SLEW),
    Case("periodic 3 cycles, lag 0", lag_s=0.0, **PERIODIC_SENSORS, cycles=3.0),
    Case("periodic 3 cycles, lag +1 ms", **PERIODIC_SENSORS, cycles=3.0),
    Case("periodic 2 cycles, lag 0", lag_s=0.0, **PERIODIC_SENSORS, cycles=2.0),
    Case("periodic 2 cycles, lag +1 ms", **PERIODIC_SENSORS, cycles=2.0),
]


def periodic_programme(cycles: float) -> list:
    """Constant commands at both ends x two sines (benchmarks/fit_coverage.py's "sines"), faded in over their first
    half cycle, and a held-out test ``rec2`` at another frequency, amplitude and command."""
    tests = [lab.LabTest(f"{v:g}V_{f:g}Hz", f, a, v, cycles) for v in V_ENDS for f, a in ((2.5, 0.010), (5.0, 0.005))]
    return tests + [lab.LabTest("rec2", 3.5, 0.0075, 1.125, cycles)]


def periodic_record(test: lab.LabTest, case: Case, rng) -> pd.DataFrame:
    """One sine test of the independent model (spencer_reference, exact motion), x recorded ``lag`` late."""
    t = np.arange(0.0, test.duration, 1.0 / case.rate)
    x, xdot = test.motion(t)
    v = test.command(t)
    force = spencer_reference.model_force(case.truth, t, x, xdot, v)
    force = force + case.noise * np.ptp(force) * rng.standard_normal(t.size)
    x_recorded = test.motion(t - case.lag_s)[0] if case.lag_s else x
    return pd.DataFrame({"test": test.name, "t_s": t, "x_m": x_recorded, "F_N": force, "V_V": v})


def records(case: Case, duration: float) -> pd.DataFrame:
    """The case's table: rec1 (or the periodic tests) to fit, rec2 to hold out."""
    if case.cycles:
        rng = np.random.default_rng(5)
        frames = [periodic_record(test, case, rng) for test in periodic_programme(case.cycles)]
    else:
        frames = [lab.sines_record(case.truth, s, duration, case.rate, case.lag_s, case.noise) for s in (1, 2)]
    table = pd.concat(frames, ignore_index=True)
    if case.x_noise:
        table["x_m"] += np.random.default_rng(9).normal(0.0, case.x_noise, len(table))
    if case.x_quantum:
        table["x_m"] = case.x_quantum * np.round(table["x_m"] / case.x_quantum)
    return table


def independent_nrmse(p: dict, rows: pd.DataFrame, lag_s: float) -> float:
    """NRMSE of the parameter set ``p`` on one record, its x re-timed by ``lag_s`` (see the module docstring)."""
    t, x, force, v = (rows[c].to_numpy() for c in ("t_s", "x_m", "F_N", "V_V"))
    xdot = savgol_filter(x, 11, 3, deriv=1, delta=float(np.mean(np.diff(t))))
    at = np.clip(t + lag_s, t[0], t[-1])
    inputs = (t, CubicSpline(t, x)(at), CubicSpline(t, xdot)(at), v)
    try:
        model = spencer_reference.model_force(p, *inputs)
    except RuntimeError:  # a stiff parameter set the fixed-step RK4 does not settle on: scipy's LSODA instead
        model = spencer_reference.model_force_scipy(p, *inputs)
    keep = (t >= t[0] + SETTLE * (t[-1] - t[0])) & (t + lag_s >= t[0]) & (t + lag_s <= t[-1])
    return float(np.sqrt(np.mean((model[keep] - force[keep]) ** 2)) / np.ptp(force[keep]))


def combinations(p: dict) -> dict:
    """alpha z_max, c0 and c1 at both ends of the command [N, N s/m]."""
    out = {}
    for v in V_ENDS:
        out[f"alpha*z_max({v:g} V)"] = spencer_reference.hysteretic_force(p, v)
        out[f"c0({v:g} V)"] = p["c0a"] + p["c0b"] * v
        out[f"c1({v:g} V)"] = p["c1a"] + p["c1b"] * v
    return out


def run_case(case: Case, duration: float, folder: Path) -> dict:
    from mrdesign.cli import main

    table = records(case, duration)
    data = folder / "records.csv"
    table.to_csv(data, index=False)
    out = folder / "damper.toml"
    argv = ["fit", "--data", str(data), "--holdout-tests", "rec2", "--out", str(out), "--no-figures", "--quiet"]
    start = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()) as err:
        try:
            code = main(argv)
        except Exception as exc:  # noqa: BLE001  a crash is a result here: say it and go on
            code, crash = 1, f"crashed: {type(exc).__name__}: {exc}"
        else:
            crash = ""
    wall = time.perf_counter() - start
    if code != 0:
        message = crash or err.getvalue().strip().splitlines()[-1]
        return {"case": case.name, "error": message, "wall_s": wall, "flags": [message]}
    data_out = tomllib.loads(out.read_text())
    meta = data_out["metadata"]
    p = {k: float(v) for k, v in data_out["parameters"].items()}
    held = table[table.test == "rec2"]
    lag_file = float(meta["motion_lag_s"])
    truth_comb, fit_comb = combinations(case.truth), combinations(p)
    errors = {k: fit_comb[k] / truth_comb[k] - 1.0 for k in truth_comb}
    row = {
        "case": case.name,
        "lag_true_s": case.lag_s,
        "lag_identified_s": meta["motion_lag"].get("identified_s"),
        "lag_file_s": lag_file,
        "lag_how": "not searched" if meta["motion_lag"].get("how", "").startswith("not") else meta["motion_lag"]["how"],
        "lag_profile": meta["motion_lag"].get("profile_nrmse"),
        "held_out_printed": float(next(iter(meta["nrmse_held_out"].values()))),
        "held_out_independent": independent_nrmse(p, held, lag_file),
        "floor": independent_nrmse(case.truth, held, case.lag_s),
        "relative_errors": errors,
        "motion": sorted(set(meta.get("motion", {}).values())),
        "filter": p.get("slew_rate") and "slew-limited" or ("eta_fall" in p and "asymmetric" or "symmetric"),
        "eta": p["eta"],
        "eta_fall": p.get("eta_fall"),
        "slew_rate": p.get("slew_rate"),
        "warnings": meta.get("warnings", []),
        "nrmse_fitted_printed": meta.get("nrmse", {}),
        "integration_error_nrmse": meta.get("integration_error_nrmse", {}),
        "wall_s": wall,
    }
    if case.cycles and case.lag_s:  # what the lag did: the held-out record scored as if the lag were known
        row["held_out_independent_with_true_lag"] = independent_nrmse(p, held, case.lag_s)
    flags = []
    if abs(lag_file - case.lag_s) > LAG_TOLERANCE_S:
        flags.append(f"lag off by {1e3 * (lag_file - case.lag_s):+.2f} ms")
    if case.lag_s == 0.0 and lag_file != 0.0:
        flags.append("a lag kept on lag-free data")
    if row["held_out_independent"] > FLOOR_FACTOR * row["floor"]:
        flags.append(f"held out {row['held_out_independent'] / row['floor']:.2f} x floor")
    row["flags"] = flags
    return row


SEARCH = {"identified": "kept", "identified, not kept": "not kept"}


def ms(value) -> str:
    return "-" if value is None else f"{1e3 * value:+.2f}"


def pair(errors: dict, name: str) -> str:
    """The relative errors of one combination at both ends of the command."""
    return " / ".join(f"{100 * errors[f'{name}({v:g} V)']:+.1f} %" for v in V_ENDS)


def table_lines(rows) -> list:
    lines = [
        "| case | lag true [ms] | identified [ms] | in the file [ms] | search | held out printed | independent | floor | "
        "ratio | alpha z_max 0 / 2.25 V | c0 0 / 2.25 V | c1 0 / 2.25 V | filter | fit wall [s] | flags |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['case']} | refused: {r['error']} |" + " |" * 13)
            continue
        e = r["relative_errors"]
        cells = [
            r["case"],
            ms(r["lag_true_s"]),
            ms(r["lag_identified_s"]),
            ms(r["lag_file_s"]),
            SEARCH.get(r["lag_how"], r["lag_how"]),
            f"{100 * r['held_out_printed']:.2f} %",
            f"{100 * r['held_out_independent']:.2f} %",
            f"{100 * r['floor']:.2f} %",
            f"{r['held_out_independent'] / r['floor']:.2f}",
            *(pair(e, name) for name in ("alpha*z_max", "c0", "c1")),
            r["filter"],
            f"{r['wall_s']:.0f}",
            "; ".join(r["flags"]) or "-",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1.5, help="length of each broadband record [s]")
    parser.add_argument("--cases", default=None, help="comma-separated case names (default: all)")
    parser.add_argument("--json", default=None, help="write the rows (with the lag profiles) to this file")
    args = parser.parse_args()
    chosen = CASES if args.cases is None else [c for c in CASES if c.name in args.cases.split(",")]
    rows = []
    for case in chosen:
        with tempfile.TemporaryDirectory() as tmp:
            rows.append(run_case(case, args.duration, Path(tmp)))
        print(f"# {case.name}: {json.dumps(rows[-1], default=str)}", flush=True)
    print("\n".join(table_lines(rows)))
    for r in rows:
        if "held_out_independent_with_true_lag" in r:
            print(
                f"{r['case']}: held out {100 * r['held_out_independent']:.2f} % as the file says (no lag); driven by "
                f"x(t + true lag) the same parameters give {100 * r['held_out_independent_with_true_lag']:.2f} %"
            )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2, default=str) + "\n")


if __name__ == "__main__":
    main()
