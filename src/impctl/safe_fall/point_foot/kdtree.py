"""A compiled KD-tree for the online decision's single-point queries (beyond the seed).

The decision (:meth:`~impctl.safe_fall.point_foot.online.SafeFallPlanner.decide`) makes one or two
nearest-state queries of one point each. SciPy's ``cKDTree.query`` spends about 12 µs of its
own per call before it searches (argument checks, broadcasting, output arrays) — measured,
half of the decision's time on the tree queries; this tree answers the same query, compiled by
Numba, for about 1 µs of call overhead (``bench/bench_online.py``).

Semantics are those of ``cKDTree.query`` for one point: the ``k`` nearest points in the
Euclidean norm, sorted; with ``eps > 0`` the j-th returned point is no farther than (1 + eps)
times the true j-th nearest (a node is skipped when its box is that much farther than the
current k-th best); with ``distance_upper_bound`` no point at or beyond it is returned, and a
missing neighbour is reported as distance ``inf`` and index ``n`` (the number of points).
Unlike SciPy's, the approximate search prunes against the bound exactly until it holds k
points: if any point lies within the bound, one is returned (the planner's "inside the
region" test does not depend on the approximation). The
exact search (``eps = 0``) returns the same points as SciPy's (up to ties); an approximate one
may return another point within the same guarantee, since the two trees split differently.

The tree is built by a compiled kernel too (median splits on the widest coordinate of the
node's box, leaves of at most ``leafsize`` points, a bounding box per node). Numba caches the
compiled kernels on disk (``cache=True``), so their compile time (about 5 s) is paid once per
machine; :data:`COMPILED_INDEX_MIN_STATES` keeps small libraries — for which the planner starts
in well under a second — on SciPy's tree.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["CompiledKDTree", "COMPILED_INDEX_MIN_STATES", "compiled_index_available"]

FloatArray = NDArray[np.float64]

#: Libraries with at least this many states per direction get the compiled tree when
#: ``index="auto"``: above it the planner's own start (invariants of every state, the planes'
#: trees) already takes a second or more (2.9 s for a 220 001-state region library of 14
#: directions), importing Numba and loading the cached kernels adds 0.8 s, and the compiled
#: look-up halves a region library's decision (bench/README.md). The README's libraries
#: (about 2 000 states per direction) stay on SciPy's tree and never import Numba.
COMPILED_INDEX_MIN_STATES = 10_000


def compiled_index_available() -> bool:
    """Whether Numba imports (the compiled tree needs it)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


class CompiledKDTree:
    """KD-tree over ``points`` (N, d) answering ``cKDTree.query`` for one point, compiled.

    Args:
        points: The points, shape (N, d).
        leafsize: Most points per leaf.
    """

    def __init__(self, points: FloatArray, leafsize: int = 16) -> None:
        pts = np.ascontiguousarray(points, dtype=np.float64)
        if pts.ndim != 2 or len(pts) == 0:
            raise ValueError(f"points must be a non-empty (N, d) array, got shape {pts.shape}")
        self.n, self.m = pts.shape
        from impctl.safe_fall.point_foot._kernels import build_tree, knn_query

        cap = 4 * (self.n // max(1, leafsize)) + 8  # ≥ the nodes of any median-split tree
        order = np.arange(self.n, dtype=np.int64)
        lo = np.empty((cap, self.m))
        hi = np.empty((cap, self.m))
        child = np.empty((cap, 2), dtype=np.int64)
        start = np.empty(cap + 1, dtype=np.int64)
        nodes = int(build_tree(pts, int(leafsize), order, lo, hi, child, start))
        self._data = np.ascontiguousarray(pts[order])
        self._perm = order
        self._lo = np.ascontiguousarray(lo[:nodes])
        self._hi = np.ascontiguousarray(hi[:nodes])
        self._child = np.ascontiguousarray(child[:nodes])
        self._start = np.ascontiguousarray(start[: nodes + 1])
        #: The tree's arrays in the order the kernels take them (data … node starts).
        self.arrays = (self._data, self._perm, self._lo, self._hi, self._child, self._start)
        self._query = knn_query
        self.query(self._data[0])  # compiles (or loads from the cache) now, not on a decision

    @property
    def nbytes(self) -> int:
        """Memory of the tree's arrays [bytes]."""
        return int(sum(a.nbytes for a in self.arrays))

    def query(
        self,
        x: FloatArray,
        k: int = 1,
        eps: float = 0.0,
        distance_upper_bound: float = math.inf,
    ) -> tuple[Any, Any]:
        """(distance, index) of the nearest point (``k = 1``) or arrays of the ``k`` nearest."""
        out_d = np.empty(k)
        out_i = np.empty(k, dtype=np.int64)
        b = float(distance_upper_bound)
        self._query(
            *self.arrays,
            np.ascontiguousarray(x, dtype=np.float64),
            int(k),
            (1.0 + eps) ** 2,
            b * b if math.isfinite(b) else math.inf,
            out_d,
            out_i,
        )
        if k == 1:
            return float(out_d[0]), int(out_i[0])
        return out_d, out_i
