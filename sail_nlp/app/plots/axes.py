"""Shared figure and axes helpers of :mod:`sail_nlp.app.plots`.

Figures are built on ``matplotlib.figure.Figure`` with an Agg canvas, never pyplot: nothing needs
closing, no display is needed, and callers save them with :func:`sail_nlp.app.io.save_figure`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator


def new_figure(width: float, height: float) -> Figure:
    """An empty figure (inches) with constrained layout on its own Agg canvas."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def equal_axes_au(ax: Any, points: np.ndarray) -> None:
    """Equal scale on the three axes of a 3D plot in AU (a planar set keeps a 10 % slab)."""
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    half = 0.5 * np.ptp(points, axis=0)
    half = np.maximum(half, 0.1 * max(float(half.max()), 1e-12))
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    ax.set_zlim(centre[2] - half[2], centre[2] + half[2])
    ax.set_box_aspect(half)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))
    ax.set_xlabel("x [AU]")
    ax.set_ylabel("y [AU]")
    ax.set_zlabel("z [AU]")


def line_colors(n: int) -> list[Any]:
    """One colour per curve: tab10 up to ten curves, else evenly spaced viridis."""
    from matplotlib import colormaps

    if n <= 10:
        return [colormaps["tab10"](i) for i in range(n)]
    return [colormaps["viridis"](x) for x in np.linspace(0.0, 0.9, n)]
