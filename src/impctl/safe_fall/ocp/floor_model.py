"""The floor OCP's model: a free flyer on the stance foot and the sole's contact sets.

The planner's robot stands on a pivot with three passive z-x-z Euler angles (Eq. 5.2);
:func:`free_flyer_model` replaces them by a free flyer on the body they carry (the stance foot,
the MuJoCo model's free body). :class:`FloorModel` adds a frame at every point of the stance
geometry that can touch the floor (:func:`~impctl.safe_fall.floor.mujoco_model.stance_points`)
and takes the contact set of each node from the default (zero-torque) fall in MuJoCo
(:func:`contact_schedule`): the points within :data:`ON_FLOOR` of the floor, as a corner, an
edge's two ends, or a flat sole (:func:`support_set`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import OcpSolverError
from impctl.safe_fall.floor.mujoco_model import ContactModel, stance_points
from impctl.safe_fall.floor.profiles import FloorRollouts

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "COLLINEAR",
    "ON_FLOOR",
    "FloorModel",
    "contact_schedule",
    "free_flyer_model",
    "support_set",
]

FloatArray = NDArray[np.float64]

#: A sole point this close to the floor in the default fall is in contact [m] (MuJoCo's soft
#: contact lets a loaded point sink about 1 mm).
ON_FLOOR = 2e-3
#: Sole points on the floor whose spread across their line is below this form an edge [m].
COLLINEAR = 2e-3


def free_flyer_model(robot: Robot) -> tuple[pin.Model, list[int]]:
    """The planner's model with its passive z-x-z pivot replaced by a free flyer.

    The free flyer carries the body of the joint ``gamma`` (the stance foot), so the MuJoCo
    model's free body and this root are one body; every other joint, body and frame is copied.

    Args:
        robot: A safe-fall robot whose passive joints are ``alpha, beta, gamma`` (Eq. 5.2).

    Returns:
        (model, active): the model (nq = 7 + n_a, nv = 6 + n_a) and, per active coordinate of
        the robot, its index among the model's actuated joints (the control vector's order).

    Raises:
        OcpSolverError: The robot has no ``gamma`` joint, or an active joint is not a
            one-dof joint.
    """
    src = robot.model
    if not src.existJointName("gamma"):
        raise OcpSolverError(f"{robot.name}: the floor OCP needs the z-x-z pivot joint 'gamma'")
    g = int(src.getJointId("gamma"))
    out = pin.Model()
    out.name = src.name
    ff = out.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root_joint")
    out.appendBodyToJoint(ff, src.inertias[g], pin.SE3.Identity())
    new_id = {g: ff}
    for j in range(g + 1, src.njoints):
        parent = int(src.parents[j])
        if parent not in new_id:
            raise OcpSolverError(f"{robot.name}: joint {src.names[j]} is not below the foot")
        jm = src.joints[j]
        if jm.nq != 1 or jm.nv != 1:
            raise OcpSolverError(f"{robot.name}: joint {src.names[j]} is not a one-dof joint")
        nid = out.addJoint(
            new_id[parent],
            jm,
            src.jointPlacements[j],
            src.names[j],
            src.effortLimit[jm.idx_v : jm.idx_v + 1],
            src.velocityLimit[jm.idx_v : jm.idx_v + 1],
            src.lowerPositionLimit[jm.idx_q : jm.idx_q + 1],
            src.upperPositionLimit[jm.idx_q : jm.idx_q + 1],
        )
        out.appendBodyToJoint(nid, src.inertias[j], pin.SE3.Identity())
        new_id[j] = nid
    for f in src.frames:
        pj = int(f.parentJoint)
        if pj in new_id and f.name not in ("universe",) and not out.existFrame(f.name):
            out.addFrame(pin.Frame(f.name, new_id[pj], f.placement, pin.FrameType.OP_FRAME), False)
    idx_v = {
        int(src.joints[j].idx_v): int(out.joints[new_id[j]].idx_v) - 6 for j in new_id if j != g
    }
    active = [idx_v[int(i)] for i in robot.active_idx]
    return out, active


def support_set(points: FloatArray) -> tuple[int, ...]:
    """The contact set of the sole points on the floor: a corner, an edge's two ends, or all.

    Args:
        points: World points of the sole, shape (k, 3) [m].

    Returns:
        The indices of the points within :data:`ON_FLOOR` of the floor, reduced to the two
        extremes when they lie on one line (within :data:`COLLINEAR`): an edge's ends.
    """
    on = np.flatnonzero(points[:, 2] < ON_FLOOR)
    if len(on) <= 2:
        return tuple(int(i) for i in on)
    xy = points[on, :2] - points[on, :2].mean(axis=0)
    _, sv, vt = np.linalg.svd(xy, full_matrices=False)
    if sv[1] / math.sqrt(len(on)) > COLLINEAR:
        return tuple(int(i) for i in on)
    t = xy @ vt[0]
    return tuple(sorted((int(on[int(np.argmin(t))]), int(on[int(np.argmax(t))]))))


def contact_schedule(
    cm: ContactModel, fr: FloorRollouts, times: FloatArray
) -> tuple[list[tuple[int, ...]], list[FloatArray]]:
    """The stance sole's contact set in the default fall at each of ``times``.

    Args:
        cm: The contact model (every body pushes).
        fr: The rollouts from the detection state (its default, limp fall).
        times: Node times from detection [s].

    Returns:
        (sets, qpos): per time, :func:`support_set` of the stance points
        (:func:`~impctl.safe_fall.floor.mujoco_model.stance_points`), and the MuJoCo qpos
        there; past the default landing, those at the landing.
    """
    states = fr.default.states[0]
    nq = cm.model.nq
    d = mujoco.MjData(cm.model)
    sets, where = [], []
    for t in times:
        k = min(int(round(t / fr.dt)), len(states)) - 1
        qpos = fr.start[1 : 1 + nq] if k < 0 else states[k, 1 : 1 + nq]
        d.qpos[:] = qpos
        mujoco.mj_kinematics(cm.model, d)
        sets.append(support_set(stance_points(cm, d)))
        where.append(np.array(qpos, float))
    return sets, where


class FloorModel:
    """The free-flyer model of a robot on the floor, its sole frames and contact schedule.

    Args:
        cm: The contact model (every body pushes).
        fr: The rollouts from the detection state (its start state and default fall).
        times: Node times from detection [s].

    Attributes:
        model, data: The free-flyer Pinocchio model (with the sole frames) and its data.
        active: Per active coordinate of the robot, its index in the control vector.
        points_local: The stance points in the foot's body frame, shape (k, 3) [m].
        point_frames: The frame id of each stance point.
        schedule: The contact set of each node (:func:`contact_schedule`).
        x0: The MuJoCo start state as (q, v) of :attr:`model` (free flyer: local velocities).

    Raises:
        OcpSolverError: From :func:`free_flyer_model`.
    """

    def __init__(self, cm: ContactModel, fr: FloorRollouts, times: FloatArray) -> None:
        self.cm = cm
        self.fr = fr
        self.model, self.active = free_flyer_model(cm.robot)
        self.data = self.model.createData()
        self._add_sole_frames()
        self.x0 = self._start_state()
        self.schedule, where = contact_schedule(cm, fr, times)
        self._flat_pose: dict[tuple[int, ...], FloatArray] = {}
        for sched, qpos in zip(self.schedule, where):  # frames before Crocoddyl copies the model
            if len(sched) >= 3 and sched not in self._flat_pose:
                self._flat_pose[sched] = qpos
                self.sole_frame(sched, self.x0)

    def _add_sole_frames(self) -> None:
        """A frame at each stance point (in the foot's body) and one at the sole's centre."""
        cm = self.cm
        d = mujoco.MjData(cm.model)
        mujoco.mj_setState(cm.model, d, self.fr.start, int(self.fr.state_spec))
        mujoco.mj_kinematics(cm.model, d)
        R = d.xmat[cm.root_body].reshape(3, 3)
        p = d.xpos[cm.root_body]
        pts = stance_points(cm, d)
        self.points_local = (pts - p) @ R  # [m], foot body frame
        self.point_frames = [
            self.model.addFrame(
                pin.Frame(f"sole_point_{i}", 1, pin.SE3(np.eye(3), x), pin.FrameType.OP_FRAME),
                False,
            )
            for i, x in enumerate(self.points_local)
        ]
        self.data = self.model.createData()

    def sole_frame(self, idx: tuple[int, ...], x0: FloatArray) -> tuple[int, pin.SE3, FloatArray]:
        """A 6D contact frame at the centroid of the points ``idx``, its z up where they lie flat.

        Returns:
            (frame id, its world placement at ``x0``, the sole's (length, width) [m]).
        """
        w, x, y, z = self._flat_pose[idx][3:7]
        Rb = pin.Quaternion(w, x, y, z).toRotationMatrix()  # the body where the sole is flat
        loc = self.points_local[list(idx)]
        c = loc.mean(axis=0)
        R = Rb.T  # the frame's axes are the world's there
        world = loc @ Rb.T
        span = world[:, :2].max(axis=0) - world[:, :2].min(axis=0)
        q = x0[: self.model.nq]
        name = f"sole_{'_'.join(map(str, idx))}"
        if self.model.existFrame(name):
            fid = int(self.model.getFrameId(name))
        else:
            fid = self.model.addFrame(
                pin.Frame(name, 1, pin.SE3(R, c), pin.FrameType.OP_FRAME), False
            )
            self.data = self.model.createData()
        pin.framesForwardKinematics(self.model, self.data, q)
        return fid, self.data.oMf[fid].copy(), span

    def _start_state(self) -> FloatArray:
        """The MuJoCo start state as this model's x = (q, v)."""
        nq, nv = self.cm.model.nq, self.cm.model.nv
        s = self.fr.start
        return self.state_of(s[1 : 1 + nq], s[1 + nq : 1 + nq + nv])

    def state_of(self, qpos: FloatArray, qvel: FloatArray) -> FloatArray:
        """A MuJoCo state (qpos, qvel) as this model's x = (q, v) (free flyer: local twist)."""
        cm = self.cm
        w, x, y, z = qpos[3:7]
        Rb = pin.Quaternion(w, x, y, z).toRotationMatrix()
        q = np.zeros(self.model.nq)
        v = np.zeros(self.model.nv)
        q[:3] = qpos[:3]
        q[3:7] = [x, y, z, w]
        v[:3] = Rb.T @ qvel[:3]  # MuJoCo: world linear velocity of the body origin
        v[3:6] = qvel[3:6]  # MuJoCo: angular velocity in the body frame
        q[7 + np.asarray(self.active)] = qpos[cm.active_qpos]
        v[6 + np.asarray(self.active)] = qvel[cm.active_dof]
        return np.concatenate([q, v])

    def turned(self, x: FloatArray, pivot: FloatArray, angle: float) -> FloatArray:
        """The state turned about the vertical through ``pivot`` by ``angle`` [rad]."""
        Rz = pin.utils.rotate("z", angle)
        q = x[: self.model.nq].copy()
        M = pin.XYZQUATToSE3(q[:7])
        p0 = np.array([pivot[0], pivot[1], 0.0])
        M = pin.SE3(Rz @ M.rotation, Rz @ (M.translation - p0) + p0)
        q[:7] = pin.SE3ToXYZQUAT(M)
        return np.concatenate([q, x[self.model.nq :]])

    def phases(self, end: int | None = None) -> tuple[tuple[int, str], ...]:
        """The contact phases of :meth:`schedule_on`: (first node, kind) per phase.

        The kind is ``flat``, ``edge``, ``corner`` or ``flight``.
        """
        label = {0: "flight", 1: "corner", 2: "edge"}
        sched = self.schedule_on(end)
        return tuple(
            (k, label.get(len(c), "flat"))
            for k, c in enumerate(sched)
            if k == 0 or c != sched[k - 1]
        )

    def schedule_on(self, end: int | None) -> list[tuple[int, ...]]:
        """The contact sets per node, every edge replaced by its ``end`` (0, 1; None: kept)."""
        if end is None:
            return list(self.schedule)
        return [(s[end],) if len(s) == 2 else s for s in self.schedule]
