"""Where a mesh may come from: every route (``package://``, relative, the sidecar's
``[viz] mesh_dir``) with a secret file outside the robot's package tree that must not appear in
the animation page — looked for as bytes, as text, and inside every base64 blob of the page.
"""

from __future__ import annotations

import base64
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from impctl.errors import MeshRefusedError, RobotDescriptionError
from impctl.robot import load_robot
from impctl.robot._urdf_visuals import read_visuals_checked, resolve_mesh
from test_robot_hostile import MESHED, _write

MARKER = b"TOP-SECRET-MARKER-0123456789"


def _secret_stl() -> bytes:
    """A valid binary STL whose 80-byte header holds :data:`MARKER`."""
    header = MARKER.ljust(80, b"#")
    tri = np.array([0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0], "<f4").tobytes()
    return header + (1).to_bytes(4, "little") + tri + b"\0\0"


def _page_leaks(html: str, secret: bytes) -> bool:
    if MARKER.decode() in html:
        return True
    for blob in re.findall(r"[A-Za-z0-9+/]{40,}={0,2}", html):
        try:
            data = base64.b64decode(blob + "=" * (-len(blob) % 4))
        except ValueError:
            continue
        if MARKER in data or secret[84:] in data:
            return True
    return False


def _animate(urdf: Path, tmp: Path) -> str:
    from impctl.hybrid import ZeroTorque
    from impctl.simulate import simulate
    from impctl.viz.animation import animate_trajectory

    robot = load_robot(urdf)
    q0 = robot.neutral()
    q0[1] = 0.2  # beta off the z-x-z gimbal lock
    traj = simulate(robot, ZeroTorque(robot.na), q0, np.zeros(robot.nv), 0.05)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the refused mesh is also a warning
        return animate_trajectory(robot, traj, tmp / "page.html").read_text()


SIDE = '[contact]\nlink = "lfoot"\n'


def _routes(tmp: Path) -> dict[str, tuple[Path, str]]:
    """Route → (URDF folder, mesh URI, extra sidecar text); the secret is ``tmp/secret.stl``."""
    secret = tmp / "secret.stl"
    return {
        "package-dot": (tmp / "a" / "b", "package://./secret.stl", ""),
        "package-dot-deep": (tmp / "a" / "b", "package://./../secret.stl", ""),
        "package-ancestor-name": (tmp / "outer" / "pkg", "package://outer/secret.stl", ""),
        "package-ancestor-name-2": (tmp / "outer" / "x" / "urdf", "package://outer/secret.stl", ""),
        "relative-dotdot": (tmp / "a" / "b", "../../secret.stl", ""),
        "mesh-dir-root": (
            tmp / "a" / "b",
            str(secret).lstrip("/"),
            '[viz]\nmesh_dir = "/"\n',
        ),
        "mesh-dir-absolute": (tmp / "a" / "b", "secret.stl", f'[viz]\nmesh_dir = "{tmp}"\n'),
        "mesh-dir-dotdot": (tmp / "a" / "b", "secret.stl", '[viz]\nmesh_dir = "../.."\n'),
    }


ROUTES = list(_routes(Path("/x")))


@pytest.mark.parametrize("route", ROUTES)
def test_a_file_outside_the_package_never_reaches_the_page(route: str, tmp_path: Path) -> None:
    # the secret sits in tmp_path/outer too for the ancestor-name routes
    secret = _secret_stl()
    (tmp_path / "secret.stl").write_bytes(secret)
    (tmp_path / "outer").mkdir()
    (tmp_path / "outer" / "secret.stl").write_bytes(secret)
    folder, uri, extra = _routes(tmp_path)[route]
    folder.mkdir(parents=True, exist_ok=True)
    urdf = _write(folder, MESHED.replace("{uri}", uri), name="robot", side=SIDE + extra)
    try:
        html = _animate(urdf, tmp_path)
    except RobotDescriptionError as exc:  # not found where a mesh may come from: no page at all
        assert "not found" in str(exc) and "MeshRefused" not in type(exc).__name__
        return
    assert not _page_leaks(html, secret), route
    assert "0 mesh files embedded" in html or "mesh files embedded" not in html


@pytest.mark.parametrize("route", ROUTES)
def test_every_route_is_refused_by_the_one_rule(route: str, tmp_path: Path) -> None:
    secret = _secret_stl()
    (tmp_path / "secret.stl").write_bytes(secret)
    (tmp_path / "outer").mkdir()
    (tmp_path / "outer" / "secret.stl").write_bytes(secret)
    folder, uri, extra = _routes(tmp_path)[route]
    folder.mkdir(parents=True, exist_ok=True)
    urdf = _write(folder, MESHED.replace("{uri}", uri), name="robot", side=SIDE + extra)
    mesh_dir = None
    if "mesh_dir" in extra:
        d = Path(extra.split('"')[1])
        mesh_dir = d if d.is_absolute() else folder / d
    try:
        visuals, refused = read_visuals_checked(urdf.read_text(), urdf, mesh_dir)
    except RobotDescriptionError as exc:
        assert "not found" in str(exc)  # looked only where a mesh may come from
        assert str(tmp_path / "outer" / "secret.stl") not in str(exc)
        return
    assert [v for v in visuals if v.kind == "mesh"] == []
    assert len(refused) == 1, refused


def test_the_rule_still_finds_meshes_inside_the_package(tmp_path: Path) -> None:
    pkg = tmp_path / "mypkg"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    mesh = pkg / "meshes" / "arm.stl"
    mesh.write_bytes(_secret_stl())
    urdf = _write(pkg / "urdf", MESHED, name="robot")
    assert resolve_mesh("package://mypkg/meshes/arm.stl", urdf) == mesh.resolve()
    assert resolve_mesh("../meshes/arm.stl", urdf) == mesh.resolve()
    assert resolve_mesh("arm.stl", urdf, pkg / "meshes") == mesh.resolve()  # mesh_dir inside
    with pytest.raises(MeshRefusedError, match="package name"):
        resolve_mesh("package://../mypkg/meshes/arm.stl", urdf)


def test_a_collision_mesh_outside_the_package_is_one_line_in_validate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A refused collision mesh is an ImpctlError (exit 2, one line), not a traceback."""
    pytest.importorskip("mujoco")
    from impctl.cli import main
    from test_robot_hostile import BIPED

    text = BIPED.replace(
        '<geometry><box size="0.2 0.1 0.04"/></geometry>',
        '<geometry><mesh filename="/etc/passwd.stl"/></geometry>',
    )
    side = (
        '[contact]\nlink = "lfoot"\n[safe_fall]\nq0_deg = [90, 10, -90, 0, 0, 0, 0]\n'
        "v0_deg_s = [0, 5, 0, 0, 0, 0, 0]\n"
    )
    urdf = _write(tmp_path, text, name="robot", side=side)
    code = main(["safe-fall", "validate", str(urdf), "--change", "5"])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if not ln.startswith("impctl: warning:")]
    assert code == 2 and len(lines) == 1 and "absolute paths" in lines[0], err
