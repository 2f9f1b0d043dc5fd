"""The washing-machine description: a strict TOML schema, validated into one frozen :class:`MachineConfig`.

Frame (as in the shipped reference machine): origin at the tub centre on the drum axis, x lateral (to the right,
facing the door), y up, z along the drum axis toward the door. Every coordinate in the file is in this frame at the
nominal (as-drawn) position; the tub's reference point is the origin and the drum axis is the tub's z axis.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import read_toml

REFERENCE_MACHINE = Path(__file__).parent / "data" / "reference-machine.toml"

# section -> key -> (kind, unit, check); kind: "num", "vec3", "vec3list", "numlist", "str", "numorlist".
# check: ">0", ">=0", "any", or a tuple of allowed strings. Keys marked optional carry a default.
_POS, _NONNEG, _ANY = ">0", ">=0", "any"
SCHEMA = {
    "cabinet": {"size": ("vec3", "m", _POS), "mass": ("num", "kg", _POS), "inertia": ("vec3", "kg m^2", _POS),
                "cg": ("vec3", "m", _ANY)},
    "feet": {"positions": ("vec3list", "m", _ANY), "k_normal": ("num", "N/m", _POS),
             "c_normal": ("num", "N s/m", _NONNEG), "mu_static": ("num", "-", _NONNEG),
             "mu_kinetic": ("num", "-", _NONNEG), "bristle_stiffness": ("num", "1/m", _POS),
             "bristle_damping": ("num", "s/m", _NONNEG), "stribeck_velocity": ("num", "m/s", _POS),
             "breakaway_fraction": ("num", "-", _NONNEG)},
    "tub": {"mass": ("num", "kg", _POS), "inertia": ("vec3", "kg m^2", _POS), "cg": ("vec3", "m", _ANY)},
    "drum": {"mass": ("num", "kg", _POS), "inertia": ("vec3", "kg m^2", _POS), "radius": ("num", "m", _POS),
             "cg": ("vec3", "m", _ANY)},
    "bearings": {"front_z": ("num", "m", _ANY), "rear_z": ("num", "m", _ANY),
                 "radial_stiffness": ("num", "N/m", _POS), "damping_ratio": ("num", "-", _NONNEG)},
    "unbalance": {"mass": ("numorlist", "kg", _NONNEG), "radius": ("numorlist", "m", _NONNEG),
                  "z": ("numorlist", "m", _ANY), "angle": ("numorlist", "rad", _ANY)},
    "springs": {"stiffness": ("num", "N/m", _POS), "free_length": ("num", "m", _POS),
                "cabinet_nodes": ("vec3list", "m", _ANY), "tub_nodes": ("vec3list", "m", _ANY)},
    "dampers": {"cabinet_nodes": ("vec3list", "m", _ANY), "tub_nodes": ("vec3list", "m", _ANY),
                "model": ("str", "", ("boucwen", "linear")), "force_scale": ("num", "-", _POS),
                "linear_damping": ("num", "N s/m", _NONNEG)},
    "command": {"v_min": ("num", "V", _NONNEG), "v_max": ("num", "V", _NONNEG)},
    "spin_profile": {"t": ("numlist", "s", _NONNEG), "rpm": ("numlist", "rpm", _NONNEG)},
    "contact": {"stiffness": ("num", "N/m^exponent", _POS), "exponent": ("num", "-", _POS),
                "hc_alpha": ("num", "s/m", _NONNEG), "friction": ("num", "-", _NONNEG),
                "tub_cabinet_clearance": ("num", "m", _POS), "tub_cabinet_z": ("numlist", "m", _ANY),
                "tub_cabinet_axial_clearance": ("num", "m", _POS),
                "tub_drum_clearance": ("num", "m", _POS), "tub_drum_z": ("num", "m", _ANY)},
}
OPTIONAL = {("unbalance", "angle"): 0.0, ("feet", "breakaway_fraction"): 0.5, ("dampers", "model"): "boucwen", ("dampers", "force_scale"): 1.0,
            ("dampers", "linear_damping"): 0.0, ("contact", "tub_cabinet_axial_clearance"): 0.02}


@dataclass(frozen=True)
class MachineConfig:
    """A validated washing machine; see the shipped ``data/reference-machine.toml`` for every field.

    All arrays are float64 in SI units ([m], [kg], [kg m^2], [N/m], [N s/m], [s], [rpm], [rad], [V]) in the
    machine frame described in the module docstring. Build it with :meth:`from_toml` or :meth:`reference`,
    and derive variants with :meth:`replace` (``cfg.replace("feet", mu_static=0.0)``).
    """

    sections: dict
    source: str = "<memory>"

    def __post_init__(self):
        checked = {name: _check_section(self.sections, name, self.source) for name in SCHEMA}
        unknown = set(self.sections) - set(SCHEMA)
        if unknown:
            raise InputError(f"unknown section; allowed: {', '.join(SCHEMA)}", source=self.source,
                             field=sorted(unknown)[0])
        object.__setattr__(self, "sections", checked)
        _check_consistency(self)

    def __getitem__(self, section) -> dict:
        return self.sections[section]

    @classmethod
    def from_toml(cls, path) -> "MachineConfig":
        """Read and validate a machine file; raises :class:`InputError` naming the file, field and range."""
        return cls(read_toml(path), source=str(path))

    @classmethod
    def reference(cls) -> "MachineConfig":
        """The shipped reference front-loader (``data/reference-machine.toml``)."""
        return cls.from_toml(REFERENCE_MACHINE)

    def replace(self, section, **values) -> "MachineConfig":
        """A copy with some keys of one section changed, validated again."""
        sections = {k: dict(v) for k, v in self.sections.items()}
        sections[section].update(values)
        return MachineConfig(sections, source=self.source)

    @property
    def n_dampers(self) -> int:
        return len(self["dampers"]["cabinet_nodes"])

    @property
    def total_mass(self) -> float:
        """Mass of case, tub, drum and unbalance [kg]."""
        return (self["cabinet"]["mass"] + self["tub"]["mass"] + self["drum"]["mass"]
                + float(np.sum(self["unbalance"]["mass"])))

    def spin_rpm(self, t):
        """Drum speed [rpm] at times ``t`` [s] (piecewise linear, constant after the last point)."""
        sp = self["spin_profile"]
        return np.interp(t, sp["t"], sp["rpm"])


def _check_section(data, name, source):
    if name not in data:
        raise InputError(f"missing section [{name}] (keys: {', '.join(SCHEMA[name])})", source=source, field=name)
    table = data[name]
    if not isinstance(table, dict):
        raise InputError("must be a table", source=source, field=name)
    extra = set(table) - set(SCHEMA[name])
    if extra:
        raise InputError(f"unknown key; allowed in [{name}]: {', '.join(SCHEMA[name])}", source=source,
                         field=f"{name}.{sorted(extra)[0]}")
    out = {}
    for key, (kind, unit, check) in SCHEMA[name].items():
        field = f"{name}.{key}"
        if key not in table:
            if (name, key) in OPTIONAL:
                value = OPTIONAL[(name, key)]
            else:
                raise InputError(f"missing key [{unit}]", source=source, field=field)
        else:
            value = table[key]
        out[key] = _check_value(value, kind, unit, check, source, field)
    return out


def _check_value(value, kind, unit, check, source, field):
    if kind == "str":
        if value not in check:
            raise InputError(f"must be one of {', '.join(repr(c) for c in check)}, got {value!r}", source=source,
                             field=field)
        return value
    shape = {"num": (), "vec3": (3,), "vec3list": (-1, 3), "numlist": (-1,), "numorlist": None}[kind]
    if isinstance(value, (bool, str)) or (isinstance(value, numbers.Real) and shape not in ((), None)):
        raise InputError(f"must be {_describe(kind)} [{unit}], got {value!r}", source=source, field=field)
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"must be {_describe(kind)} [{unit}], got {value!r}", source=source, field=field) from None
    ok_shape = (arr.ndim == 0 if shape == () else arr.ndim <= 1 if shape is None
                else arr.ndim == len(shape) and all(s in (-1, n) for s, n in zip(shape, arr.shape)))
    if not ok_shape or (arr.ndim > 0 and arr.size == 0):
        raise InputError(f"must be {_describe(kind)} [{unit}], got {value!r}", source=source, field=field)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"must be finite [{unit}], got {value!r}", source=source, field=field)
    if check == _POS and not np.all(arr > 0):
        raise InputError(f"must be > 0 {unit}, got {value!r}", source=source, field=field)
    if check == _NONNEG and not np.all(arr >= 0):
        raise InputError(f"must be >= 0 {unit}, got {value!r}", source=source, field=field)
    return float(arr) if arr.ndim == 0 else arr


def _describe(kind):
    return {"num": "a number", "vec3": "a list of 3 numbers", "vec3list": "a list of [x, y, z] points",
            "numlist": "a non-empty list of numbers", "numorlist": "a number or a list of numbers"}[kind]


def _check_consistency(cfg: MachineConfig):
    src = cfg.source
    sp = cfg["spin_profile"]
    if sp["t"].shape != sp["rpm"].shape:
        raise InputError(f"must have as many entries as spin_profile.t ({sp['t'].size}), got {sp['rpm'].size}",
                         source=src, field="spin_profile.rpm")
    if sp["t"][0] != 0.0:
        raise InputError(f"must start at 0 s, got {sp['t'][0]!r}", source=src, field="spin_profile.t")
    steps = np.diff(sp["t"])
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0)) + 1
        raise InputError(f"times must be strictly increasing [s]; entry {i} ({sp['t'][i]!r} s) is not after "
                         f"entry {i - 1} ({sp['t'][i - 1]!r} s)", source=src, field="spin_profile.t")
    for section in ("springs", "dampers"):
        a, b = cfg[section]["cabinet_nodes"], cfg[section]["tub_nodes"]
        if a.shape != b.shape:
            raise InputError(f"must have as many nodes as {section}.cabinet_nodes ({len(a)}), got {len(b)}",
                             source=src, field=f"{section}.tub_nodes")
        lengths = np.linalg.norm(b - a, axis=1)
        if np.any(lengths < 1e-3):
            raise InputError("cabinet and tub nodes must be at least 1 mm apart", source=src,
                             field=f"{section}.tub_nodes")
    installed = np.linalg.norm(cfg["springs"]["tub_nodes"] - cfg["springs"]["cabinet_nodes"], axis=1)
    free = cfg["springs"]["free_length"]
    if np.any(installed <= free):
        i = int(np.argmax(installed <= free))
        raise InputError(f"must be shorter than the installed length of every spring (spring {i}: "
                         f"{installed[i]:.4g} m), or the tension spring would push; got {free!r} m", source=src,
                         field="springs.free_length")
    ub = cfg["unbalance"]
    n = max(np.size(ub[k]) for k in ub)
    for k in ub:
        if np.size(ub[k]) not in (1, n):
            raise InputError(f"must have 1 or {n} entries like the other unbalance keys, got {np.size(ub[k])}",
                             source=src, field=f"unbalance.{k}")
    if np.any(np.broadcast_to(ub["radius"], (n,)) > cfg["drum"]["radius"]):
        raise InputError(f"must be <= drum.radius = {cfg['drum']['radius']:g} m", source=src, field="unbalance.radius")
    if abs(cfg["drum"]["cg"][0]) > 0 or abs(cfg["drum"]["cg"][1]) > 0:
        raise InputError("the drum's centre of mass must lie on its axis (x = y = 0) [m]", source=src, field="drum.cg")
    dr, ti = cfg["drum"]["inertia"], cfg["tub"]["inertia"]
    if dr[0] != dr[1]:
        raise InputError("the drum must be axisymmetric: the two transverse inertias must be equal [kg m^2]",
                         source=src, field="drum.inertia")
    for name, inertia in (("cabinet", cfg["cabinet"]["inertia"]), ("tub", ti), ("drum", dr)):
        a, b, c = inertia
        if a + b < c or b + c < a or a + c < b:
            raise InputError("principal inertias must satisfy the triangle inequality [kg m^2]", source=src,
                             field=f"{name}.inertia")
    if cfg["feet"]["mu_kinetic"] > cfg["feet"]["mu_static"]:
        raise InputError(f"must be <= feet.mu_static = {cfg['feet']['mu_static']:g}", source=src,
                         field="feet.mu_kinetic")
    if not cfg["feet"]["breakaway_fraction"] < 1.0:
        raise InputError(f"must be in [0, 1), got {cfg['feet']['breakaway_fraction']!r}", source=src,
                         field="feet.breakaway_fraction")
    if not cfg["command"]["v_max"] > cfg["command"]["v_min"]:
        raise InputError(f"must be > command.v_min = {cfg['command']['v_min']:g} V", source=src, field="command.v_max")
    if cfg["bearings"]["front_z"] == cfg["bearings"]["rear_z"]:
        raise InputError("front and rear bearings must be at different axial positions [m]", source=src,
                         field="bearings.front_z")


def unbalance_masses(cfg: MachineConfig) -> np.ndarray:
    """The unbalance point masses as rows (mass [kg], radius [m], angle [rad], z [m]) in the drum frame."""
    ub = cfg["unbalance"]
    n = max(np.size(ub[k]) for k in ub)
    return np.column_stack([np.broadcast_to(np.asarray(ub[k], float), (n,)) for k in ("mass", "radius", "angle", "z")])


def with_unbalance(cfg: MachineConfig, mass, radius=None, z=None) -> MachineConfig:
    """A copy with one unbalance mass [kg] (radius [m] and axial position z [m] kept unless given)."""
    ub = cfg["unbalance"]
    return cfg.replace("unbalance", mass=float(mass), radius=float(np.atleast_1d(ub["radius"])[0] if radius is None
                                                                  else radius),
                       z=float(np.atleast_1d(ub["z"])[0] if z is None else z), angle=0.0)


__all__ = ["MachineConfig", "REFERENCE_MACHINE", "SCHEMA", "unbalance_masses", "with_unbalance"]
