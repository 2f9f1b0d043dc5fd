"""A dimensioned section drawing of a parametric piston in its cylinder, from its `PistonGeometry`.

The axis runs left to right; the section is drawn on both sides of it (the r–z half plane and its mirror), as a
workshop drawing shows a turned part. Radial sizes are given as diameters (Ø) and every length in mm. Only
geometry is read: nothing is meshed or solved. A CAD piston has no parameters to dimension; its regions are
shown by the FEM figures instead (`can_draw`).
"""

from __future__ import annotations

from typing import Literal

from matplotlib.axes import Axes

from ..plotting import P, save_figure, subplots
from .geometry import PistonGeometry

# Fill colour of each kind of region (steel grey, copper, fluid amber, stainless light grey).
_COLOURS = {
    "core": "#8d99a6",
    "bridge": "#8d99a6",
    "rod": "#6f7b87",
    "housing": "#aab4be",
    "flange": "#d5d9de",
    "fluid_gap": "#f2c14e",
    "fluid_pocket": "#f2c14e",
    "fluid_chamber": "#fbe7b0",
}
_COIL = "#c8783c"

_Side = Literal["center", "left", "right"]


def can_draw(piston: object) -> bool:
    """Whether `draw_piston` can dimension ``piston`` (a parametric piston, not a CAD model)."""
    return isinstance(piston, PistonGeometry)


def diameters_mm(geometry: PistonGeometry) -> dict[str, float]:
    """The diameters the drawing dimensions [mm]: housing (outer), bore, poles, core neck and rod (if any)."""
    g = geometry
    found = {
        "housing": 2e3 * g.housing_outer_radius,
        "bore": 2e3 * g.housing_inner_radius,
        "poles": 2e3 * g.radius,
        "core": 2e3 * g.core_radius,
    }
    if g.rod_sides != "none" and g.rod_radius > 0:
        found["rod"] = 2e3 * g.rod_radius
    return found


def draw_piston(geometry: PistonGeometry, path: P, title: str | None = None) -> P:
    """Draw the dimensioned section of a parametric piston and write it as PNG atomically.

    Parameters
    ----------
    geometry : PistonGeometry
        The piston and its cylinder [m].
    path : path
        PNG file to write.
    title : str, optional
        Figure title (default: the design's name).

    Returns
    -------
    path
        The file written.
    """
    g = geometry
    mm = 1e3
    z_bot, z_top = g.gap_extent()
    r_in, r_out = g.housing_inner_radius, g.housing_outer_radius
    # show the piston and a little of the cylinder beyond it: enough to see the rod and the chambers
    beyond = min(g.housing_extension, 0.35 * (z_top - z_bot) + 0.004)
    z_lo, z_hi = z_bot - beyond, z_top + beyond
    width, height = (z_hi - z_lo) * mm + 4, 3.7 * r_out * mm + 2
    aspect = height / width
    fig, ax = subplots(figsize=(min(6.4, 5.0 / aspect), min(5.0, max(2.5, 6.4 * aspect))))
    for name, polys in g.polygons().items():
        if name.startswith("pole_gap"):
            continue  # post-processing copies of the fluid gap
        colour = _COIL if name.startswith("coil") else _COLOURS.get(name, "#dddddd")
        for poly in polys:
            zs = [min(max(z, z_lo), z_hi) * mm for _, z in poly]
            for sign in (1, -1):
                rs = [sign * r * mm for r, _ in poly]
                ax.fill(
                    zs, rs, facecolor=colour, edgecolor="0.25", linewidth=0.5, hatch="xx" if colour == _COIL else None
                )
    ax.axhline(0, color="0.3", lw=0.6, ls=(0, (12, 3, 2, 3)))  # centre line
    ax.set_aspect("equal")
    top = r_out * mm
    ax.set_xlim(z_lo * mm - 2, z_hi * mm + 2)
    ax.set_ylim(-top * 1.75 - 1, top * 1.95 + 1)
    ax.axis("off")

    # axial dimensions above the part: each section, then the piston length on top
    sections = g.sections()
    row1, row2 = top * 1.22 + 0.5, top * 1.62 + 0.8
    for kind, k, z0, z1 in sections:
        label = {"pole": f"pole {k + 1}", "coil": f"coil {k + 1}" if g.n_coils > 1 else "coil", "flange": ""}[kind]
        side: _Side = "center" if kind != "flange" else ("right" if k == 0 else "left")
        _dimension(ax, z0 * mm, z1 * mm, row1, f"{(z1 - z0) * mm:.3g}", label, side)
    _dimension(ax, z_bot * mm, z_top * mm, row2, f"{(z_top - z_bot) * mm:.3g}", "piston length")
    for z in (z_bot, z_top):
        ax.plot([z * mm, z * mm], [r_in * mm, row2], color="0.5", lw=0.4)
    for _, _, z0, z1 in sections:
        for z in (z0, z1):
            ax.plot([z * mm, z * mm], [g.radius * mm, row1], color="0.65", lw=0.3)

    # diameters: housing and bore left of the piston, poles and core on the piston, the rod right of it
    d = diameters_mm(g)
    z_pole = next(0.5 * (z0 + z1) for kind, _, z0, z1 in sections if kind == "pole")
    coil_z = next((0.5 * (z0 + z1) for kind, _, z0, z1 in sections if kind == "coil"), 0.0)
    where = {
        "housing": z_bot - 0.7 * beyond,
        "bore": z_bot - 0.3 * beyond,
        "poles": z_pole,
        "core": coil_z,
        "rod": z_top + 0.5 * beyond,
    }
    for name, value in d.items():
        _diameter(ax, where[name] * mm, value / 2, f"Ø{value:.3g} {name}")
    # the gap is too thin to dimension at this scale: a leader to it, below the part
    z_gap = 0.5 * (sections[-1][2] + sections[-1][3]) if sections[-1][0] == "flange" else z_top - 0.001
    ax.annotate(
        f"gap {g.gap * mm:.3g} mm",
        (z_gap * mm, -(g.radius + g.gap / 2) * mm),
        (z_top * mm + 0.35 * beyond * mm, -top * 1.35),
        fontsize=7.5,
        ha="left",
        arrowprops=dict(arrowstyle="-", lw=0.5, color="0.2"),
    )

    turns = ", ".join(str(n) for n in g.coil_turns)
    notes = [
        f"{g.n_coils} coil{'s' if g.n_coils > 1 else ''} of {turns} turns, wire Ø{g.wire_diameter * mm:.3g} mm, "
        f"{g.coil_resistance:.3g} Ω, fill {100 * g.fill_factor:.0f} %",
        f"rod: {g.rod_sides}"
        + (f", bridge {g.bridge_thickness * mm:.3g} mm" if g.bridge_thickness > 0 else "")
        + (f", chamfer {g.chamfer * mm:.3g} mm" if g.chamfer > 0 else ""),
    ]
    ax.text(z_lo * mm - 1, -top * 1.75, "\n".join(notes), fontsize=7.5, va="bottom", ha="left", color="0.15")
    ax.set_title(title or f"{g.name}: section through the axis, dimensions in mm", fontsize=9)
    return save_figure(fig, path)


def _dimension(ax: Axes, x0: float, x1: float, y: float, text: str, label: str = "", side: _Side = "center") -> None:
    """A horizontal dimension line from ``x0`` to ``x1`` at height ``y`` with its value (and a label below);
    ``side`` puts the value outside a short dimension (``left`` of ``x0`` or ``right`` of ``x1``... as aligned)."""
    ax.annotate("", (x0, y), (x1, y), arrowprops=dict(arrowstyle="<->", lw=0.6, shrinkA=0, shrinkB=0))
    x = {"center": 0.5 * (x0 + x1), "right": x1, "left": x0}[side]
    ax.text(x, y, text, ha=side, va="bottom", fontsize=7.5)
    if label:
        ax.text(0.5 * (x0 + x1), y, label, ha="center", va="top", fontsize=6.5, color="0.35")


def _diameter(ax: Axes, x: float, radius: float, text: str) -> None:
    """A vertical diameter dimension through the axis at ``x``, its text across the lower half."""
    ax.annotate("", (x, -radius), (x, radius), arrowprops=dict(arrowstyle="<->", lw=0.6, shrinkA=0, shrinkB=0))
    ax.text(
        x,
        -0.5 * radius,
        text,
        ha="center",
        va="center",
        fontsize=7.5,
        rotation=90,
        bbox=dict(fc="white", ec="none", pad=0.6),
    )
