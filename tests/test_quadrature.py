"""Composite Gauss-Legendre rules against exact integrals (issue 6, item 3).

No timing here: the benchmark measures speed (scripts/bench.py); these tests pin the numbers.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import legendre as leg

from sail_nlp.surface.quadrature import element_sizes, legendre_rule, stage_rule


def _reference_integration_matrix(n: int, targets: np.ndarray) -> np.ndarray:
    """The original column-by-column construction (legint per Legendre degree)."""
    rule = legendre_rule(n)
    j = np.arange(n)
    vander = leg.legvander(rule.nodes, n - 1)
    coef = ((2 * j + 1) / 2.0)[:, None] * (vander * rule.weights[:, None]).T
    antider = np.empty((targets.size, n))
    for k in range(n):
        c = np.zeros(n)
        c[k] = 1.0
        antider[:, k] = leg.legval(targets, leg.legint(c, lbnd=-1.0))
    return antider @ coef


@pytest.mark.parametrize("n", [2, 7, 40, 120])
def test_vectorized_integration_matrix_equals_the_original(n: int) -> None:
    targets = np.linspace(-1.0, 1.0, 33)
    np.testing.assert_allclose(
        legendre_rule(n).integration_matrix(targets),
        _reference_integration_matrix(n, targets),
        rtol=0,
        atol=1e-13,
    )


def test_one_element_is_the_single_rule() -> None:
    # nodes_per_element >= N: the very same arrays as the single N-point rule
    single, comp = legendre_rule(40), stage_rule(40, 40)
    assert comp.n_elements == 1
    assert comp.nodes is single.nodes and comp.weights is single.weights
    assert comp.cumulative is single.cumulative
    assert stage_rule(40, None).n_elements == 1


@pytest.mark.parametrize(
    ("n", "p", "sizes"), [(80, 40, (40, 40)), (41, 40, (21, 20)), (10, 3, (3,) * 2 + (2,) * 2)]
)
def test_element_sizes(n: int, p: int, sizes: tuple[int, ...]) -> None:
    assert sum(element_sizes(n, p)) == n
    assert element_sizes(n, p) == sizes


@pytest.mark.parametrize(("n", "p"), [(80, 40), (60, 20), (320, 40)])
def test_composite_rule_integrates_exactly(n: int, p: int) -> None:
    # integral of cos(3x) from -1 to x is (sin 3x + sin 3)/3
    rule = stage_rule(n, p)
    assert rule.n == n and rule.n_elements > 1
    f = np.cos(3 * rule.nodes)
    exact = (np.sin(3 * rule.nodes) + np.sin(3.0)) / 3.0
    assert np.max(np.abs(rule.cumulative @ f - exact)) < 1e-13
    assert abs(rule.weights @ f - 2 * np.sin(3.0) / 3.0) < 1e-14
    targets = np.linspace(-1, 1, 101)
    exact_t = (np.sin(3 * targets) + np.sin(3.0)) / 3.0
    assert np.max(np.abs(rule.integration_matrix(targets) @ f - exact_t)) < 1e-13
    assert np.max(np.abs(rule.interpolation_matrix(targets) @ f - np.cos(3 * targets))) < 1e-12


def test_composite_cumulative_is_block_lower_triangular() -> None:
    # the running sum of element integrals: node i only sees nodes of its element and before
    rule = stage_rule(120, 40)
    q = rule.cumulative
    off = rule.offsets
    for e in range(rule.n_elements):
        assert np.all(q[off[e] : off[e + 1], off[e + 1] :] == 0.0)
    # rows of later elements carry the complete integral (the weights) of earlier elements
    last = off[-1] - 1
    np.testing.assert_allclose(q[last, : off[-2]], rule.weights[: off[-2]], rtol=1e-14)


def test_composite_order_with_fixed_element_size() -> None:
    # p nodes per element: the element integrals are Gauss (order 2p), the partial integral
    # inside an element is that of a degree p-1 interpolant, O(h^(p+1)): measured order p+1
    p = 4
    errs = []
    for e in (8, 16, 32):
        rule = stage_rule(p * e, p)
        f = np.cos(3 * rule.nodes)
        exact = (np.sin(3 * rule.nodes) + np.sin(3.0)) / 3.0
        errs.append(np.max(np.abs(rule.cumulative @ f - exact)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > p + 0.5) & (orders < p + 1.5)), orders


@pytest.mark.parametrize(("n", "p"), [(40, 40), (120, 40), (60, 20)])
def test_integrate_and_interpolate_equal_the_matrices(n: int, p: int) -> None:
    rule = stage_rule(n, p)
    values = np.column_stack([np.cos(3 * rule.nodes), np.exp(rule.nodes)])
    targets = np.linspace(-1, 1, 57)
    np.testing.assert_allclose(
        rule.integrate(targets, values), rule.integration_matrix(targets) @ values, atol=1e-13
    )
    np.testing.assert_allclose(
        rule.interpolate(targets, values), rule.interpolation_matrix(targets) @ values, atol=1e-12
    )
