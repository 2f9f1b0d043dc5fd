"""Damper test tables: reading, validation and the per-test records the identification works on.

A test table has one row per sample and the columns

- ``test``      test id (any text or number); the samples of one test are contiguous in time,
- ``t_s``       time [s], strictly increasing within a test,
- ``x_m``       piston displacement [m],
- ``F_N``       measured damper force [N],
- ``V_V`` or ``I_A``  the command voltage [V] or the coil current [A], constant within a test,
- ``xdot_m_s``  (optional) piston velocity [m/s]; without it the velocity is the Savitzky–Golay derivative of x.

Other columns are ignored. The identification needs a constant command per test: the command filter of the
model (η) is not identifiable from such tests and is kept from the prior parameter set.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import savgol_filter

from ..errors import InputError

REQUIRED = ("test", "t_s", "x_m", "F_N")
COMMANDS = ("V_V", "I_A")
MIN_SAMPLES = 20
COMMAND_TOLERANCE = 1e-6  # relative spread of the command allowed within one test


@dataclass(frozen=True, eq=False)
class DamperRecord:
    """One constant-command test.

    Parameters
    ----------
    name : str
        Test id.
    t, x, xdot, force : ndarray
        Time [s], displacement [m], velocity [m/s] and measured force [N] per sample.
    voltage : float
        Command voltage [V].
    current : float or None
        Coil current [A] if the table gives it.
    velocity_source : str
        ``"table"`` or ``"Savitzky-Golay derivative of x"``.
    """

    name: str
    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    force: np.ndarray
    voltage: float
    current: float | None
    velocity_source: str

    @property
    def duration(self) -> float:
        """Length of the record [s]."""
        return float(self.t[-1] - self.t[0])


def read_test_table(path) -> pd.DataFrame:
    """Read a test table from CSV (``#`` starts a comment line) and validate it; see :func:`validate_table`."""
    path = Path(path)
    try:
        table = pd.read_csv(path, comment="#")
    except FileNotFoundError:
        raise InputError("file not found", source=str(path)) from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(f"not a readable CSV table ({exc})", source=str(path)) from None
    validate_table(table, source=str(path))
    return table


def file_hash(path) -> str:
    """SHA-256 of a file's bytes (hex), recorded in the fitted parameter file."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def table_hash(table: pd.DataFrame) -> str:
    """SHA-256 of a table's CSV text, for tables that were never a file (virtual tests)."""
    return hashlib.sha256(table.to_csv(index=False).encode()).hexdigest()


def validate_table(table: pd.DataFrame, source: str = "test table") -> None:
    """Check columns, numbers and time order; raise :class:`InputError` naming the column and data row.

    Data rows are numbered from 1 (the first row after the header).
    """
    table.columns = [str(c).strip() for c in table.columns]
    missing = [c for c in REQUIRED if c not in table.columns]
    if missing:
        raise InputError(f"missing column(s) {', '.join(missing)}; a test table needs test, t_s, x_m, F_N and "
                         "V_V or I_A (optional xdot_m_s)", source=source, field=missing[0])
    if not any(c in table.columns for c in COMMANDS):
        raise InputError("missing the command column: give V_V (command voltage) or I_A (coil current)",
                         source=source, field="V_V")
    if len(table) == 0:
        raise InputError("the table has no data rows", source=source)
    numeric = [c for c in ("t_s", "x_m", "F_N", "xdot_m_s") + COMMANDS if c in table.columns]
    for column in numeric:
        values = pd.to_numeric(table[column], errors="coerce")
        bad = ~np.isfinite(values.to_numpy(dtype=float))
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise InputError(f"not a finite number in data row {row + 1}: {table[column].iloc[row]!r}",
                             source=source, field=column)
        table[column] = values.astype(float)
    if table["test"].isna().any():
        row = int(np.flatnonzero(table["test"].isna().to_numpy())[0])
        raise InputError(f"empty test id in data row {row + 1}", source=source, field="test")
    table["test"] = table["test"].astype(str)
    ids = table["test"].to_numpy()
    starts = np.r_[True, ids[1:] != ids[:-1]]
    if len(set(ids[starts])) != int(starts.sum()):
        name = pd.Series(ids[starts]).loc[lambda s: s.duplicated()].iloc[0]
        raise InputError(f"the rows of test {name!r} are not contiguous", source=source, field="test")
    for name, rows in table.groupby("test", sort=False).groups.items():
        rows = np.asarray(rows)
        if rows.size < MIN_SAMPLES:
            raise InputError(f"test {name!r} has {rows.size} samples, at least {MIN_SAMPLES} are needed",
                             source=source, field="test")
        dt = np.diff(table["t_s"].to_numpy()[rows])
        if np.any(dt <= 0):
            row = int(rows[np.flatnonzero(dt <= 0)[0] + 1])
            raise InputError(f"time must increase strictly within test {name!r}; it does not at data row "
                             f"{row + 1}", source=source, field="t_s")
        for column in COMMANDS:
            if column in table.columns:
                values = table[column].to_numpy()[rows]
                spread = values.max() - values.min()
                if spread > COMMAND_TOLERANCE * max(abs(values).max(), 1.0):
                    raise InputError(f"must be constant within test {name!r} (it varies by {spread:.3g}); the "
                                     "identification uses constant-command tests", source=source, field=column)
                if values.min() < 0:
                    raise InputError(f"must be >= 0 in test {name!r}, got {values.min()!r}", source=source,
                                     field=column)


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


def records_from_table(table: pd.DataFrame, driver=None, source: str = "test table") -> list[DamperRecord]:
    """Split a validated table into :class:`DamperRecord` objects, converting currents to commands.

    Parameters
    ----------
    table : pandas.DataFrame
        A table that passed :func:`validate_table`.
    driver : object, optional
        The current driver (``voltage(I_A)`` and ``current(V_V)``), used when the table gives ``I_A`` but not
        ``V_V``. Default: :class:`mrdesign.damper.electrics.CurrentDriver` with its defaults.
    """
    if "V_V" not in table.columns and driver is None:
        driver = default_driver()
    records = []
    for name, rows in table.groupby("test", sort=False):
        t = rows["t_s"].to_numpy(dtype=float)
        x = rows["x_m"].to_numpy(dtype=float)
        if "xdot_m_s" in rows.columns:
            xdot, how = rows["xdot_m_s"].to_numpy(dtype=float), "table"
        else:
            xdot, how = velocity_from_displacement(t, x), "Savitzky-Golay derivative of x"
        current = float(rows["I_A"].iloc[0]) if "I_A" in rows.columns else None
        if "V_V" in rows.columns:
            voltage = float(rows["V_V"].iloc[0])
        else:
            try:
                voltage = float(driver.voltage(current))
            except InputError as exc:
                raise InputError(f"test {name!r}: {exc.message}", source=source, field="I_A") from None
        records.append(DamperRecord(str(name), t, x, xdot, rows["F_N"].to_numpy(dtype=float), voltage, current, how))
    return records


def default_driver():
    """The project's current driver (command voltage ↔ coil current) with its default range."""
    from ..damper.electrics import CurrentDriver

    return CurrentDriver()
