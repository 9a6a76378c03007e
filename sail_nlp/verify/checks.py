"""Independent verification of a trajectory against the equation of motion (Eq 1).

The paper derives its trajectories from a generalized Laplace-Runge-Lenz vector and never
integrates Eq 1 itself. This module checks, with NumPy/SciPy only and no code shared with the
CasADi model, whether a trajectory in the ``sail_nlp.trajectory/1`` schema
(docs/trajectory-schema.md) satisfies Eq 1 with the ideal-sail force along the sail normal
(NOTES item 1)::

    a = -mu/r^2 r_hat + beta mu/r^2 (n . r_hat)^2 n        (inertial Cartesian)

Checks (see :class:`VerificationThresholds` for the defaults):

a. *Equation-of-motion residual*: the acceleration implied by the samples' own velocities
   (a high-order finite-difference derivative inside each stage) against Eq 1 at the same points,
   relative to the local solar gravity ``mu/r^2``; and position-velocity consistency.
b. *Re-propagation* with ``solve_ivp`` (DOP853) from the initial state, with the control either
   interpolated in time from the samples or fed back from the propagated state through the
   ``control_law``; whole trajectory and restarted at every stage.
c. *Conditions of the surface constraint approach*: Eq 8 (J >= 0) at each stage start,
   theta-dot^2 > 0 along the path, and the velocity/position jumps at stage transitions.

Only checks that test Eq 1 (or the physical continuity of the motion) decide the verdict; Eq 8 is
the paper's own condition and is reported without deciding it (an exact solution of Eq 1, the
logarithmic spiral, violates it; see tests/test_verify.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import BSpline, CubicHermiteSpline, CubicSpline, make_interp_spline
from scipy.optimize import brentq

from sail_nlp.constants import MU_SUN
from sail_nlp.inputs.errors import InputError

SCHEMA = "sail_nlp.trajectory/1"
REPORT_SCHEMA = "sail_nlp.verification/1"
#: Tolerance on the norm of a sail normal (schema: "norm 1 to 1e-9").
NORMAL_TOL = 1e-9
#: Tolerance on the optional ``theta`` samples against ``position`` (radians).
THETA_TOL = 1e-8

FloatArray = np.ndarray


# --------------------------------------------------------------------------------------------
# Input: control laws, surfaces, trajectories
# --------------------------------------------------------------------------------------------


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


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A trajectory in the ``sail_nlp.trajectory/1`` schema (inertial Cartesian, AU and days).

    Attributes
    ----------
    time : (M,) days, non-decreasing; repeated only at a stage transition.
    position, velocity, sail_normal : (M, 3) AU, AU/day, unit vectors.
    stage : (M,) int, non-decreasing from 0 in steps of 1.
    mu : AU^3/day^2.  beta : lightness number.
    theta : (M,) polar angle or None.  source : producer or None.
    control_law, surface, theta_end : optional (radians for angles).
    origin : where the trajectory was read from (for messages).
    """

    time: FloatArray
    position: FloatArray
    velocity: FloatArray
    sail_normal: FloatArray
    stage: np.ndarray
    mu: float
    beta: float
    theta: FloatArray | None = None
    source: str | None = None
    control_law: ControlLaw | None = None
    surface: Surface | None = None
    theta_end: float | None = None
    origin: str = ""

    @property
    def n_stages(self) -> int:
        """Number of stages."""
        return int(self.stage[-1]) + 1

    def stage_slices(self) -> list[slice]:
        """Index range of every stage, in order."""
        starts = np.flatnonzero(np.diff(self.stage)) + 1
        bounds = [0, *starts.tolist(), len(self.time)]
        return [slice(bounds[i], bounds[i + 1]) for i in range(len(bounds) - 1)]


def _require(obj: Mapping, names: tuple[str, ...], source: str, key: str) -> None:
    """Raise an InputError naming ``key.<name>`` for the first of ``names`` missing in ``obj``."""
    for name in names:
        if name not in obj:
            raise InputError(source, f"{key}.{name}" if key else name, "missing")


def _number(value: Any, source: str, key: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(source, key, f"must be a number, got {type(value).__name__}")
    x = float(value)
    if not math.isfinite(x):
        raise InputError(source, key, "must be finite")
    if positive and x <= 0:
        raise InputError(source, key, f"must be > 0, got {x:g}")
    return x


def _array(value: Any, source: str, key: str, shape: tuple[int | None, ...]) -> FloatArray:
    if isinstance(value, (str, bytes, Mapping)) or value is None:
        raise InputError(source, key, "must be an array of numbers")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            source, key, "must be an array of numbers (ragged or non-numeric)"
        ) from None
    if arr.ndim != len(shape) or any(
        n is not None and n != m for n, m in zip(shape, arr.shape, strict=True)
    ):
        want = "x".join("M" if n is None else str(n) for n in shape)
        raise InputError(
            source, key, f"must have shape {want}, got {'x'.join(map(str, arr.shape))}"
        )
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(arr.reshape(len(arr), -1)), axis=1))[0])
        raise InputError(source, key, f"contains NaN or infinity (first at sample {bad})")
    return arr


def _parse_control_law(law: Any, source: str, key: str) -> ControlLaw:
    if not isinstance(law, Mapping):
        raise InputError(source, key, "must be an object")
    kind = law.get("type")
    if kind not in ("periodic", "constant_clock", "tabulated"):
        raise InputError(
            source, f"{key}.type", f"must be periodic, constant_clock or tabulated, got {kind!r}"
        )
    if "cone_angle_deg" not in law:
        raise InputError(source, f"{key}.cone_angle_deg", "missing")
    cone = math.radians(_number(law["cone_angle_deg"], source, f"{key}.cone_angle_deg"))
    raw = law.get("stages")
    if not isinstance(raw, Sequence) or isinstance(raw, (str, bytes)) or not raw:
        raise InputError(source, f"{key}.stages", "must be a non-empty array of objects")
    stages = []
    for i, st in enumerate(raw):
        sk = f"{key}.stages[{i}]"
        if not isinstance(st, Mapping):
            raise InputError(source, sk, "must be an object")
        _require(st, ("theta_start_deg", "theta_end_deg"), source, sk)
        t0 = math.radians(_number(st["theta_start_deg"], source, f"{sk}.theta_start_deg"))
        t1 = math.radians(_number(st["theta_end_deg"], source, f"{sk}.theta_end_deg"))
        if t1 == t0:
            raise InputError(source, f"{sk}.theta_end_deg", "must differ from theta_start_deg")
        if kind == "periodic":
            _require(st, ("k",), source, sk)
            stages.append(LawStage(t0, t1, k=_number(st["k"], source, f"{sk}.k")))
        elif kind == "constant_clock":
            _require(st, ("clock_angle_deg",), source, sk)
            delta = _number(st["clock_angle_deg"], source, f"{sk}.clock_angle_deg")
            stages.append(LawStage(t0, t1, clock_angle=math.radians(delta)))
        else:
            _require(st, ("theta_deg", "n_theta"), source, sk)
            th = _array(st["theta_deg"], source, f"{sk}.theta_deg", (None,))
            nt = _array(st["n_theta"], source, f"{sk}.n_theta", (None,))
            if len(th) < 2 or len(th) != len(nt):
                raise InputError(source, f"{sk}.n_theta", "needs >= 2 values, as many as theta_deg")
            if np.any(np.diff(th) <= 0):
                raise InputError(source, f"{sk}.theta_deg", "must be strictly increasing")
            if np.any(np.abs(nt) > abs(math.sin(cone)) + NORMAL_TOL):
                raise InputError(source, f"{sk}.n_theta", "|n_theta| exceeds |sin(cone angle)|")
            stages.append(LawStage(t0, t1, theta_table=np.radians(th), n_theta_table=nt))
    return ControlLaw(kind, cone, tuple(stages))


def _parse_surface(surf: Any, source: str, key: str) -> Surface:
    if not isinstance(surf, Mapping):
        raise InputError(source, key, "must be an object")
    kind = surf.get("type")
    if kind == "sphere":
        _require(surf, ("a", "R"), source, key)
        root = surf.get("root", "upper")
        if root not in ("upper", "lower"):
            raise InputError(source, f"{key}.root", f"must be upper or lower, got {root!r}")
        return Surface(
            "sphere",
            a=_number(surf["a"], source, f"{key}.a"),
            radius=_number(surf["R"], source, f"{key}.R", positive=True),
            upper=root == "upper",
        )
    if kind == "cylinder":
        _require(surf, ("rho",), source, key)
        return Surface("cylinder", rho=_number(surf["rho"], source, f"{key}.rho", positive=True))
    if kind == "tabulated":
        _require(surf, ("theta", "r"), source, key)
        th = _array(surf["theta"], source, f"{key}.theta", (None,))
        r = _array(surf["r"], source, f"{key}.r", (None,))
        if len(th) < 4 or len(th) != len(r):
            raise InputError(source, f"{key}.r", "needs >= 4 values, as many as theta")
        if np.any(np.diff(th) <= 0):
            raise InputError(source, f"{key}.theta", "must be strictly increasing")
        if np.any(r <= 0):
            raise InputError(source, f"{key}.r", "must be > 0")
        return Surface("tabulated", spline=CubicSpline(th, r))
    raise InputError(source, f"{key}.type", f"must be sphere, cylinder or tabulated, got {kind!r}")


def polar_angle(position: FloatArray) -> FloatArray:
    """Polar angle theta from +z (radians) of Cartesian positions (..., 3)."""
    rho = np.hypot(position[..., 0], position[..., 1])
    return np.arctan2(rho, position[..., 2])


def parse_trajectory(data: Mapping, source: str) -> Trajectory:
    """Validate a trajectory object (schema ``sail_nlp.trajectory/1``) and return it.

    Parameters
    ----------
    data
        The trajectory object, or a ``solution.json``-like object holding it under
        ``"trajectory"`` (as read by :func:`sail_nlp.app.io.read_json`).
    source
        Where ``data`` came from, for error messages.

    Raises
    ------
    InputError
        Naming the offending field: unknown schema, missing or misshapen arrays, unequal lengths,
        NaN/inf, non-unit sail normals (tolerance 1e-9), time not increasing within a stage,
        stage indices not 0, 1, 2, ... in order, inconsistent ``theta``, bad ``control_law``,
        ``surface`` or ``theta_end``.
    """
    prefix = ""
    if isinstance(data, Mapping) and "trajectory" in data:
        data, prefix = data["trajectory"], "trajectory."
    if not isinstance(data, Mapping):
        raise InputError(source, prefix.rstrip("."), "must be a JSON object")

    def key(name: str) -> str:
        return prefix + name

    if "schema" not in data:
        raise InputError(source, key("schema"), f"missing (expected {SCHEMA!r})")
    if data["schema"] != SCHEMA:
        raise InputError(source, key("schema"), f"unknown {data['schema']!r}, expected {SCHEMA!r}")
    _require(
        data,
        ("mu", "beta", "time", "position", "velocity", "sail_normal"),
        source,
        prefix.rstrip("."),
    )
    mu = _number(data["mu"], source, key("mu"), positive=True)
    beta = _number(data["beta"], source, key("beta"), positive=True)
    time = _array(data["time"], source, key("time"), (None,))
    m = len(time)
    if m < 2:
        raise InputError(source, key("time"), f"needs at least 2 samples, got {m}")
    arrays = {}
    for name in ("position", "velocity", "sail_normal"):
        arr = _array(data[name], source, key(name), (None, 3))
        if len(arr) != m:
            raise InputError(source, key(name), f"has {len(arr)} samples, time has {m}")
        arrays[name] = arr
    norm_err = np.abs(np.linalg.norm(arrays["sail_normal"], axis=1) - 1.0)
    if np.any(norm_err > NORMAL_TOL):
        i = int(np.argmax(norm_err))
        raise InputError(
            source,
            key("sail_normal"),
            f"not a unit vector at sample {i} (|n| - 1 = {norm_err[i]:.3g})",
        )
    if np.any(np.linalg.norm(arrays["position"], axis=1) == 0):
        raise InputError(source, key("position"), "a sample is at the Sun (r = 0)")

    if "stage" in data:
        stage_f = _array(data["stage"], source, key("stage"), (None,))
        if len(stage_f) != m:
            raise InputError(source, key("stage"), f"has {len(stage_f)} samples, time has {m}")
        if np.any(stage_f != np.round(stage_f)):
            raise InputError(source, key("stage"), "must be integers")
        stage = stage_f.astype(int)
        steps = np.diff(stage)
        if stage[0] != 0 or np.any((steps != 0) & (steps != 1)):
            raise InputError(source, key("stage"), "must start at 0 and increase in steps of 1")
    else:
        stage = np.zeros(m, dtype=int)
    dt = np.diff(time)
    same_stage = np.diff(stage) == 0
    if np.any(dt < 0):
        raise InputError(
            source, key("time"), f"decreases at sample {int(np.flatnonzero(dt < 0)[0]) + 1}"
        )
    if np.any((dt == 0) & same_stage):
        i = int(np.flatnonzero((dt == 0) & same_stage)[0]) + 1
        raise InputError(source, key("time"), f"repeats at sample {i} inside a stage")
    counts = np.bincount(stage)
    if np.any(counts < 2):
        raise InputError(source, key("stage"), f"stage {int(np.argmin(counts))} has < 2 samples")

    theta = None
    if "theta" in data:
        theta = _array(data["theta"], source, key("theta"), (None,))
        if len(theta) != m:
            raise InputError(source, key("theta"), f"has {len(theta)} samples, time has {m}")
        err = np.abs(theta - polar_angle(arrays["position"]))
        if np.any(err > THETA_TOL):
            raise InputError(
                source, key("theta"), f"disagrees with position at sample {int(np.argmax(err))}"
            )
    src = data.get("source")
    if src is not None and not isinstance(src, str):
        raise InputError(source, key("source"), "must be a string")
    law = (
        _parse_control_law(data["control_law"], source, key("control_law"))
        if data.get("control_law") is not None
        else None
    )
    surface = (
        _parse_surface(data["surface"], source, key("surface"))
        if data.get("surface") is not None
        else None
    )
    theta_end = (
        _number(data["theta_end"], source, key("theta_end"))
        if data.get("theta_end") is not None
        else None
    )
    return Trajectory(
        time=time,
        position=arrays["position"],
        velocity=arrays["velocity"],
        sail_normal=arrays["sail_normal"],
        stage=stage,
        mu=mu,
        beta=beta,
        theta=theta,
        source=src,
        control_law=law,
        surface=surface,
        theta_end=theta_end,
        origin=source,
    )


# --------------------------------------------------------------------------------------------
# Thresholds
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class VerificationThresholds:
    """Pass/fail thresholds and numerical settings of :func:`verify_trajectory`.

    Read from the ``[verification]`` table of a problem file by :meth:`from_mapping`; every key
    is optional. The defaults are set from what the checks measure, not from any case.

    Attributes
    ----------
    eom_residual_max : float, default 1e-6
        Max over samples of ``|a_samples - a_Eq1| / (mu/r^2)``.
    eom_residual_rms : float, default 1e-7
        RMS over samples of the same ratio (an order below the max: the one-sided stencils at
        stage ends dominate the max of an accurate trajectory).
    position_velocity_max : float, default 1e-6
        Max of ``|d position/dt - velocity| / sqrt(mu/r)`` (local circular speed).
    propagation_position_max_au : float, default 1e-6
        Max position deviation (AU, about 150 km) of a re-propagation from the samples.
    propagation_position_end_au : float, default 1e-6
        Position deviation at the final time (AU).
    stage_propagation_position_max_au : float, default 1e-6
        Max deviation of the per-stage re-propagations restarted at every stage (AU).
    flight_time_rel : float, default 1e-6
        ``|t_prop(theta_end) - t_given(theta_end)|`` relative to the flight time.
    surface_distance_max_au : float, default 1e-6
        Max radial offset ``|r - r_surface(theta)|`` (AU) of the samples / propagated sail.
    velocity_jump_rel : float, default 1e-8
        Max ``|Delta v|`` at a stage transition relative to the local speed (a physical
        trajectory has none; 1e-8 allows rounding only).
    position_jump_au : float, default 1e-9
        Max position jump at a stage transition (AU).
    theta_dot_squared_min : float, default 0.0
        Signed ``theta_dot^2`` in units of ``mu/r^3`` (negative where theta reverses) must
        exceed this along the path (the paper's theta is a monotonic parameter).
    lrl_j_min : float, default 0.0
        Eq 8: ``J/mu`` at each stage start must be >= this (reported, does not decide the verdict).
    derivative_points : int, default 9
        Points of the finite-difference stencils (order ``derivative_points - 1``).
    control_spline_degree : int, default 7
        Degree of the interpolating spline of the sampled sail normal in time.
    rtol, atol : float, default 1e-12, 1e-14
        Tolerances of ``solve_ivp`` (DOP853).
    event_search_factor : float, default 0.5
        A propagation that has not reached ``theta_end`` at the final time continues for up to
        this fraction of the flight time (holding the last control) to find it.
    """

    eom_residual_max: float = 1e-6
    eom_residual_rms: float = 1e-7
    position_velocity_max: float = 1e-6
    propagation_position_max_au: float = 1e-6
    propagation_position_end_au: float = 1e-6
    stage_propagation_position_max_au: float = 1e-6
    flight_time_rel: float = 1e-6
    surface_distance_max_au: float = 1e-6
    velocity_jump_rel: float = 1e-8
    position_jump_au: float = 1e-9
    theta_dot_squared_min: float = 0.0
    lrl_j_min: float = 0.0
    derivative_points: int = 9
    control_spline_degree: int = 7
    rtol: float = 1e-12
    atol: float = 1e-14
    event_search_factor: float = 0.5

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any] | None, source: str) -> VerificationThresholds:
        """Build from the ``[verification]`` table of a problem file (``None``: defaults).

        Raises
        ------
        InputError
            For an unknown key or a bad value, naming ``verification.<key>``.
        """
        if table is None:
            return cls()
        if not isinstance(table, Mapping):
            raise InputError(source, "verification", "must be a table")
        known = {f.name: f for f in fields(cls)}
        values: dict[str, Any] = {}
        for name, value in table.items():
            key = f"verification.{name}"
            if name not in known:
                raise InputError(source, key, f"unknown key (known: {', '.join(known)})")
            if name in ("derivative_points", "control_spline_degree"):
                if isinstance(value, bool) or not isinstance(value, int) or value < 2:
                    raise InputError(source, key, "must be an integer >= 2")
                values[name] = value
            else:
                x = _number(value, source, key)
                if name not in ("theta_dot_squared_min", "lrl_j_min") and x <= 0:
                    raise InputError(source, key, f"must be > 0, got {x:g}")
                values[name] = x
        return cls(**values)


# --------------------------------------------------------------------------------------------
# Numerics
# --------------------------------------------------------------------------------------------


def eq1_acceleration(
    position: FloatArray, sail_normal: FloatArray, mu: float, beta: float
) -> FloatArray:
    """Eq 1 with the ideal-sail force along n (NOTES item 1), for arrays (..., 3).

    ``a = -mu/r^2 r_hat + beta mu/r^2 (n . r_hat)^2 n``.
    """
    r = np.linalg.norm(position, axis=-1, keepdims=True)
    r_hat = position / r
    cos_cone = np.sum(sail_normal * r_hat, axis=-1, keepdims=True)
    return (mu / r**2) * (-r_hat + beta * cos_cone**2 * sail_normal)


def fornberg_weights(x0: float, nodes: FloatArray, order: int) -> FloatArray:
    """Finite-difference weights for the ``order``-th derivative at ``x0`` (Fornberg 1988).

    Fornberg, "Generation of finite difference formulas on arbitrarily spaced grids",
    Math. Comp. 51 (1988) 699-706. Returns ``w`` with ``f^(order)(x0) ~ w @ f(nodes)``.
    """
    offsets = np.asarray(nodes, dtype=float)[None, :] - x0
    return _fornberg_batch(offsets, order)[0]


def _fornberg_batch(offsets: FloatArray, order: int) -> FloatArray:
    """Fornberg's recursion for many stencils at once: ``offsets`` is (m, n), weights (m, n).

    Row ``i`` holds the node offsets ``x_j - x0`` of stencil ``i``; the recursion runs over the
    n nodes with every stencil advanced together (same operations as the scalar algorithm).
    """
    m, n = offsets.shape
    c = np.zeros((m, n, order + 1))
    c1 = np.ones(m)
    c4 = offsets[:, 0].copy()
    c[:, 0, 0] = 1.0
    for i in range(1, n):
        mn = min(i, order)
        c2 = np.ones(m)
        c5, c4 = c4, offsets[:, i].copy()
        ks = np.arange(mn, 0, -1)
        for j in range(i):
            c3 = offsets[:, i] - offsets[:, j]
            c2 = c2 * c3
            if j == i - 1:
                c[:, i, ks] = (c1 / c2)[:, None] * (
                    ks * c[:, i - 1, ks - 1] - c5[:, None] * c[:, i - 1, ks]
                )
                c[:, i, 0] = -c1 * c5 * c[:, i - 1, 0] / c2
            c[:, j, ks] = (c4[:, None] * c[:, j, ks] - ks * c[:, j, ks - 1]) / c3[:, None]
            c[:, j, 0] = c4 * c[:, j, 0] / c3
        c1 = c2
    return c[:, :, order]


def stage_derivative(time: FloatArray, values: FloatArray, points: int) -> FloatArray:
    """First time derivative of samples inside one stage by local finite differences.

    Each sample uses the ``points`` nearest samples of the stage (centred where possible,
    one-sided at the stage ends), so the derivative is of order ``points - 1`` on smooth motion
    and never reaches across a stage transition. Offsets are scaled by the stencil width before
    the weights are formed, for conditioning.
    """
    m = len(time)
    s = min(points, m)
    i = np.arange(m)
    j0 = np.clip(i - s // 2, 0, m - s)
    idx = j0[:, None] + np.arange(s)[None, :]
    nodes = time[idx]
    scale = nodes[:, -1] - nodes[:, 0]
    w = _fornberg_batch((nodes - time[:, None]) / scale[:, None], 1) / scale[:, None]
    return np.einsum("ij,ij...->i...", w, values[idx])


def theta_dot(position: FloatArray, velocity: FloatArray) -> FloatArray:
    """Polar-angle rate of Cartesian states (at the pole: the transverse speed over r)."""
    r2 = np.sum(position**2, axis=-1)
    rho = np.hypot(position[..., 0], position[..., 1])
    r_dot_r = np.sum(position * velocity, axis=-1)
    at_pole = rho == 0
    safe_rho = np.where(at_pole, 1.0, rho)
    td = (position[..., 2] * r_dot_r / r2 - velocity[..., 2]) / safe_rho
    pole = np.hypot(velocity[..., 0], velocity[..., 1]) / np.sqrt(r2)
    return np.where(at_pole, pole, td)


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


# --------------------------------------------------------------------------------------------
# Propagation
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Propagation:
    """A re-propagation of Eq 1 compared with the samples.

    ``position`` (M, 3) at the sample times (NaN where not propagated), ``deviation`` (M,) AU;
    ``dense_time``/``dense_position`` a finer path for plots; ``theta_end_time`` when the sail
    reached the target polar angle (NaN if not); ``message`` from the integrator.
    """

    position: FloatArray
    deviation: FloatArray
    dense_time: FloatArray
    dense_position: FloatArray
    theta_end_time: float
    success: bool
    message: str


def _rhs_factory(
    normal: Callable[[float, FloatArray], FloatArray], mu: float, beta: float
) -> Callable[[float, FloatArray], FloatArray]:
    def rhs(t: float, y: FloatArray) -> FloatArray:
        p = y[:3]
        r = math.sqrt(p @ p)
        n = normal(t, p)
        r_hat = p / r
        cos_cone = n @ r_hat
        acc = (mu / (r * r)) * (-r_hat + beta * cos_cone * cos_cone * n)
        return np.concatenate((y[3:], acc))

    return rhs


def _theta_event(target: float, direction: float) -> Callable[[float, FloatArray], float]:
    def event(t: float, y: FloatArray) -> float:
        return math.atan2(math.hypot(y[0], y[1]), y[2]) - target

    event.direction = direction  # type: ignore[attr-defined]
    return event


class _Segments:
    """Dense outputs of consecutive solve_ivp runs, evaluated at the sample times."""

    def __init__(self) -> None:
        self.pieces: list[tuple[float, float, Any]] = []
        self.messages: list[str] = []
        self.success = True

    def add(self, sol: Any) -> None:
        self.success &= bool(sol.success)
        if sol.message not in self.messages:
            self.messages.append(str(sol.message))
        if sol.sol is not None and sol.t[-1] > sol.t[0]:
            self.pieces.append((float(sol.t[0]), float(sol.t[-1]), sol.sol))

    def at(self, times: FloatArray, pieces: Sequence[tuple[float, float, Any]] | None = None):
        out = np.full((len(times), 3), np.nan)
        for t0, t1, fn in pieces if pieces is not None else self.pieces:
            mask = (times >= t0) & (times <= t1)
            if np.any(mask):
                out[mask] = fn(times[mask])[:3].T
        return out

    def dense(self, per_piece: int = 200) -> tuple[FloatArray, FloatArray]:
        ts, ps = [], []
        for t0, t1, fn in self.pieces:
            tt = np.linspace(t0, t1, per_piece)
            ts.append(tt)
            ps.append(fn(tt)[:3].T)
        if not ts:
            return np.empty(0), np.empty((0, 3))
        return np.concatenate(ts), np.concatenate(ps)


def _solve(rhs, t0, t1, y0, th: VerificationThresholds, events=None):
    return solve_ivp(
        rhs,
        (t0, t1),
        y0,
        method="DOP853",
        rtol=th.rtol,
        atol=th.atol,
        dense_output=True,
        events=events,
    )


def _normal_splines(traj: Trajectory, degree: int) -> list[BSpline]:
    splines = []
    for sl in traj.stage_slices():
        t = traj.time[sl]
        splines.append(make_interp_spline(t, traj.sail_normal[sl], k=min(degree, len(t) - 1)))
    return splines


def _time_control(spline: BSpline, t_lo: float, t_hi: float):
    n_lo, n_hi = spline(t_lo), spline(t_hi)

    def normal(t: float, p: FloatArray) -> FloatArray:
        # zero-order hold outside the stage's samples (gaps between stages, event search)
        n = n_lo if t < t_lo else n_hi if t > t_hi else spline(t)
        return n / math.sqrt(n @ n)

    return normal


def _target_theta(traj: Trajectory) -> float | None:
    if traj.theta_end is not None:
        return traj.theta_end
    if traj.control_law is not None:
        return traj.control_law.stages[-1].theta_end
    return None


def _direction(traj: Trajectory) -> float:
    th = polar_angle(traj.position)
    return 1.0 if th[-1] >= th[0] else -1.0


def propagate_time_control(
    traj: Trajectory, th: VerificationThresholds, restart_each_stage: bool
) -> Propagation:
    """Integrate Eq 1 with the sail normal interpolated in time from the samples.

    The normal of each stage is an interpolating spline of degree ``control_spline_degree`` of
    that stage's samples, renormalized. The whole-trajectory run carries the state across stage
    transitions (it cannot follow a velocity jump); ``restart_each_stage`` restarts every stage
    from its own first sample instead.

    An open-loop control n(t) can make Eq 1 unstable: on the sun-facing Kepler orbit
    (beta = 0.15) a sail ahead in phase meets a normal tilted backwards, is slowed, drops and gets
    further ahead, and deviations grow about e-fold per 140 days (measured: 2.4e-11 AU after one
    orbit, 8.6e-5 AU after five, against 1e-11 AU for the same orbit propagated as a Kepler
    orbit). Over long flights this deviation measures that amplification as well as the
    trajectory's error; the per-stage restarts and the control-law run are less exposed.
    """
    splines = _normal_splines(traj, th.control_spline_degree)
    rhs_of = [
        _rhs_factory(_time_control(sp, traj.time[sl][0], traj.time[sl][-1]), traj.mu, traj.beta)
        for sp, sl in zip(splines, traj.stage_slices(), strict=True)
    ]
    slices = traj.stage_slices()
    target = _target_theta(traj)
    events = [_theta_event(target, _direction(traj))] if target is not None else None
    seg = _Segments()
    position = np.full_like(traj.position, np.nan)
    y = np.concatenate((traj.position[0], traj.velocity[0]))
    hit = math.nan
    for s, sl in enumerate(slices):
        t0 = traj.time[sl][0]
        t1 = traj.time[slices[s + 1]][0] if s + 1 < len(slices) else traj.time[-1]
        if restart_each_stage or s == 0:
            y = np.concatenate((traj.position[sl][0], traj.velocity[sl][0]))
        sol = _solve(rhs_of[s], t0, t1, y, th, events)
        seg.add(sol)
        if events and math.isnan(hit) and len(sol.t_events[0]):
            hit = float(sol.t_events[0][0])
        position[sl] = seg.at(traj.time[sl], seg.pieces[-1:])
        y = sol.y[:, -1]
        if not sol.success:
            break
    if events and math.isnan(hit) and seg.success and not restart_each_stage:
        t_final = traj.time[-1]
        t_lim = t_final + th.event_search_factor * (t_final - traj.time[0])
        events[0].terminal = True  # type: ignore[attr-defined]
        sol = _solve(rhs_of[-1], t_final, t_lim, y, th, events)
        if len(sol.t_events[0]):
            hit = float(sol.t_events[0][0])
    dev = np.linalg.norm(position - traj.position, axis=1)
    dt, dp = seg.dense()
    return Propagation(position, dev, dt, dp, hit, seg.success, "; ".join(seg.messages))


def propagate_control_law(
    traj: Trajectory, th: VerificationThresholds, restart_each_stage: bool
) -> Propagation:
    """Integrate Eq 1 with the sail normal fed back from the propagated state by ``control_law``.

    Stage i's law applies until the propagated polar angle reaches its ``theta_end`` (an event),
    then stage i+1's. The run continues with the last law to the final sample time, and beyond
    it (``event_search_factor``) until ``theta_end`` is reached. ``restart_each_stage`` restarts
    stage i from its own first sample and stops it at the stage's ``theta_end``.
    """
    law = traj.control_law
    assert law is not None
    n_law = len(law.stages)
    slices = traj.stage_slices()
    t_first, t_final = traj.time[0], traj.time[-1]
    t_lim = t_final + th.event_search_factor * (t_final - t_first)
    seg = _Segments()
    position = np.full_like(traj.position, np.nan)
    target = _target_theta(traj)
    hit = math.nan

    def rhs(s: int):
        return _rhs_factory(lambda t, p: law_normal(law, p, s), traj.mu, traj.beta)

    def direction(s: int) -> float:
        st = law.stages[s]
        return 1.0 if st.theta_end > st.theta_start else -1.0

    if restart_each_stage:
        for s, sl in enumerate(slices[:n_law]):
            t0, t1 = traj.time[sl][0], traj.time[sl][-1]
            y = np.concatenate((traj.position[sl][0], traj.velocity[sl][0]))
            ev = _theta_event(law.stages[s].theta_end, direction(s))
            ev.terminal = True  # type: ignore[attr-defined]
            sol = _solve(rhs(s), t0, t1 + th.event_search_factor * (t1 - t0), y, th, [ev])
            seg.add(sol)
            position[sl] = seg.at(traj.time[sl], seg.pieces[-1:])
    else:
        y = np.concatenate((traj.position[0], traj.velocity[0]))
        t = t_first
        for s in range(n_law):
            last = s == n_law - 1
            ev = _theta_event(target if last else law.stages[s].theta_end, direction(s))
            ev.terminal = not last  # type: ignore[attr-defined]
            sol = _solve(rhs(s), t, t_final if last else t_lim, y, th, [ev])
            seg.add(sol)
            if last and len(sol.t_events[0]):
                hit = float(sol.t_events[0][0])
            t, y = float(sol.t[-1]), sol.y[:, -1]
            if not sol.success or (not last and not len(sol.t_events[0])):
                break
        else:
            if math.isnan(hit) and t_lim > t:
                ev.terminal = True  # type: ignore[attr-defined]
                sol = _solve(rhs(n_law - 1), t, t_lim, y, th, [ev])
                if len(sol.t_events[0]):
                    hit = float(sol.t_events[0][0])
        position = seg.at(traj.time)
    dev = np.linalg.norm(position - traj.position, axis=1)
    dt, dp = seg.dense()
    return Propagation(position, dev, dt, dp, hit, seg.success, "; ".join(seg.messages))


def given_theta_time(traj: Trajectory, target: float) -> float:
    """Time at which the samples reach polar angle ``target`` (cubic Hermite in time; NaN if never).

    A stage transition is a single instant, so the interpolation runs stage by stage.
    """
    th_all = polar_angle(traj.position)
    td_all = theta_dot(traj.position, traj.velocity)
    for sl in traj.stage_slices():
        t, th, td = traj.time[sl], th_all[sl], td_all[sl]
        f = th - target
        # an end point at the target up to rounding (a semi-analytic stage ends exactly there)
        if abs(f[0]) <= 1e-12:
            return float(t[0])
        if abs(f[-1]) <= 1e-12:
            f[-1] = 0.0
        for i in np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) <= 0):
            if f[i + 1] == 0:
                return float(t[i + 1])
            h = CubicHermiteSpline(t[i : i + 2], f[i : i + 2], td[i : i + 2])
            return float(brentq(h, t[i], t[i + 1], xtol=1e-14, rtol=1e-15))
    return math.nan


# --------------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Check:
    """One verification check: ``passed`` means ``value`` is on the right side of ``threshold``.

    ``decides`` is False for checks reported without deciding the verdict (Eq 8).
    """

    name: str
    value: float
    threshold: float
    passed: bool
    unit: str
    detail: str
    decides: bool = True


@dataclass(frozen=True, eq=False)
class VerificationReport:
    """Result of :func:`verify_trajectory`.

    ``passed`` is True when every deciding check passed. The arrays (per sample unless noted)
    serve the plots: ``eom_residual`` and ``position_velocity_residual`` (relative),
    ``propagation`` / ``stage_propagation`` (time-interpolated control) and ``law_propagation``
    / ``law_stage_propagation`` (control law fed back; None without a law).
    """

    passed: bool
    checks: tuple[Check, ...]
    skipped: tuple[tuple[str, str], ...]
    thresholds: VerificationThresholds
    time: FloatArray
    stage: np.ndarray
    position: FloatArray
    theta: FloatArray
    eom_residual: FloatArray
    position_velocity_residual: FloatArray
    theta_dot_squared: FloatArray
    propagation: Propagation
    stage_propagation: Propagation
    law_propagation: Propagation | None
    law_stage_propagation: Propagation | None
    transitions: tuple[dict[str, float], ...]
    lrl_j: tuple[dict[str, Any], ...]
    theta_end_times: dict[str, float] = field(default_factory=dict)
    source: str | None = None
    origin: str = ""

    @property
    def failed(self) -> tuple[Check, ...]:
        """Deciding checks that failed."""
        return tuple(c for c in self.checks if c.decides and not c.passed)

    def summary(self) -> dict[str, Any]:
        """Small JSON-ready dict for embedding in ``solution.json``."""
        return {
            "schema": REPORT_SCHEMA,
            "passed": self.passed,
            "failed_checks": [c.name for c in self.failed],
            "checks": {
                c.name: {"value": c.value, "threshold": c.threshold, "passed": c.passed}
                for c in self.checks
            },
        }

    def to_dict(self) -> dict[str, Any]:
        """Every number of the report, JSON-ready (lists and floats; inf/NaN left to the writer)."""

        def prop(p: Propagation | None) -> dict[str, Any] | None:
            if p is None:
                return None
            return {
                "success": p.success,
                "message": p.message,
                "theta_end_time": p.theta_end_time,
                "position": p.position.tolist(),
                "deviation_au": p.deviation.tolist(),
            }

        return {
            "schema": REPORT_SCHEMA,
            "passed": self.passed,
            "source": self.source,
            "origin": self.origin,
            "checks": [asdict(c) for c in self.checks],
            "skipped": [{"name": n, "reason": r} for n, r in self.skipped],
            "thresholds": asdict(self.thresholds),
            "transitions": list(self.transitions),
            "lrl_j": list(self.lrl_j),
            "theta_end_times": dict(self.theta_end_times),
            "samples": {
                "time": self.time.tolist(),
                "stage": self.stage.tolist(),
                "theta": self.theta.tolist(),
                "eom_residual": self.eom_residual.tolist(),
                "position_velocity_residual": self.position_velocity_residual.tolist(),
                "theta_dot_squared": self.theta_dot_squared.tolist(),
            },
            "propagation": prop(self.propagation),
            "stage_propagation": prop(self.stage_propagation),
            "law_propagation": prop(self.law_propagation),
            "law_stage_propagation": prop(self.law_stage_propagation),
        }


def _max(x: FloatArray) -> float:
    """Max ignoring NaN; +inf if nothing was compared (a check on nothing must not pass)."""
    x = np.asarray(x, dtype=float)
    return float(np.nanmax(x)) if np.any(np.isfinite(x)) else math.inf


def _le(name, value, threshold, unit, detail, decides=True) -> Check:
    return Check(
        name, float(value), float(threshold), bool(value <= threshold), unit, detail, decides
    )


def _propagation_checks(
    prefix: str,
    whole: Propagation,
    per_stage: Propagation,
    th: VerificationThresholds,
    t_end: float,
    whole_detail: str,
    stage_detail: str,
) -> list[Check]:
    """The position checks of one re-propagation (whole flight and restarted per stage)."""
    end = whole.deviation[-1] if np.isfinite(whole.deviation[-1]) else math.inf
    return [
        _le(
            f"{prefix}propagation_position_max",
            _max(whole.deviation),
            th.propagation_position_max_au,
            "AU",
            whole_detail,
        ),
        _le(
            f"{prefix}propagation_position_end",
            end,
            th.propagation_position_end_au,
            "AU",
            f"at t = {t_end:.6g} d" + ("" if whole.success else f"; integrator: {whole.message}"),
        ),
        _le(
            f"{prefix}stage_propagation_position_max",
            _max(per_stage.deviation),
            th.stage_propagation_position_max_au,
            "AU",
            stage_detail,
        ),
    ]


def _flight_time_check(
    name: str,
    prop: Propagation,
    t_given: float,
    flight: float,
    target: float,
    th: VerificationThresholds,
) -> Check:
    """When the re-propagated sail reaches theta_end, against the samples' time."""
    gap = prop.theta_end_time - t_given
    return _le(
        name,
        abs(gap) / flight if np.isfinite(gap) else math.inf,
        th.flight_time_rel,
        "flight time",
        f"reaches theta = {math.degrees(target):.6g} deg at t = {prop.theta_end_time:.10g} d "
        f"(samples: {t_given:.10g} d)",
    )


def verify_trajectory(
    traj: Trajectory, thresholds: VerificationThresholds = VerificationThresholds()
) -> VerificationReport:
    """Check ``traj`` against Eq 1 (with NOTES item 1) and the conditions of Sections 2-4.

    Parameters
    ----------
    traj
        From :func:`parse_trajectory`.
    thresholds
        Pass/fail limits and numerical settings.

    Returns
    -------
    VerificationReport
        Every check with its value, threshold and verdict; the arrays for plots.

    Notes
    -----
    The residual needs samples dense enough for a ``derivative_points``-point stencil: with
    M samples per revolution the stencil error scales like ``(2 pi / M)^(points - 1)``. A stage
    needs at least 2 samples (the stencil shrinks to the stage's size).
    """
    th = thresholds
    mu, beta = traj.mu, traj.beta
    pos, vel = traj.position, traj.velocity
    r = np.linalg.norm(pos, axis=1)
    theta = polar_angle(pos)
    checks: list[Check] = []
    skipped: list[tuple[str, str]] = []

    # a. equation-of-motion residual and position-velocity consistency
    state_fd = np.empty((len(pos), 6))
    for sl in traj.stage_slices():
        state = np.hstack((pos[sl], vel[sl]))
        state_fd[sl] = stage_derivative(traj.time[sl], state, th.derivative_points)
    pos_fd, acc_fd = state_fd[:, :3], state_fd[:, 3:]
    acc_eq1 = eq1_acceleration(pos, traj.sail_normal, mu, beta)
    eom_res = np.linalg.norm(acc_fd - acc_eq1, axis=1) / (mu / r**2)
    pv_res = np.linalg.norm(pos_fd - vel, axis=1) / np.sqrt(mu / r)
    i_max = int(np.argmax(eom_res))
    checks.append(
        _le(
            "eom_residual_max",
            eom_res.max(),
            th.eom_residual_max,
            "mu/r^2",
            f"max |dv/dt - a_Eq1| / (mu/r^2) at sample {i_max} (t = {traj.time[i_max]:.6g} d); "
            f"{th.derivative_points}-point stencils within stages",
        )
    )
    checks.append(
        _le(
            "eom_residual_rms",
            math.sqrt(float(np.mean(eom_res**2))),
            th.eom_residual_rms,
            "mu/r^2",
            "RMS over samples of |dv/dt - a_Eq1| / (mu/r^2)",
        )
    )
    checks.append(
        _le(
            "position_velocity_max",
            pv_res.max(),
            th.position_velocity_max,
            "sqrt(mu/r)",
            f"max |dx/dt - v| / sqrt(mu/r) at sample {int(np.argmax(pv_res))}",
        )
    )

    # b. re-propagation with the control interpolated in time
    prop = propagate_time_control(traj, th, restart_each_stage=False)
    stage_prop = propagate_time_control(traj, th, restart_each_stage=True)
    jump_note = (
        " (stages start with velocity jumps: see transition checks)" if traj.n_stages > 1 else ""
    )
    checks += _propagation_checks(
        "",
        prop,
        stage_prop,
        th,
        traj.time[-1],
        "control interpolated in time, from the initial state" + jump_note,
        "control interpolated in time, every stage restarted from its first sample",
    )
    law = traj.control_law
    law_prop = law_stage_prop = None
    target = _target_theta(traj)
    flight = traj.time[-1] - traj.time[0]
    theta_end_times: dict[str, float] = {}
    if target is not None:
        t_given = given_theta_time(traj, target)
        theta_end_times = {
            "theta_end_rad": target,
            "given": t_given,
            "propagation": prop.theta_end_time,
        }
        checks.append(
            _flight_time_check("propagation_flight_time", prop, t_given, flight, target, th)
        )
    else:
        skipped.append(("propagation_flight_time", "no theta_end and no control_law"))
    if law is not None:
        if len(law.stages) != traj.n_stages:
            skipped.append(
                (
                    "law_propagation",
                    f"control_law has {len(law.stages)} stages, samples have {traj.n_stages}",
                )
            )
            law = None
    if law is not None:
        law_prop = propagate_control_law(traj, th, restart_each_stage=False)
        law_stage_prop = propagate_control_law(traj, th, restart_each_stage=True)
        theta_end_times["law_propagation"] = law_prop.theta_end_time
        checks += _propagation_checks(
            "law_",
            law_prop,
            law_stage_prop,
            th,
            traj.time[-1],
            f"control_law ({law.type}) fed back from the propagated state" + jump_note,
            "control_law fed back, every stage restarted from its first sample",
        )
        t_given = theta_end_times["given"]
        checks.append(_flight_time_check("law_flight_time", law_prop, t_given, flight, target, th))
    elif traj.control_law is None:
        skipped.append(("law_propagation", "no control_law"))

    if traj.surface is not None:
        surf = traj.surface

        def offset(p: FloatArray) -> FloatArray:
            return np.abs(np.linalg.norm(p, axis=1) - surf.r_of_theta(polar_angle(p)))

        checks.append(
            _le(
                "surface_distance_samples",
                _max(offset(pos)),
                th.surface_distance_max_au,
                "AU",
                f"max |r - r_surface(theta)| of the samples ({surf.type})",
            )
        )
        best = law_prop if law_prop is not None else prop
        checks.append(
            _le(
                "surface_distance_propagated",
                _max(offset(best.dense_position)) if len(best.dense_position) else math.inf,
                th.surface_distance_max_au,
                "AU",
                "max |r - r_surface(theta)| along the "
                + ("control-law" if law_prop is not None else "time-control")
                + " propagation",
            )
        )
    else:
        skipped.append(("surface_distance", "no surface"))

    # c. conditions of the surface constraint approach, and stage transitions
    td = theta_dot(pos, vel)
    td2_signed = _direction(traj) * np.sign(td) * td**2 * r**3 / mu
    if traj.control_law is not None or traj.surface is not None:
        i_min = int(np.argmin(td2_signed))
        checks.append(
            Check(
                "theta_dot_squared_min",
                float(td2_signed[i_min]),
                th.theta_dot_squared_min,
                bool(td2_signed[i_min] > th.theta_dot_squared_min),
                "mu/r^3",
                f"min over samples of signed theta_dot^2 (negative: theta reverses), "
                f"at sample {i_min}",
            )
        )
    else:
        skipped.append(("theta_dot_squared_min", "not a surface-constraint trajectory"))

    lrl: list[dict[str, Any]] = []
    if traj.control_law is not None and traj.surface is not None:
        for s in range(len(traj.control_law.stages)):
            j, note = lrl_j(traj.control_law, traj.surface, beta, s)
            lrl.append(
                {
                    "stage": s,
                    "theta_0_rad": traj.control_law.stages[s].theta_start,
                    "j_over_mu": j,
                    "note": note,
                }
            )
        j_vals = [d["j_over_mu"] for d in lrl]
        finite = [j for j in j_vals if not math.isnan(j)]
        if finite:
            j_min = min(finite)
            checks.append(
                Check(
                    "lrl_j_min",
                    j_min,
                    th.lrl_j_min,
                    bool(j_min >= th.lrl_j_min),
                    "mu",
                    "Eq 8 (as printed) at each stage start: J/mu = "
                    + ", ".join(f"{j:.6g}" for j in j_vals)
                    + "; the paper's condition, does not decide the verdict",
                    decides=False,
                )
            )
        else:
            skipped.append(("lrl_j_min", lrl[0]["note"]))
    else:
        skipped.append(("lrl_j_min", "needs control_law and surface"))

    transitions: list[dict[str, float]] = []
    for sl in traj.stage_slices()[1:]:
        i = sl.start
        if traj.time[i] != traj.time[i - 1]:
            transitions.append(
                {"stage": int(traj.stage[i]), "time": float(traj.time[i]), "repeated_sample": False}
            )
            continue
        dv = float(np.linalg.norm(vel[i] - vel[i - 1]))
        speed = float(max(np.linalg.norm(vel[i - 1]), np.linalg.norm(vel[i])))
        transitions.append(
            {
                "stage": int(traj.stage[i]),
                "time": float(traj.time[i]),
                "repeated_sample": True,
                "theta_rad": float(theta[i]),
                "delta_v_au_per_day": dv,
                "delta_v_rel": dv / speed,
                "delta_x_au": float(np.linalg.norm(pos[i] - pos[i - 1])),
            }
        )
    measured = [d for d in transitions if d["repeated_sample"]]
    if measured:
        worst = max(measured, key=lambda d: d["delta_v_rel"])
        checks.append(
            _le(
                "transition_velocity_jump",
                worst["delta_v_rel"],
                th.velocity_jump_rel,
                "local speed",
                f"max |Delta v| = {worst['delta_v_au_per_day']:.6g} AU/d at the start of stage "
                f"{worst['stage']} (t = {worst['time']:.6g} d)",
            )
        )
        checks.append(
            _le(
                "transition_position_jump",
                max(d["delta_x_au"] for d in measured),
                th.position_jump_au,
                "AU",
                "max position jump at a stage transition",
            )
        )
    else:
        skipped.append(("transition_velocity_jump", "no stage transition with a repeated sample"))
    if any(not d["repeated_sample"] for d in transitions):
        skipped.append(
            (
                "transition_velocity_jump (some)",
                "a stage starts after a gap in time: the jump cannot be measured",
            )
        )

    passed = all(c.passed for c in checks if c.decides)
    return VerificationReport(
        passed=passed,
        checks=tuple(checks),
        skipped=tuple(skipped),
        thresholds=th,
        time=traj.time,
        stage=traj.stage,
        position=pos,
        theta=theta,
        eom_residual=eom_res,
        position_velocity_residual=pv_res,
        theta_dot_squared=td2_signed,
        propagation=prop,
        stage_propagation=stage_prop,
        law_propagation=law_prop,
        law_stage_propagation=law_stage_prop,
        transitions=tuple(transitions),
        lrl_j=tuple(lrl),
        theta_end_times=theta_end_times,
        source=traj.source,
        origin=traj.origin,
    )


def _fmt(x: float) -> str:
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "+inf" if x > 0 else "-inf"
    return f"{x:.3e}"


def render_markdown(report: VerificationReport, figure_names: Mapping[str, str]) -> str:
    """Text of ``verification.md``: the verdict first, a table of checks, then the figures.

    ``figure_names`` maps a caption to a file name relative to the Markdown file.
    """
    lines = ["# Verification against Eq 1", ""]
    if report.passed:
        lines.append(
            f"**Verdict: PASSED** - all {sum(c.decides for c in report.checks)} "
            "deciding checks pass."
        )
    else:
        names = ", ".join(f"`{c.name}`" for c in report.failed)
        lines.append(f"**Verdict: FAILED** - {len(report.failed)} check(s) fail: {names}.")
    lines += [
        "",
        "Eq 1 with the ideal-sail force along the sail normal (NOTES item 1): "
        "`a = -mu/r^2 r_hat + beta mu/r^2 (n.r_hat)^2 n`.",
        f"Trajectory: `{report.origin}`"
        + (f" (source `{report.source}`)" if report.source else "")
        + f", {len(report.time)} samples, {int(report.stage[-1]) + 1} stage(s).",
        "",
        "| check | value | threshold | unit | result | detail |",
        "|---|---|---|---|---|---|",
    ]
    for c in report.checks:
        verdict = ("pass" if c.passed else "**FAIL**") + ("" if c.decides else " (reported only)")
        detail = c.detail.replace("|", "\\|")
        lines.append(
            f"| `{c.name}` | {_fmt(c.value)} | {_fmt(c.threshold)} | {c.unit} | {verdict} "
            f"| {detail} |"
        )
    if report.skipped:
        lines += ["", "Not applicable:", ""]
        lines += [f"- `{n}`: {r}" for n, r in report.skipped]
    measured = [d for d in report.transitions if d.get("repeated_sample")]
    if measured:
        lines += [
            "",
            "| stage start | t (d) | theta (deg) | abs Delta v (AU/d) | Delta v / v |",
            "|---|---|---|---|---|",
        ]
        for d in measured:
            lines.append(
                f"| {d['stage']} | {d['time']:.6g} | {math.degrees(d['theta_rad']):.6g} | "
                f"{_fmt(d['delta_v_au_per_day'])} | {_fmt(d['delta_v_rel'])} |"
            )
    if figure_names:
        lines += ["", "## Figures", ""]
        lines += [f"![{caption}]({name})" for caption, name in figure_names.items()]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# Exact solutions of Eq 1, for validating this verifier (tests, docs/examples)
# --------------------------------------------------------------------------------------------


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
        extra = {
            "control_law": {
                "type": "constant_clock",
                "cone_angle_deg": 0.0,
                "stages": [
                    {
                        "theta_start_deg": math.degrees(theta[0]),
                        "theta_end_deg": math.degrees(theta[-1]),
                        "clock_angle_deg": 0.0,
                    }
                ],
            },
            "surface": {
                "type": "tabulated",
                "theta": grid.tolist(),
                "r": (p_semi / (1.0 + e * np.cos(grid - tp))).tolist(),
            },
            "theta_end": float(theta[-1]),
        }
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
    return _trajectory_dict(
        t,
        position,
        velocity,
        normal,
        mu,
        beta,
        "sail_nlp.verify.log_spiral_trajectory",
        control_law={
            "type": "constant_clock",
            "cone_angle_deg": cone_angle_deg,
            "stages": [
                {
                    "theta_start_deg": theta0_deg,
                    "theta_end_deg": math.degrees(theta[-1]),
                    "clock_angle_deg": 0.0,
                }
            ],
        },
        surface={
            "type": "tabulated",
            "theta": grid.tolist(),
            "r": (r0 * np.exp(math.tan(ga) * (grid - th0))).tolist(),
        },
        theta_end=float(theta[-1]),
    )
