"""Run the washing machine under several controllers and compare them on the case study's metrics.

A case is one controller (or passive command) over the machine's spin profile; cases are independent,
so they run in parallel processes. The comparison reads each run's tidy time history
(:func:`mrdesign.machine.summary.time_history`) over the two windows of the summary — the resonance
passage and top speed — and reports, per case and window, the peak and RMS of the tub and case
displacements and of the case acceleration along each damper, their change against passive-off, the peak
damper force and command, the energy the dampers dissipate and the electrical energy of the coils.
"""

from __future__ import annotations

import ctypes
import dataclasses
import multiprocessing
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..errors import InputError
from ..damper.electrics import CurrentDriver
from ..io import read_toml
from ..machine.simulate import DEFAULT_OUTPUT_RATE, DEFAULT_RTOL

QUANTITIES = {
    "tub_lateral_m": "tub lateral displacement [mm]",
    "tub_vertical_m": "tub vertical displacement [mm]",
    "tub_horizontal_m": "tub horizontal displacement [mm]",
    "case_lateral_m": "case lateral displacement [mm]",
    "case_vertical_m": "case vertical displacement [mm]",
    "case_horizontal_m": "case horizontal displacement [mm]",
    "tub_rel_lateral_m": "tub lateral displacement relative to the case [mm]",
    "tub_rel_vertical_m": "tub vertical displacement relative to the case [mm]",
    "tub_rel_horizontal_m": "tub horizontal displacement relative to the case [mm]",
}
"""Displacement columns of a time history and their labels (plotted in mm)."""

RD1005_COIL_OHM = 5.0
"""Coil resistance of the Spencer et al. 1997 damper (LORD RD-1005-3 bulletin, ambient) [Ω]."""


def damper_electrics(damper_file=None) -> tuple[CurrentDriver, float, str]:
    """(driver, coil resistance [Ω], where they come from) of a damper parameter file.

    A file written by ``mrdesign fit --geometry`` records its driver (with the linearising calibration)
    and its coil's resistance; otherwise — the shipped Spencer et al. 1997 damper, or a file without them —
    the RD-1005-3's: 2 A at 2.25 V and 5 Ω (LORD bulletin).
    """
    default = CurrentDriver(), RD1005_COIL_OHM, "RD-1005-3 coil (5 ohm) and a 2 A at 2.25 V driver"
    if damper_file is None:
        return default
    meta = read_toml(damper_file).get("metadata", {})
    info, source = meta.get("driver", {}), meta.get("source", {})
    if "coil_resistance_ohm" not in source or "current_max_A" not in info:
        return default
    driver = CurrentDriver(
        current_max_A=info["current_max_A"],
        v_min=info.get("v_min_V", 0.0),
        v_max=info.get("v_max_V", 2.25),
        calibration_V=tuple(info.get("calibration_V", ())),
        calibration_A=tuple(info.get("calibration_A", ())),
        source=str(damper_file),
    )
    return driver, float(source["coil_resistance_ohm"]), f"coil and driver recorded in {damper_file}"


def machine_of(spec):
    """A :class:`~mrdesign.machine.config.MachineConfig` from itself, a machine TOML file or None (the shipped
    reference machine)."""
    from ..machine.config import REFERENCE_MACHINE, MachineConfig

    return spec if isinstance(spec, MachineConfig) else MachineConfig.from_toml(spec or REFERENCE_MACHINE)


def damper_of(spec):
    """Bouc–Wen parameters from themselves, a parameter file, or None (the machine file's damper)."""
    from ..damper.boucwen import BoucWenParameters

    return spec if spec is None or isinstance(spec, BoucWenParameters) else BoucWenParameters.from_toml(spec)


@dataclass(frozen=True)
class Case:
    """One run of the comparison.

    Parameters
    ----------
    controller : str
        A name of :data:`mrdesign.control.library.NAMES`.
    machine : MachineConfig, path or None
        The machine, or its TOML file (None: the shipped reference machine).
    damper : BoucWenParameters, path or None
        The damper, or its Bouc–Wen parameter file (None: the machine file's damper).
    bearing : str
        ``revolute`` or ``composite``.
    duration_s : float or None
        Simulated time [s] (None: the whole spin profile).
    gains : path, mapping or None
        Gains file or its content ``{controller: {gain: value}}`` (None: the shipped gains).
    control_rate_Hz : float
        Sampling rate of the controller [Hz].
    noise : dict
        Sensor noise standard deviations (see :class:`mrdesign.control.sensing.Sensed`).
    delay_samples : int
        Sensor delay [samples].
    seed : int
        Seed of the sensor noise.
    rtol : float
        Integrator tolerance [-] (default: the simulator's, :data:`mrdesign.machine.simulate.DEFAULT_RTOL`).
    """

    controller: str
    machine: object = None
    damper: object = None
    bearing: str = "revolute"
    duration_s: float | None = None
    gains: object = None
    control_rate_Hz: float = 1000.0
    noise: dict = field(default_factory=dict)
    delay_samples: int = 0
    seed: int = 0
    rtol: float = DEFAULT_RTOL


def run_case(case: Case):
    """Simulate one case; return (time history, summary) with the controller's name in the summary."""
    from ..machine.equilibrium import static_equilibrium
    from ..machine.model import build_model
    from ..machine.modes import modal_analysis
    from ..machine.simulate import Sensors, simulate
    from ..machine.summary import summarise, time_history
    from .controllers import Limits, Passive
    from .library import make_controller
    from .sensing import Sensed

    cfg = machine_of(case.machine)
    model = build_model(cfg, case.bearing, damper_of(case.damper))
    cmd = cfg["command"]
    limits = Limits(cmd["v_min"], cmd["v_max"], 1.0 / case.control_rate_Hz)
    controller = make_controller(case.controller, case.gains, limits)
    if case.noise or case.delay_samples:
        controller = Sensed(controller, case.noise, case.delay_samples, case.seed)
    duration = float(cfg["spin_profile"]["t"][-1]) if case.duration_s is None else case.duration_s
    n = model.n_dampers
    at_rest = Sensors(
        **{
            f.name: (
                0.0 if f.type in ("float", float) else np.zeros((n, 3)) if f.name.startswith("tub_") else np.zeros(n)
            )
            for f in dataclasses.fields(Sensors)
        }
    )
    v0 = controller(at_rest)  # the equilibrium is taken at the controller's first command
    controller.reset()
    y_eq = static_equilibrium(model, v0)
    modes = modal_analysis(model, y_eq)
    if isinstance(controller, Passive):  # a constant command needs no sampled controller: one compiled loop
        result = simulate(
            model, duration, voltage=v0, rtol=case.rtol, initial_state=y_eq, restart_rate=case.control_rate_Hz
        )
    else:
        result = simulate(
            model,
            duration,
            controller=controller,
            rtol=case.rtol,
            control_rate=case.control_rate_Hz,
            initial_state=y_eq,
        )
    table = time_history(result)
    summary = summarise(result, table, modes)
    summary["controller"] = case.controller
    return table, summary


def check_case(case: Case) -> None:
    """Check a case's run settings (ranges and sample budgets of :func:`mrdesign.machine.config.check_run_options`)
    and its bearing; raises :class:`~mrdesign.errors.InputError` naming the setting."""
    from ..machine.config import check_run_options
    from ..machine.model import BEARINGS

    if case.bearing not in BEARINGS:
        raise InputError(f"must be one of {', '.join(BEARINGS)}, got {case.bearing!r}", field="bearing")
    check_run_options(
        duration_s=case.duration_s,
        output_rate_Hz=DEFAULT_OUTPUT_RATE,
        control_rate_Hz=case.control_rate_Hz,
        rtol=case.rtol,
        seed=case.seed,
        delay_samples=case.delay_samples,
    )


def run_cases(cases, jobs: int = 2) -> dict:
    """Run cases, ``jobs`` at a time in separate processes; {controller name: (table, summary)}.

    The worker processes end with this one: killed by a signal (they are asked to receive SIGTERM when it dies)
    or interrupted (an exception here, Ctrl-C included, terminates them before it propagates).
    """
    cases = list(cases)
    for case in cases:  # every setting checked here, before any work or worker process
        check_case(case)
    if jobs <= 1 or len(cases) == 1:
        outputs = [run_case(c) for c in cases]
    else:
        # leaving the block terminates the workers, also when map raises (a worker's error, or Ctrl-C here)
        with multiprocessing.Pool(jobs, end_with_parent, (os.getpid(),)) as pool:
            outputs = pool.map(run_case, cases, chunksize=1)
    return {c.controller: out for c, out in zip(cases, outputs)}


PR_SET_PDEATHSIG = 1  # prctl(2) option: the signal this process gets when its parent dies (Linux)


def end_with_parent(parent_pid: int) -> None:
    """Initializer of a worker process: make it end when the process ``parent_pid`` that started it ends.

    On Linux the kernel sends it SIGTERM when the parent dies (prctl PR_SET_PDEATHSIG), whatever killed the parent;
    elsewhere a daemon thread polls the parent every 0.2 s. Either way a parent gone before this call ends it at once.
    SIGTERM gets its default action back (a forked worker inherits the command line's handler, which turns it into
    KeyboardInterrupt, and a worker reports an exception of its task instead of ending).
    """
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):  # no prctl in this C library: poll instead
            _watch_parent(parent_pid)
    else:
        _watch_parent(parent_pid)
    if os.getppid() != parent_pid:
        os._exit(1)


def _watch_parent(parent_pid):
    def watch():
        while os.getppid() == parent_pid:
            time.sleep(0.2)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def metrics(
    runs: dict,
    driver: CurrentDriver = CurrentDriver(),
    coil_resistance_ohm: float = RD1005_COIL_OHM,
    reference: str = "off",
) -> pd.DataFrame:
    """The comparison table: one row per (case, window, metric), with the change against ``reference``.

    Parameters
    ----------
    runs : dict
        {case name: (time history, summary)} from :func:`run_cases`.
    driver : CurrentDriver
        Command voltage → coil current, for the electrical energy.
    coil_resistance_ohm : float
        Resistance of each damper's coil [Ω]; the electrical energy is Σ ∫ R I(v)² dt.
    reference : str
        Case the changes are taken against (passive-off by default).

    Returns
    -------
    DataFrame with case, window, metric, value, change_pct.
    """
    rows = []
    for name, (table, summary) in runs.items():
        t = table["t_s"].to_numpy()
        dampers = sorted(c for c in table.columns if c.startswith("damper") and c.endswith("_voltage_V"))
        for window, w in summary["windows"].items():
            end = t[-1] if w["t_end_s"] is None else min(w["t_end_s"], t[-1])
            sel = (t >= w["t_start_s"]) & (t <= end)
            if sel.sum() < 2:
                continue
            part = table[sel]
            values = {}
            for column in list(QUANTITIES) + [c for c in table.columns if c.startswith("case_accel_damper")]:
                x = part[column].to_numpy()
                scale = 1e3 if column.endswith("_m") else 1.0
                unit = "mm" if column.endswith("_m") else "m_s2"
                label = column[:-2] if column.endswith("_m") else column[:-5]
                values[f"{label}_peak_{unit}"] = scale * float(np.max(np.abs(x)))
                values[f"{label}_rms_{unit}"] = scale * float(np.sqrt(np.mean((x - x.mean()) ** 2)))
            for body in ("tub", "case", "tub_rel"):  # the magnitude of the displacement vector
                norm = np.sqrt(
                    sum(part[f"{body}_{d}_m"].to_numpy() ** 2 for d in ("lateral", "vertical", "horizontal"))
                )
                values[f"{body}_total_peak_mm"] = 1e3 * float(norm.max())
            forces = part.filter(regex=r"^damper\d+_force_N$").to_numpy()
            volts = part[dampers].to_numpy()
            values["damper_force_peak_N"] = float(np.max(np.abs(forces)))
            values["command_peak_V"] = float(volts.max())
            values["command_mean_V"] = float(volts.mean())
            values["damper_dissipation_J"] = float(part["work_dampers_J"].iloc[-1] - part["work_dampers_J"].iloc[0])
            current = driver.current(np.clip(volts, driver.v_min, driver.v_max))
            values["coil_energy_J"] = float(
                np.trapezoid(coil_resistance_ohm * np.sum(current**2, axis=1), part["t_s"].to_numpy())
            )
            values["walking_mm"] = 1e3 * float(part["case_walk_m"].iloc[-1])
            rows += [(name, window, k, v) for k, v in values.items()]
    result = pd.DataFrame(rows, columns=["case", "window", "metric", "value"])
    base = result[result["case"] == reference].set_index(["window", "metric"])["value"]
    keys = pd.MultiIndex.from_frame(result[["window", "metric"]])
    ref = base.reindex(keys).to_numpy() if not base.empty else np.full(len(result), np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        result["change_pct"] = np.where(np.abs(ref) > 0, 100.0 * (result["value"].to_numpy() / ref - 1.0), np.nan)
    return result


def markdown(table: pd.DataFrame) -> str:
    """The metrics as Markdown, one table per window: metrics down, cases across (value and change)."""
    parts = []
    for window, rows in table.groupby("window", sort=False):
        wide = rows.pivot(index="metric", columns="case", values="value")
        change = rows.pivot(index="metric", columns="case", values="change_pct")
        cases = list(dict.fromkeys(rows["case"]))
        lines = [
            f"### {window.replace('_', ' ')}",
            "",
            "| metric | " + " | ".join(cases) + " |",
            "| --- |" + " --- |" * len(cases),
        ]
        for metric in dict.fromkeys(rows["metric"]):
            cells = []
            for case in cases:
                value, pct = wide.loc[metric, case], change.loc[metric, case]
                cells.append(f"{value:.4g}" + ("" if not np.isfinite(pct) or case == cases[0] else f" ({pct:+.0f} %)"))
            lines.append(f"| {metric} | " + " | ".join(cells) + " |")
        parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n"
