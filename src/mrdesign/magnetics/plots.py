"""The figures of the magnetostatic stage. Each function draws one figure and writes it atomically."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import matplotlib.tri as mtri
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib import patheffects
from matplotlib.collections import LineCollection
from scipy.spatial import cKDTree

from ..plotting import P, save_figure as _save, subplots
from .fields import element_fields, element_mean, region_boundaries, vertex_potential
from .geometry import Piston

if TYPE_CHECKING:
    from .piston import PistonFieldResult, PistonModel
    from .transient import StepResponse

_View = tuple[tuple[float, float], tuple[float, float]]
"""((r_min, r_max), (z_min, z_max)) of a figure's view [mm]."""


def plot_field(result: PistonFieldResult, geometry: Piston, path: P, n_lines: int = 18) -> P:
    """Flux lines (contours of the flux function r·A_φ) over |B| per element, near the piston, regions named.

    The classic "flux lines" and "nodal solution" figures in one: lines of constant r·A are flux lines
    of an axisymmetric field; the colour is the element-mean |B| [T]; thin grey lines are the region
    boundaries. With no current (a field-free solution) only the regions are drawn. The figure takes the
    shape of the view, so a narrow piston is not drawn in a wide empty frame.
    """
    solution = result.solution
    mesh = solution.basis.mesh
    r, z = mesh.p[:, : int(mesh.t.max()) + 1]  # the vertices (a curved mesh also has mid-edge nodes)
    psi = r * vertex_potential(solution)
    b = element_fields(solution)["B_abs_T"]
    tri = mtri.Triangulation(r * 1e3, z * 1e3, mesh.t.T)
    (r0, r1), (z0, z1) = _view(mesh, geometry)
    height = 6.5  # [in]; the axes keep the view's aspect, plus room for the colour bar and the labels
    width = min(11.0, max(4.0, (height - 0.9) * (r1 - r0) / (z1 - z0) + 1.9))
    fig, ax = subplots(figsize=(width, height))
    shade = ax.tripcolor(tri, facecolors=b, cmap="viridis", shading="flat", rasterized=True)
    fig.colorbar(shade, ax=ax, label="|B| [T]")
    if np.ptp(psi) > 0:
        levels = np.linspace(psi.min(), psi.max(), n_lines + 2)[1:-1]
        ax.tricontour(tri, psi, levels=levels, colors="black", linewidths=0.5)
    _piston_frame(ax, mesh, geometry, result.region_names, color="0.85")
    _label_regions(ax, mesh, geometry)
    ax.set_ylabel("z [mm]")
    poles = ", ".join(f"{p.mean_B_T:.3f}" for p in result.poles)
    ax.set_title(f"{geometry.name}: I = {result.current_A:g} A, gap mean |B| = {poles} T", fontsize=9)
    return _save(fig, path)


def _view(mesh: Any, geometry: Piston) -> _View:
    """The view of the piston [mm]: axially the gap's length and 60 % of it beyond each end, radially 1.25
    times the outermost solid (non-air) part within that span."""
    z0, z1 = geometry.gap_extent()
    margin = 0.6 * (z1 - z0)
    z_of = mesh.p[1, mesh.t]
    window = (z_of.min(axis=0) < z1 + margin) & (z_of.max(axis=0) > z0 - margin)
    window[mesh.subdomains.get("air", [])] = False
    r_max = float(1.25 * mesh.p[0, mesh.t[:, window]].max() * 1e3)
    return (0.0, r_max), ((z0 - margin) * 1e3, (z1 + margin) * 1e3)


def _piston_frame(ax: Axes, mesh: Any, geometry: Piston, region_names: list[str], color: str) -> None:
    """Region boundaries, and the view of the piston (`_view`)."""
    segments = list(region_boundaries(mesh, region_names) * 1e3)  # (2, 2) arrays of ((r, z), (r, z)) [mm]
    ax.add_collection(LineCollection(segments, colors=color, linewidths=0.5))
    xlim, ylim = _view(mesh, geometry)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    ax.set_xlabel("r [mm]")


_LABELS = {"fluid_gap": "gap", "fluid_chamber": "fluid", "fluid_pocket": None, "air": None}


def _label_regions(ax: Axes, mesh: Any, geometry: Piston) -> None:
    """The name of each region in view, on its most interior element (along a tall narrow region); the thin gap is named at the figure's right edge, with an arrow to its uppermost pole."""
    (r0, r1), (z0, z1) = _view(mesh, geometry)
    centres = mesh.p[:, mesh.t].mean(axis=1) * 1e3  # element centroids [mm], shape (2, n)
    inside = (centres[0] > r0) & (centres[0] < r1) & (centres[1] > z0) & (centres[1] < z1)
    outline = [patheffects.withStroke(linewidth=2, foreground="black")]
    style: dict[str, Any] = {"fontsize": 8, "color": "white", "path_effects": outline}
    coils = [n for n in mesh.subdomains if n.startswith("coil")]
    for name, elements in mesh.subdomains.items():
        label = "coil" if coils == [name] else _LABELS.get(name, name.replace("_", " "))
        if label is None or name.startswith("pole_gap"):
            continue
        elements = np.asarray(elements)[inside[np.asarray(elements)]]
        if elements.size == 0:
            continue
        c = centres[:, elements]
        if name == "fluid_gap":
            za, zb = geometry.pole_spans()[-1]
            ax.annotate(
                label,
                xy=(float(np.median(c[0])), 0.5e3 * (za + zb)),
                xytext=(0.98 * r1, 0.5e3 * (za + zb)),
                ha="right",
                va="center",
                arrowprops={"arrowstyle": "->", "color": "white", "lw": 0.8},
                **style,
            )
            continue
        # the most interior element: farthest from every other region and the frame
        others = np.setdiff1d(np.flatnonzero(inside), elements)
        depth = cKDTree(centres[:, others].T).query(c.T)[0] if others.size else np.full(elements.size, np.inf)
        depth = np.minimum(depth, np.min([c[0] - r0, r1 - c[0], c[1] - z0, z1 - c[1]], axis=0))  # and the frame
        pick = elements[np.argmax(depth)]
        tall = np.ptp(c[1]) > 2.5 * np.ptp(c[0])
        ax.text(
            centres[0, pick], centres[1, pick], label, ha="center", va="center", rotation=90 if tall else 0, **style
        )


def plot_b_vs_current(table: pd.DataFrame, path: P, fluid_name: str = "MR fluid") -> P:
    """Mean radial gap flux density of each pole and the yield stress versus coil current ("B vs I")."""
    fig, ax = subplots(figsize=(6, 4))
    draw_b_vs_current(ax, table, fluid_name)
    return _save(fig, path)


def draw_b_vs_current(ax: Axes, table: pd.DataFrame, fluid_name: str = "MR fluid") -> Axes:
    """Draw "B vs I" of a sweep table (`mrdesign.magnetics.tables.sweep_table`) on ``ax``: mean |B| per
    pole [T] and the fluid's yield stress at pole 1 [kPa] (right axis) against coil current [A]; returns ``ax``."""
    poles = sorted(int(c[4:-9]) for c in table.columns if c.startswith("pole") and c.endswith("_mean_B_T"))
    for k in poles:
        ax.plot(table["current_A"], table[f"pole{k}_mean_B_T"], "o-", label=f"pole {k}: mean |B|")
    ax.set_xlabel("coil current I [A]")
    ax.set_ylabel("mean flux density in the pole gap [T]")
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(
        table["current_A"],
        table["pole1_tau_y_Pa"] / 1e3,
        "s--",
        color="0.4",
        ms=3,
        label=f"{fluid_name} \u03c4y (pole 1)",
    )
    ax2.set_ylabel("yield stress \u03c4y [kPa]")
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], loc="lower right", fontsize=8)
    return ax


def plot_gap_profile(profile: pd.DataFrame, geometry: Piston, path: P, current_A: float) -> P:
    """|B|, B_r and B_z along the middle of the gap versus z, and the fluid's yield stress τy there (right axis,
    [kPa]), with the pole faces shaded ("B along the gap")."""
    fig, ax = subplots(figsize=(7.5, 4.2))
    for k, (za, zb) in enumerate(geometry.pole_spans(), start=1):
        ax.axvspan(za * 1e3, zb * 1e3, color="0.9", zorder=0, label="pole faces" if k == 1 else None)
    z = profile["z_m"] * 1e3
    ax.plot(z, profile["B_abs_T"], color="C0", label="|B|")
    ax.plot(z, profile["B_r_T"], "--", color="C1", label="B_r (radial)")
    if "B_z_T" in profile:
        ax.plot(z, profile["B_z_T"], ":", color="C2", label="B_z (axial)")
    ax.axhline(0, color="0.5", linewidth=0.5)
    ax.set_xlabel("z [mm]")
    ax.set_ylabel("flux density at mid-gap radius [T]")
    ax.set_title(f"{geometry.name}: I = {current_A:g} A, r = {geometry.mid_gap_radius * 1e3:.2f} mm", fontsize=9)
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    if "tau_y_Pa" in profile:
        twin = ax.twinx()
        twin.plot(z, profile["tau_y_Pa"] / 1e3, "-", color="0.3", lw=0.9, label="yield stress τy")
        twin.set_ylabel("yield stress τy [kPa]")
        low, high = ax.get_ylim()  # the two zeros on one line
        top = 1.05 * max(float(profile["tau_y_Pa"].max()) / 1e3, 1e-9)
        twin.set_ylim(top * low / high if high > 0 else 0.0, top)
        twin.set_yticks([t for t in twin.get_yticks() if 0 <= t <= top])  # a yield stress is never negative
        twin.set_ylim(top * low / high if high > 0 else 0.0, top)
        more = twin.get_legend_handles_labels()
        handles, labels = handles + more[0], labels + more[1]
    fig.legend(handles, labels, fontsize=8, loc="outside lower center", ncols=len(labels), frameon=False)
    return _save(fig, path)


def plot_step_response(response: StepResponse, path: P, title: str = "step response") -> P:
    """Coil current and voltage, gap |B| and τy per pole against time after a command step, with the
    first-order lag of time constant L/R for comparison."""
    h = response.history
    t = h.t_s * 1e3
    fig, axes = subplots(3, 1, figsize=(6.5, 7.5), sharex=True)
    axes[0].plot(t, h.current_A, label="coil current")
    if response.time_constant_L_over_R_s:
        lag = h.current_A[-1] * -np.expm1(-h.t_s / response.time_constant_L_over_R_s)
        axes[0].plot(t, lag, ":", color="0.4", label="L/R lag to the same current")
    axes[0].set_ylabel("current [A]")
    twin = axes[0].twinx()
    twin.plot(t, h.voltage_V, color="0.6", linewidth=0.8)
    twin.set_ylabel("coil voltage [V]", color="0.5")
    for k in range(response.pole_mean_B_T.shape[1]):
        axes[1].plot(t, response.pole_mean_B_T[:, k], label=f"pole {k + 1}")
        axes[2].plot(t, response.pole_tau_y_Pa[:, k] / 1e3, label=f"pole {k + 1}")
    axes[1].set_ylabel("gap mean |B| [T]")
    axes[2].set_ylabel("yield stress τy [kPa]")
    axes[2].set_xlabel("time [ms]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    axes[0].set_title(title, fontsize=9)
    return _save(fig, path)


def plot_eddy_currents(
    response: StepResponse,
    model: PistonModel,
    geometry: Piston,
    path: P,
    fractions: tuple[float, ...] = (0.02, 0.1, 0.4),
) -> P:
    """The eddy-current density |σ ∂A/∂t| in the conductors (element means) at a few instants."""
    from .transient import element_conductivity

    h = response.history
    basis = model.solver.basis
    mesh = basis.mesh
    sigma = element_conductivity(model)
    tri = mtri.Triangulation(mesh.p[0] * 1e3, mesh.p[1] * 1e3, mesh.t.T)
    fig, axes = subplots(1, len(fractions), figsize=(3.2 * len(fractions), 5.5))
    for ax, fraction in zip(np.atleast_1d(axes), fractions):
        k = max(1, int(np.searchsorted(h.t_s, fraction * h.t_s[-1])))
        a_dot = basis.interpolate((h.potentials[k] - h.potentials[k - 1]) / (h.t_s[k] - h.t_s[k - 1]))
        density = sigma * np.abs(element_mean(basis, a_dot))
        shade = ax.tripcolor(tri, facecolors=density / 1e6, cmap="magma", shading="flat", rasterized=True)
        _piston_frame(ax, mesh, geometry, model.region_names, color="0.6")
        ax.set_title(f"t = {1e3 * h.t_s[k]:.2f} ms", fontsize=9)
        fig.colorbar(shade, ax=ax, label="eddy current density [A/mm²]", shrink=0.8)
    np.atleast_1d(axes)[0].set_ylabel("z [mm]")
    return _save(fig, path)
