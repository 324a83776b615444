"""A rest-to-rest maneuver started with the joint running against it (``wrong_way``)."""

from __future__ import annotations

import numpy as np
import pytest

import impctl
from impctl.errors import ImpctlError, ScenarioError
from impctl.swingup.rest_to_rest import WRONG_WAY_TOL, RestToRest

#: Link 1 0.6 rad short of upright, swinging; the elbow straight.
Q = np.array([np.pi / 2 - 0.6, 0.1])


def _stage(wrong_way: str) -> RestToRest:
    pol = impctl.policy("acrobot_swingup_impulsive", handover="seed", wrong_way=wrong_way)
    rr = pol.controller.stages[2]
    assert isinstance(rr, RestToRest)
    return rr


def _guard(rr: RestToRest, name: str, v: np.ndarray) -> float:
    (g,) = [g for g in rr.guards() if g.name == name]
    return float(g.fn(0.0, Q, v))


def _entered(wrong_way: str, v_elbow: float) -> RestToRest:
    rr = _stage(wrong_way)
    rr.enter(0.0, Q, np.array([1.0, v_elbow]))
    return rr


#: The elbow at 15 rad/s: τ_c pushes it the other way (d = −1), so it runs against the stroke.
V_AGAINST = np.array([1.0, 15.0])


def test_the_seed_starts_a_maneuver_it_can_no_longer_brake():
    rr = _entered("start", V_AGAINST[1])
    d = rr.direction
    assert rr.sub == "maneuver" and d * V_AGAINST[1] < 0.0  # started against its stroke
    # "reversed" fires when d·v_a falls through zero: it is below zero from the start and
    # stays there while the joint keeps running the wrong way, so it never fires
    assert _guard(rr, "reversed", V_AGAINST) < 0.0
    assert _guard(rr, "reversed", 2.0 * V_AGAINST) < 0.0
    # and the bound lies the other way
    assert _guard(rr, "bound", V_AGAINST) < 0.0


def test_wait_holds_until_the_joint_no_longer_runs_against_the_stroke():
    rr = _entered("wait", V_AGAINST[1])
    d = rr.direction
    assert rr.sub == "hold" and d == _entered("start", V_AGAINST[1]).direction
    assert d * rr._acc_c(Q, V_AGAINST) > 0.0  # the seed would start here
    assert _guard(rr, "start", V_AGAINST) == pytest.approx(-15.0 + WRONG_WAY_TOL)
    for va in (5.0, 0.5, -0.5, -5.0):  # min(τ_c's way, d·v_a + tol): crosses once both are
        v = np.array([1.0, va])
        assert _guard(rr, "start", v) == pytest.approx(
            min(d * rr._acc_c(Q, v), d * va + WRONG_WAY_TOL)
        )


def test_wait_brakes_a_maneuver_pushed_against_its_stroke():
    rr = _entered("wait", 0.0)
    d = rr.direction
    assert rr.sub == "maneuver"
    assert _guard(rr, "reversed", np.zeros(2)) > 0.0
    # pushed to 2·tol against d: the guard (falling through zero) has crossed
    assert _guard(rr, "reversed", np.array([1.0, -2.0 * WRONG_WAY_TOL * d])) < 0.0


def test_wrong_way_is_checked_and_defaults_to_the_seed():
    assert _stage("start")._v_wrong == 0.0
    pol = impctl.policy("acrobot_swingup_impulsive", handover="seed")
    assert not pol.controller.stages[2]._wait
    with pytest.raises(ScenarioError, match="wrong_way.*'start', 'wait'"):
        impctl.policy("acrobot_swingup_impulsive", wrong_way="late")
    rr = _stage("start")
    with pytest.raises(ImpctlError, match="wrong_way must be one of start, wait"):
        RestToRest(rr.robot, 0.0, 0.1, 1.0, 0.1, wrong_way="late")
