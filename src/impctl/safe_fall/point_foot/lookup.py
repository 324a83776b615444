"""Accurate library look-up: local tangent planes of the landing manifold (beyond the seed).

The seed's Step B.1 takes the nearest library state and Eq. (5.16) copies its passive
velocities; the gap between Q_A and that state is what lands the fall off target
(Remark 5.4.3). impctl instead uses the library as samples of a manifold and solves on it.

Coordinates. A state at A is written in the impulse invariants of Eqs. (5.6)–(5.9) plus the
active velocities, z = (q, u_p, v_a) with u_p = v_p + M̂₁⁻¹M̂₂ v_a, and, for a library serving
a range of requests, its landing direction ψ_E: x = (z, ψ_E). An active impulse moves only v_a
(q and u_p are invariant), and maps back to v⁺ exactly on the passive momentum (Eq. 5.11):
v_p⁺ = u_p − M̂₁⁻¹M̂₂ v_a⁺.

The landing manifold. The library's states all lie on φ(q) = φ̄_A and each lands at its ψ_E,
so they sample a manifold of codimension 2 in x-space (one normal for φ = φ̄_A, one for
"lands at ψ_E"). At each library state impctl fits, once, the tangent plane from its k nearest
neighbours (the two smallest principal directions of the scaled, centred neighbours are its
normals N_i, 2 × d) and the minimum-norm solve of N_i on the v_a block (a 3 × 2 pseudo-inverse).
The fitted planes travel with the library (its file keeps them,
:mod:`~impctl.safe_fall.library.libfile`),
so a planner starts without refitting.

Online. Start from the seed's nearest state in (q, u_p[, ψ]) and its v_a; then, a few times:
take the library state nearest to the current x, and move v_a by the minimum-norm step that puts
x on that state's tangent plane, with q, u_p fixed to the query's and ψ_E to the request. Every
step is a KD-tree query and two small matrix products: O(log N) and a few µs.

Sheets. A planner splits its library into one :class:`Sheet` per built direction ψ_E (one for
a single-direction library): its rows, KD-trees (SciPy's or the compiled one) and planes, on
which the decision's nearest-state queries and plane solves run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from impctl.impulse import locked_equivalent_velocity
from impctl.safe_fall.point_foot.kdtree import CompiledKDTree

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "COARSE_STATES",
    "REGION_NEIGHBOURS",
    "LocalPlanes",
    "Sheet",
    "fit_local_planes",
    "invariant_features",
    "stored_planes",
]

FloatArray = NDArray[np.float64]

#: Neighbours of each tangent-plane fit, Gaussian-weighted. Measured on humanoid7 with the
#: default libraries (about 2,000 states), requests −30…+30°: 32 unweighted give up to 1.1°
#: errors, 128 weighted ≤ 0.94° (bench/README.md). Libraries come in groups of states sharing a
#: floor state, so few neighbours may span only two or three groups.
DEFAULT_NEIGHBOURS = 128

#: Plane projections per decision (the first on the plane of the seed's nearest state, each
#: further one after a nearest-state query at the current point).
PROJECTIONS = 2

#: Planes whose steps :meth:`LocalPlanes.solve_median` takes the median of.
MEDIAN_PLANES = 8


def invariant_features(robot: Robot, q: FloatArray, v: FloatArray) -> FloatArray:
    """Invariant features z = (q, u_p, v_a) of states (rows), u_p = v_p + M̂₁⁻¹M̂₂ v_a (Eqs. 5.8–5.9).

    Args:
        robot: The robot.
        q: Configurations, shape (N, n).
        v: Velocities, shape (N, n).

    Returns:
        Shape (N, n + n_p + n_a).
    """
    p = np.asarray(robot.passive_idx)
    a = np.asarray(robot.active_idx)
    nq, n_p = robot.nq, len(p)
    out = np.empty((len(q), nq + n_p + len(a)))
    out[:, :nq] = q
    out[:, nq + n_p :] = np.asarray(v)[:, a]
    # the blocks by slices where contiguous (views, not copies)
    contiguous = np.array_equal(p, np.arange(p[0], p[0] + n_p)) and np.array_equal(
        a, np.arange(a[0], a[0] + len(a))
    )
    pp: Any = np.ix_(p, p)
    pa: Any = np.ix_(p, a)
    if contiguous:
        sp, sa = slice(int(p[0]), int(p[0]) + n_p), slice(int(a[0]), int(a[0]) + len(a))
        pp, pa = (sp, sp), (sp, sa)
    for i, (qi, vi) in enumerate(zip(q, v)):
        M = robot.mass_matrix(qi)
        out[i, nq : nq + n_p] = locked_equivalent_velocity(M[pp], M[pa], vi[p], vi[a])
    return out


@dataclass
class LocalPlanes:
    """Tangent planes of the landing manifold at every library state.

    Attributes:
        x: Library points in x = (q, u_p, v_a[, ψ_E]), shape (N, d).
        scale: Per-coordinate scale of the distances, shape (d,) (1 per rad, τ [s] per rad/s).
        centre: Centre of each plane (mean of the neighbours), shape (N, d).
        normals: Two unit normals of each plane in scaled coordinates, shape (N, 2, d).
        solve_va: Minimum-norm solve of the normals on the v_a block, shape (N, n_a, 2).
        va: Slice of x holding v_a.
        k: Neighbours per fit.
    """

    x: FloatArray
    scale: FloatArray
    centre: FloatArray
    normals: FloatArray
    solve_va: FloatArray
    va: slice
    k: int

    def __post_init__(self) -> None:
        self._tree: Any = None

    @property
    def tree(self) -> Any:
        """KD-tree of the scaled points (SciPy's, built on first use, unless one was set)."""
        if self._tree is None:
            self._tree = cKDTree(self.x * self.scale, balanced_tree=True, compact_nodes=True)
        return self._tree

    @tree.setter
    def tree(self, tree: Any) -> None:
        self._tree = tree

    def _kernel_args(self, tree: CompiledKDTree, eps: float, d: int, k: int = 1) -> tuple:
        """The projection kernels' common arguments (planes, v_a offset, tree, eps, buffers)."""
        planes = (self.x, self.scale, self.normals, self.centre, self.solve_va)
        buffers = (np.empty(d), np.empty(k), np.empty(k, dtype=np.int64))
        return (planes, int(self.va.start), tree.arrays, (1.0 + eps) ** 2, *buffers)

    def nbytes(self) -> int:
        """Memory of the arrays [bytes] (the KD-tree adds about 2 × x)."""
        return int(sum(a.nbytes for a in (self.x, self.centre, self.normals, self.solve_va)))

    def solve(
        self, x0: FloatArray, start: int, iterations: int = PROJECTIONS, eps: float = 0.0
    ) -> tuple[FloatArray, int]:
        """Move the v_a block of ``x0`` onto the manifold (q, u_p, ψ_E kept).

        Args:
            x0: Start point, shape (d,): the query's q and u_p, a first v_a, the request ψ_E.
            start: Row whose plane is used first (the nearest state of the seed's step).
            iterations: Plane projections; each after the first re-selects the nearest state
                of the current point (one KD-tree query).
            eps: KD-tree approximation (0: exact).

        Returns:
            (x on the manifold, index of the last library state used).
        """
        x = np.array(x0, dtype=float)
        tree = self.tree
        if isinstance(tree, CompiledKDTree) and self.va.step in (None, 1):
            from impctl.safe_fall.point_foot._kernels import project_planes

            i = project_planes(
                x, int(start), int(iterations), *self._kernel_args(tree, eps, len(x))
            )
            return x, int(i)
        s = self.scale
        i = int(start)
        for k in range(iterations):
            if k > 0:
                _, j = self.tree.query(x * s, eps=eps)
                if int(j) == i:
                    break
                i = int(j)
            r = self.normals[i] @ ((x - self.centre[i]) * s)
            x[self.va] -= self.solve_va[i] @ r
        return x, i

    def solve_median(
        self,
        x0: FloatArray,
        iterations: int = PROJECTIONS,
        m: int = MEDIAN_PLANES,
        eps: float = 0.0,
    ) -> tuple[FloatArray, int]:
        """:meth:`solve` robust to a bad plane: the median of the ``m`` nearest states' steps.

        Each projection takes the ``m`` library states nearest to the current point (one
        KD-tree query), projects v_a onto each one's tangent plane (minimum norm, as
        :meth:`solve`) and moves v_a to the coordinate-wise median of the ``m`` results. A
        single ill-conditioned plane (a normal nearly orthogonal to the v_a block, whose
        minimum-norm step is huge) no longer decides the answer: measured on a region
        library, such a plane moved v_a by 3 500 deg/s and landed 16 deg off while the nearest
        state was at a third of the typical neighbour distance (bench/README.md).

        On the compiled tree the loop is one compiled call, whose queries after the first are
        bounded by the distance of the farthest of the previous ``m`` states (they are all
        within it, so the ``m`` nearest are too: the exact answer is unchanged, and a point far
        from the library does not make the search visit most of the tree).

        Returns:
            (x on the manifold, index of the nearest library state of the last projection).
        """
        x = np.array(x0, dtype=float)
        s = self.scale
        m = int(min(m, len(self.x)))
        i = -1
        if isinstance(self.tree, CompiledKDTree) and self.va.step in (None, 1):
            from impctl.safe_fall.point_foot._kernels import project_median  # the loop in one call

            i = project_median(
                x,
                int(iterations),
                m,
                *self._kernel_args(self.tree, eps, len(x), m),
                np.empty((m, self.solve_va.shape[1])),
            )
            return x, int(i)
        for _ in range(iterations):
            _, nb = self.tree.query(x * s, k=m, eps=eps)
            nb = np.atleast_1d(nb)
            r = np.einsum("kij,kj->ki", self.normals[nb], (x - self.centre[nb]) * s)
            steps = np.einsum("kaj,kj->ka", self.solve_va[nb], r)
            x[self.va] -= _median(steps)
            i = int(nb[0])
        return x, i


def _median(a: FloatArray) -> FloatArray:
    """``np.median(a, axis=0)`` bit for bit (finite ``a``), at a sixth of its call overhead."""
    s = np.sort(a, axis=0)
    m = len(s)
    return s[m // 2] if m % 2 else (s[m // 2 - 1] + s[m // 2]) * 0.5


def fit_local_planes(
    x: FloatArray, scale: FloatArray, va: slice, k: int = DEFAULT_NEIGHBOURS
) -> LocalPlanes:
    """Fit the tangent plane at every library point from its ``k`` nearest neighbours.

    Args:
        x: Library points, shape (N, d) (N > d).
        scale: Coordinate scales, shape (d,).
        va: Slice of the v_a block.
        k: Neighbours per fit (clipped to N).

    Returns:
        The planes (a vectorised SVD over all points; O(N k d²)).
    """
    n, d = x.shape
    k = int(min(k, n))
    xs = x * scale
    tree = cKDTree(xs)
    centre_s = np.empty((n, d))
    normals = np.empty((n, 2, d))
    block = max(1, 2_000_000 // (k * d))  # rows per vectorised SVD (bounded memory)
    for lo in range(0, n, block):
        hi = min(n, lo + block)
        dist, nb = tree.query(xs[lo:hi], k=k)
        nb = np.asarray(nb).reshape(hi - lo, k)
        dist = np.asarray(dist).reshape(hi - lo, k)
        # Gaussian weights on the distance (bandwidth: the median neighbour distance), so the
        # plane is that of the point's own neighbourhood rather than of its farthest neighbours
        h = np.median(dist, axis=1, keepdims=True)
        wt = np.exp(-((dist / np.where(h > 0, h, 1.0)) ** 2))
        pts = xs[nb]  # (rows, k, d)
        c = (wt[:, :, None] * pts).sum(axis=1) / wt.sum(axis=1)[:, None]
        dev = (pts - c[:, None, :]) * np.sqrt(wt)[:, :, None]
        _, _, vt = np.linalg.svd(dev, full_matrices=False)
        centre_s[lo:hi] = c
        normals[lo:hi] = vt[:, -2:, :]  # the two smallest principal directions
    a = normals[:, :, va] * scale[va]  # ∂(N·(x s))/∂v_a, (N, 2, n_a)
    solve_va = np.asarray(np.linalg.pinv(a, rcond=1e-10), dtype=np.float64)  # (N, n_a, 2)
    return LocalPlanes(x, scale, centre_s / scale, normals, solve_va, va, k)


# ------------------------------------------------------------------ the sheets of a library
#: The library's region around a state: the distance to its REGION_NEIGHBOURS-th neighbour.
REGION_NEIGHBOURS = 64
#: Size of the coarse subsample that answers queries outside the region.
COARSE_STATES = 1024


def stored_planes(library, velocity_scale: float, neighbours: int, d: int) -> dict | None:
    """The library's own tangent planes if they were fitted as the planner would fit them."""
    pl = getattr(library, "planes", None)
    if pl is None:
        return None
    n, na = len(library), library.vC.shape[1]
    ok = (
        pl.get("neighbours") == neighbours
        and pl.get("velocity_scale") == velocity_scale
        and np.shape(pl.get("centre")) == (n, d)
        and np.shape(pl.get("normals")) == (n, 2, d)
        and np.shape(pl.get("solve")) == (n, na, 2)
    )
    return pl if ok else None


@dataclass
class Sheet:
    """The library states of one built direction ψ_E: their rows, trees and tangent planes.

    With an approximate search (eps > 0), for the tangent-plane look-up, a query first looks
    only within ``radius`` (the
    distance of the :data:`REGION_NEIGHBOURS`-th neighbour of a typical library state): a
    query with no state that close is outside the library's region, and rather than the slow
    full search of a far point (what sets the p99 latency) it takes the nearest of a coarse
    subsample (``coarse``, at most :data:`COARSE_STATES` states).
    """

    psi: float
    rows: NDArray[np.int_]
    keys: FloatArray
    tree: Any
    planes: LocalPlanes | None = None

    def __post_init__(self) -> None:
        n = len(self.rows)
        step = max(1, n // COARSE_STATES)
        self._coarse_rows = np.arange(0, n, step)
        self.coarse = cKDTree(self.keys[self._coarse_rows])
        probe = self.keys[np.arange(0, n, max(1, n // 256))]
        k = min(REGION_NEIGHBOURS, n)
        d, _ = self.tree.query(probe, k=k)
        self.radius = float(np.median(np.asarray(d).reshape(len(probe), k)[:, -1]))
        #: Position of each library row in this sheet (−1: another sheet's row).
        self.local = np.full(int(self.rows.max()) + 1 if n else 0, -1, dtype=np.intp)
        self.local[self.rows] = np.arange(n)

    def compile_trees(self) -> None:
        """Answer the decision's queries (look-up, coarse, planes) with compiled KD-trees."""
        self.tree = CompiledKDTree(self.keys)
        self.coarse = CompiledKDTree(self.keys[self._coarse_rows])
        if self.planes is not None:
            self.planes.tree = CompiledKDTree(self.planes.x * self.planes.scale)

    def nearest(self, key: FloatArray, eps: float, bounded: bool = True) -> tuple[float, int, bool]:
        """(distance, library row, inside the region) of the nearest state of this sheet.

        ``bounded=False``: the plain (approximate) nearest state, wherever it is.
        """
        if eps > 0.0 and bounded:
            d, i = self.tree.query(key, eps=eps, distance_upper_bound=self.radius)
            if not math.isfinite(d):
                d, i = self.coarse.query(key)
                return float(d), int(self.rows[self._coarse_rows[int(i)]]), False
        else:
            d, i = self.tree.query(key, eps=eps)
        return float(d), int(self.rows[int(i)]), True
