"""Finite-difference derivatives of samples inside a stage (Fornberg's weights)."""

from __future__ import annotations

import numpy as np

from sail_nlp.verify.dynamics import FloatArray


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
