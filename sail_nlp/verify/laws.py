"""The control law and the constraint surface of a trajectory (Eqs 2, 3, 8, 16 and 20).

What the surface constraint approach adds to a trajectory file: the sail normal as a law of the
polar angle (fed back from the state by the re-propagation), the surface ``r(theta)`` with its
``G = (dr/dtheta)/r``, and the paper's condition Eq 8 built from them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from sail_nlp.verify.dynamics import FloatArray


@dataclass(frozen=True)
class LawStage:
    """One stage of a control law (angles in radians)."""

    theta_start: float
    theta_end: float
    k: float | None = None
    clock_angle: float | None = None
    theta_table: FloatArray | None = None
    n_theta_table: FloatArray | None = None


@dataclass(frozen=True, eq=False)
class ControlLaw:
    """Sail normal as a law of the polar angle (Eq 2 with a constant cone angle).

    Eq 2 with a constant cone angle alpha (``n_r = cos(alpha)``), and per stage either the periodic
    law of Eq 20 (``n_theta = sin(alpha) sin(k theta)``, ``n_phi = sin(alpha) cos(k theta)``; with a
    negative cone angle ``sin(alpha) < 0``, NOTES "Signs"), a constant clock angle delta
    (``n_theta = sin(alpha) cos(delta)``, ``n_phi = sin(alpha) sin(delta)``, Section 3.2), or a
    tabulated ``n_theta(theta)`` interpolated linearly with
    ``n_phi = sign(sin(alpha)) sqrt(sin^2(alpha) - n_theta^2)``.
    """

    type: str
    cone_angle: float
    stages: tuple[LawStage, ...]

    def components(self, theta: float, stage: int) -> tuple[float, float, float]:
        """Return ``(n_r, n_theta, n_phi)`` of Eq 2 at polar angle ``theta`` in ``stage``."""
        s = self.stages[stage]
        sin_a = math.sin(self.cone_angle)
        n_r = math.cos(self.cone_angle)
        if self.type == "periodic":
            return n_r, sin_a * math.sin(s.k * theta), sin_a * math.cos(s.k * theta)
        if self.type == "constant_clock":
            return n_r, sin_a * math.cos(s.clock_angle), sin_a * math.sin(s.clock_angle)
        n_theta = float(np.interp(theta, s.theta_table, s.n_theta_table))
        n_phi = math.copysign(math.sqrt(max(sin_a * sin_a - n_theta * n_theta, 0.0)), sin_a)
        return n_r, n_theta, n_phi


@dataclass(frozen=True, eq=False)
class Surface:
    """Constraint surface of revolution ``r(theta)`` about +z, with ``G = (dr/dtheta)/r`` (Eq 3).

    ``sphere``: Eq 13, ``r = a cos(theta) +/- sqrt(R^2 - a^2 sin^2 theta)`` (Eq 14) and
    ``G = -/+ a sin(theta) / sqrt(R^2 - a^2 sin^2 theta)`` (Eq 16), upper/lower root;
    ``cylinder``: ``r sin(theta) = rho``, ``G = -cot(theta)``; ``tabulated``: ``r(theta)`` by a
    not-a-knot cubic spline of the samples, ``G`` from its derivative.
    """

    type: str
    a: float = 0.0
    radius: float = 0.0
    upper: bool = True
    rho: float = 0.0
    spline: CubicSpline | None = None

    def r_of_theta(self, theta: FloatArray | float) -> FloatArray:
        """Radius of the surface at polar angle ``theta`` (NaN where it has no point)."""
        th = np.asarray(theta, dtype=float)
        if self.type == "sphere":
            disc = self.radius**2 - (self.a * np.sin(th)) ** 2
            with np.errstate(invalid="ignore"):
                root = np.sqrt(disc)
            return self.a * np.cos(th) + (root if self.upper else -root)
        if self.type == "cylinder":
            with np.errstate(divide="ignore"):
                return self.rho / np.sin(th)
        return self.spline(th)

    def constraint_g(self, theta: float) -> float:
        """``G(theta)`` of the constraint equation (Eq 3; Eq 16 for the sphere)."""
        if self.type == "sphere":
            s = math.sqrt(max(self.radius**2 - (self.a * math.sin(theta)) ** 2, 0.0))
            g = self.a * math.sin(theta) / s if s > 0 else math.copysign(math.inf, theta)
            return -g if self.upper else g
        if self.type == "cylinder":
            return -math.cos(theta) / math.sin(theta) if math.sin(theta) != 0 else -math.inf
        return float(self.spline(theta, 1) / self.spline(theta))


def law_normal(law: ControlLaw, position: FloatArray, stage: int) -> FloatArray:
    """Cartesian sail normal of a control law at ``position`` (Eq 2 in the spherical basis).

    At the pole the azimuth is ``atan2(y, x)`` (0 when x = y = 0), which fixes the basis there.
    """
    x, y, z = position
    r = math.sqrt(x * x + y * y + z * z)
    rho = math.hypot(x, y)
    theta = math.atan2(rho, z)
    phi = math.atan2(y, x)
    st, ct, sp, cp = math.sin(theta), math.cos(theta), math.sin(phi), math.cos(phi)
    n_r, n_t, n_p = law.components(theta, stage)
    r_hat = position / r
    theta_hat = np.array([ct * cp, ct * sp, -st])
    phi_hat = np.array([-sp, cp, 0.0])
    n = n_r * r_hat + n_t * theta_hat + n_p * phi_hat
    return n / np.linalg.norm(n)


def lrl_j(law: ControlLaw, surface: Surface, beta: float, stage: int) -> tuple[float, str]:
    """Eq 8 as printed, divided by mu.

    ``J/mu = -1 + beta n_r^3 + (2 beta / G(theta_0)) n_r^2 (1 - n_r^2) / n_theta(theta_0)``.

    ``theta_0`` is the stage's ``theta_start``. Where ``G(theta_0) n_theta(theta_0) = 0`` (the pole:
    NOTES "Singularities") J is formally infinite; its sign is that of the limit from inside the
    stage. With ``n_r^2 (1 - n_r^2) = 0`` as well (cone 0 or 90 deg) J is 0/0 and NaN is returned.
    Returns ``(J/mu, note)``.
    """
    s = law.stages[stage]
    n_r, n_t, _ = law.components(s.theta_start, stage)
    g = surface.constraint_g(s.theta_start)
    num = n_r**2 * (1.0 - n_r**2)
    base = -1.0 + beta * n_r**3
    if g * n_t != 0 and math.isfinite(g):
        return base + 2.0 * beta * num / (g * n_t), ""
    if num == 0:
        return math.nan, "0/0: n_r^2 (1 - n_r^2) = 0 and G n_theta = 0"
    eps = 1e-7 * math.copysign(1.0, s.theta_end - s.theta_start)
    _, n_t_in, _ = law.components(s.theta_start + eps, stage)
    g_in = surface.constraint_g(s.theta_start + eps)
    return math.copysign(math.inf, g_in * n_t_in * num), "G(theta_0) n_theta(theta_0) = 0 (pole)"
