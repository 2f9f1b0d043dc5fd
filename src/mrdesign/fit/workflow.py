"""One identification from a test table to its files: records, fit, parameter file, summary, figures."""

from __future__ import annotations

from pathlib import Path

from ..damper.boucwen import N_RANGE
from ..io import write_text
from ..quality import fit_warnings
from ..schema import Choice, Number, check_values
from .identify import FitOptions, identify, split_holdout
from .plots import plot_all_levels
from .report import fit_metadata, format_summary, summary, write_parameter_file, write_summary
from .testdata import default_driver, table_hash, records_from_table


FIT_OPTIONS = {
    "settle_fraction": Number("-", low=0, high=0.9, high_open=True),
    "eta": Number("1/s", low=0, high=1e7, low_open=True, high_open=True),
    "n": Number("-", low=N_RANGE[0], high=N_RANGE[1]),
    "seed": Number("-", low=0, high=2**32 - 1, integer=True),
    "max_nfev": Number("-", low=1, high=1e6, integer=True),
    "current_max_A": Number("A", low=0, high=1000, low_open=True),
    "force_offset_N": Number("N", low=-1e7, high=1e7),
    "motion": Choice(options=("estimated", "as-recorded")),
    "holdout": Number("-", low=0, high=0.9, high_open=True),
    "motion_lag_s": Number("s", low=-0.05, high=0.05),
}
"""Settings of an identification (see `FitOptions` and `fit_table`)."""


def check_fit_options(**values) -> dict:
    """Check identification settings (`FIT_OPTIONS`; ``None`` = not given) before any work; raises one
    `InputError` (no source: the call's arguments) naming every bad parameter."""
    return check_values(values, FIT_OPTIONS)


def driver_description(driver, table, calibrated=None) -> dict:
    """How the commands of the tests were obtained, for the metadata (with the calibration if linearised)."""
    used = calibrated or driver
    info = {
        "v_min_V": used.v_min,
        "v_max_V": used.v_max,
        "current_max_A": used.current_max_A,
        "model": type(used).__name__,
    }
    if calibrated is not None:
        info["command_from"] = "I_A column through the linearising calibration"
        info["calibration_V"] = list(calibrated.calibration_V)
        info["calibration_A"] = list(calibrated.calibration_A)
    else:
        info["command_from"] = "V_V column" if "V_V" in table.columns else "I_A column through the driver"
    return info


def fit_table(
    table,
    out,
    source: dict,
    driver=None,
    options: FitOptions = FitOptions(),
    figures=True,
    progress=None,
    force_offset=None,
    motion="estimated",
    holdout=0.0,
    holdout_tests=(),
    warnings=(),
):
    """Identify the damper of a validated test table and write its files.

    Parameters
    ----------
    table : pandas.DataFrame
        Tests (see `mrdesign.fit.testdata`), already validated.
    out : path
        Parameter file to write (TOML); the summary (``<stem>_summary.json``, ``<stem>_report.txt``) and the
        figures (``<stem>_<v>V.png``) go beside it.
    source : dict
        Where the tests came from (file and hash, or geometry), recorded in the metadata.
    driver : CurrentDriver, optional
        Command voltage ↔ coil current and the command range; default the project's default driver.
    force_offset : float, optional
        Known force-sensor offset [N] (see `mrdesign.fit.identify.identify`).
    motion : str
        ``estimated`` (default) or ``as-recorded`` (see `mrdesign.fit.testdata.records_from_table`).
    holdout : float
        Last part of every test kept out of the fit and scored (held-out NRMSE) [-], 0 <= holdout < 0.9.
    holdout_tests : sequence of str
        Tests kept out of the fit entirely and scored.
    warnings : sequence of str
        The caller's warnings about the inputs, reported with the fit's own.

    Returns
    -------
    result : FitResult
    metadata : dict
    files : list of Path
    """
    out = Path(out)
    driver = driver or default_driver()
    name = source.get("file", "test table")
    measured = source.get("kind") != "virtual tests"
    records = records_from_table(table, driver=driver, source=name, motion=motion, faults=measured)
    records, held_out = split_holdout(records, holdout, holdout_tests)
    result = identify(
        records,
        options,
        v_range=(driver.v_min, driver.v_max),
        progress=progress,
        base_driver=driver,
        force_offset=force_offset,
        sensor_offset_warning=measured,
        held_out_tests=held_out,
    )
    result.warnings[:0] = list(warnings)
    result.warnings += [  # the quality gates (mrdesign.quality): in the summary, the JSON and the file's metadata
        w
        for w in fit_warnings(
            result.nrmse,
            result.identifiability["relative_std_error"],
            result.parameters.to_dict(),
            held_out=result.nrmse_held_out,
            integration_error=result.integration_error,
        )
        if w not in result.warnings
    ]
    source = {**source, "table_sha256": table_hash(table)}
    metadata = fit_metadata(result, source, driver_description(driver, table, result.driver), options)
    files = [write_parameter_file(out, result, metadata)]
    data = summary(result, metadata)
    files.append(write_summary(out.with_name(f"{out.stem}_summary.json"), data))
    files.append(write_text(out.with_name(f"{out.stem}_report.txt"), format_summary(result, metadata) + "\n"))
    if figures:
        files += plot_all_levels(
            result.records, result.parameters, out.parent, options.settle_fraction, stem=out.stem, curves=result.curves
        )
    return result, metadata, files
