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


@pytest.mark.parametrize(
    ("name", "tau_max", "limit"), [("acrobot", None, math.inf), ("pendubot", 2.0, 1.5)]
)
def test_closed_loop_rhs_is_the_feedback_and_the_dynamics_to_the_last_bit(name, tau_max, limit):
    # the level checks' fast right-hand side must not move a verified level by a rounding:
    # bit for bit the controller's own call and the robot's forward dynamics, with angles
    # wrapped (states several turns away) and both saturations active on some states
    from impctl.linear import LinearStateFeedback
    from impctl.roa.level_set import closed_loop_rhs
    from impctl.robot.loading import load_robot

    robot = load_robot(name)
    rng = np.random.default_rng(7)
    K = rng.normal(0.0, 20.0, (robot.na, 2 * robot.nv))
    q_eq = np.array([math.pi / 2, 0.0])
    fb = LinearStateFeedback(K, q_eq, rng.normal(0.0, 0.1, robot.na), tau_max, (0, 1))
    f = closed_loop_rhs(robot, fb, limit)
    clipped = 0
    for x in rng.normal(0.0, 1.0, (200, 2 * robot.nv)) * [8.0, 8.0, 3.0, 3.0]:
        q, v = fb.q_eq + x[:2], x[2:]
        tau = np.clip(fb(0.0, q, v), -limit, limit)
        want = np.concatenate([v, robot.forward_dynamics(q, v, robot.S @ tau)])
        np.testing.assert_array_equal(f(x, 0.0), want)
        clipped += bool(np.any(np.abs(tau) >= min(limit, tau_max or math.inf)))
    assert clipped > 0 or tau_max is None
