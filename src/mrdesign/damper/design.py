"""A damper design file: the piston geometry plus the ``[damper]`` and ``[driver]`` sections.

``[damper]`` holds what the magnetostatics does not need: stroke, seal friction, the gas accumulator,
the fluid's compressibility and the gap-flow model. ``[driver]`` is the current amplifier. Every key has a
default, so a plain piston file is a complete design; unknown keys are errors.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from ..gapfield import YIELD_MODELS
from ..magnetics.cad import CadPiston
from ..magnetics.geometry import PistonGeometry, design_path
from ..integrity import StrPath
from ..io import read_toml
from ..schema import OMIT, Choice, Custom, Field, Number, Problems, check_table
from .electrics import CurrentDriver

ATMOSPHERE_PA = 101325.0
FLOW_MODELS = ("bingham", "approximate", "herschel-bulkley")

# The RD-1005-3 accumulator seen through Spencer et al. 1997: k1 x0 = 71.5 N on a 10 mm rod, k1 = 500 N/m.
_RD1005_ROD_AREA = np.pi * 0.005**2
RD1005_GAS_PRESSURE_PA = ATMOSPHERE_PA + 71.5 / _RD1005_ROD_AREA
"""Absolute gas pressure of the RD-1005-3 accumulator at mid-stroke, 1.012e6 Pa [Pa] (Spencer et al. 1997)."""
RD1005_GAS_VOLUME_M3 = RD1005_GAS_PRESSURE_PA * _RD1005_ROD_AREA**2 / 500.0  # isothermal: k = p A² / V
"""Gas volume of the RD-1005-3 accumulator at mid-stroke, 1.25e-5 m³ [m³] (Spencer et al. 1997)."""


@dataclass(frozen=True)
class Hydraulics:
    """Non-magnetic parameters of a single-rod mono-tube damper with a gas accumulator.

    The defaults reproduce the accumulator of the RD-1005-3 as identified by Spencer et al. 1997: the
    constant force k1·x0 = 71.5 N is the gas gauge pressure on the 10 mm rod (0.91 MPa) and the stiffness
    k1 = 500 N/m its isothermal spring κ p0 A_rod² / V_gas, which gives V_gas = 12.5 cm³.

    Parameters
    ----------
    stroke_m : float
        Total stroke [m]; the piston moves ±stroke/2 about mid-stroke (RD-1005-3: 53 mm).
    dead_length_m : float
        Fluid column beyond the stroke end in each chamber [m].
    friction_N : float
        Coulomb friction of the rod seal and piston [N] (assumed).
    friction_velocity_m_s : float
        Velocity over which the friction is smoothed, F_f tanh(v/v_f), in time simulations [m/s].
    gas_pressure_Pa : float
        Absolute gas pressure at mid-stroke [Pa].
    gas_volume_m3 : float
        Gas volume at mid-stroke [m³].
    polytropic_index : float
        Exponent κ of p V^κ = const for the gas [-] (1 isothermal, 1.4 adiabatic).
    bulk_modulus_Pa : float
        Effective bulk modulus of the fluid in the rebound chamber [Pa]; ``inf`` for incompressible.
    vapour_pressure_Pa : float
        Absolute pressure at which the fluid cavitates [Pa].
    flow_model : str
        ``bingham`` (exact plates), ``approximate`` (Yang et al. 2002) or ``herschel-bulkley``.
    yield_model : str
        ``poles``: each pole an active length at the τy of its mean |B|, the rest of the gap field free;
        ``profile``: τy(z) along the whole gap, fringing included (`mrdesign.gapfield`).
    flow_index : float
        Herschel–Bulkley exponent m [-] (1 is Bingham).
    consistency_Pa_sm : float or None
        Herschel–Bulkley consistency K [Pa s^m]; None takes the fluid's plastic viscosity.
    temperature_C : float
        Operating temperature [°C]; sets the coil resistance (the fluid's viscosity is taken at its
        datasheet value whatever the temperature).
    """

    stroke_m: float = 0.053
    dead_length_m: float = 0.005
    friction_N: float = 15.0
    friction_velocity_m_s: float = 1e-3
    gas_pressure_Pa: float = RD1005_GAS_PRESSURE_PA
    gas_volume_m3: float = RD1005_GAS_VOLUME_M3
    polytropic_index: float = 1.0
    bulk_modulus_Pa: float = 1.0e9
    vapour_pressure_Pa: float = 0.0
    flow_model: str = "bingham"
    yield_model: str = "poles"
    flow_index: float = 1.0
    consistency_Pa_sm: float | None = None
    temperature_C: float = 20.0
    source: str = field(default="damper", compare=False)

    def __post_init__(self) -> None:
        positive = ("stroke_m", "gas_pressure_Pa", "gas_volume_m3", "friction_velocity_m_s", "bulk_modulus_Pa")
        for name in positive:
            value = getattr(self, name)
            if not (value > 0 and (np.isfinite(value) or (name == "bulk_modulus_Pa" and value == np.inf))):
                raise InputError(f"must be a finite number > 0, got {value!r}", source=self.source, field=name)
        for name in ("dead_length_m", "friction_N", "vapour_pressure_Pa"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"must be a finite number >= 0, got {value!r}", source=self.source, field=name)
        if not (1.0 <= self.polytropic_index <= 1.67):
            raise InputError(
                f"must lie in 1…1.67, got {self.polytropic_index!r}", source=self.source, field="polytropic_index"
            )
        if self.flow_model not in FLOW_MODELS:
            raise InputError(
                f"must be one of {FLOW_MODELS}, got {self.flow_model!r}", source=self.source, field="flow_model"
            )
        if self.yield_model not in YIELD_MODELS:
            raise InputError(
                f"must be one of {YIELD_MODELS}, got {self.yield_model!r}", source=self.source, field="yield_model"
            )
        if not (0.1 <= self.flow_index <= 2.0):
            raise InputError(f"must lie in 0.1…2, got {self.flow_index!r}", source=self.source, field="flow_index")
        if self.consistency_Pa_sm is not None and not (
            np.isfinite(self.consistency_Pa_sm) and self.consistency_Pa_sm > 0
        ):
            raise InputError(
                f"must be a finite number > 0, got {self.consistency_Pa_sm!r}",
                source=self.source,
                field="consistency_Pa_sm",
            )
        if not (-40.0 <= self.temperature_C <= 150.0):
            raise InputError(
                f"must lie in -40…150 °C, got {self.temperature_C!r}", source=self.source, field="temperature_C"
            )
        if self.gas_pressure_Pa <= self.vapour_pressure_Pa:
            raise InputError("must exceed vapour_pressure_Pa", source=self.source, field="gas_pressure_Pa")


@dataclass(frozen=True)
class DamperDesign:
    """A complete damper: piston (magnetics), hydraulics and driver.

    Parameters
    ----------
    piston : Piston
        Piston, gap, coil and materials: parametric (`PistonGeometry`) or from
        CAD (`CadPiston`).
    hydraulics : Hydraulics
        Stroke, friction, accumulator, compressibility and flow model.
    driver : CurrentDriver
        Command voltage → coil current.
    """

    piston: PistonGeometry | CadPiston
    hydraulics: Hydraulics = Hydraulics()
    driver: CurrentDriver = CurrentDriver()

    @classmethod
    def from_toml(cls, path: StrPath, model_folder: StrPath | None = None) -> DamperDesign:
        """Read a design file (or a shipped design by name): piston sections, or a CAD ``[model]`` (its file in
        ``model_folder``, default the design's folder), plus optional ``[damper]`` and ``[driver]``."""
        path = design_path(path)
        return cls.from_dict(read_toml(path), str(path), path.stem, model_folder=model_folder)

    @classmethod
    def from_dict(
        cls,
        data: dict[str, Any],
        source: str = "",
        default_name: str = "design",
        model_folder: StrPath | None = None,
    ) -> DamperDesign:
        """A design from a design file's contents (sections as nested dictionaries), e.g. a sweep point's: relative
        material and model files resolve against the folder of ``source`` (a file's path; "" for the working
        folder), a CAD model must lie in ``model_folder`` (default that folder); ``default_name`` names a design
        without ``name``; ``source`` names it in messages."""
        piston: PistonGeometry | CadPiston
        if "model" in data:
            piston = CadPiston.from_dict(data, source=source, default_name=default_name, model_folder=model_folder)
        else:
            piston = PistonGeometry.from_dict(data, source=source, default_name=default_name)
        path = source or default_name  # for the records' sources; messages name ``source`` only
        problems = Problems(source)
        sections = {
            name: check_table(data.get(name, {}), spec, problems, section=name) for name, spec in SECTIONS.items()
        }
        problems.raise_if_any()
        hydraulics = Hydraulics(**sections["damper"], source=f"{path} [damper]")
        driver = CurrentDriver(**sections["driver"], source=f"{path} [driver]")
        if piston.rod_radius >= piston.housing_inner_radius:
            raise InputError("the rod must be thinner than the bore", source=source or None, field="piston.rod_radius")
        return cls(piston, hydraulics, driver)


def _bulk_modulus(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value == np.inf or 0 < value <= 1e12):
        raise InputError(f"must be a number in (0, 1e+12] Pa, or inf (incompressible), got {value!r}")
    return float(value)


def _n(unit: str, low: float, high: float, low_open: bool = False) -> Number:
    return Number(unit, low=low, high=high, low_open=low_open, default=OMIT)


SECTIONS: dict[str, dict[str, Field]] = {
    "damper": {  # lower bounds beyond any damper, so that a unit typo (MPa for Pa, cm^3 for m^3) is caught
        "stroke_m": _n("m", 1e-3, 2),
        "dead_length_m": _n("m", 0, 1),
        "friction_N": _n("N", 0, 1e5),
        "friction_velocity_m_s": _n("m/s", 1e-7, 10),
        "gas_pressure_Pa": _n("Pa", 1e4, 1e8),  # absolute: 0.1 bar
        "gas_volume_m3": _n("m^3", 1e-8, 1),  # 10 mm^3
        "polytropic_index": _n("-", 1, 1.67),
        "bulk_modulus_Pa": Custom(function=_bulk_modulus, default=OMIT),
        "vapour_pressure_Pa": _n("Pa", 0, 1e7),
        "flow_model": Choice(options=FLOW_MODELS, default=OMIT),
        "yield_model": Choice(options=YIELD_MODELS, default=OMIT),
        "flow_index": _n("-", 0.1, 2),
        "consistency_Pa_sm": _n("Pa s^m", 0, 1e6, True),
        "temperature_C": _n("degC", -40, 150),
    },
    "driver": {
        "current_max_A": _n("A", 1e-3, 100),
        "v_min": _n("V", 0, 1000),
        "v_max": _n("V", 0, 1000, True),
        "supply_voltage_V": _n("V", 0.1, 1000),
    },
}
"""The optional ``[damper]`` and ``[driver]`` sections of a design file: unit and range of every key (a missing
key takes the default of `Hydraulics` or `CurrentDriver`); the site's design-file reference lists them."""
