"""Run the washing machine under several controllers and compare them on the case study's metrics.

A case is one controller (or passive command) over the machine's spin profile; cases are independent,
so they run in parallel processes. The comparison reads each run's tidy time history
(`mrdesign.machine.summary.time_history`) over the two windows of the summary — the resonance
passage and top speed — and reports, per case and window, the peak and RMS of the tub and case
displacements and of the case acceleration along each damper, their change against passive-off, the peak
damper force and command, the energy the dampers dissipate and the electrical energy of the coils.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..damper.boucwen import BoucWenParameters
from ..damper.electrics import CurrentDriver
from ..damper.fitted import RD1005_COIL_OHM, FittedDamper
from ..errors import InputError
from ..integrity import StrPath
from ..machine.simulate import DEFAULT_OUTPUT_RATE, DEFAULT_RTOL
from ..parallel import map_in_processes, report
from ..progress import Progress, Silent, as_progress

if TYPE_CHECKING:
    from ..machine.config import MachineConfig
    from ..machine.model import Model
    from ..machine.modes import ModalResult
    from ..machine.simulate import SimulationResult
    from .controllers import Controller

Run = tuple[pd.DataFrame, dict[str, Any]]
"""What one case's run gives: its time history and its summary."""
ProgressArg = Progress | Callable[[str], None] | None
"""A ``progress=`` argument (`mrdesign.progress.as_progress`)."""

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


def machine_of(spec: MachineConfig | StrPath | None) -> MachineConfig:
    """A `MachineConfig` from itself, a machine TOML file or None (the shipped
    reference machine)."""
    from ..machine.config import REFERENCE_MACHINE, MachineConfig

    return spec if isinstance(spec, MachineConfig) else MachineConfig.from_toml(spec or REFERENCE_MACHINE)


def damper_of(spec: FittedDamper | BoucWenParameters | StrPath | None) -> FittedDamper | None:
    """A `mrdesign.damper.fitted.FittedDamper` from itself, Bouc–Wen parameters, a parameter file, or None
    (the machine file's damper)."""
    return FittedDamper.of(spec)


def electrics_of(damper: FittedDamper | None) -> tuple[CurrentDriver, float, str]:
    """(driver, coil resistance [Ω], where they come from) of a case's damper, for the coil energy; the
    RD-1005-3's (2 A at 2.25 V, 5 Ω) for the machine file's own damper (None)."""
    damper = damper or FittedDamper.thesis()
    return damper.driver, damper.coil_resistance_ohm, damper.electrics_source


@dataclass(frozen=True)
class Case:
    """One run of the machine: the one description the command line, the API, the comparison, the tuner, sweeps
    and pipelines run it from (`run_case`).

    Parameters
    ----------
    controller : str
        A name of `mrdesign.control.library.NAMES`.
    machine : MachineConfig, path or None
        The machine, or its TOML file, read here (None: the shipped reference machine).
    damper : FittedDamper, BoucWenParameters, path or None
        The damper, or its Bouc–Wen parameter file, read here (None: the machine file's damper).
    bearing : str
        ``revolute`` or ``composite``.
    duration_s : float or None
        Simulated time [s] (None: the whole spin profile).
    gains : path, mapping or None
        Gains file or its content ``{controller: {gain: value}}`` (None: the shipped gains).
    control_rate_Hz : float
        Sampling rate of the controller [Hz].
    noise : dict
        Sensor noise standard deviations (see `mrdesign.control.sensing.Sensed`).
    delay_samples : int
        Sensor delay [samples].
    seed : int
        Seed of the sensor noise.
    rtol : float
        Integrator tolerance [-] (default: the simulator's, `mrdesign.machine.simulate.DEFAULT_RTOL`).
    voltage_V : float or None
        A constant command [V] instead of ``controller`` (``mrdesign machine --voltage``): the plain passive run,
        its integration intervals at the output rate (the comparison's ``off`` and ``on`` restart at the control
        rate instead, to equal a sampled constant controller bit for bit).
    output_rate_Hz : float
        Sampling rate of the time history [Hz].
    """

    controller: str = "off"
    machine: MachineConfig | StrPath | None = None
    damper: FittedDamper | BoucWenParameters | StrPath | None = None
    bearing: str = "revolute"
    duration_s: float | None = None
    gains: StrPath | Mapping[str, Any] | None = None
    control_rate_Hz: float = 1000.0
    noise: dict[str, float] = field(default_factory=dict)
    delay_samples: int = 0
    seed: int = 0
    rtol: float = DEFAULT_RTOL
    voltage_V: float | None = None
    output_rate_Hz: float = DEFAULT_OUTPUT_RATE

    def __post_init__(self) -> None:  # files are read once, here: a run takes the objects
        object.__setattr__(self, "machine", machine_of(self.machine))
        object.__setattr__(self, "damper", damper_of(self.damper))

    @property
    def config(self) -> MachineConfig:
        """The machine (``machine`` as read by the constructor)."""
        return machine_of(self.machine)

    @property
    def fitted(self) -> FittedDamper | None:
        """The damper (``damper`` as read by the constructor; None: the machine file's)."""
        return damper_of(self.damper)

    @property
    def name(self) -> str:
        """The controller, or the constant command (``1.5 V``)."""
        return self.controller if self.voltage_V is None else f"{self.voltage_V:g} V"

    @property
    def duration(self) -> float:
        """Simulated time [s]."""
        return float(self.config.spin_profile.t[-1]) if self.duration_s is None else float(self.duration_s)


@dataclass
class Setup:
    """A case made ready to run: its machine model, controller and starting state."""

    case: Case
    model: Model
    controller: Controller
    start_command_V: np.ndarray
    equilibrium: np.ndarray
    modes: ModalResult | None


def build_machine(
    machine: MachineConfig | StrPath | None,
    damper: FittedDamper | BoucWenParameters | StrPath | None,
    bearing: str = "revolute",
) -> Model:
    """The compiled machine model of a machine (object or file) with a damper (FittedDamper, parameters, file or
    None: the machine file's)."""
    from ..machine.model import build_model

    fitted = damper_of(damper)
    return build_model(machine_of(machine), bearing, None if fitted is None else fitted.parameters)


def start_command(controller: Controller, n_dampers: int) -> np.ndarray:
    """The controller's first command [V], at rest (every sensor zero); the controller is reset after it. A run
    starts at the static equilibrium under it."""
    from ..machine.simulate import Sensors

    at_rest = Sensors(
        **{  # type: ignore[arg-type]  # each field's zero: a float, or an array of one value per damper
            f.name: (
                0.0
                if f.type in ("float", float)
                else np.zeros((n_dampers, 3))
                if f.name.startswith("tub_")
                else np.zeros(n_dampers)
            )
            for f in dataclasses.fields(Sensors)
        }
    )
    volts: np.ndarray = np.broadcast_to(np.asarray(controller(at_rest), float), (n_dampers,)).copy()
    controller.reset()
    return volts


def prepare(
    case: Case,
    model: Model | None = None,
    equilibrium: Callable[[np.ndarray], np.ndarray] | None = None,
    modes: bool = True,
) -> Setup:
    """Build a case's machine and controller, and find its static equilibrium and modes (no simulation).

    Parameters
    ----------
    case : Case
    model : Model, optional
        The case's machine model already built (`build_machine` of its machine, damper and bearing), reused by
        a caller that runs many cases of one machine (the tuner); default: built here.
    equilibrium : callable, optional
        ``equilibrium(volts)`` -> the static equilibrium state under the command ``volts`` [V] (a cache of
        `mrdesign.machine.equilibrium.static_equilibrium` on ``model``); default: computed here.
    modes : bool
        Whether to compute the modes about the equilibrium (the summary's resonance window needs them).
    """
    from ..machine.equilibrium import static_equilibrium
    from ..machine.modes import modal_analysis
    from .controllers import Limits, Passive
    from .library import make_controller
    from .sensing import Sensed

    cfg = case.config
    model = build_machine(cfg, case.fitted, case.bearing) if model is None else model
    cmd = cfg.command
    limits = Limits(cmd.v_min, cmd.v_max, 1.0 / case.control_rate_Hz)
    controller: Controller
    if case.voltage_V is None:
        controller = make_controller(case.controller, case.gains, limits)
    else:
        controller = Passive(case.voltage_V, limits)
    if case.noise or case.delay_samples:
        controller = Sensed(controller, case.noise, case.delay_samples, case.seed)
    v0 = start_command(controller, model.n_dampers)
    y_eq = static_equilibrium(model, v0) if equilibrium is None else equilibrium(v0)
    return Setup(case, model, controller, v0, y_eq, modal_analysis(model, y_eq) if modes else None)


def simulate_setup(setup: Setup, progress: ProgressArg = None) -> SimulationResult:
    """Simulate a prepared case over its duration from its equilibrium; the `mrdesign.machine.simulate`
    result. The one place a case is simulated (`run_case`, the tuner).

    Parameters
    ----------
    setup : Setup
    progress : Progress or callable, optional
        A task ``machine: <case>`` counting the simulated time [s] (`mrdesign.progress`).
    """
    from ..machine.simulate import simulate
    from .controllers import Passive

    case = setup.case
    shown = as_progress(progress)
    duration = case.duration
    with shown.task(f"machine: {case.name}", total=duration, unit="s") as task:
        report: Callable[[float, float], None] | None = (
            None if isinstance(shown, Silent) else (lambda t, _total: task.update(t))
        )
        common: dict[str, Any] = dict(
            rtol=case.rtol, output_rate=case.output_rate_Hz, initial_state=setup.equilibrium, progress=report
        )
        result: SimulationResult
        if isinstance(setup.controller, Passive):  # a constant command needs no sampled controller: one compiled loop
            restart = None if case.voltage_V is not None else case.control_rate_Hz
            result = simulate(setup.model, duration, voltage=setup.start_command_V, restart_rate=restart, **common)
        else:
            result = simulate(
                setup.model, duration, controller=setup.controller, control_rate=case.control_rate_Hz, **common
            )
        return result


def run_case(case: Case, progress: ProgressArg = None) -> Run:
    """Simulate one case (`prepare`, then `simulate_setup` over the spin profile); return (time history,
    summary) with the case's name in the summary (``controller``).

    Parameters
    ----------
    case : Case
    progress : Progress or callable, optional
        A task ``machine: <case>`` counting the simulated time [s] (`mrdesign.progress`).
    """
    from ..machine.summary import summarise, time_history

    setup = prepare(case)
    result = simulate_setup(setup, progress)
    table = time_history(result)
    summary = summarise(result, table, setup.modes)
    summary["controller"] = case.name
    return table, summary


def check_case(case: Case) -> None:
    """Check a case's run settings (ranges and sample budgets of `mrdesign.machine.config.check_run_options`)
    and its bearing; raises `InputError` naming the setting."""
    from ..machine.config import check_run_options
    from ..machine.model import BEARINGS

    if case.bearing not in BEARINGS:
        raise InputError(f"must be one of {', '.join(BEARINGS)}, got {case.bearing!r}", field="bearing")
    check_run_options(
        duration_s=case.duration_s,
        output_rate_Hz=case.output_rate_Hz,
        control_rate_Hz=case.control_rate_Hz,
        rtol=case.rtol,
        seed=case.seed,
        delay_samples=case.delay_samples,
    )


def run_cases(cases: Iterable[Case], jobs: int = 2, progress: ProgressArg = None) -> dict[str, Run]:
    """Run cases, ``jobs`` at a time in separate processes; {case name: (table, summary)}.

    Progress (`mrdesign.progress`): a task per case counting its simulated time [s], or, when cases run in
    parallel, one task over all of them (the workers report their simulated time to it).

    The worker processes (`mrdesign.parallel.map_in_processes`) end with this one, whatever ends it.
    """
    cases = list(cases)
    for case in cases:  # every setting checked here, before any work or worker process
        check_case(case)
    shown = as_progress(progress)
    outputs: list[Run]
    if jobs <= 1 or len(cases) == 1:
        outputs = [run_case(c, shown) for c in cases]
    elif isinstance(shown, Silent):
        outputs = map_in_processes(run_case, cases, jobs)
    else:
        from ..machine import kernels_cached

        if not kernels_cached():  # else the first progress line waits for the workers' compilation
            shown.note("machine: the workers compile the machine's kernels first (once per install, ~2 min)")
        done = [0.0] * len(cases)
        label = f"machine: {', '.join(c.name for c in cases)} ({min(jobs, len(cases))} at a time)"
        with shown.task(label, total=sum(c.duration for c in cases), unit="s") as task:

            def simulated(index: int, t: float) -> None:
                done[index] = t
                task.update(sum(done))

            outputs = map_in_processes(_run_reporting, cases, jobs, on_report=simulated)
            task.update(sum(c.duration for c in cases))
    return {c.name: out for c, out in zip(cases, outputs)}


class _ReportedTask:
    """A task in a worker: its simulated time [s] goes to the parent (`mrdesign.parallel.report`)."""

    def __init__(self) -> None:
        self.completed = 0.0

    def advance(self, amount: float = 1.0) -> None:
        self.update(self.completed + amount)

    def update(self, completed: float) -> None:
        self.completed = float(completed)
        report(self.completed)


class _ReportedProgress:
    def note(self, message: str) -> None:
        pass

    @contextlib.contextmanager
    def task(self, description: str, total: float | None = None, unit: str = "") -> Iterator[_ReportedTask]:
        yield _ReportedTask()


def _run_reporting(case: Case) -> Run:
    return run_case(case, _ReportedProgress())


def metrics(
    runs: Mapping[str, Run],
    driver: CurrentDriver = CurrentDriver(),
    coil_resistance_ohm: float = RD1005_COIL_OHM,
    reference: str = "off",
) -> pd.DataFrame:
    """The comparison table: one row per (case, window, metric), with the change against ``reference``.

    Parameters
    ----------
    runs : dict
        {case name: (time history, summary)} from `run_cases`.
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
    rows: list[tuple[str, str, str, float]] = []
    for name, (table, summary) in runs.items():
        t = table["t_s"].to_numpy()
        dampers = sorted(c for c in table.columns if c.startswith("damper") and c.endswith("_voltage_V"))
        for window, w in summary["windows"].items():
            end = t[-1] if w["t_end_s"] is None else min(w["t_end_s"], t[-1])
            sel = (t >= w["t_start_s"]) & (t <= end)
            if sel.sum() < 2:
                continue
            part = table[sel]
            values: dict[str, float] = {}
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


@dataclass
class Compared:
    """Cases run side by side and their metrics: what ``mrdesign machine --compare``, the pipeline's machine stage
    and `mrdesign.api.compare` all make (`compare_cases`).

    Attributes
    ----------
    cases : list of Case
    runs : dict
        {case name: (time history, summary)}.
    metrics : DataFrame
        `metrics`, changes against `reference`.
    reference : str
        The case the changes are taken against (the first).
    coil_note : str
        Where the driver and coil of the coil energy come from, in words.
    """

    cases: list[Case]
    runs: dict[str, Run]
    metrics: pd.DataFrame
    reference: str
    coil_note: str

    def header(self, machine: str | None = None, damper: str | None = None) -> str:
        """One sentence on what was compared (the first line of ``metrics.md``)."""
        case = self.cases[0]
        cfg = case.config
        machine = machine or (cfg.source if cfg.source != "<memory>" else "a machine in memory")
        if damper is None:
            d = case.fitted
            damper = (
                "the machine file's damper"
                if d is None
                else f"fitted from {d.provenance['source'].get('geometry')}"
                if isinstance(d.provenance.get("source"), dict) and d.provenance["source"].get("geometry")
                else "a Bouc-Wen damper"
            )
        return (
            f"Controllers compared on {machine}, damper {damper}, {case.bearing} bearing; coil energy with the "
            f"{self.coil_note}; changes against {self.reference}.\n\n"
        )


def compare_cases(
    cases: Iterable[Case],
    jobs: int = 2,
    progress: ProgressArg = None,
    driver: CurrentDriver | None = None,
    coil_resistance_ohm: float | None = None,
) -> Compared:
    """Run cases (`run_cases`) and compare them (`metrics`) against the first, the coil energy with the
    driver and coil of their damper (that of the first case) (`electrics_of`) unless ``driver`` or ``coil_resistance_ohm`` [Ω] are
    given."""
    cases = list(cases)
    runs = run_cases(cases, jobs=jobs, progress=progress)
    own_driver, own_coil, note = electrics_of(cases[0].fitted)
    if driver is not None or coil_resistance_ohm is not None:
        note = "driver and coil given by the caller"
    table = metrics(
        runs,
        driver or own_driver,
        own_coil if coil_resistance_ohm is None else coil_resistance_ohm,
        reference=cases[0].name,
    )
    return Compared(cases, runs, table, cases[0].name, note)


def markdown(table: pd.DataFrame) -> str:
    """The metrics as Markdown, one table per window: metrics down, cases across (value and change)."""
    parts: list[str] = []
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
