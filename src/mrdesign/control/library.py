"""Controllers by name, with their gains from a TOML file (default: the shipped ``data/gains.toml``)."""

from __future__ import annotations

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


def make_controller(name: str, gains_file=None, limits: Limits = Limits()):
    """The controller ``name`` (one of :data:`NAMES`) with the gains of its section in ``gains_file``.

    ``off`` and ``on`` are the passive commands v_min and v_max.
    """
    if name == "off":
        return Passive(limits.v_min, limits)
    if name == "on":
        return Passive(limits.v_max, limits)
    if name not in _CLASSES:
        raise InputError(f"unknown controller; allowed: {', '.join(NAMES)}", source="command line",
                         field="--controller")
    path = Path(gains_file) if gains_file else DEFAULT_GAINS
    gains = read_toml(path)
    if name not in gains:
        raise InputError(f"no [{name}] section", source=str(path), field=name)
    try:
        controller = _CLASSES[name](**gains[name], limits=limits)
    except TypeError as exc:
        raise InputError(f"bad gains: {exc}", source=str(path), field=name) from None
    controller.name = name
    return controller


__all__ = ["NAMES", "V_MAX", "make_controller"]
