"""The policy as a RealAIGym user meets it: options, conventions, limits, starts from hanging."""

from __future__ import annotations

import math

import numpy as np
import pytest

import impctl
from impctl.errors import PolicyError, RobotDescriptionError, ScenarioError, UnknownOptionError
from impctl.hybrid import ActiveVelocityTarget, Guard
from impctl.loop import run_loop
from impctl.policies import Policy
from impctl.robot.double_pendulum import double_pendulum_robot

#: RealAIGym's design C.1 / model 1.0 (data/system_identification), as the leaderboard uses it.
DESIGN_C1 = {
    "m1": 0.5234602302310271,
    "m2": 0.6255677234174437,
    "l1": 0.2,
    "l2": 0.3,
    "r1": 0.2,
    "r2": 0.25569305436052964,
    "I1": 0.031887199591513114,
    "I2": 0.05086984812807257,
    "g": 9.81,
    "tl1": 6.0,
    "tl2": 6.0,
}
HANG = np.array([-np.pi / 2, 0.0])


def test_unknown_option_is_refused_with_the_valid_names():
    with pytest.raises(UnknownOptionError) as exc:
        impctl.policy("acrobot_swingup_impulsive", torque_limt=6)
    assert exc.value.unknown == ("torque_limt",)
    assert "torque_limit" in exc.value.valid and "handover" in exc.value.valid
    assert "torque_limt" in str(exc.value) and "torque_limit" in str(exc.value)
    assert isinstance(exc.value, PolicyError) and isinstance(exc.value, TypeError)


def test_bad_scenario_value_and_bad_policy_options_are_refused():
    with pytest.raises(ScenarioError, match="handover"):
        impctl.policy("acrobot_swingup_impulsive", handover="fast")
    with pytest.raises(PolicyError, match="convention"):
        impctl.policy("acrobot_swingup_impulsive", convention="gym")
    with pytest.raises(PolicyError, match="deadbeat_fraction"):
        impctl.policy("acrobot_swingup_impulsive", deadbeat_fraction=1.5)


def test_lumped_parameters_give_the_closed_form_mass_matrix_eq_3_3(tmp_path):
    p = DESIGN_C1
    rob = double_pendulum_robot(p, "elbow", directory=tmp_path)
    q1 = p["I1"] + p["m2"] * p["l1"] ** 2
    q2, q3 = p["I2"], p["m2"] * p["l1"] * p["r2"]
    for th2 in (0.0, 0.7, -2.1):
        M = rob.mass_matrix(np.array([0.3, th2]))
        c = math.cos(th2)
        np.testing.assert_allclose(
            M, [[q1 + q2 + 2 * q3 * c, q2 + q3 * c], [q2 + q3 * c, q2]], rtol=1e-5, atol=1e-8
        )
    up = 2 * 9.81 * (p["m1"] * p["r1"] + p["m2"] * (p["l1"] + p["r2"]))
    assert rob.energy(np.array([np.pi / 2, 0.0]), np.zeros(2)) == pytest.approx(up, rel=1e-9)
    assert list(rob.active_idx) == [1]
    with pytest.raises(RobotDescriptionError, match="I > m r"):
        double_pendulum_robot({**p, "I1": 0.01}, directory=tmp_path)


def test_torque_limit_defaults_to_the_urdf_effort(tmp_path):
    rob = double_pendulum_robot(DESIGN_C1, "shoulder", directory=tmp_path)
    pol = impctl.policy("pendubot_p2_swingup", robot=rob)
    np.testing.assert_array_equal(pol.torque_limit, [6.0])
    assert pol.params["torque_limit"] == 6.0  # the ROA check uses it too
    assert impctl.policy("pendubot_p2_swingup", robot=rob, torque_limit=3.0).torque_limit == [3.0]
    tau = [
        pol.get_control_output(np.r_[HANG + [0.01 * k, 0.0], 0.0, 0.0], 0.001 * k)
        for k in range(200)
    ]
    assert np.max(np.abs(tau)) <= 6.0


def test_realaigym_convention_measures_angles_from_hanging():
    a = impctl.policy("acrobot_xin_kaneda", handover="seed")
    b = impctl.policy("acrobot_xin_kaneda", handover="seed", convention="realaigym")
    rng = np.random.default_rng(3)
    q = np.array([-1.4, 0.0])
    for k in range(50):
        q = q + rng.normal(0.0, 0.01, 2)
        v = rng.normal(0.0, 0.5, 2)
        ta = a.get_control_output(np.r_[q, v], 0.001 * k)
        tb = b.get_control_output(np.r_[q - HANG, v], 0.001 * k)
        np.testing.assert_array_equal(ta, tb)
        assert np.any(ta != 0.0)


def test_init_starts_afresh_and_time_may_be_omitted():
    pol = impctl.policy("acrobot_swingup_impulsive", control_period=0.002)
    x = np.r_[HANG, 0.0, 0.0]
    first = [pol.get_control_output(x).copy() for _ in range(5)]
    assert pol.impulses or pol.phase == "impulse"
    pol.init()
    assert not pol.impulses and pol.phase != "impulse"
    again = [pol.get_control_output(x).copy() for _ in range(5)]
    np.testing.assert_array_equal(first, again)
    no_period = impctl.policy("acrobot_swingup_impulsive")
    no_period.get_control_output(x)
    with pytest.raises(PolicyError, match="control_period"):
        no_period.get_control_output(x)


def test_sampled_defaults_are_the_robust_hand_over_and_the_seed_remains_an_option():
    assert impctl.policy("acrobot_swingup_impulsive").params["handover"] == "roa"
    seed = impctl.policy("acrobot_swingup_impulsive", handover="seed", first_kick="rest")
    assert seed.params["handover"] == "seed" and seed.params["first_kick"] == "rest"


def _moves_within(name: str, t_end: float, **opts) -> float:
    pol = impctl.policy(name, **opts)
    t0 = float(pol.params.get("t0", 0.0))
    res = run_loop(pol.robot, pol, HANG, [0.0, 0.0], t0 + t_end, control_period=1e-3, t0=t0)
    return float(np.max(np.abs(res.q - HANG)))


@pytest.mark.parametrize(
    "name",
    [
        "pendubot_p2_swingup",
        "acrobot_swingup_rest_to_rest",
        "acrobot_swingup_impulsive",
        "acrobot_xin_kaneda",
        "acrobot_xin_kaneda_impulsive",
        "acrobot_alternate_impulsive",
    ],
)
def test_every_swingup_starts_from_exactly_hanging(name):
    assert _moves_within(name, 1.0) > 0.1


def test_rest_to_rest_as_printed_leaves_hanging_only_by_round_off():
    # exactly hanging at rest is an equilibrium of A's law: without the kick nothing moves
    # within 1 s (it leaves through the growth of round-off, after ≈ 6 s)
    assert _moves_within("acrobot_swingup_rest_to_rest", 1.0, first_kick="none") < 1e-6


def test_xin_kaneda_as_printed_never_leaves_hanging():
    # the finding the kick answers: τ = 0 at the hanging equilibrium (Eq. 3.38)
    assert _moves_within("acrobot_xin_kaneda", 1.0, first_kick="none") < 1e-9


def test_first_kick_with_noisy_velocity_fires_only_when_relative_to_it():
    rng = np.random.default_rng(7)
    fired = {}
    for kick in ("rest", "slow"):
        pol = impctl.policy("acrobot_swingup_impulsive", first_kick=kick, handover="seed")
        for k in range(20):
            v = rng.normal(0.0, 0.05, 2)  # measured velocity noise [rad/s]
            pol.get_control_output(np.r_[HANG, v], 0.002 * k)
        fired[kick] = bool(pol.impulses) or pol.phase == "impulse"
    assert fired == {"rest": False, "slow": True}


def test_seed_start_of_xin_kaneda_is_not_kicked():
    pol = impctl.policy("acrobot_xin_kaneda")
    for k in range(20):
        pol.get_control_output(np.array([-1.4, 0.0, 0.0, 0.0]), 0.001 * k)
    assert pol.phase == "storage" and not pol.impulses


class _OneTarget:
    """A controller asking for v_a = 1 rad/s at once (no guard fires afterwards)."""

    phase = "wait"

    def __init__(self, robot) -> None:
        self.robot = robot
        self.done = False

    def torque(self, t, q, v):
        return np.zeros(1)

    def guards(self):
        return [Guard("go", lambda t, q, v: t - 1e-9, +1)] if not self.done else []

    def on_guard(self, name, t, q, v):
        self.done = True
        return [ActiveVelocityTarget([1.0], "step")]


@pytest.mark.parametrize("beta, settles", [(1.0, False), (0.5, True)])
def test_pulse_with_one_sample_of_delay_is_stable_below_dead_beat(beta, settles):
    rob = impctl.load_robot("acrobot")
    pol = Policy(
        rob,
        lambda: _OneTarget(rob),
        impulse_gain=1e6,
        impulse_tol=1e-12,  # held to the timeout: the sampled loop's own behaviour
        impulse_timeout=0.15,
        deadbeat_fraction=beta,
    )
    dt, q, v = 1e-3, HANG.copy(), np.zeros(2)
    prev = np.r_[q, v]
    true_v = []
    for k in range(200):
        true_v.append(v[1])
        tau = pol.get_control_output(prev, k * dt)  # the state one sample old
        prev = np.r_[q, v]
        for _ in range(4):  # the plant: semi-implicit Euler, 4 substeps per sample
            v = v + dt / 4 * rob.forward_dynamics(q, v, tau)
            q = q + dt / 4 * v
    (pulse,) = pol.impulses
    assert pulse.timed_out
    late = np.max(np.abs(np.asarray(true_v[100:150]) - 1.0))
    # z² − z + β = 0: |z| = 1 at dead-beat (the error keeps oscillating), √β = 0.71 at 0.5
    assert bool(late < 1e-3) is settles
    assert bool(late > 0.1) is not settles


@pytest.mark.parametrize(
    ("option", "match"),
    [
        ({"observer": "kalmann"}, "observer must be one of"),
        ({"deadbeat_fraction": 2.0}, "deadbeat_fraction"),
        ({"torque_limit": -1.0}, "torque_limit"),
        ({"convention": "rag"}, "convention"),
    ],
)
def test_a_bad_policy_option_is_refused_before_the_controller_is_built(monkeypatch, option, match):
    # designing a swing-up on a new robot verifies its region of attraction (seconds): a
    # wrong policy option must be refused before that work, not after it
    import impctl.runners.policy as runner

    def no_build(*args, **kwargs):
        raise AssertionError("the controller was built before the policy options were checked")

    monkeypatch.setattr(runner, "scenario_controller", no_build)
    with pytest.raises(PolicyError, match=match):
        impctl.policy("pendubot_p2_swingup", **option)
