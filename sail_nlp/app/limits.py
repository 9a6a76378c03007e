"""Where an evaluated trajectory ends: its existence limit (Eq 9) and clock-angle limit (Eq 20).

A trajectory of the file's controls exists while theta_dot^2 > 0 (Eq 9); past that it ceases
to exist. For the periodic law (Eq 20) the clock angle delta = k theta also reaches 180 deg
somewhere. ``sail-nlp run`` can stop the drawn trajectory at either (``[run]``
``find_existence_limit``, ``stop_at_clock_angle_limit``).
"""

from __future__ import annotations

import copy
import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from sail_nlp.app.runfile import RunSpec
from sail_nlp.inputs.errors import InputError
from sail_nlp.surface.spec import Problem, parse_problem


def raw_with_theta_end(
    problem: Problem, theta_end: float, nodes: int | None = None
) -> dict[str, Any]:
    """The file of ``problem`` ending at ``theta_end`` (deg); ``nodes`` per stage if given."""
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
        trial = parse_problem(raw_with_theta_end(problem, theta_end, nodes), problem.source)
    except InputError:
        return False
    ctl = trial.control
    result, _ = solve.evaluate(
        trial, list(ctl.parameter_guess), list(ctl.transitions_guess_deg) or None
    )
    return bool(result.success)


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


@dataclass(frozen=True)
class TrajectoryEnd:
    """Where a trajectory is drawn to (deg) and why."""

    drawn_deg: float
    #: Largest theta_end with theta_dot^2 > 0 (Eq 9), if searched (None: not searched or none).
    exists_deg: float | None = None
    #: Where delta = k theta reaches 180 deg (Eq 20), if asked for and inside the file's range.
    clock_limit_deg: float | None = None
    notes: tuple[str, ...] = ()

    @property
    def note(self) -> str:
        return "; ".join(self.notes)


def trajectory_end(problem: Problem, run: RunSpec) -> TrajectoryEnd:
    """Where ``run`` says to end the trajectory of the file's controls (the file's end if
    neither limit is asked for or reached)."""
    drawn = problem.trajectory.theta_end_deg
    exists_deg: float | None = None
    clock_deg: float | None = None
    notes: list[str] = []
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
    return TrajectoryEnd(drawn, exists_deg, clock_deg, tuple(notes))


__all__ = [
    "TrajectoryEnd",
    "clock_angle_limit",
    "existence_limit",
    "raw_with_theta_end",
    "trajectory_end",
]
