"""``impctl robot init`` says when its defaults give no usable fall, and how to set the state."""

from __future__ import annotations

import shutil
import textwrap
from pathlib import Path

import pytest

from impctl import _urdf_checks
from impctl.cli import main
from impctl.commands.robot_init import _default_fall_problem
from impctl.robot.loading import load_robot

URDF = Path(__file__).resolve().parents[1] / "urdf"

_LINK = """
  <link name="{name}">
    <inertial><origin xyz="0 0 {c}"/><mass value="{m}"/>
      <inertia ixx="0.05" iyy="0.05" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 {c}"/><geometry><box size="0.2 0.2 {h}"/></geometry></collision>
  </link>"""

_JOINT = """
  <joint name="{name}" type="revolute"><parent link="{p}"/><child link="{c}"/>
    <origin xyz="0 {y} 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="8"/></joint>"""


def _torso_with_legs() -> str:
    """A pelvis (the root) with two one-link legs hanging below it."""
    links = [_LINK.format(name="pelvis", c=0.0, m=10.0, h=0.2)]
    joints = []
    for side, y in (("l", 0.1), ("r", -0.1)):
        links.append(_LINK.format(name=f"{side}_leg", c=-0.3, m=2.0, h=0.6))
        joints.append(_JOINT.format(name=f"{side}_hip", p="pelvis", c=f"{side}_leg", y=y))
    return '<robot name="torso">' + "".join(links + joints) + "\n</robot>\n"


@pytest.fixture(autouse=True)
def _fresh_warnings(monkeypatch):
    monkeypatch.setattr(_urdf_checks, "_ISSUED", set())  # warnings are once per process


def test_standing_on_the_pelvis_is_warned_with_the_feet_to_choose(tmp_path, capsys):
    urdf = tmp_path / "torso.urdf"
    urdf.write_text(textwrap.dedent(_torso_with_legs()), encoding="utf-8")
    out = tmp_path / "out"
    rc = main(["robot", "init", str(urdf), "--stance", "pelvis", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "no moving joint lies between the root and --stance pelvis" in err
    assert "the lowest links ending a chain: l_leg, r_leg" in err
    capsys.readouterr()
    rc = main(["robot", "init", str(urdf), "--stance", "l_leg", "--out", str(tmp_path / "o2")])
    assert rc == 0 and "no moving joint" not in capsys.readouterr().err


def test_a_push_that_starts_no_fall_is_found(tmp_path):
    for ext in ("urdf", "toml"):
        shutil.copyfile(URDF / f"humanoid7.{ext}", tmp_path / f"upright.{ext}")
    side = tmp_path / "upright.toml"
    text = side.read_text(encoding="utf-8")
    text = text.replace(
        "q0_deg = [90.0, 10.0, 0.0, -10.0, 0.0, 0.0]", "q0_deg = [90, 0, 0, 0, 0, 0]"
    )
    text = text.replace(
        "v0_deg_s = [0.0, 5.0, 0.0, 0.0, 0.0, 0.0]", "v0_deg_s = [0, 0, 0, 0, 0, 0]"
    )
    side.write_text(text, encoding="utf-8")
    problem = _default_fall_problem(load_robot(tmp_path / "upright.urdf"))
    assert problem is not None and "does not fall to phi_A" in problem
    assert "q0_deg and v0_deg_s" in problem and "--state FILE" in problem
    assert _default_fall_problem(load_robot("humanoid7")) is None


def test_the_warning_says_where_to_set_the_state(tmp_path, monkeypatch, capsys):
    import impctl.commands.robot_init as ri

    monkeypatch.setattr(ri, "_default_fall_problem", lambda robot: "x does not fall: because")
    urdf = tmp_path / "torso.urdf"
    urdf.write_text(textwrap.dedent(_torso_with_legs()), encoding="utf-8")
    out = tmp_path / "out"
    rc = main(["robot", "init", str(urdf), "--stance", "l_leg", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 0, err
    line = next(ln for ln in err.splitlines() if "gives no usable fall" in ln)
    assert "x does not fall;" in line
    assert f"set [safe_fall] q0_deg and v0_deg_s in {out / 'torso.toml'}" in line
    assert f"'impctl safe-fall run {out / 'torso.urdf'} --state FILE'" in line
