"""The modified Bouc–Wen model of an MR damper (Spencer et al. 1997) and its simulation.

The damper force for a piston displacement history x(t) and a command voltage v(t) is

.. math::

    F &= c_1 \\dot y + k_1 (x - x_0) \\\\
    \\dot y &= \\frac{\\alpha z + c_0 \\dot x + k_0 (x - y)}{c_0 + c_1} \\\\
    \\dot z &= -\\gamma |\\dot x - \\dot y| z |z|^{n-1} - \\beta (\\dot x - \\dot y) |z|^n + A (\\dot x - \\dot y) \\\\
    \\dot u &= -\\eta (u - v)

with the linear laws α(u) = α_a + α_b u, c0(u) = c0a + c0b u, c1(u) = c1a + c1b u in the filtered command u.
Each damper carries three internal states: y [m], z [m] and u [V].

An optional extension lets the command filter fall at another rate than it rises, u̇ = −η_fall (u − v) while
v < u: an MR damper's field builds up through the coil's L/R against the driver's voltage limit but decays
through the driver's discharge path, so switching on and off need not take the same time (measured response
times of MR dampers: Koo, Goncalves & Ahmadian, Smart Mater. Struct. 15 (2006) 351-358). Without it
(``eta_fall`` = ``eta``, the default) the model is Spencer's.

A second optional extension limits the rate of the filtered command, u̇ = clip(−η (u − v), −r, r) with r the
``slew_rate`` [V/s]: a current driver with a voltage supply V_s raises the coil current no faster than V_s/L, so
a large command step is followed at a bounded rate before the first-order lag takes over (the driver-limited
current rise of Yang, Spencer, Jung & Carlson, J. Eng. Mech. 130(9) (2004) 1107-1114). It adds no state; without
it (no limit, the default) the model is Spencer's.

References
----------
B.F. Spencer Jr., S.J. Dyke, M.K. Sain, J.D. Carlson, "Phenomenological model for magnetorheological
dampers", J. Eng. Mech. 123(3) (1997) 230-238.
"""

from __future__ import annotations

import dataclasses
import numbers
from dataclasses import dataclass
from typing import Any
from pathlib import Path

import numpy as np
import pandas as pd
from numba import njit
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from ..errors import ConvergenceError, InputError
from ..io import read_toml
from ..schema import OMIT, AnyTable, Number, Problems, check_table
from .electrics import COMMAND_MAX_V
from ..numba_cache import KERNEL_OPTIONS, guard

THESIS_FILE = Path(__file__).parent / "data" / "spencer1997.toml"

# name: (unit, description); the order is the dataclass field order.
FIELDS = {
    "c0a": ("N s/m", "viscous damping at large velocity, at u = 0"),
    "c0b": ("N s/(m V)", "slope of c0 in the filtered command"),
    "k0": ("N/m", "stiffness at large velocity"),
    "c1a": ("N s/m", "viscous damping at low velocity (roll-off), at u = 0"),
    "c1b": ("N s/(m V)", "slope of c1 in the filtered command"),
    "k1": ("N/m", "accumulator stiffness"),
    "x0": ("m", "initial displacement of the accumulator spring"),
    "alpha_a": ("N/m", "Bouc-Wen force coefficient at u = 0"),
    "alpha_b": ("N/(m V)", "slope of alpha in the filtered command"),
    "gamma": ("1/m^2", "Bouc-Wen shape parameter"),
    "beta": ("1/m^2", "Bouc-Wen shape parameter"),
    "A": ("-", "Bouc-Wen shape parameter"),
    "n": ("-", "Bouc-Wen exponent"),
    "eta": ("1/s", "corner frequency of the first-order command filter"),
    "v_min": ("V", "lowest command voltage"),
    "v_max": ("V", "highest command voltage"),
    "eta_fall": ("1/s", "corner frequency of the command filter while u falls (default: eta)"),
    "slew_rate": ("V/s", "largest rate of change of the filtered command (default: no limit)"),
}
COMMAND_FIELDS = ("v_min", "v_max")
MODEL_FIELDS = tuple(k for k in FIELDS if k not in COMMAND_FIELDS)
# Parameters that multiply a force (scaled by BoucWenParameters.scaled).
FORCE_FIELDS = ("c0a", "c0b", "k0", "c1a", "c1b", "k1", "alpha_a", "alpha_b")
# Lower bounds (value, inclusive?) for the sign-constrained fields; the others need only be finite.
_LOWER = {
    "c0a": (0.0, False),
    "c1a": (0.0, False),
    "c0b": (0.0, True),
    "c1b": (0.0, True),
    "k0": (0.0, True),
    "k1": (0.0, True),
    "alpha_a": (0.0, True),
    "alpha_b": (0.0, True),
    "gamma": (0.0, True),
    "A": (0.0, False),
    "eta": (0.0, False),
    "eta_fall": (0.0, False),
    "slew_rate": (0.0, False),
    "v_min": (0.0, True),
}
N_RANGE = (1.0, 20.0)  # n < 1 makes the z equation non-Lipschitz at z = 0

# Ranges of a parameter file: the lower bounds above and upper bounds far beyond any MR damper built (Spencer's
# 1997 damper: c1a 2.8e4 N s/m, alpha_b 7e4 N/(m V), gamma 3.6e6 1/m^2), so a unit typo in a file is caught.
_C_MAX, _K_MAX, _SHAPE_MAX, F0_MAX = 1e8, 1e9, 1e12, 1e7
_FILE_RANGES = {
    "c0a": (0, _C_MAX, True),
    "c0b": (0, _C_MAX, False),
    "k0": (0, _K_MAX, False),
    "c1a": (0, _C_MAX, True),
    "c1b": (0, _C_MAX, False),
    "k1": (0, _K_MAX, False),
    "x0": (None, None, False),  # meaningless alone when k1 is small: the preload k1*x0 is bounded
    "alpha_a": (0, _K_MAX, False),
    "alpha_b": (0, _K_MAX, False),
    "gamma": (0, _SHAPE_MAX, False),
    "beta": (-_SHAPE_MAX, _SHAPE_MAX, False),
    "A": (1e-3, 1e8, False),  # Spencer's 301: at 1e-3 the hysteresis has no force
    "n": (*N_RANGE, False),
    "eta": (0.1, 1e6, False),  # 1/s: a command filter slower than 10 s is a unit typo
    "eta_fall": (0.1, 1e6, False),
    "slew_rate": (1e-3, 1e9, False),  # V/s; absent: no limit (math.inf in the dataclass)
    "v_min": (0, 1000.0, False),
    "v_max": (0, 1000.0, True),
}
OPTIONAL_FIELDS = ("eta_fall", "slew_rate")  # a file without them is Spencer's model (eta_fall = eta, no limit)
FILE_SCHEMA = {
    k: (
        Number(FIELDS[k][0], low=lo, high=hi, low_open=open_, default=OMIT)
        if k in OPTIONAL_FIELDS
        else Number(FIELDS[k][0], low=lo, high=hi, low_open=open_)
    )
    for k, (lo, hi, open_) in _FILE_RANGES.items()
    if k in MODEL_FIELDS
}
"""The ``[parameters]`` table of a parameter file: unit and allowed range of every model field."""
COMMAND_SCHEMA = {
    k: Number("V", low=lo, high=hi, low_open=open_, default=d)
    for (k, (lo, hi, open_)), d in zip(((k, _FILE_RANGES[k]) for k in COMMAND_FIELDS), (0.0, COMMAND_MAX_V))
}
"""The optional ``[command]`` table: the command voltage range [V] (default 0…2.25 V)."""


@dataclass(frozen=True)
class BoucWenParameters:
    """Parameters of the modified Bouc–Wen model of Spencer et al. (1997), in SI units.

    Parameters
    ----------
    c0a, c0b : float
        Viscous damping at large velocity c0 = c0a + c0b u [N s/m], [N s/(m V)].
    k0 : float
        Stiffness at large velocity [N/m].
    c1a, c1b : float
        Viscous damping producing the low-velocity roll-off, c1 = c1a + c1b u [N s/m], [N s/(m V)].
    k1 : float
        Accumulator stiffness [N/m].
    x0 : float
        Initial displacement of the accumulator spring [m]; k1·x0 is a constant force.
    alpha_a, alpha_b : float
        Bouc–Wen force coefficient α = alpha_a + alpha_b u [N/m], [N/(m V)].
    gamma, beta : float
        Shape of the hysteresis loop [1/m²] (for n = 2).
    A : float
        Shape of the hysteresis loop [-].
    n : float
        Bouc–Wen exponent [-], 1 <= n <= 20.
    eta : float
        Corner frequency of the command filter u̇ = −η(u − v) [1/s] (while u rises, with ``eta_fall``).
    v_min, v_max : float
        Range of the command voltage v [V], 0 <= v_min < v_max.
    eta_fall : float, optional
        Corner frequency of the command filter while u falls (v < u) [1/s]; default ``eta`` (Spencer's model).
    slew_rate : float, optional
        Largest rate |u̇| of the filtered command [V/s]; default ``inf``, no limit (Spencer's model).

    References
    ----------
    B.F. Spencer Jr., S.J. Dyke, M.K. Sain, J.D. Carlson, J. Eng. Mech. 123(3) (1997) 230-238.
    """

    c0a: float
    c0b: float
    k0: float
    c1a: float
    c1b: float
    k1: float
    x0: float
    alpha_a: float
    alpha_b: float
    gamma: float
    beta: float
    A: float
    n: float
    eta: float
    v_min: float = 0.0
    v_max: float = COMMAND_MAX_V
    eta_fall: float | None = None
    slew_rate: float | None = None

    def __post_init__(self):
        if self.eta_fall is None:
            object.__setattr__(self, "eta_fall", self.eta)
        if self.slew_rate is None or self.slew_rate == np.inf:
            object.__setattr__(self, "slew_rate", np.inf)
        for name in FIELDS:
            value = getattr(self, name)
            if not (name == "slew_rate" and value == np.inf):
                object.__setattr__(self, name, check_parameter(name, value, self._source))
        object.__setattr__(self, "_packed", np.array([getattr(self, k) for k in PACKED_ORDER], dtype=float))
        if not self.gamma + self.beta > 0:
            raise InputError(
                f"gamma + beta must be > 0 1/m^2 for a bounded hysteretic variable z, got "
                f"gamma = {self.gamma!r}, beta = {self.beta!r}",
                source=self._source,
                field="beta",
            )
        if not self.v_max > self.v_min:
            raise InputError(
                f"must be > v_min = {self.v_min!r} V, got {self.v_max!r}", source=self._source, field="v_max"
            )

    # dataclasses.replace and the constructor do not know a source; from_toml sets it for messages.
    _source = None

    @classmethod
    def from_toml(cls, path) -> "BoucWenParameters":
        """Read a parameter file: a ``[parameters]`` table with every model field, an optional ``[command]``
        table (v_min, v_max [V]) and an optional free-form ``[metadata]`` table. Instead of ``x0`` the table may
        give the accumulator preload ``f0 = k1·x0`` [N] (with k1 > 0), the combination a fit identifies.

        Every value has a physical upper bound (`FILE_SCHEMA`, beyond any damper built, so a unit typo
        is caught); all problems of the file are reported at once.

        Raises
        ------
        InputError
            On a missing or unknown section or key, a non-numeric value or a value out of its range.
        """
        path = Path(path)
        return cls.from_dict(read_toml(path), str(path))

    @classmethod
    def from_dict(cls, data: dict, source: str = "parameters") -> "BoucWenParameters":
        """The parameters of a parameter file's contents (``[parameters]``, ``[command]``, ``[metadata]`` as nested
        dictionaries; see `from_toml`); ``source`` names them in messages."""
        problems = Problems(source)
        top = check_table(
            data,
            {"parameters": AnyTable(), "command": AnyTable(default={}), "metadata": AnyTable(default={})},
            problems,
        )
        given = data.get("parameters")
        table: dict[str, Any] = given if isinstance(given, dict) else {}
        spec = dict(FILE_SCHEMA)
        if "f0" in table:  # the preload k1*x0 [N] instead of x0 (mrdesign fit writes it)
            spec.pop("x0")
            spec["f0"] = Number("N", -F0_MAX, F0_MAX)
            if "x0" in table:
                problems.add("parameters.f0", "give x0 or the preload f0 = k1*x0, not both")
        values = check_table(table, spec, problems, section="parameters") if "parameters" in top else {}
        if "command" in top:
            values.update(check_table(top["command"], COMMAND_SCHEMA, problems, section="command"))
        if "f0" in values and "k1" in values:
            f0, k1 = values.pop("f0"), values["k1"]
            if k1 <= 0 and f0 != 0:
                problems.add("parameters.k1", f"a preload f0 needs k1 > 0 N/m (x0 = f0/k1), got k1 = {k1!r}")
            values["x0"] = f0 / k1 if k1 > 0 else 0.0
        elif "x0" in values and "k1" in values and abs(values["k1"] * values["x0"]) > F0_MAX:
            problems.add(
                "parameters.x0",
                f"the preload k1*x0 = {values['k1'] * values['x0']:.4g} N must be within "
                f"+-{F0_MAX:g} N, got x0 = {values['x0']!r} m",
            )
        problems.raise_if_any()
        obj = cls.__new__(cls)
        object.__setattr__(obj, "_source", source)
        cls.__init__(obj, **values)
        return obj

    @classmethod
    def thesis(cls) -> "BoucWenParameters":
        """The published parameter set of Spencer et al. (1997), 0…2.25 V (shipped ``data/spencer1997.toml``)."""
        return cls.from_toml(THESIS_FILE)

    def to_dict(self) -> dict:
        """All fields as a plain ``{name: float}`` dictionary (SI units, see `FIELDS`); ``slew_rate`` only when
        the filter has a limit (a finite value)."""
        return {name: float(getattr(self, name)) for name in FIELDS if np.isfinite(getattr(self, name))}

    def replace(self, **changes) -> "BoucWenParameters":
        """A copy with some fields changed (validated like the constructor)."""
        return dataclasses.replace(self, **changes)

    def scaled(self, force_factor: float) -> "BoucWenParameters":
        """A damper whose force is ``force_factor`` times this one's for the same motion and command.

        Multiplies every force-carrying parameter (c0a, c0b, k0, c1a, c1b, k1, alpha_a, alpha_b); x0, gamma, beta,
        A, n and eta are unchanged, so the internal states and the loop shapes stay the same.
        """
        factor = check_parameter("force_factor", force_factor, None)
        if not factor > 0:
            raise InputError(f"must be a finite number > 0, got {force_factor!r}", field="force_factor")
        return self.replace(**{name: getattr(self, name) * factor for name in FORCE_FIELDS})

    def alpha(self, u):
        """Bouc–Wen force coefficient α [N/m] at filtered command ``u`` [V]."""
        return self.alpha_a + self.alpha_b * u

    def c0(self, u):
        """Viscous damping at large velocity c0 [N s/m] at filtered command ``u`` [V]."""
        return self.c0a + self.c0b * u

    def c1(self, u):
        """Low-velocity viscous damping c1 [N s/m] at filtered command ``u`` [V]."""
        return self.c1a + self.c1b * u

    @property
    def z_max(self) -> float:
        """Bound of the hysteretic variable |z| <= (A / (gamma + beta))^(1/n) [m]."""
        return (self.A / (self.gamma + self.beta)) ** (1.0 / self.n)

    @property
    def accumulator_force(self) -> float:
        """The constant accumulator force −k1·x0 at x = 0 [N]."""
        return -self.k1 * self.x0

    def packed(self) -> np.ndarray:
        """The model parameters as the float array the compiled kernels read (`PACKED_ORDER`, SI)."""
        packed: np.ndarray = getattr(self, "_packed")  # noqa: B009 (set in __post_init__, not a declared field)
        return packed.copy()


PACKED_ORDER = (
    "c0a", "c0b", "k0", "c1a", "c1b", "k1", "x0", "alpha_a", "alpha_b", "gamma", "beta", "A", "n", "eta", "eta_fall",
    "slew_rate",
)  # fmt: skip
"""Order of the parameters in `BoucWenParameters.packed` (the compiled kernels' parameter vector)."""


@njit(**KERNEL_OPTIONS)
def hysteresis(alpha, c0, c1, k0, gamma, beta, A, n, y, z, x, xdot):
    """The Spencer et al. (1997) internal dynamics at a fixed filtered command: the one compiled kernel.

    Every simulation of the model (`state_rates`, the fit's batch simulator, the washing machine's dampers)
    evaluates the equations here; numba compiles it into each caller.

    Parameters
    ----------
    alpha, c0, c1, k0 : float
        α [N/m], c0 [N s/m], c1 [N s/m] at the filtered command, and k0 [N/m].
    gamma, beta, A, n : float
        Loop shape γ [1/m²], β [1/m²], A [-] and exponent n [-] (n = 2, the published value, avoids the power).
    y, z : float
        Internal displacement y [m] and hysteretic variable z [m].
    x, xdot : float
        Piston displacement [m] and velocity [m/s].

    Returns
    -------
    ydot, zdot : float
        ẏ [m/s] and ż [m/s].
    dzdot_drel : float
        ∂ż/∂(ẋ − ẏ) at fixed z [-].
    dzdot_dz : float
        ∂ż/∂z at fixed ẋ − ẏ [1/s] (`hysteresis_jacobian` adds the dependence through ẏ).
    """
    den = c0 + c1
    ydot = (alpha * z + c0 * xdot + k0 * (x - y)) / den
    rel = xdot - ydot
    az = abs(z)
    azn1 = az if n == 2.0 else az ** (n - 1.0)  # |z|^(n-1)
    azn = azn1 * az
    sr = 1.0 if rel > 0.0 else (-1.0 if rel < 0.0 else 0.0)
    sz = 1.0 if z > 0.0 else (-1.0 if z < 0.0 else 0.0)
    zdot = rel * (A - beta * azn) - gamma * abs(rel) * z * azn1
    dzdot_drel = A - beta * azn - gamma * sr * z * azn1
    dzdot_dz = -n * azn1 * (gamma * abs(rel) + beta * rel * sz)
    return ydot, zdot, dzdot_drel, dzdot_dz


@njit(**KERNEL_OPTIONS)
def hysteresis_jacobian(alpha, c0, c1, k0, gamma, beta, A, n, y, z, x, xdot):
    """ẏ [m/s], ż [m/s] and the Jacobian j11, j12, j21, j22 = ∂(ẏ, ż)/∂(y, z) [1/s] at a fixed command, from
    `hysteresis` by the chain rule through ẏ (same arguments)."""
    ydot, zdot, dzr, dzz = hysteresis(alpha, c0, c1, k0, gamma, beta, A, n, y, z, x, xdot)
    den = c0 + c1
    j11 = -k0 / den
    j12 = alpha / den
    return ydot, zdot, j11, j12, -dzr * j11, -dzr * j12 + dzz


@njit(**KERNEL_OPTIONS)
def damper_rates(bw, y, z, u, x, xdot, v):
    """(ẏ [m/s], ż [m/s], u̇ [V/s], F [N]) of one damper with the packed parameters ``bw`` (`PACKED_ORDER`)
    at command ``v`` [V]; F > 0 resists a positive (extending) piston velocity."""
    c1 = bw[3] + bw[4] * u
    ydot, zdot, _, _ = hysteresis(
        bw[7] + bw[8] * u, bw[0] + bw[1] * u, c1, bw[2], bw[9], bw[10], bw[11], bw[12], y, z, x, xdot
    )
    eta = bw[13] if v >= u else bw[14]  # the filter rises at eta, falls at eta_fall
    udot = min(max(-eta * (u - v), -bw[15]), bw[15])  # at most the slew rate (inf: no limit)
    return ydot, zdot, udot, c1 * ydot + bw[5] * (x - bw[6])


@njit(**KERNEL_OPTIONS)
def damper_zdot(bw, y, z, u, x, xdot):
    """ż [m/s], its derivative ∂ż/∂z [1/s] (through ẏ as well) and the relative velocity ẋ − ẏ [m/s], whose sign
    changes are kinks of ż, of one damper with the packed parameters ``bw`` at fixed x, ẋ, y, u."""
    ydot, zdot, _, _, _, j22 = hysteresis_jacobian(
        bw[7] + bw[8] * u, bw[0] + bw[1] * u, bw[3] + bw[4] * u, bw[2], bw[9], bw[10], bw[11], bw[12], y, z, x, xdot
    )
    return zdot, j22, xdot - ydot


@njit(**KERNEL_OPTIONS)
def _rates_many(bw, y, z, u, x, xdot, v, out):
    for i in range(y.shape[0]):
        out[0, i], out[1, i], out[2, i], out[3, i] = damper_rates(bw, y[i], z[i], u[i], x[i], xdot[i], v[i])


for _kernel in (hysteresis, hysteresis_jacobian, damper_rates, damper_zdot, _rates_many):
    guard(_kernel)  # an unreadable cache entry is recompiled with a warning (see mrdesign.numba_cache)


def check_parameter(name, value, source, field=None) -> float:
    """Validate one parameter value; return it as float or raise `InputError` naming the field."""
    field = field or name
    unit = FIELDS.get(name, ("-",))[0]
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"must be a number [{unit}], got {value!r}", source=source, field=field)
    value = float(value)
    if not np.isfinite(value):
        raise InputError(f"must be finite [{unit}], got {value!r}", source=source, field=field)
    if name in _LOWER:
        low, inclusive = _LOWER[name]
        if value < low or (value == low and not inclusive):
            rel = ">=" if inclusive else ">"
            raise InputError(f"must be {rel} {low:g} {unit}, got {value!r}", source=source, field=field)
    if name == "n" and not N_RANGE[0] <= value <= N_RANGE[1]:
        raise InputError(f"must be in [{N_RANGE[0]:g}, {N_RANGE[1]:g}], got {value!r}", source=source, field=field)
    return value


def check_command(p: BoucWenParameters, v) -> None:
    """Raise `InputError` if a command voltage lies outside [v_min, v_max] (or is NaN).

    The caller clips the command (a controller's saturation is part of the controller, not of the damper).
    """
    tol = 1e-12 * max(abs(p.v_max), 1.0)
    if isinstance(v, numbers.Real):
        ok = p.v_min - tol <= float(v) <= p.v_max + tol
    else:
        v = np.asarray(v, dtype=float)
        ok = bool(np.all((v >= p.v_min - tol) & (v <= p.v_max + tol)))
    if not ok:
        bad = v if isinstance(v, numbers.Real) else v[~((v >= p.v_min - tol) & (v <= p.v_max + tol))].flat[0]
        raise InputError(
            f"command voltage must be in [{p.v_min:g}, {p.v_max:g}] V (clip it before calling the "
            f"damper model), got {bad!r}",
            field="v",
        )


def state_rates(p: BoucWenParameters, y, z, u, x, xdot, v):
    """Rates of the internal states and the damper force (Spencer et al. 1997), elementwise.

    Parameters
    ----------
    p : BoucWenParameters
        The damper.
    y, z, u : float or ndarray
        Internal states: internal displacement y [m], hysteretic variable z [m], filtered command u [V].
    x, xdot : float or ndarray
        Piston displacement [m] and velocity [m/s].
    v : float or ndarray
        Command voltage [V], within [p.v_min, p.v_max] (the caller clips it).

    Returns
    -------
    ydot : float or ndarray
        Rate of y [m/s].
    zdot : float or ndarray
        Rate of z [m/s].
    udot : float or ndarray
        Rate of u [V/s].
    force : float or ndarray
        Damper force F [N] in the sign of Spencer et al.: positive when it resists a positive piston velocity,
        so the damper pushes on whatever drives the piston with −F.

    Raises
    ------
    InputError
        If ``v`` lies outside [v_min, v_max].
    """
    check_command(p, v)
    values = (y, z, u, x, xdot, v)
    packed = getattr(p, "_packed")  # noqa: B009 (undeclared: the kernels' array, uncopied; packed() copies)
    if all(isinstance(a, numbers.Real) for a in values):  # one point (an ODE solver's callback): no arrays
        return damper_rates(packed, *(float(a) for a in values))
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in values))
    shape = arrays[0].shape
    out = np.empty((4, arrays[0].size))
    lanes = [np.ascontiguousarray(a).ravel() for a in arrays]
    _rates_many(packed, *lanes, out)  # type: ignore[call-arg]  # numba's Dispatcher stub takes no arguments
    if not shape:
        return tuple(float(r[0]) for r in out)
    return tuple(r.reshape(shape) for r in out)


def state_jacobian(p: BoucWenParameters, y, z, u, x, xdot, v=None):
    """Jacobian of (ydot, zdot, udot) with respect to the states (y, z, u), for one damper.

    Parameters
    ----------
    p : BoucWenParameters
        The damper.
    y, z, u, x, xdot : float
        States [m], [m], [V] and piston displacement [m] and velocity [m/s].
    v : float, optional
        Command [V]: the filter's rate is ``eta_fall`` while v < u (default: ``eta``), and u̇ does not depend on
        u while it runs at the slew rate.

    Returns
    -------
    ndarray, shape (3, 3)
        ∂(ydot, zdot, udot)/∂(y, z, u) in SI units.
    """
    c0, c1, alpha = p.c0(u), p.c1(u), p.alpha(u)
    ydot, _, dzr, dzz = hysteresis(alpha, c0, c1, p.k0, p.gamma, p.beta, p.A, p.n, y, z, x, xdot)
    den = c0 + c1
    dyd = np.array([-p.k0 / den, alpha / den, (p.alpha_b * z + p.c0b * xdot - ydot * (p.c0b + p.c1b)) / den])
    jac = np.zeros((3, 3))
    jac[0] = dyd
    jac[1] = -dzr * dyd
    jac[1, 1] += dzz
    eta = p.eta_fall if v is not None and v < u and p.eta_fall is not None else p.eta
    limited = v is not None and abs(eta * (u - v)) > p.slew_rate
    jac[2, 2] = 0.0 if limited else -eta
    return jac


def _as_function(values, t, name):
    """A callable of time from a callable, a scalar or samples at the times ``t`` (linear in between)."""
    if callable(values):
        return values
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 0:
        return lambda s: float(arr)
    if arr.shape != t.shape:
        raise InputError(
            f"must be a scalar, a callable or an array of {t.size} samples (one per time), got shape {arr.shape}",
            field=name,
        )
    if not np.all(np.isfinite(arr)):
        raise InputError(f"must be finite, NaN/inf at sample {int(np.flatnonzero(~np.isfinite(arr))[0])}", field=name)
    return lambda s: np.interp(s, t, arr)


def _motion(t, x, xdot):
    """Callables x(t) [m] and ẋ(t) [m/s] from arrays (cubic interpolation) or callables."""
    if callable(x):
        if xdot is None:
            h = 1e-7  # central difference; truncation ~h² x''', round-off ~eps·|x|/h, both negligible here
            return x, lambda s: (x(s + h) - x(s - h)) / (2 * h)
        return x, _as_function(xdot, t, "xdot")
    x = np.asarray(x, dtype=float)
    if x.shape != t.shape:
        raise InputError(
            f"must be a callable or an array of {t.size} samples (one per time), got shape {x.shape}", field="x"
        )
    if not np.all(np.isfinite(x)):
        raise InputError(f"must be finite, NaN/inf at sample {int(np.flatnonzero(~np.isfinite(x))[0])}", field="x")
    if xdot is None:
        spline = CubicSpline(t, x)
    elif callable(xdot):
        return CubicSpline(t, x), xdot
    else:
        xd = np.asarray(xdot, dtype=float)
        if xd.shape != t.shape or not np.all(np.isfinite(xd)):
            raise InputError(f"must be {t.size} finite samples (one per time)", field="xdot")
        spline = CubicHermiteSpline(t, x, xd)  # x and ẋ consistent between samples
    return spline, spline.derivative()


def simulate(
    p: BoucWenParameters, t, x, v, xdot=None, state0=None, method="LSODA", rtol=1e-7, atol=None, max_step=None
) -> pd.DataFrame:
    """Force of the damper for a displacement history x(t) and a command history v(t).

    Integrates the internal states with a stiff-capable scipy integrator (LSODA by default, with the analytic
    Jacobian `state_jacobian`).

    Parameters
    ----------
    p : BoucWenParameters
        The damper.
    t : array_like
        Output times [s], strictly increasing; the simulation runs from t[0] to t[-1].
    x : array_like or callable
        Piston displacement [m]: samples at ``t`` (interpolated by a cubic spline, Hermite if ``xdot`` samples are
        given) or a function of time.
    v : float, array_like or callable
        Command voltage [V] in [v_min, v_max]: a constant, samples at ``t`` (linear in between) or a function of
        time (use a function for steps).
    xdot : array_like or callable, optional
        Piston velocity [m/s]. Default: the derivative of the spline through ``x``, or a central difference of a
        callable ``x``.
    state0 : tuple of float, optional
        Initial (y [m], z [m], u [V]). Default: (x(t0), 0, v(t0)), a damper at rest with a settled command.
    method : str
        ``solve_ivp`` method: "LSODA" (default; switches between Adams and BDF as the stiffness requires), "Radau" or
        "BDF" (stiff); explicit methods work with small steps.
    rtol : float
        Relative tolerance.
    atol : float or sequence of 3 floats, optional
        Absolute tolerances of (y, z, u). Default: rtol times (max |x| or 1 mm, z_max, v_max).
    max_step : float, optional
        Largest step [s]; default the largest spacing of ``t`` (so no command feature between outputs is skipped).

    Returns
    -------
    pandas.DataFrame
        Columns t_s, x_m, xdot_m_s, F_N, y_m, z_m, u_V, v_V at the times ``t``.

    Raises
    ------
    InputError
        On bad times, samples or commands.
    ConvergenceError
        If the integrator fails.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)):
        raise InputError("must be a 1-D array of at least 2 finite times [s]", field="t")
    if np.any(np.diff(t) <= 0):
        raise InputError(
            f"must increase strictly; not at index {int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1}", field="t"
        )
    x_of_t, xdot_of_t = _motion(t, x, xdot)
    v_of_t = _as_function(v, t, "v")
    if not callable(v):
        check_command(p, np.asarray(v, dtype=float))
    if state0 is None:
        state0 = (float(x_of_t(t[0])), 0.0, float(v_of_t(t[0])))
    state0 = np.asarray(state0, dtype=float)
    if state0.shape != (3,) or not np.all(np.isfinite(state0)):
        raise InputError("must be three finite numbers (y [m], z [m], u [V])", field="state0")
    if atol is None:
        x_scale = float(np.max(np.abs(x_of_t(t)))) or 1e-3
        atol = rtol * np.array([max(x_scale, 1e-3), p.z_max, max(p.v_max, 1.0)])
    if max_step is None:
        max_step = float(np.max(np.diff(t)))

    def rhs(s, q):
        ydot, zdot, udot, _ = state_rates(p, q[0], q[1], q[2], x_of_t(s), xdot_of_t(s), v_of_t(s))
        return np.array([ydot, zdot, udot])

    def jac(s, q):
        return state_jacobian(p, q[0], q[1], q[2], x_of_t(s), xdot_of_t(s), v_of_t(s))

    options = {"jac": jac} if method in ("Radau", "BDF", "LSODA") else {}
    sol = solve_ivp(
        rhs, (t[0], t[-1]), state0, method=method, t_eval=t, rtol=rtol, atol=atol, max_step=max_step, **options
    )
    if not sol.success:
        raise ConvergenceError(
            f"Bouc-Wen integration ({method}) failed at t = {sol.t[-1] if sol.t.size else t[0]:g} s: {sol.message}",
            history=[],
        )
    y, z, u = sol.y
    xs, xds, vs = (np.asarray(f(t), dtype=float) * np.ones_like(t) for f in (x_of_t, xdot_of_t, v_of_t))
    _, _, _, force = state_rates(p, y, z, u, xs, xds, vs)
    return pd.DataFrame({"t_s": t, "x_m": xs, "xdot_m_s": xds, "F_N": force, "y_m": y, "z_m": z, "u_V": u, "v_V": vs})
