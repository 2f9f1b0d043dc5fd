"""The design chain FEM → maps → virtual tests → fit for a damper design file, cached per design.

``fitted_damper(path)`` returns the Bouc–Wen parameter file of a design, fitting it only when the cache does
not hold one for the same piston, materials, hydraulics, driver, test set and fit settings.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import warnings
from pathlib import Path

import numpy as np

from .. import __version__
from ..damper.design import DamperDesign
from ..gapfield import field_key
from ..damper.response import force_step
from ..damper.virtual_tests import virtual_test_table
from ..errors import InputError
from ..magnetics.geometry import design_path
from .identify import FitOptions
from ..integrity import file_sha256
from .testdata import validate_table
from .workflow import fit_table

log = logging.getLogger(__name__)

DEFAULT_AMPLITUDES_M = (0.015, 0.0075)
DEFAULT_FREQUENCIES_HZ = (2.5, 1.0)
DEFAULT_LEVELS = 5


def default_currents(design: DamperDesign) -> np.ndarray:
    """Five coil currents from 0 to the driver's largest [A]."""
    return np.linspace(0.0, design.driver.current_max_A, DEFAULT_LEVELS)


def design_tests(
    path, currents=None, amplitudes=DEFAULT_AMPLITUDES_M, frequencies=DEFAULT_FREQUENCIES_HZ, cache_dir=None
):
    """Virtual tests of a design file: (table, driver, source metadata for the parameter file)."""
    path = design_path(path)
    design = DamperDesign.from_toml(path)
    currents = default_currents(design) if currents is None else np.asarray(currents, dtype=float)
    table = virtual_test_table(design, currents, amplitudes, frequencies, cache_dir=cache_dir)
    materials = {}
    for part, spec in design.piston.materials.items():
        file = path.parent / str(spec)
        materials[part] = {"name": str(spec), **({"sha256": file_sha256(file)} if file.is_file() else {})}
    source = {
        "kind": "virtual tests",
        "geometry": str(path),
        "geometry_sha256": file_sha256(path),
        "materials": materials,
        "coil_resistance_ohm": design.piston.coil_resistance,
        "currents_A": [float(c) for c in currents],
        "amplitudes_m": [float(a) for a in amplitudes],
        "frequencies_Hz": [float(f) for f in frequencies],
    }
    validate_table(table, source=f"virtual tests of {path}")
    return table, design.driver, source


def fitted_damper(
    path, cache_dir, options: FitOptions = FitOptions(command="linearised", offsets="common"), progress=None
) -> Path:
    """The fitted Bouc–Wen parameter file of a design, from the cache or made now [path].

    Its command filter η comes from the damper's transient step response (:mod:`mrdesign.damper.response`),
    which the constant-command virtual tests cannot show.

    Parameters
    ----------
    path : path
        Damper design file.
    cache_dir : path
        Cache folder (FEM tables and fitted dampers).
    options : FitOptions
        Fit settings (default: linearised command, one force constant: virtual tests have no sensor offset).
    progress : callable, optional
        Called with one-line messages.
        The same messages go to the logger ``mrdesign.fit.chain`` at level INFO.
    """
    path = design_path(path)
    design = DamperDesign.from_toml(path)
    description = {
        "field": field_key(design.piston),
        "hydraulics": {k: v for k, v in dataclasses.asdict(design.hydraulics).items() if k != "source"},
        "driver": {k: v for k, v in dataclasses.asdict(design.driver).items() if k != "source"},
        "currents": default_currents(design).tolist(),
        "amplitudes": DEFAULT_AMPLITUDES_M,
        "frequencies": DEFAULT_FREQUENCIES_HZ,
        "options": dataclasses.asdict(options),
        "version": __version__,
        "command_filter": "eta from the transient step response",  # fits cached before it are not reused
    }
    key = hashlib.sha256(json.dumps(description, sort_keys=True, default=str).encode()).hexdigest()[:16]
    out = Path(cache_dir) / f"fit-{design.piston.name}-{key}" / "damper.toml"

    def say(message):  # every message is logged; the caller's callback sees it too
        log.info(message)
        if progress is not None:
            progress(message)

    if out.exists():
        say(f"fitted damper of {path} from the cache: {out}")
        return out
    table, driver, source = design_tests(path, cache_dir=cache_dir)
    say(f"response time of {path}: transient step of the driver to full current")
    options, source["command_filter"] = command_filter_from_step(design, options)
    fit_table(table, out, source, driver=driver, options=options, figures=False, progress=progress)
    return out


def command_filter_from_step(design, options: FitOptions):
    """Fit options whose command filter η is the damper's own, and the record of how it was found.

    Constant-command virtual tests cannot show the command filter: η comes from the damper's step response
    (transient magnetics, eddy currents included; :mod:`mrdesign.damper.response`), so the machine and
    its controllers see the damper's real lag.
    """
    try:
        step = force_step(design)
    except InputError as exc:
        if not str(exc.field or "").startswith("conductivity."):
            raise
        warnings.warn(f"{exc}; the command filter keeps eta = {options.eta:g} 1/s", stacklevel=2)
        return options, {"method": f"not computed ({exc.message})", "eta_per_s": options.eta}
    record = {
        "method": "first-order lag fitted to the force after a full-current step (mrdesign.damper.response)",
        "eta_per_s": step.eta_per_s,
        "rms_misfit": step.eta_residual,
        "force_t63_s": step.rise_times_s["force_t63_s"],
        "force_t90_s": step.rise_times_s["force_t90_s"],
    }
    return dataclasses.replace(options, eta=step.eta_per_s), record
