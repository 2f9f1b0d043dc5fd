"""Summary figures of a design sweep: each result against the first parameter, one line per value of the
second (the others fixed at each combination, drawn as separate lines)."""

from __future__ import annotations

from ..io import atomic_path
from ..plotting import subplots

PANELS = (
    ("force_on_N", "force at full current [N]"),
    ("force_off_N", "off-state force [N]"),
    ("dynamic_range", "dynamic range [-]"),
    ("time_constant_s", "coil L/R [ms]"),
)
MACHINE_PANELS = (
    ("tub_rel_vertical_peak_mm", "peak tub vertical displacement [mm]"),
    ("tub_rel_lateral_peak_mm", "peak tub lateral displacement [mm]"),
    ("walking_final_mm", "walking at the end [mm]"),
    ("max_damper_force_N", "peak damper force [N]"),
)


def plot_sweep(table, parameters, out, kind="design") -> list:
    """``sweep.png``: force on, force off, dynamic range and L/R (design sweeps) or peak tub displacements,
    walking and damper force (machine sweeps) against the first numeric parameter."""
    numeric = [p for p in parameters if p != "controller"]
    x = numeric[0] if numeric else parameters[0]
    parameters = [x] + [p for p in parameters if p != x]
    groups = [c for c in parameters[1:] if table[c].nunique() > 1]
    fig, axes = subplots(2, 2, figsize=(10, 7))
    for ax, (column, label) in zip(axes.flat, MACHINE_PANELS if kind == "machine" else PANELS):
        scale = 1e3 if column == "time_constant_s" else 1.0
        parts = table.groupby(groups) if groups else [((), table)]
        for key, rows in parts:
            rows = rows.sort_values(x)
            key = key if isinstance(key, tuple) else (key,)
            name = ", ".join(
                f"{g} = {v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else f"{g} = {v}"
                for g, v in zip(groups, key)
            )
            ax.plot(rows[x], rows[column] * scale, "o-", ms=3, label=name or None)
        ax.set_xlabel(x)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if groups:
        axes.flat[0].legend(fontsize=7)
    path = out / "sweep.png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return [path]
