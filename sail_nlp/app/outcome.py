"""One evaluated or solved trajectory of a run: its outcome, its label and its files.

A run (:mod:`sail_nlp.app.run`) has one member; a family one per value. Each member's folder
holds solution.json, trajectory.csv, verification.json/.md and (optionally) the verification
figures, written through :mod:`sail_nlp.app.io`.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sail_nlp.app.verdict import both_words, solver_outcome
from sail_nlp.surface.spec import Problem

CSV_HEADER = [
    "stage",
    "time_days",
    "theta_deg",
    "phi_deg",
    "r_au",
    "x",
    "y",
    "z",
    "vx",
    "vy",
    "vz",
    "nx",
    "ny",
    "nz",
]


@dataclass
class MemberOutcome:
    """What one evaluation or solve produced (a run has one; a family one per value)."""

    label: str
    value: float | None
    problem: Problem
    mode: str
    success: bool
    status: str
    message: str
    flight_time_days: float | None
    quadrature_error_days: float | None
    stages: list[dict[str, Any]]
    document: dict[str, Any]
    trajectory: dict[str, Any] | None
    theta_end_file_deg: float
    theta_drawn_deg: float
    theta_exists_deg: float | None = None  # largest theta_end with theta_dot^2 > 0 (Eq 9)
    theta_clock_limit_deg: float | None = None  # where delta = k theta reaches 180 deg
    limit_note: str = ""
    verification: Any = None
    wall_time_s: float = 0.0
    folder: str = ""
    files: dict[str, str] = field(default_factory=dict)
    #: solve mode: the bounds active at the optimum (solution.json's ``active_bounds``)
    active_bounds: list[dict[str, Any]] = field(default_factory=list)

    @property
    def verified(self) -> bool | None:
        """The physical verdict: True flies, False does not fly, None not checked."""
        return None if self.verification is None else bool(self.verification.passed)

    @property
    def outcome(self) -> str:
        """The solver outcome: ``converged`` / ``evaluated`` / ``failed``."""
        return solver_outcome(self.success, evaluated=self.mode == "evaluate")

    @property
    def verdicts(self) -> str:
        """Both words: ``converged, does not fly``."""
        return both_words(self.success, self.verified, evaluated=self.mode == "evaluate")


def trajectory_rows(trajectory: Mapping[str, Any]) -> list[list[Any]]:
    """Rows of trajectory.csv (long format, one per sample; columns :data:`CSV_HEADER`)."""
    pos = np.asarray(trajectory["position"], dtype=float)
    vel = np.asarray(trajectory["velocity"], dtype=float)
    nrm = np.asarray(trajectory["sail_normal"], dtype=float)
    theta = np.degrees(np.asarray(trajectory["theta"], dtype=float))
    phi = np.degrees(np.asarray(trajectory["phi"], dtype=float))
    r = np.linalg.norm(pos, axis=1)
    rows = []
    for i, stage in enumerate(trajectory["stage"]):
        rows.append(
            [
                int(stage),
                f"{trajectory['time'][i]:.12g}",
                f"{theta[i]:.12g}",
                f"{phi[i]:.12g}",
                f"{r[i]:.12g}",
            ]
            + [f"{v:.12g}" for v in (*pos[i], *vel[i], *nrm[i])]
        )
    return rows


def write_member(outcome: MemberOutcome, folder: Path, rel: str, figures: bool) -> None:
    """solution.json, verification.json/.md, trajectory.csv and the member's figures."""
    from sail_nlp.app import io, plots

    outcome.folder = rel
    files: dict[str, str] = {}
    io.write_json(folder / "solution.json", outcome.document)
    files["solution"] = "solution.json"
    if (folder / "ipopt.log").exists():
        files["ipopt_log"] = "ipopt.log"
    if outcome.trajectory is not None:
        io.write_csv(folder / "trajectory.csv", CSV_HEADER, trajectory_rows(outcome.trajectory))
        files["trajectory_csv"] = "trajectory.csv"
    if outcome.verification is not None:
        from sail_nlp.verify import render_markdown

        report = outcome.verification
        names = {}
        if figures:
            for name, make in (
                ("verification_3d.png", plots.plot_verification_3d),
                ("verification_residuals.png", plots.plot_verification_residuals),
            ):
                io.save_figure(make(report), folder / "figures" / name)
                names[name] = f"figures/{name}"
        io.write_json(folder / "verification.json", report.to_dict())
        io.write_text(folder / "verification.md", render_markdown(report, names))
        files["verification"] = "verification.md"
    outcome.files = files


def legend_label(parameter_label: str, value: float | None) -> str:
    """``"delta_0 [deg]"`` and 15 -> ``"delta_0 = 15 deg"``; ``"k"`` and 2 -> ``"k = 2"``."""
    if value is None:
        return parameter_label
    m = re.fullmatch(r"(.*?)\s*\[([^\]]*)\]\s*", parameter_label)
    if m:
        return f"{m.group(1)} = {value:g} {m.group(2)}"
    return f"{parameter_label} = {value:g}"


__all__ = [
    "CSV_HEADER",
    "MemberOutcome",
    "legend_label",
    "trajectory_rows",
    "write_member",
]
