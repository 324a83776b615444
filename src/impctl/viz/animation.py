"""Browser animations: a Trajectory as one self-contained meshcat HTML file.

Over 400 lines: the meshcat scene (robots, ghosts, markers, framing), its recording as animation
tracks and the self-contained HTML export are one pipeline over one frame grid.

The robot is drawn from its URDF ``<visual>`` elements (box, cylinder, sphere, STL/DAE/OBJ
meshes; :mod:`impctl.robot._urdf_visuals`), each link placed by Pinocchio forward kinematics at its
BODY frame. The trajectory is resampled on a uniform grid of ``fps`` frames per second — linear
interpolation on the configuration manifold (``pin.interpolate``) inside a flow, the post-reset
sample at a reset, no interpolation across a robot switch — and every link becomes a meshcat
animation track (position and quaternion keyframes). Ghosts (other trajectories, e.g. the default
fall beside the controlled one, Sec. 5.5) share the time axis and are drawn semi-transparent.

:class:`Markers` adds what the safe-fall figures of Chapter 5 show: the impulse instants (a
sphere that lights up at the contact point, or at the centre of mass when the robot has no
contact frame, for ``flash`` seconds after each :class:`~impctl.trajectory.ImpulseEvent`), the
lean line from the contact point to the centre of mass (Eq. 5.3), the ground plane, and arrows
for fall directions ψ measured in the ground plane from +x towards +y (Eq. 5.4).

The page is written by :meth:`impctl.viz._meshcat_scene.Scene.to_html`: the meshcat viewer's
JavaScript is inlined, no server is started and nothing is fetched from the network. Files are
written atomically (temporary file in the same folder, then ``os.replace``).
"""

from __future__ import annotations

import io
import math
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from impctl.errors import (
    AnimationError,
    MeshDecimationError,
    RobotDescriptionError,
    RobotModelWarning,
    StateError,
)
from impctl.robot._urdf_visuals import (
    MESH_FORMATS,
    MeshRefused,
    Visual,
    read_visuals_checked,
    resolve_mesh,
)
from impctl.robot.model import Robot
from impctl.trajectory import Trajectory
from impctl.viz._meshcat_scene import Scene, mc_geom, to_local_camera, write_atomic

__all__ = [
    "Markers",
    "Ghost",
    "animate_trajectory",
    "animate_frames",
    "animate_robot_pose",
]

FloatArray = NDArray[np.float64]

#: Colours (Tableau 10) of the drawing elements.
GHOST_COLOR = 0xB07AA1  # purple
IMPULSE_COLOR = 0xE15759  # red
LEAN_COLOR = 0xEDC948  # yellow
DESIRED_COLOR = 0x59A14F  # green
REFERENCE_COLOR = 0xBAB0AC  # grey
GROUND_COLOR = 0x8C8C8C

#: Rotation taking three.js's cylinder axis (+y) to URDF's (+z): +90° about x.
_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])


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


@dataclass(frozen=True)
class Ghost:
    """A second robot motion drawn semi-transparent in the same scene.

    Attributes:
        robot: Its robot (may be the main robot).
        traj: Its trajectory (time axis shared with the main one, both from their start).
        color: RGB colour as 0xRRGGBB.
        opacity: In (0, 1].
        label: Legend text.
    """

    robot: Robot
    traj: Trajectory
    color: int = GHOST_COLOR
    opacity: float = 0.35
    label: str = "ghost"


# ------------------------------------------------------------------------- resampling
def _frame_times(duration: float, fps: float) -> FloatArray:
    n = int(math.ceil(duration * fps - 1e-9)) + 1
    return np.minimum(np.arange(n) / fps, duration)


def _check_fps(fps: float) -> float:
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise AnimationError(f"fps must be a positive number of frames per second, got {fps!r}")
    return float(fps)


def _ordered(traj: Trajectory) -> tuple[FloatArray, FloatArray, list[str]]:
    """(t, q, robot names) in increasing time (a backward trajectory is reversed)."""
    t = np.asarray(traj.t, dtype=float)
    q = np.asarray(traj.q, dtype=float)
    names = list(traj.robot) if len(traj.robot) == len(t) else [""] * len(t)
    if t.ndim != 1 or len(t) == 0 or q.ndim != 2 or q.shape[0] != len(t):
        raise AnimationError(
            f"trajectory needs t of shape (N,) and q of shape (N, nq) with N ≥ 1, got "
            f"t {t.shape} and q {q.shape}"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise StateError("trajectory contains NaN or infinity; cannot animate it")
    if len(t) > 1 and t[-1] < t[0]:
        t, q, names = t[::-1], q[::-1], names[::-1]
    return t, q, names


def _resample(
    robots: Mapping[str, Robot],
    t: FloatArray,
    q: FloatArray,
    names: list[str],
    times: FloatArray,
    default: str,
) -> tuple[list[FloatArray], list[FloatArray], list[str]]:
    """Independent and full Pinocchio configurations and robot names at ``times``.

    ``times`` are relative to ``t[0]``. Inside a flow the configuration is interpolated
    linearly (``pin.interpolate`` on a free-flyer's quaternion); at a repeated time (a reset)
    the later sample is used; there is no interpolation across a robot switch.
    """
    rel = t - t[0]
    out_q: list[FloatArray] = []
    out_f: list[FloatArray] = []
    out_n: list[str] = []
    for s in times:
        i = int(np.searchsorted(rel, s, side="right")) - 1
        i = min(max(i, 0), len(rel) - 1)
        name = names[i] or default
        robot = robots[name]
        qa = q[i, : robot.nq]
        j = i + 1
        if j < len(rel) and rel[j] > rel[i] and (names[j] or default) == name and s > rel[i]:
            u = min(1.0, (s - rel[i]) / (rel[j] - rel[i]))
            qb = q[j, : robot.nq]
            if robot.model.nq == robot.model.nv:
                qa = (1.0 - u) * qa + u * qb
            else:
                qa = np.asarray(pin.interpolate(robot.model, qa, qb, u))
        qa = np.asarray(qa, dtype=float)
        out_q.append(qa)
        out_f.append(np.asarray(robot.full_q(qa), dtype=float))
        out_n.append(name)
    return out_q, out_f, out_n


def _robot_table(robot: Robot, extra: Mapping[str, Robot] | None, names: list[str]):
    table = {robot.name: robot, **(dict(extra) if extra else {})}
    missing = sorted({n for n in names if n and n not in table})
    if missing:
        raise AnimationError(
            f"trajectory switches to robot(s) {', '.join(missing)}; pass them in robots= "
            f"(known: {', '.join(sorted(table))})"
        )
    return table


# ------------------------------------------------------------------------- geometry
#: Rotations taking a COLLADA document's up axis to +z.
_UP_TO_Z = {
    "Y_UP": np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]]),
    "X_UP": np.array([[0.0, 0, -1, 0], [0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1]]),
}


def _collada_up_axis(path: Path) -> str:
    """The ``<up_axis>`` of a COLLADA file's asset (``Z_UP`` when absent)."""
    with path.open("rb") as fh:
        head = fh.read(8192).decode("utf-8", errors="replace")
    start = head.find("<up_axis>")
    if start < 0:
        return "Z_UP"
    return head[start + 9 : head.find("</up_axis>", start)].strip()


@lru_cache(maxsize=256)
def _mesh_geometry(path: Path) -> Any:
    """Meshcat geometry of a mesh file.

    COLLADA files are converted to one binary STL triangle mesh (trimesh + pycollada, the
    document's node transforms applied): the viewer's own COLLADA path merges the document's
    geometries and fails on files whose geometries carry different vertex attributes (iCub's
    meshes), leaving the whole page without a scene. Without trimesh the file is embedded as it
    is.
    """
    fmt = MESH_FORMATS[path.suffix.lower()]
    if fmt == "stl":
        return mc_geom.StlMeshGeometry.from_file(str(path))
    if fmt == "dae":
        try:
            import trimesh

            mesh: Any = trimesh.load(str(path), force="mesh")
            up = _collada_up_axis(path)
            if up in _UP_TO_Z:  # trimesh ignores <up_axis>; URDF viewers apply it
                mesh.apply_transform(_UP_TO_Z[up])
            if len(mesh.faces):
                data: Any = mesh.export(file_type="stl")
                return mc_geom.StlMeshGeometry.from_stream(io.BytesIO(bytes(data)))
        except Exception as exc:  # noqa: BLE001 - any loader failure: embed the file itself
            warnings.warn(
                f"{path}: cannot convert to STL ({type(exc).__name__}: {exc}); embedding it as "
                "COLLADA",
                RuntimeWarning,
                stacklevel=2,
            )
    return mc_geom.MeshGeometry(path.read_text(encoding="utf-8", errors="replace"), fmt)


def _check_mesh_max_faces(mesh_max_faces: int | None) -> int | None:
    """Validate ``mesh_max_faces`` and, when set, that the decimation backend is importable."""
    if mesh_max_faces is None:
        return None
    if (
        isinstance(mesh_max_faces, bool)
        or not isinstance(mesh_max_faces, (int, np.integer))
        or (mesh_max_faces < 4)
    ):
        raise AnimationError(
            f"mesh_max_faces must be an integer ≥ 4 (or None for the meshes as they are), "
            f"got {mesh_max_faces!r}"
        )
    try:
        import fast_simplification  # noqa: F401
    except ImportError as exc:
        raise MeshDecimationError(
            "mesh_max_faces needs the optional package fast-simplification; "
            'install it with: pip install "impctl[viz]"'
        ) from exc
    return int(mesh_max_faces)


def _weld(verts: FloatArray, faces: NDArray[np.int_], tol: float):
    """Merge vertices closer than about ``tol`` (grid snapping); drop degenerate/repeated faces."""
    keys = np.round(verts / tol).astype(np.int64)
    _, first, inv = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    f = inv.reshape(-1)[faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    if len(f):
        f = f[np.unique(np.sort(f, axis=1), axis=0, return_index=True)[1]]
    return verts[first], f


def _decimate(verts: FloatArray, faces: NDArray[np.int_], max_faces: int):
    """At most ``max_faces`` triangles approximating the mesh (quadric edge collapse).

    STL files are triangle soups whose copies of one vertex differ in the last digits, and
    collapses stop at the resulting seams; so vertices are first welded at 0.1 % of the mesh
    size (then 0.2 %, 0.4 %... while the simplifier cannot reach the budget).
    """
    import fast_simplification

    size = float(np.linalg.norm(np.ptp(verts, axis=0))) or 1.0
    tol = 1e-3 * size
    v, f = verts, faces
    for _ in range(12):
        wv, wf = _weld(verts, faces, tol)
        if len(wf) <= max_faces:
            return wv, wf
        reduction = min(1.0 - max_faces / len(wf), 0.999)
        v, f = fast_simplification.simplify(wv, wf.astype(np.int32), reduction)[:2]
        if 0 < len(f) <= max_faces:
            return np.asarray(v, dtype=float), np.asarray(f)
        tol *= 2.0
    raise AnimationError(  # pragma: no cover - welding at 4 times the mesh size leaves nothing
        f"cannot decimate a mesh of {len(faces)} triangles to {max_faces}"
    )


@lru_cache(maxsize=256)
def _decimated_geometry(path: Path, max_faces: int) -> Any:
    """Meshcat geometry of the mesh at ``path`` with at most ``max_faces`` triangles.

    A mesh within the budget is embedded as it is (:func:`_mesh_geometry`); a larger one is
    loaded with trimesh, simplified by quadric edge collapse (``fast_simplification``, see
    :func:`_decimate`) and embedded as binary STL bytes. A file trimesh cannot read as one
    triangle mesh (e.g. a DAE without pycollada) is embedded unchanged, with a warning.
    Cached per (path, max_faces): a mesh shared by several visuals, robots or ghosts is
    decimated once.
    """
    import trimesh

    try:
        mesh: Any = trimesh.load(str(path), force="mesh")
        faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
        verts = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3)
    except Exception as exc:  # noqa: BLE001 - any loader failure: keep the original mesh
        warnings.warn(
            f"{path}: cannot decimate ({type(exc).__name__}: {exc}); embedding it unchanged",
            RuntimeWarning,
            stacklevel=2,
        )
        return _mesh_geometry(path)
    if len(faces) <= max_faces or len(verts) == 0:
        return _mesh_geometry(path)
    v, f = _decimate(verts, faces, max_faces)
    data: Any = trimesh.Trimesh(vertices=v, faces=f, process=False).export(file_type="stl")
    return mc_geom.StlMeshGeometry.from_stream(io.BytesIO(bytes(data)))


def _geometry(v: Visual, mesh_max_faces: int | None = None) -> tuple[Any, FloatArray]:
    """Meshcat geometry and its intrinsic transform (applied after the visual origin)."""
    if v.kind == "box":
        return mc_geom.Box(list(v.size)), np.eye(4)
    if v.kind == "sphere":
        return mc_geom.Sphere(v.size[0]), np.eye(4)
    if v.kind == "cylinder":
        return mc_geom.Cylinder(v.size[1], v.size[0]), _Y_TO_Z
    if v.mesh is None:  # pragma: no cover - read_visuals guarantees a file for meshes
        raise AnimationError(f"visual of link {v.link!r} has no mesh file")
    if mesh_max_faces is not None:
        return _decimated_geometry(v.mesh, mesh_max_faces), np.diag([*v.size, 1.0])
    return _mesh_geometry(v.mesh), np.diag([*v.size, 1.0])


def _rgb_int(rgba: Sequence[float]) -> int:
    r, g, b = (int(round(255 * min(max(c, 0.0), 1.0))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _css(color: int, opacity: float = 1.0) -> str:
    return f"rgba({color >> 16 & 255}, {color >> 8 & 255}, {color & 255}, {opacity:.2f})"


def _material(color: int, opacity: float) -> Any:
    return mc_geom.MeshPhongMaterial(
        color=color, opacity=opacity, transparent=opacity < 1.0, reflectivity=0.5
    )


def _mesh_dir(robot: Robot) -> Path | None:
    """The sidecar's ``[viz] mesh_dir`` (relative to the sidecar's folder), or None."""
    d = robot.sidecar.tables.get("viz", {}).get("mesh_dir")
    if d is None:
        return None
    p = Path(str(d))
    if not p.is_absolute() and robot.sidecar.path is not None:
        p = robot.sidecar.path.parent / p
    return p


@lru_cache(maxsize=32)
def _checked_visuals(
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
    return _checked_visuals(urdf_path, urdf_text, mesh_dir)[0]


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
        visuals, refused, files = _checked_visuals(
            robot.urdf_path, robot.urdf_text, _mesh_dir(robot)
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
            geom, intrinsic = _geometry(v, mesh_max_faces)
            box = _local_corners(v)
            if box is not None:
                corners = (v.origin[:3, :3] @ box.T).T + v.origin[:3, 3]
                self.corners[v.link] = np.vstack(
                    [self.corners.get(v.link, np.zeros((1, 3))), corners]
                )
            c = _rgb_int(v.rgba) if color is None else color
            a = float(v.rgba[3]) * opacity
            path = f"{prefix}/{v.link}/visual{k}"
            scene.set_object(path, geom, _material(c, a))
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


def _local_corners(v: Visual) -> FloatArray | None:
    """Corners of a visual's bounding box in its own frame (before the visual origin)."""
    if v.kind == "box":
        half = np.asarray(v.size) / 2
    elif v.kind == "cylinder":
        half = np.array([v.size[0], v.size[0], v.size[1] / 2])
    elif v.kind == "sphere":
        half = np.full(3, v.size[0])
    elif v.mesh is not None and v.mesh.suffix.lower() == ".stl":
        lo_hi = _stl_bounds(v.mesh)
        if lo_hi is None:
            return None
        lo, hi = lo_hi[0] * np.asarray(v.size), lo_hi[1] * np.asarray(v.size)
        return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                         for z in (lo[2], hi[2])])  # fmt: skip
    else:
        return None
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return signs * half


@lru_cache(maxsize=256)
def _stl_bounds(path: Path) -> tuple[FloatArray, FloatArray] | None:
    """(min, max) vertex of a binary STL file, or None for an ASCII or unreadable one."""
    data = path.read_bytes()
    if len(data) < 84 or data[:5].lower() == b"solid" and b"facet" in data[:400]:
        return None
    n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
    if len(data) < 84 + 50 * n or n == 0:
        return None
    rec = np.frombuffer(data, dtype=np.uint8, count=50 * n, offset=84).reshape(n, 50)
    verts = rec[:, 12:48].copy().view("<f4").reshape(-1, 3).astype(float)
    return verts.min(axis=0), verts.max(axis=0)


def _pose(scene: Scene, path: str, pos: FloatArray, quat: FloatArray, frames: FloatArray) -> None:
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


def _draw_motion(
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
            _pose(scene, f"{sub}/{link}", pos[link], quat[link], frames)
            points.append(pos[link])
            origins.append(pos[link])
        points.append(drawing.extent_points(pos, quat))
        if len(present) > 1:
            if len(frames) == 1:
                scene.set_property(sub, "visible", bool(mask[0]))
            else:
                scene.track(sub, "visible", "boolean", frames, [bool(m) for m in mask])
    return points


# ------------------------------------------------------------------------- markers
def _has_contact(robot: Robot) -> bool:
    return robot.contact_frame is not None


def _contact_or_com(robot: Robot, q: FloatArray) -> FloatArray:
    return robot.contact_point(q) if _has_contact(robot) else robot.com(q)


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
    mat = _material(color, 1.0)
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


# ------------------------------------------------------------------------- public API
def _draw_impulses(
    scene,
    events,
    table,
    qnames,
    rq,
    w_frames,
    t_start: float,
    duration: float,
    fps: float,
    flash: float,
    radius: float,
    n: int,
) -> tuple[str, str]:
    """A sphere at the contact point (or COM) that flashes at each impulse instant; its legend.

    ``n`` frames at ``fps``; ``qnames[i]`` and ``rq[i]`` are frame i's robot and configuration.
    """
    for k, te in enumerate(sorted(events)):
        rel = float(te) - t_start
        if not (0.0 <= rel <= duration + 1e-9):
            continue
        i = min(int(round(rel * fps)), n - 1)
        nm = qnames[i]
        p = _contact_or_com(table[nm], rq[i])
        if w_frames is not None:  # the root's world placement applies to markers too
            W = w_frames[i]
            p = W[:3, :3] @ p + W[:3, 3]
        path_k = f"/meshcat/markers/impulse{k}"
        scene.set_object(path_k, mc_geom.Sphere(0.06 * radius), _material(IMPULSE_COLOR, 0.85))
        M = np.eye(4)
        M[:3, 3] = p
        scene.set_transform(path_k, M)
        fr, vals = _event_frames(rel, flash, fps, n)
        scene.track(path_k, "visible", "boolean", fr, vals)
    return (_css(IMPULSE_COLOR), f"impulse ({len(events)})")


def _draw_directions(scene, markers, robot0, q0, radius: float) -> list[tuple[str, str]]:
    """The desired and reference fall directions as arrows on the ground; their legend rows."""
    rows: list[tuple[str, str]] = []
    if markers.arrow_origin is not None:
        origin = np.asarray(markers.arrow_origin, dtype=float)
    elif _has_contact(robot0):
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
            rows.append((_css(col), f"{text} = {math.degrees(float(psi)):.1f}°"))
    return rows


def _frame_scene(scene, all_pts, origins, radius: float, ground: float | None) -> None:
    """Centre the scene at the world origin (the orbit target), the ground; place the camera."""
    lo, hi = all_pts.min(axis=0), all_pts.max(axis=0)
    centre = (lo + hi) / 2
    if ground is not None:
        z_ground = float(ground)
        half = 1.6 * radius
        scene.set_object(
            "/meshcat/markers/ground",
            mc_geom.Box([2 * half, 2 * half, 0.002 * radius]),
            _material(GROUND_COLOR, 0.55),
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


def animate_frames(
    robot: Robot,
    t: ArrayLike,
    q: ArrayLike,
    path: str | Path,
    *,
    robot_names: Sequence[str] | None = None,
    robots: Mapping[str, Robot] | None = None,
    world: Sequence[ArrayLike] | None = None,
    ghosts: Sequence[Ghost | tuple] = (),
    markers: Markers | None = None,
    events: Sequence[float] = (),
    title: str | None = None,
    fps: float = 30.0,
    color: int | None = None,
    label: str | None = None,
    autoplay: bool = True,
    loop: bool = True,
    compress: bool | None = None,
    mesh_max_faces: int | None = None,
) -> Path:
    """Write a browser animation of configurations ``q`` at times ``t``.

    The lower-level form of :func:`animate_trajectory`: any sampled motion, optionally with a
    per-sample world placement of the robot's root (e.g. the stance foot of a biped after a leg
    interchange) and the robot used per sample (after a ``SwitchRobot`` reset).

    Args:
        robot: The robot (its URDF visuals are drawn).
        t: Sample times, shape (N,) [s], monotone (a decreasing series is played forward in
            time); a repeated time is a reset (the later sample wins).
        q: Configurations, shape (N, nq), in ``robot``'s coordinates.
        path: Output HTML file (parents are created; written atomically).
        robot_names: Robot name per sample (default: ``robot.name`` throughout).
        robots: Robots other than ``robot`` named in ``robot_names``.
        world: Per-sample 4×4 world placement of the model's root, shape (N, 4, 4).
        ghosts: Other motions drawn semi-transparent: :class:`Ghost` or tuples
            ``(robot, traj[, color[, opacity]])``.
        markers: What else to draw (default: ``Markers()``).
        events: Impulse times [s] (absolute, like ``t``) for the impulse flashes.
        title: Page title (default: the robot's name).
        fps: Frames per second of the resampled animation.
        color: One colour (0xRRGGBB) for the robot instead of the URDF's materials.
        label: Legend text of the robot (default: its name).
        autoplay: Start playing when the page loads.
        loop: Repeat endlessly (otherwise play once).
        compress: gzip the scene inside the page (``None``: when it exceeds 1 MB, e.g. robots
            with STL meshes); the browser unpacks it with ``DecompressionStream``.
        mesh_max_faces: Decimate every mesh with more triangles than this (quadric edge
            collapse, needs ``pip install "impctl[viz]"``) before embedding it, to keep pages
            of mesh-heavy robots small; ``None`` embeds the mesh files as they are.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        AnimationError: Bad fps, opacity, shapes or ``mesh_max_faces``, or a robot name not
            given in ``robots``.
        MeshDecimationError: ``mesh_max_faces`` set but fast-simplification not installed.
        StateError: NaN or infinity in the samples.
        RobotDescriptionError: A visual's mesh file is missing or of an unsupported format.
    """
    fps = _check_fps(fps)
    mesh_max_faces = _check_mesh_max_faces(mesh_max_faces)
    markers = markers or Markers()
    ta = np.asarray(t, dtype=float).reshape(-1)
    qa = np.atleast_2d(np.asarray(q, dtype=float))
    names = list(robot_names) if robot_names is not None else [robot.name] * len(ta)
    if len(names) != len(ta):
        raise AnimationError(f"robot_names has {len(names)} entries for {len(ta)} samples")
    if world is not None and len(world) != len(ta):
        raise AnimationError(f"world has {len(world)} placements for {len(ta)} samples")
    table = _robot_table(robot, robots, names)
    for name in set(names):
        if qa.ndim != 2 or qa.shape[1] < table[name].nq:
            raise AnimationError(
                f"q must have shape (N, {table[name].nq}) for {name}, got {qa.shape}"
            )
    main = Trajectory(
        t=ta, q=qa, v=np.zeros_like(qa), tau=np.zeros((len(ta), 0)), phase=[""] * len(ta),
        events=[], log=[], robot=names, coordinate_names=list(robot.coordinate_names),
    )  # fmt: skip
    t_sorted, q_sorted, n_sorted = _ordered(main)
    w_sorted = None
    if world is not None:
        w = [np.asarray(m, dtype=float) for m in world]
        w_sorted = w if not (len(ta) > 1 and ta[-1] < ta[0]) else w[::-1]

    ghost_list = [_as_ghost(g) for g in ghosts]
    ghost_data = [_ordered(g.traj) for g in ghost_list]
    duration = float(t_sorted[-1] - t_sorted[0])
    for gt, _, _ in ghost_data:
        duration = max(duration, float(gt[-1] - gt[0]))
    times = _frame_times(duration, fps)
    frames = times * fps
    n = len(times)

    scene = Scene(fps)
    rq, qs, qnames = _resample(table, t_sorted, q_sorted, n_sorted, times, robot.name)
    w_frames = None
    if w_sorted is not None:
        idx = np.searchsorted(t_sorted - t_sorted[0], times, side="right") - 1
        w_frames = [w_sorted[int(min(max(i, 0), len(w_sorted) - 1))] for i in idx]
    origins: list[FloatArray] = []
    points = _draw_motion(scene, table, qs, qnames, frames, "/meshcat/robot", color, 1.0,
                          w_frames, origins, mesh_max_faces)  # fmt: skip
    legend = [(_css(color if color is not None else _main_color(robot)), label or robot.name)]

    for k, (g, (gt, gq, gn)) in enumerate(zip(ghost_list, ghost_data)):
        gtable = _robot_table(g.robot, None, gn)
        _, gqs, gnames = _resample(gtable, gt, gq, gn, times, g.robot.name)
        points += _draw_motion(
            scene,
            gtable,
            gqs,
            gnames,
            frames,
            f"/meshcat/ghost{k}",
            g.color,
            g.opacity,
            None,
            origins,
            mesh_max_faces,
        )
        legend.append((_css(g.color, max(g.opacity, 0.6)), g.label))

    # ---- markers (main motion) ----------------------------------------------------------
    lean = markers.lean_line
    if lean is None:
        lean = all(_has_contact(table[nm]) for nm in set(qnames))
    if lean:
        com = np.array([table[nm].com(x) for nm, x in zip(qnames, rq)])
        cp = np.array([table[nm].contact_point(x) for nm, x in zip(qnames, rq)])
        if w_frames is not None:
            com = np.array([W[:3, :3] @ c + W[:3, 3] for W, c in zip(w_frames, com)])
            cp = np.array([W[:3, :3] @ c + W[:3, 3] for W, c in zip(w_frames, cp)])
        poses = [_segment_pose(a, b) for a, b in zip(cp, com)]
        size = _scene_radius(points)
        r = 0.01 * size
        lean_mat = _material(LEAN_COLOR, 1.0)
        scene.set_object("/meshcat/markers/lean", mc_geom.Cylinder(1.0, r), lean_mat)
        scene.set_object(
            "/meshcat/markers/com", mc_geom.Sphere(2.5 * r), _material(LEAN_COLOR, 1.0)
        )
        pos = np.array([p for p, _, _ in poses])
        quat = np.array([qq for _, qq, _ in poses])
        scale = [[1.0, length, 1.0] for _, _, length in poses]
        _pose(scene, "/meshcat/markers/lean", pos, quat, frames)
        _pose(scene, "/meshcat/markers/com", com, np.tile([0, 0, 0, 1.0], (n, 1)), frames)
        if n == 1:
            scene.set_property("/meshcat/markers/lean", "scale", scale[0])
        else:
            scene.track("/meshcat/markers/lean", "scale", "vector3", frames, scale)
        legend.append((_css(LEAN_COLOR), "lean line (contact → COM)"))
        points.append(com)

    radius = _scene_radius(points)
    if markers.impulses and events and n > 1:
        legend.append(
            _draw_impulses(
                scene,
                events,
                table,
                qnames,
                rq,
                w_frames,
                float(t_sorted[0]),
                duration,
                fps,
                markers.flash,
                radius,
                n,
            )
        )

    all_pts = np.vstack(points) if points else np.zeros((1, 3))
    legend += _draw_directions(scene, markers, table[qnames[0]], rq[0], radius)
    _frame_scene(scene, all_pts, origins, radius, markers.ground)

    html = scene.to_html(
        title=title or robot.name,
        legend=legend,
        duration=duration if n > 1 else 0.0,
        n_frames=n,
        t0=float(t_sorted[0]),
        autoplay=autoplay,
        loop=loop,
        compress=compress,
    )
    return write_atomic(Path(path), html)


def animate_trajectory(
    robot: Robot,
    traj: Trajectory,
    path: str | Path,
    *,
    ghosts: Sequence[Ghost | tuple] = (),
    markers: Markers | None = None,
    title: str | None = None,
    fps: float = 30.0,
    robots: Mapping[str, Robot] | None = None,
    color: int | None = None,
    label: str | None = None,
    autoplay: bool = True,
    loop: bool = True,
    compress: bool | None = None,
    mesh_max_faces: int | None = None,
) -> Path:
    """Write a self-contained HTML animation of a simulated trajectory (meshcat static export).

    Args:
        robot: The robot simulated.
        traj: Its trajectory; impulse instants come from ``traj.events``.
        path: Output ``.html`` file (written atomically; parents created).
        ghosts: Other motions drawn semi-transparent on the same time axis (e.g. the default
            fall next to the controlled one): :class:`Ghost` or ``(robot, traj[, color[,
            opacity]])`` tuples.
        markers: Impulse flashes, lean line, ground plane, direction arrows (:class:`Markers`).
        title: Page title.
        fps: Frames per second of the resampled animation.
        robots: Other robots the trajectory switches to (``SwitchRobot``), by name.
        color: One colour for the robot instead of its URDF materials (0xRRGGBB).
        label: Legend text of the robot.
        autoplay: Start playing on load.
        loop: Repeat endlessly.
        compress: gzip the scene inside the page (``None``: above 1 MB).
        mesh_max_faces: Decimate meshes to at most this many triangles before embedding them
            (needs ``pip install "impctl[viz]"``); ``None``: embed the mesh files as they are.

    Returns:
        The written file.

    Raises:
        AnimationError, MeshDecimationError, StateError, RobotDescriptionError: see
            :func:`animate_frames`.
    """
    return animate_frames(
        robot,
        traj.t,
        traj.q,
        path,
        robot_names=list(traj.robot) if len(traj.robot) == len(traj.t) else None,
        robots=robots,
        ghosts=ghosts,
        markers=markers,
        events=[e.t for e in traj.events],
        title=title,
        fps=fps,
        color=color,
        label=label,
        autoplay=autoplay,
        loop=loop,
        compress=compress,
        mesh_max_faces=mesh_max_faces,
    )


def animate_robot_pose(
    robot: Robot,
    q: ArrayLike,
    path: str | Path,
    *,
    markers: Markers | None = None,
    title: str | None = None,
    color: int | None = None,
    mesh_max_faces: int | None = None,
) -> Path:
    """Write a still, interactive 3-D view of one configuration (same page as the animations).

    Args:
        robot: The robot.
        q: Configuration, shape (nq,).
        path: Output HTML file.
        markers: Lean line, ground, direction arrows (impulse flashes do not apply).
        title: Page title.
        color: One colour for the robot instead of its URDF materials.
        mesh_max_faces: Decimate meshes to at most this many triangles (see
            :func:`animate_frames`).

    Returns:
        The written file.

    Raises:
        StateError: ``q`` of the wrong length or not finite.
        AnimationError, MeshDecimationError: a bad or unsatisfiable ``mesh_max_faces``.
    """
    qa, _ = robot.check_state(q)
    return animate_frames(
        robot, [0.0], qa[None, :], path, markers=markers, title=title, color=color,
        mesh_max_faces=mesh_max_faces,
    )  # fmt: skip


# ------------------------------------------------------------------------- helpers
def _as_ghost(g: Ghost | tuple) -> Ghost:
    if isinstance(g, Ghost):
        ghost = g
    elif isinstance(g, tuple) and 2 <= len(g) <= 5:
        ghost = Ghost(*g)
    else:
        raise AnimationError(
            "a ghost is a Ghost or a tuple (robot, traj[, color[, opacity[, label]]])"
        )
    if not (0.0 < ghost.opacity <= 1.0):
        raise AnimationError(f"ghost opacity must be in (0, 1], got {ghost.opacity}")
    return ghost


def _main_color(robot: Robot) -> int:
    """Legend colour of a robot drawn in its URDF colours: its first visual's."""
    visuals = _visuals_of(robot.urdf_path, robot.urdf_text, _mesh_dir(robot))
    return _rgb_int(visuals[0].rgba) if visuals else _rgb_int((0.69, 0.77, 0.87))


def _scene_radius(points: list[FloatArray]) -> float:
    if not points:
        return 1.0
    pts = np.vstack(points)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return max(0.5 * float(np.linalg.norm(hi - lo)), 0.3)
