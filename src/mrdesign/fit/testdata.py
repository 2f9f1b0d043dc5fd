"""Damper test tables: reading, validation and the per-test records the identification works on.

A test table has one row per sample and the columns

- ``test``      test id (any text or number); the samples of one test are contiguous in time,
- ``t_s``       time [s], strictly increasing within a test,
- ``x_m``       piston displacement [m],
- ``F_N``       measured damper force [N],
- ``V_V`` or ``I_A``  the command voltage [V] or the coil current [A]; constant within a test, or varying
  (steps, ramps: the command filter η is then identified),
- ``xdot_m_s``  (optional) piston velocity [m/s], only checked against the motion estimated from x.

Without a ``test`` column the file is one record, named after the file. Spreadsheet and DAQ headers that name
the quantity in words with the unit in brackets (``Time (s)``, ``Displacement [mm]``, ``Force (kN)``,
``Voltage (V)``, `WORDS`) read as the suffixes below. Empty cells (``NA``, ``#N/A``) in a measured column are a
recorder's dropout: their rows are left out and the missing samples treated as a clock gap.

Other columns are ignored. The separator (``,``, ``;``, tab) is detected, and with ``;`` a decimal comma too.
Units other than SI are stated by a column name with another unit suffix (``t_ms``, ``x_mm``, ``x_cm``, ``F_kN``,
``xdot_mm_s``, ``xdot_cm_s``, ``I_mA``, ``V_mV``) or by a unit row under the header (``s, mm, kN, …``); a DAQ
header without units (``t, x, F``) takes them from its unit row or from ``units={"x": "mm", …}`` (``mrdesign fit
--units x=mm,F=kN``), else SI. A stated unit that contradicts a column's name is an input error. Columns whose
unit is not stated explicitly are
checked for plausibility (sampling interval, stroke, force level, velocity against the derivative of x, current)
and a table that looks like ms, mm, cm, kN, cm/s or mm/s is refused naming the file, the column and the likely
unit. Each test's motion is then estimated from its displacement (`mrdesign.fit.motion`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import savgol_filter

from ..errors import InputError
from ..io import read_text
from ..schema import Problems
from .faults import MAX_AFFECTED, find_faults, printed_clock, repair
from .motion import estimate_motion

REQUIRED = ("test", "t_s", "x_m", "F_N")
COMMANDS = ("V_V", "I_A")
MIN_SAMPLES = 20
COMMAND_TOLERANCE = 1e-6  # relative spread below which a test's command counts as constant

# quantity -> canonical column, SI unit and the units accepted for it (factor to SI)
QUANTITIES = {
    "t": ("t_s", "s", {"s": 1.0, "ms": 1e-3}),
    "x": ("x_m", "m", {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6}),
    "xdot": ("xdot_m_s", "m/s", {"m/s": 1.0, "cm/s": 1e-2, "mm/s": 1e-3}),
    "F": ("F_N", "N", {"N": 1.0, "kN": 1e3}),
    "V": ("V_V", "V", {"V": 1.0, "mV": 1e-3}),
    "I": ("I_A", "A", {"A": 1.0, "mA": 1e-3}),
}
CANONICAL = {col: q for q, (col, _, _) in QUANTITIES.items()}
# plausibility limits of a damper test in SI (outside them a unit is probably wrong)
MAX_SAMPLE_INTERVAL_S = 0.02  # a rig samples at 50 Hz or faster
MAX_HALF_STROKE_M = 0.25
MIN_PEAK_FORCE_N = 50.0  # the smallest MR dampers give tens of N; in kN a 50 kN damper would still pass
MIN_SAMPLE_INTERVAL_S = 1e-5  # no rig samples above 100 kHz
MIN_HALF_STROKE_M = 2e-5  # 20 um: below the hysteresis' own turnover, nothing to fit
MAX_CURRENT_A = 20.0
VELOCITY_RATIO_TOLERANCE = 0.25  # |RMS(xdot column) / RMS(derivative of x) - 1| allowed


def _unit_key(unit: str) -> str:
    return unit.strip().replace("µ", "u").replace("_", "/") if unit is not None else unit


def parse_units(text, source="command line", field="--units") -> dict:
    """``"x=mm,F=kN"`` -> ``{"x": "mm", "F": "kN"}``, checked against `QUANTITIES`."""
    units: dict[str, str] = {}
    for item in filter(None, (p.strip() for p in str(text).split(","))):
        if "=" not in item:
            raise InputError(f"expected quantity=unit items like x=mm,F=kN, got {item!r}", source=source, field=field)
        q, u = (p.strip() for p in item.split("=", 1))
        if q in units:
            raise InputError(
                f"{q} is given twice ({q}={units[q]}, {q}={u}): state each unit once", source=source, field=field
            )
        units[q] = u
    return check_units(units, source, field)


def check_units(units: dict, source="command line", field="--units") -> dict:
    out = {}
    for q, u in (units or {}).items():
        q = {"xd": "xdot", "v": "xdot", "f": "F", "I_A": "I", "V_V": "V"}.get(q, q)
        if q not in QUANTITIES:
            raise InputError(f"unknown quantity {q!r}; allowed: {', '.join(QUANTITIES)}", source=source, field=field)
        key = _unit_key(u)
        allowed = QUANTITIES[q][2]
        match = [k for k in allowed if k.lower() == key.lower()] if key not in allowed else [key]
        if not match:
            raise InputError(f"unknown unit {u!r} for {q}; allowed: {', '.join(allowed)}", source=source, field=field)
        out[q] = match[0]
    return out


@dataclass(frozen=True, eq=False)
class DamperRecord:
    """One constant-command test.

    Parameters
    ----------
    name : str
        Test id.
    t, x, xdot, force : ndarray
        Time [s], displacement [m], velocity [m/s] and measured force [N] per sample.
        ``x`` and ``xdot`` are what the model is driven with: the motion estimated from the measured
        displacement (see `mrdesign.fit.motion`), or the table's columns as recorded.
    voltage : float
        Command voltage [V] (a varying command: its time average, used only to group tests).
    current : float or None
        Coil current [A] if the table gives it (a varying current: its time average).
    velocity_source : str
        How ``x`` and ``xdot`` were obtained.
    command : ndarray or None
        Command voltage per sample [V] if it varies within the test (steps, ramps), else None.
    x_measured, xdot_measured : ndarray or None
        The motion as recorded: x [m] and ẋ [m/s] (the table's column, else the Savitzky–Golay derivative of
        x); the fit is scored with them (`recorded`).
    notes : tuple of str
        What was done to the test's data before the fit (a command clipped to its range, sensor faults).
    valid : ndarray of bool or None
        Samples that count in the fit and its error (False where a sensor fault was found); None: all.
    """

    name: str
    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    force: np.ndarray
    voltage: float
    current: float | None
    velocity_source: str
    command: np.ndarray | None = None
    x_measured: np.ndarray | None = None
    xdot_measured: np.ndarray | None = None
    notes: tuple = ()
    valid: np.ndarray | None = None

    @property
    def duration(self) -> float:
        """Length of the record [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def varying(self) -> bool:
        """True if the command changes within the test."""
        return self.command is not None

    def command_samples(self) -> np.ndarray:
        """Command voltage at every sample [V]."""
        return self.command if self.command is not None else np.full(self.t.shape, self.voltage)


def recorded(record: DamperRecord) -> DamperRecord:
    """The test driven by its motion as recorded (what a fit is scored with, whatever motion it was fitted to)."""
    if record.x_measured is None or record.xdot_measured is None:  # both or neither
        return record
    return dataclasses.replace(record, x=record.x_measured, xdot=record.xdot_measured)


# A measured command may leave its nominal range by switching transients and noise (issue 22: -0.43..2.69 V on a
# 0..2.25 V driver, 0.17 % of the samples below 0, half of them at 2.255 V): such samples are clipped. A command
# further out, or many samples beyond the noise margin, means another range (or unit) and is refused.
COMMAND_NOISE_MARGIN = 0.02  # of the range: beyond the range by less is noise (not counted)
COMMAND_TRANSIENT_REACH = 0.35  # of the range: the farthest a transient may reach beyond the range
COMMAND_TRANSIENT_SHARE = 0.05  # the largest share of samples beyond the noise margin


def clip_command(values, lo, hi, unit, what, option):
    """A measured command clipped to its nominal range ``lo..hi``, and a note of what was done (None if nothing).

    Raises ValueError (with the message) if the excursions are implausible for transients or noise."""
    span = hi - lo
    below, above = lo - values, values - hi
    beyond = np.maximum(below, above)
    if not np.any(beyond > 0):
        return values, None
    outside = beyond > COMMAND_NOISE_MARGIN * span
    share = float(np.mean(outside))
    extremes = f"from {values.min():.4g} to {values.max():.4g} {unit}"
    if float(beyond.max()) > COMMAND_TRANSIENT_REACH * span or share > COMMAND_TRANSIENT_SHARE:
        raise ValueError(
            f"{what} {extremes}, outside the nominal range {lo:g}..{hi:g} {unit} by more than switching "
            f"transients or noise would ({100 * share:.3g} % of the samples beyond it by over "
            f"{100 * COMMAND_NOISE_MARGIN:g} % of the range; transients may reach {100 * COMMAND_TRANSIENT_REACH:g} "
            f"% of it and cover at most {100 * COMMAND_TRANSIENT_SHARE:g} % of the samples); state the range with "
            f"{option} (e.g. {option} {f'{lo:g}:' if option == '--command-range' else ''}"
            f"{float(np.ceil(values.max())):g})"
        )
    note = (
        f"{what} {extremes} clipped to its nominal range {lo:g}..{hi:g} {unit}: "
        f"{100 * float(np.mean(beyond > 0)):.3g} % of the samples outside it ({100 * share:.3g} % by more than "
        f"{100 * COMMAND_NOISE_MARGIN:g} % of the range: switching transients or noise)"
    )
    return np.clip(values, lo, hi), note


def _separator(text: str) -> str:
    """The field separator of a CSV text: the most frequent of tab, ``;`` and ``,`` in its header line, else
    whitespace."""
    for line in text.splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            counts = {sep: line.count(sep) for sep in ("\t", ";", ",")}
            best = max(counts, key=counts.__getitem__)
            if counts[best]:
                return best
            return r"\s+" if len(line.split()) > 1 else ","  # whitespace-aligned columns
    return ","


_SUFFIX = re.compile(r"^(t|x|xdot|F|V|I)_(.+)$")
BARE = ("t", "x", "xdot", "F", "V", "I")  # a DAQ header without units (t,x,F): the unit row or --units states them
WORDS = {
    "test": "test",
    "time": "t",
    "displacement": "x",
    "position": "x",
    "velocity": "xdot",
    "force": "F",
    "voltage": "V",
    "command": "V",
    "current": "I",
}
"""Header words of spreadsheet and DAQ exports (``Time (s)``, ``Force [kN]``, ``Displacement``) and the quantity
they name; the unit in brackets or parentheses is read as a suffix would be. Bare letters stay as `BARE` (``V``
is the command voltage, as in ``V_V``)."""
_WORDED = re.compile(r"^(?P<word>[A-Za-z]+)\s*(?:[(\[]\s*(?P<unit>[^()\[\]]+?)\s*[)\]])?$")


def _plain_header(column: str) -> str:
    """A descriptive header in the table's own vocabulary: ``Force (kN)`` -> ``F_kN``, ``Time`` -> ``t``,
    ``Test`` -> ``test``; any other name as it is."""
    m = _WORDED.match(column.strip())
    if not m or m.group("word").lower() not in WORDS:
        return column
    q = WORDS[m.group("word").lower()]
    if q == "test" or not m.group("unit"):
        return q
    return f"{q}_{m.group('unit')}"


def _known_unit(q, text):
    allowed = QUANTITIES[q][2]
    key = _unit_key(text)
    found = [k for k in allowed if k.lower() == key.lower()]
    return found[0] if found else None


def _column_units(table: pd.DataFrame, source: str):
    """Units the file states for its columns, by name (``x_m``, ``x_mm``), by a unit row under the header, or
    neither (a bare name ``x``); renames the columns to the SI names.

    Returns ``named`` (quantity -> unit stated by the column's name or the unit row, the SI name's unit
    included), ``explicit`` (the quantities whose unit is stated by a suffix other than SI's or by the unit row:
    their plausibility check is off) and whether there is a unit row (to be removed). A unit row that contradicts
    a column's name is an input error.
    """
    first = table.iloc[0] if len(table) else None
    unit_row = first is not None and any(
        isinstance(v, str) and v.strip() in {u for _, _, us in QUANTITIES.values() for u in us} | {"um/s", "µm"}
        for v in first.to_numpy()
    )
    named: dict[str, str] = {}
    explicit: set[str] = set()
    rename: dict[str, str] = {}
    for col in table.columns:
        if col in CANONICAL:
            q, by_name = CANONICAL[col], QUANTITIES[CANONICAL[col]][1]
        elif col in BARE:
            q, by_name = col, None
        elif (m := _SUFFIX.match(col)) and _known_unit(m.group(1), m.group(2)):
            q, by_name = m.group(1), _known_unit(m.group(1), m.group(2))
        else:
            continue
        if QUANTITIES[q][0] != col:
            if QUANTITIES[q][0] in table.columns or QUANTITIES[q][0] in rename.values():
                continue  # the SI column is there too: this one is ignored as any other column
            rename[col] = QUANTITIES[q][0]
        by_row = None
        if unit_row and first is not None and isinstance(first[col], str) and first[col].strip() not in ("", "-"):
            by_row = check_units({q: first[col]}, source, f"{col} (unit row)")[q]
        if by_row and by_name and by_row != by_name:
            raise InputError(
                f"the unit row says {by_row} but the column's name says {by_name}: rename the column (e.g. "
                f"{q}_{by_row.replace('/', '_')}) or correct the unit row",
                source=source,
                field=col,
            )
        stated = by_row or by_name
        if stated:
            named[q] = stated
        if by_row or (by_name and by_name != QUANTITIES[q][1]):
            explicit.add(q)
    table.columns = [rename.get(c, c) for c in table.columns]
    return named, explicit, unit_row


def read_test_table(path, units=None, check_plausibility=True) -> pd.DataFrame:
    """Read a test table from CSV and validate it (see the module docstring and `validate_table`).

    Parameters
    ----------
    path : path
        CSV file; ``#`` starts a comment line; ``,``, ``;`` or tab separated (detected).
    units : dict, optional
        Units of quantities (``{"x": "mm", "F": "kN", "t": "ms"}``) stated by the caller, for columns whose name
        has no unit (``t``, ``x``, ``F``, ...) or to confirm the unit of their name; they switch that column's
        plausibility check off. One that contradicts the column's name or unit row is an input error.
    check_plausibility : bool
        Refuse tables whose values look like another unit than the one stated or implied.

    Returns
    -------
    pandas.DataFrame in SI units with the canonical column names; ``table.attrs["units"]`` holds the units the
    file was read in and ``table.attrs["separator"]`` the separator.
    """
    path = Path(path)
    text = read_text(path)  # UTF-8, a regular file, not binary; never echoed
    sep = _separator(text)
    try:
        table = pd.read_csv(io.StringIO(text), comment="#", sep=sep, skipinitialspace=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"not a readable CSV table ({exc})", source=str(path)) from None
    table.columns = [str(c).strip() for c in table.columns]
    plain = [_plain_header(c) for c in table.columns]
    if len(set(plain)) == len(plain):  # two headers naming one quantity are left as they are (and reported)
        table.columns = plain
    single_record = "test" not in table.columns
    if single_record:  # a single record (a DAQ export): one test, named after the file
        table.insert(0, "test", path.stem)
    if sep == ";":  # a decimal comma goes with the semicolon
        for col in table.columns:
            text_column = not pd.api.types.is_numeric_dtype(table[col])
            decimal_comma = r"^\s*-?\d+,\d*([eE][-+]?\d+)?\s*$"
            if text_column and table[col].astype(str).str.match(decimal_comma).any():
                table[col] = table[col].astype(str).str.replace(",", ".", regex=False)
    named, explicit, unit_row = _column_units(table, str(path)) if len(table) else ({}, set(), False)
    if unit_row:
        table = table.iloc[1:].reset_index(drop=True)
    for q, unit in check_units(units or {}, "command line", "--units").items():
        if q in named and named[q] != unit:
            column = QUANTITIES[q][0]
            raise InputError(
                f"{q}={unit} contradicts {path}, whose column {column} is in {named[q]} (by its name or unit "
                f"row): rename the column ({q}_{unit.replace('/', '_')}) or correct its unit row, or drop {q} from "
                "--units",
                source="command line",
                field="--units",
            )
        named[q] = unit
        explicit.add(q)
    stated = {q: named[q] for q in explicit}
    table.attrs["separator"] = {"\t": "tab", r"\s+": "whitespace"}.get(sep, sep)
    return validate_table(
        table, source=str(path), units=stated, check_plausibility=check_plausibility, single_record=single_record
    )


def table_hash(table: pd.DataFrame) -> str:
    """SHA-256 of a table's CSV text, for tables that were never a file (virtual tests)."""
    return hashlib.sha256(table.to_csv(index=False).encode()).hexdigest()


def validate_table(
    table: pd.DataFrame, source: str = "test table", units=None, check_plausibility=False, single_record=False
) -> pd.DataFrame:
    """Check columns, numbers and time order; convert stated units to SI; raise `InputError` naming the
    column and data row (data rows are numbered from 1, the first row after the header).

    Rows with an empty measured cell (a recorder's dropout) are removed: the test then has missing samples, which
    the fit treats as a clock gap (excluded, with its time span, `mrdesign.fit.faults`); a test that loses more
    than `MAX_AFFECTED` of its rows is an input error. ``table.attrs["dropouts"]`` lists what was removed.

    Returns
    -------
    pandas.DataFrame
        The table, validated in place (columns converted to SI), or without the dropout rows when there are some.

    Parameters
    ----------
    units : dict, optional
        ``{quantity: unit}`` the values are in (see `QUANTITIES`); they are converted to SI in place.
    check_plausibility : bool
        Check the columns whose unit is not stated for values that look like another unit
        (`check_plausibility`).
    single_record : bool
        The table had no test column and is read as one test (its time-order error says so).
    """
    table.columns = [str(c).strip() for c in table.columns]
    units = dict(units or {})
    missing = [c for c in REQUIRED if c not in table.columns]
    if missing:
        hint = ""
        if len(table.columns) == 1 and any(s in table.columns[0] for s in (";", "\t", ",", " ")):
            hint = " (the header is one field: is the separator something other than , ; or tab?)"
        raise InputError(
            f"missing column(s) {', '.join(missing)}; a test table needs test, t_s, x_m, F_N and "
            f"V_V or I_A (optional xdot_m_s), or the same quantities with a unit suffix (t_ms, x_mm, "
            f"F_kN, ...); found {list(table.columns)}{hint}",
            source=source,
            field=missing[0],
        )
    if not any(c in table.columns for c in COMMANDS):
        raise InputError(
            "missing the command column: give V_V (command voltage) or I_A (coil current); found "
            f"{list(table.columns)}",
            source=source,
            field="V_V",
        )
    if len(table) == 0:
        raise InputError("the table has no data rows", source=source)
    problems = Problems(source)
    if "xdot_m_s" in table.columns and table["xdot_m_s"].isna().all():
        del table["xdot_m_s"]  # an empty optional column: as if it were not there
    numeric = [c for c in ("t_s", "x_m", "F_N", "xdot_m_s") + COMMANDS if c in table.columns]
    empty = np.zeros(len(table), dtype=bool)  # rows with an empty cell (or NA, #N/A): a dropout of the recorder
    for column in numeric:
        missing = table[column].isna().to_numpy()
        values = pd.to_numeric(table[column], errors="coerce")
        bad = ~np.isfinite(values.to_numpy(dtype=float)) & ~missing
        empty |= missing
        if bad.any():
            rows = np.flatnonzero(bad)
            problems.add(
                column,
                f"not a finite number in data row{'s' if rows.size > 1 else ''} "
                f"{_rows(rows)}: '{table[column].iloc[rows[0]]}'",
            )
            continue
        factor = QUANTITIES[CANONICAL[column]][2].get(units.get(CANONICAL[column], ""), 1.0)
        table[column] = values.astype(float) * factor
    if table["test"].isna().any():
        problems.add("test", f"empty test id in data rows {_rows(np.flatnonzero(table['test'].isna().to_numpy()))}")
    problems.raise_if_any()  # the per-test checks need numbers and test ids
    if empty.any():
        table = _without_empty_rows(table, empty, numeric, problems)
        problems.raise_if_any()
    table["test"] = table["test"].astype(str)
    ids = table["test"].to_numpy()
    starts = np.r_[True, ids[1:] != ids[:-1]]
    if len(set(ids[starts])) != int(starts.sum()):
        name = pd.Series(ids[starts]).loc[lambda s: s.duplicated()].iloc[0]
        problems.add("test", f"the rows of test {name!r} are not contiguous")
    for name, rows in table.groupby("test", sort=False).groups.items():
        rows = np.asarray(rows)
        if rows.size < MIN_SAMPLES:
            problems.add("test", f"test {name!r} has {rows.size} samples, at least {MIN_SAMPLES} are needed")
            continue
        for column, what in (("x_m", "displacement"), ("F_N", "force")):
            if np.ptp(table[column].to_numpy()[rows]) == 0:
                problems.add(column, f"test {name!r}: the {what} does not vary (a dead or unconnected channel?)")
        dt = np.diff(table["t_s"].to_numpy()[rows])
        if np.any(dt <= 0):
            row = int(rows[np.flatnonzero(dt <= 0)[0] + 1])
            hint = (
                " (the file has no test column, so it is read as one record: a file of several tests needs one)"
                if single_record
                else ""
            )
            problems.add(
                "t_s", f"time must increase strictly within test {name!r}; it does not at data row {row + 1}{hint}"
            )
    problems.raise_if_any()
    table.attrs["units"] = {q: units.get(q, QUANTITIES[q][1]) for q in QUANTITIES if QUANTITIES[q][0] in table.columns}
    if check_plausibility:  # first: it names the likely unit of a column off by a unit factor
        check_plausibility_of(table, source, stated=set(units))
    for column in numeric:
        bound, unit = DATA_BOUNDS[column]
        too_big = np.flatnonzero(np.abs(table[column].to_numpy()) > bound)
        if too_big.size:
            problems.add(
                column,
                f"must be within +-{bound:g} {unit} (in SI units), got "
                f"{table[column].iloc[too_big[0]]:g} in data row{'s' if too_big.size > 1 else ''} "
                f"{_rows(too_big)}",
            )
    problems.raise_if_any()
    return table


def _without_empty_rows(table: pd.DataFrame, empty, columns, problems: Problems) -> pd.DataFrame:
    """The table without its rows with an empty measured cell, noted per test in ``attrs["dropouts"]``; a test
    that would lose more than `MAX_AFFECTED` of its rows is a problem instead."""
    dropouts = {}
    for name, rows in table.groupby("test", sort=False).groups.items():
        rows = np.asarray(rows)
        lost = rows[empty[rows]]
        if not lost.size:
            continue
        where = ", ".join(c for c in columns if table[c].iloc[lost].isna().any())
        if lost.size > MAX_AFFECTED * rows.size:
            problems.add(
                where.split(", ")[0],
                f"test {name!r}: {lost.size} of {rows.size} rows have empty cells ({where}), more than "
                f"{100 * MAX_AFFECTED:g} % can be left out; data rows {_rows(lost)}",
            )
            continue
        rows_word = "row" if lost.size == 1 else "rows"
        dropouts[str(name)] = (
            f"{lost.size} {rows_word} with empty cells ({where}) left out, data {rows_word} {_rows(lost)}"
        )
    kept = table[~empty].reset_index(drop=True)
    kept.attrs["dropouts"] = dropouts
    return kept


DATA_BOUNDS = {
    "t_s": (1e6, "s"),
    "x_m": (10.0, "m"),
    "F_N": (1e7, "N"),
    "xdot_m_s": (100.0, "m/s"),
    "V_V": (1000.0, "V"),
    "I_A": (1000.0, "A"),
}
"""Largest magnitude of each column of a test table in SI units (beyond any damper test rig)."""


def _rows(rows, shown=5) -> str:
    """Data-row numbers (from 1) for a message: the first few and how many more."""
    text = ", ".join(str(int(r) + 1) for r in rows[:shown])
    return text + (f" (and {len(rows) - shown} more)" if len(rows) > shown else "")


def _unit_error(source, column, message, likely, quantity):
    suffix = f"{QUANTITIES[quantity][0].split('_')[0]}_{likely.split(' ')[0].replace('/', '_')}"
    raise InputError(
        f"{message}; likely {likely}. Name the unit in the column (a suffix such as {suffix}, or a unit row; a "
        f"bare column {quantity} takes --units {quantity}=<unit>), or state --units "
        f"{quantity}={QUANTITIES[quantity][1]} to accept the values as they are",
        source=source,
        field=column,
    )


def _named_unit_error(source, quantity, unit, message, likely):
    """A column whose stated unit makes its values implausible: probably the values are in SI (or ``likely``)."""
    column = f"{quantity}_{unit.replace('/', '_')}"
    raise InputError(
        f"{message}; the column stated as {unit} ({column}, a unit row or --units) probably holds {likely}: "
        f"correct its unit",
        source=source,
        field=column,
    )


def check_plausibility_of(table: pd.DataFrame, source: str, stated=()) -> None:
    """Refuse SI columns whose values look like another unit (ms, mm, cm, kN, cm/s, mm/s, mA), naming the file,
    column and the likely unit. Quantities in ``stated`` (their unit was given explicitly) are not checked."""
    groups = [np.asarray(rows) for rows in table.groupby("test", sort=False).groups.values()]
    units = table.attrs.get("units", {})
    dt = float(np.median(np.concatenate([np.diff(table["t_s"].to_numpy()[r]) for r in groups])))
    if dt < MIN_SAMPLE_INTERVAL_S:  # whatever was stated: t_ms holding seconds
        _named_unit_error(
            source,
            "t",
            units.get("t", "s"),
            f"the median sampling interval is {dt:.4g} s in SI ({1 / dt:.4g} Hz), faster than any damper rig "
            f"(at most {1 / MIN_SAMPLE_INTERVAL_S:g} Hz)",
            "seconds" if units.get("t", "s") != "s" else "another unit",
        )
    half_min = max(0.5 * float(np.ptp(table["x_m"].to_numpy()[r])) for r in groups)
    if half_min < MIN_HALF_STROKE_M:  # x_mm holding metres
        _named_unit_error(
            source,
            "x",
            units.get("x", "m"),
            f"the largest half stroke is {half_min:.4g} m in SI, below any damper test ({MIN_HALF_STROKE_M:g} m)",
            "metres" if units.get("x", "m") != "m" else "another unit",
        )
    if "t" not in stated:
        dt = float(np.median(np.concatenate([np.diff(table["t_s"].to_numpy()[r]) for r in groups])))
        if dt > MAX_SAMPLE_INTERVAL_S:
            rate = 1.0 / dt
            _unit_error(
                source,
                "t_s",
                f"the median sampling interval is {dt:.4g} s ({rate:.3g} Hz), implausible "
                f"for a damper test (rigs sample at {1 / MAX_SAMPLE_INTERVAL_S:g} Hz or faster); in "
                f"milliseconds it would be {1e3 * rate:.4g} Hz",
                "ms (milliseconds)",
                "t",
            )
    x = table["x_m"].to_numpy()
    half = max(0.5 * float(np.ptp(x[r])) for r in groups)
    peak = float(np.max(np.abs(table["F_N"].to_numpy())))
    swapped_half = max(0.5 * float(np.ptp(table["F_N"].to_numpy()[r])) for r in groups)
    if (
        not {"x", "F"} & set(stated)
        and half > MAX_HALF_STROKE_M
        and peak < MIN_PEAK_FORCE_N
        and MIN_HALF_STROKE_M <= swapped_half <= MAX_HALF_STROKE_M
        and float(np.max(np.abs(x))) >= MIN_PEAK_FORCE_N
    ):  # no unit makes both plausible, but exchanging them does
        raise InputError(
            f"x_m and F_N look swapped: x_m reaches {half:.4g} m of half stroke (at most {MAX_HALF_STROKE_M:g}) and "
            f"F_N only {peak:.4g} N (at least {MIN_PEAK_FORCE_N:g}), while the other way round they are a "
            f"{swapped_half:.4g} m half stroke and {float(np.max(np.abs(x))):.4g} N; check the header's order",
            source=source,
            field="x_m",
        )
    if "x" not in stated and half > MAX_HALF_STROKE_M:
        likely = "mm (millimetres; or cm)" if half / 1e3 <= MAX_HALF_STROKE_M else "um (micrometres)"
        _unit_error(
            source,
            "x_m",
            f"the largest half stroke is {half:.4g} m, implausible for a damper (at most "
            f"{MAX_HALF_STROKE_M:g} m); read as millimetres it would be {half / 1e3:.4g} m",
            likely,
            "x",
        )
    if "F" not in stated and peak < MIN_PEAK_FORCE_N:
        _unit_error(
            source,
            "F_N",
            f"the largest force of all tests is {peak:.4g} N, implausible for an MR damper "
            f"(expected at least {MIN_PEAK_FORCE_N:g} N); read as kN it would be {1e3 * peak:.4g} N",
            "kN (kilonewtons)",
            "F",
        )
    if "xdot_m_s" in table.columns and "xdot" not in stated:
        ratios = []
        for r in groups:
            t, xr, vr = (table[c].to_numpy()[r] for c in ("t_s", "x_m", "xdot_m_s"))
            d = np.gradient(xr, t)
            keep = slice(len(r) // 10, None)
            ratios.append(np.sqrt(np.mean(vr[keep] ** 2)) / max(np.sqrt(np.mean(d[keep] ** 2)), 1e-300))
        ratio = float(np.median(ratios))
        if abs(ratio - 1) > VELOCITY_RATIO_TOLERANCE:
            factors = {1e2: "cm/s", 1e3: "mm/s"}
            guess = [u for f, u in factors.items() if abs(ratio / f - 1) < VELOCITY_RATIO_TOLERANCE]
            if guess:
                _unit_error(
                    source,
                    "xdot_m_s",
                    f"the velocity column is {ratio:.4g} times the derivative of x_m",
                    f"{guess[0]}",
                    "xdot",
                )
            raise InputError(
                f"the velocity column is {ratio:.4g} times the derivative of x_m (expected 1): are the "
                "two columns in consistent units and of the same signal? State --units xdot=<unit>, "
                "or drop the column (the velocity is estimated from x)",
                source=source,
                field="xdot_m_s",
            )
    if "I_A" in table.columns and "I" not in stated:
        peak_i = float(table["I_A"].max())
        if peak_i > MAX_CURRENT_A:
            _unit_error(
                source,
                "I_A",
                f"the largest coil current is {peak_i:.4g} A, implausible for an MR damper "
                f"coil (at most {MAX_CURRENT_A:g} A)",
                "mA (milliamperes)",
                "I",
            )


def velocity_from_displacement(t, x) -> np.ndarray:
    """Piston velocity [m/s] from sampled displacement: Savitzky–Golay derivative (cubic, 11-sample window).

    The smoothing window keeps measurement noise in x from being amplified as a plain difference would.
    """
    dt = np.diff(t)
    if np.ptp(dt) > 1e-6 * dt.mean():  # non-uniform sampling: the spline derivative instead
        from scipy.interpolate import make_smoothing_spline

        return make_smoothing_spline(t, x).derivative()(t)
    window = min(11, x.size - (1 - x.size % 2))
    return savgol_filter(x, window, polyorder=3, deriv=1, delta=float(dt.mean()))


def records_from_table(
    table: pd.DataFrame,
    driver=None,
    source: str = "test table",
    motion: str = "estimated",
    v_range=None,
    faults: bool = True,
) -> list[DamperRecord]:
    """Split a validated table into `DamperRecord` objects, converting currents to commands.

    Parameters
    ----------
    table : pandas.DataFrame
        A table that passed `validate_table`.
    driver : object, optional
        The current driver (``voltage(I_A)`` and ``current(V_V)``), used when the table gives ``I_A`` but not
        ``V_V``. Default: `mrdesign.damper.electrics.CurrentDriver` with its defaults.
    motion : str
        ``"estimated"`` (default): x and ẋ from the motion estimated from the measured x
        (`mrdesign.fit.motion.estimate_motion`); ``"as-recorded"``: x as recorded and ẋ from the table (or
        the Savitzky–Golay derivative of x).
    v_range : tuple of float, optional
        Command range (v_min, v_max) [V], default the driver's; a measured command that leaves it by switching
        transients or noise is clipped to it (with a note), one further out is an input error naming the file
        and column.
    faults : bool
        Look for sensor faults in x and F (`mrdesign.fit.faults`): the faulty samples are excluded from the
        fit and its error (a faulty x is interpolated over for the motion), with a note naming their time spans;
        a test with more than 20 % of its samples faulty is an input error.
    """
    if motion not in ("estimated", "as-recorded"):
        raise InputError(f"must be 'estimated' or 'as-recorded', got {motion!r}", field="motion")
    driver = driver or default_driver()
    if v_range is None:
        v_range = (driver.v_min, driver.v_max)
    records = []
    for name, rows in table.groupby("test", sort=False):
        t, clock_note = printed_clock(rows["t_s"].to_numpy(dtype=float))
        x_measured = rows["x_m"].to_numpy(dtype=float)
        force = rows["F_N"].to_numpy(dtype=float)
        notes, valid = ([f"test {name!r}: {clock_note}"] if clock_note else []), None
        if str(name) in table.attrs.get("dropouts", {}):
            notes.append(f"test {name!r}: {table.attrs['dropouts'][str(name)]} (read as missing samples)")
        if faults:
            x_measured, valid, fault_notes = _exclude_faults(t, x_measured, force, str(name), source)
            notes += fault_notes
        if "xdot_m_s" in rows.columns:
            xdot_measured = rows["xdot_m_s"].to_numpy(dtype=float)
        else:
            xdot_measured = velocity_from_displacement(t, x_measured)
        if motion == "estimated":
            est = estimate_motion(t, x_measured)
            x, xdot, how = est.x, est.xdot, est.method
        else:
            x, xdot = x_measured, xdot_measured
            how = "table" if "xdot_m_s" in rows.columns else "Savitzky-Golay derivative of x"
        currents = rows["I_A"].to_numpy(dtype=float) if "I_A" in rows.columns else None
        try:
            if "V_V" in rows.columns:
                column = "V_V"
                command = rows["V_V"].to_numpy(dtype=float)
                if v_range is not None:
                    lo, hi = v_range
                    command, note = clip_command(command, lo, hi, "V", f"test {name!r}: command", "--command-range")
                    notes += [note] if note else []
            else:
                column = "I_A"
                currents, note = clip_command(
                    currents, 0.0, driver.current_max_A, "A", f"test {name!r}: coil current", "--current-max"
                )
                notes += [note] if note else []
                command = np.asarray(driver.voltage(currents), dtype=float) * np.ones_like(t)
        except ValueError as exc:
            raise InputError(str(exc), source=source, field=column) from None
        spread = float(np.ptp(command))
        varying = spread > COMMAND_TOLERANCE * max(float(np.abs(command).max()), 1.0)
        mean = float(np.sum(0.5 * (command[1:] + command[:-1]) * np.diff(t)) / (t[-1] - t[0]))
        voltage = mean if varying else float(command[0])
        current = None if currents is None else (float(np.mean(currents)) if varying else float(currents[0]))
        records.append(
            DamperRecord(
                str(name),
                t,
                x,
                xdot,
                force,
                voltage,
                current,
                how,
                command if varying else None,
                x_measured,
                xdot_measured,
                tuple(notes),
                valid,
            )
        )
    return records


def _exclude_faults(t, x, force, name, source):
    """Sensor faults of one test and the piston against its end stop (`mrdesign.fit.faults`): x repaired over its
    faulty samples, the mask of the samples that count, notes."""
    found, bad, clock = find_faults(t, {"x_m": x, "F_N": force})
    notes = [f"test {name!r}: {clock}"] if clock else []
    if not found:
        return x, None, notes
    excluded = np.zeros(t.size, dtype=bool)
    for mask in bad.values():
        excluded |= mask
    share = float(np.mean(excluded))
    described = "; ".join(f.describe() for f in found)
    contact = {f.kind == "stroke-end contact" for f in found}  # the piston against a stop: the rig, not a sensor
    label = " and ".join(
        text for kind, text in ((False, "sensor faults"), (True, "stroke-end contacts")) if kind in contact
    )
    if share > MAX_AFFECTED:
        raise InputError(
            f"test {name!r}: {label} affect {100 * share:.3g} % of the samples (at most "
            f"{100 * MAX_AFFECTED:g} % can be left out): {described}",
            source=source,
            field=found[0].channel,
        )
    notes.append(
        f"test {name!r}: {label} found and excluded from the fit and its NRMSE ({100 * share:.3g} % of the "
        f"samples): {described}"
    )
    return repair(t, x, bad.get("x_m")), ~excluded, notes


def default_driver():
    """The project's current driver (command voltage ↔ coil current) with its default range."""
    from ..damper.electrics import CurrentDriver

    return CurrentDriver()
