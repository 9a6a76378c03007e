"""A problem file's ``[exact]`` table -> :class:`ExactConfig` (validated).

Units: AU, days, degrees; ``mu`` in AU^3/day^2.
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
