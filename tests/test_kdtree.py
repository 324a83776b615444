"""The compiled KD-tree against SciPy's and brute force, and the planner with it.

The exact search must return SciPy's neighbours (distances equal; indices equal up to ties);
the approximate one must keep cKDTree's guarantee (the j-th point within (1 + eps) of the true
j-th nearest) and, with a distance bound, return only true distances below the bound. A
planner with the compiled tree and the exact search picks the same states as with SciPy's, and
the same impulses up to rounding (the compiled projections sum in another order).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

import impctl.safe_fall.point_foot.kdtree as kdtree
import impctl.safe_fall.point_foot.online as online
from impctl.errors import LibraryError
from impctl.robot import load_robot
from impctl.safe_fall.point_foot.kdtree import CompiledKDTree
from impctl.safe_fall.point_foot.online import SafeFallPlanner

pytest.importorskip("numba")


@pytest.mark.parametrize("n,d", [(1, 3), (17, 3), (1000, 9), (5000, 12)])
@pytest.mark.parametrize("k", [1, 4])
@pytest.mark.parametrize("bound", [math.inf, 0.8])
def test_exact_search_is_scipys(n, d, k, bound):
    rng = np.random.default_rng(n + d + k)
    x = rng.standard_normal((n, d)) * np.linspace(0.1, 2.0, d)  # anisotropic
    ours, ref = CompiledKDTree(x), cKDTree(x)
    queries = np.vstack([rng.standard_normal((100, d)), x[: min(n, 30)] + 1e-3])
    for q in queries:
        d1, i1 = ours.query(q, k=k, distance_upper_bound=bound)
        d2, i2 = ref.query(q, k=k, distance_upper_bound=bound)
        np.testing.assert_allclose(d1, d2, rtol=1e-12)
        assert np.array_equal(np.asarray(i1), np.asarray(i2))


@pytest.mark.parametrize("eps", [0.5, 1.0])
def test_approximate_search_keeps_the_guarantee(eps):
    rng = np.random.default_rng(7)
    x = rng.standard_normal((4000, 9)) * np.linspace(0.1, 2.0, 9)
    ours = CompiledKDTree(x)
    for q in rng.standard_normal((200, 9)) * 1.5:
        exact = np.sort(np.linalg.norm(x - q, axis=1))[:4]
        dist, idx = ours.query(q, k=4, eps=eps)
        assert np.all(dist <= (1.0 + eps) * exact * (1 + 1e-12))
        np.testing.assert_allclose(dist, np.linalg.norm(x[idx] - q, axis=1), rtol=1e-12)
        # bounded: only true distances below the bound; a missing neighbour is (inf, n)
        dist, idx = ours.query(q, k=4, eps=eps, distance_upper_bound=float(exact[2]) * 1.5)
        found = np.isfinite(dist)
        assert np.all(idx[~found] == len(x))
        assert np.all(dist[found] < exact[2] * 1.5)
        np.testing.assert_allclose(
            dist[found], np.linalg.norm(x[idx[found]] - q, axis=1), rtol=1e-12
        )


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 60),
    st.integers(1, 5),
    st.integers(1, 6),
    st.integers(0, 2**31 - 1),
    st.booleans(),
)
def test_exact_search_is_brute_force(n, d, k, seed, duplicates):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, d))
    if duplicates:  # ties: many equal points
        x = np.round(x, 0)
    ours = CompiledKDTree(x, leafsize=2)
    q = rng.standard_normal(d)
    dist, _ = ours.query(q, k=k)
    brute = np.sort(np.linalg.norm(x - q, axis=1))
    want = np.full(k, np.inf)
    want[: min(k, n)] = brute[:k]
    np.testing.assert_allclose(np.atleast_1d(dist), want, rtol=1e-12)


def test_bad_points_are_refused():
    with pytest.raises(ValueError, match="non-empty"):
        CompiledKDTree(np.empty((0, 3)))
    with pytest.raises(ValueError, match=r"\(N, d\)"):
        CompiledKDTree(np.zeros(5))


def _scattered(robot, n: int):
    from impctl.safe_fall.library.offline import Library
    from impctl.safe_fall.run import initial_state

    q0, v0 = initial_state(robot)
    rng = np.random.default_rng(3)
    nv = robot.nv
    qB = q0 + 0.05 * rng.standard_normal((n, nv))
    vB = v0 + 2.0 * rng.standard_normal((n, nv))
    z = np.zeros((n, nv))
    meta = {"target_psi_deg": 17.0}
    psiE = np.full(n, math.radians(17.0))
    return Library(qB, vB, z, z, z[:, : robot.na], np.arange(n), np.zeros(n), meta, psiE), q0, v0


def test_planner_with_the_compiled_tree_decides_as_with_scipys():
    robot = load_robot("humanoid7")
    lib, q0, v0 = _scattered(robot, 600)
    rng = np.random.default_rng(5)
    queries = [
        (q0 + s * 0.05 * rng.standard_normal(robot.nv), v0 + s * rng.standard_normal(robot.nv))
        for s in [1.0] * 20 + [10.0] * 5
    ]
    for lookup in ("planes", "nearest"):
        a = SafeFallPlanner(robot, lib, lookup=lookup, approx_eps=0.0, index="scipy")
        b = SafeFallPlanner(robot, lib, lookup=lookup, approx_eps=0.0, index="compiled")
        assert isinstance(b._sheets[0].tree, CompiledKDTree)
        assert not isinstance(a._sheets[0].tree, CompiledKDTree)
        for q, v in queries:
            da, db = a.decide(q, v), b.decide(q, v)
            # the same states; the compiled projections sum in another order (rounding only)
            np.testing.assert_allclose(db.v_plus, da.v_plus, rtol=1e-10, atol=1e-10)
            assert da.library_index == db.library_index and da.in_region == db.in_region


def test_auto_index_keeps_small_libraries_on_scipy(monkeypatch):
    robot = load_robot("humanoid7")
    lib, _, _ = _scattered(robot, 300)
    assert not isinstance(SafeFallPlanner(robot, lib)._sheets[0].tree, CompiledKDTree)
    monkeypatch.setattr(online, "COMPILED_INDEX_MIN_STATES", 100)
    assert isinstance(SafeFallPlanner(robot, lib)._sheets[0].tree, CompiledKDTree)


def test_index_choice_is_checked(monkeypatch):
    robot = load_robot("humanoid7")
    lib, _, _ = _scattered(robot, 50)
    with pytest.raises(ValueError, match="index must be 'auto', 'scipy' or 'compiled'"):
        SafeFallPlanner(robot, lib, index="fast")
    monkeypatch.setattr(online, "compiled_index_available", lambda: False)
    with pytest.raises(LibraryError, match="needs Numba"):
        SafeFallPlanner(robot, lib, index="compiled")
    # auto without Numba: SciPy's tree, no error
    monkeypatch.setattr(online, "COMPILED_INDEX_MIN_STATES", 10)
    assert not isinstance(SafeFallPlanner(robot, lib)._sheets[0].tree, CompiledKDTree)
    assert kdtree.COMPILED_INDEX_MIN_STATES >= 1000


def test_approximate_bounded_search_finds_a_point_within_the_bound():
    """With eps > 0, a query with a point inside the bound always gets one (region test)."""
    rng = np.random.default_rng(11)
    x = rng.standard_normal((3000, 9)) * np.linspace(0.1, 2.0, 9)
    ours = CompiledKDTree(x)
    for q in rng.standard_normal((300, 9)) * 1.2:
        nearest = float(np.min(np.linalg.norm(x - q, axis=1)))
        for bound in (nearest * 1.01, nearest * 1.5):
            d, i = ours.query(q, eps=1.0, distance_upper_bound=bound)
            assert i < len(x) and d < bound


def test_compiled_median_projections_keep_the_exact_answer(monkeypatch):
    """The bounded queries of the median projections return the unbounded exact answer."""
    robot = load_robot("humanoid7")
    lib, q0, v0 = _scattered(robot, 800)
    rng = np.random.default_rng(9)
    a = SafeFallPlanner(robot, lib, approx_eps=0.0, index="scipy", median_planes=8)
    b = SafeFallPlanner(robot, lib, approx_eps=0.0, index="compiled", median_planes=8)
    for s in [1.0] * 15 + [10.0] * 5:
        q = q0 + s * 0.05 * rng.standard_normal(robot.nv)
        v = v0 + s * rng.standard_normal(robot.nv)
        da, db = a.decide(q, v), b.decide(q, v)
        np.testing.assert_allclose(db.v_plus, da.v_plus, rtol=1e-10, atol=1e-10)
