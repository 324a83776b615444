"""What an animation draws besides the robots, and the framing of the scene.

The safe-fall figures of Chapter 5 show the impulse instants (a sphere that lights up at the
contact point, or at the centre of mass when the robot has no contact frame, for ``flash``
seconds after each :class:`~impctl.trajectory.ImpulseEvent`), the lean line from the contact
point to the centre of mass (Eq. 5.3), the ground plane, and arrows for fall directions ψ
measured in the ground plane from +x towards +y (Eq. 5.4). :class:`Markers` says which of them
to draw; the camera is placed to fit the bounding sphere of everything drawn.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.robot.model import Robot
from impctl.viz._colors import (
    DESIRED_COLOR,
    GROUND_COLOR,
    IMPULSE_COLOR,
    LEAN_COLOR,
    REFERENCE_COLOR,
    css,
    material,
)
from impctl.viz._frames import MotionFrames
from impctl.viz._meshcat_scene import Scene, mc_geom, to_local_camera
from impctl.viz._robot_drawing import pose

__all__ = ["Markers"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Markers:
    """What to draw besides the robots.

    Attributes:
        impulses: Flash a sphere at each impulse event of the main trajectory.
        flash: How long each impulse sphere stays visible [s].
        lean_line: Draw the lean line contact point → COM (Eq. 5.3) and the COM; ``None``
            draws it when the robot has a contact frame.
        ground: Height of the ground plane [m] (world z); ``None`` for no plane.
        desired_psi: Desired fall direction ψ [rad] in the ground plane, from +x towards +y
            (Eq. 5.4), drawn as a green arrow; ``None`` for none.
        reference_psi: A second direction [rad] (e.g. the default fall's), a grey arrow.
        arrow_origin: World point the arrows start from; default: the contact point at the first
            frame (the world origin without a contact frame), at ground height.
        arrow_length: Arrow length [m]; default: 60 % of the scene radius.
    """

    impulses: bool = True
    flash: float = 0.25
    lean_line: bool | None = None
    ground: float | None = None
    desired_psi: float | None = None
    reference_psi: float | None = None
    arrow_origin: tuple[float, float, float] | None = None
    arrow_length: float | None = None


def has_contact(robot: Robot) -> bool:
    """Whether the robot declares a contact frame (the lean line and flashes start there)."""
    return robot.contact_frame is not None


def _contact_or_com(robot: Robot, q: FloatArray) -> FloatArray:
    return robot.contact_point(q) if has_contact(robot) else robot.com(q)


def _segment_pose(a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """Position, quaternion (x, y, z, w) and length of a unit +y cylinder spanning a → b."""
    d = b - a
    length = float(np.linalg.norm(d))
    if length < 1e-12:
        return (a + b) / 2, np.array([0.0, 0.0, 0.0, 1.0]), 1e-6
    quat = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), d / length)
    return (a + b) / 2, np.asarray(quat.coeffs()), length


def _arrow(scene: Scene, path: str, origin: FloatArray, psi: float, length: float, color: int):
    """An arrow in the horizontal plane from ``origin`` along azimuth ψ (Eq. 5.4)."""
    r = 0.02 * length
    M = np.eye(4)
    M[:3, :3] = pin.rpy.rpyToMatrix(0.0, 0.0, psi) @ pin.rpy.rpyToMatrix(0.0, 0.0, -np.pi / 2)
    M[:3, 3] = origin
    scene.set_transform(path, M)
    mat = material(color, 1.0)
    scene.set_object(f"{path}/shaft", mc_geom.Cylinder(0.8 * length, r), mat)
    shaft = np.eye(4)
    shaft[1, 3] = 0.4 * length
    scene.set_transform(f"{path}/shaft", shaft)
    scene.set_object(
        f"{path}/head", mc_geom.Cylinder(0.2 * length, radiusTop=0.0, radiusBottom=3 * r), mat
    )
    head = np.eye(4)
    head[1, 3] = 0.9 * length
    scene.set_transform(f"{path}/head", head)


def _event_frames(t_event: float, flash: float, fps: float, n: int) -> tuple[list[float], list]:
    k0 = max(0.0, t_event * fps)
    k1 = min(k0 + max(flash * fps, 1.0), float(n - 1))
    if k0 <= 0.0:
        return [0.0, max(k1, 1e-3)], [True, False]
    return [0.0, k0, max(k1, k0 + 1e-3)], [False, True, False]


def draw_lean_line(
    scene: Scene, motion: MotionFrames, frames: FloatArray, radius: float
) -> tuple[tuple[str, str], FloatArray]:
    """The lean line contact point → COM (Eq. 5.3) and the COM, animated; legend row and COM.

    ``motion`` is the main motion at the ``frames``; ``radius`` [m] sizes the line. Returns the
    legend row and the COM per frame, shape (n, 3) [m] (world).
    """
    n = len(frames)
    robots = [motion.robots[nm] for nm in motion.names]
    com = np.array([r.com(x) for r, x in zip(robots, motion.q)])
    cp = np.array([r.contact_point(x) for r, x in zip(robots, motion.q)])
    if motion.world is not None:
        com = np.array([motion.to_world(i, c) for i, c in enumerate(com)])
        cp = np.array([motion.to_world(i, c) for i, c in enumerate(cp)])
    poses = [_segment_pose(a, b) for a, b in zip(cp, com)]
    r = 0.01 * radius
    lean_mat = material(LEAN_COLOR, 1.0)
    scene.set_object("/meshcat/markers/lean", mc_geom.Cylinder(1.0, r), lean_mat)
    scene.set_object("/meshcat/markers/com", mc_geom.Sphere(2.5 * r), material(LEAN_COLOR, 1.0))
    pos = np.array([p for p, _, _ in poses])
    quat = np.array([qq for _, qq, _ in poses])
    scale = [[1.0, length, 1.0] for _, _, length in poses]
    pose(scene, "/meshcat/markers/lean", pos, quat, frames)
    pose(scene, "/meshcat/markers/com", com, np.tile([0, 0, 0, 1.0], (n, 1)), frames)
    if n == 1:
        scene.set_property("/meshcat/markers/lean", "scale", scale[0])
    else:
        scene.track("/meshcat/markers/lean", "scale", "vector3", frames, scale)
    return (css(LEAN_COLOR), "lean line (contact → COM)"), com


def draw_impulses(
    scene: Scene,
    events: Sequence[float],
    motion: MotionFrames,
    t_start: float,
    duration: float,
    fps: float,
    flash: float,
    radius: float,
    n: int,
) -> tuple[str, str]:
    """A sphere at the contact point (or COM) that flashes at each impulse instant; its legend.

    ``motion`` is the main motion at its ``n`` frames at ``fps``.
    """
    for k, te in enumerate(sorted(events)):
        rel = float(te) - t_start
        if not (0.0 <= rel <= duration + 1e-9):
            continue
        i = min(int(round(rel * fps)), n - 1)
        # the root's world placement applies to markers too
        p = motion.to_world(i, _contact_or_com(motion.robots[motion.names[i]], motion.q[i]))
        path_k = f"/meshcat/markers/impulse{k}"
        scene.set_object(path_k, mc_geom.Sphere(0.06 * radius), material(IMPULSE_COLOR, 0.85))
        M = np.eye(4)
        M[:3, 3] = p
        scene.set_transform(path_k, M)
        fr, vals = _event_frames(rel, flash, fps, n)
        scene.track(path_k, "visible", "boolean", fr, vals)
    return (css(IMPULSE_COLOR), f"impulse ({len(events)})")


def draw_directions(
    scene: Scene, markers: Markers, robot0: Robot, q0: FloatArray, radius: float
) -> list[tuple[str, str]]:
    """The desired and reference fall directions as arrows on the ground; their legend rows."""
    rows: list[tuple[str, str]] = []
    if markers.arrow_origin is not None:
        origin = np.asarray(markers.arrow_origin, dtype=float)
    elif has_contact(robot0):
        origin = robot0.contact_point(q0)
    else:
        origin = np.zeros(3)
    if markers.ground is not None:
        origin = np.array([origin[0], origin[1], markers.ground])
    length = markers.arrow_length or 0.6 * radius
    for key, psi, col, text in (
        ("desired", markers.desired_psi, DESIRED_COLOR, "desired direction ψ"),
        ("reference", markers.reference_psi, REFERENCE_COLOR, "reference direction ψ"),
    ):
        if psi is not None:
            lift = np.array([0.0, 0.0, 0.004 * radius])
            _arrow(scene, f"/meshcat/markers/{key}", origin + lift, float(psi), length, col)
            rows.append((css(col), f"{text} = {math.degrees(float(psi)):.1f}°"))
    return rows


def frame_scene(
    scene: Scene,
    all_pts: FloatArray,
    origins: Sequence[FloatArray],
    radius: float,
    ground: float | None,
) -> None:
    """Centre the scene at the world origin (the orbit target), the ground; place the camera."""
    lo, hi = all_pts.min(axis=0), all_pts.max(axis=0)
    centre = (lo + hi) / 2
    if ground is not None:
        z_ground = float(ground)
        half = 1.6 * radius
        scene.set_object(
            "/meshcat/markers/ground",
            mc_geom.Box([2 * half, 2 * half, 0.002 * radius]),
            material(GROUND_COLOR, 0.55),
        )
        M = np.eye(4)
        M[:3, 3] = [centre[0], centre[1], z_ground - 0.002 * radius]
        scene.set_transform("/meshcat/markers/ground", M)
    shift = np.eye(4)
    shift[:3, 3] = -centre
    scene.set_transform("/meshcat", shift)
    grid = shift.copy()
    grid[2, 3] = (ground if ground is not None else 0.0) - centre[2]
    scene.set_transform("/Grid", grid)
    scene.set_property("/Grid", "visible", ground is not None)
    scene.set_property("/Axes", "visible", False)
    # a planar robot (the house style: motion in the world x-z plane) is seen from −y
    o = np.vstack(origins) if origins else all_pts
    o_span = o.max(axis=0) - o.min(axis=0)
    planar = o_span[1] < 1e-6 + 0.02 * max(float(np.max(o_span)), 1e-9)
    view = np.array([0.0, -1.0, 0.12]) if planar else np.array([0.75, -1.2, 0.6])
    view /= np.linalg.norm(view)
    # the bounding sphere fits the 75° vertical field of view of meshcat's camera
    distance = 1.15 * radius / math.sin(math.radians(75.0) / 2) + 0.05
    scene.set_property(
        "/Cameras/default/rotated/<object>", "position", to_local_camera(distance * view)
    )
