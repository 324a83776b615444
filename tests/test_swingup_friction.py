"""Joint friction in the swing-up laws, its online identification, and the pumping levers.

Closed-form and invariant checks on RealAIGym's design C.1 (the Acrobot of its leaderboards):
the energy balance of a plant with friction, friction compensation of the holding and
rest-to-rest laws, identification of b and c from the integrated energy balance, the pumping's
velocity feedback between impulses, the deficit-sized last impulse, and the held coast's
friction loss added to the energy target.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import impctl
from impctl.angles import wrap_angle_positive
from impctl.errors import ImpctlError
from impctl.robot.double_pendulum import double_pendulum_robot
from impctl.state_observer import StateObserver
from impctl.swingup.energy_pumping import ImpulsivePumping
from impctl.swingup.friction import (
    FrictionModel,
    JointFriction,
    coast_dissipation,
    smooth_sign,
    urdf_friction,
    with_friction,
)
from impctl.swingup.holding import active_acceleration, effective_inertia, holding_torque
from impctl.swingup.identify import EnergyIdentifier, nominal_energy_parameters
from impctl.swingup.rest_to_rest import RestToRest, rest_to_rest_torque
from test_policy_api import DESIGN_C1

DT = 2e-3  # [s]
FRICTION = JointFriction(np.array([0.02, 0.01]), np.array([0.05, 0.08]))  # b [N·m·s], c [N·m]


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    return double_pendulum_robot(DESIGN_C1, "elbow", directory=tmp_path_factory.mktemp("c1"))


def _rk4(plant, x, tau, dt, n=1):
    step = StateObserver(plant, filter=False)._step  # RK4 of plant.forward_dynamics, τ held
    for _ in range(n):
        x = step(x, tau, dt / n)
    return x


def test_urdf_friction_is_read_and_realaigyms_coulomb_is_its_saturated_torque(tmp_path):
    rob = double_pendulum_robot(
        {**DESIGN_C1, "b1": 0.001, "b2": 0.002, "cf1": 0.16, "cf2": 0.12}, directory=tmp_path
    )
    fr = urdf_friction(rob)
    np.testing.assert_allclose(fr.damping, [0.001, 0.002])
    np.testing.assert_allclose(fr.coulomb, [0.08 * math.pi, 0.06 * math.pi])
    # RealAIGym's plant: F = b v + cf atan(100 v)
    v = np.array([0.37, -2.0])
    np.testing.assert_allclose(fr.torque(v), [0.001, 0.002] * v + [0.16, 0.12] * np.arctan(100 * v))
    assert isinstance(with_friction(rob), FrictionModel)
    plain = double_pendulum_robot(DESIGN_C1, directory=tmp_path / "plain")
    assert with_friction(plain) is plain  # no friction in the URDF: the robot itself
    with pytest.raises(ImpctlError, match="one length"):
        JointFriction(np.zeros(2), np.zeros(3))


def test_energy_balance_on_a_plant_with_friction(robot):
    """Ė = v_a τ − vᵀ F(v): the actuator's work minus the dissipation (central differences)."""
    plant = FrictionModel(robot, FRICTION)
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = np.concatenate([rng.uniform(-np.pi, np.pi, 2), rng.uniform(-4.0, 4.0, 2)])
        tau = np.array([0.0, rng.uniform(-3.0, 3.0)])
        h = 1e-5
        xp, xm = _rk4(plant, x, tau, h), _rk4(plant, x, tau, -h)
        e_dot = (robot.energy(xp[:2], xp[2:]) - robot.energy(xm[:2], xm[2:])) / (2 * h)
        v = x[2:]
        assert e_dot == pytest.approx(v @ tau - FRICTION.power(v), rel=1e-5, abs=1e-7)
        # the frictionless balance misses exactly the dissipation
        assert abs(e_dot - v @ tau) > 0.5 * FRICTION.power(v)


def test_friction_compensation_keeps_the_laws_on_a_plant_with_friction(robot):
    """On the frictional plant the friction-aware laws hold: v̇_a = 0, τ_c = k2 v̇_a (3.27);
    the frictionless ones are off by the friction they ignore."""
    plant = FrictionModel(robot, FRICTION)
    q, v = np.array([-1.2, 0.4]), np.array([1.5, -2.5])
    k = int(robot.active_idx[0])
    for model, exact in ((plant, True), (robot, False)):
        tau = holding_torque(model, q, v)
        acc = float(active_acceleration(plant, q, v, tau)[0])
        assert (abs(acc) < 1e-9) == exact
        k2 = 2.0 * effective_inertia(robot, q)
        tc = rest_to_rest_torque(model, q, v, k2)
        va_dot = float(plant.forward_dynamics(q, v, robot.S @ [tc])[k])
        assert (abs(tc - k2 * va_dot) < 1e-9) == exact


def test_identifier_recovers_damping_and_coulomb_friction(robot):
    """b and c enter the integrated energy balance linearly: found from the samples."""
    plant = FrictionModel(robot, FRICTION)
    p_n, _ = nominal_energy_parameters(robot)
    zero = JointFriction(np.zeros(2), np.zeros(2))
    ident = EnergyIdentifier(p_n, prior_rel=1e-6, friction=zero)
    x = np.array([-np.pi / 2 + 0.8, 0.0, 0.0, 0.0])
    tau_prev = None
    for k in range(1000):  # 2 s, an elbow chirp
        t = k * DT
        ident.update(t, x[:2], x[2:], tau_prev)
        tau = np.array([0.0, 2.0 * math.sin(4.0 * t + 2.0 * t * t)])
        x = _rk4(plant, x, tau, DT, n=2)
        tau_prev = tau
    assert ident.friction is not None
    np.testing.assert_allclose(ident.friction.damping, FRICTION.damping, atol=2e-3)
    np.testing.assert_allclose(ident.friction.coulomb, FRICTION.coulomb, atol=5e-3)


def _coast(robot, plant, between):
    """The pumping stage's first impulse (ideal), then its torque on ``plant`` for 1 s."""
    pump = ImpulsivePumping(robot, 7.65, 2.5, math.radians(60.0), 3.0, between=between)
    q, v = np.array([-np.pi / 2, 0.0]), np.zeros(2)
    pump.enter(0.0, q, v)
    pump.on_guard("first", 0.0, q, v)
    x = np.array([-np.pi / 2, 0.0, 0.0, 3.0])  # the impulse: v_a = 3 rad/s, passive at rest
    peak = 0.0
    for _ in range(500):
        tau = robot.S @ pump.torque(0.0, x[:2], x[2:])
        x = _rk4(plant, x, tau, DT)
        peak = max(peak, float(x[1]))
    return peak


def test_pumping_velocity_feedback_reaches_gamma_where_the_model_hold_stalls(robot):
    """Coulomb friction of 0.08 N·m on the elbow stops it short of γ = 60° under "hold"."""
    plant = FrictionModel(robot, JointFriction(np.zeros(2), np.array([0.0, 0.08])))
    gamma = math.radians(60.0)
    assert _coast(robot, plant, "hold") < gamma
    assert _coast(robot, plant, "feedback") > gamma
    assert _coast(robot, robot, "feedback") > gamma  # and as "hold" on the exact model
    with pytest.raises(ImpctlError, match="between"):
        ImpulsivePumping(robot, 7.65, 2.5, 1.0, 3.0, between="pid")


def test_deficit_sized_impulse_ends_at_the_target_energy_eq_3_23(robot):
    """Capped: ½ m (v⁺² − v⁻²) = E_des − E; otherwise −λ v⁻ as printed; done after the cap."""
    E_des = 7.65
    q, v = np.array([-1.3, math.radians(60.0)]), np.array([-2.0, 15.0])
    m = effective_inertia(robot, q)
    for size, capped in (("lambda", False), ("deficit", True)):
        pump = ImpulsivePumping(robot, E_des, 2.5, math.radians(60.0), 3.0, size=size)
        pump.enter(0.0, q, v)
        (r,) = pump.on_guard("upper", 0.0, q, v)
        v_plus = float(np.asarray(r.v_active)[0])
        if capped:
            gain = 0.5 * m * (v_plus**2 - v[1] ** 2)
            assert gain == pytest.approx(E_des - robot.energy(q, v), rel=1e-12)
            assert -2.5 * v[1] < v_plus < 0.0
        else:
            assert v_plus == pytest.approx(-2.5 * v[1])
        pump.on_reset_done(0.0, q, v)
        assert pump.done == capped
    # far below the target the λ impulse is kept
    pump = ImpulsivePumping(robot, E_des, 2.5, 1.0, 3.0, size="deficit")
    slow = np.array([0.0, 1.0])
    (r,) = pump.on_guard("upper", 0.0, q, slow)
    assert float(np.asarray(r.v_active)[0]) == pytest.approx(-2.5)


def test_friction_options_build_policies(robot):
    pol = impctl.policy(
        "acrobot_swingup_impulsive",
        robot=robot,
        friction="identify",
        pumping_torque="feedback",
        pump_size="deficit",
        handover="seed",  # no region-of-attraction estimate (minutes) for this check
    )
    ident = pol.controller.identifier
    assert ident is not None and ident.friction is not None
    np.testing.assert_allclose(ident.friction.damping, 0.0)
    with pytest.raises(impctl.errors.ScenarioError, match="friction"):
        impctl.policy("acrobot_swingup_impulsive", robot=robot, friction="coulomb")
    assert smooth_sign(np.array([0.0]))[0] == 0.0


def _held_coast(robot, plant, q0, E0, direction, dt=5e-4):
    """The passive link coasting with the active joint locked (v_a = 0) on ``plant``, from q0
    with energy E0 towards its potential maximum: E − P_max where it stalls (< 0) or reaches
    the top (≥ 0) [J]. Passive row: M_pp v̇_p + h_p(q, v) + F_p(v_p) = 0."""
    p = int(robot.passive_idx[0])
    q = np.array(q0, float)
    grid = q[p] + np.linspace(-np.pi, np.pi, 1441)
    pots = [robot.energy(np.where(np.arange(2) == p, x, q), np.zeros(2)) for x in grid]
    top, p_max = float(grid[int(np.argmax(pots))]), float(max(pots))
    to_top = float(wrap_angle_positive(direction * (top - q[p])))
    v = np.zeros(2)
    v[p] = direction * math.sqrt(2 * (E0 - robot.energy(q, v)) / robot.mass_matrix(q)[p, p])

    def f(q, v):
        a = np.zeros(2)
        a[p] = -plant.bias(q, v)[p] / robot.mass_matrix(q)[p, p]
        return v.copy(), a

    start = q[p]
    while True:
        k1 = f(q, v)
        k2 = f(q + dt / 2 * k1[0], v + dt / 2 * k1[1])
        k3 = f(q + dt / 2 * k2[0], v + dt / 2 * k2[1])
        k4 = f(q + dt * k3[0], v + dt * k3[1])
        q = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        v = v + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        if direction * v[p] <= 0.0 or direction * (q[p] - start) >= to_top:
            return float(robot.energy(q, v)) - p_max


def test_target_with_the_coast_loss_reaches_the_top_where_the_upright_target_stalls(robot):
    """Held coast of the passive shoulder (b 0.02 N·m·s, c 0.05 N·m) from below the top: started
    with P_max + D (D of :func:`coast_dissipation`) it ends within 3 % of D of the top (first
    order: 1.2 % computed); started with P_max it stalls short by most of D (≈ 0.89 D: at the
    lower speed the damping takes less)."""
    plant = FrictionModel(robot, FRICTION)
    q0 = np.array([-np.pi / 2 - 0.3, 0.4])
    direction = -1  # from 0.3 rad past hanging the top is nearer going back (the shorter way)
    v0 = np.array([direction * 1.0, 0.0])
    D = coast_dissipation(plant, FRICTION, q0, v0)
    assert coast_dissipation(plant, FRICTION, q0, -v0) == D  # the path: the shorter way
    assert 0.3 < D < 1.0  # b ∫|v| dθ + c · path over about half a turn
    grid = q0[0] + np.linspace(-np.pi, np.pi, 1441)
    p_max = max(robot.energy(np.array([x, q0[1]]), np.zeros(2)) for x in grid)
    corrected = _held_coast(robot, plant, q0, p_max + D, direction)
    seed = _held_coast(robot, plant, q0, p_max, direction)
    assert abs(corrected) < 0.03 * D
    assert seed < -0.8 * D
    # in the regulation's target, only with coast_loss and a robot that carries friction
    rr = RestToRest(plant, 0.0, 0.3, p_max, 0.015, coast_loss=True)
    assert rr._target_energy(q0, v0) == pytest.approx(p_max + D, rel=1e-12)
    assert rr._target_energy(q0) == p_max  # no velocity (the hand-over's fall-back check)
    assert RestToRest(plant, 0.0, 0.3, p_max, 0.015)._target_energy(q0, v0) == p_max
    assert RestToRest(robot, 0.0, 0.3, p_max, 0.015, coast_loss=True)._target_energy(
        q0, v0
    ) == pytest.approx(p_max)
    free = JointFriction(np.zeros(2), np.zeros(2))
    assert coast_dissipation(robot, free, q0, v0) == 0.0
