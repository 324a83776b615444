"""The point-foot pivot's reaction and the friction cone (safe_fall.limits.contact_check).

Closed forms for the cone (required μ, the inscribed pyramid), the lift-off/slip rule, the
reaction force against finite differences of the centre of mass's velocity along the flows,
the pivot impulse's linear map, and the sampled shot against the planner's own shot.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import cached_robot
from impctl.impulse import jump_from_active_velocities, partition
from impctl.safe_fall.limits.contact_check import (
    GroundReaction,
    cone_rows,
    ground_reaction,
    impulse_reactions,
    pivot_impulse,
    pivot_impulse_map,
    reaction_force,
    required_friction,
    sampled_shot,
)
from impctl.safe_fall.point_foot.nominal import default_fall_direction
from impctl.safe_fall.point_foot.online import SafeFallPlanner
from impctl.safe_fall.run import initial_state


@pytest.fixture(scope="module")
def h7():
    robot = cached_robot("humanoid7_foot")
    q0, v0 = initial_state(robot)
    planner = SafeFallPlanner(robot)
    _, qA, vA = default_fall_direction(robot, q0, v0, planner)
    return robot, planner, qA, vA


# ------------------------------------------------------------------ the cone
def test_required_friction_closed_forms() -> None:
    assert required_friction(np.array([3.0, 4.0, 10.0])) == pytest.approx(0.5)
    assert required_friction(np.array([0.0, 0.0, 2.0])) == 0.0
    assert required_friction(np.zeros(3)) == 0.0  # no impulse: the cone's apex
    assert required_friction(np.array([1.0, 0.0, 0.0])) == math.inf  # f_z = 0 pulls sideways
    assert required_friction(np.array([0.0, 0.0, -1.0])) == math.inf  # the floor would pull
    assert required_friction(np.array([1e-3, 0.0, -1e-9])) == math.inf


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    st.floats(0.1, 3.0),
    st.integers(3, 32),
    st.floats(0.0, 2 * math.pi),
    st.floats(0.0, 4.0),
    st.floats(0.1, 10.0),
)
def test_the_pyramid_is_inscribed_in_the_cone(mu, facets, angle, radius, fz) -> None:
    """C f ≥ 0 holds inside the polygon of apothem μ cos(π/N) f_z and fails outside the cone."""
    C = cone_rows(mu, facets)
    assert C.shape == (facets, 3)
    f = np.array([radius * fz * math.cos(angle), radius * fz * math.sin(angle), fz])
    inside = bool(np.all(C @ f >= -1e-12 * fz))
    if radius <= mu * math.cos(math.pi / facets) * (1 - 1e-9):
        assert inside  # the inscribed disc is inside the pyramid
    if radius > mu * (1 + 1e-9):
        assert not inside  # outside the cone is outside the pyramid
    assert inside == (required_friction(f) <= mu) or (
        mu * math.cos(math.pi / facets) <= radius <= mu * (1 + 1e-9)
    )


@pytest.mark.parametrize("n", [5, 8])
def test_the_pyramid_touches_the_cone_on_its_edges_only(n: int) -> None:
    """Facet k faces (cos θ_k, sin θ_k), θ_k = 2πk/N; the edges between facets are on the cone."""
    mu = 0.8
    C = cone_rows(mu, n)
    for k in range(n):
        mid = 2 * math.pi * k / n  # a facet's middle: the pyramid's apothem
        edge = mid + math.pi / n  # between two facets: on the cone
        on_cone_mid = np.array([mu * math.cos(mid), mu * math.sin(mid), 1.0])
        on_cone_edge = np.array([mu * math.cos(edge), mu * math.sin(edge), 1.0])
        assert np.min(C @ on_cone_mid) < -1e-3
        assert np.min(C @ on_cone_edge) == pytest.approx(0.0, abs=1e-12)


# ------------------------------------------------------------------ lift-off and slip
def _reaction(forces, t=None) -> GroundReaction:
    F = np.asarray(forces, float)
    ratio = np.array([required_friction(f) for f in F])
    t = np.arange(len(F), dtype=float) if t is None else np.asarray(t, float)
    return GroundReaction(t, 30.0 + 5.0 * t, F, ratio)


def test_holds_until_names_the_first_failure_and_its_kind() -> None:
    gr = _reaction([[0.0, 0.0, 10.0], [4.0, 0.0, 10.0], [0.0, 0.0, 0.0], [9.0, 0.0, 10.0]])
    assert gr.holds_until(0.5) == (40.0, "lift-off (the pivot would have to pull)")
    phi, why = gr.holds_until(0.3)
    assert phi == 35.0 and why == "slip (needs friction 0.40)"
    assert gr.holds_until(0.4)[0] == 40.0  # exactly μ holds; F_z = 0 does not
    # samples at or before after_t are not checked
    assert gr.holds_until(0.3, after_t=1.0)[0] == 40.0
    assert gr.holds_until(0.95, after_t=2.0) == (None, None)
    assert gr.holds_until(0.89, after_t=2.0)[0] == 45.0


# ------------------------------------------------------------------ the reaction force
def _rk4(rhs, y, h):
    k1 = rhs(0.0, y)
    k2 = rhs(0.0, y + 0.5 * h * k1)
    k3 = rhs(0.0, y + 0.5 * h * k2)
    k4 = rhs(0.0, y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.mark.parametrize("locked", [False, True])
def test_reaction_force_is_mass_times_com_acceleration_by_finite_differences(h7, locked) -> None:
    robot, planner, qA, vA = h7
    flow = planner.flow
    v = (
        vA
        if not locked
        else jump_from_active_velocities(
            partition(robot.mass_matrix(qA), robot.passive_idx, robot.active_idx),
            vA,
            np.zeros(robot.na),
        )
    )
    rhs = flow.rhs_locked if locked else flow.rhs_free
    y0 = np.concatenate([qA, v])
    n, h = robot.nv, 1e-4
    data = robot.model.createData()

    def vcom(y):
        pin.centerOfMass(robot.model, data, y[:n], y[n:])
        return np.array(data.vcom[0])

    acc = (vcom(_rk4(rhs, y0, h)) - vcom(_rk4(rhs, y0, -h))) / (2 * h)
    g = np.array(robot.model.gravity.linear)
    F = reaction_force(robot, flow, qA, v, locked)
    np.testing.assert_allclose(F, robot.total_mass * (acc - g), rtol=1e-6, atol=1e-6)
    # the locked flow keeps the active joints still: a different reaction
    F_other = reaction_force(robot, flow, qA, v, not locked)
    if not locked:
        assert np.max(np.abs(F_other - F)) > 1e-3


# ------------------------------------------------------------------ the pivot impulse
def test_the_pivot_impulse_map_is_exact_for_any_first_set(h7) -> None:
    robot, _, qA, vA = h7
    P = pivot_impulse_map(robot, qA, vA)
    part = partition(robot.mass_matrix(qA), robot.passive_idx, robot.active_idx)
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = vA[robot.active_idx] + rng.normal(scale=2.0, size=robot.na)
        vp = jump_from_active_velocities(part, vA, x)
        lam = pivot_impulse(robot, qA, vA, vp)
        np.testing.assert_allclose(P @ (x - vA[robot.active_idx]), lam, rtol=1e-10, atol=1e-10)
    assert np.allclose(pivot_impulse(robot, qA, vA, vA), 0.0)  # no jump, no impulse


@pytest.fixture(scope="module")
def point_foot_fall(h7):
    """The point-foot plan of a +10 deg change, simulated: its first set needs the floor to
    pull (Λ_z < 0), and the fall has free and locked phases."""
    from impctl.safe_fall.point_foot.planner import SafeFallController
    from impctl.simulate import SimOptions, simulate

    robot, planner, qA, vA = h7
    psi_def = planner.shoot(qA, vA).psi_E
    vp, _, _, _ = planner.refine(qA, vA, psi_def + math.radians(10.0))
    q0, v0 = initial_state(robot)
    ctrl = SafeFallController(robot, "two_sets", lambda q, v: vp[robot.active_idx])
    return simulate(robot, ctrl, q0, v0, 3.0, options=SimOptions(rtol=1e-10, atol=1e-10))


def test_impulse_reactions_are_the_pivot_impulses_of_the_events(h7, point_foot_fall) -> None:
    robot, _, _, _ = h7
    tr = point_foot_fall
    out = impulse_reactions(robot, tr)
    assert len(out) == len(tr.events) >= 2
    assert out[0]["vertical_Ns"] < 0 and out[0]["friction_ratio"] == math.inf
    for e, r in zip(tr.events, out):
        lam = pivot_impulse(robot, e.q, e.v_minus, e.v_plus)
        np.testing.assert_allclose(r["impulse_Ns"], lam, rtol=1e-9, atol=1e-9)
        assert r["vertical_Ns"] == pytest.approx(lam[2])
        want = math.hypot(lam[0], lam[1]) / lam[2] if lam[2] > 0 else math.inf
        assert r["friction_ratio"] == pytest.approx(want)
        assert r["label"] == e.label


def test_ground_reaction_uses_each_samples_own_flow(h7, point_foot_fall) -> None:
    robot, planner, _, _ = h7
    tr = point_foot_fall
    gr = ground_reaction(robot, tr)
    phases = set(tr.phase)
    assert "locked" in phases and len(phases) > 1
    for i in range(0, len(tr.t), max(1, len(tr.t) // 40)):
        want = reaction_force(robot, planner.flow, tr.q[i], tr.v[i], tr.phase[i] == "locked")
        np.testing.assert_allclose(gr.force[i], want, rtol=1e-9, atol=1e-9)
        assert gr.phi_deg[i] == pytest.approx(math.degrees(planner.flow.phi(tr.q[i])))
        assert gr.friction_ratio[i] == pytest.approx(required_friction(gr.force[i]))


# ------------------------------------------------------------------ the sampled shot
def test_the_sampled_shot_is_the_planners_shot_stopped_at_the_samples(h7) -> None:
    robot, planner, qA, vA = h7
    shot = planner.shoot(qA, vA)
    phis = np.radians([50.0, 32.5, 40.0, 85.0])  # unsorted; some past φ̄_C, one past φ̄_E
    ss = sampled_shot(planner, qA, vA, phis)
    assert ss.psi_E == pytest.approx(shot.psi_E, abs=1e-7)
    np.testing.assert_allclose(ss.q_C, shot.q_C, atol=1e-7)
    np.testing.assert_allclose(ss.v_D, shot.v_D, atol=1e-6)
    want = [planner.phi_A] + sorted(
        p for p in phis if p < planner.phi_E and abs(p - planner.phi_C) > 1e-12
    )
    np.testing.assert_allclose(ss.phi[1:], want[1:], atol=1e-12)
    assert ss.phi[0] == pytest.approx(planner.flow.phi(qA))
    assert ss.locked == [p > planner.phi_C for p in ss.phi]
    for p, q in zip(ss.phi[1:], ss.q[1:]):
        assert planner.flow.phi(q) == pytest.approx(p, abs=1e-8)
    assert ss.braking_impulse is not None
    np.testing.assert_allclose(
        ss.braking_impulse, pivot_impulse(robot, ss.q_C, ss.v_C, ss.v_D), rtol=1e-12
    )
