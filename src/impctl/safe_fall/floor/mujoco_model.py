"""The safe-fall robot as a floating-base MuJoCo model with a foot–floor contact.

Over 400 lines: the URDF-to-MuJoCo translation (free joint on the stance foot, collision shapes,
box soles for meshes, actuators within effort limits) is one builder with its geometry helpers.

The planner (Sec. 5.2) models the stance foot as a fixed pivot: three passive z-x-z Euler
angles ``alpha, beta, gamma`` at the contact point (Eq. 5.2). :func:`build_contact_model`
turns the same Pinocchio model (URDF inertias, locked joints removed) into a MuJoCo model in
which those three joints are replaced by a **free joint** of the body carried by ``gamma`` —
the stance foot and everything rigidly attached to it — and the foot stands on a floor plane
through its collision geometry:

* the body tree, joint placements, axes and inertias are copied from the Pinocchio model
  (one MuJoCo body per Pinocchio joint, so a locked chain is one rigid body as in the
  planner); joint damping, friction and armature are zero, as in the planner's dynamics;
* the **stance foot** is the URDF link named by the sidecar's ``[contact] stance_link`` or
  ``link`` (default: the link ``gamma`` carries) and every link fixed to it; its
  ``<collision>`` primitives are kept, a mesh is replaced by its bounding box (a box sole);
  these geoms alone touch the floor, with Coulomb friction μ (elliptic cone);
* every other ``<collision>`` of the robot is a *touch detector* (no contact force): the
  validation reports the first body whose geometry reaches the floor, while the fall itself
  continues to φ̄_E as in the planner;
* with ``every_body_pushes=True`` (the floor planner's model) there are no touch detectors:
  every collision geom pushes on the floor with friction μ, the soles are the foot's collision
  primitives or a thin box fitted to the bottom of its mesh, a second foot at the sole's height
  in the neutral pose stands too (double support), and sensors record each non-foot geom's
  floor contact, the centre of mass and the pivot for the landing measure (:mod:`.landing`);
  each active joint has, after its motor, a brake: a damper −τ̄ q̇ / :data:`BRAKE_SPEED`
  saturated at the effort τ̄, switched by its control in [0, 1];
* each active joint has a motor (torque, limited to the URDF effort) and a joint equality,
  inactive until the active joints are locked after the braking set;
* a site at the contact point (the planner's pivot) measures φ and ψ exactly as Eq. (5.4):
  the lean line from that point to the centre of mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import ContactModelError
from impctl.safe_fall.floor._geometry import (
    _collisions,
    _fixed_component,
    _mesh_vertices,
    fit_sole,
    shape_points,
    up_in_link,
)
from impctl.safe_fall.floor._geometry import foot_links as foot_links_of

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "ContactModel",
    "build_contact_model",
    "euler_zxz",
    "placed_on_floor",
]

FloatArray = NDArray[np.float64]

#: Floor contact: time constant and damping ratio of MuJoCo's contact spring (solref) [s, -].
#: 4 ms with the 0.2 ms step keeps the pivot within ~1 mm of the floor under a falling robot.
CONTACT_SOLREF = (0.004, 1.0)
#: Time constant of the joint locks and of the pivot pin (``pinned``) [s].
PIN_SOLREF = 2e-3
#: Joint speed at which a brake (``every_body_pushes``) reaches the effort limit [rad/s]: below
#: it the brake is a damper of gain τ̄ / BRAKE_SPEED, above it a saturated torque (the seed's
#: braking set as a torque the motor can give).
BRAKE_SPEED = 0.5
#: Step of the contact simulation [s].
TIMESTEP = 2e-4
#: Shortest pin time constant and time step accepted [s]: the validation steps at a tenth of
#: the pin's time constant, so a shorter one makes a fall of unbounded length (1e-308 s
#: overflowed the step count).
MIN_PIN_TIME_CONSTANT = 1e-5
MIN_TIMESTEP = 1e-6


def euler_zxz(R: FloatArray) -> tuple[float, float, float]:
    """z-x-z Euler angles (α, β, γ) of R = Rz(α) Rx(β) Rz(γ) (Eq. 5.2) [rad]."""
    beta = math.acos(max(-1.0, min(1.0, float(R[2, 2]))))
    if abs(math.sin(beta)) < 1e-12:
        return math.atan2(float(R[1, 0]), float(R[0, 0])), beta, 0.0
    alpha = math.atan2(float(R[0, 2]), float(-R[1, 2]))
    gamma = math.atan2(float(R[2, 0]), float(R[2, 1]))
    return alpha, beta, gamma


def _quat_wxyz(R: FloatArray) -> list[float]:
    x, y, z, w = pin.Quaternion(np.asarray(R, float)).coeffs()
    return [float(w), float(x), float(y), float(z)]


@dataclass
class ContactModel:
    """A MuJoCo model of a safe-fall robot on a floor, with the maps to the planner's state.

    Attributes:
        robot: The planner's robot.
        model: The MuJoCo model.
        friction: Coulomb friction coefficient μ of the foot–floor contact.
        root_body: MuJoCo id of the free body (the stance foot's rigid body).
        pivot_site: Site at the planner's contact point (on the foot).
        stance_geoms: Geoms of the stance foot (the only ones with contact forces).
        detector_geoms: Other collision geoms, with their URDF link names.
        active_qpos, active_dof: qpos / dof address of each active coordinate.
        active_eq: Equality (lock) id of each active coordinate.
        floor_geom: The floor plane.
        pin_eq: The equality holding the pivot to the world (−1 unless ``pinned``).
        every_body_pushes: Whether every collision geom has contact forces (the floor planner's
            model) rather than only the stance foot (the validation's touch detectors).
        foot_links: Links whose geometry is a foot: the stance sole and, in double support,
            the other foot (only with ``every_body_pushes``).
        foot_geoms, body_geoms: Pushing geoms of the feet and of every other body, with their
            URDF link names (only with ``every_body_pushes``).
        body_sensors: Per body geom, the address in ``sensordata`` of its floor-contact sensor
            (found, then the net force of its floor contacts in the world frame) [-, N].
        com_sensor: Address in ``sensordata`` of the centre of mass (3 numbers); the pivot
            site's position follows it (3 numbers).
        soles: Per sole geom: link, kind (``primitive`` or ``fitted``), half sizes [m].
        z_shift: Height added to the planner's placement so the stance foot's lowest point is
            on the floor [m].
    """

    robot: Robot
    model: mujoco.MjModel
    friction: float
    root_body: int
    pivot_site: int
    stance_geoms: list[int]
    detector_geoms: list[tuple[int, str]]
    active_qpos: NDArray[np.int_]
    active_dof: NDArray[np.int_]
    active_eq: NDArray[np.int_]
    floor_geom: int
    z_shift: float = 0.0
    pin_eq: int = -1
    every_body_pushes: bool = False
    foot_links: tuple[str, ...] = ()
    foot_geoms: list[tuple[int, str]] = field(default_factory=list)
    body_geoms: list[tuple[int, str]] = field(default_factory=list)
    body_sensors: NDArray[np.int_] = field(default_factory=lambda: np.zeros(0, dtype=int))
    com_sensor: int = -1
    soles: list[dict[str, Any]] = field(default_factory=list)

    def set_state(self, data: mujoco.MjData, q: FloatArray, v: FloatArray) -> None:
        """Place the robot at the planner's state (q, v) (robot coordinates, pivot at rest).

        The free body takes the pose and spatial velocity of the planner's ``gamma`` frame
        (the contact point at the world origin, lifted by :attr:`z_shift`).
        """
        r = self.robot
        m, d = r.model, r.model.createData()
        gid = m.getJointId("gamma")
        pin.forwardKinematics(m, d, q, v)
        oM = d.oMi[gid]
        vel = d.v[gid]  # local frame of gamma
        data.qpos[:3] = oM.translation + np.array([0.0, 0.0, self.z_shift])
        data.qpos[3:7] = _quat_wxyz(oM.rotation)
        data.qvel[:3] = oM.rotation @ vel.linear
        data.qvel[3:6] = vel.angular
        a = r.active_idx
        data.qpos[self.active_qpos] = q[a]
        data.qvel[self.active_dof] = v[a]
        data.eq_active[:] = 0
        mujoco.mj_forward(self.model, data)
        if self.pin_eq >= 0:  # hold the pivot where it stands now
            self.model.eq_data[self.pin_eq, 3:6] = data.site_xpos[self.pivot_site]
            data.eq_active[self.pin_eq] = 1
            mujoco.mj_forward(self.model, data)

    def robot_q(self, data: mujoco.MjData) -> tuple[FloatArray, FloatArray]:
        """The planner's configuration of the current MuJoCo state and the pivot's offset.

        Returns:
            (q, offset): q in robot coordinates (Euler angles of the free body, active joints)
            and the world position of the free body's origin (the contact point), shape (3,).
        """
        r = self.robot
        q = np.zeros(r.nq)
        R = data.xmat[self.root_body].reshape(3, 3)
        q[r.passive_idx] = euler_zxz(R)
        q[r.active_idx] = data.qpos[self.active_qpos]
        return q, np.array(data.xpos[self.root_body])

    def lean_angles(self, data: mujoco.MjData) -> tuple[float, float]:
        """(φ, ψ) of Eq. (5.4): the lean line from the pivot site to the centre of mass [rad]."""
        rv = data.subtree_com[0] - data.site_xpos[self.pivot_site]
        return math.atan2(math.hypot(rv[0], rv[1]), rv[2]), math.atan2(rv[1], rv[0])


def build_contact_model(
    robot: Robot,
    friction: float = 0.8,
    *,
    detectors: bool = True,
    every_body_pushes: bool = False,
    pinned: bool = False,
    pin_time_constant: float = PIN_SOLREF,
    timestep: float = TIMESTEP,
) -> ContactModel:
    """Build the floating-base MuJoCo model of a safe-fall robot (see the module docstring).

    Args:
        robot: A :class:`~impctl.robot.model.Robot` with passive ``alpha, beta, gamma`` at its
            contact point (humanoid7, a re-rooted example-robot-data humanoid).
        friction: Coulomb friction μ of the foot–floor contact (> 0).
        detectors: Include the touch detectors (the other links' collision geometry; their
            meshes' convex hulls dominate the build time).
        every_body_pushes: Give every collision geom contact forces (the floor planner's
            model): the soles are the stance foot's collision primitives or a box fitted to the
            bottom of its mesh (:mod:`._geometry`), a second foot standing at the same height in
            the neutral pose stands on the floor too (double support), links fixed to the foot
            that do not reach the floor push as ordinary bodies, and each non-foot geom gets a
            floor-contact sensor for the landing measure (:mod:`.landing`). Overrides
            ``detectors``; not with ``pinned``.
        pinned: Hold the pivot point to the world by a ball-joint equality (bilateral, no slip)
            and take the stance foot off the floor: the planner's point foot in MuJoCo, the
            reference that isolates what the unilateral frictional contact changes.
        pin_time_constant: Time constant of the pivot pin and the joint locks [s]. The pinned
            replay of a plan converges to the plan at first order in it (the soft pin gives
            way under the impulse sets before it holds).
        timestep: Step of the simulation [s] (keep it ≤ a tenth of the time constants).

    Raises:
        ContactModelError: μ ≤ 0 or not finite, the robot lacks the Euler joints, a non-revolute
            active joint, or the stance foot has no collision geometry.
    """
    if not (isinstance(friction, (int, float)) and math.isfinite(friction) and friction > 0):
        raise ContactModelError(f"friction must be a finite number > 0, got {friction}")
    for what, value, lo in (
        ("pin time constant", pin_time_constant, MIN_PIN_TIME_CONSTANT),
        ("timestep", timestep, MIN_TIMESTEP),
    ):
        if not (math.isfinite(value) and value >= lo):
            raise ContactModelError(f"the {what} must be a finite number >= {lo:g} s, got {value}")
    m = robot.model
    names = [str(n) for n in m.names]
    for j in ("alpha", "beta", "gamma"):
        if j not in names:
            raise ContactModelError(
                f"{robot.name} has no passive joint {j!r}: the contact model needs the z-x-z "
                "Euler joints alpha, beta, gamma at the contact point (Eq. 5.2)"
            )
    gid = m.getJointId("gamma")
    xml = robot._xml  # parsed URDF (the robot keeps it)
    contact = robot.sidecar.tables.get("contact", {})
    foot = contact.get("stance_link", contact.get("link"))
    if foot is None:
        for joint in xml.findall("joint"):
            if joint.get("name") == "gamma":
                child = joint.find("child")
                foot = None if child is None else child.get("link")
    foot_links = _fixed_component(xml, str(foot))
    cols = _collisions(xml, robot.urdf_path)
    stance = [c for c in cols if c.link in foot_links]
    if every_body_pushes and pinned:
        raise ContactModelError("every_body_pushes and pinned exclude each other: choose one")
    verts_of = [
        None if c.kind != "mesh" or c.mesh is None else _mesh_vertices(c.mesh) for c in cols
    ]
    verts_of = [
        v if v is None else v * np.asarray(c.size) for v, c in zip(verts_of, cols, strict=True)
    ]
    support_links: set[str] = set()
    if every_body_pushes:
        pts = [shape_points(c.kind, c.size, v) for c, v in zip(cols, verts_of, strict=True)]
        sole_links, support_links = foot_links_of(robot, cols, pts, foot_links)
        foot_links = sole_links
    if not stance:
        raise ContactModelError(
            f"{robot.name}: the stance foot {foot!r} (and the links fixed to it) has no "
            "<collision> geometry; add one to the URDF (e.g. a box sole, as urdf/"
            "humanoid7_foot.urdf does) or name the foot link in the sidecar's [contact] link"
        )

    spec = mujoco.MjSpec()
    spec.modelname = robot.name
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.boundmass = 1e-7
    spec.compiler.boundinertia = 1e-10
    spec.option.timestep = float(timestep)
    spec.option.gravity = np.array(m.gravity.linear, float)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    floor = spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0]
    )
    floor.friction = [float(friction), 0.0, 0.0]
    floor.contype, floor.conaffinity, floor.condim = 1, 2, 3
    floor.solref = list(CONTACT_SOLREF)

    bodies: dict[int, mujoco.MjsBody] = {}
    data = m.createData()
    pin.forwardKinematics(m, data, pin.neutral(m))
    for jid in range(gid, m.njoints):
        if jid != gid and m.parents[jid] < gid:
            raise ContactModelError(
                f"joint {names[jid]!r} of {robot.name} is not below the contact joints"
            )
        parent = spec.worldbody if jid == gid else bodies[int(m.parents[jid])]
        X = pin.SE3.Identity() if jid == gid else m.jointPlacements[jid]
        b = parent.add_body(name=f"j_{names[jid]}", pos=X.translation, quat=_quat_wxyz(X.rotation))
        inert = m.inertias[jid]
        b.explicitinertial = True
        b.mass = max(float(inert.mass), 1e-7)
        b.ipos = np.array(inert.lever, float)
        Ic = np.array(inert.inertia, float)
        b.fullinertia = [Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2]]
        if jid == gid:
            b.add_freejoint(name="foot_free")
        else:
            S = np.asarray(data.joints[jid].S, float).reshape(6, -1)[:, 0]
            if np.linalg.norm(S[:3]) > 1e-12 or m.joints[jid].nv != 1:
                raise ContactModelError(
                    f"joint {names[jid]!r} of {robot.name} is not revolute: the contact model "
                    "supports revolute active joints"
                )
            # MuJoCo's defaults: no damping, friction loss or armature (as pin.aba)
            b.add_joint(name=names[jid], type=mujoco.mjtJoint.mjJNT_HINGE, axis=S[3:])
        bodies[jid] = b

    stance_names: list[str] = []
    detector_names: list[tuple[str, str]] = []
    foot_names: list[tuple[str, str]] = []
    body_names: list[tuple[str, str]] = []
    soles: list[dict[str, Any]] = []
    for k, c in enumerate(cols):
        if not m.existFrame(c.link, pin.BODY):
            continue
        fr = m.frames[m.getFrameId(c.link, pin.BODY)]
        if int(fr.parentJoint) < gid:
            continue
        X = fr.placement * c.origin
        body = bodies[int(fr.parentJoint)]
        is_stance = c.link in foot_links
        is_foot = is_stance or c.link in support_links
        if not (is_stance or detectors or every_body_pushes):
            continue
        role = "stance" if is_stance else "support" if is_foot else "body"
        gname = f"{role if every_body_pushes else 'stance' if is_stance else 'detect'}_{c.link}_{k}"
        kw: dict = {}
        if c.kind == "mesh":
            verts = verts_of[k]
            if verts is None:
                continue  # only binary STL meshes are read; others are not collision-checked
            if every_body_pushes and is_foot:  # a thin sole fitted to the mesh's bottom
                sole = fit_sole(verts, c.origin, up_in_link(robot, c.link))
                X = fr.placement * sole.placement  # the sole is in the link frame
                kw = {"type": mujoco.mjtGeom.mjGEOM_BOX, "size": sole.half_size}
                soles.append({"link": c.link, "kind": "fitted", "half_size": sole.half_size})
            elif is_stance:  # a box sole: the mesh's bounding box
                lo, hi = verts.min(axis=0), verts.max(axis=0)
                X = X * pin.SE3(np.eye(3), (lo + hi) / 2)
                kw = {"type": mujoco.mjtGeom.mjGEOM_BOX, "size": (hi - lo) / 2}
            else:
                mesh = spec.add_mesh(name=f"mesh_{k}")
                mesh.uservert = verts.astype(np.float32).ravel().tolist()
                kw = {"type": mujoco.mjtGeom.mjGEOM_MESH, "meshname": f"mesh_{k}"}
        elif c.kind == "box":
            kw = {"type": mujoco.mjtGeom.mjGEOM_BOX, "size": np.asarray(c.size) / 2}
        elif c.kind == "sphere":
            kw = {"type": mujoco.mjtGeom.mjGEOM_SPHERE, "size": [c.size[0], 0, 0]}
        else:
            kw = {"type": mujoco.mjtGeom.mjGEOM_CYLINDER, "size": [c.size[0], c.size[1] / 2, 0]}
        g = body.add_geom(name=gname, pos=X.translation, quat=_quat_wxyz(X.rotation), **kw)
        g.mass = 0.0
        if every_body_pushes and c.kind != "mesh" and is_foot:
            soles.append({"link": c.link, "kind": "primitive", "half_size": np.asarray(kw["size"])})
        if every_body_pushes:
            g.contype, g.conaffinity, g.condim = 2, 1, 3
            g.friction = [float(friction), 0.0, 0.0]
            g.solref = list(CONTACT_SOLREF)
            if is_foot:
                foot_names.append((gname, c.link))
                if is_stance or c.link in support_links:
                    stance_names.append(gname)
            else:
                body_names.append((gname, c.link))
        elif is_stance and pinned:
            g.contype, g.conaffinity = 0, 0
            stance_names.append(gname)
        elif is_stance:
            g.contype, g.conaffinity, g.condim = 2, 1, 3
            g.friction = [float(friction), 0.0, 0.0]
            g.solref = list(CONTACT_SOLREF)
            stance_names.append(gname)
        else:
            g.contype, g.conaffinity = 0, 0
            detector_names.append((gname, c.link))

    if not stance_names:
        raise ContactModelError(
            f"{robot.name}: the collision geometry of the stance foot {foot!r} could not be "
            "read (meshes must be files MuJoCo or coal can load); give it a <box> sole"
        )
    cf = m.frames[m.getFrameId(robot.contact_frame)]
    if int(cf.parentJoint) < gid:
        pivot_X = pin.SE3.Identity()  # the contact frame hangs on the world: the gamma origin
    else:
        pivot_X = cf.placement
    bodies[gid].add_site(name="pivot", pos=pivot_X.translation)
    if pinned:
        pin_eq = spec.add_equality(
            name="pivot_pin",
            type=mujoco.mjtEq.mjEQ_CONNECT,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            name1=f"j_{names[gid]}",
            name2="world",
        )
        pin_eq.data[:3] = np.asarray(pivot_X.translation, float)
        pin_eq.solref = [float(pin_time_constant), 1.0]

    active_names = [robot.coordinate_names[i] for i in robot.active_idx]
    for jn in active_names:
        jid = m.getJointId(jn)
        lim = float(m.effortLimit[m.joints[jid].idx_v])
        act = spec.add_actuator(name=f"motor_{jn}", target=jn)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.gainprm[0] = 1.0
        if lim > 0:
            act.ctrllimited = True
            act.ctrlrange = [-lim, lim]
        eq = spec.add_equality(name=f"lock_{jn}", type=mujoco.mjtEq.mjEQ_JOINT, name1=jn)
        eq.active = False
        eq.solref = [float(pin_time_constant), 1.0]

    for jn in active_names if every_body_pushes else ():  # brakes: τ = −k_v q̇ · ctrl, ctrl ∈ [0, 1]
        jid = m.getJointId(jn)
        lim = float(m.effortLimit[m.joints[jid].idx_v])
        brake = spec.add_actuator(name=f"brake_{jn}", target=jn)
        brake.trntype = mujoco.mjtTrn.mjTRN_JOINT
        brake.gaintype = mujoco.mjtGain.mjGAIN_AFFINE
        brake.gainprm[2] = -lim / BRAKE_SPEED
        brake.ctrllimited = True
        brake.ctrlrange = [0.0, 1.0]
        brake.forcelimited = True
        brake.forcerange = [-lim, lim]
    for gname, _link in body_names:  # the landing measure's floor-contact sensors
        sens = spec.add_sensor(
            name=f"floor_{gname}",
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_GEOM,
            objname=gname,
            reftype=mujoco.mjtObj.mjOBJ_GEOM,
            refname="floor",
        )
        # data: found, force (normal, two tangential); one contact, the largest force
        sens.intprm[0] = (1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)) | (
            1 << int(mujoco.mjtConDataField.mjCONDATA_FORCE)
        )
        sens.intprm[1] = 3  # reduce: netforce (all contacts of the geom as one net force)
        sens.intprm[2] = 1  # num
    if every_body_pushes:
        spec.add_sensor(
            name="com",
            type=mujoco.mjtSensor.mjSENS_SUBTREECOM,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            objname="world",
        )
        spec.add_sensor(
            name="pivot",
            type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname="pivot",
        )
    mm = spec.compile()
    qpos = np.array([mm.jnt_qposadr[mm.joint(n).id] for n in active_names], dtype=int)
    dof = np.array([mm.jnt_dofadr[mm.joint(n).id] for n in active_names], dtype=int)
    eqs = np.array([mm.equality(f"lock_{n}").id for n in active_names], dtype=int)
    cm = ContactModel(
        robot=robot,
        model=mm,
        friction=float(friction),
        root_body=int(mm.body(f"j_{names[gid]}").id),
        pivot_site=int(mm.site("pivot").id),
        stance_geoms=[int(mm.geom(n).id) for n in stance_names],
        detector_geoms=[(int(mm.geom(n).id), link) for n, link in detector_names],
        active_qpos=qpos,
        active_dof=dof,
        active_eq=eqs,
        floor_geom=int(mm.geom("floor").id),
        pin_eq=int(mm.equality("pivot_pin").id) if pinned else -1,
        every_body_pushes=every_body_pushes,
        foot_links=tuple(sorted(foot_links | support_links)) if every_body_pushes else (),
        foot_geoms=[(int(mm.geom(n).id), link) for n, link in foot_names],
        body_geoms=[(int(mm.geom(n).id), link) for n, link in body_names],
        body_sensors=np.array(
            [mm.sensor_adr[mm.sensor(f"floor_{n}").id] for n, _ in body_names], dtype=int
        ),
        com_sensor=int(mm.sensor_adr[mm.sensor("com").id]) if every_body_pushes else -1,
        soles=soles,
    )
    return cm


def stance_points(cm: ContactModel, data: mujoco.MjData) -> FloatArray:
    """World points of the stance foot's geometry that can touch a floor, shape (k, 3) [m].

    Box corners, the bottom of each sphere, rim points of each cylinder's caps.
    """
    mm = cm.model
    out = []
    for g in cm.stance_geoms:
        pos = data.geom_xpos[g]
        R = data.geom_xmat[g].reshape(3, 3)
        size = mm.geom_size[g]
        t = mm.geom_type[g]
        if t == mujoco.mjtGeom.mjGEOM_BOX:
            s = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * size
            out.append(s @ R.T + pos)
        elif t == mujoco.mjtGeom.mjGEOM_SPHERE:
            out.append((pos - np.array([0.0, 0.0, size[0]]))[None, :])
        else:  # cylinder: rim points of both caps
            ang = np.linspace(0.0, 2 * math.pi, 73)[:-1]
            loc = np.array(
                [[size[0] * math.cos(a), size[0] * math.sin(a), h] for a in ang
                 for h in (-size[1], size[1])]
            )  # fmt: skip
            out.append(loc @ R.T + pos)
    return np.vstack(out)


def stance_lowest_point(cm: ContactModel, data: mujoco.MjData) -> float:
    """Height of the lowest point of the stance foot's geometry [m]."""
    return float(np.min(stance_points(cm, data)[:, 2]))


def placed_on_floor(cm: ContactModel, q0: FloatArray, v0: FloatArray) -> mujoco.MjData:
    """MuJoCo data at the planner's state, shifted so the stance foot's lowest point is at z = 0."""
    d = mujoco.MjData(cm.model)
    cm.z_shift = 0.0
    cm.set_state(d, q0, v0)
    cm.z_shift = -stance_lowest_point(cm, d)
    cm.set_state(d, q0, v0)
    return d
