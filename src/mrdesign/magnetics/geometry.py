"""Parametric MR-damper piston geometry: parameters, validation and the gmsh model of its r–z half plane.

The piston is a steel bobbin: a core carries N ≥ 1 coil grooves between N + 1 poles (coils in series with
alternating winding sense, so neighbouring poles carry opposite radial flux); optional end flanges close it
axially. A groove may be covered by a steel flux bridge of given thickness between the coil and the gap
(0: open groove), and the pole-face edges may be chamfered. The piston moves inside a steel cylinder (the
housing) with an annular MR-fluid gap between pole faces and cylinder; a rod leaves it on the upper side,
both sides or neither, and the bore beyond it holds a chosen material (fluid by default).
Coordinates: r radial, z axial, origin on the axis at the middle of the piston; all lengths in metres.

Nothing here solves anything: `PistonGeometry.build_gmsh_model` only adds geometry, named physical
groups and a mesh-size field to the current gmsh model (see `mrdesign.magnetics.mesh` to mesh it). A piston
drawn in CAD instead is a `mrdesign.magnetics.cad.CadPiston`; both offer the interface of `Piston`.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..integrity import StrPath
from ..io import read_toml
from ..schema import OMIT, REQUIRED, Choice, Custom, Field, Number, Problems, check_table

if TYPE_CHECKING:
    from .cad import CadPiston

_T = TypeVar("_T", int, float)

BOUNDARY_GROUPS = ("axis", "far")
DEFAULT_MATERIALS = {
    "core": "AISI 1018",
    "housing": "AISI 1018",
    "rod": "AISI 1018",
    "flange": "stainless 316",
    "fluid": "MRF-132DG",
}
# Optional material keys: the bridge defaults to the core's steel, the bore beyond the piston to the fluid.
OPTIONAL_MATERIALS = ("bridge", "chamber")
ROD_SIDES = ("upper", "both", "none")

# Sections of a design file that the rest of the damper owns (read by mrdesign.damper.design).
DAMPER_SECTIONS = ("damper", "driver")

# Densest packing of round wires in a rectangle (hexagonal): pi / (2 sqrt 3).
MAX_FILL_FACTOR = np.pi / (2 * np.sqrt(3))
# Largest size of a piston part [m]: a unit typo (mm given as m) should fail, not mesh for minutes.
MAX_LENGTH = 2.0
# Smallest non-zero size of a piston part [m]: far above the CAD kernel's tolerance (1e-7 m).
MIN_LENGTH = 1e-5

DESIGNS = Path(__file__).parent.parent / "data" / "designs"
"""The shipped designs (package data; ``geometry/`` in the source tree points here)."""

GROWTH = 0.25
"""Largest growth of the element size per unit distance away from the gap and the body [-]."""

_LENGTH = Number("m", low=MIN_LENGTH, high=MAX_LENGTH, text=f"a length in [{MIN_LENGTH:g}, {MAX_LENGTH:g}] m")
_LENGTHS = Number(
    "m",
    low=MIN_LENGTH,
    high=MAX_LENGTH,
    shape="scalar-or-list",
    max_length=10,
    text=f"a length in [{MIN_LENGTH:g}, {MAX_LENGTH:g}] m, or a list of them (one per coil)",
)
TURNS = Number(
    integer=True, low=1, high=100_000, shape="scalar-or-list", max_length=10, text="a whole number in 1..100000"
)
"""The turns of a coil, or one number per coil [-]."""


_ZERO_OR_LENGTH = Number(
    "m", low=MIN_LENGTH, high=MAX_LENGTH, text=f"0 or a length in [{MIN_LENGTH:g}, {MAX_LENGTH:g}] m"
)


@dataclass(frozen=True)
class LengthOrZero(Field):
    """0 (the part left out) or a length in [`MIN_LENGTH`, `MAX_LENGTH`] m."""

    default: object = REQUIRED

    def check(self, value: Any, name: str, problems: Problems) -> Any:
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value == 0:
            return 0.0
        return _ZERO_OR_LENGTH.check(value, name, problems)


def _material(value: object) -> str:
    if not isinstance(value, str) or not value or len(value) > 4096:
        raise ValueError("must be a material name or file path")
    return value


FIELDS: dict[str, tuple[str, str, Number | LengthOrZero | Choice]] = {
    "radius": ("piston", "radius", _LENGTH),
    "pole_lengths": (
        "piston",
        "pole_lengths",
        Number(
            "m",
            low=MIN_LENGTH,
            high=MAX_LENGTH,
            shape="list",
            min_length=2,
            max_length=11,
            text=f"a list of 2 to 11 pole lengths in [{MIN_LENGTH:g}, {MAX_LENGTH:g}] m (N + 1 poles for N coils)",
        ),
    ),
    "coil_length": ("piston", "coil_length", _LENGTHS),
    "coil_depth": ("piston", "coil_depth", _LENGTHS),
    "flange_length": ("piston", "flange_length", LengthOrZero()),
    "rod_radius": ("piston", "rod_radius", _LENGTH),
    "rod_sides": ("piston", "rod", Choice(options=ROD_SIDES)),
    "bridge_thickness": ("piston", "bridge_thickness", LengthOrZero()),
    "chamfer": ("piston", "chamfer", LengthOrZero()),
    "gap": ("gap", "height", _LENGTH),
    "housing_wall": ("housing", "wall", _LENGTH),
    "housing_extension": ("housing", "extension", LengthOrZero()),
    "turns": ("coil", "turns", TURNS),
    "wire_diameter": ("coil", "wire_diameter", _LENGTH),
    "wire_resistivity": (
        "coil",
        "resistivity",
        Number("ohm m", low=1e-9, high=1e-5, text="a resistivity in [1e-9, 1e-5] ohm m (copper: 1.72e-8)"),
    ),
    "gap_elements": ("mesh", "gap_elements", Number(integer=True, low=1, high=50, text="a whole number in 1..50")),
    "far_factor": (
        "mesh",
        "far_factor",
        Number(low=2, high=50, text="a number in [2, 50] (outer boundary well away from the housing)"),
    ),
}
"""Each parameter of `PistonGeometry`: attribute -> (section, key, `mrdesign.schema` field) of its
design file; the one table both the file reader and `PistonGeometry.validate` check against."""
CONDUCTIVITY = Number("S/m", low=0, high=1e9, text="a conductivity in [0, 1e9] S/m (AISI 1018: 6.29e6)")
"""The electrical conductivity of a region, for transient magnetics (``[conductivity]`` of a design file)."""
MATERIAL = Custom(function=_material)
"""A material name of the library or a B-H file path."""
_MATERIALS = {
    **dict.fromkeys(DEFAULT_MATERIALS, MATERIAL),
    **dict.fromkeys(OPTIONAL_MATERIALS, dataclasses.replace(MATERIAL, default=OMIT)),
}
_GIVEN = Custom(function=lambda value: value, default=OMIT)
"""Any value: the file reader checks which keys there are, the constructor their values."""


@dataclass(frozen=True)
class CoilRegion:
    """One coil of a piston: its mesh region, turns and winding sense (+1: current along +e_φ)."""

    group: str
    turns: int
    direction: int


Point = tuple[float, float]
"""A point (r, z) of the r–z half plane [m]."""
Span = tuple[float, float]
"""An axial extent (z_start, z_end) [m]."""


class Piston(Protocol):
    """What the magnetic stage and the damper need of a piston, however it was drawn.

    Implemented by `PistonGeometry` (parametric) and `mrdesign.magnetics.cad.CadPiston` (a gmsh
    model). Lengths in metres; pole spans and the gap from the drawing, in z order.
    """

    @property
    def name(self) -> str: ...
    @property
    def source(self) -> str: ...
    @property
    def materials(self) -> dict[str, str]: ...
    @property
    def gap_elements(self) -> int: ...
    @property
    def radius(self) -> float: ...
    @property
    def gap(self) -> float: ...
    @property
    def mid_gap_radius(self) -> float: ...
    @property
    def coil_resistance(self) -> float: ...

    def region_materials(self) -> dict[str, str]: ...
    def coils(self) -> list[CoilRegion]: ...
    def pole_groups(self) -> list[str]: ...
    def pole_spans(self) -> list[Span]: ...
    def gap_extent(self) -> Span: ...
    def build_gmsh_model(self, mesh_scale: float = 1.0) -> dict[str, int]: ...
    def fingerprint(self) -> dict[str, Any]: ...
    def summary(self) -> dict[str, Any]: ...


NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,79}")
"""Design names: a safe slug, since cache and output file names are made from them."""


def check_design_name(name: object, source: str = "") -> str:
    """Validate a design name (letters, digits, ``.``, ``_``, ``-``; 1–80 characters, no leading dot)."""
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name) or ".." in name:
        raise InputError(
            f"must be 1-80 letters, digits, '.', '_' or '-' (starting with a letter or digit, no '..'), got {name!r}",
            source=source or None,
            field="name",
        )
    return name


def check_conductivities(values: object, keys: list[str], problems: Problems) -> dict[str, Any]:
    """Check a ``[conductivity]`` table: each key one of ``keys``, each value a conductivity in [0, 1e9] S/m
    (`CONDUCTIVITY`); the problems go to ``problems``. Returns the valid entries."""
    optional = dataclasses.replace(CONDUCTIVITY, default=OMIT)
    return check_table(values, dict.fromkeys(keys, optional), problems, section="conductivity")


def default_design_name(stem: str) -> str:
    """A safe design name from a file name (other characters become ``-``)."""
    slug = re.sub(r"[^A-Za-z0-9._-]+", "-", stem).strip("-.").replace("..", ".")
    return slug[:80] or "design"


def _rect(r0: float, r1: float, z0: float, z1: float) -> list[Point]:
    return [(r0, z0), (r1, z0), (r1, z1), (r0, z1)]


@dataclass(frozen=True)
class PistonGeometry:
    """Dimensions, coils and materials of a parametric MR piston in its cylinder.

    Parameters
    ----------
    radius : float
        Radius of the pole faces, the inner wall of the gap [m].
    gap : float
        Radial height of the annular MR-fluid gap [m].
    pole_lengths : tuple of float
        Axial lengths of the N + 1 poles, from the lowest (z < 0) up [m]; N = len − 1 coils.
    coil_length, coil_depth : float or tuple of float
        Axial length and radial depth (from the pole radius inwards, bridge included) of each coil
        groove, one value for all or one per coil [m].
    flange_length : float
        Axial length of each end flange [m]; 0 for none. Magnetic or not by ``materials["flange"]``.
    rod_radius : float
        Radius of the piston rod [m].
    rod_sides : str
        Where the rod leaves the piston: ``upper``, ``both`` (through-rod) or ``none``.
    bridge_thickness : float
        Radial thickness of the steel cover of every coil groove at the gap [m]; 0 for open grooves.
    chamfer : float
        Leg of the 45° chamfer cut from each pole-face edge that borders an open groove or a piston end
        [m]; 0 for sharp edges. The pole's gap figures cover its flat face.
    housing_wall : float
        Radial thickness of the cylinder wall [m].
    housing_extension : float
        Length of the cylinder beyond each end of the piston [m].
    turns : int or tuple of int
        Turns of each coil, one value for all or one per coil [-].
    wire_diameter : float
        Bare diameter of the coil wire [m].
    wire_resistivity : float
        Electrical resistivity of the wire [Ω m].
    materials : dict
        Material name or file for ``core``, ``housing``, ``rod``, ``flange``, ``fluid`` and optionally
        ``bridge`` (default: the core's) and ``chamber`` (the bore beyond the piston; default: the fluid).
    conductivity : dict
        Electrical conductivity [S/m] by material key, for transient magnetics: required for a steel given
        by a file, an override for a shipped one (e.g. an effective value for a laminated part).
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
    pole_lengths: tuple[float, ...] = (0.006, 0.006)
    coil_length: float | tuple[float, ...] = 0.010
    coil_depth: float | tuple[float, ...] = 0.004
    flange_length: float = 0.002
    rod_radius: float = 0.005
    rod_sides: str = "upper"
    bridge_thickness: float = 0.0
    chamfer: float = 0.0
    housing_wall: float = 0.0037
    housing_extension: float = 0.025
    turns: int | tuple[int, ...] = 300
    wire_diameter: float = 0.000321
    wire_resistivity: float = 1.72e-8
    materials: dict[str, str] = field(default_factory=lambda: dict(DEFAULT_MATERIALS))
    conductivity: dict[str, float] = field(default_factory=dict)
    gap_elements: int = 5
    far_factor: float = 5.0
    name: str = "piston"
    source: str = ""

    def __post_init__(self) -> None:
        for name in ("pole_lengths", "coil_length", "coil_depth", "turns"):
            value = getattr(self, name)
            if isinstance(value, (list, tuple)):
                object.__setattr__(self, name, tuple(value))
        object.__setattr__(self, "materials", dict(self.materials))
        object.__setattr__(self, "conductivity", dict(self.conductivity))
        self.validate()
        # a whole number given as 300.0 passes the check; the coils count turns as int
        turns = self.turns
        object.__setattr__(self, "turns", tuple(int(t) for t in turns) if isinstance(turns, tuple) else int(turns))

    # --- reading -------------------------------------------------------------------------------------
    @classmethod
    def from_toml(cls, path: StrPath) -> "PistonGeometry":
        """Read a geometry file (see ``geometry/rd1005-like.toml`` for the format); unknown keys are errors."""
        path = Path(path)
        return cls.from_dict(read_toml(path), source=str(path), default_name=path.stem)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "", default_name: str = "piston") -> "PistonGeometry":
        """Build from the contents of a geometry file (sections as nested dictionaries); every problem of the
        file (unknown sections and keys, bad values, parts that do not fit together) in one `InputError`."""
        problems = Problems(source or None)
        sections: dict[str, Any] = {}
        for section, key, _ in FIELDS.values():
            sections.setdefault(section, {})[key] = _GIVEN
        sections.update(materials=_GIVEN, conductivity=_GIVEN)
        for section, value in data.items():
            if section == "name" or section in DAMPER_SECTIONS:
                continue
            if section not in sections or not isinstance(value, dict):
                kind = "section [" + section + "]" if isinstance(value, dict) else "key"
                problems.add(
                    section,
                    f"unknown {kind}; allowed: name and the sections {sorted(sections) + list(DAMPER_SECTIONS)}",
                )
            elif isinstance(sections[section], dict):  # the keys here, the values by the constructor
                check_table(value, {k: _GIVEN for k in sections[section]}, problems, section=section)
        given = {s: v for s, v in data.items() if isinstance(v, dict)}
        kwargs = {
            attr: given[section][key] for attr, (section, key, _) in FIELDS.items() if key in given.get(section, {})
        }
        try:
            geometry = cls(
                **kwargs,
                materials={**DEFAULT_MATERIALS, **given.get("materials", {})},
                conductivity=given.get("conductivity", {}),
                name=data.get("name", default_design_name(default_name)),
                source=source,
            )
        except InputError as exc:
            problems.extend(exc)
        problems.raise_if_any()
        return geometry

    def replace(self, **changes: Any) -> "PistonGeometry":
        """A copy with some parameters changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # --- validation ----------------------------------------------------------------------------------
    def _per_coil(self, name: str, value: _T | tuple[_T, ...]) -> tuple[_T, ...]:
        """A per-coil parameter as a tuple of N values (a single value applies to every coil)."""
        n = self.n_coils
        values = value if isinstance(value, tuple) else (value,) * n
        if len(values) != n:
            raise InputError(
                f"must be one value or a list of {n} (one per coil), got {len(values)}",
                source=self.source or self.name,
                field=name,
            )
        return values

    def validate(self) -> None:
        """Check every parameter against `FIELDS`, then the parts against each other; raise one
        `InputError` naming each bad field and its allowed range (a relation between parts is checked
        only when its parts are themselves valid, so each problem is reported once, where it is)."""
        problems = Problems(self.source or self.name)
        bad: set[str] = set()
        for attr, (section, key, spec) in FIELDS.items():
            before = len(problems.items)
            spec.check(getattr(self, attr), f"{section}.{key}", problems)
            if len(problems.items) > before:
                bad.add(attr)
        Custom(function=check_design_name).check(self.name, "name", problems)
        check_table(self.materials, _MATERIALS, problems, section="materials")
        check_conductivities(self.conductivity, list(_MATERIALS), problems)
        if "pole_lengths" not in bad:
            n = len(self.pole_lengths) - 1
            for attr in ("coil_length", "coil_depth", "turns"):
                value = getattr(self, attr)
                if attr not in bad and isinstance(value, tuple) and len(value) != n:
                    section, key, _ = FIELDS[attr]
                    problems.add(
                        f"{section}.{key}", f"must be one value or a list of {n} (one per coil), got {len(value)}"
                    )
                    bad.add(attr)
        else:
            bad.update(("coil_length", "coil_depth", "turns"))
        if not bad:
            self._check_fit(problems)
        problems.raise_if_any()

    def _check_fit(self, problems: Problems) -> None:
        """The relations between valid parameters: the parts fit inside each other and the coil in its groove."""
        if self.gap >= self.radius - MIN_LENGTH:
            problems.add("gap.height", f"must be smaller than piston.radius {self.radius} m, got {self.gap} m")
        if self.rod_radius >= self.radius - MIN_LENGTH:
            problems.add(
                "piston.rod_radius",
                f"rod overlaps the gap: must be < piston.radius {self.radius} m, got {self.rod_radius} m",
            )
        depths_ok = True
        for depth in self.coil_depths:
            if depth >= self.radius - MIN_LENGTH:
                depths_ok = False
                problems.add(
                    "piston.coil_depth",
                    f"coil groove overlaps the axis: depth {depth} m must be < piston.radius {self.radius} m",
                )
            if self.bridge_thickness >= depth - MIN_LENGTH:
                depths_ok = False
                problems.add(
                    "piston.bridge_thickness",
                    f"must be smaller than the groove depth {depth} m, got {self.bridge_thickness} m",
                )
        if not depths_ok:
            return
        if self.chamfer > 0:
            # a flat face of at least a fifth of the pole, and a chamfer within the groove's depth
            limit = min(0.4 * min(self.pole_lengths), 0.9 * (min(self.coil_depths) - self.bridge_thickness))
            if self.chamfer > limit:
                problems.add(
                    "piston.chamfer",
                    f"must be at most 0.4 x the shortest pole and 0.9 x the groove depth "
                    f"below the bridge ({limit:g} m), got {self.chamfer} m",
                )
        wire_area = np.pi / 4 * self.wire_diameter**2
        for turns, area in zip(self.coil_turns, self.coil_areas):
            fill = turns * wire_area / area
            if fill > MAX_FILL_FACTOR:
                problems.add(
                    "coil.turns",
                    f"{turns} turns of {self.wire_diameter * 1e3:g} mm wire need a fill "
                    f"factor {fill:.2f} > {MAX_FILL_FACTOR:.3f} (hexagonal packing) in the "
                    f"{area * 1e6:g} mm^2 groove",
                )

    # --- derived quantities --------------------------------------------------------------------------
    @property
    def n_coils(self) -> int:
        """Number of coils N [-]."""
        return len(self.pole_lengths) - 1

    @property
    def coil_lengths(self) -> tuple[float, ...]:
        """Axial length of each coil groove [m]."""
        return self._per_coil("piston.coil_length", self.coil_length)

    @property
    def coil_depths(self) -> tuple[float, ...]:
        """Radial depth of each coil groove, bridge included [m]."""
        return self._per_coil("piston.coil_depth", self.coil_depth)

    @property
    def coil_turns(self) -> tuple[int, ...]:
        """Turns of each coil [-]."""
        return self._per_coil("coil.turns", self.turns)

    @property
    def core_radius(self) -> float:
        """Radius of the core under the (first) coil, the core neck [m]."""
        return self.radius - self.coil_depths[0]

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
        z0, z1 = self.gap_extent()
        return z1 - z0

    @property
    def coil_areas(self) -> tuple[float, ...]:
        """Cross-section of the winding of each coil in the r–z plane [m²] (groove minus bridge)."""
        return tuple(
            length * (depth - self.bridge_thickness) for length, depth in zip(self.coil_lengths, self.coil_depths)
        )

    @property
    def coil_area(self) -> float:
        """Cross-section of the first coil's winding [m²]."""
        return self.coil_areas[0]

    @property
    def fill_factor(self) -> float:
        """Copper area over winding area of the fullest coil [-]."""
        wire = np.pi / 4 * self.wire_diameter**2
        return max(n * wire / a for n, a in zip(self.coil_turns, self.coil_areas))

    @property
    def wire_length(self) -> float:
        """Length of the coil wire, all coils in series [m]: turns times the mean turn of each winding."""
        return sum(
            n * 2 * np.pi * (self.radius - (depth + self.bridge_thickness) / 2)
            for n, depth in zip(self.coil_turns, self.coil_depths)
        )

    @property
    def coil_resistance(self) -> float:
        """DC resistance of the coils in series at the wire's resistivity [Ω]."""
        return self.wire_resistivity * self.wire_length / (np.pi / 4 * self.wire_diameter**2)

    @property
    def mid_gap_radius(self) -> float:
        """Radius of the middle of the gap [m]."""
        return self.radius + self.gap / 2

    def sections(self) -> list[tuple[str, int, float, float]]:
        """The axial sections of the piston, bottom up: (kind, index, z_start, z_end) [m].

        ``kind`` is ``flange``, ``pole`` or ``coil``; zero-length flanges are left out.
        """
        parts = [("flange", 0, self.flange_length)] if self.flange_length > 0 else []
        for k, pole in enumerate(self.pole_lengths):
            parts.append(("pole", k, pole))
            if k < self.n_coils:
                parts.append(("coil", k, self.coil_lengths[k]))
        if self.flange_length > 0:
            parts.append(("flange", 1, self.flange_length))
        edges = np.concatenate([[0.0], np.cumsum([p[2] for p in parts])])
        edges -= edges[-1] / 2  # centred on z = 0; each edge computed once, so neighbours share it exactly
        return [(kind, k, float(edges[i]), float(edges[i + 1])) for i, (kind, k, _) in enumerate(parts)]

    def gap_extent(self) -> tuple[float, float]:
        """(z_start, z_end) of the gap, the piston's ends [m]."""
        sections = self.sections()
        return sections[0][2], sections[-1][3]

    def z_levels(self) -> NDArray[np.float64]:
        """Axial section boundaries, bottom up [m]."""
        sections = self.sections()
        return np.array([s[2] for s in sections] + [sections[-1][3]])

    def _chamfered(self) -> list[tuple[bool, bool]]:
        """Whether each pole's lower and upper face edge is chamfered (open groove or piston end there)."""
        if self.chamfer <= 0:
            return [(False, False)] * len(self.pole_lengths)
        open_groove = self.bridge_thickness <= 0
        last = len(self.pole_lengths) - 1
        return [(k == 0 or open_groove, k == last or open_groove) for k in range(last + 1)]

    def pole_spans(self) -> list[tuple[float, float]]:
        """Axial extent (z_start, z_end) of each pole's flat face, bottom up [m]."""
        poles = [(z0, z1) for kind, _, z0, z1 in self.sections() if kind == "pole"]
        return [
            (z0 + self.chamfer * lo, z1 - self.chamfer * hi) for (z0, z1), (lo, hi) in zip(poles, self._chamfered())
        ]

    def far_extent(self) -> tuple[float, float]:
        """Outer boundary of the model: (r_max, half height z_max) [m]."""
        size = max(self.housing_outer_radius, self.piston_length / 2 + self.housing_extension)
        return self.far_factor * size, self.far_factor * size

    def coils(self) -> list[CoilRegion]:
        """The coils in series, bottom up, with alternating winding sense (the lowest one +1)."""
        return [CoilRegion(f"coil_{k + 1}", n, 1 if k % 2 == 0 else -1) for k, n in enumerate(self.coil_turns)]

    def pole_groups(self) -> list[str]:
        """Mesh groups of the gap over each pole face, bottom up."""
        return [f"pole_gap_{k + 1}" for k in range(len(self.pole_lengths))]

    def polygons(self) -> dict[str, list[list[Point]]]:
        """The regions of the r–z half plane as disjoint polygons, lists of (r, z) vertices [m], by mesh group.

        Material regions partition the device; the pole gaps (``pole_gap_k``) repeat parts of the fluid
        gap for post-processing. The air is what the polygons leave of the outer rectangle.
        """
        R, c, t = self.radius, self.chamfer, self.bridge_thickness
        r_in, r_out = self.housing_inner_radius, self.housing_outer_radius
        z_bot, z_top = self.gap_extent()
        z_lo, z_hi = z_bot - self.housing_extension, z_top + self.housing_extension
        regions: dict[str, list[list[Point]]] = {
            name: []
            for name in ("core", "bridge", "flange", "fluid_gap", "fluid_pocket", "housing", "rod", "fluid_chamber")
        }
        regions.update({coil.group: [] for coil in self.coils()})
        gap_levels = {z_bot, z_top}
        chamfers = iter(self._chamfered())
        for kind, k, z0, z1 in self.sections():
            gap_levels.update((z0, z1))
            if kind == "flange":
                regions["flange"].append(_rect(0, R, z0, z1))
            elif kind == "coil":
                rc = R - self.coil_depths[k]
                regions["core"].append(_rect(0, rc, z0, z1))
                regions[f"coil_{k + 1}"].append(_rect(rc, R - t, z0, z1))
                if t > 0:
                    regions["bridge"].append(_rect(R - t, R, z0, z1))
            else:
                lo, hi = next(chamfers)
                outline: list[Point] = [(0, z0), (R - c, z0) if lo else (R, z0)]
                outline += [(R, z0 + c)] if lo else []
                outline += [(R, z1 - c), (R - c, z1)] if hi else [(R, z1)]
                outline += [(0, z1)]
                regions["core"].append(outline)
                for zc, s, cut in ((z0, 1, lo), (z1, -1, hi)):
                    if cut:
                        regions["fluid_pocket"].append([(R - c, zc), (R, zc), (R, zc + s * c)])
                        gap_levels.add(zc + s * c)
        levels = sorted(gap_levels)
        regions["fluid_gap"] = [_rect(R, r_in, a, b) for a, b in zip(levels[:-1], levels[1:])]
        for group, (za, zb) in zip(self.pole_groups(), self.pole_spans()):
            regions[group] = [_rect(R, r_in, za, zb)]
        if self.housing_extension > 0:
            regions["housing"].append(_rect(r_in, r_out, z_lo, z_hi))
            rr = self.rod_radius
            for lower, (z0, z1) in ((True, (z_lo, z_bot)), (False, (z_top, z_hi))):
                rod = self.rod_sides == "both" or (self.rod_sides == "upper" and not lower)
                if rod:
                    regions["rod"].append(_rect(0, rr, z0, z1))
                regions["fluid_chamber"].append(_rect(rr if rod else 0, r_in, z0, z1))
        else:
            regions["housing"].append(_rect(r_in, r_out, z_bot, z_top))
        return {name: polys for name, polys in regions.items() if polys}

    def region_materials(self) -> dict[str, str]:
        """Material name or file of every material region of `polygons` (and ``air``)."""
        m = self.materials
        specs = {
            "core": m["core"],
            "bridge": m.get("bridge", m["core"]),
            "flange": m["flange"],
            "fluid_gap": m["fluid"],
            "fluid_pocket": m["fluid"],
            "housing": m["housing"],
            "rod": m["rod"],
            "fluid_chamber": m.get("chamber", m["fluid"]),
            "air": "air",
        }
        specs.update({coil.group: "copper" for coil in self.coils()})
        present = set(self.polygons()) | {"air"}
        return {name: spec for name, spec in specs.items() if name in present}

    def material_field(self, region: str) -> str:
        """The design-file key that sets the material of a mesh region (for messages)."""
        return "materials." + {"fluid_gap": "fluid", "fluid_pocket": "fluid", "fluid_chamber": "chamber"}.get(
            region, region
        )

    def probe_points(self) -> dict[str, Point]:
        """Points (r, z) [m] of the first coil's mid-plane at the core neck and the housing wall, where
        the analysis reads the axial fluxes."""
        kind_k = [(z0, z1) for kind, k, z0, z1 in self.sections() if kind == "coil"][0]
        zc = 0.5 * sum(kind_k)
        return {
            "core": (self.core_radius, zc),
            "housing_in": (self.housing_inner_radius, zc),
            "housing_out": (self.housing_outer_radius, zc),
        }

    def fingerprint(self) -> dict[str, Any]:
        """Everything of the drawing that determines the (magnetostatic) field, for cache keys."""
        return {
            k: v
            for k, v in dataclasses.asdict(self).items()
            if k not in ("name", "source", "materials", "conductivity")
        }

    def summary(self) -> dict[str, Any]:
        """Key dimensions and coil data, SI units in the key names."""
        return {
            "name": self.name,
            "kind": "parametric",
            "piston_radius_m": self.radius,
            "gap_m": self.gap,
            "pole_lengths_m": list(self.pole_lengths),
            "coils": self.n_coils,
            "coil_lengths_m": list(self.coil_lengths),
            "coil_depths_m": list(self.coil_depths),
            "bridge_thickness_m": self.bridge_thickness,
            "chamfer_m": self.chamfer,
            "rod": self.rod_sides,
            "core_radius_m": self.core_radius,
            "housing_outer_diameter_m": 2 * self.housing_outer_radius,
            "piston_length_m": self.piston_length,
            "turns": list(self.coil_turns),
            "fill_factor": round(self.fill_factor, 4),
            "coil_resistance_ohm": self.coil_resistance,
            "materials": self.materials,
        }

    # --- gmsh ----------------------------------------------------------------------------------------
    def build_gmsh_model(self, mesh_scale: float = 1.0) -> dict[str, int]:
        """Add the r–z half plane to the current gmsh model (gmsh must be initialised).

        Creates one surface per polygon, named 2-D physical groups (the material regions, which partition
        the domain, and the pole gaps), 1-D groups ``axis`` (r = 0) and ``far`` (outer boundary), and a
        background mesh-size field (`add_size_field`).

        Parameters
        ----------
        mesh_scale : float
            Multiplies every target element size (< 1 refines), for refinement studies [-].

        Returns
        -------
        dict
            Physical group name → gmsh physical tag.
        """
        import gmsh

        occ = gmsh.model.occ
        r_far, z_far = self.far_extent()
        polygons = self.polygons()
        materials = [name for name in polygons if not name.startswith("pole_gap")]
        owners: list[str] = []
        pieces: list[int] = []
        for name in materials:
            for poly in polygons[name]:
                points = [occ.addPoint(r, z, 0) for r, z in poly]
                lines = [occ.addLine(a, b) for a, b in zip(points, points[1:] + points[:1])]
                pieces.append(occ.addPlaneSurface([occ.addCurveLoop(lines)]))
                owners.append(name)
        outer = occ.addRectangle(0, -z_far, 0, r_far, 2 * z_far)
        _, children = occ.fragment([(2, outer)], [(2, tag) for tag in pieces])
        occ.synchronize()
        groups: dict[str, list[int]] = {name: [] for name in (*materials, "air", *self.pole_groups())}
        owned: set[int] = set()
        for name, kids in zip(owners, children[1:]):
            groups[name] += [tag for _, tag in kids]
            owned.update(tag for _, tag in kids)
        groups["air"] = [tag for _, tag in children[0] if tag not in owned]
        # The pole gaps are pieces of the fluid gap: find them by a point inside.
        for group, (za, zb) in zip(self.pole_groups(), self.pole_spans()):
            groups[group] = [tag for tag in groups["fluid_gap"] if za < occ.getCenterOfMass(2, tag)[1] < zb]
        tags = {
            name: gmsh.model.addPhysicalGroup(2, surfaces, name=name) for name, surfaces in groups.items() if surfaces
        }
        tags.update(add_boundary_groups(1e-9 * r_far))
        h_gap = self.gap / self.gap_elements
        h_body = min(self.core_radius, self.housing_wall, min(self.pole_lengths)) / 4
        z0, z1 = self.gap_extent()
        ext = self.housing_extension
        add_size_field(
            mesh_scale,
            [
                (h_gap, (self.radius, self.housing_inner_radius, z0, z1)),
                (h_body, (0, self.housing_outer_radius, z0 - ext, z1 + ext)),
            ],
            r_far / 10,
        )
        return tags


def shipped_designs() -> list[str]:
    """Names of the shipped design files (usable wherever a design path is asked for)."""
    return sorted(p.stem for p in DESIGNS.glob("*.toml"))


def design_path(spec: StrPath) -> Path:
    """The design file ``spec`` names: an existing path, else a shipped design by name (``washer``,
    ``rd1005-like``; also ``geometry/washer.toml`` outside a checkout)."""
    path = Path(spec)
    if path.exists():
        if path.is_dir():
            raise InputError("is a folder, not a design file", source=str(spec))
        return path
    shipped = DESIGNS / (path.stem + ".toml")
    if path.suffix in ("", ".toml") and shipped.exists():
        return shipped
    raise InputError(f"file not found (shipped designs, usable by name: {shipped_designs()})", source=str(spec))


def load_piston(spec: StrPath, model_folder: StrPath | None = None) -> PistonGeometry | CadPiston:
    """Read a piston from a design file or shipped name: parametric, or a CAD model if it has a
    ``[model]`` section (`mrdesign.magnetics.cad.CadPiston`; its model file must lie in
    ``model_folder``, default the design file's folder)."""
    path = design_path(spec)
    data = read_toml(path)
    if "model" in data:
        from .cad import CadPiston

        return CadPiston.from_dict(data, source=str(path), default_name=path.stem, model_folder=model_folder)
    return PistonGeometry.from_dict(data, source=str(path), default_name=path.stem)


def add_boundary_groups(axis_tolerance: float) -> dict[str, int]:
    """Name the curves of the model's outline: on r = 0 (within the tolerance [m]) ``axis``, the others
    ``far``. Returns their physical tags."""
    import gmsh

    outline = gmsh.model.getBoundary(gmsh.model.getEntities(2), combined=True, oriented=False)
    axis: list[int] = []
    far: list[int] = []
    for _, tag in outline:
        # by the curve's end points (exact; OCC's bounding boxes are padded by its tolerance)
        ends = gmsh.model.getBoundary([(1, abs(tag))], combined=False, oriented=False)
        on_axis = all(abs(gmsh.model.getValue(0, abs(p), [])[0]) < axis_tolerance for _, p in ends)
        (axis if on_axis else far).append(abs(tag))
    # tags unique over all dimensions (GetDP's regions are tags alone), also after a model file's own groups
    top = max((tag for _, tag in gmsh.model.getPhysicalGroups()), default=0)
    return {
        "axis": gmsh.model.addPhysicalGroup(1, axis, tag=top + 1, name="axis"),
        "far": gmsh.model.addPhysicalGroup(1, far, tag=top + 2, name="far"),
    }


def add_size_field(
    mesh_scale: float, sizes: list[tuple[float, tuple[float, float, float, float]]], h_far: float
) -> None:
    """Background mesh size: in each box of ``sizes``, a list of (size [m], (r0, r1, z0, z1) [m]), its size,
    growing linearly by `GROWTH` per unit distance away from it, up to ``h_far`` [m]; the smallest
    wins; every size is multiplied by ``mesh_scale``."""
    import gmsh

    field_ = gmsh.model.mesh.field

    def box(size_in: float, r0: float, r1: float, z0: float, z1: float) -> int:
        tag = field_.add("Box")
        size_in, size_out = mesh_scale * size_in, mesh_scale * h_far
        for key, value in (
            ("VIn", size_in),
            ("VOut", size_out),
            ("XMin", r0),
            ("XMax", r1),
            ("YMin", z0),
            ("YMax", z1),
            ("ZMin", -1),
            ("ZMax", 1),
            ("Thickness", max(size_out - size_in, 0.0) / GROWTH),
        ):
            field_.setNumber(tag, key, value)
        tag_: int = tag
        return tag_

    boxes = [box(size, *b) for size, b in sizes]
    smallest = field_.add("Min")
    field_.setNumbers(smallest, "FieldsList", boxes)
    field_.setAsBackgroundMesh(smallest)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
