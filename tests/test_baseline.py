"""Tests of the SciPy baseline (sail_nlp.surface.baseline): Eqs 12 and 22, the optimisers."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sail_nlp.inputs.errors import InputError
from sail_nlp.surface.baseline import (
    PAPER_K_MAX,
    BaselineProblem,
    flight_time,
    optimize_multistage,
    optimize_single_stage,
)

# paper Table 1, single stage: k = 1.50968650, 157.83 d
PAPER_K_SINGLE = 1.50968650
PAPER_T_SINGLE = 157.83
# paper Table 1, two stages: k = (1.72659908, 1.24968798), transition 58.556 deg, 144.34 d
PAPER_T_TWO = 144.34
PAPER_TRANSITION_TWO_DEG = 58.556
# paper Table 1, three stages: 142.18 d
PAPER_T_THREE = 142.18


@pytest.fixture(scope="module")
def probe() -> BaselineProblem:
    return BaselineProblem.solar_probe()


def test_solar_probe_surface(probe: BaselineProblem) -> None:
    # Section 4 with a = R = 0.5 AU: Eq 17 gives r = cos(theta), Eq 16 G = -tan(theta)
    theta = 0.7
    a = r_big = 0.5
    r17 = a * math.cos(theta) + math.sqrt(r_big**2 - a**2 * math.sin(theta) ** 2)
    g16 = -a * math.sin(theta) / math.sqrt(r_big**2 - a**2 * math.sin(theta) ** 2)
    assert probe.r_of_theta(theta) == pytest.approx(r17, rel=1e-14)
    assert probe.g_of_theta(theta) == pytest.approx(g16, rel=1e-14)
    assert probe.sin_alpha < 0.0


def test_nested_quad_and_ivp_agree_single_stage(probe: BaselineProblem) -> None:
    quad_ft = flight_time(probe, [PAPER_K_SINGLE], method="quad")
    ivp_ft = flight_time(probe, [PAPER_K_SINGLE], method="ivp")
    assert ivp_ft.total_days == pytest.approx(quad_ft.total_days, rel=1e-8)
    # measured with this module (nested quad, epsrel 1e-10): 157.63787594516 d
    assert quad_ft.total_days == pytest.approx(157.637875945, rel=1e-9)
    # paper Table 1: 157.83 d at k = 1.50968650, single stage; Eq 12 as read in NOTES gives
    # 0.12 % less
    assert quad_ft.total_days == pytest.approx(PAPER_T_SINGLE, rel=2e-3)
    assert quad_ft.n_evaluations > 0 and ivp_ft.n_evaluations > 0


def test_nested_quad_and_ivp_agree_three_stages(probe: BaselineProblem) -> None:
    # paper Table 1 three-stage row (ks and transitions); stages restart off the pole, so
    # this exercises the ivp path without the 0/0 start
    ks = [1.72659913, 1.53541026, 1.20115984]
    transitions = [math.radians(49.610), math.radians(66.286)]
    quad_ft = flight_time(probe, ks, transitions, method="quad")
    ivp_ft = flight_time(probe, ks, transitions, method="ivp")
    assert ivp_ft.total_days == pytest.approx(quad_ft.total_days, rel=1e-8)
    np.testing.assert_allclose(ivp_ft.per_stage_days, quad_ft.per_stage_days, rtol=1e-8)
    assert sum(quad_ft.per_stage_days) == pytest.approx(quad_ft.total_days, rel=1e-15)


def test_tolerance_is_honoured(probe: BaselineProblem) -> None:
    tight = flight_time(probe, [1.3], epsrel=1e-12, method="quad").total_days
    for method in ("quad", "ivp"):
        for eps in (1e-6, 1e-9):
            loose = flight_time(probe, [1.3], epsrel=eps, method=method).total_days
            # tolerance-scaled error (scipy _ivp test style)
            assert abs(loose - tight) / tight < 10 * eps


def test_first_stage_is_a_truncated_single_stage(probe: BaselineProblem) -> None:
    # Eq 22: stage 1 is Eq 12 from theta_0 to theta_1; later stages restart their inner integral
    theta_1 = math.radians(50.0)
    two = flight_time(probe, [1.6, 1.2], [theta_1])
    short = dataclasses.replace(probe, theta_end=theta_1)
    assert two.per_stage_days[0] == pytest.approx(flight_time(short, [1.6]).total_days, rel=1e-10)
    # the restart matters: a "two-stage" flight with equal k differs from the single stage
    same_k = flight_time(probe, [1.6, 1.6], [theta_1]).total_days
    assert abs(same_k - flight_time(probe, [1.6]).total_days) > 0.1


def test_integrand_has_a_finite_pole_limit(probe: BaselineProblem) -> None:
    # the integrand of Eq 12 tends to sqrt(1 / (2 k |sin alpha| beta mu n_r^2)) at the pole, so
    # the time over the first 1e-4 rad is that limit times 1e-4
    k, h = 1.4, 1e-4
    tiny = dataclasses.replace(probe, theta_end=h)
    limit = math.sqrt(1.0 / (2.0 * k * abs(probe.sin_alpha) * probe.beta * probe.mu * probe.n_r**2))
    for method in ("quad", "ivp"):
        assert flight_time(tiny, [k], method=method).total_days == pytest.approx(
            limit * h, rel=1e-6
        )
    # a wrong limit at the 0/0 start is still integrated to tolerance, but only by step
    # rejections: bound the cost (measured 26 right-hand sides; 374 with a 0.1 % wrong limit)
    assert flight_time(tiny, [k], method="ivp").n_evaluations < 60


def test_not_real_theta_dot_is_infinite(probe: BaselineProblem) -> None:
    # beyond k ~ 1.7266 the bracket of Eq 9 changes sign before 80 deg (NOTES item 5)
    for method in ("quad", "ivp"):
        assert math.isinf(flight_time(probe, [1.9], method=method).total_days)
    assert math.isfinite(flight_time(probe, [PAPER_K_MAX]).total_days)


def test_generic_surface_displaced_sphere() -> None:
    # Section 3.2 sphere a = 1, R = 1.5 AU (Eq 17, Eq 16 upper root); any r, G callables work
    a, r_big = 1.0, 1.5

    def r_of(theta: float) -> float:
        return a * math.cos(theta) + math.sqrt(r_big**2 - a**2 * math.sin(theta) ** 2)

    def g_of(theta: float) -> float:
        return -a * math.sin(theta) / math.sqrt(r_big**2 - a**2 * math.sin(theta) ** 2)

    prob = BaselineProblem(0.15, -35.26, 0.0, math.radians(60.0), r_of, g_of)
    t_quad = flight_time(prob, [1.2], method="quad").total_days
    t_ivp = flight_time(prob, [1.2], method="ivp").total_days
    assert math.isfinite(t_quad) and t_quad > 0.0
    assert t_ivp == pytest.approx(t_quad, rel=1e-8)


def test_bad_input(probe: BaselineProblem) -> None:
    with pytest.raises(InputError, match="beta"):
        dataclasses.replace(probe, beta=-1.0)
    with pytest.raises(InputError, match="cone_angle_deg"):
        dataclasses.replace(probe, cone_angle_deg=0.0)
    with pytest.raises(ValueError, match="increase"):
        flight_time(probe, [1.2, 1.3], [math.radians(85.0)])
    with pytest.raises(ValueError, match="transitions"):
        flight_time(probe, [1.2, 1.3], [])
    with pytest.raises(ValueError, match="method"):
        flight_time(probe, [1.2], method="simpson")  # type: ignore[arg-type]


def test_brent_single_stage_is_a_true_minimum(probe: BaselineProblem) -> None:
    res = optimize_single_stage(probe, k_bounds=(1.0, PAPER_K_MAX))
    assert res.success and res.transitions_deg == ()
    ks = np.linspace(1.0, PAPER_K_MAX, 146)
    scan = np.array([flight_time(probe, [k]).total_days for k in ks])
    i = int(np.argmin(scan))
    assert 0 < i < len(ks) - 1, "the scan minimum must be interior"
    assert abs(res.ks[0] - ks[i]) <= ks[1] - ks[0]
    assert res.flight_time_days <= scan.min() + 1e-9
    for dk in (-1e-3, 1e-3):
        assert flight_time(probe, [res.ks[0] + dk]).total_days > res.flight_time_days
    # measured: k = 1.6240902, 156.5789 d. The paper's k = 1.50968650 (Table 1) is *not* the
    # minimiser of Eq 12 under the NOTES reading (NOTES item 6): T there is 1.06 d longer.
    assert res.ks[0] == pytest.approx(1.62409, abs=1e-4)
    assert res.flight_time_days < flight_time(probe, [PAPER_K_SINGLE]).total_days - 1.0
    assert res.nfev > 3 and res.n_integrand_evaluations > res.nfev


def test_trust_constr_two_stages_near_table_1(probe: BaselineProblem) -> None:
    x0 = [1.7, 1.25, math.radians(58.0)]
    res = optimize_multistage(probe, 2, k_bounds=(1.0, PAPER_K_MAX), x0=x0)
    assert res.success
    # paper Table 1 two-stage row: k1 = 1.72659908 (the active bound, NOTES item 5)
    assert res.ks[0] == pytest.approx(PAPER_K_MAX, abs=1e-5)
    assert 1.0 < res.ks[1] < 1.5
    # paper Table 1: transition at 58.556 deg, 144.34 d; measured 57.47 deg, 145.872 d (+1.06 %)
    assert res.transitions_deg[0] == pytest.approx(PAPER_TRANSITION_TWO_DEG, abs=1.5)
    assert res.flight_time_days == pytest.approx(PAPER_T_TWO, rel=1.5e-2)
    # it is a local minimum: perturbing the free variables lengthens the flight
    theta_1 = math.radians(res.transitions_deg[0])
    for dk, dt in ((2e-3, 0.0), (-2e-3, 0.0), (0.0, 2e-3), (0.0, -2e-3)):
        t = flight_time(probe, [res.ks[0], res.ks[1] + dk], [theta_1 + dt]).total_days
        assert t > res.flight_time_days
    # and two stages beat the best single stage (Table 1's trend)
    assert res.flight_time_days < optimize_single_stage(probe).flight_time_days - 5.0


def test_trust_constr_three_stages_respects_constraints(probe: BaselineProblem) -> None:
    width = math.radians(5.0)
    res = optimize_multistage(probe, 3, k_bounds=(1.0, PAPER_K_MAX), min_stage_width=width)
    assert res.success
    edges = np.radians([0.0, *res.transitions_deg, 80.0])
    assert np.all(np.diff(edges) >= width - 1e-9)
    assert all(1.0 - 1e-12 <= k <= PAPER_K_MAX + 1e-12 for k in res.ks)
    # paper Table 1 three-stage row: 142.18 d; measured 143.916 d (+1.22 %)
    assert res.flight_time_days == pytest.approx(PAPER_T_THREE, rel=1.5e-2)
    assert res.flight_time_days < PAPER_T_TWO * 1.015 - 1.0
