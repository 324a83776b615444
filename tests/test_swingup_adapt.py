"""Energy identification and the apex rule (impctl.swingup.adapt) on perturbed plants."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest

import impctl
from impctl.errors import AdaptationError, ScenarioError
from impctl.loop import run_loop
from impctl.robot import load_robot
from impctl.runners.robustness import _plant
from impctl.runners.swingup import build_swingup
from impctl.swingup.adapt import EnergyAdaptation
from impctl.swingup.identify import EnergyIdentifier, IdentifiedModel, nominal_energy_parameters

Q_UP = np.array([np.pi / 2, 0.0])


def _perturbed(robot, seed: int):
    with tempfile.TemporaryDirectory() as tmp:
        return _plant(robot, np.random.default_rng(seed), Path(tmp), 0.05)


@pytest.mark.parametrize("name", ["acrobot", "pendubot_p2"])
def test_identified_model_with_nominal_parameters_is_pinocchios(name):
    """p_n fitted to the energy fixes M (Eq. 3.3), h and G: they equal CRBA/RNEA's."""
    robot = load_robot(name)
    p, resid = nominal_energy_parameters(robot)
    assert resid < 1e-9
    model = IdentifiedModel(robot, p)
    rng = np.random.default_rng(7)
    for _ in range(25):
        q, v = rng.uniform(-4.0, 4.0, 2), rng.uniform(-6.0, 6.0, 2)
        assert np.allclose(model.mass_matrix(q), robot.mass_matrix(q), atol=1e-10)
        assert np.allclose(model.bias(q, v), robot.bias(q, v), atol=1e-9)
        assert np.allclose(model.gravity(q), robot.gravity(q), atol=1e-9)
        assert abs(model.energy(q, v) - robot.energy(q, v)) < 1e-9
        tau = np.array([0.0, 1.3]) if name == "acrobot" else np.array([1.3, 0.0])
        assert np.allclose(
            model.forward_dynamics(q, v, tau), robot.forward_dynamics(q, v, tau), atol=1e-8
        )
    # the upright energy of Eq. (3.32): 2 (q4 + q5) g = 49.05 J for the Acrobot
    if name == "acrobot":
        assert abs(model.energy(Q_UP, np.zeros(2)) - 49.05) < 1e-9


def test_energy_identification_needs_a_planar_two_revolute_chain():
    with pytest.raises(AdaptationError, match="planar two-revolute"):
        nominal_energy_parameters(load_robot("ball_beam"))


def test_identifier_recovers_the_plants_parameters_from_noisy_samples():
    """Least squares on φ(x_k)ᵀ p + c = W_k finds the perturbed plant's p, not the model's."""
    robot = load_robot("acrobot")
    plant = _perturbed(robot, 2)
    p_n, _ = nominal_energy_parameters(robot)
    p_true, _ = nominal_energy_parameters(plant)
    ident = EnergyIdentifier(p_n)

    class _Chirp:  # an excitation: elbow torque sweeping in frequency, then free
        def get_control_output(self, x, t):
            return np.array([0.0, 6.0 * np.sin(2.0 * t + 1.5 * t * t)]) if t < 2.0 else np.zeros(2)

    res = run_loop(plant, _Chirp(), [-np.pi / 2 + 0.3, 0.0], [0.0, 0.0], 3.0, control_period=1e-3)
    noise = np.random.default_rng(5)
    for k in range(len(res.t)):
        q = res.q[k] + noise.normal(0.0, 0.002, 2)
        ident.update(res.t[k], q, res.v[k], res.tau[k - 1] if k else None)
    ident.p = np.linalg.solve(ident._A, ident._b)[:8]
    model = IdentifiedModel(robot, ident.p)
    rng = np.random.default_rng(3)
    err_hat = err_nom = 0.0
    for _ in range(50):
        q, v = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3.0, 3.0, 2)
        err_hat = max(err_hat, abs(model.energy(q, v) - plant.energy(q, v)))
        err_nom = max(err_nom, abs(robot.energy(q, v) - plant.energy(q, v)))
    assert err_nom > 1.0  # [J] the model's energy is off by joules on this plant
    assert err_hat < 0.05 * err_nom
    assert (
        np.max(np.abs(ident.p - p_true)[[0, 1, 2, 4, 6]] / np.abs(p_true[[0, 1, 2, 4, 6]])) < 0.01
    )


class _Stage:
    phase = "storage"

    def __init__(self) -> None:
        self.E_des = 0.0
        self.done = False


class _Staged:
    def __init__(self) -> None:
        self.stages = [_Stage()]
        self.phase = "storage"


def test_apex_rule_acts_only_on_stalled_swings_near_the_upright():
    """E_target ← E_target + κ d at a passive apex when d stalled and |d| < d_max (doc)."""
    robot = load_robot("acrobot")
    staged = _Staged()
    ad = EnergyAdaptation(staged, staged, robot, mode="apex")
    assert staged.stages[0].E_des == pytest.approx(49.05)

    sign = [1.0]

    def apex(t: float, q1: float) -> None:  # θ̇1 changed sign since the previous sample
        sign[0] = -sign[0]
        ad.observe(t, np.array([q1, 0.0]), np.array([sign[0] * 1e-3, 0.0]), None)

    apex(-1.0, -1.0)  # first sample: nothing to compare with

    deficit = 49.05 - robot.energy(np.array([1.2, 0.0]), np.zeros(2))
    apex(0.0, -0.3)  # pumping: deficit of tens of joules, ignored
    apex(1.0, 1.2)  # first near-top apex: no previous one to compare
    assert ad.offset == 0.0
    apex(2.0, 1.2)  # same deficit again: stalled, applied
    assert ad.offset == pytest.approx(deficit, rel=1e-3)
    assert staged.stages[0].E_des == pytest.approx(49.05 + ad.offset)
    apex(2.1, 1.2)  # 0.1 s later: chatter, not a swing
    assert len(ad.apexes) == 3
    staged.phase = "pumping"
    apex(3.0, 1.2)
    apex(4.0, 1.2)  # not a coasting phase: recorded, never applied
    assert ad.offset == pytest.approx(deficit, rel=1e-3)
    assert [a[2] for a in ad.apexes] == [False, False, True, False, False]


def test_adapt_option_is_checked():
    with pytest.raises(ScenarioError, match="adapt"):
        build_swingup("acrobot_xin_kaneda", adapt="sometimes")


def test_xin_kaneda_adaptive_policy_is_independent_of_angle_wrapping():
    """Wrapping the samples changes the adaptive policy's torques no more than rounding does.

    The policy unwraps samples (q_w + 2πn, exact up to rounding); the identification then
    integrates the policy's own torques into W, so open loop (samples of a raw run replayed)
    a rounding difference feeds back through p̂. The floor: the same replay with every angle
    moved by ±1e-14 rad (rounding of q + 2πn for |n| ≤ 10). The elbow passes ±π here.
    """
    raw = impctl.policy("acrobot_xin_kaneda", adapt="identify+apex")
    res = run_loop(raw.robot, raw, [-1.4, 2.9], [0.0, 10.0], 1.0, control_period=2e-3)
    assert np.max(np.abs(res.q[:, 1])) > np.pi
    rng = np.random.default_rng(0)

    def replay(shift) -> np.ndarray:
        pol = impctl.policy("acrobot_xin_kaneda", adapt="identify+apex")
        out = [
            pol.get_control_output(np.concatenate([shift(q), v]), t)
            for t, q, v in zip(res.t, res.q, res.v)
        ]
        return np.array(out[:-1])  # the loop applies no torque after its last sample

    wrapped = replay(lambda q: (q + np.pi) % (2 * np.pi) - np.pi)
    rounded = replay(lambda q: q + 1e-14 * rng.choice([-1.0, 1.0], 2))
    d_wrap = np.max(np.abs(wrapped - res.tau[:-1]))
    d_round = np.max(np.abs(rounded - res.tau[:-1]))
    assert d_wrap <= 10.0 * d_round + 1e-12
    assert d_wrap < 1e-6 * np.max(np.abs(res.tau))


def _plant_apex_deficits(mode: str, seed: int, t_end: float) -> list[float]:
    """E_up − E at the passive apexes after 3 s, both the perturbed plant's (capture off)."""
    rng = np.random.default_rng(seed)
    # capture off: the seed's switch (the sampled-loop default, the ROA hand-over, would capture)
    pol = impctl.policy("acrobot_xin_kaneda", adapt=mode, capture_eps=1e-9, handover="seed")
    with tempfile.TemporaryDirectory() as tmp:
        plant = _plant(pol.robot, rng, Path(tmp), 0.05)
    res = run_loop(
        plant, pol, [-1.4, 0.0], [0.0, 0.0], t_end, control_period=1e-3, angle_noise=0.002, rng=rng
    )
    e_up = plant.energy(Q_UP, np.zeros(2))
    vp = res.v[:, 0]
    idx = np.where(np.sign(vp[1:]) != np.sign(vp[:-1]))[0] + 1
    return [e_up - plant.energy(res.q[i], res.v[i]) for i in idx if res.t[i] > 3.0]


@pytest.mark.slow
def test_apex_rule_brings_the_real_orbit_to_the_upright_where_the_fixed_target_stalls():
    """Plant seed 2 (E_up = 46.37 J, model 49.05 J), 1 ms ZOH, σ = 0.002 rad, capture off.

    With the identified energy but a fixed target, the storage-function law (3.38) stalls
    ~1.3 J short of the plant's upright and creeps (still > 0.5 J after 30 s); the apex rule
    raises the target until the real apex is within 0.15 J of the upright.
    """
    fixed = _plant_apex_deficits("identify", 2, 30.0)
    adaptive = _plant_apex_deficits("identify+apex", 2, 30.0)
    assert len(fixed) >= 5 and min(fixed) > 0.5
    assert fixed[0] > 1.0 and adaptive[0] == pytest.approx(fixed[0], abs=1e-6)  # same plant
    assert min(abs(d) for d in adaptive) < 0.15
