"""Numba kernels of the online decision: the compiled KD-tree query and plane projections.

Imported on first use only (by :mod:`~impctl.safe_fall.kdtree` and
:mod:`~impctl.safe_fall.lookup`), since importing Numba costs a few tenths of a second. Each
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
def project_planes(
    x,
    start,
    iterations,
    points,
    scale,
    va0,
    normals,
    centre,
    solve_va,
    data,
    perm,
    lo,
    hi,
    child,
    tstart,
    eps_factor,
    xs,
    out_d,
    out_i,
):
    """:meth:`~impctl.safe_fall.lookup.LocalPlanes.solve` on ``x`` in place, compiled.

    Each projection after the first re-selects the nearest state of the scaled point and
    stops if it is the same; returns the last state used. The re-selection's query is bounded
    by the distance of the current state i (``points``: the unscaled library points): no
    state outside that ball can be nearer than i, so an exact search returns the same state
    as an unbounded one, an approximate one never a state farther than i, and a point far
    from the library no longer makes the search visit most of the tree.
    """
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
        r0 = 0.0
        r1 = 0.0
        for c in range(d):
            t = (x[c] - centre[i, c]) * scale[c]
            r0 += normals[i, 0, c] * t
            r1 += normals[i, 1, c] * t
        for a in range(na):
            x[va0 + a] -= solve_va[i, a, 0] * r0 + solve_va[i, a, 1] * r1
    return i
