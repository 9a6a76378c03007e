"""Figures of sail_nlp (the only module that imports matplotlib).

Figures are built on ``matplotlib.figure.Figure`` with an Agg canvas, never pyplot: nothing needs
closing, no display is needed, and callers save them with :func:`sail_nlp.app.io.save_figure`.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from sail_nlp.constants import AU_M, DAY_S

if TYPE_CHECKING:
    from sail_nlp.verify import VerificationReport

#: Floor for log-scale plots of quantities that can be exactly zero.
_LOG_FLOOR = 1e-18


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _transition_times(report: VerificationReport) -> list[float]:
    return [float(d["time"]) for d in report.transitions]


def _equal_axes_au(ax: Any, points: np.ndarray) -> None:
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


def plot_verification_3d(report: VerificationReport) -> Figure:
    """Given trajectory and its re-propagations of Eq 1 in 3D, with the Sun at the origin.

    Shows the samples, the propagation with the control interpolated in time and, when the
    trajectory has a control law, the propagation with the law fed back. Stage starts are marked.
    """
    fig = _figure(7.0, 6.0)
    ax = fig.add_subplot(projection="3d")
    p = report.position
    ax.plot(p[:, 0], p[:, 1], p[:, 2], ".", ms=3, color="k", label="given samples")
    prop = report.propagation
    if len(prop.dense_position):
        q = prop.dense_position
        ax.plot(
            q[:, 0],
            q[:, 1],
            q[:, 2],
            "-",
            lw=1.2,
            color="tab:blue",
            label="Eq 1, control interpolated in time",
        )
    law = report.law_propagation
    if law is not None and len(law.dense_position):
        q = law.dense_position
        ax.plot(
            q[:, 0],
            q[:, 1],
            q[:, 2],
            "--",
            lw=1.2,
            color="tab:red",
            label="Eq 1, control law fed back",
        )
    starts = np.flatnonzero(np.diff(report.stage)) + 1
    if len(starts):
        ax.plot(
            p[starts, 0],
            p[starts, 1],
            p[starts, 2],
            "s",
            ms=6,
            mfc="none",
            color="tab:green",
            label="stage start",
        )
    ax.plot([0.0], [0.0], [0.0], "o", ms=10, color="orange", label="Sun")
    # equal scale on all axes; a flat (planar) trajectory keeps a slab of 10 % of the largest span
    _equal_axes_au(ax, np.vstack((p, np.zeros((1, 3)))))
    verdict = "PASSED" if report.passed else "FAILED"
    ax.set_title(f"Re-propagation of Eq 1: {verdict}")
    ax.legend(loc="upper left", fontsize="small")
    return fig


def plot_verification_residuals(report: VerificationReport) -> Figure:
    """Residuals of Eq 1 along the path against time, with the thresholds.

    Top: equation-of-motion residual (relative to ``mu/r^2``) and position-velocity residual
    (relative to ``sqrt(mu/r)``). Bottom: position deviation of the re-propagations (AU).
    Stage transitions are dotted vertical lines.
    """
    th = report.thresholds
    fig = _figure(8.0, 6.5)
    ax_res, ax_dev = fig.subplots(2, 1, sharex=True)
    t = report.time
    ax_res.semilogy(
        t,
        np.maximum(report.eom_residual, _LOG_FLOOR),
        ".-",
        ms=3,
        label="|dv/dt - a_Eq1| / (mu/r^2)",
    )
    ax_res.semilogy(
        t,
        np.maximum(report.position_velocity_residual, _LOG_FLOOR),
        ".-",
        ms=3,
        label="|dx/dt - v| / sqrt(mu/r)",
    )
    ax_res.axhline(
        th.eom_residual_max, ls="--", color="tab:blue", lw=0.8, label="threshold (EOM max)"
    )
    ax_res.axhline(
        th.position_velocity_max,
        ls=":",
        color="tab:orange",
        lw=0.8,
        label="threshold (position-velocity)",
    )
    ax_res.set_ylabel("relative residual [-]")
    ax_res.set_title("Equation-of-motion residual along the path (Eq 1)")
    curves = [
        ("whole, control in time", report.propagation),
        ("per stage, control in time", report.stage_propagation),
        ("whole, control law", report.law_propagation),
        ("per stage, control law", report.law_stage_propagation),
    ]
    for label, prop in curves:
        if prop is not None and np.any(np.isfinite(prop.deviation)):
            ax_dev.semilogy(t, np.maximum(prop.deviation, _LOG_FLOOR), ".-", ms=3, label=label)
    ax_dev.axhline(th.propagation_position_max_au, ls="--", color="k", lw=0.8, label="threshold")
    ax_dev.set_ylabel("position deviation [AU]")
    ax_dev.set_xlabel("time [days]")
    ax_dev.set_title("Re-propagation of Eq 1 against the samples")
    for ax in (ax_res, ax_dev):
        for tt in _transition_times(report):
            ax.axvline(tt, ls=":", color="gray", lw=0.8)
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(fontsize="small", loc="best")
    return fig


# --- sweeps ---------------------------------------------------------------------------------
# Figures of `sail-nlp sweep` (sail_nlp.app.sweep). They take plain rows (mappings with the swept
# paths as keys, "success" and "flight_time_days"), one per combination of swept inputs.


def _sweep_time(row: Any) -> float:
    ft = row.get("flight_time_days")
    return float(ft) if row.get("success") and ft is not None else float("nan")


def plot_sweep_flight_time(
    rows: Sequence[Mapping[str, Any]], parameter: str, group_by: str | None = None
) -> Figure:
    """Flight time against one swept parameter, one line per value of ``group_by``.

    Where other swept keys vary too, each line shows the shortest flight time over them.
    Points that did not converge are marked with a red x along the bottom of the axes.
    """
    from matplotlib.transforms import blended_transform_factory

    fig = _figure(6.4, 4.2)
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
            label = f"{group_by} = {g:g}" if group_by else None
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
    ax.set_xlabel(parameter)
    ax.set_ylabel("flight time [days]")
    ax.set_title(f"Minimum flight time against {parameter}")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small", loc="best")
    return fig


def plot_sweep_heatmap(rows: Sequence[Mapping[str, Any]], x: str, y: str) -> Figure:
    """Heat map of the flight time over two swept parameters (cells annotated in days).

    Each cell is the shortest flight time over the other swept keys; grey cells did not converge.
    """
    fig = _figure(6.4, 4.8)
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
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(f"Minimum flight time over {x} and {y}")
    return fig


# --- trajectory figures of `sail-nlp run` (paper Figs 3-8) -------------------------------------

#: AU/day in km/s (the velocity plots use km/s).
_AU_PER_DAY_KM_S = AU_M / 1000.0 / DAY_S


def spherical_velocity(
    position: np.ndarray, velocity: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spherical velocity components ``(r_dot, r theta_dot, r phi_dot sin theta)`` (Eq 2 frame).

    Projections of the Cartesian velocity on r_hat, theta_hat and phi_hat at each position
    (arrays (M, 3), any consistent units); theta is measured from +z, phi from +x.
    """
    p = np.asarray(position, dtype=float)
    v = np.asarray(velocity, dtype=float)
    r = np.linalg.norm(p, axis=1)
    theta = np.arccos(np.clip(p[:, 2] / r, -1.0, 1.0))
    phi = np.arctan2(p[:, 1], p[:, 0])
    st, ct, sp, cp = np.sin(theta), np.cos(theta), np.sin(phi), np.cos(phi)
    e_r = np.stack([st * cp, st * sp, ct], axis=1)
    e_t = np.stack([ct * cp, ct * sp, -st], axis=1)
    e_p = np.stack([-sp, cp, np.zeros_like(st)], axis=1)
    return (
        np.einsum("ij,ij->i", v, e_r),
        np.einsum("ij,ij->i", v, e_t),
        np.einsum("ij,ij->i", v, e_p),
    )


def _arrays(traj: Mapping[str, Any]) -> dict[str, np.ndarray]:
    pos = np.asarray(traj["position"], dtype=float)
    out = {
        "time": np.asarray(traj["time"], dtype=float),
        "position": pos,
        "velocity": np.asarray(traj["velocity"], dtype=float),
        "stage": np.asarray(traj.get("stage", np.zeros(len(pos))), dtype=int),
        "r": np.linalg.norm(pos, axis=1),
    }
    theta = traj.get("theta")
    out["theta"] = (
        np.asarray(theta, dtype=float)
        if theta is not None
        else np.arctan2(np.hypot(pos[:, 0], pos[:, 1]), pos[:, 2])
    )
    phi = traj.get("phi")
    out["phi"] = (
        np.asarray(phi, dtype=float)
        if phi is not None
        else np.unwrap(np.arctan2(pos[:, 1], pos[:, 0]))
    )
    return out


def _transitions_deg(traj: Mapping[str, Any]) -> list[float]:
    law = traj.get("control_law") or {}
    stages = law.get("stages") or []
    return [float(s["theta_start_deg"]) for s in stages[1:]]


def _stage_pieces(a: dict[str, np.ndarray]) -> list[slice]:
    cuts = [0, *(np.flatnonzero(np.diff(a["stage"])) + 1).tolist(), len(a["stage"])]
    return [slice(lo, hi) for lo, hi in itertools.pairwise(cuts)]


def _colors(n: int) -> list[Any]:
    from matplotlib import colormaps

    if n <= 10:
        return [colormaps["tab10"](i) for i in range(n)]
    return [colormaps["viridis"](x) for x in np.linspace(0.0, 0.9, n)]


def _surface_profile(trajs: Sequence[Mapping[str, Any]]) -> tuple[np.ndarray, np.ndarray] | None:
    """r(theta) of the constraint surface from the samples (the surface of revolution)."""
    thetas, radii = [], []
    for traj in trajs:
        a = _arrays(traj)
        thetas.append(a["theta"])
        radii.append(a["r"])
    theta = np.concatenate(thetas)
    r = np.concatenate(radii)
    order = np.argsort(theta)
    theta, r = theta[order], r[order]
    keep = np.concatenate([[True], np.diff(theta) > 1e-9])
    theta, r = theta[keep], r[keep]
    if theta.size < 2:
        return None
    grid = np.linspace(theta[0], theta[-1], 60)
    return grid, np.interp(grid, theta, r)


def plot_trajectories_3d(
    trajectories: Sequence[Mapping[str, Any]],
    labels: Sequence[str],
    *,
    title: str = "",
    draw_surface: bool = True,
) -> Figure:
    """Trajectories in 3D on their constraint surface, the Sun at the origin (paper Figs 3-6).

    The surface of revolution r(theta) is rebuilt from the samples (all trajectories of one
    file share the surface) and drawn translucent over the theta range they cover; each
    trajectory's start is a circle and its end a square.
    """
    fig = _figure(7.5, 6.5)
    ax = fig.add_subplot(projection="3d")
    _draw_on_surface(ax, trajectories, labels, _colors(len(trajectories)), draw_surface)
    if title:
        ax.set_title(title)
    ax.legend(loc="upper left", fontsize="small", ncols=1 if len(labels) < 6 else 2)
    return fig


def plot_coordinates(
    trajectories: Sequence[Mapping[str, Any]], labels: Sequence[str], *, title: str = ""
) -> Figure:
    """r [AU], theta [deg] and phi [deg] against time [days]; stage transitions dashed."""
    fig = _figure(7.5, 7.0)
    axes = fig.subplots(3, 1, sharex=True)
    colors = _colors(len(trajectories))
    for traj, label, color in zip(trajectories, labels, colors):
        a = _arrays(traj)
        for key, ax, scale in (
            ("r", axes[0], 1.0),
            ("theta", axes[1], 180.0 / np.pi),
            ("phi", axes[2], 180.0 / np.pi),
        ):
            ax.plot(a["time"], a[key] * scale, "-", lw=1.2, color=color, label=label)
        starts = np.flatnonzero(np.diff(a["stage"])) + 1
        for i in starts:
            for ax in axes:
                ax.axvline(a["time"][i], ls="--", lw=0.8, color=color, alpha=0.7)
    axes[0].set_ylabel("r [AU]")
    axes[1].set_ylabel(r"$\theta$ [deg]")
    axes[2].set_ylabel(r"$\varphi$ [deg]")
    axes[2].set_xlabel("time [days]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize="small", loc="best", ncols=1 if len(labels) < 6 else 2)
    if title:
        axes[0].set_title(title)
    return fig


_VELOCITY_LABELS = (
    r"$\dot r$ [km/s]",
    r"$r\dot\theta$ [km/s]",
    r"$r\dot\varphi\sin\theta$ [km/s]",
)


def _symlog_if_spiky(ax: Any, values: Sequence[np.ndarray]) -> None:
    """Symmetric-log y axis when a few samples dwarf the rest (the azimuthal speed grows like
    1/theta at the pole, NOTES), so that the jumps at the transitions stay visible."""
    v = np.abs(np.concatenate([np.asarray(x, dtype=float) for x in values]))
    v = v[np.isfinite(v)]
    # samples crowd the pole (they follow phi), so compare with the speed at the far end
    far = float(np.median(np.abs(np.concatenate([np.asarray(x)[-20:] for x in values]))))
    if v.size and np.max(v) > 20.0 * max(far, 1e-12):
        ax.set_yscale("symlog", linthresh=max(2.0 * far, 1e-3))


def _velocity_in_km_s(a: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
    return tuple(c * _AU_PER_DAY_KM_S for c in spherical_velocity(a["position"], a["velocity"]))


def plot_velocity_profiles(
    trajectories: Sequence[Mapping[str, Any]], labels: Sequence[str], *, title: str = ""
) -> Figure:
    """Velocity components against theta, one row per trajectory (paper Fig 7).

    Columns: r_dot, r theta_dot and r phi_dot sin(theta) in km/s, from the samples' Cartesian
    position and velocity; each stage is drawn separately (the velocity jumps at the
    transitions, Eq 22) and the transitions are dashed vertical lines.
    """
    n = len(trajectories)
    fig = _figure(11.0, 2.5 * n + 0.6)
    axes = np.atleast_2d(fig.subplots(n, 3, sharex=True, squeeze=False))
    colors = _colors(n)
    for row, (traj, label, color) in enumerate(zip(trajectories, labels, colors)):
        a = _arrays(traj)
        comps = _velocity_in_km_s(a)
        th = np.degrees(a["theta"])
        for col in range(3):
            ax = axes[row, col]
            for piece in _stage_pieces(a):
                ax.plot(th[piece], comps[col][piece], "-", lw=1.3, color=color)
            for t in _transitions_deg(traj):
                ax.axvline(t, ls="--", lw=0.9, color="k", alpha=0.6)
            ax.grid(True, alpha=0.3)
            ax.set_ylabel(_VELOCITY_LABELS[col])
            if col == 2:
                _symlog_if_spiky(ax, [comps[2]])
            if row == 0 and col == 1 and title:
                ax.set_title(title)
        axes[row, 0].annotate(
            label,
            xy=(0.03, 0.92),
            xycoords="axes fraction",
            va="top",
            fontsize="small",
            bbox={"boxstyle": "round", "fc": "white", "alpha": 0.8},
        )
    for col in range(3):
        axes[-1, col].set_xlabel(r"$\theta$ [deg]")
    return fig


def plot_velocity_components(
    trajectories: Sequence[Mapping[str, Any]], labels: Sequence[str], *, title: str = ""
) -> Figure:
    """Each velocity component against theta for all trajectories together (paper Fig 8)."""
    fig = _figure(7.5, 8.0)
    axes = fig.subplots(3, 1, sharex=True)
    colors = _colors(len(trajectories))
    azimuthal = []
    for traj, label, color in zip(trajectories, labels, colors):
        a = _arrays(traj)
        comps = _velocity_in_km_s(a)
        azimuthal.append(comps[2])
        th = np.degrees(a["theta"])
        for col, ax in enumerate(axes):
            for j, piece in enumerate(_stage_pieces(a)):
                ax.plot(
                    th[piece],
                    comps[col][piece],
                    "-",
                    lw=1.3,
                    color=color,
                    label=label if (j == 0 and col == 0) else None,
                )
            for t in _transitions_deg(traj):
                ax.axvline(t, ls="--", lw=0.8, color=color, alpha=0.7)
    for col, ax in enumerate(axes):
        ax.set_ylabel(_VELOCITY_LABELS[col])
        ax.grid(True, alpha=0.3)
    _symlog_if_spiky(axes[2], azimuthal)
    axes[-1].set_xlabel(r"$\theta$ [deg]")
    axes[0].legend(fontsize="small", loc="best")
    if title:
        axes[0].set_title(title)
    return fig


def plot_family_flight_time(
    values: Sequence[float | None],
    flight_times_days: Sequence[float | None],
    parameter_label: str,
    *,
    theta_end_deg: Sequence[float] | None = None,
    title: str = "",
) -> Figure:
    """Flight time [days] against the family parameter; optionally where each trajectory ends.

    Members without a flight time (no trajectory) are left out of the curve.
    """
    rows = 2 if theta_end_deg is not None else 1
    fig = _figure(6.5, 2.9 * rows + 0.4)
    axes = np.atleast_1d(fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0])
    x = np.array([np.nan if v is None else v for v in values], dtype=float)
    y = np.array([np.nan if t is None else t for t in flight_times_days], dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    axes[0].plot(x[ok], y[ok], "o-", color="tab:blue")
    axes[0].set_ylabel("flight time [days]")
    axes[0].grid(True, alpha=0.3)
    if title:
        axes[0].set_title(title)
    if theta_end_deg is not None:
        th = np.asarray(theta_end_deg, dtype=float)
        axes[1].plot(x, th, "s-", color="tab:red")
        axes[1].set_ylabel(r"drawn to $\theta$ [deg]")
        axes[1].grid(True, alpha=0.3)
    axes[-1].set_xlabel(parameter_label)
    return fig


def plot_trajectory_panels(
    trajectories: Sequence[Mapping[str, Any]],
    labels: Sequence[str],
    *,
    ncols: int = 3,
    title: str = "",
    draw_surface: bool = True,
) -> Figure:
    """One 3D panel per trajectory on its constraint surface (as the paper's Figs 4a-f)."""
    n = len(trajectories)
    nrows = max(1, int(np.ceil(n / ncols)))
    fig = _figure(4.0 * min(n, ncols), 3.9 * nrows + 0.4)
    colors = _colors(n)
    for i, (traj, label, color) in enumerate(zip(trajectories, labels, colors)):
        ax = fig.add_subplot(nrows, min(n, ncols), i + 1, projection="3d")
        _draw_on_surface(ax, [traj], [label], [color], draw_surface)
        ax.set_title(f"({chr(ord('a') + i)}) {label}", fontsize="medium")
    if title:
        fig.suptitle(title)
    return fig


def _draw_on_surface(
    ax: Any,
    trajectories: Sequence[Mapping[str, Any]],
    labels: Sequence[str],
    colors: Sequence[Any],
    draw_surface: bool,
) -> None:
    if draw_surface:
        prof = _surface_profile(trajectories)
        if prof is not None:
            th, r = prof
            ph = np.linspace(0.0, 2.0 * np.pi, 73)
            tt, pp = np.meshgrid(th, ph)
            rr = np.interp(tt, th, r)
            ax.plot_surface(
                rr * np.sin(tt) * np.cos(pp),
                rr * np.sin(tt) * np.sin(pp),
                rr * np.cos(tt),
                color="lightsteelblue",
                alpha=0.18,
                linewidth=0,
                antialiased=True,
                shade=False,
                zorder=0,
            )
    pts = [np.zeros((1, 3))]
    for traj, label, color in zip(trajectories, labels, colors):
        p = _arrays(traj)["position"]
        pts.append(p)
        ax.plot(p[:, 0], p[:, 1], p[:, 2], "-", lw=1.1, color=color, label=label)
        ax.plot(*p[0], "o", ms=5, color=color, mec="k", mew=0.5)
        ax.plot(*p[-1], "s", ms=5, color=color, mec="k", mew=0.5)
    ax.plot([0.0], [0.0], [0.0], "o", ms=9, color="orange", mec="darkorange", label="Sun")
    _equal_axes_au(ax, np.vstack(pts))
    ax.view_init(elev=22, azim=-60)


# --- benchmarks -------------------------------------------------------------------------------


def plot_benchmark_scaling(scaling: Mapping[str, Any]) -> Figure:
    """Cost against nodes per stage and against stages (``scripts/bench.py``, issue 6).

    ``scaling`` is the ``"scaling"`` table of the benchmark's JSON: rows of
    ``sail_nlp_nodes`` / ``original_nodes`` (2 stages, N nodes per stage) and
    ``sail_nlp_stages`` / ``original_stages`` (N = 40), each with ``build_s``,
    ``ms_per_iteration`` and ``solve.min_s``. Log-log axes, one line per transcription, with a
    dashed linear reference through the first point of today's transcription.
    """
    fig = _figure(10.0, 4.2)
    axes = fig.subplots(1, 2)
    styles = {
        "sail_nlp": ("C0", "today (MX, composite)"),
        "original": ("C3", "original (SX, dense)"),
    }
    ticks = np.array([])
    for ax, axis, key, label in (
        (axes[0], "nodes", "nodes_per_stage", "nodes per stage N (2 stages)"),
        (axes[1], "stages", "stages", "stages (N = 40)"),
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
