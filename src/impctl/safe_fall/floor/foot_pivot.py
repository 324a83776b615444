"""Moving the planner's pivot on a finite foot: the ends of the edge it stands on.

A foot standing on the edge of its sole rolls onto one end of it when the fall turns
(:mod:`~impctl.safe_fall.floor.contact_plan`). Here: the ends of that edge in MuJoCo's contact model
(:func:`edge_ends`), and the robot with its passive Euler joints (Eq. 5.2) moved to a point of
its foot (:func:`robot_pivoting_at`, :func:`rerooted_with_offset`). The same joint values give
the same pose up to a translation, so a state carries over.
"""

from __future__ import annotations

import copy
import hashlib
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.safe_fall.floor.mujoco_model import ContactModel, placed_on_floor, stance_points

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = ["ON_FLOOR", "edge_ends", "robot_pivoting_at", "rerooted_with_offset"]

FloatArray = NDArray[np.float64]

#: Points of the sole within this of the floor are on it [m].
ON_FLOOR = 1e-4


def edge_ends(cm: ContactModel, q: FloatArray, v: FloatArray) -> FloatArray | None:
    """The two ends of the edge the foot stands on at (q, v), world points (2, 3) [m], or None.

    The sole's points on the floor (within :data:`ON_FLOOR`); their extremes along the
    principal direction. None if they span less than 1 cm (the foot stands on a point).
    """
    d = placed_on_floor(cm, q, v)
    pts = stance_points(cm, d)
    on = pts[pts[:, 2] < ON_FLOOR]
    if len(on) < 2:
        return None
    xy = on[:, :2] - on[:, :2].mean(axis=0)
    _, _, vt = np.linalg.svd(xy, full_matrices=False)
    s = xy @ vt[0]
    a, b = on[int(np.argmin(s))], on[int(np.argmax(s))]
    if float(np.hypot(*(a[:2] - b[:2]))) < 0.01:
        return None
    out = np.array([a, b], float)
    out[:, 2] = 0.0
    return out


def _cached_urdf(text: str, name: str) -> Path:
    from impctl._io import atomic_write
    from impctl._paths import cache_dir

    path = cache_dir() / "reroot" / hashlib.sha256(text.encode()).hexdigest()[:16] / f"{name}.urdf"

    def _write(p: Path) -> None:
        p.write_text(text, encoding="utf-8")

    if not path.is_file():
        atomic_write(path, _write)
    return path


def _shift_foot(text: str, foot: str, c: FloatArray) -> str:
    """URDF text with the contents of link ``foot`` moved by −c in its frame."""
    root = ET.fromstring(text)

    def shift(el: ET.Element) -> None:
        org = el.find("origin")
        if org is None:
            org = ET.SubElement(el, "origin")
        xyz = [float(x) for x in (org.get("xyz") or "0 0 0").split()]
        org.set("xyz", " ".join(f"{x - ci:.12g}" for x, ci in zip(xyz, c)))

    for link in root.findall("link"):
        if link.get("name") == foot:
            for tag in ("visual", "collision", "inertial"):
                for el in link.findall(tag):
                    shift(el)
    for j in root.findall("joint"):
        p = j.find("parent")
        if p is not None and p.get("link") == foot:
            shift(j)
    return ET.tostring(root, encoding="unicode")


def robot_pivoting_at(robot: Robot, cm: ContactModel, point: FloatArray, q: FloatArray):
    """The robot with its passive Euler joints at the world point ``point`` of its foot at q.

    Example-robot-data robots re-rooted at a sidecar ``[contact] link`` are re-rooted there
    (:func:`rerooted_with_offset`); a URDF that carries the
    Euler joints itself (humanoid7_foot) gets the contents of the joint ``gamma``'s child link
    moved so the point sits at the joints. Same joint values, same pose up to a translation.
    """
    from impctl.robot.model import Robot

    contact = robot.sidecar.tables.get("contact", {})
    if "link" in contact:
        oMf = robot.frame_placement(q, str(contact["link"]))
        offset = [float(x) for x in oMf.actInv(point - np.array([0.0, 0.0, cm.z_shift]))]
        return rerooted_with_offset(robot, offset)
    jid = robot.model.getJointId("gamma")
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, np.asarray(q, float))
    c = np.asarray(data.oMi[jid].actInv(point - np.array([0.0, 0.0, cm.z_shift])), float)
    xml = robot._xml
    foot = None
    for j in xml.findall("joint"):
        if j.get("name") == "gamma":
            child = j.find("child")
            foot = None if child is None else child.get("link")
    if foot is None:
        return None
    text = _shift_foot(robot.urdf_path.read_text(encoding="utf-8"), str(foot), c)
    return Robot(_cached_urdf(text, robot.name), copy.deepcopy(robot.sidecar), name=robot.name)


def rerooted_with_offset(robot: Robot, offset: list[float]):
    """The robot re-rooted at its sidecar's ``[contact] link`` with another ``offset`` [m]."""
    from impctl.robot.loading import _erd
    from impctl.robot.model import Robot
    from impctl.robot.reroot import reroot_urdf
    from impctl.robot.sources import EXAMPLE_ROBOT_DATA

    link = str(robot.sidecar.tables["contact"]["link"])
    sc = copy.deepcopy(robot.sidecar)
    sc.tables.setdefault("contact", {})["offset"] = offset
    if getattr(robot, "rerooted", False):  # the Robot re-roots its URDF at [contact] itself
        return Robot(robot.urdf_path, sc, name=robot.name)
    if robot.name not in EXAMPLE_ROBOT_DATA:
        return None
    src, _ = _erd(robot.name)
    text = reroot_urdf(
        src.read_text(encoding="utf-8"),
        link,
        offset,
        contact_frame=robot.contact_frame or "foot_contact",
        source=f"example-robot-data {EXAMPLE_ROBOT_DATA[robot.name]}, pivot at the support point",
    )
    return Robot(_cached_urdf(text, robot.name), sc, name=robot.name)


def support_pivot(cm: ContactModel, q0: FloatArray, v0: FloatArray) -> tuple[FloatArray, float]:
    """The point the foot pivots about at the start: the support polygon's point nearest the COM.

    The robot is placed at (q0, v0) on the floor; the stance geometry's contact points span the
    support polygon. A fall starts with the centre of mass outside it, and the foot tips over
    the polygon's point closest to the COM's ground projection — a corner when the COM lies
    beside the pivot edge. The planner's pivot should be that point.

    Returns:
        (point, distance): the support point in the world [m] (z at the floor) and its
        horizontal distance from the planner's pivot [m].
    """
    d = placed_on_floor(cm, q0, v0)
    allp = stance_points(cm, d)
    pts = [p[:2] for p in allp if p[2] < 1e-4]
    pivot = np.array(d.site_xpos[cm.pivot_site])
    if not pts:
        return pivot, 0.0
    P = np.unique(np.round(np.array(pts), 9), axis=0)
    c = np.array(d.subtree_com[0][:2])
    best, best_d = P[0], math.inf
    segs = [(P[i], P[j]) for i in range(len(P)) for j in range(i, len(P))]
    for a, b in segs:  # nearest point of the polygon's edges (and vertices) to the COM
        ab = b - a
        t = 0.0 if float(ab @ ab) == 0.0 else float(np.clip((c - a) @ ab / (ab @ ab), 0, 1))
        x = a + t * ab
        dist = float(np.linalg.norm(c - x))
        if dist < best_d:
            best, best_d = x, dist
    point = np.array([best[0], best[1], 0.0])
    return point, float(np.linalg.norm(point[:2] - pivot[:2]))


def rerooted_at_support(robot: Robot, cm: ContactModel, q0: FloatArray, v0: FloatArray):
    """The robot re-rooted at its support pivot (:func:`support_pivot`), or None.

    Robots re-rooted at a sidecar ``[contact] link`` and ``offset`` are re-rooted again with the
    offset of the support point; the others, or a pivot already within 1 mm, give None. The
    same joint values describe the same pose when the pivot moves along the edge the foot
    stands on, so the initial state is unchanged.
    """
    point, dist = support_pivot(cm, q0, v0)
    contact = robot.sidecar.tables.get("contact", {})
    if dist < 1e-3 or "link" not in contact:
        return None
    link = str(contact["link"])
    oMf = robot.frame_placement(q0, link)
    offset = [float(x) for x in oMf.actInv(point - np.array([0.0, 0.0, cm.z_shift]))]
    return rerooted_with_offset(robot, offset)
