"""Invariants of the ideal impulse, as property tests over every bundled robot.

An ideal impulse acts over an infinitesimal interval (Eqs. 3.13-3.15, 4.8, 5.6), so

* the configuration q does not change;
* ``M(q)(v⁺ − v⁻) = S Ī``: the passive rows of the generalized momentum ``M v`` (that is
  ``M̂₁ v_p + M̂₂ v_a``, Eqs. 5.8-5.10) are unchanged, and the impulse vector is zero there;
* the energy jump is the kinetic-energy jump ``½v⁺ᵀMv⁺ − ½v⁻ᵀMv⁻`` (potential unchanged);
* for the Acrobot, Eqs. (3.19), (3.23) and (3.25) in closed form (Sec. 3.2.4-3.2.5);
* Eq. (5.12) reaches the desired passive velocities exactly (zero residual) when M̂₂ has full
  row rank, and reports a positive residual when it does not (Remark 5.3.1);
* every reachable v⁺ lies on the impulse line (4.13): v⁺ = v⁻ + D s.

Robots are parametrized by name from ``urdf/`` (a directory listing), and loaded inside the
test, so a robot whose URDF does not load fails its own tests and does not break collection.
States are drawn by hypothesis; configurations where M(q) is numerically singular (e.g. the
z-x-z Euler-angle gimbal lock of ``humanoid7`` at β = 0) are excluded with ``assume``, because
the invariants are then ill-posed, not wrong.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from conftest import BUNDLED, cached_robot
from impctl.hybrid import ActiveVelocityTarget, Guard, PassiveVelocityTarget
from impctl.impulse import (
    energy_jump,
    impulse_line,
    impulse_vector,
    jump_from_active_velocities,
    jump_from_passive_velocities,
    locked_equivalent_velocity,
    partition,
)
from impctl.simulate import simulate

SETTINGS = settings(
    max_examples=100,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
VMAX = 5.0  # [rad/s or m/s] range of the random velocities
COND_MAX = 1e8  # M(q) condition number above which a configuration is treated as singular


def _load(name: str):
    robot = cached_robot(name)
    if robot.na == 0 or len(robot.passive_idx) == 0:
        pytest.skip(f"{name} has no passive/active split (na = {robot.na})")
    return robot


def _draw_state(data, robot):
    """Draw (q, v_minus, v_active_des) with q inside the joint limits (clipped to ±π)."""
    lo = np.maximum(robot.lower_limit, -math.pi)
    hi = np.minimum(robot.upper_limit, math.pi)
    u = np.array(data.draw(st.lists(st.floats(0.0, 1.0), min_size=robot.nq, max_size=robot.nq)))
    q = lo + u * (hi - lo)
    vel = st.floats(-VMAX, VMAX, allow_nan=False)
    vm = np.array(data.draw(st.lists(vel, min_size=robot.nv, max_size=robot.nv)))
    va = np.array(data.draw(st.lists(vel, min_size=robot.na, max_size=robot.na)))
    M = robot.mass_matrix(q)
    assume(np.linalg.cond(M) < COND_MAX)
    return q, vm, va, M


def _kinetic_pin(robot, q, v) -> float:
    """Kinetic energy straight from Pinocchio on the full model (independent of mass_matrix)."""
    return float(
        pin.computeKineticEnergy(robot.model, robot.data, robot.full_q(q), robot.full_v(v))
    )


def _close(a, b, scale, rtol=1e-9):
    return np.all(np.abs(np.asarray(a) - np.asarray(b)) <= rtol * max(1.0, scale))


class _ImpulseAtTime:
    """Controller: zero torque, one guard at t = t_imp that requests ``reset``."""

    def __init__(self, na: int, t_imp: float, reset) -> None:
        self.phase = "before"
        self._tau = np.zeros(na)
        self._t_imp = t_imp
        self._reset = reset

    def torque(self, t, q, v):
        return self._tau

    def guards(self):
        if self.phase != "before":
            return []
        return [Guard("fire", lambda t, q, v: t - self._t_imp, +1)]

    def on_guard(self, name, t, q, v):
        self.phase = "after"
        return [self._reset]


# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", BUNDLED)
def test_ideal_jump_invariants_direct(name: str) -> None:
    """Eq. (5.11) / (3.19) / (4.11): q fixed, passive momentum kept, energy jump, impulse line."""
    robot = _load(name)
    p, a = robot.passive_idx, robot.active_idx

    @SETTINGS
    @given(st.data())
    def check(data):
        q, vm, va_des, M = _draw_state(data, robot)
        part = partition(M, p, a)
        vp = jump_from_active_velocities(part, vm, va_des)
        scale = float(np.abs(M).max() * VMAX)
        # requested active velocities reached
        assert _close(vp[a], va_des, VMAX)
        # passive rows of the generalized momentum unchanged: M̂₁ v_p + M̂₂ v_a
        mom_m = part.M1 @ vm[p] + part.M2 @ vm[a]
        mom_p = part.M1 @ vp[p] + part.M2 @ vp[a]
        assert _close(mom_p, mom_m, scale)
        assert _close((M @ vp)[p], (M @ vm)[p], scale)
        # impulse vector: full generalized impulse zero on passive rows; Eq. (5.13) on active
        imp = M @ (vp - vm)
        assert _close(imp[p], 0.0, scale)
        assert _close(impulse_vector(part, vm, vp), imp[a], scale)
        # energy jump = kinetic-energy jump (Pinocchio's own kinetic energy, not M)
        dE = _kinetic_pin(robot, q, vp) - _kinetic_pin(robot, q, vm)
        escale = float(np.abs(M).max() * VMAX**2 * robot.nv)
        assert abs(energy_jump(M, vm, vp) - dE) <= 1e-9 * max(1.0, escale)
        assert abs(robot.energy(q, vp) - robot.energy(q, vm) - dE) <= 1e-9 * max(1.0, escale)
        # impulse line (4.13): v⁺ = v⁻ + D s with s = Δv_a, and the passive rows of M annihilate D
        v0, D = impulse_line(part, vm)
        assert _close(v0 + D @ (vp - vm)[a], vp, VMAX)
        assert _close(M[p, :] @ D, 0.0, float(np.abs(M).max()))
        if robot.nv == 2:
            # the seed's scalar form: Δq̇_a = −(M_pp / M_pa) Δq̇_p with [M_pp, M_pa] the passive row
            (ip,), (ia,) = p, a
            if abs(M[ip, ia]) > 1e-6:
                lhs = vp[ia] - vm[ia]
                rhs = -(M[ip, ip] / M[ip, ia]) * (vp[ip] - vm[ip])
                assert abs(lhs - rhs) <= 1e-8 * max(1.0, abs(lhs))

    check()


@pytest.mark.parametrize("name", BUNDLED)
def test_ideal_jump_invariants_through_simulate(name: str) -> None:
    """The same invariants on the ImpulseEvent and the samples that ``simulate`` records."""
    robot = _load(name)
    p, a = robot.passive_idx, robot.active_idx

    @settings(SETTINGS, max_examples=15)
    @given(st.data())
    def check(data):
        q0, v0, va_des, _ = _draw_state(data, robot)
        ctl = _ImpulseAtTime(robot.na, 1e-3, ActiveVelocityTarget(va_des, "kick"))
        traj = simulate(robot, ctl, q0, v0, 2e-3, rtol=1e-12, atol=1e-12)
        assert len(traj.events) == 1
        ev = traj.events[0]
        assert ev.kind == "ideal" and ev.label == "kick"
        assert abs(ev.t - 1e-3) <= 1e-9
        # the two samples at the event: same t, same q, v jumps from v⁻ to v⁺
        k = int(np.flatnonzero(traj.t == ev.t)[0])
        assert traj.t[k + 1] == traj.t[k]
        np.testing.assert_array_equal(traj.q[k], traj.q[k + 1])
        np.testing.assert_array_equal(traj.q[k], ev.q)
        np.testing.assert_array_equal(traj.v[k], ev.v_minus)
        np.testing.assert_array_equal(traj.v[k + 1], ev.v_plus)
        assert traj.phase[k] == "before" and traj.phase[k + 1] == "after"
        M = robot.mass_matrix(ev.q)
        scale = float(np.abs(M).max() * VMAX)
        assert _close(ev.v_plus[a], va_des, VMAX)
        assert _close((M @ ev.v_plus)[p], (M @ ev.v_minus)[p], scale)
        assert _close(ev.impulse, M @ (ev.v_plus - ev.v_minus), scale)
        assert _close(ev.impulse[p], 0.0, scale)
        dE = _kinetic_pin(robot, ev.q, ev.v_plus) - _kinetic_pin(robot, ev.q, ev.v_minus)
        escale = float(np.abs(M).max() * VMAX**2 * robot.nv)
        assert abs(ev.energy_jump - dE) <= 1e-9 * max(1.0, escale)

    check()


# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", BUNDLED)
def test_passive_target_eq_5_12(name: str) -> None:
    """Eq. (5.12): zero residual when M̂₂ has full row rank; else the least-squares residual."""
    robot = _load(name)
    p, a = robot.passive_idx, robot.active_idx

    @SETTINGS
    @given(st.data())
    def check(data):
        q, vm, _, M = _draw_state(data, robot)
        vel = st.floats(-VMAX, VMAX, allow_nan=False)
        vp_des = np.array(data.draw(st.lists(vel, min_size=len(p), max_size=len(p))))
        part = partition(M, p, a)
        sv = np.linalg.svd(part.M2, compute_uv=False)
        # M̂₂ is n_p × n_a; its rank is judged against the scale of M, and the numerically
        # ambiguous band around the rank boundary is excluded
        tol = 1e-6 * float(np.abs(M).max())
        full_rank = sv.min() > tol
        assume(full_rank or sv.max() <= 1e-9 * float(np.abs(M).max()))
        pj = jump_from_passive_velocities(part, vm, vp_des)
        scale = float(np.abs(M).max() * VMAX)
        # Remark 5.3.1: the result always satisfies the passive-row momentum balance (5.9)
        assert _close((M @ pj.v_plus)[p], (M @ vm)[p], scale, rtol=1e-8)
        assert pj.residual == pytest.approx(np.linalg.norm(pj.v_plus[p] - vp_des), abs=1e-12)
        if not full_rank:
            # M̂₂ numerically zero (e.g. ball_beam, whose M₁₂ = 0 in Eq. 4.44): no passive change
            # is reachable; the dedicated test test_passive_target_numerically_zero_m2 covers it
            assert pj.rank == 0
        elif len(p) <= len(a):  # M̂₂ has full row rank: the request is met exactly
            assert pj.rank == len(p)
            assert pj.residual <= 1e-8 * max(1.0, VMAX * np.linalg.cond(M))
            assert _close(pj.v_plus[p], vp_des, VMAX, rtol=1e-8)
        else:  # n_p > n_a: Δv_a is the least-squares solution of M̂₂ Δv_a = −M̂₁ Δv_p,des
            assert pj.rank == len(a)
            dva_ls = np.linalg.lstsq(part.M2, -part.M1 @ (vp_des - vm[p]), rcond=None)[0]
            assert _close(pj.v_plus[a] - vm[a], dva_ls, VMAX, rtol=1e-8)

    check()


def _rank_deficient_mass_matrix(rng: np.random.Generator) -> np.ndarray:
    """SPD 4×4 M with passive {0, 1}, active {2, 3} and rank-1 M̂₂ (Schur-complement build)."""
    A = rng.normal(size=(2, 2))
    M1 = A @ A.T + 2.0 * np.eye(2)
    u, w = rng.normal(size=2), rng.normal(size=2)
    M2 = np.outer(u, w)  # rank 1
    B = rng.normal(size=(2, 2))
    M22 = M2.T @ np.linalg.solve(M1, M2) + B @ B.T + np.eye(2)
    M = np.block([[M1, M2], [M2.T, M22]])
    np.testing.assert_allclose(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0
    return M


@settings(SETTINGS, max_examples=40)
@given(seed=st.integers(0, 2**31 - 1))
def test_passive_target_rank_deficient_residual(seed: int) -> None:
    """Remark 5.3.1 on a constructed rank-1 M̂₂: positive residual, least-squares Δv_a."""
    rng = np.random.default_rng(seed)
    M = _rank_deficient_mass_matrix(rng)
    part = partition(M, [0, 1], [2, 3])
    vm = rng.uniform(-VMAX, VMAX, 4)
    # a desired passive change outside the reachable line span(M̂₁⁻¹ M̂₂): residual > 0
    reach = np.linalg.solve(part.M1, part.M2)  # rank 1, columns parallel
    d = reach[:, np.argmax(np.abs(reach).sum(axis=0))]
    d_perp = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    vp_des = vm[:2] + 1.0 * d_perp
    pj = jump_from_passive_velocities(part, vm, vp_des)
    assert pj.rank == 1
    assert pj.residual > 1e-3
    assert pj.residual == pytest.approx(np.linalg.norm(pj.v_plus[:2] - vp_des), rel=1e-12)
    # the momentum balance still holds and Δv_a is the minimum-norm least-squares solution
    np.testing.assert_allclose((M @ pj.v_plus)[:2], (M @ vm)[:2], atol=1e-10)
    dva_ls = np.linalg.lstsq(part.M2, -part.M1 @ (vp_des - vm[:2]), rcond=None)[0]
    np.testing.assert_allclose(pj.v_plus[2:] - vm[2:], dva_ls, atol=1e-10)
    # a reachable request (on the line) is met exactly even though M̂₂ is singular
    pj2 = jump_from_passive_velocities(part, vm, vm[:2] + 0.7 * d)
    assert pj2.residual <= 1e-10


@pytest.mark.parametrize("m2", [2e-12, 1e-14])
def test_passive_target_numerically_zero_m2(m2: float) -> None:
    """Remark 5.3.1 when M̂₂ ≈ 0 (the ball_beam case): no active jump, residual = the request."""
    M = np.array([[1.04, -m2], [-m2, 1.0]])  # ball_beam at r = 0.2 (Eq. 4.44 has M₁₂ = 0)
    part = partition(M, [0], [1])
    vm = np.array([0.3, -0.2])
    pj = jump_from_passive_velocities(part, vm, [1.3])
    assert pj.rank == 0
    # consistent with rank 0: the minimum-norm least-squares Δv_a of a zero M̂₂ is zero
    assert abs(pj.v_plus[1] - vm[1]) <= 1e-6
    assert pj.residual == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("name", BUNDLED)
def test_passive_target_through_simulate(name: str) -> None:
    """PassiveVelocityTarget in ``simulate``: the event reports the Eq. (5.12) residual."""
    robot = _load(name)
    rng = np.random.default_rng(5)
    p, a = robot.passive_idx, robot.active_idx
    for _ in range(20):
        q0 = rng.uniform(np.maximum(robot.lower_limit, -1.0), np.minimum(robot.upper_limit, 1.0))
        if np.linalg.cond(robot.mass_matrix(q0)) < COND_MAX:
            break
    v0 = rng.uniform(-1, 1, robot.nv)
    vp_des = rng.uniform(-1, 1, len(p))
    ctl = _ImpulseAtTime(robot.na, 1e-3, PassiveVelocityTarget(vp_des, "first set"))
    traj = simulate(robot, ctl, q0, v0, 2e-3, rtol=1e-12, atol=1e-12)
    (ev,) = traj.events
    part = partition(robot.mass_matrix(ev.q), p, a)
    ref = jump_from_passive_velocities(part, ev.v_minus, vp_des)
    np.testing.assert_allclose(ev.v_plus, ref.v_plus, rtol=1e-10, atol=1e-10)
    assert ev.residual == pytest.approx(ref.residual, abs=1e-10)
    if ref.rank == len(p):  # full row rank: the request is met exactly
        assert ev.residual <= 1e-8
    else:  # e.g. ball_beam, whose M̂₂ is numerically zero: no active jump at all
        np.testing.assert_allclose(ev.v_plus, ev.v_minus, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Acrobot closed forms, Sec. 3.2.4-3.2.5 with the parameters of Eq. (3.32) and q_j of Eq. (3.4).
M1_, L1_, D1_, I1_ = 1.0, 1.0, 0.5, 0.083  # Eq. (3.32)
M2_, D2_, I2_ = 1.0, 1.0, 0.33  # Eq. (3.32)
Q1 = M1_ * D1_**2 + M2_ * L1_**2 + I1_  # Eq. (3.4)
Q2 = M2_ * D2_**2 + I2_
Q3 = M2_ * L1_ * D2_


def _acrobot_state(data):
    ang = st.floats(-math.pi, math.pi, allow_nan=False)
    vel = st.floats(-VMAX, VMAX, allow_nan=False)
    th = np.array([data.draw(ang), data.draw(ang)])
    thd = np.array([data.draw(vel), data.draw(vel)])
    return th, thd, data.draw(vel)


@SETTINGS
@given(st.data())
def test_acrobot_closed_forms_3_19_3_23(data) -> None:
    """Eq. (3.19) for θ̇1⁺ and Eq. (3.23) for ΔE, in the seed's coordinates."""
    robot = cached_robot("acrobot")
    th, thd, th2_des = _acrobot_state(data)
    q, v = robot.from_seed(th, thd)
    part = partition(robot.mass_matrix(q), robot.passive_idx, robot.active_idx)
    vp = jump_from_active_velocities(part, v, [th2_des])  # active coordinate: elbow
    _, thd_plus = robot.to_seed(q, vp)
    c2 = math.cos(th[1])
    th1_plus = thd[0] - (Q2 + Q3 * c2) / (Q1 + Q2 + 2 * Q3 * c2) * (th2_des - thd[1])  # (3.19)
    assert thd_plus[1] == pytest.approx(th2_des, abs=1e-12)
    assert thd_plus[0] == pytest.approx(th1_plus, rel=1e-10, abs=1e-10)
    dE_323 = (Q1 * Q2 - Q3**2 * c2**2) / (2 * (Q1 + Q2 + 2 * Q3 * c2)) * (th2_des**2 - thd[1] ** 2)
    dE = robot.energy(q, vp) - robot.energy(q, v)
    assert dE == pytest.approx(dE_323, rel=1e-9, abs=1e-9)
    assert energy_jump(part.M, v, vp) == pytest.approx(dE_323, rel=1e-9, abs=1e-9)
    # Eq. (3.24): the sign of ΔE follows |θ̇2,des| vs |θ̇2⁻|
    if abs(abs(th2_des) - abs(thd[1])) > 1e-6:
        assert np.sign(dE) == np.sign(abs(th2_des) - abs(thd[1]))


@SETTINGS
@given(st.data())
def test_acrobot_braking_energy_3_25(data) -> None:
    """Eq. (3.25): impulsive braking (θ̇2,des = 0) through ``simulate`` loses the closed form."""
    robot = cached_robot("acrobot")
    th, thd, _ = _acrobot_state(data)
    q, v = robot.from_seed(th, thd)
    ctl = _ImpulseAtTime(robot.na, 1e-3, ActiveVelocityTarget([0.0], "brake"))
    traj = simulate(robot, ctl, q, v, 1e-3 + 1e-12, rtol=1e-12, atol=1e-12)
    (ev,) = traj.events
    th_e, thd_e = robot.to_seed(ev.q, ev.v_minus)
    c2 = math.cos(th_e[1])
    dE_325 = -(Q1 * Q2 - Q3**2 * c2**2) / (2 * (Q1 + Q2 + 2 * Q3 * c2)) * thd_e[1] ** 2
    assert ev.energy_jump == pytest.approx(dE_325, rel=1e-9, abs=1e-9)
    assert ev.energy_jump <= 1e-12
    assert robot.to_seed(ev.q, ev.v_plus)[1][1] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("name", ["humanoid7", "acrobot"])
def test_locked_equivalent_velocity_is_invariant_under_an_active_impulse(name: str) -> None:
    """u_p = v_p + M̂₁⁻¹M̂₂ v_a (Eqs. 5.8–5.9) is the same before and after any active jump,
    it is the passive velocity left once an impulse stops the active joints, and it is the
    plain formula's number bit for bit (LAPACK's dgesv is what ``np.linalg.solve`` calls)."""
    robot = _load(name)
    p, a = robot.passive_idx, robot.active_idx

    @SETTINGS
    @given(st.data())
    def check(data):
        q, vm, va_des, M = _draw_state(data, robot)
        part = partition(M, p, a)
        vp = jump_from_active_velocities(part, vm, va_des)
        u_before = locked_equivalent_velocity(part.M1, part.M2, vm[p], vm[a])
        u_after = locked_equivalent_velocity(part.M1, part.M2, vp[p], vp[a])
        scale = float(np.abs(u_before).max())
        assert _close(u_before, u_after, scale, rtol=1e-8)
        braked = jump_from_active_velocities(part, vm, np.zeros(len(a)))
        assert _close(u_before, braked[p], scale, rtol=1e-8)
        plain = vm[p] + np.linalg.solve(part.M1, part.M2 @ vm[a])
        assert np.array_equal(u_before, plain)

    check()
