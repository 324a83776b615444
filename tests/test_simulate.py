"""The hybrid simulator: conservation, time reversal, guard location, resets, the Trajectory record.

References are independent of impctl's integrator: SciPy's ``solve_ivp`` (DOP853, dense output,
its own Brent root finder for events) on the same equations of motion, and Pinocchio's energy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import BUNDLED, cached_robot
from impctl.errors import SimulationError
from impctl.hybrid import (
    ActiveVelocityTarget,
    Guard,
    SwitchRobot,
    Terminate,
    VelocityJump,
    ZeroTorque,
)
from impctl.robot import Robot
from impctl.simulate import integrate_flow, simulate

TIGHT = {"rtol": 1e-12, "atol": 1e-12}


def _initial_state(robot: Robot, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A moderately energetic state; humanoid7 starts at the seed's Eq. (5.18) state."""
    if robot.name == "humanoid7":
        return np.deg2rad([90, 10, 0, -10, 0, 0]), np.deg2rad([0, 5, 0, 0, 0, 0])
    rng = np.random.default_rng(seed)
    q0 = np.clip(rng.uniform(-1, 1, robot.nq), robot.lower_limit, robot.upper_limit)
    return q0, rng.uniform(-1, 1, robot.nv)


def _reference_rhs(robot: Robot):
    def f(t, y):
        n = robot.nq
        return np.concatenate([y[n:], robot.forward_dynamics(y[:n], y[n:], np.zeros(robot.nv))])

    return f


class _OneShot:
    """Zero torque; one guard (fn, direction) while in phase "before"; fires ``resets``."""

    def __init__(self, na, fn, direction, resets, name="g"):
        self.phase = "before"
        self.na = na
        self.fn = fn
        self.direction = direction
        self.resets = resets
        self.name = name
        self.calls: list[tuple[float, np.ndarray, np.ndarray]] = []

    def torque(self, t, q, v):
        return np.zeros(self.na)

    def guards(self):
        return [Guard(self.name, self.fn, self.direction)] if self.phase == "before" else []

    def on_guard(self, name, t, q, v):
        self.calls.append((t, q.copy(), v.copy()))
        self.phase = "after"
        return list(self.resets(t, q, v) if callable(self.resets) else self.resets)


# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", BUNDLED)
def test_free_flow_conserves_energy(name: str) -> None:
    """10 s of free flow at rtol = atol = 1e-12: relative energy drift ≤ 1e-9.

    The drift is relative to max(|E(0)|, max_t K(t)): the energy reference (zero of U) is a
    convention, so |E(0)| alone can be near zero; the peak kinetic energy is the energy exchanged.
    """
    robot = cached_robot(name)
    q0, v0 = _initial_state(robot)
    traj = simulate(robot, ZeroTorque(robot.na), q0, v0, 10.0, **TIGHT)
    assert traj.status == "finished" and traj.t[-1] == 10.0
    E = np.array([robot.energy(q, v) for q, v in zip(traj.q, traj.v)])
    K = np.array([robot.kinetic_energy(q, v) for q, v in zip(traj.q, traj.v)])
    scale = max(abs(E[0]), K.max())
    drift = np.abs(E - E[0]).max() / scale
    print(f"\n{name}: energy drift over 10 s = {drift:.2e} (scale {scale:.3g} J)")
    assert K.max() > 1e-3 * scale  # the flow actually exchanged energy
    assert drift <= 1e-9


def test_free_flow_matches_reference_integrator(acrobot: Robot) -> None:
    """impctl's flow equals a tight solve_ivp solution of the same equations at t = 2 s."""
    q0, v0 = np.array([0.3, 0.2]), np.array([0.0, 0.0])
    traj = simulate(acrobot, ZeroTorque(1), q0, v0, 2.0, **TIGHT)
    ref = solve_ivp(
        _reference_rhs(acrobot), (0, 2.0), np.r_[q0, v0], method="DOP853", rtol=1e-13, atol=1e-13
    )
    np.testing.assert_allclose(np.r_[traj.final_state], ref.y[:, -1], atol=1e-9)


# ---------------------------------------------------------------------------------------------
# Backward then forward. The error of the round trip is the integration error amplified by the
# flow's sensitivity, ~ tol * exp(λ T). Near the hanging equilibrium the Acrobot is an almost
# linear oscillator (λ ≈ 0), so 1e-8 is reachable at double precision over several periods; at
# swing-up energies it is chaotic (λ of order 1/s), and over 10 s the same test would measure
# chaos, not the integrator. For the other robots we start from rest at a random configuration
# and integrate 0.5 s, short enough for exp(λ T) to stay O(10) even near an unstable
# equilibrium, and short enough that humanoid7, falling from rest, does not reach the z-x-z
# gimbal lock at β = π (hanging upside down, about 0.9 s from β = 10°): there cond M(q) passes
# 1e5-1e9 and the round trip loses 1e-8 (measured: 2.6e-8 over 1 s, 1e-14 over 0.6 s).
def test_backward_then_forward_acrobot_small_oscillation(acrobot: Robot) -> None:
    q0 = np.array([-math.pi / 2 + 0.3, -0.2])
    v0 = np.array([0.1, -0.2])
    back = simulate(acrobot, ZeroTorque(1), q0, v0, -5.0, **TIGHT)
    assert back.t[-1] == -5.0 and np.all(np.diff(back.t) <= 0)
    qb, vb = back.final_state
    fwd = simulate(acrobot, ZeroTorque(1), qb, vb, 0.0, t0=-5.0, **TIGHT)
    err = np.linalg.norm(np.r_[fwd.final_state] - np.r_[q0, v0])
    print(f"\nacrobot backward/forward round trip over 5 s: {err:.2e}")
    assert err <= 1e-8


@pytest.mark.parametrize("name", BUNDLED)
def test_backward_then_forward_round_trip(name: str) -> None:
    robot = cached_robot(name)
    q0, _ = _initial_state(robot, seed=3)
    v0 = np.zeros(robot.nv)
    qb, vb = integrate_flow(robot, lambda t, q, v: np.zeros(robot.na), q0, v0, -0.5)
    fwd = simulate(robot, ZeroTorque(robot.na), qb, vb, 0.0, t0=-0.5, **TIGHT)
    err = np.linalg.norm(np.r_[fwd.final_state] - np.r_[q0, v0])
    assert err <= 1e-8


# ---------------------------------------------------------------------------------------------
def test_guard_location_matches_dense_output_root(acrobot: Robot) -> None:
    """A guard on q (θ1 = −π/2, link 1 passing the vertical) vs solve_ivp's event root."""
    q0, v0 = np.array([0.0, 0.3]), np.array([0.0, 0.0])

    def g(t, q, v):
        return q[0] + math.pi / 2

    ctl = ZeroTorque(1, [Guard("vertical", g, -1)])
    traj = simulate(acrobot, ctl, q0, v0, 5.0, **TIGHT)

    def ev(t, y):
        return y[0] + math.pi / 2

    ev.terminal, ev.direction = True, -1
    ref = solve_ivp(
        _reference_rhs(acrobot),
        (0, 5.0),
        np.r_[q0, v0],
        method="DOP853",
        rtol=1e-13,
        atol=1e-13,
        events=ev,
        dense_output=True,
    )
    (t_ref,) = ref.t_events[0]
    assert traj.status == "terminated"
    t_ev = traj.log[0].t
    print(f"\nguard time {t_ev:.12f} s, reference {t_ref:.12f} s, |Δt| = {abs(t_ev - t_ref):.1e}")
    assert abs(t_ev - t_ref) <= 1e-8
    assert traj.t[-1] == t_ev
    assert abs(g(t_ev, traj.q[-1], traj.v[-1])) <= 1e-8
    # the state returned is just past the crossing in the guard's direction
    assert g(t_ev, traj.q[-1], traj.v[-1]) <= 0.0
    np.testing.assert_allclose(np.r_[traj.q[-1], traj.v[-1]], ref.sol(t_ev), atol=1e-8)


@pytest.mark.parametrize("direction", [+1, -1, 0])
@pytest.mark.parametrize("t_end", [4.0, -4.0])
def test_guard_direction_honoured(acrobot: Robot, direction: int, t_end: float) -> None:
    """θ2 = 0 crossed both ways; direction ±1 picks the matching crossing, forward and backward.

    impctl's semantics (simulate.py: ``g.direction * direction``): the direction is that of g
    in *forward* time, whichever way the simulation integrates, so one guard serves forward runs
    and the backward runs of the safe-fall library alike. (hybrid.Guard's docstring says "in the
    direction of time integration", which is the opposite for backward runs: reported.) SciPy's
    ``direction`` is in integration order, hence ``direction * sign(t_end)`` for the reference.
    """
    q0, v0 = np.array([-1.2, 0.4]), np.array([0.0, 0.0])

    def g(t, q, v):
        return q[1]

    ctl = ZeroTorque(1, [Guard("elbow zero", g, direction)])
    traj = simulate(acrobot, ctl, q0, v0, t_end, **TIGHT)

    def ev(t, y):
        return y[1]

    ev.terminal, ev.direction = True, direction * math.copysign(1.0, t_end)
    ref = solve_ivp(
        _reference_rhs(acrobot),
        (0, t_end),
        np.r_[q0, v0],
        method="DOP853",
        rtol=1e-13,
        atol=1e-13,
        events=ev,
    )
    assert len(ref.t_events[0]) == 1, "the reference must see a crossing in this window"
    assert traj.status == "terminated"
    assert abs(traj.log[0].t - ref.t_events[0][0]) <= 1e-8
    if direction != 0:  # dg/dt in forward time at the crossing
        assert np.sign(traj.v[-1][1]) == direction


def test_terminate_stops(acrobot: Robot) -> None:
    ctl = _OneShot(1, lambda t, q, v: t - 0.5, +1, [Terminate("stop here")])
    traj = simulate(acrobot, ctl, [0.2, 0.1], [0.0, 0.0], 3.0)
    assert traj.status == "terminated"
    assert traj.t[-1] == pytest.approx(0.5, abs=1e-9)
    assert [e.kind for e in traj.log] == ["guard", "terminate"]
    assert traj.log[-1].label == "stop here"
    assert traj.events == []


def test_velocity_jump_is_a_disturbance(acrobot: Robot) -> None:
    """VelocityJump (dv and v_plus forms): kind "disturbance", impulse M Δv, flow continues."""
    dv = np.array([0.7, -0.4])
    vplus_abs = np.array([1.5, 2.0])

    def resets(t, q, v):
        return [VelocityJump(dv=dv, label="push"), VelocityJump(v_plus=vplus_abs, label="set")]

    ctl = _OneShot(1, lambda t, q, v: t - 0.3, +1, resets)
    traj = simulate(acrobot, ctl, [0.2, 0.1], [0.0, 0.0], 1.0, **TIGHT)
    e1, e2 = traj.events
    t_ev, q_ev, v_ev = ctl.calls[0]
    for e in (e1, e2):
        assert e.kind == "disturbance" and e.t == t_ev
        np.testing.assert_array_equal(e.q, q_ev)
        M = acrobot.mass_matrix(e.q)
        np.testing.assert_allclose(e.impulse, M @ (e.v_plus - e.v_minus), atol=1e-12)
        dE = acrobot.energy(e.q, e.v_plus) - acrobot.energy(e.q, e.v_minus)
        assert e.energy_jump == pytest.approx(dE, abs=1e-10)
    np.testing.assert_allclose(e1.v_minus, v_ev)
    np.testing.assert_allclose(e1.v_plus, v_ev + dv)
    assert e1.label == "push" and e2.label == "set"
    np.testing.assert_allclose(e2.v_minus, e1.v_plus)  # resets apply in order
    np.testing.assert_allclose(e2.v_plus, vplus_abs)
    # a disturbance, unlike an actuator impulse, acts on the passive row too
    assert abs(e1.impulse[acrobot.passive_idx[0]]) > 1e-3
    # the flow after the jump is the free flow from (q, v⁺)
    qf, vf = integrate_flow(
        acrobot,
        lambda t, q, v: np.zeros(1),
        e2.q,
        e2.v_plus,
        1.0,
        t0=t_ev,
    )
    np.testing.assert_allclose(np.r_[traj.final_state], np.r_[qf, vf], atol=1e-8)


def test_switch_robot_continues_with_other_robot(acrobot: Robot) -> None:
    """SwitchRobot: acrobot → acrobot_roa (Eq. 4.25 parameters); the new robot drives the flow."""
    other = cached_robot("acrobot_roa")
    assert other.nv == acrobot.nv

    def resets(t, q, v):
        return [SwitchRobot(other, q, -v, label="swap", data={"why": "test"})]

    ctl = _OneShot(1, lambda t, q, v: t - 0.4, +1, resets)
    traj = simulate(acrobot, ctl, [0.2, 0.1], [0.0, 0.0], 1.0, **TIGHT)
    t_ev, q_ev, v_ev = ctl.calls[0]
    k = int(np.flatnonzero(traj.t == t_ev)[0])
    assert set(traj.robot[: k + 1]) == {"acrobot"}
    assert set(traj.robot[k + 1 :]) == {"acrobot_roa"}
    np.testing.assert_allclose(traj.v[k + 1], -v_ev)
    switch = [e for e in traj.log if e.kind == "switch"]
    assert switch and switch[0].data["robot"] == "acrobot_roa" and switch[0].data["why"] == "test"
    qf, vf = integrate_flow(other, lambda t, q, v: np.zeros(1), q_ev, -v_ev, 1.0, t0=t_ev)
    np.testing.assert_allclose(np.r_[traj.final_state], np.r_[qf, vf], atol=1e-8)
    # the energy after the switch is conserved by the *new* robot's dynamics
    E = [other.energy(q, v) for q, v in zip(traj.q[k + 1 :], traj.v[k + 1 :])]
    assert np.ptp(E) <= 1e-9 * max(1.0, abs(E[0]))


def test_locked_robot_of_bundled_acrobot(acrobot: Robot) -> None:
    locked = acrobot.locked_robot({"elbow": 0.0})
    assert locked.nv == 1
    # the locked model's energy equals the full one at the locked configuration
    q = np.array([0.4])
    assert locked.energy(q, [0.3]) == pytest.approx(acrobot.energy([0.4, 0.0], [0.3, 0.0]))


def test_switch_to_locked_robot(tmp_urdf, acrobot_urdf_text) -> None:
    """A SwitchRobot that changes nq is refused with a SimulationError (lock joints by holding
    torque in the same coordinates instead, as the safe-fall planner does)."""
    from impctl.robot import load_robot

    # the bundled sidecar cannot be locked (see test above), so use the bare URDF
    free = load_robot(tmp_urdf(acrobot_urdf_text, name="acrobot_bare"))
    locked = free.locked_robot({"elbow": 0.0})

    class Lock(_OneShot):
        def torque(self, t, q, v):
            return np.zeros(free.na if self.phase == "before" else locked.na)

    ctl = Lock(1, lambda t, q, v: t - 0.1, +1, lambda t, q, v: [SwitchRobot(locked, q[:1], v[:1])])
    with pytest.raises(SimulationError, match="keep the number of coordinates"):
        simulate(free, ctl, [0.3, 0.0], [0.0, 0.0], 0.3)


def test_trajectory_fields_consistent(acrobot: Robot) -> None:
    """Shapes, monotone time, duplicated samples at resets, phases and events agree."""

    def resets(t, q, v):
        return [ActiveVelocityTarget([2.0], "kick")]

    ctl = _OneShot(1, lambda t, q, v: t - 0.25, +1, resets)
    traj = simulate(acrobot, ctl, [-1.0, 0.2], [0.0, 0.0], 0.6)
    N = len(traj.t)
    assert traj.q.shape == (N, acrobot.nq) and traj.v.shape == (N, acrobot.nv)
    assert traj.tau.shape == (N, acrobot.na)
    assert len(traj.phase) == N and len(traj.robot) == N
    assert traj.coordinate_names == acrobot.coordinate_names
    assert traj.t[0] == 0.0 and traj.t[-1] == 0.6 and np.all(np.diff(traj.t) >= 0)
    assert traj.status == "finished" and traj.duration == pytest.approx(0.6)
    # max_step = 0.01 s bounds the sample spacing (guards are checked once per step)
    assert np.diff(traj.t).max() <= 0.01 + 1e-12
    (ev,) = traj.events
    dup = np.flatnonzero(np.diff(traj.t) == 0)
    assert len(dup) == 1 and traj.t[dup[0]] == ev.t
    assert traj.phase[dup[0]] == "before" and traj.phase[dup[0] + 1] == "after"
    assert traj.first_time_in_phase("after") == ev.t
    assert traj.first_time_in_phase("nowhere") is None
    assert traj.events_labelled("kick") == [ev]
    assert traj.phase_mask("before").sum() == dup[0] + 1
    assert [e.kind for e in traj.log] == ["guard", "impulse"]
    d = traj.as_dict()
    assert len(d["t"]) == N and d["events"][0]["label"] == "kick"
    assert d["events"][0]["peak_torque"] is None  # ideal impulse: infinite peak, JSON null


def test_misspelt_option_names_the_valid_ones():
    from impctl.errors import SimulationError
    from impctl.hybrid import ZeroTorque
    from impctl.robot import load_robot
    from impctl.simulate import simulate

    robot = load_robot("acrobot")
    with pytest.raises(SimulationError, match=r"unknown option\(s\) rtoll; options are: .*rtol"):
        simulate(robot, ZeroTorque(1), [0.1, 0.0], [0.0, 0.0], 0.1, rtoll=1e-9)
