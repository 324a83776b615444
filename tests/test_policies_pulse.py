"""The policy's two bounds on a torque pulse, each proven by behaviour: a pulse that cannot
reach its target ends at ``impulse_timeout``, and no output exceeds ``torque_limit`` (neither
the pulse's high-gain torque nor the controller's own torque)."""

from __future__ import annotations

import numpy as np
import pytest

import impctl
from impctl.hybrid import ActiveVelocityTarget, Guard
from impctl.policies import Policy

HANG = np.array([-np.pi / 2, 0.0, 0.0, 0.0])  # x = [q, v], at rest hanging
DT = 1e-3  # [s] the sampling period of these loops


class _StepThenTorque:
    """Asks for v_a = 1 rad/s once (guard at t = 1e-9 s), and otherwise outputs ``tau``."""

    def __init__(self, tau: float = 0.0) -> None:
        self.tau = tau
        self.done = False
        self.phase = "wait"
        self.resets_done: list[float] = []

    def torque(self, t, q, v):
        return np.array([self.tau])

    def guards(self):
        return [] if self.done else [Guard("go", lambda t, q, v: t - 1e-9, +1)]

    def on_guard(self, name, t, q, v):
        self.done = True
        return [ActiveVelocityTarget([1.0], "step")]

    def on_reset_done(self, t, q, v):
        self.phase = "after"
        self.resets_done.append(t)


@pytest.fixture(scope="module")
def acrobot():
    return impctl.load_robot("acrobot")


def _drive(pol: Policy, n: int) -> list[np.ndarray]:
    """n outputs for a state that never moves (the target stays out of reach)."""
    return [pol.get_control_output(HANG, k * DT) for k in range(n)]


def test_a_pulse_that_cannot_reach_its_target_ends_at_the_timeout(acrobot):
    ctrl = _StepThenTorque()
    timeout = 0.05  # [s]
    pol = Policy(acrobot, lambda: ctrl, torque_limit=1.0, impulse_timeout=timeout)
    _drive(pol, 30)
    assert pol.phase == "impulse"  # under way: the error (1 rad/s) stays above tol
    for k in range(30, 100):
        pol.get_control_output(HANG, k * DT)
    (pulse,) = pol.impulses
    assert pulse.timed_out
    assert timeout <= pulse.duration <= timeout + DT + 1e-12
    # the controller is told the impulse is over and goes on
    assert pol.phase == "after"
    assert ctrl.resets_done == [pytest.approx(pulse.t + pulse.duration)]


def test_the_pulse_torque_is_held_at_the_torque_limit(acrobot):
    limit = 0.5  # [N·m]; k = 1e4 1/s on an error of 1 rad/s asks for far more
    pol = Policy(acrobot, lambda: _StepThenTorque(), torque_limit=limit, impulse_timeout=0.05)
    active = acrobot.active_idx[0]
    taus = []
    for k in range(100):
        tau = pol.get_control_output(HANG, k * DT)
        if pol.phase == "impulse":
            taus.append(tau[active])
    assert len(taus) > 40
    assert np.max(np.abs(taus)) == pytest.approx(limit, rel=0, abs=1e-12)
    (pulse,) = pol.impulses
    assert pulse.peak_torque == pytest.approx(limit, rel=0, abs=1e-12)


def test_the_controller_torque_is_clipped_to_the_torque_limit(acrobot):
    ctrl = _StepThenTorque(tau=100.0)
    ctrl.done = True  # no pulse: only the controller's own torque
    pol = Policy(acrobot, lambda: ctrl, torque_limit=2.0)
    out = _drive(pol, 5)
    active, passive = acrobot.active_idx[0], acrobot.passive_idx[0]
    assert all(o[active] == 2.0 and o[passive] == 0.0 for o in out)
    ctrl.tau = -100.0
    assert pol.get_control_output(HANG, 5 * DT)[active] == -2.0
