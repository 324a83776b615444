"""The MuJoCo validation of planned safe falls: the contact model, its maps, its measurements."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest

mujoco = pytest.importorskip("mujoco")

from conftest import cached_robot  # noqa: E402
from impctl.cli import main  # noqa: E402
from impctl.errors import (  # noqa: E402
    ContactModelError,  # noqa: E402
    ImpctlError,  # noqa: E402
)
from impctl.robot import load_robot  # noqa: E402
from impctl.safe_fall.floor.jumps import ideal_jump  # noqa: E402
from impctl.safe_fall.floor.mujoco_model import (  # noqa: E402
    build_contact_model,
    euler_zxz,
    stance_lowest_point,
)
from impctl.safe_fall.floor.replay import simulate_contact  # noqa: E402
from impctl.safe_fall.limits.contact_check import ground_reaction, impulse_reactions  # noqa: E402
from impctl.safe_fall.point_foot.flow import FallFlow  # noqa: E402
from impctl.safe_fall.point_foot.planner import SafeFallController  # noqa: E402
from impctl.safe_fall.run import initial_state  # noqa: E402
from impctl.simulate import SimOptions, simulate  # noqa: E402


def _rz(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def _rx(a: float) -> np.ndarray:
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def test_euler_zxz_inverts_eq_5_2():
    rng = np.random.default_rng(3)
    for _ in range(200):
        a, c = rng.uniform(-math.pi, math.pi, 2)
        b = rng.uniform(0.01, math.pi - 0.01)
        got = euler_zxz(_rz(a) @ _rx(b) @ _rz(c))
        assert np.allclose(got, (a, b, c), atol=1e-9)


@pytest.mark.parametrize("name", ["humanoid7_foot", "talos_reduced"])
def test_contact_model_has_the_planners_mass_com_and_pose(name):
    robot = cached_robot(name)
    cm = build_contact_model(robot)
    d = mujoco.MjData(cm.model)
    q, v = initial_state(robot)
    rng = np.random.default_rng(0)
    q = q + rng.normal(0, 0.2, q.shape)  # any configuration, not only the seed's
    cm.set_state(d, q, v)
    assert cm.model.body_subtreemass[0] == pytest.approx(robot.total_mass, rel=1e-6)
    assert np.allclose(d.subtree_com[0], robot.com(q), atol=1e-9)
    assert np.allclose(cm.lean_angles(d), robot.lean_line_angles(q), atol=1e-9)
    qq, off = cm.robot_q(d)  # Euler angles may come back on the other branch (β < 0)
    assert np.allclose(robot.com(qq) + off, d.subtree_com[0], atol=1e-9)
    assert np.allclose(qq[robot.active_idx], q[robot.active_idx])


def test_ideal_jump_is_an_actuator_impulse_on_the_floating_base():
    """Δqvel = M⁻¹ S Ī: the free body's momentum is kept, the active rows change by Ī (5.13)."""
    robot = cached_robot("humanoid7_foot")
    cm = build_contact_model(robot)
    d = mujoco.MjData(cm.model)
    q, v = initial_state(robot)
    cm.set_state(d, q, v)
    M = np.zeros((cm.model.nv, cm.model.nv))
    mujoco.mj_fullM(cm.model, d, M)
    before = d.qvel.copy()
    target = np.array([-3.0, 2.0, 1.5])
    impulse = ideal_jump(cm, d, target)
    dp = M @ (d.qvel - before)
    assert np.allclose(dp[:6], 0.0, atol=1e-10)
    assert np.allclose(dp[cm.active_dof], impulse, atol=1e-10)
    # Ī is Eq. (5.13) of the point-foot model: with the pivot held it gives exactly the target
    from impctl.impulse import jump_from_active_velocities, partition

    part = partition(robot.mass_matrix(q), robot.passive_idx, robot.active_idx)
    vp = jump_from_active_velocities(part, v, target)
    assert np.allclose(impulse, (robot.mass_matrix(q) @ (vp - v))[robot.active_idx])


def test_rough_floor_reproduces_the_point_foot_fall():
    """While the point-foot reaction stays in the friction cone, MuJoCo's fall is the planner's.

    φ(t) agrees; ψ only where the foot need not spin: the toe edge resists the yaw that the
    point foot lets the body keep (a yaw rate of 10 deg/s turns ψ by ~1 deg less on the edge).
    """
    robot = cached_robot("humanoid7_foot")
    mu = 5.0
    # a fall with a yaw rate: not symmetric, psi drifts
    q0, v0 = initial_state(robot, [80.0, 12.0, 0.0, -10.0, 0.0, 0.0], [10.0, 5.0, 0.0, 0, 0, 0])
    tr = simulate(
        robot, SafeFallController(robot, "default"), q0, v0, 5.0, options=SimOptions(rtol=1e-10)
    )
    holds, _ = ground_reaction(robot, tr).holds_until(mu)
    assert holds is not None and holds > 45.0
    run = simulate_contact(build_contact_model(robot, friction=mu), q0, v0, None)
    for phi_event in (run.slip_onset_phi_deg, run.lift_off_phi_deg):
        assert phi_event is None or phi_event > holds - 5.0
    flow = FallFlow(robot)
    checked = 0
    for t, q in zip(run.t[:-1], run.q[:-1]):
        i = int(np.argmin(np.abs(tr.t - t)))
        if abs(tr.t[i] - t) > 2e-3 or math.degrees(flow.phi(tr.q[i])) > 45.0:
            continue
        phi_p = robot.lean_line_angles(tr.q[i])[0]
        phi_m = robot.lean_line_angles(q)[0]
        assert abs(math.degrees(phi_p - phi_m)) < 0.5
        checked += 1
    assert checked > 30
    # the seed's initial state (Eq. 5.18): the reaction never leaves the cone, nothing slips
    q0, v0 = initial_state(robot)
    tr = simulate(robot, SafeFallController(robot, "default"), q0, v0, 5.0)
    assert ground_reaction(robot, tr).holds_until(mu) == (None, None)
    run = simulate_contact(build_contact_model(robot, friction=mu), q0, v0, None)
    assert run.reached_phi_E and not run.lift_off and run.slip_m < 2e-3
    assert run.t_E == pytest.approx(tr.t[-1], abs=0.01)
    assert run.psi_E_deg == pytest.approx(
        math.degrees(robot.lean_line_angles(tr.q[-1])[1]), abs=0.1
    )


def test_smooth_floor_slips_where_the_ground_reaction_leaves_the_cone():
    robot = cached_robot("humanoid7_foot")
    q0, v0 = initial_state(robot)
    tr = simulate(robot, SafeFallController(robot, "default"), q0, v0, 5.0)
    phi_slip, why = ground_reaction(robot, tr).holds_until(0.5)
    assert phi_slip is not None and "slip" in str(why)
    run = simulate_contact(build_contact_model(robot, friction=0.5), q0, v0, None)
    assert run.slip_onset_phi_deg is not None
    # no slip before the cone is left; sliding reaches 2 cm/s a few degrees later
    assert 0.0 <= run.slip_onset_phi_deg - phi_slip < 4.0


def test_ground_reaction_is_mass_times_com_acceleration():
    """F = m (c̈ − g), checked by finite differences of the centre-of-mass velocity."""
    robot = cached_robot("humanoid7_foot")
    q0, v0 = initial_state(robot)
    tr = simulate(robot, SafeFallController(robot, "default"), q0, v0, 5.0)
    gr = ground_reaction(robot, tr)
    flow = FallFlow(robot)
    m, d = robot.model, robot.model.createData()
    k = len(tr.t) // 2
    q, v = tr.q[k], tr.v[k]
    a = flow.rhs_free(0.0, np.concatenate([q, v]))[robot.nv :]
    eps = 1e-6
    pin.centerOfMass(m, d, q, v)
    c0 = np.array(d.vcom[0])
    pin.centerOfMass(m, d, q + eps * v, v + eps * a)
    acc = (np.array(d.vcom[0]) - c0) / eps
    assert np.allclose(gr.force[k], robot.total_mass * (acc - m.gravity.linear), atol=1e-3)
    assert gr.force[0][2] == pytest.approx(robot.total_mass * 9.81, rel=0.05)


def test_impulse_reaction_of_an_internal_impulse_is_the_momentum_change():
    robot = cached_robot("humanoid7_foot")
    q0, v0 = initial_state(robot)

    def decide(q, v):
        return np.array([1.0, -2.0, 0.5])

    tr = simulate(robot, SafeFallController(robot, "two_sets", decide), q0, v0, 5.0)
    out = impulse_reactions(robot, tr)
    assert [o["label"] for o in out] == ["first set", "braking set"]
    e = tr.events[0]
    J = pin.jacobianCenterOfMass(robot.model, robot.model.createData(), e.q)
    lam = robot.total_mass * J @ (e.v_plus - e.v_minus)
    assert np.allclose(out[0]["impulse_Ns"], lam, atol=1e-9)


def test_stance_foot_sits_on_the_floor():
    robot = cached_robot("g1_29dof_rev_1_0")
    cm = build_contact_model(robot, detectors=False)
    q0, v0 = initial_state(robot)
    run = simulate_contact(cm, q0, v0, None, t_max=0.01)
    d = mujoco.MjData(cm.model)
    cm.set_state(d, q0, v0)
    # the foot's lowest point on the floor: the contact point lifted by the spheres' radius part
    assert stance_lowest_point(cm, d) == pytest.approx(0.0, abs=1e-12)
    assert 0.0 < cm.z_shift < 0.005
    assert len(run.t) >= 2


def test_bad_input_is_one_line_exit_2(capsys):
    with pytest.raises(ContactModelError, match="friction"):
        build_contact_model(cached_robot("humanoid7_foot"), friction=0.0)
    with pytest.raises(ContactModelError, match="collision"):
        build_contact_model(load_robot("humanoid7"))
    for argv in (
        ["safe-fall", "validate", "humanoid7", "--change", "10"],
        ["safe-fall", "validate", "humanoid7_foot", "--change", "10", "--friction", "-0.1"],
        ["safe-fall", "validate", "humanoid7_foot", "--change", "10", "--friction", "nan"],
        ["safe-fall", "validate", "humanoid7_foot", "--change", "10", "--contact-feasible",
         "--friction", "0"],
        ["safe-fall", "validate", "humanoid7_foot", "--change", "10", "--contact-feasible",
         "--contact-until", "20"],
    ):  # fmt: skip
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and err.startswith("impctl:")
    assert issubclass(ContactModelError, ImpctlError) and issubclass(ContactModelError, ValueError)


@pytest.mark.slow
def test_validate_cli_writes_measurements(tmp_path, capsys):
    out, html = tmp_path / "v.json", tmp_path / "v.html"
    assert main(["safe-fall", "validate", "humanoid7_foot", "--change", "10", "--json", str(out),
                 "--realisation", "ideal", "--animate", str(html)]) == 0  # fmt: skip
    m = json.loads(out.read_text())
    assert m["planned"]["change_deg"] == pytest.approx(10.0, abs=0.1)
    x = m["contact"]["ideal"]
    psi_def = m["planned"]["psi_default_deg"]
    change = (x["psi_E_deg"] - psi_def + 180.0) % 360.0 - 180.0
    assert x["change_deg"] == pytest.approx(change, abs=1e-9)
    assert x["error_deg"] == pytest.approx(change - 10.0, abs=1e-9)
    assert x["slip_m"] >= 0.0 and x["max_slip_m"] >= x["slip_m"]
    page = html.read_text(encoding="utf-8")
    assert "MuJoCo (ideal)" in page and "planned (point foot)" in page


def test_support_pivot_is_the_sole_corner_the_robot_tips_over():
    """G1 stands over its left toe edge with the COM to the right: it tips over the corner."""
    from impctl.safe_fall.floor.foot_pivot import rerooted_at_support, support_pivot

    robot = cached_robot("g1_29dof_rev_1_0")
    q0, v0 = initial_state(robot)
    cm = build_contact_model(robot, detectors=False)
    point, dist = support_pivot(cm, q0, v0)
    assert dist == pytest.approx(0.03, abs=1e-3)  # the toe spheres are at y = ±0.03 m
    moved = rerooted_at_support(robot, cm, q0, v0)
    assert moved is not None
    # same joint values, same pose: only the origin moved to the support point
    assert np.allclose(moved.com(q0) + point, robot.com(q0), atol=2e-3)
    cm2 = build_contact_model(moved, detectors=False)
    assert support_pivot(cm2, q0, v0)[1] < 1e-6
    h7 = cached_robot("humanoid7_foot")
    q, v = initial_state(h7)
    assert support_pivot(build_contact_model(h7), q, v)[1] < 1e-9


def test_pinned_pivot_replay_reproduces_the_planned_change():
    """With the pivot held bilaterally, MuJoCo's replay of a planned fall lands as planned."""
    from impctl.angles import wrap_angle
    from impctl.safe_fall.point_foot.nominal import default_fall_direction
    from impctl.safe_fall.point_foot.online import SafeFallPlanner

    robot = cached_robot("humanoid7_foot")
    q0, v0 = initial_state(robot)
    psi_def, qA, vA = default_fall_direction(robot, q0, v0)
    cm = build_contact_model(robot, detectors=False, pinned=True)
    for change in (10.0, -10.0):
        vp, shot, _, _ = SafeFallPlanner(robot).refine(qA, vA, psi_def + math.radians(change))
        run = simulate_contact(cm, q0, v0, vp[robot.active_idx], realisation="ideal")
        achieved = math.degrees(wrap_angle(math.radians(run.psi_E_deg) - psi_def))
        assert run.reached_phi_E and run.slip_m < 1e-3  # the pin gives way ~2 cm, then holds
        assert abs(achieved - math.degrees(wrap_angle(shot.psi_E - psi_def))) < 1.0


def test_pinned_replay_converges_at_first_order_in_the_pin_time_constant():
    """The pinned replay's miss is the soft pin giving way: halving its time constant halves it.

    humanoid7_foot +20 deg (the largest impulse sets): 2.59, 1.70, 1.04 deg at 2, 1, 0.5 ms
    measured; with the step a tenth of the time constant, the miss falls by a factor 1.5–2.5 per
    halving and is under 1.1 deg at 0.5 ms (0.34 deg at 0.125 ms).
    """
    from impctl.angles import wrap_angle
    from impctl.safe_fall.point_foot.nominal import default_fall_direction
    from impctl.safe_fall.point_foot.online import SafeFallPlanner

    robot = cached_robot("humanoid7_foot")
    q0, v0 = initial_state(robot)
    psi_def, qA, vA = default_fall_direction(robot, q0, v0)
    vp, shot, _, _ = SafeFallPlanner(robot).refine(qA, vA, psi_def + math.radians(20.0))
    planned = math.degrees(wrap_angle(shot.psi_E - psi_def))
    miss = []
    for tc in (2e-3, 1e-3, 5e-4):
        cm = build_contact_model(
            robot, detectors=False, pinned=True, pin_time_constant=tc, timestep=tc / 10
        )
        run = simulate_contact(cm, q0, v0, vp[robot.active_idx], realisation="ideal")
        achieved = math.degrees(wrap_angle(math.radians(run.psi_E_deg) - psi_def))
        miss.append(abs(achieved - planned))
    assert miss[0] > 1.5  # the default pin (2 ms) gives way: the miss is real, not noise
    for coarse, fine in zip(miss, miss[1:]):
        assert 1.4 < coarse / fine < 2.6, miss
    assert miss[-1] < 1.1


def test_contact_model_refuses_a_non_positive_time_constant_or_step():
    robot = cached_robot("humanoid7_foot")
    with pytest.raises(ContactModelError, match="pin time constant"):
        build_contact_model(robot, detectors=False, pin_time_constant=0.0)
    with pytest.raises(ContactModelError, match="timestep"):
        build_contact_model(robot, detectors=False, timestep=math.nan)


@pytest.mark.slow
def test_contact_feasible_request_outside_its_range_is_one_line_exit_2(capsys):
    """+30 deg on humanoid7_foot cannot stay in the mu = 0.8 cone up to phi = 31 deg."""
    argv = ["safe-fall", "validate", "humanoid7_foot", "--change", "30", "--contact-feasible",
            "--contact-until", "31"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("impctl:")
    assert "friction cone of mu = 0.8" in err and "outside the range" in err


def _sole_heights(robot, sole, traj, after_t):
    """Lowest height of the sole's points above the floor at every step after ``after_t``."""
    d = robot.model.createData()
    pts = np.array(sole["sole_points"])
    out = []
    for t, q in zip(traj.t, traj.q):
        if t <= after_t:
            continue
        pin.forwardKinematics(robot.model, d, q)
        M = d.oMi[sole["sole_joint"]]
        out.append(float(np.min((pts @ M.rotation.T + M.translation)[:, 2]) - sole["floor_z"]))
    return np.array(out)


def test_robot_pivoting_at_the_edge_end_is_the_same_pose_moved():
    """Same joint values, same orientation; the body moves by −R_foot(q) c (c: the new pivot)."""
    from impctl.safe_fall.floor.contact_plan import edge_ends, robot_pivoting_at

    robot = cached_robot("humanoid7_foot")
    q0, v0 = initial_state(robot)
    cm = build_contact_model(robot, detectors=False)
    ends = edge_ends(cm, q0, v0)
    assert ends is not None and np.allclose(np.sort(np.abs(ends[:, 1])), [0.1, 0.1], atol=1e-9)
    end = robot_pivoting_at(robot, cm, ends[0], q0)
    jid = robot.model.getJointId("gamma")
    d = robot.model.createData()
    pin.forwardKinematics(robot.model, d, q0)
    c = d.oMi[jid].actInv(ends[0])  # the end in the foot's frame
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = q0 + rng.normal(0.0, 0.3, q0.shape)
        pin.forwardKinematics(robot.model, d, q)
        R = d.oMi[jid].rotation
        assert np.allclose(end.com(q), robot.com(q) - R @ c, atol=1e-9)
    assert end.total_mass == pytest.approx(robot.total_mass, rel=1e-12)


def test_point_foot_plan_turns_the_sole_through_the_floor_the_edge_end_plan_does_not():
    """+5 deg on humanoid7_foot: the plain plan puts the sole under the floor; the
    contact-feasible plan (mu = 2.5 to phi_C, pivot at the toe edge's end) keeps it above and
    its pivot force in the cone, on every step of the simulated fall."""
    from impctl.safe_fall.floor.contact_plan import plan_contact_feasible, sole_of
    from impctl.safe_fall.point_foot.nominal import default_fall_direction
    from impctl.safe_fall.point_foot.online import SafeFallPlanner

    robot = cached_robot("humanoid7_foot")
    q0, v0 = initial_state(robot)
    mu = 2.5
    psi_def, qA, vA = default_fall_direction(robot, q0, v0)
    vp, _, _, _ = SafeFallPlanner(robot).refine(qA, vA, psi_def + math.radians(5.0))
    ctrl = SafeFallController(robot, "two_sets", lambda q, v: vp[robot.active_idx])
    plain = simulate(robot, ctrl, q0, v0, 5.0, options=SimOptions(rtol=1e-10))
    t_A = plain.events[0].t
    sole = sole_of(build_contact_model(robot, detectors=False), q0, v0)
    assert np.min(_sole_heights(robot, sole, plain, t_A)) < -0.01  # > 1 cm through the floor
    plan, end, rec = plan_contact_feasible(robot, q0, v0, 5.0, friction=mu, pivot="edge-end")
    assert rec["pivot"].startswith("edge end") and end is not robot
    assert abs(plan.metrics["change_deg"] - 5.0) < 0.5
    tr = plan.controlled
    t_A = tr.events[0].t
    sole_end = sole_of(build_contact_model(end, detectors=False), q0, v0)
    heights = _sole_heights(end, sole_end, tr, t_A)
    phi = np.array([math.degrees(FallFlow(end).phi(q)) for q, t in zip(tr.q, tr.t) if t > t_A])
    upto_C = phi <= 70.0
    assert upto_C.sum() > 10
    # the planner samples every 2.5 deg; between its samples the sole may dip by < 1 mm
    assert np.min(heights[upto_C]) > -1e-3
    gr = ground_reaction(end, tr)
    after = [i for i in range(len(tr.t)) if tr.t[i] > t_A and gr.phi_deg[i] <= 70.0]
    assert max(float(gr.friction_ratio[i]) for i in after) <= mu


def test_validate_pin_ms_sets_the_reference_pin_and_refuses_zero(tmp_path, capsys):
    out = tmp_path / "v.json"
    argv = ["safe-fall", "validate", "humanoid7_foot", "--change", "10", "--realisation",
            "ideal", "--pin-ms", "0.5", "--json", str(out)]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    # the first set of the +10 deg plan needs Lambda_z = -10.0 N·s: the floor would have to pull
    line = next(x for x in text.splitlines() if "pivot impulses the plan needs" in x)
    assert "first set Lambda_z -10.0 N·s (the floor would have to pull)" in line
    pinned = json.loads(out.read_text())["pinned_pivot_ideal"]
    assert pinned["pin_time_constant_s"] == pytest.approx(5e-4)
    assert abs(pinned["difference_to_plan_deg"]) < 0.1  # 0.037 deg measured at 0.5 ms
    capsys.readouterr()
    for tiny in ("0", "2.2250738585072014e-308"):  # the second overflowed the step count
        assert main(argv[:-4] + ["--pin-ms", tiny]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "--pin-ms" in err and "0.01 ≤ x ≤ 1000 [ms]" in err, err


def test_the_pin_time_constant_bound_is_the_contact_models():
    """The command line states the contact model's bound without importing MuJoCo."""
    from impctl.commands.safe_fall import validate as cli
    from impctl.safe_fall.floor import mujoco_model

    assert cli.MIN_PIN_TIME_CONSTANT == mujoco_model.MIN_PIN_TIME_CONSTANT
    with pytest.raises(ContactModelError, match="pin time constant must be"):
        mujoco_model.build_contact_model(cached_robot("humanoid7_foot"), pin_time_constant=1e-308)
