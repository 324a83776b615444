"""Chapter 6 building blocks: interchange, braking impulses and torques, symmetric gait, LQR."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from impctl.errors import ImpctlError
from impctl.impulse import jump_from_active_velocities, partition
from impctl.linear import linearize
from impctl.robot import load_robot
from impctl.simulate import integrate_flow
from impctl.swb.controller import (
    INTERCHANGE_P,
    design_upright_lqr,
    interchange,
    output_acceleration_torque,
    swing_leg_braking_torque,
    swing_leg_braking_torque_closed_form,
    swing_leg_braking_velocity,
    torso_braking_torque,
    torso_braking_velocity,
)
from impctl.swb.symmetric_gait import (
    OUTPUT_MATRIX,
    SymmetricGaitGains,
    gait_output_rates,
    gait_outputs,
    generalized_force_from_seed,
    reduced_dynamics,
    symmetric_gait_torque,
)

DEG = np.pi / 180
BETA = 22.5 * DEG  # Table 6.1


@pytest.fixture(scope="module")
def robots():
    return {n: load_robot(n) for n in ("swb_ch6", "swb_ch6_swapped")}


def _random_state(rng):
    q = np.array(
        [
            rng.uniform(-BETA / 2, BETA / 2),
            np.pi + rng.uniform(-0.4, 0.4),
            rng.uniform(-2 * BETA, 2 * BETA),
        ]
    )
    return q, rng.normal(0.0, 1.5, 3)


def _acc(robot, q, v, tau):
    gen = np.zeros(robot.nv)
    gen[robot.active_idx] = tau
    return robot.forward_dynamics(q, v, gen)


# ---------------------------------------------------------------- leg interchange (6.7-6.8)
def test_interchange_is_an_involution():
    assert np.array_equal(INTERCHANGE_P @ INTERCHANGE_P, np.eye(3))
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, v = rng.normal(size=3), rng.normal(size=3)
        q2, v2 = interchange(*interchange(q, v))
        assert np.allclose(q2, q, atol=1e-15) and np.allclose(v2, v, atol=1e-15)
    # symmetric gait at the stance bound: (β/2, φ, −β) -> (−β/2, φ + β, β), Fig. 6.2
    qn, _ = interchange([BETA / 2, np.pi, -BETA], np.zeros(3))
    assert np.allclose(qn, [-BETA / 2, np.pi + BETA, BETA])


def test_interchange_is_a_relabelling_of_the_same_body(robots):
    """P q on the swapped robot puts every link where it was (up to the hip translation)."""
    old, new = robots["swb_ch6"], robots["swb_ch6_swapped"]
    rng = np.random.default_rng(2)
    for _ in range(20):
        q, _ = _random_state(rng)
        qn, _ = interchange(q, np.zeros(3))
        for a, b in (
            ("stance_leg", "swing_leg"),
            ("swing_leg", "stance_leg"),
            ("torso_link", "torso_link"),
        ):
            Ra = old.frame_placement(q, a).rotation
            Rb = new.frame_placement(qn, b).rotation
            assert np.allclose(Ra, Rb, atol=1e-12)
        # the same masses in the same places: potential energy and the COM height agree
        assert new.potential_energy(qn) == pytest.approx(old.potential_energy(q), abs=1e-10)
        assert new.com(qn)[2] == pytest.approx(old.com(q)[2], abs=1e-12)


def test_interchange_conserves_energy_only_with_the_swing_leg_at_rest(robots):
    """With ψ̇ = 0 the hip velocity −Rθ̇ is continuous (no ground impulse, Sec. 6.4 step 2b)."""
    old, new = robots["swb_ch6"], robots["swb_ch6_swapped"]
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, v = _random_state(rng)
        v[2] = 0.0
        qn, vn = interchange(q, v)
        assert new.energy(qn, vn) == pytest.approx(old.energy(q, v), rel=1e-12, abs=1e-12)
    q, v = _random_state(rng)
    v[2] = 1.0
    qn, vn = interchange(q, v)
    assert abs(new.kinetic_energy(qn, vn) - old.kinetic_energy(q, v)) > 1e-3


# ---------------------------------------------------------------- braking impulses (6.25-6.29)
def test_swing_leg_braking_keeps_passive_momentum(robots):
    rng = np.random.default_rng(4)
    for robot in robots.values():
        for _ in range(30):
            q, v = _random_state(rng)
            M = robot.mass_matrix_seed(q)
            vp = swing_leg_braking_velocity(M, v)
            assert vp[2] == 0.0 and vp[0] == v[0]  # ψ̇⁺ = 0, θ̇⁺ = θ̇⁻ (Sec. 6.3.1)
            assert M[0] @ vp == pytest.approx(M[0] @ v, rel=1e-12, abs=1e-12)  # Eq. (6.25)
            part = partition(M, robot.passive_idx, robot.active_idx)
            assert np.allclose(jump_from_active_velocities(part, v, vp[1:]), vp, atol=1e-12)
            imp = M @ (vp - v)  # (0, I2, I3), Eqs. (6.24), (6.26)-(6.27)
            assert abs(imp[0]) <= 1e-12 * (1 + np.abs(imp).max())


def test_torso_braking_keeps_passive_momentum(robots):
    rng = np.random.default_rng(5)
    for robot in robots.values():
        for _ in range(30):
            q, v = _random_state(rng)
            M = robot.mass_matrix_seed(q)
            vp = torso_braking_velocity(M, v)
            assert vp[0] + vp[1] == pytest.approx(0.0, abs=1e-14)  # α̇⁺ = 0
            assert vp[2] == pytest.approx(-2 * vp[0], abs=1e-14)  # ψ̇⁺ = −2θ̇⁺
            assert M[0] @ vp == pytest.approx(M[0] @ v, rel=1e-12, abs=1e-12)  # Eq. (6.25)


# ---------------------------------------------------------------- high-gain torques (6.17-6.21)
def test_swing_leg_braking_torque_matches_eq_6_20_and_gives_eq_6_17(robots):
    rng = np.random.default_rng(6)
    k1 = 50.0
    for robot in robots.values():
        for _ in range(30):
            q, v = _random_state(rng)
            M, h, G = robot.mass_matrix_seed(q), robot.bias_seed(q, v), robot.gravity_seed(q)
            tau = swing_leg_braking_torque(M, h, v, k1)
            tau_cf = swing_leg_braking_torque_closed_form(M, h - G, G, v, k1)
            assert np.allclose(tau, tau_cf, rtol=1e-9, atol=1e-9)
            a = _acc(robot, q, v, generalized_force_from_seed(robot, tau))
            assert a[0] == pytest.approx(0.0, abs=1e-9)  # θ̈ = 0
            assert a[2] == pytest.approx(-k1 * v[2], rel=1e-9, abs=1e-9)  # ψ̈ = −k1 ψ̇


def test_torso_braking_torque_gives_corrected_eq_6_21(robots):
    rng = np.random.default_rng(7)
    k2, k3 = 40.0, 60.0
    robot = robots["swb_ch6"]
    for _ in range(30):
        q, v = _random_state(rng)
        M, h = robot.mass_matrix_seed(q), robot.bias_seed(q, v)
        tau = torso_braking_torque(M, h, v, k2, k3)
        a = _acc(robot, q, v, generalized_force_from_seed(robot, tau))
        y = OUTPUT_MATRIX @ v
        assert a[0] + a[1] == pytest.approx(-k2 * y[0], rel=1e-9, abs=1e-9)
        assert 2 * a[0] + a[2] == pytest.approx(-k3 * y[1], rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("which", ["swing", "torso"])
def test_high_gain_braking_converges_to_the_ideal_jump(robots, which):
    """Eqs. (6.20)/(6.21) with k → ∞ realise the jumps (6.28)/(6.29): error O(1/k)."""
    robot = robots["swb_ch6"]
    q0 = np.array([0.15, np.pi - 0.1, -0.25])
    v0 = np.array([0.8, -0.6, -1.7])
    M0 = robot.mass_matrix_seed(q0)
    ideal = (
        swing_leg_braking_velocity(M0, v0) if which == "swing" else torso_braking_velocity(M0, v0)
    )
    errs = []
    for k in (1e2, 1e3, 1e4):

        def torque(t, q, v, k=k):
            M, h = robot.mass_matrix_seed(q), robot.bias_seed(q, v)
            tau = (
                swing_leg_braking_torque(M, h, v, k)
                if which == "swing"
                else torso_braking_torque(M, h, v, k, k)
            )
            return generalized_force_from_seed(robot, tau)

        _, v1 = integrate_flow(robot, torque, q0, v0, np.log(1e8) / k)
        errs.append(float(np.linalg.norm(v1 - ideal)))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-2 * np.linalg.norm(v0)
    rate = np.log10(errs[1] / errs[2])
    assert rate > 0.8  # first order in 1/k


# ---------------------------------------------------------------- symmetric gait (6.9-6.16)
def test_feedback_linearisation_gives_eq_6_16(robots):
    rng = np.random.default_rng(8)
    gains = SymmetricGaitGains(kp=(90.0, 110.0), kd=(19.0, 21.0))
    for robot in robots.values():
        for _ in range(30):
            q, v = _random_state(rng)
            alpha_des = rng.choice([-5.0, 5.0]) * DEG
            M, h = robot.mass_matrix_seed(q), robot.bias_seed(q, v)
            tau = symmetric_gait_torque(M, h, q, v, alpha_des, gains)
            a = _acc(robot, q, v, generalized_force_from_seed(robot, tau))
            y, yd = gait_outputs(q, alpha_des), gait_output_rates(v)
            want = -(np.array(gains.kd) * yd + np.array(gains.kp) * y)
            assert np.allclose(OUTPUT_MATRIX @ a, want, rtol=1e-9, atol=1e-9)
            # the seed's reduced route (6.12)-(6.15) equals the direct output inversion
            assert np.allclose(
                tau, output_acceleration_torque(M, h, OUTPUT_MATRIX, want), rtol=1e-9, atol=1e-9
            )
            # the θ-row of (6.12) carries no torque: θ̈ from it matches the dynamics
            _, _, row = reduced_dynamics(M, h)
            yddot = OUTPUT_MATRIX @ a
            assert a[0] == pytest.approx(
                -(row[1] * yddot[0] + row[2] * yddot[1] + row[3]) / row[0], rel=1e-9, abs=1e-9
            )


def test_feedback_linearisation_keeps_the_symmetric_gait(robots):
    """On the constraint manifold (6.4) the outputs stay zero; off it they follow (6.16)."""
    robot = robots["swb_ch6"]
    gains = SymmetricGaitGains()
    alpha_des = -5 * DEG

    def torque(t, q, v):
        M, h = robot.mass_matrix_seed(q), robot.bias_seed(q, v)
        return generalized_force_from_seed(
            robot, symmetric_gait_torque(M, h, q, v, alpha_des, gains)
        )

    th, thd = 0.05, 0.3
    q0 = np.array([th, np.pi + alpha_des - th, -2 * th])
    v0 = np.array([thd, -thd, -2 * thd])
    for t1 in (0.25, 0.5):
        q1, v1 = integrate_flow(robot, torque, q0, v0, t1)
        assert np.max(np.abs(gait_outputs(q1, alpha_des))) < 1e-8
        assert np.max(np.abs(gait_output_rates(v1))) < 1e-8
    # off the manifold: critically damped (kp = 100, kd = 20): y(t) = (y0 + (ẏ0 + 10 y0) t) e^{−10t}
    q0b = q0 + np.array([0.0, 0.03, -0.02])
    y0 = gait_outputs(q0b, alpha_des)
    yd0 = gait_output_rates(v0)
    t1 = 0.3
    q1, _ = integrate_flow(robot, torque, q0b, v0, t1)
    want = (y0 + (yd0 + 10 * y0) * t1) * np.exp(-10 * t1)
    assert np.allclose(gait_outputs(q1, alpha_des), want, atol=1e-8)


def test_torso_lean_sets_the_sign_of_theta_acceleration(robots):
    """Sec. 6.2.2: on the symmetric gait at rest, θ̈ has the sign of α_des (checked at θ = 0)."""
    for robot in robots.values():
        for alpha_des in (-5 * DEG, 5 * DEG, -2 * DEG, 2 * DEG):
            q = np.array([0.0, np.pi + alpha_des, 0.0])
            v = np.zeros(3)
            M, h = robot.mass_matrix_seed(q), robot.bias_seed(q, v)
            tau = symmetric_gait_torque(M, h, q, v, alpha_des, SymmetricGaitGains())
            a = _acc(robot, q, v, generalized_force_from_seed(robot, tau))
            assert np.sign(a[0]) == np.sign(alpha_des)


def test_bad_gains_raise():
    with pytest.raises(ImpctlError, match="positive"):
        SymmetricGaitGains(kp=(100.0, -1.0))


# ---------------------------------------------------------------- LQR and V0 (step 1)
def test_upright_lqr_and_capture_level(robots):
    eta, alpha_des = BETA / 3, -5 * DEG
    for robot in robots.values():
        lqr = design_upright_lqr(robot, np.eye(6), np.eye(2), eta, alpha_des)
        A, B = linearize(robot, lqr.q_eq, np.zeros(2))
        res = A.T @ lqr.S + lqr.S @ A - lqr.S @ B @ B.T @ lqr.S + np.eye(6)
        assert np.max(np.abs(res)) < 1e-8
        assert np.all(np.linalg.eigvals(A - B @ lqr.K).real < 0)
        assert np.all(scipy.linalg.eigvalsh(lqr.S) > 0)
        X0q = np.array([eta, np.pi + alpha_des - eta, -2 * eta])  # X0 of step 1(d)
        assert lqr.value(X0q, np.zeros(3)) == pytest.approx(lqr.V0, rel=1e-12)
        assert lqr.V0 > 0.0
