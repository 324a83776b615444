"""Re-root a floating-base humanoid URDF at a foot contact point (Sec. 5.2 model on any robot).

The safe-fall planner (Chapter 5) models the stance foot as pivoting about a contact point
fixed to the world with three passive rotations, z-x-z Euler angles ``alpha, beta, gamma``
(Eq. 5.2, the coordinates of the seed's six-dof humanoid). An example-robot-data humanoid is
a tree rooted at its pelvis with a floating base. :func:`reroot_urdf` rewrites that tree as a
fixed-base one::

    world ─fixed─ foot_contact ─alpha(z)─ ─beta(x)─ ─gamma(z)─ ─fixed─ foot ─ … ─ pelvis ─ …

with massless intermediate links. Along the path from the original root to the foot every
joint is reversed: if joint ``j`` carried child ``C`` on parent ``P`` at origin ``O_j`` with
axis ``a``, the reversed joint carries ``P`` on ``C``; ``P``'s link frame is moved to ``O_j``
(its inertial, visuals, collisions and other child joints are re-expressed, ``X ← O_j⁻¹ X``)
and the reversed joint has origin ``F_C⁻¹`` (``F_C`` the moved frame of ``C``) and axis
``−a``. With the axis flipped the joint angle keeps its sign, so a configuration of the
re-rooted robot has the *same* joint values as the floating-base one, and joint limits carry
over unchanged. At ``alpha = beta = gamma = 0`` the robot stands as in its URDF's zero pose,
the contact point at the world origin.

A sidecar names the foot and the contact point in its ``[contact]`` table, and
:class:`~impctl.robot.model.Robot` then re-roots *any* URDF (a path or an example-robot-data name)
when it loads it::

    [contact]
    frame = "foot_contact"          # the frame created at the contact point (default)
    link = "left_sole_link"         # the stance foot link: re-root here
    offset = [0.10, 0.0, 0.0]       # the contact point in that link's frame [m] (default 0)

A URDF that already has a link named ``frame`` is taken as re-rooted and loaded as it is.
:func:`rerooted_urdf_path` writes the re-rooted URDF of an example-robot-data robot to the
user's cache directory (keyed by its content), e.g. for other tools.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import RobotDescriptionError, SidecarError
from impctl.robot.sidecar import Sidecar

__all__ = [
    "contact_offset",
    "reroot_urdf",
    "regularise_point_masses",
    "EULER_JOINTS",
]

FloatArray = NDArray[np.float64]

#: The three passive joints of the contact, z-x-z Euler angles (Eq. 5.2).
EULER_JOINTS = (("alpha", "0 0 1"), ("beta", "1 0 0"), ("gamma", "0 0 1"))


def contact_offset(sidecar: Sidecar) -> FloatArray:
    """The sidecar's ``[contact] offset`` [m], shape (3,) (default: the link's origin).

    Raises:
        SidecarError: Not a list of three finite numbers.
    """
    off = sidecar.tables.get("contact", {}).get("offset", [0.0, 0.0, 0.0])
    where = f"sidecar {sidecar.path}" if sidecar.path else "sidecar"
    try:
        a = np.asarray(off, dtype=float)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise SidecarError(
            f"{where}: [contact] offset must be three finite numbers [x, y, z] in metres "
            f"(the contact point in the stance link's frame), got {off!r}"
        )
    return np.asarray(a, dtype=np.float64)


def _sub(el: ET.Element, tag: str) -> ET.Element:
    """The child element ``tag`` of ``el``, or RobotDescriptionError naming what is missing."""
    found = el.find(tag)
    if found is None:
        raise RobotDescriptionError(f"<{el.tag} name={el.get('name')!r}> has no <{tag}> element")
    return found


def _fmt(x: FloatArray) -> str:
    return " ".join(f"{float(v):.12g}" if abs(v) > 1e-15 else "0" for v in x)


def _origin_se3(el: ET.Element | None) -> pin.SE3:
    if el is None:
        return pin.SE3.Identity()
    xyz = np.array([float(s) for s in el.get("xyz", "0 0 0").split()])
    rpy = np.array([float(s) for s in el.get("rpy", "0 0 0").split()])
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


def _set_origin(parent: ET.Element, X: pin.SE3) -> None:
    el = parent.find("origin")
    if el is None:
        el = ET.Element("origin")
        parent.insert(0, el)
    el.set("xyz", _fmt(X.translation))
    el.set("rpy", _fmt(pin.rpy.matrixToRpy(X.rotation)))


def _transform_link(link: ET.Element, F_inv: pin.SE3) -> None:
    """Re-express a link's inertial, visuals and collisions in its moved frame."""
    for tag in ("inertial", "visual", "collision"):
        for el in link.findall(tag):
            _set_origin(el, F_inv * _origin_se3(el.find("origin")))


def _regularise(robot: ET.Element, radius: float) -> list[str]:
    changed = []
    for link in robot.findall("link"):
        inertial = link.find("inertial")
        if inertial is None or inertial.find("mass") is None:
            continue
        mass = float(_sub(inertial, "mass").get("value", "0"))
        el = inertial.find("inertia")
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        if mass > 0 and (el is None or all(float(el.get(k, "0")) == 0.0 for k in keys)):
            if el is None:
                el = ET.SubElement(inertial, "inertia")
            i = 0.4 * mass * radius**2
            for k in keys:
                el.set(k, f"{i:.12g}" if k in ("ixx", "iyy", "izz") else "0")
            changed.append(str(link.get("name")))
    return changed


def regularise_point_masses(text: str, radius: float = 0.01) -> str:
    """Give point-mass links (mass > 0, zero inertia) the inertia of a solid sphere.

    Talos' force-torque sensor and camera links are point masses (0.01-0.1 kg, inertia 0),
    which :class:`~impctl.robot.model.Robot` rejects as not positive definite; a sphere of radius
    ``radius`` (2/5 m r², 4e-6 kg·m² for 0.1 kg at 1 cm) changes no dynamics visibly.
    """
    robot = ET.fromstring(text)
    _regularise(robot, radius)
    return ET.tostring(robot, encoding="unicode")


def reroot_urdf(
    text: str,
    foot_link: str,
    offset: FloatArray | list[float],
    *,
    contact_frame: str = "foot_contact",
    source: str = "",
    point_mass_radius: float = 0.01,
) -> str:
    """Return the URDF text of a robot re-rooted at a contact point on ``foot_link``.

    Args:
        text: URDF of a tree (floating base or not: its root link becomes an ordinary link).
        foot_link: The stance foot link (any link of the tree).
        offset: Contact point in ``foot_link``'s frame [m], shape (3,).
        contact_frame: Name of the world-fixed link created at the contact point.
        source: Provenance written into the header comment.
        point_mass_radius: Point-mass links get a sphere's inertia of this radius [m]
            (:func:`regularise_point_masses`).

    Raises:
        RobotDescriptionError: Malformed URDF, unknown foot link, a mimic joint on the path.
    """
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotDescriptionError(f"cannot re-root: malformed URDF ({exc})") from exc
    regularised = _regularise(robot, point_mass_radius)
    links = {str(el.get("name")): el for el in robot.findall("link")}
    joints = robot.findall("joint")
    if foot_link not in links:
        raise RobotDescriptionError(
            f"cannot re-root at link {foot_link!r}: not a link of the URDF; links are: "
            + ", ".join(sorted(links))
        )
    reserved = {contact_frame, "world"} | {n for n, _ in EULER_JOINTS}
    clash = reserved & (set(links) | {str(j.get("name")) for j in joints})
    if clash:
        raise RobotDescriptionError(
            f"cannot re-root: the URDF already uses the reserved name(s) {sorted(clash)}"
        )
    parent_joint = {str(_sub(j, "child").get("link")): j for j in joints}
    # path of joints from the foot up to the original root
    path: list[ET.Element] = []
    link = foot_link
    while link in parent_joint:
        j = parent_joint[link]
        if j.find("mimic") is not None:
            raise RobotDescriptionError(
                f"cannot re-root through mimic joint {j.get('name')!r}; pick another foot link"
            )
        path.append(j)
        link = str(_sub(j, "parent").get("link"))

    # neutral-pose orientation of the foot (the tree's zero configuration, root at identity)
    from impctl.robot._build import build_model

    model = build_model(text, "the URDF")
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    oMfoot = data.oMf[model.getFrameId(foot_link)].copy()

    # moved link frames F (pose of the new link frame in the old one)
    F: dict[str, pin.SE3] = {}
    for j in path:
        F[str(_sub(j, "parent").get("link"))] = _origin_se3(j.find("origin"))
    F[foot_link] = pin.SE3.Identity()
    for name, X in F.items():
        if name != foot_link:
            _transform_link(links[name], X.inverse())
    on_path = {id(j) for j in path}
    for j in joints:
        if id(j) in on_path:
            continue
        parent = str(_sub(j, "parent").get("link"))
        if parent in F:
            _set_origin(j, F[parent].inverse() * _origin_se3(j.find("origin")))
    for j in path:
        p_el, c_el = _sub(j, "parent"), _sub(j, "child")
        P, C = str(p_el.get("link")), str(c_el.get("link"))
        p_el.set("link", C)
        c_el.set("link", P)
        _set_origin(j, F[C].inverse())
        ax = j.find("axis")
        if j.get("type") != "fixed":
            xyz = str(ax.get("xyz", "1 0 0") if ax is not None else "1 0 0")
            a = np.array([float(s) for s in xyz.split()])
            if ax is None:
                ax = ET.SubElement(j, "axis")
            ax.set("xyz", _fmt(-a))

    # world, contact frame at the origin, the three passive Euler joints, the foot
    off = np.asarray(offset, dtype=float).reshape(3)
    new: list[ET.Element] = [ET.Element("link", name="world")]
    cj = ET.Element("joint", name=f"{contact_frame}_joint", type="fixed")
    ET.SubElement(cj, "parent", link="world")
    ET.SubElement(cj, "child", link=contact_frame)
    ET.SubElement(cj, "origin", xyz="0 0 0", rpy="0 0 0")
    new += [cj, ET.Element("link", name=contact_frame)]
    prev = contact_frame
    for k, (jn, axis) in enumerate(EULER_JOINTS):
        child = f"{contact_frame}_euler_{k + 1}"
        j = ET.Element("joint", name=jn, type="revolute")
        ET.SubElement(j, "parent", link=prev)
        ET.SubElement(j, "child", link=child)
        ET.SubElement(j, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(j, "axis", xyz=axis)
        ET.SubElement(j, "limit", lower="-1000", upper="1000", effort="0", velocity="1000")
        new += [j, ET.Element("link", name=child)]
        prev = child
    fj = ET.Element("joint", name=f"{contact_frame}_to_{foot_link}", type="fixed")
    ET.SubElement(fj, "parent", link=prev)
    ET.SubElement(fj, "child", link=foot_link)
    # foot pose in the contact frame (world-aligned): rotation of the zero pose, point at offset
    R = oMfoot.rotation
    _set_origin(fj, pin.SE3(R, -R @ off))
    new.append(fj)
    for k, el in enumerate(new):
        robot.insert(k, el)
    robot.insert(
        0,
        ET.Comment(
            f" Generated by impctl.robot.reroot from {source or 'a URDF'}: re-rooted at {foot_link} + "  # noqa: E501
            f"offset [{_fmt(off)}] m; passive z-x-z Euler joints alpha, beta, gamma at "
            f"{contact_frame} (Eq. 5.2). Joints on the path to the old root are reversed "
            "(axis negated, same angle sign). Point masses given a sphere inertia of radius "
            f"{point_mass_radius} m: {', '.join(regularised) or 'none'}. Do not edit: regenerate. "
        ),
    )
    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
