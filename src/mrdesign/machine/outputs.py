"""Writing a machine run or a modal analysis to a folder (atomic writes: CSV tables, JSON summary, figures)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..io import atomic_path, write_csv, write_json
from .plots import plot_all


def write_run(table: pd.DataFrame, summary: dict, out, n_dampers: int, compress=False, figures=True) -> list:
    """Write ``time_history.csv`` (or ``.csv.gz``), ``summary.json`` and the standard figures into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if compress:
        path = out / "time_history.csv.gz"
        with atomic_path(path) as tmp:
            table.to_csv(tmp, index=False, float_format="%.7g", compression="gzip")
    else:
        path = write_csv(out / "time_history.csv", table)
    files = [path, write_json(out / "summary.json", summary)]
    if figures:
        title = f"{summary['bearing']} bearing, {summary['damper']}, {summary['voltage_V']} V"
        files += plot_all(table, out, n_dampers, title=title)
    return files


def write_modes(rows: list, out, damped=()) -> list:
    """Write the mode table as ``modes.csv`` and, with the damped eigenvalues, ``modes.json`` into ``out``."""
    out = Path(out)
    table = pd.DataFrame(
        [{k: (";".join(f"{x:.3f}" for x in v) if isinstance(v, list) else v) for k, v in r.items()} for r in rows]
    )
    return [
        write_csv(out / "modes.csv", table),
        write_json(out / "modes.json", {"undamped": rows, "damped_small_amplitude": list(damped)}),
    ]
