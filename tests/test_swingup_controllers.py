"""Unit tests of the swing-up building blocks (Chapters 2–3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from impctl.hybrid import ZeroTorque
from impctl.impulse import energy_jump, jump_from_active_velocities, partition
from impctl.robot import load_robot
from impctl.simulate import simulate
from impctl.swingup.energy_pumping import ImpulsivePumping
from impctl.swingup.holding import effective_inertia, holding_torque
from impctl.swingup.rest_to_rest import (
    braking_energy_change,
    braking_torque,
    impulse_energy_change,
    rest_to_rest_torque,
)
from impctl.swingup.staged import StagedController
from impctl.swingup.xin_kaneda import StorageGains, omega_equilibria, singularity_margin

G = 9.81
Q = dict(q1=1.333, q2=1.33, q3=1.0, q4=1.5, q5=1.0)  # Eq. (3.4) with Eq. (3.32)


@pytest.fixture(scope="module")
def acrobot():
    return load_robot("acrobot")


class _Hold:
    phase = "hold"

    def __init__(self, robot):
        self.robot = robot

    def torque(self, t, q, v):
        return holding_torque(self.robot, q, v)

    def guards(self):
        return []

    def on_guard(self, *a):
        return []


@pytest.mark.parametrize("name", ["acrobot", "pendubot_p2"])
def test_holding_torque_keeps_active_joint_fixed(name):
    robot = load_robot(name)
    q0 = np.array([-0.9, 0.3])
    tr = simulate(robot, _Hold(robot), q0, [0.0, 0.0], 3.0)
    k = robot.active_idx[0]
    assert np.max(np.abs(tr.v[:, k])) < 1e-8
    assert np.max(np.abs(tr.q[:, k] - q0[k])) < 1e-8
    assert np.max(np.abs(tr.v[:, robot.passive_idx[0]])) > 0.1  # the other link does swing


def test_holding_torque_equals_eq_3_6(acrobot):
    rng = np.random.default_rng(5)
    for _ in range(50):
        t1, t2 = rng.uniform(-np.pi, np.pi, 2)
        w1 = rng.uniform(-4, 4)
        C1, C2, S2, C12 = np.cos(t1), np.cos(t2), np.sin(t2), np.cos(t1 + t2)
        tau = Q["q3"] * S2 * w1**2 + G / (Q["q1"] + Q["q2"] + 2 * Q["q3"] * C2) * (
            (Q["q1"] + Q["q3"] * C2) * Q["q5"] * C12 - (Q["q2"] + Q["q3"] * C2) * Q["q4"] * C1
        )
        got = holding_torque(acrobot, np.array([t1, t2]), np.array([w1, 0.0]))[0]
        assert got == pytest.approx(tau, rel=1e-9, abs=1e-9)
        # braking torque (3.12) at rest equals the holding torque (Sec. 3.2.3)
        assert braking_torque(acrobot, np.array([t1, t2]), np.array([w1, 0.0]), 1e4) == (
            pytest.approx(tau, rel=1e-9, abs=1e-9)
        )


def test_impulse_energy_jump_equals_eq_3_23_and_3_25(acrobot):
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 2)
        vm = rng.uniform(-5, 5, 2)
        vdes = rng.uniform(-8, 8)
        C2 = np.cos(q[1])
        fac = (Q["q1"] * Q["q2"] - Q["q3"] ** 2 * C2**2) / (Q["q1"] + Q["q2"] + 2 * Q["q3"] * C2)
        assert effective_inertia(acrobot, q) == pytest.approx(fac, rel=1e-9)
        part = partition(acrobot.mass_matrix(q), acrobot.passive_idx, acrobot.active_idx)
        vp = jump_from_active_velocities(part, vm, [vdes])
        dE = energy_jump(part.M, vm, vp)
        assert dE == pytest.approx(0.5 * fac * (vdes**2 - vm[1] ** 2), rel=1e-9, abs=1e-12)
        assert impulse_energy_change(acrobot, q, vm[1], vdes) == pytest.approx(
            dE, rel=1e-9, abs=1e-12
        )
        vb = jump_from_active_velocities(part, vm, [0.0])
        assert braking_energy_change(acrobot, q, vm[1]) == pytest.approx(
            energy_jump(part.M, vm, vb), rel=1e-9, abs=1e-12
        )
        # Eq. (3.19): passive velocity after the impulse
        t1p = vm[0] - (Q["q2"] + Q["q3"] * C2) / (Q["q1"] + Q["q2"] + 2 * Q["q3"] * C2) * (
            vdes - vm[1]
        )
        assert vp[0] == pytest.approx(t1p, rel=1e-9, abs=1e-12)


def test_rest_to_rest_torque_is_k2_times_acceleration(acrobot):
    """Eq. (3.31) realises τ_c = k2 θ̈2 (3.27)."""
    rng = np.random.default_rng(9)
    for _ in range(20):
        q, v = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        k2 = rng.uniform(0.05, 3.0)
        if abs(k2 - effective_inertia(acrobot, q)) < 1e-2:
            continue
        tau = rest_to_rest_torque(acrobot, q, v, k2)
        acc = acrobot.forward_dynamics(q, v, acrobot.S @ [tau])[1]
        assert tau == pytest.approx(k2 * acc, rel=1e-8)


def test_free_elbow_never_reaches_gamma_60deg_after_first_impulse(acrobot):
    """With τ = 0 between impulses the seed's B settings stall (evidence for 'pumping_torque')."""
    q0 = np.array([-np.pi / 2, 0.0])
    part = partition(acrobot.mass_matrix(q0), acrobot.passive_idx, acrobot.active_idx)
    v0 = jump_from_active_velocities(part, [0.0, 0.0], [3.0])
    tr = simulate(acrobot, ZeroTorque(1), q0, v0, 8.0)
    assert np.degrees(np.max(np.abs(tr.q[:, 1]))) < 30.0 < 60.0
    pump = ImpulsivePumping(acrobot, 49.05, 2.5, math.radians(60), 3.0, between="zero")
    ctrl = StagedController([pump])
    ctrl.start(0.0, q0, np.zeros(2))
    tr2 = simulate(acrobot, ctrl, q0, [0.0, 0.0], 8.0)
    assert len(tr2.events) == 1  # only the first impulse


def test_omega_satisfies_appendix_a1(acrobot):
    """The numerically found undesired equilibria satisfy Eq. (A.1) (E_des = 49.05 J)."""
    g = StorageGains(61.2, 35.8, 1.0, 66.3)
    om = omega_equilibria(acrobot, g, 49.05)
    assert any(np.allclose(o, [-np.pi / 2, 0.0], atol=1e-7) for o in om)
    folded = [o for o in om if abs(o[1]) > 1e-3]
    assert len(folded) == 2
    for o in folded:
        t2 = o[1]
        r = math.sqrt(Q["q4"] ** 2 + Q["q5"] ** 2 + 2 * Q["q4"] * Q["q5"] * math.cos(t2))
        lhs = g.kp * t2 / (G**2 * Q["q4"] * Q["q5"])
        rhs = math.sin(t2) / (G * r) * (G * r + 0.5 * 49.05)
        assert lhs == pytest.approx(rhs, rel=1e-8)


def test_printed_eq_3_40_fails_but_law_is_never_singular(acrobot):
    sm = singularity_margin(acrobot, StorageGains(61.2, 35.8, 1.0, 66.3), 49.05, n=61)
    assert sm["kd_min_b"] == pytest.approx(30.71, abs=0.01)
    assert not sm["printed_holds"]
    assert sm["exact_holds"]


def test_pumping_pumps_again_when_entered_again_below_its_target(acrobot):
    """A stage that finished (E ≥ E_des) and is entered again below the target is not done."""
    pump = ImpulsivePumping(acrobot, 5.0, 2.5, math.radians(60), 3.0, between="feedback")
    hanging, rest = np.array([-math.pi / 2, 0.0]), np.zeros(2)
    up = np.array([math.pi / 2, 0.0])
    assert acrobot.energy(up, rest) >= 5.0 > acrobot.energy(hanging, rest)
    pump.enter(0.0, up, rest)
    assert pump.done
    pump.enter(1.0, hanging, rest)
    assert not pump.done
    assert [g.name for g in pump.guards()] == ["first"]  # kicks again from rest
    # between impulses it holds (no stale velocity set-point from the earlier entry)
    np.testing.assert_allclose(
        pump.torque(1.0, hanging, rest), holding_torque(acrobot, hanging, rest)
    )
