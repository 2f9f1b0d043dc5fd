"""Stroke-end contact (issue 22): the piston against an end stop is found as a fault of the rig, not fitted.

The records come from the independent implementation of Spencer et al. (1997) (tests/spencer_reference.py, which
imports nothing from mrdesign) driven by a broadband motion (12 sines of 2-45 Hz, +-6 mm, the command switched at
random between 0 and 2.25 V about 40 times a second, as ``lab_generator.sines_record``). The end stop is modelled
as a rig has it: the actuator is a stiff spring k_a (a servo-hydraulic column held to its commanded position
x_c) and the stop a stiffer one k_s engaging at x_s. Beyond the stop the piston sits where the two balance,
x = x_s + k_a / (k_a + k_s) (x_c - x_s), and the load cell (between actuator and damper) reads the damper's
force plus the stop's reaction k_s (x - x_s). So the damper's own force is known exactly: the independent model
driven by the piston's motion x(t).
"""

import dataclasses

import numpy as np
import pandas as pd
import pytest

import lab_generator as lab
import spencer_reference
from mrdesign.damper.boucwen import BoucWenParameters
from mrdesign.errors import InputError
from mrdesign.fit.faults import find_faults, force_envelope
from mrdesign.fit.identify import FitOptions, identify, score
from mrdesign.fit.testdata import records_from_table

TRUE = lab.SPENCER_SI
TRUE_PARAMETERS = BoucWenParameters(**TRUE, v_min=0.0, v_max=2.25)
K_ACTUATOR = 5e6  # [N/m] the actuator's stiffness against an obstacle (a servo-hydraulic column)
K_STOP = 2e8  # [N/m] a steel end stop


def stopped_record(stop_at, seed=1, duration=1.5, rate=3000.0, noise=0.01):
    """A broadband record whose piston meets an end stop at ``stop_at`` times the commanded motion's largest x.

    Returns
    -------
    table : pandas.DataFrame
        The test table (test, t_s, x_m, F_N, V_V) as recorded: the piston's x, the load cell's force with
        ``noise`` of the damper's force range.
    damper : ndarray
        The damper's own force [N] (no noise).
    reaction : ndarray
        The stop's force [N] (0 where the piston is off it).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / rate)
    freq, phase = rng.uniform(2.0, 45.0, 12), rng.uniform(0, 2 * np.pi, 12)
    amp = 1.5e-3 / np.sqrt(freq / 10.0)
    arg = 2 * np.pi * freq[:, None] * t + phase[:, None]
    x_c = np.sum(amp[:, None] * np.sin(arg), axis=0)
    xdot_c = np.sum((amp * 2 * np.pi * freq)[:, None] * np.cos(arg), axis=0)
    x_s = stop_at * x_c.max()
    contact = x_c > x_s
    share = K_ACTUATOR / (K_ACTUATOR + K_STOP)
    x = np.where(contact, x_s + share * (x_c - x_s), x_c)
    xdot = np.where(contact, share * xdot_c, xdot_c)
    switches = np.sort(rng.uniform(0, duration, int(40 * duration)))
    v = 2.25 * (np.searchsorted(switches, t) % 2)
    damper = spencer_reference.model_force(TRUE, t, x, xdot, v)
    reaction = K_STOP * np.clip(x - x_s, 0.0, None)
    force = damper + reaction + noise * np.ptp(damper) * rng.standard_normal(t.size)
    table = pd.DataFrame({"test": f"stop{seed}", "t_s": t, "x_m": x, "F_N": force, "V_V": v})
    return table, damper, reaction


@pytest.fixture(scope="module")
def stopped():
    """Six contacts in 1.5 s, 4.9 % of the samples, reactions up to 10 kN; one light touch (1 kN)."""
    return stopped_record(0.7)


def events(reaction):
    """(start, stop) sample index pairs of the contacts (stop exclusive)."""
    return np.flatnonzero(np.diff(np.r_[0, (reaction > 0).astype(int), 0])).reshape(-1, 2)


def contacts_of(table):
    t = table.t_s.to_numpy()
    faults, bad, _ = find_faults(t, {"x_m": table.x_m.to_numpy(), "F_N": table.F_N.to_numpy()})
    return [f for f in faults if f.kind == "stroke-end contact"], bad


def test_force_envelope_of_a_bingham_damper():
    """Samples of a Bingham plastic, F = F_y sgn(v) + c v (Stanway et al. 1987) with noise sigma: the envelope is
    the line through each speed bin's 99th percentile, so its yield force lies above F_y by the noise's 99th
    percentile (2.33 sigma) plus at most c times a bin's width in speed (20 bins of 0.025 m/s here)."""
    rng = np.random.default_rng(3)
    v = rng.uniform(-0.5, 0.5, 4000)
    sigma = 16.0
    force = 800.0 * np.sign(v) + 2000.0 * v + sigma * rng.standard_normal(v.size)
    yield_force, slope = force_envelope(np.abs(v), force)
    assert 800.0 + 2.33 * sigma <= yield_force <= 800.0 + 2.33 * sigma + 2000.0 * 0.025
    assert slope == pytest.approx(2000.0, rel=0.05)
    assert force_envelope(np.abs(v[:300]), force[:300])[0] is None  # too few samples to say


def test_an_end_stop_is_found_with_its_span(stopped):
    """Every contact whose reaction exceeds the damper's largest force is in a reported span from its first to
    its last sample; what the spans hold beyond the contacts is the piston's approach within the stroke-end band
    (here: no more than 10 ms on either side of a contact). A light touch, whose force stays within the damper's,
    cannot be told from the damper and is not required."""
    table, damper, reaction = stopped
    t = table.t_s.to_numpy()
    found, bad = contacts_of(table)
    assert len(found) == 1 and found[0].channel == "F_N" and "largest value" in found[0].detail
    flagged = np.zeros(t.size, bool)
    for a, b in found[0].spans:
        flagged |= (t >= a) & (t <= b)
    hard = [(a, b) for a, b in events(reaction) if reaction[a:b].max() > np.abs(damper).max()]
    assert len(hard) == 6
    for a, b in hard:
        assert flagged[a:b].all(), t[a]
    near = np.zeros(t.size, bool)
    for a, b in events(reaction):
        near |= (t >= t[a] - 0.01) & (t <= t[b - 1] + 0.01)
    assert not (flagged & ~near).any()
    assert bad["F_N"][flagged].all() and "x_m" not in bad  # the displacement is right and stays as it is


def test_no_contact_on_sines_and_broadband_records():
    """A sine's turning points lie at its stroke's extremes, at low speed, with the damper's force there: not a
    contact (the issue's fitting programme of 12 sine tests, two cycles each after the damper's start from rest,
    its command-step tests, a broadband record of the
    independent model and one of lab_generator's LSODA rig, and the stopped record's motion without its stop)."""
    sines, _ = lab.run_programme(lab.fit_programme(cycles=2.0) + lab.step_programme(), lab.Sensors(), seed=1)
    broadband, _ = lab.run_programme(
        [lab.BroadbandTest("bb", duration=1.0, seed=3)], lab.Sensors(rate=3000.0), seed=2, rtol=1e-7, method="LSODA"
    )
    free, _, _ = stopped_record(1.1)  # the stop beyond the stroke: never met
    for table in (sines, broadband, lab.sines_record(TRUE, 1), free):
        for name, rows in table.groupby("test", sort=False):
            assert not contacts_of(rows)[0], name


def test_the_fit_recovers_the_damper_as_if_the_stop_were_not_there(stopped):
    """Fitted with default options on the record with its contacts, the laws and eta are within 10 % of the
    generator's set (alpha as the identified combination alpha z_max), and the printed NRMSE, which leaves the
    contacts out, within 10 % of the generator's own parameters' on the same samples; the note names the spans."""
    table, damper, reaction = stopped
    record = records_from_table(table)[0]
    assert not record.valid[reaction > np.abs(damper).max()].any()
    assert any("stroke-end contact" in n and "excluded from the fit and its NRMSE" in n for n in record.notes)
    # the contacts matter: counted, they make the generator's own parameters score 5x worse
    floor = score(TRUE_PARAMETERS, TRUE["k1"], -TRUE["k1"] * TRUE["x0"], record, 0.1)
    counted = dataclasses.replace(record, valid=None)
    assert score(TRUE_PARAMETERS, TRUE["k1"], -TRUE["k1"] * TRUE["x0"], counted, 0.1) > 5 * floor
    result = identify([record], FitOptions(motion_lag=0.0))  # the record's channels have no lag
    p = result.parameters.to_dict()
    for v in (0.0, 2.25):
        hysteretic = spencer_reference.hysteretic_force(p, v)
        assert hysteretic == pytest.approx(spencer_reference.hysteretic_force(TRUE, v), rel=0.10), v
        for a, b in (("c0a", "c0b"), ("c1a", "c1b")):
            assert p[a] + p[b] * v == pytest.approx(TRUE[a] + TRUE[b] * v, rel=0.10), (a, v)
    assert p["eta"] == pytest.approx(TRUE["eta"], rel=0.10)
    assert result.nrmse[record.name] <= 1.1 * floor


def test_a_record_mostly_against_its_stop_is_refused():
    """Stopped at a third of its stroke the piston spends over 20 % of the record against the stop: refused,
    naming the force channel and the contact."""
    table, _, reaction = stopped_record(0.3)
    assert np.mean(reaction > 0) > 0.2
    with pytest.raises(InputError, match="stroke-end contact") as err:
        records_from_table(table, source="r.csv")
    assert err.value.field == "F_N"
