"""Nonlinear axisymmetric magnetodynamics: eddy currents in the steel and the coil in its circuit.

The azimuthal potential obeys σ ∂A/∂t + curl(ν curl A e_φ) = J in the r–z plane (σ the electrical
conductivity of the steel parts, 0 in the fluid, the stranded coil and the air). With the unit source g
(the load vector of one ampere in the coils, per radian) and the mass matrix M = ∫ σ φ_i φ_j r dr dz, the
semi-discrete system is

    M dA/dt + R(A) = i g                       (field; R the magnetostatic residual without load)
    V = R_c i + dψ/dt,   ψ = 2π gᵀA            (coil circuit: voltage drive through the resistance R_c)

Time stepping: variable-step BDF2 (backward Euler for the first step), on a given grid or with adaptive
steps under local error control (Milne's device against a quadratic extrapolation), steps rejected by the
error control or by Newton retried shorter and counted. Each step minimises a convex energy by Newton with
the magnetostatic line search, the tangent that of the magnetostatic solver plus M a0/h; for a voltage
drive the current is eliminated through the circuit equation (a rank-one term, two solves with one
factorisation). Drives: a prescribed current, a voltage step, or a current regulator with a supply limit
(it holds the commanded current when the supply allows, else forces ±V_s), as
`mrdesign.damper.electrics.CurrentDriver` models it. An adaptive run goes on until the response has
settled to its static end state (the magnetostatic field at the current the drive settles to), against
which rise times are measured.

Eddy-current loss P = 2π ∫ σ (∂A/∂t)² r dr dz, integrated exactly over the scheme's own interpolant of A;
the energy balance ∫ R_c i² dt + ∫ i dψ = ∫ R_c i² dt + ∫ P dt + ΔW holds to the time-discretisation error
(its residual is reported; tests check it).

The model is pure numerics: a magnetostatic `Solver` and arrays in,
time histories out.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, NewtonDivergenceError
from ..progress import as_progress
from .linalg import TangentSolver, UpperMatrix, with_serial_blas
from .solver import NewtonReport, line_search


@dataclass(frozen=True)
class Drive:
    """How the coil is driven from t = 0 on.

    Parameters
    ----------
    kind : str
        ``current`` (an ideal current source: i = ``current_A``), ``voltage`` (a voltage step
        ``voltage_V`` across the coil and its resistance) or ``regulator`` (a current regulator holding
        ``current_A`` with at most ``supply_voltage_V`` across the coil).
    current_A : float
        Commanded current [A] (``current``, ``regulator``).
    voltage_V : float
        Applied voltage [V] (``voltage``).
    supply_voltage_V : float
        Supply limit of the regulator [V].
    resistance_ohm : float
        Coil (and lead) resistance R_c [Ω] (``voltage``, ``regulator``).
    initial_current_A : float
        Current before t = 0, the field being the magnetostatic one at it [A].
    """

    kind: str
    current_A: float = 0.0
    voltage_V: float = 0.0
    supply_voltage_V: float = 12.0
    resistance_ohm: float = 1.0
    initial_current_A: float = 0.0

    def __post_init__(self):
        if self.kind not in ("current", "voltage", "regulator"):
            raise InputError(f"must be current, voltage or regulator, got {self.kind!r}", field="drive")
        for name in ("current_A", "voltage_V", "initial_current_A"):
            if not np.isfinite(getattr(self, name)):
                raise InputError(f"must be finite, got {getattr(self, name)!r}", field=name)
        for name in ("supply_voltage_V", "resistance_ohm"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"must be a finite number > 0, got {value!r}", field=name)


@dataclass
class TransientHistory:
    """Time histories of a transient solve (one row per time, t = 0 first).

    Attributes
    ----------
    t_s, current_A, voltage_V, flux_linkage_Wb, eddy_loss_W, energy_J : ndarray
        Time [s], coil current [A], voltage across the coil terminals [V], flux linkage [Wb],
        eddy-current loss [W] and stored magnetic energy [J].
    potentials : list of ndarray
        A [Wb/m] at each time (all dofs), for field post-processing.
    newton_iterations : ndarray
        Newton iterations of each step.
    resistance_ohm : float
        Coil resistance in the circuit [Ω] (0 for a current source).
    seconds : float
        Wall time of the time loop [s].
    eddy_energy_J : ndarray
        Eddy-current energy of the step ending at each time [J] (0 at t = 0): ∫ P dt with the scheme's own
        interpolant of A over the step (quadratic for BDF2, linear for backward Euler), exact for it.
    ideal_step : bool
        The current jumped at t = 0 (an ideal current source).
    end_current_A : float
        The current the drive settles to [A].
    end_potential : ndarray
        The magnetostatic A at that current [Wb/m]: the end state the response is measured against.
    statistics : StepStatistics
        Rejected steps, factorisations, whether the run settled.
    """

    t_s: np.ndarray
    current_A: np.ndarray
    voltage_V: np.ndarray
    flux_linkage_Wb: np.ndarray
    eddy_loss_W: np.ndarray
    energy_J: np.ndarray
    potentials: list = field(repr=False)
    newton_iterations: np.ndarray
    eddy_energy_J: np.ndarray
    end_potential: np.ndarray = field(repr=False)
    statistics: "StepStatistics"
    resistance_ohm: float = 0.0
    seconds: float = 0.0
    ideal_step: bool = False
    end_current_A: float = 0.0

    def energy_balance(self) -> dict:
        """Energy at the coil's terminals and where it went [J].

        ``supplied_J`` = ∫ R i² dt + ∫ i dψ, ``ohmic_J`` = ∫ R i² dt (trapezoids), ``eddy_J`` = ∫ P dt of the
        scheme's own interpolant (``eddy_energy_J``), ``stored_J`` = W(T) − W(0) and ``residual_J`` =
        supplied − ohmic − eddy − stored, the balance's error (``relative_residual`` of the supplied energy),
        which measures the time discretisation. ``eddy_trapezoid_J`` is the trapezoid of P(t) for comparison:
        after an ideal current step P is singular at the start (∝ t^(−1/2)), and a trapezoid from P(0) = 0
        misses most of the first step's loss.

        After an ideal current step (``ideal_step``) the field of the non-conducting parts appears at once
        (the conductors' potential cannot jump), so the first step's ∫ i dψ is taken as what that step stores
        and dissipates, W(h) − W(0) + its eddy energy; ``ideal_step_J`` is what i Δψ counts beyond that (an
        ideal source's instantaneous jump of ψ at full current, Iψ(0+) − W(0+) as the first step shrinks,
        which no physical source supplies: no loss of the model).
        """
        t, i, psi, w = self.t_s, self.current_A, self.flux_linkage_Wb, self.energy_J
        dt = np.diff(t)
        ohmic = float(np.sum(0.5 * self.resistance_ohm * (i[1:] ** 2 + i[:-1] ** 2) * dt))
        work = 0.5 * (i[1:] + i[:-1]) * np.diff(psi)  # ∫ i dψ per step
        eddy = self.eddy_energy_J[1:]
        jump = 0.0
        if self.ideal_step:
            jump = float(i[1] * (psi[1] - psi[0]) - eddy[0] - (w[1] - w[0]))
            work[0] = eddy[0] + (w[1] - w[0])
        supplied = ohmic + float(np.sum(work))
        eddy_total, stored = float(np.sum(eddy)), float(w[-1] - w[0])
        residual = supplied - ohmic - eddy_total - stored
        return {
            "supplied_J": supplied,
            "ohmic_J": ohmic,
            "eddy_J": eddy_total,
            "stored_J": stored,
            "residual_J": residual,
            "relative_residual": residual / supplied if supplied else 0.0,
            "ideal_step_J": jump,
            "eddy_trapezoid_J": float(np.trapezoid(self.eddy_loss_W, t)),
        }


def _log_time_percent(t_s: float, duration_s: float, first_step_s: float) -> float:
    """How far an adaptive run is, for its ETA [%]: log(t / h0) / log(T / h0), clipped to 0..100.

    The steps grow about geometrically from ``first_step_s`` h0, so the wall time follows the number of steps and
    that follows log(t) far better than t. On the response-time transients of the shipped designs (rd1005-like,
    washer; 128 and 157 steps, ``benchmarks/progress_eta.py``) the time left estimated from it was 0.16 and 0.72
    times the true time left (medians over the middle 90 % of the run; range 0.12-2.2): too short near the end,
    where the error control keeps the steps short; estimated from t it was 4.7 and 32 times too long.
    """
    if t_s <= first_step_s:
        return 0.0
    return float(min(100.0, 100.0 * np.log(t_s / first_step_s) / np.log(max(duration_s / first_step_s, 1.0 + 1e-12))))


def time_grid(duration_s: float, steps: int = 200, first_step_s: float | None = None) -> np.ndarray:
    """Times 0 … duration with steps growing geometrically from ``first_step_s`` (default duration/2000):
    fine where a step response changes fastest [s]."""
    if not (np.isfinite(duration_s) and duration_s > 0):
        raise InputError(f"must be a finite number > 0 s, got {duration_s!r}", field="duration")
    if not (isinstance(steps, int) and 2 <= steps <= 100_000):
        raise InputError(f"must be a whole number in 2..100000, got {steps!r}", field="steps")
    h0 = duration_s / 2000 if first_step_s is None else first_step_s
    if h0 * steps >= duration_s:
        return np.linspace(0.0, duration_s, steps + 1)
    # ratio q with h0 (q^n - 1)/(q - 1) = duration, by bisection on q in (1, 2]
    lo, hi = 1.0 + 1e-12, 2.0
    for _ in range(200):
        q = 0.5 * (lo + hi)
        if h0 * (q**steps - 1) / (q - 1) > duration_s:
            hi = q
        else:
            lo = q
    t = np.concatenate([[0.0], np.cumsum(h0 * q ** np.arange(steps))])
    return t * (duration_s / t[-1])


CHORD_CONTRACTION = 0.1
"""A Newton iteration that reduces the residual by less than this factor gets a fresh factorisation [-]."""

TIME_TOLERANCE = 5e-5
"""Default bound on the estimated local error of one adaptive time step, relative to the change from the
initial to the end state (in ψ, the current and the steel's potential) [-]."""
SETTLE_TOLERANCE = 1e-3
"""Default tolerance of "settled": ψ, the current and the conductors' potential within this fraction of their
change from the static end state [-]."""
MAX_STEP_GROWTH = 2.0
"""Largest ratio of two successive adaptive steps [-] (variable-step BDF2 is zero-stable below 1 + √2)."""
MAX_ADAPTIVE_STEPS = 5000
"""Accepted steps an adaptive run may take before it stops and reports the window as not settled [-]."""


@dataclass
class StepStatistics:
    """What the time stepping did.

    Attributes
    ----------
    rejected_error : int
        Adaptive steps rejected because their estimated local error exceeded the tolerance [-].
    rejected_newton : int
        Steps rejected (and retried shorter) because Newton did not converge [-].
    factorizations : int
        Numeric factorisations of the step matrix [-].
    settled : bool or None
        Whether the end of the run is within ``settle_tolerance`` of the static end state (None if not checked).
    settle_tolerance : float
        The tolerance of ``settled`` [-].
    extended_from_s : float or None
        The requested duration, when the run went on past it to settle [s].
    """

    rejected_error: int = 0
    rejected_newton: int = 0
    factorizations: int = 0
    settled: bool | None = None
    settle_tolerance: float = SETTLE_TOLERANCE
    extended_from_s: float | None = None


@dataclass
class _State:
    """One accepted time level: time [s], potential [Wb/m], current [A], terminal voltage [V], eddy loss [W],
    regulator state (+1/-1 forcing its supply, 0 regulating), Newton iterations."""

    t: float
    A: np.ndarray
    i: float
    v: float
    loss: float = 0.0
    limited: int = 0
    iterations: int = 0
    eddy_J: float = 0.0  # ∫ P dt over the step that ended here [J]


def _bdf_coefficients(h, h_previous):
    """(a0, a1, a2) of dA/dt ≈ (a0 A_n − a1 A_{n−1} + a2 A_{n−2}) / h: variable-step BDF2, or backward
    Euler without a previous step."""
    if h_previous is None:
        return 1.0, 1.0, 0.0
    w = h / h_previous
    return (1 + 2 * w) / (1 + w), 1 + w, w * w / (1 + w)


def _error_constants(h, h1, h2, a0, a1, a2):
    """Local-error factor of BDF2 against its quadratic predictor: the corrector's error is about
    c (corrector − predictor), from the two methods' error terms for a cubic (Milne's device)."""
    corrector = (a1 * h**3 - a2 * (h + h1) ** 3) / (6 * a0)  # y − y_BDF2 for y = (t − t_n)³/6
    predictor = h * (h + h1) * (h + h1 + h2) / 6  # y − extrapolation through the last three points
    return corrector / (predictor - corrector)


def _extrapolate(states, t):
    """Quadratic extrapolation of (A, i) through the last three states to time ``t``."""
    (t0, s0), (t1, s1), (t2, s2) = [(s.t, s) for s in states[-3:]]
    l0 = (t - t1) * (t - t2) / ((t0 - t1) * (t0 - t2))
    l1 = (t - t0) * (t - t2) / ((t1 - t0) * (t1 - t2))
    l2 = (t - t0) * (t - t1) / ((t2 - t0) * (t2 - t1))
    return l0 * s0.A + l1 * s1.A + l2 * s2.A, l0 * s0.i + l1 * s1.i + l2 * s2.i


class TransientSolver:
    """Time stepping of the magnetodynamic problem on a magnetostatic solver's mesh and basis.

    Each implicit step minimises a strictly convex energy (for monotone B-H curves): the magnetostatic Π plus
    the eddy-current term (a0/2h) ‖A − past/a0‖²_M, and for a voltage drive the circuit's quadratic term with
    the current eliminated. Newton's direction is a descent direction of it, and the step length is chosen by
    the magnetostatic solver's line search (`line_search`), which makes
    Newton converge from any starting guess; an ideal current step used to make plain Newton oscillate.

    Parameters
    ----------
    solver : Solver
        The magnetostatic solver (materials, boundary conditions, basis, tangent).
    turns_density : ndarray
        Coil current density per ampere of every element, d N / A_coil in the coils, 0 elsewhere [1/m²].
    conductivity : ndarray
        Electrical conductivity of every element [S/m].
    """

    def __init__(self, solver, turns_density, conductivity):
        sigma = np.asarray(conductivity, dtype=float)
        n_el = solver.basis.mesh.t.shape[1]
        if sigma.shape != (n_el,) or not np.all(np.isfinite(sigma)) or np.any(sigma < 0):
            raise InputError(f"must be finite and >= 0 S/m, one per element ({n_el})", field="conductivity")
        self.solver = solver
        self.turns_density = np.asarray(turns_density, dtype=float)
        self.g = solver.load_vector(self.turns_density)  # the load of one ampere, per radian
        self.free = solver.free_dofs
        # M = ∫ σ φ_i φ_j r dr dz on the free dofs, as upper-triangle values on the tangent's fixed pattern,
        # so that tangent + (a0/h) M is factorised by the same Cholesky analysis
        phi = np.array([np.asarray(p) for p, *_ in solver.basis.basis])  # (basis, elements, points)
        sw = sigma[:, None] * solver.weight
        pairs = solver._pattern.pairs
        self.mass_values = solver._pattern.assemble(np.sum(phi[pairs[:, 0]] * phi[pairs[:, 1]] * sw, axis=-1))
        self.mass = UpperMatrix(solver._pattern, self.mass_values)  # per radian [S m]
        self._factor = TangentSolver(solver._pattern)
        self._factor_stale = True
        self._unit_response = None
        self.factorizations = 0

    def flux_linkage(self, A) -> float:
        """ψ = 2π gᵀA [Wb]."""
        return 2 * np.pi * float(self.g @ A)

    def eddy_loss(self, A_dot) -> float:
        """2π ȦᵀMȦ [W] for the time derivative Ȧ of the potential on the free dofs [Wb/(m s)]."""
        return 2 * np.pi * float(A_dot @ (self.mass @ A_dot))

    def _m_norm(self, A) -> float:
        """√(2π AᵀMA) on the free dofs: the conductors' part of a potential [Wb √(S m)]."""
        a = A[self.free]
        return float(np.sqrt(max(2 * np.pi * float(a @ (self.mass @ a)), 0.0)))

    def end_current(self, drive: Drive) -> float:
        """The current the drive settles to [A]: the command, or V/R for a voltage step."""
        return drive.voltage_V / drive.resistance_ohm if drive.kind == "voltage" else drive.current_A

    def static_state(self, current_A: float) -> np.ndarray:
        """The magnetostatic potential at a coil current [Wb/m] (the state a step settles to)."""
        if current_A == 0:
            return np.zeros(self.solver.n_dofs)
        return self.solver.solve(self.turns_density * current_A).A

    @with_serial_blas  # small BLAS calls: threads only wait for each other (see linalg.serial_blas)
    def run(
        self,
        drive: Drive,
        times_s=None,
        rtol: float = 1e-6,
        max_iter: int = 30,
        progress=None,
        *,
        duration_s: float | None = None,
        time_tolerance: float = TIME_TOLERANCE,
        first_step_s: float | None = None,
        settle_tolerance: float = SETTLE_TOLERANCE,
        max_duration_s: float | None = None,
    ) -> TransientHistory:
        """Integrate from the magnetostatic state at ``drive.initial_current_A``.

        On a given grid ``times_s`` [s], or (``duration_s`` instead) with adaptive steps: each step's local
        error, estimated from the difference between BDF2 and a quadratic extrapolation of the last three
        states, is kept below ``time_tolerance`` times the change to the static end state (in ψ, the
        current and the conductors' potential); a step above it, or whose Newton iteration does not
        converge, is rejected and retried shorter (both counted in the history's ``statistics``). An
        adaptive run goes on past ``duration_s`` until ψ, the current and the conductors' potential are
        within ``settle_tolerance`` of the end state, up to ``max_duration_s`` (default 20 × duration;
        ``duration_s`` itself to stop there); either way the history says whether it settled.

        Each step is converged to a relative residual ``rtol`` (1e-6 changes the rise times by 1e-8
        against 1e-8, at a quarter fewer Newton iterations). ``progress`` (a `mrdesign.progress.Progress`, a
        callable or None) counts the steps on a grid, and with adaptive steps the simulated time on a log scale
        from the first step to ``duration_s`` (`_log_time_percent`).

        Raises
        ------
        ConvergenceError
            If a step's Newton iteration does not converge on a given grid, or an adaptive step does not
            even at a step 1e-12 of the duration (with its residual history).
        """
        start = time.perf_counter()
        adaptive = times_s is None
        if adaptive:
            if duration_s is None or not (np.isfinite(duration_s) and duration_s > 0):
                raise InputError(f"must be a finite number > 0 s, got {duration_s!r}", field="duration")
            if not (np.isfinite(time_tolerance) and 1e-9 <= time_tolerance <= 0.1):
                raise InputError(f"must be in 1e-9..0.1, got {time_tolerance!r}", field="time_tolerance")
            t_grid = None
        else:
            t_grid = np.asarray(times_s, dtype=float)
            if t_grid.ndim != 1 or t_grid.size < 2 or t_grid[0] != 0.0 or np.any(np.diff(t_grid) <= 0):
                raise InputError("must start at 0 s and increase strictly", field="times_s")
            duration_s = float(t_grid[-1])
        if not (np.isfinite(settle_tolerance) and 0 < settle_tolerance < 1):
            raise InputError(f"must be in (0, 1), got {settle_tolerance!r}", field="settle_tolerance")
        solver, g = self.solver, self.g
        factorizations = self.factorizations
        i0 = drive.initial_current_A
        A0 = self.static_state(i0)
        i_end = self.end_current(drive)
        A_end = self.static_state(i_end)
        # scales of the change to the end state, for the error control and "settled"
        refs = {
            "A": self._m_norm(A_end - A0),
            "i": abs(i_end - i0),
            "psi": abs(self.flux_linkage(A_end) - self.flux_linkage(A0)),
        }
        scale = np.linalg.norm(g[self.free]) * max(
            abs(drive.current_A),
            abs(i0),
            drive.voltage_V / drive.resistance_ohm
            if drive.kind == "voltage"
            else drive.supply_voltage_V / drive.resistance_ohm,
            1e-12,
        )
        # the regulator forces its supply (sign +1/-1) until the current reaches the command, then holds it
        limited = int(np.sign(drive.current_A - i0)) if drive.kind == "regulator" else 0
        states = [_State(0.0, A0, i0, drive.resistance_ohm * i0 if drive.kind != "current" else 0.0, limited=limited)]
        stats = StepStatistics(settle_tolerance=settle_tolerance)
        t_max = max_duration_s if max_duration_s is not None else 20 * duration_s
        h = first_step_s if first_step_s is not None else duration_s * 1e-5
        jump = drive.kind == "current" and drive.current_A != i0
        progress = as_progress(progress)
        if t_grid is None:  # adaptive: steps grow about geometrically, log(t) tracks the work (_log_time_percent)
            task_cm = progress.task(f"transient to {1e3 * duration_s:g} ms (log time)", total=100.0, unit="%")
        else:
            task_cm = progress.task("transient", total=t_grid.size - 1, unit="steps")
        h_first = h
        with task_cm as task:
            n = 0
            last_residuals: list[float] = []
            while True:
                if t_grid is not None:  # the times given
                    n += 1
                    if n >= t_grid.size:
                        break
                    smooth = states[1:] if jump else states
                    states.append(
                        self._advance(drive, states, t_grid[n] - t_grid[n - 1], rtol, max_iter, scale, smooth)
                    )
                    task.advance()
                    continue
                t_now = states[-1].t
                past_window = t_now >= duration_s * (1 - 1e-12)
                if past_window:  # stop as soon as the response has settled, else go on to t_max
                    if t_now >= t_max * (1 - 1e-12) or self._settled(states[-1], A_end, i_end, refs, settle_tolerance):
                        break
                    if stats.extended_from_s is None:
                        stats.extended_from_s = duration_s
                        progress.note(
                            f"transient: not settled at {1e3 * duration_s:g} ms, going on until it settles "
                            f"(at most {1e3 * t_max:g} ms)"
                        )
                if len(states) > MAX_ADAPTIVE_STEPS:
                    break
                h = min(h, (t_max if past_window else duration_s) - t_now)
                if h < 1e-12 * duration_s:
                    raise NewtonDivergenceError(
                        f"adaptive time step fell below {1e-12 * duration_s:.3g} s at t = {t_now:.6g} s "
                        f"({stats.rejected_newton} steps rejected by Newton, {stats.rejected_error} by the error "
                        "control)",
                        last_residuals,
                    )
                try:
                    new = self._advance(drive, states, h, rtol, max_iter, scale, states[1:] if jump else states)
                except NewtonDivergenceError as exc:
                    last_residuals = exc.history
                    stats.rejected_newton += 1
                    h *= 0.25
                    continue
                # after an ideal current step the state at t = 0 is not on the smooth solution: no predictor through it
                error = self._local_error(states[1:] if jump else states, new, refs)
                if error is not None and error > time_tolerance:
                    stats.rejected_error += 1
                    h *= max(0.2, 0.9 * (time_tolerance / error) ** (1 / 3))
                    continue
                states.append(new)
                task.update(_log_time_percent(new.t, duration_s, h_first))
                growth = MAX_STEP_GROWTH if error is None or error == 0 else 0.9 * (time_tolerance / error) ** (1 / 3)
                h *= min(MAX_STEP_GROWTH, max(0.2, growth))
        stats.factorizations = self.factorizations - factorizations
        stats.settled = bool(self._settled(states[-1], A_end, i_end, refs, settle_tolerance))
        potentials = [s.A for s in states]
        return TransientHistory(
            t_s=np.array([s.t for s in states]),
            current_A=np.array([s.i for s in states]),
            voltage_V=np.array([s.v for s in states]),
            flux_linkage_Wb=np.array([self.flux_linkage(a) for a in potentials]),
            eddy_loss_W=np.array([s.loss for s in states]),
            energy_J=np.array([solver.energy(a) for a in potentials]),
            potentials=potentials,
            newton_iterations=np.array([s.iterations for s in states]),
            resistance_ohm=drive.resistance_ohm if drive.kind != "current" else 0.0,
            seconds=time.perf_counter() - start,
            eddy_energy_J=np.array([s.eddy_J for s in states]),
            ideal_step=jump,
            end_current_A=i_end,
            end_potential=A_end,
            statistics=stats,
        )

    def _settled(self, state, A_end, i_end, refs, tolerance) -> bool:
        """ψ, the current and the conductors' potential within ``tolerance`` of their change to the end state."""
        misses = {
            "A": self._m_norm(state.A - A_end),
            "i": abs(state.i - i_end),
            "psi": abs(self.flux_linkage(state.A) - self.flux_linkage(A_end)),
        }
        return all(misses[k] <= tolerance * refs[k] for k in refs if refs[k] > 0)

    def _local_error(self, states, new, refs):
        """Estimated local error of the step that produced ``new``, relative to the change to the end state
        (the largest of ψ, current and conductors' potential), or None when there is no estimate: on the
        first two steps, whose backward Euler start the error control does not judge."""
        if len(states) < 3:
            return None
        t0, t1, t2 = states[-3].t, states[-2].t, states[-1].t
        h, h1, h2 = new.t - t2, t2 - t1, t1 - t0
        c = _error_constants(h, h1, h2, *_bdf_coefficients(h, h1))
        A_pred, i_pred = _extrapolate(states, new.t)
        dA = c * (new.A - A_pred)
        errors = {
            "A": self._m_norm(dA),
            "i": abs(c * (new.i - i_pred)),
            "psi": abs(self.flux_linkage(dA)),
        }
        return max((errors[k] / refs[k] for k in refs if refs[k] > 0), default=0.0)

    def _advance(self, drive, states, h, rtol, max_iter, scale, smooth=None) -> _State:
        """One time step of length ``h`` from the last states: the drive's logic around `_step`.
        ``smooth``: the states on the smooth solution (after an ideal step's jump), for Newton's first guess."""
        last = states[-1]
        h_previous = last.t - states[-2].t if len(states) > 1 else None
        a0, a1, a2 = _bdf_coefficients(h, h_previous)
        A_older = states[-2].A if len(states) > 1 else None
        past = a1 * last.A - (a2 * A_older if A_older is not None else 0.0)  # dA/dt = (a0 A_new - past)/h
        resistance = 0.0 if drive.kind == "current" else drive.resistance_ohm
        # start Newton from the extrapolation of the last three states (two at first)
        smooth = states if smooth is None else smooth
        if len(smooth) >= 3:
            guess = _extrapolate(smooth, last.t + h)[0]
        else:
            guess = last.A if len(smooth) < 2 else last.A + (h / h_previous) * (last.A - smooth[-2].A)
        limited = last.limited if drive.kind == "regulator" else 0
        forcing = drive.kind == "voltage" or (drive.kind == "regulator" and limited)
        iters = 0
        if forcing:
            volts = drive.voltage_V if drive.kind == "voltage" else limited * drive.supply_voltage_V
            A_new, i_new, iters = self._step(guess, last.i, h, a0, past, resistance, volts, rtol, max_iter, scale)
            if drive.kind == "regulator" and (i_new - drive.current_A) * limited >= 0:
                forcing, limited = False, 0  # the current has reached the command: regulate it
        if not forcing:
            A_new, i_new, more = self._step(
                guess, drive.current_A, h, a0, past, resistance, None, rtol, max_iter, scale
            )
            iters += more
        # the terminal voltage R i + dψ/dt (for a current source, the voltage it must apply)
        v_new = resistance * i_new + self.flux_linkage(a0 * A_new - past) / h
        if drive.kind == "regulator" and not forcing and abs(v_new) > drive.supply_voltage_V:
            # the supply cannot hold the commanded current: the regulator forces ±V_s
            limited = int(np.sign(v_new))
            v_new = limited * drive.supply_voltage_V
            A_new, i_new, more = self._step(guess, last.i, h, a0, past, resistance, v_new, rtol, max_iter, scale)
            iters += more
        elif forcing:
            v_new = volts
        A_dot = (a0 * A_new - past)[self.free] / h
        # the eddy energy of the step: ∫ P dt with the scheme's own interpolant of A (quadratic for BDF2, linear
        # for backward Euler), whose derivative is linear in t: from Ȧ at the step's start to Ȧ_n = A_dot
        if A_older is None:
            eddy = h * self.eddy_loss(A_dot)
        else:
            h1 = h_previous
            start = (-h / (h1 * (h1 + h))) * A_older + ((h - h1) / (h1 * h)) * last.A + (h1 / ((h1 + h) * h)) * A_new
            a, Ma, Mb = start[self.free], self.mass @ start[self.free], self.mass @ A_dot
            eddy = 2 * np.pi * h / 3 * float(a @ Ma + a @ Mb + A_dot @ Mb)
        return _State(last.t + h, A_new, i_new, v_new, self.eddy_loss(A_dot), limited, iters, eddy)

    def _step(self, A, i, h, a0, past, resistance, voltage, rtol, max_iter, scale):
        """One implicit step by Newton with a line search: returns (A, i, iterations). With ``voltage`` None
        the current is prescribed (``i``); else the circuit equation R i + dψ/dt = voltage gives the
        current as an affine function of A, i(A) = (voltage − (2π a0 gᵀA − ψ_past)/h)/R, and the step
        minimises the field's energy with it eliminated (tangent K + a0 M/h + (2π a0/(h R)) g gᵀ, solved by
        the Sherman–Morrison formula: two solves with one factorisation)."""
        solver, free, g, M = self.solver, self.free, self.g, self.mass
        psi_past = self.flux_linkage(past)
        g_free = g[free]

        def current(A):
            if voltage is None:
                return i
            return (voltage - (self.flux_linkage(A) * a0 - psi_past) / h) / resistance

        def residual(A):  # the gradient of the step's energy, on all dofs (zero on the Dirichlet ones)
            F = np.zeros_like(A)
            F[free] = (M @ ((a0 * A - past)[free] / h)) + solver.residual(A, current(A) * g)[free]
            return F

        A = A.copy()
        report = NewtonReport()
        F = residual(A)
        for iteration in range(max_iter + 1):
            norm = np.linalg.norm(F[free]) / scale
            report.residuals.append(norm)
            if norm <= rtol:
                return A, current(A), iteration
            if iteration == max_iter or not np.isfinite(norm):
                break
            # chord steps: keep the factors (of an earlier tangent and step size) while Newton contracts
            # fast; refactorise when it slows down
            slow = len(report.residuals) > 1 and norm > CHORD_CONTRACTION * report.residuals[-2]
            if self._factor_stale or slow or not self._factor.has_factor:
                self._factor.factorize(solver._tangent_values(A) + (a0 / h) * self.mass_values)
                self._factor_stale = False
                self.factorizations += 1
                self._unit_response = None  # K⁻¹ g of this factorisation, when the circuit needs it
            x = self._factor.solve(-F[free])
            if voltage is not None:  # rank-one term c g gᵀ of the eliminated current (Sherman–Morrison)
                if self._unit_response is None:
                    self._unit_response = self._factor.solve(g_free)
                y = self._unit_response
                c = 2 * np.pi * a0 / (h * resistance)
                x -= (c * float(g_free @ x) / (1 + c * float(g_free @ y))) * y
            step = np.zeros_like(A)
            step[free] = x
            try:
                alpha, F = line_search(residual, A, step, F, free, scale, report)
            except NewtonDivergenceError:
                break
            A = A + alpha * step
        raise NewtonDivergenceError(
            f"transient step of {h:.3g} s did not converge in {max_iter} Newton steps", report.residuals
        )


def rise_time(t_s, values, fraction: float, final=None) -> float:
    """First time [s] at which ``values`` has covered ``fraction`` of its change from the first sample to
    ``final`` (default: the last sample), by linear interpolation between samples; nan if it never does."""
    v = np.asarray(values, dtype=float)
    change = (v[-1] if final is None else final) - v[0]
    if change == 0:
        return float("nan")
    progress = (v - v[0]) / change
    k = int(np.argmax(progress >= fraction))
    if progress[k] < fraction:
        return float("nan")
    if k == 0:
        return float(t_s[0])
    t0, t1, p0, p1 = t_s[k - 1], t_s[k], progress[k - 1], progress[k]
    return float(t0 + (fraction - p0) / (p1 - p0) * (t1 - t0))


@dataclass
class StepResponse:
    """A piston's response to a coil command step.

    Attributes
    ----------
    history : TransientHistory
        Current, voltage, flux linkage, losses and energies against time.
    pole_mean_B_T : ndarray, shape (n_t, n_poles)
        Volume-mean |B| over each pole gap [T].
    pole_tau_y_Pa : ndarray, shape (n_t, n_poles)
        Fluid yield stress at that |B| [Pa].
    time_constant_L_over_R_s : float or None
        L/R with the secant inductance of the end state, for comparison [s] (None for a current drive).
    end_pole_mean_B_T, end_pole_tau_y_Pa : ndarray, shape (n_poles,)
        The same in the static end state (the magnetostatic field at the current the drive settles to)
        [T], [Pa]: rise times are measured against these, not against the end of the window.
    end_flux_linkage_Wb : float
        ψ of the static end state [Wb].
    """

    history: TransientHistory
    pole_mean_B_T: np.ndarray
    pole_tau_y_Pa: np.ndarray
    time_constant_L_over_R_s: float | None
    end_pole_mean_B_T: np.ndarray
    end_pole_tau_y_Pa: np.ndarray
    end_flux_linkage_Wb: float

    def to_frame(self):
        """One row per time: ``t_s``, ``current_A``, ``voltage_V``, ``flux_linkage_Wb``, ``eddy_loss_W``,
        ``energy_J`` and per pole ``pole<k>_mean_B_T``, ``pole<k>_tau_y_Pa``."""
        import pandas as pd

        h = self.history
        table = pd.DataFrame(
            {
                "t_s": h.t_s,
                "current_A": h.current_A,
                "voltage_V": h.voltage_V,
                "flux_linkage_Wb": h.flux_linkage_Wb,
                "eddy_loss_W": h.eddy_loss_W,
                "energy_J": h.energy_J,
            }
        )
        for k in range(self.pole_mean_B_T.shape[1]):
            table[f"pole{k + 1}_mean_B_T"] = self.pole_mean_B_T[:, k]
            table[f"pole{k + 1}_tau_y_Pa"] = self.pole_tau_y_Pa[:, k]
        return table

    def _series(self) -> dict:
        """name → (values against time, static end value)."""
        h = self.history
        series = {
            "current": (h.current_A, h.end_current_A),
            "flux_linkage": (h.flux_linkage_Wb, self.end_flux_linkage_Wb),
        }
        for k in range(self.pole_mean_B_T.shape[1]):
            series[f"pole{k + 1}_mean_B"] = (self.pole_mean_B_T[:, k], self.end_pole_mean_B_T[k])
            series[f"pole{k + 1}_tau_y"] = (self.pole_tau_y_Pa[:, k], self.end_pole_tau_y_Pa[k])
        return series

    def settled_fractions(self) -> dict:
        """How far each quantity got at the end of the window: (value(T) − value(0)) / (end − value(0)) [-]."""
        out = {}
        for name, (values, end) in self._series().items():
            change = end - values[0]
            out[name] = float((values[-1] - values[0]) / change) if change != 0 else 1.0
        return out

    def rise_times(self) -> dict:
        """63 % and 90 % times [s] of the current, the flux linkage and each pole's |B| and τy, measured
        against the static end state (nan for a fraction not reached in the window), and the 63 % and 90 %
        times of a first-order lag with time constant L/R."""
        t = self.history.t_s
        out = {
            f"{name}_t{int(100 * f)}_s": float(rise_time(t, values, f, final=end))
            for name, (values, end) in self._series().items()
            for f in (0.63, 0.9)
        }
        if self.time_constant_L_over_R_s is not None:
            out["L_over_R_t63_s"] = float(self.time_constant_L_over_R_s * -np.log(1 - 0.63))
            out["L_over_R_t90_s"] = float(self.time_constant_L_over_R_s * -np.log(1 - 0.9))
        return out

    def summary(self) -> dict:
        """JSON-ready: rise times, how settled the window was, energy balance, final and end states,
        time-stepping and Newton work, time."""
        h, stats = self.history, self.history.statistics
        fractions = self.settled_fractions()
        return {
            "rise_times_s": self.rise_times(),
            "window_s": float(h.t_s[-1]),
            "settled": stats.settled,
            "settle_tolerance": stats.settle_tolerance,
            "extended_from_s": stats.extended_from_s,
            "settled_fraction": fractions,
            "least_settled": min(fractions, key=lambda k: fractions[k]),
            "energy_balance_J": h.energy_balance(),
            "final_current_A": float(h.current_A[-1]),
            "final_flux_linkage_Wb": float(h.flux_linkage_Wb[-1]),
            "final_pole_mean_B_T": self.pole_mean_B_T[-1].tolist(),
            "end_current_A": float(h.end_current_A),
            "end_flux_linkage_Wb": self.end_flux_linkage_Wb,
            "end_pole_mean_B_T": self.end_pole_mean_B_T.tolist(),
            "time_constant_L_over_R_s": self.time_constant_L_over_R_s,
            "steps": int(h.t_s.size - 1),
            "rejected_steps": {"error": stats.rejected_error, "newton": stats.rejected_newton},
            "newton_iterations": int(h.newton_iterations.sum()),
            "seconds": h.seconds,
        }


def element_conductivity(model, overrides=None) -> np.ndarray:
    """Conductivity of every element of a `PistonModel` [S/m]: the
    shipped materials' values (``materials/data/conductivity.csv``), coils and fluid non-conducting, a
    region or material key in ``overrides`` (S/m) taking precedence (e.g. an effective value for a
    laminated or slit part), after the design's own ``[conductivity]`` table."""
    from ..materials import conductivity

    overrides = {**getattr(model.geometry, "conductivity", {}), **(overrides or {})}
    geometry, mesh = model.geometry, model.solver.basis.mesh
    specs = geometry.region_materials()
    coils = {c.group for c in geometry.coils()}
    sigma = np.zeros(mesh.t.shape[1])
    key_of = getattr(geometry, "material_field", lambda region: f"materials.{region}")
    for region in model.region_names:
        key = key_of(region).split(".", 1)[1]
        value = overrides.get(region, overrides.get(key))
        if value is None:
            value = 0.0 if region in coils else conductivity(specs[region])
        if value is None:
            raise InputError(
                f"the conductivity of {specs[region]!r} is not known: give it in S/m (e.g. "
                f"[conductivity] {key} = 6.0e6)",
                source=geometry.source or geometry.name,
                field=f"conductivity.{key}",
            )
        if not (np.isfinite(value) and value >= 0):
            raise InputError(
                f"must be a finite number >= 0 S/m, got {value!r}",
                source=geometry.source or geometry.name,
                field=f"conductivity.{key}",
            )
        sigma[mesh.subdomains[region]] = value
    return sigma


def step_response(
    model,
    drive: Drive,
    duration_s: float,
    steps: int | None = None,
    conductivity=None,
    first_step_s=None,
    progress=None,
    time_tolerance: float = TIME_TOLERANCE,
    settle_tolerance: float = SETTLE_TOLERANCE,
    extend: bool = True,
) -> StepResponse:
    """The response of a meshed piston to a coil command step (eddy currents and circuit included).

    Parameters
    ----------
    model : PistonModel
        The meshed piston (its element order is used).
    drive : Drive
        The drive from t = 0 (starting from the magnetostatic state at ``drive.initial_current_A``).
    duration_s : float
        Time simulated at least [s].
    steps : int, optional
        Fixed time steps, growing geometrically from ``first_step_s`` (default duration/2000), ending at
        ``duration_s``; without it, adaptive steps with error control (``time_tolerance``).
    conductivity : dict, optional
        Conductivity overrides by region or material key [S/m] (`element_conductivity`).
    time_tolerance : float
        Local error per adaptive step, relative to the change to the end state [-].
    settle_tolerance : float
        Adaptive steps go on past ``duration_s`` (up to 20 times it) until the response is within this
        fraction of its static end state; either way the response says how settled it is [-].
    extend : bool
        False to stop adaptive steps at ``duration_s`` whether settled or not.
    """
    from .solver import FieldSolution

    solver = TransientSolver(model.solver, model.turns_density, element_conductivity(model, conductivity))
    if steps is not None:
        history = solver.run(
            drive, time_grid(duration_s, steps, first_step_s), progress=progress, settle_tolerance=settle_tolerance
        )
    else:
        history = solver.run(
            drive,
            duration_s=duration_s,
            time_tolerance=time_tolerance,
            first_step_s=first_step_s,
            settle_tolerance=settle_tolerance,
            max_duration_s=None if extend else duration_s,
            progress=progress,
        )

    def pole_means(A):
        # pole_mean_b reads the basis and the potential only: no current density, no Newton report
        return model.pole_mean_b(FieldSolution(model.solver.basis, A, None, None, model.solver))  # type: ignore[arg-type]

    means = np.array([pole_means(A) for A in history.potentials])
    end_means = np.asarray(pole_means(history.end_potential), dtype=float)
    l_over_r = None
    end_psi = solver.flux_linkage(history.end_potential)
    if drive.kind != "current" and history.end_current_A != 0:
        l_over_r = end_psi / history.end_current_A / drive.resistance_ohm
    return StepResponse(
        history,
        means,
        np.asarray(model.fluid.yield_stress(means)),
        l_over_r,
        end_means,
        np.asarray(model.fluid.yield_stress(end_means)),
        end_psi,
    )
