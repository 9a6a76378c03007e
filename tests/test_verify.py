"""Validation of the independent Eq 1 verifier (sail_nlp.verify) on exact solutions of Eq 1.

Reference solutions and where their numbers come from:
- sun-facing sail (n = r_hat): Eq 1 reduces to Kepler's problem with mu_eff = mu (1 - beta)
  (McInnes 2004, *Solar Sailing*, ch. 4, the sun-facing sail). From the circular speed
  sqrt(mu/r0) at r0 the sail is at perihelion with e = beta/(1 - beta) and aphelion
  r0/(1 - 2 beta) (conic r_a = a (1 + e), e.g. Vallado, *Fundamentals of Astrodynamics*, ch. 2).
- logarithmic spiral (McInnes 2004, ch. 4, logarithmic spiral trajectories): constant cone angle
  alpha and spiral angle gamma, v^2 = kappa mu / r; the relations between beta, alpha, gamma and
  kappa are re-derived in sail_nlp.verify.log_spiral_parameters.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sail_nlp.app import io, plots
from sail_nlp.constants import MU_SUN
from sail_nlp.inputs.errors import InputError
from sail_nlp.verify import (
    ControlLaw,
    LawStage,
    Surface,
    VerificationThresholds,
    log_spiral_parameters,
    log_spiral_trajectory,
    lrl_j,
    parse_trajectory,
    render_markdown,
    sun_facing_kepler_trajectory,
    verify_trajectory,
)

MU = MU_SUN  # AU^3/day^2, NOTES "Conventions" (about 2.9591220828e-4)
ROOT = Path(__file__).resolve().parents[1]
#: The brief's acceptance limits for exact solutions (issue 3).
EXACT = VerificationThresholds(eom_residual_max=1e-6, propagation_position_end_au=1e-8)
CLASSIC_CONE_DEG = math.degrees(math.atan(1.0 / math.sqrt(2.0)))  # 35.26 deg, NOTES item 3


def values(report) -> dict[str, float]:
    return {c.name: c.value for c in report.checks}


def failed(report) -> set[str]:
    return {c.name for c in report.failed}


def run(data, thresholds=EXACT, source="test"):
    return verify_trajectory(parse_trajectory(data, source), thresholds)


# ---------------------------------------------------------------- perturbations of a valid input


def tilt_normals(data: dict, degrees: float, axis) -> dict:
    """Rotate every sail normal by ``degrees`` about the unit ``axis``."""
    d = copy.deepcopy(data)
    n, k, a = np.array(d["sail_normal"]), np.asarray(axis, float), math.radians(degrees)
    n = n * math.cos(a) + np.cross(k, n) * math.sin(a) + np.outer(n @ k, k) * (1 - math.cos(a))
    d["sail_normal"] = (n / np.linalg.norm(n, axis=1, keepdims=True)).tolist()
    return d


def corrupt_velocity(data: dict, index: int, rel: float) -> dict:
    d = copy.deepcopy(data)
    v = np.array(d["velocity"])
    v[index] *= 1.0 + rel
    d["velocity"] = v.tolist()
    return d


def split_stage(data: dict, index: int) -> dict:
    """Make sample ``index`` a stage transition by repeating it (no jump: still exact)."""
    d = copy.deepcopy(data)
    for key in ("time", "position", "velocity", "sail_normal", "theta"):
        d[key] = d[key][: index + 1] + d[key][index:]
    d["stage"] = [0] * (index + 1) + [1] * (len(d["time"]) - index - 1)
    d.pop("control_law", None)
    return d


# ---------------------------------------------------------------- reference solutions themselves


def test_kepler_reference_reaches_the_derived_aphelion():
    beta, r0 = 0.15, 1.0
    data = sun_facing_kepler_trajectory(beta=beta, n_samples=401)  # t = T/2 is sample 200
    r = np.linalg.norm(np.array(data["position"]), axis=1)
    assert r[0] == pytest.approx(r0, abs=1e-15)
    assert r[200] == pytest.approx(r0 / (1 - 2 * beta), rel=1e-13)  # aphelion r0/(1 - 2 beta)
    assert r.max() == pytest.approx(r0 / (1 - 2 * beta), rel=1e-13)
    v = np.array(data["velocity"])
    energy = 0.5 * np.sum(v**2, axis=1) - data["mu"] * (1 - beta) / r  # vis-viva, mu_eff
    assert np.ptp(energy) <= 1e-14 * abs(energy[0])


def test_log_spiral_reference_has_constant_spiral_angle_and_kappa():
    data = log_spiral_trajectory(spiral_angle_deg=5.0)
    beta, kappa = log_spiral_parameters(CLASSIC_CONE_DEG, 5.0)
    assert data["beta"] == beta
    p, v = np.array(data["position"]), np.array(data["velocity"])
    r = np.linalg.norm(p, axis=1)
    speed = np.linalg.norm(v, axis=1)
    np.testing.assert_allclose(speed**2 * r / data["mu"], kappa, rtol=1e-13)  # v^2 = kappa mu/r
    sin_gamma = np.sum(p * v, axis=1) / (r * speed)  # flight-path angle to the transverse
    np.testing.assert_allclose(sin_gamma, math.sin(math.radians(5.0)), rtol=1e-12)


# ---------------------------------------------------------------- exact solutions pass


def test_sun_facing_kepler_passes():
    report = run(sun_facing_kepler_trajectory(beta=0.15, n_samples=400))
    v = values(report)
    assert report.passed, failed(report)
    assert v["eom_residual_max"] <= 1e-6
    assert v["propagation_position_end"] <= 1e-8


def test_sun_facing_kepler_in_a_meridian_plane_with_law_and_surface_passes():
    data = sun_facing_kepler_trajectory(
        beta=0.15, n_samples=300, t_end=200.0, theta_perihelion_deg=20
    )
    report = run(data)
    v = values(report)
    assert report.passed, failed(report)
    assert v["law_propagation_position_end"] <= 1e-8
    assert v["law_flight_time"] <= 1e-9
    assert v["surface_distance_propagated"] <= 1e-9
    # cone 0: Eq 8 is 0/0, reported as not applicable rather than invented
    assert "lrl_j_min" in dict(report.skipped)


def test_log_spiral_passes():
    report = run(log_spiral_trajectory(n_samples=400))
    v = values(report)
    assert report.passed, failed(report)
    assert v["eom_residual_max"] <= 1e-6
    assert v["propagation_position_end"] <= 1e-8
    assert v["law_propagation_position_end"] <= 1e-8
    assert v["theta_dot_squared_min"] > 0


def test_log_spiral_violates_eq8_as_printed():
    # Eq 8 with G = tan(gamma), n_r = cos(alpha), n_theta = sin(alpha) and the two relations of
    # log_spiral_parameters gives J/mu = -kappa sin^2(gamma) / 2 < 0: an exact solution of Eq 1
    # that Eq 8 calls extraneous. The check is reported and does not decide the verdict.
    _, kappa = log_spiral_parameters(CLASSIC_CONE_DEG, 5.0)
    report = run(log_spiral_trajectory())
    j = next(c for c in report.checks if c.name == "lrl_j_min")
    assert j.value == pytest.approx(-0.5 * kappa * math.sin(math.radians(5.0)) ** 2, rel=1e-9)
    assert not j.passed and not j.decides
    assert report.passed


def test_residual_converges_at_the_stencil_order():
    # 9-point stencils: error ~ h^8 (Fornberg 1988); measured between 60 and 120 samples/orbit.
    res = [
        values(run(sun_facing_kepler_trajectory(n_samples=n)))["eom_residual_max"]
        for n in (60, 120)
    ]
    order = math.log2(res[0] / res[1])
    assert 7.0 <= order <= 9.5, order


# ---------------------------------------------------------------- perturbed inputs fail


CASES = {
    "kepler": (lambda: sun_facing_kepler_trajectory(n_samples=400), [0.0, 0.0, 1.0]),
    "spiral": (lambda: log_spiral_trajectory(n_samples=400), [0.0, 1.0, 0.0]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_tilted_sail_normal_fails(case):
    make, axis = CASES[case]
    report = run(tilt_normals(make(), 3.0, axis))
    assert not report.passed
    # a 3 deg tilt changes the sail force by about beta * sin(3 deg) ~ 5e-3 of gravity
    assert values(report)["eom_residual_max"] > 1e-3
    assert {"eom_residual_max", "propagation_position_end"} <= failed(report)


@pytest.mark.parametrize("case", sorted(CASES))
def test_one_corrupted_velocity_sample_fails(case):
    make, _ = CASES[case]
    report = run(corrupt_velocity(make(), 200, 1e-6))
    assert not report.passed
    assert "eom_residual_max" in failed(report)
    assert values(report)["eom_residual_max"] > 1e-5


def test_inconsistent_lightness_number_fails():
    # beta 1 % off the log-spiral relation: the spiral is no longer a solution of Eq 1
    data = log_spiral_trajectory()
    data["beta"] *= 1.01
    report = run(data)
    assert {"eom_residual_max", "propagation_position_end"} <= failed(report)


# ---------------------------------------------------------------- stages


def test_repeated_transition_sample_without_jump_passes():
    report = run(split_stage(sun_facing_kepler_trajectory(n_samples=400), 150))
    assert report.passed, failed(report)
    assert values(report)["transition_velocity_jump"] == 0.0


def _spiral_angle_for(beta: float, cone_deg: float) -> float:
    """Slower of the two spiral angles with lightness ``beta`` at cone ``cone_deg`` (inverting
    log_spiral_parameters: cos^2 a sin a t^2 - (1/beta - cos^3 a) t + 2 cos^2 a sin a = 0)."""
    a = math.radians(cone_deg)
    c = math.cos(a) ** 2 * math.sin(a)
    b = 1.0 / beta - math.cos(a) ** 3
    return math.degrees(math.atan((b - math.sqrt(b * b - 8.0 * c * c)) / (2.0 * c)))


def glued_spirals() -> dict:
    """Two exact log spirals with the same beta: the cone angle switches at t = 80 d, so the
    second stage starts with a velocity jump (each stage is exact, the whole is not physical)."""
    first = log_spiral_trajectory(CLASSIC_CONE_DEG, 5.0, n_samples=200, t_end=80.0)
    gamma2 = _spiral_angle_for(first["beta"], 50.0)
    end = np.array(first["position"][-1])
    second = log_spiral_trajectory(
        50.0,
        gamma2,
        n_samples=200,
        t_end=70.0,
        r0=float(np.linalg.norm(end)),
        theta0_deg=math.degrees(math.atan2(end[0], end[2])),
    )
    assert second["beta"] == pytest.approx(first["beta"], rel=1e-13)
    out = copy.deepcopy(first)
    for key in ("position", "velocity", "sail_normal", "theta"):
        out[key] = first[key] + second[key]
    out["time"] = first["time"] + [80.0 + t for t in second["time"]]
    out["stage"] = [0] * 200 + [1] * 200
    for key in ("control_law", "surface", "theta_end"):
        out.pop(key)
    return out


def test_velocity_jump_at_a_stage_start_is_found_and_separated():
    report = run(glued_spirals())
    v = values(report)
    bad = failed(report)
    assert "transition_velocity_jump" in bad
    assert v["transition_velocity_jump"] > 1e-2
    # the whole-trajectory propagation cannot follow the jump ...
    assert "propagation_position_end" in bad
    # ... while each stage is an exact solution, within stages and restarted per stage
    assert v["eom_residual_max"] <= 1e-6
    assert v["stage_propagation_position_max"] <= 1e-8
    assert report.transitions[0]["delta_x_au"] < 1e-12


# ---------------------------------------------------------------- the periodic law (Eq 20)


def _eq20_normal(p, k, cone):
    """Eq 20 in Cartesian form, written here independently of sail_nlp.verify."""
    x, y, z = p
    r, rho = np.linalg.norm(p), math.hypot(x, y)
    th = math.atan2(rho, z)
    e_r = p / r
    e_th = np.array([z * x / (r * rho), z * y / (r * rho), -rho / r])
    e_ph = np.array([-y / rho, x / rho, 0.0])
    s = math.sin(cone)
    return math.cos(cone) * e_r + s * math.sin(k * th) * e_th + s * math.cos(k * th) * e_ph


def periodic_two_stage(ks=(1.3, 0.8), theta_switch_deg=35.0, t_end=120.0, n=250):
    """Eq 1 propagated with Eq 20 (stage 1 from theta_switch on), sampled into the schema."""
    cone, beta = math.radians(-CLASSIC_CONE_DEG), 0.15
    th0, r0 = math.radians(20.0), 1.0
    p0 = r0 * np.array([math.sin(th0), 0.0, math.cos(th0)])
    vc = math.sqrt(MU / r0)
    v0 = vc * (0.3 * np.array([math.cos(th0), 0.0, -math.sin(th0)]) + 0.9 * np.array([0, 1, 0]))

    def rhs(k):
        def f(t, y):
            p = y[:3]
            r = np.linalg.norm(p)
            nn = _eq20_normal(p, k, cone)
            c = nn @ p / r
            return np.concatenate((y[3:], MU / r**2 * (-p / r + beta * c * c * nn)))

        return f

    def switch(t, y):
        return math.atan2(math.hypot(y[0], y[1]), y[2]) - math.radians(theta_switch_deg)

    switch.terminal, switch.direction = True, 1
    opts = dict(method="DOP853", rtol=1e-13, atol=1e-16, dense_output=True)
    s1 = solve_ivp(rhs(ks[0]), (0, t_end), np.concatenate((p0, v0)), events=switch, **opts)
    t_sw = s1.t_events[0][0]
    s2 = solve_ivp(rhs(ks[1]), (t_sw, t_end), s1.y_events[0][0], **opts)
    n1 = int(n * t_sw / t_end)
    t1, t2 = np.linspace(0, t_sw, n1), np.linspace(t_sw, t_end, n - n1 + 1)
    y = np.hstack((s1.sol(t1), s2.sol(t2))).T
    normals = [_eq20_normal(p, k, cone) for p, k in zip(y[:, :3], [ks[0]] * n1 + [ks[1]] * len(t2))]
    theta_f = math.atan2(math.hypot(*y[-1, :2]), y[-1, 2])
    return {
        "schema": "sail_nlp.trajectory/1",
        "mu": MU,
        "beta": beta,
        "time": np.concatenate((t1, t2)).tolist(),
        "position": y[:, :3].tolist(),
        "velocity": y[:, 3:].tolist(),
        "sail_normal": normals,
        "stage": [0] * n1 + [1] * len(t2),
        "control_law": {
            "type": "periodic",
            "cone_angle_deg": -CLASSIC_CONE_DEG,
            "stages": [
                {"theta_start_deg": 20.0, "theta_end_deg": theta_switch_deg, "k": ks[0]},
                {
                    "theta_start_deg": theta_switch_deg,
                    "theta_end_deg": math.degrees(theta_f),
                    "k": ks[1],
                },
            ],
        },
        "theta_end": theta_f,
    }


def test_periodic_law_two_stages_fed_back_passes():
    data = periodic_two_stage()
    report = run(data)
    v = values(report)
    assert report.passed, failed(report)
    assert v["law_propagation_position_end"] <= 1e-8
    assert v["law_stage_propagation_position_max"] <= 1e-8
    assert v["transition_velocity_jump"] == 0.0


def test_periodic_law_with_a_wrong_k_fails_only_the_law_checks():
    data = periodic_two_stage()
    data["control_law"]["stages"][1]["k"] = 0.85  # samples were made with 0.8
    bad = failed(run(data))
    assert {"law_propagation_position_end", "law_stage_propagation_position_max"} <= bad
    assert "eom_residual_max" not in bad and "propagation_position_end" not in bad


def test_tabulated_law_matches_periodic_at_its_nodes():
    cone, k = math.radians(-CLASSIC_CONE_DEG), 1.7
    nodes = np.linspace(0.0, 1.4, 15)
    periodic = ControlLaw("periodic", cone, (LawStage(0.0, 1.4, k=k),))
    table = ControlLaw(
        "tabulated",
        cone,
        (LawStage(0.0, 1.4, theta_table=nodes, n_theta_table=math.sin(cone) * np.sin(k * nodes)),),
    )
    for th in nodes[1:-1]:
        n_p, n_t = periodic.components(th, 0), table.components(th, 0)
        assert n_t[1] == pytest.approx(n_p[1], abs=1e-15)
        # n_phi of the table takes the sign of sin(alpha): equal to Eq 20 where cos(k theta) > 0
        if math.cos(k * th) > 0:
            assert n_t[2] == pytest.approx(n_p[2], abs=1e-14)


# ---------------------------------------------------------------- Eq 8 and surfaces


def test_sphere_of_the_solar_probe_is_r_equals_cos_theta():
    # NOTES "Conventions": a = R = 0.5 AU -> r(theta) = cos(theta), G(theta) = -tan(theta)
    sphere = Surface("sphere", a=0.5, radius=0.5, upper=True)
    th = np.linspace(0.0, 1.4, 8)
    np.testing.assert_allclose(sphere.r_of_theta(th), np.cos(th), atol=1e-15)
    for t in th:
        assert sphere.constraint_g(t) == pytest.approx(-math.tan(t), abs=1e-14)
    cylinder = Surface("cylinder", rho=1.0)
    assert cylinder.constraint_g(0.7) == pytest.approx(-1 / math.tan(0.7))


def test_eq8_at_the_pole_is_plus_infinity_and_finite_off_it():
    cone, beta, k = math.radians(-CLASSIC_CONE_DEG), 0.15, 1.50968650  # Table 1, single stage
    sphere = Surface("sphere", a=0.5, radius=0.5, upper=True)
    law = ControlLaw("periodic", cone, (LawStage(0.0, math.radians(80), k=k),))
    j, note = lrl_j(law, sphere, beta, 0)
    assert j == math.inf and "pole" in note  # NOTES "Singularities at the pole"
    th0 = math.radians(30.0)
    law30 = ControlLaw("periodic", cone, (LawStage(th0, math.radians(80), k=k),))
    n_r, n_t = math.cos(cone), math.sin(cone) * math.sin(k * th0)
    expected = -1 + beta * n_r**3 + 2 * beta / -math.tan(th0) * n_r**2 * (1 - n_r**2) / n_t
    assert lrl_j(law30, sphere, beta, 0)[0] == pytest.approx(expected, rel=1e-14)


# ---------------------------------------------------------------- bad input


def _good() -> dict:
    return sun_facing_kepler_trajectory(n_samples=20, t_end=50.0, theta_perihelion_deg=30)


def _set(key, value):
    def f(d):
        d[key] = value

    return f


def _item(key, i, value):
    def f(d):
        d[key][i] = value

    return f


BAD = {
    "missing velocity": (lambda d: d.pop("velocity"), "velocity"),
    "unequal lengths": (lambda d: d["position"].pop(), "position"),
    "non-unit normal": (_item("sail_normal", 3, [1.0, 1e-4, 0.0]), "sail_normal"),
    "NaN position": (_item("position", 2, [math.nan, 0.0, 1.0]), "position"),
    "inf time": (_item("time", 5, math.inf), "time"),
    "time decreasing": (_item("time", 5, -1.0), "time"),
    "time repeated in a stage": (_item("time", 5, 0.0), "time"),
    "unknown schema": (_set("schema", "sail_nlp.trajectory/2"), "schema"),
    "missing schema": (lambda d: d.pop("schema"), "schema"),
    "position Mx2": (_set("position", [[1.0, 0.0]] * 20), "position"),
    "ragged velocity": (_item("velocity", 1, [0.0, 1.0]), "velocity"),
    "negative mu": (_set("mu", -1.0), "mu"),
    "beta not a number": (_set("beta", "0.15"), "beta"),
    "stage not from 0": (_set("stage", [1] * 20), "stage"),
    "stage skips": (_set("stage", [0] * 10 + [2] * 10), "stage"),
    "theta inconsistent": (_item("theta", 4, 0.1), "theta"),
    "bad law type": (lambda d: d["control_law"].update(type="spiral"), "control_law.type"),
    "law stage without clock": (
        lambda d: d["control_law"]["stages"][0].pop("clock_angle_deg"),
        "control_law.stages[0].clock_angle_deg",
    ),
    "bad surface type": (_set("surface", {"type": "torus"}), "surface.type"),
    "sphere without R": (_set("surface", {"type": "sphere", "a": 0.5}), "surface.R"),
    "theta_end not finite": (_set("theta_end", math.nan), "theta_end"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_names_the_field(case):
    mutate, key = BAD[case]
    data = _good()
    mutate(data)
    with pytest.raises(InputError) as err:
        parse_trajectory(data, "bad.json")
    assert err.value.key == key
    assert err.value.source == "bad.json"
    assert "\n" not in str(err.value)


def test_solution_wrapper_is_accepted_and_prefixes_the_field():
    data = _good()
    traj = parse_trajectory({"trajectory": data, "status": "ok"}, "solution.json")
    assert len(traj.time) == 20
    data.pop("velocity")
    with pytest.raises(InputError) as err:
        parse_trajectory({"trajectory": data}, "solution.json")
    assert err.value.key == "trajectory.velocity"


def test_repeated_time_is_allowed_where_the_stage_changes():
    traj = parse_trajectory(split_stage(_good(), 8), "t")
    assert traj.n_stages == 2 and traj.time[8] == traj.time[9]


def test_thresholds_from_mapping():
    assert VerificationThresholds.from_mapping(None, "p.toml") == VerificationThresholds()
    th = VerificationThresholds.from_mapping({"eom_residual_max": 1e-5}, "p.toml")
    assert th.eom_residual_max == 1e-5 and th.eom_residual_rms == 1e-7
    with pytest.raises(InputError) as err:
        VerificationThresholds.from_mapping({"eom_residual": 1e-5}, "p.toml")
    assert err.value.key == "verification.eom_residual"
    with pytest.raises(InputError) as err:
        VerificationThresholds.from_mapping({"rtol": -1.0}, "p.toml")
    assert err.value.key == "verification.rtol"


def _rename(path: tuple, old: str, new: str):
    """Rename key ``old`` of the object at ``path`` (keys / indices from the top) to ``new``."""

    def f(d):
        for p in path:
            d = d[p]
        d[new] = d.pop(old)

    return f


def _add(path: tuple, key: str, value):
    def f(d):
        for p in path:
            d = d[p]
        d[key] = value

    return f


# (mutation, key path reported, suggested key or None); the suggestion is difflib's nearest known
# key of that object (cutoff 0.6, as for every TOML table: sail_nlp.inputs.fields.Table.done)
UNKNOWN = {
    "misspelt required field": (
        _rename((), "sail_normal", "sail_normals"),
        "sail_normals",
        "sail_normal",
    ),
    "misspelt optional field": (_rename((), "theta_end", "theta_ends"), "theta_ends", "theta_end"),
    "unrelated field": (_add((), "colour", "red"), "colour", None),
    "law field": (
        _rename(("control_law",), "cone_angle_deg", "cone_angle"),
        "control_law.cone_angle",
        "cone_angle_deg",
    ),
    "stage field of another law type": (
        _add(("control_law", "stages", 0), "k", 1.0),
        "control_law.stages[0].k",
        None,
    ),
    "tabulated surface field": (_add(("surface",), "rr", [1.0]), "surface.rr", "r"),
    "field of another surface type": (
        _set("surface", {"type": "sphere", "a": 0.5, "R": 0.5, "rho": 1.0}),
        "surface.rho",
        None,
    ),
    "misspelt surface type key": (
        _set("surface", {"typ": "cylinder", "rho": 1.0}),
        "surface.typ",
        "type",
    ),
}


@pytest.mark.parametrize("case", sorted(UNKNOWN))
def test_unknown_key_is_rejected_with_its_path_and_a_suggestion(case):
    mutate, key, hint = UNKNOWN[case]
    for wrapped in (False, True):
        data = _good()
        mutate(data)
        with pytest.raises(InputError) as err:
            parse_trajectory({"trajectory": data} if wrapped else data, "bad.json")
        assert err.value.key == ("trajectory." if wrapped else "") + key
        assert err.value.message == "unknown key" + (f" (did you mean {hint!r}?)" if hint else "")


def test_producer_annotations_are_accepted_and_change_nothing():
    # what sail_nlp's own writers add: "phi" and "_phi_at_stage_starts_deg" (semi-analytic), a
    # tabulated surface's "expression"; any key starting with "_" is a producer's note
    plain = run(_good())
    data = _good()
    data["phi"] = [0.0] * len(data["time"])
    data["_phi_at_stage_starts_deg"] = [0.0]
    data["surface"]["expression"] = {"type": "ellipse"}
    data["control_law"]["_note"] = "any"
    data["control_law"]["stages"][0]["_note"] = {"any": 1}
    annotated = run(data)
    assert io.dumps_json(annotated.to_dict()) == io.dumps_json(plain.to_dict())


# ---------------------------------------------------------------- report, Markdown, figures


def test_report_serializes_and_renders():
    report = run(corrupt_velocity(log_spiral_trajectory(n_samples=120), 60, 1e-6))
    full = json.loads(io.dumps_json(report.to_dict()))
    assert full["passed"] is False
    assert {c["name"] for c in full["checks"]} >= {"eom_residual_max", "law_flight_time"}
    assert len(full["samples"]["eom_residual"]) == 120
    small = report.summary()
    assert small["passed"] is False and "eom_residual_max" in small["failed_checks"]
    json.dumps(small)
    text = render_markdown(report, {"3D view": "verification_3d.png"})
    first = next(line for line in text.splitlines() if line.startswith("**Verdict"))
    assert "FAILED" in first and "eom_residual_max" in first
    assert text.index("**Verdict") < text.index("| check |")
    assert "(verification_3d.png)" in text


def test_figures_have_labelled_axes():
    report = run(glued_spirals())
    fig3 = plots.plot_verification_3d(report)
    ax = fig3.axes[0]
    assert "[AU]" in ax.get_xlabel() and "[AU]" in ax.get_ylabel() and "[AU]" in ax.get_zlabel()
    fig = plots.plot_verification_residuals(report)
    for a in fig.axes:
        assert a.get_ylabel()
    assert "[days]" in fig.axes[-1].get_xlabel()


def test_example_file_parses_and_passes():
    path = ROOT / "docs" / "examples" / "trajectory_example.json"
    report = verify_trajectory(parse_trajectory(io.read_json(path), str(path)))
    assert report.passed, failed(report)
