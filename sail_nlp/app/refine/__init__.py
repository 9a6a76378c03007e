"""``sail-nlp refine SOLUTION.json``: the flyable counterpart of a semi-analytic result (issue 12).

The semi-analytic trajectories of ``sail-nlp solve`` do not satisfy Eq 1 (docs/verification.md).
``refine`` poses the exact minimum-time problem of Eq 1 for the same leg: from the semi-analytic
trajectory's first sample at ``theta >= --theta-start`` (default 20 deg, the docs' start: the
first round angle where the semi-analytic state is bound, NOTES) to its end condition (the last
sample's radius and polar angle, :class:`sail_nlp.exact.RadiusLatitudeTarget`), with the same sail
(beta, mu), once with the cone free (<= 85 deg) and once held at the semi-analytic cone. Each
variant is solved from a ladder of seeds (the semi-analytic samples themselves; the semi-analytic
cone held against the motion and propagated with Eq 1 to a crossing of the end latitude; for the
free cone also the fixed-cone solution), each seed through a chain of meshes
(``FREE_CHAIN``, ``FIXED_CHAIN``, the meshes docs/exact.md found for the probe); the first
attempt that the independent verifier passes ends the ladder. Writes, through a staged directory:

- ``solution.json``, ``verification.json/.md``: the free-cone exact solution (its best attempt,
  marked ``verified: false`` if none passed);
- ``fixed_cone/solution.json``, ``fixed_cone/verification.json/.md``: the fixed-cone variant;
- ``comparison.json`` and ``comparison.md``: semi-analytic time vs exact time for the same leg,
  and every verdict.

The exact problem, the seeds, the mesh chains and the ladder are :mod:`sail_nlp.app.refine.ladder`;
every solve goes through ``ladder.SOLVE`` (one function, ``ExactConfig -> ExactResult``), so a
more robust solve ladder can replace :func:`sail_nlp.exact.solve_exact` there and nothing else
changes. This module is the command: the input, the documents, the output directory.

Exit codes (:mod:`sail_nlp.app.verdict`, the worst of the two variants): 0 both converged and
fly (verified); 1 a variant has no converged attempt; 3 converged but does not fly; every attempt
is recorded and the best is saved, marked ``verified: false``; 2 bad input (one line, nothing
written).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sail_nlp import exact as E
from sail_nlp.app.refine import ladder
from sail_nlp.app.refine.ladder import FREE_CONE_MAX_DEG, SAMPLES_PER_INTERVAL, Attempt, Leg
from sail_nlp.app.verdict import EXIT_BAD_INPUT, both_words, exit_code, worst_exit_code
from sail_nlp.inputs.errors import InputError

SEMI_ANALYTIC_KIND = "sail_nlp.solution/1"
#: The docs' start: the semi-analytic state is bound from ~11 deg and below circular speed from
#: ~20 deg on (NOTES, "Singularities at the pole"); docs/exact.md solves the probe from 20 deg.
THETA_START_DEG = 20.0


# --- the input: a semi-analytic solution.json ----------------------------------------------------


def read_leg(path: str, theta_start_deg: float) -> tuple[Leg, dict[str, Any], Any]:
    """The leg of the semi-analytic ``solution.json`` at ``path``, the document and the
    verification thresholds of its problem file.

    Raises
    ------
    InputError
        Unreadable, not a semi-analytic solution (``kind``), no or a bad ``trajectory``, no
        bound sample at ``theta >= theta_start_deg``, or no cone angle.
    """
    from sail_nlp import verify
    from sail_nlp.app import io

    data = io.read_json(path)
    if not isinstance(data, dict) or data.get("kind") != SEMI_ANALYTIC_KIND:
        kind = data.get("kind") if isinstance(data, dict) else type(data).__name__
        raise InputError(
            path,
            "kind",
            f"not a semi-analytic solution (sail-nlp solve writes "
            f"{SEMI_ANALYTIC_KIND!r}; got {kind!r})",
        )
    if not isinstance(data.get("trajectory"), dict):
        raise InputError(path, "trajectory", "missing: the semi-analytic solve wrote no trajectory")
    problem = data.get("problem") if isinstance(data.get("problem"), dict) else {}
    table = (problem.get("as_loaded") or {}).get("verification")
    thresholds = verify.VerificationThresholds.from_mapping(table, path)
    traj = verify.parse_trajectory(data, path)
    if traj.source not in (None, "sail_nlp.semi_analytic"):
        raise InputError(path, "trajectory.source", f"is {traj.source!r}, not a semi-analytic one")
    theta = np.degrees(verify.polar_angle(traj.position) if traj.theta is None else traj.theta)
    if not 0.0 < theta_start_deg < theta[-1]:
        raise InputError(
            "command line",
            "--theta-start",
            f"must be in (0, {theta[-1]:g}) deg (the trajectory's end), got {theta_start_deg:g}",
        )
    r = np.linalg.norm(traj.position, axis=1)
    energy = 0.5 * np.sum(traj.velocity**2, axis=1) - traj.mu / r
    ok = np.nonzero((theta >= theta_start_deg) & (energy < 0.0))[0]
    ok = ok[ok < theta.size - 1]
    if ok.size == 0:
        raise InputError(
            path, "trajectory", f"has no bound sample at theta >= {theta_start_deg:g} deg"
        )
    i = int(ok[0])
    while i + 1 < theta.size - 1 and traj.time[i + 1] == traj.time[i]:
        i += 1  # a stage transition: start with the stage that continues
    cone = data.get("cone_angle_deg")
    if traj.control_law is not None:
        cone = math.degrees(traj.control_law.cone_angle)
    if not isinstance(cone, (int, float)) or not 0.0 < abs(cone) < 90.0:
        raise InputError(path, "cone_angle_deg", "missing or not in (-90, 90) deg")
    leg = Leg(
        source=path,
        index=i,
        theta_start_deg=float(theta[i]),
        time_start_days=float(traj.time[i]),
        time_end_days=float(traj.time[-1]),
        position=tuple(float(c) for c in traj.position[i]),
        velocity=tuple(float(c) for c in traj.velocity[i]),
        theta_end_deg=float(theta[-1]),
        radius_end_au=float(r[-1]),
        beta=traj.beta,
        mu=traj.mu,
        cone_deg=float(cone),
    )
    return leg, data, thresholds


def leg_trajectory(trajectory: Mapping[str, Any], index: int) -> dict[str, Any]:
    """The semi-analytic trajectory from sample ``index`` on (stages and control law cut there),
    so the verifier judges the same leg as the exact solve."""
    out = dict(trajectory)
    for key in ("time", "position", "velocity", "sail_normal", "theta", "phi"):
        if key in out:
            out[key] = list(out[key][index:])
    stage = list(trajectory.get("stage", [0] * len(trajectory["time"])))[index:]
    out["stage"] = [s - stage[0] for s in stage]
    law = trajectory.get("control_law")
    if isinstance(law, Mapping):
        stages = [dict(s) for s in law["stages"][stage[0] :]]
        pos = np.asarray(trajectory["position"][index], float)
        stages[0]["theta_start_deg"] = math.degrees(math.acos(pos[2] / np.linalg.norm(pos)))
        out["control_law"] = {**law, "stages": stages}
    return out


# --- the documents ------------------------------------------------------------------------------


def exact_table(cfg: E.ExactConfig) -> dict[str, Any]:
    """The exact problem as an ``[exact]`` table (docs/problem-files.md; the guess, a trajectory,
    is in ``refine.attempts``)."""
    ph = cfg.phases[0]
    phase: dict[str, Any] = {"n_intervals": ph.n_intervals}
    if ph.fixed_cone_deg is not None:
        phase["fixed_cone_deg"] = ph.fixed_cone_deg
    else:
        phase["cone_max_deg"] = ph.cone_max_deg
    ini, term = cfg.initial, cfg.terminal
    assert isinstance(ini, E.StateInitial) and isinstance(term, E.RadiusLatitudeTarget)
    return {
        "name": cfg.name,
        "beta": cfg.beta,
        "mu": cfg.mu,
        "planar": False,
        "collocation_points": cfg.collocation_points,
        "initial": {
            "type": "state",
            "position": list(ini.position),
            "velocity": list(ini.velocity),
        },
        "terminal": {"type": "radius_latitude", "radius": term.radius, "theta_deg": term.theta_deg},
        "phases": [phase],
    }


def leg_record(leg: Leg) -> dict[str, Any]:
    """Which leg, exactly (comparison.json's ``leg``)."""
    r0 = leg.radius_start_au
    speed = float(np.linalg.norm(leg.velocity))
    return {
        "description": (
            f"semi-analytic sample {leg.index} (theta = {leg.theta_start_deg:.4f} deg, t = "
            f"{leg.time_start_days:.4f} d of the semi-analytic flight) to its last sample "
            f"(theta = {leg.theta_end_deg:.4f} deg, r = {leg.radius_end_au:.6f} AU, t = "
            f"{leg.time_end_days:.4f} d)"
        ),
        "start_sample": leg.index,
        "theta_start_deg": leg.theta_start_deg,
        "time_start_days": leg.time_start_days,
        "time_end_days": leg.time_end_days,
        "radius_start_au": r0,
        "speed_over_circular": speed / math.sqrt(leg.mu / r0),
        "energy_au2_per_day2": leg.energy,
        "theta_end_deg": leg.theta_end_deg,
        "radius_end_au": leg.radius_end_au,
        "beta": leg.beta,
        "mu": leg.mu,
        "cone_deg": leg.cone_deg,
    }


def variant_record(attempts: list[Attempt], chosen: Attempt | None, cone: str) -> dict[str, Any]:
    """One exact variant for comparison.json."""
    res = None if chosen is None else chosen.result
    return {
        "cone": cone,
        "flight_time_days": None if res is None else res.flight_time_days,
        "status": None if res is None else res.status,
        "converged": res is not None and res.success,
        "verified": chosen is not None and chosen.verified,
        "seed": None if chosen is None else chosen.seed,
        "attempts": len([a for a in attempts if not a.skipped]),
    }


def comparison_markdown(doc: Mapping[str, Any]) -> str:
    """comparison.md: the two times of the same leg and every verdict."""
    leg, sa = doc["leg"], doc["semi_analytic"]

    def days(v: float | None) -> str:
        return "-" if v is None else f"{v:.4f}"

    def verdict(ok: bool) -> str:
        return "passed" if ok else "FAILED"

    lines = [
        "# Semi-analytic vs exact dynamics, the same leg\n",
        f"Semi-analytic solution: `{doc['semi_analytic_solution']}`. Leg: {leg['description']}; "
        f"start r = {leg['radius_start_au']:.6f} AU, speed {leg['speed_over_circular']:.4f} of "
        f"circular (bound). The exact problem (Eq 1, ideal sail along the normal, beta = "
        f"{leg['beta']:g}) starts from that sample's position and velocity and ends at the same "
        f"radius and polar angle.\n",
        "| trajectory | time of the leg (d) | verification (default thresholds unless the file "
        "sets them) |",
        "|---|---|---|",
        f"| semi-analytic (samples; whole flight {days(sa['flight_time_days'])} d) | "
        f"{days(sa['leg_time_days'])} | {verdict(sa['leg_verified'])} "
        f"({', '.join(sa['leg_failed_checks']) or 'all checks'}) |",
    ]
    for v in doc["exact"].values():
        lines.append(
            f"| exact, {v['cone']} (seed: {v['seed']}; {v['attempts']} attempt(s)) | "
            f"{days(v['flight_time_days'])} | {verdict(v['verified'])} |"
        )
    lines.append("")
    return "\n".join(lines)


def _variant_document(
    leg: Leg,
    data: Mapping[str, Any],
    attempts: list[Attempt],
    chosen: Attempt | None,
    variant: str,
    wall_time_s: float,
) -> dict[str, Any]:
    """solution.json of one variant: ``sail-nlp ocp``'s document of the chosen attempt, plus
    ``verified`` and ``refine`` (the leg and every attempt)."""
    from sail_nlp.app.ocp import solution_document

    refine = {
        "semi_analytic_solution": leg.source,
        "leg": leg_record(leg),
        "variant": variant,
        "chosen_attempt": None if chosen is None else attempts.index(chosen),
        "attempts": [a.record() for a in attempts],
        "solve": f"{ladder.SOLVE.__module__}.{ladder.SOLVE.__qualname__}",
    }
    if chosen is None or chosen.result is None or chosen.config is None:
        return {
            "kind": "sail_nlp.exact_solution/1",
            "success": False,
            "verified": False,
            "status": "Not_Run",
            "refine": refine,
            "trajectory": None,
        }
    problem = data.get("problem") if isinstance(data.get("problem"), dict) else {}
    table = (problem.get("as_loaded") or {}).get("verification")
    raw = {"exact": exact_table(chosen.config), "as_loaded": {"verification": table}}
    summary = (
        chosen.report.summary()
        if chosen.report is not None
        else {"passed": False, "note": "not run: the solve failed"}
    )
    doc = solution_document(raw, leg.source, chosen.config, chosen.result, summary, wall_time_s)
    doc["trajectory"] = chosen.result.trajectory_dict(SAMPLES_PER_INTERVAL)  # the one verified
    doc["verified"] = chosen.verified
    doc["refine"] = refine
    return doc


def _write_variant(out: Path, doc: Mapping[str, Any], chosen: Attempt | None) -> None:
    from sail_nlp.app import io
    from sail_nlp.verify import render_markdown

    io.write_json(out / "solution.json", doc)
    if chosen is not None and chosen.report is not None:
        io.write_json(out / "verification.json", chosen.report.to_dict())
        io.write_text(out / "verification.md", render_markdown(chosen.report, {}))


def _default_out(path: str) -> Path:
    """``runs/NAME/solution.json`` -> ``runs/NAME-exact``."""
    d = Path(path).parent
    if d.name in ("", ".", ".."):
        d = d.resolve()
    return d.with_name(f"{d.name}-exact")


def _theta_start(value: float | None) -> float:
    if value is None:
        return THETA_START_DEG
    if not math.isfinite(value):
        raise InputError("command line", "--theta-start", f"must be finite, got {value}")
    return value


def cmd_refine(args: argparse.Namespace) -> int:
    """Run ``sail-nlp refine`` (``args.solution``, ``args.out``, ``args.theta_start``)."""
    from sail_nlp import verify
    from sail_nlp.app import io
    from sail_nlp.inputs import json_lines

    t0 = time.perf_counter()
    path = str(args.solution)
    try:
        leg, data, thresholds = read_leg(path, _theta_start(args.theta_start))
        out = Path(args.out) if args.out else _default_out(path)
        io.check_output_dir(out, inputs=[path])
    except InputError as exc:
        line = json_lines.error_line(path, exc) if exc.source == path else str(exc)
        print(f"error: {line}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(
        f"refine {path}: theta {leg.theta_start_deg:.3f} -> {leg.theta_end_deg:.3f} deg "
        f"(semi-analytic {leg.days:.4f} d), r -> {leg.radius_end_au:.6f} AU",
        flush=True,
    )
    with io.staged_directory(out, inputs=[path]) as tmp:
        fixed, free = ladder.solve_both(leg, data["trajectory"], thresholds)
        fixed_best, free_best = ladder.best(fixed), ladder.best(free)
        sa_leg = verify.parse_trajectory(leg_trajectory(data["trajectory"], leg.index), path)
        sa_report = verify.verify_trajectory(sa_leg, thresholds)
        wall = time.perf_counter() - t0
        cone_free = f"free cone (<= {FREE_CONE_MAX_DEG:g} deg)"
        cone_fixed = f"cone fixed at {leg.cone_deg:g} deg"
        _write_variant(
            tmp, _variant_document(leg, data, free, free_best, cone_free, wall), free_best
        )
        _write_variant(
            tmp / "fixed_cone",
            _variant_document(leg, data, fixed, fixed_best, cone_fixed, wall),
            fixed_best,
        )
        whole = data.get("verification") if isinstance(data.get("verification"), dict) else {}
        comparison = {
            "kind": "sail_nlp.refine_comparison/1",
            "semi_analytic_solution": path,
            "leg": leg_record(leg),
            "semi_analytic": {
                "leg_time_days": leg.days,
                "flight_time_days": data.get("flight_time_days"),
                "whole_flight_verified": whole.get("passed"),
                "leg_verified": sa_report.passed,
                "leg_failed_checks": [c.name for c in sa_report.failed],
            },
            "exact": {
                "free_cone": variant_record(free, free_best, cone_free),
                "fixed_cone": variant_record(fixed, fixed_best, cone_fixed),
            },
            "wall_time_s": wall,
        }
        io.write_json(tmp / "comparison.json", comparison)
        io.write_text(tmp / "comparison.md", comparison_markdown(comparison))
    codes = []
    for key, v in comparison["exact"].items():
        t_f = "-" if v["flight_time_days"] is None else f"{v['flight_time_days']:.4f} d"
        print(f"{key}: {t_f}, {both_words(v['converged'], v['verified'])}")
        codes.append(exit_code(v["converged"], v["verified"]))
    print(f"semi-analytic leg {leg.days:.4f} d; {wall:.1f} s -> {out}")
    return worst_exit_code(codes)
