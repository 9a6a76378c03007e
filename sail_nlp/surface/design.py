"""Design vectors of a :class:`~sail_nlp.surface.spec.Problem`: user units to the NLP and back.

The NLP's decision vector (Eq 22) is ``[controls, transitions (rad), cone (rad)]`` followed by
the lifted ``q = D/G`` values; this module builds it from the file's units (k, clock angle in
degrees, transition angles in degrees), splits it into its parts, and moves a free-law design to
another number of nodes. It also gives the problem's NLP structure (:func:`layout_of`), its
transcription and its parameter vector, which every solve, evaluation and dense trajectory shares.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from sail_nlp.surface.quadrature import CompositeRule
from sail_nlp.surface.spec import Problem
from sail_nlp.surface.transcription import (
    DEFAULT_NODES_PER_ELEMENT,
    FlightTimeTranscription,
    Layout,
    get_transcription,
    nlp_parameters,
)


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
    """The (cached) transcription of Eq 22 for the problem's surface and layout."""
    return get_transcription(problem.surface, layout_of(problem, nodes))


def parameters_of(problem: Problem) -> np.ndarray:
    """The NLP parameter vector: beta, mu, theta_start and theta_end (rad)."""
    return nlp_parameters(
        problem.sail.beta,
        problem.mu,
        math.radians(problem.trajectory.theta_start_deg),
        math.radians(problem.trajectory.theta_end_deg),
    )


def edges_of(problem: Problem, transitions: np.ndarray) -> np.ndarray:
    """Stage edges in theta (rad): theta_start, the transitions, theta_end."""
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
        nodes_th = _nodes_of(edges_of(problem, transitions), layout.rule)
        ctl = np.concatenate([np.sin(k * th) for k, th in zip(controls, nodes_th)])
    return np.concatenate([ctl, transitions, [cone]])


def split_design(
    problem: Problem, layout: Layout, design: np.ndarray
) -> tuple[list[Any], np.ndarray, float]:
    """Per-stage controls (a node array each for the free law), transitions and cone (rad)."""
    ctl = design[layout.sl_controls]
    if layout.law == "free":
        controls = [ctl[i * layout.nodes : (i + 1) * layout.nodes] for i in range(layout.stages)]
    else:
        controls = list(ctl)
    return controls, np.asarray(design[layout.sl_transitions]), float(design[layout.i_cone])


def user_control(problem: Problem, c: Any) -> float | None:
    """A stage control in the file's units (k, or clock angle in degrees; None for free)."""
    if problem.control.law == "periodic":
        return float(c)
    if problem.control.law == "constant_clock":
        return math.degrees(float(c))
    return None


def refine_design(problem: Problem, design: np.ndarray, nodes: int) -> np.ndarray:
    """The same design on ``nodes`` nodes per stage (free law: interpolate n_theta)."""
    if problem.control.law != "free":
        return design
    src = layout_of(problem)
    interp = src.rule.interpolation_matrix(layout_of(problem, nodes).rule.nodes)
    controls, transitions, cone = split_design(problem, src, design)
    ctl = np.concatenate([interp @ c for c in controls])
    return np.concatenate([ctl, transitions, [cone]])
