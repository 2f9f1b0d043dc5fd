"""Sensor faults of a measured test, and the piston against its end stop, found before the fit so that they are
excluded instead of fitted.

A damper rig's channels fail in a few recognisable ways (issue 22):

- **saturation**: a channel clipped at its full scale (a load cell or its amplifier) is flat at the channel's
  largest or smallest value;
- **dropouts**: a channel that holds its last value, or falls to 0, for a run of samples;
- **spikes**: isolated samples far off both their neighbours in the same direction (electrical interference,
  a bit error), against the channel's robust noise scale (the MAD of second differences; a test for single
  outliers in the spirit of Hampel 1974 and Pearson 2002);
- **an irregular clock**: gaps (missing samples, an interval over 1.5 times the median) and jitter;
- **stroke-end contact**: the piston against an end stop of the rig or the damper. The displacement sits at the
  record's extreme while the actuator pushes: the load cell then reads the stop's reaction on top of the damper,
  a force far beyond what the damper gives at that speed anywhere else in the record (on the NEES-2012-1158
  record ransim_u, -2.7 to over 4.5 kN with the piston held at 10.6-11 mm and nearly still, where the rest of
  the record stays under the line 1.11 kN + 4.9 kN s/m |v|). A sine's turning points also lie at the stroke's
  extreme, at low speed, but with the damper's force there, which the damper also gives at higher speeds.

A flat run counts only where it is improbable for the channel: for a channel with noise it must last so long
that identical consecutive values are implausible by chance (quantised noise repeats a value with probability
about q / (2 σ √π)); a channel without noise (a model's output) is not checked for runs.

References
----------
F.R. Hampel, "The influence curve and its role in robust estimation", J. Am. Stat. Assoc. 69 (1974) 383-393.
R.K. Pearson, "Outliers in process modeling and identification", IEEE Trans. Control Syst. Technol. 10(1)
(2002) 55-63.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import binary_closing
from scipy.optimize import linprog

from .motion import noise_level

MIN_FLAT_RUN = 5  # samples
SATURATION_BEYOND = 1e-3  # the largest share of samples beyond a flat level for it to be a full scale
FALSE_ALARMS = 1e-4  # accepted expected number of chance flat runs per channel and record
SPIKE_FACTOR = 8.0  # noise standard deviations off both neighbours
SPIKE_MIN_SHARE = 0.02  # ... and at least this share of the channel's range
SPIKE_STEP_RATIO = 2.0  # a glitch jumps far more than the signal steps beside it; a turn's flanks are as steep
GAP_FACTOR = 1.5  # a sample interval over this times the median is a gap
JITTER = 0.01  # relative deviation of a sample interval from the median that counts as irregular
MARGIN = 3  # samples excluded on either side of a fault
MAX_AFFECTED = 0.2  # the largest share of a test's samples that may be excluded
STROKE_END_BAND = 0.05  # share of the displacement range at either end of the record where a stop can hold it
CONTACT_FACTOR = 1.5  # a stop's force: this many times the damper's force envelope at that speed, or more
ENVELOPE_QUANTILE = 99.0  # [%] of |F| in a speed bin: the damper's force envelope there
SPEED_BINS = 20  # the most speed bins of the envelope (equal counts of samples) ...
BIN_SAMPLES = 100  # ... with at least this many samples each


@dataclass(frozen=True)
class Fault:
    """One fault of one channel.

    Attributes
    ----------
    kind : str
        ``saturated``, ``held``, ``spikes``, ``clock gap`` or ``stroke-end contact``.
    channel : str
        Column name.
    spans : list of (float, float)
        Time spans [s] it covers.
    samples : int
        Number of samples affected.
    detail : str
        What was seen (the level of a flat top, the size of spikes).
    """

    kind: str
    channel: str
    spans: list
    samples: int
    detail: str

    def describe(self, shown=4) -> str:
        spans = ", ".join(f"{a:.4g}-{b:.4g} s" for a, b in self.spans[:shown])
        more = f" and {len(self.spans) - shown} more" if len(self.spans) > shown else ""
        return f"{self.channel} {self.kind} ({self.detail}): {self.samples} samples in {len(self.spans)} span(s) {spans}{more}"


def _runs(mask):
    """(start, stop) index pairs of the runs of True in ``mask`` (stop exclusive)."""
    edges = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def _spans(t, mask):
    starts, stops = _runs(mask)
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(starts, stops)]


def flat_runs(t, y, channel) -> list:
    """Saturation and held-value dropouts of one channel: runs of identical values improbable for its noise."""
    moving = np.flatnonzero(np.diff(y) != 0)
    sigma = noise_level(y[np.unique(np.r_[moving, moving + 1])])  # the noise where the channel is not flat
    if sigma <= 0 or y.size < 2 * MIN_FLAT_RUN:
        return []
    steps = np.abs(np.diff(y))
    quantum = float(steps[steps > 0].min()) if np.any(steps > 0) else 0.0
    repeat = min(0.9, quantum / (2.0 * np.sqrt(np.pi) * sigma))  # chance that a sample repeats its predecessor
    length = MIN_FLAT_RUN
    if repeat > 0:
        length = max(MIN_FLAT_RUN, int(np.ceil(np.log(FALSE_ALARMS / y.size) / np.log(repeat))) + 1)
    same = np.r_[False, np.diff(y) == 0]  # sample equal to its predecessor
    starts, stops = _runs(same)
    found: dict[tuple[str, float], list[tuple[int, int]]] = {}  # (kind, level) -> its runs' sample spans
    for a, b in zip(starts, stops):
        a -= 1  # the run's first sample is the one its repeats equal
        if b - a < length:
            continue
        level = float(y[a])
        # a full scale: (almost) nothing beyond it on its side (a spike may be)
        beyond = np.mean(y > level) if level > np.median(y) else np.mean(y < level)
        kind = "saturated" if beyond <= SATURATION_BEYOND else "held"
        found.setdefault((kind, level), []).append((a, b))
    faults = []
    for (kind, level), runs in found.items():
        mask = np.zeros(y.size, dtype=bool)
        for a, b in runs:
            mask[a:b] = True
        if kind == "saturated":  # the full scale found, every sample at it is clipped (also the short touches),
            # and touches a few samples apart are one clipped span
            mask = binary_closing(mask | (y == level), structure=np.ones(2 * MARGIN + 1, dtype=bool)) & (
                np.abs(y - level) <= np.abs(level - np.median(y)) * 0.05
            )
        detail = f"flat at the full scale {level:.6g}" if kind == "saturated" else f"held at {level:.6g}"
        faults.append(Fault(kind, channel, _spans(t, mask), int(mask.sum()), detail))
    return faults


def spikes(t, y, channel) -> list:
    """Isolated outliers of one channel: a sample off both its neighbours, in the same direction, by more than
    ``SPIKE_FACTOR`` times the channel's noise, ``SPIKE_MIN_SHARE`` of its range and ``SPIKE_STEP_RATIO`` times
    the steps the signal makes just beside it (from the second neighbour to the first, on either side). The last
    condition keeps the signal's sharp turns and its ringing, whose flanks are as steep as the turn: on the
    NEES-2012-1158 white-noise records a force that rises 300 N a sample to a peak, or rings -1115, -1008,
    -1103 N after a command switch, is the damper, not a glitch of the sensor."""
    if y.size < 3:
        return []
    before, after = y[1:-1] - y[:-2], y[1:-1] - y[2:]
    excursion = np.where(np.sign(before) == np.sign(after), np.minimum(np.abs(before), np.abs(after)), 0.0)
    limit = max(SPIKE_FACTOR * noise_level(y), SPIKE_MIN_SHARE * float(np.ptp(y)))
    steps = np.r_[0.0, np.abs(np.diff(y)), 0.0]  # steps[k]: |y[k] - y[k-1]|, none beyond the ends
    beside = np.maximum(steps[:-3], steps[3:])  # for inner sample i: the steps i-2 -> i-1 and i+1 -> i+2
    mask = np.r_[False, (excursion > limit) & (excursion > SPIKE_STEP_RATIO * beside), False]
    if not mask.any():
        return []
    detail = f"up to {float(excursion.max()):.4g} off both neighbours, limit {limit:.4g}"
    return [Fault("spikes", channel, _spans(t, mask), int(mask.sum()), detail)]


def force_envelope(speed, force, bins=SPEED_BINS) -> tuple:
    """The damper's force envelope against speed from samples of it: a Bingham plastic's force F_y + c |v| (a
    yield stress and a viscosity; Stanway, Sproston, Stevens 1987) laid over the samples. In bins of equal sample
    counts the ``ENVELOPE_QUANTILE`` percentile of abs(force); c the least-squares slope of those levels over the
    faster half of the bins (the post-yield branch), F_y the least intercept that keeps every bin's level under
    the line. Below the yield (a reversal, a damper starting from rest) the force is less; a shear-thinning
    fluid's curve bends below a line at high speed.

    Parameters
    ----------
    speed, force : ndarray
        abs(velocity) [m/s] and force [N] of the samples that describe the damper.
    bins : int
        Largest number of speed bins (each keeps at least ``BIN_SAMPLES`` samples).

    Returns
    -------
    yield_force : float
        F_y [N], the line at zero speed (at least 0), or None with fewer than 4 bins of samples.
    slope : float
        c [N s/m] (at least 0).

    References
    ----------
    R. Stanway, J.L. Sproston, N.G. Stevens, "Non-linear modelling of an electro-rheological vibration damper",
    J. Electrostatics 20 (1987) 167-184.
    """
    bins = min(bins, speed.size // BIN_SAMPLES)
    if bins < 4:
        return None, 0.0
    groups = np.array_split(np.argsort(speed), bins)
    middle = np.array([np.median(speed[g]) for g in groups])
    level = np.array([np.percentile(np.abs(force[g]), ENVELOPE_QUANTILE) for g in groups])
    faster = slice(bins // 2, bins)
    slope = max(float(np.polyfit(middle[faster], level[faster], 1)[0]), 0.0)
    return max(float(np.max(level - slope * middle)), 0.0), slope


def stroke_end_contacts(t, x, force, usable=None) -> list:
    """Spans where the piston is against an end stop: runs of samples within ``STROKE_END_BAND`` of the
    displacement range from the record's largest (or smallest) x in which at least ``MIN_FLAT_RUN`` samples carry
    a force over ``CONTACT_FACTOR`` times the damper's force envelope at their speed (`force_envelope` of the
    samples away from both ends; the speed is the central difference of x). The whole run is the contact: the
    force passes through zero on it too, as the actuator's push changes against the stop. A light touch, whose
    force stays within the damper's, cannot be told from the damper and is not found.

    Parameters
    ----------
    t, x, force : ndarray
        Sample times [s], displacement [m] and force [N] of one test.
    usable : ndarray of bool, optional
        Samples free of other faults (only these describe the damper and can flag a contact).

    Returns
    -------
    list of Fault
        One per end of the stroke with a contact, on the force channel ``F_N`` (the displacement is right).
    """
    usable = np.ones(t.size, dtype=bool) if usable is None else usable
    span = float(np.ptp(x[usable])) if usable.any() else 0.0
    if span <= 0 or t.size < 3:
        return []
    speed = np.abs(np.gradient(x, t))
    top, bottom = float(x[usable].max()), float(x[usable].min())
    ends = {"top": x >= top - STROKE_END_BAND * span, "bottom": x <= bottom + STROKE_END_BAND * span}
    inner = usable & ~ends["top"] & ~ends["bottom"]
    yield_force, slope = force_envelope(speed[inner], force[inner])
    if yield_force is None:
        return []
    reference = np.maximum(yield_force + slope * speed, np.finfo(float).tiny)
    beyond = usable & (np.abs(force) > CONTACT_FACTOR * reference)
    faults = []
    for side, at_end in ends.items():
        mask = np.zeros(t.size, dtype=bool)
        for a, b in zip(*_runs(at_end)):
            if np.count_nonzero(beyond[a:b]) >= MIN_FLAT_RUN:
                mask[a:b] = True
        if not mask.any():
            continue
        level = top if side == "top" else bottom
        ratio = float(np.max(np.abs(force[mask & usable]) / reference[mask & usable]))
        detail = (
            f"x within {1e3 * STROKE_END_BAND * span:.3g} mm of its {'largest' if side == 'top' else 'smallest'} "
            f"value {1e3 * level:.4g} mm, the force up to {ratio:.3g} times the damper's at that speed elsewhere "
            "in the record: the piston against an end stop"
        )
        faults.append(Fault("stroke-end contact", "F_N", _spans(t, mask), int(mask.sum()), detail))
    return faults


def printed_digit(t) -> np.ndarray:
    """The last printed decimal digit of each value [same unit as t]: 1e-3 for 12.346, 0 beyond 12 decimals."""
    t = np.asarray(t, dtype=float)
    quantum = np.zeros(t.size)
    open_ = np.ones(t.size, dtype=bool)
    for d in range(13):
        scaled = t[open_] * 10.0**d
        exact = np.abs(scaled - np.round(scaled)) <= 8 * np.finfo(float).eps * np.abs(scaled) + 1e-12
        index = np.flatnonzero(open_)[exact]
        quantum[index] = 10.0**-d
        open_[index] = False
        if not open_.any():
            break
    return quantum


def printed_clock(t) -> tuple:
    """A clock irregular only by the rounding of its printed time stamps, read as the uniform clock it is.

    DAQ exports often print t to a few significant digits (12.346 s at 3 kHz): the intervals then jump between
    multiples of the last digit, and a velocity differentiated over such times carries the rounding as noise
    (10-15 % of the velocity on the NEES-2012-1158 white-noise records of Spencer's damper). When every stamp
    lies within half its last printed digit of a straight line in the sample index, that line is the clock.

    Returns
    -------
    t : ndarray
        The uniform clock [s], or the times as given when their irregularity is more than rounding.
    note : str or None
        What was done, None if nothing.
    """
    t = np.asarray(t, dtype=float)
    if t.size < 3:
        return t, None
    dt = np.diff(t)
    if np.ptp(dt) <= 1e-9 * abs(float(dt.mean())):
        return t, None
    regular = dt <= GAP_FACTOR * float(np.median(dt))
    if np.ptp(dt[regular]) <= 1e-9 * abs(float(dt[regular].mean())):
        return t, None  # a uniform clock with samples missing: a gap (`clock_gaps`), which no rounding explains
    # Is there a uniform clock a + b i that every stamp rounds to (within half its last digit)? A linear programme
    # in (a, b, s): the smallest excess s over the rounding bound; s = 0 means yes.
    half_digit = 0.5 * printed_digit(t)
    u = np.arange(t.size) / (t.size - 1)
    ones = np.ones_like(u)
    rows = np.block([[-ones[:, None], -u[:, None], -ones[:, None]], [ones[:, None], u[:, None], -ones[:, None]]])
    bounds = [(None, None), (None, None), (0, None)]
    lp = linprog([0, 0, 1], A_ub=rows, b_ub=np.r_[half_digit - t, half_digit + t], bounds=bounds, method="highs")
    if not lp.success or lp.x[2] > 1e-6 * float(np.median(dt)):
        return t, None
    start, span = lp.x[0], lp.x[1]
    slope = span / (t.size - 1)
    line = start + span * u
    note = (
        f"the time stamps are rounded (typically to {float(np.median(printed_digit(t))):.0e} s): read as the "
        f"uniform clock of {1e3 * slope:.5g} ms they round ({1e-3 / slope:.5g} kHz)"
    )
    return line, note


def clock_gaps(t) -> tuple:
    """Gaps of the sample clock (a fault), and a note on its jitter (None if it is uniform)."""
    dt = np.diff(t)
    median = float(np.median(dt))
    gap = dt > GAP_FACTOR * median
    faults = []
    if gap.any():
        mask = np.zeros(t.size, dtype=bool)
        mask[:-1] |= gap
        mask[1:] |= gap
        missing = int(np.sum(np.round(dt[gap] / median) - 1))
        faults.append(Fault("clock gap", "t_s", _spans(t, mask), int(mask.sum()), f"about {missing} samples missing"))
    irregular = np.abs(dt / median - 1) > JITTER
    note = None
    if np.any(irregular & ~gap):
        note = (
            f"the sample clock is not uniform: intervals {1e3 * dt.min():.4g}-{1e3 * dt.max():.4g} ms (median "
            f"{1e3 * median:.4g} ms), {100 * float(np.mean(irregular & ~gap)):.3g} % of them off the median by "
            f"over {100 * JITTER:g} %; the times are used as recorded"
        )
    return faults, note


def find_faults(t, channels: dict) -> tuple:
    """Faults of a test's channels.

    Parameters
    ----------
    t : ndarray
        Sample times [s].
    channels : dict
        Column name -> samples (displacement and force; not a command, whose levels are flat by design). With
        both ``x_m`` and ``F_N``, stroke-end contacts are looked for too (`stroke_end_contacts`, on the samples
        free of the other faults, x repaired over its own).

    Returns
    -------
    faults : list of Fault
    bad : dict
        Column name -> mask of its faulty samples (with a margin of ``MARGIN`` samples), ``"t_s"`` for gaps.
    clock_note : str or None
    """
    faults, note = clock_gaps(t)
    for name, y in channels.items():
        faults += flat_runs(t, y, name) + spikes(t, y, name)
    bad = _masks(t, faults)
    if "x_m" in channels and "F_N" in channels:
        usable = ~np.any(list(bad.values()), axis=0) if bad else None
        x = repair(t, channels["x_m"], bad.get("x_m"))
        contacts = stroke_end_contacts(t, x, channels["F_N"], usable)
        faults += contacts
        for channel, mask in _masks(t, contacts).items():
            bad[channel] = bad[channel] | mask if channel in bad else mask
    return faults, bad, note


def _masks(t, faults) -> dict:
    """Channel -> mask of the samples of its faults, with a margin of ``MARGIN`` samples."""
    bad: dict[str, np.ndarray] = {}
    index = np.arange(t.size)
    for fault in faults:
        mask = bad.setdefault(fault.channel, np.zeros(t.size, dtype=bool))
        for a, b in fault.spans:
            lo, hi = np.searchsorted(t, a), np.searchsorted(t, b, side="right")
            mask |= (index >= lo - MARGIN) & (index < hi + MARGIN)
    return bad


def repair(t, y, bad):
    """The channel with its faulty samples replaced by linear interpolation between the good ones."""
    if bad is None or not bad.any() or bad.all():
        return y
    return np.where(bad, np.interp(t, t[~bad], y[~bad]), y)
