"""``sail-nlp validate`` and ``sail-nlp run``: problem files that say what to do (the outer edge).

The file's ``[run]``, ``[family]`` and ``[report]`` tables (:mod:`sail_nlp.app.runfile`) say
whether to evaluate the file's guesses, solve (minimize the flight time, Eq 22) or run a
one-parameter family; this module does it: each member is evaluated or solved (stopped where
asked, :mod:`sail_nlp.app.limits`), verified (:mod:`sail_nlp.verify`), written to its folder
(:mod:`sail_nlp.app.outcome`), and the run's report (:mod:`sail_nlp.app.run_report`) rendered
to Markdown and HTML (:mod:`sail_nlp.app.render`).

The run writes a report directory through :func:`sail_nlp.app.io.staged_directory`, so a re-run
never leaves a mix of old and new files. Exit codes (:mod:`sail_nlp.app.verdict`, the worst
member's): 0 every member converged (or was evaluated) and flies or was not checked; 1 a solve
or evaluation failed; 2 bad input (nothing written); 3 all converged, but the independent
verification (:mod:`sail_nlp.verify`) finds that some do not fly (Eq 1 not satisfied).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sail_nlp.app import verdict
from sail_nlp.app.limits import (
    clock_angle_limit,
    existence_limit,
    raw_with_theta_end,
    trajectory_end,
)
from sail_nlp.app.outcome import CSV_HEADER, MemberOutcome, legend_label, write_member
from sail_nlp.app.progress import ProgressLine
from sail_nlp.app.render import render_html_report, render_markdown_report
from sail_nlp.app.run_report import build_report, family_document, member_line, report_figures
from sail_nlp.app.runfile import (
    FamilySpec,
    ReportSpec,
    RunFile,
    RunSpec,
    apply_quick,
    load_run_file,
    member_problem,
)
from sail_nlp.inputs.errors import InputError
from sail_nlp.inputs.locate import describe_input_error, error_line, key_line_numbers, line_of_key
from sail_nlp.surface.spec import Problem, parse_problem

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = (
    verdict.EXIT_OK,
    verdict.EXIT_SOLVER_FAILED,
    verdict.EXIT_BAD_INPUT,
)


def cmd_validate(args: argparse.Namespace) -> int:
    """``sail-nlp validate FILE``: check a problem file without solving.

    Returns 0 (and prints a one-line summary) if the file is valid, 2 with one line on stderr
    naming the file, the line, the key path and what is wrong otherwise.
    """
    path = str(args.problem)
    try:
        run_file = load_run_file(path, stages=getattr(args, "stages", None))
    except InputError as exc:
        print(f"error: {error_line(path, exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"ok: {path}: {run_file.summary}")
    return EXIT_OK


def _verify(problem: Problem, trajectory: dict[str, Any]) -> Any:
    from sail_nlp import verify

    thresholds = verify.VerificationThresholds.from_mapping(problem.verification, problem.source)
    return verify.verify_trajectory(verify.parse_trajectory(trajectory, problem.source), thresholds)


def run_evaluate(
    problem: Problem, run: RunSpec, label: str = "", value: float | None = None
) -> MemberOutcome:
    """Evaluate the file's guesses (the stage controls and transitions), truncated if asked."""
    from sail_nlp.app.report import evaluation_document
    from sail_nlp.surface.solve import evaluate

    t0 = time.perf_counter()
    file_end = problem.trajectory.theta_end_deg
    end = trajectory_end(problem, run)
    drawn = end.drawn_deg
    target = problem
    if drawn < file_end:
        target = parse_problem(raw_with_theta_end(problem, drawn), problem.source)
    ctl = target.control
    result, design = evaluate(
        target, list(ctl.parameter_guess), list(ctl.transitions_guess_deg) or None
    )
    trajectory = None
    if result.success:
        from sail_nlp.surface.solve import sample_trajectory

        trajectory = sample_trajectory(target, design)
        trajectory = {k: v for k, v in trajectory.items() if not k.startswith("_")}
    verification = _verify(target, trajectory) if (run.verify and trajectory is not None) else None
    doc = evaluation_document(target, result, time.perf_counter() - t0)
    doc["kind"] = "sail_nlp.evaluation/1"
    doc["theta_end_file_deg"] = file_end
    doc["theta_exists_deg"] = end.exists_deg
    doc["theta_clock_limit_deg"] = end.clock_limit_deg
    doc["theta_drawn_deg"] = drawn
    doc["limit_note"] = end.note
    doc["verification"] = verification.summary() if verification is not None else None
    # the two verdicts, as solution.json has them (nothing is optimized: "evaluated")
    flies = None if verification is None else bool(verification.passed)
    doc["outcome"] = verdict.solver_outcome(bool(result.success), evaluated=True)
    doc["physical_verdict"] = verdict.physical_verdict(flies)
    doc["flies"] = flies
    doc["trajectory"] = trajectory
    return MemberOutcome(
        label=label or problem.name,
        value=value,
        problem=target,
        mode="evaluate",
        success=bool(result.success),
        status=result.status,
        message=result.message,
        flight_time_days=result.flight_time_days if result.success else None,
        quadrature_error_days=result.quadrature_error_days,
        stages=[s.to_dict() for s in result.stages],
        document=doc,
        trajectory=trajectory,
        theta_end_file_deg=file_end,
        theta_drawn_deg=drawn,
        theta_exists_deg=end.exists_deg,
        theta_clock_limit_deg=end.clock_limit_deg,
        limit_note=end.note,
        verification=verification,
        wall_time_s=time.perf_counter() - t0,
    )


def run_solve(
    problem: Problem,
    run: RunSpec,
    ipopt_log: Path,
    label: str = "",
    value: float | None = None,
    progress: Callable[[int, int, float | None], None] | None = None,
) -> MemberOutcome:
    """Minimize the flight time (Eq 22), capturing IPOPT's log in ``ipopt_log``."""
    from sail_nlp.app.report import solution_document
    from sail_nlp.surface.solve import solve

    t0 = time.perf_counter()
    ipopt_log.parent.mkdir(parents=True, exist_ok=True)
    result, trajectory = solve(
        problem,
        progress=progress,
        extra_solver_options={"ipopt.output_file": str(ipopt_log), "ipopt.file_print_level": 5},
    )
    verification = _verify(problem, trajectory) if (run.verify and trajectory is not None) else None
    doc = solution_document(
        problem,
        result,
        trajectory,
        time.perf_counter() - t0,
        argv=sys.argv,
        verification=verification.summary() if verification is not None else None,
    )
    ev = result.evaluation
    return MemberOutcome(
        label=label or problem.name,
        value=value,
        problem=problem,
        mode="solve",
        success=bool(result.success),
        status=result.status,
        message=result.message,
        flight_time_days=result.flight_time_days,
        quadrature_error_days=ev.quadrature_error_days if ev else None,
        stages=[s.to_dict() for s in ev.stages] if ev else [],
        document=doc,
        trajectory=doc.get("trajectory"),
        active_bounds=doc["active_bounds"],
        theta_end_file_deg=problem.trajectory.theta_end_deg,
        theta_drawn_deg=problem.trajectory.theta_end_deg,
        verification=verification,
        wall_time_s=time.perf_counter() - t0,
    )


def _member_folder(index: int, family: FamilySpec, value: float) -> str:
    leaf = family.parameter.rsplit(".", 1)[-1]
    text = f"{int(value)}" if family.integer else f"{value:g}".replace("-", "m")
    return f"members/{index:02d}_{leaf}_{text}"


def execute(
    run_file: RunFile, tmp: Path, *, progress: bool | None = None, member_figures: bool = True
) -> list[MemberOutcome]:
    """Evaluate or solve every member of ``run_file`` into the directory ``tmp``.

    ``member_figures=False`` skips the verification figures of family members (``--quick``:
    they are most of a quick run's time; verification.md and .json are still written).
    """
    assert run_file.problem is not None
    run = run_file.run
    outcomes: list[MemberOutcome] = []
    if run_file.family is None:
        line = ProgressLine(f"{run_file.problem.name} multi-start", enabled=progress)
        try:
            if run.mode == "solve":
                outcome = run_solve(run_file.problem, run, tmp / "ipopt.log", progress=line)
            else:
                outcome = run_evaluate(run_file.problem, run)
        finally:
            line.close()
        write_member(outcome, tmp, "", figures=True)
        outcome.folder = ""
        return [outcome]
    fam = run_file.family
    line = ProgressLine(f"{run_file.problem.name} family", enabled=progress)
    best: float | None = None
    try:
        for i, (value, member) in enumerate(run_file.members):
            rel = _member_folder(i, fam, value)
            folder = tmp / rel
            label = legend_label(fam.label, value)
            if fam.member_mode == "solve":
                outcome = run_solve(member, run, folder / "ipopt.log", label=label, value=value)
            else:
                outcome = run_evaluate(member, run, label=label, value=value)
            write_member(outcome, folder, rel, figures=member_figures)
            outcomes.append(outcome)
            if outcome.flight_time_days is not None and outcome.success:
                best = (
                    outcome.flight_time_days
                    if best is None
                    else min(best, outcome.flight_time_days)
                )
            line(i + 1, len(run_file.members), best)
    finally:
        line.close()
    return outcomes


def cmd_run(args: argparse.Namespace) -> int:
    """``sail-nlp run FILE [--out DIR] [--stages N] [--quick]``: do what the file asks and report.

    Prints one line per member with both verdicts (solver outcome, physical verdict) and its
    active bounds. Returns the worst member's exit code (:func:`sail_nlp.app.verdict.exit_code`):
    0 converged and flies (or not checked), 1 a solve or evaluation failed, 3 converged but
    does not fly; 2 for bad input (one line on stderr; nothing written).
    """
    path = str(args.problem)
    quick = bool(getattr(args, "quick", False))
    try:
        run_file = load_run_file(path, stages=getattr(args, "stages", None), quick=quick)
    except InputError as exc:
        print(f"error: {error_line(path, exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if run_file.kind == "exact":
        print(
            f"error: {path}: [exact]: exact-dynamics files are run by `sail-nlp ocp`, not `run`",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    assert run_file.problem is not None
    out = Path(args.out) if getattr(args, "out", None) else Path("runs") / run_file.problem.name
    outcomes = write_run(run_file, out, quick=quick)
    for o in outcomes:
        print(member_line(o))
    print(f"wrote {out / 'report.html'}")
    return verdict.worst_exit_code(verdict.exit_code(o.success, o.verified) for o in outcomes)


def write_run(
    run_file: RunFile, out: Path, *, quick: bool = False, progress: bool | None = None
) -> list[MemberOutcome]:
    """Run ``run_file`` and write its report directory ``out`` (replaced as a whole)."""
    from sail_nlp.app import io

    t0 = time.perf_counter()
    with io.staged_directory(out, inputs=[run_file.source]) as tmp:
        outcomes = execute(run_file, tmp, progress=progress, member_figures=not quick)
        if run_file.family is not None:
            io.write_json(
                tmp / "family.json", family_document(run_file, outcomes, time.perf_counter() - t0)
            )
        figures = report_figures(run_file, outcomes, tmp)
        blocks = build_report(run_file, outcomes, figures, quick)
        title = run_file.report.title or (run_file.problem.name if run_file.problem else "report")
        io.write_text(tmp / "report.md", render_markdown_report(blocks))
        images = {}
        for block in blocks:
            if block[0] == "img":
                images[block[2]] = io.read_bytes(tmp / block[2])
        io.write_text(tmp / "report.html", render_html_report(blocks, title, images))
    return outcomes


# The names this module offered before it was split (issue 10) stay importable from here.
__all__ = [
    "CSV_HEADER",
    "FamilySpec",
    "MemberOutcome",
    "ProgressLine",
    "ReportSpec",
    "RunFile",
    "RunSpec",
    "apply_quick",
    "clock_angle_limit",
    "cmd_run",
    "cmd_validate",
    "describe_input_error",
    "execute",
    "existence_limit",
    "key_line_numbers",
    "legend_label",
    "line_of_key",
    "load_run_file",
    "member_problem",
    "run_evaluate",
    "run_solve",
    "write_run",
]
