"""What the pipeline's input files share: the fields of pipeline, sweep and study files that name other files or
give grids, and the reading of the files they name.

A pipeline file (`mrdesign.pipeline.run`), a sweep file (`mrdesign.pipeline.sweep`), a study and a chain study
(`mrdesign.pipeline.optimize`, `mrdesign.pipeline.chain`) all name a design by file or shipped name, name other
files relative to their own folder, give grids as numbers, lists or ``"START:STOP:STEP"`` and default their run name
to their stem; each of those is checked here, once, with the message naming the file and the field.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..schema import MAX_GRID_POINTS, OMIT, Custom, Number, Problems, grid_range


def safe_stem(path: Path) -> str:
    """A file's stem as a safe default run name (what `mrdesign.schema.Slug` allows)."""
    slug = "".join(c if c.isascii() and (c.isalnum() or c in "._-") else "-" for c in Path(path).stem).strip("-.")
    return slug[:80] or "run"


def resolve_design_file(spec, input_path: Path) -> Path:
    """The design file that ``design.geometry = spec`` of the input file ``input_path`` names: a file relative to
    that file's folder, else a shipped design's name (`mrdesign.magnetics.geometry.design_path`).

    Raises
    ------
    InputError
        Neither a file there nor a shipped design (``field="design.geometry"``).
    """
    from ..magnetics.geometry import design_path

    if not isinstance(spec, str):
        raise InputError(
            f"must be a file name or a shipped design name, got {spec!r}",
            source=str(input_path),
            field="design.geometry",
        )
    local = Path(input_path).parent / spec
    if local.is_file():
        return local.resolve()
    try:
        return design_path(spec).resolve()
    except InputError as exc:
        raise InputError(exc.message, source=str(input_path), field="design.geometry") from None


def named_file(read, file, field: str, problems: Problems):
    """``read(file)``, or None with its error recorded under ``field`` of the file that names it (the message names
    the file read), so that every problem of an input file and of the files it names is reported at once."""
    return problems.read(read, file, field)


def file_field(input_path: Path, default=OMIT) -> Custom:
    """A schema field for a file named relative to ``input_path``'s folder, resolved (a string) and checked to
    exist."""

    def check(value):
        if not isinstance(value, str):
            raise InputError(f"must be a file name (relative to this file), got {value!r}")
        file = (Path(input_path).parent / value).resolve()
        if not file.is_file():
            raise InputError(f"file not found: {file}")
        return str(file)

    return Custom(function=check, default=default)


def grid(value, source: str, name: str) -> list:
    """A grid from a number, a list of numbers or ``"START:STOP:STEP"`` (STOP included when on the grid), as a
    list of floats rounded to 12 digits.

    Raises
    ------
    InputError
        Not such a value, empty, or not finite (``field=name`` of ``source``).
    """
    try:
        if isinstance(value, str):
            values = grid_range(value)
        else:
            values = np.atleast_1d(np.asarray(value, dtype=float))
    except (ValueError, TypeError):
        raise InputError(
            f"must be a number, a list of numbers or 'START:STOP:STEP' (STEP > 0, at most {MAX_GRID_POINTS} points), "
            f"got {value!r}",
            source=source,
            field=name,
        ) from None
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise InputError(f"must be finite numbers, got {value!r}", source=source, field=name)
    return [float(v) for v in np.round(values, 12)]


def grid_field(source: str, name: str, default=OMIT) -> Custom:
    """A schema field holding a grid (`grid`)."""
    return Custom(function=lambda value: grid(value, source, name), default=default)


def evaluate_fields(source: str) -> dict:
    """The ``[evaluate]`` table of a sweep or study file: FEM currents [A], the reference velocity [m/s] of the
    steady forces and the velocities [m/s] of an optional force–velocity map at every point."""
    return {
        "currents_A": grid_field(source, "evaluate.currents_A", default=None),
        "reference_velocity_m_s": Number("m/s", low=0, high=10, low_open=True, default=0.1),
        "map_velocities_m_s": grid_field(source, "evaluate.map_velocities_m_s", default=None),
    }
