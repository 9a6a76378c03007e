"""``sail-nlp validate`` and ``sail-nlp run``: problem files that say what to do (the outer edge).

A problem file (docs/problem-files.md) may carry three tables that
:func:`sail_nlp.surface.spec.parse_problem` lets through untouched and this module validates:

- ``[run]``: what ``sail-nlp run`` does: ``mode = "evaluate"`` (the file's guesses as the stage
  controls), ``"solve"`` (minimize the flight time, Eq 22) or ``"family"`` (a one-parameter
  family, each member evaluated or solved), and whether to verify and where to stop a trajectory
  that ceases to exist (theta_dot^2 -> 0, Eq 9).
- ``[family]``: ONE parameter, given as a dotted key path into the file
  (``parameter = "control.clock_angle_guess_deg"``), and its ``values`` (a list, or
  ``start``/``stop``/``count``). Each member is the file with that key replaced, validated by
  :func:`~sail_nlp.surface.spec.parse_problem` like any file.
- ``[report]``: title and which figures to draw.

The run writes a report directory through :func:`sail_nlp.app.io.staged_directory`, so a re-run
never leaves a mix of old and new files. Exit codes: 0 success; 1 a solve or evaluation failed,
or the independent verification (:mod:`sail_nlp.verify`) failed; 2 bad input (nothing written).
"""

from __future__ import annotations

import argparse
import base64
import copy
import difflib
import html
import itertools
import math
import re
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from sail_nlp.inputs.errors import InputError
from sail_nlp.inputs.locate import (
    describe_input_error,
    error_line,
    key_line_numbers,
    line_of_key,
    lookup,
)
from sail_nlp.surface.spec import Problem, _Table, parse_problem

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

RUN_MODES = ("evaluate", "family", "solve")
MEMBER_MODES = ("evaluate", "solve")

#: Resolution of ``--quick`` (smoke runs and tests): at most these many nodes and samples.
QUICK_NODES = 16
QUICK_SAMPLES = 40
QUICK_MAX_STEP_DEG = 3.0
QUICK_EXISTENCE_NODES = 40
QUICK_EXISTENCE_TOL_DEG = 0.05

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


# --- the [run], [family] and [report] tables --------------------------------------------------


@dataclass(frozen=True)
class RunSpec:
    """The ``[run]`` table: what ``sail-nlp run`` does with the file."""

    mode: str = "solve"
    #: Verify every trajectory against Eq 1 (sail_nlp.verify).
    verify: bool = True
    #: Evaluate mode: if the trajectory does not exist up to ``trajectory.theta_end_deg``
    #: (theta_dot^2 <= 0), find the largest theta_end for which it does (bisection).
    find_existence_limit: bool = False
    #: Periodic law (Eq 20): also stop where the clock angle delta = k theta reaches 180 deg.
    stop_at_clock_angle_limit: bool = False
    existence_tol_deg: float = 0.01
    #: Gauss-Legendre nodes of the existence test (q > 0 is checked at the nodes only).
    existence_nodes: int = 120
    #: The drawn trajectory ends this far before the existence limit (Eq 12's integrand grows
    #: like 1/sqrt(theta_limit - theta) there, which the quadrature does not resolve).
    end_margin_deg: float = 0.5


@dataclass(frozen=True)
class FamilySpec:
    """The ``[family]`` table: one parameter (a dotted key path into the file) and its values."""

    parameter: str
    values: tuple[float, ...]
    label: str
    member_mode: str = "evaluate"
    integer: bool = False


@dataclass(frozen=True)
class ReportSpec:
    """The ``[report]`` table."""

    title: str = ""
    #: Velocity components against theta (paper Figs 7 and 8).
    velocity_profiles: bool = True
    #: Which paper figure(s) this file reproduces, e.g. "Fig 3" (shown in the report).
    paper_figures: str = ""
    #: Draw the constraint surface under the 3D trajectories.
    draw_surface: bool = True


@dataclass(frozen=True)
class RunFile:
    """A validated problem file, with what ``sail-nlp run`` should do with it."""

    source: str
    kind: str  # "problem", "exact" or "sweep"
    problem: Problem | None
    run: RunSpec
    family: FamilySpec | None
    report: ReportSpec
    members: tuple[tuple[float, Problem], ...] = ()
    summary: str = ""


def _parse_run(raw: Any, source: str, quick: bool) -> RunSpec:
    t = _Table(raw, "run", source)
    mode = t.string("mode", "solve", choices=RUN_MODES)
    spec = RunSpec(
        mode=mode,
        verify=t.boolean("verify", True),
        find_existence_limit=t.boolean("find_existence_limit", False),
        stop_at_clock_angle_limit=t.boolean("stop_at_clock_angle_limit", False),
        existence_tol_deg=t.number("existence_tol_deg", 0.01, gt=0.0, le=10.0),
        existence_nodes=t.integer("existence_nodes", 120, ge=4),
        end_margin_deg=t.number("end_margin_deg", 0.5, ge=0.0, le=30.0),
    )
    t.done()
    if quick:
        spec = replace(
            spec,
            existence_tol_deg=max(spec.existence_tol_deg, QUICK_EXISTENCE_TOL_DEG),
            existence_nodes=min(spec.existence_nodes, QUICK_EXISTENCE_NODES),
        )
    return spec


def _parse_report(raw: Any, source: str) -> ReportSpec:
    t = _Table(raw, "report", source)
    spec = ReportSpec(
        title=t.string("title", ""),
        velocity_profiles=t.boolean("velocity_profiles", True),
        paper_figures=t.string("paper_figures", ""),
        draw_surface=t.boolean("draw_surface", True),
    )
    t.done()
    return spec


def _parse_family(raw: Any, source: str, base: Mapping[str, Any]) -> FamilySpec:
    t = _Table(raw, "family", source, required=True)
    parameter = t.string("parameter")
    parts = parameter.split(".")
    if len(parts) < 2 or not all(parts):
        raise t.error(
            "parameter", f"must be a dotted key path like 'control.k_guess', got {parameter!r}"
        )
    if parts[0] in ("run", "family", "report", "sweep"):
        raise t.error("parameter", f"cannot vary the [{parts[0]}] table")
    parent_found, parent = lookup(base, ".".join(parts[:-1]))
    if not parent_found or not isinstance(parent, Mapping):
        tables = sorted(k for k, v in base.items() if isinstance(v, Mapping))
        hint = difflib.get_close_matches(parts[0], tables, n=1)
        extra = f" (did you mean {hint[0]!r}?)" if hint else ""
        raise t.error(
            "parameter", f"{parameter!r}: no table [{'.'.join(parts[:-1])}] in the file{extra}"
        )
    if parts[-1] not in parent:
        hint = difflib.get_close_matches(parts[-1], sorted(parent), n=1)
        if hint:
            raise t.error(
                "parameter",
                f"{parameter!r}: no key {parts[-1]!r} in [{'.'.join(parts[:-1])}] "
                f"(did you mean {'.'.join([*parts[:-1], hint[0]])!r}?)",
            )
    current = parent.get(parts[-1])
    integer = parameter == "control.stages" or (
        isinstance(current, int) and not isinstance(current, bool)
    )
    if t.has("values"):
        for name in ("start", "stop", "count"):
            if t.has(name):
                raise t.error(name, "give either values or start/stop/count, not both")
        values = t.numbers("values")
        if not values:
            raise t.error("values", "must not be empty")
    else:
        if not (t.has("start") and t.has("stop")):
            raise t.error("values", "missing (a list of values, or start, stop and count)")
        start = t.number("start")
        stop = t.number("stop")
        count = t.integer("count", 5, ge=2)
        values = tuple(float(v) for v in np.linspace(start, stop, count))
    if integer:
        for i, v in enumerate(values):
            if v != round(v):
                raise t.error("values", f"item {i}: {parameter} takes integers, got {v:g}")
        values = tuple(float(round(v)) for v in values)
    label = t.string("label", parameter)
    member_mode = t.string("member_mode", "evaluate", choices=MEMBER_MODES)
    t.done()
    return FamilySpec(parameter, tuple(values), label, member_mode, integer)


def apply_quick(raw: Mapping[str, Any]) -> dict[str, Any]:
    """The file at ``--quick`` resolution: fewer nodes and samples, no multi-start."""
    out = copy.deepcopy(dict(raw))
    quad = out.setdefault("quadrature", {})
    if isinstance(quad, dict):
        quad["nodes_per_stage"] = min(int(quad.get("nodes_per_stage", 40)), QUICK_NODES)
    traj = out.get("trajectory")
    if isinstance(traj, dict):
        traj["samples_per_stage"] = min(int(traj.get("samples_per_stage", 200)), QUICK_SAMPLES)
        traj["max_step_deg"] = max(float(traj.get("max_step_deg", 1.0)), QUICK_MAX_STEP_DEG)
    opt = out.get("optimization")
    if isinstance(opt, dict):
        opt["random_starts"] = 0
        opt.pop("start", None)
    return out


def member_problem(
    raw: Mapping[str, Any], source: str, parameter: str, value: float, integer: bool
) -> Problem:
    """The family member with ``parameter`` (dotted key path) set to ``value``, fully validated.

    ``control.stages`` goes through :meth:`~sail_nlp.surface.spec.Problem.with_stages`, which also
    re-derives the per-stage guesses.
    """
    number: float | int = int(value) if integer else float(value)
    if parameter == "control.stages":
        return parse_problem(raw, source).with_stages(int(number))
    edited = copy.deepcopy(dict(raw))
    node = edited
    *parents, leaf = parameter.split(".")
    for part in parents:
        node = node[part]
    node[leaf] = number
    return parse_problem(edited, source)


def load_run_file(path: str, *, stages: int | None = None, quick: bool = False) -> RunFile:
    """Read and validate a problem file and its ``[run]``/``[family]``/``[report]`` tables.

    Accepts ordinary problem files, exact-dynamics files (an ``[exact]`` table, validated by
    :func:`sail_nlp.exact.config_from_mapping`) and sweep files (a ``[sweep]`` table, validated
    by ``sail_nlp.app.sweep.validate_sweep`` when that exists).

    Raises
    ------
    InputError
        Naming the file and the key path of the first problem found.
    """
    from sail_nlp.app import io

    raw = io.read_toml(path)
    if "exact" in raw:
        from sail_nlp.exact import config_from_mapping
        from sail_nlp.verify import VerificationThresholds

        other = sorted(set(raw) - {"exact", "verification"})
        if other:
            raise InputError(
                path,
                other[0],
                "unknown table in an exact-dynamics file ([exact] and [verification] only)",
            )
        VerificationThresholds.from_mapping(raw.get("verification"), path)
        config = config_from_mapping(raw, path)
        name = getattr(config, "name", "")
        return RunFile(
            path,
            "exact",
            None,
            RunSpec(),
            None,
            ReportSpec(),
            summary=f"exact-dynamics problem {name!r}",
        )
    if quick:
        raw = apply_quick(raw)
    if stages is not None and stages < 1:
        raise InputError(path, "--stages", f"must be >= 1, got {stages}")
    problem = parse_problem(raw, path)
    if stages is not None:
        problem = problem.with_stages(stages)
    from sail_nlp.verify import VerificationThresholds

    VerificationThresholds.from_mapping(problem.verification, path)
    run = _parse_run(raw.get("run"), path, quick)
    report = _parse_report(raw.get("report"), path)
    kind = "problem"
    if "sweep" in raw:
        kind = "sweep"
        _validate_sweep(raw, path)
    family = None
    members: list[tuple[float, Problem]] = []
    if run.mode == "family" or "family" in raw:
        if "family" not in raw:
            raise InputError(path, "family", "missing table ([run] mode = 'family' needs it)")
        if run.mode != "family":
            raise InputError(
                path,
                "run.mode",
                f"is {run.mode!r} but the file has a [family] table (use 'family')",
            )
        family = _parse_family(raw["family"], path, raw)
        for i, value in enumerate(family.values):
            try:
                member = member_problem(raw, path, family.parameter, value, family.integer)
                if stages is not None and family.parameter != "control.stages":
                    member = member.with_stages(stages)
            except InputError as exc:
                raise InputError(
                    path,
                    f"family.values[{i}]",
                    f"{family.parameter} = {value:g}: {exc.key}: {exc.message}",
                ) from None
            members.append((value, member))
    law = problem.control.law
    what = f"family of {len(members)} over {family.parameter}" if family else run.mode
    summary = (
        f"{problem.name}: {what}; {problem.control.stages} stage(s), law {law}, "
        f"theta {problem.trajectory.theta_start_deg:g} -> {problem.trajectory.theta_end_deg:g} deg"
    )
    return RunFile(path, kind, problem, run, family, report, tuple(members), summary)


def _validate_sweep(raw: Mapping[str, Any], source: str) -> None:
    table = raw.get("sweep")
    try:
        from sail_nlp.app import sweep  # written by another engineer; may not exist yet
    except ImportError:
        sweep = None
    if sweep is not None and hasattr(sweep, "validate_sweep"):
        sweep.validate_sweep(raw, source)
    elif not isinstance(table, Mapping):
        raise InputError(source, "sweep", f"must be a table, got {type(table).__name__}")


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


# --- progress ---------------------------------------------------------------------------------


class ProgressLine:
    """A one-line progress indicator on stderr (only when stderr is a terminal)."""

    def __init__(self, what: str, *, enabled: bool | None = None) -> None:
        self.what = what
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.t0 = time.perf_counter()
        self.shown = False

    def __call__(self, done: int, total: int, best_days: float | None) -> None:
        if not self.enabled:
            return
        best = "-" if best_days is None else f"{best_days:.4f} d"
        elapsed = time.perf_counter() - self.t0
        sys.stderr.write(f"\r{self.what}: {done}/{total}, {elapsed:6.1f} s, best {best}   ")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.enabled and self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


# --- running one member -----------------------------------------------------------------------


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

    @property
    def verified(self) -> bool | None:
        return None if self.verification is None else bool(self.verification.passed)


def _raw_with_theta_end(
    problem: Problem, theta_end: float, nodes: int | None = None
) -> dict[str, Any]:
    raw = copy.deepcopy(dict(problem.raw))
    raw["trajectory"]["theta_end_deg"] = float(theta_end)
    if nodes is not None:
        raw.setdefault("quadrature", {})["nodes_per_stage"] = int(nodes)
        raw["quadrature"]["error_estimate"] = False
    return raw


def _exists_to(problem: Problem, theta_end: float, nodes: int | None = None) -> bool:
    """Whether the file's controls give a real theta_dot (Eq 9) all the way to theta_end.

    Uses :func:`sail_nlp.surface.solve.evaluate`, which checks theta_dot^2 > 0 between the
    quadrature nodes too (past the last node, where the limit usually lies), not only at the nodes.
    """
    from sail_nlp.surface import solve

    try:
        trial = parse_problem(_raw_with_theta_end(problem, theta_end, nodes), problem.source)
    except InputError:
        return False
    ctl = trial.control
    result, _ = solve.evaluate(
        trial, list(ctl.parameter_guess), list(ctl.transitions_guess_deg) or None
    )
    return bool(result.success)


def _failed_evaluation(problem: Problem, why: str) -> Any:
    from sail_nlp.surface.results import EvaluationResult

    return EvaluationResult(
        success=False,
        status="Trajectory_Does_Not_Exist",
        message="theta_dot^2 <= 0 between the quadrature nodes (Eq 9): " + why,
        flight_time_days=float("nan"),
        stages=(),
        cone_angle_deg=problem.sail.cone_angle_deg,
        quadrature_error_days=None,
        nodes_per_stage=problem.quadrature.nodes_per_stage,
    )


def existence_limit(problem: Problem, tol_deg: float, nodes: int) -> tuple[float | None, bool]:
    """Largest theta_end (deg) up to which the file's controls give theta_dot^2 > 0 (Eq 9).

    Bisection on ``trajectory.theta_end_deg`` with ``nodes`` Gauss-Legendre nodes per stage
    (theta_dot^2 is checked on the nodes and between them). Returns the limit and
    whether the trajectory exists on the whole range of the file (then the limit is its end).
    None if it does not exist even just after the start.
    """
    traj = problem.trajectory
    hi = traj.theta_end_deg
    if _exists_to(problem, hi, nodes):
        return hi, True
    first = max(
        traj.phi_reference_deg,
        *(problem.control.transitions_guess_deg or (traj.theta_start_deg,)),
    )
    lo = first + max(1e-3 * (hi - first), 1e-3)
    if not _exists_to(problem, lo, nodes):
        return None, False
    while hi - lo > tol_deg:
        mid = 0.5 * (lo + hi)
        if _exists_to(problem, mid, nodes):
            lo = mid
        else:
            hi = mid
    return lo, False


def clock_angle_limit(problem: Problem) -> float | None:
    """First theta (deg) where the clock angle of Eq 20 leaves (-180, 180] deg, or None.

    The paper reads Eq 20 as delta = k theta (Section 3.3: "for k larger than 1 there is a
    critical value of theta for which the upper limit of the clock angle is reached"), so stage
    i reaches 180 deg at theta = 180 deg / k_i if that lies inside the stage.
    """
    if problem.control.law != "periodic":
        return None
    ctl = problem.control
    edges = (
        problem.trajectory.theta_start_deg,
        *ctl.transitions_guess_deg,
        problem.trajectory.theta_end_deg,
    )
    if len(edges) != ctl.stages + 1:
        edges = tuple(np.linspace(edges[0], edges[-1], ctl.stages + 1))
    for k, (a, b) in zip(ctl.parameter_guess, itertools.pairwise(edges)):
        if k > 0 and a <= 180.0 / k < b:
            return 180.0 / k
    return None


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
    exists_deg: float | None = None
    clock_deg: float | None = None
    notes: list[str] = []
    drawn = file_end
    if run.find_existence_limit:
        exists_deg, whole = existence_limit(problem, run.existence_tol_deg, run.existence_nodes)
        if exists_deg is None:
            notes.append("theta_dot^2 <= 0 right after the start: the trajectory does not exist")
        elif not whole:
            drawn = max(
                exists_deg - run.end_margin_deg, problem.trajectory.phi_reference_deg + 1e-3
            )
            notes.append(
                f"theta_dot^2 -> 0 (Eq 9) at theta = {exists_deg:.3f} deg "
                f"(bisection to {run.existence_tol_deg:g} deg, {run.existence_nodes} nodes); "
                f"drawn to {drawn:.3f} deg"
            )
    if run.stop_at_clock_angle_limit:
        clock_deg = clock_angle_limit(problem)
        if clock_deg is not None and clock_deg < drawn:
            drawn = clock_deg
            notes.append(
                f"clock angle delta = k theta reaches 180 deg at theta = {clock_deg:.3f} deg; "
                "drawn to there"
            )
    target = problem
    if drawn < file_end:
        target = parse_problem(_raw_with_theta_end(problem, drawn), problem.source)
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
    doc["theta_exists_deg"] = exists_deg
    doc["theta_clock_limit_deg"] = clock_deg
    doc["theta_drawn_deg"] = drawn
    doc["limit_note"] = "; ".join(notes)
    doc["verification"] = verification.summary() if verification is not None else None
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
        theta_exists_deg=exists_deg,
        theta_clock_limit_deg=clock_deg,
        limit_note="; ".join(notes),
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
        theta_end_file_deg=problem.trajectory.theta_end_deg,
        theta_drawn_deg=problem.trajectory.theta_end_deg,
        verification=verification,
        wall_time_s=time.perf_counter() - t0,
    )


# --- files of one member ----------------------------------------------------------------------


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


def _write_member(outcome: MemberOutcome, folder: Path, rel: str, figures: bool) -> None:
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


# --- the report ---------------------------------------------------------------------------------


Block = tuple[Any, ...]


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


def _verdict(outcome: MemberOutcome) -> str:
    if outcome.verification is None:
        return "not run"
    return "passed" if outcome.verification.passed else "FAILED"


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
    header = [family.label if family else "case", "status", "flight time [d]", "quad. error [d]"]
    header += [
        "controls",
        "transitions [deg]",
        "theta_dot^2 > 0 up to [deg]",
        "drawn to [deg]",
        "verification",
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
                o.status,
                _fmt(o.flight_time_days),
                "-" if qe is None else f"{qe:.1e}",
                _controls_text(o),
                _transitions_text(o),
                exists,
                f"{o.theta_drawn_deg:.3f}",
                _verdict(o),
            ]
        )
    return ("table", header, rows)


def _verdict_text(outcomes: Sequence[MemberOutcome]) -> str:
    n = len(outcomes)
    ok = sum(o.success for o in outcomes)
    verified = [o for o in outcomes if o.verification is not None]
    passed = sum(bool(o.verification.passed) for o in verified)
    parts = [f"**{'OK' if ok == n else 'FAILED'}**: {ok} of {n} trajectories evaluated or solved"]
    if verified:
        word = "PASSED" if passed == len(verified) else "FAILED"
        parts.append(
            f"**verification against Eq 1: {word}** ({passed} of {len(verified)} pass the "
            "independent re-integration of Eq 1, sail_nlp.verify)"
        )
    else:
        parts.append("verification not run")
    return "; ".join(parts) + "."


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


def render_markdown_report(blocks: Sequence[Block]) -> str:
    """Markdown text of a report made of blocks (h1/h2/p/list/table/img)."""
    out: list[str] = []
    for block in blocks:
        kind = block[0]
        if kind == "h1":
            out += [f"# {block[1]}", ""]
        elif kind == "h2":
            out += [f"## {block[1]}", ""]
        elif kind == "p":
            out += [block[1], ""]
        elif kind == "list":
            out += [f"- {item}" for item in block[1]] + [""]
        elif kind == "table":
            header, rows = block[1], block[2]
            out.append("| " + " | ".join(header) + " |")
            out.append("|" + "---|" * len(header))
            out += [
                "| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows
            ]
            out.append("")
        elif kind == "img":
            out += [f"![{block[1]}]({block[2]})", "", f"*{block[1]}*", ""]
    return "\n".join(out)


def _inline_html(text: str) -> str:
    text = html.escape(text, quote=False)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    text = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", text)
    text = re.sub(
        r"\[([^\]]+)\]\(([^)]+)\)",
        lambda m: f'<a href="{html.escape(m.group(2))}">{m.group(1)}</a>',
        text,
    )
    return re.sub(r"\*([^*]+)\*", r"<em>\1</em>", text)


_CSS = (
    "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
    "color:#222;line-height:1.45}table{border-collapse:collapse;font-size:0.9em;margin:1em 0}"
    "td,th{border:1px solid #ccc;padding:3px 7px;text-align:left}th{background:#f2f2f2}"
    "figure{margin:1.5em 0}img{max-width:100%}figcaption{font-style:italic;color:#555}"
    "code{background:#f5f5f5;padding:0 3px}"
)


def render_html_report(blocks: Sequence[Block], title: str, images: Mapping[str, bytes]) -> str:
    """Single-file HTML report: the figures embedded as base64 PNG (``images`` by path)."""
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
    ]
    for block in blocks:
        kind = block[0]
        if kind in ("h1", "h2"):
            out.append(f"<{kind}>{_inline_html(block[1])}</{kind}>")
        elif kind == "p":
            out.append(f"<p>{_inline_html(block[1])}</p>")
        elif kind == "list":
            out.append("<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in block[1]) + "</ul>")
        elif kind == "table":
            head = "".join(f"<th>{_inline_html(h)}</th>" for h in block[1])
            body = "".join(
                "<tr>" + "".join(f"<td>{_inline_html(str(c))}</td>" for c in row) + "</tr>"
                for row in block[2]
            )
            out.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        elif kind == "img":
            data = base64.b64encode(images[block[2]]).decode("ascii")
            out.append(
                f'<figure><img alt="{html.escape(block[1])}" src="data:image/png;base64,{data}">'
                f"<figcaption>{_inline_html(block[1])}</figcaption></figure>"
            )
    out.append("</body></html>")
    return "\n".join(out) + "\n"


# --- figures ------------------------------------------------------------------------------------


def _figures(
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
                values, times, fam.label, theta_end_deg=exists, title=title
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


# --- cmd_run ------------------------------------------------------------------------------------


def legend_label(parameter_label: str, value: float | None) -> str:
    """``"delta_0 [deg]"`` and 15 -> ``"delta_0 = 15 deg"``; ``"k"`` and 2 -> ``"k = 2"``."""
    if value is None:
        return parameter_label
    m = re.fullmatch(r"(.*?)\s*\[([^\]]*)\]\s*", parameter_label)
    if m:
        return f"{m.group(1)} = {value:g} {m.group(2)}"
    return f"{parameter_label} = {value:g}"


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
        _write_member(outcome, tmp, "", figures=True)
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
            _write_member(outcome, folder, rel, figures=member_figures)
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
        "members": [
            {
                "value": o.value,
                "folder": o.folder,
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
    blocks.append(("p", _verdict_text(outcomes)))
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
    links = []
    for o in outcomes:
        prefix = f"{o.folder}/" if o.folder else ""
        name = f"{o.value:g}" if o.value is not None else o.label
        items = [f"[{k}]({prefix}{v})" for k, v in o.files.items()]
        links.append(f"{name}: " + ", ".join(items))
    blocks.append(("p", "Files:"))
    blocks.append(("list", links))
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
        v = outcomes[0].verification
        blocks.append(("h2", "Verification"))
        blocks.append(
            (
                "p",
                f"Verdict: **{'PASSED' if v.passed else 'FAILED'}**; "
                "details in [verification.md](verification.md).",
            )
        )
        for name in ("verification_3d.png", "verification_residuals.png"):
            blocks.append(
                ("img", f"Verification: {name[:-4].replace('_', ' ')}", f"figures/{name}")
            )
    return blocks


def cmd_run(args: argparse.Namespace) -> int:
    """``sail-nlp run FILE [--out DIR] [--stages N] [--quick]``: do what the file asks and report.

    Returns 0 if every evaluation/solve succeeded and (when run) every verification passed, 1
    otherwise, 2 for bad input (one line on stderr; nothing written).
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
    ok = all(o.success for o in outcomes) and all(o.verified is not False for o in outcomes)
    for o in outcomes:
        ft = "-" if o.flight_time_days is None else f"{o.flight_time_days:.4f} d"
        name = o.label
        print(
            f"{'ok' if o.success else 'FAILED'}: {name}: {o.status}, flight time {ft}, drawn to "
            f"{o.theta_drawn_deg:.3f} deg, verification {_verdict(o)}"
        )
    print(f"wrote {out / 'report.html'}")
    return EXIT_OK if ok else EXIT_FAILED


def write_run(
    run_file: RunFile, out: Path, *, quick: bool = False, progress: bool | None = None
) -> list[MemberOutcome]:
    """Run ``run_file`` and write its report directory ``out`` (replaced as a whole)."""
    from sail_nlp.app import io

    t0 = time.perf_counter()
    with io.staged_directory(out) as tmp:
        outcomes = execute(run_file, tmp, progress=progress, member_figures=not quick)
        if run_file.family is not None:
            io.write_json(
                tmp / "family.json", family_document(run_file, outcomes, time.perf_counter() - t0)
            )
        figures = _figures(run_file, outcomes, tmp)
        blocks = build_report(run_file, outcomes, figures, quick)
        title = run_file.report.title or (run_file.problem.name if run_file.problem else "report")
        io.write_text(tmp / "report.md", render_markdown_report(blocks))
        images = {}
        for block in blocks:
            if block[0] == "img":
                images[block[2]] = io.read_bytes(tmp / block[2])
        io.write_text(tmp / "report.html", render_html_report(blocks, title, images))
    return outcomes


__all__ = [
    "CSV_HEADER",
    "FamilySpec",
    "MemberOutcome",
    "ReportSpec",
    "RunFile",
    "RunSpec",
    "apply_quick",
    "clock_angle_limit",
    "cmd_run",
    "cmd_validate",
    "describe_input_error",
    "existence_limit",
    "key_line_numbers",
    "line_of_key",
    "load_run_file",
    "member_problem",
    "write_run",
]
