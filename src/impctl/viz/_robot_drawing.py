"""A robot drawn from its URDF visuals in a meshcat scene, each link an animation track.

Every ``<visual>`` (:mod:`impctl.robot._urdf_visuals`) is placed by Pinocchio forward kinematics
at its link's BODY frame, optionally behind a per-frame world placement of the model's root;
each link becomes a track of position and quaternion keyframes. A motion that switches robots
draws each robot in its own group, visible on the frames where it is the one simulated.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import RobotDescriptionError, RobotModelWarning
from impctl.robot._urdf_visuals import MeshRefused, Visual, read_visuals_checked, resolve_mesh
from impctl.robot.model import Robot
from impctl.viz._colors import material, rgb_int
from impctl.viz._meshcat_scene import Scene
from impctl.viz._meshes import geometry, local_corners

FloatArray = NDArray[np.float64]


def sidecar_mesh_dir(robot: Robot) -> Path | None:
    """The sidecar's ``[viz] mesh_dir`` (relative to the sidecar's folder), or None."""
    d = robot.sidecar.tables.get("viz", {}).get("mesh_dir")
    if d is None:
        return None
    p = Path(str(d))
    if not p.is_absolute() and robot.sidecar.path is not None:
        p = robot.sidecar.path.parent / p
    return p


@lru_cache(maxsize=32)
def checked_visuals(
    urdf_path: Path, urdf_text: str, mesh_dir: Path | None
) -> tuple[tuple[Visual, ...], tuple[tuple[str, str], ...], tuple[tuple[Path, str], ...]]:
    """Visuals, refused meshes (URI, reason) and embedded meshes (file, URI)."""
    visuals, refused = read_visuals_checked(urdf_text, urdf_path, mesh_dir)
    root = ET.fromstring(urdf_text)
    uris = [str(m.get("filename", "")) for m in root.iter("mesh")]
    files = []
    for uri in dict.fromkeys(uris):
        if uri in dict(refused):
            continue
        try:
            files.append((resolve_mesh(uri, urdf_path, mesh_dir), uri))
        except (MeshRefused, RobotDescriptionError):
            continue
    for _uri, why in refused:
        warnings.warn(f"{urdf_path}: {why}; not drawn", RobotModelWarning, stacklevel=3)
    return tuple(visuals), tuple(refused), tuple(files)


def _visuals_of(
    urdf_path: Path, urdf_text: str, mesh_dir: Path | None = None
) -> tuple[Visual, ...]:
    return checked_visuals(urdf_path, urdf_text, mesh_dir)[0]


class _Drawing:
    """One robot's visuals in the scene under ``prefix``; link groups animated per frame."""

    def __init__(
        self,
        scene: Scene,
        robot: Robot,
        prefix: str,
        color: int | None,
        opacity: float,
        mesh_max_faces: int | None = None,
    ) -> None:
        self.robot = robot
        self.prefix = prefix
        self.data = robot.model.createData()
        visuals, refused, files = checked_visuals(
            robot.urdf_path, robot.urdf_text, sidecar_mesh_dir(robot)
        )
        used = {v.mesh for v in visuals if v.mesh is not None}
        for f, uri in files:
            if f in used:
                scene.embedded[uri] = f.stat().st_size
        scene.refused.update(dict(refused))
        model = robot.model
        self.links: list[tuple[str, int]] = []
        self.corners: dict[str, FloatArray] = {}
        seen: set[str] = set()
        for k, v in enumerate(visuals):
            if not model.existFrame(v.link, pin.BODY):
                continue  # a link removed from the model (none in practice: locking keeps frames)
            if v.link not in seen:
                seen.add(v.link)
                self.links.append((v.link, int(model.getFrameId(v.link, pin.BODY))))
            geom, intrinsic = geometry(v, mesh_max_faces)
            box = local_corners(v)
            if box is not None:
                corners = (v.origin[:3, :3] @ box.T).T + v.origin[:3, 3]
                self.corners[v.link] = np.vstack(
                    [self.corners.get(v.link, np.zeros((1, 3))), corners]
                )
            c = rgb_int(v.rgba) if color is None else color
            a = float(v.rgba[3]) * opacity
            path = f"{prefix}/{v.link}/visual{k}"
            scene.set_object(path, geom, material(c, a))
            scene.set_transform(path, v.origin @ intrinsic)

    def placements(self, qs: Sequence[FloatArray], world: Sequence[FloatArray] | None):
        """Per link: (positions (n, 3), quaternions (n, 4) as x, y, z, w)."""
        model, data = self.robot.model, self.data
        n = len(qs)
        pos = {name: np.empty((n, 3)) for name, _ in self.links}
        quat = {name: np.empty((n, 4)) for name, _ in self.links}
        for i, qf in enumerate(qs):
            pin.forwardKinematics(model, data, qf)
            pin.updateFramePlacements(model, data)
            W = None if world is None else pin.SE3(np.asarray(world[i], dtype=float))
            for name, fid in self.links:
                M = data.oMf[fid] if W is None else W * data.oMf[fid]
                pos[name][i] = M.translation
                quat[name][i] = pin.Quaternion(M.rotation).coeffs()
        return pos, quat

    def extent_points(self, pos: dict[str, FloatArray], quat: dict[str, FloatArray]) -> FloatArray:
        """World points bounding the visuals over (a subsample of) the frames, for framing."""
        out = []
        for name, _ in self.links:
            P, Q = pos[name], quat[name]
            step = max(1, len(P) // 40)
            local = self.corners.get(name, np.zeros((1, 3)))
            for i in range(0, len(P), step):
                R = pin.Quaternion(Q[i][3], *Q[i][:3]).toRotationMatrix()
                out.append(local @ R.T + P[i])
        return np.vstack(out) if out else np.zeros((1, 3))


def pose(scene: Scene, path: str, pos: FloatArray, quat: FloatArray, frames: FloatArray) -> None:
    """Animate (or, for one frame, place) the group at ``path``."""
    if len(frames) == 1:
        M = pin.XYZQUATToSE3(np.concatenate([pos[0], quat[0]])).homogeneous
        scene.set_transform(path, M)
        return
    scene.track(path, "position", "vector3", frames, pos.tolist())
    scene.track(path, "quaternion", "quaternion", frames, quat.tolist())


def _hold_fill(mask: NDArray[np.bool_]) -> NDArray[np.int_]:
    """Index of the nearest frame where ``mask`` holds (for poses of an inactive robot)."""
    idx = np.flatnonzero(mask)
    pos = np.searchsorted(idx, np.arange(len(mask)))
    pos = np.clip(pos, 0, len(idx) - 1)
    prev = np.clip(pos - 1, 0, len(idx) - 1)
    a, b = idx[pos], idx[prev]
    return np.where(np.abs(a - np.arange(len(mask))) <= np.abs(b - np.arange(len(mask))), a, b)


def draw_motion(
    scene: Scene,
    robots: Mapping[str, Robot],
    qs: list[FloatArray],
    names: list[str],
    frames: FloatArray,
    prefix: str,
    color: int | None,
    opacity: float,
    world: Sequence[FloatArray] | None,
    origins: list[FloatArray],
    mesh_max_faces: int | None = None,
) -> list[FloatArray]:
    """Draw every robot that appears in ``names``.

    Returns points bounding the drawn visuals over the motion (for framing); the link origins
    are appended to ``origins`` (to tell a planar motion from a spatial one).
    """
    points: list[FloatArray] = []
    present = list(dict.fromkeys(names))
    for name in present:
        robot = robots[name]
        sub = prefix if len(present) == 1 else f"{prefix}/{name}"
        drawing = _Drawing(scene, robot, sub, color, opacity, mesh_max_faces)
        mask = np.array([n == name for n in names])
        fill = _hold_fill(mask)
        q_r = [qs[i] for i in fill]
        w_r = None if world is None else [world[i] for i in fill]
        pos, quat = drawing.placements(q_r, w_r)
        for link, _ in drawing.links:
            pose(scene, f"{sub}/{link}", pos[link], quat[link], frames)
            points.append(pos[link])
            origins.append(pos[link])
        points.append(drawing.extent_points(pos, quat))
        if len(present) > 1:
            if len(frames) == 1:
                scene.set_property(sub, "visible", bool(mask[0]))
            else:
                scene.track(sub, "visible", "boolean", frames, [bool(m) for m in mask])
    return points


def main_color(robot: Robot) -> int:
    """Legend colour of a robot drawn in its URDF colours: its first visual's."""
    visuals = _visuals_of(robot.urdf_path, robot.urdf_text, sidecar_mesh_dir(robot))
    return rgb_int(visuals[0].rgba) if visuals else rgb_int((0.69, 0.77, 0.87))


def scene_radius(points: list[FloatArray]) -> float:
    if not points:
        return 1.0
    pts = np.vstack(points)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return max(0.5 * float(np.linalg.norm(hi - lo)), 0.3)
