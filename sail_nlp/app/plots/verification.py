"""Figures of the independent verifier (``sail-nlp verify``, ``run`` with verification).

Both take a :class:`~sail_nlp.verify.VerificationReport`: the re-propagations of Eq 1 in 3D and
the residuals along the path against their thresholds.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from sail_nlp.app.plots.axes import (
    STAGE_CHANGE_MARKER,
    equal_axes_au,
    finish_3d,
    fit_height_to_box,
    legend_below,
    new_3d_figure,
    new_figure,
    stage_change_indices,
)

if TYPE_CHECKING:
    from sail_nlp.verify import VerificationReport

#: Floor for log-scale plots of quantities that can be exactly zero.
_LOG_FLOOR = 1e-18


def _transition_times(report: VerificationReport) -> list[float]:
    return [float(d["time"]) for d in report.transitions]


def _inside_box(q: np.ndarray, limits: np.ndarray) -> tuple[np.ndarray, bool]:
    """``q`` with the points outside the box ``limits`` (3, 2) set to NaN; whether any were."""
    out = np.any((q < limits[:, 0]) | (q > limits[:, 1]), axis=1)
    q = np.array(q, dtype=float)
    q[out] = np.nan
    return q, bool(out.any())


def plot_verification_3d(report: VerificationReport) -> Figure:
    """Given trajectory and its re-propagations of Eq 1 in 3D, with the Sun at the origin.

    Shows the samples (start: circle), the propagation with the control interpolated in time
    and, when the trajectory has a control law, the propagation with the law fed back; stage
    changes are diamonds. The box is the given trajectory's (and the Sun's) with a 10 % margin: a
    propagation that leaves it is cut at its edge and its legend entry says so. The legend sits
    below the box, where it covers nothing.
    """
    fig, (ax,) = new_3d_figure(7.0, 7.0)
    p = report.position
    limits = equal_axes_au(ax, np.vstack((p, np.zeros((1, 3)))), margin=0.1)
    ax.plot(p[:, 0], p[:, 1], p[:, 2], ".", ms=3, color="k", label="given samples")
    ax.plot(*p[0], "o", ms=6, color="k", mfc="white", label="start")
    curves = [
        (report.propagation, "-", "tab:blue", "Eq 1, control interpolated in time"),
        (report.law_propagation, "--", "tab:red", "Eq 1, control law fed back"),
    ]
    for prop, style, color, label in curves:
        if prop is None or not len(prop.dense_position):
            continue
        q, cut = _inside_box(prop.dense_position, limits)
        if cut:
            label += " (leaves the box: cut)"
        ax.plot(q[:, 0], q[:, 1], q[:, 2], style, lw=1.2, color=color, label=label)
    starts = stage_change_indices(report.stage)
    if len(starts):
        ax.plot(
            p[starts, 0],
            p[starts, 1],
            p[starts, 2],
            color="tab:green",
            label="stage change",
            **STAGE_CHANGE_MARKER,
        )
    ax.plot([0.0], [0.0], [0.0], "o", ms=10, color="orange", label="Sun")
    verdict = "PASSED" if report.passed else "FAILED"
    ax.set_title(f"Re-propagation of Eq 1: {verdict}")
    fit_height_to_box(fig, limits)
    legend_below(fig, ncols=2)
    finish_3d(fig)
    return fig


def plot_verification_residuals(report: VerificationReport) -> Figure:
    """Residuals of Eq 1 along the path against time, with the thresholds.

    Top: equation-of-motion residual (relative to ``mu/r^2``) and position-velocity residual
    (relative to ``sqrt(mu/r)``). Bottom: position deviation of the re-propagations (AU).
    Stage transitions are dotted vertical lines.
    """
    th = report.thresholds
    fig = new_figure(8.0, 6.5)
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
