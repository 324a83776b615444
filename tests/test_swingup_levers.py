"""Levers beyond the seed for perturbed plants (docs/policies.md, "Levers"): held joints,
deficit strokes, settled pulses, the storage law's stall exit."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

import impctl
from impctl.errors import PolicyError, RobustnessError, ScenarioError
from impctl.hybrid import ActiveVelocityTarget, Guard
from impctl.loop import run_loop
from impctl.robot import load_robot
from impctl.runners.robustness import _plant, robustness_run
from impctl.runners.swingup import build_swingup
from impctl.swingup.holding import held_torque
from impctl.swingup.rest_to_rest import RestToRest
from impctl.swingup.staged import HoldUntilPotentialMax, StagedController

Q_UP = np.array([np.pi / 2, 0.0])
#: The Acrobot B lever of docs/policies.md.
LEVER_B = {
    "hold": "feedback",
    "stroke": "deficit",
    "alpha_max_deg": 30.0,
    "impulse_end": "settled",
}
#: The Xin–Kaneda lever.
LEVER_C = {"finish": "rest_to_rest", "impulse_end": "settled"}


@pytest.fixture(scope="module")
def acrobot():
    return load_robot("acrobot")


def _perturbed(robot, seed: int):
    with tempfile.TemporaryDirectory() as tmp:
        return _plant(robot, np.random.default_rng(seed), Path(tmp), 0.05)


class _Hold:
    """Hold the elbow where it starts: Eq. (3.6) (gains None) or with feedback."""

    phase = "hold"

    def __init__(self, robot, anchor: float, gains) -> None:
        self.robot, self.anchor, self.gains = robot, anchor, gains

    def torque(self, t, q, v):
        return held_torque(self.robot, q, v, self.anchor, self.gains)

    def guards(self):
        return []

    def on_guard(self, name, t, q, v):
        return []


def test_held_joint_stays_put_on_a_perturbed_plant_where_eq_3_6_lets_it_drift(acrobot):
    """Eq. (3.6) computed on the model lets the elbow of a ±5 % plant drift; feedback holds it."""
    plant = _perturbed(acrobot, 0)
    q0, v0 = np.array([-0.3, 0.05]), np.zeros(2)
    drift = {}
    for gains in (None, (400.0, 40.0)):
        pol = impctl.policy((acrobot, _Hold(acrobot, 0.05, gains)))
        res = run_loop(plant, pol, q0, v0, 2.5, control_period=1e-3)
        drift[gains is None] = float(np.max(np.abs(res.q[:, 1] - 0.05)))
    assert drift[True] > 0.05  # open-loop holding torque: the elbow wanders off
    assert drift[False] < 0.005  # held by feedback: it stays within 0.3°


@pytest.mark.slow
def test_deficit_strokes_finish_a_one_joule_regulation_the_seeds_strokes_do_not(acrobot):
    """On the model itself (1 ms, 125 N·m pulses), from θ1 = 0 swinging with E = E_des − 1 J:
    deficit strokes finish the regulation (|E − E_des| < δ, elbow within 1.5 α of 0) within
    6 s; the seed's 5° maneuvers (0.3–0.4 J each, one per half swing) are still at it."""
    E_des = acrobot.energy(Q_UP, np.zeros(2))
    w = brentq(lambda x: acrobot.energy(np.zeros(2), np.array([x, 0.0])) - (E_des - 1.0), 0.0, 20.0)
    done = {}
    for stroke in ("fixed", "deficit"):
        rr = RestToRest(
            acrobot,
            0.0,
            math.radians(5.0),
            E_des,
            0.1,
            hold_gains=(400.0, 40.0),
            stroke=stroke,
            alpha_max=math.radians(30.0),
            torque_limit=125.0,
        )
        staged = StagedController([rr, HoldUntilPotentialMax(acrobot, (400.0, 40.0))])
        pol = impctl.policy((acrobot, staged), torque_limit=125.0)
        res = run_loop(acrobot, pol, np.zeros(2), np.array([w, 0.0]), 6.0, control_period=1e-3)
        t_done = staged.time_entered("hold")
        done[stroke] = t_done is not None
        if t_done is not None:
            k = int(np.searchsorted(res.t, t_done)) + 1
            assert abs(acrobot.energy(res.q[k], res.v[k]) - E_des) < 0.1
            assert abs(res.q[k, 1]) <= 1.5 * math.radians(5.0) + 0.01
    assert done == {"fixed": False, "deficit": True}


class _KickOnce:
    """τ = 0; at the first sample an impulse of the elbow to ``target`` rad/s."""

    phase = "coast"

    def __init__(self, target: float) -> None:
        self.target, self.fired = target, False

    def torque(self, t, q, v):
        return np.zeros(1)

    def guards(self):
        return [] if self.fired else [Guard("now", lambda t, q, v: t - 1e-3, +1)]

    def on_guard(self, name, t, q, v):
        self.fired = True
        return [ActiveVelocityTarget([self.target], "kick")]

    def on_reset_done(self, t, q, v):
        pass


def test_settled_pulse_ends_at_its_floor_instead_of_the_timeout(acrobot):
    """On a ±5 % plant a 32 rad/s reversal of the elbow (125 N·m pulses, 1 ms) settles above
    the 1e-3 rad/s tolerance; held on until the 0.2 s timeout, the pulse saturates against
    the fast dynamics and leaves the velocity ~10 rad/s off. ``settled`` ends it at its floor."""
    plant = _perturbed(acrobot, 0)
    out = {}
    for end in ("tol", "settled"):
        pol = impctl.policy((acrobot, _KickOnce(-14.0)), torque_limit=125.0, impulse_end=end)
        run_loop(plant, pol, [0.0, 1.0], [6.0, 18.0], 0.4, control_period=1e-3)
        out[end] = pol.impulses[0]
    assert out["tol"].duration >= 0.2 - 1e-9 and out["tol"].final_error > 1.0
    assert out["settled"].duration < 0.15 and out["settled"].final_error < 0.05
    with pytest.raises(PolicyError, match="impulse_end"):
        impctl.policy((acrobot, _KickOnce(1.0)), impulse_end="never")


def test_lever_options_are_checked():
    with pytest.raises(ScenarioError, match="stroke"):
        build_swingup("acrobot_swingup_impulsive", stroke="long")
    with pytest.raises(ScenarioError, match="hold"):
        build_swingup("acrobot_swingup_impulsive", hold="tight")
    with pytest.raises(ScenarioError, match="alpha_max"):
        build_swingup("acrobot_swingup_impulsive", stroke="deficit", alpha_max_deg=2.0)
    with pytest.raises(ScenarioError, match="finish"):
        build_swingup("acrobot_xin_kaneda", finish="never")
    with pytest.raises(RobustnessError, match="own argument"):
        robustness_run("acrobot_xin_kaneda", 1e-3, 0, options={"adapt": "identify"})


def test_default_scenarios_keep_the_seeds_laws():
    """No lever unless asked: fixed strokes, Eq. (3.6) holding, capture only."""
    su = build_swingup("acrobot_swingup_impulsive")
    assert su.stages["rest_to_rest"].stroke == "fixed"
    assert su.stages["rest_to_rest"].hold_gains is None
    sf = build_swingup("acrobot_xin_kaneda")
    assert not sf.stages["storage"].stall_exit and len(sf.staged.stages) == 2


@pytest.mark.slow
def test_acrobot_b_lever_rescues_a_perturbed_run_that_fails_without_it():
    """Seed 0 of the robustness table (1 ms, σ = 0.002 rad, 125 N·m): with identification
    and the apex rule alone still regulating at 8 s (and at the scenario's t_end = 16 s);
    with the B lever the upright is held from ≈ 3 s."""
    kw = {"adapt": "identify+apex", "t_end": 8.0}
    off = robustness_run("acrobot_swingup_impulsive", 1e-3, 0, **kw)
    on = robustness_run("acrobot_swingup_impulsive", 1e-3, 0, options=LEVER_B, **kw)
    assert not off["success"]
    assert on["success"] and on["swingup_time_s"] < 6.0
    assert on["peak_torque_Nm"] <= 125.0 + 1e-9


@pytest.mark.slow
def test_xin_kaneda_lever_rescues_a_perturbed_run_that_fails_without_it():
    """Seed 3 (1 ms, σ = 0.002 rad, 200 N·m): with the identified energy alone the storage
    law is still stalled at 12 s (and at the scenario's t_end = 20 s); with the stall exit to
    deficit regulation the upright is held from ≈ 8.7 s."""
    off = robustness_run("acrobot_xin_kaneda", 1e-3, 3, adapt="identify", t_end=12.0)
    assert not off["success"] and off["phase"] == "storage"
    on = robustness_run(
        "acrobot_xin_kaneda", 1e-3, 3, adapt="identify", options=LEVER_C, t_end=12.0
    )
    assert on["success"] and on["swingup_time_s"] < 10.0
    assert on["peak_torque_Nm"] <= 200.0 + 1e-9


@pytest.mark.slow
def test_pendubot_deficit_strokes_rescue_a_run_the_held_joint_alone_does_not():
    """Seed 4 (1 ms, σ = 0.002 rad, 30 N·m, identification + apex rule, link 1 held by
    feedback, settled pulses): the seed's α = 0.175 rad maneuvers are still regulating at
    12 s (and at the scenario's t_end = 20 s); with deficit strokes (α_max = 0.35 rad) the
    upright is held from ≈ 8.6 s."""
    base = {"hold": "feedback", "impulse_end": "settled"}
    kw = {"adapt": "identify+apex", "t_end": 12.0}
    off = robustness_run("pendubot_p2_swingup", 1e-3, 4, options=base, **kw)
    assert not off["success"] and off["phase"].startswith("pumping")
    deficit = {**base, "stroke": "deficit", "alpha_max": 0.35}
    on = robustness_run("pendubot_p2_swingup", 1e-3, 4, options=deficit, **kw)
    assert on["success"] and on["peak_torque_Nm"] <= 30.0 + 1e-9


def test_rollout_model_identified_gives_the_hand_over_the_identified_plant():
    from impctl.errors import ScenarioError
    from impctl.swingup.identify import IdentifiedModel

    kw = {"handover": "roa", "torque_limit": 125.0, "adapt": "identify+apex"}
    nominal = build_swingup("acrobot_swingup_impulsive", **kw).controller
    ident = build_swingup("acrobot_swingup_impulsive", rollout_model="identified", **kw)
    assert not isinstance(nominal.inner.robot, IdentifiedModel)
    assert ident.controller.inner.robot is ident.controller.model  # updated as p̂ is
    assert isinstance(ident.controller.model, IdentifiedModel)
    # refused by the parameter's declaration, naming the valid choices, before anything is built
    with pytest.raises(ScenarioError, match="rollout_model.*'nominal', 'identified'"):
        build_swingup("acrobot_swingup_impulsive", rollout_model="plant", **kw)


def test_robustness_cli_set_needs_key_value(capsys):
    from impctl.cli import main

    assert main(["robustness", "acrobot_xin_kaneda", "--runs", "1", "--set", "finish"]) == 2
    assert "KEY=VALUE" in capsys.readouterr().err
