"""Browser animations: a Trajectory as one self-contained meshcat HTML file.

The robot is drawn from its URDF ``<visual>`` elements (box, cylinder, sphere, STL/DAE/OBJ
meshes; :mod:`impctl.robot._urdf_visuals`), each link placed by Pinocchio forward kinematics at its
BODY frame (:mod:`impctl.viz._robot_drawing`, geometry by :mod:`impctl.viz._meshes`). The
trajectory is resampled on a uniform grid of ``fps`` frames per second — linear interpolation on
the configuration manifold (``pin.interpolate``) inside a flow, the post-reset sample at a reset,
no interpolation across a robot switch (:mod:`impctl.viz._frames`) — and every link becomes a
meshcat animation track (position and quaternion keyframes). Ghosts (other trajectories, e.g. the
default fall beside the controlled one, Sec. 5.5) share the time axis and are drawn
semi-transparent.

:class:`~impctl.viz.markers.Markers` adds what the safe-fall figures of Chapter 5 show: the
impulse instants, the lean line from the contact point to the centre of mass (Eq. 5.3), the
ground plane, and arrows for fall directions ψ (Eq. 5.4); see :mod:`impctl.viz.markers`.

The page is written by :meth:`impctl.viz._meshcat_scene.Scene.to_html`: the meshcat viewer's
JavaScript is inlined, no server is started and nothing is fetched from the network. Files are
written atomically (temporary file in the same folder, then ``os.replace``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.errors import AnimationError
from impctl.robot.model import Robot
from impctl.trajectory import Trajectory
from impctl.viz._colors import GHOST_COLOR, css
from impctl.viz._frames import (
    MotionFrames,
    check_fps,
    frame_times,
    ordered,
    resample,
    robot_table,
)
from impctl.viz._meshcat_scene import Scene, write_atomic
from impctl.viz._meshes import check_mesh_max_faces
from impctl.viz._robot_drawing import draw_motion, main_color, scene_radius
from impctl.viz.markers import (
    Markers,
    draw_directions,
    draw_impulses,
    draw_lean_line,
    frame_scene,
    has_contact,
)

__all__ = [
    "Markers",
    "Ghost",
    "animate_trajectory",
    "animate_frames",
    "animate_robot_pose",
]

FloatArray = NDArray[np.float64]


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
    fps = check_fps(fps)
    mesh_max_faces = check_mesh_max_faces(mesh_max_faces)
    markers = markers or Markers()
    ta = np.asarray(t, dtype=float).reshape(-1)
    qa = np.atleast_2d(np.asarray(q, dtype=float))
    names = list(robot_names) if robot_names is not None else [robot.name] * len(ta)
    if len(names) != len(ta):
        raise AnimationError(f"robot_names has {len(names)} entries for {len(ta)} samples")
    if world is not None and len(world) != len(ta):
        raise AnimationError(f"world has {len(world)} placements for {len(ta)} samples")
    table = robot_table(robot, robots, names)
    for name in set(names):
        if qa.ndim != 2 or qa.shape[1] < table[name].nq:
            raise AnimationError(
                f"q must have shape (N, {table[name].nq}) for {name}, got {qa.shape}"
            )
    main = Trajectory(
        t=ta, q=qa, v=np.zeros_like(qa), tau=np.zeros((len(ta), 0)), phase=[""] * len(ta),
        events=[], log=[], robot=names, coordinate_names=list(robot.coordinate_names),
    )  # fmt: skip
    t_sorted, q_sorted, n_sorted = ordered(main)
    w_sorted = None
    if world is not None:
        w = [np.asarray(m, dtype=float) for m in world]
        w_sorted = w if not (len(ta) > 1 and ta[-1] < ta[0]) else w[::-1]

    ghost_list = [_as_ghost(g) for g in ghosts]
    ghost_data = [ordered(g.traj) for g in ghost_list]
    duration = float(t_sorted[-1] - t_sorted[0])
    for gt, _, _ in ghost_data:
        duration = max(duration, float(gt[-1] - gt[0]))
    times = frame_times(duration, fps)
    frames = times * fps
    n = len(times)

    scene = Scene(fps)
    rq, qs, qnames = resample(table, t_sorted, q_sorted, n_sorted, times, robot.name)
    w_frames = None
    if w_sorted is not None:
        idx = np.searchsorted(t_sorted - t_sorted[0], times, side="right") - 1
        w_frames = [w_sorted[int(min(max(i, 0), len(w_sorted) - 1))] for i in idx]
    origins: list[FloatArray] = []
    points = draw_motion(scene, table, qs, qnames, frames, "/meshcat/robot", color, 1.0,
                          w_frames, origins, mesh_max_faces)  # fmt: skip
    legend = [(css(color if color is not None else main_color(robot)), label or robot.name)]

    for k, (g, (gt, gq, gn)) in enumerate(zip(ghost_list, ghost_data)):
        gtable = robot_table(g.robot, None, gn)
        _, gqs, gnames = resample(gtable, gt, gq, gn, times, g.robot.name)
        points += draw_motion(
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
        legend.append((css(g.color, max(g.opacity, 0.6)), g.label))

    # ---- markers (main motion) ----------------------------------------------------------
    motion = MotionFrames(table, qnames, rq, w_frames)
    lean = markers.lean_line
    if lean is None:
        lean = all(has_contact(table[nm]) for nm in set(qnames))
    if lean:
        row, com = draw_lean_line(scene, motion, frames, scene_radius(points))
        legend.append(row)
        points.append(com)

    radius = scene_radius(points)
    if markers.impulses and events and n > 1:
        legend.append(
            draw_impulses(
                scene,
                events,
                motion,
                float(t_sorted[0]),
                duration,
                fps,
                markers.flash,
                radius,
                n,
            )
        )

    all_pts = np.vstack(points) if points else np.zeros((1, 3))
    legend += draw_directions(scene, markers, table[qnames[0]], rq[0], radius)
    frame_scene(scene, all_pts, origins, radius, markers.ground)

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
