"""The damper's response time: its force after a command step, from the transient magnetics, and the
first-order command filter of the Bouc–Wen model fitted to it.

The coil is driven by the design's current driver (full current, limited by its supply), the gap field
follows through the eddy currents of the solid steel (`mrdesign.magnetics.transient`), and at a
piston velocity v the field-dependent force is F(t) = A_a ΔP(A_a v, τ_y(t)) with τ_y per pole (the
``poles`` yield model). The modified Bouc–Wen model of Spencer et al. (1997) delays the command through
u̇ = −η (u − v); with its force close to linear in u, a step gives F(t) ≈ F_∞ (1 − e^(−η t)), which is
fitted to the simulated rise by least squares. The fit's RMS residual (on the force normalised by its
change) says how far the real rise is from a first-order lag (the eddy-current delay makes it S-shaped).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from ..magnetics.piston import PistonModel, piston_materials
from ..magnetics.transient import Drive, rise_time, step_response
from .design import DamperDesign
from ..gapfield import GapField
from .hydraulics import MRDamper
from ..progress import Progress

TEST_VELOCITY = 0.05
"""Piston velocity of the response-time rating [m/s] (the RD-1005-3's 5 cm/s rating point)."""


@dataclass
class ForceStep:
    """A damper's force after a 0 → full-current command step.

    Attributes
    ----------
    t_s, current_A, force_N : ndarray
        Time [s], coil current [A] and field-dependent damper force at ``velocity_m_s`` [N].
    velocity_m_s : float
        Piston velocity [m/s].
    eta_per_s : float
        Fitted corner frequency η of the first-order command filter [1/s].
    eta_residual : float
        RMS misfit of that filter on the normalised force rise [-] (both on 401 uniform samples over the
        requested duration).
    rise_times_s : dict
        ``force_t63_s``, ``force_t90_s``, ``current_t63_s``, ``current_t90_s`` (against the static end
        state) and the filter's own ``filter_t63_s`` = 1/η [s].
    end_force_N : float
        Field-dependent force of the static end state [N].
    """

    t_s: NDArray[np.float64]
    current_A: NDArray[np.float64]
    force_N: NDArray[np.float64]
    velocity_m_s: float
    eta_per_s: float
    eta_residual: float
    rise_times_s: dict[str, float]
    end_force_N: float | None = None

    def to_frame(self) -> pd.DataFrame:
        """``t_s``, ``current_A``, ``force_N`` per time."""
        return pd.DataFrame({"t_s": self.t_s, "current_A": self.current_A, "force_N": self.force_N})

    def summary(self) -> dict[str, Any]:
        """JSON-ready rating: η, its residual, rise times, test velocity and final force."""
        return {
            "eta_per_s": self.eta_per_s,
            "eta_residual": self.eta_residual,
            "rise_times_s": self.rise_times_s,
            "velocity_m_s": self.velocity_m_s,
            "final_force_N": float(self.force_N[-1]),
            "end_force_N": self.end_force_N,
        }


def fit_command_filter(
    t_s: ArrayLike, force_N: NDArray[np.float64], final_N: float | None = None
) -> tuple[float, float]:
    """(η [1/s], RMS residual [-]) of F(t) = F_0 + ΔF (1 − e^(−η t)) fitted to a force rise, ΔF the change to
    ``final_N`` (the settled force; default the last sample) [N]."""
    t = np.asarray(t_s, dtype=np.float64)
    final = force_N[-1] if final_N is None else final_N
    y = (np.asarray(force_N, dtype=np.float64) - force_N[0]) / (final - force_N[0])
    t63 = rise_time(t, y, 0.63, final=1.0)
    guess = 1.0 / max(t63 if np.isfinite(t63) else t[-1], t[1])

    def residual(log_eta: NDArray[np.float64]) -> NDArray[np.float64]:
        misfit: NDArray[np.float64] = -np.expm1(-np.exp(log_eta[0]) * t) - y  # NumPy's ufuncs return Any
        return misfit

    fit = least_squares(residual, [np.log(guess)])
    return float(np.exp(fit.x[0])), float(np.sqrt(np.mean(fit.fun**2)))


def force_step(
    design: DamperDesign,
    model: PistonModel | None = None,
    velocity_m_s: float = TEST_VELOCITY,
    duration_s: float = 0.1,
    steps: int | None = None,
    progress: Progress | Callable[[str], None] | None = None,
) -> ForceStep:
    """The damper's field-dependent force after a full-current command step of its driver.

    Parameters
    ----------
    design : DamperDesign
        The damper (piston, hydraulics, driver).
    model : PistonModel, optional
        The meshed piston (default: the design's, at the default order).
    velocity_m_s : float
        Piston velocity at which the force is taken [m/s].
    duration_s, steps : float, int
        Time simulated at least [s] (adaptive steps go on until the response has settled) and, optionally,
        fixed time steps instead. Rise times and η are measured against the static end state.
    progress : mrdesign.progress.Progress, callable or None
        Where the transient reports (`mrdesign.progress.as_progress`).
    """
    piston = design.piston
    model = PistonModel(piston) if model is None else model
    target = design.driver.current_max_A
    drive = Drive(
        "regulator",
        current_A=target,
        supply_voltage_V=design.driver.supply_voltage_V,
        resistance_ohm=piston.coil_resistance,
    )
    response = step_response(model, drive, duration_s, steps=steps, progress=progress)
    tau = response.pole_tau_y_Pa
    lengths = np.array([b - a for a, b in piston.pole_spans()])
    tau = np.vstack([tau, response.end_pole_tau_y_Pa])  # the history, then the static end state
    segments = np.column_stack([tau, np.zeros(len(tau))])  # the poles, then the field-free rest of the gap
    field = GapField(
        np.array([target]),
        np.append(lengths, piston.piston_length - lengths.sum()),
        segments[-1:],
        "poles",
        pd.DataFrame(),
    )
    damper = MRDamper(design, piston_materials(piston)[0], field)
    flow = damper.annulus_area_m2 * velocity_m_s
    force = damper.annulus_area_m2 * damper.pressure_drop_at(flow, segments)
    force, end_force = force[:-1] - force[0], force[-1] - force[0]
    t = response.history.t_s
    # the filter is fitted on a uniform grid over the rating window: least squares on the adaptive steps
    # (dense where the field changes fast, sparse once settled) would weight the early rise more
    uniform = np.linspace(0.0, duration_s, 401)
    eta, misfit = fit_command_filter(uniform, np.interp(uniform, t, force), end_force)
    current = response.history.current_A
    rises = {
        "force_t63_s": rise_time(t, force, 0.63, end_force),
        "force_t90_s": rise_time(t, force, 0.9, end_force),
        "current_t63_s": rise_time(t, current, 0.63, target),
        "current_t90_s": rise_time(t, current, 0.9, target),
        "filter_t63_s": 1.0 / eta,
    }
    return ForceStep(t, current, force, velocity_m_s, eta, misfit, rises, float(end_force))
