"""impctl.roa.level_set: sampling Ω_c = {V ≤ c} and checking V̇ < 0 on it, in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from impctl.roa.level_set import LevelSetCheck, ellipsoid_states, scale_to_level, vdot_check

P = np.array([[4.0, 1.0], [1.0, 2.0]])  # V = xᵀ P x, positive definite


def _V(x):
    return float(x @ P @ x)


def test_ellipsoid_states_lie_in_the_level_set_and_the_boundary_ones_on_it():
    rng = np.random.default_rng(0)
    xs = ellipsoid_states(P, 0.5, 400, rng, n_boundary=100)
    V = np.einsum("ij,jk,ik->i", xs, P, xs)
    assert xs.shape == (400, 2)
    np.testing.assert_allclose(V[:100], 0.5, rtol=1e-12)
    assert np.all(V[100:] <= 0.5 * (1 + 1e-12))
    # uniform in the volume of a 2-D ellipse: V/c = r² is uniform on [0, 1]
    assert abs(np.mean(V[100:] / 0.5) - 0.5) < 0.05


def test_ellipsoid_states_draw_alike_with_and_without_boundary_states():
    a = ellipsoid_states(P, 1.0, 50, np.random.default_rng(3))
    b = ellipsoid_states(P, 1.0, 50, np.random.default_rng(3), n_boundary=10)
    np.testing.assert_array_equal(a[10:], b[10:])  # the same draws, only radii reset


def test_scale_to_level_is_exact_for_a_quadratic_v():
    d = np.random.default_rng(1).normal(size=(20, 2))
    xs = scale_to_level(_V, d, 0.3)
    np.testing.assert_allclose([_V(x) for x in xs], 0.3, rtol=1e-12)
    # each state stays on its direction
    cos = np.sum(xs * d, axis=1) / (np.linalg.norm(xs, axis=1) * np.linalg.norm(d, axis=1))
    np.testing.assert_allclose(cos, 1.0, rtol=1e-12)


def test_vdot_check_counts_the_negative_states_and_reports_the_largest():
    # V̇ = −2 xᵀ x + 3 x₀³ (a cubic term that wins far out along x₀)
    def Vdot(x):  # noqa: N802
        return float(-2.0 * x @ x + 3.0 * x[0] ** 3)

    states = [np.array([0.1, 0.0]), np.array([1.0, 0.0]), np.array([0.0, 1.0])]
    chk = vdot_check(Vdot, states)
    assert chk == LevelSetCheck(3, 2, pytest.approx(1.0))
    assert not chk.holds and chk.fraction_negative == pytest.approx(2 / 3)
    first = vdot_check(Vdot, states, stop_at_violation=True)
    assert first.n == 2 and not first.holds  # stopped at the violation
    ratio = vdot_check(Vdot, states[:1], V=_V)
    assert ratio.holds and ratio.worst == pytest.approx(Vdot(states[0]) / _V(states[0]))
    assert math.isnan(vdot_check(Vdot, []).fraction_negative)
