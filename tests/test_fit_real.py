"""Identification from measurements as labs publish them (issue 22): broadband records, measured commands, sensor
faults, held-out scoring, unit mistakes.

The records come from ``lab_generator.BroadbandTest``: an independent implementation of Spencer et al. (1997)
integrated by scipy (LSODA at rtol 1e-9; it agrees with Radau to 1.4e-7 of the force range), a random 0-50 Hz
displacement of +-6 mm, the command switched at random between 0 and 2.25 V about 40 times a second, recorded at
3 kHz with 5 um displacement noise, 1 um quantisation, 1.5 % force noise, no velocity column, and the command as
a DAQ measures it (every switch rings by 0.43 V: the channel reads -0.5..2.8 V, as the issue's record did).
"""

import dataclasses

import numpy as np
import pandas as pd
import pytest

import lab_generator as lab
from spencer_reference import hysteretic_force
from mrdesign.cli import main
from mrdesign.damper.boucwen import BoucWenParameters
from mrdesign.errors import InputError
from mrdesign.fit.faults import find_faults
from mrdesign.fit.identify import FitOptions, identify, score, split_holdout
from mrdesign.fit.motion import estimate_motion
from mrdesign.fit.testdata import read_test_table, records_from_table, validate_table

TRUE = lab.SPENCER_SI
TRUE_PARAMETERS = BoucWenParameters(**TRUE, v_min=0.0, v_max=2.25)
SENSORS = lab.Sensors(rate=3000.0, velocity_column=False, command_noise=0.01, command_overshoot=0.43)


@pytest.fixture(scope="module")
def broadband():
    """Two 1.5 s broadband records of the same damper (a fit record and an unseen one) and their truths."""
    tests = [lab.BroadbandTest("rec1", duration=1.5, seed=1), lab.BroadbandTest("rec2", duration=1.5, seed=2)]
    return lab.run_programme(tests, SENSORS, seed=5, rtol=1e-9, method="LSODA")


def test_the_measured_command_is_accepted_with_a_note_and_an_implausible_one_refused(broadband):
    """The ringing command (-0.5..2.8 V on a 0..2.25 V driver; issue 22 refused it with a numpy repr) is clipped
    with a note; a command twice the range is refused naming the column and --command-range, in plain numbers."""
    table, _ = broadband
    assert table["V_V"].min() < -0.4 and table["V_V"].max() > 2.6
    record = records_from_table(table, source="rec.csv")[0]
    assert record.command.min() == 0.0 and record.command.max() == 2.25
    assert "clipped to its nominal range 0..2.25 V" in record.notes[0]
    doubled = table.assign(V_V=2 * table["V_V"])
    with pytest.raises(InputError) as err:
        records_from_table(doubled, source="rec.csv")
    message = str(err.value)
    assert err.value.field == "V_V" and "--command-range" in message and "np." not in message


def test_broadband_motion_is_filtered_only_above_its_content(broadband):
    """The recorded x (5 um noise) of a broadband record: the estimate is not the harmonic model, it keeps the
    motion (x error well below the noise) and gives a velocity 5x closer to the exact one than the recorded
    derivative of x."""
    table, truth = broadband
    rows = table[table.test == "rec1"]
    t, x = rows.t_s.to_numpy(), rows.x_m.to_numpy()
    est = estimate_motion(t, x)
    assert est.method.startswith("broadband") and "periodic" not in est.method
    exact_x, exact_v = truth["rec1"].x_m.to_numpy(), truth["rec1"].xdot_m_s.to_numpy()
    inner = slice(50, -50)
    assert np.sqrt(np.mean((est.x - exact_x)[inner] ** 2)) < 0.5 * 5e-6
    record = records_from_table(rows)[0]
    v_recorded = np.sqrt(np.mean((record.xdot_measured - exact_v)[inner] ** 2))
    assert np.sqrt(np.mean((est.xdot - exact_v)[inner] ** 2)) < 0.2 * v_recorded


def test_broadband_fit_recovers_the_damper_and_scores_the_unseen_record_at_its_floor(broadband):
    """Default options on one record, the other held out: the laws and eta within 10 % of the generator's set
    (alpha as the identified combination alpha z_max), the printed and the held-out NRMSE (recorded motion,
    recorded force) within 10 % of what the generator's own parameters score on the same data."""
    table, _ = broadband
    records = records_from_table(table)
    fit, held = split_holdout(records, tests=("rec2",))
    result = identify(fit, FitOptions(), held_out_tests=held)
    p = result.parameters.to_dict()
    for v in (0.0, 2.25):
        assert hysteretic_force(p, v) == pytest.approx(hysteretic_force(TRUE, v), rel=0.10), v
        for a, b in (("c0a", "c0b"), ("c1a", "c1b")):
            assert p[a] + p[b] * v == pytest.approx(TRUE[a] + TRUE[b] * v, rel=0.10), (a, v)
    assert p["eta"] == pytest.approx(TRUE["eta"], rel=0.10)
    preload = -TRUE["k1"] * TRUE["x0"]
    for r in records:
        floor = score(TRUE_PARAMETERS, TRUE["k1"], preload, r, 0.1)
        printed = result.nrmse.get(r.name, result.nrmse_held_out.get(r.name))
        assert printed <= 1.1 * floor, (r.name, printed, floor)
    assert set(result.nrmse_held_out) == {"rec2"}
    assert any("clipped" in w for w in result.warnings)
    assert any("'rec2'" in w and "clipped" in w for w in result.warnings)  # the held-out record's notes too


def test_holdout_fraction_fits_the_head_and_scores_the_tail(broadband):
    table, _ = broadband
    records = records_from_table(table[table.test == "rec1"])
    fit, held = split_holdout(records, fraction=0.25)
    assert fit[0].duration == pytest.approx(0.75 * records[0].duration, abs=1e-3)
    assert held[0][0] is records[0] and held[0][1] == pytest.approx(records[0].t[0] + 0.75 * records[0].duration)
    with pytest.raises(InputError, match="no test 'nope'"):
        split_holdout(records, tests=("nope",))
    with pytest.raises(InputError, match="none is left"):
        split_holdout(records, tests=("rec1",))


def test_sensor_faults_are_found_with_their_spans_and_excluded(broadband):
    """A load cell clipping at 85 % of the peak force, a force spike, a held (dropped-out) force, a displacement
    spike and 10 ms of missing samples: each found where it was put, excluded; the clean record has none."""
    table, _ = broadband
    rows = table[table.test == "rec1"].reset_index(drop=True)
    assert records_from_table(rows)[0].valid is None  # no false alarm on the clean record
    full_scale = 0.85 * rows.F_N.abs().max()
    faulty = lab.with_faults(
        rows,
        saturate_N=full_scale,
        spikes=[(0.6123, "F_N", 900.0), (0.9, "x_m", 0.002)],
        held=[(1.0, 1.02, "F_N")],
        gap=(1.2, 1.21),
    )
    t = faulty.t_s.to_numpy()
    faults, bad, _ = find_faults(t, {"x_m": faulty.x_m.to_numpy(), "F_N": faulty.F_N.to_numpy()})
    kinds = {}
    for f in faults:  # saturation at +full scale and at -full scale are two faults
        kinds.setdefault((f.kind, f.channel), []).append(f)
    assert set(kinds) == {
        ("saturated", "F_N"),
        ("spikes", "F_N"),
        ("held", "F_N"),
        ("spikes", "x_m"),
        ("clock gap", "t_s"),
    }

    def covers(found, time):
        return any(a - 1e-3 <= time <= b + 1e-3 for f in found for a, b in f.spans)

    assert covers(kinds["spikes", "F_N"], 0.6123) and covers(kinds["spikes", "x_m"], 0.9)
    assert covers(kinds["held", "F_N"], 1.01) and covers(kinds["clock gap", "t_s"], 1.2)
    clipped = t[np.abs(faulty.F_N.to_numpy()) == full_scale]
    assert clipped.size > 10
    assert all(covers(kinds["saturated", "F_N"], s) for s in clipped)
    record = records_from_table(faulty)[0]
    assert not record.valid[np.abs(record.force) == full_scale].any()
    assert any("sensor faults found and excluded" in n and "F_N saturated" in n for n in record.notes)
    # the repaired displacement has no spike left
    assert np.max(np.abs(np.diff(record.x_measured))) < 1e-3
    # a channel mostly clipped is refused, naming it
    with pytest.raises(InputError, match="sensor faults affect") as err:
        records_from_table(lab.with_faults(rows, saturate_N=0.3 * rows.F_N.abs().max()), source="r.csv")
    assert err.value.field == "F_N"


def _sine_rows(**columns):
    t = np.arange(2001) / 2000.0
    w = 2 * np.pi * 2.5
    base = {"test": "a", "t_s": t, "x_m": 0.01 * np.sin(w * t), "F_N": 800 * np.tanh(np.cos(w * t) / 0.1), "V_V": 1.0}
    base.update(columns)
    return pd.DataFrame(base)


@pytest.mark.parametrize(
    "argv, field, phrase",
    [
        (["--command-range", "0:1e9"], "--command-range", "<= 1000 V"),
        (["--units", "x=mm,x=m"], "--units", "given twice"),
        (["--units", "I=mA"], "--units", "contradicts"),
    ],
)
def test_contradicting_or_absurd_options_exit_2(tmp_path, capsys, argv, field, phrase):
    path = tmp_path / "t.csv"
    _sine_rows().drop(columns="V_V").assign(I_A=1.0).to_csv(path, index=False)
    assert main(["fit", "--data", str(path), "--out", str(tmp_path / "o"), *argv]) == 2
    err = capsys.readouterr().err
    assert field in err and phrase in err and "Traceback" not in err
    assert not (tmp_path / "o" / "damper.toml").exists()


@pytest.mark.parametrize(
    "column, values, named",
    [
        ("t_ms", lambda r: r.t_s, "t_ms"),  # seconds in a millisecond column
        ("x_mm", lambda r: r.x_m, "x_mm"),  # metres in a millimetre column
    ],
)
def test_a_unit_suffix_holding_si_values_is_named(tmp_path, column, values, named):
    """issue 22 blamed these on the velocity column (proposing mm/s); the column at fault is named."""
    rows = _sine_rows()
    rows["xdot_m_s"] = np.gradient(rows.x_m, rows.t_s)
    rows[column] = values(rows)
    rows = rows.drop(columns=column.split("_")[0] + ("_s" if column.startswith("t") else "_m"))
    path = tmp_path / "t.csv"
    rows.to_csv(path, index=False)
    with pytest.raises(InputError) as err:
        read_test_table(path)
    assert err.value.field == named and "xdot" not in str(err.value)


def test_force_of_a_large_damper_in_kn_is_refused_and_a_daq_header_with_a_unit_row_read(tmp_path):
    """A 5.2 kN damper written in kN without saying so (issue 22: fitted 1000x too small) is refused naming
    F_N and kN; the DAQ header t,x,F,V with a unit row reads as SI."""
    rows = _sine_rows()
    path = tmp_path / "kn.csv"
    rows.assign(F_N=rows.F_N * 5200 / 800 / 1e3).to_csv(path, index=False)
    with pytest.raises(InputError, match="kN") as err:
        read_test_table(path)
    assert err.value.field == "F_N"
    daq = tmp_path / "daq.csv"
    body = rows.assign(t_s=rows.t_s * 1e3, x_m=rows.x_m * 1e3).to_csv(index=False, header=False)
    daq.write_text("test,t,x,F,V\n-,ms,mm,N,V\n" + body)
    table = read_test_table(daq)
    np.testing.assert_allclose(table.x_m, rows.x_m, rtol=1e-12)
    np.testing.assert_allclose(table.t_s, rows.t_s, rtol=1e-12, atol=1e-15)
    validate_table(table.copy())


def test_an_i_a_table_with_a_command_range_but_no_current_max_is_warned(tmp_path, capsys):
    rows = _sine_rows().drop(columns="V_V").assign(I_A=0.5)
    path = tmp_path / "t.csv"
    rows.to_csv(path, index=False)
    code = main(["fit", "--data", str(path), "--out", str(tmp_path / "o"), "--no-figures", "--command-range", "0:1"])
    assert code == 0
    assert "--current-max" in capsys.readouterr().err


def test_records_keep_the_recorded_motion_for_scoring():
    rows = _sine_rows()
    record = records_from_table(rows)[0]
    assert np.array_equal(record.x_measured, rows.x_m.to_numpy()) and record.xdot_measured is not None
    assert dataclasses.replace(record, x_measured=None).x_measured is None


def test_a_slew_limited_driver_is_identified_and_chosen_on_held_out_data():
    """Records from the independent model with a slew-limited command filter (u' = clip(-eta (u - v), -r, r),
    eta 300 1/s, r = 250 V/s: a full step starts at r, 2.7 times slower than eta 2.25 V): the default fit keeps
    the slew-limited form (held-out error) and recovers eta and r within 10 %."""
    truth = {**TRUE, "eta": 300.0, "slew_rate": 250.0}
    table = pd.concat([lab.sines_record(truth, 1), lab.sines_record(truth, 2)], ignore_index=True)
    fit, held = split_holdout(records_from_table(table), tests=("rec2",))
    result = identify(fit, FitOptions(), held_out_tests=held)
    assert result.filter_selection["chosen"] == "slew-limited", result.filter_selection["reason"]
    assert result.parameters.eta == pytest.approx(300.0, rel=0.10)
    assert result.parameters.slew_rate == pytest.approx(250.0, rel=0.10)
    floor = 0.01  # the force noise, RMS / peak-to-peak of the noise-free force
    assert result.nrmse_held_out["rec2"] < 1.15 * floor
