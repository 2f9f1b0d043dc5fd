"""Figure plumbing shared by every stage's plots.

Figures are built on `matplotlib.figure.Figure` directly, not through pyplot: no backend is chosen
or forced (a notebook keeps its own), nothing global is kept open, and figures can be drawn from worker
threads or processes.
"""

from __future__ import annotations

import io
from typing import Any, TypeVar

from matplotlib.figure import Figure
from PIL import Image

from .integrity import StrPath
from .io import atomic_path

P = TypeVar("P", bound=StrPath)
"""A path type, kept: `save_figure` returns the path it was given."""


def subplots(
    nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float] | None = None, **kwargs: Any
) -> tuple[Figure, Any]:
    """A new constrained-layout figure and its axes, as `matplotlib.pyplot.subplots` returns them."""
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(nrows, ncols, **kwargs)


def save_figure(fig: Figure, path: P, dpi: int = 150) -> P:
    """Write ``fig`` to ``path`` atomically (a failed write leaves no half file); returns ``path``.

    A PNG is written with a palette of 256 colours: line plots and field maps stay legible and the file is about a
    third of the full-colour one, which keeps committed results light."""
    with atomic_path(path) as tmp:
        if str(path).lower().endswith(".png"):
            buffer = io.BytesIO()
            fig.savefig(buffer, format="png", dpi=dpi)
            buffer.seek(0)
            with Image.open(buffer) as image:
                image.convert("RGB").quantize(256).save(tmp, format="PNG", optimize=True)
        else:
            fig.savefig(tmp, dpi=dpi)
    return path
