"""The first impulse set within joint velocity limits and a torque budget (within_limits).

On the re-rooted Unitree G1 from its sidecar's push, at φ̄_A of the default fall:

* the answer for a target inside the reachable range lands within tol and respects every limit
  (checked independently of the module: Eq. 5.11/5.13 and a fresh forward shot);
* a target outside the range raises UnreachableTargetError with ``closest`` at the range's edge;
* with huge limits the constrained SQP is the unconstrained Newton correction of
  SafeFallPlanner.refine (same iterates, so the same first impulse set).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from impctl._paths import example_robot_data_dir
from impctl.errors import StateError, UnreachableTargetError
from impctl.impulse import impulse_vector, jump_from_active_velocities, partition
from impctl.safe_fall.limits.within_limits import (
    limit_ratios,
    plan_within_limits,
    reachable_range_detail,
)
from impctl.safe_fall.point_foot.nominal import default_fall_direction
from impctl.safe_fall.point_foot.online import SafeFallPlanner
from impctl.safe_fall.run import initial_state

pytestmark = pytest.mark.skipif(
    example_robot_data_dir() is None, reason="example-robot-data is not installed"
)

C, DT = 10.0, 0.02


@pytest.fixture(scope="module")
def g1():
    from impctl.robot import load_robot

    robot = load_robot("g1_29dof_rev_1_0")
    q0, v0 = initial_state(robot)
    psi_def, qA, vA = default_fall_direction(robot, q0, v0)
    return robot, SafeFallPlanner(robot), psi_def, qA, vA


@pytest.fixture(scope="module")
def g1_range(g1):
    robot, planner, psi_def, qA, vA = g1
    return reachable_range_detail(planner, qA, vA, starts=2, torque_factor=C, impulse_duration=DT)


def _check_limits(robot, planner, qA, vA, v_plus) -> None:
    a = robot.active_idx
    vlim = robot.velocity_limit[a]
    budget = C * robot.effort_limit[a] * DT
    tol = 1e-6
    part = partition(robot.mass_matrix(qA), robot.passive_idx, a)
    # Eq. (5.11): the passive velocities follow from the active ones
    np.testing.assert_allclose(
        v_plus, jump_from_active_velocities(part, vA, v_plus[a]), rtol=0, atol=1e-12
    )
    assert np.all(np.abs(v_plus[a]) <= vlim * (1 + tol))
    assert np.all(np.abs(v_plus[a] - vA[a]) <= vlim * (1 + tol))  # the first set's jump
    assert np.all(np.abs(impulse_vector(part, vA, v_plus)) <= budget * (1 + tol))
    shot = planner.shoot(qA, v_plus)
    assert shot.ok
    assert np.all(np.abs(shot.v_C[a]) <= vlim * (1 + tol))  # braking jump v_a,C → 0
    pc = partition(robot.mass_matrix(shot.q_C), robot.passive_idx, a)
    assert np.all(np.abs(impulse_vector(pc, shot.v_C, shot.v_D)) <= budget * (1 + tol))


@pytest.mark.slow
def test_range_brackets_no_impulse_and_is_nontrivial(g1, g1_range) -> None:
    robot, planner, psi_def, qA, vA = g1
    rr = g1_range
    assert rr.min_change_deg < -1.0 < 1.0 < rr.max_change_deg
    assert rr.psi_ref_deg == pytest.approx(math.degrees(psi_def), abs=1e-9)
    for x in (rr.x_min, rr.x_max):
        _check_limits(
            robot,
            planner,
            qA,
            vA,
            jump_from_active_velocities(
                partition(robot.mass_matrix(qA), robot.passive_idx, robot.active_idx), vA, x
            ),
        )


def test_target_inside_the_range_is_reached_within_limits(g1, g1_range) -> None:
    robot, planner, psi_def, qA, vA = g1
    want = 0.6 * g1_range.max_change_deg
    res = plan_within_limits(
        planner,
        qA,
        vA,
        psi_def + math.radians(want),
        tol_deg=0.5,
        torque_factor=C,
        impulse_duration=DT,
        starts=2,
    )
    assert res.feasible
    assert abs(res.psi_deg - math.degrees(psi_def) - want) < 0.5
    assert abs(res.error_deg) < 0.5
    assert res.max_ratio <= 1 + 1e-6
    _check_limits(robot, planner, qA, vA, res.v_plus)
    # an independent shot lands where the result says
    assert math.degrees(planner.shoot(qA, res.v_plus).psi_E) == pytest.approx(res.psi_deg, abs=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("side", [+1, -1])
def test_target_outside_the_range_raises_with_the_edge(g1, g1_range, side) -> None:
    robot, planner, psi_def, qA, vA = g1
    edge = g1_range.max_change_deg if side > 0 else g1_range.min_change_deg
    target = psi_def + math.radians(edge + side * 5.0)
    with pytest.raises(UnreachableTargetError) as ei:
        plan_within_limits(planner, qA, vA, target, torque_factor=C, impulse_duration=DT, starts=2)
    exc = ei.value
    assert exc.closest_change == pytest.approx(edge, abs=1e-6)
    assert exc.closest == pytest.approx(math.degrees(psi_def) + edge, abs=1e-6)
    assert "outside the range reachable within the joint limits" in str(exc)


def test_huge_limits_equal_the_unconstrained_newton_correction(g1) -> None:
    robot, planner, psi_def, qA, vA = g1
    target = psi_def + math.radians(10.0)
    vp_newton, shot_n, it_n, _ = planner.refine(qA, vA, target, tol_deg=0.05, max_iter=12)
    res = plan_within_limits(
        planner,
        qA,
        vA,
        target,
        tol_deg=0.05,
        max_iter=12,
        torque_factor=1e9,
        velocity_limit=np.full(robot.na, 1e9),
        starts=1,
    )
    assert res.feasible and res.method == "sqp"
    assert res.iterations == it_n
    np.testing.assert_allclose(res.v_plus, vp_newton, rtol=0, atol=1e-12)
    assert res.psi_deg == pytest.approx(math.degrees(shot_n.psi_E), abs=1e-12)
    # ... while the same first impulse set violates G1's real torque budget
    r = limit_ratios(planner, qA, vA, vp_newton, torque_factor=C, impulse_duration=DT)
    assert max(r.values()) > 1.0


def test_bad_budget_is_refused(g1) -> None:
    robot, planner, psi_def, qA, vA = g1
    with pytest.raises(StateError, match="torque_factor"):
        plan_within_limits(planner, qA, vA, psi_def, torque_factor=0.0)
    with pytest.raises(StateError, match="velocity_limit"):
        plan_within_limits(planner, qA, vA, psi_def, velocity_limit=np.ones(2))


def test_simulated_fall_with_a_library_and_the_within_limits_set_stays_within_limits(g1) -> None:
    """End to end: library look-up (5.15–5.16), within-limits first set, simulated fall."""
    from impctl.safe_fall.point_foot.planner import SafeFallController, fall_metrics
    from impctl.safe_fall.run import default_library
    from impctl.simulate import simulate

    robot, planner, psi_def, qA, vA = g1
    q0, v0 = initial_state(robot)
    change = 5.0
    lib = default_library(robot, q0, v0, change, samples=(16, 4), workers=1, cache=False)
    lp = SafeFallPlanner(robot, lib)
    target = psi_def + math.radians(change)
    found = []

    def decide(q, v):
        d = lp.decide(q, v)
        res = plan_within_limits(
            lp, q, v, target, v_plus0=d.v_plus, starts=2, torque_factor=C, impulse_duration=DT
        )
        found.append(res)
        return res.v_plus[robot.active_idx]

    opts = {"impulses": "ideal", "rtol": 1e-10, "atol": 1e-10}
    default = simulate(robot, SafeFallController(robot, "default"), q0, v0, 10.0, **opts)
    tr = simulate(robot, SafeFallController(robot, "two_sets", decide), q0, v0, 10.0, **opts)
    md, mc = fall_metrics(robot, default), fall_metrics(robot, tr)
    assert [e["label"] for e in mc.impulses] == ["first set", "braking set"]
    assert len(found) == 1 and found[0].feasible
    assert abs(mc.psi_final_deg - md.psi_final_deg - change) < 0.5 + 1e-3
    assert mc.exceeds_velocity_limits is False  # values and jumps of both sets, as Remark 5.5.1
    budget = C * robot.effort_limit[robot.active_idx] * DT
    for e in mc.impulses:
        assert np.all(np.abs(e["impulse_Nms"]) <= budget * (1 + 1e-6))


def test_a_precomputed_range_gives_the_same_answers_without_recomputing_it(g1, g1_range) -> None:
    robot, planner, psi_def, qA, vA = g1
    edge = g1_range.max_change_deg
    with pytest.raises(UnreachableTargetError) as ei:
        plan_within_limits(
            planner,
            qA,
            vA,
            psi_def + math.radians(edge + 5.0),
            reachable=g1_range,
            torque_factor=C,
            impulse_duration=DT,
        )
    assert ei.value.closest_change == pytest.approx(edge, abs=1e-12)
    # inside the range, 1.5° from the edge (the range's end points are extra SQP starts)
    want = edge - 1.5
    res = plan_within_limits(
        planner,
        qA,
        vA,
        psi_def + math.radians(want),
        reachable=g1_range,
        torque_factor=C,
        impulse_duration=DT,
    )
    assert res.feasible and abs(res.psi_deg - math.degrees(psi_def) - want) < 0.5
    _check_limits(robot, planner, qA, vA, res.v_plus)


# ---------------------------------------------------------------- contact-feasible first sets
MU = 0.8
UNBOUNDED = {
    "velocity_limit": np.full(3, 1e3),
    "torque_factor": 1e6,
    "limit_braking": False,
    "limit_first_jump": False,
}


def _floating_base_pivot_impulse(robot, q, impulse):
    """Λ of the KKT solve on the point-foot model mounted on a free translation of its pivot."""
    import pinocchio as pin

    m0 = pin.Model()
    jid = m0.addJoint(0, pin.JointModelTranslation(), pin.SE3.Identity(), "pivot_xyz")
    fid = m0.addFrame(pin.Frame("pivot", jid, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    fb = pin.appendModel(m0, robot.model, fid, pin.SE3.Identity())
    n = fb.nv
    M = pin.crba(fb, fb.createData(), np.concatenate([np.zeros(3), q]))
    M = np.triu(M) + np.triu(M, 1).T
    gen = np.zeros(n)
    gen[3 + np.asarray(robot.active_idx)] = impulse  # actuator impulse S Ī
    Jp = np.zeros((3, n))
    Jp[:, :3] = np.eye(3)  # the pivot moves with the translation only
    K = np.block([[M, -Jp.T], [Jp, np.zeros((3, 3))]])
    sol = np.linalg.solve(K, np.concatenate([gen, np.zeros(3)]))
    return sol[n:], sol[3:n]


@pytest.mark.parametrize("name", ["humanoid7_foot", "g1_29dof_rev_1_0"])
def test_pivot_impulse_is_the_floating_base_contact_impulse(name) -> None:
    """Λ = m J_c Δv (and its linear map in v_a⁺) equals the KKT contact impulse to 1e-8."""
    from conftest import cached_robot
    from impctl.safe_fall.limits.contact_check import pivot_impulse, pivot_impulse_map

    robot = cached_robot(name)
    q0, v0 = initial_state(robot)
    _, qA, vA = default_fall_direction(robot, q0, v0)
    rng = np.random.default_rng(7)
    a = robot.active_idx
    part = partition(robot.mass_matrix(qA), robot.passive_idx, a)
    P = pivot_impulse_map(robot, qA, vA)
    for _ in range(3):
        xa = vA[a] + rng.normal(0.0, 1.0, len(a))
        vp = jump_from_active_velocities(part, vA, xa)
        imp = impulse_vector(part, vA, vp)  # Eq. (5.13)
        lam_fb, dv_fb = _floating_base_pivot_impulse(robot, qA, imp)
        scale = max(1.0, float(np.max(np.abs(lam_fb))))
        assert np.max(np.abs(dv_fb - (vp - vA))) < 1e-8 * max(1.0, float(np.max(np.abs(vp))))
        assert np.max(np.abs(pivot_impulse(robot, qA, vA, vp) - lam_fb)) < 1e-8 * scale
        assert np.max(np.abs(P @ (xa - vA[a]) - lam_fb)) < 1e-8 * scale
        assert abs(lam_fb[2]) > 1e-3  # not a trivially zero impulse


@pytest.fixture(scope="module")
def h7():
    from conftest import cached_robot

    robot = cached_robot("humanoid7_foot")
    q0, v0 = initial_state(robot)
    psi_def, qA, vA = default_fall_direction(robot, q0, v0)
    return robot, SafeFallPlanner(robot), psi_def, qA, vA, q0, v0


@pytest.mark.slow
def test_contact_feasible_plan_keeps_the_pivot_in_the_cone_and_the_plain_one_does_not(h7) -> None:
    """humanoid7_foot, +10 deg, mu = 0.8 up to phi = 40 deg, checked on the simulated fall."""
    from impctl.safe_fall.limits.contact_check import (
        ground_reaction,
        impulse_reactions,
        reaction_force,
        required_friction,
        sampled_shot,
    )
    from impctl.safe_fall.limits.within_limits import ContactLimits
    from impctl.safe_fall.point_foot.planner import SafeFallController
    from impctl.simulate import SimOptions, simulate

    robot, planner, psi_def, qA, vA, q0, v0 = h7
    target = psi_def + math.radians(10.0)
    until = 40.0
    res = plan_within_limits(
        planner, qA, vA, target, contact=ContactLimits(MU, until_deg=until), **UNBOUNDED
    )
    assert res.feasible and abs(res.error_deg) < 0.5
    vp_plain, _, _, _ = planner.refine(qA, vA, target)
    opts = SimOptions(rtol=1e-10, atol=1e-10)
    for vp, physical in ((res.v_plus, True), (vp_plain, False)):
        ctrl = SafeFallController(robot, "two_sets", lambda q, v, vp=vp: vp[robot.active_idx])
        tr = simulate(robot, ctrl, q0, v0, 5.0, options=opts)
        first = impulse_reactions(robot, tr)[0]
        gr = ground_reaction(robot, tr)
        after = [
            i for i in range(len(tr.t)) if tr.phase[i] == "free fall" and gr.phi_deg[i] <= until
        ]
        assert len(after) > 5  # the simulator's own steps
        worst = max(float(gr.friction_ratio[i]) for i in after)
        # and a grid ten times finer than the planner's 2.5 deg
        ss = sampled_shot(planner, qA, vp, np.radians(np.arange(30.25, until, 0.25)))
        fine = [
            required_friction(reaction_force(robot, planner.flow, q, v, lk))
            for p, q, v, lk in zip(ss.phi, ss.q, ss.v, ss.locked)
            if p <= math.radians(until)
        ]
        assert len(fine) == 40
        worst = max(worst, *fine)
        if physical:
            assert first["vertical_Ns"] > 0 and first["friction_ratio"] <= MU
            assert worst <= MU
        else:  # the point-foot plan needs the floor to pull at the first set
            assert first["vertical_Ns"] < 0


def test_contact_limits_refuse_bad_friction_and_windows(h7) -> None:
    from impctl.safe_fall.limits.within_limits import ContactLimits

    robot, planner, psi_def, qA, vA, _, _ = h7
    for bad in (ContactLimits(0.0), ContactLimits(-0.5), ContactLimits(float("nan"))):
        with pytest.raises(StateError, match="friction"):
            limit_ratios(planner, qA, vA, vA, contact=bad)
    with pytest.raises(StateError, match="contact-until"):
        limit_ratios(planner, qA, vA, vA, contact=ContactLimits(MU, until_deg=20.0))


def test_sole_lift_applies_away_from_the_pivot_from_the_second_sample_on(h7) -> None:
    from impctl.safe_fall.limits.problem import WithinLimitsProblem
    from impctl.safe_fall.limits.within_limits import ContactLimits

    robot, planner, _, qA, vA, _, _ = h7
    pts = ((0.0, 0.0, 0.0), (0.2, 0.0, 0.0), (0.0, 0.3, 0.0))  # the pivot and two others
    jid = int(robot.model.getJointId("gamma"))
    c = ContactLimits(MU, until_deg=35.0, sole_joint=jid, sole_points=pts, sole_lift=0.002)
    cone = WithinLimitsProblem(planner, qA, vA, 10.0, 0.02, True, contact=c).cone
    assert cone is not None
    target = cone.sole_target.reshape(cone.n_samples, 3)
    assert cone.n_samples == 3  # right after the set, 32.5 and 35 deg
    assert np.all(target[0] == 0.0) and np.all(target[1:, 0] == 0.0)
    assert np.all(target[1:, 1:] == 0.002)
    # the heights at A: the sole as placed (the pivot on the floor)
    assert cone.sole_heights(qA)[0] == pytest.approx(0.0, abs=1e-12)
