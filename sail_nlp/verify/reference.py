"""Exact solutions of Eq 1 in the trajectory schema, for validating the verifier.

Used by tests/test_verify.py, scripts/verify_probe_optima.py and the example trajectory
(docs/examples/trajectory_example.json).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sail_nlp.constants import MU_SUN
from sail_nlp.verify.dynamics import FloatArray, polar_angle
from sail_nlp.verify.schema import SCHEMA


def _trajectory_dict(
    time, position, velocity, normal, mu, beta, source, **extra: Any
) -> dict[str, Any]:
    out: dict[str, Any] = {
        "schema": SCHEMA,
        "mu": mu,
        "beta": beta,
        "source": source,
        "time": np.asarray(time).tolist(),
        "position": np.asarray(position).tolist(),
        "velocity": np.asarray(velocity).tolist(),
        "sail_normal": np.asarray(normal).tolist(),
        "stage": [0] * len(time),
        "theta": polar_angle(np.asarray(position)).tolist(),
    }
    out.update({k: v for k, v in extra.items() if v is not None})
    return out


def _meridian_fields(
    cone_angle_deg: float,
    theta_start_deg: float,
    theta_end: float,
    grid: FloatArray,
    r_grid: FloatArray,
) -> dict[str, Any]:
    """The optional fields of a one-stage meridian-plane arc: a ``constant_clock`` law (clock 0),
    the surface ``r(theta)`` tabulated on ``grid`` (radians) and ``theta_end`` (radians)."""
    return {
        "control_law": {
            "type": "constant_clock",
            "cone_angle_deg": cone_angle_deg,
            "stages": [
                {
                    "theta_start_deg": theta_start_deg,
                    "theta_end_deg": math.degrees(theta_end),
                    "clock_angle_deg": 0.0,
                }
            ],
        },
        "surface": {"type": "tabulated", "theta": grid.tolist(), "r": r_grid.tolist()},
        "theta_end": float(theta_end),
    }


def solve_kepler(mean_anomaly: FloatArray, e: float) -> FloatArray:
    """Eccentric anomaly E of Kepler's equation ``M = E - e sin E`` (Newton, machine precision)."""
    m = np.asarray(mean_anomaly, dtype=float)
    big_e = m + e * np.sin(m)
    for _ in range(50):
        step = (big_e - e * np.sin(big_e) - m) / (1.0 - e * np.cos(big_e))
        big_e = big_e - step
        if np.all(np.abs(step) <= 4 * np.finfo(float).eps * np.maximum(1.0, np.abs(big_e))):
            break
    return big_e


def sun_facing_kepler_trajectory(
    beta: float = 0.15,
    n_samples: int = 400,
    t_end: float | None = None,
    r0: float = 1.0,
    mu: float = MU_SUN,
    theta_perihelion_deg: float | None = None,
) -> dict[str, Any]:
    """Exact solution of Eq 1 for a sun-facing sail (cone 0, ``n = r_hat``), in the schema.

    With ``n = r_hat`` Eq 1 is Kepler's problem with ``mu_eff = mu (1 - beta)``. Started at
    ``r0`` with the circular speed ``sqrt(mu/r0)`` perpendicular to ``r``, the sail is at the
    perihelion of an ellipse with ``h^2 = mu r0``, ``e = h^2/(mu_eff r0) - 1 = beta/(1 - beta)``
    and aphelion ``r0 (1 + e)/(1 - e) = r0/(1 - 2 beta)`` (bound for beta < 1/2).

    The orbit lies in the x-y plane, perihelion on +x, unless ``theta_perihelion_deg`` is given:
    then it lies in the x-z (meridian) plane with the perihelion at that polar angle and theta
    increasing; the arc must stay in 0 < theta < 180 deg, and the dict also carries a
    ``constant_clock`` control law with cone 0, the orbit as a ``tabulated`` surface
    ``r(theta) = p / (1 + e cos(theta - theta_p))`` and ``theta_end``.
    ``t_end`` defaults to one period.
    """
    if not 0 < beta < 0.5:
        raise ValueError(
            "the sun-facing orbit from circular speed is bound only for 0 < beta < 1/2"
        )
    mu_eff = mu * (1.0 - beta)
    e = beta / (1.0 - beta)
    a = r0 / (1.0 - e)
    b = a * math.sqrt(1.0 - e * e)
    n_mean = math.sqrt(mu_eff / a**3)
    if t_end is None:
        t_end = 2.0 * math.pi / n_mean
    t = np.linspace(0.0, t_end, n_samples)
    big_e = solve_kepler(n_mean * t, e)
    e_dot = n_mean / (1.0 - e * np.cos(big_e))
    xy = np.column_stack((a * (np.cos(big_e) - e), b * np.sin(big_e)))
    vxy = np.column_stack((-a * np.sin(big_e) * e_dot, b * np.cos(big_e) * e_dot))
    extra: dict[str, Any] = {}
    if theta_perihelion_deg is None:
        p_hat, q_hat = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    else:
        tp = math.radians(theta_perihelion_deg)
        p_hat = np.array([math.sin(tp), 0.0, math.cos(tp)])
        q_hat = np.array([math.cos(tp), 0.0, -math.sin(tp)])
    position = np.outer(xy[:, 0], p_hat) + np.outer(xy[:, 1], q_hat)
    velocity = np.outer(vxy[:, 0], p_hat) + np.outer(vxy[:, 1], q_hat)
    normal = position / np.linalg.norm(position, axis=1, keepdims=True)
    if theta_perihelion_deg is not None:
        true_anomaly = np.unwrap(np.arctan2(xy[:, 1], xy[:, 0]))
        theta = tp + true_anomaly
        if theta[-1] >= math.pi or theta[0] <= 0:
            raise ValueError("the meridian arc must stay inside 0 < theta < 180 deg")
        p_semi = a * (1.0 - e * e)
        grid = np.linspace(max(theta[0] - 0.1, 1e-3), min(theta[-1] + 0.1, math.pi - 1e-3), 600)
        r_grid = p_semi / (1.0 + e * np.cos(grid - tp))
        extra = _meridian_fields(0.0, math.degrees(theta[0]), theta[-1], grid, r_grid)
    return _trajectory_dict(
        t,
        position,
        velocity,
        normal,
        mu,
        beta,
        "sail_nlp.verify.sun_facing_kepler_trajectory",
        **extra,
    )


def log_spiral_parameters(cone_angle_deg: float, spiral_angle_deg: float) -> tuple[float, float]:
    """Lightness number and ``kappa`` of the logarithmic spiral (McInnes 2004, ch. 4).

    Planar motion with a constant cone angle alpha and velocity at a constant angle gamma to the
    transverse direction, ``v^2 = kappa mu / r`` (so ``r_dot = v sin gamma``,
    ``r psi_dot = v cos gamma``, ``r = r0 exp(tan(gamma) psi)``). Eq 1 in polar coordinates then
    gives, radially, ``kappa (cos^2 gamma + sin^2 gamma / 2) = 1 - beta cos^3 alpha`` and,
    transversely, ``kappa sin(gamma) cos(gamma) / 2 = beta cos^2(alpha) sin(alpha)``, hence

        beta  = 1 / (cos^3 alpha + cos^2 alpha sin alpha (2 + tan^2 gamma) / tan gamma)
        kappa = 2 beta cos^2 alpha sin alpha / (sin gamma cos gamma).

    Returns ``(beta, kappa)``.
    """
    al, ga = math.radians(cone_angle_deg), math.radians(spiral_angle_deg)
    ca, sa, tg = math.cos(al), math.sin(al), math.tan(ga)
    beta = 1.0 / (ca**3 + ca**2 * sa * (2.0 + tg * tg) / tg)
    kappa = 2.0 * beta * ca**2 * sa / (math.sin(ga) * math.cos(ga))
    return beta, kappa


def log_spiral_trajectory(
    cone_angle_deg: float = math.degrees(math.atan(1.0 / math.sqrt(2.0))),
    spiral_angle_deg: float = 5.0,
    n_samples: int = 400,
    t_end: float = 150.0,
    r0: float = 1.0,
    theta0_deg: float = 20.0,
    mu: float = MU_SUN,
) -> dict[str, Any]:
    """Exact logarithmic-spiral solution of Eq 1 in the x-z (meridian) plane, in the schema.

    The in-plane angle is the polar angle theta (so the spiral is a surface-constraint
    trajectory with constant ``G = tan(gamma)``, Eq 3). With ``beta, kappa`` from
    :func:`log_spiral_parameters`, ``r_dot = sin(gamma) sqrt(kappa mu / r)`` integrates to
    ``r(t) = (r0^(3/2) + 3/2 sin(gamma) sqrt(kappa mu) t)^(2/3)`` and
    ``theta = theta0 + ln(r/r0)/tan(gamma)``. The sail normal is
    ``n = cos(alpha) r_hat + sin(alpha) theta_hat``: a ``constant_clock`` law with clock 0. The
    dict carries the surface ``r0 exp(tan(gamma)(theta - theta0))`` as ``tabulated`` and
    ``theta_end``.
    """
    beta, kappa = log_spiral_parameters(cone_angle_deg, spiral_angle_deg)
    al, ga = math.radians(cone_angle_deg), math.radians(spiral_angle_deg)
    th0 = math.radians(theta0_deg)
    t = np.linspace(0.0, t_end, n_samples)
    c = math.sqrt(kappa * mu)
    r = (r0**1.5 + 1.5 * math.sin(ga) * c * t) ** (2.0 / 3.0)
    theta = th0 + np.log(r / r0) / math.tan(ga)
    if theta[-1] >= math.pi:
        raise ValueError("the spiral must stay inside 0 < theta < 180 deg")
    speed = np.sqrt(kappa * mu / r)
    r_hat = np.column_stack((np.sin(theta), np.zeros_like(theta), np.cos(theta)))
    theta_hat = np.column_stack((np.cos(theta), np.zeros_like(theta), -np.sin(theta)))
    position = r[:, None] * r_hat
    velocity = (speed * math.sin(ga))[:, None] * r_hat + (speed * math.cos(ga))[:, None] * theta_hat
    normal = math.cos(al) * r_hat + math.sin(al) * theta_hat
    grid = np.linspace(max(th0 - 0.1, 1e-3), min(theta[-1] + 0.1, math.pi - 1e-3), 600)
    r_grid = r0 * np.exp(math.tan(ga) * (grid - th0))
    return _trajectory_dict(
        t,
        position,
        velocity,
        normal,
        mu,
        beta,
        "sail_nlp.verify.log_spiral_trajectory",
        **_meridian_fields(cone_angle_deg, theta0_deg, theta[-1], grid, r_grid),
    )
