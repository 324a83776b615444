"""Leaving the linear controller: V above the exit level, or that and a failed rollout test."""

from __future__ import annotations

import numpy as np
import pytest

import impctl
from impctl.errors import HandoverError, ScenarioError
from impctl.swingup.handover import RoaHandover

Q_UP = np.array([np.pi / 2, 0.0])
HANG = np.array([-np.pi / 2, 0.0])


def _in_linear_after_exit_event(exit_mode: str, q: np.ndarray, v: np.ndarray) -> bool:
    """Put the hand-over in its linear stage with a tiny exit level, fire ``roa_exit`` at (q, v)."""
    pol = impctl.policy("acrobot_xin_kaneda", roa_exit=exit_mode)
    ctrl = pol.controller
    assert isinstance(ctrl, RoaHandover) and ctrl.exit == exit_mode
    ctrl.start(0.0, q, v)
    ctrl.staged.goto(ctrl._last, 0.0, q, v)
    assert ctrl.in_linear
    ctrl._exit_level = 1e-9  # V(q, v) is above it: the exit guard's event
    ctrl.on_guard("roa_exit", 0.0, q, v)
    ctrl.on_reset_done(0.0, q, v)
    if ctrl.in_linear:  # stayed: the next exit is at twice the V that fired this one
        assert ctrl._exit_level == pytest.approx(2.0 * ctrl.roa.V(q, v))
    return ctrl.in_linear


def test_rollout_exit_keeps_a_converging_state_the_level_exit_drops():
    # 0.05 rad off upright at rest: the nominal linear loop converges from here
    q, v = Q_UP + np.array([0.05, -0.05]), np.zeros(2)
    assert not _in_linear_after_exit_event("level", q, v)
    assert _in_linear_after_exit_event("rollout", q, v)


def test_rollout_exit_still_leaves_from_a_state_the_linear_loop_cannot_catch():
    # hanging, moving: no rollout of the upright LQR converges from here
    q, v = HANG, np.array([2.0, -2.0])
    assert not _in_linear_after_exit_event("level", q, v)
    assert not _in_linear_after_exit_event("rollout", q, v)


def test_roa_exit_values_are_checked():
    with pytest.raises(ScenarioError, match="roa_exit.*'level', 'rollout'"):
        impctl.policy("acrobot_xin_kaneda", roa_exit="late")
    pol = impctl.policy("acrobot_xin_kaneda")
    assert pol.controller.exit == "level"  # the default keeps the hysteresis rule
    with pytest.raises(HandoverError, match="exit must be one of level, rollout"):
        RoaHandover(pol.controller.staged, pol.controller.roa, 0, exit="late")


def test_identified_linear_model_restores_the_designed_decay_on_a_perturbed_plant(tmp_path):
    """Seed 43's ±5 % plant: under the nominal LQR gain its slowest closed-loop mode is at
    ≈ −0.98 s⁻¹ (designed: −2.20 s⁻¹), so the elbow settles in seconds, not tenths; the gain
    redesigned on the identified model (here p̂ = the plant's energy parameters) puts it back."""
    from impctl.linear import linearize
    from impctl.runners.robustness import _plant
    from impctl.swingup.identify import nominal_energy_parameters

    pol = impctl.policy("acrobot_xin_kaneda", adapt="identify", linear_model="identified")
    ctrl = pol.controller
    fb = ctrl.staged.stages[-1].feedback
    plant = _plant(pol.robot, np.random.default_rng(43), tmp_path, 0.05)
    A, B = linearize(plant, fb.q_eq, fb.tau_eq)

    def slowest() -> float:
        return float(np.max(np.linalg.eigvals(A - B @ fb.K).real))

    assert slowest() > -1.2  # nominal gain on this plant
    ctrl.model.p = nominal_energy_parameters(plant)[0]
    ctrl._redesign_linear()
    assert slowest() < -2.0
    with pytest.raises(ScenarioError, match="linear_model.*'nominal', 'identified'"):
        impctl.policy("acrobot_xin_kaneda", adapt="identify", linear_model="plant")
