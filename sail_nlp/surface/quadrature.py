"""Gauss-Legendre collocated quadrature with spectral cumulative integration.

Every stage of the surface-constraint model is sampled at Gauss-Legendre nodes of its own
interval [theta_i, theta_{i+1}]. Definite integrals (the outer integral of Eq 12) use the Gauss
weights; the *inner* integrals of Eqs 6, 7, 9-12 are cumulative integrals of the Legendre
interpolant (never a double quadrature).

Two rules, both mapping to the reference interval [-1, 1] of the stage:

- :class:`LegendreRule`, one N-point rule over the whole stage; its cumulative matrix is a dense
  N x N matrix, so a symbolic product costs O(N^2) graph nodes.
- :class:`CompositeRule`, E elements of p nodes each (N = sum of the element sizes): an
  element-local p x p cumulative matrix plus a running sum of the element integrals, so the
  product costs O(N p). With one element it *is* the single rule (same arrays, same numbers).

Gauss-Legendre nodes exclude the end points, which is what lets the model evaluate the 0/0
integrand of Eq 12 at the pole without special cases (NOTES, "Singularities at the pole").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np
from numpy.polynomial import legendre as leg


@dataclass(frozen=True, eq=False)
class LegendreRule:
    """An N-point Gauss-Legendre rule on the reference interval [-1, 1].

    Attributes
    ----------
    nodes, weights
        Gauss-Legendre nodes (ascending) and weights.
    cumulative
        (N, N) matrix ``Q`` with ``(Q @ f)[i] = integral_{-1}^{x_i} p_f(x) dx`` where ``p_f`` is the
        degree N-1 polynomial interpolating ``f`` at the nodes (exact for such polynomials).
    """

    nodes: np.ndarray
    weights: np.ndarray
    cumulative: np.ndarray

    @property
    def n(self) -> int:
        return int(self.nodes.size)

    @cached_property
    def _coefficients(self) -> np.ndarray:
        """Map nodal values to Legendre coefficients (exact discrete orthogonality of GL)."""
        n = self.n
        j = np.arange(n)
        vander = leg.legvander(self.nodes, n - 1)  # (N nodes, N degrees)
        c = ((2 * j + 1) / 2.0)[:, None] * (vander * self.weights[:, None]).T
        c.setflags(write=False)
        return c

    @cached_property
    def _antiderivative_coefficients(self) -> np.ndarray:
        """(N+1, N): nodal values to the Legendre coefficients of ``integral_{-1}^{x} p_f``."""
        a = leg.legint(np.eye(self.n), lbnd=-1.0, axis=0) @ self._coefficients
        a.setflags(write=False)
        return a

    def integration_matrix(self, targets: np.ndarray) -> np.ndarray:
        """Matrix mapping nodal values to ``integral_{-1}^{x} p_f`` at arbitrary ``targets``."""
        targets = np.asarray(targets, dtype=float).ravel()
        return leg.legvander(targets, self.n) @ self._antiderivative_coefficients

    def interpolation_matrix(self, targets: np.ndarray) -> np.ndarray:
        """Matrix mapping nodal values to the Legendre interpolant at arbitrary ``targets``."""
        vander = leg.legvander(np.asarray(targets, dtype=float).ravel(), self.n - 1)
        return vander @ self._coefficients

    def integrate(self, targets: np.ndarray, values: np.ndarray) -> np.ndarray:
        """``integration_matrix(targets) @ values`` without forming the (M, N) matrix.

        The nodal values (N, or N x k) go to antiderivative coefficients first, so M targets
        cost O(M N k) instead of O(M N^2).
        """
        targets = np.asarray(targets, dtype=float).ravel()
        return leg.legvander(targets, self.n) @ (self._antiderivative_coefficients @ values)

    def interpolate(self, targets: np.ndarray, values: np.ndarray) -> np.ndarray:
        """``interpolation_matrix(targets) @ values`` without forming the (M, N) matrix."""
        targets = np.asarray(targets, dtype=float).ravel()
        return leg.legvander(targets, self.n - 1) @ (self._coefficients @ values)


@lru_cache(maxsize=64)
def legendre_rule(n: int) -> LegendreRule:
    """The N-point Gauss-Legendre rule with its cumulative integration matrix (cached)."""
    if n < 2:
        raise ValueError(f"a Gauss-Legendre rule needs at least 2 nodes, got {n}")
    x, w = leg.leggauss(n)
    rule = LegendreRule(nodes=x, weights=w, cumulative=np.empty((0, 0)))
    q = rule.integration_matrix(x)
    for arr in (x, w, q):
        arr.setflags(write=False)
    return LegendreRule(nodes=x, weights=w, cumulative=q)


@dataclass(frozen=True, eq=False)
class CompositeRule:
    """Composite Gauss-Legendre rule: E elements of the reference interval [-1, 1].

    Element ``e`` spans ``[edges[e], edges[e+1]]`` and carries the ``sizes[e]``-point rule
    mapped onto it. The cumulative integral at a node of element ``e`` is the sum of the complete
    integrals of the elements before it plus the element-local spectral cumulative integral,
    which is what makes a symbolic product O(N p) instead of O(N^2).

    Attributes
    ----------
    sizes
        Nodes per element (their sum is the stage's N).
    edges
        E + 1 element boundaries in [-1, 1], widths proportional to the sizes.
    """

    sizes: tuple[int, ...]
    edges: np.ndarray = field(repr=False)

    @property
    def n(self) -> int:
        return int(sum(self.sizes))

    @property
    def n_elements(self) -> int:
        return len(self.sizes)

    @property
    def offsets(self) -> tuple[int, ...]:
        """Index of the first node of every element (and N at the end)."""
        return tuple(int(v) for v in np.concatenate([[0], np.cumsum(self.sizes)]))

    def element_rules(self) -> list[LegendreRule]:
        return [legendre_rule(p) for p in self.sizes]

    @property
    def half_widths(self) -> np.ndarray:
        """Half width of every element in the reference coordinate (Jacobian of its map)."""
        return np.diff(self.edges) / 2.0

    @cached_property
    def nodes(self) -> np.ndarray:
        x = np.concatenate(
            [
                a + (r.nodes + 1.0) * hw
                for a, hw, r in zip(self.edges[:-1], self.half_widths, self.element_rules())
            ]
        )
        x.setflags(write=False)
        return x

    @cached_property
    def weights(self) -> np.ndarray:
        w = np.concatenate(
            [hw * r.weights for hw, r in zip(self.half_widths, self.element_rules())]
        )
        w.setflags(write=False)
        return w

    @cached_property
    def cumulative(self) -> np.ndarray:
        """The (N, N) block lower-triangular cumulative matrix (numerics only, not symbolics)."""
        q = self.integration_matrix(self.nodes)
        q.setflags(write=False)
        return q

    def _element_of(self, targets: np.ndarray) -> np.ndarray:
        return np.clip(
            np.searchsorted(self.edges, targets, side="right") - 1, 0, self.n_elements - 1
        )

    def integration_matrix(self, targets: np.ndarray) -> np.ndarray:
        """Matrix mapping nodal values to ``integral_{-1}^{x}`` of the piecewise interpolant."""
        targets = np.asarray(targets, dtype=float).ravel()
        if self.n_elements == 1:
            return legendre_rule(self.sizes[0]).integration_matrix(targets)
        out = np.zeros((targets.size, self.n))
        elem = self._element_of(targets)
        off = self.offsets
        for e, (r, hw) in enumerate(zip(self.element_rules(), self.half_widths)):
            # complete integral of element e for every target beyond it
            out[elem > e, off[e] : off[e + 1]] = hw * r.weights
            rows = np.flatnonzero(elem == e)
            if rows.size:
                local = (targets[rows] - self.edges[e]) / hw - 1.0
                out[np.ix_(rows, np.arange(off[e], off[e + 1]))] = hw * r.integration_matrix(local)
        return out

    def integrate(self, targets: np.ndarray, values: np.ndarray) -> np.ndarray:
        """``integration_matrix(targets) @ values``, element by element, without the matrix."""
        targets = np.asarray(targets, dtype=float).ravel()
        values = np.asarray(values, dtype=float)
        if self.n_elements == 1:
            return legendre_rule(self.sizes[0]).integrate(targets, values)
        out = np.zeros((targets.size, *values.shape[1:]))
        elem = self._element_of(targets)
        off = self.offsets
        running = np.zeros(values.shape[1:])
        for e, (r, hw) in enumerate(zip(self.element_rules(), self.half_widths)):
            fe = values[off[e] : off[e + 1]]
            rows = elem == e
            if np.any(rows):
                local = (targets[rows] - self.edges[e]) / hw - 1.0
                out[rows] = running + hw * r.integrate(local, fe)
            running = running + hw * (r.weights @ fe)
        return out

    def interpolate(self, targets: np.ndarray, values: np.ndarray) -> np.ndarray:
        """``interpolation_matrix(targets) @ values``, element by element, without the matrix."""
        targets = np.asarray(targets, dtype=float).ravel()
        values = np.asarray(values, dtype=float)
        if self.n_elements == 1:
            return legendre_rule(self.sizes[0]).interpolate(targets, values)
        out = np.zeros((targets.size, *values.shape[1:]))
        elem = self._element_of(targets)
        off = self.offsets
        for e, (r, hw) in enumerate(zip(self.element_rules(), self.half_widths)):
            rows = elem == e
            if np.any(rows):
                local = (targets[rows] - self.edges[e]) / hw - 1.0
                out[rows] = r.interpolate(local, values[off[e] : off[e + 1]])
        return out

    def interpolation_matrix(self, targets: np.ndarray) -> np.ndarray:
        """Matrix mapping nodal values to the piecewise Legendre interpolant at ``targets``."""
        targets = np.asarray(targets, dtype=float).ravel()
        if self.n_elements == 1:
            return legendre_rule(self.sizes[0]).interpolation_matrix(targets)
        out = np.zeros((targets.size, self.n))
        elem = self._element_of(targets)
        off = self.offsets
        for e, (r, hw) in enumerate(zip(self.element_rules(), self.half_widths)):
            rows = np.flatnonzero(elem == e)
            if rows.size:
                local = (targets[rows] - self.edges[e]) / hw - 1.0
                out[np.ix_(rows, np.arange(off[e], off[e + 1]))] = r.interpolation_matrix(local)
        return out


def element_sizes(nodes: int, nodes_per_element: int | None) -> tuple[int, ...]:
    """Split N nodes into E = ceil(N / p) elements of p or p - 1 ... (as even as possible).

    ``nodes_per_element`` None or >= N gives one element (the single spectral rule).
    """
    if nodes < 2:
        raise ValueError(f"a Gauss-Legendre rule needs at least 2 nodes, got {nodes}")
    if nodes_per_element is None or nodes_per_element >= nodes:
        return (nodes,)
    if nodes_per_element < 2:
        raise ValueError(f"an element needs at least 2 nodes, got {nodes_per_element}")
    e = math.ceil(nodes / nodes_per_element)
    base, extra = divmod(nodes, e)
    return tuple(base + 1 if i < extra else base for i in range(e))


@lru_cache(maxsize=64)
def stage_rule(nodes: int, nodes_per_element: int | None = None) -> CompositeRule:
    """The (cached) rule of one stage: N nodes in elements of at most ``nodes_per_element``."""
    sizes = element_sizes(nodes, nodes_per_element)
    edges = -1.0 + 2.0 * np.concatenate([[0], np.cumsum(sizes)]) / nodes
    edges[-1] = 1.0
    edges.setflags(write=False)
    rule = CompositeRule(sizes=sizes, edges=edges)
    if len(sizes) == 1:
        # one element is the single rule itself: same arrays, bit-for-bit the same numbers
        single = legendre_rule(nodes)
        rule.__dict__.update(
            nodes=single.nodes, weights=single.weights, cumulative=single.cumulative
        )
    return rule
