"""Run GetDP on an mrdesign mesh: an independent axisymmetric magnetostatic solver for cross-checks.

This is test support, not part of the package: it writes a GetDP problem (``.pro``) for an MSH 2.2 mesh
written by :func:`mrdesign.magnetics.mesh.mesh_geometry`, runs ``getdp`` in a subprocess and reads back the vector
potential at given points, the integral of A over each coil and the integrals of |B| over each pole gap,
so that the pole figures (flux-defined B̄r, volume-mean |B|) and the flux linkage can be formed exactly as
:mod:`mrdesign.magnetics.piston` forms them.

Any piston works (any :class:`~mrdesign.magnetics.geometry.Piston`): the material regions and their materials come from
``region_materials()``, one source per coil of ``coils()`` with its winding sense and turns over the coil's
meshed area (read from the mesh file here, independently of mrdesign), the pole probes from ``pole_spans()``
and ``mid_gap_radius`` and the pole-gap integrals over the groups of ``pole_groups()`` (for a parametric
piston, groups that repeat elements of the fluid gap; for a CAD piston, material regions themselves). The
linear case for mrdesign (:func:`linear_geometry`, linear material files) needs a parametric piston.

What GetDP discretises (and how it differs from mrdesign on the same mesh)
---------------------------------------------------------------------------
- The unknown is a ``Form1P`` field (0, 0, a) built on ``BF_PerpendicularEdge``; with an axisymmetric
  Jacobian GetDP divides the nodal function by c33 = r, so the degrees of freedom are the flux per radian
  ψ = r·A_φ and ``{a}`` evaluates to ψ/r = A_φ, ``{d a}`` to (B_r, B_z) (up to a sign, below).
- ``VolAxiSqu`` maps each triangle through (r², z) rather than (r, z): r(u, v)² = Σ r_i² N_i(u, v). So ψ is
  P1 in (r²/2, z) (a uniform axial field, ψ = B r²/2, is exact) and the element edges are straight in
  (r², z); edges along r = const or z = const, which carry every material interface of the piston, stay
  straight. mrdesign's P1 space is A_φ linear in (r, z) instead (also exact for a uniform axial field, through
  its A/r term). Same mesh, different spaces: the two P1 results differ by a discretisation error of the
  order of the P1 error itself, not by round-off.
- GetDP's third axis is e_x × e_y = e_r × e_z = −e_φ. A source js = (0, 0, J) is thus J_φ = −J, and the
  out-of-plane a = −A_φ(−J) = +A_φ(J): with ``js = +J`` in the file, ``CompZ[{a}]`` is mrdesign's A_φ for
  J_φ = +J (checked, not assumed, by the signed comparisons of the tests). Integrals with ``VolAxiSqu``
  carry det = r·|∂(r, z)/∂(u, v)|: they are per radian, like mrdesign's forms.
- Nonlinear materials: ν(b²) interpolated by GetDP's own ``InterpolationAkima`` (or ``InterpolationLinear``)
  through the tabulated points (b_i², H_i/b_i), ν(0) = ν(b_1), and the table extended past its last point
  with slope dH/dB = 1/μ0 (as mrdesign extends it). Newton with ``JacNL`` on the tangent
  2 dν/db² B⊗B (``GenerateJac``/``SolveJac``), stopped on the relative residual ‖b − A(x)x‖/‖b‖ — the
  criterion mrdesign uses — rather than on IterativeLoop's increment norm.
- Quadrature: the 6-point triangle rule (degree 4, positive weights) by default.
"""

from __future__ import annotations

import contextlib

import re
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

MU0 = 4e-7 * np.pi
DIRICHLET_GROUPS = ("axis", "far")
TRIANGLE_RULES = (1, 3, 4, 6, 7, 12, 13, 16)  # point counts GetDP offers for triangles
LINEAR_MU = (1000.0, 5.0)
"""(μr of the steels, μr of the fluid) in the linear case."""


def getdp_executable():
    """Path of the ``getdp`` program, or None when it is not installed."""
    return shutil.which("getdp")


def getdp_version():
    """Version string printed by ``getdp --version`` (e.g. '3.2.0'), or None."""
    exe = getdp_executable()
    if exe is None:
        return None
    out = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=30)
    return (out.stdout + out.stderr).strip().splitlines()[-1].strip()


# --- materials ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Linear:
    """Constant relative permeability μr [-]."""

    mu_r: float


@dataclass(frozen=True)
class BHTable:
    """A nonlinear material given by its tabulated (H, B) points, starting at (0, 0)."""

    h: tuple
    b: tuple
    name: str = "bh"

    def nu_table(self, extend_to=None, n_extend=24):
        """(b², ν) points [T², m/H] for GetDP's interpolation of ν(b²).

        ν(0) is set to ν(b_1) (the secant of the first segment). Beyond the last point the curve is
        extended with dH/dB = 1/μ0 up to ``extend_to`` [T] (default 4 × the last B), where ν(b²) is far from
        linear in b², so GetDP's linear extrapolation past the table only matters above that.
        """
        h = np.asarray(self.h, dtype=float)
        b = np.asarray(self.b, dtype=float)
        if h[0] != 0 or b[0] != 0 or np.any(np.diff(h) <= 0) or np.any(np.diff(b) <= 0):
            raise ValueError(f"{self.name}: points must start at (0, 0) and increase strictly")
        b_top = 4.0 * b[-1] if extend_to is None else float(extend_to)
        b_ext = b[-1] + (b_top - b[-1]) * np.linspace(0, 1, n_extend + 1)[1:] ** 2
        h_ext = h[-1] + (b_ext - b[-1]) / MU0
        hh, bb = np.r_[h[1:], h_ext], np.r_[b[1:], b_ext]
        nu = hh / bb
        return np.r_[0.0, bb**2], np.r_[nu[0], nu]


@dataclass(frozen=True)
class Transient:
    """A magnetodynamic run: conductivity per region [S/m], backward Euler from ``first_step_s`` [s] with steps
    growing by ``growth`` [-] up to ``duration_s`` [s]."""

    conductivity: dict
    duration_s: float
    first_step_s: float
    growth: float = 1.0
    method: str = "euler"
    """``euler``: backward Euler on the geometric grid above; ``gear2``: GetDP's own adaptive BDF2
    (``TimeLoopAdaptive`` with ``Gear_2``, its predictor-corrector estimate of the local error on all dofs held below
    ``lte_tolerance`` relative, mean L2 norm), steps between ``first_step_s``/1e3 and ``max_step_s``."""
    lte_tolerance: float = 1e-4
    max_step_s: float | None = None
    voltage_V: float | None = None
    """A voltage step instead of a current step: the coil as a stranded conductor whose current is a global unknown
    (``BF_RegionZ``), its terminal voltage fixed to this [V] from t = 0, with ``resistance_ohm`` [Ω] distributed
    over its cross-section (one coil only)."""
    resistance_ohm: float = 0.0
    coil_r_integral: dict = field(default_factory=dict)
    """∫ r dr dz of each coil [m³] (for the distributed resistance)."""


def table_from_curve(curve, name="resampled", n=400):
    """A dense :class:`BHTable` sampled from an object with ``h_of_b`` and ``b_max`` (e.g. mrdesign's
    :class:`~mrdesign.materials.bh.BHCurve`): GetDP then interpolates (almost) the same curve, which isolates
    the discretisation difference from the interpolation difference in a nonlinear comparison."""
    b = curve.b_max * np.linspace(0.0, 1.0, n + 1) ** 1.5  # denser at low B, where ν varies fastest
    return BHTable(tuple(np.asarray(curve.h_of_b(b), dtype=float)), tuple(b), name=name)


def _resolve(geometry, spec):
    """The mrdesign material object a piston's material spec names (resolved as PistonModel does)."""
    from mrdesign.materials import material

    base = Path(geometry.source).parent if geometry.source else Path(".")
    return material(spec, base)


def materials_for(geometry, linear=None, resample=False):
    """Region name → :class:`Linear` or :class:`BHTable` for every material region of a piston.

    The regions and their material names are ``geometry.region_materials()`` (every region the mesh has:
    core, bridge, coils, flange, fluid gap and pockets, housing, rod, chamber, air, ...).

    Parameters
    ----------
    geometry : Piston
        The design (parametric or CAD).
    linear : (float, float), optional
        (μr of steel, μr of fluid): replace every nonlinear steel curve and the MR fluid by these constants
        (the linear case); linear materials (air, copper, stainless) keep their μr.
    resample : bool
        Give GetDP mrdesign's interpolated curve densely resampled instead of the raw table points.
    """
    from mrdesign.materials import BHCurve, MRFluid, magnetic

    out = {}
    for region, spec in geometry.region_materials().items():
        obj = _resolve(geometry, spec)
        mat = magnetic(obj)
        if isinstance(mat, BHCurve):
            if linear is not None:
                out[region] = Linear(linear[1] if isinstance(obj, MRFluid) else linear[0])
            elif resample:
                out[region] = table_from_curve(mat, name=mat.name)
            else:
                out[region] = BHTable(tuple(mat.h), tuple(mat.b), name=mat.name)
        else:
            out[region] = Linear(float(mat.mu_r))
    return out


@contextlib.contextmanager
def unphysical_linear_materials():
    """Allow the linear test materials of :func:`linear_geometry` (tables to 4e6 T, far beyond any real
    saturation, which mrdesign refuses in user files) while the block runs."""
    from mrdesign.materials import bh

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(bh, "MAX_FLUX_DENSITY", float("inf"))
        yield


def linear_geometry(geometry, folder, mu=LINEAR_MU):
    """A copy of a parametric piston whose steels and fluid are exactly linear, as material *files*
    (a steel CSV B = μ_s μ0 H, a fluid TOML with B = μ_f μ0 H) written into ``folder``.

    mrdesign then solves the linear case through its public path (``PistonModel``), with the same mesh (only
    materials change). The tables run to 4e6 T, so the spline is the straight line wherever it is
    evaluated (only the last segment, 2e6-4e6 T, is bent by mrdesign's end slope): a linear bridge of high μr
    short-circuits the coil and carries fields of 100 T and more.
    """
    from mrdesign.materials import BHCurve, MRFluid, magnetic

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    b = np.array([0.0, 1e6, 2e6, 4e6])
    steel, fluid_csv, fluid = (folder / name for name in ("linear_steel.csv", "linear_fluid.csv", "linear_fluid.toml"))
    steel.write_text("H_A_per_m,B_T\n" + "".join(f"{x / (mu[0] * MU0):.17g},{x:.17g}\n" for x in b), newline="\n")
    fluid_csv.write_text(
        "H_A_per_m,B_T,tau_y_Pa\n" + "".join(f"{x / (mu[1] * MU0):.17g},{x:.17g},{k:.1f}\n" for k, x in enumerate(b)),
        newline="\n",
    )
    fluid.write_text(
        f'name = "linear fluid"\ncurves = "{fluid_csv.name}"\nplastic_viscosity = 0.1\ndensity = 3000.0\n',
        newline="\n",
    )
    materials = {}
    for key, spec in geometry.materials.items():
        obj = _resolve(geometry, spec)
        if isinstance(obj, MRFluid):
            materials[key] = str(fluid)
        elif isinstance(magnetic(obj), BHCurve):
            materials[key] = str(steel)
        else:
            materials[key] = spec
    return geometry.replace(materials=materials, name=geometry.name + "-linear")


# --- mesh --------------------------------------------------------------------------------------------------
def physical_names(msh_path):
    """{name: (dim, tag)} from the ``$PhysicalNames`` section of an MSH 2.2 file."""
    text = Path(msh_path).read_text()
    m = re.search(r"\$PhysicalNames\s*\n\s*(\d+)\s*\n(.*?)\$EndPhysicalNames", text, re.S)
    if m is None:
        raise ValueError(f"{msh_path}: no $PhysicalNames section")
    names = {}
    for line in m.group(2).strip().splitlines():
        dim, tag, name = line.split(maxsplit=2)
        names[name.strip().strip('"')] = (int(dim), int(tag))
    return names


def _triangle_sums(msh_path, integrand):
    """{physical name: sum over the group's triangles of integrand(area [m²], centroid radius [m])} of the 2-D
    groups of an MSH 2.2 file, read from the file (not from mrdesign)."""
    text = Path(msh_path).read_text()
    nodes_block = re.search(r"\$Nodes\s*\n\s*\d+\s*\n(.*?)\$EndNodes", text, re.S).group(1)
    nodes = np.array(nodes_block.split(), dtype=float).reshape(-1, 4)
    index = np.full(int(nodes[:, 0].max()) + 1, -1)
    index[nodes[:, 0].astype(int)] = np.arange(len(nodes))
    xy = nodes[:, 1:3]
    elems_block = re.search(r"\$Elements\s*\n\s*\d+\s*\n(.*?)\$EndElements", text, re.S).group(1)
    by_tag = {}
    for line in elems_block.splitlines():
        f = line.split()
        if len(f) < 3 or f[1] != "2":  # triangles only
            continue
        n_tags = int(f[2])
        v = index[np.array(f[3 + n_tags : 6 + n_tags], dtype=int)]
        (x0, y0), (x1, y1), (x2, y2) = xy[v]
        area = 0.5 * abs((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0))
        by_tag[int(f[3])] = by_tag.get(int(f[3]), 0.0) + integrand(area, (x0 + x1 + x2) / 3)
    return {name: by_tag.get(tag, 0.0) for name, (dim, tag) in physical_names(msh_path).items() if dim == 2}


def region_areas(msh_path):
    """{physical name: area [m²]} of the 2-D groups of an MSH 2.2 file, summed over its triangles in the
    (r, z) plane. Read from the file, not from mrdesign: the coil current density N/A of the GetDP source."""
    return _triangle_sums(msh_path, lambda area, r: area)


def coil_sources(geometry, msh_path):
    """{coil group: J_φ per ampere [1/m²]} = direction × turns / meshed area of the coil, for every coil."""
    areas = region_areas(msh_path)
    return {c.group: c.direction * c.turns / areas[c.group] for c in geometry.coils()}


# --- the .pro file -----------------------------------------------------------------------------------------
def _fmt(x):
    return f"{float(x):.17g}"


def _list(values):
    return ", ".join(_fmt(v) for v in values)


def problem_text(
    tags,
    materials,
    current_density,
    points,
    integrals=(),
    order=1,
    rtol=1e-10,
    max_iter=50,
    quadrature_points=6,
    interpolation="Akima",
    out_prefix="out",
    transient=None,
):
    """The text of a GetDP problem (see the module docstring for the formulation).

    Parameters
    ----------
    tags : dict
        Physical group name → (dim, tag), from :func:`physical_names`.
    materials : dict
        Material region name → :class:`Linear` or :class:`BHTable`. These regions must partition the mesh
        (they form the ``Domain``); other 2-D groups of ``tags`` (the pole gaps) are for post-processing.
    current_density : dict
        Region name → azimuthal current density J_φ [A/m²].
    points : array_like, shape (n, 2)
        (r, z) points [m] where A_φ is printed.
    integrals : sequence of str
        2-D groups over which ∫ A r dr dz, ∫ |B| r dr dz and ∫ r dr dz are printed (per radian).
    order : int
        1: nodal functions (``BF_PerpendicularEdge``); 2: plus ``BF_PerpendicularEdge_2E`` on edges.
    rtol : float
        Newton stops when ‖b − A(x) x‖ ≤ rtol ‖b‖ (nonlinear problems only).
    quadrature_points : int
        Gauss points per triangle.
    interpolation : str
        'Akima' or 'Linear': GetDP's interpolation of ν(b²).
    transient : Transient, optional
        Magnetodynamics instead: σ ∂A/∂t added in the conducting regions, the sources switched on at t = 0
        from A = 0 (an ideal current step), backward Euler (``TimeLoopTheta`` with θ = 1) on steps growing
        geometrically or GetDP's adaptive BDF2 (``method``), Newton as above in each; the integrals and the eddy
        loss ∫ σ (∂A/∂t)² r dr dz printed at every step. With ``voltage_V`` the coil is a stranded conductor in a
        circuit (a voltage step through its resistance), its current printed too.
    """
    if order not in (1, 2):
        raise ValueError("order must be 1 or 2")
    if quadrature_points not in TRIANGLE_RULES:
        raise ValueError(f"quadrature_points must be one of {TRIANGLE_RULES}")
    if interpolation not in ("Akima", "Linear"):
        raise ValueError("interpolation must be 'Akima' or 'Linear'")
    regions = list(materials)
    missing = [name for name in list(regions) + list(current_density) + list(integrals) if name not in tags]
    if missing:
        raise ValueError(f"no physical group for {missing} in the mesh (has {sorted(tags)})")
    extra = [
        name for name, (dim, _) in tags.items() if dim == 2 and name not in regions and not name.startswith("pole_gap")
    ]
    if extra:
        raise ValueError(f"no material for the mesh regions {extra}")
    nonlinear = [name for name in regions if isinstance(materials[name], BHTable)]
    linear = [name for name in regions if name not in nonlinear]
    sources = {name: j for name, j in current_density.items() if j != 0.0}
    lines = ["// Written by tests/getdp_support.py: axisymmetric magnetostatics, flux-per-radian unknown.", ""]

    lines.append("Group {")
    for name in dict.fromkeys([*regions, *integrals]):
        lines.append(f"  R_{name} = Region[{tags[name][1]}];")
    for name in DIRICHLET_GROUPS:
        lines.append(f"  B_{name} = Region[{tags[name][1]}];")
    lines.append(f"  Domain = Region[{{{', '.join('R_' + n for n in regions)}}}];")
    if nonlinear:
        lines.append(f"  DomainNL = Region[{{{', '.join('R_' + n for n in nonlinear)}}}];")
    if sources:
        lines.append(f"  DomainS = Region[{{{', '.join('R_' + n for n in sources)}}}];")
    if integrals:
        lines.append(f"  DomainP = Region[{{{', '.join('R_' + n for n in integrals)}}}];")
    conducting = {n: v for n, v in (transient.conductivity.items() if transient else ()) if v > 0}
    if conducting:
        lines.append(f"  DomainC = Region[{{{', '.join('R_' + n for n in conducting)}}}];")
    lines.append(f"  Fixed = Region[{{{', '.join('B_' + n for n in DIRICHLET_GROUPS)}}}];")
    lines.append("}")
    lines.append("")

    lines.append("Function {")
    tables = {}
    for name in nonlinear:
        mat = materials[name]
        key = f"m{len(tables)}" if mat not in tables else tables[mat]
        if mat not in tables:
            tables[mat] = key
            b2, nu = mat.nu_table()
            pairs = _list(np.column_stack([b2, nu]).ravel())
            lines.append(f"  // {mat.name}: {len(b2)} points (b^2 [T^2], nu [m/H])")
            lines.append(f"  nu_{key}[] = Interpolation{interpolation}[SquNorm[$1]]{{{pairs}}};")
            lines.append(f"  dnu_{key}[] = dInterpolation{interpolation}[SquNorm[$1]]{{{pairs}}};")
        lines.append(f"  nu[R_{name}] = nu_{key}[$1];")
        lines.append(f"  dhdb_nl[R_{name}] = 2 * dnu_{key}[$1] * SquDyadicProduct[$1];")
    for name in linear:
        lines.append(f"  nu[R_{name}] = {_fmt(1.0 / (materials[name].mu_r * MU0))};")
    circuit = transient is not None and transient.voltage_V is not None
    if circuit and len(sources) != 1:
        raise ValueError("a voltage drive needs exactly one coil")
    for name, j in sources.items():
        if circuit:  # turns density per ampere and the resistivity that makes the coil's resistance R
            rho = transient.resistance_ohm / (2 * np.pi * j**2 * transient.coil_r_integral[name])
            lines.append(f"  dens[R_{name}] = {_fmt(j)};")
            lines.append(f"  rho_c[R_{name}] = {_fmt(rho)};")
        else:
            lines.append(f"  js[R_{name}] = Vector[0, 0, {_fmt(j)}];")
    for name, value in conducting.items():
        lines.append(f"  sigma[R_{name}] = {_fmt(value)};")
    lines.append("}")
    lines.append("")

    # The pole gaps repeat elements of the fluid gap (the MSH file lists such an element once per group): the
    # basis functions must be supported there too for {d a} to be evaluated on them; the dofs are those of
    # the shared nodes and edges, and the equations are integrated over Domain only.
    support = "Region[{Domain, DomainP}]" if integrals else "Domain"
    lines += [
        "Constraint {",
        "  { Name Dirichlet_a; Case { { Region Fixed; Value 0; } } }",
        *(
            [f"  {{ Name Voltage; Case {{ {{ Region DomainS; Value {_fmt(-transient.voltage_V)}; }} }} }}"]
            if circuit
            else []
        ),
        "}",
        "",
        "Jacobian {",
        "  { Name JVol; Case { { Region All; Jacobian VolAxiSqu; } } }",
        "}",
        "",
        "Integration {",
        "  { Name Quad; Case { { Type Gauss; Case {",
        f"    {{ GeoElement Triangle; NumberOfPoints {quadrature_points}; }}",
        "    { GeoElement Line; NumberOfPoints 4; }",
        "  } } } }",
        "}",
        "",
        "FunctionSpace {",
        "  { Name Space_a; Type Form1P;",
        "    BasisFunction {",
        f"      {{ Name wn; NameOfCoef psi_n; Function BF_PerpendicularEdge; Support {support};"
        " Entity NodesOf[All]; }",
    ]
    if order == 2:
        lines.append(
            f"      {{ Name we; NameOfCoef psi_e; Function BF_PerpendicularEdge_2E; Support {support};"
            " Entity EdgesOf[All]; }"
        )
    lines += [
        "    }",
        "    Constraint {",
        "      { NameOfCoef psi_n; EntityType NodesOf; NameOfConstraint Dirichlet_a; }",
    ]
    if order == 2:
        lines.append("      { NameOfCoef psi_e; EntityType EdgesOf; NameOfConstraint Dirichlet_a; }")
    lines += ["    }", "  }"]
    if circuit:  # the coil current: one global unknown, constant over the coil (GetDP's stranded-coil space)
        lines += [
            "  { Name Space_i; Type Vector;",
            "    BasisFunction { { Name sr; NameOfCoef ir; Function BF_RegionZ; Support DomainS; Entity DomainS; } }",
            "    GlobalQuantity { { Name Is; Type AliasOf; NameOfCoef ir; } "
            "{ Name Us; Type AssociatedWith; NameOfCoef ir; } }",
            "    Constraint { { NameOfCoef Us; EntityType Region; NameOfConstraint Voltage; } }",
            "  }",
        ]
    lines += ["}", ""]

    q = "Jacobian JVol; Integration Quad;"
    lines += [
        "Formulation {",
        "  { Name MagSta; Type FemEquation;",
        "    Quantity { { Name a; Type Local; NameOfSpace Space_a; }",
        *(
            [
                "      { Name ir; Type Local; NameOfSpace Space_i; }",
                "      { Name Us; Type Global; NameOfSpace Space_i [Us]; }",
                "      { Name Is; Type Global; NameOfSpace Space_i [Is]; }",
            ]
            if circuit
            else []
        ),
        "    }",
        "    Equation {",
        f"      Integral {{ [ nu[{{d a}}] * Dof{{d a}}, {{d a}} ]; In Domain; {q} }}",
    ]
    if nonlinear:
        lines.append(f"      Integral {{ JacNL[ dhdb_nl[{{d a}}] * Dof{{d a}}, {{d a}} ]; In DomainNL; {q} }}")
    if sources and circuit:
        # field source N/A I, circuit equation (per radian): d/dt ∫ N/A A + R I + U = 0, so U is constrained to −V
        # for a source V driving I > 0 (checked: the current rises to +V/R and matches mrdesign's to 5e-6)
        lines += [
            f"      Integral {{ [ -dens[] * Dof{{ir}}, {{a}} ]; In DomainS; {q} }}",
            f"      Integral {{ DtDof [ dens[] * Dof{{a}}, {{ir}} ]; In DomainS; {q} }}",
            f"      Integral {{ [ dens[] * rho_c[] * dens[] * Dof{{ir}}, {{ir}} ]; In DomainS; {q} }}",
            "      GlobalTerm { [ Dof{Us} / (2 * Pi), {Is} ]; In DomainS; }",
        ]
    elif sources:
        lines.append(f"      Integral {{ [ -js[], {{a}} ]; In DomainS; {q} }}")
    if conducting:
        lines.append(f"      Integral {{ DtDof [ sigma[] * Dof{{a}}, {{a}} ]; In DomainC; {q} }}")
    lines += ["    }", "  }", "}", ""]

    # Resolution: one linear solve, or Newton on the relative residual (in each time step of a transient).
    lines += [
        "Resolution {",
        "  { Name Solve;",
        "    System { { Name S; NameOfFormulation MagSta; } }",
        "    Operation {",
        "      InitSolution[S];",
        "      Evaluate[$t0 = GetWallClockTime[]];",
    ]

    def newton(indent):
        if not nonlinear:
            return [indent + "Generate[S];", indent + "Solve[S];"]
        return [
            indent + "GenerateJac[S];",
            indent + "GetNormRightHandSide[S, $f];",
            indent + "GetNormResidual[S, $r];",
            indent + "Evaluate[$res = $r / $f, $it = 0];",
            indent + 'Print[{$it, $res}, Format "MRD-NEWTON %g %.12e"];',
            indent + f"While[$res > {_fmt(rtol)} && $it < {int(max_iter)}] {{",
            indent + "  SolveJac[S];",
            indent + "  GenerateJac[S];",
            indent + "  GetNormResidual[S, $r];",
            indent + "  Evaluate[$res = $r / $f, $it = $it + 1];",
            indent + '  Print[{$it, $res}, Format "MRD-NEWTON %g %.12e"];',
            indent + "}",
        ]

    if transient and transient.method not in ("euler", "gear2"):
        raise ValueError(f"unknown time method {transient.method!r}")
    if transient and transient.method == "gear2":
        # one backward-Euler step first: the predictor of the adaptive loop cannot cross the jump of an ideal
        # current step at t = 0 (the non-conducting parts' field appears at once)
        T, h0 = transient.duration_s, transient.first_step_s
        h_max = transient.max_step_s or T / 20
        lines += [f"      TimeLoopTheta[0, {_fmt(h0)} * (1 + 1e-9), {_fmt(h0)}, 1] {{"]
        lines += newton("        ") + ["        SaveSolution[S];", "      }"]
        lines += [
            f"      TimeLoopAdaptive[{_fmt(h0)}, {_fmt(T)}, {_fmt(h0)}, {_fmt(h0 * 1e-3)}, {_fmt(h_max)}, "
            f'"Gear_2", List[{{{_fmt(T)}}}], '
            f"System {{ {{ S, {_fmt(transient.lte_tolerance)}, 1e-12, MeanL2Norm }} }} ] {{",
        ]
        lines += newton("        ") + ["      }", "      {", "        SaveSolution[S];", "      }"]
    elif transient:
        lines += [
            f"      TimeLoopTheta[0, {_fmt(transient.duration_s)} * (1 + 1e-9), {_fmt(transient.first_step_s)}, 1] {{",
        ]
        lines += newton("        ")
        lines += [
            "        SaveSolution[S];",
            f"        SetDTime[$DTime * {_fmt(transient.growth)}];",
            "      }",
        ]
    else:
        lines += newton("      ")
    lines += [
        "      Evaluate[$t1 = GetWallClockTime[]];",
        '      Print[{$t1 - $t0}, Format "MRD-SECONDS %.6f"];',
        "      SaveSolution[S];",
        "    }",
        "  }",
        "}",
        "",
        "PostProcessing {",
        "  { Name Post; NameOfFormulation MagSta;",
        "    Quantity {",
        "      { Name az; Value { Local { [ CompZ[{a}] ]; In Domain; Jacobian JVol; } } }",
    ]
    if integrals:
        lines += [
            f"      {{ Name int_a; Value {{ Integral {{ [ CompZ[{{a}}] ]; In DomainP; {q} }} }} }}",
            f"      {{ Name int_b; Value {{ Integral {{ [ Norm[{{d a}}] ]; In DomainP; {q} }} }} }}",
            f"      {{ Name int_1; Value {{ Integral {{ [ 1 ]; In DomainP; {q} }} }} }}",
        ]
    if conducting:
        lines.append(
            f"      {{ Name eddy; Value {{ Integral {{ [ sigma[] * SquNorm[Dt[{{a}}]] ]; In DomainC; {q} }} }} }}"
        )
    if circuit:
        lines.append("      { Name I; Value { Term { [ {Is} ]; In DomainS; } } }")
    if not nonlinear:
        lines.append(
            f"      {{ Name energy; Value {{ Integral {{ [ 0.5 * nu[] * SquNorm[{{d a}}] ]; In Domain; {q} }} }} }}"
        )
    lines += [
        "    }",
        "  }",
        "}",
        "",
        "PostOperation {",
        "  { Name Post; NameOfPostProcessing Post;",
        "    Operation {",
    ]
    for k, (r, z) in enumerate(np.asarray(points, dtype=float).reshape(-1, 2)):
        redirect = ">" if k else ""
        lines.append(
            f"      Print[ az, OnPoint {{{_fmt(r)}, {_fmt(z)}, 0}}, Format SimpleTable, "
            f'File {redirect} "{out_prefix}_points.txt" ];'
        )
    for name in integrals:
        for quantity in ("int_a", "int_b", "int_1"):
            lines.append(
                f"      Print[ {quantity}[R_{name}], OnGlobal, Format Table, "
                f'File "{out_prefix}_{quantity}_{name}.txt" ];'
            )
    if conducting:
        lines.append(f'      Print[ eddy[DomainC], OnGlobal, Format Table, File "{out_prefix}_eddy.txt" ];')
    if circuit:
        lines.append(f'      Print[ I, OnRegion DomainS, Format Table, File "{out_prefix}_I.txt" ];')
    if not nonlinear:
        lines.append(f'      Print[ energy[Domain], OnGlobal, Format Table, File "{out_prefix}_energy.txt" ];')
    lines += ["    }", "  }", "}", ""]
    return "\n".join(lines)


# --- running -----------------------------------------------------------------------------------------------
@dataclass
class GetDPResult:
    """What one GetDP run returns.

    Attributes
    ----------
    A : ndarray
        A_φ [Wb/m] at the requested points, in mrdesign's sign convention (J_φ > 0 given as positive).
    a_integral, b_integral, r_integral : dict
        Per group of ``integrals``: ∫ A_φ r dr dz [Wb m], ∫ |B| r dr dz [T m³] and ∫ r dr dz [m³], per radian.
    energy : float or None
        2π ∫ ½ ν |B|² r dr dz [J] (linear problems only).
    iterations : int
        Newton steps (0 for a linear problem).
    residuals : list of float
        Relative residual before each step and after the last.
    seconds_solve : float
        Wall time GetDP spent in its Resolution (assembly + factorisations, no pre/post-processing) [s].
    seconds_total : float
        Wall time of the whole ``getdp`` process [s].
    """

    A: np.ndarray
    a_integral: dict
    b_integral: dict
    r_integral: dict
    energy: float | None
    iterations: int
    residuals: list = field(default_factory=list)
    seconds_solve: float = float("nan")
    seconds_total: float = float("nan")
    log: str = field(default="", repr=False)


class GetDPError(RuntimeError):
    """getdp failed, timed out or produced no result."""


def _read_last_value(path):
    text = Path(path).read_text().split()
    if not text:
        raise GetDPError(f"{path} is empty")
    return float(text[-1])


def solve(
    msh_path,
    materials,
    current_density,
    points,
    integrals=(),
    order=1,
    rtol=1e-10,
    max_iter=50,
    quadrature_points=6,
    interpolation="Akima",
    timeout=300,
    workdir=None,
    keep=False,
    transient=None,
):
    """Write the problem for ``msh_path``, run getdp on it and read the results back.

    Parameters are those of :func:`problem_text`, plus ``timeout`` [s] for the getdp process and
    ``workdir`` (default: a fresh temporary folder, removed afterwards unless ``keep``).

    Returns
    -------
    GetDPResult
    """
    exe = getdp_executable()
    if exe is None:
        raise GetDPError("getdp is not installed (apt-get install -y getdp)")
    msh_path = Path(msh_path).resolve()
    tags = physical_names(msh_path)
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    integrals = list(dict.fromkeys(integrals))
    text = problem_text(
        tags,
        materials,
        current_density,
        points,
        integrals=integrals,
        order=order,
        rtol=rtol,
        max_iter=max_iter,
        quadrature_points=quadrature_points,
        interpolation=interpolation,
        transient=transient,
    )
    own = workdir is None
    work = Path(tempfile.mkdtemp(prefix="getdp_")) if own else Path(workdir)
    work.mkdir(parents=True, exist_ok=True)
    try:
        pro = work / "magsta.pro"
        pro.write_text(text, newline="\n")  # "\n" line endings on every platform
        cmd = [exe, pro.name, "-msh", str(msh_path), "-solve", "Solve", "-pos", "Post", "-v", "4"]
        start = time.perf_counter()
        try:
            run = subprocess.run(cmd, cwd=work, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired as exc:
            raise GetDPError(f"getdp timed out after {timeout} s") from exc
        seconds_total = time.perf_counter() - start
        log = run.stdout + run.stderr
        if run.returncode != 0 or re.search(r"^Error", log, re.M):
            raise GetDPError(f"getdp failed (exit {run.returncode}):\n{log[-4000:]}")
        values = [
            float(line.split()[-1]) for line in (work / "out_points.txt").read_text().splitlines() if line.strip()
        ]
        if len(values) != len(points):
            raise GetDPError(f"expected {len(points)} point values, got {len(values)}:\n{log[-2000:]}")
        residuals = [float(m.group(2)) for m in re.finditer(r"MRD-NEWTON (\d+) (\S+)", log)]
        any_nl = any(isinstance(m, BHTable) for m in materials.values())
        if any_nl and (not residuals or residuals[-1] > rtol):
            raise GetDPError(f"Newton did not reach rtol={rtol:g}: {residuals}")
        seconds = re.search(r"MRD-SECONDS (\S+)", log)
        energy = None
        if (work / "out_energy.txt").exists():
            energy = 2 * np.pi * _read_last_value(work / "out_energy.txt")
        read = {
            q: {name: _read_last_value(work / f"out_{q}_{name}.txt") for name in integrals}
            for q in ("int_a", "int_b", "int_1")
        }
        return GetDPResult(
            A=np.array(values),
            a_integral=read["int_a"],
            b_integral=read["int_b"],
            r_integral=read["int_1"],
            energy=energy,
            iterations=max(len(residuals) - 1, 0),
            residuals=residuals,
            seconds_solve=float(seconds.group(1)) if seconds else float("nan"),
            seconds_total=seconds_total,
            log=log,
        )
    finally:
        if own and not keep:
            shutil.rmtree(work, ignore_errors=True)


# --- the quantities mrdesign reports, formed the same way ---------------------------------------------------
def probe_points(geometry):
    """(r, z) points [m], shape (2 n_poles, 2): (r_m, z_a) and (r_m, z_b) of each pole face, bottom up."""
    rm = geometry.mid_gap_radius
    return np.array([(rm, z) for span in geometry.pole_spans() for z in span])


def pole_flux_br(geometry, A):
    """Flux-defined mean B_r [T] over each pole from A_φ at :func:`probe_points`:
    B̄r = (A(r_m, z_a) − A(r_m, z_b)) / (z_b − z_a), as in :mod:`mrdesign.magnetics.piston` (signed)."""
    return np.array([(A[2 * k] - A[2 * k + 1]) / (zb - za) for k, (za, zb) in enumerate(geometry.pole_spans())])


pole_mean_br = pole_flux_br  # the former name


@dataclass
class PistonGetDP:
    """GetDP's figures for a piston, formed as mrdesign forms them.

    Attributes
    ----------
    flux_Br_T : ndarray
        Flux-defined B̄r of each pole, signed [T].
    flux_Wb : ndarray
        Radial flux through the mid-gap cylinder over each pole face, outward positive [Wb].
    mean_B_T : ndarray
        Volume-weighted (r dr dz) mean |B| over each pole gap [T].
    flux_linkage_Wb : float
        λ = 2π Σ_k d_k N_k / A_k ∫_coil k A r dr dz [Wb].
    energy_J : float or None
        Stored energy (linear cases) [J].
    coil_r_integral : dict
        ∫ r dr dz per coil [m³] (check of the axisymmetric measure).
    raw : GetDPResult
    """

    flux_Br_T: np.ndarray
    flux_Wb: np.ndarray
    mean_B_T: np.ndarray
    flux_linkage_Wb: float
    energy_J: float | None
    coil_r_integral: dict
    raw: GetDPResult = field(repr=False)


def case_materials(geometry, case):
    """GetDP materials for ``case``: 'nonlinear' (the raw tabulated curves), 'resampled' (mrdesign's
    interpolated curves, densely sampled) or 'linear' (steels μr 1000, fluid μr 5, :data:`LINEAR_MU`)."""
    if case == "linear":
        return materials_for(geometry, linear=LINEAR_MU)
    if case == "resampled":
        return materials_for(geometry, resample=True)
    if case == "nonlinear":
        return materials_for(geometry)
    raise ValueError(f"unknown case {case!r}")


def run_piston(geometry, msh_path, current=1.0, case="nonlinear", order=1, **kwargs) -> PistonGetDP:
    """GetDP on any piston at coil current ``current`` [A] (all coils in series, each with its sense).

    ``case`` as in :func:`case_materials`; further keyword arguments go to :func:`solve`.
    """
    per_amp = coil_sources(geometry, msh_path)
    coils = list(per_amp)
    poles = list(geometry.pole_groups())
    res = solve(
        msh_path,
        case_materials(geometry, case),
        {g: j * current for g, j in per_amp.items()},
        probe_points(geometry),
        integrals=coils + poles,
        order=order,
        **kwargs,
    )
    br = pole_flux_br(geometry, res.A)
    rm = geometry.mid_gap_radius
    flux = np.array([2 * np.pi * rm * (zb - za) * b for b, (za, zb) in zip(br, geometry.pole_spans())])
    mean_b = np.array([res.b_integral[p] / res.r_integral[p] for p in poles])
    lam = 2 * np.pi * sum(per_amp[c] * res.a_integral[c] for c in coils)
    return PistonGetDP(
        flux_Br_T=br,
        flux_Wb=flux,
        mean_B_T=mean_b,
        flux_linkage_Wb=float(lam),
        energy_J=res.energy,
        coil_r_integral={c: res.r_integral[c] for c in coils},
        raw=res,
    )


def run_case(geometry, msh_path, current=1.0, case="nonlinear", order=1, **kwargs):
    """The former interface: (GetDPResult, pole B̄r array [T], flux linkage [Wb])."""
    out = run_piston(geometry, msh_path, current, case=case, order=order, **kwargs)
    return out.raw, out.flux_Br_T, out.flux_linkage_Wb


def mrdesign_linear(geometry, mesh, order=1, current=1.0, mu=LINEAR_MU):
    """mrdesign's solver on ``mesh`` with every material linear (steels and fluid μr from ``mu``, the linear
    materials as they are): (FieldSolution, pole B̄r array [T], flux linkage [Wb], energy [J]).

    A low-level path (``Solver`` directly, the coil source formed here); the tests of whole pistons use
    :func:`linear_geometry` with ``PistonModel`` instead.
    """
    from mrdesign.magnetics.solver import Solver
    from mrdesign.materials import LinearMaterial

    mats = {
        name: LinearMaterial(m.mu_r, name)
        for name, m in materials_for(geometry, linear=mu).items()
        if name in mesh.subdomains
    }
    solver = Solver(mesh, mats, order=order)
    p, t = mesh.p, mesh.t
    d1, d2 = p[:, t[1]] - p[:, t[0]], p[:, t[2]] - p[:, t[0]]
    area = 0.5 * np.abs(d1[0] * d2[1] - d1[1] * d2[0])
    coil = np.zeros(t.shape[1])
    for c in geometry.coils():
        elems = mesh.subdomains[c.group]
        coil[elems] += c.direction * c.turns / area[elems].sum()
    sol = solver.solve(coil * current)
    A = sol.potential_at(probe_points(geometry).T)
    lam = 2 * np.pi * float(solver.load_vector(coil) @ sol.A)
    return sol, pole_flux_br(geometry, A), lam, float(solver.energy(sol.A))


# --- magnetodynamics: an ideal current step --------------------------------------------------------------------
def _read_table(path):
    """(times [s], values) of a GetDP ``Format Table`` file with one global value per time step."""
    rows = np.array([line.split() for line in Path(path).read_text().splitlines() if line.strip()], dtype=float)
    return rows[:, 0], rows[:, -1]


def piston_conductivity(geometry):
    """{region: σ [S/m]} of a piston as mrdesign's shipped materials give it (coils non-conducting): the input
    both codes share, read from ``mrdesign.materials.conductivity`` and the design's ``[conductivity]``."""
    from mrdesign.materials import conductivity

    coils = {c.group for c in geometry.coils()}
    own = getattr(geometry, "conductivity", {})
    out = {}
    for region, spec in geometry.region_materials().items():
        value = 0.0 if region in coils else own.get(region, conductivity(spec))
        out[region] = float(value or 0.0)
    return out


@dataclass
class PistonStepGetDP:
    """GetDP's response of a piston to an ideal current step, formed as mrdesign forms it.

    Attributes
    ----------
    t_s : ndarray
        Times, 0 first [s].
    mean_B_T : ndarray, shape (n_t, n_poles)
        Volume-mean |B| over each pole gap [T].
    flux_linkage_Wb : ndarray
        λ(t) [Wb].
    eddy_loss_W : ndarray
        2π ∫ σ (∂A/∂t)² r dr dz with GetDP's post-processed ∂A/∂t, the backward difference of the last step [W].
    eddy_J : float
        Σ P_n h_n [J]: exact for backward Euler's steps, and the midpoint rule of P for the adaptive BDF2's
        (P_n belongs to the middle of its step).
    newton_iterations : int
        Newton steps over all time steps.
    current_A : ndarray
        Coil current [A].
    eddy_trapezoid_J : float
        The trapezoid of P(t) [J], for comparison (high by 4-5 % on the adaptive steps of the cross-check).
    """

    t_s: np.ndarray
    mean_B_T: np.ndarray
    flux_linkage_Wb: np.ndarray
    eddy_loss_W: np.ndarray
    eddy_J: float
    newton_iterations: int
    current_A: np.ndarray = None
    eddy_trapezoid_J: float = float("nan")


def run_piston_step(
    geometry,
    msh_path,
    current,
    duration_s,
    first_step_s,
    steps=None,
    order=1,
    case="nonlinear",
    method="euler",
    lte_tolerance=1e-4,
    max_step_s=None,
    voltage_V=None,
    resistance_ohm=0.0,
    **kwargs,
) -> PistonStepGetDP:
    """GetDP's magnetodynamics of a piston after a step at t = 0 from rest: an ideal current step 0 → ``current``
    [A], or (``voltage_V`` [V] given) a voltage step across the coil and its resistance ``resistance_ohm`` [Ω].

    ``method`` ``euler``: backward Euler on ``steps`` steps growing geometrically from ``first_step_s`` to
    ``duration_s`` [s]; ``gear2``: GetDP's adaptive BDF2 from ``first_step_s`` with local error ``lte_tolerance``
    (see `Transient`). The returned ``current_A`` is the coil current at each time (the prescribed one for a
    current step)."""
    q = _growth(duration_s, first_step_s, steps) if method == "euler" else 1.0
    per_amp = coil_sources(geometry, msh_path)
    coils, poles = list(per_amp), list(geometry.pole_groups())
    circuit = voltage_V is not None
    transient = Transient(
        piston_conductivity(geometry),
        duration_s,
        first_step_s,
        q,
        method=method,
        lte_tolerance=lte_tolerance,
        max_step_s=max_step_s,
        voltage_V=voltage_V,
        resistance_ohm=resistance_ohm,
        coil_r_integral=region_r_integrals(msh_path) if circuit else {},
    )
    work = Path(tempfile.mkdtemp(prefix="getdp_step_"))
    try:
        res = solve(
            msh_path,
            case_materials(geometry, case),
            {g: j * (1.0 if circuit else current) for g, j in per_amp.items()},
            probe_points(geometry),
            integrals=coils + poles,
            order=order,
            transient=transient,
            workdir=work,
            **kwargs,
        )
        t, _ = _read_table(work / "out_eddy.txt")
        mean_b = np.column_stack(
            [_read_table(work / f"out_int_b_{p}.txt")[1] / _read_table(work / f"out_int_1_{p}.txt")[1] for p in poles]
        )
        lam = 2 * np.pi * sum(per_amp[c] * _read_table(work / f"out_int_a_{c}.txt")[1] for c in coils)
        loss = 2 * np.pi * _read_table(work / "out_eddy.txt")[1]
        i = _read_table(work / "out_I.txt")[1] if circuit else np.full(t.size, float(current))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    eddy = float(np.sum(loss[1:] * np.diff(t)))
    return PistonStepGetDP(t, mean_b, lam, loss, eddy, res.iterations, i, float(np.trapezoid(loss, t)))


def region_r_integrals(msh_path):
    """{physical name: ∫ r dr dz [m³]} of the 2-D groups of an MSH 2.2 file (area × centroid radius per
    triangle, exact for straight triangles), read from the file."""
    return _triangle_sums(msh_path, lambda area, r: area * r)


def _growth(duration_s, first_step_s, steps):
    """Ratio q of ``steps`` geometric steps from ``first_step_s`` summing to ``duration_s`` (bisection)."""
    lo, hi = 1.0 + 1e-12, 2.0
    for _ in range(200):
        q = 0.5 * (lo + hi)
        lo, hi = (lo, q) if first_step_s * (q**steps - 1) / (q - 1) > duration_s else (q, hi)
    return q
