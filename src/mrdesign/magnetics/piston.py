"""Magnetostatic analysis of an MR piston: from a piston (parametric `PistonGeometry`
or a CAD model, `CadPiston`) and a coil current to the flux density in each pole gap,
the flux linkage, inductances and stored energy.

Definitions (DESIGN.md §3.1), per pole gap of axial extent [z_a, z_b] and mid-gap radius r_m:

- mean |B| over the pole gap, weighted by r (its volume average): the headline figure, ``mean_B_T``  [T]
- radial flux through the mid-gap cylinder  Φ = 2π r_m (A(r_m, z_a) − A(r_m, z_b))                  [Wb]
- flux-defined radial flux density  B̄_r = Φ / (2π r_m (z_b − z_a)), ``flux_Br_T`` (signed; neighbouring
  poles have opposite signs). It sits about 1 % below the volume mean of |B_r| because flux leaks out of
  the gap at the pole edges.
- flux linkage λ = 2π Σ_k (d_k N_k / A_k) ∫_coil k A r dr dz (d_k = ±1 the winding sense); secant
  L = λ/I; incremental L = dλ/dI from the converged Newton tangent; stored energy W = 2π ∫ w(|B|) r dr dz.

Discretisation error: with ``error_estimate=True`` the solve is repeated one element order up (P3 on the
same mesh, started from the solution) and `ERROR_SAFETY_FACTOR` times the change of each pole's
mean |B| is reported as the estimated error of the lower-order value.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..progress import Progress, as_progress
from ..materials import BHCurve, LinearMaterial, MRFluid, magnetic, material
from .geometry import Piston, PistonGeometry, Point, Span
from .mesh import PistonMesh, mesh_geometry
from .fields import flux_density_at
from .solver import FieldSolution, NewtonReport, Solver

MAX_CURRENT = 20.0
"""Largest coil current accepted [A] (the RD-1005-3 allows 2 A intermittent)."""

DEFAULT_ORDER = 2
"""Element order of the default solve: P2 gives the pole-gap |B| to about 0.1 % on the default mesh rule,
where P1 is 1–2 % off on pistons with steep fields (see results/fem/accuracy.md)."""

ERROR_SAFETY_FACTOR = 2.5
"""Factor on |mean |B|(P3) − mean |B|(P2)| in the error estimate [-]: P3 on the same mesh keeps part of
the corner-limited error, and the true error of P2 was 0.5–2.2× that change on four non-shipped pistons
at 0.1–2 A wherever it exceeded 1e-5 of the field (results/fem/accuracy.md), like the safety factor of
a grid-convergence index (Roache 1994)."""

STEEL_PEAK_RADIUS = 1.0
"""Radius of the disc over which the steel peak ``steel_B_max_T`` averages |B|, in gap heights [-]: a length
of the design, not of the mesh, so that the peak converges under refinement (the field is singular at steel
corners, where the mesh is graded; element means there grow without bound as the elements shrink). On the
shipped default at 0.5 / 1 / 3 A: 1.24 / 1.52 / 2.00 T at the default mesh and at 0.7× (P2; the element means
before the grading were 1.27 / 1.57 / 2.15 T, and 1.42 / 1.84 / 2.40 T at 0.5×)."""

ERROR_FLOOR = 1e-5
"""Smallest error estimate, relative to the value [-]: below about 1e-5 the change one order up no longer
tracks the error (the P3 solve's own tolerance, non-nested meshes); on a CAD piston at 0.25 A the pole field
was 1.1e-6 and 4.2e-6 off where 2.5× the change was 0.8e-6 and 2.8e-6 (benchmarks/refinement.py)."""

SATURATION_WARNING = 1.6
"""Default flux density [T] above which steel counts as saturated (knee of AISI 1018: 1.5–1.7 T)."""


@dataclass
class PoleResult:
    """Field in the gap over one pole face.

    Attributes
    ----------
    z_span_m : tuple of float
        Axial extent of the pole face [m].
    mean_B_T : float
        Volume-averaged (r dr dz) |B| over the pole gap [T].
    flux_Wb : float
        Radial flux through the mid-gap cylinder over the pole face, outward positive [Wb].
    flux_Br_T : float
        Flux-defined mean radial flux density, flux / face area at mid-gap radius [T] (signed).
    H_A_per_m : float
        Fluid field strength at ``mean_B_T`` [A/m].
    tau_y_Pa : float
        Fluid yield stress at ``mean_B_T`` [Pa].
    mean_B_error_T : float or None
        Estimated discretisation error of ``mean_B_T`` (`ERROR_SAFETY_FACTOR` × the difference to
        one order up) [T], if computed.
    """

    z_span_m: Span
    mean_B_T: float
    flux_Wb: float
    flux_Br_T: float
    H_A_per_m: float
    tau_y_Pa: float
    mean_B_error_T: float | None = None


@dataclass
class PistonFieldResult:
    """Everything one magnetostatic solve of a piston yields (SI units in the names).

    ``steel_B_max_T`` is the largest local mean |B| (over a disc of `STEEL_PEAK_RADIUS` gap heights) in
    the ferromagnetic regions other than the fluid.
    For parametric pistons ``core_flux_Wb`` and ``housing_flux_Wb`` are the axial fluxes through the core
    neck and the cylinder wall at the first coil's mid-plane, and ``core_neck_B_T``, ``housing_B_T`` those
    fluxes over the cross-sections (None for CAD models).

    Attributes
    ----------
    current_A, ampere_turns_A : float
        Coil current [A] and total ampere-turns of the coils [A].
    poles : list of PoleResult
        The field over each pole face, bottom up.
    steel_B_max_T : float
        Largest local mean |B| in the steel (over a disc of `STEEL_PEAK_RADIUS` gap heights) [T].
    steel_B_max_at_m : tuple of float
        Where it is: (r, z) [m].
    steel_B_max_region : str
        The region it is in.
    saturation_threshold_T : float
        |B| that counts as saturated [T]; `saturated` compares the steel peak with it.
    flux_linkage_Wb, inductance_secant_H, inductance_incremental_H, energy_J : float
        Flux linkage of the coil [Wb], secant and incremental inductance [H], stored magnetic energy [J].
    flux_linkage_error_Wb : float or None
        Estimated discretisation error of ``flux_linkage_Wb`` (`ERROR_SAFETY_FACTOR` × its change one
        order up) [Wb], None without an estimate; the secant inductance's is it / |I| [H] and the coil time
        constant's that / R [s].
    core_flux_Wb, housing_flux_Wb, core_neck_B_T, housing_B_T : float or None
        Axial fluxes [Wb] and mean flux densities [T] of the core neck and cylinder wall (parametric pistons).
    newton : NewtonReport
        Iterations, residual history [-] and timings [s] of the Newton solve.
    n_elements, n_dofs, order : int
        Mesh size [-], unknowns [-] and element order [-].
    seconds_mesh, seconds_post, seconds_error_estimate : float
        Wall time of meshing, post-processing and the error estimate [s].
    region_names : list of str
        Names of the mesh regions, by region id.
    solution : FieldSolution
        The FE solution A_φ [Wb/m] on its basis, for plots and further post-processing.
    dA_dI : ndarray
        Sensitivity of the solution to the current [Wb/(m A)], for the incremental inductance.
    """

    current_A: float
    ampere_turns_A: float
    poles: list[PoleResult]
    steel_B_max_T: float
    steel_B_max_at_m: Point
    steel_B_max_region: str
    saturation_threshold_T: float
    flux_linkage_Wb: float
    inductance_secant_H: float
    inductance_incremental_H: float
    energy_J: float
    core_flux_Wb: float | None
    housing_flux_Wb: float | None
    core_neck_B_T: float | None
    housing_B_T: float | None
    newton: NewtonReport
    n_elements: int
    n_dofs: int
    order: int
    seconds_mesh: float
    seconds_post: float
    seconds_error_estimate: float = 0.0
    flux_linkage_error_Wb: float | None = None
    region_names: list[str] = field(default_factory=list)
    solution: FieldSolution = field(repr=False, kw_only=True)
    dA_dI: NDArray[np.float64] = field(repr=False, kw_only=True)

    @property
    def saturated(self) -> bool:
        """True when the steel somewhere exceeds the saturation threshold."""
        return self.steel_B_max_T > self.saturation_threshold_T

    def to_frame(self) -> pd.DataFrame:
        """One row per pole: ``pole``, ``z_start_m``, ``z_end_m``, ``mean_B_T``, ``mean_B_error_T``, ``flux_Wb``,
        ``flux_Br_T``, ``H_A_per_m``, ``tau_y_Pa``."""
        return pd.DataFrame(
            [
                {
                    "pole": i + 1,
                    "z_start_m": p.z_span_m[0],
                    "z_end_m": p.z_span_m[1],
                    "mean_B_T": p.mean_B_T,
                    "mean_B_error_T": p.mean_B_error_T,
                    "flux_Wb": p.flux_Wb,
                    "flux_Br_T": p.flux_Br_T,
                    "H_A_per_m": p.H_A_per_m,
                    "tau_y_Pa": p.tau_y_Pa,
                }
                for i, p in enumerate(self.poles)
            ]
        )

    def to_dict(self) -> dict[str, Any]:
        """The scalar results, JSON-ready (as `summary`)."""
        return self.summary()

    def summary(self) -> dict[str, Any]:
        """A JSON-ready dictionary of the scalar results."""
        return {
            "current_A": self.current_A,
            "ampere_turns_A": self.ampere_turns_A,
            "poles": [
                {
                    "pole": i + 1,
                    "z_span_m": list(p.z_span_m),
                    "mean_B_T": p.mean_B_T,
                    "mean_B_error_estimate_T": p.mean_B_error_T,
                    "flux_Wb": p.flux_Wb,
                    "flux_Br_T": p.flux_Br_T,
                    "H_A_per_m": p.H_A_per_m,
                    "tau_y_Pa": p.tau_y_Pa,
                }
                for i, p in enumerate(self.poles)
            ],
            "steel_B_max_T": self.steel_B_max_T,
            "steel_B_max_at_m": list(self.steel_B_max_at_m),
            "steel_B_max_region": self.steel_B_max_region,
            "saturation_threshold_T": self.saturation_threshold_T,
            "saturated": self.saturated,
            "flux_linkage_Wb": self.flux_linkage_Wb,
            "flux_linkage_error_estimate_Wb": self.flux_linkage_error_Wb,
            "inductance_secant_H": self.inductance_secant_H,
            "inductance_secant_error_estimate_H": (
                self.flux_linkage_error_Wb / abs(self.current_A)
                if self.flux_linkage_error_Wb is not None and self.current_A != 0
                else None
            ),
            "inductance_incremental_H": self.inductance_incremental_H,
            "energy_J": self.energy_J,
            "core_flux_Wb": self.core_flux_Wb,
            "housing_flux_Wb": self.housing_flux_Wb,
            "core_neck_B_T": self.core_neck_B_T,
            "housing_B_T": self.housing_B_T,
            "newton": {
                "iterations": self.newton.iterations,
                "residuals": self.newton.residuals,
                "step_lengths": self.newton.step_lengths,
                "factorizations": self.newton.factorizations,
                "cg_iterations": self.newton.cg_iterations,
            },
            "mesh": {"elements": self.n_elements, "dofs": self.n_dofs, "order": self.order},
            "seconds": {
                "mesh": self.seconds_mesh,
                "assembly": self.newton.seconds_assembly,
                "linear_solve": self.newton.seconds_linear_solve,
                "newton": self.newton.seconds_total,
                "post": self.seconds_post,
                "error_estimate": self.seconds_error_estimate,
            },
        }


def check_current(current: object, name: str = "current") -> float:
    """Validate a coil current [A]: finite and within ±`MAX_CURRENT`."""
    try:
        value = float(current)  # type: ignore[arg-type]  # any object: a TypeError or ValueError is the answer
    except (TypeError, ValueError):
        raise InputError(
            f"must be a number in [-{MAX_CURRENT:g}, {MAX_CURRENT:g}] A, got {current!r}", field=name
        ) from None
    if not np.isfinite(value) or abs(value) > MAX_CURRENT:
        raise InputError(
            f"must be a finite number in [-{MAX_CURRENT:g}, {MAX_CURRENT:g}] A, got {current!r}", field=name
        )
    return value


def check_mesh_scale(value: object, name: str = "mesh_scale") -> float:
    """Validate a mesh-size factor: finite, in [0.05, 20]."""
    if not (isinstance(value, (int, float)) and np.isfinite(value) and 0.05 <= value <= 20):
        raise InputError(f"must be a number in [0.05, 20], got {value!r}", field=name)
    return float(value)


def check_saturation_threshold(value: object, name: str = "saturation_threshold") -> float:
    """Validate a saturation flux density [T]: finite, in (0, 3]."""
    if not (isinstance(value, (int, float)) and np.isfinite(value) and 0 < value <= 3):
        raise InputError(f"must be a number in (0, 3] T, got {value!r}", field=name)
    return float(value)


class PistonModel:
    """A meshed piston ready to be solved at any coil current.

    Parameters
    ----------
    geometry : Piston
        The design, parametric or from CAD (materials are resolved relative to its file).
    order : int
        Element order, 1 or 2 (default `DEFAULT_ORDER`).
    mesh_scale : float
        Factor on the target element sizes (< 1 refines) [-].
    saturation_threshold : float
        Steel flux density that counts as saturated [T].
    curved : {"auto", True, False}
        Curved (isoparametric) elements along the model's curved edges: ``"auto"`` where it has any
        (`mesh_geometry`); False cuts arcs by chords (for comparisons).
    """

    def __init__(
        self,
        geometry: Piston,
        order: int = DEFAULT_ORDER,
        mesh_scale: float = 1.0,
        saturation_threshold: float = SATURATION_WARNING,
        curved: str | bool = "auto",
    ):
        mesh_scale = check_mesh_scale(mesh_scale)
        self.geometry = geometry
        self.saturation_threshold = check_saturation_threshold(saturation_threshold)
        self.fluid, region_material = piston_materials(geometry)
        self.piston_mesh: PistonMesh = mesh_geometry(geometry, mesh_scale, curved=curved)
        mesh = self.piston_mesh.mesh
        self.region_names = [name for name in region_material if name in mesh.subdomains]
        self._magnetic = {name: magnetic(region_material[name]) for name in self.region_names}
        self.steel_regions = [
            name
            for name in self.region_names
            if isinstance(self._magnetic[name], BHCurve) and region_material[name] is not self.fluid
        ]
        self.solver = Solver(mesh, self._magnetic, order=order)
        self.order = order
        self._steel_elements, self._steel_disc = _steel_discs(self.solver, self.steel_regions, geometry)
        self._higher: Solver | None = None  # the solver one order up, built when an error estimate is first asked for
        # Current density per ampere of each element [1/m²]: d_k N_k / A_k in coil k (A_k its meshed area,
        # so the discrete ampere-turns are exact).
        area = np.sum(self.solver.basis.dx, axis=1)  # [m²], of the curved elements too
        self.turns_density = np.zeros(mesh.t.shape[1])
        self.ampere_turns_per_A = 0.0
        for coil in geometry.coils():
            if coil.group not in mesh.subdomains:
                raise InputError(
                    "no such region in the mesh", source=geometry.source or geometry.name, field=f"coils.{coil.group}"
                )
            elems = mesh.subdomains[coil.group]
            self.turns_density[elems] += coil.direction * coil.turns / area[elems].sum()
            self.ampere_turns_per_A += coil.turns
        self._unit_load = self.solver.load_vector(self.turns_density)
        self.mid_gap_radius = geometry.mid_gap_radius
        points: dict[str, Point] = {}
        for k, (za, zb) in enumerate(geometry.pole_spans()):
            points[f"pole{k}_start"], points[f"pole{k}_end"] = (self.mid_gap_radius, za), (self.mid_gap_radius, zb)
        probe = getattr(geometry, "probe_points", None)
        points.update(probe() if probe is not None else {})
        self._probe_names = list(points)
        self._probes = self.solver.basis.probes(np.array(list(points.values())).T)

    # --- solving -----------------------------------------------------------------------------------------
    def solve(self, current: float, A0: ArrayLike | None = None, error_estimate: bool = False) -> PistonFieldResult:
        """Solve at coil current ``current`` [A], optionally warm-started from ``A0`` [Wb/m].

        With ``error_estimate`` the pole figures carry the difference to a solve one order up.
        """
        current = check_current(current)
        solution = self.solver.solve(self.turns_density * current, A0=A0)
        result = self._post_process(current, solution)
        if error_estimate:
            self.estimate_error(result)
        return result

    def sweep(
        self, currents: Iterable[float], progress: Progress | Callable[[str], None] | None = None
    ) -> list[PistonFieldResult]:
        """Solve at each current in turn, warm-starting each solve from the previous one.

        The start is the tangent predictor A(I) ≈ A(I_prev) + (I − I_prev) dA/dI, which leaves Newton only
        its quadratic tail to do.

        Parameters
        ----------
        currents : sequence of float
            Coil currents [A].
        progress : mrdesign.progress.Progress, callable, optional
            Where the solved currents are counted and each one's pole fields and Newton iterations noted
            (`mrdesign.progress.as_progress`).
        """
        results: list[PistonFieldResult] = []
        previous: PistonFieldResult | None = None
        currents = list(currents)
        report = as_progress(progress)
        with report.task(f"FEM {self.geometry.name}", total=len(currents), unit="currents") as task:
            for current in currents:
                current = check_current(current)
                A0: NDArray[np.float64] | None = None
                if previous is not None:
                    A0 = previous.solution.A + (current - previous.current_A) * previous.dA_dI
                result = self.solve(current, A0=A0)
                results.append(result)
                previous = result
                report.note(
                    f"I = {result.current_A:7.3f} A   mean |B| = "
                    + " / ".join(f"{p.mean_B_T:.4f}" for p in result.poles)
                    + f" T   Newton {result.newton.iterations}"
                )
                task.advance()
        return results

    def estimate_error(self, result: PistonFieldResult) -> PistonFieldResult:
        """Fill each pole's ``mean_B_error_T`` with `ERROR_SAFETY_FACTOR` × |mean |B| one order up −
        mean |B|| [T], and ``flux_linkage_error_Wb`` likewise from the flux linkage [Wb] (in place); at least
        `ERROR_FLOOR` of the value.

        The higher-order problem is solved on the same mesh, started from the lower-order field (which it
        represents exactly), to a relative residual of 1e-6.
        """
        start = time.perf_counter()
        if self._higher is None:
            self._higher = Solver(self.solver.basis.mesh, self._magnetic, order=self.order + 1)
        fine = self._higher.solve(
            self.turns_density * result.current_A,
            rtol=1e-6,
            A0=_interpolate_up(self.solver.basis, self._higher.basis, result.solution.A),
        )
        for pole, b in zip(result.poles, self.pole_mean_b(fine)):
            pole.mean_B_error_T = max(ERROR_SAFETY_FACTOR * abs(b - pole.mean_B_T), ERROR_FLOOR * abs(pole.mean_B_T))
        fine_psi = 2 * np.pi * float(self._higher.load_vector(self.turns_density) @ fine.A)
        result.flux_linkage_error_Wb = max(
            ERROR_SAFETY_FACTOR * abs(fine_psi - result.flux_linkage_Wb), ERROR_FLOOR * abs(result.flux_linkage_Wb)
        )
        result.seconds_error_estimate = time.perf_counter() - start
        return result

    def gap_profile(self, result: PistonFieldResult, n: int = 401) -> pd.DataFrame:
        """Flux density along the middle of the gap, from 3 gap heights below the piston to 3 above.

        Returns a table with ``z_m`` [m], ``B_r_T``, ``B_z_T``, ``B_abs_T`` [T], ``tau_y_Pa`` [Pa] and
        ``pole`` (the pole number over a pole face, 0 elsewhere): the classic "B along the gap" data.
        """
        g = self.geometry
        z0, z1 = g.gap_extent()
        z = np.linspace(z0 - 3 * g.gap, z1 + 3 * g.gap, n)
        br, bz = flux_density_at(result.solution, np.vstack([np.full(n, self.mid_gap_radius), z]))
        b = np.hypot(br, bz)
        pole = np.zeros(n, dtype=int)
        for k, (za, zb) in enumerate(g.pole_spans(), start=1):
            pole[(z >= za) & (z <= zb)] = k
        return pd.DataFrame(
            {"z_m": z, "B_r_T": br, "B_z_T": bz, "B_abs_T": b, "tau_y_Pa": self.fluid.yield_stress(b), "pole": pole}
        )

    # --- post-processing ---------------------------------------------------------------------------------
    def pole_mean_b(self, solution: FieldSolution) -> list[float]:
        """Volume-averaged |B| over each pole gap [T]."""
        br, bz = solution.flux_density()
        b = np.sqrt(br**2 + bz**2)
        weight, subdomains = solution.solver.weight, solution.basis.mesh.subdomains
        means: list[float] = []
        for group in self.geometry.pole_groups():
            elems = subdomains[group]
            means.append(float(np.sum(b[elems] * weight[elems]) / np.sum(weight[elems])))
        return means

    def _post_process(self, current: float, solution: FieldSolution) -> PistonFieldResult:
        start = time.perf_counter()
        g, solver, mesh = self.geometry, self.solver, self.solver.basis.mesh
        A = solution.A
        a = dict(zip(self._probe_names, self._probes @ A))
        rm = self.mid_gap_radius
        poles: list[PoleResult] = []
        for k, ((za, zb), mean_b) in enumerate(zip(g.pole_spans(), self.pole_mean_b(solution))):
            flux = 2 * np.pi * rm * (a[f"pole{k}_start"] - a[f"pole{k}_end"])
            poles.append(
                PoleResult(
                    z_span_m=(float(za), float(zb)),
                    mean_B_T=mean_b,
                    flux_Wb=float(flux),
                    flux_Br_T=float(flux / (2 * np.pi * rm * (zb - za))),
                    H_A_per_m=float(self.fluid.field_strength(mean_b)),
                    tau_y_Pa=float(self.fluid.yield_stress(mean_b)),
                )
            )
        # Largest local mean |B| in the steel, and where (STEEL_PEAK_RADIUS: pointwise values and the means
        # of ever smaller elements at a steel corner grow without bound under refinement)
        steel_max, region = -1.0, "none"
        where: Point = (float("nan"), float("nan"))
        if self._steel_elements.size:
            b = np.sqrt(sum(c**2 for c in solution.flux_density()))[self._steel_elements]
            w = solution.solver.weight[self._steel_elements]  # r dr dz
            local = (self._steel_disc @ np.sum(b * w, axis=1)) / (self._steel_disc @ np.sum(w, axis=1))
            k = int(np.argmax(local))
            i = self._steel_elements[k]
            steel_max = float(local[k])
            region = next(name for name in self.steel_regions if i in set(mesh.subdomains[name]))
            r, z = (float(x) for x in mesh.p[:, mesh.t[:, i]].mean(axis=1))
            where = (r, z)
        # Flux linkage and inductances: lambda = 2 pi g.A with g the load per ampere.
        flux_linkage = 2 * np.pi * float(self._unit_load @ A)
        dA_dI = solver.incremental_response(solution, self._unit_load)
        l_inc = 2 * np.pi * float(self._unit_load @ dA_dI)
        core_flux = housing_flux = core_b = housing_b = None
        if "core" in a and isinstance(g, PistonGeometry):  # its probe points (a CAD model has none)
            rc, ri, ro = g.core_radius, g.housing_inner_radius, g.housing_outer_radius
            core_flux = float(2 * np.pi * rc * a["core"])  # axial, through the core neck at the coil mid-plane
            housing_flux = float(2 * np.pi * (ro * a["housing_out"] - ri * a["housing_in"]))  # through the wall
            core_b = float(abs(core_flux) / (np.pi * rc**2))
            housing_b = float(abs(housing_flux) / (np.pi * (ro**2 - ri**2)))
        result = PistonFieldResult(
            current_A=current,
            ampere_turns_A=current * self.ampere_turns_per_A,
            poles=poles,
            steel_B_max_T=steel_max,
            steel_B_max_at_m=where,
            steel_B_max_region=region,
            saturation_threshold_T=self.saturation_threshold,
            flux_linkage_Wb=flux_linkage,
            inductance_secant_H=flux_linkage / current if current != 0.0 else l_inc,
            inductance_incremental_H=l_inc,
            energy_J=float(solver.energy(A)),
            core_flux_Wb=core_flux,
            housing_flux_Wb=housing_flux,
            core_neck_B_T=core_b,
            housing_B_T=housing_b,
            newton=solution.report,
            n_elements=mesh.t.shape[1],
            n_dofs=int(solver.n_dofs),
            order=self.order,
            seconds_mesh=self.piston_mesh.seconds,
            seconds_post=0.0,
            solution=solution,
            dA_dI=dA_dI,
            region_names=self.region_names,
        )
        result.seconds_post = time.perf_counter() - start
        return result


def _interpolate_up(basis: Any, higher: Any, A: NDArray[np.float64]) -> NDArray[np.float64]:
    """Degrees of freedom in the higher-order Lagrange basis ``higher`` of the field ``A`` of ``basis``
    (same mesh): the lower-order polynomials evaluated at the higher-order element's nodes (exact)."""
    nodes = higher.elem.doflocs.T  # reference coordinates of the higher-order nodes
    values = np.array([basis.elem.lbasis(nodes, j)[0] for j in range(basis.Nbfun)])
    out = np.zeros(higher.N)
    out[higher.element_dofs] = np.einsum("je,ji->ie", A[basis.element_dofs], values)
    return out


def _steel_discs(solver: Solver, steel_regions: list[str], geometry: Piston) -> tuple[NDArray[np.int64], Any]:
    """The steel elements, and the matrix that sums over the steel elements whose centroids lie within
    `STEEL_PEAK_RADIUS` gap heights of each one's centroid (itself included): rows and columns the steel
    elements."""
    from scipy.spatial import cKDTree

    mesh = solver.basis.mesh
    elems = np.sort(np.concatenate([mesh.subdomains[n] for n in steel_regions] or [np.zeros(0, dtype=np.int64)]))
    if not elems.size:
        return elems, None
    tree = cKDTree(mesh.p[:, mesh.t[:, elems]].mean(axis=1).T)
    near = tree.sparse_distance_matrix(tree, STEEL_PEAK_RADIUS * geometry.gap, output_type="coo_matrix")
    rows, cols = np.concatenate([near.row, np.arange(elems.size)]), np.concatenate([near.col, np.arange(elems.size)])
    disc = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(elems.size, elems.size))
    disc.data[:] = 1.0  # each element once (its own distance 0 may or may not be listed)
    return elems, disc


def piston_materials(geometry: Piston) -> tuple[MRFluid, dict[str, BHCurve | LinearMaterial | MRFluid]]:
    """Resolve the materials a piston names: (its MR fluid, material of every mesh region).

    Relative file names resolve against the geometry file's folder; errors name ``materials.<part>``
    (or ``regions.<name>`` for a CAD model).
    """
    source = geometry.source or geometry.name
    base = Path(geometry.source).parent if geometry.source else Path(".")
    resolved: dict[str, BHCurve | LinearMaterial | MRFluid] = {}

    def load(spec: str, field_name: str) -> BHCurve | LinearMaterial | MRFluid:
        if spec not in resolved:
            try:
                resolved[spec] = material(spec, base)
            except InputError as exc:
                raise InputError(str(exc), source=source, field=field_name) from None
        return resolved[spec]

    fluid = load(geometry.materials["fluid"], "materials.fluid")
    if not isinstance(fluid, MRFluid):
        raise InputError(
            "must be an MR fluid (a shipped name or a .toml fluid file)", source=source, field="materials.fluid"
        )
    for key in ("core", "housing", "rod"):
        if key in geometry.materials and not isinstance(
            magnetic(load(geometry.materials[key], f"materials.{key}")), BHCurve
        ):
            raise InputError(
                "must be a B-H curve (a steel name or a .csv file)", source=source, field=f"materials.{key}"
            )
    field_of: Callable[[str], str] = getattr(geometry, "material_field", lambda region: f"materials.{region}")
    regions = {name: load(spec, field_of(name)) for name, spec in geometry.region_materials().items()}
    return fluid, regions
