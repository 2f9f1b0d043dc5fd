"""Controllers by name, with their gains from a TOML file (default: the shipped ``data/gains.toml``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..integrity import StrPath
from ..io import read_toml
from ..schema import OMIT, AnyTable, Choice, Field, Number, Problems, check_table
from .controllers import (
    SIGNALS,
    V_MAX,
    Controller,
    Limits,
    Passive,
    PIDVoltage,
    PIForceClippedOptimal,
    Skyhook,
    SpeedScheduled,
    VibrationScheduled,
)

DEFAULT_GAINS = Path(__file__).parent / "data" / "gains.toml"

_CLASSES: dict[str, type[Controller]] = {
    "pi": PIDVoltage,
    "pid": PIDVoltage,
    "pi-force": PIForceClippedOptimal,
    "skyhook": Skyhook,
    "skyhook-continuous": Skyhook,
    "speed-scheduled": SpeedScheduled,
    "vibration-scheduled": VibrationScheduled,
}
NAMES = ("off", "on") + tuple(_CLASSES)


_T_MIN = 1e-5
"""Shortest time constant of a controller [s]: one sample at the fastest control rate (1e5 Hz); a shorter one has no
effect but through a typo."""


def _gain(unit: str, high: float, low: float = 0.0, low_open: bool = False, shape: str = "scalar") -> Number:
    return Number(unit, low=low, high=high, low_open=low_open, shape=shape, default=OMIT)


_PID: dict[str, Field] = {
    "kp": _gain("V/unit", 1e8),
    "ki": _gain("V/(unit s)", 1e10),
    "kd": _gain("V s/unit", 1e8),
    "signal": Choice(options=SIGNALS, default=OMIT),
    "setpoint": _gain("unit", 10.0),
    "derivative_filter_s": _gain("s", 100.0, low=_T_MIN),
}
_SKYHOOK: dict[str, Field] = {
    "mode": Choice(options=("on-off", "continuous"), default=OMIT),
    "gain": _gain("V s/m", 1e8, low_open=True),
}
GAINS_SCHEMA: dict[str, dict[str, Field]] = {
    "pi": _PID,
    "pid": _PID,
    "pi-force": {
        "kp": _gain("N s/m", 1e9),
        "ki": _gain("N/m", 1e10),
        "signal": Choice(options=SIGNALS, default=OMIT),
        "leak_s": _gain("s", 1e4, low=_T_MIN),
        "integral_limit": _gain("unit s", 1e3, low_open=True),
    },
    "skyhook": _SKYHOOK,
    "skyhook-continuous": _SKYHOOK,
    "speed-scheduled": {
        "band_rpm": Number("rpm", low=0, high=1e5, shape="list", max_length=2, default=OMIT),
        "v_in": _gain("V", 1000.0),
        "v_out": _gain("V", 1000.0),
        "hysteresis_rpm": _gain("rpm", 1e4),
    },
    "vibration-scheduled": {
        "threshold_m": _gain("m", 1.0, low_open=True),
        "v_in": _gain("V", 1000.0),
        "v_out": _gain("V", 1000.0),
        "decay_s": _gain("s", 1e4, low=_T_MIN),
        "release": Number("-", low=0, high=1, low_open=True, default=OMIT),
    },
}
"""Controller section -> key -> `Field`: the keys, units and ranges of a gains file
(a missing key takes the controller's default)."""


def read_gains(path: StrPath) -> dict[str, dict[str, Any]]:
    """Read and check a gains file (`check_gains`)."""
    return check_gains(read_toml(path), str(path))


def check_gains(data: object, source: str = "gains") -> dict[str, dict[str, Any]]:
    """Check gains: every section a controller name, every gain of its type and range (`GAINS_SCHEMA`).

    Returns ``{section: {key: value}}``, lists as lists; raises one `InputError` with every problem.
    """
    problems = Problems(source)
    sections = check_table(data, {name: AnyTable(default=OMIT) for name in GAINS_SCHEMA}, problems)
    gains: dict[str, dict[str, Any]] = {}
    for name, table in sections.items():
        values = check_table(table, GAINS_SCHEMA[name], problems, section=name)
        gains[name] = {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in values.items()}
        band = gains[name].get("band_rpm")
        if band is not None and (len(band) != 2 or not band[0] < band[1]):
            problems.add(f"{name}.band_rpm", f"must be [low, high] with 0 <= low < high [rpm], got {band!r}")
    problems.raise_if_any()
    return gains


def make_controller(
    name: str, gains: StrPath | Mapping[str, Any] | None = None, limits: Limits = Limits()
) -> Controller:
    """The controller ``name`` (one of `NAMES`) with the gains of its section in ``gains``.

    Parameters
    ----------
    name : str
        A controller name; ``off`` and ``on`` are the passive commands v_min and v_max [V].
    gains : path or mapping, optional
        A gains TOML file, or its content as ``{controller name: {gain: value}}`` (SI units, as in the
        shipped ``data/gains.toml``); default the shipped file.
    limits : Limits
        Command range [V] and sample period [s].
    """
    if name == "off":
        return Passive(limits.v_min, limits)
    if name == "on":
        return Passive(limits.v_max, limits)
    if name not in _CLASSES:
        raise InputError(f"unknown controller {name!r}; allowed: {', '.join(NAMES)}", field="controller")
    if isinstance(gains, Mapping):
        source, checked = "gains", check_gains(gains)
    else:
        path = Path(gains) if gains else DEFAULT_GAINS
        source, checked = str(path), read_gains(path)
    if not isinstance(checked.get(name), Mapping):
        raise InputError(f"no [{name}] section", source=source, field=name)
    try:
        controller = _CLASSES[name](**checked[name], limits=limits)
    except TypeError as exc:
        raise InputError(f"bad gains: {exc}", source=source, field=name) from None
    controller.name = name
    return controller


__all__ = ["GAINS_SCHEMA", "NAMES", "V_MAX", "check_gains", "make_controller", "read_gains"]
