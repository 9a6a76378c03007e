"""The paper's own method in SciPy: the baseline that sail_nlp is measured against.

Garrido & Esguerra (Adv. Space Res., 2023, Section 4) optimise the flight time of Eq 12 with
Brent's method for one stage and trust-region constrained optimisation for several stages
(Eq 22). This module does exactly that with plain NumPy/SciPy, as a user without sail_nlp would:

* :func:`flight_time` evaluates Eq 12 (and its multi-stage sum, Eq 22) either by *nested adaptive
  quadrature* (``method="quad"``: an inner :func:`scipy.integrate.quad` inside the outer one, the
  direct reading of Eq 12), or as a three-state ODE (``method="ivp"``) that uses
  ``cos(theta - eta) = cos(theta) cos(eta) + sin(theta) sin(eta)`` to turn the inner integral into
  two cumulative integrals integrated alongside the time by :func:`scipy.integrate.solve_ivp`.
  The second is the fastest honest adaptive SciPy evaluation of Eq 12.
* :func:`optimize_single_stage` is Brent's bounded method (:func:`scipy.optimize.minimize_scalar`,
  ``method="bounded"``).
* :func:`optimize_multistage` is :func:`scipy.optimize.minimize` with ``method="trust-constr"``,
  finite-difference gradients and a BFGS Hessian, bounds on every k and transition, and a linear
  constraint that keeps the stages ordered and at least ``min_stage_width`` wide.

Conventions (``../shared/paper/NOTES.md``): AU, days and radians throughout; only fields whose
name ends in ``_deg`` are in degrees. The control is Eq 20 with a negative cone angle,
``n_theta = sin(alpha) sin(k theta)``, ``n_phi = sin(alpha) cos(k theta)``, ``n_r = cos(alpha)``.
Each stage of Eq 22 is its own Eq 12 with theta_0 replaced by the stage's start theta_i, so the
inner integral restarts at every transition.

This module deliberately imports nothing from sail_nlp but the constants and the errors: it is
the independent reference, not a client of the CasADi model.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np
from scipy.integrate import quad, solve_ivp
from scipy.optimize import Bounds, LinearConstraint, minimize, minimize_scalar

from sail_nlp.constants import MU_SUN
from sail_nlp.inputs.errors import InputError

__all__ = [
    "PAPER_K_MAX",
    "BaselineProblem",
    "BaselineResult",
    "FlightTime",
    "flight_time",
    "optimize_multistage",
    "optimize_single_stage",
]

#: The upper bound on k implied by Table 1 (NOTES item 5); the paper never states it.
PAPER_K_MAX: float = 1.72659908

Method = Literal["quad", "ivp"]

# Offset (rad) of the one-sided limit at a 0/0 stage start (the pole); see _stage_rhs.
_POLE_STEP = 1e-5


@dataclass(frozen=True)
class BaselineProblem:
    """A flight-time problem on a surface of revolution, in the form Eq 12 needs.

    Parameters
    ----------
    beta
        Lightness number of the sail.
    cone_angle_deg
        Constant cone angle alpha, degrees; negative in the paper (sin alpha < 0).
    theta_start, theta_end
        Polar angles of departure and arrival, radians, ``theta_start < theta_end``.
    r_of_theta
        Radial equation r(theta), AU (Eq 4; Eq 17 for the displaced sphere).
    g_of_theta
        Constraint function G(theta) = r'/r (Eq 3; Eq 16 for the displaced sphere).
    mu
        Gravitational parameter, AU^3/day^2.
    """

    beta: float
    cone_angle_deg: float
    theta_start: float
    theta_end: float
    r_of_theta: Callable[[float], float] = field(repr=False)
    g_of_theta: Callable[[float], float] = field(repr=False)
    mu: float = MU_SUN

    def __post_init__(self) -> None:
        src = "BaselineProblem"
        if not (math.isfinite(self.beta) and self.beta > 0.0):
            raise InputError(src, "beta", f"must be a positive number, got {self.beta!r}")
        if not (math.isfinite(self.cone_angle_deg) and 0.0 < abs(self.cone_angle_deg) < 90.0):
            raise InputError(
                src,
                "cone_angle_deg",
                f"must lie strictly between -90 and 90 and be nonzero, got {self.cone_angle_deg!r}",
            )
        if not (math.isfinite(self.theta_start) and math.isfinite(self.theta_end)) or not (
            self.theta_start < self.theta_end
        ):
            raise InputError(
                src,
                "theta_end",
                f"need theta_start < theta_end, got {self.theta_start!r}, {self.theta_end!r}",
            )
        if not (math.isfinite(self.mu) and self.mu > 0.0):
            raise InputError(src, "mu", f"must be a positive number, got {self.mu!r}")

    @classmethod
    def solar_probe(
        cls,
        beta: float = 0.15,
        cone_angle_deg: float = -35.26,
        theta_end_deg: float = 80.0,
    ) -> BaselineProblem:
        """The solar probe of Section 4: a = R = 0.5 AU, pole to ``theta_end_deg``.

        With a = R Eq 17 reduces to r(theta) = cos(theta) AU and Eq 16 (upper root) to
        G(theta) = -tan(theta).
        """
        return cls(
            beta=beta,
            cone_angle_deg=cone_angle_deg,
            theta_start=0.0,
            theta_end=math.radians(theta_end_deg),
            r_of_theta=math.cos,
            g_of_theta=lambda theta: -math.tan(theta),
        )

    @property
    def n_r(self) -> float:
        """Radial component of the sail normal, cos(alpha) (Eq 2)."""
        return math.cos(math.radians(self.cone_angle_deg))

    @property
    def sin_alpha(self) -> float:
        """sin(alpha), the amplitude of n_theta and n_phi in Eq 20."""
        return math.sin(math.radians(self.cone_angle_deg))


class FlightTime(NamedTuple):
    """Flight time of Eq 22 (a sum of Eq 12 over the stages).

    Attributes
    ----------
    total_days
        Total flight time, days; ``inf`` if theta-dot (Eq 9) is not real somewhere.
    per_stage_days
        Flight time of each stage, days.
    n_evaluations
        Integrand evaluations: inner plus outer integrand calls for ``"quad"``, right-hand-side
        calls (each evaluates all three integrands once) for ``"ivp"``.
    """

    total_days: float
    per_stage_days: tuple[float, ...]
    n_evaluations: int


@dataclass(frozen=True)
class BaselineResult:
    """Outcome of a baseline optimisation (vocabulary of ``scipy.optimize.OptimizeResult``).

    Attributes
    ----------
    success, status, message
        As reported by the SciPy optimiser.
    ks
        k of each stage (Eq 20).
    transitions_deg
        Polar angles of the stage transitions, degrees (empty for one stage).
    flight_time_days, per_stage_days
        Flight time at the optimum (Eq 22) and per stage, days.
    nfev
        Flight-time evaluations made by the optimiser (finite-difference ones included).
    n_integrand_evaluations
        Integrand evaluations summed over all those flight-time evaluations.
    wall_time_s
        Wall-clock time of the optimisation, seconds.
    method, epsrel
        The flight-time evaluation used (see :func:`flight_time`).
    """

    success: bool
    status: int
    message: str
    ks: tuple[float, ...]
    transitions_deg: tuple[float, ...]
    flight_time_days: float
    per_stage_days: tuple[float, ...]
    nfev: int
    n_integrand_evaluations: int
    wall_time_s: float
    method: str
    epsrel: float


class _NotReal(Exception):
    """theta-dot (Eq 9) is not real at some theta: aborts the quadrature of a stage."""


def _stage_edges(problem: BaselineProblem, n_stages: int, transitions: Sequence[float]) -> list:
    if len(transitions) != n_stages - 1:
        raise ValueError(
            f"{n_stages} stages need {n_stages - 1} transitions, got {len(transitions)}"
        )
    edges = [problem.theta_start, *(float(t) for t in transitions), problem.theta_end]
    if not all(a < b for a, b in itertools.pairwise(edges)):
        raise ValueError(
            f"transitions must increase strictly inside ({problem.theta_start}, "
            f"{problem.theta_end}) rad, got {list(transitions)}"
        )
    return edges


def _stage_quad(
    problem: BaselineProblem, k: float, a: float, b: float, epsrel: float, limit: int
) -> tuple[float, int]:
    """One stage of Eq 12 by nested adaptive quadrature; returns (days, evaluations)."""
    r, g, sa = problem.r_of_theta, problem.g_of_theta, problem.sin_alpha
    scale = problem.beta * problem.mu * problem.n_r**2
    count = 0

    def inner(eta: float, theta: float) -> float:
        nonlocal count
        count += 1
        return sa * math.sin(k * eta) * g(eta) * math.cos(theta - eta)

    def outer(theta: float) -> float:
        nonlocal count
        count += 1
        b_inner = quad(inner, a, theta, args=(theta,), epsabs=0.0, epsrel=epsrel, limit=limit)[0]
        ratio = r(theta) ** 3 * g(theta) / (scale * (2.0 * sa * math.sin(k * theta) + b_inner))
        if not ratio >= 0.0:  # theta-dot of Eq 9 not real (or 0/0 hit exactly)
            raise _NotReal
        return math.sqrt(ratio)

    try:
        days = quad(outer, a, b, epsabs=0.0, epsrel=epsrel, limit=limit)[0]
    except _NotReal:
        return math.inf, count
    return days, count


def _stage_ivp(
    problem: BaselineProblem, k: float, a: float, b: float, epsrel: float
) -> tuple[float, int]:
    """One stage of Eq 12 as the ODE y = (C, S, T) in theta; returns (days, evaluations).

    The inner integral of Eq 12 is ``cos(theta) C(theta) + sin(theta) S(theta)`` with
    ``C' = n_theta G cos(theta)`` and ``S' = n_theta G sin(theta)``, both zero at the stage start,
    and ``T'`` is the integrand of Eq 12.
    """
    r, g, sa = problem.r_of_theta, problem.g_of_theta, problem.sin_alpha
    scale = problem.beta * problem.mu * problem.n_r**2

    def time_rate(theta: float, c: float, s: float) -> float:
        den = 2.0 * sa * math.sin(k * theta) + math.cos(theta) * c + math.sin(theta) * s
        num = r(theta) ** 3 * g(theta)
        if den == 0.0 and num == 0.0:
            return math.nan
        ratio = num / (scale * den)
        return math.sqrt(ratio) if ratio >= 0.0 else math.nan

    def pole_limit() -> float:
        # 0/0 at the stage start (the pole): second-order one-sided extrapolation of the
        # integrand, with C and S taken to first order (they are O(h^2) there).
        vals = []
        for h in (_POLE_STEP, 2.0 * _POLE_STEP):
            w = sa * math.sin(k * (a + h)) * g(a + h) * h
            vals.append(time_rate(a + h, w * math.cos(a + h), w * math.sin(a + h)))
        return 2.0 * vals[0] - vals[1]

    def rhs(theta: float, y: np.ndarray) -> list[float]:
        w = sa * math.sin(k * theta) * g(theta)
        rate = time_rate(theta, y[0], y[1])
        if math.isnan(rate) and theta == a:
            rate = pole_limit()
        return [w * math.cos(theta), w * math.sin(theta), rate]

    sol = solve_ivp(
        rhs,
        (a, b),
        [0.0, 0.0, 0.0],
        method="DOP853",
        rtol=epsrel,
        atol=epsrel * 1e-3,
    )
    days = float(sol.y[2, -1]) if sol.success and np.isfinite(sol.y[:, -1]).all() else math.inf
    return days, int(sol.nfev)


def flight_time(
    problem: BaselineProblem,
    ks: Sequence[float],
    transitions: Sequence[float] = (),
    epsrel: float = 1e-10,
    method: Method = "quad",
    limit: int = 200,
) -> FlightTime:
    """Flight time of Eq 22: the sum over stages of Eq 12, each restarted at its start theta_i.

    Parameters
    ----------
    problem
        The surface, sail and end points.
    ks
        k of each stage (Eq 20); one entry per stage.
    transitions
        Polar angles (radians) where stage i ends and stage i+1 begins; ``len(ks) - 1`` of them,
        strictly increasing inside ``(theta_start, theta_end)``.
    epsrel
        Relative tolerance of the adaptive integrators.
    method
        ``"quad"``: nested :func:`scipy.integrate.quad` (inner integral of Eq 12 recomputed at
        every outer node, as Eq 12 is written). ``"ivp"``: the cumulative-integral ODE solved by
        :func:`scipy.integrate.solve_ivp` (DOP853), see :func:`_stage_ivp`.
    limit
        Subinterval limit of each ``quad`` call.

    Returns
    -------
    FlightTime
        ``(total_days, per_stage_days, n_evaluations)``; ``total_days`` is ``inf`` when
        theta-dot (Eq 9) is not real on some stage.
    """
    ks = [float(k) for k in ks]
    if not ks:
        raise ValueError("need at least one stage")
    edges = _stage_edges(problem, len(ks), transitions)
    per_stage: list[float] = []
    n_eval = 0
    for k, a, b in zip(ks, edges[:-1], edges[1:], strict=True):
        if method == "quad":
            days, n = _stage_quad(problem, k, a, b, epsrel, limit)
        elif method == "ivp":
            days, n = _stage_ivp(problem, k, a, b, epsrel)
        else:
            raise ValueError(f"method must be 'quad' or 'ivp', got {method!r}")
        per_stage.append(days)
        n_eval += n
    return FlightTime(float(sum(per_stage)), tuple(per_stage), n_eval)


class _CountedFlightTime:
    """Objective wrapper that counts flight-time and integrand evaluations."""

    def __init__(
        self, problem: BaselineProblem, n_stages: int, epsrel: float, method: Method
    ) -> None:
        self.problem, self.n_stages, self.epsrel, self.method = problem, n_stages, epsrel, method
        self.nfev = 0
        self.n_integrand = 0

    def split(self, x: np.ndarray) -> tuple[list[float], list[float]]:
        x = np.atleast_1d(x)
        return list(x[: self.n_stages]), list(x[self.n_stages :])

    def __call__(self, x: np.ndarray | float) -> float:
        ks, transitions = self.split(np.atleast_1d(np.asarray(x, dtype=float)))
        self.nfev += 1
        try:
            ft = flight_time(self.problem, ks, transitions, self.epsrel, self.method)
        except ValueError:  # an infeasible trial point: stages out of order
            return math.inf
        self.n_integrand += ft.n_evaluations
        return ft.total_days


def _result(
    objective: _CountedFlightTime,
    x: np.ndarray,
    wall: float,
    success: bool,
    status: int,
    message: str,
) -> BaselineResult:
    ks, transitions = objective.split(x)
    final = flight_time(objective.problem, ks, transitions, objective.epsrel, objective.method)
    return BaselineResult(
        success=bool(success),
        status=int(status),
        message=str(message),
        ks=tuple(float(k) for k in ks),
        transitions_deg=tuple(math.degrees(t) for t in transitions),
        flight_time_days=final.total_days,
        per_stage_days=final.per_stage_days,
        nfev=objective.nfev,
        n_integrand_evaluations=objective.n_integrand,
        wall_time_s=wall,
        method=objective.method,
        epsrel=objective.epsrel,
    )


def optimize_single_stage(
    problem: BaselineProblem,
    k_bounds: tuple[float, float] = (1.0, PAPER_K_MAX),
    xatol: float = 1e-9,
    epsrel: float = 1e-10,
    method: Method = "quad",
) -> BaselineResult:
    """Minimise the single-stage flight time (Eq 12) over k by Brent's method (Section 4).

    Parameters
    ----------
    problem
        The problem.
    k_bounds
        Search interval for k (Eq 20).
    xatol
        Absolute tolerance on k of :func:`scipy.optimize.minimize_scalar` (``method="bounded"``).
    epsrel, method
        Flight-time evaluation, see :func:`flight_time`.

    Returns
    -------
    BaselineResult
    """
    lo, hi = (float(b) for b in k_bounds)
    if not lo < hi:
        raise ValueError(f"k_bounds must satisfy lower < upper, got {k_bounds}")
    objective = _CountedFlightTime(problem, 1, epsrel, method)
    t0 = time.perf_counter()
    opt = minimize_scalar(objective, bounds=(lo, hi), method="bounded", options={"xatol": xatol})
    wall = time.perf_counter() - t0
    return _result(objective, np.atleast_1d(opt.x), wall, opt.success, opt.status, opt.message)


def optimize_multistage(
    problem: BaselineProblem,
    n_stages: int,
    k_bounds: tuple[float, float] = (1.0, PAPER_K_MAX),
    x0: Sequence[float] | None = None,
    min_stage_width: float = math.radians(1.0),
    epsrel: float = 1e-10,
    method: Method = "quad",
    gtol: float = 1e-8,
    xtol: float = 1e-10,
    maxiter: int = 1000,
    finite_diff_rel_step: float | None = 1e-6,
) -> BaselineResult:
    """Minimise the multi-stage flight time (Eq 22) by trust-region constrained optimisation.

    The variables are ``x = (k_1, ..., k_n, theta_1, ..., theta_{n-1})`` (transitions in
    radians). :func:`scipy.optimize.minimize` with ``method="trust-constr"`` is given no
    derivatives: the gradient is by finite differences and the Hessian a BFGS update, as a
    user following Section 4 would write it.

    Parameters
    ----------
    problem
        The problem.
    n_stages
        Number of stages n >= 1.
    k_bounds
        Bounds applied to every k (kept feasible during the iterations).
    x0
        Starting point in the layout above; default: every k at the middle of ``k_bounds`` and
        equally spaced transitions.
    min_stage_width
        Smallest allowed stage width, radians (the linear ordering constraint).
    epsrel, method
        Flight-time evaluation, see :func:`flight_time`.
    gtol, xtol, maxiter
        Stopping options of trust-constr.
    finite_diff_rel_step
        Relative step of the finite differences. The default 1e-6 sits well above the
        quadrature noise (about ``epsrel``); SciPy's own default (~1.5e-8) would amplify it.

    Returns
    -------
    BaselineResult
    """
    if n_stages < 1:
        raise ValueError(f"n_stages must be >= 1, got {n_stages}")
    lo, hi = (float(b) for b in k_bounds)
    if not lo < hi:
        raise ValueError(f"k_bounds must satisfy lower < upper, got {k_bounds}")
    a, b, w = problem.theta_start, problem.theta_end, float(min_stage_width)
    if not 0.0 < w * n_stages < b - a:
        raise ValueError(f"{n_stages} stages of width >= {w} rad do not fit in ({a}, {b})")
    n_t = n_stages - 1
    if x0 is None:
        x_start = np.concatenate(
            [np.full(n_stages, 0.5 * (lo + hi)), np.linspace(a, b, n_stages + 1)[1:-1]]
        )
    else:
        x_start = np.asarray(x0, dtype=float)
        if x_start.shape != (n_stages + n_t,):
            raise ValueError(f"x0 must have {n_stages + n_t} entries, got {x_start.shape}")

    lower = np.concatenate([np.full(n_stages, lo), np.full(n_t, a + w)])
    upper = np.concatenate([np.full(n_stages, hi), np.full(n_t, b - w)])
    bounds = Bounds(lower, upper, keep_feasible=True)
    constraints = []
    if n_t > 1:
        # theta_{i+1} - theta_i >= w
        diff = np.zeros((n_t - 1, n_stages + n_t))
        for i in range(n_t - 1):
            diff[i, n_stages + i] = -1.0
            diff[i, n_stages + i + 1] = 1.0
        constraints.append(LinearConstraint(diff, lb=w, ub=np.inf))

    objective = _CountedFlightTime(problem, n_stages, epsrel, method)
    t0 = time.perf_counter()
    opt = minimize(
        objective,
        np.clip(x_start, lower, upper),
        method="trust-constr",
        bounds=bounds,
        constraints=constraints,
        options={
            "gtol": gtol,
            "xtol": xtol,
            "maxiter": maxiter,
            "finite_diff_rel_step": finite_diff_rel_step,
        },
    )
    wall = time.perf_counter() - t0
    return _result(objective, opt.x, wall, opt.success, opt.status, opt.message)
