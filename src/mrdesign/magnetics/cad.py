"""A piston drawn in CAD: a gmsh model of the r–z half plane with named surfaces, and what they are made of.

A design file names the model and maps its surfaces to materials::

    name = "my-piston"
    [model]
    file = "piston.geo"            # in this file's folder: gmsh .geo (metres), or .step/.stp/.iges/.igs/.brep
    [model.points]                 # optional, for STEP/IGES/BREP without labels: the faces containing these
    core = [[0.008, -0.008], [0.008, 0.008]]   # (r, z) points [m] are the region `core`
    [regions]                      # every named physical surface (or STEP label) -> a material
    core = "AISI 1018"
    housing = "my-steel.csv"
    gap_lower = "MRF-132DG"
    ...
    [coils.winding]                # one table per coil surface (default material: copper)
    turns = 300
    direction = 1                  # winding sense: +1 current along +e_phi, -1 the other way
    [coil]
    wire_diameter = 0.000321       # m, bare wire, for the coil resistance
    resistivity = 1.72e-8          # ohm m
    [gap]
    regions = ["gap_lower", "gap_upper"]   # the pole gaps, in order along z
    [piston]
    rod_radius = 0.005             # m, for the damper's rod area (default: the outer radius of a `rod` region)

Curves named ``axis`` (r = 0) and ``far`` (A = 0) close the problem; without them the curves on r = 0
are the axis and the rest of the outline is far. The gap regions must be annuli r ∈ [r_i, r_o] of one
inner and outer radius (the damper's flow gap). mrdesign meshes the model with its own size rules
(`mrdesign.magnetics.geometry.add_size_field`): ``gap_elements`` elements across the gap height in the gap
regions, growing away from them.

The model file comes from someone else, so it is data, never code (`mrdesign.magnetics.cad_import`): it
must lie in the design's folder (symlinks resolved; a caller that means another folder passes it explicitly);
a ``.geo`` must pass `mrdesign.magnetics.geo_scan.scan_geo` (geometry statements only); every model is
read by gmsh in an isolated child process (empty folder, CPU, memory and file-size limits, a timeout), healed
and fragmented if it is STEP/IGES/BREP (the length unit from the file), checked to be one connected domain tiled
by its named surfaces, and handed back flattened (``.xao``) with a survey of the regions. The mesher reads the
flattened model, never the original. Sizes are checked as for parametric pistons: a gap below 10 µm or a piston
above 2 m is refused as a unit error; a coil is copper and may not be a ``[regions]`` entry or a pole gap.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..integrity import StrPath, file_sha256
from ..schema import OMIT, AnyTable, Custom, Number, Problems, Table, check_table
from .cad_import import ReadModel, Surface, load_flat_model, read_model
from .geometry import (
    FIELDS,
    MATERIAL,
    MAX_LENGTH,
    MIN_LENGTH,
    TURNS,
    CoilRegion,
    Span,
    add_boundary_groups,
    add_size_field,
    check_conductivities,
    check_design_name,
    default_design_name,
)

SUFFIXES = (".geo", ".step", ".stp", ".iges", ".igs", ".brep")


def _model_file(value: object) -> str:
    if not isinstance(value, str) or not value:
        raise ValueError(f"must name the gmsh model file ({', '.join(SUFFIXES)})")
    return value


def _surfaces(value: object) -> list[str]:
    if not isinstance(value, list) or not value or not all(isinstance(g, str) for g in value):
        raise ValueError("must list the pole-gap surfaces in order along z")
    return value


def _extent(value: object) -> Span:
    if not (isinstance(value, list) and len(value) == 2 and all(_number(x) for x in value) and value[0] < value[1]):
        raise ValueError("must be [z_start, z_end] in metres with z_start < z_end")
    return (float(value[0]), float(value[1]))


def _direction(value: object) -> int:
    if isinstance(value, bool) or value not in (1, -1):
        raise ValueError("must be 1 or -1")
    return 1 if value == 1 else -1


COIL = {
    "turns": dataclasses.replace(TURNS, shape="scalar"),
    "direction": Custom(function=_direction, default=1),
}
"""One ``[coils.<surface>]`` table: turns and winding sense (+1: current along +e_phi)."""
SCHEMA = {
    "name": Custom(function=check_design_name, default=OMIT),
    "model": Table(fields={"file": Custom(function=_model_file), "points": AnyTable(default={})}),
    "regions": AnyTable(),
    "conductivity": AnyTable(default={}),
    "coils": AnyTable(default={}),
    "coil": Table(
        fields={
            "wire_diameter": Number("m", low=1e-6, high=0.01, default=OMIT),
            "resistivity": dataclasses.replace(FIELDS["wire_resistivity"][2], default=OMIT),
        },
        default={},
    ),
    "gap": Table(fields={"regions": Custom(function=_surfaces), "extent": Custom(function=_extent, default=OMIT)}),
    "piston": Table(fields={"rod_radius": Number("m", low=0, high=MAX_LENGTH, default=OMIT)}, default={}),
    "mesh": Table(fields={"gap_elements": dataclasses.replace(FIELDS["gap_elements"][2], default=OMIT)}, default={}),
    "damper": AnyTable(default=OMIT),
    "driver": AnyTable(default=OMIT),
}
"""A CAD design file (module docstring); the keys of ``[regions]``, ``[coils]`` and ``[conductivity]`` are the
model's surface names, checked against each other here and against the model by the survey."""


@dataclass(frozen=True)
class CadPiston:
    """A piston from a gmsh model file with named regions (module docstring for the design file).

    Parameters
    ----------
    model_file : str
        Path of the .geo/.step/.stp/.brep file.
    regions : dict
        Surface name → material name or file (relative paths against the design file's folder).
    coil_specs : dict
        Coil surface name → (turns, direction).
    gap_regions : tuple of str
        The pole-gap surfaces in order along z.
    wire_diameter, wire_resistivity : float
        Bare wire diameter [m] and resistivity [Ω m], for the coil resistance.
    rod_radius_m : float or None
        Rod radius [m] for the damper; None takes the outer radius of a ``rod`` region (0 if none).
    gap_extent_m : tuple or None
        (z_start, z_end) of the flow gap [m]; None spans the gap regions.
    gap_elements : int
        Elements across the gap height [-].
    name, source : str
        Design name, and the design file it came from.
    model_points : dict
        Region name → (r, z) points [m] naming the faces of a STEP/IGES/BREP model that contain them.
    """

    model_file: str
    regions: dict[str, str]
    coil_specs: dict[str, tuple[int, int]]
    gap_regions: tuple[str, ...]
    wire_diameter: float = 0.000321
    wire_resistivity: float = 1.72e-8
    rod_radius_m: float | None = None
    gap_extent_m: Span | None = None
    gap_elements: int = 5
    conductivity: dict[str, float] = field(default_factory=dict)
    name: str = "cad-piston"
    source: str = ""
    model_points: dict[str, list[tuple[float, ...]]] = field(default_factory=dict)
    _model: ReadModel | None = field(default=None, repr=False, compare=False)

    # --- reading -------------------------------------------------------------------------------------
    @classmethod
    def from_dict(
        cls,
        data: dict[str, Any],
        source: str = "",
        default_name: str = "cad-piston",
        model_folder: StrPath | None = None,
    ) -> "CadPiston":
        """Build from the contents of a design file with a ``[model]`` section.

        ``model.file`` must lie in ``model_folder`` (default: the design file's folder), symlinks resolved: a
        design from someone else cannot make mrdesign read a file elsewhere. A caller that names a model
        elsewhere explicitly passes its folder.
        """

        problems = Problems(source or None)
        checked = check_table(data, SCHEMA, problems)
        base = Path(source).parent if source else Path(".")
        model = checked.get("model", {})
        path: Path | None = None
        if "file" in model:
            path = _model_path(model["file"], base, model_folder, problems)
        points: dict[str, list[tuple[float, ...]]] = {}
        if model.get("points") and path is not None and path.suffix.lower() == ".geo":
            problems.add(
                "model.points", "names faces of STEP/IGES/BREP files; name a .geo's surfaces with Physical Surface"
            )
        for key, where in model.get("points", {}).items():
            where = [where] if isinstance(where, list) and len(where) == 2 and all(_number(x) for x in where) else where
            if not (
                isinstance(where, list)
                and where
                and all(isinstance(p, list) and len(p) == 2 and all(_number(x) for x in p) for p in where)
            ):
                problems.add(
                    f"model.points.{key}", f"must be [r, z] or a list of [r, z] points in metres, got {where!r}"
                )
                continue
            points[key] = [tuple(float(x) for x in p) for p in where]
        regions: dict[str, str] = {}
        if "regions" in checked and not checked["regions"]:
            problems.add("regions", "must map each named surface of the model to a material")
        for key, spec in checked.get("regions", {}).items():
            regions[key] = MATERIAL.check(spec, f"regions.{key}", problems)
        coils: dict[str, tuple[int, int]] = {}
        for surface, spec in checked.get("coils", {}).items():
            coil = check_table(spec, COIL, problems, section=f"coils.{surface}")
            if "turns" in coil and "direction" in coil:
                coils[surface] = (coil["turns"], coil["direction"])
        if not checked.get("coils"):
            problems.add("coils", "at least one coil surface is needed: [coils.<surface>] with turns")
        for surface in coils:
            if surface in regions:
                problems.add(
                    f"regions.{surface}",
                    f"{surface!r} is a coil ([coils.{surface}]): a coil surface is copper carrying current, "
                    "not also a material region; remove it from [regions]",
                )
        gap = checked.get("gap", {})
        for g in gap.get("regions", []) if regions else []:
            if g not in regions:
                kind = "a coil" if g in coils else "not in [regions]"
                problems.add("gap.regions", f"{g!r} is {kind}: the pole gaps are fluid regions listed in [regions]")
        conductivity = check_conductivities(checked.get("conductivity", {}), list(regions), problems)
        problems.raise_if_any()
        wire = checked["coil"]
        piston = cls(
            model_file=str(path),
            model_points=points,
            regions=regions,
            coil_specs=coils,
            gap_regions=tuple(gap["regions"]),
            conductivity=conductivity,
            rod_radius_m=checked["piston"].get("rod_radius"),
            gap_extent_m=gap.get("extent"),
            gap_elements=checked["mesh"].get("gap_elements", 5),
            name=checked.get("name", default_design_name(default_name)),
            source=source,
            **({"wire_diameter": wire["wire_diameter"]} if "wire_diameter" in wire else {}),
            **({"wire_resistivity": wire["resistivity"]} if "resistivity" in wire else {}),
        )
        piston._check()
        return piston

    # --- the survey of the model (done once, in an isolated process, without meshing it for the solver) -------
    def survey(self) -> dict[str, Surface]:
        """Named surfaces of the model (name → `Surface`)."""
        return self._read().surfaces

    def _read(self) -> ReadModel:
        if self._model is None:
            model = read_model(self.model_file, self.model_points)
            object.__setattr__(self, "_model", model)
            return model
        return self._model

    def _check(self) -> None:
        """Every named region has a material, every named key exists, the gap regions form one annulus, the
        sizes are those of a piston in metres; every problem at once."""
        found = self.survey()
        names = sorted(found)
        problems = Problems(self.source or self.model_file)
        for key in (*self.regions, *self.coil_specs, *self.gap_regions):
            if key not in found:
                section = "regions" if key in self.regions else "coils" if key in self.coil_specs else "gap.regions"
                problems.add(
                    f"{section}.{key}" if section != "gap.regions" else section,
                    f"no surface named {key!r} in {Path(self.model_file).name}; it has {names}",
                )
        unassigned = [n for n in names if n not in self.regions and n not in self.coil_specs]
        if unassigned:
            problems.add("regions", f"surfaces without a material: {unassigned} (add them to [regions])")
        problems.raise_if_any()  # the sizes below need every region found
        gap = self.gap
        if gap < MIN_LENGTH:
            problems.add(
                "gap.regions",
                f"the gap is {gap:.3g} m, below {MIN_LENGTH:g} m (10 um): is the model's length unit right "
                "(a .geo is read in metres; STEP states its unit)?",
            )
        extent = max(
            max(s.box[1], s.box[3] - s.box[2]) for n, s in found.items() if self.region_materials()[n] != "air"
        )
        if extent > MAX_LENGTH:
            problems.add(
                "model.file",
                f"the piston is {extent:.3g} m across, above {MAX_LENGTH:g} m: is the model's length unit right "
                "(a .geo is read in metres; STEP states its unit)?",
            )
        inner = [found[g].box[0] for g in self.gap_regions]
        outer = [found[g].box[1] for g in self.gap_regions]
        tol = 1e-6 * max(outer)
        if np.ptp(inner) > tol or np.ptp(outer) > tol:
            problems.add(
                "gap.regions",
                "the gap regions must be annuli of one inner and one outer radius; found "
                f"inner radii {inner} m and outer radii {outer} m",
            )
        else:
            spans = self.pole_spans()
            if any(b[0] < a[1] - tol for a, b in zip(spans, spans[1:])):
                problems.add("gap.regions", f"must be listed in order along z without overlap, got spans {spans} m")
        problems.raise_if_any()

    # --- the Piston interface --------------------------------------------------------------------------
    @property
    def radius(self) -> float:
        """Inner radius of the gap (the pole faces) [m]."""
        return self.survey()[self.gap_regions[0]].box[0]

    @property
    def gap(self) -> float:
        """Radial height of the gap [m]."""
        r0, r1, _, _ = self.survey()[self.gap_regions[0]].box
        return r1 - r0

    @property
    def mid_gap_radius(self) -> float:
        """Radius of the middle of the gap [m]."""
        return self.radius + self.gap / 2

    @property
    def housing_inner_radius(self) -> float:
        """Outer radius of the gap, the bore [m]."""
        return self.radius + self.gap

    @property
    def rod_radius(self) -> float:
        """Rod radius for the damper's rod area [m]."""
        if self.rod_radius_m is not None:
            return float(self.rod_radius_m)
        rod = self.survey().get("rod")
        return rod.box[1] if rod is not None else 0.0

    @property
    def materials(self) -> dict[str, str]:
        """``fluid`` (the material of the gap regions) and each region's material."""
        return {"fluid": self.regions[self.gap_regions[0]], **self.regions}

    @property
    def piston_length(self) -> float:
        """Length of the flow gap [m]."""
        z0, z1 = self.gap_extent()
        return z1 - z0

    @property
    def pole_lengths(self) -> tuple[float, ...]:
        """Axial length of each pole gap [m]."""
        return tuple(b - a for a, b in self.pole_spans())

    def gap_extent(self) -> tuple[float, float]:
        """(z_start, z_end) of the flow gap [m]: ``[gap] extent`` if given, else the span of the fluid
        regions that lie within the gap's radii (the pole gaps and the gap between and beyond them)."""
        if self.gap_extent_m is not None:
            return self.gap_extent_m
        found, fluid = self.survey(), self.materials["fluid"]
        r0, r1, tol = self.radius, self.housing_inner_radius, 1e-6 * self.housing_inner_radius
        boxes = [
            found[n].box
            for n, spec in self.regions.items()
            if spec == fluid and found[n].box[0] >= r0 - tol and found[n].box[1] <= r1 + tol
        ]
        return min(b[2] for b in boxes), max(b[3] for b in boxes)

    def pole_spans(self) -> list[tuple[float, float]]:
        """Axial extent of each gap region [m], in the order given."""
        return [self.survey()[g].box[2:] for g in self.gap_regions]

    def pole_groups(self) -> list[str]:
        """The gap regions, in order along z."""
        return list(self.gap_regions)

    def coils(self) -> list[CoilRegion]:
        """The coil surfaces with their turns and winding sense."""
        return [CoilRegion(name, turns, direction) for name, (turns, direction) in self.coil_specs.items()]

    def region_materials(self) -> dict[str, str]:
        """Material of every named surface (coils default to copper)."""
        return {**{name: "copper" for name in self.coil_specs}, **self.regions}

    def material_field(self, region: str) -> str:
        """The design-file key that sets the material of a region (for messages)."""
        return f"regions.{region}"

    @property
    def wire_length(self) -> float:
        """Wire length of all coils [m]: turns times the circumference at each coil's mean radius."""
        found = self.survey()
        return sum(turns * 2 * np.pi * found[name].mean_radius for name, (turns, _) in self.coil_specs.items())

    @property
    def coil_resistance(self) -> float:
        """DC resistance of the coils in series [Ω]."""
        return self.wire_resistivity * self.wire_length / (np.pi / 4 * self.wire_diameter**2)

    def fingerprint(self) -> dict[str, Any]:
        """The model file's contents and every setting that changes the field (for cache keys)."""
        digest = file_sha256(self.model_file)
        return {
            "model_sha256": digest,
            "regions": self.regions,
            "coils": self.coil_specs,
            "gap_regions": self.gap_regions,
            "gap_elements": self.gap_elements,
            **({"model_points": self.model_points} if self.model_points else {}),
        }

    def summary(self) -> dict[str, Any]:
        """Key data of the design, SI units in the key names."""
        return {
            "name": self.name,
            "kind": "cad",
            "model_file": self.model_file,
            "model_sha256": self.fingerprint()["model_sha256"],
            "gap_inner_radius_m": self.radius,
            "gap_m": self.gap,
            "pole_spans_m": [list(s) for s in self.pole_spans()],
            "coils": {name: {"turns": t, "direction": d} for name, (t, d) in self.coil_specs.items()},
            "coil_resistance_ohm": self.coil_resistance,
            "regions": self.regions,
        }

    def build_gmsh_model(self, mesh_scale: float = 1.0) -> dict[str, int]:
        """Load the model into the current gmsh model, name its regions and set mrdesign's size field."""
        import gmsh

        load_flat_model(self._read())
        curves = {gmsh.model.getPhysicalName(1, t) for _, t in gmsh.model.getPhysicalGroups(1)}
        boxes = np.array([gmsh.model.getBoundingBox(2, t)[:5] for _, t in gmsh.model.getEntities(2)])
        r_far = boxes[:, 3].max()
        if not {"axis", "far"} <= curves:
            add_boundary_groups(1e-9 * r_far)
        found = self.survey()
        gap_boxes = [found[g].box for g in self.gap_regions]
        h_gap = self.gap / self.gap_elements
        solid = [found[n].box for n in self.regions if self.regions[n] != "air"]
        solid += [found[n].box for n in self.coil_specs]
        body = (0.0, max(b[1] for b in solid), min(b[2] for b in solid), max(b[3] for b in solid))
        # a quarter of the shortest pole in the body; a thin solid part (thickness, taken as area / longest
        # side, below two body sizes: a flux bridge, a thin wall) gets two elements across
        h_body = max(h_gap, min(self.pole_lengths) / 4)
        sizes = [(h_gap, b) for b in gap_boxes] + [(h_body, body)]
        fluid = self.materials["fluid"]
        for name, spec in self.region_materials().items():
            r0, r1, z0, z1 = found[name].box
            thickness = found[name].area / max(r1 - r0, z1 - z0)
            if spec not in ("air", fluid) and thickness < 2 * h_body:
                sizes.append((max(h_gap, thickness / 2), found[name].box))
        add_size_field(mesh_scale, sizes, (boxes[:, 4].max() - boxes[:, 1].min()) / 20)
        return {}


def _model_path(name: str, base: Path, model_folder: StrPath | None, problems: Problems) -> Path | None:
    """The model file ``name`` of a design in folder ``base``, if it is a model file inside ``model_folder``
    (default ``base``; symlinks resolved) and exists; else None, with the problem added."""
    path = Path(name)
    path = path if path.is_absolute() else base / path
    folder = Path(model_folder if model_folder is not None else base).resolve()
    if path.suffix.lower() not in SUFFIXES:
        problems.add("model.file", f"must be one of {SUFFIXES}, got {path.name!r}")
    elif not path.resolve().is_relative_to(folder):
        problems.add(
            "model.file",
            f"must be a file in the design's folder {folder} (no '..', absolute path or symlink out of it), got {name!r}",
        )
    elif not path.is_file():
        problems.add("model.file", f"file not found: {path}")
    else:
        return path
    return None


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
