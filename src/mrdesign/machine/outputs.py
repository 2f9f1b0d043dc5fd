"""Writing a machine run or a modal analysis to a folder (atomic writes: CSV tables, JSON summary, figures)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pandas as pd

from ..integrity import StrPath
from ..io import atomic_path, write_csv, write_json
from .plots import plot_all


def write_run(
    table: pd.DataFrame,
    summary: dict[str, Any],
    out: StrPath,
    n_dampers: int,
    compress: bool = False,
    figures: bool = True,
) -> list[Path]:
    """Write ``time_history.csv`` (or ``.csv.gz``), ``summary.json`` and the standard figures into ``out``."""
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    if compress:
        path = folder / "time_history.csv.gz"
        with atomic_path(path) as tmp:
            table.to_csv(tmp, index=False, float_format="%.7g", compression="gzip")
    else:
        path = write_csv(folder / "time_history.csv", table)
    files = [path, write_json(folder / "summary.json", summary)]
    if figures:
        title = f"{summary['bearing']} bearing, {summary['damper']}, {summary['voltage_V']} V"
        files += plot_all(table, folder, n_dampers, title=title)
    return files


def write_modes(rows: list[dict[str, Any]], out: StrPath, damped: Iterable[dict[str, Any]] = ()) -> list[Path]:
    """Write the mode table as ``modes.csv`` and, with the damped eigenvalues, ``modes.json`` into ``out``."""
    folder = Path(out)
    table = pd.DataFrame(
        [{k: (";".join(f"{x:.3f}" for x in v) if isinstance(v, list) else v) for k, v in r.items()} for r in rows]
    )
    return [
        write_csv(folder / "modes.csv", table),
        write_json(folder / "modes.json", {"undamped": rows, "damped_small_amplitude": list(damped)}),
    ]
