"""A fitted damper: the object every stage after the fit passes on (machine, comparison, tuner, sweeps, chain).

A `FittedDamper` holds what the washing machine and its energy bookkeeping need of one damper — the
Bouc–Wen parameters (their model form named), the current driver that turns the command voltage into coil
current, the coil's resistance — and where it came from. It is read from and written to the parameter file
(``[parameters]``, ``[command]``, ``[metadata]``), which stays the exchange format with the user, but stages hand
the object to each other, never a path.

References
----------
B.F. Spencer Jr., S.J. Dyke, M.K. Sain, J.D. Carlson, "Phenomenological model for magnetorheological
dampers", J. Eng. Mech. 123(3) (1997) 230-238 (the model form ``spencer1997``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ..errors import InputError
from ..integrity import StrPath
from ..io import parse_toml, read_toml, toml_text, write_text
from .boucwen import FIELDS, MODEL_FIELDS, BoucWenParameters
from .electrics import COMMAND_MAX_V, CurrentDriver

MODEL_FORMS = ("spencer1997",)
"""Model forms a parameter file can declare (``[metadata] model``); the compiled kernels simulate each."""

RD1005_COIL_OHM = 5.0
"""Coil resistance of the Spencer et al. 1997 damper (LORD RD-1005-3 bulletin, ambient) [Ω]."""

RD1005_NOTE = "RD-1005-3 coil (5 ohm) and a 2 A at 2.25 V driver (LORD bulletin)"


@dataclass(frozen=True)
class FittedDamper:
    """One damper as the machine sees it.

    Parameters
    ----------
    parameters : BoucWenParameters
        The modified Bouc–Wen model (SI units; command range v_min…v_max [V]).
    driver : CurrentDriver
        Command voltage → coil current (with the linearising calibration of a fit from a design).
    coil_resistance_ohm : float
        The coil's resistance [Ω], for the coil energy i²R.
    model : str
        Model form of `MODEL_FORMS` (``spencer1997``).
    provenance : mapping
        What made it: the fit's ``[metadata]`` (source and hashes, NRMSE, warnings, intervals), read-only.
    electrics_source : str
        Where the driver and the coil resistance come from, in words (for reports).
    file : str or None
        The parameter file it was read from, if any (a record; not compared).
    """

    parameters: BoucWenParameters
    driver: CurrentDriver = CurrentDriver()
    coil_resistance_ohm: float = RD1005_COIL_OHM
    model: str = "spencer1997"
    provenance: Mapping[str, Any] = field(default_factory=dict)
    electrics_source: str = RD1005_NOTE
    file: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.parameters, BoucWenParameters):
            raise InputError(f"must be BoucWenParameters, got {type(self.parameters).__name__}", field="parameters")
        if self.model not in MODEL_FORMS:
            raise InputError(f"must be one of {', '.join(MODEL_FORMS)}, got {self.model!r}", field="model")
        r = self.coil_resistance_ohm
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not 0 < r < 1e4:
            raise InputError(f"must be a number in (0, 1e4) ohm, got {r!r}", field="coil_resistance_ohm")
        object.__setattr__(self, "coil_resistance_ohm", float(r))
        object.__setattr__(self, "provenance", MappingProxyType(dict(self.provenance)))

    # --- construction ------------------------------------------------------------------------------------

    @classmethod
    def from_toml(cls, path: StrPath) -> FittedDamper:
        """Read a parameter file; driver and coil from its ``[metadata]`` (written by ``mrdesign fit`` and
        `to_toml`), else the RD-1005-3's (2 A at 2.25 V, 5 Ω: the shipped Spencer et al. 1997 damper)."""
        path = Path(path)
        return dataclasses.replace(cls.from_dict(read_toml(path), str(path)), file=str(path))

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "parameters") -> FittedDamper:
        """A fitted damper from a parameter file's contents (nested dictionaries, as `from_toml` reads them);
        ``source`` names them in messages and in `electrics_source`."""
        parameters = BoucWenParameters.from_dict(data, source)
        meta = data.get("metadata", {})
        return cls.recorded(parameters, meta if isinstance(meta, dict) else {}, source)

    @classmethod
    def recorded(cls, parameters: BoucWenParameters, meta: Mapping[str, Any], source: str = "fit") -> FittedDamper:
        """The fitted damper of ``parameters`` and the ``[metadata]`` of their fit (the provenance): model form,
        driver and coil as recorded there, else the RD-1005-3's."""
        model = meta.get("model", "spencer1997")
        if model not in MODEL_FORMS:
            raise InputError(
                f"must be one of {', '.join(MODEL_FORMS)}, got {model!r}", source=source, field="metadata.model"
            )
        info, origin = meta.get("driver", {}), meta.get("source", {})
        info = info if isinstance(info, dict) else {}
        origin = origin if isinstance(origin, dict) else {}
        driver, coil, note = CurrentDriver(), RD1005_COIL_OHM, RD1005_NOTE
        if "current_max_A" in info:  # the driver the tests were commanded through (a fit records it)
            try:
                driver = CurrentDriver(
                    current_max_A=info["current_max_A"],
                    v_min=info.get("v_min_V", 0.0),
                    v_max=info.get("v_max_V", COMMAND_MAX_V),
                    calibration_V=tuple(info.get("calibration_V", ())),
                    calibration_A=tuple(info.get("calibration_A", ())),
                    source=f"{source} [metadata.driver]",
                )
            except (TypeError, ValueError) as exc:
                raise InputError(f"not a driver record ({exc})", source=source, field="metadata.driver") from None
            note = f"driver recorded in {source}, the RD-1005-3's 5 ohm coil"
        if "coil_resistance_ohm" in origin:  # a fit of a design's virtual tests records its coil
            coil = origin["coil_resistance_ohm"]
            note = f"coil and driver recorded in {source}" if "current_max_A" in info else f"coil recorded in {source}"
        return cls(parameters, driver, coil, model=model, provenance=meta, electrics_source=note)

    @classmethod
    def from_text(cls, text: str, source: str = "parameters") -> FittedDamper:
        """A fitted damper from the text of a parameter file (`toml_text`)."""
        data = parse_toml(text, source)
        return cls.from_dict(data, source)

    @classmethod
    def thesis(cls) -> FittedDamper:
        """Spencer et al. (1997)'s published damper with the RD-1005-3's driver and coil."""
        return cls(BoucWenParameters.thesis())

    @classmethod
    def of(cls, spec: FittedDamper | BoucWenParameters | StrPath | None) -> FittedDamper | None:
        """A fitted damper from itself, bare `BoucWenParameters` (RD-1005-3 electrics), a parameter file,
        or None (None: the machine file's damper).

        This is where a user's file becomes the object: stages after it take the object, never the path."""
        if spec is None or isinstance(spec, cls):
            return spec
        if isinstance(spec, BoucWenParameters):
            return cls(spec)
        if isinstance(spec, (str, Path)):
            return cls.from_toml(spec)
        raise InputError(
            f"must be a FittedDamper, BoucWenParameters, a parameter file or None, got {type(spec).__name__}",
            field="damper",
        )

    def replace(self, **changes: Any) -> FittedDamper:
        """A copy with some fields changed (``parameters=p.replace(...)`` to change the model)."""
        return dataclasses.replace(self, **changes)

    def __reduce__(
        self,
    ) -> tuple[Any, ...]:  # the read-only provenance is a mapping proxy, which pickle cannot copy (process pools)
        return (
            _rebuild,
            (
                self.parameters,
                self.driver,
                self.coil_resistance_ohm,
                self.model,
                dict(self.provenance),
                self.electrics_source,
                self.file,
            ),
        )

    # --- the parameter file ------------------------------------------------------------------------------

    def metadata(self) -> dict[str, Any]:
        """The ``[metadata]`` table of the parameter file: the provenance, the model form, and the driver and the coil
        (each written when it is not the RD-1005-3's or the provenance records it), so that `from_toml` reads
        back the same electrics."""
        meta = dict(self.provenance)
        meta["model"] = self.model
        d = self.driver
        if "driver" in meta or d != CurrentDriver(source=d.source):
            calibration = {"calibration_V": list(d.calibration_V), "calibration_A": list(d.calibration_A)}
            meta["driver"] = {
                **meta.get("driver", {}),
                "current_max_A": d.current_max_A,
                "v_min_V": d.v_min,
                "v_max_V": d.v_max,
                **(calibration if d.calibration_V else {}),
            }
        origin = meta.get("source", {})
        if self.coil_resistance_ohm != RD1005_COIL_OHM or (
            isinstance(origin, dict) and "coil_resistance_ohm" in origin
        ):
            meta["source"] = {**origin, "coil_resistance_ohm": self.coil_resistance_ohm}
        return meta

    def toml_text(self) -> str:
        """The parameter file: ``[parameters]`` with each value's unit, ``[command]`` and ``[metadata]``
        (`metadata`); the one writer of parameter files (``mrdesign fit`` writes through it).

        The accumulator is written as its stiffness k1 and preload f0 = k1·x0, the combination tests identify
        (x0 = f0/k1 alone is meaningless when k1 is poorly identified).
        """
        p = self.parameters.to_dict()
        f0 = p["k1"] * p["x0"]
        poor = self.provenance.get("poorly_identifiable", [])
        k1_poor = any(str(item).startswith("k1:") for item in poor) if isinstance(poor, (list, tuple)) else False
        made = "identified by mrdesign fit" if "nrmse" in self.provenance else "written by mrdesign"
        lines = [
            "# Modified Bouc-Wen damper model (Spencer et al., J. Eng. Mech. 123(3) (1997) 230-238),",
            f"# {made}. Units: SI (see the comment on each value).",
        ]
        lag = self.provenance.get("motion_lag_s", 0.0)
        if isinstance(lag, (int, float)) and lag:  # a property of the records, not of the damper: said first
            lines += [
                f"# The records' motion channels lagged their force and command by {1e3 * lag:.4g} ms ([metadata]",
                "# motion_lag_s), a delay of their signal conditioning, removed before the fit: these parameters",
                "# describe the damper. A check of them against those records drives the model with x(t + motion_lag_s).",
            ]
        lines += ["", "[parameters]"]
        for k in MODEL_FIELDS:
            if k == "x0":
                lines.append(
                    f"f0 = {f0!r}  # N, accumulator preload k1*x0 (the force at x = 0 is -f0); x0 = f0/k1 = "
                    f"{p['x0']:.6g} m" + (" (k1 poorly identified: x0 alone means nothing)" if k1_poor else "")
                )
            elif k in p:  # an optional field at its default (no slew limit) is left out
                lines.append(f"{k} = {p[k]!r}  # {FIELDS[k][0]}")
        lines += ["", "[command]", f"v_min = {p['v_min']!r}  # V", f"v_max = {p['v_max']!r}  # V"]
        lines += ["", toml_text({"metadata": self.metadata()}).rstrip("\n")]
        return "\n".join(lines) + "\n"

    def to_toml(self, path: StrPath) -> Path:
        """Write the parameter file (`toml_text`) atomically; return its path."""
        return write_text(path, self.toml_text())

    # --- what reports read ------------------------------------------------------------------------------

    @property
    def warnings(self) -> list[str]:
        """The fit's warnings recorded in the provenance (empty for a published set)."""
        return list(self.provenance.get("warnings", []))


def _rebuild(
    parameters: BoucWenParameters,
    driver: CurrentDriver,
    coil_resistance_ohm: float,
    model: str,
    provenance: Mapping[str, Any],
    electrics_source: str,
    file: str | None = None,
) -> FittedDamper:
    return FittedDamper(parameters, driver, coil_resistance_ohm, model, provenance, electrics_source, file)
