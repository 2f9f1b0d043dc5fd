"""Nonlinear axisymmetric magnetodynamics: eddy currents in the steel and the coil in its circuit.

The azimuthal potential obeys σ ∂A/∂t + curl(ν curl A e_φ) = J in the r–z plane (σ the electrical
conductivity of the steel parts, 0 in the fluid, the stranded coil and the air). With the unit source g
(the load vector of one ampere in the coils, per radian) and the mass matrix M = ∫ σ φ_i φ_j r dr dz, the
semi-discrete system is

    M dA/dt + R(A) = i g                       (field; R the magnetostatic residual without load)
    V = R_c i + dψ/dt,   ψ = 2π gᵀA            (coil circuit: voltage drive through the resistance R_c)

Time stepping: variable-step BDF2 (backward Euler for the first step), each step solved by Newton on
(A, i) with the tangent of the magnetostatic solver plus M a0/h, the circuit row eliminated by a Schur
complement (two solves with one factorisation). Drives: a prescribed current, a voltage step, or a
current regulator with a supply limit (it holds the commanded current when the supply allows, else
forces ±V_s), as :class:`mrdesign.damper.electrics.CurrentDriver` models it.

Eddy-current loss P = 2π ∫ σ (∂A/∂t)² r dr dz; the energy balance ∫ V i dt = ∫ R_c i² dt + ∫ P dt + W(t)
holds to the time-discretisation error (a test checks it).

The model is pure numerics: a magnetostatic :class:`~mrdesign.magnetics.solver.Solver` and arrays in,
time histories out.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, NewtonDivergenceError
from .linalg import TangentSolver, UpperMatrix, serial_blas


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
    seconds : float
        Wall time of the time loop [s].
    """

    t_s: np.ndarray
    current_A: np.ndarray
    voltage_V: np.ndarray
    flux_linkage_Wb: np.ndarray
    eddy_loss_W: np.ndarray
    energy_J: np.ndarray
    potentials: list = field(repr=False)
    newton_iterations: np.ndarray = None
    resistance_ohm: float = 0.0
    seconds: float = 0.0

    def energy_balance(self) -> dict:
        """Energy supplied to the coil's terminals ∫ V i dt and where it went: ∫ R i² dt, the eddy-current
        loss ∫ P dt and the change of stored energy ΔW [J] (trapezoidal in time)."""
        t = self.t_s
        return {
            "supplied_J": float(np.trapezoid(self.voltage_V * self.current_A, t)),
            "ohmic_J": float(np.trapezoid(self.resistance_ohm * self.current_A**2, t)),
            "eddy_J": float(np.trapezoid(self.eddy_loss_W, t)),
            "stored_J": float(self.energy_J[-1] - self.energy_J[0]),
        }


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


class TransientSolver:
    """Time stepping of the magnetodynamic problem on a magnetostatic solver's mesh and basis.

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
        self.factorizations = 0

    def flux_linkage(self, A) -> float:
        """ψ = 2π gᵀA [Wb]."""
        return 2 * np.pi * float(self.g @ A)

    def eddy_loss(self, A_dot) -> float:
        """2π ȦᵀMȦ [W] for the time derivative Ȧ of the potential on the free dofs [Wb/(m s)]."""
        return 2 * np.pi * float(A_dot @ (self.mass @ A_dot))

    def run(self, drive: Drive, times_s, rtol: float = 1e-6, max_iter: int = 30, progress=None) -> TransientHistory:
        """Integrate from the magnetostatic state at ``drive.initial_current_A`` over ``times_s`` [s].

        Each step is converged to a relative residual ``rtol`` (1e-6 changes the rise times by 1e-8
        against 1e-8, at a quarter fewer Newton iterations).

        Raises
        ------
        ConvergenceError
            If a step's Newton iteration does not converge (with its residual history).
        """
        with serial_blas():  # small BLAS calls: threads only wait for each other (see linalg.serial_blas)
            return self._run(drive, times_s, rtol, max_iter, progress)

    def _run(self, drive, times_s, rtol, max_iter, progress) -> TransientHistory:
        start = time.perf_counter()
        t = np.asarray(times_s, dtype=float)
        if t.ndim != 1 or t.size < 2 or t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise InputError("must start at 0 s and increase strictly", field="times_s")
        solver, free, g = self.solver, self.free, self.g
        i_prev = drive.initial_current_A
        A = solver.solve(self.turns_density * i_prev).A if i_prev != 0 else np.zeros(solver.n_dofs)
        scale = np.linalg.norm(g[free]) * max(
            abs(drive.current_A),
            abs(i_prev),
            drive.voltage_V / drive.resistance_ohm
            if drive.kind == "voltage"
            else drive.supply_voltage_V / drive.resistance_ohm,
            1e-12,
        )
        history = {
            "A": [A.copy()],
            "i": [i_prev],
            "v": [drive.resistance_ohm * i_prev if drive.kind != "current" else 0.0],
            "loss": [0.0],
            "iters": [0],
        }
        A_older = None
        # the regulator forces its supply (sign +1/-1) until the current reaches the command, then holds it
        limited = int(np.sign(drive.current_A - i_prev)) if drive.kind == "regulator" else 0
        for n in range(1, t.size):
            h = t[n] - t[n - 1]
            if A_older is None:  # backward Euler
                a0, a1, a2 = 1.0, 1.0, 0.0
            else:  # variable-step BDF2
                w = h / (t[n - 1] - t[n - 2])
                a0, a1, a2 = (1 + 2 * w) / (1 + w), 1 + w, w * w / (1 + w)
            past = a1 * A - (a2 * A_older if A_older is not None else 0.0)  # dA/dt = (a0 A_new - past)/h
            psi_past = 2 * np.pi * float(g @ past)
            resistance = 0.0 if drive.kind == "current" else drive.resistance_ohm
            # start Newton from the linear extrapolation of the last two states
            guess = A if A_older is None else A + (h / (t[n - 1] - t[n - 2])) * (A - A_older)
            forcing = drive.kind == "voltage" or (drive.kind == "regulator" and limited)
            if forcing:
                volts = drive.voltage_V if drive.kind == "voltage" else limited * drive.supply_voltage_V
                A_new, i_new, iters = self._step(
                    guess, i_prev, h, a0, past, psi_past, resistance, volts, rtol, max_iter, scale
                )
                if drive.kind == "regulator" and (i_new - drive.current_A) * limited >= 0:
                    forcing, limited = False, 0  # the current has reached the command: regulate it
            if not forcing:
                A_new, i_new, iters = self._step(
                    guess, drive.current_A, h, a0, past, psi_past, resistance, None, rtol, max_iter, scale
                )
            # the terminal voltage R i + dψ/dt (for a current source, the voltage it must apply)
            v_new = resistance * i_new + (2 * np.pi * float(g @ (a0 * A_new - past))) / h
            if drive.kind == "regulator" and not forcing and abs(v_new) > drive.supply_voltage_V:
                # the supply cannot hold the commanded current: the regulator forces ±V_s
                limited = int(np.sign(v_new))
                v_new = limited * drive.supply_voltage_V
                A_new, i_new, more = self._step(
                    guess, i_prev, h, a0, past, psi_past, resistance, v_new, rtol, max_iter, scale
                )
                iters += more
            elif forcing:
                v_new = volts
            A_dot = (a0 * A_new - past)[free] / h
            history["A"].append(A_new.copy())
            history["i"].append(i_new)
            history["v"].append(v_new)
            history["loss"].append(self.eddy_loss(A_dot))
            history["iters"].append(iters)
            A_older, A, i_prev = A, A_new, i_new
            if progress is not None:
                progress(n, t.size - 1)
        potentials = history["A"]
        return TransientHistory(
            t_s=t,
            current_A=np.array(history["i"]),
            voltage_V=np.array(history["v"]),
            flux_linkage_Wb=np.array([self.flux_linkage(a) for a in potentials]),
            eddy_loss_W=np.array(history["loss"]),
            energy_J=np.array([solver.energy(a) for a in potentials]),
            potentials=potentials,
            newton_iterations=np.array(history["iters"]),
            resistance_ohm=drive.resistance_ohm if drive.kind != "current" else 0.0,
            seconds=time.perf_counter() - start,
        )

    def _step(self, A, i, h, a0, past, psi_past, resistance, voltage, rtol, max_iter, scale):
        """One implicit step by Newton: returns (A, i, iterations). With ``voltage`` None the current is
        prescribed (``i``); else the circuit equation R i + dψ/dt = voltage is solved with it."""
        solver, free, g, M = self.solver, self.free, self.g, self.mass
        A = A.copy()
        residuals = []
        for iteration in range(max_iter + 1):
            dA_dt = (a0 * A - past)[free] / h
            F = (M @ dA_dt) + solver.residual(A, i * g)[free]
            C = 0.0
            if voltage is not None:
                C = resistance * i + (2 * np.pi * float(g @ A) * a0 - psi_past) / h - voltage
            norm = np.linalg.norm(F) / scale + (abs(C) / abs(voltage) if voltage else abs(C))
            residuals.append(norm)
            if norm <= rtol:
                return A, i, iteration
            if iteration == max_iter or not np.isfinite(norm):
                break
            # chord steps: keep the factors (of an earlier tangent and step size) while Newton contracts
            # fast; refactorise when it slows down
            slow = len(residuals) > 1 and norm > CHORD_CONTRACTION * residuals[-2]
            if self._factor_stale or slow or not self._factor.has_factor:
                self._factor.factorize(solver._tangent_values(A) + (a0 / h) * self.mass_values)
                self._factor_stale = False
                self.factorizations += 1
            x = self._factor.solve(-F)
            if voltage is None:
                A[free] += x
                continue
            y = self._factor.solve(g[free])
            c = 2 * np.pi * a0 / h
            di = (-C - c * float(g[free] @ x)) / (c * float(g[free] @ y) + resistance)
            A[free] += x + di * y
            i += di
        raise NewtonDivergenceError(
            f"transient step of {h:.3g} s did not converge in {max_iter} Newton steps", residuals
        )


def rise_time(t_s, values, fraction: float) -> float:
    """First time [s] at which ``values`` has covered ``fraction`` of its change from the first to the
    last sample (linear interpolation between samples); nan if it never does."""
    v = np.asarray(values, dtype=float)
    change = v[-1] - v[0]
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
        L/R with the secant inductance of the final state, for comparison [s] (None for a current drive).
    """

    history: TransientHistory
    pole_mean_B_T: np.ndarray
    pole_tau_y_Pa: np.ndarray
    time_constant_L_over_R_s: float | None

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

    def rise_times(self) -> dict:
        """63 % and 90 % times [s] of the current, the flux linkage and each pole's |B| and τy, and the
        63 % and 90 % times of a first-order lag with time constant L/R."""
        t, h = self.history.t_s, self.history
        series = {"current": h.current_A, "flux_linkage": h.flux_linkage_Wb}
        for k in range(self.pole_mean_B_T.shape[1]):
            series[f"pole{k + 1}_mean_B"] = self.pole_mean_B_T[:, k]
            series[f"pole{k + 1}_tau_y"] = self.pole_tau_y_Pa[:, k]
        out = {
            f"{name}_t{int(100 * f)}_s": rise_time(t, values, f) for name, values in series.items() for f in (0.63, 0.9)
        }
        if self.time_constant_L_over_R_s is not None:
            out["L_over_R_t63_s"] = self.time_constant_L_over_R_s * -np.log(1 - 0.63)
            out["L_over_R_t90_s"] = self.time_constant_L_over_R_s * -np.log(1 - 0.9)
        return out

    def summary(self) -> dict:
        """JSON-ready: rise times, energy balance, final state, Newton work and time."""
        h = self.history
        return {
            "rise_times_s": self.rise_times(),
            "energy_balance_J": h.energy_balance(),
            "final_current_A": float(h.current_A[-1]),
            "final_flux_linkage_Wb": float(h.flux_linkage_Wb[-1]),
            "final_pole_mean_B_T": self.pole_mean_B_T[-1].tolist(),
            "time_constant_L_over_R_s": self.time_constant_L_over_R_s,
            "steps": int(h.t_s.size - 1),
            "newton_iterations": int(h.newton_iterations.sum()),
            "seconds": h.seconds,
        }


def element_conductivity(model, overrides=None) -> np.ndarray:
    """Conductivity of every element of a :class:`~mrdesign.magnetics.piston.PistonModel` [S/m]: the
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
    model, drive: Drive, duration_s: float, steps: int = 120, conductivity=None, first_step_s=None, progress=None
) -> StepResponse:
    """The response of a meshed piston to a coil command step (eddy currents and circuit included).

    Parameters
    ----------
    model : PistonModel
        The meshed piston (its element order is used).
    drive : Drive
        The drive from t = 0 (starting from the magnetostatic state at ``drive.initial_current_A``).
    duration_s : float
        Time simulated [s].
    steps : int
        Time steps (growing geometrically from ``first_step_s``, default duration/2000).
    conductivity : dict, optional
        Conductivity overrides by region or material key [S/m] (:func:`element_conductivity`).
    """
    from .solver import FieldSolution

    times = time_grid(duration_s, steps, first_step_s)
    solver = TransientSolver(model.solver, model.turns_density, element_conductivity(model, conductivity))
    history = solver.run(drive, times, progress=progress)
    means = np.array(
        [model.pole_mean_b(FieldSolution(model.solver.basis, A, None, None, model.solver)) for A in history.potentials]
    )
    tau = model.fluid.yield_stress(means)
    l_over_r = None
    if drive.kind != "current" and history.current_A[-1] != 0:
        l_over_r = history.flux_linkage_Wb[-1] / history.current_A[-1] / drive.resistance_ohm
    return StepResponse(history, means, np.asarray(tau), l_over_r)
