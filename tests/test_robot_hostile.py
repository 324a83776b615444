"""Adding a robot by URDF: re-rooting by sidecar, `impctl robot init`, and hostile input.

Every bad input ends in one line (exit 2 from the CLI, a specific ImpctlError from the library)
and nothing written; every modelling assumption impctl makes is a warning naming what it did.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from impctl._paths import example_robot_data_dir, urdf_dir
from impctl.cli import main
from impctl.errors import RobotDescriptionError, RobotModelWarning, SidecarError
from impctl.robot import Robot, load_robot
from impctl.robot._urdf_visuals import read_visuals_checked
from impctl.robot.sidecar import load_sidecar

ERD = example_robot_data_dir()
need_erd = pytest.mark.skipif(ERD is None, reason="needs example-robot-data")

#: A two-legged toy: a massive pelvis with two legs (a floating-base robot), box feet.
BIPED = """<?xml version="1.0"?>
<robot name="toy">
  <link name="pelvis"><inertial><mass value="5"/><inertia ixx="0.1" iyy="0.1" izz="0.1"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="lleg"><inertial><origin xyz="0 0 -0.25"/><mass value="2"/><inertia ixx="0.05"
    iyy="0.05" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="lfoot"><inertial><mass value="0.5"/><inertia ixx="0.001" iyy="0.001" izz="0.001"
    ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.03 0 -0.02"/><geometry><box size="0.2 0.1 0.04"/></geometry>
    </collision></link>
  <link name="rleg"><inertial><origin xyz="0 0 -0.25"/><mass value="2"/><inertia ixx="0.05"
    iyy="0.05" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="arm"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="lhip" type="revolute"><parent link="pelvis"/><child link="lleg"/>
    <origin xyz="0 0.1 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="10"/></joint>
  <joint name="lknee" type="revolute"><parent link="lleg"/><child link="lfoot"/>
    <origin xyz="0 0 -0.5"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="10"/></joint>
  <joint name="rhip" type="revolute"><parent link="pelvis"/><child link="rleg"/>
    <origin xyz="0 -0.1 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="10"/></joint>
  <joint name="rhip_roll" type="revolute"><parent link="pelvis"/><child link="arm"/>
    <origin xyz="0 0 0.3"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="10"/></joint>
</robot>
"""


def _write(tmp: Path, text: str, name: str = "toy", side: str | None = None) -> Path:
    p = tmp / f"{name}.urdf"
    p.write_text(text, encoding="utf-8")
    if side is not None:
        p.with_suffix(".toml").write_text(side, encoding="utf-8")
    return p


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if not ln.startswith("impctl: warning:")]
    assert len(lines) == 1 and lines[0].startswith("impctl: "), err
    assert "Traceback" not in err
    return lines[0]


# ------------------------------------------------------------------ re-rooting by sidecar
def test_sidecar_contact_link_reroots_any_urdf(tmp_path) -> None:
    side = '[contact]\nlink = "lfoot"\noffset = [0.1, 0.0, -0.04]\n'
    robot = load_robot(_write(tmp_path, BIPED, side=side))
    assert robot.rerooted and robot.passive_names == ["alpha", "beta", "gamma"]
    assert robot.active_names == ["lknee", "lhip", "rhip", "rhip_roll"]
    q = robot.neutral()
    assert np.allclose(robot.contact_point(q), 0.0)  # the contact point is the world origin
    # the pelvis stands 0.5 m above the knee, the foot's offset below the contact: the COM is
    # above the contact point's height minus the offset (upright zero pose)
    assert robot.com(q)[2] > 0.3
    # same joint values, same mass as the URDF: re-rooting only moves the root
    assert robot.total_mass == pytest.approx(10.5)


def test_floating_root_without_contact_warns_naming_the_key(tmp_path) -> None:
    with pytest.warns(RobotModelWarning, match=r"\[contact\] link"):
        load_robot(_write(tmp_path, BIPED))


def test_zero_effort_default_passive_warns(tmp_path) -> None:
    text = BIPED.replace(
        'effort="100" velocity="10"/></joint>\n  <joint name="rhip"',
        'effort="0" velocity="10"/></joint>\n  <joint name="rhip"',
    )
    with pytest.warns(RobotModelWarning, match="zero-effort joints lknee"):
        robot = load_robot(_write(tmp_path, text))
    assert robot.passive_names == ["lknee"]


def test_near_zero_inertia_is_regularised_with_a_warning_naming_the_link(tmp_path) -> None:
    text = BIPED.replace(
        '<mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"\n    ixy="0" ixz="0"',
        '<mass value="1"/><inertia ixx="0" iyy="0" izz="0"\n    ixy="0" ixz="2.4e-35"',
    )
    assert "2.4e-35" in text
    with pytest.warns(RobotModelWarning, match=r"link\(s\) arm have mass but a \(near-\)zero"):
        robot = load_robot(_write(tmp_path, text, name="toy_pm"))
    fid = robot.model.getFrameId("arm")
    inertia = robot.model.inertias[robot.model.frames[fid].parentJoint]
    assert np.all(np.linalg.eigvalsh(inertia.inertia) > 0)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (('<mass value="1"/>', "<mass/>"), "no 'value'"),
        (('<mass value="1"/>', '<mass value="nan"/>'), "not finite"),
        (
            (
                '<origin xyz="0 0 -0.25"/><mass value="2"/>',
                '<origin xyz="0 nan 0"/><mass value="2"/>',
            ),
            "not three finite numbers",
        ),
        (('<mass value="1"/>', '<mass value="-1"/>'), "must be ≥ 0"),
    ],
)
def test_malformed_inertial_is_refused(tmp_path, edit, match) -> None:
    text = BIPED.replace(*edit, 1)
    assert text != BIPED
    with pytest.raises(RobotDescriptionError, match=match):
        Robot(_write(tmp_path, text))


def test_model_mass_is_cross_checked() -> None:
    from impctl._urdf_checks import check_model_mass

    root = ET.fromstring(BIPED)
    check_model_mass(root, 10.5, "toy")
    with pytest.raises(RobotDescriptionError, match="dropped an <inertial>"):
        check_model_mass(root, 8.5, "toy")  # what a dropped 2 kg leg would give


def test_self_mimic_chains_and_loops_are_one_line(tmp_path, capsys) -> None:
    self_mimic = BIPED.replace(
        '<axis xyz="1 0 0"/>', '<axis xyz="1 0 0"/><mimic joint="rhip_roll"/>'
    )
    p = _write(tmp_path, self_mimic, name="selfmimic")
    assert main(["inspect", str(p)]) == 2
    assert "mimics itself" in _one_line(capsys)
    loop = BIPED.replace('<child link="arm"/>', '<child link="lfoot"/>')
    p = _write(tmp_path, loop, name="loop")
    assert main(["inspect", str(p)]) == 2
    assert "kinematic loop: link 'lfoot'" in _one_line(capsys)


def test_latin1_urdf_is_decoded_by_its_declaration_or_refused(tmp_path, capsys) -> None:
    body = BIPED.replace('<robot name="toy">', '<robot name="toy"><!-- Müller, Genève -->')
    declared = body.replace('<?xml version="1.0"?>', '<?xml version="1.0" encoding="ISO-8859-1"?>')
    p = tmp_path / "latin.urdf"
    p.write_bytes(declared.encode("latin-1"))
    assert "Müller" in Robot(p).urdf_text  # decoded correctly
    q = tmp_path / "undeclared.urdf"
    q.write_bytes(body.encode("latin-1"))
    assert main(["inspect", str(q)]) == 2
    line = _one_line(capsys)
    assert "not valid utf-8 text" in line and "ISO-8859-1" in line


def test_coinciding_tilt_angles_are_one_line(tmp_path, capsys) -> None:
    text = (urdf_dir() / "humanoid7.toml").read_text()
    text = text.replace("phi_C_deg = 70.0", "phi_C_deg = 30.0")
    p = _write(tmp_path, (urdf_dir() / "humanoid7.urdf").read_text(), name="h7", side=text)
    assert main(["safe-fall", "run", str(p), "--change", "5", "--samples", "8x2"]) == 2
    assert "phi_A < phi_C < phi_E" in _one_line(capsys)
    p.with_suffix(".toml").write_text(text.replace("phi_C_deg = 30.0", 'phi_C_deg = "70"'))
    with pytest.raises(SidecarError, match="phi_C_deg must be a number"):
        load_sidecar(p.with_suffix(".toml"))


def test_sidecar_offset_and_contact_link_errors(tmp_path) -> None:
    with pytest.raises(SidecarError, match="offset must be three finite numbers"):
        load_robot(_write(tmp_path, BIPED, side='[contact]\nlink = "lfoot"\noffset = [1, 2]\n'))
    with pytest.raises(RobotDescriptionError, match="not a link of the URDF; links are: .*lfoot"):
        load_robot(_write(tmp_path, BIPED, side='[contact]\nlink = "lfot"\n'))


# ------------------------------------------------------------------ robot init
def test_robot_init_writes_a_sidecar_that_loads(tmp_path, capsys) -> None:
    src = _write(tmp_path, BIPED, name="src")
    out = tmp_path / "out"
    assert main(["robot", "init", str(src), "--stance", "lfoot", "--out", str(out)]) == 0
    side = load_sidecar(out / "src.toml")
    # the front edge of the foot's collision box: x = 0.03 + 0.1, z = -0.02 - 0.02, mid y
    assert side.tables["contact"]["offset"] == pytest.approx([0.13, 0.0, -0.04])
    robot = load_robot(out / "src.urdf")
    assert robot.passive_names == ["alpha", "beta", "gamma"]
    assert robot.active_names == ["rhip", "rhip_roll"]  # off the stance leg
    assert sorted(robot.locked) == ["lhip", "lknee"]
    assert len(side.tables["safe_fall"]["q0_deg"]) == robot.nq


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--stance", "lfot"], "--stance 'lfot' is not a link .*links are: pelvis"),
        (["--stance", "lfoot", "--active", "rhip,nope"], "--active 'nope' is not a joint"),
        (["--stance", "lfoot", "--offset", "1,2"], "three finite comma-separated numbers"),
    ],
)
def test_robot_init_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, extra, match):
    src = _write(tmp_path, BIPED, name="src")
    out = tmp_path / "out"
    assert main(["robot", "init", str(src), *extra, "--out", str(out)]) == 2
    import re

    assert re.search(match, _one_line(capsys))
    assert not out.exists()


def test_robot_init_refuses_fixed_or_mimic_active_and_existing_files(tmp_path, capsys) -> None:
    text = BIPED.replace(
        'type="revolute"><parent link="pelvis"/><child link="arm"/>',
        'type="fixed"><parent link="pelvis"/><child link="arm"/>',
    )
    src = _write(tmp_path, text, name="src")
    out = tmp_path / "out"
    assert (
        main(
            [
                "robot",
                "init",
                str(src),
                "--stance",
                "lfoot",
                "--active",
                "rhip_roll",
                "--out",
                str(out),
            ]
        )
        == 2
    )
    assert "is a fixed joint; moving joints are" in _one_line(capsys)
    assert main(["robot", "init", str(src), "--stance", "lfoot", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["robot", "init", str(src), "--stance", "lfoot", "--out", str(out)]) == 2
    assert "exists; pass --force" in _one_line(capsys)
    (tmp_path / "file").write_text("x")
    assert (
        main(["robot", "init", str(src), "--stance", "lfoot", "--out", str(tmp_path / "file")]) == 2
    )
    assert "not a folder" in _one_line(capsys)
    assert (
        main(
            [
                "robot",
                "init",
                str(src),
                "--stance",
                "lfoot",
                "--out",
                str(tmp_path / "file" / "sub"),
            ]
        )
        == 2
    )
    assert "cannot write there" in _one_line(capsys)


@need_erd
def test_locking_a_mimic_leader_locks_its_followers() -> None:
    robot = load_robot(ERD / "romeo_description/urdf/romeo.urdf", locked={"LHand": 0.3})
    assert robot.locked["LFinger12"] == pytest.approx(0.3)  # <mimic joint="LHand">
    assert "LFinger12" not in robot.coordinate_names


# ------------------------------------------------------------------ meshes
MESHED = BIPED.replace(
    '<link name="arm">',
    '<link name="arm"><visual><geometry><mesh filename="{uri}"/></geometry></visual>',
)

STL = (
    b"\0" * 80
    + (1).to_bytes(4, "little")
    + np.zeros(3, "<f4").tobytes()
    + np.array([0, 0, 0, 1, 0, 0, 0, 1, 0], "<f4").tobytes()
    + b"\0\0"
)


@pytest.mark.parametrize(
    ("uri", "setup", "reason"),
    [
        ("/etc/passwd.stl", None, "absolute paths"),
        ("file:///etc/hostname.stl", None, "absolute paths and file://"),
        ("../secret.stl", None, "leads outside its package tree"),
        ("package://pkg/../secret.stl", None, "leads outside its package tree"),
        ("meshes/../../secret.stl", None, "leads outside its package tree"),
        ("meshes/leak.stl", "symlink", "outside its package tree"),
        ("meshes/fake.stl", "fake", "does not parse as STL"),
        ("meshes/fake.dae", "fakedae", "does not parse as DAE"),
    ],
)
def test_hostile_meshes_are_not_embedded(tmp_path, uri, setup, reason) -> None:
    pkg = tmp_path / "pkg"
    (pkg / "meshes").mkdir(parents=True)
    secret = tmp_path / "secret.stl"
    secret.write_bytes(STL)
    if setup == "symlink":
        os.symlink(secret, pkg / "meshes" / "leak.stl")
    elif setup == "fake":
        (pkg / "meshes" / "fake.stl").write_text("root:x:0:0:root:/root:/bin/bash\n" * 10)
    elif setup == "fakedae":
        (pkg / "meshes" / "fake.dae").write_text("not a collada file")
    urdf = pkg / "robot.urdf"
    text = MESHED.replace("{uri}", uri)
    visuals, refused = read_visuals_checked(text, urdf)
    assert [v for v in visuals if v.kind == "mesh"] == []
    assert len(refused) == 1 and reason in refused[0][1], refused


def test_mesh_inside_the_package_tree_is_embedded_and_listed(tmp_path) -> None:
    from impctl.hybrid import ZeroTorque
    from impctl.simulate import simulate
    from impctl.viz.animation import animate_trajectory

    pkg = tmp_path / "pkg"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    (pkg / "meshes" / "arm.stl").write_bytes(STL)
    (pkg / "meshes" / "bad.stl").write_text("hello")
    text = MESHED.replace("{uri}", "../meshes/arm.stl").replace(
        '<link name="rleg">',
        '<link name="rleg"><visual><geometry><mesh filename="meshes/bad.stl"/></geometry></visual>',
    )
    side = '[contact]\nlink = "lfoot"\n'
    urdf = _write(pkg / "urdf", text, name="meshy", side=side)
    robot = load_robot(urdf)
    q0 = robot.neutral()
    q0[1] = 0.2  # beta off the z-x-z gimbal lock
    traj = simulate(robot, ZeroTorque(robot.na), q0, np.zeros(robot.nv), 0.1)
    with pytest.warns(RobotModelWarning, match="bad.stl does not parse as STL"):
        html = animate_trajectory(robot, traj, tmp_path / "a.html").read_text()
    assert "1 mesh files embedded, 1 refused" in html
    assert "../meshes/arm.stl (134 bytes)" in html  # '..' that stays inside pkg/
    assert "not embedded: meshes/bad.stl" in html
    assert str(tmp_path) not in html  # no absolute path of the machine in the page


def test_xml_entity_expansion_is_refused(tmp_path) -> None:
    bomb = BIPED.replace(
        '<?xml version="1.0"?>',
        '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;">]>',
    ).replace('<robot name="toy">', '<robot name="&b;">')
    with pytest.raises(RobotDescriptionError, match="entity expansion is refused"):
        Robot(_write(tmp_path, bomb, name="bomb"))


def test_robot_init_away_from_the_meshes_keeps_them_resolvable(tmp_path, capsys) -> None:
    from impctl.viz._robot_drawing import checked_visuals, sidecar_mesh_dir

    pkg = tmp_path / "pkg"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    (pkg / "meshes" / "arm.stl").write_bytes(STL)
    src = _write(pkg / "urdf", MESHED.replace("{uri}", "../meshes/arm.stl"), name="meshy")
    out = tmp_path / "elsewhere"
    assert main(["robot", "init", str(src), "--stance", "lfoot", "--out", str(out)]) == 0
    side = load_sidecar(out / "meshy.toml")
    assert side.tables["viz"]["mesh_dir"] == str((pkg / "urdf").resolve())
    robot = load_robot(out / "meshy.urdf")
    visuals, refused, files = checked_visuals(
        robot.urdf_path, robot.urdf_text, sidecar_mesh_dir(robot)
    )
    assert refused == () and [f.name for f, _ in files] == ["arm.stl"]
    assert [v.mesh.name for v in visuals if v.mesh is not None] == ["arm.stl"]


@need_erd
def test_every_example_robot_data_urdf_loads_or_fails_in_one_line() -> None:
    """The 69 URDFs of example-robot-data: a Robot, or an ImpctlError — never another crash."""
    import warnings

    from impctl.errors import ImpctlError

    loaded, refused, crashed = 0, [], []
    for p in sorted(ERD.glob("*/*/*.urdf")):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RobotModelWarning)
                Robot(p)
            loaded += 1
        except ImpctlError as exc:
            assert "\n" not in str(exc)
            refused.append(p.name)
        except Exception as exc:  # noqa: BLE001 - what the test is looking for
            crashed.append(f"{p.name}: {type(exc).__name__}: {exc}")
    assert not crashed, crashed
    assert loaded >= 50  # Talos, G1, Romeo, iCub, Bolt, arms, quadrupeds, ...


def test_tiny_positive_definite_inertia_is_kept(tmp_path) -> None:
    """A deliberate near-point mass (PD, 1e-13 kg·m²) is not a point mass to regularise."""
    text = BIPED.replace(
        '<mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"',
        '<mass value="1"/><inertia ixx="1e-13" iyy="1e-13" izz="1e-13"',
    )
    robot = Robot(_write(tmp_path, text, name="tiny"), load_sidecar(None))
    assert not [w for w in robot.warnings if "inertia" in w]
    fid = robot.model.getFrameId("arm")
    inertia = robot.model.inertias[robot.model.frames[fid].parentJoint].inertia
    assert np.allclose(np.diag(inertia), 1e-13, rtol=1e-9, atol=0)


@need_erd
def test_robot_init_warns_when_the_zero_pose_does_not_stand(tmp_path) -> None:
    """example-robot-data's `human` is drawn lying (y up): the default push cannot start a fall."""
    from impctl.commands.robot_init import init_robot

    with pytest.warns(RobotModelWarning, match=r"does not stand on left_foot: its lean line is 8"):
        _, _, summary = init_robot("human", "left_foot", tmp_path)
    assert summary["lean_deg"] > 80.0
    _, _, summary = init_robot("bolt", "FL_LOWER_LEG", tmp_path)
    assert summary["lean_deg"] < 20.0


def test_robot_init_names_the_mesh_it_could_not_read(tmp_path) -> None:
    """A sole that is only an unreadable mesh: the message says the mesh could not be read,
    not that the foot has no geometry."""
    from impctl.commands.robot_init import init_robot
    from impctl.errors import RobotDescriptionError

    (tmp_path / "sole.stl").write_bytes(b"not a mesh at all")
    text = BIPED.replace(
        '<geometry><box size="0.2 0.1 0.04"/></geometry>',
        '<geometry><mesh filename="sole.stl"/></geometry>',
    )
    urdf = _write(tmp_path, text, name="unreadable_sole")
    with pytest.raises(RobotDescriptionError, match=r"none of its meshes could be read.*sole\.stl"):
        init_robot(str(urdf), "lfoot", tmp_path / "out")
    assert not (tmp_path / "out").exists()
