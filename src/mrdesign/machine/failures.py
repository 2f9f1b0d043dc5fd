"""Errors of a machine run that cannot go on, each carrying the state where it stopped.

Both are `mrdesign.errors.ConvergenceError` (the command line exits with 3 on them): the run is not
reported as a result, since its numbers past that point would be meaningless.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConvergenceError

N_WORST = 5  # states listed in the message, largest error first


class IntegrationError(ConvergenceError):
    """The machine's integrator stopped.

    Parameters
    ----------
    reason : str
        What happened.
    t : float
        Time of the failure [s] (the start of the sample interval in which it happened).
    step : float or None
        Last step size tried [s] (None: not a failure of the step-size control).
    state : ndarray
        State vector at ``t`` (the last state the integrator accepted).
    state_names : list of str
        Name of each state.
    error_ratios : ndarray, optional
        Per state, the local error estimate of the last rejected step over its tolerance [-] (or, when an implicit
        stage had no solution, the stage's change of the state over its tolerance).

    Attributes
    ----------
    worst : list of (str, float)
        The states with the largest error ratios, largest first.
    """

    def __init__(
        self,
        reason: str,
        t: float,
        step: float | None,
        state: ArrayLike,
        state_names: Sequence[str],
        error_ratios: ArrayLike | None = None,
    ):
        self.reason, self.t = reason, float(t)
        self.step: float | None = None if step is None else float(step)
        self.state = np.array(state, dtype=float)
        self.state_names = list(state_names)
        self.error_ratios = None if error_ratios is None else np.array(error_ratios, dtype=float)
        self.worst: list[tuple[str, float]] = []
        if self.error_ratios is not None:
            ratios = np.where(np.isfinite(self.error_ratios), np.abs(self.error_ratios), np.inf)
            order = np.argsort(-ratios, kind="stable")[:N_WORST]
            self.worst = [(self.state_names[i], float(self.error_ratios[i])) for i in order]
        self.history = [] if step is None else [float(step)]  # ConvergenceError's history: the last step [s]
        worst = ", ".join(f"{name} {ratio:.3g}" for name, ratio in self.worst)
        RuntimeError.__init__(
            self,
            f"integration failed at t = {self.t:.6f} s: {reason}"
            + ("" if step is None else f" (last step {self.step:.3e} s)")
            + (f"; largest error / tolerance: {worst}" if worst else ""),
        )


class StepSizeCollapseError(IntegrationError):
    """The step size fell below the smallest the integrator takes (1e-12 s): the equations are too stiff or
    discontinuous there for the tolerance (a parameter typo such as a contact stiffness many orders too high)."""


class ContactPenetrationError(IntegrationError):
    """A contact (foot on the floor, tub stop, drum rim) sank deeper than
    `mrdesign.machine.model.PENETRATION_LIMIT_M` into its counterpart.

    Additional attributes: ``depth`` [m], the penetration reached, and ``limit`` [m].
    """

    def __init__(self, t: float, depth: float, limit: float, state: ArrayLike, state_names: Sequence[str]):
        self.depth, self.limit = float(depth), float(limit)
        super().__init__(
            f"contact penetration {1e3 * depth:.1f} mm beyond the {1e3 * limit:g} mm any contact law "
            "here is meant for (a contact stiffness too low for the loads, or a wrong clearance)",
            t,
            None,
            state,
            state_names,
        )
