"""Overlay figures of an identification: measured tests against the fitted model, one figure per command level;
a broadband record gets its own figure (a zoomed window with the command, the residual against time and its
spectrum, force–velocity coloured by the command)."""

from __future__ import annotations

import numpy as np
from scipy.signal import welch

from ..io import atomic_path
from ..plotting import subplots
from .identify import group_by_command, scored_force, settled


MAX_POINTS = 1200  # per test and panel
ZOOM_S = 0.5  # the window of a broadband record shown sample by sample
SCATTER_POINTS = 6000


def plot_level(records, parameters, path, settle_fraction, title, curves=None):
    """Force–time, force–displacement and force–velocity of a level's tests: measured (light dots, one colour per
    test) against the fit (a dark line over each), displacement in [mm] and velocity in [mm/s].

    ``curves`` maps a test name to the fit's model force (t [s], F [N]) at its samples, the model the fit scored
    (`mrdesign.fit.identify.scored_force`: the recorded motion, the command as fitted, the test's own force
    constant); without it each test is simulated the same way with the file's preload.
    """
    fig, axes = subplots(1, 3, figsize=(13, 4.4))
    for i, r in enumerate(records):
        colour = f"C{i % 10}"
        keep = settled(r, settle_fraction)
        model = _model_force(r, parameters, curves)
        keep = np.flatnonzero(keep)
        keep = keep[:: max(1, keep.size // MAX_POINTS)]  # the figure needs no more points than it has pixels
        xs = (r.t, 1e3 * r.x, 1e3 * r.xdot)
        for ax, a in zip(axes, xs):
            # measured under the model: big pale dots the line can be seen through
            ax.plot(a[keep], r.force[keep], "o", ms=3.5, mew=0, color=colour, alpha=0.3, zorder=1)
            ax.plot(a[keep], model[keep], "-", color="0.1", lw=0.9, zorder=2)
        axes[0].plot([], [], "o", ms=5, mew=0, color=colour, alpha=0.6, label=f"{r.name} (measured)")
    axes[0].plot([], [], "-", color="0.1", lw=1.2, label="fitted model")
    for ax, label in zip(axes, ("time [s]", "displacement [mm]", "velocity [mm/s]")):
        ax.set_xlabel(label)
        ax.set_ylabel("force [N]")
        ax.grid(alpha=0.3)
    fig.legend(fontsize=8, loc="outside lower center", ncols=len(records) + 1, frameon=False)
    fig.suptitle(f"{title}: tests (coloured dots) and the fitted Bouc-Wen model (dark lines)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=130)
    return path


def _model_force(record, parameters, curves):
    if curves and record.name in curves:
        return np.interp(record.t, *curves[record.name])
    return scored_force(parameters, parameters.k1, -parameters.k1 * parameters.x0, record)


def plot_broadband(record, parameters, path, settle_fraction, curves=None):
    """One broadband record: measured vs model with the command over a ``ZOOM_S`` window, the residual against
    time, the spectra of the measured force and of the residual, and force–velocity coloured by the command."""
    model = _model_force(record, parameters, curves)
    keep = settled(record, settle_fraction)
    if record.valid is not None:
        keep &= record.valid
    t, force, command = record.t, record.force, record.command_samples()
    residual = np.where(keep, force - model, np.nan)
    fig, axes = subplots(2, 2, figsize=(13, 8))
    ax = axes[0, 0]
    start = t[np.flatnonzero(keep)[0]] if keep.any() else t[0]
    window = (t >= start) & (t <= start + ZOOM_S)
    ax.plot(t[window], force[window], ".", ms=2, color="C0", alpha=0.5, label="measured")
    ax.plot(t[window], model[window], "-", lw=1.0, color="C1", label="model")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("force [N]")
    ax.legend(fontsize=7, loc="upper left")
    twin = ax.twinx()
    twin.plot(t[window], command[window], "-", lw=0.8, color="0.5")
    twin.set_ylabel("command [V]", color="0.4")
    ax.set_title(f"{ZOOM_S:g} s of the record")
    ax = axes[0, 1]
    ax.plot(t, residual, "-", lw=0.3, color="C3", rasterized=True)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("measured - model [N]")
    ax.set_title("residual (faults and the settling part left out)")
    ax = axes[1, 0]
    fs = 1.0 / float(np.median(np.diff(t)))
    for signal, label, colour in ((force[keep], "measured force", "C0"), (residual[keep], "residual", "C3")):
        freq, psd = welch(signal - np.mean(signal), fs=fs, nperseg=min(signal.size, 4096))
        ax.semilogy(freq, psd, lw=1.0, color=colour, label=label)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("power spectral density [N²/Hz]")
    ax.legend(fontsize=7)
    ax = axes[1, 1]
    pick = np.flatnonzero(keep)
    pick = pick[:: max(1, pick.size // SCATTER_POINTS)]
    dots = ax.scatter(record.xdot[pick], force[pick], c=command[pick], s=2, cmap="viridis", rasterized=True)
    fig.colorbar(dots, ax=ax, label="command [V]")
    ax.set_xlabel("velocity [m/s]")
    ax.set_ylabel("measured force [N]")
    for a in axes.flat:
        a.grid(alpha=0.3)
    fig.suptitle(f"{record.name}: broadband record vs fitted Bouc-Wen model")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=130)
    return path


def plot_all_levels(records, parameters, folder, settle_fraction, stem="fit", curves=None):
    """One overlay figure per command level (and per varying-command test); return the paths."""
    paths = []
    for group in group_by_command(records):
        v = group[0].voltage
        current = group[0].current
        if group[0].varying and group[0].velocity_source.startswith("broadband"):
            name = f"{stem}_{''.join(c if c.isalnum() or c in '-_.' else '_' for c in group[0].name)}.png"
            paths.append(plot_broadband(group[0], parameters, folder / name, settle_fraction, curves))
            continue
        if group[0].varying:
            title = f"{group[0].name}: varying command {group[0].command.min():.4g}..{group[0].command.max():.4g} V"
            name = f"{stem}_{''.join(c if c.isalnum() or c in '-_.' else '_' for c in group[0].name)}.png"
        else:
            title = f"v = {v:.4g} V" + (f", I = {current:.4g} A" if current is not None else "")
            name = f"{stem}_{v:.3f}V.png"
        paths.append(plot_level(group, parameters, folder / name, settle_fraction, title, curves))
    return paths
