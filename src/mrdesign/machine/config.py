"""The washing-machine description: a strict TOML schema, validated into one frozen `MachineConfig`.

Frame (as in the shipped reference machine): origin at the tub centre on the drum axis, x lateral (to the right,
facing the door), y up, z along the drum axis toward the door. Every coordinate in the file is in this frame at the
nominal (as-drawn) position; the tub's reference point is the origin and the drum axis is the tub's z axis.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..integrity import StrPath
from ..io import read_toml
from ..schema import REQUIRED, Choice, Field, Number, Problems, check_table, check_values

REFERENCE_MACHINE = Path(__file__).parent / "data" / "reference-machine.toml"


def _num(
    unit: str,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    shape: str = "scalar",
    default: object = REQUIRED,
    high_open: bool = False,
) -> Number:
    return Number(unit, low=low, high=high, low_open=low_open, high_open=high_open, shape=shape, default=default)


# Every value has physical bounds well beyond any household or laboratory machine, so that a unit typo (mm for m,
# g for kg, t for kg) is caught: coordinates lie within 5 m of the tub centre; a body weighs at least 0.1 kg (the
# reference machine's lightest, the drum, is 10 kg: in tonnes it would be 0.01), a principal inertia is at least
# 1e-5 kg m^2 (0.1 kg at 1 cm), a size at least 1 cm.
_L, _M, _I = 5.0, 1000.0, 1000.0  # largest length [m], mass [kg], principal inertia [kg m^2]
_L_MIN, _M_MIN, _I_MIN = 0.01, 0.1, 1e-5  # smallest size [m], body mass [kg], principal inertia [kg m^2]
SCHEMA: dict[str, dict[str, Field]] = {
    "cabinet": {
        "size": _num("m", _L_MIN, _L, False, "vec3"),
        "mass": _num("kg", _M_MIN, _M),
        "inertia": _num("kg m^2", _I_MIN, _I, False, "vec3"),
        "cg": _num("m", -_L, _L, shape="vec3"),
    },
    "feet": {
        "positions": _num("m", -_L, _L, shape="points"),
        "k_normal": _num("N/m", 1e3, 1e10),  # below, the reference machine sinks 5 cm into its feet
        "c_normal": _num("N s/m", 0, 1e7),
        "mu_static": _num("-", 0, 5),
        "mu_kinetic": _num("-", 0, 5),
        "bristle_stiffness": _num("1/m", 0, 1e9, True),
        "bristle_damping": _num("s/m", 0, 1e6),
        "stribeck_velocity": _num("m/s", 0, 10, True),
        "breakaway_fraction": _num("-", 0, 1, default=0.5, high_open=True),
    },
    "tub": {
        "mass": _num("kg", _M_MIN, _M),
        "inertia": _num("kg m^2", _I_MIN, _I, False, "vec3"),
        "cg": _num("m", -_L, _L, shape="vec3"),
    },
    "drum": {
        "mass": _num("kg", _M_MIN, _M),
        "inertia": _num("kg m^2", _I_MIN, _I, False, "vec3"),
        "radius": _num("m", _L_MIN, 2),
        "cg": _num("m", -_L, _L, shape="vec3"),
    },
    "bearings": {
        "front_z": _num("m", -_L, _L),
        "rear_z": _num("m", -_L, _L),
        "radial_stiffness": _num("N/m", 1e3, 1e12),
        "damping_ratio": _num("-", 0, 10),
    },
    "unbalance": {
        "mass": _num("kg", 0, 100, shape="scalar-or-list"),
        "radius": _num("m", 0, 2, shape="scalar-or-list"),
        "z": _num("m", -_L, _L, shape="scalar-or-list"),
        "angle": _num("rad", -1e3, 1e3, shape="scalar-or-list", default=0.0),
    },
    "springs": {
        "stiffness": _num("N/m", 1.0, 1e8),
        "free_length": _num("m", 1e-3, _L),
        "cabinet_nodes": _num("m", -_L, _L, shape="points"),
        "tub_nodes": _num("m", -_L, _L, shape="points"),
    },
    "dampers": {
        "cabinet_nodes": _num("m", -_L, _L, shape="points"),
        "tub_nodes": _num("m", -_L, _L, shape="points"),
        "model": Choice(options=("boucwen", "linear"), default="boucwen"),
        "force_scale": _num("-", 1e-3, 1e3, default=1.0),
        "linear_damping": _num("N s/m", 0, 1e7, default=0.0),
    },
    "command": {"v_min": _num("V", 0, 1000), "v_max": _num("V", 0, 1000)},
    "spin_profile": {"t": _num("s", 0, 1e5, shape="list"), "rpm": _num("rpm", 0, 1e4, shape="list")},
    "contact": {
        "stiffness": _num("N/m^exponent", 0, 1e12, True),
        "exponent": _num("-", 0, 5, True),
        "hc_alpha": _num("s/m", 0, 100),
        "friction": _num("-", 0, 5),
        "tub_cabinet_clearance": _num("m", 1e-4, 1),
        "tub_cabinet_z": _num("m", -_L, _L, shape="list"),
        "tub_cabinet_axial_clearance": _num("m", 1e-4, 1, default=0.02),
        "tub_drum_clearance": _num("m", 1e-4, 1),
        "tub_drum_z": _num("m", -_L, _L),
    },
}
"""section -> key -> `Field`: type, unit, range and default of every machine-file key."""
_UNBOUNDED: dict[str, dict[str, Field]] = {  # signs only: a value in memory may stand for a limit case (a rigid
    # floor, a massless body)
    name: {
        k: (
            dataclasses.replace(f, high=None, low=0.0, low_open=True)
            if (f.low or 0) > 0
            else dataclasses.replace(f, high=None)
        )
        if isinstance(f, Number)
        else f
        for k, f in spec.items()
    }
    for name, spec in SCHEMA.items()
}


@dataclass(frozen=True, eq=False)
class Cabinet:
    """The cabinet (case): one rigid body standing on its feet.

    Attributes
    ----------
    size : ndarray, shape (3,)
        Width, height and depth [m].
    mass : float
        Mass [kg].
    inertia : ndarray, shape (3,)
        Principal moments of inertia about the centre of mass, about x, y and z [kg m^2].
    cg : ndarray, shape (3,)
        Centre of mass in the machine frame [m].
    """

    size: np.ndarray
    mass: float
    inertia: np.ndarray
    cg: np.ndarray


@dataclass(frozen=True, eq=False)
class Feet:
    """The feet: penalty contact with the floor and LuGre friction (Canudas de Wit et al. 1995, IEEE TAC 40:419;
    elasto-plastic breakaway after Dupont et al. 2002, IEEE TAC 47:787).

    Attributes
    ----------
    positions : ndarray, shape (n, 3)
        Contact points in the machine frame [m]; the floor is at the lowest.
    k_normal : float
        Normal stiffness of each foot [N/m].
    c_normal : float
        Normal damping of each foot [N s/m].
    mu_static : float
        Static friction coefficient [-].
    mu_kinetic : float
        Kinetic (Coulomb) friction coefficient [-].
    bristle_stiffness : float
        LuGre bristle stiffness sigma0 per unit normal force [1/m].
    bristle_damping : float
        LuGre bristle damping sigma1 per unit normal force [s/m].
    stribeck_velocity : float
        LuGre Stribeck velocity [m/s].
    breakaway_fraction : float
        Elasto-plastic breakaway deflection as a fraction of the sliding deflection [-].
    """

    positions: np.ndarray
    k_normal: float
    c_normal: float
    mu_static: float
    mu_kinetic: float
    bristle_stiffness: float
    bristle_damping: float
    stribeck_velocity: float
    breakaway_fraction: float


@dataclass(frozen=True, eq=False)
class Tub:
    """The tub with its counterweights and the motor stator.

    Attributes
    ----------
    mass : float
        Mass [kg].
    inertia : ndarray, shape (3,)
        Principal moments of inertia about the centre of mass (transverse, transverse, axial) [kg m^2].
    cg : ndarray, shape (3,)
        Centre of mass in the machine frame [m].
    """

    mass: float
    inertia: np.ndarray
    cg: np.ndarray


@dataclass(frozen=True, eq=False)
class Drum:
    """The drum with its spider, shaft and rotor (axisymmetric).

    Attributes
    ----------
    mass : float
        Mass [kg].
    inertia : ndarray, shape (3,)
        Principal moments of inertia about the centre of mass (transverse, transverse, axial) [kg m^2].
    radius : float
        Inner radius, the largest radius of an unbalance mass [m].
    cg : ndarray, shape (3,)
        Centre of mass on the drum axis [m].
    """

    mass: float
    inertia: np.ndarray
    radius: float
    cg: np.ndarray


@dataclass(frozen=True, eq=False)
class Bearings:
    """The drum-tub bearings (used as springs by the composite bearing model).

    Attributes
    ----------
    front_z, rear_z : float
        Axial positions of the front and rear bearings [m].
    radial_stiffness : float
        Radial stiffness of each bearing [N/m].
    damping_ratio : float
        Damping ratio of the drum's radial mode on the bearings [-].
    """

    front_z: float
    rear_z: float
    radial_stiffness: float
    damping_ratio: float


@dataclass(frozen=True, eq=False)
class Unbalance:
    """The unbalance point masses in the drum frame (each key a number or one entry per mass).

    Attributes
    ----------
    mass : float or ndarray
        Masses [kg].
    radius : float or ndarray
        Radii from the drum axis [m].
    z : float or ndarray
        Axial positions [m].
    angle : float or ndarray
        Angles about the drum axis at zero drum rotation [rad].
    """

    mass: float | np.ndarray
    radius: float | np.ndarray
    z: float | np.ndarray
    angle: float | np.ndarray


@dataclass(frozen=True, eq=False)
class Springs:
    """The suspension springs (tension springs, cabinet node to tub node).

    Attributes
    ----------
    stiffness : float
        Stiffness of each spring [N/m].
    free_length : float
        Free length of each spring [m].
    cabinet_nodes, tub_nodes : ndarray, shape (n, 3)
        End points on the cabinet and on the tub at the nominal position [m].
    """

    stiffness: float
    free_length: float
    cabinet_nodes: np.ndarray
    tub_nodes: np.ndarray


@dataclass(frozen=True, eq=False)
class Dampers:
    """The dampers between cabinet and tub: the Bouc-Wen law of Spencer et al. 1997 (J. Eng. Mech. 123:230) or a
    linear viscous one.

    Attributes
    ----------
    cabinet_nodes, tub_nodes : ndarray, shape (n, 3)
        End points on the cabinet and on the tub at the nominal position [m].
    model : str
        ``"boucwen"`` or ``"linear"``.
    force_scale : float
        Factor on the shipped Spencer 1997 force parameters when no damper is given [-].
    linear_damping : float
        Viscous coefficient of the linear model [N s/m].
    """

    cabinet_nodes: np.ndarray
    tub_nodes: np.ndarray
    model: str
    force_scale: float
    linear_damping: float


@dataclass(frozen=True, eq=False)
class Command:
    """The range of the damper command voltage.

    Attributes
    ----------
    v_min, v_max : float
        Lowest and highest command [V].
    """

    v_min: float
    v_max: float


@dataclass(frozen=True, eq=False)
class SpinProfile:
    """The drum speed program, piecewise linear in time and constant after the last point.

    Attributes
    ----------
    t : ndarray
        Times, from 0, strictly increasing [s].
    rpm : ndarray
        Drum speeds at those times [rpm].
    """

    t: np.ndarray
    rpm: np.ndarray


@dataclass(frozen=True, eq=False)
class Contact:
    """The tub-cabinet and tub-drum contacts, Hunt-Crossley law (Hunt & Crossley 1975, J. Appl. Mech. 42:440).

    Attributes
    ----------
    stiffness : float
        Contact stiffness [N/m^exponent].
    exponent : float
        Exponent of the penetration [-].
    hc_alpha : float
        Hunt-Crossley damping factor [s/m].
    friction : float
        Friction coefficient at the contacts [-].
    tub_cabinet_clearance : float
        Radial clearance between tub and cabinet [m].
    tub_cabinet_z : ndarray
        Axial stations of the tub where it can hit the cabinet [m].
    tub_cabinet_axial_clearance : float
        Axial travel of the tub before it meets the front or back panel [m].
    tub_drum_clearance : float
        Radial clearance between the drum rim and the tub (composite bearing only) [m].
    tub_drum_z : float
        Axial station of the drum's front rim [m].
    """

    stiffness: float
    exponent: float
    hc_alpha: float
    friction: float
    tub_cabinet_clearance: float
    tub_cabinet_z: np.ndarray
    tub_cabinet_axial_clearance: float
    tub_drum_clearance: float
    tub_drum_z: float


SECTIONS = {
    "cabinet": Cabinet,
    "feet": Feet,
    "tub": Tub,
    "drum": Drum,
    "bearings": Bearings,
    "unbalance": Unbalance,
    "springs": Springs,
    "dampers": Dampers,
    "command": Command,
    "spin_profile": SpinProfile,
    "contact": Contact,
}
"""section name -> its frozen dataclass; the fields are the keys of `SCHEMA` (checked at import)."""


def _check_sections_match_schema() -> None:
    """One source of truth: every section class has exactly the keys of its `SCHEMA` table, in order."""
    if list(SECTIONS) != list(SCHEMA):
        raise AssertionError(f"machine sections {list(SECTIONS)} differ from SCHEMA {list(SCHEMA)}")
    for name, kind in SECTIONS.items():
        fields = [f.name for f in dataclasses.fields(kind)]
        if fields != list(SCHEMA[name]):
            raise AssertionError(f"{kind.__name__} fields {fields} differ from SCHEMA[{name!r}] {list(SCHEMA[name])}")


_check_sections_match_schema()


@dataclass(frozen=True, eq=False, init=False)
class MachineConfig:
    """A validated washing machine; see the shipped ``data/reference-machine.toml`` for every field.

    Each section of the file is a frozen dataclass (`Cabinet`, `Feet`, ...; see `SECTIONS`) with named fields in SI
    units ([m], [kg], [kg m^2], [N/m], [N s/m], [s], [rpm], [rad], [V]) in the machine frame described in the module
    docstring: ``cfg.feet.k_normal``, ``cfg.spin_profile.t``. Build it with `from_toml`, `reference` or from the
    file's contents (``MachineConfig({"cabinet": {...}, ...}, source=...)``, validated: every problem at once), and
    derive variants with `replace` (``cfg.replace("feet", mu_static=0.0)``). ``bounded`` applies the physical
    bounds of `SCHEMA` (files always; `replace` checks only the signs).
    """

    cabinet: Cabinet
    feet: Feet
    tub: Tub
    drum: Drum
    bearings: Bearings
    unbalance: Unbalance
    springs: Springs
    dampers: Dampers
    command: Command
    spin_profile: SpinProfile
    contact: Contact
    source: str
    bounded: bool

    def __init__(self, sections: dict[str, Any], source: str = "<memory>", bounded: bool = True):
        problems = Problems(source)
        if not isinstance(sections, dict):
            problems.add(None, "must be a table of sections")
            problems.raise_if_any()
        for name in sorted(set(sections) - set(SCHEMA)):
            problems.add(name, f"unknown section; allowed: {', '.join(SCHEMA)}")
        checked: dict[str, dict[str, Any]] = {}
        for name, spec in SCHEMA.items():
            if name not in sections:
                problems.add(name, f"missing section [{name}] (keys: {', '.join(spec)})")
                continue
            checked[name] = check_table(sections[name], spec if bounded else _UNBOUNDED[name], problems, section=name)
        problems.raise_if_any()  # the consistency checks below need every value
        for name, kind in SECTIONS.items():
            object.__setattr__(self, name, kind(**checked[name]))
        object.__setattr__(self, "source", source)
        object.__setattr__(self, "bounded", bounded)
        _check_consistency(self, problems)
        problems.raise_if_any()

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The checked contents as ``{section: {key: value}}`` (defaults filled in; arrays as NumPy arrays)."""
        return {name: dict(vars(getattr(self, name))) for name in SECTIONS}

    @classmethod
    def from_toml(cls, path: StrPath) -> "MachineConfig":
        """Read and validate a machine file; raises `InputError` naming the file, field and range."""
        return cls(read_toml(path), source=str(path))

    @classmethod
    def reference(cls) -> "MachineConfig":
        """The shipped reference front-loader (``data/reference-machine.toml``)."""
        return cls.from_toml(REFERENCE_MACHINE)

    def replace(self, section: str, **values: Any) -> "MachineConfig":
        """A copy with some keys of one section changed, validated again (types, signs and consistency, without
        the physical bounds of a file: a 1e6 kg cabinet stands for one fixed to the floor)."""
        sections = self.to_dict()
        if section not in sections:
            raise InputError(f"unknown section; allowed: {', '.join(SCHEMA)}", source=self.source, field=section)
        sections[section].update(values)
        return MachineConfig(sections, source=self.source, bounded=False)

    @property
    def n_dampers(self) -> int:
        """Number of dampers [-]."""
        return len(self.dampers.cabinet_nodes)

    @property
    def total_mass(self) -> float:
        """Mass of case, tub, drum and unbalance [kg]."""
        return self.cabinet.mass + self.tub.mass + self.drum.mass + float(np.sum(self.unbalance.mass))

    def spin_rpm(self, t: float | NDArray[np.float64]) -> NDArray[np.float64]:
        """Drum speed [rpm] at times ``t`` [s] (piecewise linear, constant after the last point)."""
        rpm: NDArray[np.float64] = np.interp(t, self.spin_profile.t, self.spin_profile.rpm)
        return rpm


def _check_consistency(cfg: MachineConfig, problems: Problems) -> None:
    """Relations between keys (each key's own range is checked by `SCHEMA`); problems are collected."""
    add = problems.add
    sp = cfg.spin_profile
    if sp.t.shape != sp.rpm.shape:
        add("spin_profile.rpm", f"must have as many entries as spin_profile.t ({sp.t.size}), got {sp.rpm.size}")
    if sp.t[0] != 0.0:
        add("spin_profile.t", f"must start at 0 s, got {sp.t[0]!r}")
    steps = np.diff(sp.t)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0)) + 1
        add(
            "spin_profile.t",
            f"times must be strictly increasing [s]; entry {i} ({sp.t[i]!r} s) is not after "
            f"entry {i - 1} ({sp.t[i - 1]!r} s)",
        )
    for section, links in (("springs", cfg.springs), ("dampers", cfg.dampers)):
        a, b = links.cabinet_nodes, links.tub_nodes
        if a.shape != b.shape:
            add(f"{section}.tub_nodes", f"must have as many nodes as {section}.cabinet_nodes ({len(a)}), got {len(b)}")
        elif np.any(np.linalg.norm(b - a, axis=1) < 1e-3):
            add(f"{section}.tub_nodes", "cabinet and tub nodes must be at least 1 mm apart")
    springs = cfg.springs
    if springs.tub_nodes.shape == springs.cabinet_nodes.shape:
        installed = np.linalg.norm(springs.tub_nodes - springs.cabinet_nodes, axis=1)
        free = springs.free_length
        if np.any(installed <= free):
            i = int(np.argmax(installed <= free))
            add(
                "springs.free_length",
                f"must be shorter than the installed length of every spring (spring {i}: "
                f"{installed[i]:.4g} m), or the tension spring would push; got {free!r} m",
            )
    ub = vars(cfg.unbalance)
    n = max(np.size(v) for v in ub.values())
    sizes_ok = True
    for k, v in ub.items():
        if np.size(v) not in (1, n):
            sizes_ok = False
            add(f"unbalance.{k}", f"must have 1 or {n} entries like the other unbalance keys, got {np.size(v)}")
    if sizes_ok and np.any(np.broadcast_to(cfg.unbalance.radius, (n,)) > cfg.drum.radius):
        add("unbalance.radius", f"must be <= drum.radius = {cfg.drum.radius:g} m")
    if abs(cfg.drum.cg[0]) > 0 or abs(cfg.drum.cg[1]) > 0:
        add("drum.cg", "the drum's centre of mass must lie on its axis (x = y = 0) [m]")
    dr = cfg.drum.inertia
    if dr[0] != dr[1]:
        add("drum.inertia", "the drum must be axisymmetric: the two transverse inertias must be equal [kg m^2]")
    for name, inertia in (("cabinet", cfg.cabinet.inertia), ("tub", cfg.tub.inertia), ("drum", dr)):
        a, b, c = inertia
        if a + b < c or b + c < a or a + c < b:
            add(f"{name}.inertia", "principal inertias must satisfy the triangle inequality [kg m^2]")
    if cfg.feet.mu_kinetic > cfg.feet.mu_static:
        add("feet.mu_kinetic", f"must be <= feet.mu_static = {cfg.feet.mu_static:g}")
    if not cfg.command.v_max > cfg.command.v_min:
        add("command.v_max", f"must be > command.v_min = {cfg.command.v_min:g} V")
    if cfg.bearings.front_z == cfg.bearings.rear_z:
        add("bearings.front_z", "front and rear bearings must be at different axial positions [m]")


RUN_OPTIONS = {
    "duration_s": Number("s", low=0, high=1e5, low_open=True),
    "output_rate_Hz": Number("Hz", low=0, high=1e5, low_open=True),
    "control_rate_Hz": Number("Hz", low=1, high=1e5),
    "rtol": Number("-", low=1e-12, high=1e-2),
    "seed": Number("-", low=0, high=2**32 - 1, integer=True),
    "delay_samples": Number("-", low=0, high=1e5, integer=True),
    "jobs": Number("-", low=1, high=256, integer=True),
    "voltage_V": Number("V", low=0, high=1000),
}
"""Settings of a machine run: simulated time, sampling rates, tolerance, sensor seed and delay, parallel cases."""
MAX_OUTPUT_SAMPLES = 2_000_000
"""Largest number of time-history samples of a run (duration × output rate): about 1 GB of table."""
MAX_CONTROL_STEPS = 20_000_000
"""Largest number of controller samples of a run (duration × control rate)."""


def check_run_options(**values: Any) -> dict[str, Any]:
    """Check the settings of a machine run (`RUN_OPTIONS`; ``None`` = not given) before any work.

    Besides each value's range, the time history (duration × output rate) and the controller samples
    (duration × control rate) must stay within `MAX_OUTPUT_SAMPLES` and `MAX_CONTROL_STEPS`.
    Raises one `InputError` (no source: the call's arguments) naming every bad parameter.
    """
    checked = check_values(values, RUN_OPTIONS)
    problems = Problems(None)
    duration = checked.get("duration_s")
    for key, limit, what in (
        ("output_rate_Hz", MAX_OUTPUT_SAMPLES, "time-history samples"),
        ("control_rate_Hz", MAX_CONTROL_STEPS, "controller samples"),
    ):
        if duration is not None and checked.get(key) is not None and duration * checked[key] > limit:
            problems.add(
                key,
                f"{duration:g} s at {checked[key]:g} Hz makes {duration * checked[key]:.3g} {what}; "
                f"at most {limit:.3g} (a shorter duration or a lower rate)",
            )
    problems.raise_if_any()
    return checked


def unbalance_masses(cfg: MachineConfig) -> np.ndarray:
    """The unbalance point masses as rows (mass [kg], radius [m], angle [rad], z [m]) in the drum frame."""
    ub = cfg.unbalance
    columns = [ub.mass, ub.radius, ub.angle, ub.z]
    n = max(np.size(c) for c in columns)
    return np.column_stack([np.broadcast_to(np.asarray(c, float), (n,)) for c in columns])


def with_unbalance(
    cfg: MachineConfig, mass: float, radius: float | None = None, z: float | None = None
) -> MachineConfig:
    """A copy with one unbalance mass [kg] (radius [m] and axial position z [m] kept unless given)."""
    ub = cfg.unbalance
    return cfg.replace(
        "unbalance",
        mass=float(mass),
        radius=float(np.atleast_1d(ub.radius)[0] if radius is None else radius),
        z=float(np.atleast_1d(ub.z)[0] if z is None else z),
        angle=0.0,
    )


__all__ = [
    "SECTIONS",
    "Bearings",
    "Cabinet",
    "Command",
    "Contact",
    "Dampers",
    "Drum",
    "Feet",
    "MachineConfig",
    "REFERENCE_MACHINE",
    "RUN_OPTIONS",
    "SCHEMA",
    "SpinProfile",
    "Springs",
    "Tub",
    "Unbalance",
    "check_run_options",
    "unbalance_masses",
    "with_unbalance",
]
