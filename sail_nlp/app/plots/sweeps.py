"""Figures of parameter studies: ``sail-nlp sweep`` and ``scripts/bench.py``.

The sweep figures (:mod:`sail_nlp.app.sweep`) take plain rows (mappings with the swept paths as
keys, "success" and "flight_time_days"), one per combination of swept inputs; the benchmark figure
takes the ``"scaling"`` table of the benchmark's JSON.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from sail_nlp.app.plots.axes import new_figure
from sail_nlp.app.plots.labels import parameter_label, parameter_value


def _sweep_time(row: Any) -> float:
    ft = row.get("flight_time_days")
    return float(ft) if row.get("success") and ft is not None else float("nan")


def plot_sweep_flight_time(
    rows: Sequence[Mapping[str, Any]], parameter: str, group_by: str | None = None
) -> Figure:
    """Flight time against one swept parameter, one line per value of ``group_by``.

    Where other swept keys vary too, each line shows the shortest flight time over them.
    Points that did not converge are marked with a red x along the bottom of the axes. Axes and
    legend name the keys with their units (:func:`~sail_nlp.app.plots.labels.parameter_label`).
    """
    from matplotlib.transforms import blended_transform_factory

    fig = new_figure(6.4, 4.2)
    ax = fig.add_subplot()
    groups = sorted({r.get(group_by) for r in rows}) if group_by else [None]
    failed_x = []
    for g in groups:
        best: dict[float, float] = {}
        for r in rows:
            if group_by and r.get(group_by) != g:
                continue
            x, t = float(r[parameter]), _sweep_time(r)
            if np.isnan(t):
                failed_x.append(x)
            elif not t >= best.get(x, np.inf):
                best[x] = t
        if best:
            xs = sorted(best)
            label = parameter_value(group_by, g) if group_by else None
            ax.plot(xs, [best[x] for x in xs], "o-", ms=4, label=label)
    if failed_x:
        trans = blended_transform_factory(ax.transData, ax.transAxes)
        ax.plot(
            failed_x,
            [0.03] * len(failed_x),
            "x",
            color="red",
            transform=trans,
            label="not converged",
        )
    name = parameter_label(parameter)
    ax.set_xlabel(name)
    ax.set_ylabel("flight time [days]")
    ax.set_title(f"Minimum flight time against {_name(parameter)}")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small", loc="best")
    return fig


def plot_sweep_heatmap(rows: Sequence[Mapping[str, Any]], x: str, y: str) -> Figure:
    """Heat map of the flight time over two swept parameters (cells annotated in days).

    Each cell is the shortest flight time over the other swept keys; grey cells did not converge.
    """
    fig = new_figure(6.4, 4.8)
    ax = fig.add_subplot()
    xs = sorted({float(r[x]) for r in rows})
    ys = sorted({float(r[y]) for r in rows})
    grid = np.full((len(ys), len(xs)), np.nan)
    for r in rows:
        i, j = ys.index(float(r[y])), xs.index(float(r[x]))
        t = _sweep_time(r)
        if not np.isnan(t) and not t >= np.nan_to_num(grid[i, j], nan=np.inf):
            grid[i, j] = t
    import matplotlib as mpl

    cmap = mpl.colormaps["viridis"].with_extremes(bad="lightgrey")
    image = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap=cmap)
    ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
    ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
    finite = grid[np.isfinite(grid)]
    mid = 0.5 * (finite.min() + finite.max()) if finite.size else 0.0
    for i in range(len(ys)):
        for j in range(len(xs)):
            v = grid[i, j]
            text = "fail" if np.isnan(v) else f"{v:.1f}"
            color = "black" if np.isnan(v) or v > mid else "white"
            ax.text(j, i, text, ha="center", va="center", fontsize="small", color=color)
    fig.colorbar(image, ax=ax, label="flight time [days]")
    ax.set_xlabel(parameter_label(x))
    ax.set_ylabel(parameter_label(y))
    ax.set_title(f"Minimum flight time over {_name(x)} and {_name(y)}")
    return fig


def _name(path: str) -> str:
    """The label of ``path`` without its unit, for titles."""
    return parameter_label(path).rsplit(" [", 1)[0]


def plot_benchmark_scaling(scaling: Mapping[str, Any]) -> Figure:
    """Cost against nodes per stage and against stages (``scripts/bench.py``, issue 6).

    ``scaling`` is the ``"scaling"`` table of the benchmark's JSON: rows of
    ``sail_nlp_nodes`` / ``original_nodes`` (2 stages, N nodes per stage) and
    ``sail_nlp_stages`` / ``original_stages`` (N = 40), each with ``build_s``,
    ``ms_per_iteration`` and ``solve.min_s``. Log-log axes, one line per transcription, with a
    dashed linear reference through the first point of today's transcription.
    """
    fig = new_figure(10.0, 4.2)
    axes = fig.subplots(1, 2)
    styles = {
        "sail_nlp": ("C0", "today (MX, composite)"),
        "original": ("C3", "original (SX, dense)"),
    }
    ticks = np.array([])
    for ax, axis, key, label in (
        (axes[0], "nodes", "nodes_per_stage", "nodes per stage N, 2 stages [-]"),
        (axes[1], "stages", "stages", "stages, N = 40 [-]"),
    ):
        for name, (color, legend) in styles.items():
            table = scaling.get(f"{name}_{axis}")
            if not table:
                continue
            rows = table["rows"]
            x = np.array([r[key] for r in rows], dtype=float)
            per_it = np.array([r["ms_per_iteration"] for r in rows])
            build = np.array([r["build_s"] for r in rows]) * 1e3
            ax.loglog(x, per_it, "o-", color=color, label=f"{legend}: ms per IPOPT iteration")
            ax.loglog(x, build, "s--", color=color, alpha=0.6, label=f"{legend}: build, ms")
            if name == "sail_nlp":
                ax.loglog(x, per_it[0] * x / x[0], ":", color="0.5", label="linear reference")
                ticks = x
        # after every loglog call: setting the scale resets the tick locator
        ax.set_xticks(ticks, [f"{v:g}" for v in ticks])
        ax.tick_params(axis="x", which="minor", labelbottom=False)
        ax.set_xlabel(label)
        ax.set_ylabel("time [ms]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper left")
    return fig
