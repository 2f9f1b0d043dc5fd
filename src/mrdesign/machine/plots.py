"""The standard figures of a machine run (matplotlib, written atomically): displacements, case accelerations
along the dampers, damper behaviour, forces, energy balance and walking."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..plotting import save_figure, subplots
from .summary import DIRECTIONS


def _save(fig: Figure, path: Path) -> Path:
    return save_figure(fig, path, dpi=130)


def _speed_axis(ax: Axes, table: pd.DataFrame) -> Any:
    twin = ax.twinx()
    twin.plot(table["t_s"], table["drum_speed_rpm"], color="0.6", lw=0.8, ls="--")
    twin.set_ylabel("drum speed [rpm]", color="0.4")
    return twin


def plot_displacements(table: pd.DataFrame, path: Path, title: str = "") -> Path:
    """Tub and case displacement (lateral, vertical, horizontal) from static equilibrium vs time."""
    fig, axes = subplots(3, 2, figsize=(11, 7.5), sharex=True)
    for col, body in enumerate(("tub", "case")):
        for row, (name, _) in enumerate(DIRECTIONS):
            ax = axes[row, col]
            ax.plot(table["t_s"], 1e3 * table[f"{body}_{name}_m"], lw=0.5)
            ax.set_ylabel(f"{body} {name} [mm]")
            ax.grid(alpha=0.3)
            _speed_axis(ax, table)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or "Displacements from static equilibrium")
    return _save(fig, path)


def plot_case_acceleration(table: pd.DataFrame, path: Path, n_dampers: int) -> Path:
    """Case acceleration at each damper's cabinet node along the damper axis."""
    fig, axes = subplots(n_dampers, 1, figsize=(10, 2.6 * n_dampers), sharex=True, squeeze=False)
    for i in range(n_dampers):
        ax = axes[i, 0]
        ax.plot(table["t_s"], table[f"case_accel_damper{i + 1}_m_s2"], lw=0.5)
        ax.set_ylabel(f"damper {i + 1} axis [m/s²]")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle("Case acceleration along each damper")
    return _save(fig, path)


def plot_dampers(table: pd.DataFrame, path: Path, n_dampers: int) -> Path:
    """Damper force vs stroke velocity (the hysteresis loops) and force vs time."""
    fig, (a, b) = subplots(1, 2, figsize=(11, 4.2))
    for i in range(n_dampers):
        a.plot(table[f"damper{i + 1}_velocity_m_s"], table[f"damper{i + 1}_force_N"], lw=0.3, label=f"damper {i + 1}")
        b.plot(table["t_s"], table[f"damper{i + 1}_force_N"], lw=0.4, label=f"damper {i + 1}")
    a.set_xlabel("stroke velocity [m/s]")
    a.set_ylabel("force F [N] (> 0 resists extension)")
    b.set_xlabel("time [s]")
    b.set_ylabel("force F [N]")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend()
    return _save(fig, path)


def plot_forces(table: pd.DataFrame, path: Path) -> Path:
    """Spring, bearing, contact and foot normal forces vs time."""
    fig, axes = subplots(3, 1, figsize=(10, 7.5), sharex=True)
    for name in table.filter(regex=r"^spring\d+_force_N$").columns:
        axes[0].plot(table["t_s"], table[name], lw=0.5, label=name)
    axes[0].set_ylabel("spring tension [N]")
    axes[1].plot(table["t_s"], table["bearing_force_N"], lw=0.5, label="bearing")
    axes[1].plot(table["t_s"], table["tub_drum_contact_N"], lw=0.5, label="tub-drum contact")
    for name in table.filter(regex="^tub_cabinet_contact").columns:
        axes[1].plot(table["t_s"], table[name], lw=0.5, label=name)
    axes[1].set_ylabel("force [N]")
    for name in table.filter(regex=r"^foot\d+_normal_N$").columns:
        axes[2].plot(table["t_s"], table[name], lw=0.5, label=name)
    axes[2].set_ylabel("foot normal force [N]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=4)
    return _save(fig, path)


def plot_energy(table: pd.DataFrame, path: Path) -> Path:
    """Work of the drive against the change of mechanical energy plus the absorbed work."""
    fig, ax = subplots(figsize=(9, 4.5))
    t = table["t_s"]
    absorbed = table["work_dampers_J"] + table["work_friction_J"] + table["work_other_J"]
    ax.plot(t, table["work_drive_J"], label="work of the drive")
    ax.plot(t, table["energy_J"] + absorbed, ls="--", label="ΔE + absorbed work")
    ax.plot(t, table["energy_J"], lw=0.8, label="ΔE (mechanical)")
    ax.plot(t, table["work_dampers_J"], lw=0.8, label="dampers")
    ax.plot(t, table["work_friction_J"] + table["work_other_J"], lw=0.8, label="friction, contact, bearing")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("energy [J]")
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, path)


def plot_walking(table: pd.DataFrame, path: Path) -> Path:
    """The case's floor-plane track (feet centroid) and heading."""
    fig, (a, b) = subplots(1, 2, figsize=(10, 4.2))
    a.plot(1e3 * table["case_walk_x_m"], 1e3 * table["case_walk_z_m"], lw=0.6)
    a.set_xlabel("lateral x [mm]")
    a.set_ylabel("horizontal z [mm]")
    a.set_aspect("equal", adjustable="datalim")
    b.plot(table["t_s"], np.degrees(table["case_heading_rad"]), lw=0.6)
    b.set_xlabel("time [s]")
    b.set_ylabel("case heading [deg]")
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.suptitle("Walking of the case on the floor")
    return _save(fig, path)


def plot_all(table: pd.DataFrame, out: Path, n_dampers: int, title: str = "") -> list[Path]:
    """Write every standard figure into the folder ``out``; return the paths."""
    return [
        plot_displacements(table, out / "displacements.png", title),
        plot_case_acceleration(table, out / "case_acceleration.png", n_dampers),
        plot_dampers(table, out / "dampers.png", n_dampers),
        plot_forces(table, out / "forces.png"),
        plot_energy(table, out / "energy.png"),
        plot_walking(table, out / "walking.png"),
    ]
