"""Coil electrics and the current driver that turns a command voltage into coil current.

The coil is a resistance (copper, temperature dependent) in series with the inductance the FEM computes
from the flux linkage; L/R is the electrical time constant. The driver is a current amplifier with a
linear transconductance from the command voltage (0…2.25 V, the command range of Spencer et al. 1997)
to the coil current; its supply voltage limits how fast it can force the current through the inductance.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError

if TYPE_CHECKING:
    from ..gapfield import AnyPiston

COMMAND_MAX_V = 2.25
"""Largest command voltage [V] of the driver of Spencer et al. (1997) (0…2.25 V): the default command range of
a driver, a parameter set, the fit and the controllers."""

COPPER_RESISTIVITY_20C = 1.7241e-8
"""Resistivity of annealed copper at 20 °C [Ω m] (IEC 60028, 100 % IACS)."""

COPPER_TEMPERATURE_COEFFICIENT = 0.00393
"""Temperature coefficient of the resistance of annealed copper at 20 °C [1/K] (IEC 60028)."""


def awg_diameter(gauge: int) -> float:
    """Bare diameter of American Wire Gauge ``gauge`` [m]: 0.127 mm · 92^((36 − n)/39) (ASTM B258)."""
    return 0.127e-3 * float(92.0 ** ((36 - gauge) / 39))


def copper_resistivity(temperature_C: float = 20.0) -> float:
    """Resistivity of annealed copper at ``temperature_C`` [°C], linear in temperature [Ω m]."""
    return COPPER_RESISTIVITY_20C * (1 + COPPER_TEMPERATURE_COEFFICIENT * (temperature_C - 20.0))


@dataclass(frozen=True)
class Coil:
    """The damper coil as an R–L circuit.

    Parameters
    ----------
    resistance_ohm : float
        DC resistance at ``temperature_C`` [Ω].
    inductance_H : float
        Inductance seen by the driver [H] (the FEM's secant value λ/I at the working current).
    temperature_C : float
        Coil temperature [°C].
    """

    resistance_ohm: float
    inductance_H: float
    temperature_C: float = 20.0

    @classmethod
    def of_piston(cls, geometry: AnyPiston, inductance_H: float, temperature_C: float = 20.0) -> Coil:
        """The coil of a piston: R from its wire (resistivity given at 20 °C), L from the FEM [H]."""
        return cls(geometry.coil_resistance, inductance_H, 20.0).at_temperature(temperature_C)

    @property
    def time_constant_s(self) -> float:
        """Electrical time constant L/R [s]."""
        return self.inductance_H / self.resistance_ohm

    def at_temperature(self, temperature_C: float) -> "Coil":
        """The same coil at another temperature (copper's resistance law) [°C]."""
        ratio = copper_resistivity(temperature_C) / copper_resistivity(self.temperature_C)
        return Coil(self.resistance_ohm * ratio, self.inductance_H, temperature_C)


@dataclass(frozen=True)
class CurrentDriver:
    """A current amplifier: I = I_max · (v − v_min)/(v_max − v_min) in steady state, or a calibrated one.

    A calibration is a monotone table of command voltages and coil currents, interpolated linearly. The
    fit uses one to *linearise* the command: the currents at which the damper's yield force grows by equal
    steps get equally spaced voltages, so that Spencer's laws, linear in the command, hold over the whole
    range although the steel saturates (`linearising_driver`).

    Parameters
    ----------
    current_max_A : float
        Coil current at the largest command [A].
    v_min, v_max : float
        Command voltage range [V] (Spencer et al. 1997: 0…2.25 V).
    supply_voltage_V : float
        Supply of the output stage [V]; it bounds the forcing voltage across the coil.
    calibration_V, calibration_A : tuple of float
        Optional calibration: command voltages from v_min to v_max [V] and the coil currents they give,
        from 0 to current_max_A [A], both strictly increasing; empty for the linear law.
    source : str
        Where the values were read from, for messages.
    """

    current_max_A: float = 2.0
    v_min: float = 0.0
    v_max: float = COMMAND_MAX_V
    supply_voltage_V: float = 12.0
    calibration_V: tuple[float, ...] = ()
    calibration_A: tuple[float, ...] = ()
    source: str = "driver"

    def __post_init__(self) -> None:
        for name in ("current_max_A", "supply_voltage_V"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"must be a finite number > 0, got {value!r}", source=self.source, field=name)
        if not (np.isfinite(self.v_min) and np.isfinite(self.v_max) and self.v_max > self.v_min >= 0):
            raise InputError(
                f"need 0 <= v_min < v_max, got {self.v_min!r}, {self.v_max!r}", source=self.source, field="v_max"
            )
        object.__setattr__(self, "calibration_V", tuple(float(v) for v in self.calibration_V))
        object.__setattr__(self, "calibration_A", tuple(float(i) for i in self.calibration_A))
        if self.calibration_V or self.calibration_A:
            v, i = np.array(self.calibration_V), np.array(self.calibration_A)
            if not (
                v.size == i.size >= 2
                and np.all(np.diff(v) > 0)
                and np.all(np.diff(i) > 0)
                and np.isclose(v[0], self.v_min)
                and np.isclose(v[-1], self.v_max)
                and np.isclose(i[0], 0.0)
                and np.isclose(i[-1], self.current_max_A)
            ):
                raise InputError(
                    "a calibration needs as many voltages as currents (at least 2), both strictly "
                    f"increasing, from {self.v_min:g} V at 0 A to {self.v_max:g} V at "
                    f"{self.current_max_A:g} A",
                    source=self.source,
                    field="calibration_V",
                )

    @property
    def transconductance_A_per_V(self) -> float:
        """Steady-state gain dI/dv [A/V] (its mean over the range for a calibrated driver)."""
        return self.current_max_A / (self.v_max - self.v_min)

    def current(self, voltage_V: ArrayLike) -> NDArray[np.float64]:
        """Steady coil current [A] for a command voltage [V] in the range v_min…v_max."""
        v = _within(voltage_V, self.v_min, self.v_max, "command voltage", "V", self.source, "voltage")
        if self.calibration_V:
            return np.interp(v, self.calibration_V, self.calibration_A)
        return (v - self.v_min) * self.transconductance_A_per_V

    def voltage(self, current_A: ArrayLike) -> NDArray[np.float64]:
        """Command voltage [V] that gives the coil current ``current_A`` [A], in the range 0…current_max_A."""
        i = _within(
            current_A, 0.0, self.current_max_A, "coil current (the driver's range)", "A", self.source, "current"
        )
        if self.calibration_V:
            return np.interp(i, self.calibration_A, self.calibration_V)
        return self.v_min + i / self.transconductance_A_per_V

    def rise_time(self, coil: Coil, current_A: float, fraction: float = 0.9) -> float:
        """Time for a 0 → ``current_A`` step to reach ``fraction`` of it with the full supply forcing [s].

        With the output stage saturated at the supply V_s, i(t) = (V_s/R)(1 − e^(−t R/L)), so
        t = −(L/R) ln(1 − f I R / V_s). Raises when the supply cannot drive that current at all.
        """
        target = fraction * current_A * coil.resistance_ohm / self.supply_voltage_V
        if target >= 1:
            raise InputError(
                f"the {self.supply_voltage_V:g} V supply drives at most "
                f"{self.supply_voltage_V / coil.resistance_ohm:.3g} A through "
                f"{coil.resistance_ohm:.3g} ohm, not {fraction * current_A:.3g} A",
                source=self.source,
                field="supply_voltage_V",
            )
        return -coil.time_constant_s * float(np.log1p(-target))

    def step_response(self, coil: Coil, current_A: float, t_s: ArrayLike) -> NDArray[np.float64]:
        """Coil current [A] after a 0 → ``current_A`` command step at t = 0, times ``t_s`` [s].

        The output stage forces the full supply until the current reaches its target and then holds it
        (an ideal current regulator limited by its supply voltage).
        """
        t = np.maximum(np.asarray(t_s, dtype=np.float64), 0.0)
        forced = self.supply_voltage_V / coil.resistance_ohm * -np.expm1(-t / coil.time_constant_s)
        return np.minimum(forced, current_A)


def linearising_driver(currents_A: ArrayLike, force_scale_N: ArrayLike, driver: CurrentDriver) -> CurrentDriver:
    """The driver, calibrated so that ``force_scale_N`` grows linearly with the command voltage.

    Parameters
    ----------
    currents_A : array_like
        Coil currents from 0 A up, increasing [A].
    force_scale_N : array_like
        A force that measures the damper's field-dependent part at each current (the fit uses the
        hysteretic force α z_max of its per-level parameters) [N]; must increase with the current.
    driver : CurrentDriver
        The driver whose range (v_min, v_max, current_max_A) and supply are kept.

    Returns
    -------
    CurrentDriver with the calibration v_k = v_min + (v_max − v_min)(F_k − F_0)/(F_N − F_0) at I_k, whose
    largest current is the last of ``currents_A``.
    """
    i = np.asarray(currents_A, dtype=np.float64)
    f = np.asarray(force_scale_N, dtype=np.float64)
    if not (i.size >= 2 and i[0] == 0 and np.all(np.diff(i) > 0) and np.all(np.diff(f) > 0)):
        raise InputError(
            "a linearised command needs at least two currents from 0 A up, with a force that grows "
            f"with the current; got currents {i.tolist()} A and forces {np.round(f, 1).tolist()} N",
            source=driver.source,
            field="calibration_A",
        )
    v = driver.v_min + (driver.v_max - driver.v_min) * (f - f[0]) / (f[-1] - f[0])
    return dataclasses.replace(driver, current_max_A=float(i[-1]), calibration_V=tuple(v), calibration_A=tuple(i))


def _within(
    values: ArrayLike, lo: float, hi: float, what: str, unit: str, source: str, field: str
) -> NDArray[np.float64]:
    """``values`` as an array, or an InputError naming the first one outside [lo, hi]."""
    x = np.asarray(values, dtype=np.float64)
    bad = ~((x >= lo) & (x <= hi))
    if np.any(bad):
        raise InputError(
            f"{what} must lie in {lo:g}…{hi:g} {unit}, got {float(np.atleast_1d(x)[np.atleast_1d(bad)][0]):g}",
            source=source,
            field=field,
        )
    return x
