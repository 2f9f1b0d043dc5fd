"""Library values the parsers show in ``--help``, copied here so that building a parser imports no numerical
package (the modules that define them import NumPy, SciPy, scikit-fem or numba at their top).

Each value is the library's own: ``tests/test_cli_startup.py`` compares every one with the definition it names,
so a change there fails that test until it is copied here. Only values a parser needs before ``run`` belong here;
``run`` imports the library itself.
"""

from __future__ import annotations

from pathlib import Path

STAGES = ("fem", "map", "fit", "machine", "report")
"""mrdesign.pipeline.memo.ORDER: the stages of a pipeline, in order."""

MAX_CURRENT_A = 20.0
"""mrdesign.magnetics.piston.MAX_CURRENT: largest coil current accepted [A]."""
DEFAULT_ORDER = 2
"""mrdesign.magnetics.piston.DEFAULT_ORDER: element order of the default solve."""
SATURATION_WARNING_T = 1.6
"""mrdesign.magnetics.piston.SATURATION_WARNING: flux density that counts as saturated [T]."""
DESIGNS = Path(__file__).parent.parent / "data" / "designs"
"""mrdesign.magnetics.geometry.DESIGNS: the folder of the shipped design files."""

CONTROLLERS = (
    "off",
    "on",
    "pi",
    "pid",
    "pi-force",
    "skyhook",
    "skyhook-continuous",
    "speed-scheduled",
    "vibration-scheduled",
)
"""mrdesign.control.library.NAMES: the controllers by name."""
BEARINGS = ("revolute", "composite")
"""mrdesign.machine.model.BEARINGS: tub-drum bearing models."""
DEFAULT_RTOL = 1e-6
"""mrdesign.machine.simulate.DEFAULT_RTOL: integrator relative tolerance [-]."""
DEFAULT_OUTPUT_RATE_HZ = 200.0
"""mrdesign.machine.simulate.DEFAULT_OUTPUT_RATE: sampling rate of the time histories [Hz]."""

FIT_SETTLE_FRACTION = 0.1
"""mrdesign.fit.identify.FitOptions.settle_fraction [-]."""
FIT_ETA_PER_S = 190.0
"""mrdesign.fit.identify.FitOptions.eta: command-filter frequency [1/s] (Spencer et al. 1997)."""
FIT_SEED = 0
"""mrdesign.fit.identify.FitOptions.seed."""
FIT_EXPONENT_N = 2.0
"""mrdesign.fit.identify.FitOptions.n: the Bouc-Wen exponent (Spencer et al. 1997)."""
FIT_FILTER = "asymmetric"
"""mrdesign.fit.identify.FitOptions.filter: the command filter's form."""
FIT_MAX_NFEV = 100
"""mrdesign.fit.identify.FitOptions.max_nfev: residual evaluations per least-squares stage."""
MAX_COMMAND_V = 1000.0
"""mrdesign.fit.testdata.DATA_BOUNDS["V_V"][0]: the largest command a test table may hold [V]."""

TUNABLE_CONTROLLERS = ("pi", "pid", "pi-force", "skyhook-continuous", "speed-scheduled", "vibration-scheduled")
"""The keys of mrdesign.control.tune.TUNABLE."""
TUNE_METHODS = ("differential-evolution", "nelder-mead", "powell")
"""mrdesign.control.tune.METHODS (the first is the default)."""
TUNE_COST = (
    "J = peak|tub displacement| / that of passive-off + W * RMS(case acceleration along the dampers) / that "
    "of passive-off, over the resonance passage"
)
"""mrdesign.control.tune.COST."""
TUNE_BOUNDS = (
    "pi: kp 10-10000 V/m, ki 1-100000 V/(m s), setpoint 0.0001-0.01 m; "
    "pid: kp 10-10000 V/m, ki 1-100000 V/(m s), kd 0.01-100 V s/m, setpoint 0.0001-0.01 m; "
    "pi-force: kp 50-100000 N s/m, ki 100-1e+06 N/m; "
    "skyhook-continuous: gain 1-1000 V s/m; "
    "speed-scheduled: band_rpm[0] 10-90 rpm, band_rpm[1] 100-400 rpm, v_in 0.1-2.25 V; "
    "vibration-scheduled: threshold_m 0.0002-0.02 m, decay_s 0.02-5 s, v_in 0.1-2.25 V"
)
"""mrdesign.control.tune.TUNABLE as the ``tune`` help shows it (`tune_bounds_text`)."""


def tune_bounds_text(tunable) -> str:
    """``controller: gain low-high unit, ...; ...`` of a `mrdesign.control.tune.TUNABLE` table."""
    return "; ".join(
        f"{name}: " + ", ".join(f"{g.label} {g.low:g}-{g.high:g} {g.unit}" for g in gains)
        for name, gains in tunable.items()
    )


def shipped_designs() -> list[str]:
    """Names of the shipped design files (as mrdesign.magnetics.geometry.shipped_designs)."""
    return sorted(p.stem for p in DESIGNS.glob("*.toml"))
