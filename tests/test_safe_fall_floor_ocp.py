"""The contact OCP on the floor (impctl.safe_fall.ocp.floor_*): its model, problem and replay."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("mujoco.rollout")

from conftest import cached_robot  # noqa: E402
from impctl.errors import OcpSolverError  # noqa: E402
from impctl.safe_fall.floor.mujoco_model import build_contact_model  # noqa: E402
from impctl.safe_fall.floor.profiles import FloorRollouts  # noqa: E402
from impctl.safe_fall.ocp import common as ocp_common  # noqa: E402
from impctl.safe_fall.ocp.floor_model import (  # noqa: E402
    FloorModel,
    free_flyer_model,
    support_set,
)
from impctl.safe_fall.run import initial_state  # noqa: E402

needs_crocoddyl = pytest.mark.skipif(
    not ocp_common.crocoddyl_available(), reason="crocoddyl is not installed"
)


def _floor(name="humanoid7_foot"):
    robot = cached_robot(name)
    q0, v0 = initial_state(robot)
    cm = build_contact_model(robot, 0.8, every_body_pushes=True, timestep=1e-3)
    return robot, cm, q0, v0


def _pivot_to_free_flyer(robot, model, active, q, v):
    """The pivot model's (q, v) as the free-flyer model's: gamma's placement and local twist."""
    d = robot.model.createData()
    g = robot.model.getJointId("gamma")
    pin.forwardKinematics(robot.model, d, q, v)
    qf = np.zeros(model.nq)
    vf = np.zeros(model.nv)
    qf[:7] = pin.SE3ToXYZQUAT(d.oMi[g])
    vf[:6] = d.v[g].vector
    a = np.asarray(robot.active_idx)
    qf[7 + np.asarray(active)] = q[a]
    vf[6 + np.asarray(active)] = v[a]
    return qf, vf


def test_support_set_names_a_corner_an_edge_and_a_flat_sole():
    up = 0.05
    pts = np.array([[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0, 0.1, up], [0.2, 0.1, up]], float)
    assert support_set(pts) == (0, 2)  # three points on a line: the edge's two ends
    pts[3, 2] = 0.0
    assert support_set(pts) == (0, 1, 2, 3)  # off the line: a flat sole
    pts[:, 2] = [0, up, up, up, up]
    assert support_set(pts) == (0,)
    pts[0, 2] = up
    assert support_set(pts) == ()


def test_free_flyer_model_refuses_a_robot_without_the_pivot_joints():
    with pytest.raises(OcpSolverError, match="z-x-z pivot joint 'gamma'"):
        free_flyer_model(cached_robot("acrobot"))


@pytest.mark.parametrize("name", ["humanoid7_foot", "g1_29dof_rev_1_0"])
def test_free_flyer_pinned_at_its_origin_has_the_pivot_models_dynamics(name):
    """Held at the contact point by a rigid 3D contact (KKT), the free flyer is the pivot model:
    same mass and COM, and the same active accelerations as ``pin.aba`` of the pivot model."""
    robot = cached_robot(name)
    model, active = free_flyer_model(robot)
    data = model.createData()
    fid = model.addFrame(pin.Frame("origin", 1, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    data = model.createData()
    assert pin.computeTotalMass(model) == pytest.approx(pin.computeTotalMass(robot.model))
    rng = np.random.default_rng(7)
    a = np.asarray(robot.active_idx)
    for _ in range(3):
        q = robot.neutral() + rng.uniform(-0.5, 0.5, robot.nq)
        v = rng.uniform(-1.0, 1.0, robot.nv)
        tau = np.zeros(robot.nv)
        tau[a] = rng.uniform(-5.0, 5.0, len(a))
        qf, vf = _pivot_to_free_flyer(robot, model, active, q, v)
        c_pivot = pin.centerOfMass(robot.model, robot.model.createData(), q)
        assert pin.centerOfMass(model, data, qf) == pytest.approx(c_pivot, abs=1e-12)
        M = pin.crba(model, data, qf)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(model, data, qf, vf)
        pin.computeJointJacobians(model, data, qf)
        pin.forwardKinematics(model, data, qf, vf, np.zeros(model.nv))
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        gamma = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
        tf = np.zeros(model.nv)
        tf[6 + np.asarray(active)] = tau[a]
        K = np.block([[M, J.T], [J, np.zeros((3, 3))]])
        sol = np.linalg.solve(K, np.concatenate([tf - h, -gamma]))
        ddq = pin.aba(robot.model, robot.model.createData(), q, v, tau)
        assert sol[6 + np.asarray(active)] == pytest.approx(ddq[a], rel=1e-8, abs=1e-8)


def test_floor_model_starts_where_mujoco_does_on_the_toe_edge():
    robot, cm, q0, v0 = _floor()
    fr = FloorRollouts(cm, q0, v0)
    fm = FloorModel(cm, fr, np.array([0.0, 0.2, 0.4]))
    qf = fm.x0[: fm.model.nq]
    com = fr.default.sensordata[0][0, cm.com_sensor : cm.com_sensor + 3]
    assert pin.centerOfMass(fm.model, fm.data, qf) == pytest.approx(com, abs=1e-6)
    # humanoid7_foot leans on its toe edge: two corners on the floor, the edge kept by the limp fall
    assert fm.schedule == [fm.schedule[0]] * 3 and len(fm.schedule[0]) == 2
    pin.framesForwardKinematics(fm.model, fm.data, qf)
    for i in fm.schedule[0]:
        assert fm.data.oMf[fm.point_frames[i]].translation[2] == pytest.approx(0.0, abs=1e-6)
    assert fm.phases() == ((0, "edge"),) and fm.phases(0) == ((0, "corner"),)
    turned = fm.turned(fm.x0, fr.pivot, math.radians(30.0))
    c = pin.centerOfMass(fm.model, fm.data, turned[: fm.model.nq]) - fr.pivot
    c0 = com - fr.pivot
    assert math.degrees(math.atan2(c[1], c[0]) - math.atan2(c0[1], c0[0])) == pytest.approx(30.0)
    assert c[2] == pytest.approx(c0[2])


@needs_crocoddyl
def test_zero_torque_contact_fall_follows_the_mujoco_default_fall():
    """Crocoddyl's edge-contact dynamics without torque land where MuJoCo's limp fall does
    (measured 1.8 cm apart at the landing, the soft floor against the rigid edge)."""
    from impctl.safe_fall.ocp.floor_ocp import FloorOCP
    from impctl.safe_fall.ocp.floor_problem import shooting_problem

    robot, cm, q0, v0 = _floor()
    ocp = FloorOCP(cm, q0, v0)
    problem, x0 = shooting_problem(ocp, ocp.psi_ref, 1e4, 1e-3)
    xs = problem.rollout([np.zeros(m.nu) for m in problem.runningModels])
    c = pin.centerOfMass(ocp.fm.model, ocp.fm.data, np.asarray(xs[-1])[: ocp.fm.model.nq])
    assert np.linalg.norm(c - ocp.default.com) < 0.03
    assert ocp.predicted_change(xs[-1], ocp.psi_ref) == pytest.approx(0.0, abs=0.5)
    zero = np.zeros((ocp.N, ocp.na))
    landing, vratio, _ = ocp.replay(zero)
    assert landing.com_azimuth_deg == pytest.approx(ocp.default.com_azimuth_deg, abs=1e-9)
    assert vratio < 1.0
    # the stepped replay (feedback path) with zero gains records what mujoco.rollout does
    K = [np.zeros((m.nu, m.state.ndx)) for m in problem.runningModels]
    stepped = ocp.replay(zero, (problem.runningModels[0].state, list(xs), K, 0.0))
    assert stepped[0].t_impact == landing.t_impact and stepped[0].body == landing.body
    assert stepped[0].com_azimuth_deg == pytest.approx(landing.com_azimuth_deg, abs=1e-9)
    assert stepped[1:] == pytest.approx((vratio, _), abs=1e-12)


@needs_crocoddyl
def test_floor_ocp_refuses_a_non_positive_node_interval():
    from impctl.safe_fall.ocp.floor_ocp import FloorOCP

    robot, cm, q0, v0 = _floor()
    with pytest.raises(OcpSolverError, match="node_dt must be a positive number"):
        FloorOCP(cm, q0, v0, node_dt=0.0)


@needs_crocoddyl
@pytest.mark.slow
def test_on_a_corner_the_range_end_lands_where_the_ocp_predicts_within_limits():
    """humanoid7_foot rolled onto a toe corner: the far target −60° gives a landing about −50°,
    replayed open loop in MuJoCo within the limits and within 3° of the OCP's prediction
    (measured −49.3° vs −50.7°; +48.5° vs +49.3° on the other corner)."""
    from impctl.safe_fall.ocp.floor_ocp import FloorOCP

    robot, cm, q0, v0 = _floor()
    ocp = FloorOCP(cm, q0, v0)
    r = ocp.solve(direction=-1, stances=(1,))
    assert ocp.within_limits(r), r.to_dict()
    assert r.phases == ((0, "corner"),)
    assert r.change_deg < -30.0
    assert abs(r.change_deg - r.predicted_change_deg) < 3.0
    assert r.max_torque_ratio <= 1.0 + 1e-9


@needs_crocoddyl
@pytest.mark.slow
def test_on_its_edge_humanoid7_foot_cannot_turn_its_landing():
    """A finding: with the toe edge held (two non-slipping point contacts, a hinge), no torque
    within the box moves the predicted landing (waist and shoulder turn bodies whose COM is on
    their axes); the turns come from the foot rolling onto a corner or slipping."""
    from impctl.safe_fall.ocp.floor_ocp import FloorOCP

    robot, cm, q0, v0 = _floor()
    ocp = FloorOCP(cm, q0, v0)
    r = ocp.solve(target_change_deg=10.0, stances=(None,), max_iter=60)
    assert r.phases == ((0, "edge"),)
    assert abs(r.predicted_change_deg) < 0.5


@needs_crocoddyl
def test_a_flat_sole_is_one_6d_contact_with_a_wrench_cone():
    """Talos's default fall ends with its soles flat on the floor: those nodes hold one
    ContactModel6D at the sole's centre, with the wrench cone of the sole's rectangle, and the
    zero-torque contact rollout stays finite through them."""
    from impctl.safe_fall.ocp.floor_ocp import FloorOCP
    from impctl.safe_fall.ocp.floor_problem import shooting_problem

    robot, cm, q0, v0 = _floor("talos_reduced")
    ocp = FloorOCP(cm, q0, v0)
    flat = [k for k, s in enumerate(ocp.fm.schedule) if len(s) >= 3]
    assert flat and ocp.fm.phases()[0] == (0, "edge")
    problem, _ = shooting_problem(ocp, ocp.psi_ref, 1e4, 1e-3)
    dam = problem.runningModels[flat[0]].differential
    contacts = dam.contacts.contacts.todict()
    assert list(contacts) == ["sole"] and contacts["sole"].contact.nc == 6
    costs = dam.costs.costs.todict()
    assert "cone_sole" in costs and costs["cone_sole"].cost.residual.nr == 17  # 4 facets + CoP
    xs = problem.rollout([np.zeros(m.nu) for m in problem.runningModels])
    assert np.all(np.isfinite(np.asarray(xs)))


@needs_crocoddyl
def test_the_impact_node_is_a_plastic_impact_solved_by_kkt():
    """Crocoddyl's impulse dynamics on the sole points equal the KKT impact
    [M Jᵀ; J 0] [v⁺; −Λ] = [M v⁻; 0]: q kept, the points at rest after, momentum changed by JᵀΛ
    only, kinetic energy lost, not gained; inserted only where a contact set gains a point."""
    from impctl.safe_fall.ocp.floor_ocp import FloorOCP
    from impctl.safe_fall.ocp.floor_problem import CONTACT_DAMPING, impulse_model, shooting_problem

    robot, cm, q0, v0 = _floor()
    ocp = FloorOCP(cm, q0, v0)
    # the start-up guard compared a contact as the nodes pose it (3D at a stance point)
    chk = ocp.dynamics_check
    assert chk.contact_states > 0 and chk.contact_error <= 1e-9 and chk.contact.startswith("3D")
    fm = ocp.fm
    model = fm.model
    state = ocp.cr.StateMultibody(model)
    q = fm.x0[: model.nq]
    v = fm.x0[model.nq :] + np.random.default_rng(0).normal(0.0, 0.5, model.nv)
    x = np.concatenate([q, v])
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    for sched in [(0,), tuple(fm.schedule[0])]:  # a corner, the toe edge (rank 5 of 6)
        imp = impulse_model(ocp, state, sched, fm.x0)
        d = imp.createData()
        imp.calc(d, x)
        q_after, v_after = np.asarray(d.xnext)[: model.nq], np.asarray(d.xnext)[model.nq :]
        J = np.vstack(
            [
                pin.getFrameJacobian(model, data, fm.point_frames[i], pin.LOCAL_WORLD_ALIGNED)[:3]
                for i in sched
            ]
        )
        Minv_Jt = np.linalg.solve(M, J.T)
        lam = np.linalg.solve(J @ Minv_Jt + CONTACT_DAMPING * np.eye(len(J)), -J @ v)
        v_kkt = v + Minv_Jt @ lam
        assert q_after == pytest.approx(q, abs=1e-12)
        assert v_after == pytest.approx(v_kkt, rel=1e-7, abs=1e-7)
        assert np.max(np.abs(J @ v_after)) < 1e-6 * max(1.0, np.max(np.abs(J @ v)))
        assert M @ (v_after - v) == pytest.approx(J.T @ lam, rel=1e-6, abs=1e-6)
        assert 0.5 * v_after @ M @ v_after < 0.5 * v @ M @ v
    # humanoid7_foot stays on its edge: no contact begins, no impact node
    problem, _ = shooting_problem(ocp, ocp.psi_ref, 1e4, 1e-3, impulses=True)
    assert all(m.nu > 0 for m in problem.runningModels)
    # a schedule that rolls from a corner onto the edge gains the edge's other end: one impact
    edge = fm.schedule[0]
    fm.schedule = [(edge[0],)] * (ocp.N // 2) + [edge] * (ocp.N - ocp.N // 2)
    problem, _ = shooting_problem(ocp, ocp.psi_ref, 1e4, 1e-3, impulses=True)
    kinds = [m.nu == 0 for m in problem.runningModels]
    assert sum(kinds) == 1 and kinds.index(True) == ocp.N // 2
    assert len(problem.runningModels) == ocp.N + 1
