"""Magnetostatic analysis of an MR piston: from a :class:`~mrdesign.geometry.PistonGeometry` and a coil
current to the flux density in each pole gap, the flux linkage, inductances and stored energy.

Definitions (DESIGN.md §3.1), per pole of axial extent [z_a, z_b] and mid-gap radius r_m:

- radial flux through the pole face  Φ = 2π r_m (A(r_m, z_a) − A(r_m, z_b))        [Wb]
- mean radial flux density            B̄_r = Φ / (2π r_m (z_b − z_a))                [T]
  (from two point values of A: insensitive to the mesh, unlike an average of B itself)
- mean |B| over the pole-gap region, weighted by r (its volume average)              [T]
- flux linkage λ = 2π (N/A_coil) ∫_coil A r dr dz; secant L = λ/I; incremental L = dλ/dI from the
  converged Newton tangent; stored energy W = 2π ∫ w(|B|) r dr dz.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.sparse as sp

from ..errors import InputError
from ..geometry import PistonGeometry
from ..materials import BHCurve, MRFluid, magnetic, material
from ..mesh import PistonMesh, mesh_geometry
from .fields import element_fields, flux_density_at
from .solver import FieldSolution, NewtonReport, Solver

MAX_CURRENT = 20.0
"""Largest coil current accepted [A] (the RD-1005-3 allows 2 A intermittent)."""

STEEL_REGIONS = ("core", "housing", "rod")
SATURATION_WARNING = 1.6
"""Default flux density [T] above which steel counts as saturated (knee of AISI 1018: 1.5–1.7 T)."""


@dataclass
class PoleResult:
    """Field in the gap over one pole.

    Attributes
    ----------
    z_span_m : tuple of float
        Axial extent of the pole [m].
    flux_Wb : float
        Radial flux through the pole face at mid-gap radius, outward positive [Wb].
    mean_Br_T : float
        Mean radial flux density, from the flux [T] (signed; the two poles have opposite signs).
    mean_B_T : float
        Volume-averaged |B| over the pole gap [T].
    H_A_per_m : float
        Fluid field strength at ``mean_B_T`` [A/m].
    tau_y_Pa : float
        Fluid yield stress at ``mean_B_T`` [Pa].
    """

    z_span_m: tuple
    flux_Wb: float
    mean_Br_T: float
    mean_B_T: float
    H_A_per_m: float
    tau_y_Pa: float


@dataclass
class PistonFieldResult:
    """Everything one magnetostatic solve of a piston yields (SI units in the names).

    ``steel_B_max_T`` is the largest element-mean |B| in the steel (core, housing, rod); ``core_flux_Wb``
    and ``housing_flux_Wb`` are the axial fluxes through the core neck and the cylinder wall at the coil
    mid-plane, and ``core_neck_B_T``, ``housing_B_T`` those fluxes over the cross-sections.
    """

    current_A: float
    current_density_A_per_m2: float
    poles: list
    steel_B_max_T: float
    steel_B_max_at_m: tuple
    steel_B_max_region: str
    saturation_threshold_T: float
    flux_linkage_Wb: float
    inductance_secant_H: float
    inductance_incremental_H: float
    energy_J: float
    core_flux_Wb: float
    housing_flux_Wb: float
    core_neck_B_T: float
    housing_B_T: float
    newton: NewtonReport
    n_elements: int
    n_dofs: int
    order: int
    seconds_mesh: float
    seconds_initial_guess: float
    seconds_post: float
    solution: FieldSolution = field(repr=False)
    dA_dI: np.ndarray = field(repr=False, default=None)

    @property
    def saturated(self) -> bool:
        """True when the steel somewhere exceeds the saturation threshold."""
        return self.steel_B_max_T > self.saturation_threshold_T

    def summary(self) -> dict:
        """A JSON-ready dictionary of the scalar results."""
        return {
            "current_A": self.current_A,
            "current_density_A_per_m2": self.current_density_A_per_m2,
            "poles": [{"pole": i + 1, "z_span_m": list(p.z_span_m), "flux_Wb": p.flux_Wb,
                       "mean_Br_T": p.mean_Br_T, "mean_B_T": p.mean_B_T, "H_A_per_m": p.H_A_per_m,
                       "tau_y_Pa": p.tau_y_Pa} for i, p in enumerate(self.poles)],
            "steel_B_max_T": self.steel_B_max_T,
            "steel_B_max_at_m": list(self.steel_B_max_at_m),
            "steel_B_max_region": self.steel_B_max_region,
            "saturation_threshold_T": self.saturation_threshold_T,
            "saturated": self.saturated,
            "flux_linkage_Wb": self.flux_linkage_Wb,
            "inductance_secant_H": self.inductance_secant_H,
            "inductance_incremental_H": self.inductance_incremental_H,
            "energy_J": self.energy_J,
            "core_flux_Wb": self.core_flux_Wb,
            "housing_flux_Wb": self.housing_flux_Wb,
            "core_neck_B_T": self.core_neck_B_T,
            "housing_B_T": self.housing_B_T,
            "newton": {"iterations": self.newton.iterations, "residuals": self.newton.residuals,
                       "step_lengths": self.newton.step_lengths, "factorizations": self.newton.factorizations,
                       "cg_iterations": self.newton.cg_iterations},
            "mesh": {"elements": self.n_elements, "dofs": self.n_dofs, "order": self.order},
            "seconds": {"mesh": self.seconds_mesh, "initial_guess": self.seconds_initial_guess,
                        "assembly": self.newton.seconds_assembly,
                        "linear_solve": self.newton.seconds_linear_solve, "newton": self.newton.seconds_total,
                        "post": self.seconds_post},
        }


def check_current(current, name="current") -> float:
    """Validate a coil current [A]: finite and within ±:data:`MAX_CURRENT`."""
    try:
        value = float(current)
    except (TypeError, ValueError):
        raise InputError(f"must be a number in [-{MAX_CURRENT:g}, {MAX_CURRENT:g}] A, got {current!r}",
                         field=name) from None
    if not np.isfinite(value) or abs(value) > MAX_CURRENT:
        raise InputError(f"must be a finite number in [-{MAX_CURRENT:g}, {MAX_CURRENT:g}] A, got {current!r}",
                         field=name)
    return value


def check_mesh_scale(value, name="mesh_scale") -> float:
    """Validate a mesh-size factor: finite, in [0.05, 20]."""
    if not (isinstance(value, (int, float)) and np.isfinite(value) and 0.05 <= value <= 20):
        raise InputError(f"must be a number in [0.05, 20], got {value!r}", field=name)
    return float(value)


def check_saturation_threshold(value, name="saturation_threshold") -> float:
    """Validate a saturation flux density [T]: finite, in (0, 3]."""
    if not (isinstance(value, (int, float)) and np.isfinite(value) and 0 < value <= 3):
        raise InputError(f"must be a number in (0, 3] T, got {value!r}", field=name)
    return float(value)


class PistonModel:
    """A meshed piston ready to be solved at any coil current.

    Parameters
    ----------
    geometry : PistonGeometry
        The design (materials are resolved relative to its file).
    order : int
        Element order, 1 or 2.
    mesh_scale : float
        Factor on the target element sizes (< 1 refines) [-].
    saturation_threshold : float
        Steel flux density that counts as saturated [T].
    """

    def __init__(self, geometry: PistonGeometry, order: int = 1, mesh_scale: float = 1.0,
                 saturation_threshold: float = SATURATION_WARNING):
        mesh_scale = check_mesh_scale(mesh_scale)
        self.geometry = geometry
        self.saturation_threshold = check_saturation_threshold(saturation_threshold)
        self.fluid, region_material = piston_materials(geometry)
        self.piston_mesh: PistonMesh = mesh_geometry(geometry, mesh_scale)
        mesh = self.piston_mesh.mesh
        present = {name: magnetic(m) for name, m in region_material.items() if name in mesh.subdomains}
        self.solver = Solver(mesh, present, order=order)
        self.order = order
        # P2 starts Newton from the P1 solution on the same mesh: a cheap start that halves its iterations.
        self._p1 = Solver(mesh, present, order=1) if order == 2 else None
        self._p1_to_p2 = _p1_to_p2(self._p1.basis, self.solver.basis) if order == 2 else None
        n_el = mesh.t.shape[1]
        self._coil_indicator = np.zeros(n_el)
        self._coil_indicator[mesh.subdomains["coil"]] = 1.0
        self.turns_density = geometry.turns / geometry.coil_area  # [1/m^2]: J = I N / A_coil
        self._unit_load = self.solver.load_vector(self._coil_indicator * self.turns_density)
        points = self._probe_points()
        self._probe_names = list(points)
        self._probes = self.solver.basis.probes(np.array(list(points.values())).T)

    # --- solving -----------------------------------------------------------------------------------------
    def solve(self, current: float, A0=None) -> PistonFieldResult:
        """Solve at coil current ``current`` [A], optionally warm-started from ``A0`` [Wb/m]."""
        current = check_current(current)
        J = self._coil_indicator * self.turns_density * current
        start = time.perf_counter()
        if A0 is None and self._p1 is not None:
            A0 = self._p1_to_p2 @ self._p1.solve(J).A
        seconds_start = time.perf_counter() - start
        solution = self.solver.solve(J, A0=A0)
        return self._post_process(current, solution, seconds_start)

    def sweep(self, currents, progress=None) -> list[PistonFieldResult]:
        """Solve at each current in turn, warm-starting each solve from the previous one.

        The start is the tangent predictor A(I) ≈ A(I_prev) + (I − I_prev) dA/dI, which leaves Newton only
        its quadratic tail to do.

        Parameters
        ----------
        currents : sequence of float
            Coil currents [A].
        progress : callable, optional
            Called with each result as it is obtained (e.g. to advance a progress bar).
        """
        results, previous = [], None
        for current in currents:
            current = check_current(current)
            A0 = None
            if previous is not None:
                A0 = previous.solution.A + (current - previous.current_A) * previous.dA_dI
            result = self.solve(current, A0=A0)
            results.append(result)
            previous = result
            if progress is not None:
                progress(result)
        return results

    def gap_profile(self, result: PistonFieldResult, n: int = 401) -> pd.DataFrame:
        """Flux density along the middle of the gap, from 3 gap heights below the piston to 3 above.

        Returns a table with ``z_m`` [m], ``B_r_T``, ``B_z_T``, ``B_abs_T`` [T], ``tau_y_Pa`` [Pa] and
        ``pole`` (1 or 2 over a pole face, 0 elsewhere): the classic "B along the gap" figure's data.
        """
        g = self.geometry
        z_levels = g.z_levels()
        z = np.linspace(z_levels[0] - 3 * g.gap, z_levels[-1] + 3 * g.gap, n)
        br, bz = flux_density_at(result.solution, np.vstack([np.full(n, g.mid_gap_radius), z]))
        b = np.hypot(br, bz)
        pole = np.zeros(n, dtype=int)
        for k, (za, zb) in enumerate(g.pole_spans(), start=1):
            pole[(z >= za) & (z <= zb)] = k
        return pd.DataFrame({"z_m": z, "B_r_T": br, "B_z_T": bz, "B_abs_T": b,
                             "tau_y_Pa": self.fluid.yield_stress(b), "pole": pole})

    # --- post-processing ---------------------------------------------------------------------------------
    def _probe_points(self) -> dict:
        """The named (r, z) points [m] where post-processing reads A: pole ends at mid-gap radius, and the
        core-neck and housing radii in the coil mid-plane."""
        g = self.geometry
        rm, zc = g.mid_gap_radius, 0.5 * (g.z_levels()[2] + g.z_levels()[3])
        (z1a, z1b), (z2a, z2b) = g.pole_spans()
        return {"pole1_start": (rm, z1a), "pole1_end": (rm, z1b), "pole2_start": (rm, z2a),
                "pole2_end": (rm, z2b), "core": (g.core_radius, zc), "housing_in": (g.housing_inner_radius, zc),
                "housing_out": (g.housing_outer_radius, zc)}

    def _post_process(self, current, solution: FieldSolution, seconds_start=0.0) -> PistonFieldResult:
        start = time.perf_counter()
        g, solver, mesh = self.geometry, self.solver, self.solver.basis.mesh
        A = solution.A
        a = dict(zip(self._probe_names, self._probes @ A))
        rm = g.mid_gap_radius
        br, bz = solution.flux_density()
        b = np.sqrt(br**2 + bz**2)
        weight = solver.weight  # r dr dz per quadrature point
        poles = []
        for k, (za, zb) in enumerate(g.pole_spans()):
            flux = 2 * np.pi * rm * (a[f"pole{k + 1}_start"] - a[f"pole{k + 1}_end"])
            elems = mesh.subdomains[f"pole_gap_{k + 1}"]
            mean_b = float(np.sum(b[elems] * weight[elems]) / np.sum(weight[elems]))
            poles.append(PoleResult(z_span_m=(float(za), float(zb)), flux_Wb=float(flux),
                                    mean_Br_T=float(flux / (2 * np.pi * rm * (zb - za))), mean_B_T=mean_b,
                                    H_A_per_m=float(self.fluid.field_strength(mean_b)),
                                    tau_y_Pa=float(self.fluid.yield_stress(mean_b))))
        # Largest element-mean |B| in the steel, and where. (Pointwise values at re-entrant steel corners
        # grow without bound under refinement; element means grow only slowly.)
        steel = np.concatenate([mesh.subdomains[name] for name in STEEL_REGIONS if name in mesh.subdomains])
        b_elem = element_fields(solution)["B_abs_T"][steel]
        elem = steel[np.argmax(b_elem)]
        centre = mesh.p[:, mesh.t[:, elem]].mean(axis=1)
        region = next(name for name in STEEL_REGIONS if name in mesh.subdomains and elem in mesh.subdomains[name])
        # Flux linkage and inductances: lambda = 2 pi g.A with g the load per ampere.
        flux_linkage = 2 * np.pi * float(self._unit_load @ A)
        dA_dI = solver.incremental_response(solution, self._unit_load)
        l_inc = 2 * np.pi * float(self._unit_load @ dA_dI)
        rc, ri, ro = g.core_radius, g.housing_inner_radius, g.housing_outer_radius
        core_flux = float(2 * np.pi * rc * a["core"])  # axial, through the core neck at the coil mid-plane
        housing_flux = float(2 * np.pi * (ro * a["housing_out"] - ri * a["housing_in"]))  # through the wall there
        result = PistonFieldResult(
            current_A=current,
            current_density_A_per_m2=float(current * self.turns_density),
            poles=poles,
            steel_B_max_T=float(b_elem.max()),
            steel_B_max_at_m=(float(centre[0]), float(centre[1])),
            steel_B_max_region=region,
            saturation_threshold_T=self.saturation_threshold,
            flux_linkage_Wb=flux_linkage,
            inductance_secant_H=flux_linkage / current if current != 0.0 else l_inc,
            inductance_incremental_H=l_inc,
            energy_J=float(solver.energy(A)),
            core_flux_Wb=core_flux,
            housing_flux_Wb=housing_flux,
            core_neck_B_T=abs(core_flux) / (np.pi * rc**2),
            housing_B_T=abs(housing_flux) / (np.pi * (ro**2 - ri**2)),
            newton=solution.report,
            n_elements=mesh.t.shape[1],
            n_dofs=int(solver.n_dofs),
            order=self.order,
            seconds_mesh=self.piston_mesh.seconds,
            seconds_initial_guess=seconds_start,
            seconds_post=0.0,
            solution=solution,
            dA_dI=dA_dI,
        )
        result.seconds_post = time.perf_counter() - start
        return result


def _p1_to_p2(p1, p2) -> sp.csr_matrix:
    """Interpolation of a P1 field into P2 on the same mesh: vertex values, and edge means at mid-edges."""
    mesh = p1.mesh
    vertex = p1.nodal_dofs[0]
    n_v, n_f = mesh.p.shape[1], mesh.facets.shape[1]
    rows = np.concatenate([p2.nodal_dofs[0], p2.facet_dofs[0], p2.facet_dofs[0]])
    cols = np.concatenate([vertex, vertex[mesh.facets[0]], vertex[mesh.facets[1]]])
    vals = np.concatenate([np.ones(n_v), np.full(2 * n_f, 0.5)])
    return sp.csr_matrix((vals, (rows, cols)), shape=(p2.N, p1.N))


def piston_materials(geometry: PistonGeometry):
    """Resolve the materials a geometry names: (its MR fluid, material of every mesh region).

    Relative file names resolve against the geometry file's folder; errors name ``materials.<part>``.
    """
    source = geometry.source or geometry.name
    base = Path(geometry.source).parent if geometry.source else Path(".")
    mats = {}
    for key, spec in geometry.materials.items():
        try:
            mats[key] = material(spec, base)
        except InputError as exc:
            raise InputError(str(exc), source=source, field=f"materials.{key}") from None
    if not isinstance(mats["fluid"], MRFluid):
        raise InputError("must be an MR fluid (a shipped name or a .toml fluid file)", source=source,
                         field="materials.fluid")
    for key in STEEL_REGIONS:
        if not isinstance(magnetic(mats[key]), BHCurve):
            raise InputError("must be a B-H curve (a steel name or a .csv file)", source=source,
                             field=f"materials.{key}")
    regions = {"core": mats["core"], "coil": material("copper"), "flange": mats["flange"],
               "fluid_gap": mats["fluid"], "fluid_chamber": mats["fluid"], "housing": mats["housing"],
               "rod": mats["rod"], "air": material("air")}
    return mats["fluid"], regions
