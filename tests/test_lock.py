"""Locking and unlocking joints in the hybrid simulator (LockJoints / UnlockJoints resets)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from impctl.hybrid import Guard, LockJoints, UnlockJoints, ZeroTorque
from impctl.robot import load_robot
from impctl.safe_fall.point_foot.flow import FallFlow
from impctl.simulate import simulate


class _Timed:
    """Zero torque; at the given times apply the given resets."""

    def __init__(self, na: int, plan: list[tuple[float, list]]) -> None:
        self.phase = "p0"
        self.na = na
        self.plan = list(plan)
        self.k = 0

    def torque(self, t, q, v):
        return np.zeros(self.na)

    def guards(self):
        if self.k < len(self.plan):
            t_k = self.plan[self.k][0]
            return [Guard("timer", lambda t, q, v, t_k=t_k: t - t_k, +1)]
        return []

    def on_guard(self, name, t, q, v):
        resets = self.plan[self.k][1]
        self.k += 1
        self.phase = f"p{self.k}"
        return resets


def test_lock_brakes_holds_and_unlock_releases():
    r = load_robot("acrobot")
    ctl = _Timed(1, [(0.5, [LockJoints(("elbow",), "lock")]), (1.5, [UnlockJoints()])])
    tr = simulate(r, ctl, [-1.2, 0.4], [0.0, 2.0], 2.5, rtol=1e-12, atol=1e-12)
    (ev,) = tr.events
    assert ev.kind == "lock" and ev.t == pytest.approx(0.5, abs=1e-9)
    M = r.mass_matrix(ev.q)
    # the lock is an impulse on the elbow row only: passive momentum unchanged
    np.testing.assert_allclose((M @ (ev.v_plus - ev.v_minus))[0], 0.0, atol=1e-12)
    assert ev.v_plus[1] == 0.0
    locked = tr.phase_mask("p1")
    assert np.max(np.abs(tr.v[locked, 1])) < 1e-12
    assert np.ptp(tr.q[locked, 1]) < 1e-12
    E = [r.energy(q, v) for q, v in zip(tr.q[locked], tr.v[locked])]
    assert np.ptp(E) < 1e-9 * max(1.0, abs(E[0]))  # the locked flow conserves energy
    after = tr.phase_mask("p2")
    assert np.max(np.abs(tr.v[after, 1])) > 1e-3  # released: the elbow swings again


def test_locked_fall_equals_the_reduced_model_flow():
    """LockJoints on the active joints of humanoid7 = the library's locked flow."""
    r = load_robot("humanoid7")
    q0 = np.radians([90, 60, 0, -110, 0, 0])
    v0 = np.radians([0, 150, 0, 0, 0, 0])
    flow = FallFlow(r, rtol=1e-12)
    e = flow.to_phi(q0, v0, math.radians(90.0), locked=True)
    g = Guard("floor", lambda t, q, v: flow.phi(q) - math.radians(90.0), +1)
    ctl = ZeroTorque(3, [g])
    lock = _Timed(3, [(0.0, [LockJoints(tuple(int(i) for i in r.active_idx))])])

    class Both:
        phase = "locking"

        def torque(self, t, q, v):
            return np.zeros(3)

        def guards(self):
            return lock.guards() if lock.k == 0 else ctl.guards()

        def on_guard(self, name, t, q, v):
            return lock.on_guard(name, t, q, v) if name == "timer" else ctl.on_guard(name, t, q, v)

    tr = simulate(r, Both(), q0, v0, 5.0, t0=-1e-9, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tr.q[-1], e.q, atol=1e-7)
    np.testing.assert_allclose(tr.v[-1], e.v, atol=1e-6)
