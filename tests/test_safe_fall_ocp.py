"""The torque-limited OCP baseline (impctl.safe_fall.ocp.problem): its smooth velocity bound and a
solve."""

from __future__ import annotations

import math

import numpy as np
import pytest

from impctl.safe_fall.ocp.problem import KS_RHO, FallOCP, _ks


def test_ks_bound_lies_between_the_maximum_and_its_log_margin():
    rng = np.random.default_rng(4)
    for n in (1, 5, 150):
        r = rng.uniform(0.0, 1.2, n)
        k = _ks(r)
        assert np.max(r) <= k <= np.max(r) + math.log(n) / KS_RHO + 1e-12
    assert _ks(np.full(10, 0.7)) == pytest.approx(0.7 + math.log(10) / KS_RHO, abs=1e-12)


def test_kkt_residual_vanishes_at_a_constrained_optimum_and_not_elsewhere():
    """min (x0 − 2)² + (x1 + 3)² s.t. x0 ≤ 1, x ∈ [−1, 1]²: optimum (1, −1) on a bound."""
    from scipy.optimize import minimize

    def cost(x):
        return float((x[0] - 2.0) ** 2 + (x[1] + 3.0) ** 2)

    def cons(x):
        return np.array([1.0 - x[0], 5.0 - x[0] - x[1]])

    res = minimize(cost, np.zeros(2), method="SLSQP", bounds=[(-1, 1)] * 2,
                   constraints=[{"type": "ineq", "fun": cons}])  # fmt: skip
    assert np.allclose(res.x, [1.0, -1.0], atol=1e-6)
    assert FallOCP._kkt(cost, cons, np.clip(res.x, -1, 1), res, 1e-7) < 1e-4
    res.x = np.array([0.0, 0.0])  # not optimal: the cost still falls along x0
    assert FallOCP._kkt(cost, cons, res.x, res, 1e-7) > 1.0


def test_impulse_start_spreads_an_impulse_over_the_first_interval_within_effort():
    from conftest import cached_robot
    from impctl.safe_fall.point_foot.nominal import default_fall_direction
    from impctl.safe_fall.run import initial_state

    robot = cached_robot("humanoid7_foot")
    q0, v0 = initial_state(robot)
    _, qA, vA = default_fall_direction(robot, q0, v0)
    ocp = FallOCP(robot, qA, vA, n_knots=4)
    imp = np.array([1e3, -0.5, 0.1])  # [N·m·s]
    x0 = ocp.impulse_start(imp)
    per = ocp.horizon / 4
    assert x0.shape == (4 * robot.na,) and np.all(x0[robot.na :] == 0.0)
    assert x0[0] == 1.0  # clipped to the effort limit
    assert x0[1:3] * ocp.effort[1:3] * per == pytest.approx(imp[1:3], rel=1e-12)
