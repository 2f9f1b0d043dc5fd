"""Controllers by name, with their gains from a TOML file (default: the shipped ``data/gains.toml``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from ..errors import InputError
from ..io import read_toml
from .controllers import (V_MAX, Limits, Passive, PIDVoltage, PIForceClippedOptimal, Skyhook, SpeedScheduled,
                          VibrationScheduled)

DEFAULT_GAINS = Path(__file__).parent / "data" / "gains.toml"

_CLASSES = {"pi": PIDVoltage, "pid": PIDVoltage, "pi-force": PIForceClippedOptimal, "skyhook": Skyhook,
            "skyhook-continuous": Skyhook, "speed-scheduled": SpeedScheduled,
            "vibration-scheduled": VibrationScheduled}
NAMES = ("off", "on") + tuple(_CLASSES)


def make_controller(name: str, gains=None, limits: Limits = Limits()):
    """The controller ``name`` (one of :data:`NAMES`) with the gains of its section in ``gains``.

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
        source = "gains"
    else:
        path = Path(gains) if gains else DEFAULT_GAINS
        source, gains = str(path), read_toml(path)
    if not isinstance(gains.get(name), Mapping):
        raise InputError(f"no [{name}] section", source=source, field=name)
    try:
        controller = _CLASSES[name](**gains[name], limits=limits)
    except TypeError as exc:
        raise InputError(f"bad gains: {exc}", source=source, field=name) from None
    controller.name = name
    return controller


__all__ = ["NAMES", "V_MAX", "make_controller"]
