"""The browser animation export: a complete, self-contained page whose animation data are the
robot's forward kinematics along the trajectory (the rendering itself: tests/test_browser.py)."""

from __future__ import annotations

import base64
import gzip
import json
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from conftest import cached_robot
from impctl._paths import example_robot_data_dir
from impctl.errors import AnimationError, MeshDecimationError, RobotDescriptionError, StateError
from impctl.hybrid import ActiveVelocityTarget, Guard, ZeroTorque
from impctl.robot import EXAMPLE_ROBOT_DATA, Robot, load_robot
from impctl.simulate import simulate
from impctl.trajectory import Trajectory
from impctl.viz import _frames as frames_grid
from impctl.viz import animation as anim
from impctl.viz._meshcat_scene import viewer_js_path
from impctl.viz.animation import (
    Ghost,
    Markers,
    animate_frames,
    animate_robot_pose,
    animate_trajectory,
)


def commands(html: str) -> list[dict]:
    """Decode the meshcat commands embedded in an exported page (plain or gzip-packed)."""
    packed = json.loads(html.split("var packed = ", 1)[1].split(";\n", 1)[0])
    if packed:
        stream = gzip.decompress(base64.b64decode(packed))
        blobs, off = [], 0
        while off < len(stream):
            n = int.from_bytes(stream[off : off + 4], "little")
            blobs.append(stream[off + 4 : off + 4 + n])
            off += 4 + n
    else:
        block = html.split("var commands = [", 1)[1].split("];", 1)[0]
        blobs = [base64.b64decode(s) for s in re.findall(r'"([A-Za-z0-9+/=]+)"', block)]
    return [umsgpack.unpackb(b) for b in blobs]


def test_packed_and_plain_pages_carry_the_same_commands(acrobot_run, tmp_path: Path) -> None:
    robot, traj = acrobot_run
    plain = animate_trajectory(robot, traj, tmp_path / "p.html", compress=False)
    packed = animate_trajectory(robot, traj, tmp_path / "z.html", compress=True)
    a = commands(plain.read_text(encoding="utf-8"))
    b = commands(packed.read_text(encoding="utf-8"))
    # meshcat gives every object a fresh uuid
    strip = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")
    assert len(a) == len(b) > 5
    assert [strip.sub("", repr(x)) for x in a] == [strip.sub("", repr(x)) for x in b]


def animation_tracks(cmds: list[dict]) -> dict[str, dict]:
    """{path: {track name: (times, values)}} of the one set_animation command."""
    (cmd,) = [c for c in cmds if c["type"] == "set_animation"]
    out: dict[str, dict] = {}
    for a in cmd["animations"]:
        clip = a["clip"]
        out[a["path"]] = {
            t["name"]: ([k["time"] for k in t["keys"]], [k["value"] for k in t["keys"]])
            for t in clip["tracks"]
        }
        out[a["path"]]["fps"] = clip["fps"]
    return out


class KickAt:
    """Free flow with one elbow impulse (Eq. 3.19) at time ``t_kick``."""

    def __init__(self, t_kick: float, v_elbow: float) -> None:
        self.phase = "free"
        self.t_kick, self.v_elbow = t_kick, v_elbow

    def torque(self, t, q, v):
        return np.zeros(1)

    def guards(self):
        return [Guard("kick", lambda t, q, v: t - self.t_kick, 1)] if self.phase == "free" else []

    def on_guard(self, name, t, q, v):
        self.phase = "after"
        return [ActiveVelocityTarget([self.v_elbow], label="kick")]


@pytest.fixture(scope="module")
def acrobot_run():
    robot = cached_robot("acrobot")
    traj = simulate(robot, ZeroTorque(1), [-0.3, 0.4], [0.0, 0.0], 1.0)
    return robot, traj


@pytest.fixture(scope="module")
def acrobot_page(acrobot_run, tmp_path_factory):
    robot, traj = acrobot_run
    path = animate_trajectory(robot, traj, tmp_path_factory.mktemp("a") / "acro.html", fps=30)
    return path, path.read_text(encoding="utf-8")


def test_acrobot_page_is_complete_and_self_contained(acrobot_page) -> None:
    path, html = acrobot_page
    assert html.startswith("<!DOCTYPE html>") and html.rstrip().endswith("</html>")
    # every <script> is inline: nothing is loaded from the network or from another file
    assert re.findall(r"<script[^>]*\bsrc\s*=", html) == []
    assert not re.search(r"<(link|img|iframe)[^>]+(href|src)\s*=\s*[\"']?https?://", html)
    # the meshcat viewer bundle is inlined whole
    assert viewer_js_path().read_text(encoding="utf-8") in html
    assert html.count("<script>") == 2 and html.count("</script>") == 2
    # atomic write leaves no temporary file behind
    assert [p.name for p in path.parent.iterdir()] == ["acro.html"]


def test_animation_data_are_the_forward_kinematics(acrobot_run, acrobot_page) -> None:
    robot, traj = acrobot_run
    _, html = acrobot_page
    cmds = commands(html)
    tracks = animation_tracks(cmds)
    # one visual per link in the URDF (two cylinders, Eq. 3.32 lengths)
    objects = [
        c for c in cmds if c["type"] == "set_object" and c["path"].startswith("/meshcat/robot")
    ]
    assert len(objects) == 2
    heights = sorted(c["object"]["geometries"][0]["height"] for c in objects)
    assert heights == [1.0, 2.0]
    link2 = tracks["/meshcat/robot/link2"]
    assert link2["fps"] == 30
    times, positions = link2[".position"]
    assert times == list(map(float, range(31)))  # 1 s at 30 fps: frames 0..30
    # at frame k the elbow (origin of link2) is where Pinocchio puts it at q(k / 30)
    for k in (0, 7, 30):
        i = int(np.argmin(np.abs(traj.t - k / 30)))
        tk = traj.t[i]
        q = np.array([np.interp(k / 30, traj.t, traj.q[:, j]) for j in range(robot.nq)])
        expected = robot.frame_placement(q, "link2").translation
        tol = 1e-3 if abs(tk - k / 30) > 1e-12 else 1e-9
        assert np.allclose(positions[k], expected, atol=tol)
    _, quats = link2[".quaternion"]
    R = robot.frame_placement(traj.q[-1], "link2").rotation
    assert np.allclose(np.abs(np.dot(quats[-1], pin.Quaternion(R).coeffs())), 1.0, atol=1e-6)
    # the animation autoplays and loops
    (anim_cmd,) = [c for c in cmds if c["type"] == "set_animation"]
    assert anim_cmd["options"]["play"] is True and anim_cmd["options"]["repetitions"] > 1e6


def test_impulse_marker_and_reset_sample(tmp_path: Path) -> None:
    robot = cached_robot("acrobot")
    traj = simulate(robot, KickAt(0.5, 4.0), [-0.3, 0.4], [0.0, 0.0], 1.0)
    (event,) = traj.events
    path = animate_trajectory(robot, traj, tmp_path / "kick.html", markers=Markers(flash=0.2))
    tracks = animation_tracks(commands(path.read_text(encoding="utf-8")))
    frames, visible = tracks["/meshcat/markers/impulse0"][".visible"]
    assert visible == [False, True, False]
    assert frames[1] == pytest.approx(event.t * 30) and frames[2] == pytest.approx(frames[1] + 6)


def test_resample_takes_post_reset_sample_and_reverses_backward_runs() -> None:
    robot = cached_robot("acrobot")
    t = np.array([0.0, 0.5, 0.5, 1.0])
    q = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    names = [robot.name] * 4
    times = np.array([0.25, 0.5, 0.75])
    qi, _, _ = frames_grid.resample({robot.name: robot}, t, q, names, times, robot.name)
    assert np.allclose([x[0] for x in qi], [0.5, 2.0, 2.5])
    back = Trajectory(
        t[::-1].copy(), q, q * 0, np.zeros((4, 1)), [""] * 4, [], [], names, ["a", "b"]
    )
    tb, qb, _ = frames_grid.ordered(back)
    assert np.all(np.diff(tb) >= 0) and qb[0, 0] == 3.0


def test_ghost_lean_line_ground_and_arrows(tmp_path: Path) -> None:
    robot = cached_robot("humanoid7")
    q0, v0 = robot.from_seed(np.radians([90, 10, 0, -10, 0, 0]), np.radians([0, 5, 0, 0, 0, 0]))
    main = simulate(robot, ZeroTorque(3), q0, v0, 0.4)
    ghost = simulate(robot, ZeroTorque(3), q0, v0 * 2, 0.6)
    path = animate_trajectory(
        robot,
        main,
        tmp_path / "h7.html",
        ghosts=[Ghost(robot, ghost, label="default fall")],
        markers=Markers(ground=0.0, desired_psi=np.radians(20.0), reference_psi=0.0),
        fps=20,
    )
    html = path.read_text(encoding="utf-8")
    cmds = commands(html)
    tracks = animation_tracks(cmds)
    # the common time axis is the longer motion; the shorter one holds its last pose
    n = int(np.ceil(0.6 * 20)) + 1
    assert len(tracks["/meshcat/robot/torso"][".position"][0]) == n
    assert len(tracks["/meshcat/ghost0/torso"][".position"][0]) == n
    ghost_mats = [
        c["object"]["materials"][0]
        for c in cmds
        if c["type"] == "set_object" and c["path"].startswith("/meshcat/ghost0")
    ]
    assert ghost_mats and all(m["transparent"] and m["opacity"] < 1 for m in ghost_mats)
    # the lean line spans contact point → COM (Eq. 5.3): its scale is the distance
    _, scales = tracks["/meshcat/markers/lean"][".scale"]
    _, com_pos = tracks["/meshcat/markers/com"][".position"]
    qk = main.q[0]
    assert scales[0][1] == pytest.approx(np.linalg.norm(robot.lean_line(qk)), rel=1e-9)
    assert np.allclose(com_pos[0], robot.com(qk))
    paths = {c["path"] for c in cmds}
    assert {"/meshcat/markers/ground", "/meshcat/markers/desired/head"} <= paths
    assert "desired direction ψ = 20.0°" in html and "default fall" in html


def test_robot_own_meshes_are_embedded(tmp_path: Path) -> None:
    """A URDF whose visuals are package:// STL meshes of example-robot-data."""
    # the bare URDF (no sidecar): this test is about geometry, not the safe-fall set-up
    robot = Robot(example_robot_data_dir() / EXAMPLE_ROBOT_DATA["g1_29dof_rev_1_0"])
    path = animate_robot_pose(robot, robot.neutral(), tmp_path / "g1.html")
    cmds = commands(path.read_text(encoding="utf-8"))
    meshes = [
        c
        for c in cmds
        if c["type"] == "set_object" and c["object"]["geometries"][0]["type"] == "_meshfile"
    ]
    n_visuals = robot.urdf_text.count("<visual")
    assert len(meshes) == n_visuals > 20
    assert all(m["object"]["geometries"][0]["format"] == "stl" for m in meshes)
    # a still view: link placements are transforms, there is no animation
    assert not [c for c in cmds if c["type"] == "set_animation"]


def test_missing_mesh_is_a_clear_error(tmp_urdf, tmp_path: Path) -> None:
    urdf = tmp_urdf(
        """<robot name="m"><link name="base"><visual><geometry>
        <mesh filename="package://nowhere/meshes/part.stl"/></geometry></visual></link>
        <joint name="j" type="revolute"><parent link="base"/><child link="l"/>
        <axis xyz="0 -1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
        <link name="l"><inertial><mass value="1"/>
        <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"""
    )
    robot = load_robot(urdf)
    with pytest.raises(
        RobotDescriptionError, match="mesh 'package://nowhere/meshes/part.stl' not found"
    ):
        animate_robot_pose(robot, [0.0], tmp_path / "m.html")
    assert not (tmp_path / "m.html").exists()


def test_bad_requests(acrobot_run, tmp_path: Path) -> None:
    robot, traj = acrobot_run
    with pytest.raises(AnimationError, match="fps"):
        animate_trajectory(robot, traj, tmp_path / "x.html", fps=0)
    with pytest.raises(AnimationError, match="opacity"):
        animate_trajectory(robot, traj, tmp_path / "x.html", ghosts=[(robot, traj, 0xFF0000, 0.0)])
    with pytest.raises(StateError):
        animate_frames(robot, [0.0, 1.0], [[0.0, np.nan], [0.0, 0.0]], tmp_path / "x.html")
    with pytest.raises(AnimationError, match="robots="):
        animate_frames(robot, [0.0], [[0.0, 0.0]], tmp_path / "x.html", robot_names=["biped"])
    with pytest.raises(StateError):
        animate_robot_pose(robot, [0.0], tmp_path / "x.html")
    assert not (tmp_path / "x.html").exists()


def test_existing_file_survives_a_failed_export(acrobot_run, tmp_path: Path, monkeypatch) -> None:
    robot, traj = acrobot_run
    out = tmp_path / "keep.html"
    out.write_text("old", encoding="utf-8")

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(anim.Scene, "to_html", lambda self, **k: "x" * 10)
    monkeypatch.setattr("os.fsync", boom)
    with pytest.raises(OSError, match="disk full"):
        animate_trajectory(robot, traj, out)
    assert out.read_text(encoding="utf-8") == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["keep.html"]


def _stl_faces(geometry: dict) -> int:
    """Triangles of an embedded binary STL (the count in its header; checked against length)."""
    data = geometry["data"]
    raw = data.data if isinstance(data, umsgpack.Ext) else bytes(data)
    n = int.from_bytes(raw[80:84], "little")
    assert len(raw) == 84 + 50 * n
    return n


def test_mesh_decimation_shrinks_the_page_and_caps_faces(tmp_path: Path) -> None:
    pytest.importorskip("fast_simplification")
    robot = Robot(example_robot_data_dir() / EXAMPLE_ROBOT_DATA["g1_29dof_rev_1_0"])
    full = animate_robot_pose(robot, robot.neutral(), tmp_path / "full.html")
    small = animate_robot_pose(robot, robot.neutral(), tmp_path / "small.html", mesh_max_faces=2000)
    assert small.stat().st_size < 0.5 * full.stat().st_size
    cmds = commands(small.read_text(encoding="utf-8"))
    geoms = [
        c["object"]["geometries"][0]
        for c in cmds
        if c["type"] == "set_object" and c["object"]["geometries"][0]["type"] == "_meshfile"
    ]
    # every visual is still the robot's own mesh, each at most 2000 triangles
    assert len(geoms) == robot.urdf_text.count("<visual") > 20
    faces = [_stl_faces(g) for g in geoms]
    assert all(g["format"] == "stl" for g in geoms)
    assert max(faces) <= 2000 and min(faces) > 50
    # the animation path takes the same option (a two-frame motion)
    q0 = robot.neutral()
    moving = animate_frames(
        robot, [0.0, 0.1], [q0, q0], tmp_path / "anim.html", mesh_max_faces=2000
    )
    assert moving.stat().st_size < 0.5 * full.stat().st_size


def test_mesh_decimation_options(acrobot_run, tmp_path: Path, monkeypatch) -> None:
    robot, traj = acrobot_run
    with pytest.raises(AnimationError, match="mesh_max_faces"):
        animate_trajectory(robot, traj, tmp_path / "x.html", mesh_max_faces=0)
    monkeypatch.setitem(__import__("sys").modules, "fast_simplification", None)
    with pytest.raises(MeshDecimationError, match=r'pip install "impctl\[viz\]"'):
        animate_trajectory(robot, traj, tmp_path / "x.html", mesh_max_faces=500)
    assert not (tmp_path / "x.html").exists()
