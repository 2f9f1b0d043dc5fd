"""Figures of the damper stage: force–velocity maps and virtual-test loops (written atomically)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.axes import Axes

from ..plotting import P, save_figure as _save, subplots


def plot_force_velocity(table: pd.DataFrame, path: P, title: str = "") -> P:
    """The classic figure: steady force against velocity, one curve per coil current; written to ``path``."""
    fig, ax = subplots(figsize=(6.5, 4.5))
    draw_force_velocity(ax, table, title)
    return _save(fig, path)


def draw_force_velocity(ax: Axes, table: pd.DataFrame, title: str = "") -> Axes:
    """Draw a force–velocity map (`mrdesign.damper.maps.force_velocity_map`) on ``ax``; returns ``ax``.

    Velocity in [cm/s], force in [N], one curve per coil current; crosses mark a cavitating rebound chamber.
    """
    currents = np.sort(table["current_A"].unique())
    colours = colormaps["viridis"](np.linspace(0, 0.9, currents.size))
    for current, colour in zip(currents, colours):
        rows = table[table["current_A"] == current].sort_values("velocity_m_s")
        ax.plot(rows["velocity_m_s"] * 1e2, rows["force_N"], color=colour, label=f"{current:g} A")
        cav = rows[rows["cavitating"]]
        ax.plot(cav["velocity_m_s"] * 1e2, cav["force_N"], "x", color=colour, ms=4)
    ax.set(xlabel="velocity [cm/s]", ylabel="force [N]", title=title or "steady force–velocity map")
    ax.grid(alpha=0.3)
    ax.legend(ncols=2, fontsize=7, title="coil current", title_fontsize=7)
    if table["cavitating"].any():
        ax.text(0.01, 0.01, "x: rebound chamber cavitates", transform=ax.transAxes, fontsize=7)
    return ax


def plot_virtual_tests(table: pd.DataFrame, path: P, title: str = "") -> P:
    """Force–time, force–displacement and force–velocity loops of sinusoidal tests, one colour per current."""
    fig, axes = subplots(1, 3, figsize=(13, 4))
    currents = np.sort(table["I_A"].unique())
    colours = colormaps["viridis"](np.linspace(0, 0.9, currents.size))
    for current, colour in zip(currents, colours):
        for k, (_, rows) in enumerate(table[table["I_A"] == current].groupby("test", sort=False)):
            label = f"{current:g} A" if k == 0 else None
            axes[0].plot(rows["t_s"], rows["F_N"], color=colour, lw=1, label=label)
            axes[1].plot(rows["x_m"] * 1e3, rows["F_N"], color=colour, lw=1)
            axes[2].plot(rows["xdot_m_s"] * 1e2, rows["F_N"], color=colour, lw=1)
    for ax, xlabel in zip(axes, ("time [s]", "displacement [mm]", "velocity [cm/s]")):
        ax.set(xlabel=xlabel, ylabel="force [N]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title or "virtual sinusoidal tests")
    return _save(fig, path)
