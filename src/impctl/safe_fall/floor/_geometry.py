"""The feet's geometry from the URDF: collision shapes, which links are feet, soles.

The URDF's ``<collision>`` elements are read here (primitives, meshes and their vertices, the
links fixed to a foot) for the contact model.

Used by :func:`~impctl.safe_fall.floor.mujoco_model.build_contact_model` when every body pushes:

* the **stance sole** is the collision geometry of the stance foot's rigid component (the link
  and the links fixed to it) that reaches that component's lowest point in the robot's neutral
  pose (the re-rooted robot stands upright there); links fixed to the foot that do not reach the
  floor (humanoid7_foot's shank) are ordinary pushing bodies, not sole;
* a **support foot** is any other link whose collision geometry reaches the same height in the
  neutral pose (the second foot of a robot standing in double support, Talos and G1);
* a foot given as a **mesh** becomes a thin box fitted to the mesh's bottom: the vertices within
  :data:`SOLE_SLICE` of the lowest one along the neutral pose's vertical, their extent in the
  horizontal directions, :data:`SOLE_SLICE` thick (a mesh's bounding box would be as tall as the
  whole foot).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import ContactModelError

if TYPE_CHECKING:
    from impctl.robot import Robot

FloatArray = NDArray[np.float64]

#: Height of the slice of a foot mesh taken as its sole, and the fitted sole's thickness [m].
SOLE_SLICE = 0.01
#: A link whose collision geometry is this close to the lowest sole point is a foot [m].
FOOT_TOLERANCE = 0.005


@dataclass(frozen=True)
class FittedSole:
    """A box sole fitted to the bottom of a foot mesh, in the link frame.

    Attributes:
        placement: Box centre and axes in the link frame.
        half_size: Half extents (x, y, thickness/2) [m].
    """

    placement: pin.SE3
    half_size: FloatArray


def shape_points(kind: str, size: tuple[float, ...], verts: FloatArray | None) -> FloatArray:
    """Points of a collision shape in its own frame whose lowest one bounds it from below.

    Args:
        kind: ``box``, ``sphere``, ``cylinder`` or ``mesh``.
        size: URDF size (box: full extents; sphere: radius; cylinder: radius, length; mesh:
            scale, already applied to ``verts``).
        verts: Mesh vertices (scaled), shape (n, 3); None for primitives.

    Returns:
        Points, shape (k, 3) [m]; for a sphere its centre and six poles.
    """
    if kind == "mesh":
        return np.zeros((0, 3)) if verts is None else verts
    if kind == "box":
        h = np.asarray(size) / 2
        return np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * h
    if kind == "sphere":
        r = size[0]
        return np.vstack([np.zeros(3), r * np.eye(3), -r * np.eye(3)])
    r, length = size[0], size[1]
    ang = np.linspace(0.0, 2 * math.pi, 37)[:-1]
    rim = np.array([[r * math.cos(a), r * math.sin(a)] for a in ang])
    return np.vstack(
        [np.column_stack([rim, np.full(len(rim), z)]) for z in (-length / 2, length / 2)]
    )


def lowest_height(points: FloatArray, X: pin.SE3, R_link: FloatArray, p_link: FloatArray) -> float:
    """World height of the lowest of ``points`` (shape frame X in a link at R_link, p_link) [m].

    A sphere's points are its centre and poles, so the lowest pole is its lowest point.
    """
    if len(points) == 0:
        return math.inf
    w = (points @ X.rotation.T + X.translation) @ R_link.T + p_link
    return float(np.min(w[:, 2]))


def fit_sole(verts: FloatArray, X: pin.SE3, up_link: FloatArray) -> FittedSole:
    """Fit a thin box to the bottom of a mesh (vertices in the shape frame X of a link).

    Args:
        verts: Scaled mesh vertices in the shape frame, shape (n, 3) [m].
        X: Shape frame in the link frame.
        up_link: The world vertical of the neutral pose in the link frame, shape (3,).

    Returns:
        The sole box in the link frame.
    """
    pts = verts @ X.rotation.T + X.translation  # link frame
    u = np.asarray(up_link, float) / np.linalg.norm(up_link)
    ex = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    ex = ex - (ex @ u) * u
    ex /= np.linalg.norm(ex)
    ey = np.cross(u, ex)
    R = np.column_stack([ex, ey, u])  # sole frame in the link frame
    local = pts @ R
    hmin = float(local[:, 2].min())
    bottom = local[local[:, 2] <= hmin + SOLE_SLICE]
    lo, hi = bottom[:, :2].min(axis=0), bottom[:, :2].max(axis=0)
    centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hmin + SOLE_SLICE / 2])
    half = np.array([(hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, SOLE_SLICE / 2])
    return FittedSole(pin.SE3(R, R @ centre), np.maximum(half, 1e-4))


def foot_links(
    robot: Robot, cols: list[Any], points: list[FloatArray], stance_component: set[str]
) -> tuple[set[str], set[str]]:
    """The stance sole's links and the support feet's links (see the module docstring).

    Args:
        robot: The planner's robot (its Pinocchio model gives the neutral pose).
        cols: Collision shapes (``link``, ``origin`` fields).
        points: Per shape, its points (:func:`shape_points`).
        stance_component: The stance foot link and the links fixed to it.

    Returns:
        (sole links, support-foot links), disjoint.
    """
    m = robot.model
    d = m.createData()
    pin.framesForwardKinematics(m, d, pin.neutral(m))
    heights: dict[str, float] = {}
    for c, pts in zip(cols, points, strict=True):
        if not m.existFrame(c.link, pin.BODY):
            continue
        oM = d.oMf[m.getFrameId(c.link, pin.BODY)]
        h = lowest_height(pts, c.origin, oM.rotation, oM.translation)
        heights[c.link] = min(heights.get(c.link, math.inf), h)
    stance = {k: h for k, h in heights.items() if k in stance_component}
    if not stance:
        return set(), set()
    low = min(stance.values())
    sole = {k for k, h in stance.items() if h <= low + FOOT_TOLERANCE}
    support = {
        k for k, h in heights.items() if k not in stance_component and h <= low + FOOT_TOLERANCE
    }
    return sole, support


def up_in_link(robot: Robot, link: str) -> FloatArray:
    """The world vertical of the neutral pose in a link's frame, shape (3,)."""
    m = robot.model
    d = m.createData()
    pin.framesForwardKinematics(m, d, pin.neutral(m))
    R = d.oMf[m.getFrameId(link, pin.BODY)].rotation
    return np.asarray(R.T @ np.array([0.0, 0.0, 1.0]), float)


# ---- URDF collision shapes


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
