"""Test tables as strangers' rigs and spreadsheets write them (issue 22, 'files from strangers'): descriptive
headers with units in brackets, a single record without a test column, empty cells where the recorder dropped
out. Each is read to the same SI table as the canonical form, or refused naming the file, column and row."""

import numpy as np
import pandas as pd
import pytest

from mrdesign.errors import InputError
from mrdesign.fit.faults import printed_clock
from mrdesign.fit.testdata import read_test_table, records_from_table

RATE_HZ = 1000.0


def _record(name="run1", seconds=2.0, rate=RATE_HZ):
    """A 2 Hz, 10 mm test of a viscous 2 kN s/m damper with a little force noise (SI, canonical columns)."""
    t = np.arange(int(seconds * rate)) / rate
    x = 0.01 * np.sin(2 * np.pi * 2.0 * t)
    xdot = 0.01 * 2 * np.pi * 2.0 * np.cos(2 * np.pi * 2.0 * t)
    force = 2000.0 * xdot + np.random.default_rng(0).normal(0, 2.0, t.size)
    return pd.DataFrame({"test": name, "t_s": t, "x_m": x, "xdot_m_s": xdot, "F_N": force, "V_V": 1.0})


def _write(path, table):
    table.to_csv(path, index=False)
    return path


def test_descriptive_headers_with_units_in_brackets_read_as_their_suffixes(tmp_path):
    canonical = _record()
    worded = pd.DataFrame(
        {
            "Test": canonical["test"],
            "Time (s)": canonical["t_s"],
            "Displacement [mm]": 1e3 * canonical["x_m"],
            "Velocity (mm/s)": 1e3 * canonical["xdot_m_s"],
            "Force [kN]": 1e-3 * canonical["F_N"],
            "Voltage (V)": canonical["V_V"],
        }
    )
    read = read_test_table(_write(tmp_path / "worded.csv", worded))
    expected = read_test_table(_write(tmp_path / "canonical.csv", canonical))
    pd.testing.assert_frame_equal(read[expected.columns], expected, rtol=1e-12)
    assert read.attrs["units"]["x"] == "mm" and read.attrs["units"]["F"] == "kN"


def test_a_single_record_without_a_test_column_is_one_test_named_after_the_file(tmp_path):
    table = read_test_table(_write(tmp_path / "rig-2026-12-25.csv", _record().drop(columns="test")))
    assert set(table["test"]) == {"rig-2026-12-25"} and len(table) == 2000
    # two records one after the other without a test column: the restart of the time is named, with the cause
    two = pd.concat([_record("a"), _record("b")]).drop(columns="test")
    with pytest.raises(InputError, match="data row 2001 .*no test column") as info:
        read_test_table(_write(tmp_path / "two.csv", two))
    assert info.value.field == "t_s"


def test_empty_cells_are_a_dropout_left_out_as_missing_samples(tmp_path):
    raw = _record()
    raw.loc[500:519, "F_N"] = np.nan  # the force channel dropped out for 20 ms
    raw.loc[1500, "x_m"] = np.nan
    table = read_test_table(_write(tmp_path / "dropout.csv", raw))
    assert len(table) == 2000 - 21 and np.isfinite(table[["t_s", "x_m", "F_N"]].to_numpy()).all()
    (record,) = records_from_table(table, motion="as-recorded")
    said = " ".join(record.notes)
    assert "21 rows with empty cells (x_m, F_N) left out" in said
    # the fault finder sees the missing samples as clock gaps and keeps both spans out of the fit
    assert "clock gap" in said and "0.499-0.52 s" in said
    assert not record.valid[(record.t > 0.499) & (record.t < 0.52)].any()
    assert record.valid.mean() > 0.98


def test_a_test_mostly_empty_or_with_text_is_refused_naming_column_and_row(tmp_path):
    raw = _record()
    raw.loc[100:600, "F_N"] = np.nan  # 25 % of the samples: too much to leave out
    with pytest.raises(InputError, match=r"501 of 2000 rows have empty cells \(F_N\)") as info:
        read_test_table(_write(tmp_path / "mostly-empty.csv", raw))
    assert info.value.field == "F_N"
    text = _record().astype({"x_m": object})
    text.loc[7, "x_m"] = "12.3mm"
    with pytest.raises(InputError, match=r"x_m: not a finite number in data row 8: '12.3mm'$"):
        read_test_table(_write(tmp_path / "text.csv", text))


def test_a_uniform_clock_with_a_missing_sample_is_not_read_as_rounding():
    """One missing sample of a 1 kHz clock printed to 1 ms fits a straight line within half a digit (the excess
    balances at +-0.5 ms): it must stay a gap, not be closed up by shifting the samples around it."""
    t = np.delete(np.arange(3000) / RATE_HZ, 300)
    clock, note = printed_clock(np.round(t, 3))
    assert note is None and np.array_equal(clock, np.round(t, 3))
    # a clock rounded to 0.1 ms at 3004.8 Hz (the NEES records) is still read as the uniform clock it rounds
    true = np.arange(3000) / 3004.8
    clock, note = printed_clock(np.round(true, 4))
    assert note and np.max(np.abs(clock - true)) < 1e-6


def test_a_dead_channel_is_refused_naming_the_file_and_test(tmp_path):
    dead = pd.concat([_record("live"), _record("dead").assign(F_N=0.0)])
    with pytest.raises(InputError, match=r"dead.csv: F_N: test 'dead': the force does not vary"):
        read_test_table(_write(tmp_path / "dead.csv", dead))


def test_swapped_displacement_and_force_columns_are_named_as_swapped(tmp_path):
    """No unit makes a 'stroke' of 6 m and a 'force' of 0.01 N plausible; exchanging the two columns does."""
    record = _record()
    swapped = record.assign(x_m=record["F_N"], F_N=record["x_m"])
    with pytest.raises(InputError, match="x_m and F_N look swapped") as info:
        read_test_table(_write(tmp_path / "swapped.csv", swapped))
    assert info.value.field == "x_m"
    # a table in mm and kN (both off by a unit, not swapped) still gets the unit advice
    in_mm = record.assign(x_m=1e3 * record["x_m"])
    with pytest.raises(InputError, match="likely mm"):
        read_test_table(_write(tmp_path / "mm.csv", in_mm))
