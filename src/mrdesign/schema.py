"""One validation layer for the TOML files a user gives: declarative field specifications, every problem of a
file collected and reported at once.

A loader describes each table as ``{key: Field}`` and calls `check_table`, which checks the types, the
ranges (with physical upper bounds, so a unit typo is caught), finiteness, unknown and missing keys, and adds
each problem to a `Problems` collector instead of stopping at the first. ``Problems.raise_if_any``
then raises one `InputError` that lists every problem, each naming the key, the value
found and what is allowed. The module is shared by all stages: it imports only `mrdesign.errors` (and
NumPy), so importing it costs nothing at start-up.

Examples
--------
>>> spec = {"mass": Number("kg", low=0, low_open=True, high=1e3)}
>>> problems = Problems("machine.toml")
>>> check_table({"mass": -1, "colour": "red"}, spec, problems, section="tub")
{}
>>> [field for field, _ in problems.items]
['tub.colour', 'tub.mass']
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Callable, Mapping

import numpy as np
from numpy.typing import NDArray

from .errors import InputError

REQUIRED = object()
"""Marker of a field without a default (a missing key is a problem)."""
OMIT = object()
"""Marker of an optional field left out of the result when missing (the consumer has its own default)."""


class Problems:
    """Collects the problems of one input file and raises them together.

    Parameters
    ----------
    source : str
        The file (or ``"command line"``) the values came from; every message names it.
    """

    def __init__(self, source: object):
        self.source = str(source) if source is not None else None
        self.items: list[tuple[str | None, str]] = []

    def add(self, field: str | None, message: str) -> None:
        """Record that ``field`` (``"section.key"``, ``"row 7"``, or None for the whole file) is wrong."""
        self.items.append((field, message))

    def extend(self, error: InputError) -> None:
        """Record the problems of an `InputError` raised by a lower-level check."""
        self.items.extend(error.problems)

    def read(self, read: Callable[[Any], Any], file: Any, field: str | None) -> Any:
        """``read(file)`` for a file this one names, or None with its error recorded under ``field`` (the message
        names the file read and its own field)."""
        try:
            return read(file)
        except InputError as exc:
            self.add(field, str(exc))
            return None

    def __bool__(self) -> bool:
        return bool(self.items)

    def raise_if_any(self) -> None:
        """Raise one `InputError` with every problem recorded (nothing when there is none)."""
        if not self.items:
            return
        if len(self.items) == 1:
            ((field, message),) = self.items
            raise InputError(message, source=self.source, field=field)
        lines = "\n".join("  " + ": ".join(str(p) for p in (self.source, f, m) if p) for f, m in self.items)
        error = InputError(f"{len(self.items)} problems:\n{lines}", source=self.source)
        error.field = self.items[0][0]  # the first problem's, for callers that look at one field
        error.problems = list(self.items)
        raise error


class Field(ABC):
    """Base of the field specifications; each has a ``default``, `REQUIRED` when the key must be given."""

    default = REQUIRED

    @abstractmethod
    def check(self, value: Any, name: str, problems: Problems) -> Any:
        """The checked value of key ``name``; a bad value adds its problem to ``problems`` (the result then unused)."""


_SHAPES = {
    "scalar": "a number",
    "vec3": "a list of 3 numbers",
    "points": "a list of [x, y, z] points",
    "list": "a non-empty list of numbers",
    "scalar-or-list": "a number or a list of numbers",
}


@dataclass(frozen=True)
class Number(Field):
    """A real number, or an array of them, in a range.

    Parameters
    ----------
    unit : str
        Unit for the messages (SI).
    low, high : float, optional
        Bounds; ``None`` for none. Every file number has an upper bound in practice: give a physical one.
    low_open, high_open : bool
        Whether the bound itself is excluded.
    integer : bool
        Whole numbers only (returned as int for a scalar).
    shape : str
        ``scalar``, ``vec3``, ``points`` (rows of 3), ``list`` (non-empty 1-D), ``scalar-or-list``.
    min_length, max_length : int
        Smallest and largest number of entries of a list.
    text : str, optional
        What is allowed, said as the users of this key know it (``"a length in [1e-05, 2] m"``), in place of
        the generated ``"a number in [low, high] unit"``; the checks are still the fields'.
    """

    unit: str = "-"
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    integer: bool = False
    shape: str = "scalar"
    min_length: int = 1
    max_length: int = 10000
    text: str | None = None
    default: object = REQUIRED

    def describe(self) -> str:
        """The allowed range as text, e.g. ``in (0, 1000] kg``."""
        unit = f" {self.unit}" if self.unit not in ("", "-") else ""
        low, high = (None if b is None else f"{int(b)}" if self.integer else f"{b:g}" for b in (self.low, self.high))
        if low is not None and high is not None:
            return f"in {'(' if self.low_open else '['}{low}, {high}{')' if self.high_open else ']'}{unit}"
        if low is not None:
            return f"{'>' if self.low_open else '>='} {low}{unit}"
        if high is not None:
            return f"{'<' if self.high_open else '<='} {high}{unit}"
        return f"finite{unit}"

    def check(self, value: Any, name: str, problems: Problems) -> Any:
        kind = (
            ("a whole number" if self.integer else _SHAPES[self.shape])
            if self.shape == "scalar"
            else _SHAPES[self.shape]
        )
        wanted = f"must be {self.text}" if self.text else f"must be {kind} {self.describe()}"
        scalar_only = self.shape == "scalar"
        if (
            isinstance(value, (bool, str, dict))
            or value is None
            or (isinstance(value, numbers.Real) and self.shape not in ("scalar", "scalar-or-list"))
            or (scalar_only and not isinstance(value, numbers.Real))
        ):
            problems.add(name, f"{wanted}, got {_show(value)}")
            return None
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError, OverflowError):
            problems.add(name, f"{wanted}, got {_show(value)}")
            return None
        if isinstance(value, (list, tuple)) and any(
            isinstance(v, (bool, str)) for v in np.array(value, dtype=object).flat
        ):
            problems.add(name, f"{wanted}, got {_show(value)}")
            return None
        ok = {
            "scalar": arr.ndim == 0,
            "vec3": arr.shape == (3,),
            "points": arr.ndim == 2 and arr.shape[1:] == (3,),
            "list": arr.ndim == 1,
            "scalar-or-list": arr.ndim <= 1,
        }[self.shape]
        if not ok or (arr.ndim > 0 and not max(self.min_length, 1) <= arr.shape[0] <= self.max_length):
            count = f"{self.min_length} to {self.max_length}" if self.min_length > 1 else f"at most {self.max_length}"
            more = (
                f" ({count} entries)"
                if arr.ndim > 0 and not self.text and not self.min_length <= arr.shape[0] <= self.max_length
                else ""
            )
            problems.add(name, f"{wanted}{more}, got {_show(value)}")
            return None
        if not np.all(np.isfinite(arr)):
            finite = f"must be {self.text}" if self.text else f"must be finite [{self.unit}] and {self.describe()}"
            problems.add(name, f"{finite}, got {_show(value)}")
            return None
        bad = np.zeros(arr.shape, dtype=bool)
        if self.low is not None:
            bad |= (arr <= self.low) if self.low_open else (arr < self.low)
        if self.high is not None:
            bad |= (arr >= self.high) if self.high_open else (arr > self.high)
        if self.integer:
            bad |= arr != np.round(arr)
        if np.any(bad):
            problems.add(name, f"{wanted}, got {_show(value)}")
            return None
        if arr.ndim == 0:
            return int(arr) if self.integer else float(arr)
        return arr


@dataclass(frozen=True)
class Choice(Field):
    """One of a fixed set of strings."""

    options: tuple[str, ...] = ()
    default: object = REQUIRED

    def check(self, value: Any, name: str, problems: Problems) -> Any:
        if not isinstance(value, str) or value not in self.options:
            problems.add(name, f"must be one of {', '.join(repr(o) for o in self.options)}, got {_show(value)}")
            return None
        return value


@dataclass(frozen=True)
class Text(Field):
    """A string (short, printable)."""

    max_length: int = 200
    default: object = REQUIRED

    def check(self, value: Any, name: str, problems: Problems) -> Any:
        if not isinstance(value, str) or not value.isprintable() or not 0 < len(value) <= self.max_length:
            problems.add(name, f"must be a printable text of 1 to {self.max_length} characters, got {_show(value)}")
            return None
        return value


@dataclass(frozen=True)
class Slug(Field):
    """A name safe to become a file or folder name: letters, digits, ``.``, ``_``, ``-``, not starting with a dot
    (so a name can never climb out of the folder it names a file in)."""

    max_length: int = 80
    default: object = REQUIRED

    def check(self, value: Any, name: str, problems: Problems) -> Any:
        if (
            not isinstance(value, str)
            or not 0 < len(value) <= self.max_length
            or value.startswith(".")
            or not all(c.isascii() and (c.isalnum() or c in "._-") for c in value)
        ):
            problems.add(
                name,
                f"must be a name of 1 to {self.max_length} letters, digits, '.', '_' or '-' (not "
                f"starting with '.'), got {_show(value)}",
            )
            return None
        return value


@dataclass(frozen=True)
class Flag(Field):
    """``true`` or ``false``."""

    default: object = REQUIRED

    def check(self, value: Any, name: str, problems: Problems) -> Any:
        if not isinstance(value, bool):
            problems.add(name, f"must be true or false, got {_show(value)}")
            return None
        return value


@dataclass(frozen=True)
class Custom(Field):
    """A value checked by a function ``check(value) -> cleaned`` that raises `InputError` (or
    ``ValueError``/``TypeError`` with a message saying what is allowed)."""

    function: Callable[[Any], Any] = None  # type: ignore[assignment]  # every Custom is given one
    default: object = REQUIRED

    def check(self, value: Any, name: str, problems: Problems) -> Any:
        try:
            return self.function(value)
        except InputError as exc:
            problems.add(name, exc.message)
        except (ValueError, TypeError) as exc:
            problems.add(name, f"{exc}, got {_show(value)}")
        return None


@dataclass(frozen=True)
class Table(Field):
    """A sub-table with its own specification."""

    fields: Mapping[str, Field] = field(default_factory=dict)
    default: object = REQUIRED

    def check(self, value: Any, name: str, problems: Problems) -> Any:
        return check_table(value, self.fields, problems, section=name)


@dataclass(frozen=True)
class AnyTable(Field):
    """A table whose keys the caller checks (or free-form, like ``[metadata]``)."""

    default: object = REQUIRED

    def check(self, value: Any, name: str, problems: Problems) -> Any:
        if not isinstance(value, dict):
            problems.add(name, f"must be a table [{name}], got {_show(value)}")
            return None
        return value


def check_table(
    table: object,
    spec: Mapping[str, Field],
    problems: Problems,
    section: str | None = None,
    allow_unknown: bool = False,
) -> dict[str, Any]:
    """Check the keys and values of one TOML table against ``spec`` (``{key: Field}``).

    Every problem (not a table, unknown key, missing key, wrong type, out of range, non-finite) goes to
    ``problems``; a key with a problem is left out of the result, a missing optional key takes its default.

    Parameters
    ----------
    table : object
        The parsed TOML table (anything: a non-table is itself a problem).
    spec : dict of str to Field
    problems : Problems
    section : str, optional
        The table's dotted name, for the messages (``None`` for the top level of a file).
    allow_unknown : bool
        Leave keys that are not in ``spec`` alone (the caller checks them).

    Returns
    -------
    dict
        The cleaned values by key.
    """
    where = f"[{section}]" if section else "the file"
    if not isinstance(table, dict):
        problems.add(section, f"must be a table (keys: {', '.join(spec)}), got {_show(table)}")
        return {}
    if not allow_unknown:
        for key in sorted(set(table) - set(spec)):
            problems.add(_join(section, key), f"unknown key; allowed in {where}: {', '.join(spec)}")
    out: dict[str, Any] = {}
    for key, fld in spec.items():
        name = _join(section, key)
        if key not in table:
            if fld.default is REQUIRED:
                unit = f" [{fld.unit}]" if isinstance(fld, Number) else ""
                problems.add(name, f"missing key{unit}")
            elif fld.default is not OMIT:
                out[key] = fld.default
            continue
        value = fld.check(table[key], name, problems)
        if value is not None:
            out[key] = value
    return out


def check_values(values: Mapping[str, Any], spec: Mapping[str, Field], source: str | None = None) -> dict[str, Any]:
    """Check keyword values of a library function against ``spec`` (``{name: Field}``); ``None`` means "not
    given" and is skipped. Raises one `InputError` naming every bad value by its parameter name, with no
    source (a call's arguments: the command line maps those names to its options)."""
    problems = Problems(source)
    out: dict[str, Any] = {}
    for key, value in values.items():
        if value is not None:
            out[key] = spec[key].check(value, key, problems)
    problems.raise_if_any()
    return out


MAX_GRID_POINTS = 10001
"""Most points of a grid given as ``START:STOP:STEP``, 10000 steps (a unit typo in STEP would otherwise mean
millions; a pipeline with that many points is accepted with its time estimate)."""


def grid_range(text: str) -> NDArray[np.float64]:
    """The grid ``START:STOP:STEP``: START, START + STEP, ... up to STOP (included when on the grid, within
    1e-9 of a step), at most `MAX_GRID_POINTS` points; one parser for files and command lines.

    Raises
    ------
    InputError
        STEP not > 0, STOP < START or too many points (the message says which; no source or field: the caller's).
    ValueError
        Not three numbers separated by ``:``.
    """
    start, stop, step = (float(x) for x in text.split(":"))
    if not (np.isfinite([start, stop, step]).all() and step > 0 and stop >= start):
        raise InputError("need STEP > 0 and STOP >= START")
    n = int(np.floor((stop - start) / step + 1e-9)) + 1
    if n > MAX_GRID_POINTS:
        raise InputError(f"{n} points: at most {MAX_GRID_POINTS} allowed")
    return start + step * np.arange(n, dtype=np.float64)


def _join(section: str | None, key: object) -> str:
    return f"{section}.{key}" if section else str(key)


def _show(value: object) -> str:
    """A value for a message, cut short (a file's value is the user's own; never a whole file)."""
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


__all__ = [
    "OMIT",
    "REQUIRED",
    "AnyTable",
    "Choice",
    "Custom",
    "Field",
    "Flag",
    "MAX_GRID_POINTS",
    "Number",
    "Problems",
    "Slug",
    "Table",
    "Text",
    "check_table",
    "check_values",
    "grid_range",
]
