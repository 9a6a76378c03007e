"""Evaluate and optimize a :class:`~sail_nlp.surface.spec.Problem` (the solve layer).

- :func:`evaluate` gives the flight time (Eq 12, summed over stages as in Eq 22) for given
  stage controls and transition angles, with a quadrature error estimate (N against 2N nodes).
- :func:`solve` minimizes the total flight time with IPOPT from one or several starts
  (listed or seeded random), and returns the best optimum and the distinct local optima.
- :func:`sample_trajectory` turns a design into the dense trajectory of
  docs/trajectory-schema.md (inertial Cartesian position, velocity and sail normal).

Nothing here reads or writes files, and nothing raises on solver failure: a failed or infeasible
solve is a :class:`~sail_nlp.surface.results.SolveResult` with ``success=False``.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from sail_nlp.surface.quadrature import CompositeRule, legendre_rule
from sail_nlp.surface.results import (
    EvaluationResult,
    LocalOptimum,
    SolveResult,
    StageResult,
    StartOutcome,
    explain_status,
)
from sail_nlp.surface.spec import Problem
from sail_nlp.surface.transcription import (
    DEFAULT_NODES_PER_ELEMENT,
    FlightTimeTranscription,
    Layout,
    get_transcription,
    nlp_parameters,
)

TRAJECTORY_SCHEMA = "sail_nlp.trajectory/1"


# --- design vectors -------------------------------------------------------------------------


def layout_of(problem: Problem, nodes: int | None = None) -> Layout:
    """The NLP structure of a problem (``nodes`` overrides ``[quadrature] nodes_per_stage``).

    Stages of more than ``nodes_per_element`` nodes are split into composite Gauss-Legendre
    elements (:func:`sail_nlp.surface.quadrature.stage_rule`); the file's ``[quadrature]
    nodes_per_element`` is used when the spec provides it, else the transcription's default.
    """
    per_element = getattr(problem.quadrature, "nodes_per_element", DEFAULT_NODES_PER_ELEMENT)
    return Layout(
        problem.control.law,
        problem.control.stages,
        nodes or problem.quadrature.nodes_per_stage,
        per_element,
    )


def transcription_of(problem: Problem, nodes: int | None = None) -> FlightTimeTranscription:
    return get_transcription(problem.surface, layout_of(problem, nodes))


def parameters_of(problem: Problem) -> np.ndarray:
    return nlp_parameters(
        problem.sail.beta,
        problem.mu,
        math.radians(problem.trajectory.theta_start_deg),
        math.radians(problem.trajectory.theta_end_deg),
    )


def _edges(problem: Problem, transitions: np.ndarray) -> np.ndarray:
    th0 = math.radians(problem.trajectory.theta_start_deg)
    thf = math.radians(problem.trajectory.theta_end_deg)
    return np.concatenate([[th0], transitions, [thf]])


def _nodes_of(edges: np.ndarray, rule: CompositeRule) -> list[np.ndarray]:
    x = rule.nodes
    return [a + (x + 1.0) * (b - a) / 2.0 for a, b in itertools.pairwise(edges)]


def make_design(
    problem: Problem,
    controls: Sequence[float],
    transitions_deg: Sequence[float] | None = None,
    cone_angle_deg: float | None = None,
    nodes: int | None = None,
) -> np.ndarray:
    """Design vector ``[controls, transitions (rad), cone (rad)]`` from user units.

    ``controls`` are one value per stage: k (periodic, free — for the free law the initial
    ``n_theta`` profile is that of the periodic law with this k), or the clock angle in degrees.
    Transitions default to equal stage widths in theta.
    """
    n = problem.control.stages
    layout = layout_of(problem, nodes)
    controls = [float(c) for c in controls]
    if len(controls) == 1 and n > 1:
        controls = controls * n
    if len(controls) != n:
        raise ValueError(f"{n} stages need {n} control values, got {len(controls)}")
    th0, thf = problem.trajectory.theta_start_deg, problem.trajectory.theta_end_deg
    if transitions_deg is None or len(transitions_deg) == 0:
        transitions_deg = list(np.linspace(th0, thf, n + 1)[1:-1])
    if len(transitions_deg) != n - 1:
        raise ValueError(f"{n} stages need {n - 1} transition angles, got {len(transitions_deg)}")
    transitions = np.radians(np.asarray(transitions_deg, dtype=float))
    cone = math.radians(problem.sail.cone_angle_deg if cone_angle_deg is None else cone_angle_deg)
    if problem.control.law == "periodic":
        ctl = np.asarray(controls)
    elif problem.control.law == "constant_clock":
        ctl = np.radians(controls)
    else:
        nodes_th = _nodes_of(_edges(problem, transitions), layout.rule)
        ctl = np.concatenate([np.sin(k * th) for k, th in zip(controls, nodes_th)])
    return np.concatenate([ctl, transitions, [cone]])


def _split(
    problem: Problem, layout: Layout, design: np.ndarray
) -> tuple[list[Any], np.ndarray, float]:
    ctl = design[layout.sl_controls]
    if layout.law == "free":
        controls = [ctl[i * layout.nodes : (i + 1) * layout.nodes] for i in range(layout.stages)]
    else:
        controls = list(ctl)
    return controls, np.asarray(design[layout.sl_transitions]), float(design[layout.i_cone])


def _user_control(problem: Problem, c: Any) -> float | None:
    if problem.control.law == "periodic":
        return float(c)
    if problem.control.law == "constant_clock":
        return math.degrees(float(c))
    return None


def _refine_design(problem: Problem, design: np.ndarray, nodes: int) -> np.ndarray:
    """The same design on ``nodes`` nodes per stage (free law: interpolate n_theta)."""
    if problem.control.law != "free":
        return design
    src = layout_of(problem)
    interp = src.rule.interpolation_matrix(layout_of(problem, nodes).rule.nodes)
    controls, transitions, cone = _split(problem, src, design)
    ctl = np.concatenate([interp @ c for c in controls])
    return np.concatenate([ctl, transitions, [cone]])


# --- evaluation -----------------------------------------------------------------------------


def _evaluate_design(
    problem: Problem, design: np.ndarray, phi_at_starts: Sequence[float | None] | None = None
) -> EvaluationResult:
    layout = layout_of(problem)
    tr = transcription_of(problem)
    p = parameters_of(problem)
    out = tr.evaluation_function(design, p)
    total = float(out[0])
    times = np.asarray(out[1]).ravel()
    q = np.asarray(out[2]).ravel()
    j = np.asarray(out[3]).ravel()
    controls, transitions, cone = _split(problem, layout, design)
    edges = _edges(problem, transitions)
    r_edges = np.asarray(tr.mapped("radius_function", edges.size)(edges.reshape(1, -1))).ravel()
    stages = []
    for i in range(layout.stages):
        qi = q[i * layout.nodes : (i + 1) * layout.nodes]
        ji = float(j[i]) if edges[i] > 0 and math.isfinite(float(j[i])) else None
        stages.append(
            StageResult(
                index=i,
                control_name=problem.control.parameter_name if layout.law != "free" else "n_theta",
                control=_user_control(problem, controls[i]),
                theta_start_deg=math.degrees(edges[i]),
                theta_end_deg=math.degrees(edges[i + 1]),
                flight_time_days=float(times[i]),
                r_start_au=float(r_edges[i]),
                phi_start_deg=None if phi_at_starts is None else phi_at_starts[i],
                lrl_j_over_mu=ji,
                min_d_over_g=float(np.min(qi)),
            )
        )
    feasible = bool(np.all(np.isfinite(q)) and np.all(q > 0) and math.isfinite(total))
    qerr = None
    if problem.quadrature.error_estimate and feasible:
        qerr = abs(_flight_time_at(problem, design, 2 * layout.nodes) - total)
    if feasible:
        status, message = "Evaluated", "Flight time evaluated (Eq 12 summed over stages, Eq 22)."
    else:
        bad = [s.index for s in stages if not s.min_d_over_g > 0]
        status = "Trajectory_Does_Not_Exist"
        message = (
            "theta_dot^2 <= 0 at some quadrature nodes of stage(s) "
            f"{', '.join(str(b) for b in bad)} (Eq 9): with these controls the sail cannot move "
            "monotonically in theta on this surface, so Eq 12 has no real value."
        )
    return EvaluationResult(
        success=feasible,
        status=status,
        message=message,
        flight_time_days=total if feasible else float("nan"),
        stages=tuple(stages),
        cone_angle_deg=math.degrees(cone),
        quadrature_error_days=qerr,
        nodes_per_stage=layout.nodes,
    )


def _flight_time_at(problem: Problem, design: np.ndarray, nodes: int) -> float:
    """Eq 22 with ``nodes`` per stage (the error estimate's 2N), by the one-stage function.

    Only the graph of one stage is built (mapped over the stages), so the estimate costs the
    same to set up for 1 or 32 stages.
    """
    fine = layout_of(problem, nodes)
    tr = transcription_of(problem, nodes)
    controls, transitions, cone = _split(problem, fine, _refine_design(problem, design, nodes))
    edges = _edges(problem, transitions)
    ctl = np.column_stack([np.atleast_1d(np.asarray(c, dtype=float)) for c in controls])
    times = tr.mapped("stage_time_function", fine.stages)(
        edges[:-1].reshape(1, -1), edges[1:].reshape(1, -1), ctl, cone, parameters_of(problem)
    )
    return float(np.sum(np.asarray(times)))


def evaluate(
    problem: Problem,
    controls: Sequence[float],
    transitions_deg: Sequence[float] | None = None,
    cone_angle_deg: float | None = None,
) -> tuple[EvaluationResult, np.ndarray]:
    """Flight time (days) for the given stage controls, without optimizing.

    Returns the evaluation and the design vector (for :func:`sample_trajectory`).
    """
    design = make_design(problem, controls, transitions_deg, cone_angle_deg)
    result = _evaluate_design(problem, design)
    if result.success:
        try:
            traj = sample_trajectory(problem, design)
        except TrajectoryDoesNotExist as exc:
            return _does_not_exist(result, exc), design
        result = _with_phi(result, traj)
    return result, design


def _with_phi(result: EvaluationResult, traj: dict[str, Any]) -> EvaluationResult:
    from dataclasses import replace

    phis = traj["_phi_at_stage_starts_deg"]
    return replace(
        result, stages=tuple(replace(s, phi_start_deg=phis[s.index]) for s in result.stages)
    )


# --- optimization ---------------------------------------------------------------------------


def _bounds(problem: Problem, layout: Layout) -> dict[str, np.ndarray]:
    ctl, opt, sail = problem.control, problem.optimization, problem.sail
    lbx = np.full(layout.n_x, -np.inf)
    ubx = np.full(layout.n_x, np.inf)
    if layout.law == "periodic":
        lbx[layout.sl_controls], ubx[layout.sl_controls] = ctl.parameter_min, ctl.parameter_max
    elif layout.law == "constant_clock":
        lbx[layout.sl_controls] = math.radians(ctl.parameter_min)
        ubx[layout.sl_controls] = math.radians(ctl.parameter_max)
    else:
        lbx[layout.sl_controls], ubx[layout.sl_controls] = -1.0, 1.0
    th0, thf = problem.trajectory.theta_start_deg, problem.trajectory.theta_end_deg
    tmin = opt.transition_min_deg if opt.transition_min_deg is not None else th0
    tmax = opt.transition_max_deg if opt.transition_max_deg is not None else thf
    lbx[layout.sl_transitions], ubx[layout.sl_transitions] = math.radians(tmin), math.radians(tmax)
    if sail.cone_angle_free:
        lbx[layout.i_cone] = math.radians(sail.cone_angle_min_deg)
        ubx[layout.i_cone] = math.radians(sail.cone_angle_max_deg)
    else:
        lbx[layout.i_cone] = ubx[layout.i_cone] = math.radians(sail.cone_angle_deg)
    lbx[layout.sl_lifted] = opt.min_d_over_g
    lbg = np.zeros(layout.n_g)
    ubg = np.zeros(layout.n_g)
    nq = layout.n_lifted
    lbg[nq : nq + layout.stages] = math.radians(opt.min_stage_width_deg)
    ubg[nq : nq + layout.stages] = np.inf
    lbg[nq + layout.stages :] = 0.0 if opt.require_lrl_nonnegative else -np.inf
    ubg[nq + layout.stages :] = np.inf
    return {"lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}


def _starts(problem: Problem) -> list[tuple[str, np.ndarray]]:
    """Initial designs: the file's guess, the listed starts, then seeded random draws."""
    ctl, opt = problem.control, problem.optimization
    starts = [
        ("guess", make_design(problem, ctl.parameter_guess, ctl.transitions_guess_deg or None))
    ]
    for s in opt.starts:
        starts.append(("listed", make_design(problem, s.parameters, s.transitions_deg or None)))
    rng = np.random.default_rng(opt.seed)
    n = ctl.stages
    th0, thf = problem.trajectory.theta_start_deg, problem.trajectory.theta_end_deg
    width = opt.min_stage_width_deg
    for _ in range(opt.random_starts):
        params = rng.uniform(ctl.parameter_min, ctl.parameter_max, size=n)
        free_span = (thf - th0) - n * width
        widths = width + free_span * rng.dirichlet(np.ones(n))
        transitions = th0 + np.cumsum(widths)[:-1]
        starts.append(("random", make_design(problem, params, transitions)))
    return starts


def _lifted_guess(problem: Problem, tr: FlightTimeTranscription, design: np.ndarray) -> np.ndarray:
    q = np.asarray(tr.evaluation_function(design, parameters_of(problem))[2]).ravel()
    q = np.where(np.isfinite(q), q, 1.0)
    return np.maximum(q, 10.0 * problem.optimization.min_d_over_g)


Progress = Callable[[int, int, "float | None"], None]


def solve(
    problem: Problem,
    *,
    progress: Progress | None = None,
    extra_solver_options: Mapping[str, Any] | None = None,
) -> tuple[SolveResult, dict[str, Any] | None]:
    """Minimize the total flight time (Eq 22) with IPOPT.

    Parameters
    ----------
    problem
        The validated problem.
    progress
        Called after every start as ``progress(done, total, best_days_so_far)`` (for a
        progress line; ``best`` is None until a start converges).
    extra_solver_options
        Options added to the file's (e.g. ``{"ipopt.output_file": ..., "ipopt.file_print_level":
        5}`` to capture IPOPT's log); a new option set builds a new solver.

    Returns
    -------
    result
        The best optimum (``success=False`` with IPOPT's status and a plain explanation if no
        start converged), the distinct local optima and every start's outcome.
    trajectory
        The dense trajectory of the best optimum (docs/trajectory-schema.md), or None.
    """
    layout = layout_of(problem)
    tr = transcription_of(problem)
    t_build = time.perf_counter()
    options = {**problem.solver_options, **(extra_solver_options or {})}
    solver = tr.solver(options)
    build_time = time.perf_counter() - t_build
    bounds = _bounds(problem, layout)
    p = parameters_of(problem)

    outcomes: list[StartOutcome] = []
    found: list[tuple[float, np.ndarray, int]] = []
    iterations = 0
    ipopt_time = 0.0
    statuses: list[str] = []
    starts = _starts(problem)
    for index, (origin, design0) in enumerate(starts):
        x0 = np.concatenate([design0, _lifted_guess(problem, tr, design0)])
        t0 = time.perf_counter()
        try:
            sol = solver(x0=x0, p=p, **bounds)
            stats = solver.stats()
            status = str(stats.get("return_status", "Unknown"))
            ok = bool(stats.get("success", False))
            iters = int(stats.get("iter_count", 0))
        except RuntimeError:
            status, ok, iters, sol = "Evaluation_Failed", False, 0, None
        ipopt_time += time.perf_counter() - t0
        iterations += iters
        statuses.append(status)
        value = float(sol["f"]) if ok and sol is not None else None
        if ok and sol is not None:
            x = np.asarray(sol["x"]).ravel()
            found.append((float(sol["f"]), x[: layout.n_design], index))
        outcomes.append(StartOutcome(index, origin, ok, status, iters, value))
        if progress is not None:
            progress(index + 1, len(starts), min((f[0] for f in found), default=None))

    if not found:
        status = max(set(statuses), key=statuses.count)
        message = f"No start converged ({len(outcomes)} tried; IPOPT: {status}). " + explain_status(
            status
        )
        return (
            SolveResult(
                success=False,
                status=status,
                message=message,
                flight_time_days=None,
                evaluation=None,
                design=(),
                iterations=iterations,
                ipopt_time_s=ipopt_time,
                build_time_s=build_time,
                starts=tuple(outcomes),
                local_optima=(),
                solver_options=options,
                seed=problem.optimization.seed,
            ),
            None,
        )

    found.sort(key=lambda item: item[0])
    optima = _distinct_optima(problem, layout, found)
    best_value, best_design, best_index = found[0]
    evaluation = _evaluate_design(problem, best_design)
    try:
        traj: dict[str, Any] | None = sample_trajectory(problem, best_design)
        evaluation = _with_phi(evaluation, traj)
    except TrajectoryDoesNotExist as exc:
        traj, evaluation = None, _does_not_exist(evaluation, exc)
    best_status = outcomes[best_index].status
    message = explain_status(best_status)
    if len(optima) > 1:
        message += f" The multi-start found {len(optima)} distinct local optima; this is the best."
    return (
        SolveResult(
            success=evaluation.success,
            status=best_status if evaluation.success else evaluation.status,
            message=message if evaluation.success else evaluation.message,
            # Eq 12 evaluated at the optimal design (the lifted objective differs by the
            # constraint tolerance of q = D/G)
            flight_time_days=evaluation.flight_time_days if evaluation.success else best_value,
            evaluation=evaluation,
            design=tuple(float(v) for v in best_design),
            iterations=iterations,
            ipopt_time_s=ipopt_time,
            build_time_s=build_time,
            starts=tuple(outcomes),
            local_optima=tuple(optima),
            solver_options=options,
            seed=problem.optimization.seed,
        ),
        traj,
    )


def _distinct_optima(
    problem: Problem, layout: Layout, found: list[tuple[float, np.ndarray, int]]
) -> list[LocalOptimum]:
    """Cluster converged starts.

    Two starts found the same optimum if their times agree to 1e-6 relative and their designs
    to 1e-4 (radians or k).
    """
    groups: list[tuple[float, np.ndarray, list[int]]] = []
    for value, design, index in found:
        for g_value, g_design, members in groups:
            if (
                abs(value - g_value) <= 1e-6 * abs(g_value)
                and np.max(np.abs(design - g_design)) <= 1e-4
            ):
                members.append(index)
                break
        else:
            groups.append((value, design, [index]))
    out = []
    for value, design, members in groups:
        controls, transitions, cone = _split(problem, layout, design)
        ctl = tuple(
            float(v)
            for v in (
                np.concatenate(controls)
                if layout.law == "free"
                else [_user_control(problem, c) for c in controls]
            )
        )
        out.append(
            LocalOptimum(
                value,
                ctl,
                tuple(np.degrees(transitions).tolist()),
                math.degrees(cone),
                tuple(members),
            )
        )
    return out


# --- dense trajectory -----------------------------------------------------------------------

# Composite Gauss-Legendre rule in log(theta) for the azimuth integral (Eq 5)
_PHI_PANELS = 32
# Gauss-Legendre nodes per stage of the dense trajectory
_DENSE_NODES = 120
_PHI_NODES = 16


def sample_trajectory(
    problem: Problem, design: np.ndarray, samples: int | None = None
) -> dict[str, Any]:
    """Dense trajectory of a design in the schema of docs/trajectory-schema.md.

    Per stage: r, n_theta, n_phi at ``samples`` points uniform in theta; the inner integrals
    (Eqs 6, 7) and the time (Eq 12) by the stage's spectral integration matrix evaluated at the
    samples; theta_dot, r_dot, phi_dot from Eqs 9, 3 and 11; phi from Eq 5 integrated in
    ``log(theta)`` (where Eq 5's ``1/theta^2`` behaviour at the pole is smooth) from
    ``phi_reference_deg`` in the first stage and continuously across transitions.
    Stage 0 is sampled from ``phi_reference_deg`` on (Eq 5 diverges at the pole).
    """
    # Off the nodes the N-point interpolants are less accurate than the Gauss sum of Eq 12, so
    # the dense output uses a finer rule for the same design (same control polynomial).
    dense_nodes = max(layout_of(problem).nodes, _DENSE_NODES)
    design = _refine_design(problem, np.asarray(design, dtype=float), dense_nodes)
    layout = layout_of(problem, dense_nodes)
    tr = transcription_of(problem, dense_nodes)
    rule = layout.rule
    phi_rule = legendre_rule(_PHI_NODES)
    p = parameters_of(problem)
    beta, mu = problem.sail.beta, problem.mu
    m = samples or problem.trajectory.samples_per_stage
    max_step = math.radians(problem.trajectory.max_step_deg)
    controls, transitions, cone = _split(problem, layout, design)
    edges = _edges(problem, transitions)
    sin_a, cos_a = math.sin(cone), math.cos(cone)

    def components(th: np.ndarray, ctl: Any, x_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if layout.law == "free":
            v = np.clip(rule.interpolate(x_ref, ctl), -1.0, 1.0)
            return sin_a * v, sin_a * np.sqrt(1.0 - v**2)
        vw = tr.mapped("control_function", th.size)(th.reshape(1, -1), float(ctl))
        return sin_a * np.asarray(vw[0]).ravel(), sin_a * np.asarray(vw[1]).ravel()

    def state_at(
        th: np.ndarray, prof: list[np.ndarray], a: float, h: float, ctl: Any
    ) -> dict[str, np.ndarray]:
        x_ref = 2.0 * (th - a) / h - 1.0
        # C, S, A (Eqs 6, 7) and t (Eq 12) at the targets: one (M x N) @ (N x 4) product
        c_cum, s_cum, a_cum, t_rel = (
            rule.integrate(x_ref, np.column_stack(prof[5:9])) * (h / 2.0)
        ).T
        n_th, n_ph = components(th, ctl, x_ref)
        vals = tr.mapped("pointwise_function", th.size)(
            th.reshape(1, -1),
            n_th.reshape(1, -1),
            n_ph.reshape(1, -1),
            c_cum.reshape(1, -1),
            s_cum.reshape(1, -1),
            a_cum.reshape(1, -1),
            cone,
            beta,
            mu,
        )
        r, g, q, thd, rd, phd, dphi = (np.asarray(v).ravel() for v in vals)
        return {
            "n_theta": n_th,
            "n_phi": n_ph,
            "r": r,
            "g": g,
            "q": q,
            "theta_dot": thd,
            "r_dot": rd,
            "phi_dot": phd,
            "dphi_dtheta": dphi,
            "t_rel": t_rel,
        }

    theta_ref = math.radians(problem.trajectory.phi_reference_deg)
    phi = math.radians(problem.trajectory.phi_start_deg)
    t_start = 0.0
    arrays: dict[str, list[np.ndarray]] = {
        k: [] for k in ("time", "theta", "phi", "position", "velocity", "normal", "stage")
    }
    phi_at_starts: list[float | None] = []
    for i in range(layout.stages):
        a, b = float(edges[i]), float(edges[i + 1])
        h = b - a
        ctl = controls[i]
        prof = [np.asarray(v).ravel() for v in tr.stage_profile_function(a, b, ctl, cone, p)]
        lo = a
        if i == 0 and theta_ref > a:
            lo = min(theta_ref, a + 0.5 * h)
        phi_at_starts.append(math.degrees(phi) if lo == a else None)
        # Eq 5 in s = log(theta): d phi / d s = theta d phi / d theta is smooth near the pole;
        # composite panels, because 1/D in Eq 5 can be steep where theta_dot^2 gets small
        edges_s = np.linspace(math.log(lo), math.log(b), _PHI_PANELS + 1)
        half = np.diff(edges_s) / 2.0
        s_nodes = (edges_s[:-1, None] + (phi_rule.nodes[None, :] + 1.0) * half[:, None]).ravel()
        dphi_ds = np.exp(s_nodes) * state_at(np.exp(s_nodes), prof, a, h, ctl)["dphi_dtheta"]
        dphi_ds = dphi_ds.reshape(_PHI_PANELS, -1)
        panel_totals = half * (dphi_ds @ phi_rule.weights)
        before = np.concatenate([[0.0], np.cumsum(panel_totals)])

        def phi_of(
            th: np.ndarray,
            edges_s: np.ndarray = edges_s,
            half: np.ndarray = half,
            phi0: float = phi,
            dphi_ds: np.ndarray = dphi_ds,
            before: np.ndarray = before,
        ) -> np.ndarray:
            s_th = np.log(th)
            j = np.clip(np.searchsorted(edges_s, s_th, side="right") - 1, 0, _PHI_PANELS - 1)
            x = (s_th - edges_s[j]) / half[j] - 1.0
            # every target against its own panel's nodal values, all targets at once
            partial = half[j] * np.einsum("ij,ij->i", phi_rule.integration_matrix(x), dphi_ds[j])
            return phi0 + before[j] + partial

        def time_radius_of(
            th: np.ndarray,
            prof: list[np.ndarray] = prof,
            a: float = a,
            h: float = h,
            ctl: Any = ctl,
        ) -> tuple[np.ndarray, np.ndarray]:
            # only t (Eq 12) and r are needed here: no inner integrals, no Eq 9-11
            x_ref = 2.0 * (th - a) / h - 1.0
            t_rel = (h / 2.0) * rule.integrate(x_ref, prof[8])
            r = np.asarray(tr.mapped("radius_function", th.size)(th.reshape(1, -1))).ravel()
            return t_rel, r

        # Eq 9 must hold between the quadrature nodes too (up to the stage end, past the last node)
        grid = np.linspace(a if i > 0 else lo, b, 801)
        q_grid = state_at(grid, prof, a, h, ctl)["q"]
        if not np.all(q_grid > 0):
            raise TrajectoryDoesNotExist(i, math.degrees(float(grid[np.argmax(~(q_grid > 0))])))
        th = _sample_angles(lo, b, m, max_step, phi_of, time_radius_of, mu)
        st = state_at(th, prof, a, h, ctl)
        phis = phi_of(th)
        t = t_start + st["t_rel"]
        sth, cth, sph, cph = np.sin(th), np.cos(th), np.sin(phis), np.cos(phis)
        e_r = np.stack([sth * cph, sth * sph, cth], axis=1)
        e_t = np.stack([cth * cph, cth * sph, -sth], axis=1)
        e_p = np.stack([-sph, cph, np.zeros_like(th)], axis=1)
        r = st["r"][:, None]
        arrays["position"].append(r * e_r)
        arrays["velocity"].append(
            st["r_dot"][:, None] * e_r
            + (r * st["theta_dot"][:, None]) * e_t
            + (r * sth[:, None] * st["phi_dot"][:, None]) * e_p
        )
        arrays["normal"].append(
            cos_a * e_r + st["n_theta"][:, None] * e_t + st["n_phi"][:, None] * e_p
        )
        arrays["time"].append(t)
        arrays["theta"].append(th)
        arrays["phi"].append(phis)
        arrays["stage"].append(np.full(th.size, i))
        phi = float(phis[-1])
        # the next stage starts when this one ends (Eq 22): its last sample is the full integral
        t_start = float(t[-1])

    cat = {k: np.concatenate(v) for k, v in arrays.items()}
    normal = cat["normal"] / np.linalg.norm(cat["normal"], axis=1, keepdims=True)
    return {
        "schema": TRAJECTORY_SCHEMA,
        "source": "sail_nlp.semi_analytic",
        "mu": mu,
        "beta": beta,
        "theta_end": float(edges[-1]),
        "time": cat["time"].tolist(),
        "position": cat["position"].tolist(),
        "velocity": cat["velocity"].tolist(),
        "sail_normal": normal.tolist(),
        "stage": cat["stage"].astype(int).tolist(),
        "theta": cat["theta"].tolist(),
        "phi": cat["phi"].tolist(),
        "control_law": _control_law_record(problem, layout, controls, edges, cone),
        "surface": _surface_record(problem, edges),
        "_phi_at_stage_starts_deg": phi_at_starts,
    }


class TrajectoryDoesNotExist(Exception):
    """theta_dot^2 <= 0 somewhere in a stage (Eq 9): the semi-analytic trajectory ends there."""

    def __init__(self, stage: int, theta_deg: float) -> None:
        self.stage = stage
        self.theta_deg = theta_deg
        super().__init__(
            f"theta_dot^2 <= 0 from theta = {theta_deg:.4f} deg in stage {stage} (Eq 9), between "
            "the quadrature nodes: the trajectory does not exist up to the stage end, so Eq 12 "
            "has no real value there."
        )


def _does_not_exist(result: EvaluationResult, exc: TrajectoryDoesNotExist) -> EvaluationResult:
    from dataclasses import replace

    return replace(
        result,
        success=False,
        status="Trajectory_Does_Not_Exist",
        message=str(exc),
        flight_time_days=float("nan"),
    )


def _sample_angles(
    lo: float, hi: float, minimum: int, max_step: float, phi_of: Any, time_radius_of: Any, mu: float
) -> np.ndarray:
    """Polar angles of the samples of one stage.

    At least ``minimum`` samples, and no step larger than ``max_step`` in the combined angle
    ``sqrt(d theta^2 + d phi^2 + (n d t)^2)``: near the pole the sail circles fast (Eq 5 behaves
    like ``1/theta^2``), so samples uniform in theta would skip whole turns; and close to the Sun
    the local mean motion ``n = sqrt(mu / r^3)`` sets the time scale that finite differences of
    the samples (the verifier's) must resolve.
    """
    fine = np.exp(np.linspace(math.log(lo), math.log(hi), 4001))
    fine[0], fine[-1] = lo, hi
    phis = phi_of(fine)
    t, r = time_radius_of(fine)
    mean_motion = np.sqrt(mu / r**3)
    d_orbit = 0.5 * (mean_motion[1:] + mean_motion[:-1]) * np.diff(t)
    step = np.sqrt(np.diff(fine) ** 2 + np.diff(phis) ** 2 + d_orbit**2)
    u = np.concatenate([[0.0], np.cumsum(step)])
    count = max(minimum, math.ceil(u[-1] / max_step) + 1)
    th = np.interp(np.linspace(0.0, u[-1], count), u, fine)
    th[0], th[-1] = lo, hi
    return th


def _control_law_record(
    problem: Problem, layout: Layout, controls: list[Any], edges: np.ndarray, cone: float
) -> dict[str, Any]:
    stages = []
    rule = layout.rule
    for i, ctl in enumerate(controls):
        rec: dict[str, Any] = {
            "theta_start_deg": math.degrees(edges[i]),
            "theta_end_deg": math.degrees(edges[i + 1]),
        }
        if layout.law == "periodic":
            rec["k"] = float(ctl)
        elif layout.law == "constant_clock":
            rec["clock_angle_deg"] = math.degrees(float(ctl))
        else:
            x = np.linspace(-1.0, 1.0, 101)
            rec["theta_deg"] = np.degrees(
                edges[i] + (x + 1.0) * (edges[i + 1] - edges[i]) / 2.0
            ).tolist()
            v = np.clip(rule.interpolation_matrix(x) @ ctl, -1.0, 1.0)
            rec["n_theta"] = (math.sin(cone) * v).tolist()
        stages.append(rec)
    law = {"periodic": "periodic", "constant_clock": "constant_clock", "free": "tabulated"}[
        layout.law
    ]
    return {"type": law, "cone_angle_deg": math.degrees(cone), "stages": stages}


def _surface_record(problem: Problem, edges: np.ndarray) -> dict[str, Any]:
    desc = problem.surface.describe()
    if desc["type"] in ("sphere", "cylinder"):
        return desc
    th = np.linspace(edges[0], edges[-1], 401)
    r = np.asarray(problem.surface.radius(th), dtype=float).ravel()
    return {"type": "tabulated", "theta": th.tolist(), "r": r.tolist(), "expression": desc}
