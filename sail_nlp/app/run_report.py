"""What ``sail-nlp run`` reports: family.json, the report's blocks and its figures.

The blocks are rendered to report.md and report.html by :mod:`sail_nlp.app.render`; the
figures are drawn by :mod:`sail_nlp.app.plots`. Nothing here writes a file except through
:mod:`sail_nlp.app.io` (the figures).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sail_nlp.app.outcome import MemberOutcome, legend_label
from sail_nlp.app.render import Block
from sail_nlp.app.runfile import FamilySpec, RunFile
from sail_nlp.app.verdict import (
    CONVERGED,
    DOES_NOT_FLY,
    EVALUATED,
    FAILED,
    FLIES,
    NOT_CHECKED,
    flies_word,
    physical_verdict,
)
from sail_nlp.surface.spec import Problem


def _fmt(x: float | None, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}f}"


def _controls_text(outcome: MemberOutcome) -> str:
    parts = []
    for s in outcome.stages:
        if s.get("control") is not None:
            parts.append(f"{s['control']:.6g}")
    return ", ".join(parts) or "-"


def _transitions_text(outcome: MemberOutcome) -> str:
    if len(outcome.stages) < 2:
        return "-"
    return ", ".join(f"{s['theta_start_deg']:.3f}" for s in outcome.stages[1:])


def physical_word(outcome: MemberOutcome) -> str:
    """``flies`` / ``does not fly`` / ``not checked`` (the verification of Eq 1)."""
    return flies_word(outcome.verified if outcome.success else None)


def active_bounds_text(outcome: MemberOutcome) -> str:
    """The member's active bounds, ``; ``-separated (``none`` for a solve without any)."""
    if outcome.mode != "solve" or not outcome.success:
        return "-"
    return "; ".join(b["label"] for b in outcome.active_bounds) or "none"


def member_line(outcome: MemberOutcome) -> str:
    """The command-line line of one member: both verdicts first, then the numbers."""
    o = outcome
    ft = "-" if o.flight_time_days is None else f"{o.flight_time_days:.4f} d"
    line = (
        f"{o.verdicts}: {o.label}: {o.status}, flight time {ft}, drawn to "
        f"{o.theta_drawn_deg:.3f} deg"
    )
    if o.mode == "solve" and o.success:
        line += f"; active bounds: {active_bounds_text(o)}"
    return line


def _problem_summary(problem: Problem, run_file: RunFile, quick: bool) -> list[str]:
    s, t, c = problem.sail, problem.trajectory, problem.control
    surface = problem.surface.describe()
    surf = ", ".join(f"{k} = {v}" for k, v in surface.items() if k != "type")
    items = [
        f"file `{run_file.source}`" + (" at `--quick` resolution" if quick else ""),
        f"surface: {surface['type']} ({surf})",
        f"sail: beta = {s.beta:g}, cone angle {s.cone_angle_deg:g} deg"
        + (" (free)" if s.cone_angle_free else ""),
        f"control law: {c.law}, {c.stages} stage(s); "
        f"theta {t.theta_start_deg:g} -> {t.theta_end_deg:g} deg",
        f"quadrature: {problem.quadrature.nodes_per_stage} Gauss-Legendre nodes per stage",
        f"mode: {run_file.run.mode}"
        + (
            f" over `{run_file.family.parameter}` ({len(run_file.family.values)} values), "
            f"each member: {run_file.family.member_mode}"
            if run_file.family
            else ""
        ),
    ]
    if run_file.report.paper_figures:
        items.append(f"reproduces: {run_file.report.paper_figures} of Garrido & Esguerra (2023)")
    return items


def _results_table(outcomes: Sequence[MemberOutcome], family: FamilySpec | None) -> Block:
    header = [family.label if family else "case", "solver", "flight time [d]", "quad. error [d]"]
    header += [
        "controls",
        "transitions [deg]",
        "theta_dot^2 > 0 up to [deg]",
        "drawn to [deg]",
        "physical verdict",
        "active bounds",
    ]
    rows = []
    for o in outcomes:
        if o.theta_exists_deg is None:
            exists = "not searched" if not o.limit_note else "none"
        else:
            exists = f"{o.theta_exists_deg:.3f}" + (
                " (file end)" if o.theta_exists_deg >= o.theta_end_file_deg else ""
            )
        first = f"{o.value:g}" if o.value is not None else o.label
        if o.folder:
            first = f"[{first}]({o.folder}/solution.json)"
        qe = o.quadrature_error_days
        rows.append(
            [
                first,
                f"{o.outcome} ({o.status})",
                _fmt(o.flight_time_days),
                "-" if qe is None else f"{qe:.1e}",
                _controls_text(o),
                _transitions_text(o),
                exists,
                f"{o.theta_drawn_deg:.3f}",
                physical_word(o),
                active_bounds_text(o),
            ]
        )
    return ("table", header, rows)


def verdict_heading(outcomes: Sequence[MemberOutcome]) -> str:
    """The report's verdict heading, both words: ``Verdict: converged, does not fly``.

    For a family with mixed results the words become counts: ``3 of 4 converged, 1 of 3 fly``.
    """
    n = len(outcomes)
    done = [o for o in outcomes if o.success]
    word = EVALUATED if all(o.mode == "evaluate" for o in outcomes) else CONVERGED
    if len(done) == n:
        solver = word
    elif not done:
        solver = FAILED
    else:
        solver = f"{len(done)} of {n} {word}"
    checked = [o for o in done if o.verified is not None]
    flying = sum(bool(o.verified) for o in checked)
    if not checked:
        physical = NOT_CHECKED
    elif flying == len(checked) == len(done):
        physical = FLIES
    elif flying == 0:
        physical = DOES_NOT_FLY
    else:
        physical = f"{flying} of {len(checked)} fly"
    return f"Verdict: {solver}, {physical}"


def _verdict_text(outcomes: Sequence[MemberOutcome]) -> str:
    """The paragraph under the verdict heading: what each of the two words counts."""
    n = len(outcomes)
    done = [o for o in outcomes if o.success]
    checked = [o for o in done if o.verified is not None]
    flying = sum(bool(o.verified) for o in checked)
    evaluated = all(o.mode == "evaluate" for o in outcomes)
    parts = [
        f"Solver outcome: {len(done)} of {n} trajectories "
        + ("evaluated (Eq 12 at the file's controls)" if evaluated else "converged (IPOPT, Eq 22)")
    ]
    if checked:
        parts.append(
            f"physical verdict, from the independent verification against Eq 1 "
            f"(sail_nlp.verify): {flying} of {len(checked)} fly"
            + (
                "; a trajectory that does not fly is one of the semi-analytic model (Eqs 9-12) "
                "that does not satisfy Eq 1"
                if flying < len(checked)
                else ""
            )
        )
    else:
        parts.append("physical verdict: not checked (no verification against Eq 1)")
    return "; ".join(parts) + "."


def _active_bounds_text(outcomes: Sequence[MemberOutcome]) -> str | None:
    """A warning paragraph when a bound decides an optimum (relaxing it changes the answer)."""
    hits = [o for o in outcomes if o.mode == "solve" and o.success and o.active_bounds]
    if not hits:
        return None
    items = [
        (f"{o.value:g}: " if o.value is not None else "") + active_bounds_text(o) for o in hits
    ]
    return (
        "**Active bounds decide the optimum** (dT/d(bound) is minus IPOPT's multiplier: "
        "relaxing a bound by one unit changes the flight time by about that much): "
        + " | ".join(items)
        + "."
    )


def _failed_checks_text(outcomes: Sequence[MemberOutcome]) -> str | None:
    names: dict[str, int] = {}
    for o in outcomes:
        if o.verification is not None:
            for c in o.verification.failed:
                names[c.name] = names.get(c.name, 0) + 1
    if not names:
        return None
    listed = ", ".join(f"`{k}` ({v})" for k, v in sorted(names.items(), key=lambda kv: -kv[1]))
    return (
        "Failed verification checks (number of trajectories): "
        + listed
        + ". The semi-analytic trajectory (Eqs 9-12) is re-integrated with Eq 1 from its own "
        "initial state; see each member's verification.md for the numbers."
    )


def report_figures(
    run_file: RunFile, outcomes: Sequence[MemberOutcome], tmp: Path
) -> list[tuple[str, str]]:
    """Draw the report's figures into ``tmp/figures``; returns (caption, relative path)."""
    from sail_nlp.app import io, plots

    made: list[tuple[str, str]] = []
    drawn = [o for o in outcomes if o.trajectory is not None]
    if not drawn:
        return made
    fam = run_file.family
    labels = [legend_label(fam.label, o.value) if fam else o.label for o in drawn]
    trajs = [o.trajectory for o in drawn]
    title = run_file.report.title or (run_file.problem.name if run_file.problem else "")

    def save(fig: Any, name: str, caption: str) -> None:
        io.save_figure(fig, tmp / "figures" / name)
        made.append((caption, f"figures/{name}"))

    save(
        plots.plot_trajectories_3d(
            trajs, labels, title=title, draw_surface=run_file.report.draw_surface
        ),
        "trajectories_3d.png",
        "Trajectories on the constraint surface (translucent), the Sun at the origin; "
        "start: circle, end: square.",
    )
    if fam is not None and len(drawn) > 1:
        values = [o.value for o in outcomes]
        times = [o.flight_time_days for o in outcomes]
        exists = (
            [o.theta_drawn_deg for o in outcomes]
            if any(o.theta_drawn_deg < o.theta_end_file_deg for o in outcomes)
            else None
        )
        save(
            plots.plot_family_flight_time(
                values, times, fam.label, parameter=fam.parameter, theta_end_deg=exists, title=title
            ),
            "family_flight_time.png",
            "Flight time against the family parameter"
            + (" (and the polar angle where each drawn trajectory ends)" if exists else "")
            + ".",
        )
    save(
        plots.plot_coordinates(trajs, labels, title=title),
        "coordinates.png",
        "r, theta and phi against time; stage transitions dashed.",
    )
    if run_file.report.velocity_profiles:
        save(
            plots.plot_velocity_profiles(trajs, labels, title=title),
            "velocity_profiles.png",
            "Velocity components r_dot, r theta_dot and r phi_dot sin(theta) against theta, "
            "transitions dashed (as the paper's Fig 7).",
        )
        if len(drawn) > 1:
            save(
                plots.plot_velocity_components(trajs, labels, title=title),
                "velocity_components.png",
                "Each velocity component for all trajectories (as the paper's Fig 8).",
            )
    return made


def family_document(
    run_file: RunFile, outcomes: Sequence[MemberOutcome], wall: float
) -> dict[str, Any]:
    """Content of family.json: one entry per member with its numbers and folder."""
    from sail_nlp.app.report import package_versions

    fam = run_file.family
    assert fam is not None
    return {
        "kind": "sail_nlp.family/1",
        "file": run_file.source,
        "parameter": fam.parameter,
        "label": fam.label,
        "member_mode": fam.member_mode,
        "success": all(o.success for o in outcomes),
        "verification_passed": all(o.verified is not False for o in outcomes),
        "verdict": verdict_heading(outcomes),
        "members": [
            {
                "value": o.value,
                "folder": o.folder,
                "outcome": o.outcome,
                "physical_verdict": physical_verdict(o.verified if o.success else None),
                "flies": o.verified if o.success else None,
                "active_bounds": o.active_bounds,
                "success": o.success,
                "status": o.status,
                "message": o.message,
                "flight_time_days": o.flight_time_days,
                "quadrature_error_days": o.quadrature_error_days,
                "stages": o.stages,
                "theta_end_file_deg": o.theta_end_file_deg,
                "theta_exists_deg": o.theta_exists_deg,
                "theta_clock_limit_deg": o.theta_clock_limit_deg,
                "theta_drawn_deg": o.theta_drawn_deg,
                "limit_note": o.limit_note,
                "verification_passed": o.verified,
                "wall_time_s": o.wall_time_s,
            }
            for o in outcomes
        ],
        "wall_time_s": wall,
        "versions": package_versions(),
        "command": list(sys.argv),
    }


def build_report(
    run_file: RunFile,
    outcomes: Sequence[MemberOutcome],
    figures: Sequence[tuple[str, str]],
    quick: bool,
) -> list[Block]:
    """The report's blocks: problem summary, verdict and results table first, then figures."""
    assert run_file.problem is not None
    problem = run_file.problem
    title = run_file.report.title or problem.name
    blocks: list[Block] = [("h1", title)]
    if problem.description:
        blocks.append(("p", problem.description))
    blocks.append(("h2", verdict_heading(outcomes)))
    blocks.append(("p", _verdict_text(outcomes)))
    bounds = _active_bounds_text(outcomes)
    if bounds:
        blocks.append(("p", bounds))
    blocks.append(("list", _problem_summary(problem, run_file, quick)))
    blocks.append(("h2", "Results"))
    blocks.append(_results_table(outcomes, run_file.family))
    notes = [
        f"{o.value:g}: {o.limit_note}" if o.value is not None else o.limit_note
        for o in outcomes
        if o.limit_note
    ]
    if notes:
        blocks.append(("p", "Where the trajectories end:"))
        blocks.append(("list", notes))
    failed = _failed_checks_text(outcomes)
    if failed:
        blocks.append(("p", failed))
    blocks.append(("p", "Files:"))
    blocks.append(("list", _file_links(outcomes)))
    if figures:
        blocks.append(("h2", "Figures"))
        for caption, rel in figures:
            blocks.append(("img", caption, rel))
    if (
        run_file.family is None
        and len(outcomes) == 1
        and outcomes[0].verification is not None
        and outcomes[0].files.get("verification")
    ):
        blocks += _verification_section(outcomes[0].verification)
    return blocks


def _file_links(outcomes: Sequence[MemberOutcome]) -> list[str]:
    """One line per member linking its files (paths relative to the report)."""
    links = []
    for o in outcomes:
        prefix = f"{o.folder}/" if o.folder else ""
        name = f"{o.value:g}" if o.value is not None else o.label
        items = [f"[{k}]({prefix}{v})" for k, v in o.files.items()]
        links.append(f"{name}: " + ", ".join(items))
    return links


def _verification_section(v: Any) -> list[Block]:
    """A single trajectory's verification verdict and figures (written by its member)."""
    blocks: list[Block] = [("h2", f"Verification: {flies_word(bool(v.passed))}")]
    failed = "" if v.passed else f"; {len(v.failed)} check(s) fail"
    blocks.append(
        (
            "p",
            f"Physical verdict: **{physical_verdict(bool(v.passed))}**{failed}; "
            "details in [verification.md](verification.md).",
        )
    )
    for name in ("verification_3d.png", "verification_residuals.png"):
        blocks.append(("img", f"Verification: {name[:-4].replace('_', ' ')}", f"figures/{name}"))
    return blocks


__all__ = [
    "active_bounds_text",
    "build_report",
    "family_document",
    "member_line",
    "physical_word",
    "report_figures",
    "verdict_heading",
]
