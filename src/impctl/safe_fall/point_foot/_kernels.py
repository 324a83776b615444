"""Numba kernels of the online decision: the compiled KD-tree query and plane projections.

Imported on first use only (by :mod:`~impctl.safe_fall.point_foot.kdtree` and
:mod:`~impctl.safe_fall.point_foot.lookup`), since importing Numba costs a few tenths of a second.
Each
kernel is compiled on its first call and cached on disk (next to this module, or in Numba's
user cache directory; in memory where neither is writable).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numba
import numpy as np


def _jit(f: Callable[..., Any]) -> Any:
    try:
        return numba.njit(cache=True, nogil=True)(f)
    except RuntimeError:  # no writable cache location
        return numba.njit(nogil=True)(f)


@_jit
def knn_query(data, perm, lo, hi, child, start, x, k, eps_factor, bound2, out_d, out_i):
    n, d = data.shape
    for j in range(k):
        out_d[j] = bound2
        out_i[j] = n
    stack_node = np.empty(256, dtype=np.int64)
    stack_dist = np.empty(256, dtype=np.float64)
    stack_far = np.zeros(256, dtype=np.bool_)
    box = np.empty(2)
    stack_node[0] = 0  # the root, always searched
    stack_dist[0] = 0.0
    sp = 1
    while sp > 0:
        sp -= 1
        node = stack_node[sp]
        # a farther child is pruned with the (1 + eps) factor once k points are found
        # (before, against the distance bound, exactly: a point within it is found)
        if (
            stack_dist[sp] * (eps_factor if stack_far[sp] and out_i[k - 1] < n else 1.0)
            >= (out_d[k - 1])
        ):
            continue
        left = child[node, 0]
        if left < 0:  # leaf
            for r in range(start[node], child[node, 1]):
                s = 0.0
                worst = out_d[k - 1]
                for c in range(d):
                    t = data[r, c] - x[c]
                    s += t * t
                    if s >= worst:
                        break
                if s < worst:
                    j = k - 1
                    while j > 0 and out_d[j - 1] > s:
                        out_d[j] = out_d[j - 1]
                        out_i[j] = out_i[j - 1]
                        j -= 1
                    out_d[j] = s
                    out_i[j] = perm[r]
            continue
        for side in range(2):  # squared distance of x to each child's box
            node_c = left + side
            acc = 0.0
            for c in range(d):
                t = lo[node_c, c] - x[c]
                if t > 0.0:
                    acc += t * t
                else:
                    t = x[c] - hi[node_c, c]
                    if t > 0.0:
                        acc += t * t
            box[side] = acc
        # the nearer child is popped first and pruned exactly (as SciPy's search)
        near = 0 if box[0] <= box[1] else 1
        stack_node[sp] = left + 1 - near
        stack_dist[sp] = box[1 - near]
        stack_far[sp] = True
        stack_node[sp + 1] = left + near
        stack_dist[sp + 1] = box[near]
        stack_far[sp + 1] = False
        sp += 2
    for j in range(k):
        out_d[j] = math.sqrt(out_d[j]) if out_i[j] < n else np.inf


@_jit
def plane_residual(x, i, scale, normals, centre):
    """N_i · ((x − c_i) s): the two residuals of x on state i's tangent plane."""
    r0 = 0.0
    r1 = 0.0
    for c in range(x.shape[0]):
        t = (x[c] - centre[i, c]) * scale[c]
        r0 += normals[i, 0, c] * t
        r1 += normals[i, 1, c] * t
    return r0, r1


@_jit
def project_planes(x, start, iterations, planes, va0, tree, eps_factor, xs, out_d, out_i):
    """:meth:`~impctl.safe_fall.point_foot.lookup.LocalPlanes.solve` on ``x`` in place, compiled.

    ``planes``: (points, scale, normals, centre, solve_va) of the
    :class:`~impctl.safe_fall.point_foot.lookup.LocalPlanes`; ``tree``: the
    :class:`~impctl.safe_fall.point_foot.kdtree.CompiledKDTree`'s arrays. Each projection after the
    first
    re-selects the nearest state of the scaled point and
    stops if it is the same; returns the last state used. The re-selection's query is bounded
    by the distance of the current state i (``points``: the unscaled library points): no
    state outside that ball can be nearer than i, so an exact search returns the same state
    as an unbounded one, an approximate one never a state farther than i, and a point far
    from the library no longer makes the search visit most of the tree.
    """
    points, scale, normals, centre, solve_va = planes
    data, perm, lo, hi, child, tstart = tree
    d = x.shape[0]
    na = solve_va.shape[1]
    i = start
    for it in range(iterations):
        if it > 0:
            di = 0.0
            for c in range(d):
                xs[c] = x[c] * scale[c]
                t = (x[c] - points[i, c]) * scale[c]
                di += t * t
            knn_query(data, perm, lo, hi, child, tstart, xs, 1, eps_factor, di, out_d, out_i)
            j = out_i[0]
            if j >= data.shape[0] or j == i:  # no state nearer than i
                break
            i = j
        r0, r1 = plane_residual(x, i, scale, normals, centre)
        for a in range(na):
            x[va0 + a] -= solve_va[i, a, 0] * r0 + solve_va[i, a, 1] * r1
    return i


@_jit
def project_median(x, iterations, m, planes, va0, tree, eps_factor, xs, out_d, out_i, steps):
    """Compiled :meth:`~impctl.safe_fall.point_foot.lookup.LocalPlanes.solve_median` (in place).

    Each projection takes the ``m`` states nearest to the scaled point (after the first,
    bounded by the farthest of the previous ``m``: they are all inside that ball, so the
    ``m`` nearest are too) and moves v_a by the median of the steps onto their planes.
    Returns the nearest state of the last projection.
    """
    points, scale, normals, centre, solve_va = planes
    data, perm, lo, hi, child, tstart = tree
    d = x.shape[0]
    na = solve_va.shape[1]
    i = -1
    bound2 = np.inf
    col = np.empty(m)
    for it in range(iterations):
        for c in range(d):
            xs[c] = x[c] * scale[c]
        if it > 0:
            far = 0.0
            for j in range(m):
                s = 0.0
                for c in range(d):
                    t = (x[c] - points[out_i[j], c]) * scale[c]
                    s += t * t
                if s > far:
                    far = s
            bound2 = far * (1.0 + 1e-9) ** 2 + 1e-300
        knn_query(data, perm, lo, hi, child, tstart, xs, m, eps_factor, bound2, out_d, out_i)
        for j in range(m):
            nb = out_i[j]
            r0, r1 = plane_residual(x, nb, scale, normals, centre)
            for a in range(na):
                steps[j, a] = solve_va[nb, a, 0] * r0 + solve_va[nb, a, 1] * r1
        for a in range(na):
            for j in range(m):
                col[j] = steps[j, a]
            col.sort()
            med = col[m // 2] if m % 2 else (col[m // 2 - 1] + col[m // 2]) * 0.5
            x[va0 + a] -= med
        i = out_i[0]
    return i


@_jit
def build_tree(pts, leafsize, order, lo, hi, child, start):
    """Build the KD-tree of ``pts`` into the given arrays; returns the number of nodes.

    Nodes in order of creation, the children of a node adjacent (left, left + 1). A node
    with more than ``leafsize`` points splits at the median of its widest coordinate (its
    box's), the lower half to the left; ``child[node] = (left, -1)`` for an inner node and
    ``(-1, end)`` for a leaf holding ``order[start[node]:end]``; ``lo``/``hi`` its box.
    """
    n, d = pts.shape
    span_a = np.empty(len(start), dtype=np.int64)
    span_b = np.empty(len(start), dtype=np.int64)
    span_a[0] = 0
    span_b[0] = n
    for c in range(d):
        lo[0, c] = pts[order[0], c]
        hi[0, c] = pts[order[0], c]
    for r in range(n):
        for c in range(d):
            v = pts[order[r], c]
            if v < lo[0, c]:
                lo[0, c] = v
            if v > hi[0, c]:
                hi[0, c] = v
    nodes = 1
    q = 0
    while q < nodes:
        a = span_a[q]
        b = span_b[q]
        start[q] = a
        if b - a <= leafsize:
            child[q, 0] = -1
            child[q, 1] = b
            q += 1
            continue
        dim = 0
        width = hi[q, 0] - lo[q, 0]
        for c in range(1, d):
            if hi[q, c] - lo[q, c] > width:
                width = hi[q, c] - lo[q, c]
                dim = c
        vals = np.empty(b - a)
        for r in range(a, b):
            vals[r - a] = pts[order[r], dim]
        idx = np.argsort(vals)
        tmp = order[a:b].copy()
        for r in range(b - a):
            order[a + r] = tmp[idx[r]]
        mid = a + (b - a) // 2
        left = nodes
        nodes += 2
        for side in range(2):
            node = left + side
            sa = a if side == 0 else mid
            sb = mid if side == 0 else b
            span_a[node] = sa
            span_b[node] = sb
            for c in range(d):
                lo[node, c] = pts[order[sa], c]
                hi[node, c] = pts[order[sa], c]
            for r in range(sa, sb):
                for c in range(d):
                    v = pts[order[r], c]
                    if v < lo[node, c]:
                        lo[node, c] = v
                    if v > hi[node, c]:
                        hi[node, c] = v
        child[q, 0] = left
        child[q, 1] = -1
        q += 1
    start[nodes] = n
    return nodes
