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
* each active joint has a motor (torque, limited to the URDF effort) and a joint equality,
  inactive until the active joints are locked after the braking set;
* a site at the contact point (the planner's pivot) measures φ and ψ exactly as Eq. (5.4):
  the lean line from that point to the centre of mass.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import ContactModelError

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
#: Step of the contact simulation [s].
TIMESTEP = 2e-4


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


def _floats(text: str | None, n: int, default: float) -> FloatArray:
    if text is None:
        return np.full(n, default)
    vals = [float(s) for s in text.split()]
    if len(vals) != n:
        raise ContactModelError(f"expected {n} numbers, got {text!r}")
    return np.array(vals)


def _origin(el: ET.Element | None) -> pin.SE3:
    if el is None:
        return pin.SE3.Identity()
    xyz = _floats(el.get("xyz"), 3, 0.0)
    rpy = _floats(el.get("rpy"), 3, 0.0)
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


@dataclass(frozen=True)
class _Collision:
    link: str
    kind: str  # box, sphere, cylinder, mesh
    size: tuple[float, ...]
    origin: pin.SE3
    mesh: Path | None = None


def _collisions(xml: ET.Element, urdf_path: Path) -> list[_Collision]:
    from impctl.robot._urdf_visuals import resolve_mesh

    out = []
    for link in xml.findall("link"):
        name = str(link.get("name"))
        for c in link.findall("collision"):
            g = c.find("geometry")
            if g is None or len(g) == 0:
                continue
            shape = g[0]
            org = _origin(c.find("origin"))
            if shape.tag == "box":
                out.append(_Collision(name, "box", tuple(_floats(shape.get("size"), 3, 0.0)), org))
            elif shape.tag == "sphere":
                out.append(_Collision(name, "sphere", (float(shape.get("radius", 0)),), org))
            elif shape.tag == "cylinder":
                size = (float(shape.get("radius", 0)), float(shape.get("length", 0)))
                out.append(_Collision(name, "cylinder", size, org))
            elif shape.tag == "mesh":
                path = resolve_mesh(str(shape.get("filename")), urdf_path)
                scale = tuple(_floats(shape.get("scale"), 3, 1.0))
                out.append(_Collision(name, "mesh", scale, org, path))
    return out


def _mesh_vertices(path: Path) -> FloatArray | None:
    """Vertices of a mesh file: binary STL directly, other formats through coal's loader.

    Returns None for a file neither can read.
    """
    data = path.read_bytes()
    binary_stl = path.suffix.lower() == ".stl" and not (
        data[:5].lower() == b"solid" and b"facet" in data[:400]
    )
    if binary_stl and len(data) >= 84:
        n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
        if n > 0 and len(data) >= 84 + 50 * n:
            rec = np.frombuffer(data, dtype=np.uint8, count=50 * n, offset=84).reshape(n, 50)
            return rec[:, 12:48].copy().view("<f4").reshape(-1, 3).astype(float)
    try:
        import coal  # Pinocchio's collision library (assimp inside)

        mesh = coal.MeshLoader().load(str(path), np.ones(3))
        verts = np.asarray(mesh.vertices(), dtype=float)
    except Exception:  # noqa: BLE001 - any loader failure: the mesh is not usable
        return None
    return verts if verts.ndim == 2 and len(verts) else None


def _fixed_component(xml: ET.Element, link: str) -> set[str]:
    """``link`` and every link joined to it by URDF fixed joints."""
    adj: dict[str, set[str]] = {}
    for j in xml.findall("joint"):
        if j.get("type") != "fixed":
            continue
        p, c = j.find("parent"), j.find("child")
        if p is None or c is None:
            continue
        a, b = str(p.get("link")), str(c.get("link"))
        adj.setdefault(a, set()).add(b)
        adj.setdefault(b, set()).add(a)
    seen, todo = {link}, [link]
    while todo:
        for nb in adj.get(todo.pop(), ()):
            if nb not in seen:
                seen.add(nb)
                todo.append(nb)
    return seen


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
    for what, value in (("pin time constant", pin_time_constant), ("timestep", timestep)):
        if not (math.isfinite(value) and value > 0):
            raise ContactModelError(f"the {what} must be a finite number > 0 [s], got {value}")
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
    for k, c in enumerate(cols):
        if not m.existFrame(c.link, pin.BODY):
            continue
        fr = m.frames[m.getFrameId(c.link, pin.BODY)]
        if int(fr.parentJoint) < gid:
            continue
        X = fr.placement * c.origin
        body = bodies[int(fr.parentJoint)]
        is_stance = c.link in foot_links
        if not (is_stance or detectors):
            continue
        gname = f"{'stance' if is_stance else 'detect'}_{c.link}_{k}"
        kw: dict = {}
        if c.kind == "mesh":
            verts = None if c.mesh is None else _mesh_vertices(c.mesh)
            if verts is None:
                continue  # only binary STL meshes are read; others are not collision-checked
            verts = verts * np.asarray(c.size)
            if is_stance:  # a box sole: the mesh's bounding box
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
        if is_stance and pinned:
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
