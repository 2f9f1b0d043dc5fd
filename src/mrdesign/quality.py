"""Quality gates: when a result is not to be trusted, and the thresholds that say so, in one place.

Each gate takes a result as plain numbers (no NumPy needed) and returns the warnings it raises, each naming the
quantity, its value and the limit; an empty list means the result passes. The commands print these warnings in
their console summary and put them in their JSON, and a pipeline shows them at the top of ``report.html``. One
gate refuses: a fit whose worst test misfits by more than `FIT_NRMSE_REFUSE` is not fed to the machine
(`check_fit_for_machine`) unless the user accepts it.

The thresholds and why (README, "Checks before the work, and quality gates"):

- `FIT_NRMSE_WARN`, `FIT_NRMSE_REFUSE`: the fits of the shipped designs' virtual tests misfit by at
  most 3.6 % (washer, rd1005-like) of the peak-to-peak force (``results/fit/*_summary.json``), and the
  held-out tests of the synthetic laboratory programmes by at most 0.84 % (``results/fit/lab/README.md``); 10 %
  is three times the worst verified fit, 25 % is a model whose force is wrong by a quarter of its range, no longer
  a description of the damper.
- `FIT_RELATIVE_STD_ERROR_WARN`: a parameter whose standard error exceeds its own value is not determined
  by the tests, not even in sign (the fit lists those above 10 % as poorly identifiable; this gate is the
  unidentified ones).
- `ACCUMULATOR_X0_MAX_M`: the accumulator's x0 of Spencer et al. (1997) is a displacement of the gas
  spring, of the order of the stroke (0.143 m for the RD-1005-3); beyond 1 m it only says that k1 is unidentified.
- Cavitation (the ``cavitating`` column of a map): the rebound chamber's pressure reaches the vapour pressure, so
  the computed force, which assumes a liquid-filled chamber, is not the damper's.
- `FEM_RELATIVE_ERROR_WARN`: the FEM's default solve is within 0.2 % of a refined reference on four
  non-shipped pistons (``results/fem/accuracy.md``); an error estimate five times that target means a mesh or
  geometry the default settings do not resolve.
- `WALKING_WARN_M`: a case that moves more than 10 mm on the floor has left its place (the shipped
  reference machine's run walks 0.03 mm, ``results/machine/summary.json``).
- `CASE_ACCELERATION_WARN_M_S2`: 1 g along a damper: the dampers pull the case with about its weight, so
  its feet unload and it hops; the passive-off case study peaks at 0.09 g.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping
from typing import Any, Protocol

from .errors import InputError
from .integrity import StrPath

FIT_NRMSE_WARN = 0.10
"""Largest NRMSE [-] of any fitted test (RMS misfit / peak-to-peak force) without a warning."""
FIT_NRMSE_REFUSE = 0.25
"""Largest NRMSE [-] of any fitted test for the fit to be fed to the machine without being accepted."""
FIT_RELATIVE_STD_ERROR_WARN = 1.0
"""Largest relative standard error [-] of a fitted parameter without a warning (1: the error equals the value)."""
ACCUMULATOR_X0_MAX_M = 1.0
"""Largest |x0| [m] of a fitted accumulator without a warning."""
FIT_INTEGRATION_SHARE_WARN = 0.25
"""A test's integration error (the fit's grid against one twice as fine) above this share of its NRMSE makes the
NRMSE and the parameters a property of the integrator, not of the damper: warned."""
FEM_RELATIVE_ERROR_WARN = 0.01
"""Largest estimated relative error [-] of a pole's mean |B| without a warning."""
WALKING_WARN_M = 0.010
"""Largest walking distance of the case [m] in a machine run without a warning."""
STANDARD_GRAVITY_M_S2 = 9.80665
CASE_ACCELERATION_WARN_M_S2 = STANDARD_GRAVITY_M_S2
"""Largest case acceleration along a damper [m/s²] in a machine run without a warning (1 g)."""


def _worst(nrmse: Mapping[str, float]) -> tuple[str, float]:
    """(test, NRMSE) of the worst-fitted test; a non-finite NRMSE counts as the worst."""
    name, value = max(nrmse.items(), key=lambda kv: math.inf if not math.isfinite(kv[1]) else kv[1])
    return str(name), float(value)


def fit_warnings(
    nrmse: Mapping[str, float],
    relative_std_error: Mapping[str, float],
    parameters: Mapping[str, float],
    held_out: Mapping[str, float] | None = None,
    integration_error: Mapping[str, float] | None = None,
) -> list[str]:
    """Warnings on a Bouc–Wen fit (Spencer et al. 1997): misfitted tests, unidentified parameters, an absurd x0.

    Parameters
    ----------
    nrmse : dict
        Test name -> NRMSE [-] (RMS misfit / peak-to-peak measured force).
    relative_std_error : dict
        Parameter -> relative standard error [-] (``inf``: not identifiable); ``constant...`` entries (force
        offsets) are left out.
    parameters : dict
        The fitted parameters (SI), for x0 [m].
    held_out : dict, optional
        Held-out part -> NRMSE [-] (``--holdout``, ``--holdout-tests``): data the fit did not see, held to the
        same limit as the fitted tests.
    integration_error : dict, optional
        Test name -> NRMSE between the fit's grid and a grid twice as fine [-] (the fast integrator's error).
    """
    found = []
    stiff = {
        k: v
        for k, v in (integration_error or {}).items()
        if not (math.isfinite(v) and v <= FIT_INTEGRATION_SHARE_WARN * max(nrmse.get(k, 0.0), 1e-3))
    }
    if stiff:
        name, worst = _worst(stiff)
        found.append(
            f"the fit's integrator misses by {100 * worst:.3g} % of the force range on test {name} (NRMSE "
            f"{100 * nrmse.get(name, float('nan')):.3g} %; {len(stiff)} test(s) above "
            f"{100 * FIT_INTEGRATION_SHARE_WARN:g} % of their NRMSE): the fitted hysteresis is too stiff to integrate "
            "on the fit's grid, so these parameters and their NRMSE describe the integrator as much as the damper "
            "(often a lag of the motion channels absorbed into the loop: state it with --motion-lag, or check the "
            "records' timing)"
        )
    held_out = held_out or {}
    unseen = {k: v for k, v in held_out.items() if not (math.isfinite(v) and v <= FIT_NRMSE_WARN)}
    if unseen:
        name, worst = _worst(unseen)
        found.append(
            f"{len(unseen)} of {len(held_out)} held-out parts misfit by more than {100 * FIT_NRMSE_WARN:g} % NRMSE "
            f"(worst: {name}, {100 * worst:.3g} %): the model does not predict data it was not fitted on; fit on "
            "tests that span the held-out conditions (amplitudes, frequencies, command levels)"
        )
    bad = {k: v for k, v in nrmse.items() if not (math.isfinite(v) and v <= FIT_NRMSE_WARN)}
    if bad:
        name, worst = _worst(bad)
        found.append(
            f"{len(bad)} of {len(nrmse)} tests misfit by more than {100 * FIT_NRMSE_WARN:g} % NRMSE (worst: "
            f"{name}, {100 * worst:.3g} %); above {100 * FIT_NRMSE_REFUSE:g} % the fit is refused for the machine; check "
            "that test's data (units, sensor faults) or give the fit more evaluations (max_nfev)"
        )
    loose = {
        k: v
        for k, v in relative_std_error.items()
        if not str(k).startswith("constant") and not (math.isfinite(v) and v <= FIT_RELATIVE_STD_ERROR_WARN)
    }
    if loose:
        shown = ", ".join(
            f"{k} ({'not identifiable' if not math.isfinite(v) else f'{100 * v:.3g} %'})" for k, v in loose.items()
        )
        found.append(
            f"parameters not identified by these tests (relative standard error above "
            f"{100 * FIT_RELATIVE_STD_ERROR_WARN:g} %): {shown}; the tests determine the force these parameters make "
            "together, not their values: judge the fit by its NRMSE and do not read these values as properties of "
            "the damper, or add tests that separate them (more amplitudes and frequencies, command steps)"
        )
    x0 = parameters.get("x0")
    if x0 is not None and not (math.isfinite(x0) and abs(x0) <= ACCUMULATOR_X0_MAX_M):
        found.append(
            f"accumulator x0 = {x0:.3g} m, beyond any damper (|x0| <= {ACCUMULATOR_X0_MAX_M:g} m): k1 is not "
            "identified, only the preload k1*x0 is; the model's accumulator force is right, read the preload f0 = "
            "k1*x0 [N] in the parameter file, not x0 (tests over a longer stroke would identify k1)"
        )
    return found


class FitRecord(Protocol):
    """What `check_fit_for_machine` reads of a fitted damper (`mrdesign.damper.fitted.FittedDamper`)."""

    @property
    def provenance(self) -> Mapping[str, Any]:
        """The fit's ``[metadata]``."""

    @property
    def file(self) -> str | None:
        """The parameter file it was read from, if any."""


def check_fit_for_machine(
    damper_file: StrPath | FitRecord, accept: bool = False, field: str = "--damper", how: str = "--accept"
) -> None:
    """Refuse a fitted damper file whose recorded NRMSE exceeds `FIT_NRMSE_REFUSE` (unless ``accept``).

    A file without a fit record (``[metadata] nrmse``, as ``mrdesign fit`` writes it), such as a published
    parameter set, passes.

    Parameters
    ----------
    damper_file : path or FittedDamper
        Bouc–Wen parameter file, or a fitted damper (its ``provenance``).
    accept : bool
        Use the fit anyway.
    field, how : str
        The option or setting that named the file, and the one that accepts the fit (for the message).

    Raises
    ------
    InputError
        Naming the file, the worst test's NRMSE and the limit.
    """
    from .io import read_toml

    if accept:
        return
    if isinstance(damper_file, (str, os.PathLike)):
        metadata = read_toml(damper_file).get("metadata")
    else:  # a FittedDamper: its fit's metadata
        metadata = dict(damper_file.provenance)
    if not isinstance(metadata, dict):
        return
    nrmse = metadata.get("nrmse")
    if not isinstance(nrmse, dict) or not nrmse:
        return
    values = {
        k: float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan for k, v in nrmse.items()
    }
    name, worst = _worst(values)
    if math.isfinite(worst) and worst <= FIT_NRMSE_REFUSE:
        return
    source = metadata.get("source")
    origin: dict[str, Any] = source if isinstance(source, dict) else {}
    where = (
        str(damper_file)
        if isinstance(damper_file, (str, os.PathLike))
        else str(damper_file.file or origin.get("geometry"))
    )
    raise InputError(
        f"the fit in {where} misfits test {name} by {100 * worst:.3g} % NRMSE, above the limit of "
        f"{100 * FIT_NRMSE_REFUSE:g} % for feeding it to the machine; improve the fit or accept it ({how})",
        source=where,
        field=field,
    )


def map_warnings(points: Iterable[tuple[float, float, bool]]) -> list[str]:
    """A warning when the rebound chamber cavitates at any map point.

    Parameters
    ----------
    points : iterable of (current [A], velocity [m/s], cavitating [bool])
    """
    bad = [(float(i), float(v)) for i, v, c in points if c]
    if not bad:
        return []
    currents = sorted({i for i, _ in bad})
    speeds = [abs(v) for _, v in bad]
    return [
        f"the rebound chamber cavitates at {len(bad)} map point{'s' if len(bad) > 1 else ''} ({min(currents):g} to "
        f"{max(currents):g} A, "
        f"|v| {min(speeds):g} to {max(speeds):g} m/s): the force there assumes liquid that has boiled; raise the gas "
        "charge ([damper] gas_pressure_Pa) or keep the velocities below these"
    ]


def fem_warnings(poles: Iterable[tuple[object, float, float, float | None]]) -> list[str]:
    """A warning per pole whose estimated error of mean |B| exceeds `FEM_RELATIVE_ERROR_WARN`.

    Parameters
    ----------
    poles : iterable of (pole, current [A], mean |B| [T], its error estimate [T] or None)
    """
    found = []
    for pole, current, b, error in poles:
        if error is None or not math.isfinite(b) or b <= 0:
            continue
        if not (math.isfinite(error) and error <= FEM_RELATIVE_ERROR_WARN * b):
            found.append(
                f"pole {pole} at {current:g} A: estimated error of mean |B| {error:.3g} T is "
                f"{100 * error / b:.3g} % of {b:.4g} T, above {100 * FEM_RELATIVE_ERROR_WARN:g} %: the mesh does not "
                "resolve the field there; refine it ([mesh] gap_elements)"
            )
    return found


def machine_warnings(summary: Mapping[str, Any]) -> list[str]:
    """Warnings on a machine run's summary (`mrdesign.machine.summary.summarise`): walking, case acceleration."""
    found = []
    walk_mm = summary["walking"]["max_distance_mm"]
    if not (math.isfinite(walk_mm) and walk_mm <= 1e3 * WALKING_WARN_M):
        found.append(
            f"the case walks {walk_mm:.3g} mm on the floor (limit {1e3 * WALKING_WARN_M:g} mm): the suspension "
            "transmits enough force to slide its feet; lower the damper command where it walks (a stiff, fully "
            "energised damper couples the tub to the case at top speed) or check the feet's friction in the machine file"
        )
    accel = max(summary["max_case_accel_along_damper_m_s2"], default=0.0)
    if not (math.isfinite(accel) and accel <= CASE_ACCELERATION_WARN_M_S2):
        found.append(
            f"the case accelerates at {accel:.3g} m/s^2 ({accel / STANDARD_GRAVITY_M_S2:.2g} g) along a damper "
            f"(limit {CASE_ACCELERATION_WARN_M_S2 / STANDARD_GRAVITY_M_S2:g} g: its feet unload); the dampers pass "
            "the tub's vibration to the case: lower the command where it peaks (the off state above resonance)"
        )
    return found


# --- size: work that would run for hours, estimated before it starts ---------------------------------------------

SIZE_WARN_S = 3600.0
"""Estimated run time [s] above which a pipeline, sweep or study warns before it starts."""
FEM_SECONDS_PER_CURRENT = 0.4
"""One FEM solve of a parametric piston [s], one core: ``benchmarks/sweep.py`` solved 24 washer designs at 3
currents with a 21-velocity map each in 30 s (``results/sweep/benchmark.txt``)."""
FIT_SECONDS_PER_TEST = 0.9
"""Bouc–Wen identification per virtual test [s]: the rd1005-like's 20 tests in 18.5 s
(``results/fit/rd1005-like_summary.json``; the washer's in 180 s there, on two cores shared by six jobs)."""
MACHINE_REAL_TIME_FACTOR = 60.0
"""Simulated seconds per second of a machine run (composite bearing 63x, revolute 117x real time,
``results/machine/benchmark.txt``)."""


def size_warnings(seconds: float, what: str) -> list[str]:
    """A warning when the estimated ``seconds`` of ``what`` exceed `SIZE_WARN_S`."""
    if seconds <= SIZE_WARN_S:
        return []
    return [
        f"{what} would take about {seconds / 3600:.2g} h of computing (estimate from the project's benchmarks; "
        f"divide by the number of workers): reduce it if that was not meant"
    ]
