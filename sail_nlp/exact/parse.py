"""A problem file's ``[exact]`` table -> :class:`ExactConfig` (validated).

Every table is read through :class:`sail_nlp.inputs.fields.Table`, so wrong types, missing keys
and unknown keys read as in the other problem files (key path, "did you mean"). Each table has
its parser; the checks across tables (a planar problem with a latitude target, a start or target
off the sphere constraint, a terminal set inside the Sun) raise :class:`InputError` naming the
key they blame. Units: AU, days, degrees; ``mu`` in AU^3/day^2.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from sail_nlp.constants import MU_SUN
from sail_nlp.exact.boundary import _canonical_initial
from sail_nlp.exact.config import (
    OPTIMAL_CONE_DEG,
    SUN_RADIUS_AU,
    CircularInitial,
    CircularTarget,
    ExactConfig,
    PhaseSpec,
    PointTarget,
    PropagatedGuess,
    RadiusLatitudeTarget,
    SemiAnalyticGuess,
    SemiAnalyticSphereInitial,
    SolverOptions,
    SphereConstraint,
    SpiralGuess,
    StateInitial,
)
from sail_nlp.inputs.errors import InputError
from sail_nlp.inputs.fields import Table

_TOP_KEYS = (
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
)
# the keys of every type of a table (a key of another type than the table's is ignored)
_INITIAL_KEYS = (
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
)
_TERMINAL_KEYS = ("type", "position", "velocity", "radius", "theta_deg", "inclination_deg")
_PHASE_KEYS = ("n_intervals", "fixed_cone_deg", "cone_min_deg", "cone_max_deg")
_GUESS_KEYS = ("type", "cone_deg", "duration_days", "theta_end_deg")
_SOLVER_KEYS = (
    "max_iter",
    "tol",
    "constr_viol_tol",
    "print_level",
    "output_file",
    "max_cpu_time",
)

Initial = StateInitial | CircularInitial | SemiAnalyticSphereInitial
Terminal = PointTarget | RadiusLatitudeTarget | CircularTarget


def _table(parent: Table, name: str, keys: tuple[str, ...]) -> Table:
    """The sub-table ``name`` of ``parent`` (required), its unknown keys rejected first."""
    t = Table(parent.get(name), parent.key(name), parent.source, required=True)
    t.done(allowed_extra=keys)
    return t


def _vector(t: Table, name: str, dim: int) -> tuple[float, ...]:
    """A position or velocity: 2 or 3 numbers, at least ``dim``."""
    if not t.has(name):
        raise t.missing(name, "a list of 2 or 3 numbers")
    v = t.get(name)
    ok = isinstance(v, (list, tuple)) and len(v) in (2, 3)
    ok = ok and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)
    if not ok:
        raise t.error(name, "must be a list of 2 or 3 numbers")
    if len(v) < dim:
        raise t.error(name, f"needs {dim} components for a 3-D problem")
    return tuple(float(c) for c in v)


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
    top = Table(table, "exact", source, required=True)
    top.done(allowed_extra=_TOP_KEYS)  # first: a misspelt key must not surface as another error
    mu = top.number("mu", MU_SUN)
    beta = top.number("beta")
    if mu <= 0:
        raise top.error("mu", "must be > 0")
    if not 0 < beta < 1:
        raise top.error("beta", f"must be in (0, 1), got {beta:g}")
    planar = top.boolean("planar", False)
    initial = _parse_initial(_table(top, "initial", _INITIAL_KEYS), planar)
    terminal = _parse_terminal(_table(top, "terminal", _TERMINAL_KEYS), planar)
    sphere = None
    if top.has("sphere"):
        if planar:
            raise top.error("sphere", "the sphere constraint needs a 3-D problem")
        sphere = _parse_sphere(_table(top, "sphere", ("a", "R")))
        probe = ExactConfig(beta=beta, initial=initial, terminal=terminal, mu=mu)
        _check_on_sphere(top, sphere, probe)
    phases = _parse_phases(top)
    mesh_factors = _parse_mesh_factors(top)
    guess: PropagatedGuess | SpiralGuess | SemiAnalyticGuess = PropagatedGuess()
    if top.has("guess"):
        guess = _parse_guess(_table(top, "guess", _GUESS_KEYS), initial)
    solver = SolverOptions()
    if top.has("solver"):
        solver = _parse_solver(_table(top, "solver", _SOLVER_KEYS))
    return ExactConfig(
        beta=beta,
        initial=initial,
        terminal=terminal,
        mu=mu,
        planar=planar,
        phases=phases,
        sphere=sphere,
        guess=guess,
        mesh_factors=mesh_factors,
        solver=solver,
        name=str(top.get("name", "")),
        **_parse_mesh_options(top),
    )


def _parse_initial(t: Table, planar: bool) -> Initial:
    """``[exact.initial]``: a state, a circular orbit or the semi-analytic sphere state."""
    dim = 2 if planar else 3
    kind = t.string("type", choices=("state", "circular", "semi_analytic_sphere"))
    initial: Initial
    if kind == "state":
        initial = StateInitial(_vector(t, "position", dim), _vector(t, "velocity", dim))
        r0 = float(np.linalg.norm(initial.position[:dim]))
    elif kind == "circular":
        initial = CircularInitial(t.number("radius"), t.number("inclination_deg", 0.0))
        r0 = initial.radius
        if planar and initial.inclination_deg != 0.0:
            raise t.error("inclination_deg", "a planar problem has no inclination")
    else:
        if planar:
            raise t.error("type", "a sphere start needs a 3-D problem")
        initial = SemiAnalyticSphereInitial(
            t.number("theta_deg"),
            t.number("k"),
            t.number("cone_deg", OPTIMAL_CONE_DEG),
            t.number("a", 0.5),
            t.number("R", 0.5),
        )
        if not 0 < initial.theta_deg < 90:
            raise t.error("theta_deg", "must be in (0, 90) deg (pole excluded)")
        if not -90 < initial.cone_deg < 0:
            raise t.error("cone_deg", "must be in (-90, 0) deg (NOTES: signs)")
        th = math.radians(initial.theta_deg)
        r0 = initial.a * math.cos(th) + math.sqrt(initial.R**2 - initial.a**2 * math.sin(th) ** 2)
    if r0 <= SUN_RADIUS_AU:
        raise InputError(t.source, t.path, f"starts inside the Sun (r = {r0:g} AU)")
    return initial


def _parse_terminal(t: Table, planar: bool) -> Terminal:
    """``[exact.terminal]``: a point (with or without velocity), a radius and latitude, or a
    circular orbit."""
    dim = 2 if planar else 3
    kind = t.string("type", choices=("point", "radius_latitude", "circular"))
    terminal: Terminal
    if kind == "point":
        vel = _vector(t, "velocity", dim) if t.has("velocity") else None
        terminal = PointTarget(_vector(t, "position", dim), vel)
        rf = float(np.linalg.norm(terminal.position[:dim]))
    elif kind == "radius_latitude":
        if planar:
            raise t.error("type", "a latitude target needs a 3-D problem")
        terminal = RadiusLatitudeTarget(t.number("radius"), t.number("theta_deg"))
        rf = terminal.radius
        if not 0 < terminal.theta_deg < 180:
            raise t.error("theta_deg", "must be in (0, 180) deg")
    else:
        inc = None
        if t.get("inclination_deg") is not None:
            inc = t.number("inclination_deg")
            if planar:
                raise t.error("inclination_deg", "a planar problem is coplanar")
        terminal = CircularTarget(t.number("radius"), inc)
        rf = terminal.radius
    if rf <= SUN_RADIUS_AU:
        raise InputError(
            t.source, t.path, f"unreachable: r = {rf:g} AU is inside the Sun ({SUN_RADIUS_AU} AU)"
        )
    return terminal


def _parse_sphere(t: Table) -> SphereConstraint:
    """``[exact.sphere]``: the path constraint of Eq 13."""
    sphere = SphereConstraint(t.number("a"), t.number("R"))
    if sphere.R <= 0:
        raise t.error("R", "must be > 0")
    return sphere


def _check_on_sphere(top: Table, sphere: SphereConstraint, probe: ExactConfig) -> None:
    """The start (position, and velocity tangent) and the target must lie on the sphere."""
    x0 = _canonical_initial(probe)
    c = np.array([0.0, 0.0, sphere.a])
    if abs(np.linalg.norm(x0[:3] - c) - sphere.R) > 1e-9 or abs((x0[:3] - c) @ x0[3:]) > 1e-6:
        raise top.error(
            "initial",
            "contradicts exact.sphere: the start is not on the sphere "
            "(or its velocity is not tangent to it)",
        )
    terminal = probe.terminal
    if isinstance(terminal, RadiusLatitudeTarget):
        th = math.radians(terminal.theta_deg)
        pt = terminal.radius * np.array([math.sin(th), 0.0, math.cos(th)])
    elif isinstance(terminal, PointTarget):
        pt = np.asarray(terminal.position, float)
    else:
        raise top.error("terminal.type", "a circular target cannot lie on the sphere")
    if abs(np.linalg.norm(pt - c) - sphere.R) > 1e-9:
        raise top.error("terminal", "contradicts exact.sphere: the target is off the sphere")


def _parse_phases(top: Table) -> tuple[PhaseSpec, ...]:
    """``[[exact.phases]]``: at least one phase (default: one of 60 intervals)."""
    tp = top.get("phases", [{}])
    if not isinstance(tp, list) or not tp:
        raise top.error("phases", "needs at least one phase ([[exact.phases]])")
    phases = []
    for i, raw in enumerate(tp):
        ph = Table(raw, f"{top.key('phases')}[{i}]", top.source)
        ph.done(allowed_extra=_PHASE_KEYS)
        n = ph.integer("n_intervals", 60, ge=4)
        fc = None
        if ph.get("fixed_cone_deg") is not None:
            fc = ph.number("fixed_cone_deg")
            if not -90 < fc < 90:
                raise ph.error("fixed_cone_deg", "must be in (-90, 90) deg")
        cmin = ph.number("cone_min_deg", 0.0)
        cmax = ph.number("cone_max_deg", 90.0)
        if not 0 <= cmin < cmax <= 90:
            raise ph.error("cone_max_deg", "need 0 <= cone_min_deg < cone_max_deg <= 90")
        phases.append(PhaseSpec(n, fc, cmin, cmax))
    return tuple(phases)


def _parse_mesh_factors(top: Table) -> tuple[float, ...]:
    """``mesh_factors``: the meshes solved in turn, as fractions of each phase's intervals."""
    mf = top.get("mesh_factors", [0.25, 1.0])
    if (
        not isinstance(mf, list)
        or not mf
        or not all(isinstance(f, (int, float)) and not isinstance(f, bool) and f > 0 for f in mf)
    ):
        raise top.error("mesh_factors", "must be a non-empty list of numbers > 0")
    return tuple(float(f) for f in mf)


def _parse_guess(t: Table, initial: Initial) -> PropagatedGuess | SpiralGuess | SemiAnalyticGuess:
    """``[exact.guess]``: a propagated steering law, a spiral or the semi-analytic trajectory."""
    kind = t.string("type", choices=("propagated", "spiral", "semi_analytic"))
    if kind == "propagated":
        duration = t.number("duration_days") if t.has("duration_days") else None
        return PropagatedGuess(t.number("cone_deg", 35.26), duration)
    if kind == "spiral":
        return SpiralGuess(t.number("duration_days"), t.number("cone_deg", 35.26))
    if not isinstance(initial, SemiAnalyticSphereInitial):
        raise t.error("type", "needs exact.initial.type = 'semi_analytic_sphere'")
    return SemiAnalyticGuess(t.number("theta_end_deg", 80.0))


def _parse_solver(t: Table) -> SolverOptions:
    """``[exact.solver]``: IPOPT's options."""
    return SolverOptions(
        max_iter=int(t.number("max_iter", 3000)),
        tol=t.number("tol", 1e-10),
        constr_viol_tol=t.number("constr_viol_tol", 1e-10),
        print_level=int(t.number("print_level", 0)),
        output_file=str(t.get("output_file")) if t.has("output_file") else None,
        max_cpu_time=t.number("max_cpu_time", 600.0),
    )


def _parse_mesh_options(top: Table) -> dict[str, Any]:
    """The collocation and refinement keys of ``[exact]`` (ExactConfig's keyword arguments)."""
    opts: dict[str, Any] = {}
    for key, default in (("collocation_points", 5), ("coarse_collocation_points", 3)):
        v = top.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or not 2 <= v <= 9:
            raise top.error(key, "must be an integer in [2, 9]")
        opts[key] = v
    opts["residual_tol"] = top.number("residual_tol", 2e-7)
    if opts["residual_tol"] <= 0:
        raise top.error("residual_tol", "must be > 0")
    opts["max_refinements"] = top.integer("max_refinements", 4, ge=0)
    opts["mesh_sundman_power"] = top.number("mesh_sundman_power", 0.0)
    if not 0 <= opts["mesh_sundman_power"] <= 3:
        raise top.error("mesh_sundman_power", "must be in [0, 3]")
    opts["smooth_final_control"] = top.boolean("smooth_final_control", False)
    opts["warm_barrier"] = top.boolean("warm_barrier", False)
    return opts
