"""Boundary data in canonical units: the initial state, the terminal set and the NLP's parameters.

Canonical units: length 1 AU, time ``1 / sqrt(mu)`` days, so ``mu = 1`` and velocities are in
``sqrt(mu)`` AU/day. The terminal set is one of a few kinds (:func:`_terminal_kind`), each a
CasADi constraint function of the final state (:func:`_terminal_g`) whose numbers are NLP
parameters (:func:`_parameters`), so one built NLP serves every target of its kind.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from sail_nlp.exact.config import (
    CircularInitial,
    ExactConfig,
    PointTarget,
    RadiusLatitudeTarget,
    StateInitial,
)
from sail_nlp.exact.semi_analytic import semi_analytic_sphere_periodic

_N_TERM_P = 6  # length of the terminal parameter vector
#: Parameters before the interval fractions: beta, the terminal vector, sphere a and R, and the
#: initial angular-momentum direction h0 (3).
N_FIXED_P = 1 + _N_TERM_P + 2 + 3


def _canonical_initial(cfg: ExactConfig) -> np.ndarray:
    """Initial state [r, v] in canonical units (AU, sqrt(mu) AU/day)."""
    dim = 2 if cfg.planar else 3
    vu = math.sqrt(cfg.mu)
    ini = cfg.initial
    if isinstance(ini, StateInitial):
        r = np.asarray(ini.position, float)[:dim]
        v = np.asarray(ini.velocity, float)[:dim] / vu
    elif isinstance(ini, CircularInitial):
        vc = 1.0 / math.sqrt(ini.radius)
        inc = math.radians(ini.inclination_deg)
        r = np.array([ini.radius, 0.0, 0.0])[:dim]
        v = (vc * np.array([0.0, math.cos(inc), math.sin(inc)]))[:dim]
    else:
        st = semi_analytic_sphere_periodic(
            ini.theta_deg, ini.theta_deg + 1e-6, ini.k, ini.cone_deg, cfg.beta, cfg.mu, ini.a, ini.R
        )
        r = st["position"][0][:dim]
        v = st["velocity"][0][:dim] / vu
    return np.concatenate([r, v])


def _terminal_kind(cfg: ExactConfig) -> str:
    """The kind of the terminal set, which fixes the form of its constraints."""
    t = cfg.terminal
    if isinstance(t, PointTarget):
        return "state" if t.velocity is not None else "position"
    if isinstance(t, RadiusLatitudeTarget):
        return "radius_latitude"
    if cfg.planar:
        return "circular_planar"
    return "circular_coplanar" if t.inclination_deg is None else "circular_inclined"


def _terminal_g(kind: str, xf: Any, pt: Any, h0: Any, dim: int) -> Any:
    """Terminal constraints (= 0) on the final state ``xf``; ``pt`` the terminal parameters and
    ``h0`` the initial angular-momentum direction (see :func:`_parameters`)."""
    r, v = xf[:dim], xf[dim:]
    if kind == "position":
        return r - pt[:dim]
    if kind == "state":
        return ca.vertcat(r - pt[:dim], v - pt[dim : 2 * dim])
    if kind == "radius_latitude":
        rf, cth = pt[0], pt[1]
        return ca.vertcat(ca.sqrt(ca.sumsqr(r)) - rf, r[2] - rf * cth)
    rf = pt[0]
    circ = [ca.sqrt(ca.sumsqr(r)) - rf, ca.dot(r, v), ca.sumsqr(v) - 1.0 / rf]
    if kind == "circular_planar":
        return ca.vertcat(circ[0], circ[1], r[0] * v[1] - r[1] * v[0] - ca.sqrt(rf))
    if kind == "circular_coplanar":
        return ca.vertcat(ca.dot(r, h0), ca.dot(v, h0), *circ)
    # circular_inclined: pt[1] = cos(i)
    hz = r[0] * v[1] - r[1] * v[0]
    return ca.vertcat(hz - ca.sqrt(rf) * pt[1], *circ)


def _parameters(
    cfg: ExactConfig, x0: np.ndarray, fracs: list[np.ndarray] | None = None
) -> np.ndarray:
    """The NLP's parameter vector: the :data:`N_FIXED_P` fixed entries, then the interval
    fractions of every phase (``fracs``)."""
    dim = 2 if cfg.planar else 3
    p = np.zeros(N_FIXED_P)
    p[0] = cfg.beta
    t = cfg.terminal
    vu = math.sqrt(cfg.mu)
    if isinstance(t, PointTarget):
        p[1 : 1 + dim] = np.asarray(t.position, float)[:dim]
        if t.velocity is not None:
            p[1 + dim : 1 + 2 * dim] = np.asarray(t.velocity, float)[:dim] / vu
    elif isinstance(t, RadiusLatitudeTarget):
        p[1] = t.radius
        p[2] = math.cos(math.radians(t.theta_deg))
    else:
        p[1] = t.radius
        if t.inclination_deg is not None:
            p[2] = math.cos(math.radians(t.inclination_deg))
    if cfg.sphere is not None:
        p[7], p[8] = cfg.sphere.a, cfg.sphere.R
    if dim == 3:
        h = np.cross(x0[:3], x0[3:])
        p[9:12] = h / np.linalg.norm(h)
    if fracs:
        p = np.concatenate([p, *fracs])
    return p


def _terminal_radius(cfg: ExactConfig) -> float | None:
    """Radius of the terminal set, AU (of the target point for a point target)."""
    t = cfg.terminal
    if isinstance(t, PointTarget):
        return float(np.linalg.norm(t.position))
    return t.radius
