"""Result documents: solution.json and evaluation JSON as plain data (no file I/O here).

Everything a user needs to reproduce a result is recorded: the problem as loaded, the solver
options, the multi-start seed and outcomes, package versions, and the wall time.
"""

from __future__ import annotations

import platform
import sys
from importlib import metadata
from typing import Any

from sail_nlp.app.verdict import physical_verdict, solver_outcome
from sail_nlp.surface.results import EvaluationResult, SolveResult
from sail_nlp.surface.spec import Problem


def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages that determine the numbers."""
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in ("sail_nlp", "casadi", "numpy", "scipy"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:  # pragma: no cover - running from a source tree
            out[name] = "unknown"
    return out


def problem_record(problem: Problem) -> dict[str, Any]:
    return {
        "file": problem.source,
        "name": problem.name,
        "description": problem.description,
        "stages": problem.control.stages,
        "law": problem.control.law,
        "nodes_per_stage": problem.quadrature.nodes_per_stage,
        "as_loaded": problem.raw,
    }


def evaluation_document(
    problem: Problem, result: EvaluationResult, wall_time_s: float
) -> dict[str, Any]:
    """The JSON printed by ``sail-nlp evaluate``."""
    doc = result.to_dict()
    doc["problem"] = problem_record(problem)
    doc["wall_time_s"] = wall_time_s
    doc["versions"] = package_versions()
    return doc


def solution_document(
    problem: Problem,
    result: SolveResult,
    trajectory: dict[str, Any] | None,
    wall_time_s: float,
    argv: list[str] | None = None,
    verification: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The content of solution.json (documented in docs/trajectory-schema.md and the README)."""
    ev = result.evaluation
    traj = None
    if trajectory is not None:
        traj = {k: v for k, v in trajectory.items() if not k.startswith("_")}
    flies = None if verification is None or not result.success else verification.get("passed")
    return {
        "kind": "sail_nlp.solution/1",
        # the two verdicts (sail_nlp.app.verdict): the solver's outcome is solver.outcome
        # ("success" is the solver's alone, as before); this is the physical one
        "physical_verdict": physical_verdict(flies),
        "flies": flies,
        "active_bounds": [b.to_dict() for b in result.active_bounds],
        "success": result.success,
        "status": result.status,
        "message": result.message,
        "flight_time_days": result.flight_time_days,
        "stages": [s.to_dict() for s in ev.stages] if ev else [],
        "cone_angle_deg": ev.cone_angle_deg if ev else None,
        "quadrature_error_days": ev.quadrature_error_days if ev else None,
        "nodes_per_stage": problem.quadrature.nodes_per_stage,
        "local_optima": [
            {
                "flight_time_days": o.flight_time_days,
                "controls": list(o.controls),
                "transitions_deg": list(o.transitions_deg),
                "cone_angle_deg": o.cone_angle_deg,
                "found_from_starts": list(o.found_from_starts),
            }
            for o in result.local_optima
        ],
        "starts": [
            {
                "index": s.index,
                "origin": s.origin,
                "success": s.success,
                "status": s.status,
                "iterations": s.iterations,
                "flight_time_days": s.flight_time_days,
            }
            for s in result.starts
        ],
        "iterations": result.iterations,
        "wall_time_s": wall_time_s,
        "ipopt_time_s": result.ipopt_time_s,
        "build_time_s": result.build_time_s,
        "problem": problem_record(problem),
        "solver": {
            "outcome": solver_outcome(result.success),
            "status": result.status,
            "name": "ipopt",
            "interface": "casadi.nlpsol",
            "options": result.solver_options,
            "multistart": {
                "random_starts": problem.optimization.random_starts,
                "listed_starts": len(problem.optimization.starts),
                "seed": result.seed,
            },
        },
        "versions": package_versions(),
        "command": argv or [],
        "verification": verification,
        "trajectory": traj,
    }
