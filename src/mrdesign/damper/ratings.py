"""A damper's ratings: forces at the datasheet test points, coil electrics and its key figures.

The test points are those of the LORD RD-1005-3 product bulletin (peak-to-peak force at 5 cm/s, 1 A and at
20 cm/s, 0 A); every design is rated at them so that designs compare on the same footing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .design import ATMOSPHERE_PA, DamperDesign
from .electrics import Coil

if TYPE_CHECKING:
    from .hydraulics import MRDamper

RATING_POINTS = ((0.05, 1.0), (0.20, 0.0))
"""(velocity [m/s], current [A]) of the RD-1005-3 bulletin's test points."""


def rating_currents(design: DamperDesign) -> list[float]:
    """The currents of `RATING_POINTS` the design's driver reaches [A]."""
    return [c for _, c in RATING_POINTS if c <= design.driver.current_max_A]


def damper_ratings(design: DamperDesign, damper: MRDamper) -> dict[str, Any]:
    """Ratings at the datasheet points, coil electrics and the damper's key figures (JSON-ready, SI units).

    Parameters
    ----------
    design : DamperDesign
        The design (piston, hydraulics, driver).
    damper : MRDamper
        Its physical damper, with the gap field solved at least at `rating_currents` and at
        min(1 A, the driver's largest current).

    Returns
    -------
    dict
        ``ratings`` (peak-to-peak force [N] at each test point, cavitation flag), ``coil`` (wire length [m],
        resistance [Ω], inductance at 1 A [H], L/R [s], 90 % rise time [s]), ``areas_m2``, ``gap``, ``driver``
        and the accumulator's ``gas_force_N`` [N].
    """
    ratings = []
    for velocity, current in RATING_POINTS:
        if current > design.driver.current_max_A:
            continue
        f = damper.steady_force(0.0, np.array([-velocity, velocity]), current)
        ratings.append(
            {
                "velocity_m_s": velocity,
                "current_A": current,
                "force_pp_N": float(np.ptp(f.force_N)),
                "cavitating": bool(f.cavitating.any()),
            }
        )
    poles = damper.field.poles
    one = poles[np.isclose(poles["current_A"], min(1.0, design.driver.current_max_A))].iloc[0]
    coil = Coil.of_piston(design.piston, float(one["inductance_secant_H"]), design.hydraulics.temperature_C)
    return {
        "design": design.piston.name,
        "piston": design.piston.summary(),
        "areas_m2": {"annulus": damper.annulus_area_m2, "rod": damper.rod_area_m2, "bore": damper.full_area_m2},
        "gap": {
            "height_m": damper.gap_m,
            "mean_radius_m": damper.mean_radius_m,
            "pole_lengths_m": list(design.piston.pole_lengths),
            "length_m": design.piston.piston_length,
            "yield_model": damper.field.yield_model,
            "plate_model_error": damper.plate_model_error,
        },
        "ratings": ratings,
        "coil": {
            "wire_length_m": design.piston.wire_length,
            "temperature_C": coil.temperature_C,
            "resistance_ohm": coil.resistance_ohm,
            "inductance_at_1A_H": coil.inductance_H,
            "time_constant_s": coil.time_constant_s,
            "rise_time_90pct_to_1A_s": design.driver.rise_time(coil, float(one["current_A"])),
        },
        "driver": {
            "current_max_A": design.driver.current_max_A,
            "v_max": design.driver.v_max,
            "transconductance_A_per_V": design.driver.transconductance_A_per_V,
        },
        "gas_force_N": float(-damper.rod_area_m2 * (design.hydraulics.gas_pressure_Pa - ATMOSPHERE_PA)),
    }
