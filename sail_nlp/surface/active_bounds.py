"""Which bounds of the flight-time NLP (Eq 22) are active at an optimum, with their multipliers.

An active bound decides the answer: the cylinder mission's first k sitting at the default
``k_max = 3`` is a flight time that a larger ``k_max`` shortens. :func:`active_bounds` reads the
primal point and IPOPT's multipliers (``lam_x`` for the decision variables, ``lam_g`` for the
constraints) of the best start and lists every bound that holds with equality: the stage
controls at ``k_min``/``k_max`` (or the clock-angle bounds, or ``|n_theta| = |sin(alpha)|`` for
the free law), the transitions at their bounds, a free cone at its bound, a stage at its
minimum width, the lifted ``q = D/G`` at its floor ``min_d_over_g`` (theta_dot^2 > 0, Eq 9) and
Eq 8 when it is imposed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from sail_nlp.surface.results import ActiveBound
from sail_nlp.surface.spec import Problem
from sail_nlp.surface.transcription import Layout

#: A bound is active when the point is within this of it (times max(1, |bound|)), in the NLP's
#: units: IPOPT (``honor_original_bounds``, tol 1e-10) leaves an active bound within ~1e-9.
ACTIVE_TOL = 1e-6
_DEG = 180.0 / math.pi


def _near(x: np.ndarray, bound: np.ndarray) -> np.ndarray:
    finite = np.isfinite(bound)
    gap = np.abs(x - np.where(finite, bound, 0.0))
    return finite & (gap <= ACTIVE_TOL * np.maximum(1.0, np.abs(np.where(finite, bound, 0.0))))


def _sides(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """``(side, mask)``: where ``x`` is at its lower and at its upper bound (neither for a fixed
    variable, ``lo == hi``: that is a value, not a bound)."""
    fixed = np.isfinite(lo) & (lo == hi)
    return [("lower", _near(x, lo) & ~fixed), ("upper", _near(x, hi) & ~fixed)]


def _group(
    quantity: str,
    stage_of: np.ndarray,
    x: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    lam: np.ndarray,
    keys: tuple[str, str],
    to_file: float,
    unit: str,
    value_of: float | None = None,
) -> list[ActiveBound]:
    """Active bounds of one block of variables or constraints, one entry per stage and side.

    ``stage_of`` gives each entry's stage (0-based, -1 for none); ``to_file`` converts one NLP
    unit of the bound to the file's (radians to degrees: 180/pi), so dT/d(file unit) is
    ``-lam / to_file``.
    """
    out = []
    for side, mask in _sides(x, lo, hi):
        for stage in sorted({int(s) for s in stage_of[mask]}):
            sel = mask & (stage_of == stage)
            bound = (lo if side == "lower" else hi)[sel][0]
            multiplier = float(np.sum(lam[sel]))
            out.append(
                ActiveBound(
                    quantity=quantity,
                    stage_index=None if stage < 0 else stage,
                    bound=keys[0] if side == "lower" else keys[1],
                    side=side,
                    value=float(bound * to_file if value_of is None else value_of),
                    unit=unit,
                    multiplier=multiplier,
                    sensitivity=-multiplier / to_file,
                    entries=int(np.sum(sel)),
                    of_entries=int(np.sum(stage_of == stage)),
                )
            )
    return out


def _control_keys(law: str) -> tuple[str, tuple[str, str], float, str]:
    """The stage control of a law: its name, the file keys of its bounds, to-file factor, unit."""
    if law == "periodic":
        return "k", ("control.k_min", "control.k_max"), 1.0, ""
    if law == "constant_clock":
        keys = ("control.clock_angle_min_deg", "control.clock_angle_max_deg")
        return "clock_angle_deg", keys, _DEG, "deg"
    # |n_theta| <= |sin(alpha)|: the normalization of Eq 2, not a key of the file
    return "n_theta", ("Eq 2", "Eq 2"), 1.0, ""


def _blocks(
    layout: Layout,
) -> list[tuple[str, np.ndarray, slice, str, tuple[str, str], float, str]]:
    """The NLP's bounded blocks: (quantity, the stage of each entry (-1: none), the entries, of x
    or of g, the file keys of the lower and upper bound, NLP-to-file factor, file unit)."""
    stages, nq = layout.stages, layout.n_lifted
    quantity, keys, to_file, unit = _control_keys(layout.law)
    width = "optimization.min_stage_width_deg"
    floor = "optimization.min_d_over_g"
    return [
        (
            quantity,
            np.repeat(np.arange(stages), layout.controls_per_stage),
            layout.sl_controls,
            "x",
            keys,
            to_file,
            unit,
        ),
        (  # transition i starts stage i + 1
            "transition",
            np.arange(1, stages),
            layout.sl_transitions,
            "x",
            ("optimization.transition_min_deg", "optimization.transition_max_deg"),
            _DEG,
            "deg",
        ),
        (
            "cone",
            np.array([-1]),
            slice(layout.i_cone, layout.i_cone + 1),
            "x",
            ("sail.cone_angle_min_deg", "sail.cone_angle_max_deg"),
            _DEG,
            "deg",
        ),
        (
            "q",
            np.repeat(np.arange(stages), layout.nodes),
            layout.sl_lifted,
            "x",
            (floor, floor),
            1.0,
            "",
        ),
        (
            "stage_width",
            np.arange(stages),
            slice(nq, nq + stages),
            "g",
            (width, width),
            _DEG,
            "deg",
        ),
        # Eq 8 (J/mu >= 0 at the start of stages 2..n), imposed by require_lrl_nonnegative
        (
            "lrl_j",
            np.arange(1, stages),
            slice(nq + stages, layout.n_g),
            "g",
            ("Eq 8", "Eq 8"),
            1.0,
            "",
        ),
    ]


def active_bounds(
    problem: Problem,
    layout: Layout,
    bounds: Mapping[str, np.ndarray],
    solution: Mapping[str, np.ndarray],
) -> tuple[ActiveBound, ...]:
    """The bounds active at ``solution`` (IPOPT's ``x``, ``g``, ``lam_x``, ``lam_g``).

    ``bounds`` are the ``lbx, ubx, lbg, ubg`` the NLP was solved with (the layout's order:
    controls, transitions, cone, lifted q; then q equalities, stage widths, Eq 8).
    """
    x, g = solution["x"], solution["g"]
    lam_x, lam_g = solution["lam_x"], solution["lam_g"]
    lbx, ubx, lbg, ubg = bounds["lbx"], bounds["ubx"], bounds["lbg"], bounds["ubg"]
    out: list[ActiveBound] = []
    for name, stage_of, sl, of, block_keys, factor, block_unit in _blocks(layout):
        value, lo, hi, lam = (x, lbx, ubx, lam_x) if of == "x" else (g, lbg, ubg, lam_g)
        out += _group(
            name,
            stage_of,
            value[sl],
            lo[sl],
            hi[sl],
            lam[sl],
            block_keys,
            factor,
            block_unit,
            value_of=problem.optimization.min_d_over_g if name == "q" else None,
        )
    return tuple(out)


__all__ = ["ACTIVE_TOL", "active_bounds"]
