"""Summary figures of a design sweep: each result against the first parameter, one line per value of the
second (the others fixed at each combination, drawn as separate lines); and the axis labels in engineering units
(mm, ms, kPa) that the sweep and optimisation figures share."""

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

# SI unit -> (shown unit, factor from SI)
_DISPLAY = {"m": ("mm", 1e3), "s": ("ms", 1e3), "Pa": ("kPa", 1e-3), "m^3": ("cm³", 1e6), "H": ("mH", 1e3)}
# result-name suffix -> SI unit
_SUFFIX = {"_m": "m", "_s": "s", "_Pa": "Pa", "_m3": "m^3", "_H": "H", "_N": "N", "_W": "W", "_T": "T", "_A": "A"}
_RESULT_NAMES = {
    "force_on_N": "force at full current",
    "force_off_N": "off-state force",
    "force_on_compression_N": "force at full current, compression",
    "gas_force_N": "gas force",
    "dynamic_range": "dynamic range",
    "time_constant_s": "coil L/R",
    "coil_power_on_W": "coil power at full current",
    "coil_resistance_ohm": "coil resistance",
    "inductance_on_H": "coil inductance at full current",
    "outer_radius_m": "outer radius",
    "piston_length_m": "piston length",
    "mean_B_on_T": "gap |B| at full current",
    "steel_B_max_T": "steel peak |B|",
}


def axis(name: str) -> tuple[str, float]:
    """Axis label and factor from SI of a design-file key or a result, in engineering units.

    ``"gap.height"`` → ``("gap.height [mm]", 1e3)`` (the unit from the design-file reference),
    ``"time_constant_s"`` → ``("coil L/R [ms]", 1e3)``; a name of unknown unit is returned as it is, factor 1.
    """
    if "." in name:
        from ..damper.reference import design_file_keys

        units = {k.name: k.unit for k in design_file_keys()}
        unit = units.get(name, "")
        shown, factor = _DISPLAY.get(unit, (unit, 1.0))
        return (f"{name} [{shown}]" if shown else name), factor
    unit = next((u for suffix, u in _SUFFIX.items() if name.endswith(suffix)), "")
    unit = "Ω" if name.endswith("_ohm") else unit
    shown, factor = _DISPLAY.get(unit, (unit, 1.0))
    title = _RESULT_NAMES.get(name, name)
    return (f"{title} [{shown}]" if shown else f"{title} [-]" if name == "dynamic_range" else title), factor


def plot_sweep(table, parameters, out, kind="design") -> list:
    """``sweep.png``: force on, force off, dynamic range and L/R (design sweeps) or peak tub displacements,
    walking and damper force (machine sweeps) against the first numeric parameter, in engineering units.

    The off-state force is drawn with and without the accumulator's gas force (which pushes the rod out and so
    makes the off-state force in extension negative), and the point of largest dynamic range is starred.
    """
    numeric = [p for p in parameters if p != "controller"]
    x = numeric[0] if numeric else parameters[0]
    parameters = [x] + [p for p in parameters if p != x]
    groups = [c for c in parameters[1:] if table[c].nunique() > 1]
    xlabel, xscale = axis(x) if x != "controller" else (x, 1.0)
    fig, axes = subplots(2, 2, figsize=(10, 7))
    for ax, (column, label) in zip(axes.flat, MACHINE_PANELS if kind == "machine" else PANELS):
        scale = 1e3 if column == "time_constant_s" else 1.0
        parts = table.groupby(groups) if groups else [((), table)]
        for i, (key, rows) in enumerate(parts):
            rows = rows.sort_values(x)
            key = key if isinstance(key, tuple) else (key,)
            name = ", ".join(
                f"{g} = {v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else f"{g} = {v}"
                for g, v in zip(groups, key)
            )
            xs = rows[x] * xscale if x != "controller" else rows[x]
            ax.plot(xs, rows[column] * scale, "o-", ms=3, color=f"C{i % 10}", label=name or None)
            if column == "force_off_N" and "gas_force_N" in rows:
                ax.plot(xs, rows[column] - rows["gas_force_N"], "o--", ms=2, color=f"C{i % 10}", alpha=0.7)
        if column == "force_off_N" and "gas_force_N" in table:
            ax.plot([], [], "k-", label="with the gas force")
            ax.plot([], [], "k--", label="without it (gap and friction)")
            ax.axhline(0, color="0.5", lw=0.6)
            ax.legend(fontsize=7)
        if column == "dynamic_range" and kind == "design" and len(table):
            best = table.loc[table["dynamic_range"].idxmax()]
            bx = best[x] * xscale if x != "controller" else best[x]
            ax.plot([bx], [best["dynamic_range"]], "r*", ms=13, label="largest", zorder=5)
            ax.legend(fontsize=7)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if groups:
        axes.flat[0].legend(fontsize=7)
    path = out / "sweep.png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return [path]


def plot_convergence(points, cost: str, label: str, baseline=None, variables=None, log=(), optimum=None):
    """The convergence of a search: the cost of every scored point per generation and the best so far (left);
    where the optimum's variables lie in their ranges, 0 the lower and 1 the upper bound, log-searched ones in
    log coordinates (right). Returns the figure (the caller saves it).

    Parameters
    ----------
    points : DataFrame
        Every evaluated point, with ``generation`` and the ``cost`` column (NaN for a point not scored).
    cost, label : str
        The cost column and its axis label.
    baseline : float, optional
        The baseline's cost, drawn dashed.
    variables : dict, optional
        {name: (low, high)} of the search.
    log : sequence of str
        Variables searched in log coordinates.
    optimum : dict, optional
        {name: value} of the optimum.
    """
    import math

    import numpy as np

    variables, optimum = variables or {}, optimum or {}
    fig, axes = subplots(1, 2, figsize=(11, 3.6), width_ratios=[1.4, 1])
    ax = axes[0]
    scored = points[np.isfinite(points[cost].astype(float))]
    ax.plot(scored["generation"] + 1, scored[cost], "o", ms=4, color="C0", alpha=0.6, label="a scored point")
    best = scored.groupby("generation")[cost].min().cummin()
    ax.plot(best.index + 1, best.values, "-", color="C3", lw=2, label="best so far")
    if baseline is not None and math.isfinite(baseline):
        ax.axhline(baseline, color="0.4", ls="--", lw=1, label=f"baseline ({baseline:.3g})")
    ax.set(xlabel="generation (1: the start)", ylabel=label, title="convergence")
    ax.set_xticks(sorted(points["generation"].unique() + 1))
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    ax = axes[1]
    names = [n for n in variables if n in optimum]
    where = []
    for n in names:
        low, high = variables[n]
        if n in log:
            low, high, x = math.log(low), math.log(high), math.log(optimum[n])
        else:
            x = optimum[n]
        where.append((x - low) / (high - low) if high > low else 0.5)
    y = np.arange(len(names))
    ax.barh(y, where, color=["C3" if w < 0.05 or w > 0.95 else "C0" for w in where], height=0.5)
    for yi, n in zip(y, names):
        shown, scale = axis(n) if not n.startswith("gains.") else (n, 1.0)
        ax.text(1.02, yi, f"{optimum[n] * scale:.3g}", va="center", fontsize=8)
    ax.set_yticks(y, [axis(n)[0] if not n.startswith("gains.") else n + (" (log)" if n in log else "") for n in names])
    ax.set_xlim(0, 1.15)
    ax.axvline(0, color="k", lw=0.8)
    ax.axvline(1, color="k", lw=0.8)
    ax.set(xlabel="position in the range [-] (red: within 5 % of a bound)", title="the optimum in its ranges")
    ax.invert_yaxis()
    ax.grid(alpha=0.3, axis="x")
    return fig
