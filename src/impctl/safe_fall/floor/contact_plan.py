"""Falls planned for a real foot: a unilateral, frictional contact with a finite sole.

The planner's pivot (Sec. 5.2) is a spherical joint. A foot standing on the edge of its sole is
not: while both ends of the edge are loaded it is a hinge about the edge, and a rotation about
any other axis presses one end into the floor and lifts the other, so the foot rolls onto that
end — a point contact there, a spherical pivot again, but half the sole's width away from the
planner's. A point-foot plan that turns the fall rotates the sole through the floor (measured
on humanoid7_foot: a +10 deg plan puts a toe corner 95 mm and a heel corner 184 mm under the
floor by phi_E).

:func:`plan_contact_feasible` plans a fall the floor can carry:

* the pivot impulses and the pivot force along the fall stay inside the friction cone up to a
  lean angle (:class:`~impctl.safe_fall.limits.within_limits.ContactLimits`);
* with ``sole``, the sole's points stay above the floor at every sample (:func:`sole_of`);
* with ``pivot="edge-end"``, the fall to φ̄_A is the hinge about the edge (the point-foot model
  about the edge's middle: both ends at rest) and from φ̄_A on the robot pivots about one end of
  the edge (:func:`~impctl.safe_fall.floor.foot_pivot.edge_ends`,
  :func:`~impctl.safe_fall.floor.foot_pivot.robot_pivoting_at`; the same joint values give the same
  pose up to a translation along the edge, so the state at A carries over). Both ends are tried
  and the feasible plan is kept. φ and ψ are measured from that end (the MuJoCo replay's pivot
  site is there too), the default fall's ψ included.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import UnreachableTargetError
from impctl.safe_fall.floor.foot_pivot import edge_ends, robot_pivoting_at
from impctl.safe_fall.floor.mujoco_model import (
    ContactModel,
    build_contact_model,
    placed_on_floor,
    stance_points,
)
from impctl.safe_fall.point_foot.online import wrap_angle

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "LIFTED_VELOCITY_FACTOR",
    "UNBOUNDED_TORQUE_FACTOR",
    "sole_of",
    "edge_ends",
    "robot_pivoting_at",
    "plan_contact_feasible",
]

FloatArray = NDArray[np.float64]

#: A contact-feasible plan without ``within_limits`` lifts the URDF velocity limits by this
#: factor (the search box of the first set; no limit on the jump or at C) and the torque budget
#: to 10⁶ × effort × Δt: only the friction cone and the sole constrain the first set.
LIFTED_VELOCITY_FACTOR = 10.0
UNBOUNDED_TORQUE_FACTOR = 1e6
#: Sole points higher than this above the floor at the start are left out [m].
SOLE_HEIGHT = 0.1


def sole_of(cm: ContactModel, q0: FloatArray, v0: FloatArray) -> dict[str, Any]:
    """The stance sole for :class:`~impctl.safe_fall.limits.within_limits.ContactLimits`.

    The points of the stance geometry that can touch the floor
    (:func:`~impctl.safe_fall.floor.mujoco_model.stance_points`: box corners, sphere bottoms,
    cylinder rims) no higher than :data:`SOLE_HEIGHT` with the robot placed at (q0, v0),
    expressed in the frame of the joint ``gamma`` (the foot's body), and the floor's height in
    the planner's world (−z_shift).
    """
    d = placed_on_floor(cm, q0, v0)
    r = cm.robot
    jid = int(r.model.getJointId("gamma"))
    data = r.model.createData()
    pin.forwardKinematics(r.model, data, np.asarray(q0, float))
    M = data.oMi[jid]
    pts = stance_points(cm, d)
    pts = pts[pts[:, 2] <= SOLE_HEIGHT] - np.array([0.0, 0.0, cm.z_shift])
    local = (pts - M.translation) @ M.rotation
    return {
        "sole_joint": jid,
        "sole_points": tuple(tuple(float(c) for c in p) for p in local),
        "floor_z": -float(cm.z_shift),
    }


class _StopAtA:
    """The standing phase of a fall, stopped where a lean angle reaches φ̄_A."""

    def __init__(self, robot: Robot, phi) -> None:
        from impctl.safe_fall.point_foot.settings import settings_for

        self.robot = robot
        self.phi = phi
        self.phi_A = math.radians(settings_for(robot).phi_A_deg)
        self._zero = np.zeros(robot.na)
        self.phase = "standing"

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        return self._zero

    def guards(self):
        from impctl.hybrid import Guard

        return [Guard("phi_A", lambda t, q, v: self.phi(q) - self.phi_A, +1)]

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray):
        from impctl.hybrid import Terminate

        return [Terminate("A")]


def _concat(pre, post, first_event):
    """One trajectory: ``pre`` to A, the first set, ``post`` from A on."""
    from dataclasses import replace

    return replace(
        post,
        t=np.concatenate([pre.t, post.t]),
        q=np.vstack([pre.q, post.q]),
        v=np.vstack([pre.v, post.v]),
        tau=np.vstack([pre.tau, post.tau]),
        phase=list(pre.phase) + list(post.phase),
        events=[first_event, *post.events],
        log=list(pre.log) + list(post.log),
        robot=list(pre.robot) + list(post.robot),
    )


def plan_contact_feasible(
    robot: Robot,
    q0: FloatArray,
    v0: FloatArray,
    change_deg: float,
    *,
    friction: float,
    within_limits: bool = False,
    until_deg: float | None = None,
    torque_factor: float = 10.0,
    impulse_duration: float = 0.02,
    sole: bool = True,
    sole_lift: float = 0.0,
    pivot: str = "point",
    cm: ContactModel | None = None,
) -> tuple[Any, Any, dict[str, Any]]:
    """A fall planned so that a foot with friction μ can carry it (no library needed).

    The first impulse set at φ̄_A is chosen by
    :func:`~impctl.safe_fall.limits.within_limits.plan_within_limits` with
    :class:`~impctl.safe_fall.limits.within_limits.ContactLimits` (the pivot's impulses and its
    force
    up to ``until_deg``, default φ̄_C, inside the cone of μ; with ``sole`` the sole above the
    floor), within the URDF limits and the torque budget if ``within_limits``, else with the
    joint limits lifted (:data:`LIFTED_VELOCITY_FACTOR`, :data:`UNBOUNDED_TORQUE_FACTOR`).
    ``pivot="edge-end"`` pivots from A on about an end of the edge the foot stands on (module
    docstring). The fall is then simulated with ideal impulses.

    Args:
        robot: The robot (passive ``alpha, beta, gamma`` at the contact point).
        q0: Initial configuration [rad].
        v0: Initial velocity [rad/s].
        change_deg: Requested change of the fall direction [deg].
        friction: Coulomb friction μ of the foot on the floor (> 0).
        within_limits: Keep the URDF limits and the torque budget too.
        until_deg: Lean angle up to which the fall must stay in the cone [deg] (None: φ̄_C).
        torque_factor: c of the torque budget (with ``within_limits``).
        impulse_duration: Δt of the torque budget [s] (with ``within_limits``).
        sole: Keep the stance sole above the floor.
        sole_lift: Height [m] the sole away from the pivot must keep after the first sample
            (:class:`~impctl.safe_fall.limits.within_limits.ContactLimits`).
        pivot: "point" (the robot's pivot throughout) or "edge-end" (module docstring).
        cm: The contact model of ``robot`` (built if None).

    Returns:
        (plan, robot, info): a :class:`~impctl.safe_fall.run.SafeFallRun` (its ``baseline`` is
        the default fall), the robot the plan pivots about after A (``robot`` itself for
        ``pivot="point"``) and the plan's contact record.

    Raises:
        UnreachableTargetError: No contact-feasible first set lands at the request; the message
            gives the contact-feasible reachable range (of each edge end).
        ContactModelError: Friction ≤ 0, no stance-foot collision geometry.
    """
    from impctl.safe_fall.limits.within_limits import ContactLimits
    from impctl.safe_fall.point_foot.flow import FallFlow
    from impctl.safe_fall.point_foot.online import SafeFallPlanner

    if pivot not in ("point", "edge-end"):
        raise ValueError(f"pivot must be 'point' or 'edge-end', got {pivot!r}")
    cm = build_contact_model(robot, friction, detectors=False) if cm is None else cm
    ContactLimits(float(friction), until_deg=until_deg).check()
    base_flow = FallFlow(robot)
    pl0 = SafeFallPlanner(robot)
    t_end = pl0.settings.t_detect
    candidates: list[tuple[Any, str]] = [(robot, "point")]
    if pivot == "edge-end":
        ends = edge_ends(cm, q0, v0)
        if ends is None:
            raise UnreachableTargetError(
                f"{robot.name} does not stand on an edge of its sole at the start: use "
                "--contact-pivot point",
                closest=None,
            )
        candidates = []
        for k, e in enumerate(ends):
            r_e = robot_pivoting_at(robot, cm, e, q0)
            if r_e is None:
                raise UnreachableTargetError(
                    f"{robot.name}: cannot move the pivot to the end of its edge", closest=None
                )
            candidates.append((r_e, f"edge end {k} at ({e[0]:+.3f}, {e[1]:+.3f}) m"))
    failures: list[str] = []
    for r_p, label in candidates:
        flow_p = FallFlow(r_p)
        # the standing fall: the hinge about the edge (point-foot model about its middle)
        a = _to_phi_of(base_flow, flow_p.phi, q0, v0, math.radians(pl0.settings.phi_A_deg), t_end)
        if a is None:
            raise UnreachableTargetError(
                f"{robot.name} does not fall to phi_A from this state", closest=None
            )
        qA, vA = a
        e = base_flow.to_phi(qA, vA, pl0.phi_E, t_max=pl0.settings.t_max)
        if e is None:
            raise UnreachableTargetError(f"{robot.name}'s default fall does not reach phi_E")
        psi_def = flow_p.psi(e.q)
        try:
            res, kw, t_plan = _plan(
                r_p, qA, vA, psi_def, change_deg, friction, within_limits, until_deg,
                torque_factor, impulse_duration,
                {**sole_of(cm if r_p is robot else build_contact_model(r_p, friction,
                                                                        detectors=False),
                           q0, v0), "sole_lift": float(sole_lift)} if sole else None,
            )  # fmt: skip
        except UnreachableTargetError as exc:
            failures.append(f"{label}: {exc}")
            continue
        plan = _simulate(robot, r_p, flow_p, q0, v0, qA, vA, res, kw, psi_def, change_deg)
        record = _record(res, kw["contact"], within_limits, sole, label, t_plan, pl0)
        return plan, r_p, record
    if len(failures) == 1:
        raise UnreachableTargetError(failures[0].split(": ", 1)[1], closest=None)
    raise UnreachableTargetError("; ".join(failures), closest=None)


def _to_phi_of(flow, phi, q, v, target: float, t_max: float):
    """Free fall of ``flow`` until the lean angle ``phi`` (of another pivot) reaches target."""
    own = flow.phi
    flow.phi = phi  # the integrator reads the lean angle through the instance
    try:
        r = flow.to_phi(q, v, target, t_max=t_max)
    finally:
        flow.phi = own
    return None if r is None else (r.q, r.v)


def _plan(robot: Robot, qA, vA, psi_def, change_deg, friction, within_limits, until_deg,
          torque_factor, impulse_duration, sole):  # fmt: skip
    from impctl.safe_fall.limits.within_limits import ContactLimits, plan_within_limits
    from impctl.safe_fall.point_foot.online import SafeFallPlanner

    contact = ContactLimits(float(friction), until_deg=until_deg, **(sole or {}))
    planner = SafeFallPlanner(robot)
    kw: dict[str, Any] = {"contact": contact, "psi_reference": psi_def}
    if within_limits:
        kw.update(torque_factor=torque_factor, impulse_duration=impulse_duration)
    else:
        kw.update(
            velocity_limit=LIFTED_VELOCITY_FACTOR * robot.velocity_limit[robot.active_idx],
            torque_factor=UNBOUNDED_TORQUE_FACTOR,
            limit_braking=False,
            limit_first_jump=False,
        )
    t0 = time.perf_counter()
    target = wrap_angle(psi_def + math.radians(change_deg))
    res = plan_within_limits(planner, qA, vA, target, **kw)
    kw["planner"] = planner
    kw["target"] = target
    return res, kw, time.perf_counter() - t0


def _simulate(robot: Robot, r_p, flow_p, q0, v0, qA, vA, res, kw, psi_def, change_deg):
    from impctl.impulse import energy_jump
    from impctl.safe_fall.point_foot.planner import SafeFallController, fall_metrics
    from impctl.safe_fall.run import SafeFallRun
    from impctl.simulate import SimOptions, simulate
    from impctl.trajectory import ImpulseEvent

    opts = SimOptions(impulses="ideal", rtol=1e-10, atol=1e-10)
    default = simulate(robot, SafeFallController(robot, "default"), q0, v0, 10.0, options=opts)
    pre = simulate(robot, _StopAtA(robot, flow_p.phi), q0, v0, 10.0, options=opts)
    t_A = float(pre.t[-1])
    vp = np.asarray(res.v_plus, float)
    M = r_p.mass_matrix(qA)
    first = ImpulseEvent(t_A, "first set", qA, vA, vp, M @ (vp - vA), energy_jump(M, vA, vp))
    ctrl = SafeFallController(r_p, "two_sets", lambda q, v: vp[r_p.active_idx])
    ctrl.phase = "free fall"
    post = simulate(r_p, ctrl, qA, vp, t_A + 10.0, t0=t_A, options=opts)
    controlled = _concat(pre, post, first)
    md, mc = fall_metrics(r_p, default), fall_metrics(r_p, controlled)
    psi_final = math.degrees(flow_p.psi(controlled.q[-1]))
    psi_default = math.degrees(psi_def)
    achieved = math.degrees(wrap_angle(math.radians(psi_final - psi_default)))
    metrics = {
        "robot": robot.name,
        "psi_default_deg": psi_default,
        "psi_final_deg": psi_final,
        "desired_change_deg": float(change_deg),
        "change_deg": achieved,
        "error_deg": achieved - float(change_deg),
        "impulses": mc.impulses,
        "exceeds_velocity_limits": mc.exceeds_velocity_limits,
        "t_floor_default_s": md.t_floor,
    }
    return SafeFallRun(r_p, default, default, controlled, metrics)


def _record(res, contact, within_limits, sole, label, t_plan, planner) -> dict[str, Any]:
    info = res.contact_info or {}
    return {
        "friction": contact.friction,
        "until_deg": (
            math.degrees(planner.phi_C) if contact.until_deg is None else float(contact.until_deg)
        ),
        "margin": contact.margin,
        "step_deg": contact.step_deg,
        "joint_limits": within_limits,
        "sole_constrained": sole,
        "sole_lift_m": contact.sole_lift,
        "pivot": label,
        "ratios": res.ratios,
        "required_friction": info.get("required_friction"),
        "sole_clearance_m": info.get("sole_clearance_m"),
        "sample_phi_deg": info.get("sample_phi_deg"),
        "method": res.method,
        "plan_seconds": t_plan,
    }
