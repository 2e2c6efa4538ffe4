"""The figures' one style and one way out: a Figure on the Agg canvas (no display, no global
pyplot state), the grid every axis shares, and a PNG written through `atomic_path` (a failed
write leaves no half file and never touches the file already there)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from ._io import atomic_path

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["GRID_LINEWIDTH", "add_grid", "new_figure", "save_png"]

GRID_LINEWIDTH = 0.3
"""The grid lines' width (pt) of every figure."""


def new_figure(
    width_in: float,
    height_in: float,
    *,
    dpi: float,
    layout: Literal["constrained"] | None = "constrained",
) -> Figure:
    """A Figure of `width_in` × `height_in` inches drawn by Agg (matplotlib imported here, so
    that the modules that plot import quickly)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width_in, height_in), dpi=dpi, layout=layout)
    FigureCanvasAgg(figure)
    return figure


def add_grid(ax: Any, **options: Any) -> None:
    """The shared grid on `ax` (`options` as `Axes.grid`'s, e.g. ``axis="y"``)."""
    ax.grid(True, linewidth=GRID_LINEWIDTH, **options)


def save_png(figure: Figure, path: str | os.PathLike[str]) -> Path:
    """Write `figure` as a PNG to `path`, atomically; returns the path."""
    target = Path(path)
    with atomic_path(target) as tmp:
        figure.savefig(tmp, format="png")
    return target
