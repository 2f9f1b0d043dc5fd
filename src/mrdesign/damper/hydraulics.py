"""The physical single-rod mono-tube MR damper: areas, gap pressure drop, accumulator, force.

Sign conventions: x is the rod extension from mid-stroke [m], v = ẋ [m/s]; the force F [N] is what the
damper resists with, positive in tension (F > 0 when it is pulled out), as in Spencer et al. 1997. The
rebound chamber (1) lies on the rod side of the piston (annular area A_a = π(R_bore² − r_rod²)); the
compression chamber (2) on the other side (full area A_f) connects to a floating-piston gas accumulator,
so p2 is the gas pressure. Extension pushes the fluid of chamber 1 through the gap, Q = A_a v, and

    F = A_a (p1 − p2) − A_rod (p2 − p_atm) + F_f sgn(v)                                     (Yang et al. 2002)

In compression p1 = p2 − ΔP would fall below the vapour pressure when the gap drop exceeds the gas
pressure: the rebound chamber cavitates and the force saturates; both the steady force and the dynamic
model say so instead of returning negative absolute pressures.

The dynamic model adds compressibility of the rebound-chamber fluid (bulk modulus β) and the gas volume
as states, which gives the pre-yield stiffness and the force–velocity hysteresis of real dampers:

    dm1/dt = −Q(p1 − p2),     dV_g/dt = A_f ẋ − Q(p1 − p2),
    p1 = p_v + β max(m1 − V1(x), 0)/V1(x),     p2 = p_g0 (V_g0/V_g)^κ,

with m1 the fluid volume of chamber 1 relaxed to the vapour pressure p_v and V1 = A_a(stroke/2 + dead − x)
its geometric volume; m1 < V1 is a vapour cavity.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator

from ..errors import InputError
from ..magnetics.piston import piston_materials
from ..materials.mrfluid import MRFluid
from . import gapflow
from .design import ATMOSPHERE_PA, DamperDesign
from ..gapfield import GapField, gap_field
from ..integrity import StrPath
from ..progress import Progress


@dataclass(frozen=True)
class SteadyForce:
    """The steady (incompressible) damper force and its parts, arrays broadcast over x, v and τy [N, Pa].

    Attributes
    ----------
    force_N : ndarray
        Total force.
    gap_force_N : ndarray
        A_a (p1 − p2), the part the gap flow makes.
    gas_force_N : ndarray
        −A_rod (p2 − p_atm), the accumulator.
    friction_force_N : ndarray
        F_f sgn(v).
    pressure_drop_Pa : ndarray
        p1 − p2 across the piston.
    cavitating : ndarray of bool
        Where the rebound chamber would fall below the vapour pressure.
    """

    force_N: NDArray[np.float64]
    gap_force_N: NDArray[np.float64]
    gas_force_N: NDArray[np.float64]
    friction_force_N: NDArray[np.float64]
    pressure_drop_Pa: NDArray[np.float64]
    cavitating: NDArray[np.bool_]


class MRDamper:
    """Hydraulics of a design with a given MR fluid and gap field.

    Parameters
    ----------
    design : DamperDesign
        The damper.
    fluid : MRFluid
        The fluid in the gap (its plastic viscosity is the Bingham η and the default Herschel–Bulkley K).
    field : GapField
        Yield stress of the gap's segments against coil current (`mrdesign.gapfield`).
    """

    def __init__(self, design: DamperDesign, fluid: MRFluid, field: GapField):
        piston, h = design.piston, design.hydraulics
        self.design, self.fluid, self.hydraulics, self.field = design, fluid, h, field
        self.bore_radius_m = piston.housing_inner_radius
        self.rod_area_m2 = np.pi * piston.rod_radius**2
        self.full_area_m2 = np.pi * self.bore_radius_m**2
        self.annulus_area_m2 = self.full_area_m2 - self.rod_area_m2
        self.gap_m = piston.gap
        self.mean_radius_m = piston.mid_gap_radius
        self.width_m = 2 * np.pi * self.mean_radius_m
        self.segment_lengths_m = field.segment_lengths_m
        self.viscosity_Pa_s = fluid.plastic_viscosity
        self.consistency = h.consistency_Pa_sm or fluid.plastic_viscosity
        self.plate_model_error = gapflow.check_plate_approximation(
            self.mean_radius_m, self.gap_m, source=piston.source or piston.name
        )

    @classmethod
    def from_design(
        cls,
        design: DamperDesign,
        currents_A: ArrayLike,
        cache_dir: StrPath | None = None,
        progress: Progress | Callable[[str], None] | None = None,
    ) -> MRDamper:
        """The damper of a design, with its gap field solved (or read from the cache) at ``currents_A``."""
        fluid, _ = piston_materials(design.piston)
        field = gap_field(
            design.piston, currents_A, yield_model=design.hydraulics.yield_model, cache_dir=cache_dir, progress=progress
        )
        return cls(design, fluid, field)

    # --- gap ---------------------------------------------------------------------------------------------
    def pressure_drop(self, Q: ArrayLike, current_A: ArrayLike) -> NDArray[np.float64]:
        """Pressure drop over the whole gap p1 − p2 [Pa] for a flow Q [m³/s] from chamber 1 to 2.

        The segments of the gap field are in series, each with its own yield stress at ``current_A`` [A]
        (broadcast with Q).
        """
        return self.pressure_drop_at(Q, self.field.yield_stress(current_A))

    def pressure_drop_at(self, Q: ArrayLike, tau_segments: ArrayLike) -> NDArray[np.float64]:
        """Pressure drop [Pa] for a flow Q [m³/s] and given yield stresses, shape (..., n_segments) [Pa]."""
        Q = np.asarray(Q, dtype=np.float64)
        tau = np.asarray(tau_segments, dtype=np.float64)
        eta, w, g, h = self.viscosity_Pa_s, self.width_m, self.gap_m, self.hydraulics
        drop: NDArray[np.float64] = np.zeros(Q.shape)  # plus each segment's (broadcast with the yield stresses)
        for k, length in enumerate(self.segment_lengths_m):
            tau_k = tau[..., k]
            if h.flow_model == "bingham":
                gradient = gapflow.bingham_gradient(Q, tau_k, eta, w, g)
            elif h.flow_model == "herschel-bulkley":
                gradient = gapflow.herschel_bulkley_gradient(Q, tau_k, self.consistency, h.flow_index, w, g)
            else:
                drop = drop + gapflow.bingham_approximate_drop(Q, tau_k, eta, w, g, length, length, self.mean_radius_m)
                continue
            drop = drop + gradient * length
        return drop

    def yield_pressure_drop(self, current_A: ArrayLike) -> NDArray[np.float64]:
        """The drop below which the fluid does not flow, Σ 2 τy L / g [Pa] (exact plates)."""
        return 2.0 * self.field.yield_stress(current_A) @ self.segment_lengths_m / self.gap_m

    def flow_law(self, current_A: float, max_flow_m3_s: float) -> Callable[[ArrayLike], NDArray[np.float64]]:
        """Q(Δp): the flow through the gap for a pressure difference at a coil current [m³/s].

        Tabulated on a geometric flow grid up to ``max_flow_m3_s`` and interpolated monotonically
        (PCHIP); zero within the yield band; beyond the table linear with the end slope, where the drop
        is nearly linear in the flow (viscous dominated).
        """
        tau = self.field.yield_stress(current_A)
        q = np.concatenate(([0.0], np.geomspace(max_flow_m3_s * 1e-7, max_flow_m3_s, 600)))
        drop = self.pressure_drop_at(q, tau)
        # the drop as the flow starts: 2τy L/g exactly, 2.07 τy L/g by the approximation's c
        start = 2.07 / 2 if self.hydraulics.flow_model == "approximate" else 1.0
        drop[0] = start * self.yield_pressure_drop(current_A)
        keep = np.concatenate(([True], np.diff(drop) > 0))
        inverse = PchipInterpolator(drop[keep], q[keep], extrapolate=False)
        yield_drop, top = drop[0], drop[keep][-1]
        end_slope = float(inverse.derivative()(top))

        def flow(dp: ArrayLike) -> NDArray[np.float64]:
            dp = np.asarray(dp, dtype=np.float64)
            magnitude = np.abs(dp)
            inside = inverse(np.clip(magnitude, yield_drop, top))
            beyond = max_flow_m3_s + (magnitude - top) * end_slope
            q_of_dp = np.where(magnitude > top, beyond, np.where(magnitude > yield_drop, inside, 0.0))
            signed: NDArray[np.float64] = np.sign(dp) * q_of_dp  # NumPy's ufuncs are typed to return Any
            return signed

        return flow

    # --- accumulator and force ---------------------------------------------------------------------------
    def gas_pressure(self, gas_volume_m3: ArrayLike) -> NDArray[np.float64]:
        """Absolute gas pressure at a gas volume, p0 (V0/V)^κ [Pa]."""
        h = self.hydraulics
        return h.gas_pressure_Pa * (h.gas_volume_m3 / np.asarray(gas_volume_m3, dtype=np.float64)) ** h.polytropic_index

    def gas_volume(self, x: ArrayLike) -> NDArray[np.float64]:
        """Gas volume [m³] at extension x [m] with incompressible fluid: the rod leaves, the gas expands."""
        return self.hydraulics.gas_volume_m3 + self.rod_area_m2 * np.asarray(x, dtype=np.float64)

    def rebound_volume(self, x: ArrayLike) -> NDArray[np.float64]:
        """Geometric volume of the rebound (rod-side) chamber at extension x [m³]."""
        h = self.hydraulics
        return self.annulus_area_m2 * (h.stroke_m / 2 + h.dead_length_m - np.asarray(x, dtype=np.float64))

    def check_position(self, x: ArrayLike, field: str = "displacement") -> None:
        """Raise unless every |x| stays within half the stroke [m]."""
        half = self.hydraulics.stroke_m / 2
        x = np.asarray(x, dtype=np.float64)
        if not np.all(np.isfinite(x)) or np.any(np.abs(x) > half * (1 + 1e-12)):
            raise InputError(
                f"piston position must stay within ±{half:g} m (half the stroke), got up to "
                f"{np.nanmax(np.abs(x)):.4g} m",
                source=self.design.piston.name,
                field=field,
            )

    def steady_force(self, x: ArrayLike, v: ArrayLike, current_A: ArrayLike) -> SteadyForce:
        """Steady force of the incompressible damper at position x [m], velocity v [m/s] and coil current
        [A], all broadcast together."""
        h = self.hydraulics
        x, v = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(v, dtype=np.float64))
        self.check_position(x)
        p2 = self.gas_pressure(self.gas_volume(x))
        drop = self.pressure_drop(self.annulus_area_m2 * v, current_A)
        floor = h.vapour_pressure_Pa - p2
        cavitating = drop < floor
        drop = np.maximum(drop, floor)
        gap = self.annulus_area_m2 * drop
        gas = -self.rod_area_m2 * (p2 - ATMOSPHERE_PA)
        friction = h.friction_N * np.sign(v)
        return SteadyForce(
            gap + gas + friction,
            gap,
            np.broadcast_to(gas, gap.shape),
            np.broadcast_to(friction, gap.shape),
            drop,
            cavitating,
        )
