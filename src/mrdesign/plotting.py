"""Figure plumbing shared by every stage's plots.

Figures are built on :class:`matplotlib.figure.Figure` directly, not through pyplot: no backend is chosen
or forced (a notebook keeps its own), nothing global is kept open, and figures can be drawn from worker
threads or processes.
"""

from __future__ import annotations

from matplotlib.figure import Figure

from .io import atomic_path


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, **kwargs):
    """A new constrained-layout figure and its axes, as :func:`matplotlib.pyplot.subplots` returns them."""
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(nrows, ncols, **kwargs)


def save_figure(fig: Figure, path, dpi: int = 150):
    """Write ``fig`` to ``path`` atomically (a failed write leaves no half file); returns ``path``."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi)
    return path
