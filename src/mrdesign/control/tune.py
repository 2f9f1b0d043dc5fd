"""Tuning a controller's gains on the resonance passage of the washing machine (``mrdesign tune``).

The cost of a controller C over the resonance window [t_a, t_b] of the run (from
`mrdesign.machine.summary.windows`, clipped to the simulated time) is

    J(C) = D(C) / D(off) + W · A(C) / A(off)

with D the peak magnitude of the tub reference point's displacement from static equilibrium,
max_t sqrt(x² + y² + z²) [m], and A the RMS of the case acceleration along the dampers about its window mean,
pooled over the dampers [m/s²], both read from the tidy time history
(`mrdesign.machine.summary.time_history`); "off" is passive-off (0 V) on the same model, duration and
window. So J(off) = 1 + W exactly, and J < 1 + W means the controller beats passive-off on the weighted
sum. W ≥ 0 sets how much transmitted vibration weighs against tub travel.

The tuned gains and their bounds are in `TUNABLE`. The search runs in normalised log-gain space,
u = ln(g / g_low) / ln(g_high / g_low) ∈ [0, 1], so a step means the same relative change of every gain and
the bounds are the box [0, 1]ⁿ. Every cost evaluation is one run of the comparison's run path
(`mrdesign.control.compare.prepare` and `mrdesign.control.compare.simulate_setup`) with a fresh controller made by
`mrdesign.control.library.make_controller` from the gains written for it, so the file the command writes is the
file that was evaluated. The budget counts those simulations (the start point is
the first); the best point seen is returned, so the final cost never exceeds the start's.

The cost only sees the resonance passage: high damping above it (where it transmits more force to the
case) is not penalised unless the window reaches there.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from ..errors import ConvergenceError, InputError
from ..integrity import StrPath
from ..progress import Progress, as_progress
from ..io import parse_toml, read_toml
from ..schema import Choice, Number, check_values
from .controllers import V_MAX

if TYPE_CHECKING:
    from ..damper.boucwen import BoucWenParameters
    from ..damper.fitted import FittedDamper
    from ..machine.config import MachineConfig


@dataclass(frozen=True)
class Gain:
    """One tuned entry of a controller's gains section.

    Parameters
    ----------
    key : str
        Key in the section.
    low, high : float
        Bounds of the search, 0 < low < high [unit].
    unit : str
        SI unit of the value.
    index : int or None
        Element of a list-valued key (``band_rpm``), None for a scalar.
    """

    key: str
    low: float
    high: float
    unit: str
    index: int | None = None

    @property
    def label(self) -> str:
        return self.key if self.index is None else f"{self.key}[{self.index}]"


TUNABLE: dict[str, tuple[Gain, ...]] = {
    # PI of the stroke amplitude above a setpoint, as the command voltage: 2.25 V at 0.2 mm .. 23 cm for kp
    "pi": (Gain("kp", 10.0, 1e4, "V/m"), Gain("ki", 1.0, 1e5, "V/(m s)"), Gain("setpoint", 1e-4, 1e-2, "m")),
    "pid": (
        Gain("kp", 10.0, 1e4, "V/m"),
        Gain("ki", 1.0, 1e5, "V/(m s)"),
        Gain("kd", 1e-2, 100.0, "V s/m"),
        Gain("setpoint", 1e-4, 1e-2, "m"),
    ),
    # force demand on the stroke velocity and its integral; the reference dampers give 10-300 N
    "pi-force": (Gain("kp", 50.0, 1e5, "N s/m"), Gain("ki", 100.0, 1e6, "N/m")),
    # full command from 2 mm/s (1000 V s/m) to 2 m/s (1 V s/m) of absolute tub velocity
    "skyhook-continuous": (Gain("gain", 1.0, 1000.0, "V s/m"),),
    # the band edges stay apart (low <= 90 < 100 <= high), so the band is never empty
    "speed-scheduled": (
        Gain("band_rpm", 10.0, 90.0, "rpm", 0),
        Gain("band_rpm", 100.0, 400.0, "rpm", 1),
        Gain("v_in", 0.1, V_MAX, "V"),
    ),
    "vibration-scheduled": (
        Gain("threshold_m", 2e-4, 2e-2, "m"),
        Gain("decay_s", 0.02, 5.0, "s"),
        Gain("v_in", 0.1, V_MAX, "V"),
    ),
}
"""Tuned gains per controller with their search bounds (every other key of a section is kept as in the file)."""

METHODS = ("differential-evolution", "nelder-mead", "powell")
"""Optimisers; the first is the default. Measured on the shipped machine (W = 1, 30 simulations each, about
65 s): PI 2.331 -> 1.250 (differential evolution), 1.249 (Nelder-Mead), 2.027 (Powell, stalled near passive-off);
PI clipped-optimal 3.888 -> 2.729 / 2.816 (Nelder-Mead); continuous skyhook (one gain) 1.577 -> 1.527 either way,
Nelder-Mead converged in 16 simulations. The cost has plateaus (a setpoint the motion never reaches is
passive-off, saturated gains are passive-on) where a local search can stall; a small seeded population
does not."""
COST = (
    "J = peak|tub displacement| / that of passive-off + W * RMS(case acceleration along the dampers) / that "
    "of passive-off, over the resonance passage"
)
DURATION_MARGIN_S = 0.5
"""Simulated time beyond the end of the resonance window by default [s]."""
FAILED_COST = 1e3
"""Cost of gains whose simulation fails (far above any J of a running machine) [-]."""


def passage_measures(table: pd.DataFrame, window: Mapping[str, Any]) -> dict[str, float]:
    """Peak tub displacement and RMS case acceleration along the dampers within ``window``.

    Parameters
    ----------
    table : DataFrame
        Time history of `mrdesign.machine.summary.time_history`.
    window : dict
        ``t_start_s`` and ``t_end_s`` [s]; the end is clipped to the table's last time.

    Returns
    -------
    dict with ``tub_peak_m`` [m] (max over the window of the tub reference point's displacement magnitude)
    and ``case_accel_rms_m_s2`` [m/s²] (RMS about the window mean, pooled over the dampers).
    """
    t = table["t_s"].to_numpy()
    sel = (t >= window["t_start_s"]) & (t <= min(window["t_end_s"], t[-1]))
    if sel.sum() < 2:
        raise InputError(
            f"the run ends at {t[-1]:g} s, before the resonance window "
            f"({window['t_start_s']:.3g}-{window['t_end_s']:.3g} s) has two samples",
            field="duration",
        )
    d = table[["tub_lateral_m", "tub_vertical_m", "tub_horizontal_m"]].to_numpy()[sel]
    a = table.filter(regex=r"^case_accel_damper\d+_m_s2$").to_numpy()[sel]
    return {
        "tub_peak_m": float(np.max(np.linalg.norm(d, axis=1))),
        "case_accel_rms_m_s2": float(np.sqrt(np.mean((a - a.mean(axis=0)) ** 2))),
    }


def cost(measures: Mapping[str, float], reference: Mapping[str, float], weight: float) -> float:
    """J = D / D_off + W · A / A_off [-] (see the module docstring); J(reference) = 1 + W exactly."""
    j: float = (
        measures["tub_peak_m"] / reference["tub_peak_m"]
        + weight * (measures["case_accel_rms_m_s2"] / reference["case_accel_rms_m_s2"])  # (w a)/a need not be w
    )
    return j


def to_unit(values: Iterable[float], gains: Sequence[Gain]) -> NDArray[np.float64]:
    """Gains [their units] -> normalised log coordinates u ∈ [0, 1] (values clipped into the bounds first)."""
    return np.array(
        [math.log(min(max(v, g.low), g.high) / g.low) / math.log(g.high / g.low) for v, g in zip(values, gains)]
    )


def from_unit(u: ArrayLike, gains: Sequence[Gain]) -> NDArray[np.float64]:
    """Normalised log coordinates -> gains [their units]; u is clipped to [0, 1], so the bounds always hold."""
    clipped = np.clip(np.asarray(u, float), 0.0, 1.0)
    return np.array([min(max(g.low * (g.high / g.low) ** x, g.low), g.high) for x, g in zip(clipped, gains)])


def section_values(section: Mapping[str, Any], gains: Sequence[Gain]) -> list[float]:
    """The current values of the tuned entries in a gains section (NaN where a key is absent)."""
    out = []
    for g in gains:
        value = section.get(g.key, math.nan)
        if g.index is not None:
            value = value[g.index] if isinstance(value, list) and len(value) > g.index else math.nan
        out.append(float(value))
    return out


def with_values(section: Mapping[str, Any], gains: Sequence[Gain], values: Iterable[float]) -> dict[str, Any]:
    """A copy of ``section`` with the tuned entries set to ``values`` (plain floats)."""
    out = {k: (list(v) if isinstance(v, list) else v) for k, v in section.items()}
    for g, v in zip(gains, values):
        if g.index is None:
            out[g.key] = float(v)
        else:
            out[g.key][g.index] = float(v)
    return out


# --- the gains file as text: one section replaced, everything else kept byte for byte --------------------------

NOTE = "tuned by mrdesign tune"
"""The start of the comment line `replace_section` writes under the section's header."""


def replace_section(
    text: str,
    name: str,
    section: Mapping[str, Any],
    note: str = "",
    source: str = "gains file",
    comments: Mapping[str, str] | None = None,
) -> str:
    """The TOML ``text`` with the keys of section ``[name]`` set to ``section``'s values (tomlkit, which keeps a
    document's layout and comments).

    Lines of keys whose value is unchanged, comments and every other section are kept as they are; a key the
    section lacked is appended. A changed key gets the trailing comment ``comments[key]`` if given (the old
    comment may describe the old value), else keeps its own. ``note`` (one line) is written as a comment under
    the header, in place of an earlier tuning's. The result is parsed back and checked.
    """
    import tomlkit
    from tomlkit.container import Container
    from tomlkit.items import Comment, Item, Table, Whitespace

    comments = comments or {}
    before = parse_toml(text, source)
    doc = tomlkit.parse(text)
    old = doc.get(name)
    if not isinstance(old, Table) or old.is_super_table():
        raise InputError(
            f"no [{name}] table header to replace (inline or dotted tables are not supported)",
            source=source,
            field=name,
        )
    body = [(k, item) for k, item in old.value.body if not (isinstance(item, Comment) and NOTE in item.as_string())]
    end = len(body)
    while end and isinstance(body[end - 1][1], Whitespace):  # the blank lines before the next header stay last
        end -= 1
    new = Table(Container(), old.trivia, False)
    if note:
        new.add(tomlkit.comment(f"{NOTE}: {note}"))

    def changed(key: str, item: Item | None = None) -> Item:
        value: Item = tomlkit.item(section[key])
        comment = comments.get(key)
        if comment is None and item is not None and item.trivia.comment:
            value.trivia.comment_ws, value.trivia.comment = item.trivia.comment_ws, item.trivia.comment
        elif comment is not None:
            value.comment(comment)
            value.trivia.comment_ws = "  "
        return value

    for key, item in body[:end]:
        if key is None:
            assert isinstance(item, (Comment, Whitespace))  # tomlkit keeps nothing else without a key
            new.add(item)
        elif key.key in section and section[key.key] != before[name].get(key.key):
            new.add(key.key, changed(key.key, item))
        else:
            new.add(key.key, item)
    for added in section:
        if added not in old:
            new.add(added, changed(added))
    for _, item in body[end:]:
        assert isinstance(item, Whitespace)  # the blank lines kept last above
        new.add(item)
    doc[name] = new
    result = tomlkit.dumps(doc)
    parsed = parse_toml(result, source)
    if parsed[name] != section or {k: v for k, v in parsed.items() if k != name} != {
        k: v for k, v in before.items() if k != name
    }:
        raise InputError(f"could not rewrite [{name}] without changing other entries", source=source, field=name)
    return result


# --- the tuning -------------------------------------------------------------------------------------------------


@dataclass
class TuneResult:
    """Outcome of `tune`.

    Attributes
    ----------
    controller : str
        Controller name.
    section : dict
        The tuned gains section (every key, tuned or not).
    start, best : dict
        ``gains`` (tuned entries by label), ``cost`` [-] and the measures of the start point and of the best.
    reference : dict
        Measures of passive-off (and passive-on, if asked for, with its cost).
    evaluations : int
        Simulations of the tuned controller, the start included.
    failures : int
        Simulations that did not complete (scored `FAILED_COST`).
    history : list
        (gains by label, cost) per evaluation, in order.
    """

    controller: str
    section: dict[str, Any]
    start: dict[str, Any]
    best: dict[str, Any]
    reference: dict[str, dict[str, float]]
    weight: float
    window: dict[str, Any]
    duration_s: float
    method: str
    seed: int
    budget: int
    evaluations: int
    failures: int
    wall_s: float
    bounds: dict[str, list[float | str]]
    history: list[tuple[dict[str, float], float]] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """A JSON-ready summary."""
        return {
            "controller": self.controller,
            "cost": COST,
            "weight": self.weight,
            "window": self.window,
            "duration_s": self.duration_s,
            "method": self.method,
            "seed": self.seed,
            "budget": self.budget,
            "evaluations": self.evaluations,
            "failures": self.failures,
            "wall_s": self.wall_s,
            "bounds": self.bounds,
            "reference": self.reference,
            "start": self.start,
            "best": self.best,
            "section": self.section,
            "history": self.history,
        }


class _Budget(Exception):
    """Raised inside the optimiser when the simulations allowed are used up."""


class Plant:
    """One built machine reused for every simulation of a tuning (model, static equilibria, resonance window).

    Each run is a `mrdesign.control.compare.Case` prepared and simulated by the comparison's run path
    (`mrdesign.control.compare.prepare`, `mrdesign.control.compare.simulate_setup`), given the model built
    once and the static equilibria found once per starting command, so a trial costs its simulation only.

    Parameters
    ----------
    machine, damper : optional
        The machine (MachineConfig or TOML file) and the damper (FittedDamper, BoucWenParameters or parameter
        file); default the shipped reference machine and its damper.
    bearing : str
        ``revolute`` or ``composite``.
    rtol : float
        Integrator tolerance [-].
    control_rate_Hz : float
        Sampling rate of the controller [Hz].

    Attributes
    ----------
    case : Case
        The passive-off case of this machine; every run is a copy with its controller, gains and duration.
    window : dict
        The resonance window of passive-off: ``t_start_s``, ``t_end_s`` [s] and ``rpm_band`` [rpm].
    limits : Limits
        Command range of the machine file and the controller's sample period.
    """

    def __init__(
        self,
        machine: MachineConfig | StrPath | None = None,
        damper: FittedDamper | BoucWenParameters | StrPath | None = None,
        bearing: str = "revolute",
        rtol: float = 1e-7,
        control_rate_Hz: float = 1000.0,
    ):
        from ..machine.summary import windows
        from .compare import Case, build_machine, prepare
        from .controllers import Limits

        self.case = Case(
            "off", machine=machine, damper=damper, bearing=bearing, rtol=rtol, control_rate_Hz=control_rate_Hz
        )
        self.cfg = self.case.config
        self.model = build_machine(self.cfg, self.case.fitted, bearing)
        cmd = self.cfg.command
        self.limits = Limits(cmd.v_min, cmd.v_max, 1.0 / control_rate_Hz)
        self.rtol, self.rate = rtol, control_rate_Hz
        self._equilibria: dict[tuple[float, ...], NDArray[np.float64]] = {}
        # one window for every evaluation: that of passive-off, as the comparison's reference case has
        off = prepare(self.case, model=self.model, equilibrium=self.equilibrium)
        win = windows(self.cfg, off.modes)
        if "resonance" not in win:
            raise InputError(
                "the spin profile does not cross the suspension modes: no resonance passage to tune on",
                source=str(self.cfg.source),
                field="spin_profile",
            )
        self.window = {k: win["resonance"][k] for k in ("t_start_s", "t_end_s", "rpm_band")}

    def equilibrium(self, volts: NDArray[np.float64]) -> NDArray[np.float64]:
        """Static equilibrium at rest under the command ``volts`` [V], computed once per command."""
        from ..machine.equilibrium import static_equilibrium

        key = tuple(float(v) for v in np.round(volts, 12))
        if key not in self._equilibria:
            self._equilibria[key] = static_equilibrium(self.model, np.asarray(volts, float))
        return self._equilibria[key]

    def measures(
        self, controller: str, duration: float, gains: StrPath | Mapping[str, Any] | None = None
    ) -> dict[str, float]:
        """Simulate ``duration`` [s] under the controller named ``controller`` with ``gains`` (``{controller:
        {gain: value}}``, a gains file, or None: the shipped gains) from the equilibrium at its first command;
        return the `passage_measures` of the run over `window`."""
        import dataclasses

        from ..machine.summary import time_history
        from .compare import prepare, simulate_setup

        case = dataclasses.replace(self.case, controller=controller, gains=gains, duration_s=float(duration))
        setup = prepare(case, model=self.model, equilibrium=self.equilibrium, modes=False)
        return passage_measures(time_history(simulate_setup(setup)), self.window)


def default_duration(window: Mapping[str, Any], profile_end: float) -> float:
    """End of the resonance window plus `DURATION_MARGIN_S`, within the spin profile [s]."""
    end: float = min(math.ceil(10 * (window["t_end_s"] + DURATION_MARGIN_S)) / 10, profile_end)
    return end


def check_options(
    controller: object,
    weight: object,
    budget: object,
    method: object,
    seed: object = None,
    duration: object = None,
) -> None:
    """Check the settings of `tune` before any work (an unknown controller or method, a budget, weight,
    seed or duration out of range); raises one `InputError` (no source: the call's arguments) naming every bad
    parameter."""
    check_values(
        dict(controller=controller, weight=weight, budget=budget, method=method, seed=seed, duration=duration),
        TUNE_OPTIONS,
    )


TUNE_OPTIONS = {
    "controller": Choice(options=tuple(TUNABLE)),
    "weight": Number("-", low=0, high=1e3),
    "budget": Number("-", low=1, high=1e5, integer=True),
    "method": Choice(options=METHODS),
    "seed": Number("-", low=0, high=2**32 - 1, integer=True),
    "duration": Number("s", low=0, high=1e5, low_open=True),
}
"""Settings of `tune`: the controller, W, the number of simulations, the optimiser, its seed, the time [s]."""


def tune(
    controller: str,
    gains_file: StrPath | None = None,
    machine: MachineConfig | StrPath | None = None,
    damper: FittedDamper | BoucWenParameters | StrPath | None = None,
    duration: float | None = None,
    weight: float = 0.1,
    budget: int = 30,
    seed: int = 0,
    method: str = "differential-evolution",
    references: tuple[str, ...] = ("on",),
    rtol: float = 1e-7,
    progress: Progress | Callable[[str], None] | None = None,
) -> TuneResult:
    """Tune the gains of `TUNABLE` ``[controller]`` to minimise J on the resonance passage.

    J = D/D_off + W·A/A_off (module docstring): D the peak tub displacement magnitude [m], A the RMS case
    acceleration along the dampers [m/s²], both over the resonance window, "off" passive-off.

    Parameters
    ----------
    controller : str
        A key of `TUNABLE`.
    gains_file : path, optional
        Gains file with the start values (default: the shipped ``control/data/gains.toml``).
    machine, damper : optional
        As `Plant`: objects or files (default: the shipped reference machine and its damper).
    duration : float, optional
        Simulated time of every evaluation [s] (default: `default_duration`); the window is clipped to it.
    weight : float
        W ≥ 0, the weight of the case acceleration [-].
    budget : int
        Simulations of the tuned controller allowed, the start point included (≥ 1).
    seed : int
        Seed of the differential evolution (the other methods are deterministic without one); the simulations
        are deterministic, so a fixed seed gives the same result.
    method : str
        ``differential-evolution`` (default: Sobol population of 2-5 members per gain, seeded by ``seed``,
        the file's values as one member, no polish), ``nelder-mead`` (from the file's values, initial simplex
        15 % of each log range) or ``powell`` (bounded, from the file's values); see `METHODS`.
    references : tuple of str
        Further passive cases to report the cost of (``"on"``), one simulation each.
    rtol : float
        Integrator tolerance [-].
    progress : mrdesign.progress.Progress, callable, optional
        Where the simulations are counted (against the budget) and each one's gains and cost noted
        (`mrdesign.progress.as_progress`).

    Raises
    ------
    InputError
        On a bad option, a gains file without the controller's section, or a duration that ends before the window.
    """
    from scipy import optimize

    from .library import DEFAULT_GAINS, check_gains

    check_options(controller, weight, budget, method, seed, duration)
    started = time.perf_counter()
    path = Path(gains_file) if gains_file else DEFAULT_GAINS
    data = read_toml(path)
    check_gains(data, str(path))  # every gain of its type and range, all problems at once, before any work
    if controller not in data or not isinstance(data[controller], dict):
        raise InputError(
            f"no [{controller}] section to start from in the gains file", source=str(path), field=controller
        )
    base = data[controller]
    gains = TUNABLE[controller]
    start_values = section_values(base, gains)
    missing = [g.label for g, v in zip(gains, start_values) if not math.isfinite(v)]
    if missing:
        raise InputError(
            f"no start value for {', '.join(missing)} in the gains file", source=str(path), field=controller
        )

    plant = Plant(machine, damper, rtol=rtol)
    profile_end = float(plant.cfg.spin_profile.t[-1])
    run_s = default_duration(plant.window, profile_end) if duration is None else float(duration)
    if not (math.isfinite(run_s) and run_s > plant.window["t_start_s"]):
        raise InputError(
            f"must end after the resonance window starts ({plant.window['t_start_s']:.3g} s), got {run_s!r}",
            field="duration",
        )
    shown = as_progress(progress)
    shown.note(
        f"tune {controller}: passive-off{''.join(', ' + r for r in references)} first, then at most {budget} "
        "simulations"
    )
    reference = {"off": plant.measures("off", run_s)}
    if not (reference["off"]["tub_peak_m"] > 0 and reference["off"]["case_accel_rms_m_s2"] > 0):
        raise InputError(
            "passive-off does not move the tub or the case in the resonance window: no cost to normalise by",
            source=str(plant.cfg.source),
            field="unbalance",
        )
    for name in references:
        m = plant.measures(name, run_s)
        reference[name] = {**m, "cost": cost(m, reference["off"], weight)}

    Key = tuple[float, ...]
    history: list[tuple[dict[str, float], float]] = []
    memo: dict[Key, tuple[float, dict[str, float]]] = {}
    failures = 0
    best: tuple[Key, float, dict[str, float]] | None = None
    with shown.task(f"tune {controller}", total=budget, unit="simulations") as task:  # at most budget

        def evaluate(values: Iterable[float]) -> float:
            nonlocal failures, best
            key = tuple(float(v) for v in values)
            if key in memo:
                return memo[key][0]
            if len(history) >= budget:
                raise _Budget
            trial = {controller: with_values(base, gains, key)}
            try:
                m = plant.measures(controller, run_s, trial)
                j = cost(m, reference["off"], weight)
            except ConvergenceError:
                failures += 1
                m, j = {"tub_peak_m": math.nan, "case_accel_rms_m_s2": math.nan}, FAILED_COST
            labelled = {g.label: v for g, v in zip(gains, key)}
            memo[key] = (j, m)
            history.append((labelled, j))
            if best is None or j < best[1]:
                best = (key, j, m)
            shown_values = ", ".join(f"{k} {value:.4g}" for k, value in labelled.items())
            shown.note(f"{len(history):3d}  J {j:.4f}  (best {best[1]:.4f})  {shown_values}")
            task.advance()
            return j

        u0 = to_unit(start_values, gains)
        # the start exactly as in the file (clipped into the bounds), not as exp(log(.)) rounds it
        start_key = tuple(min(max(v, g.low), g.high) for v, g in zip(start_values, gains))

        def objective(u: NDArray[np.float64]) -> float:
            return evaluate(start_key if np.array_equal(u, u0) else from_unit(u, gains))

        n = len(gains)
        try:
            objective(u0)
            if method == "nelder-mead":
                # the default simplex (5 % of each coordinate) is tiny near a lower bound; 15 % of the log range
                # spans a factor of 3 for a gain with three decades of range, away from the nearer bound
                simplex = [u0] + [u0 + np.eye(n)[i] * (0.15 if u0[i] <= 0.5 else -0.15) for i in range(n)]
                optimize.minimize(
                    objective,
                    u0,
                    method="Nelder-Mead",
                    bounds=[(0, 1)] * n,
                    options={"initial_simplex": np.array(simplex), "maxfev": 10 * budget, "xatol": 1e-3, "fatol": 1e-4},
                )
            elif method == "powell":
                optimize.minimize(
                    objective,
                    u0,
                    method="Powell",
                    bounds=[(0, 1)] * n,
                    options={"maxfev": 10 * budget, "xtol": 1e-3, "ftol": 1e-4},
                )
            else:
                optimize.differential_evolution(
                    objective,
                    [(0, 1)] * n,
                    popsize=max(2, min(5, budget // (3 * n))),
                    maxiter=budget,
                    seed=seed,
                    x0=u0,
                    polish=False,
                    init="sobol",
                    tol=0,
                )
        except _Budget:
            pass
    assert best is not None  # the start point was evaluated first
    best_key, best_cost, best_measures = best
    start_cost, start_measures = memo[start_key]

    def label(key: Key) -> dict[str, float]:
        return {g.label: v for g, v in zip(gains, key)}

    return TuneResult(
        controller=controller,
        section=with_values(base, gains, best_key),
        start={"gains": label(start_key), "cost": start_cost, **start_measures},
        best={"gains": label(best_key), "cost": best_cost, **best_measures},
        reference=reference,
        weight=float(weight),
        window=plant.window,
        duration_s=run_s,
        method=method,
        seed=int(seed),
        budget=int(budget),
        evaluations=len(history),
        failures=failures,
        wall_s=time.perf_counter() - started,
        bounds={g.label: [g.low, g.high, g.unit] for g in gains},
        history=history,
    )


def tuned_gains_text(result: TuneResult, text: str, source: str = "gains file") -> str:
    """The gains file ``text`` (the start file's) with the tuned controller's section replaced."""
    note = (
        f"J {result.start['cost']:.4g} -> {result.best['cost']:.4g} (W = {result.weight:g}, "
        f"{result.duration_s:g} s, {result.evaluations} simulations, {result.method})"
    )
    units = {g.key: f"{g.unit}, tuned in {g.low:g}-{g.high:g}" for g in TUNABLE[result.controller] if g.index is None}
    units.update({g.key: f"{g.unit}, tuned" for g in TUNABLE[result.controller] if g.index is not None})
    return replace_section(text, result.controller, result.section, note, source=source, comments=units)


__all__ = [
    "COST",
    "METHODS",
    "TUNABLE",
    "Gain",
    "Plant",
    "TuneResult",
    "cost",
    "passage_measures",
    "replace_section",
    "tune",
    "tuned_gains_text",
]
