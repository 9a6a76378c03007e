"""Trajectory figures of ``sail-nlp run`` and ``scripts/make_figures.py`` (paper Figs 3-8).

They take trajectories in the schema of docs/trajectory-schema.md (mappings with ``time``,
``position``, ``velocity`` and optionally ``stage``, ``theta``, ``phi`` and ``control_law``), one
label each.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.ticker import FixedLocator, MaxNLocator, NullLocator

from sail_nlp.app.plots.axes import (
    STAGE_CHANGE_MARKER,
    equal_axes_au,
    finish_3d,
    fit_height_to_box,
    legend_below,
    line_colors,
    new_3d_figure,
    new_figure,
    stage_change_indices,
)
from sail_nlp.app.plots.labels import axis_label
from sail_nlp.constants import AU_M, DAY_S

#: AU/day in km/s (the velocity plots use km/s).
_AU_PER_DAY_KM_S = AU_M / 1000.0 / DAY_S


def spherical_velocity(
    position: np.ndarray, velocity: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spherical velocity components ``(r_dot, r theta_dot, r phi_dot sin theta)`` (Eq 2 frame).

    Projections of the Cartesian velocity on r_hat, theta_hat and phi_hat at each position
    (arrays (M, 3), any consistent units); theta is measured from +z, phi from +x.
    """
    return spherical_components(position, velocity)


def spherical_components(
    position: np.ndarray, vector: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Components of ``vector`` (M, 3) on r_hat, theta_hat, phi_hat at each position (Eq 2).

    theta is measured from +z, phi from +x (the frame of Eq 2's sail normal).
    """
    p = np.asarray(position, dtype=float)
    v = np.asarray(vector, dtype=float)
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
    cuts = [0, *stage_change_indices(a["stage"]).tolist(), len(a["stage"])]
    return [slice(lo, hi) for lo, hi in itertools.pairwise(cuts)]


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
    file share the surface) and drawn translucent over the theta range they cover, inside the
    box; each trajectory's start is a circle, its end a square and each stage change (Eq 22) a
    diamond. The legend is below the box, where it covers nothing.
    """
    fig, (ax,) = new_3d_figure(7.5, 7.0)
    _draw_on_surface(ax, trajectories, labels, line_colors(len(trajectories)), draw_surface)
    if title:
        ax.set_title(title)
    fit_height_to_box(fig, np.array([ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()]))
    legend_below(fig, ncols=min(4, len(labels) + 2))
    finish_3d(fig)
    return fig


def plot_coordinates(
    trajectories: Sequence[Mapping[str, Any]], labels: Sequence[str], *, title: str = ""
) -> Figure:
    """r [AU], theta [deg] and phi [deg] against time [days]; stage transitions dashed.

    Time counts from the start of the law (the pole for the paper's probe). Samples that begin
    later (at ``phi_reference_deg``: Eq 5 diverges at the pole, so phi is measured from there)
    leave the first days empty: that stretch is shaded and says where the samples start.
    """
    fig = new_figure(7.5, 7.0)
    axes = fig.subplots(3, 1, sharex=True)
    colors = line_colors(len(trajectories))
    for traj, label, color in zip(trajectories, labels, colors):
        a = _arrays(traj)
        for key, ax, scale in (
            ("r", axes[0], 1.0),
            ("theta", axes[1], 180.0 / np.pi),
            ("phi", axes[2], 180.0 / np.pi),
        ):
            ax.plot(a["time"], a[key] * scale, "-", lw=1.2, color=color, label=label)
        for i in stage_change_indices(a["stage"]):
            for ax in axes:
                ax.axvline(a["time"][i], ls="--", lw=0.8, color=color, alpha=0.7)
    _mark_late_start(axes, trajectories)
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


def _mark_late_start(axes: Sequence[Any], trajectories: Sequence[Mapping[str, Any]]) -> None:
    """Shade 0 .. first sample time and say where the samples start (when that is after t = 0)."""
    firsts = [_arrays(t) for t in trajectories]
    late = [(float(a["time"][0]), float(np.degrees(a["theta"][0]))) for a in firsts]
    late = [(t0, th0) for t0, th0 in late if t0 > 0.0]
    if not late:
        return
    t_max = max(t0 for t0, _ in late)
    for ax in axes:
        ax.axvspan(0.0, t_max, color="0.85", alpha=0.5, lw=0)
        ax.set_xlim(left=0.0)
    times = ", ".join(sorted({f"{t0:.2f} d" for t0, _ in late}))
    thetas = ", ".join(sorted({f"{th0:.3g}" for _, th0 in late}))
    note = (
        f"no samples before t = {times} (theta = {thetas} deg): phi is measured\n"
        "from there (trajectory.phi_reference_deg; Eq 5 diverges at the pole)"
    )
    shade = Patch(color="0.85", alpha=0.5, lw=0)
    axes[2].legend([shade], [note], loc="best", fontsize="x-small")


_VELOCITY_LABELS = (
    r"$\dot r$ [km/s]",
    r"$r\dot\theta$ [km/s]",
    r"$r\dot\varphi\sin\theta$ [km/s]",
)


def _symlog_if_spiky(ax: Any, values: Sequence[np.ndarray]) -> None:
    """Symmetric-log y axis when a few samples dwarf the rest (the azimuthal speed grows like
    1/theta at the pole, NOTES), so that the jumps at the transitions stay visible.

    The linear range is a power of ten ``L`` one decade wide on each side of 0, and the ticks
    are 0 and +-L 10^j only, so no two labels are closer than a decade.
    """
    v = np.abs(np.concatenate([np.asarray(x, dtype=float) for x in values]))
    v = v[np.isfinite(v)]
    # samples crowd the pole (they follow phi), so compare with the speed at the far end
    far = float(np.median(np.abs(np.concatenate([np.asarray(x)[-20:] for x in values]))))
    if not (v.size and np.max(v) > 20.0 * max(far, 1e-12)):
        return
    linthresh = 10.0 ** np.ceil(np.log10(max(2.0 * far, 1e-3)))
    ax.set_yscale("symlog", linthresh=linthresh, linscale=1.0)
    signed = np.concatenate([np.asarray(x, dtype=float) for x in values])
    signed = signed[np.isfinite(signed)]
    ticks = [0.0]
    for sign, extreme in ((1.0, signed.max()), (-1.0, -signed.min())):
        top = int(np.floor(np.log10(max(extreme, linthresh) / linthresh)))
        ticks += [sign * linthresh * 10.0**j for j in range(top + 1) if extreme >= linthresh]
    ax.yaxis.set_major_locator(FixedLocator(sorted(ticks)))
    ax.yaxis.set_minor_locator(NullLocator())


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
    fig = new_figure(11.0, 2.5 * n + 0.6)
    axes = np.atleast_2d(fig.subplots(n, 3, sharex=True, squeeze=False))
    colors = line_colors(n)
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
    fig = new_figure(7.5, 8.0)
    axes = fig.subplots(3, 1, sharex=True)
    colors = line_colors(len(trajectories))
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
    parameter: str | None = None,
    theta_end_deg: Sequence[float] | None = None,
    title: str = "",
) -> Figure:
    """Flight time [days] against the family parameter; optionally where each trajectory ends.

    ``parameter_label`` is the axis label; without a unit in it, the unit of the problem-file key
    ``parameter`` is added (:func:`sail_nlp.app.plots.labels.axis_label`). Members without a
    flight time (no trajectory) are left out of the curve.
    """
    rows = 2 if theta_end_deg is not None else 1
    fig = new_figure(6.5, 2.9 * rows + 0.4)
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
    axes[-1].set_xlabel(axis_label(parameter_label, parameter))
    if np.all(np.isfinite(x)) and np.allclose(x, np.round(x)):
        axes[-1].xaxis.set_major_locator(MaxNLocator(integer=True))  # stages, nodes: counts
    return fig


def plot_trajectory_panels(
    trajectories: Sequence[Mapping[str, Any]],
    labels: Sequence[str],
    *,
    ncols: int = 3,
    title: str = "",
    draw_surface: bool = True,
) -> Figure:
    """One 3D panel per trajectory on its constraint surface (as the paper's Figs 4a-f).

    Markers as in :func:`plot_trajectories_3d` (start circle, end square, stage change diamond).
    """
    n = len(trajectories)
    nrows = max(1, int(np.ceil(n / ncols)))
    fig, axes = new_3d_figure(4.0 * min(n, ncols), 3.9 * nrows + 0.4, n, ncols)
    colors = line_colors(n)
    for ax, (i, (traj, label, color)) in zip(axes, enumerate(zip(trajectories, labels, colors))):
        _draw_on_surface(ax, [traj], [label], [color], draw_surface)
        ax.set_title(f"({chr(ord('a') + i)}) {label}", fontsize="medium")
    if title:
        fig.suptitle(title)
    finish_3d(fig, ncols)
    return fig


def _surface_mesh(
    trajectories: Sequence[Mapping[str, Any]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """x, y, z of the surface of revolution through the samples, all round the z axis."""
    prof = _surface_profile(trajectories)
    if prof is None:
        return None
    th, r = prof
    ph = np.linspace(0.0, 2.0 * np.pi, 73)
    tt, pp = np.meshgrid(th, ph)
    rr = np.interp(tt, th, r)
    return rr * np.sin(tt) * np.cos(pp), rr * np.sin(tt) * np.sin(pp), rr * np.cos(tt)


def _draw_on_surface(
    ax: Any,
    trajectories: Sequence[Mapping[str, Any]],
    labels: Sequence[str],
    colors: Sequence[Any],
    draw_surface: bool,
) -> None:
    """Surface, trajectories, their start/end/stage-change markers and the Sun; the box holds
    them all (the surface too, so that it does not spill out of the box)."""
    pts = [np.zeros((1, 3))]
    mesh = _surface_mesh(trajectories) if draw_surface else None
    if mesh is not None:
        ax.plot_surface(
            *mesh,
            color="lightsteelblue",
            alpha=0.18,
            linewidth=0,
            antialiased=True,
            shade=False,
            zorder=0,
        )
        pts.append(np.column_stack([m.ravel() for m in mesh]))
    for traj, label, color in zip(trajectories, labels, colors):
        p = _arrays(traj)["position"]
        pts.append(p)
        ax.plot(p[:, 0], p[:, 1], p[:, 2], "-", lw=1.1, color=color, label=label)
        ax.plot(*p[0], "o", ms=5, color=color, mec="k", mew=0.5)
        ax.plot(*p[-1], "s", ms=5, color=color, mec="k", mew=0.5)
    marked = False  # one legend entry for the stage changes, after the trajectories'
    for traj, color in zip(trajectories, colors):
        a = _arrays(traj)
        q = a["position"][stage_change_indices(a["stage"])]
        if len(q):
            ax.plot(
                q[:, 0],
                q[:, 1],
                q[:, 2],
                color=color,
                label=None if marked else "stage change",
                **STAGE_CHANGE_MARKER,
            )
            marked = True
    ax.plot([0.0], [0.0], [0.0], "o", ms=9, color="orange", mec="darkorange", label="Sun")
    equal_axes_au(ax, np.vstack(pts))
    ax.view_init(elev=22, azim=-60)
