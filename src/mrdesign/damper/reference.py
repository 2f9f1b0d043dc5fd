"""The design-file reference: every key of a damper design file with its unit, default, allowed range and meaning,
read from the objects that check and use it (so the documentation page made from it cannot drift from the code).

`design_file_keys` gathers the keys; `reference_markdown` renders them as the tables of the site's
design-file page (inserted there by the ``docs/hooks.py`` mkdocs hook). The sources are the parametric piston
(`PistonGeometry`, its TOML field table and `validate`), the CAD piston
(`CadPiston`) and the ``[damper]``/``[driver]`` sections
(`mrdesign.damper.design.SECTIONS`, defaults of `Hydraulics` and
`CurrentDriver`). Meanings come from those classes' numpydoc parameter lists.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..magnetics import geometry as _geometry
from ..magnetics import cad as _cad
from ..magnetics.cad import CadPiston
from ..magnetics.geometry import DEFAULT_MATERIALS, MAX_LENGTH, MIN_LENGTH, OPTIONAL_MATERIALS, PistonGeometry
from ..schema import OMIT, REQUIRED, Choice, Custom, Field, Number, Table
from .design import SECTIONS, Hydraulics
from .electrics import CurrentDriver


@dataclass(frozen=True)
class DesignKey:
    """One key of a design file.

    Parameters
    ----------
    section : str
        TOML table (``piston``, ``coils.<surface>``; empty for a top-level key).
    key : str
        Key in that table.
    unit : str
        SI unit, ``-`` for a number without one, empty for text.
    default : str
        Value taken when the key is left out; ``required`` when it must be given.
    allowed : str
        Allowed values (range, choices or kind).
    per : str
        ``per coil``, ``per pole``, ``per coil surface``… when the key takes one value per part; else empty.
    meaning : str
        What the value is.
    piston : str
        Which pistons read it: ``parametric``, ``CAD`` or ``both``.
    """

    section: str
    key: str
    unit: str
    default: str
    allowed: str
    per: str
    meaning: str
    piston: str

    @property
    def name(self) -> str:
        """The dotted name error messages use, e.g. ``gap.height``."""
        return f"{self.section}.{self.key}" if self.section else self.key


def parameter_docs(cls: type) -> dict[str, str]:
    """The numpydoc ``Parameters`` descriptions of a class docstring: {parameter name: one-line text}.

    ``a, b : float`` lines document several parameters with one text.
    """
    doc = inspect.getdoc(cls) or ""
    match = re.search(r"^Parameters\n-+\n(.*?)(?:\n\n[A-Z][a-z]+\n-+\n|\Z)", doc, re.S | re.M)
    docs: dict[str, str] = {}
    if not match:
        return docs
    names: list[str] = []
    for line in match.group(1).splitlines():
        if line and not line[0].isspace():
            names = [n.strip() for n in line.split(":")[0].split(",")]
            for name in names:
                docs[name] = ""
        elif line.strip():
            for name in names:
                docs[name] = (docs[name] + " " + line.strip()).strip()
    return docs


def geometry_fields() -> dict[tuple[str, str], Field]:
    """The parametric piston's keys as schema fields: {(section, key): Field}, from the table the design file's
    reader and `PistonGeometry.validate` check against (`mrdesign.magnetics.geometry.FIELDS`); a part that may be
    left out (0) is shown as a length from 0."""
    zero_or_length = Number("m", low=0, high=MAX_LENGTH)
    return {
        (section, key): zero_or_length if isinstance(spec, _geometry.LengthOrZero) else spec
        for section, key, spec in _geometry.FIELDS.values()
    }


# Conditions beyond a key's own range that PistonGeometry.validate checks (said on the page, next to the range).
_GEOMETRY_NOTES = {
    ("piston", "pole_lengths"): "2 to 11 poles (N + 1 for N coils)",
    ("piston", "flange_length"): f"0 for none, else at least {MIN_LENGTH:g} m",
    ("piston", "bridge_thickness"): f"0 for open grooves, else at least {MIN_LENGTH:g} m; less than the groove depth",
    ("piston", "chamfer"): f"0 for sharp edges, else at least {MIN_LENGTH:g} m; at most 0.4 × the shortest pole and "
    "0.9 × the groove below the bridge",
    ("housing", "extension"): f"0, or at least {MIN_LENGTH:g} m",
    ("piston", "rod_radius"): "less than piston.radius",
    ("piston", "coil_depth"): "less than piston.radius",
    ("gap", "height"): "less than piston.radius",
    ("coil", "turns"): "fill factor at most π/(2√3) = 0.907 (hexagonal packing of the wire)",
}
# Keys a class docstring documents together ("coil_length, coil_depth : ..."): each row says what its own key is,
# so that two rows never read alike (the page's test refuses two keys of one meaning).
_MEANINGS = {
    (
        "piston",
        "coil_length",
    ): "Axial length of each coil groove [m]: its extent along the piston axis, between the two "
    "poles beside it (the winding's length). One value for all coils or one per coil, bottom up.",
    ("piston", "coil_depth"): "Radial depth of each coil groove [m]: measured across the axis, from the pole radius "
    "inwards, bridge included (the core under the groove has radius `piston.radius − coil_depth`). One value for "
    "all coils or one per coil, bottom up.",
    ("driver", "v_min"): "Lowest command voltage [V]: the command that gives 0 A (Spencer et al. 1997: 0 V).",
    ("driver", "v_max"): "Highest command voltage [V]: the command that gives `current_max_A` (Spencer et al. "
    "1997: 2.25 V).",
}
_PER = {
    ("piston", "pole_lengths"): "per pole",
    ("piston", "coil_length"): "per coil",
    ("piston", "coil_depth"): "per coil",
    ("coil", "turns"): "per coil",
}


# What the Custom checks of design.SECTIONS accept (a function has no range to read).
_BULK_MODULUS = SECTIONS["damper"]["bulk_modulus_Pa"]
assert isinstance(_BULK_MODULUS, Custom)  # design.SECTIONS checks it with a function
_CUSTOM: dict[Callable[[Any], Any], str] = {_BULK_MODULUS.function: "(0, 1e+12] Pa, or `inf` (incompressible)"}


def _number(value: object) -> str:
    if isinstance(value, bool) or value is None:
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_number(v) for v in value) + "]"
    if isinstance(value, str):
        return f'"{value}"'
    return str(value)


def _allowed(spec: Field, note: str = "") -> str:
    if isinstance(spec, Number):
        text = spec.describe().removeprefix("in ").removesuffix(f" {spec.unit}")
        if spec.integer:
            text = "whole number " + text
        if spec.shape == "scalar-or-list":
            text = "one value or a list, each " + text
        elif spec.shape == "list":
            text = "a list, each " + text
    elif isinstance(spec, Choice):
        text = " or ".join(f"`{o}`" for o in spec.options)
    elif isinstance(spec, Custom):
        text = _CUSTOM.get(spec.function, "checked by a function")
    else:
        text = type(spec).__name__.lower()
    return f"{text}; {note}" if note else text


def _unit(spec: Field) -> str:
    return spec.unit if isinstance(spec, Number) else ""


def _defaults(cls: type) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


def _parametric_keys() -> list[DesignKey]:
    docs, defaults = parameter_docs(PistonGeometry), _defaults(PistonGeometry)
    attribute = {(section, key): attr for attr, (section, key, _) in _geometry.FIELDS.items()}
    keys = [
        DesignKey("", "name", "", "the file's name", "1-80 letters, digits, `.`, `_`, `-`", "", docs["name"], "both")
    ]
    for where, spec in geometry_fields().items():
        attr = attribute[where]
        keys.append(
            DesignKey(
                where[0],
                where[1],
                _unit(spec),
                _number(defaults[attr]),
                _allowed(spec, _GEOMETRY_NOTES.get(where, "")),
                _PER.get(where, ""),
                _MEANINGS.get(where, docs[attr]),
                "parametric",
            )
        )
    materials = {**DEFAULT_MATERIALS, "bridge": "the core's", "chamber": "the fluid's"}
    meaning = {
        "core": "Steel of the piston core and poles.",
        "housing": "Steel of the cylinder.",
        "rod": "Material of the piston rod.",
        "flange": "Material of the end flanges (a steel makes them magnetic).",
        "fluid": "The MR fluid in the gap.",
        "bridge": "Steel of the flux bridges over the grooves.",
        "chamber": "What fills the bore beyond the piston (fluid, a steel or `air`).",
    }
    for key in (*DEFAULT_MATERIALS, *OPTIONAL_MATERIALS):
        default = materials[key]
        keys.append(
            DesignKey(
                "materials",
                key,
                "",
                f'"{default}"' if key in DEFAULT_MATERIALS else default,
                "a shipped material name or a file (relative to the design file)",
                "",
                meaning[key],
                "parametric",
            )
        )
    keys.append(
        DesignKey(
            "conductivity",
            "<material key>",
            "S/m",
            "the shipped material's",
            "[0, 1e9] S/m",
            "per material",
            docs["conductivity"],
            "both",
        )
    )
    return keys


def _cad_keys() -> list[DesignKey]:
    docs = parameter_docs(CadPiston)
    defaults = _defaults(CadPiston)
    return [
        DesignKey("model", "file", "", "required", "a .geo, .step/.stp, .iges/.igs or .brep file in the design's "
                  "folder", "", docs["model_file"], "CAD"),
        DesignKey("model", "points", "", "none", "a table `[model.points]`", "", "For STEP/IGES/BREP files "
                  "without face labels: the points that name their faces (below).", "CAD"),
        DesignKey("model.points", "<region>", "m", "none", "an [r, z] point or a list of them", "per region",
                  docs["model_points"], "CAD"),
        DesignKey("regions", "<surface>", "", "required", "a shipped material name or a file", "per surface",
                  docs["regions"] + " Every named surface needs one; a coil surface may not be listed.", "CAD"),
        DesignKey("coils.<surface>", "turns", "-", "required", "whole number in [1, 100000]", "per coil surface",
                  "Turns of the coil drawn as this surface (copper, μr = 1).", "CAD"),
        DesignKey("coils.<surface>", "direction", "-", "required", "`1` or `-1`", "per coil surface",
                  "Winding sense: +1 drives the current along +e_φ.", "CAD"),
        DesignKey("coil", "wire_diameter", "m", _number(defaults["wire_diameter"]),
                  _allowed(_sub_field(_cad.SCHEMA["coil"], "wire_diameter")) + " m", "",
                  "Bare wire diameter [m], for the coil resistance from each coil's area and mean radius.", "CAD"),
        DesignKey("coil", "resistivity", "ohm m", _number(defaults["wire_resistivity"]), "[1e-09, 1e-05] ohm m",
                  "", "Resistivity of the wire [Ω m].", "CAD"),
        DesignKey("gap", "regions", "", "required", "a list of surface names", "", docs["gap_regions"] +
                  " Each an annulus of one inner and outer radius.", "CAD"),
        DesignKey("gap", "extent", "m", "the fluid regions at the gap's radii", "[z_start, z_end] m", "",
                  docs["gap_extent_m"], "CAD"),
        DesignKey("piston", "rod_radius", "m", "the outer radius of a `rod` region (0 if none)", "[0, 2] m", "",
                  "Rod radius [m] for the damper's rod area.", "CAD"),
        DesignKey("mesh", "gap_elements", "-", _number(defaults["gap_elements"]), "whole number in [1, 50]", "",
                  docs["gap_elements"], "CAD"),
    ]  # fmt: skip


def _sub_field(spec: Field, key: str) -> Field:
    """The field ``key`` of a table's specification ``spec`` (a `Table`)."""
    if not isinstance(spec, Table):
        raise TypeError(f"expected a Table specification, got {type(spec).__name__}")
    return spec.fields[key]


def _damper_keys() -> list[DesignKey]:
    keys = []
    for section, cls in (("damper", Hydraulics), ("driver", CurrentDriver)):
        docs, defaults = parameter_docs(cls), _defaults(cls)
        for key, spec in SECTIONS[section].items():
            default = spec.default
            if default is OMIT or default is REQUIRED:
                default = defaults[key] if key in defaults else "required"
            meaning = _MEANINGS.get((section, key), docs[key])
            if section == "damper" and key == "consistency_Pa_sm" and default is None:
                default = "the fluid's plastic viscosity"
            keys.append(
                DesignKey(
                    section,
                    key,
                    _unit(spec) or ("Pa" if key == "bulk_modulus_Pa" else ""),
                    default if isinstance(default, str) and " " in default else _number(default),
                    _allowed(spec),
                    "",
                    meaning,
                    "both",
                )
            )
    return keys


def design_file_keys() -> list[DesignKey]:
    """Every key of a design file: parametric piston, CAD piston, ``[damper]`` and ``[driver]``."""
    return [*_parametric_keys(), *_cad_keys(), *_damper_keys()]


def _cell(text: str) -> str:
    text = re.sub(r":(?:mod|class|func|data|meth|attr):`~?([^`]+)`", r"`\1`", text)  # a Sphinx role left in a docstring
    return text.replace("``", "`").replace("|", "\\|").replace("\n", " ")


def reference_markdown(keys: list[DesignKey] | None = None, heading_level: int = 3) -> str:
    """The design-file keys as Markdown: one table per TOML section, parametric, CAD and damper groups apart.

    Parameters
    ----------
    keys : list of DesignKey, optional
        The keys to render (default: `design_file_keys`).
    heading_level : int
        Markdown level of the section headings [-].
    """
    keys = design_file_keys() if keys is None else keys
    groups = (
        ("parametric", "Parametric piston"),
        ("CAD", "CAD piston (a `[model]` section instead of the parametric sections)"),
        ("both", "Every design"),
    )
    hashes = "#" * heading_level
    out = []
    for group, title in groups:
        out.append(f"{hashes} {title}\n")
        sections: dict[str, list[DesignKey]] = {}
        for k in keys:
            if k.piston == group or (group == "both" and k.piston == "both"):
                sections.setdefault(k.section, []).append(k)
        for section, rows in sections.items():
            label = f"`[{section}]`" if section else "top level"
            out.append(f"{hashes}# {label}\n")
            out.append("| key | unit | default | allowed | meaning |\n| --- | --- | --- | --- | --- |")
            for k in rows:
                per = f" ({k.per})" if k.per else ""
                unit = k.unit.replace("^3", "³").replace("ohm", "Ω").replace("degC", "°C") if k.unit else ""
                out.append(
                    f"| `{k.key}`{per} | {_cell(unit)} | {_cell(k.default)} | {_cell(k.allowed)} | {_cell(k.meaning)} |"
                )
            out.append("")
    return "\n".join(out)
