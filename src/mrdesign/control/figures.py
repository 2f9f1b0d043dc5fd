"""Figures of a controller comparison: each quantity with every case on shared axes, and as panels."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from ..integrity import StrPath
from ..plotting import P, save_figure as _save, subplots
from ..parallel import can_fork, map_in_processes, shared
from .compare import QUANTITIES, Run


def comparison_quantities(table: pd.DataFrame) -> dict[str, str]:
    """{column: label} of the compared quantities present in a time history."""
    accel = {
        c: f"case acceleration along damper {c[len('case_accel_damper') : -len('_m_s2')]} [m/s²]"
        for c in table.columns
        if c.startswith("case_accel_damper")
    }
    return {**QUANTITIES, **accel}


def _values(table: pd.DataFrame, column: str) -> tuple[np.ndarray, np.ndarray]:
    scale = 1e3 if column.endswith("_m") else 1.0
    return table["t_s"].to_numpy(), scale * table[column].to_numpy()


COLOURS = ("C0", "C1", "C2", "C3", "C4", "C5", "C6", "C8", "C9")  # tab10 without its grey (C7), which the speed uses
ENVELOPE_S = 1.0
"""Window of the running peak that the overlay plots [s]: a whole period down to 1 Hz (60 rpm)."""


def plot_overlay(runs: Mapping[str, Run], column: str, label: str, path: P) -> P:
    """One quantity against time, all cases on one axis: the running peak of |x| over 1 s, since the
    oscillations themselves (up to 17 Hz) would paint the cases over one another; drum speed on a second axis."""
    fig, ax = subplots(figsize=(9, 4))
    for k, (name, (table, _)) in enumerate(runs.items()):
        t, y = _values(table, column)
        window = max(1, int(round(ENVELOPE_S / np.median(np.diff(t)))))
        envelope = pd.Series(np.abs(y)).rolling(window, center=True, min_periods=1).max().to_numpy()
        ax.plot(t, envelope, lw=1.0, color=COLOURS[k % len(COLOURS)], label=name)
    first = next(iter(runs.values()))[0]
    speed = ax.twinx()
    speed.plot(first["t_s"], first["drum_speed_rpm"], color="k", lw=0.8, ls=":")
    speed.set_ylabel("drum speed [rpm] (dotted)")
    ax.set(xlabel="time [s]", ylabel=f"{label}\nrunning peak of |x| over {ENVELOPE_S:g} s")
    ax.grid(alpha=0.3)
    fig.legend(loc="outside upper center", fontsize=8, ncols=min(len(runs), 7), frameon=False)
    return _save(fig, path)


def plot_panels(runs: Mapping[str, Run], column: str, label: str, path: P) -> P:
    """One quantity against time, one panel per case, shared axes."""
    n = len(runs)
    fig, axes = subplots(n, 1, figsize=(9, 1.8 * n + 0.6), sharex=True, sharey=True)
    for k, (ax, (name, (table, _))) in enumerate(zip(np.atleast_1d(axes), runs.items())):
        t, y = _values(table, column)
        ax.plot(t, y, lw=0.5, color=COLOURS[k % len(COLOURS)])
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.suptitle(label)
    return _save(fig, path)


def write_comparison_figures(runs: Mapping[str, Run], out: StrPath, jobs: int = 2) -> list[Path]:
    """Both figures for every compared quantity; returns the files written.

    The figures are drawn ``jobs`` at a time in forked processes where the platform forks (Linux), which share the
    runs without copying them; elsewhere, or with ``jobs=1``, one after the other. Drawing, not the data, is what a
    figure costs here (about 0.2 s per set of axes), so the work splits evenly.
    """
    folder = Path(out)
    tasks: list[tuple[str, str, str, Path]] = []
    for column, label in comparison_quantities(next(iter(runs.values()))[0]).items():
        stem = column[:-2] if column.endswith("_m") else column[:-5]
        tasks += [
            ("overlay", column, label, folder / f"{stem}.png"),
            ("panels", column, label, folder / f"{stem}_panels.png"),
        ]
    if not can_fork():  # a spawned worker would get a copy of every run
        jobs = 1
    files: list[Path] = map_in_processes(_draw, tasks, jobs, share=runs, start_method="fork" if jobs > 1 else None)
    return files


def _draw(task: tuple[str, str, str, Path]) -> Path:
    kind, column, label, path = task
    runs: Mapping[str, Run] = shared()
    return (plot_overlay if kind == "overlay" else plot_panels)(runs, column, label, path)
