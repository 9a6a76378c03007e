"""Minimum-time solar-sail trajectories with the exact dynamics of Eq 1 (issue 5).

The surface constraint approach (paper Section 2) never integrates the equation of motion; this
module does. It poses the minimum-time problem for Eq 1 with the ideal-sail force along the sail
normal (NOTES item 1),

    r'' = -mu r / |r|^3 + beta mu / |r|^2 (n . r_hat)^2 n,        |n| = 1,  n . r >= 0,

as a Hermite-Simpson (separated form) direct collocation in inertial Cartesian coordinates, with
free final time and optional phases, and solves it with IPOPT (MUMPS) through ``casadi.nlpsol``.
Options: cone-angle bounds or a fixed cone angle (the surface model's Eq 2 with constant n_r), and
the path constraint of the displaced sphere, Eq 13, which turns it into the *true*
surface-constrained problem.

Layers: the configuration is plain, validated data (:class:`ExactConfig`, built directly or by
:func:`config_from_mapping` from a TOML table); :func:`solve_exact` builds (once per mesh size,
then reuses) the CasADi NLP, solves it on a coarse then a fine mesh, and returns a frozen
:class:`ExactResult`, whose :meth:`ExactResult.trajectory_dict` follows docs/trajectory-schema.md.

Internally everything is canonical: length unit 1 AU, time unit ``1 / sqrt(mu)`` days, so
``mu = 1``; inputs and outputs are in AU, days, degrees.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from sail_nlp.constants import MU_SUN
from sail_nlp.inputs.errors import InputError

#: Radius of the Sun, AU: no terminal set or initial state may lie inside it.
SUN_RADIUS_AU: float = 0.00465
#: The classical optimal cone angle -atan(1/sqrt 2), degrees (paper Section 3.2; NOTES item 3).
OPTIMAL_CONE_DEG: float = -35.26
SCHEMA = "sail_nlp.trajectory/1"
SOURCE = "sail_nlp.exact"

# ----------------------------------------------------------------------------------------------
# Problem specification (plain data)
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StateInitial:
    """Initial position (AU) and velocity (AU/day), 2 or 3 components each."""

    position: tuple[float, ...]
    velocity: tuple[float, ...]


@dataclass(frozen=True)
class CircularInitial:
    """Circular orbit of ``radius`` (AU) and ``inclination_deg``, starting at its ascending node
    on +x (planar problems: in the x-y plane, counter-clockwise)."""

    radius: float
    inclination_deg: float = 0.0


@dataclass(frozen=True)
class SemiAnalyticSphereInitial:
    """The semi-analytic state (Eqs 9-11, periodic law Eq 20, sphere Eq 17) at ``theta_deg``.

    The law starts at the pole, as in the paper's Section 4; ``phi`` is set to 0 at ``theta_deg``.
    """

    theta_deg: float
    k: float
    cone_deg: float = OPTIMAL_CONE_DEG
    a: float = 0.5
    R: float = 0.5


@dataclass(frozen=True)
class PointTarget:
    """Terminal position (AU); with ``velocity`` (AU/day) also the terminal velocity."""

    position: tuple[float, ...]
    velocity: tuple[float, ...] | None = None


@dataclass(frozen=True)
class RadiusLatitudeTarget:
    """Terminal set ``|r| = radius`` (AU) and polar angle ``theta = theta_deg`` (from +z)."""

    radius: float
    theta_deg: float


@dataclass(frozen=True)
class CircularTarget:
    """Terminal circular orbit: ``|r| = radius``, ``r . v = 0``, circular speed, prograde.

    ``inclination_deg`` None means coplanar with the initial orbit (the angular-momentum direction
    of the initial state); otherwise ``h_z = |h| cos(i)`` with the node free.
    """

    radius: float
    inclination_deg: float | None = None


@dataclass(frozen=True)
class SphereConstraint:
    """Path constraint x^2 + y^2 + (z - a)^2 = R^2 (paper Eq 13), AU."""

    a: float = 0.5
    R: float = 0.5


@dataclass(frozen=True)
class PhaseSpec:
    """One phase of the trajectory: its mesh and its control options.

    Parameters
    ----------
    n_intervals
        Hermite-Simpson intervals on the finest mesh.
    fixed_cone_deg
        If given, the cone angle is held at this value (only its magnitude matters for the force;
        the sign is the paper's clock-angle convention). This is the constant-n_r assumption of
        the surface model (Eq 2 with constant alpha).
    cone_min_deg, cone_max_deg
        Bounds on the (unsigned) cone angle when it is free; ``cone_max_deg = 90`` is the
        physical limit ``n . r >= 0``.
    """

    n_intervals: int = 60
    fixed_cone_deg: float | None = None
    cone_min_deg: float = 0.0
    cone_max_deg: float = 90.0


@dataclass(frozen=True, eq=False)
class TrajectoryGuess:
    """Initial guess from a trajectory: time (days), position (AU), velocity (AU/day), sail normal.

    The time axis is shifted to start at 0; the phases split it at ``phase_fractions`` (cumulative,
    default equal durations).
    """

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    sail_normal: np.ndarray
    phase_fractions: tuple[float, ...] | None = None


@dataclass(frozen=True)
class PropagatedGuess:
    """Initial guess by propagating Eq 1 with a fixed steering law (scipy ``solve_ivp``).

    The sail normal is ``cos(c) r_hat + sin(c) t_hat``, with ``t_hat`` the unit transverse
    velocity direction: a positive ``cone_deg`` pushes along the motion (raises the orbit), a
    negative one against it. Propagation stops at ``duration_days`` or when the terminal radius is
    crossed, whichever comes first (``duration_days`` None: the radius crossing, at most 40 time
    units).
    """

    cone_deg: float = 35.26
    duration_days: float | None = None


@dataclass(frozen=True)
class SpiralGuess:
    """Initial guess for orbit-raising/lowering: a coplanar spiral from the initial radius to the
    terminal radius over ``duration_days``, radius linear in time, local circular speed, sail at
    ``cone_deg`` (sign as in :class:`PropagatedGuess`). Only dynamically consistent at the ends:
    it is a shape for IPOPT to start from, not a trajectory."""

    duration_days: float
    cone_deg: float = 35.26


@dataclass(frozen=True)
class SemiAnalyticGuess:
    """Initial guess from the semi-analytic trajectory of a :class:`SemiAnalyticSphereInitial`
    start, from its ``theta_deg`` to ``theta_end_deg``."""

    theta_end_deg: float = 80.0


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT options (quiet by default; ``output_file`` writes IPOPT's log there)."""

    max_iter: int = 3000
    tol: float = 1e-10
    constr_viol_tol: float = 1e-10
    print_level: int = 0
    output_file: str | None = None
    linear_solver: str = "mumps"
    max_cpu_time: float = 600.0


@dataclass(frozen=True)
class ExactConfig:
    """A minimum-time problem for Eq 1. Units: AU, days, degrees; ``mu`` in AU^3/day^2."""

    beta: float
    initial: StateInitial | CircularInitial | SemiAnalyticSphereInitial
    terminal: PointTarget | RadiusLatitudeTarget | CircularTarget
    mu: float = MU_SUN
    planar: bool = False
    phases: tuple[PhaseSpec, ...] = (PhaseSpec(),)
    sphere: SphereConstraint | None = None
    guess: TrajectoryGuess | PropagatedGuess | SpiralGuess | SemiAnalyticGuess = PropagatedGuess()
    mesh_factors: tuple[float, ...] = (0.25, 1.0)
    solver: SolverOptions = SolverOptions()
    name: str = ""
    collocation_points: int = 5
    coarse_collocation_points: int = 3
    residual_tol: float = 2e-7
    mesh_sundman_power: float = 0.0
    max_refinements: int = 4
    coarse_cone_max_deg: float | None = None
    warm_barrier: bool = False
    #: start the first mesh with the small barrier too (continuation from a previous solution,
    #: given as a :class:`TrajectoryGuess`)
    warm_start: bool = False
    #: tie the final tilt to the extrapolation of the last interval's other tilts (free cone:
    #: the whole tilt; fixed cone: its clock direction); on every mesh started from a solution
    #: (all but the first, unless ``warm_start``)
    smooth_final_control: bool = False


# ----------------------------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------------------------

_STATUS_EXPLANATION = {
    "Solve_Succeeded": "IPOPT converged to an optimal point within the requested tolerance.",
    "Solved_To_Acceptable_Level": (
        "IPOPT stopped at an 'acceptable' point: close to optimal, but not within the requested "
        "tolerance. Check the collocation error estimate before trusting the digits."
    ),
    "Infeasible_Problem_Detected": (
        "IPOPT found the constraints locally infeasible: no trajectory near the guess reaches the "
        "terminal set under these dynamics and control limits (for example a fixed cone angle "
        "together with the sphere constraint leaves no freedom). Relax the constraints or try "
        "another guess."
    ),
    "Maximum_Iterations_Exceeded": (
        "IPOPT hit the iteration limit before converging. Raise solver.max_iter, give a better "
        "initial guess, or use a coarser first mesh."
    ),
    "Restoration_Failed": (
        "IPOPT's feasibility restoration failed: it could not find a point that reduces the "
        "constraint violation. The guess is probably far from feasible."
    ),
    "Search_Direction_Becomes_Too_Small": (
        "IPOPT's steps became too small to make progress; the problem may be badly scaled or "
        "degenerate at the current point."
    ),
    "Diverging_Iterates": "The iterates diverged (unbounded variables); check the problem.",
    "Error_In_Step_Computation": "IPOPT could not compute a step (singular KKT system).",
    "Maximum_CpuTime_Exceeded": "IPOPT hit its CPU-time limit.",
    "Invalid_Number_Detected": (
        "A NaN or infinity appeared in the model evaluation (for example the sail passing "
        "through the Sun)."
    ),
    "User_Requested_Stop": "The solve was interrupted.",
}


def explain_status(status: str) -> str:
    """A plain-English explanation of an IPOPT ``return_status``."""
    return _STATUS_EXPLANATION.get(status, f"IPOPT stopped with status {status!r}.")


@dataclass(frozen=True, eq=False)
class ExactResult:
    """Result of :func:`solve_exact` (times in days unless named ``_tu``, lengths in AU).

    ``flight_time_tu`` is in canonical time units ``1/sqrt(mu)`` days (for mu = MU_SUN and 1 AU:
    the units of the Kelley/Bryson statement, mu = 1, r0 = 1). The collocation error estimate is
    twofold: ``tf_mesh_change_days`` (fine minus previous mesh) and ``max_defect_au`` (largest
    integrated position defect of the Hermite-Simpson interpolant at the interval quarter points,
    which are not collocation points).
    """

    success: bool
    status: str
    message: str
    flight_time_days: float
    flight_time_tu: float
    phase_durations_days: tuple[float, ...]
    tf_mesh_change_days: float
    max_defect_au: float
    max_defect_vel: float
    n_intervals: tuple[int, ...]
    max_residual: float
    iterations: int
    ipopt_time_s: float
    wall_time_s: float
    mesh_history: tuple[dict[str, Any], ...]
    mu: float
    beta: float
    planar: bool
    sphere: SphereConstraint | None
    theta_end_deg: float | None
    # canonical collocation data, per phase: X (M, 2 dim), tilt W and normal U (M, dim) at the
    # M = N (s - 1) + 1 Lobatto grid points, and T
    phases_data: tuple[dict[str, np.ndarray], ...] = field(repr=False)
    collocation_points: int = 5
    solver_options: SolverOptions = SolverOptions()
    versions: Mapping[str, str] = field(default_factory=dict)

    def sample(self, per_interval: int = 8) -> dict[str, np.ndarray]:
        """Dense samples of the solution from the collocation polynomials.

        On every interval the state is the degree-s Lobatto IIIA polynomial
        ``x(tau) = x_k + h sum_j f_j L_j(tau)`` (its derivative interpolates Eq 1 at the s
        collocation points) and the sail normal that of the degree-(s-1) interpolant of the
        nodal tilts at the interpolated position; ``per_interval`` equal fractions per interval.

        Returns arrays ``time`` (days), ``position``, ``velocity`` (3 components, AU, AU/day),
        ``sail_normal`` and ``stage``; phase boundaries appear twice (same time and state, the
        control of each phase).
        """
        col = lobatto(self.collocation_points)
        tu = 1.0 / math.sqrt(self.mu)
        vu = math.sqrt(self.mu)
        out_t, out_x, out_u, out_s = [], [], [], []
        t0 = 0.0
        for j, ph in enumerate(self.phases_data):
            tt, x, u = _dense_phase(ph, self.beta, col, per_interval)
            out_t.append(t0 + tt)
            out_x.append(x)
            out_u.append(u)
            out_s.append(np.full(tt.size, j, dtype=int))
            t0 += float(ph["T"])
        t = np.concatenate(out_t) * tu
        x = np.vstack(out_x)
        u = np.vstack(out_u)
        d = u.shape[1]
        pos, vel = x[:, :d], x[:, d:] * vu
        if d == 2:
            z = np.zeros((t.size, 1))
            pos, vel, u = np.hstack([pos, z]), np.hstack([vel, z]), np.hstack([u, z])
        return {
            "time": t,
            "position": pos,
            "velocity": vel,
            "sail_normal": u,
            "stage": np.concatenate(out_s),
        }

    def trajectory_dict(self, per_interval: int = 8) -> dict[str, Any]:
        """The trajectory in the schema of docs/trajectory-schema.md (``sail_nlp.trajectory/1``).

        Dense: ``per_interval`` samples per interval of the collocation polynomials (see
        :meth:`sample`), interval ends included.
        """
        s = self.sample(per_interval)
        pos = s["position"]
        theta = np.arccos(np.clip(pos[:, 2] / np.linalg.norm(pos, axis=1), -1.0, 1.0))
        traj: dict[str, Any] = {
            "schema": SCHEMA,
            "source": SOURCE,
            "mu": self.mu,
            "beta": self.beta,
            "time": s["time"].tolist(),
            "position": pos.tolist(),
            "velocity": s["velocity"].tolist(),
            "sail_normal": s["sail_normal"].tolist(),
            "stage": s["stage"].tolist(),
            "theta": theta.tolist(),
        }
        if self.sphere is not None:
            traj["surface"] = {
                "type": "sphere",
                "a": self.sphere.a,
                "R": self.sphere.R,
                "root": "upper",
            }
        if self.theta_end_deg is not None:
            traj["theta_end"] = math.radians(self.theta_end_deg)
        return traj


# ----------------------------------------------------------------------------------------------
# Model (canonical units, mu = 1)
# ----------------------------------------------------------------------------------------------


def sail_dynamics(x: Any, n: Any, beta: Any, dim: int) -> Any:
    """Eq 1 with the ideal-sail force along n (NOTES item 1), canonical units (mu = 1).

    ``x = [r, v]`` with ``dim`` components each; works on CasADi SX/MX symbols.
    """
    r = x[:dim]
    v = x[dim:]
    rr = ca.sqrt(ca.sumsqr(r))
    nr = ca.dot(n, r) / rr
    acc = -r / rr**3 + beta / rr**2 * nr**2 * n
    return ca.vertcat(v, acc)


def _f_np(x: np.ndarray, n: np.ndarray, beta: float) -> np.ndarray:
    """NumPy twin of :func:`sail_dynamics` for a single state (canonical units)."""
    d = n.size
    r, v = x[:d], x[d:]
    rr = float(np.linalg.norm(r))
    nr = float(n @ r) / rr
    return np.concatenate([v, -r / rr**3 + beta / rr**2 * nr**2 * n])


def sail_dynamics_tilt(x: Any, w: Any, beta: Any, dim: int) -> Any:
    """Eq 1 with the sail normal written through its tilt vector ``w`` (canonical units).

    ``n = (r_hat + w_perp) / sqrt(1 + |w_perp|^2)``, ``w_perp = w - (w . r_hat) r_hat``, so
    ``n . r_hat = cos(alpha) = 1 / sqrt(1 + |w_perp|^2)`` and ``|w_perp| = tan(alpha)``; the
    ideal-sail acceleration ``beta / r^2 (n . r_hat)^2 n`` becomes
    ``beta / r^2 (r_hat + w_perp) / (1 + |w_perp|^2)^(3/2)``. Every finite ``w`` is a sail facing
    the Sun (``n . r > 0``) and the edge-on sail is at infinity: the set where
    ``(n . r_hat)^2`` has zero gradient, at which Cartesian-``n`` transcriptions stall
    (docs/exact.md), cannot be reached by the iterates.
    """
    r = x[:dim]
    v = x[dim:]
    rr = ca.sqrt(ca.sumsqr(r))
    rh = r / rr
    wp = w - ca.dot(w, rh) * rh
    acc = -r / rr**3 + beta / rr**2 * (rh + wp) / (1.0 + ca.sumsqr(wp)) ** 1.5
    return ca.vertcat(v, acc)


def normal_from_tilt(r: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Unit sail normals (rows) of tilt vectors ``w`` at positions ``r`` (see
    :func:`sail_dynamics_tilt`)."""
    rh = r / np.linalg.norm(r, axis=1, keepdims=True)
    wp = w - np.sum(w * rh, axis=1, keepdims=True) * rh
    n = rh + wp
    return n / np.linalg.norm(n, axis=1, keepdims=True)


#: Largest tilt |w| = tan(cone) of the NLP's variable box (cone 89.4 deg, (n.r_hat)^2 ~ 1e-4).
TILT_MAX: float = 100.0


def tilt_from_normal(r: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Tilt vectors (rows) of unit normals ``n`` at ``r``; normals at or beyond edge-on are
    clipped to the cone of :data:`TILT_MAX` (used for initial guesses only)."""
    rh = r / np.linalg.norm(r, axis=1, keepdims=True)
    c = np.sum(n * rh, axis=1, keepdims=True)
    t = n - c * rh
    w = t / np.maximum(c, 1e-12)
    big = np.linalg.norm(w, axis=1, keepdims=True)
    return np.where(big > 0.5 * TILT_MAX, w / np.maximum(big, 1e-300) * 0.5 * TILT_MAX, w)


def _f_np_many(x: np.ndarray, n: np.ndarray, beta: float) -> np.ndarray:
    """Vectorized :func:`_f_np` over rows of ``x`` and ``n``."""
    d = n.shape[1]
    r, v = x[:, :d], x[:, d:]
    rr = np.linalg.norm(r, axis=1, keepdims=True)
    nr = np.sum(n * r, axis=1, keepdims=True) / rr
    return np.hstack([v, -r / rr**3 + beta / rr**2 * nr**2 * n])


@dataclass(frozen=True, eq=False)
class Lobatto:
    """Lobatto IIIA collocation with ``s`` points on [0, 1] (Hairer & Wanner, Sec. IV.5).

    ``c`` are the Legendre-Gauss-Lobatto points (0, the roots of P'_{s-1} mapped to [0, 1], 1);
    ``A[i, j] = int_0^{c_i} l_j`` with ``l_j`` the Lagrange basis of ``c``. The collocation
    polynomial has degree s and the method order 2s - 2 (s = 3 is Hermite-Simpson); its first
    and last points are interval ends, so the control and the state derivative are shared with
    the neighbouring intervals.
    """

    s: int
    c: np.ndarray
    A: np.ndarray
    basis: np.ndarray  # (s, s) power-series coefficients of l_j (row j, ascending powers)

    def l(self, tau: np.ndarray) -> np.ndarray:  # noqa: E743 - the Lagrange basis
        """``l_j(tau)`` as an array (len(tau), s)."""
        return np.column_stack([np.polynomial.polynomial.polyval(tau, b) for b in self.basis])

    def L(self, tau: np.ndarray) -> np.ndarray:
        """``int_0^tau l_j`` as an array (len(tau), s)."""
        P = np.polynomial.polynomial
        return np.column_stack([P.polyval(tau, P.polyint(b)) for b in self.basis])


_LOBATTO: dict[int, Lobatto] = {}


def lobatto(s: int) -> Lobatto:
    """The :class:`Lobatto` IIIA tableau with ``s`` >= 2 points (cached)."""
    if s in _LOBATTO:
        return _LOBATTO[s]
    if s < 2:
        raise ValueError("Lobatto collocation needs s >= 2 points")
    leg = np.polynomial.legendre.Legendre.basis(s - 1).deriv()
    inner = np.sort(np.real(leg.roots())) if s > 2 else np.zeros(0)
    c = np.concatenate([[0.0], (inner + 1.0) / 2.0, [1.0]])
    P = np.polynomial.polynomial
    basis = np.zeros((s, s))
    for j in range(s):
        b = np.array([1.0])
        for m in range(s):
            if m != j:
                b = P.polymul(b, np.array([-c[m], 1.0]) / (c[j] - c[m]))
        basis[j] = b
    A = np.array([[P.polyval(ci, P.polyint(basis[j])) for j in range(s)] for ci in c])
    col = Lobatto(s, c, A, basis)
    _LOBATTO[s] = col
    return col


def _dense_phase(
    ph: Mapping[str, Any], beta: float, col: Lobatto, per_interval: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Samples of one phase's collocation polynomials (canonical units, time from phase start).

    Returns ``(t, x, n)``: ``per_interval`` equal fractions of each interval (interval ``k``
    spans the fraction ``frac[k]`` of the phase), the phase end included; ``n`` from the
    interpolated tilt at the interpolated position.
    """
    X, W, U, T = ph["X"], ph["W"], ph["U"], float(ph["T"])
    frac = np.asarray(ph["frac"], float)
    edges = np.concatenate([[0.0], np.cumsum(frac)])
    s = col.s
    d = W.shape[1]
    N = frac.size
    F = _f_np_many(X, U, beta)
    ts, xs, us = [], [], []
    for k in range(N):
        h = T * frac[k]
        tau = np.linspace(0.0, 1.0, per_interval + 1)
        if k < N - 1:
            tau = tau[:-1]
        i0 = k * (s - 1)
        sl = slice(i0, i0 + s)
        x = X[i0] + h * col.L(tau) @ F[sl]
        xs.append(x)
        us.append(normal_from_tilt(x[:, :d], col.l(tau) @ W[sl]))
        ts.append(T * edges[k] + tau * h)
    return np.concatenate(ts), np.vstack(xs), np.vstack(us)


# ----------------------------------------------------------------------------------------------
# Transcription: Lobatto IIIA collocation; built once per structure and cached
# ----------------------------------------------------------------------------------------------

_N_TERM_P = 6  # length of the terminal parameter vector


@dataclass
class _Nlp:
    solver: Any
    dim: int
    Ns: tuple[int, ...]
    s: int
    n_w: int
    offsets: list[dict[str, tuple[int, int]]]
    g_kinds: list[str]  # kind of each constraint row: "dyn", "wr", "cone", "sph", "term", "link"
    g_phase: list[int]  # phase of each constraint row (-1: terminal)
    n_p: int


_NLP_CACHE: dict[tuple[Any, ...], _Nlp] = {}


def _terminal_kind(cfg: ExactConfig) -> str:
    t = cfg.terminal
    if isinstance(t, PointTarget):
        return "state" if t.velocity is not None else "position"
    if isinstance(t, RadiusLatitudeTarget):
        return "radius_latitude"
    if cfg.planar:
        return "circular_planar"
    return "circular_coplanar" if t.inclination_deg is None else "circular_inclined"


def _terminal_g(kind: str, xf: Any, pt: Any, h0: Any, dim: int) -> Any:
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


def _build_nlp(
    dim: int,
    Ns: tuple[int, ...],
    s_col: int,
    term_kind: str,
    sphere: bool,
    opts: SolverOptions,
    warm: bool = False,
    smooth_end: bool = False,
    fixed_end_cone: bool = False,
) -> _Nlp:
    """The NLP of Eq 1 by Lobatto IIIA collocation (s points per interval, N_j per phase).

    Variables per phase: the state X and the sail tilt W (:func:`sail_dynamics_tilt`) at the
    M = N (s - 1) + 1 grid points (interval ends shared) and the duration T. Constraints per
    interval k and point i >= 1: ``X_{k,i} = X_{k,0} + h_k sum_j A_ij f(X_{k,j}, W_{k,j})``
    (Eq 1, canonical units; ``h_k = T frac_k`` with the interval fractions as parameters, so a
    mesh with the same counts reuses the NLP); at every grid point ``w . r_hat = 0`` (removes
    the tilt's null direction), the cone bounds on ``|w|^2 = tan^2(alpha)`` and optionally
    the sphere (Eq 13).
    """
    key = (dim, Ns, s_col, term_kind, sphere, opts, warm, smooth_end, fixed_end_cone)
    if key in _NLP_CACHE:
        return _NLP_CACHE[key]
    col = lobatto(s_col)
    # Lagrange weights extrapolating from the nodes c_0..c_{s-2} of an interval to c_{s-1} = 1
    cs = col.c[:-1]
    ext_w = np.array(
        [
            np.prod([(1.0 - cs[m]) / (cs[i] - cs[m]) for m in range(cs.size) if m != i])
            for i in range(cs.size)
        ]
    )
    nx = 2 * dim
    # parameters: beta, terminal (6), sphere a, R, h0 (3), then each phase's interval fractions
    n_fixed = 1 + _N_TERM_P + 2 + 3
    p = ca.SX.sym("p", n_fixed + sum(Ns))
    beta, pt, a_s, R_s, h0 = p[0], p[1:7], p[7], p[8], p[9:12]
    h0 = h0[:dim] if dim == 3 else h0[:0]
    xs, us = ca.SX.sym("x", nx), ca.SX.sym("u", dim)
    bsym = ca.SX.sym("beta")
    fdyn = ca.Function("f", [xs, us, bsym], [sail_dynamics_tilt(xs, us, bsym, dim)])
    i_frac = n_fixed
    w_parts, g_parts, g_kinds, g_phase, offsets = [], [], [], [], []
    n_w = 0

    def take(sym: Any) -> tuple[int, int]:
        nonlocal n_w
        w_parts.append(ca.vec(sym))
        rng = (n_w, n_w + sym.numel())
        n_w += sym.numel()
        return rng

    def add_g(expr: Any, kind: str, phase: int) -> None:
        g_parts.append(expr)
        g_kinds.extend([kind] * expr.numel())
        g_phase.extend([phase] * expr.numel())

    A = ca.DM(col.A[1:, :].T)  # (s, s-1)
    x_prev_end = None
    Tsum = 0
    n_ph = len(Ns)
    skip_final_sphere = term_kind in ("position", "state", "radius_latitude")
    for j, N in enumerate(Ns):
        M = N * (s_col - 1) + 1
        X = ca.SX.sym(f"X{j}", nx, M)  # column m is grid point m
        W = ca.SX.sym(f"W{j}", dim, M)
        T = ca.SX.sym(f"T{j}")
        offsets.append({"X": take(X), "W": take(W), "T": take(T)})
        Tsum = Tsum + T
        frac = p[i_frac : i_frac + N]
        i_frac += N
        if x_prev_end is not None:
            add_g(X[:, 0] - x_prev_end, "link", j)
        F = fdyn.map(M)(X, W, beta)
        for k in range(N):
            i0 = k * (s_col - 1)
            Xk = X[:, i0 : i0 + s_col]
            Fk = F[:, i0 : i0 + s_col]
            h = T * frac[k]
            dyn = Xk[:, 1:] - ca.repmat(Xk[:, 0], 1, s_col - 1) - h * ca.mtimes(Fk, A)
            add_g(ca.vec(dyn), "dyn", j)
        for m in range(M):
            r, wm = X[:dim, m], W[:, m]
            if smooth_end and j == n_ph - 1 and m == M - 1:
                # the final tilt is the extrapolation of the last interval's other s - 1 tilts
                # (a Lobatto IIIA end control is otherwise weakly determined and jumps)
                w_ext = ca.mtimes(W[:, M - s_col : M - 1], ca.DM(ext_w))
                if fixed_end_cone:
                    rh = r / ca.sqrt(ca.sumsqr(r))
                    add_g(ca.dot(wm, rh), "wr", j)
                    if dim == 3:  # planar: the clock is a sign, nothing to extrapolate
                        add_g(ca.dot(ca.cross(wm, w_ext), rh), "ext", j)
                else:
                    add_g(wm - w_ext, "ext", j)
                add_g(ca.sumsqr(wm), "cone", j)
                continue
            add_g(ca.dot(wm, r) / ca.sqrt(ca.sumsqr(r)), "wr", j)
            add_g(ca.sumsqr(wm), "cone", j)
            last = j == n_ph - 1 and m == M - 1
            if sphere and (j > 0 or m > 0) and not (last and skip_final_sphere):
                if j > 0 and m == 0:
                    continue  # linked to the previous phase's end, already constrained
                add_g(r[0] ** 2 + r[1] ** 2 + (r[2] - a_s) ** 2 - R_s**2, "sph", j)
        x_prev_end = X[:, M - 1]
    add_g(_terminal_g(term_kind, x_prev_end, pt, h0, dim), "term", -1)
    w = ca.vertcat(*w_parts)
    g = ca.vertcat(*g_parts)
    ipopt = {
        "print_level": opts.print_level,
        "sb": "yes",
        "linear_solver": opts.linear_solver,
        "tol": opts.tol,
        "constr_viol_tol": opts.constr_viol_tol,
        "max_iter": opts.max_iter,
        "max_cpu_time": opts.max_cpu_time,
        "mu_strategy": "adaptive",
    }
    if warm:
        # started from the previous mesh's solution: a small initial barrier keeps IPOPT near it
        # (the default 0.1 pushes the tilts towards the middle of their box first)
        ipopt["mu_init"] = 1e-6
        ipopt["mu_strategy"] = "monotone"
    if opts.output_file:
        ipopt["output_file"] = opts.output_file
        ipopt["file_print_level"] = 5
    solver = ca.nlpsol(
        "exact_sail",
        "ipopt",
        {"x": w, "p": p, "f": Tsum, "g": g},
        {"ipopt": ipopt, "print_time": False, "error_on_fail": False},
    )
    nlp = _Nlp(solver, dim, Ns, s_col, n_w, offsets, g_kinds, g_phase, p.numel())
    _NLP_CACHE[key] = nlp
    return nlp


def clear_solver_cache() -> None:
    """Forget the built NLPs (they are otherwise reused for every solve of the same structure)."""
    _NLP_CACHE.clear()


# ----------------------------------------------------------------------------------------------
# Boundary data in canonical units
# ----------------------------------------------------------------------------------------------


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


def _parameters(
    cfg: ExactConfig, x0: np.ndarray, fracs: list[np.ndarray] | None = None
) -> np.ndarray:
    dim = 2 if cfg.planar else 3
    p = np.zeros(1 + _N_TERM_P + 2 + 3)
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
    t = cfg.terminal
    if isinstance(t, PointTarget):
        return float(np.linalg.norm(t.position))
    return t.radius


# ----------------------------------------------------------------------------------------------
# Initial guesses
# ----------------------------------------------------------------------------------------------


@dataclass
class _Guess:
    """A guess as callables of canonical time over the whole flight."""

    T: float
    breaks: np.ndarray  # cumulative phase end times, canonical
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray

    def at(self, tq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.column_stack([np.interp(tq, self.t, self.x[:, i]) for i in range(self.x.shape[1])])
        u = np.column_stack([np.interp(tq, self.t, self.u[:, i]) for i in range(self.u.shape[1])])
        u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
        return x, u


def _steer(x: np.ndarray, cone: float, dim: int) -> np.ndarray:
    r, v = x[:dim], x[dim:]
    rh = r / np.linalg.norm(r)
    vt = v - (v @ rh) * rh
    th = vt / max(np.linalg.norm(vt), 1e-14)
    return math.cos(cone) * rh + math.sin(cone) * th


def _propagated_guess(cfg: ExactConfig, g: PropagatedGuess, x0: np.ndarray) -> _Guess:
    dim = x0.size // 2
    cone = math.radians(g.cone_deg)

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return _f_np(x, _steer(x, cone, dim), cfg.beta)

    rf = _terminal_radius(cfg)
    r0 = float(np.linalg.norm(x0[:dim]))
    events = []
    if g.duration_days is None and rf is not None:

        def hit(_t: float, x: np.ndarray) -> float:
            return float(np.linalg.norm(x[:dim])) - rf

        hit.terminal = True  # type: ignore[attr-defined]
        hit.direction = 1.0 if rf > r0 else -1.0  # type: ignore[attr-defined]
        events.append(hit)
    t_end = 40.0 if g.duration_days is None else g.duration_days * math.sqrt(cfg.mu)
    sol = solve_ivp(rhs, (0.0, t_end), x0, rtol=1e-9, atol=1e-11, events=events, dense_output=True)
    T = float(sol.t[-1])
    t = np.linspace(0.0, T, 2001)
    x = sol.sol(t).T
    u = np.array([_steer(xi, cone, dim) for xi in x])
    n_ph = len(cfg.phases)
    return _Guess(T, T * np.arange(1, n_ph + 1) / n_ph, t, x, u)


def _trajectory_guess(cfg: ExactConfig, g: TrajectoryGuess) -> _Guess:
    dim = 2 if cfg.planar else 3
    tu = 1.0 / math.sqrt(cfg.mu)
    t = (np.asarray(g.time, float) - float(g.time[0])) / tu
    # drop repeated times (stage transitions) so interpolation stays single-valued
    keep = np.concatenate([[True], np.diff(t) > 0])
    pos = np.asarray(g.position, float)[keep, :dim]
    vel = np.asarray(g.velocity, float)[keep, :dim] * tu
    u = np.asarray(g.sail_normal, float)[keep, :dim]
    t = t[keep]
    T = float(t[-1])
    n_ph = len(cfg.phases)
    fr = g.phase_fractions or tuple(np.arange(1, n_ph + 1) / n_ph)
    return _Guess(T, T * np.asarray(fr, float), t, np.hstack([pos, vel]), u)


def _semi_analytic_guess(cfg: ExactConfig, g: SemiAnalyticGuess) -> _Guess:
    ini = cfg.initial
    if not isinstance(ini, SemiAnalyticSphereInitial):
        raise InputError("config", "guess", "a semi-analytic guess needs a semi-analytic start")
    sa = semi_analytic_sphere_periodic(
        ini.theta_deg, g.theta_end_deg, ini.k, ini.cone_deg, cfg.beta, cfg.mu, ini.a, ini.R
    )
    return _trajectory_guess(
        cfg, TrajectoryGuess(sa["time"], sa["position"], sa["velocity"], sa["sail_normal"])
    )


def _spiral_guess(cfg: ExactConfig, g: SpiralGuess, x0: np.ndarray) -> _Guess:
    dim = x0.size // 2
    r0v, v0v = x0[:dim], x0[dim:]
    r0 = float(np.linalg.norm(r0v))
    rf = _terminal_radius(cfg) or r0
    e1 = r0v / r0
    vt = v0v - (v0v @ e1) * e1
    e2 = vt / np.linalg.norm(vt)  # in-plane, along the motion
    T = g.duration_days * math.sqrt(cfg.mu)
    t = np.linspace(0.0, T, 801)
    r = r0 + (rf - r0) * t / T
    ang = np.concatenate([[0.0], np.cumsum(np.diff(t) * (0.5 * (r[1:] + r[:-1])) ** -1.5)])
    c, s = np.cos(ang)[:, None], np.sin(ang)[:, None]
    rh, th = c * e1 + s * e2, -s * e1 + c * e2
    cone = math.radians(g.cone_deg)
    x = np.hstack([r[:, None] * rh, r[:, None] ** -0.5 * th])
    x[0] = x0
    u = math.cos(cone) * rh + math.sin(cone) * th
    n_ph = len(cfg.phases)
    return _Guess(T, T * np.arange(1, n_ph + 1) / n_ph, t, x, u)


def _make_guess(cfg: ExactConfig, x0: np.ndarray) -> _Guess:
    if isinstance(cfg.guess, SpiralGuess):
        return _spiral_guess(cfg, cfg.guess, x0)
    if isinstance(cfg.guess, TrajectoryGuess):
        return _trajectory_guess(cfg, cfg.guess)
    if isinstance(cfg.guess, SemiAnalyticGuess):
        return _semi_analytic_guess(cfg, cfg.guess)
    return _propagated_guess(cfg, cfg.guess, x0)


def _grid_fractions(frac: np.ndarray, col: Lobatto) -> np.ndarray:
    """Fractions of a phase's duration at its M = N (s - 1) + 1 grid points."""
    edges = np.concatenate([[0.0], np.cumsum(frac)])
    fr = [edges[k] + col.c[:-1] * frac[k] for k in range(frac.size)]
    return np.concatenate([*fr, [1.0]])


def _sundman_fractions(guess: _Guess, j: int, N: int, power: float) -> np.ndarray:
    """Interval fractions of phase ``j`` with equal increments of ``s = int r^-power dt`` along
    the guess: the mesh of the Sundman transformation ``dt = r^power ds`` (power 3/2: equal
    steps of mean anomaly on a Kepler orbit), so intervals shrink near the Sun."""
    t0 = 0.0 if j == 0 else float(guess.breaks[j - 1])
    t1 = float(guess.breaks[j])
    t = np.linspace(t0, t1, 40 * N + 1)
    x, _ = guess.at(t)
    d = guess.u.shape[1]
    w = np.linalg.norm(x[:, :d], axis=1) ** -power
    S = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])
    edges = np.interp(np.linspace(0.0, S[-1], N + 1), S, t)
    frac = np.diff(edges) / (t1 - t0)
    return frac / frac.sum()


def _w0_from_guess(nlp: _Nlp, guess: _Guess, fracs: list[np.ndarray]) -> np.ndarray:
    w0 = np.zeros(nlp.n_w)
    starts = np.concatenate([[0.0], guess.breaks[:-1]])
    col = lobatto(nlp.s)
    for j in range(len(nlp.Ns)):
        off = nlp.offsets[j]
        T = float(guess.breaks[j] - starts[j])
        xn, un = guess.at(starts[j] + T * _grid_fractions(fracs[j], col))
        wn = tilt_from_normal(xn[:, : nlp.dim], un)
        for name, arr in (("X", xn), ("W", wn)):
            a, b = off[name]
            w0[a:b] = arr.ravel()  # column-major of (n, M) == row-major of (M, n)
        a, _ = off["T"]
        w0[a] = T
    return w0


def _unpack(nlp: _Nlp, w: np.ndarray, fracs: list[np.ndarray]) -> list[dict[str, np.ndarray]]:
    nx, dim = 2 * nlp.dim, nlp.dim
    out = []
    for j, N in enumerate(nlp.Ns):
        off = nlp.offsets[j]
        M = N * (nlp.s - 1) + 1
        ax, bx = off["X"]
        au, bu = off["W"]
        X, W = w[ax:bx].reshape(M, nx), w[au:bu].reshape(M, dim)
        out.append(
            {
                "X": X,
                "W": W,
                "U": normal_from_tilt(X[:, :dim], W),
                "T": np.array(w[off["T"][0]]),
                "frac": np.asarray(fracs[j], float),
            }
        )
    return out


def _guess_from_solution(phases: list[dict[str, np.ndarray]], beta: float, s: int) -> _Guess:
    col = lobatto(s)
    ts, xs, us, breaks = [], [], [], []
    t0 = 0.0
    for ph in phases:
        tt, x, u = _dense_phase(ph, beta, col, 32)
        # nudge the phase end so np.interp keeps each phase's own end state
        tt = tt.copy()
        tt[-1] -= 1e-12 * max(t0 + tt[-1], 1.0)
        ts.append(t0 + tt)
        xs.append(x)
        us.append(u)
        t0 += float(ph["T"])
        breaks.append(t0)
    return _Guess(t0, np.array(breaks), np.concatenate(ts), np.vstack(xs), np.vstack(us))


def _bounds(
    cfg: ExactConfig, nlp: _Nlp, x0: np.ndarray, coarse: bool = False
) -> dict[str, np.ndarray]:
    lbx = np.full(nlp.n_w, -1e3)
    ubx = np.full(nlp.n_w, 1e3)
    for j, off in enumerate(nlp.offsets):
        a, b = off["W"]
        lbx[a:b], ubx[a:b] = -TILT_MAX, TILT_MAX
        a, _ = off["T"]
        lbx[a], ubx[a] = 1e-4, 1e3
        if j == 0:
            a, _ = off["X"]
            lbx[a : a + x0.size] = x0
            ubx[a : a + x0.size] = x0
    kinds = np.array(nlp.g_kinds)
    phase = np.array(nlp.g_phase)
    lbg = np.zeros(kinds.size)
    ubg = np.zeros(kinds.size)
    for j, ph in enumerate(cfg.phases):
        rows = (kinds == "cone") & (phase == j)
        # |w|^2 = tan^2(cone); a bound of 0 (cone_min = 0) or tan^2(90) is no bound at all
        if ph.fixed_cone_deg is not None:
            lbg[rows] = ubg[rows] = math.tan(math.radians(ph.fixed_cone_deg)) ** 2
        else:
            cmax = ph.cone_max_deg
            if coarse and cfg.coarse_cone_max_deg is not None:
                cmax = min(cmax, cfg.coarse_cone_max_deg)
            lbg[rows] = (
                math.tan(math.radians(ph.cone_min_deg)) ** 2 if ph.cone_min_deg else -math.inf
            )
            ubg[rows] = math.tan(math.radians(cmax)) ** 2 if cmax < 90 else math.inf
    return {"lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}


def _interval_errors(
    ph: Mapping[str, Any], beta: float, dim: int, col: Lobatto, n_eval: int = 17
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-interval residuals of Eq 1 along the collocation polynomials (canonical units).

    On ``n_eval`` points of each interval: ``|v'(tau) - a_Eq1| / (1/r^2)`` (the acceleration
    residual, in local gravity) and ``|x'(tau) - v(tau)| / sqrt(1/r)`` (position-velocity
    consistency, in local circular speed) -- the quantities the independent verifier measures
    by finite differences -- and ``h |x' - f|`` for the position and velocity parts (local error).
    At the collocation points they vanish; between them they measure the interpolation error.

    Returns ``(residual, local_pos, local_vel)``, each of shape (N,): the max over the interval
    of ``max(acceleration residual, position-velocity residual)`` and of the local errors.
    """
    X, W, U, T = ph["X"], ph["W"], ph["U"], float(ph["T"])
    frac = np.asarray(ph["frac"], float)
    s = col.s
    tau = np.linspace(0.0, 1.0, n_eval)
    lt, Lt = col.l(tau), col.L(tau)
    F = _f_np_many(X, U, beta)
    res = np.empty(frac.size)
    lp = np.empty(frac.size)
    lv = np.empty(frac.size)
    for k in range(frac.size):
        h = T * frac[k]
        sl = slice(k * (s - 1), k * (s - 1) + s)
        xs = X[sl.start] + h * Lt @ F[sl]
        un = normal_from_tilt(xs[:, :dim], lt @ W[sl])
        d = lt @ F[sl] - _f_np_many(xs, un, beta)
        rr = np.linalg.norm(xs[:, :dim], axis=1)
        acc = np.linalg.norm(d[:, dim:], axis=1) * rr**2
        pv = np.linalg.norm(d[:, :dim], axis=1) * np.sqrt(rr)
        res[k] = max(acc.max(), pv.max())
        lp[k] = h * np.linalg.norm(d[:, :dim], axis=1).max()
        lv[k] = h * np.linalg.norm(d[:, dim:], axis=1).max()
    return res, lp, lv


def _refine(frac: np.ndarray, err: np.ndarray, tol: float, order: int) -> np.ndarray:
    """Split every interval whose residual exceeds ``tol`` into ``ceil((err/tol)^(1/order))``
    equal parts (at most 8); the others are kept."""
    out = []
    for f, e in zip(frac, err, strict=True):
        m = 1 if e <= tol else min(8, max(2, math.ceil((e / tol) ** (1.0 / order))))
        out.extend([f / m] * m)
    return np.asarray(out)


# ----------------------------------------------------------------------------------------------
# Solve
# ----------------------------------------------------------------------------------------------


def solve_exact(config: ExactConfig) -> ExactResult:
    """Solve the minimum-time problem for Eq 1 on a coarse and then a fine mesh.

    The NLP of each mesh is built once (per structure and mesh size) and reused by later calls,
    so families and multi-starts pay the symbolic cost once. A failed IPOPT solve is a result with
    ``success=False``, IPOPT's ``return_status`` and an explanation, never an exception.

    Parameters
    ----------
    config
        The problem, validated (see :func:`config_from_mapping`).

    Returns
    -------
    ExactResult
    """
    wall0 = _time.perf_counter()
    dim = 2 if config.planar else 3
    x0 = _canonical_initial(config)
    term_kind = _terminal_kind(config)
    guess = _make_guess(config, x0)
    history: list[dict[str, Any]] = []
    iters = 0
    t_ipopt = 0.0
    phases: list[dict[str, np.ndarray]] = []
    status, ok = "Not_Run", False
    Ns: tuple[int, ...] = ()
    n_mesh = len(config.mesh_factors)
    # the uniform meshes of mesh_factors, then refinements of the last one (None: stop)
    plan: list[tuple[list[np.ndarray], int]] = []
    for i_mesh, factor in enumerate(config.mesh_factors):
        Ns = tuple(max(4, round(ph.n_intervals * factor)) for ph in config.phases)
        s_col = (
            config.collocation_points if i_mesh == n_mesh - 1 else config.coarse_collocation_points
        )
        plan.append(([np.full(N, 1.0 / N) for N in Ns], s_col))
    col = lobatto(config.collocation_points)
    refinements = 0
    i_mesh = 0
    while i_mesh < len(plan):
        fracs, s_col = plan[i_mesh]
        Ns = tuple(f.size for f in fracs)
        final = i_mesh >= n_mesh - 1
        if config.mesh_sundman_power and i_mesh < n_mesh:
            fracs = [
                _sundman_fractions(guess, j, N, config.mesh_sundman_power) for j, N in enumerate(Ns)
            ]
        nlp = _build_nlp(
            dim,
            Ns,
            s_col,
            term_kind,
            config.sphere is not None,
            config.solver,
            warm=(i_mesh > 0 and config.warm_barrier)
            or i_mesh >= n_mesh
            or (i_mesh == 0 and config.warm_start),
            smooth_end=config.smooth_final_control and (i_mesh > 0 or config.warm_start),
            fixed_end_cone=config.phases[-1].fixed_cone_deg is not None,
        )
        w0 = _w0_from_guess(nlp, guess, fracs)
        t_call = _time.perf_counter()
        sol = nlp.solver(
            x0=w0, p=_parameters(config, x0, fracs), **_bounds(config, nlp, x0, not final)
        )
        tw = _time.perf_counter() - t_call
        st = nlp.solver.stats()
        status = str(st.get("return_status", "Unknown"))
        ok = bool(st.get("success", False))
        it = int(st.get("iter_count", 0))
        iters += it
        t_ipopt += tw
        phases = _unpack(nlp, np.asarray(sol["x"]).ravel(), fracs)
        T = sum(float(ph["T"]) for ph in phases)
        entry: dict[str, Any] = {
            "n_intervals": Ns,
            "collocation_points": s_col,
            "refinement": max(0, i_mesh - n_mesh + 1),
            "status": status,
            "success": ok,
            "iterations": it,
            "ipopt_time_s": tw,
            "flight_time_tu": T,
        }
        history.append(entry)
        i_mesh += 1
        if not ok:
            break
        guess = _guess_from_solution(phases, config.beta, s_col)
        if final:
            errs = [_interval_errors(ph, config.beta, dim, col)[0] for ph in phases]
            worst = max(float(e.max()) for e in errs)
            entry["max_residual"] = worst
            if worst > config.residual_tol and refinements < config.max_refinements:
                refinements += 1
                new = [
                    _refine(ph["frac"], e, config.residual_tol, s_col)
                    for ph, e in zip(phases, errs, strict=True)
                ]
                plan.append((new, s_col))
    tu_days = 1.0 / math.sqrt(config.mu)
    T = sum(float(ph["T"]) for ph in phases)
    if phases:
        errs = [_interval_errors(ph, config.beta, dim, lobatto(s_col)) for ph in phases]
        max_res = max(float(e[0].max()) for e in errs)
        dp = max(float(e[1].max()) for e in errs)
        dv = max(float(e[2].max()) for e in errs)
    else:
        max_res = dp = dv = float("nan")
    change = (
        (history[-1]["flight_time_tu"] - history[-2]["flight_time_tu"]) * tu_days
        if len(history) >= 2 and ok
        else float("nan")
    )
    term = config.terminal
    theta_end = term.theta_deg if isinstance(term, RadiusLatitudeTarget) else None
    return ExactResult(
        success=ok,
        status=status,
        message=explain_status(status),
        flight_time_days=T * tu_days,
        flight_time_tu=T,
        phase_durations_days=tuple(float(ph["T"]) * tu_days for ph in phases),
        tf_mesh_change_days=change,
        max_defect_au=dp,
        max_defect_vel=dv * math.sqrt(config.mu),
        n_intervals=Ns,
        max_residual=max_res,
        iterations=iters,
        ipopt_time_s=t_ipopt,
        wall_time_s=_time.perf_counter() - wall0,
        mesh_history=tuple(history),
        mu=config.mu,
        beta=config.beta,
        planar=config.planar,
        sphere=config.sphere,
        theta_end_deg=theta_end,
        phases_data=tuple(phases),
        collocation_points=s_col if phases else config.collocation_points,
        solver_options=config.solver,
        versions={"casadi": ca.__version__, "numpy": np.__version__},
    )


# ----------------------------------------------------------------------------------------------
# Semi-analytic state on the displaced sphere (Eqs 9-11, 17, 20), for starts and guesses
# ----------------------------------------------------------------------------------------------


def semi_analytic_sphere_periodic(
    theta_start_deg: float,
    theta_end_deg: float,
    k: float,
    cone_deg: float,
    beta: float,
    mu: float,
    a: float = 0.5,
    R: float = 0.5,
    n_grid: int = 40001,
) -> dict[str, np.ndarray]:
    """The paper's single-stage periodic-law trajectory (law started at the pole) on a sphere.

    Upper root r(theta) of Eq 14 (Eq 17) with G(theta) of Eq 16; control Eq 20 with the sign of
    sin(alpha) (NOTES: n_theta = sin(alpha) sin(k theta), n_phi = sin(alpha) cos(k theta),
    n_r = cos(alpha)); theta-dot from Eq 9, r-dot = r G theta-dot (Eq 3), phi-dot from Eq 11. The
    inner integrals run from the pole (theta_0 = 0) and are cumulative (NOTES, O(N) structure).

    Returns ``theta`` (rad), ``time`` (days, 0 at ``theta_start_deg``), ``position``,
    ``velocity`` (AU, AU/day, phi = 0 at the start), ``sail_normal``, and ``time_from_pole``
    (days from theta = 0 to each sample, Eq 12).
    """
    al = math.radians(cone_deg)
    nr, sa = math.cos(al), math.sin(al)
    th_s, th_e = math.radians(theta_start_deg), math.radians(theta_end_deg)
    th = np.linspace(0.0, th_e, n_grid)
    sq = np.sqrt(R**2 - a**2 * np.sin(th) ** 2)
    r = a * np.cos(th) + sq
    G = -a * np.sin(th) / sq
    n_th = sa * np.sin(k * th)
    n_ph = sa * np.cos(k * th)

    def cum(y: np.ndarray) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(th))])

    C = cum(n_th * G * np.cos(th))
    S = cum(n_th * G * np.sin(th))
    A = cum(n_ph * G)
    D = 2 * n_th + np.cos(th) * C + np.sin(th) * S
    with np.errstate(divide="ignore", invalid="ignore"):
        thdot = np.sqrt(beta * mu * nr**2 * D / (r**3 * G))
        # pole limit of Eq 9: D/G -> -2 sin(alpha) k / a * R ... take the first interior value
        thdot[0] = thdot[1]
        phdot = thdot * (2 * n_ph + A) / (np.sin(th) * D)
    dt = 1.0 / thdot
    t_pole = cum(dt)
    sel = th >= th_s
    i0 = int(np.argmax(sel))
    # exact start sample by linear interpolation of everything at th_s
    thq = np.concatenate([[th_s], th[sel][th[sel] > th_s]])

    def at(y: np.ndarray) -> np.ndarray:
        return np.interp(thq, th, y)

    rq, Gq, tdq, pdq = at(r), at(G), at(thdot), at(phdot)
    nthq, nphq = sa * np.sin(k * thq), sa * np.cos(k * thq)
    tq = at(t_pole)
    # phi by trapezoid of phi' = phidot / thetadot from the start
    dphi = pdq / tdq
    phi = np.concatenate([[0.0], np.cumsum(0.5 * (dphi[1:] + dphi[:-1]) * np.diff(thq))])
    st, ct, sp, cp = np.sin(thq), np.cos(thq), np.sin(phi), np.cos(phi)
    rh = np.column_stack([st * cp, st * sp, ct])
    thh = np.column_stack([ct * cp, ct * sp, -st])
    phh = np.column_stack([-sp, cp, np.zeros_like(sp)])
    pos = rq[:, None] * rh
    vel = (rq * Gq * tdq)[:, None] * rh + (rq * tdq)[:, None] * thh
    vel += (rq * st * pdq)[:, None] * phh
    nvec = nr * rh + nthq[:, None] * thh + nphq[:, None] * phh
    del i0
    return {
        "theta": thq,
        "time": tq - tq[0],
        "time_from_pole": tq,
        "position": pos,
        "velocity": vel,
        "sail_normal": nvec,
    }


# ----------------------------------------------------------------------------------------------
# Problem-file table -> ExactConfig
# ----------------------------------------------------------------------------------------------

_TOP_KEYS = {
    "name",
    "mu",
    "beta",
    "planar",
    "mesh_factors",
    "initial",
    "terminal",
    "sphere",
    "phases",
    "guess",
    "solver",
    "collocation_points",
    "coarse_collocation_points",
    "residual_tol",
    "max_refinements",
    "mesh_sundman_power",
    "smooth_final_control",
    "warm_barrier",
}


def _num(tab: Mapping[str, Any], name: str, src: str, pre: str, default: Any = ...) -> float:
    if name not in tab:
        if default is ...:
            raise InputError(src, f"{pre}.{name}", "is required")
        return default
    v = tab[name]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(src, f"{pre}.{name}", f"must be a finite number, got {v!r}")
    return float(v)


def _vec(tab: Mapping[str, Any], name: str, src: str, pre: str, dim: int) -> tuple[float, ...]:
    v = tab.get(name)
    ok = isinstance(v, (list, tuple)) and len(v) in (2, 3)
    ok = ok and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)
    if not ok:
        raise InputError(src, f"{pre}.{name}", "must be a list of 2 or 3 numbers")
    if len(v) < dim:
        raise InputError(src, f"{pre}.{name}", f"needs {dim} components for a 3-D problem")
    return tuple(float(c) for c in v)


def _table(tab: Mapping[str, Any], name: str, src: str, pre: str, keys: set[str]) -> dict:
    t = tab.get(name)
    if not isinstance(t, Mapping):
        raise InputError(src, f"{pre}.{name}", "must be a table")
    for k in t:
        if k not in keys:
            raise InputError(src, f"{pre}.{name}.{k}", f"unknown key (known: {sorted(keys)})")
    return dict(t)


def _kind(t: Mapping[str, Any], src: str, key: str, kinds: tuple[str, ...]) -> str:
    k = t.get("type")
    if k not in kinds:
        raise InputError(src, f"{key}.type", f"must be one of {list(kinds)}, got {k!r}")
    return str(k)


def config_from_mapping(table: Mapping[str, Any], source: str) -> ExactConfig:
    """Validate an ``[exact]`` problem-file table and build an :class:`ExactConfig`.

    Accepts the ``[exact]`` table itself or a whole problem file containing it. Units: AU, days,
    degrees; ``mu`` in AU^3/day^2. The schema is shown by problems/exact_*.toml.

    Raises
    ------
    InputError
        Naming ``exact.<key>``: unknown keys, bad numbers, zero phases, contradictory boundary
        conditions (e.g. a planar problem with a latitude target, a start or target off the
        sphere constraint) or an unreachable terminal set (inside the Sun's radius).
    """
    if "exact" in table and isinstance(table["exact"], Mapping):
        table = table["exact"]
    pre = "exact"
    src = source
    for k in table:
        if k not in _TOP_KEYS:
            raise InputError(src, f"{pre}.{k}", f"unknown key (known: {sorted(_TOP_KEYS)})")
    mu = _num(table, "mu", src, pre, MU_SUN)
    beta = _num(table, "beta", src, pre)
    if mu <= 0:
        raise InputError(src, f"{pre}.mu", "must be > 0")
    if not 0 < beta < 1:
        raise InputError(src, f"{pre}.beta", f"must be in (0, 1), got {beta:g}")
    planar = table.get("planar", False)
    if not isinstance(planar, bool):
        raise InputError(src, f"{pre}.planar", "must be true or false")
    dim = 2 if planar else 3

    # initial state
    ti = _table(
        table,
        "initial",
        src,
        pre,
        {
            "type",
            "position",
            "velocity",
            "radius",
            "inclination_deg",
            "theta_deg",
            "k",
            "cone_deg",
            "a",
            "R",
        },
    )
    ik = _kind(ti, src, f"{pre}.initial", ("state", "circular", "semi_analytic_sphere"))
    p_i = f"{pre}.initial"
    initial: StateInitial | CircularInitial | SemiAnalyticSphereInitial
    if ik == "state":
        initial = StateInitial(
            _vec(ti, "position", src, p_i, dim), _vec(ti, "velocity", src, p_i, dim)
        )
        r0 = float(np.linalg.norm(initial.position[:dim]))
    elif ik == "circular":
        initial = CircularInitial(
            _num(ti, "radius", src, p_i), _num(ti, "inclination_deg", src, p_i, 0.0)
        )
        r0 = initial.radius
        if planar and initial.inclination_deg != 0.0:
            raise InputError(src, f"{p_i}.inclination_deg", "a planar problem has no inclination")
    else:
        if planar:
            raise InputError(src, f"{p_i}.type", "a sphere start needs a 3-D problem")
        initial = SemiAnalyticSphereInitial(
            _num(ti, "theta_deg", src, p_i),
            _num(ti, "k", src, p_i),
            _num(ti, "cone_deg", src, p_i, OPTIMAL_CONE_DEG),
            _num(ti, "a", src, p_i, 0.5),
            _num(ti, "R", src, p_i, 0.5),
        )
        if not 0 < initial.theta_deg < 90:
            raise InputError(src, f"{p_i}.theta_deg", "must be in (0, 90) deg (pole excluded)")
        if not -90 < initial.cone_deg < 0:
            raise InputError(src, f"{p_i}.cone_deg", "must be in (-90, 0) deg (NOTES: signs)")
        th = math.radians(initial.theta_deg)
        r0 = initial.a * math.cos(th) + math.sqrt(initial.R**2 - initial.a**2 * math.sin(th) ** 2)
    if r0 <= SUN_RADIUS_AU:
        raise InputError(src, f"{p_i}", f"starts inside the Sun (r = {r0:g} AU)")

    # terminal set
    tt = _table(
        table,
        "terminal",
        src,
        pre,
        {"type", "position", "velocity", "radius", "theta_deg", "inclination_deg"},
    )
    tk = _kind(tt, src, f"{pre}.terminal", ("point", "radius_latitude", "circular"))
    p_t = f"{pre}.terminal"
    terminal: PointTarget | RadiusLatitudeTarget | CircularTarget
    if tk == "point":
        vel = _vec(tt, "velocity", src, p_t, dim) if "velocity" in tt else None
        terminal = PointTarget(_vec(tt, "position", src, p_t, dim), vel)
        rf = float(np.linalg.norm(terminal.position[:dim]))
    elif tk == "radius_latitude":
        if planar:
            raise InputError(src, f"{p_t}.type", "a latitude target needs a 3-D problem")
        terminal = RadiusLatitudeTarget(
            _num(tt, "radius", src, p_t), _num(tt, "theta_deg", src, p_t)
        )
        rf = terminal.radius
        if not 0 < terminal.theta_deg < 180:
            raise InputError(src, f"{p_t}.theta_deg", "must be in (0, 180) deg")
    else:
        inc = tt.get("inclination_deg")
        if inc is not None:
            inc = _num(tt, "inclination_deg", src, p_t)
            if planar:
                raise InputError(src, f"{p_t}.inclination_deg", "a planar problem is coplanar")
        terminal = CircularTarget(_num(tt, "radius", src, p_t), inc)
        rf = terminal.radius
    if rf <= SUN_RADIUS_AU:
        raise InputError(
            src, f"{p_t}", f"unreachable: r = {rf:g} AU is inside the Sun ({SUN_RADIUS_AU} AU)"
        )

    # sphere path constraint
    sphere = None
    if "sphere" in table:
        if planar:
            raise InputError(src, f"{pre}.sphere", "the sphere constraint needs a 3-D problem")
        ts = _table(table, "sphere", src, pre, {"a", "R"})
        sphere = SphereConstraint(
            _num(ts, "a", src, f"{pre}.sphere"), _num(ts, "R", src, f"{pre}.sphere")
        )
        if sphere.R <= 0:
            raise InputError(src, f"{pre}.sphere.R", "must be > 0")
        probe = ExactConfig(beta=beta, initial=initial, terminal=terminal, mu=mu)
        x0 = _canonical_initial(probe)
        c = np.array([0.0, 0.0, sphere.a])
        if abs(np.linalg.norm(x0[:3] - c) - sphere.R) > 1e-9 or abs((x0[:3] - c) @ x0[3:]) > 1e-6:
            raise InputError(
                src,
                f"{p_i}",
                "contradicts exact.sphere: the start is not on the sphere "
                "(or its velocity is not tangent to it)",
            )
        if isinstance(terminal, RadiusLatitudeTarget):
            th = math.radians(terminal.theta_deg)
            pt = terminal.radius * np.array([math.sin(th), 0.0, math.cos(th)])
        elif isinstance(terminal, PointTarget):
            pt = np.asarray(terminal.position, float)
        else:
            raise InputError(src, f"{p_t}.type", "a circular target cannot lie on the sphere")
        if abs(np.linalg.norm(pt - c) - sphere.R) > 1e-9:
            raise InputError(
                src, f"{p_t}", "contradicts exact.sphere: the target is off the sphere"
            )

    # phases
    tp = table.get("phases", [{}])
    if not isinstance(tp, list) or not tp:
        raise InputError(src, f"{pre}.phases", "needs at least one phase ([[exact.phases]])")
    phases = []
    for i, ph in enumerate(tp):
        key = f"{pre}.phases[{i}]"
        if not isinstance(ph, Mapping):
            raise InputError(src, key, "must be a table")
        for k in ph:
            if k not in {"n_intervals", "fixed_cone_deg", "cone_min_deg", "cone_max_deg"}:
                raise InputError(src, f"{key}.{k}", "unknown key")
        n = ph.get("n_intervals", 60)
        if isinstance(n, bool) or not isinstance(n, int) or n < 4:
            raise InputError(src, f"{key}.n_intervals", "must be an integer >= 4")
        fc = ph.get("fixed_cone_deg")
        if fc is not None:
            fc = _num(ph, "fixed_cone_deg", src, key)
            if not -90 < fc < 90:
                raise InputError(src, f"{key}.fixed_cone_deg", "must be in (-90, 90) deg")
        cmin = _num(ph, "cone_min_deg", src, key, 0.0)
        cmax = _num(ph, "cone_max_deg", src, key, 90.0)
        if not 0 <= cmin < cmax <= 90:
            raise InputError(
                src, f"{key}.cone_max_deg", "need 0 <= cone_min_deg < cone_max_deg <= 90"
            )
        phases.append(PhaseSpec(n, fc, cmin, cmax))

    mf = table.get("mesh_factors", [0.25, 1.0])
    if (
        not isinstance(mf, list)
        or not mf
        or not all(isinstance(f, (int, float)) and not isinstance(f, bool) and f > 0 for f in mf)
    ):
        raise InputError(src, f"{pre}.mesh_factors", "must be a non-empty list of numbers > 0")

    # guess
    guess: PropagatedGuess | SpiralGuess | SemiAnalyticGuess = PropagatedGuess()
    if "guess" in table:
        tg = _table(
            table, "guess", src, pre, {"type", "cone_deg", "duration_days", "theta_end_deg"}
        )
        gk = _kind(tg, src, f"{pre}.guess", ("propagated", "spiral", "semi_analytic"))
        p_g = f"{pre}.guess"
        if gk == "propagated":
            d = _num(tg, "duration_days", src, p_g, None)
            guess = PropagatedGuess(_num(tg, "cone_deg", src, p_g, 35.26), d)
        elif gk == "spiral":
            guess = SpiralGuess(
                _num(tg, "duration_days", src, p_g), _num(tg, "cone_deg", src, p_g, 35.26)
            )
        else:
            if ik != "semi_analytic_sphere":
                raise InputError(
                    src, f"{p_g}.type", "needs exact.initial.type = 'semi_analytic_sphere'"
                )
            guess = SemiAnalyticGuess(_num(tg, "theta_end_deg", src, p_g, 80.0))

    solver = SolverOptions()
    if "solver" in table:
        tv = _table(
            table,
            "solver",
            src,
            pre,
            {"max_iter", "tol", "constr_viol_tol", "print_level", "output_file", "max_cpu_time"},
        )
        p_v = f"{pre}.solver"
        solver = SolverOptions(
            max_iter=int(_num(tv, "max_iter", src, p_v, 3000)),
            tol=_num(tv, "tol", src, p_v, 1e-10),
            constr_viol_tol=_num(tv, "constr_viol_tol", src, p_v, 1e-10),
            print_level=int(_num(tv, "print_level", src, p_v, 0)),
            output_file=str(tv["output_file"]) if "output_file" in tv else None,
            max_cpu_time=_num(tv, "max_cpu_time", src, p_v, 600.0),
        )
    mesh_opts: dict[str, Any] = {}
    for key, lo, hi in (("collocation_points", 2, 9), ("coarse_collocation_points", 2, 9)):
        v = table.get(key, 5 if key == "collocation_points" else 3)
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise InputError(src, f"{pre}.{key}", f"must be an integer in [{lo}, {hi}]")
        mesh_opts[key] = v
    mesh_opts["residual_tol"] = _num(table, "residual_tol", src, pre, 2e-7)
    if mesh_opts["residual_tol"] <= 0:
        raise InputError(src, f"{pre}.residual_tol", "must be > 0")
    mr = table.get("max_refinements", 4)
    if isinstance(mr, bool) or not isinstance(mr, int) or mr < 0:
        raise InputError(src, f"{pre}.max_refinements", "must be an integer >= 0")
    mesh_opts["max_refinements"] = mr
    mesh_opts["mesh_sundman_power"] = _num(table, "mesh_sundman_power", src, pre, 0.0)
    if not 0 <= mesh_opts["mesh_sundman_power"] <= 3:
        raise InputError(src, f"{pre}.mesh_sundman_power", "must be in [0, 3]")
    sfc = table.get("smooth_final_control", False)
    if not isinstance(sfc, bool):
        raise InputError(src, f"{pre}.smooth_final_control", "must be true or false")
    mesh_opts["smooth_final_control"] = sfc
    wb = table.get("warm_barrier", False)
    if not isinstance(wb, bool):
        raise InputError(src, f"{pre}.warm_barrier", "must be true or false")
    mesh_opts["warm_barrier"] = wb
    return ExactConfig(
        beta=beta,
        initial=initial,
        terminal=terminal,
        mu=mu,
        planar=planar,
        phases=tuple(phases),
        sphere=sphere,
        guess=guess,
        mesh_factors=tuple(float(f) for f in mf),
        solver=solver,
        name=str(table.get("name", "")),
        **mesh_opts,
    )
