"""Overlay figures of an identification: measured tests against the fitted model, one figure per command level."""

from __future__ import annotations

import numpy as np

from ..damper.boucwen import simulate
from ..io import atomic_path
from ..plotting import subplots
from .identify import group_by_command, settled


MAX_POINTS = 1200  # per test and panel


def plot_level(records, parameters, path, settle_fraction, title, curves=None):
    """Force–time, force–displacement and force–velocity of a level's tests: measured (dots) vs fit (line).

    ``curves`` maps a test name to the fit's model force (t [s], F [N]) (from the fast simulator, interpolated to
    the samples); without it each test is simulated with LSODA.
    """
    fig, axes = subplots(1, 3, figsize=(13, 4))
    for i, r in enumerate(records):
        colour = f"C{i % 10}"
        keep = settled(r, settle_fraction)
        if curves and r.name in curves:
            model = np.interp(r.t, *curves[r.name])
        else:
            model = simulate(parameters, r.t, r.x, r.command_samples(), xdot=r.xdot).F_N.to_numpy()
        keep = np.flatnonzero(keep)
        keep = keep[:: max(1, keep.size // MAX_POINTS)]  # the figure needs no more points than it has pixels
        for ax, (a, b) in zip(axes, ((r.t, r.force), (1e3 * r.x, r.force), (r.xdot, r.force))):
            ax.plot(a[keep], b[keep], ".", ms=2, color=colour, alpha=0.35)
        axes[0].plot(r.t[keep], model[keep], "-", color=colour, lw=1.2, label=r.name)
        axes[1].plot(1e3 * r.x[keep], model[keep], "-", color=colour, lw=1.2)
        axes[2].plot(r.xdot[keep], model[keep], "-", color=colour, lw=1.2)
    for ax, label in zip(axes, ("time [s]", "displacement [mm]", "velocity [m/s]")):
        ax.set_xlabel(label)
        ax.set_ylabel("force [N]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{title}: test (dots) vs fitted Bouc-Wen model (lines)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=130)
    return path


def plot_all_levels(records, parameters, folder, settle_fraction, stem="fit", curves=None):
    """One overlay figure per command level (and per varying-command test); return the paths."""
    paths = []
    for group in group_by_command(records):
        v = group[0].voltage
        current = group[0].current
        if group[0].varying:
            title = f"{group[0].name}: varying command {group[0].command.min():.4g}..{group[0].command.max():.4g} V"
            name = f"{stem}_{''.join(c if c.isalnum() or c in '-_.' else '_' for c in group[0].name)}.png"
        else:
            title = f"v = {v:.4g} V" + (f", I = {current:.4g} A" if current is not None else "")
            name = f"{stem}_{v:.3f}V.png"
        paths.append(plot_level(group, parameters, folder / name, settle_fraction, title, curves))
    return paths
