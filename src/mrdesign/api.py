"""The scripting API: every stage and the whole chain as calls that take and return objects.

A session in a notebook or a script (the same calls the command line makes)::

    import mrdesign as md

    design = md.load_design("washer")                        # a shipped name or a design TOML file
    field = md.solve_field(design, current_A=1.0)            # one nonlinear FEM solve
    sweep = md.sweep_field(design, [0.0, 0.5, 1.0])          # B vs I
    dmap = md.force_velocity_map(design)                     # F(v, I), dynamic range, ratings
    tests = md.virtual_tests(design)                         # sinusoidal tests, the table a lab would measure
    fit = md.fit_bouc_wen(tests, driver=design.driver)       # modified Bouc-Wen (Spencer et al. 1997)
    run = md.simulate_machine(damper=fit.parameters, controller="pi", duration_s=20)
    table = md.compare(damper=fit.parameters, controllers=("off", "on", "pi", "pid"))

Every call validates its arguments (an `InputError` names the argument and the
allowed range), writes nothing, and returns a documented result object; tables come as pandas DataFrames
(``to_frame()``), JSON-ready summaries as ``to_dict()``, and ``plot(ax=None)`` draws on a matplotlib Axes
and returns it. Writing files is the command line's job (`mrdesign.cli`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from . import __all__ as _exported
from .control.compare import Case, check_case, compare_cases, machine_of, markdown, run_case
from .control.library import NAMES as CONTROLLERS
from .damper.boucwen import BoucWenParameters  # noqa: F401 (re-exported: mrdesign.BoucWenParameters)
from .damper.design import DamperDesign
from .damper.electrics import CurrentDriver
from .damper.fitted import FittedDamper
from .damper.hydraulics import MRDamper
from .damper.maps import check_grid, dynamic_range
from .damper.maps import force_velocity_map as _map_table
from .damper.ratings import damper_ratings, rating_currents
from .damper.response import ForceStep, force_step
from .damper.virtual_tests import virtual_test_table
from .errors import InputError
from .fit.chain import DEFAULT_AMPLITUDES_M, DEFAULT_FREQUENCIES_HZ, default_currents
from .fit.identify import FitOptions, FitResult, identify
from .fit.testdata import default_driver, read_test_table, records_from_table, validate_table
from .machine.config import MachineConfig
from .machine.simulate import DEFAULT_RTOL
from .magnetics.piston import DEFAULT_ORDER, PistonFieldResult, PistonModel
from .magnetics.tables import sweep_table
from .integrity import StrPath
from .progress import Progress

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from .magnetics.transient import StepResponse
    from .pipeline.run import RunResult

ProgressArg: TypeAlias = "Progress | Callable[[str], None] | None"
"""A ``progress=`` argument (`mrdesign.progress.as_progress`)."""
DesignArg: TypeAlias = "DamperDesign | StrPath"
"""A design: the object, a design TOML file or a shipped design's name."""
MachineArg: TypeAlias = "MachineConfig | StrPath | None"
"""A machine: the object, a machine TOML file or None (the shipped reference machine)."""
DamperArg: TypeAlias = "FittedDamper | BoucWenParameters | StrPath | None"
"""A damper: fitted, bare Bouc-Wen parameters, their file, or None (the machine file's)."""
GainsArg: TypeAlias = "StrPath | Mapping[str, Any] | None"
"""Controller gains: a gains file, its content ``{controller: {gain: value}}`` or None (the shipped gains)."""

__all__ = [n for n in _exported if n != "__version__"]  # listed once, in mrdesign/__init__.py (loads this lazily)

DEFAULT_VELOCITIES_M_S = np.linspace(-0.25, 0.25, 41)
"""Rod velocities of a default force–velocity map [m/s]."""


def _new_axes(ax: Axes | None) -> Axes:
    if ax is None:
        from .plotting import subplots

        _, one = subplots(figsize=(6.5, 4.5))
        new: Axes = one  # one row, one column: a single Axes
        return new
    return ax


# --- design and FEM ------------------------------------------------------------------------------------------


def load_design(design: DesignArg) -> DamperDesign:
    """A damper design: piston (parametric or CAD), hydraulics and driver.

    Parameters
    ----------
    design : DamperDesign, path or str
        A design (returned as it is), a design TOML file, or a shipped design's name (``rd1005-like``,
        ``washer``, ``bridge-cad``).

    Returns
    -------
    DamperDesign
    """
    return design if isinstance(design, DamperDesign) else DamperDesign.from_toml(design)


def _model(design: DesignArg, order: int, mesh_scale: float) -> PistonModel:
    return PistonModel(load_design(design).piston, order=order, mesh_scale=mesh_scale)


def solve_field(
    design: DesignArg,
    current_A: float = 1.0,
    order: int = DEFAULT_ORDER,
    mesh_scale: float = 1.0,
    error_estimate: bool = True,
) -> PistonFieldResult:
    """The magnetostatic field of a piston at one coil current (nonlinear axisymmetric FEM).

    Parameters
    ----------
    design : DamperDesign, path or str
        See `load_design`.
    current_A : float
        Coil current [A].
    order : int
        Element order (1, 2 or 3).
    mesh_scale : float
        Factor on all element sizes [-]; < 1 refines.
    error_estimate : bool
        Estimate each pole's mean-|B| discretisation error by a solve one order up.

    Returns
    -------
    PistonFieldResult
        Per pole mean |B| [T] with its error estimate, B̄r [T], H [A/m] and τy [Pa]; steel peak [T], flux
        linkage [Wb], inductances [H], energy [J], the Newton history; ``to_dict()`` and ``to_frame()``.
    """
    return _model(design, order, mesh_scale).solve(current_A, error_estimate=error_estimate)


@dataclass
class FieldSweep:
    """Solves of a piston at increasing currents, each warm-started from the previous one.

    Attributes
    ----------
    results : list of PistonFieldResult
        One solve per current.
    fluid_name : str
        The MR fluid in the gap (for labels).
    """

    results: list[PistonFieldResult]
    fluid_name: str = "MR fluid"

    def to_frame(self) -> pd.DataFrame:
        """One row per current: per pole mean |B| [T], B̄r [T], H [A/m], τy [Pa]; steel peak [T], flux
        linkage [Wb], inductances [H], energy [J]."""
        return sweep_table(self.results)

    def plot(self, ax: Axes | None = None) -> Axes:
        """ "B vs I": mean |B| per pole [T] and τy [kPa] against current [A] on ``ax``; returns the Axes."""
        from .magnetics.plots import draw_b_vs_current

        return draw_b_vs_current(_new_axes(ax), self.to_frame(), self.fluid_name)


def sweep_field(
    design: DesignArg, currents_A: ArrayLike, order: int = DEFAULT_ORDER, mesh_scale: float = 1.0
) -> FieldSweep:
    """The field at several coil currents ("B vs I").

    Parameters
    ----------
    design : DamperDesign, path or str
        See `load_design`.
    currents_A : array_like
        Coil currents [A], solved in the given order with warm starts.
    order, mesh_scale
        As `solve_field`.

    Returns
    -------
    FieldSweep
    """
    model = _model(design, order, mesh_scale)
    return FieldSweep(model.sweep(np.atleast_1d(np.asarray(currents_A, dtype=float))), model.fluid.name)


def step_response(
    design: DesignArg,
    current_A: float | None = None,
    drive: str = "regulator",
    duration_s: float = 0.1,
    steps: int | None = None,
    conductivity: Mapping[str, float] | None = None,
    supply_voltage_V: float | None = None,
) -> StepResponse:
    """The transient response of the coil and the gap field to a command step 0 → ``current_A``.

    Eddy currents in the conducting steel and the coil circuit included (`mrdesign.magnetics.transient`).

    Parameters
    ----------
    design : DamperDesign, path or str
        See `load_design`.
    current_A : float, optional
        Commanded current [A] (default: the driver's largest).
    drive : {"regulator", "voltage", "current"}
        A current regulator limited by its supply, a voltage step of I·R, or an ideal current source.
    duration_s : float
        Time simulated at least [s]; adaptive steps go on (up to 20×) until the response has settled.
    steps : int, optional
        Fixed time steps growing geometrically, ending at ``duration_s`` (default: adaptive steps with error
        control).
    conductivity : dict, optional
        Conductivity overrides by material key or region [S/m].
    supply_voltage_V : float, optional
        Supply of the regulator [V] (default: the design's driver).

    Returns
    -------
    StepResponse
        Time histories of current [A], flux linkage [Wb], pole fields [T] and τy [Pa]; rise times against the
        static end state [s], how settled the window was and the energy balance [J] (``summary()``).
    """
    from .magnetics.transient import Drive
    from .magnetics.transient import step_response as _step

    damper = load_design(design)
    target = damper.driver.current_max_A if current_A is None else float(current_A)
    resistance = damper.piston.coil_resistance
    supply = damper.driver.supply_voltage_V if supply_voltage_V is None else supply_voltage_V
    source = Drive(
        drive, current_A=target, voltage_V=target * resistance, supply_voltage_V=supply, resistance_ohm=resistance
    )
    return _step(PistonModel(damper.piston), source, duration_s, steps=steps, conductivity=conductivity or {})


# --- damper --------------------------------------------------------------------------------------------------


@dataclass
class DamperMap:
    """A damper's steady force–velocity map with its dynamic range and ratings.

    Attributes
    ----------
    design : DamperDesign
        The design.
    damper : MRDamper
        The physical damper (gap field, hydraulics) the map was taken from.
    table : DataFrame
        One row per (current, velocity): ``current_A``, ``velocity_m_s``, ``force_N`` and its parts
        ``gap_force_N``, ``gas_force_N``, ``friction_force_N``; ``pressure_drop_Pa``, ``cavitating``,
        ``tau_y_pole<k>_Pa``.
    dynamic_range : DataFrame
        F_on / F_off [-] per velocity, the accumulator force removed.
    ratings : dict
        Forces at the RD-1005-3 datasheet points [N], coil electrics and key figures
        (`mrdesign.damper.ratings.damper_ratings`).
    response : ForceStep or None
        The force after a full-current command step (eddy currents included), with the command filter η [1/s].
    """

    design: DamperDesign
    damper: MRDamper
    table: pd.DataFrame
    dynamic_range: pd.DataFrame
    ratings: dict[str, Any]
    response: ForceStep | None = None

    def to_frame(self) -> pd.DataFrame:
        """The force–velocity table (see `table`)."""
        return self.table

    def to_dict(self) -> dict[str, Any]:
        """Ratings and, when computed, the response-time rating, JSON-ready (SI units)."""
        return {**self.ratings, **({"response_time": self.response.summary()} if self.response else {})}

    def plot(self, ax: Axes | None = None) -> Axes:
        """Force [N] against velocity [cm/s], one curve per current, on ``ax``; returns the Axes."""
        from .damper.figures import draw_force_velocity

        return draw_force_velocity(_new_axes(ax), self.table, f"{self.design.piston.name}: steady force")


def force_velocity_map(
    design: DesignArg,
    currents_A: ArrayLike | None = None,
    velocities_m_s: ArrayLike | None = None,
    response_time: bool = False,
    extra_currents_A: Sequence[float] | NDArray[np.float64] = (),
    cache_dir: StrPath | None = None,
    progress: ProgressArg = None,
) -> DamperMap:
    """The steady force–velocity map F(v, I) of a damper, FEM included.

    Parameters
    ----------
    design : DamperDesign, path or str
        See `load_design`.
    currents_A : array_like, optional
        Coil currents [A] within the driver's range (default: 11 from 0 to its largest).
    velocities_m_s : array_like, optional
        Rod velocities [m/s], |v| ≤ 10 (default: 41 from −0.25 to 0.25).
    response_time : bool
        Also rate the response time: the transient step of the driver to full current (a few seconds).
    extra_currents_A : array_like
        Further currents to solve the gap field at [A] (e.g. those of virtual tests to run on `damper`).
    cache_dir : path, optional
        Cache folder of the FEM gap field (None: solve every time).
    progress : mrdesign.progress.Progress, callable, optional
        Where the FEM solves and the transient report (`mrdesign.progress`).

    Returns
    -------
    DamperMap
    """
    damper_design = load_design(design)
    i_max = damper_design.driver.current_max_A
    currents = (
        np.linspace(0.0, i_max, 11) if currents_A is None else check_grid(currents_A, "currents_A", "A", 0.0, i_max)
    )
    velocities = (
        DEFAULT_VELOCITIES_M_S
        if velocities_m_s is None
        else check_grid(velocities_m_s, "velocities_m_s", "m/s", -10.0, 10.0)
    )
    extra = check_grid(extra_currents_A, "extra_currents_A", "A", 0.0, i_max) if len(extra_currents_A) else np.empty(0)
    solved = np.unique(np.concatenate([currents, extra, rating_currents(damper_design), [min(1.0, i_max)]]))
    damper = MRDamper.from_design(damper_design, solved, cache_dir=cache_dir, progress=progress)
    table = _map_table(damper, currents, velocities)
    return DamperMap(
        damper_design,
        damper,
        table,
        dynamic_range(table),
        damper_ratings(damper_design, damper),
        force_step(damper_design, progress=progress) if response_time else None,
    )


def virtual_tests(
    design: DesignArg | MRDamper,
    currents_A: ArrayLike | None = None,
    amplitudes_m: ArrayLike = DEFAULT_AMPLITUDES_M,
    frequencies_Hz: ArrayLike = DEFAULT_FREQUENCIES_HZ,
    cache_dir: StrPath | None = None,
    progress: ProgressArg = None,
) -> pd.DataFrame:
    """Sinusoidal virtual tests of a damper: the table a damper test rig would record.

    Parameters
    ----------
    design : DamperDesign, MRDamper, path or str
        A design (see `load_design`), or a damper whose gap field covers the currents.
    currents_A : array_like, optional
        Coil currents [A] (default: five from 0 to the driver's largest).
    amplitudes_m, frequencies_Hz : array_like
        Displacement amplitudes [m] and frequencies [Hz]; every combination is run.
    cache_dir : path, optional
        FEM cache folder.
    progress : mrdesign.progress.Progress, callable, optional
        Where the tests are counted (`mrdesign.progress`).

    Returns
    -------
    DataFrame
        ``test, t_s, x_m, xdot_m_s, F_N, I_A, V_V, amplitude_m, frequency_Hz``; the input of `fit_bouc_wen`.
    """
    tested = design if isinstance(design, MRDamper) else load_design(design)
    base = tested.design if isinstance(tested, MRDamper) else tested
    currents = default_currents(base) if currents_A is None else currents_A
    return virtual_test_table(tested, currents, amplitudes_m, frequencies_Hz, cache_dir=cache_dir, progress=progress)


# --- fit -----------------------------------------------------------------------------------------------------


def read_tests(path: StrPath, units: Mapping[str, str] | None = None) -> pd.DataFrame:
    """Measured damper tests from a CSV file, validated, in SI units.

    Parameters
    ----------
    path : path
        The table: ``test, t_s, x_m, F_N`` and ``V_V`` or ``I_A`` (optional ``xdot_m_s``); other units by
        column suffix (``x_mm``, ``F_kN``, ``t_ms``) or a unit row; separator detected.
    units : dict, optional
        Units by quantity, e.g. ``{"x": "mm", "F": "kN"}``.

    Returns
    -------
    DataFrame
        The tests in SI units, ready for `fit_bouc_wen`.
    """
    table: pd.DataFrame = read_test_table(path, units=units)
    return table


def fit_bouc_wen(
    tests: pd.DataFrame,
    driver: CurrentDriver | None = None,
    options: FitOptions | None = None,
    force_offset_N: float | None = None,
    motion: str = "estimated",
) -> FitResult:
    """Identify the modified Bouc–Wen model (Spencer et al. 1997) of a damper from its tests.

    Parameters
    ----------
    tests : DataFrame
        From `virtual_tests` or `read_tests`.
    driver : CurrentDriver, optional
        Command voltage ↔ coil current and the command range [V] (default: 2 A at 0…2.25 V).
    options : FitOptions, optional
        Identification settings; default: for virtual tests (they have ``V_V`` and ``amplitude_m``) the
        linearised command and one force constant, for measured tests the commands as given and one force
        constant per test.
    force_offset_N : float, optional
        The force sensor's known offset [N].
    motion : {"estimated", "as-recorded"}
        Use the imposed motion estimated from the records (errors in variables, the default) or the recorded
        one as it is.

    Returns
    -------
    FitResult
        ``parameters`` (BoucWenParameters), NRMSE per test, 95 % intervals, identifiability, warnings.
    """
    virtual = "amplitude_m" in tests.columns
    tests = validate_table(tests, source="tests")
    if options is None:
        options = (
            FitOptions(command="linearised", offsets="common")
            if virtual
            else FitOptions(command="as-given", offsets="per-test")
        )
    driver = driver or default_driver()
    # virtual tests are noise-free: their flat Bingham plateaux are physics, not a saturated sensor
    records = records_from_table(tests, driver=driver, source="tests", motion=motion, faults=not virtual)
    return identify(
        records,
        options,
        v_range=(driver.v_min, driver.v_max),
        base_driver=driver,
        force_offset=force_offset_N,
        sensor_offset_warning=not virtual,
    )


def fit_design(design: DesignArg, cache_dir: StrPath | None = None) -> FittedDamper:
    """The design chain in one call: FEM → maps → 20 virtual tests → Bouc–Wen fit, with the command filter η
    from the damper's transient step response (what ``mrdesign machine --geometry`` and ``mrdesign fit --geometry``
    run, and the pipeline's fit stage).

    Parameters
    ----------
    design : DamperDesign, path or str
        A design (see `load_design`); the cache is keyed on its content.
    cache_dir : path, optional
        Cache folder of FEM tables and fitted dampers: a second call with the same design reads the fit back
        (default: a temporary folder, nothing kept).

    Returns
    -------
    FittedDamper
        The fitted damper: Bouc–Wen parameters (``.parameters``, command range [V] of the design's driver), the
        driver with its linearising calibration (``.driver``), the coil's resistance [Ω] and the fit's metadata
        (``.provenance``), ready for `simulate_machine` and `compare`, which take the coil energy from it.
    """
    import tempfile

    from .fit.chain import fitted_damper

    damper_design = load_design(design)
    if cache_dir is not None:
        return fitted_damper(damper_design, cache_dir)
    with tempfile.TemporaryDirectory(prefix="mrdesign-fit-") as folder:
        return fitted_damper(damper_design, folder)


# --- machine and control -------------------------------------------------------------------------------------


def load_machine(machine: MachineArg = None) -> MachineConfig:
    """A washing machine: case, tub, drum, springs, dampers, feet, spin profile and unbalance.

    Parameters
    ----------
    machine : MachineConfig, path or None
        A machine (returned as it is), a machine TOML file, or None for the shipped reference front-loader.

    Returns
    -------
    MachineConfig
        Validated, SI units; derive variants with ``machine.replace(section, key=value)``.
    """
    return machine_of(machine)


@dataclass
class MachineRun:
    """One run of the washing machine over its spin profile.

    Attributes
    ----------
    controller : str
        The controller (``off``, ``on``, ``pi``, ...).
    table : DataFrame
        Time history at the output rate: ``t_s``, drum speed [rpm], tub and case displacements [m], damper
        strokes [m], forces [N] and commands [V], case accelerations [m/s²], walking [m].
    summary : dict
        Peaks and RMS per window (resonance passage, top speed) [mm], largest forces [N], walking [mm],
        the energy balance [J] and the integrator's statistics.
    """

    controller: str
    table: pd.DataFrame
    summary: dict[str, Any]

    def to_frame(self) -> pd.DataFrame:
        """The time history (see `table`)."""
        return self.table

    def to_dict(self) -> dict[str, Any]:
        """The summary (see `summary`)."""
        return self.summary

    def plot(self, column: str = "tub_rel_vertical_m", ax: Axes | None = None) -> Axes:
        """One column of the time history against time [s] on ``ax`` (lengths in [mm]); returns the Axes."""
        if column not in self.table:
            raise InputError(f"no column {column!r}; columns: {', '.join(self.table.columns)}", field="column")
        axes = _new_axes(ax)
        scale = 1e3 if column.endswith("_m") else 1.0
        axes.plot(self.table["t_s"], self.table[column] * scale, lw=0.6, label=self.controller)
        axes.set(xlabel="time [s]", ylabel=column[:-2] + " [mm]" if scale != 1.0 else column)
        axes.grid(alpha=0.3)
        return axes


def _cases(
    controllers: str | Iterable[str],
    machine: MachineArg,
    damper: DamperArg,
    gains: GainsArg,
    bearing: str,
    duration_s: float | None,
    control_rate_Hz: float,
    rtol: float,
) -> list[Case]:
    names = [controllers] if isinstance(controllers, str) else list(controllers)
    unknown = [n for n in names if n not in CONTROLLERS]
    if not names or unknown or len(set(names)) != len(names):
        raise InputError(f"must be distinct names of {', '.join(CONTROLLERS)}, got {names!r}", field="controllers")
    config, fitted = machine_of(machine), FittedDamper.of(damper)
    return [
        Case(
            n,
            machine=config,
            damper=fitted,
            bearing=bearing,
            duration_s=duration_s,
            gains=gains,
            control_rate_Hz=control_rate_Hz,
            rtol=rtol,
        )
        for n in names
    ]


def simulate_machine(
    machine: MachineArg = None,
    damper: DamperArg = None,
    controller: str = "off",
    gains: GainsArg = None,
    bearing: str = "revolute",
    duration_s: float | None = None,
    control_rate_Hz: float = 1000.0,
    rtol: float = DEFAULT_RTOL,
) -> MachineRun:
    """The washing machine over its spin profile with two MR dampers under one controller.

    Parameters
    ----------
    machine : MachineConfig, path or None
        See `load_machine`.
    damper : FittedDamper, BoucWenParameters, path or None
        The dampers: a fitted damper (`fit_design`), bare Bouc–Wen parameters (e.g. ``fit.parameters``, with
        the RD-1005-3's driver and coil), or their file; None: the machine file's.
    controller : str
        ``off`` (0 V), ``on`` (v_max), ``pi``, ``pid``, ``skyhook``, ... (`mrdesign.control.library.NAMES`).
    gains : mapping or path, optional
        Controller gains ``{controller: {gain: value}}`` or a gains file (default: the shipped gains).
    bearing : {"revolute", "composite"}
        Tub–drum bearing model.
    duration_s : float, optional
        Simulated time [s] (default: the whole spin profile).
    control_rate_Hz : float
        Controller sampling rate [Hz].
    rtol : float
        Integrator relative tolerance [-].

    Returns
    -------
    MachineRun
    """
    (case,) = _cases(controller, machine, damper, gains, bearing, duration_s, control_rate_Hz, rtol)
    check_case(case)
    table, summary = run_case(case)
    return MachineRun(case.controller, table, summary)


@dataclass
class Comparison:
    """Controllers compared on the case study's metrics.

    Attributes
    ----------
    runs : dict
        {controller: MachineRun}.
    metrics : DataFrame
        One row per (case, window, metric): value and change against the reference case [%].
    reference : str
        The case the changes are taken against.
    """

    runs: dict[str, MachineRun]
    metrics: pd.DataFrame
    reference: str = field(default="off")

    def to_frame(self) -> pd.DataFrame:
        """The metrics table (see `metrics`)."""
        return self.metrics

    def markdown(self) -> str:
        """The metrics as a Markdown table."""
        return markdown(self.metrics)

    def plot(self, column: str = "tub_rel_vertical_m", ax: Axes | None = None) -> Axes:
        """One column of every run's time history against time on shared axes; returns the Axes."""
        axes = _new_axes(ax)
        for run in self.runs.values():
            run.plot(column, axes)
        axes.legend(fontsize=8)
        return axes


def compare(
    machine: MachineArg = None,
    damper: DamperArg = None,
    controllers: str | Iterable[str] = ("off", "on", "pi", "pid"),
    gains: GainsArg = None,
    bearing: str = "revolute",
    duration_s: float | None = None,
    control_rate_Hz: float = 1000.0,
    rtol: float = DEFAULT_RTOL,
    driver: CurrentDriver | None = None,
    coil_resistance_ohm: float | None = None,
    jobs: int = 2,
) -> Comparison:
    """Run the machine under several controllers and compare them (the case study).

    Parameters
    ----------
    machine, damper, gains, bearing, duration_s, control_rate_Hz, rtol
        As `simulate_machine`.
    controllers : sequence of str
        Distinct controller names; the first is the reference of the changes.
    driver : CurrentDriver, optional
        The dampers' driver, for the coil energy (default: the fitted damper's, else 2 A at 2.25 V, LORD RD-1005-3).
    coil_resistance_ohm : float, optional
        The coil's resistance [Ω] for the coil energy (default: the fitted damper's, else the RD-1005-3's 5 Ω).
    jobs : int
        Runs in parallel processes.

    Returns
    -------
    Comparison
    """
    cases = _cases(controllers, machine, damper, gains, bearing, duration_s, control_rate_Hz, rtol)
    if not (isinstance(jobs, int) and jobs >= 1):
        raise InputError(f"must be a whole number >= 1, got {jobs!r}", field="jobs")
    compared = compare_cases(cases, jobs=jobs, driver=driver, coil_resistance_ohm=coil_resistance_ohm)
    runs, table = compared.runs, compared.metrics
    return Comparison({n: MachineRun(n, t, s) for n, (t, s) in runs.items()}, table, cases[0].controller)


def run_pipeline(path: StrPath, out: StrPath, force: str | None = None) -> RunResult:
    """Run a declared pipeline (``pipelines/<name>.toml``) into ``out``, recomputing only what changed.

    Parameters
    ----------
    path : path
        The pipeline file.
    out : path
        Output folder (stages and ``report.html``).
    force : str, optional
        Recompute this stage and those after it.

    Returns
    -------
    RunResult
        The stage plans, the folders and the report's path.
    """
    from .pipeline.run import Pipeline, run_pipeline as _run

    return _run(Pipeline.from_toml(Path(path)), out, force=force)
