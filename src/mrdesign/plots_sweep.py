"""Summary figures of a design sweep: each result against the first parameter, one line per value of the
second (the others fixed at each combination, drawn as separate lines)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .io import atomic_path  # noqa: E402

PANELS = (("force_on_N", "force at full current [N]"), ("force_off_N", "off-state force [N]"),
          ("dynamic_range", "dynamic range [-]"), ("time_constant_s", "coil L/R [ms]"))


def plot_sweep(table, parameters, out) -> list:
    """``sweep.png``: force on, force off, dynamic range and L/R against the first parameter."""
    x = parameters[0]
    groups = [c for c in parameters[1:] if table[c].nunique() > 1]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), constrained_layout=True)
    for ax, (column, label) in zip(axes.flat, PANELS):
        scale = 1e3 if column == "time_constant_s" else 1.0
        parts = table.groupby(groups) if groups else [((), table)]
        for key, rows in parts:
            rows = rows.sort_values(x)
            key = key if isinstance(key, tuple) else (key,)
            name = ", ".join(f"{g} = {v:g}" if isinstance(v, (int, float)) else f"{g} = {v}"
                             for g, v in zip(groups, key))
            ax.plot(rows[x], rows[column] * scale, "o-", ms=3, label=name or None)
        ax.set_xlabel(x)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if groups:
        axes.flat[0].legend(fontsize=7)
    path = out / "sweep.png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return [path]
