"""The surface-constraint model, symbolic in CasADi (paper Section 2, Eqs 2-12 and 20).

Every function here is element-wise and pure: it takes CasADi expressions (SX columns of
Gauss-Legendre nodes, usually) or floats and returns expressions, with no I/O and no state. The
quadrature that turns these integrands into stage quantities lives in
:mod:`sail_nlp.surface.transcription`.

Notation (paper and NOTES): ``alpha`` cone angle (constant), ``n_r = cos(alpha)``;
``n_theta(theta)``, ``n_phi(theta)`` the polar and azimuthal components of the sail normal
(Eq 2); ``G(theta)`` the constraint equation (Eq 3); ``theta_i`` the start of the current stage,
where the inner integrals restart (Eq 22, NOTES "Stages").

The inner integral of Eqs 7, 9, 10 and 12 is split as
``B(theta) = int_{theta_i}^{theta} n_theta G cos(theta - eta) d eta
           = cos(theta) C(theta) + sin(theta) S(theta)``
with the cumulative integrals ``C = int n_theta G cos(eta)`` and ``S = int n_theta G sin(eta)``
(NOTES, "Structure that makes the quadrature O(N)"). Eq 7 is implemented with lower limit
``theta_i`` (NOTES, misprint 2).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

Expr = Any  # a CasADi SX/MX/DM expression or a float


# --- Control laws (Eq 2, Eq 20) -------------------------------------------------------------


def periodic_n_theta(theta: Expr, k: Expr, sin_alpha: Expr) -> Expr:
    """Polar component of the periodic control, Eq 20: ``n_theta = sin(alpha) sin(k theta)``.

    The paper prints the factor as ``sqrt(1 - n_r^2)``; with a negative cone angle it is
    ``sin(alpha) < 0`` (NOTES, "Signs"), which makes ``n_theta < 0`` near the start.
    """
    return sin_alpha * ca.sin(k * theta)


def periodic_n_phi(theta: Expr, k: Expr, sin_alpha: Expr) -> Expr:
    """Azimuthal component of the periodic control, Eq 20: ``n_phi = sin(alpha) cos(k theta)``."""
    return sin_alpha * ca.cos(k * theta)


def constant_clock_n_theta(delta: Expr, sin_alpha: Expr) -> Expr:
    """Polar component for a constant clock angle delta_0, Eq 2: ``sin(alpha) cos(delta_0)``."""
    return sin_alpha * ca.cos(delta)


def constant_clock_n_phi(delta: Expr, sin_alpha: Expr) -> Expr:
    """Azimuthal component for a constant clock angle delta_0, Eq 2: ``sin(alpha) sin(delta_0)``."""
    return sin_alpha * ca.sin(delta)


def normalized_n_phi(n_theta: Expr, sin_alpha: Expr) -> Expr:
    """``n_phi`` from the normalization of Eq 2 for a free ``n_theta`` (sign of ``sin(alpha)``).

    ``n_r^2 + n_theta^2 + n_phi^2 = 1`` with ``n_r = cos(alpha)`` gives
    ``|n_phi| = sqrt(sin^2(alpha) - n_theta^2)``; the sign is taken as that of ``sin(alpha)``,
    the sign the periodic law (Eq 20) has at the start.
    """
    return ca.sign(sin_alpha) * ca.sqrt(ca.fmax(sin_alpha**2 - n_theta**2, 0.0))


# --- Trajectory equations (Eqs 3-12) ----------------------------------------------------------


def radius_from_constraint(r_start: Expr, cumulative_g: Expr) -> Expr:
    """Radial equation, Eq 4: ``r(theta) = r_0 exp(int_{theta_0}^{theta} G(nu) d nu)``."""
    return r_start * ca.exp(cumulative_g)


def polar_bracket(theta: Expr, n_theta: Expr, c_cum: Expr, s_cum: Expr) -> Expr:
    """The bracket of Eqs 9, 10 and 12: ``D = 2 n_theta(theta) + B(theta)`` (B of Eq 7).

    ``B = cos(theta) C + sin(theta) S`` with the cumulative integrals ``C, S`` of
    ``n_theta G cos`` and ``n_theta G sin`` from the stage start.
    """
    return 2.0 * n_theta + ca.cos(theta) * c_cum + ca.sin(theta) * s_cum


def theta_dot_squared(beta: float, mu: float, n_r: Expr, r: Expr, d_over_g: Expr) -> Expr:
    """Eq 9 squared: ``theta_dot^2 = beta mu n_r^2 D / (r^3 G)``, written with ``q = D / G``.

    ``q`` has a finite limit at the pole, where ``D`` and ``G`` both vanish (NOTES).
    """
    return beta * mu * n_r**2 * d_over_g / r**3


def theta_dot(beta: float, mu: float, n_r: Expr, r: Expr, d_over_g: Expr) -> Expr:
    """Polar rate, Eq 9 (positive root: theta increases along the flight), rad/day."""
    return ca.sqrt(theta_dot_squared(beta, mu, n_r, r, d_over_g))


def r_dot(r: Expr, g: Expr, theta_rate: Expr) -> Expr:
    """Radial rate from the constraint equation, Eq 3 (equivalently Eq 10): ``r G theta_dot``."""
    return r * g * theta_rate


def dphi_dtheta(theta: Expr, n_phi: Expr, a_cum: Expr, bracket: Expr) -> Expr:
    """Integrand of the azimuthal equation, Eq 5: ``(2 n_phi + A) / (sin(theta) (2 n_theta + B))``.

    ``A`` is Eq 6 (the cumulative integral of ``n_phi G``) and ``bracket = 2 n_theta + B``.
    """
    return (2.0 * n_phi + a_cum) / (ca.sin(theta) * bracket)


def phi_dot(theta: Expr, n_phi: Expr, a_cum: Expr, bracket: Expr, theta_rate: Expr) -> Expr:
    """Azimuthal rate, Eq 11: ``phi_dot = (d phi / d theta) theta_dot``, rad/day."""
    return dphi_dtheta(theta, n_phi, a_cum, bracket) * theta_rate


def flight_time_integrand(beta: float, mu: float, n_r: Expr, r: Expr, d_over_g: Expr) -> Expr:
    """Integrand of the flight time, Eq 12, day/rad.

    ``dt/dtheta = sqrt(r^3 G / (beta mu n_r^2 D)) = sqrt(r^3 / (beta mu n_r^2 q))``.
    """
    return ca.sqrt(r**3 / (beta * mu * n_r**2 * d_over_g))


def lrl_j(beta: float, mu: float, n_r: Expr, g_start: Expr, n_theta_start: Expr) -> Expr:
    """Complete trajectory characterization condition, Eq 8 (as printed), AU^3/day^2.

    ``J = -mu + beta mu n_r^3 + (2 beta mu / G(theta_0)) n_r^2 (1 - n_r^2) / n_theta(theta_0)``;
    a solution is not extraneous only if ``J >= 0``. At the pole ``G n_theta = 0`` and J is
    formally +inf (NOTES); callers must not evaluate it there.
    """
    return (
        -mu
        + beta * mu * n_r**3
        + 2.0 * beta * mu * n_r**2 * (1.0 - n_r**2) / (g_start * n_theta_start)
    )
