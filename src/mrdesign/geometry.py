"""Parametric MR-damper piston geometry: parameters, validation and the gmsh model of its r–z half plane.

The piston is a steel bobbin: a core of radius ``radius - coil_depth`` carries a coil groove between two
poles; non-magnetic end flanges close it axially. It moves inside a steel cylinder (the housing) with an
annular MR-fluid gap between pole faces and cylinder. The rod leaves the piston on its upper side (z > 0).
Coordinates: r radial, z axial, origin on the axis at the middle of the piston; all lengths in metres.

Nothing here solves anything: :func:`build_gmsh_model` only adds geometry, named physical groups and a
mesh-size field to the current gmsh model (see :mod:`mrdesign.mesh` to mesh it).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .io import read_toml

# Physical groups of the model. MATERIAL_GROUPS partition the domain; the pole gaps are subsets of the
# fluid gap, kept for post-processing.
MATERIAL_GROUPS = ("core", "coil", "flange", "fluid_gap", "fluid_chamber", "housing", "rod", "air")
POST_GROUPS = ("pole_gap_1", "pole_gap_2")
BOUNDARY_GROUPS = ("axis", "far")

# Where each parameter lives in a geometry file: dataclass field -> (TOML section, key).
_TOML_FIELDS = {
    "radius": ("piston", "radius"), "pole_lengths": ("piston", "pole_lengths"),
    "coil_length": ("piston", "coil_length"), "coil_depth": ("piston", "coil_depth"),
    "flange_length": ("piston", "flange_length"), "rod_radius": ("piston", "rod_radius"),
    "gap": ("gap", "height"), "housing_wall": ("housing", "wall"), "housing_extension": ("housing", "extension"),
    "turns": ("coil", "turns"), "wire_diameter": ("coil", "wire_diameter"),
    "wire_resistivity": ("coil", "resistivity"), "gap_elements": ("mesh", "gap_elements"),
    "far_factor": ("mesh", "far_factor"),
}
DEFAULT_MATERIALS = {"core": "AISI 1018", "housing": "AISI 1018", "rod": "AISI 1018",
                     "flange": "stainless 316", "fluid": "MRF-132DG"}
_SECTIONS = {"materials": set(DEFAULT_MATERIALS)}
# Sections of a design file that the rest of the damper owns (read by mrdesign.damper.design).
DAMPER_SECTIONS = ("damper", "driver")
for _section, _key in _TOML_FIELDS.values():
    _SECTIONS.setdefault(_section, set()).add(_key)

# Densest packing of round wires in a rectangle (hexagonal): pi / (2 sqrt 3).
MAX_FILL_FACTOR = np.pi / (2 * np.sqrt(3))


@dataclass(frozen=True)
class PistonGeometry:
    """Dimensions, coil and materials of a single-coil, two-pole MR piston in its cylinder.

    Parameters
    ----------
    radius : float
        Radius of the pole faces, the inner wall of the gap [m].
    gap : float
        Radial height of the annular MR-fluid gap [m].
    pole_lengths : tuple of float
        Axial lengths of pole 1 (lower) and pole 2 (upper) [m].
    coil_length : float
        Axial length of the coil groove [m].
    coil_depth : float
        Radial depth of the coil groove [m].
    flange_length : float
        Axial length of each non-magnetic end flange [m]; 0 for none.
    rod_radius : float
        Radius of the piston rod [m].
    housing_wall : float
        Radial thickness of the cylinder wall [m].
    housing_extension : float
        Length of the cylinder beyond each end of the piston [m].
    turns : int
        Number of coil turns [-].
    wire_diameter : float
        Bare diameter of the coil wire [m].
    wire_resistivity : float
        Electrical resistivity of the wire [Ω m].
    materials : dict
        Material name or file for ``core``, ``housing``, ``rod``, ``flange`` and ``fluid``.
    gap_elements : int
        Mesh elements across the gap height [-].
    far_factor : float
        Distance of the outer boundary as a multiple of the housing's outer size [-].
    name : str
        Name of the design.
    source : str
        File it was read from, for messages; relative material paths resolve against its folder.
    """

    radius: float = 0.016
    gap: float = 0.001
    pole_lengths: tuple = (0.006, 0.006)
    coil_length: float = 0.010
    coil_depth: float = 0.004
    flange_length: float = 0.002
    rod_radius: float = 0.005
    housing_wall: float = 0.0037
    housing_extension: float = 0.025
    turns: int = 300
    wire_diameter: float = 0.000321
    wire_resistivity: float = 1.72e-8
    materials: dict = field(default_factory=lambda: dict(DEFAULT_MATERIALS))
    gap_elements: int = 5
    far_factor: float = 5.0
    name: str = "piston"
    source: str = ""

    def __post_init__(self):
        object.__setattr__(self, "pole_lengths", tuple(self.pole_lengths))
        object.__setattr__(self, "materials", dict(self.materials))
        self.validate()

    # --- reading -------------------------------------------------------------------------------------
    @classmethod
    def from_toml(cls, path) -> "PistonGeometry":
        """Read a geometry file (see ``geometry/rd1005-like.toml`` for the format); unknown keys are errors."""
        path = Path(path)
        data = read_toml(path)
        src = str(path)
        for section, value in data.items():
            if section == "name" or section in DAMPER_SECTIONS:
                continue
            if section not in _SECTIONS or not isinstance(value, dict):
                kind = "section [" + section + "]" if isinstance(value, dict) else "key"
                raise InputError(f"unknown {kind}; allowed: name and the sections "
                                 f"{sorted(_SECTIONS) + list(DAMPER_SECTIONS)}",
                                 source=src, field=section)
            unknown = sorted(set(value) - _SECTIONS[section])
            if unknown:
                raise InputError(f"unknown key; allowed in [{section}]: {sorted(_SECTIONS[section])}",
                                 source=src, field=f"{section}.{unknown[0]}")
        kwargs = {attr: data[section][key] for attr, (section, key) in _TOML_FIELDS.items()
                  if key in data.get(section, {})}
        materials = {**DEFAULT_MATERIALS, **data.get("materials", {})}
        return cls(**kwargs, materials=materials, name=data.get("name", path.stem), source=src)

    def replace(self, **changes) -> "PistonGeometry":
        """A copy with some parameters changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # --- validation ----------------------------------------------------------------------------------
    def _fail(self, field_name, message):
        raise InputError(message, source=self.source or self.name, field=field_name)

    def validate(self):
        """Check every parameter; raise :class:`InputError` naming the field and its allowed range."""
        lengths = {
            "piston.radius": self.radius, "gap.height": self.gap, "piston.coil_length": self.coil_length,
            "piston.coil_depth": self.coil_depth, "piston.rod_radius": self.rod_radius,
            "housing.wall": self.housing_wall, "coil.wire_diameter": self.wire_diameter,
            "coil.resistivity": self.wire_resistivity, "mesh.far_factor": self.far_factor,
        }
        if len(self.pole_lengths) != 2:
            self._fail("piston.pole_lengths", f"must list 2 pole lengths [m], got {len(self.pole_lengths)}")
        for i, value in enumerate(self.pole_lengths):
            lengths[f"piston.pole_lengths[{i}]"] = value
        for name, value in lengths.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
                self._fail(name, f"must be a finite number > 0, got {value!r}")
        for name, value in (("piston.flange_length", self.flange_length),
                            ("housing.extension", self.housing_extension)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
                self._fail(name, f"must be a finite number >= 0, got {value!r}")
        if not isinstance(self.turns, int) or isinstance(self.turns, bool) or self.turns < 1:
            self._fail("coil.turns", f"must be a whole number >= 1, got {self.turns!r}")
        if not isinstance(self.gap_elements, int) or isinstance(self.gap_elements, bool) or not 1 <= self.gap_elements <= 50:
            self._fail("mesh.gap_elements", f"must be a whole number in 1..50, got {self.gap_elements!r}")
        if self.far_factor < 2:
            self._fail("mesh.far_factor", f"must be >= 2 (outer boundary well away from the housing), got {self.far_factor}")
        if self.coil_depth >= self.radius:
            self._fail("piston.coil_depth", f"coil groove overlaps the axis: depth {self.coil_depth} m must be "
                       f"< piston.radius {self.radius} m")
        if self.gap >= self.radius:
            self._fail("gap.height", f"must be smaller than piston.radius {self.radius} m, got {self.gap} m")
        if self.rod_radius >= self.radius:
            self._fail("piston.rod_radius", f"rod overlaps the gap: must be < piston.radius {self.radius} m, "
                       f"got {self.rod_radius} m")
        wire_area = np.pi / 4 * self.wire_diameter**2
        fill = self.turns * wire_area / self.coil_area
        if fill > MAX_FILL_FACTOR:
            self._fail("coil.turns", f"{self.turns} turns of {self.wire_diameter * 1e3:g} mm wire need a fill "
                       f"factor {fill:.2f} > {MAX_FILL_FACTOR:.3f} (hexagonal packing) in the "
                       f"{self.coil_area * 1e6:g} mm^2 groove")
        missing = set(DEFAULT_MATERIALS) - set(self.materials)
        if missing:
            self._fail("materials", f"missing {sorted(missing)}")

    # --- derived quantities --------------------------------------------------------------------------
    @property
    def core_radius(self) -> float:
        """Radius of the core under the coil (the core neck) [m]."""
        return self.radius - self.coil_depth

    @property
    def housing_inner_radius(self) -> float:
        """Inner radius of the cylinder (the bore) [m]."""
        return self.radius + self.gap

    @property
    def housing_outer_radius(self) -> float:
        """Outer radius of the cylinder [m]."""
        return self.housing_inner_radius + self.housing_wall

    @property
    def piston_length(self) -> float:
        """Axial length of the piston, flanges included (the total gap length) [m]."""
        return 2 * self.flange_length + sum(self.pole_lengths) + self.coil_length

    @property
    def coil_area(self) -> float:
        """Cross-section of the coil groove in the r–z plane [m²]."""
        return self.coil_length * self.coil_depth

    @property
    def fill_factor(self) -> float:
        """Copper area over groove area [-]."""
        return self.turns * np.pi / 4 * self.wire_diameter**2 / self.coil_area

    @property
    def wire_length(self) -> float:
        """Length of the coil wire [m]: turns times the mean turn at mid-depth of the groove."""
        return self.turns * 2 * np.pi * (self.radius - self.coil_depth / 2)

    @property
    def coil_resistance(self) -> float:
        """DC resistance of the coil at the wire's resistivity [Ω]."""
        return self.wire_resistivity * self.wire_length / (np.pi / 4 * self.wire_diameter**2)

    def z_levels(self) -> np.ndarray:
        """Axial section boundaries [m]: piston bottom, pole 1 start/end, pole 2 start/end, piston top."""
        f, (l1, l2), lc = self.flange_length, self.pole_lengths, self.coil_length
        z0 = -self.piston_length / 2
        return np.array([z0, z0 + f, z0 + f + l1, z0 + f + l1 + lc, z0 + f + l1 + lc + l2, -z0])

    def pole_spans(self) -> list[tuple[float, float]]:
        """Axial extent (z_start, z_end) of pole 1 and pole 2 [m]."""
        z = self.z_levels()
        return [(z[1], z[2]), (z[3], z[4])]

    @property
    def mid_gap_radius(self) -> float:
        """Radius of the middle of the gap [m]."""
        return self.radius + self.gap / 2

    def far_extent(self) -> tuple[float, float]:
        """Outer boundary of the model: (r_max, half height z_max) [m]."""
        size = max(self.housing_outer_radius, self.piston_length / 2 + self.housing_extension)
        return self.far_factor * size, self.far_factor * size

    def rectangles(self) -> dict[str, list[tuple[float, float, float, float]]]:
        """The regions of the r–z half plane as rectangles (r0, r1, z0, z1) [m], by physical group.

        The core is given as its two pole/neck rectangles around the coil; air is whatever is left.
        """
        z = self.z_levels()
        r, g, rc = self.radius, self.gap, self.core_radius
        r_in, r_out = self.housing_inner_radius, self.housing_outer_radius
        z_lo, z_hi = z[0] - self.housing_extension, z[5] + self.housing_extension
        rect = {
            "core": [(0, r, z[1], z[2]), (0, rc, z[2], z[3]), (0, r, z[3], z[4])],
            "coil": [(rc, r, z[2], z[3])],
            "flange": [(0, r, z[0], z[1]), (0, r, z[4], z[5])] if self.flange_length > 0 else [],
            # the gap in its axial sections (flange, pole, coil, pole, flange): the pole gaps are surfaces
            "fluid_gap": [(r, r + g, z[i], z[i + 1]) for i in range(5) if z[i + 1] > z[i]],
            "pole_gap_1": [(r, r + g, z[1], z[2])],
            "pole_gap_2": [(r, r + g, z[3], z[4])],
            "housing": [(r_in, r_out, z_lo, z_hi)],
            "fluid_chamber": [(0, r_in, z_lo, z[0]), (self.rod_radius, r_in, z[5], z_hi)] if self.housing_extension > 0 else [],
            "rod": [(0, self.rod_radius, z[5], z_hi)] if self.housing_extension > 0 else [],
        }
        return rect

    def summary(self) -> dict:
        """Key dimensions and coil data, SI units in the key names."""
        return {
            "name": self.name, "piston_radius_m": self.radius, "gap_m": self.gap,
            "pole_lengths_m": list(self.pole_lengths), "coil_length_m": self.coil_length,
            "coil_depth_m": self.coil_depth, "core_radius_m": self.core_radius,
            "housing_outer_diameter_m": 2 * self.housing_outer_radius, "piston_length_m": self.piston_length,
            "turns": self.turns, "fill_factor": round(self.fill_factor, 4),
            "coil_resistance_ohm": self.coil_resistance, "materials": self.materials,
        }


def build_gmsh_model(geometry: PistonGeometry, mesh_scale: float = 1.0) -> dict[str, int]:
    """Add the r–z half plane of ``geometry`` to the current gmsh model (gmsh must be initialised).

    Creates one surface per region, named 2-D physical groups (:data:`MATERIAL_GROUPS`, which partition
    the domain, and :data:`POST_GROUPS`), 1-D groups ``axis`` (r = 0) and ``far`` (outer boundary), and a
    background mesh-size field: ``geometry.gap_elements`` elements across the gap, growing linearly (by
    :data:`GROWTH` per unit distance) away from it.

    Parameters
    ----------
    geometry : PistonGeometry
        The design.
    mesh_scale : float
        Multiplies every target element size (< 1 refines), for refinement studies [-].

    Returns
    -------
    dict
        Physical group name → gmsh physical tag.
    """
    import gmsh

    occ = gmsh.model.occ
    r_far, z_far = geometry.far_extent()
    rects = geometry.rectangles()
    solids = [name for name in MATERIAL_GROUPS if name != "air"]  # air is what the solids leave over
    pieces = [occ.addRectangle(r0, z0, 0, r1 - r0, z1 - z0)
              for name in solids for r0, r1, z0, z1 in rects[name]]
    outer = occ.addRectangle(0, -z_far, 0, r_far, 2 * z_far)
    occ.fragment([(2, outer)], [(2, tag) for tag in pieces])
    occ.synchronize()

    # Classify every surface of the fragmented model by a point inside it.
    def inside(group, point):
        return any(r0 < point[0] < r1 and z0 < point[1] < z1 for r0, r1, z0, z1 in rects[group])

    groups = {name: [] for name in (*MATERIAL_GROUPS, *POST_GROUPS)}
    for _, tag in gmsh.model.getEntities(2):
        point = occ.getCenterOfMass(2, tag)
        material = next((name for name in solids if inside(name, point)), "air")
        groups[material].append(tag)
        for name in POST_GROUPS:
            if inside(name, point):
                groups[name].append(tag)
    tags = {}
    for name, surfaces in groups.items():
        if surfaces:
            tags[name] = gmsh.model.addPhysicalGroup(2, surfaces, name=name)

    # The outer boundary of the half plane: curves on r = 0 form the axis, the others the far boundary.
    outline = gmsh.model.getBoundary(gmsh.model.getEntities(2), combined=True, oriented=False)
    axis, far = [], []
    for _, tag in outline:
        (axis if occ.getCenterOfMass(1, abs(tag))[0] < 1e-9 * r_far else far).append(abs(tag))
    tags["axis"] = gmsh.model.addPhysicalGroup(1, axis, name="axis")
    tags["far"] = gmsh.model.addPhysicalGroup(1, far, name="far")

    _add_size_field(geometry, mesh_scale)
    return tags


GROWTH = 0.25
"""Largest growth of the element size per unit distance away from the gap and the body [-]."""


def _add_size_field(geometry: PistonGeometry, mesh_scale: float):
    """Background size: gap_elements across the gap, a moderate size in the steel, coarse far away."""
    import gmsh

    field_ = gmsh.model.mesh.field
    h_gap = mesh_scale * geometry.gap / geometry.gap_elements
    r_far, _ = geometry.far_extent()
    h_body = mesh_scale * min(geometry.core_radius, geometry.housing_wall, min(geometry.pole_lengths)) / 4
    h_far = mesh_scale * r_far / 10
    z = geometry.z_levels()

    def box(size_in, r0, r1, z0, z1, size_out=h_far):
        # Sizes grow linearly away from the box with a gradient of GROWTH (element size per distance).
        tag = field_.add("Box")
        for key, value in (("VIn", size_in), ("VOut", size_out), ("XMin", r0), ("XMax", r1), ("YMin", z0),
                           ("YMax", z1), ("ZMin", -1), ("ZMax", 1),
                           ("Thickness", (size_out - size_in) / GROWTH)):
            field_.setNumber(tag, key, value)
        return tag

    r_in, r_out = geometry.housing_inner_radius, geometry.housing_outer_radius
    ext = geometry.housing_extension
    gap_box = box(h_gap, geometry.radius, r_in, z[0], z[5])
    body_box = box(h_body, 0, r_out, z[0] - ext, z[5] + ext)
    smallest = field_.add("Min")
    field_.setNumbers(smallest, "FieldsList", [gap_box, body_box])
    field_.setAsBackgroundMesh(smallest)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
