"""Constraint surfaces r(theta) and their constraint equations G(theta) (paper Eqs 3, 13-17).

A surface of revolution about the z axis is given by its radial equation r(theta); the
*constraint equation* (Eq 3) is ``r_dot = r G(theta) theta_dot``, i.e. ``G = (dr/dtheta) / r``.
Each surface builds CasADi expressions (element-wise, so a column of Gauss-Legendre nodes works)
and checks its own domain over a theta range.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import casadi as ca
import numpy as np

from sail_nlp.surface.expr import parse_expression


class Surface(Protocol):
    """What the model needs from a constraint surface."""

    def radius(self, theta: Any) -> Any:
        """r(theta), AU."""

    def constraint_g(self, theta: Any) -> Any:
        """G(theta) = (dr/dtheta) / r, Eq 3."""

    def domain_error(self, theta_lo: float, theta_hi: float) -> str | None:
        """A plain reason why r(theta) is undefined somewhere in the range, or None."""

    def describe(self) -> dict[str, Any]:
        """Plain-data description (for results and the trajectory schema)."""


def _grid(theta_lo: float, theta_hi: float, n: int = 2001) -> np.ndarray:
    return np.linspace(theta_lo, theta_hi, n)


@dataclass(frozen=True)
class DisplacedSphere:
    """Sphere of radius ``R`` centred at (0, 0, a): Eqs 13-17.

    ``x^2 + y^2 + (z - a)^2 = R^2`` gives ``r = a cos(theta) +/- sqrt(R^2 - a^2 sin^2(theta))``
    (Eq 14; the upper root is Eq 17) and ``G = -/+ a sin(theta) / sqrt(R^2 - a^2 sin^2(theta))``
    (Eq 16, upper sign with the upper root).
    """

    a: float
    R: float
    root: Literal["upper", "lower"] = "upper"

    @property
    def _sign(self) -> float:
        return 1.0 if self.root == "upper" else -1.0

    def radius(self, theta: Any) -> Any:
        """Eq 14 (Eq 17 for the upper root)."""
        s = ca.sqrt(self.R**2 - self.a**2 * ca.sin(theta) ** 2)
        return self.a * ca.cos(theta) + self._sign * s

    def constraint_g(self, theta: Any) -> Any:
        """Eq 16."""
        s = ca.sqrt(self.R**2 - self.a**2 * ca.sin(theta) ** 2)
        return -self._sign * self.a * ca.sin(theta) / s

    def domain_error(self, theta_lo: float, theta_hi: float) -> str | None:
        # Domain of Eq 14: R^2 >= a^2 sin^2(theta), and the chosen root must be positive.
        th = _grid(theta_lo, theta_hi)
        if theta_lo <= math.pi / 2 <= theta_hi:
            th = np.append(th, math.pi / 2)
        disc = self.R**2 - self.a**2 * np.sin(th) ** 2
        if np.any(disc < 0):
            bad = th[disc < 0]
            return (
                f"R^2 >= a^2 sin^2(theta) fails for theta in [{math.degrees(bad.min()):.4g}, "
                f"{math.degrees(bad.max()):.4g}] deg (a = {self.a} AU, R = {self.R} AU)"
            )
        r = self.a * np.cos(th) + self._sign * np.sqrt(disc)
        if np.any(r <= 0):
            bad = th[r <= 0]
            return (
                f"the {self.root} root r(theta) is not positive for theta in "
                f"[{math.degrees(bad.min()):.4g}, {math.degrees(bad.max()):.4g}] deg"
            )
        return None

    def describe(self) -> dict[str, Any]:
        return {"type": "sphere", "a": self.a, "R": self.R, "root": self.root}


@dataclass(frozen=True)
class Cylinder:
    """Cylinder ``r sin(theta) = rho`` (the authors' earlier surface): r = rho / sin(theta),
    G = -cot(theta)."""

    rho: float

    def radius(self, theta: Any) -> Any:
        return self.rho / ca.sin(theta)

    def constraint_g(self, theta: Any) -> Any:
        return -ca.cos(theta) / ca.sin(theta)

    def domain_error(self, theta_lo: float, theta_hi: float) -> str | None:
        if theta_lo <= 0.0 or theta_hi >= math.pi:
            return (
                "r = rho / sin(theta) is undefined at theta = 0 and 180 deg; keep theta in (0, 180)"
            )
        return None

    def describe(self) -> dict[str, Any]:
        return {"type": "cylinder", "rho": self.rho}


@dataclass(frozen=True)
class ExpressionSurface:
    """A user surface of revolution given by an expression r(theta), AU (theta in radians).

    G = (dr/dtheta) / r (Eq 3) is derived symbolically with CasADi.
    """

    expression: str
    parameters: Mapping[str, float] = field(default_factory=dict)
    source: str = "<problem>"
    key: str = "surface.r_au"

    def __post_init__(self) -> None:
        build = parse_expression(
            self.expression, "theta", self.parameters, source=self.source, key=self.key
        )
        t = ca.SX.sym("theta")
        r = build(t)
        g = ca.jacobian(r, t) / r
        object.__setattr__(self, "_fun", ca.Function("surface", [t], [r, g]))

    def _apply(self, theta: Any, which: int) -> Any:
        fun: ca.Function = self._fun  # type: ignore[attr-defined]
        if isinstance(theta, (ca.SX, ca.MX, ca.DM)) and theta.numel() > 1:
            col = ca.reshape(theta, -1, 1)
            out = fun.map(col.numel())(col.T)[which]
            return ca.reshape(out, theta.shape)
        if isinstance(theta, np.ndarray) and theta.size > 1:
            out = fun.map(theta.size)(theta.reshape(1, -1))[which]
            return np.asarray(out).reshape(theta.shape)
        return fun(theta)[which]

    def radius(self, theta: Any) -> Any:
        return self._apply(theta, 0)

    def constraint_g(self, theta: Any) -> Any:
        return self._apply(theta, 1)

    def domain_error(self, theta_lo: float, theta_hi: float) -> str | None:
        th = _grid(theta_lo, theta_hi)
        with np.errstate(all="ignore"):
            r = np.asarray(self.radius(th), dtype=float).ravel()
            g = np.asarray(self.constraint_g(th), dtype=float).ravel()
        bad = ~np.isfinite(r) | (r <= 0) | ~np.isfinite(g)
        if np.any(bad):
            return (
                f"r(theta) = {self.expression} is undefined or not positive for theta in "
                f"[{math.degrees(th[bad].min()):.4g}, {math.degrees(th[bad].max()):.4g}] deg"
            )
        return None

    def describe(self) -> dict[str, Any]:
        return {
            "type": "expression",
            "r_au": self.expression,
            "parameters": dict(self.parameters),
        }
