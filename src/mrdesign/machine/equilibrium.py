"""Static equilibrium of the machine at rest (drum not turning, unbalance at its start angle).

The unknowns are the small displacements of every body from the as-drawn geometry (world translation and body-frame
rotation vector); the case's horizontal position and heading are held, since with no horizontal load they are
undetermined (friction carries nothing at rest). The residual is the acceleration of every body computed by the
compiled equations of motion at zero velocity, so the constrained (composite) case needs no separate treatment: zero
accelerations with Baumgarte stabilisation also imply zero constraint violation. Each damper's internal states are
set to their static values (y = x, z = 0: the Bouc–Wen force is then k1 (x − x0)).
"""

from __future__ import annotations


import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import root

from ..errors import ConvergenceError
from .layout import CABINET_NODE, CASE, DAMPER_INSTALLED_LENGTH, GEN_SIZE, TUB, TUB_NODE
from .model import STANDARD_GRAVITY, Model
from .rotation import Floats, matrices

PINNED_CASE = (0, 2, 4)  # case x, z and rotation about the vertical axis


def nominal_state(model: Model, volts: ArrayLike | None = None) -> Floats:
    """The as-drawn state at rest: case at its centre of mass, tub and drum at the origin, all unrotated."""
    lay = model.layout
    y = np.zeros(model.n_state)
    y[lay.position(CASE)] = model.config.cabinet.cg
    for b in range(model.n_bodies):
        y[lay.quaternion(b).start] = 1.0
    y[lay.damper("u")] = np.zeros(model.n_dampers) if volts is None else np.asarray(volts, float)
    return y


def displaced(model: Model, base: Floats, dq: Floats, bristles_follow: bool = False) -> Floats:
    """``base`` moved by the generalised displacement ``dq`` (6 per body: Δr world [m], body rotation vector [rad]),
    with the dampers' internal states at their static values for the new geometry.

    ``bristles_follow=True`` sets each foot's LuGre bristle deflection to the foot's floor-plane displacement from
    ``base`` (feet sticking: the linearised friction is the bristle spring).
    """
    from .rotation import quat_rotate_body

    lay = model.layout
    y: Floats = base.copy()
    q = np.empty(4)
    for b in range(model.n_bodies):
        y[lay.position(b)] += dq[lay.generalised(b, "translation")]
        quat_rotate_body(base[lay.quaternion(b)].copy(), np.ascontiguousarray(dq[lay.generalised(b, "rotation")]), q)
        y[lay.quaternion(b)] = q
    strokes = damper_strokes(model, y)
    if bristles_follow:
        feet = foot_positions(model, y) - foot_positions(model, base)
        y[lay.bristles()] = base[lay.bristles()] + feet[:, [0, 2]].ravel()  # floor-plane (x, z) per foot
    y[lay.damper("y")] = strokes
    y[lay.damper("z")] = 0.0
    return y


def damper_strokes(model: Model, y: Floats) -> Floats:
    """Stroke x = L − L_installed of each damper [m] in the state ``y``."""
    lay, dampers = model.layout, model.par.dampers
    Rc, Rt = matrices(np.vstack([y[lay.quaternion(CASE)], y[lay.quaternion(TUB)]]))
    pa = y[lay.position(CASE)] + dampers[:, CABINET_NODE] @ Rc.T
    pb = y[lay.position(TUB)] + dampers[:, TUB_NODE] @ Rt.T
    strokes: Floats = np.linalg.norm(pb - pa, axis=1) - dampers[:, DAMPER_INSTALLED_LENGTH]
    return strokes


def foot_positions(model: Model, y: Floats) -> Floats:
    """World positions of the feet [m], (n_feet, 3)."""
    lay = model.layout
    Rc = matrices(y[lay.quaternion(CASE)])[0]
    feet: Floats = y[lay.position(CASE)] + model.par.feet @ Rc.T
    return feet


def accelerations(model: Model, y: Floats, t: float = 0.0, volts: ArrayLike | None = None) -> Floats:
    """Generalised accelerations (6 per body: world linear [m/s²], body angular [rad/s²]) at state ``y`` with
    the drum held at rest (θ = 0)."""
    command = np.zeros(model.n_dampers) if volts is None else np.asarray(volts, float)
    dy, _ = model.derivative(t, y, command, at_rest=True)
    return model.layout.generalised_rates(dy)


def static_equilibrium(model: Model, volts: ArrayLike | None = None, tol: float = 1e-9) -> Floats:
    """The state at rest in static equilibrium (zero velocities, t = 0).

    Raises
    ------
    ConvergenceError
        If the residual (largest body acceleration) does not fall below ``tol`` [m/s²].
    """
    base = nominal_state(model, volts)
    n = GEN_SIZE * model.n_bodies
    pinned = range(6) if model.fixed_cabinet else PINNED_CASE
    free = np.array([i for i in range(n) if i not in pinned])
    history: list[float] = []

    def residual(x: Floats) -> Floats:
        dq = np.zeros(n)
        dq[free] = x
        r: Floats = accelerations(model, displaced(model, base, dq), volts=volts)[free]
        history.append(float(np.max(np.abs(r))))
        return r

    # start with the case sunk into the floor by its share of the weight, so that the unilateral foot contacts are
    # inside their smooth branch from the first Jacobian on
    x0 = np.zeros(len(free))
    if not model.fixed_cabinet:
        x0[list(free).index(1)] = (
            -model.config.total_mass * STANDARD_GRAVITY / (model.n_feet * model.config.feet.k_normal)
        )
    sol = root(residual, x0, method="hybr", options={"xtol": 1e-14, "maxfev": 4000})
    final = np.max(np.abs(residual(sol.x)))
    if not final < tol:  # Powell's hybrid method can stall on large pitch (strong accumulator preloads)
        sol = root(residual, x0, method="lm", options={"xtol": 1e-15, "ftol": 1e-15, "maxiter": 4000})
        final = np.max(np.abs(residual(sol.x)))
    if not final < tol:
        raise ConvergenceError(
            f"static equilibrium not found ({sol.message}); largest acceleration {final:.3e} m/s^2 > {tol:g}",
            history[-20:],
        )
    dq = np.zeros(n)
    dq[free] = sol.x
    return displaced(model, base, dq)
