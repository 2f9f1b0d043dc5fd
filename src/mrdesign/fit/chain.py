"""The design chain FEM → maps → virtual tests → fit for a damper design, cached per design.

``fitted_damper(design, cache_dir)`` returns the design's `mrdesign.damper.fitted.FittedDamper`, fitting it
only when the cache does not hold one for the same piston, materials, hydraulics, driver, test set and fit settings.
`fit_virtual_tests` is the one identification of a design that ``mrdesign fit --geometry``, the pipeline's fit
stage and `fitted_damper` all run, with the command filter η from the design's own step response
(`command_filter_from_step`), so that every route gives the same damper for the same design and settings.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import warnings
from pathlib import Path

import numpy as np

from .. import __version__, cache
from ..damper.design import DamperDesign
from ..damper.fitted import FittedDamper
from ..gapfield import field_key
from ..damper.response import force_step
from ..damper.virtual_tests import virtual_test_table
from ..errors import InputError
from ..integrity import file_sha256
from ..io import write_json
from ..progress import as_progress
from .identify import FitOptions
from .testdata import validate_table
from .workflow import fit_table

log = logging.getLogger(__name__)

DEFAULT_AMPLITUDES_M = (0.015, 0.0075)
DEFAULT_FREQUENCIES_HZ = (2.5, 1.0)
DEFAULT_LEVELS = 5
VIRTUAL_TEST_OPTIONS = FitOptions(command="linearised", offsets="common")
"""Fit settings for virtual tests: the linearised command, one force constant (a virtual test has no sensor to
re-zero between tests); η is replaced by the design's step-response value."""


def as_design(design) -> DamperDesign:
    """A design from itself, its file or a shipped design's name."""
    return design if isinstance(design, DamperDesign) else DamperDesign.from_toml(design)


def default_currents(design: DamperDesign) -> np.ndarray:
    """Five coil currents from 0 to the driver's largest [A]."""
    return np.linspace(0.0, design.driver.current_max_A, DEFAULT_LEVELS)


def design_tests(
    design, currents=None, amplitudes=DEFAULT_AMPLITUDES_M, frequencies=DEFAULT_FREQUENCIES_HZ, cache_dir=None
):
    """Virtual tests of a design (object, file or shipped name): (table, driver, source metadata for the
    parameter file)."""
    design = as_design(design)
    origin = design.piston.source
    path = Path(origin) if origin else None
    currents = default_currents(design) if currents is None else np.asarray(currents, dtype=float)
    table = virtual_test_table(design, currents, amplitudes, frequencies, cache_dir=cache_dir)
    materials = {}
    for part, spec in design.piston.materials.items():
        file = (path.parent if path else Path(".")) / str(spec)
        materials[part] = {"name": str(spec), **({"sha256": file_sha256(file)} if file.is_file() else {})}
    source = {
        "kind": "virtual tests",
        "geometry": origin or design.piston.name,
        **({"geometry_sha256": file_sha256(path)} if path is not None and path.is_file() else {}),
        "field_key": field_key(design.piston),
        "materials": materials,
        "coil_resistance_ohm": design.piston.coil_resistance,
        "currents_A": [float(c) for c in currents],
        "amplitudes_m": [float(a) for a in amplitudes],
        "frequencies_Hz": [float(f) for f in frequencies],
    }
    table = validate_table(table, source=f"virtual tests of {origin or design.piston.name}")
    return table, design.driver, source


def fit_virtual_tests(
    design,
    out,
    currents=None,
    amplitudes=DEFAULT_AMPLITUDES_M,
    frequencies=DEFAULT_FREQUENCIES_HZ,
    options: FitOptions = VIRTUAL_TEST_OPTIONS,
    eta_per_s: float | None = None,
    cache_dir=None,
    figures: bool = True,
    progress=None,
    step_cache_dir=None,
    **fit_settings,
):
    """The identification of a design from its virtual tests, written to ``out`` (`fit_table`).

    Parameters
    ----------
    design : DamperDesign, path or str
        The design, its file or a shipped design's name.
    out : path
        Parameter file to write; the summary and figures go beside it.
    currents, amplitudes, frequencies : array_like, optional
        The virtual tests: coil currents [A] (default five from 0 to the driver's largest), amplitudes [m] and
        frequencies [Hz].
    options : FitOptions
        Fit settings (default `VIRTUAL_TEST_OPTIONS`); their η is replaced as below.
    eta_per_s : float, optional
        A stated command filter η [1/s]; default (None) the design's step response (`command_filter_from_step`).
    cache_dir : path, optional
        FEM cache folder.
    step_cache_dir : path, optional
        Where the step response's record is kept (`command_filter_from_step`; None: computed every time).
    figures : bool
        Draw the overlay figures.
    progress : Progress or callable, optional
        See `mrdesign.progress`.
    **fit_settings
        Further arguments of `mrdesign.fit.workflow.fit_table` (``holdout``, ``motion``, ``warnings``).

    Returns
    -------
    result, metadata, files
        As `fit_table`; ``metadata["source"]["command_filter"]`` records where η came from.
    """
    design = as_design(design)
    given, progress = progress, as_progress(progress)
    # fit_table's identification reports through a message callable: a Progress object gives it its notes
    legacy = given if given is None or callable(given) else progress.note
    table, driver, source = design_tests(design, currents, amplitudes, frequencies, cache_dir=cache_dir)
    progress.note(f"virtual tests: {table['test'].nunique()} tests of {source['geometry']}")
    if eta_per_s is None:
        progress.note(f"response time of {source['geometry']}: transient step of the driver to full current")
        options, source["command_filter"] = command_filter_from_step(design, options, step_cache_dir)
    else:
        options = dataclasses.replace(options, eta=float(eta_per_s))
        source["command_filter"] = {"method": "stated", "eta_per_s": float(eta_per_s)}
    return fit_table(
        table, out, source, driver=driver, options=options, figures=figures, progress=legacy, **fit_settings
    )


def fit_key(design: DamperDesign, options: FitOptions = VIRTUAL_TEST_OPTIONS) -> str:
    """The cache key of a design's default fit: piston field, conductivities, hydraulics, driver, test set, settings,
    version [-]."""
    description = {
        "field": field_key(design.piston),
        "conductivity": dict(getattr(design.piston, "conductivity", {}) or {}),
        "hydraulics": {k: v for k, v in dataclasses.asdict(design.hydraulics).items() if k != "source"},
        "driver": {k: v for k, v in dataclasses.asdict(design.driver).items() if k != "source"},
        "currents": default_currents(design).tolist(),
        "amplitudes": DEFAULT_AMPLITUDES_M,
        "frequencies": DEFAULT_FREQUENCIES_HZ,
        "options": dataclasses.asdict(options),
        "version": __version__,
        "command_filter": "eta from the transient step response",  # fits cached before it are not reused
    }
    return cache.key(description)


def fitted_damper(design, cache_dir, options: FitOptions = VIRTUAL_TEST_OPTIONS, progress=None) -> FittedDamper:
    """The fitted damper of a design, from the cache or made now.

    Its command filter η comes from the damper's transient step response (`mrdesign.damper.response`),
    which the constant-command virtual tests cannot show. A fit made now and one read from the cache are the same
    object: both are read from the cached parameter file.

    Parameters
    ----------
    design : DamperDesign, path or str
        The design, its file or a shipped design's name (the cache is keyed on the content, not the file).
    cache_dir : path
        Cache folder (FEM tables and fitted dampers).
    options : FitOptions
        Fit settings (default `VIRTUAL_TEST_OPTIONS`).
    progress : Progress or callable, optional
        See `mrdesign.progress`; the same notes go to the logger ``mrdesign.fit.chain`` at level INFO.

    Returns
    -------
    FittedDamper
        Parameters, the design's driver (with the linearising calibration) and coil resistance, the fit's metadata.
    """
    design = as_design(design)
    name = design.piston.source or design.piston.name
    out = Path(cache_dir) / f"fit-{design.piston.name}-{fit_key(design, options)}" / "damper.toml"

    if out.exists():
        as_progress(progress).note(f"fitted damper of {name} from the cache: {out}")  # logged as well
    else:
        fit_virtual_tests(
            design,
            out,
            options=options,
            cache_dir=cache_dir,
            figures=False,
            progress=progress,
            step_cache_dir=cache_dir,
        )
    return FittedDamper.from_toml(out)


def step_key(design: DamperDesign) -> str:
    """The cache key of a design's step response: piston field and conductivities, hydraulics, driver, version [-]."""
    description = {
        "field": field_key(design.piston),
        "conductivity": dict(getattr(design.piston, "conductivity", {}) or {}),
        "hydraulics": {k: v for k, v in dataclasses.asdict(design.hydraulics).items() if k != "source"},
        "driver": {k: v for k, v in dataclasses.asdict(design.driver).items() if k != "source"},
        "version": __version__,
    }
    return cache.key(description)


def command_filter_from_step(design, options: FitOptions, cache_dir=None):
    """Fit options whose command filter η is the damper's own, and the record of how it was found.

    Constant-command virtual tests cannot show the command filter: η comes from the damper's step response
    (transient magnetics, eddy currents included; `mrdesign.damper.response`), so the machine and
    its controllers see the damper's real lag. With ``cache_dir`` the record is kept there (``step-<name>-<key>.json``,
    keyed by `step_key`): the transient costs tens of seconds, and a refit of the same damper needs it again.
    """
    cached = None if cache_dir is None else Path(cache_dir) / f"step-{design.piston.name}-{step_key(design)}.json"
    if cached is not None and cached.is_file():
        try:
            record = json.loads(cached.read_text())
            return dataclasses.replace(options, eta=float(record["eta_per_s"])), record
        except (OSError, ValueError, KeyError, TypeError):
            pass  # a damaged record is computed again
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
    if cached is not None:
        write_json(cached, record)
    return dataclasses.replace(options, eta=step.eta_per_s), record
