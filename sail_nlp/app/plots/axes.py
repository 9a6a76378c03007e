"""Shared figure and axes helpers of :mod:`sail_nlp.app.plots`.

Figures are built on ``matplotlib.figure.Figure`` with an Agg canvas, never pyplot: nothing needs
closing, no display is needed, and callers save them with :func:`sail_nlp.app.io.save_figure`.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FixedLocator, MaxNLocator

#: Marker of a stage change (Eq 22) in every trajectory plot.
STAGE_CHANGE_MARKER = {"marker": "D", "ms": 5, "mec": "k", "mew": 0.6, "ls": "none"}
#: Ticks per 3-D axis before :func:`finish_3d` thins them.
_TICKS_3D = 4


def new_figure(width: float, height: float, *, constrained: bool = True) -> Figure:
    """An empty figure (inches) with constrained layout (or none) on its own Agg canvas."""
    fig = Figure(figsize=(width, height), layout="constrained" if constrained else None)
    FigureCanvasAgg(fig)
    return fig


def new_3d_figure(
    width: float, height: float, n: int = 1, ncols: int = 1
) -> tuple[Figure, list[Any]]:
    """A figure holding ``n`` 3-D axes (row-major, ``ncols`` per row), laid out by hand.

    Constrained layout places 3-D axes without their axis labels (matplotlib measures them for
    layout from the axes box only), so labels run into the next panel or a legend: call
    :func:`finish_3d` last, which fits each axes, labels and all, into its cell.
    """
    fig = new_figure(width, height, constrained=False)
    axes = [fig.add_axes((0.0, 0.0, 1.0, 1.0), projection="3d") for _ in range(n)]
    for ax in axes:
        ax.patch.set_visible(
            False
        )  # an axes' blank background must not hide its neighbour's labels
    return fig, axes


def legend_below(fig: Figure, ncols: int) -> None:
    """The figure's legend along its bottom edge; :func:`finish_3d` keeps the axes above it."""
    fig.legend(loc="lower center", bbox_to_anchor=(0.5, 0.005), fontsize="small", ncols=ncols)


def equal_axes_au(ax: Any, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Equal scale on the three axes of a 3D plot in AU; no axis shorter than a quarter of the
    longest (a planar or thin set keeps a slab that its tick labels fit on).

    ``margin`` widens every axis by that fraction of the largest half-span. Returns the limits,
    shape (3, 2).
    """
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    half = 0.5 * np.ptp(points, axis=0)
    half = np.maximum(half, 0.25 * max(float(half.max()), 1e-12))
    half = half + margin * float(half.max())
    limits = np.column_stack([centre - half, centre + half])
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_zlim(*limits[2])
    ax.set_box_aspect(half)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(_TICKS_3D))
    ax.set_xlabel("x [AU]", labelpad=8)
    ax.set_ylabel("y [AU]", labelpad=8)
    ax.set_zlabel("z [AU]", labelpad=8)
    return limits


def fit_height_to_box(fig: Figure, limits: np.ndarray) -> None:
    """Shorten a one-axes 3-D figure whose box is flat (a planar orbit transfer), so that it is
    not mostly white space above and below the box."""
    span = np.ptp(limits, axis=1)
    flat = float(span[2] / span.max())
    width, height = fig.get_size_inches()
    fig.set_size_inches(width, height * (0.55 + 0.45 * flat))


def shown_tick_labels(axis: Any) -> list[Any]:
    """The tick labels drawn on ``axis``: visible, with text, at a tick inside the view."""
    lo, hi = sorted(axis.get_view_interval())
    eps = 1e-9 * max(1.0, abs(lo), abs(hi))
    out = []
    for tick in [*axis.get_major_ticks(), *axis.get_minor_ticks()]:
        loc = tick.get_loc()
        if loc is None or not lo - eps <= loc <= hi + eps:
            continue
        out += [lab for lab in (tick.label1, tick.label2) if lab.get_visible() and lab.get_text()]
    return out


def _axis_of(ax: Any) -> Iterator[Any]:
    yield ax.xaxis
    yield ax.yaxis
    if getattr(ax, "name", "") == "3d":
        yield ax.zaxis


def _overlap(a: Any, b: Any, gap: float = 2.0) -> bool:
    """Boxes closer than ``gap`` pixels both ways (labels that touch read as one)."""
    return min(a.x1, b.x1) - max(a.x0, b.x0) > -gap and min(a.y1, b.y1) - max(a.y0, b.y0) > -gap


def tick_label_clashes(ax: Any, renderer: Any) -> list[tuple[str, Any]]:
    """What crowds the axes (``ax.xaxis`` ...) of ``ax``, after a draw: ``("ticks", axis)``,
    the axis with more labels of two overlapping tick labels, and ``("label", axis)``, an axis
    whose label lies on a tick label of its own (from matplotlib's own text extents)."""
    ticks = [
        (axis, lab.get_window_extent(renderer))
        for axis in _axis_of(ax)
        for lab in shown_tick_labels(axis)
    ]
    crowded = []
    for (axis_a, a), (axis_b, b) in itertools.combinations(ticks, 2):
        if _overlap(a, b):
            n_a, n_b = len(shown_tick_labels(axis_a)), len(shown_tick_labels(axis_b))
            crowded.append(("ticks", axis_a if n_a >= n_b else axis_b))
    for axis in _axis_of(ax):
        label = axis.get_label()
        if label.get_text():
            box = label.get_window_extent(renderer)
            for other, b in ticks:
                if _overlap(box, b):
                    crowded.append(("label", axis) if other is axis else ("ticks", other))
    return crowded


def finish_3d(fig: Figure, ncols: int = 1, max_rounds: int = 10) -> None:
    """Lay out the 3-D axes of a :func:`new_3d_figure` and thin their ticks until no label
    overlaps another.

    Each round draws the figure and measures the labels (matplotlib's text extents); it fits
    every axes, labels and all, into its cell of the grid (``ncols`` per row, between the legend
    of :func:`legend_below` and the suptitle); halves the tick bins of each crowded axis (down to
    one bin, then the one tick nearest its middle), since a short or foreshortened axis of an
    equal-scale box cannot hold four labels; and moves an axis label that lies on its own tick
    labels further out.
    """
    axes = [ax for ax in fig.axes if getattr(ax, "name", "") == "3d"]
    bins: dict[int, int] = {}
    for _ in range(max_rounds):
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        crowded = {(k, id(a)): a for ax in axes for k, a in tick_label_clashes(ax, renderer)}
        cells = _cells(fig, renderer, len(axes), ncols)
        moved = [_fit_in_cell(fig, ax, cell, renderer) for ax, cell in zip(axes, cells)]
        if not crowded and not any(moved):
            return
        for (kind, key), axis in crowded.items():
            if kind == "label":
                axis.labelpad += 4.0
                continue
            n = bins.get(key, _TICKS_3D) // 2
            bins[key] = n
            if n >= 1:
                axis.set_major_locator(MaxNLocator(n))
            else:
                locs = [x for x in axis.get_majorticklocs() if _inside(axis, x)]
                mid = float(np.mean(axis.get_view_interval()))
                keep = min(locs, key=lambda x: abs(x - mid)) if locs else mid
                axis.set_major_locator(FixedLocator([keep]))


def _cells(fig: Figure, renderer: Any, n: int, ncols: int) -> list[tuple[float, ...]]:
    """Grid cells (x0, y0, x1, y1) in figure fraction, between the legend and the suptitle."""
    inv = fig.transFigure.inverted()
    bottom, top = 0.01, 0.99
    if fig.legends:
        bottom = float(fig.legends[0].get_window_extent(renderer).transformed(inv).y1) + 0.01
    if fig.get_suptitle():
        top = float(fig._suptitle.get_window_extent(renderer).transformed(inv).y0) - 0.01
    ncols = max(1, min(n, ncols))
    nrows = max(1, -(-n // ncols))
    w, h = 0.98 / ncols, (top - bottom) / nrows
    pad = 0.01 if n > 1 else 0.0  # white space between panels
    cells = []
    for i in range(n):
        row, col = divmod(i, ncols)
        x0, y0 = 0.01 + col * w, top - (row + 1) * h
        cells.append((x0 + pad, y0 + pad, x0 + w - pad, y0 + h - pad))
    return cells


def _fit_in_cell(fig: Figure, ax: Any, cell: tuple[float, ...], renderer: Any) -> bool:
    """Move ``ax`` so that its drawn extent (labels too) fills ``cell``; whether it moved."""
    inv = fig.transFigure.inverted()
    pos = ax.get_position(original=True)
    tight = ax.get_tightbbox(renderer).transformed(inv)
    # the labels stick out of the axes box by these margins; keep them inside the cell
    x0 = cell[0] + max(0.0, pos.x0 - tight.x0)
    x1 = cell[2] - max(0.0, tight.x1 - pos.x1)
    y0 = cell[1] + max(0.0, pos.y0 - tight.y0)
    y1 = cell[3] - max(0.0, tight.y1 - pos.y1)
    new = (x0, y0, max(x1 - x0, 0.05), max(y1 - y0, 0.05))
    if np.allclose(new, (pos.x0, pos.y0, pos.width, pos.height), atol=0.01):
        return False
    ax.set_position(new)
    return True


def _inside(axis: Any, x: float) -> bool:
    lo, hi = sorted(axis.get_view_interval())
    return lo <= x <= hi


def line_colors(n: int) -> list[Any]:
    """One colour per curve: tab10 up to ten curves, else evenly spaced viridis."""
    from matplotlib import colormaps

    if n <= 10:
        return [colormaps["tab10"](i) for i in range(n)]
    return [colormaps["viridis"](x) for x in np.linspace(0.0, 0.9, n)]


def stage_change_indices(stage: np.ndarray) -> np.ndarray:
    """Index of the first sample of every stage after the first (Eq 22)."""
    return np.flatnonzero(np.diff(np.asarray(stage))) + 1
