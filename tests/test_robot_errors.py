"""Bad input raises the specific ImpctlError subclass with a one-line, helpful message.

Each case starts from the valid bundled Acrobot URDF and breaks one thing, so the test fails for
the right reason (the unbroken file loads: ``test_valid_base_loads``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from impctl.errors import (
    ImpctlError,
    RobotDescriptionError,
    RobotNotFoundError,
    SidecarError,
    StateError,
)
from impctl.hybrid import ZeroTorque
from impctl.robot import bundled_robots, load_robot
from impctl.simulate import simulate

GOOD_SIDECAR = '[joints]\npassive = ["shoulder"]\n'


def _raises(exc_type, fn, *args, match: str = "", **kwargs) -> str:
    """Call fn, require exc_type (an ImpctlError), a one-line message containing ``match``."""
    with pytest.raises(exc_type) as info:
        fn(*args, **kwargs)
    assert isinstance(info.value, ImpctlError)
    msg = str(info.value)
    assert "\n" not in msg, f"message is not one line: {msg!r}"
    assert match in msg, f"{match!r} not in {msg!r}"
    return msg


def test_valid_base_loads(tmp_urdf, acrobot_urdf_text) -> None:
    robot = load_robot(tmp_urdf(acrobot_urdf_text, GOOD_SIDECAR))
    assert robot.nv == 2 and robot.passive_names == ["shoulder"]


# ---------------------------------------------------------------------------------- files, XML
def test_missing_file(tmp_path) -> None:
    path = tmp_path / "nowhere" / "robot.urdf"
    _raises(RobotNotFoundError, load_robot, path, match=str(path))
    _raises(RobotNotFoundError, load_robot, str(path), match="not found")


def test_missing_sidecar_override(tmp_urdf, acrobot_urdf_text, tmp_path) -> None:
    urdf = tmp_urdf(acrobot_urdf_text)
    _raises(RobotNotFoundError, load_robot, urdf, sidecar=tmp_path / "no.toml", match="no.toml")


def test_unknown_robot_lists_known_robots() -> None:
    msg = _raises(RobotNotFoundError, load_robot, "acrobat", match="acrobat")
    for name in bundled_robots():
        assert name in msg
    # still a FileNotFoundError for callers that catch the built-in
    with pytest.raises(FileNotFoundError):
        load_robot("acrobat")


def test_malformed_xml(tmp_urdf, acrobot_urdf_text) -> None:
    broken = acrobot_urdf_text.replace("</robot>", "")
    _raises(RobotDescriptionError, load_robot, tmp_urdf(broken), match="malformed XML")


def test_wrong_root_element(tmp_urdf) -> None:
    _raises(RobotDescriptionError, load_robot, tmp_urdf("<model name='x'/>"), match="<robot>")


# ---------------------------------------------------------------------------------- physics
def test_inertia_not_positive_definite(tmp_urdf, acrobot_urdf_text) -> None:
    bad = acrobot_urdf_text.replace('iyy="0.083"', 'iyy="-0.083"', 1)
    assert bad != acrobot_urdf_text
    msg = _raises(RobotDescriptionError, load_robot, tmp_urdf(bad), match="positive definite")
    assert "link1" in msg


def test_inertia_indefinite_off_diagonal(tmp_urdf, acrobot_urdf_text) -> None:
    """All diagonal entries positive, but ixy makes the tensor indefinite."""
    bad = acrobot_urdf_text.replace('ixy="0" ixz="0" iyy="0.33"', 'ixy="0.5" ixz="0" iyy="0.33"')
    assert bad != acrobot_urdf_text
    _raises(RobotDescriptionError, load_robot, tmp_urdf(bad), match="link2")


def test_negative_mass(tmp_urdf, acrobot_urdf_text) -> None:
    bad = acrobot_urdf_text.replace('<mass value="1.0"/>', '<mass value="-1.0"/>', 1)
    assert bad != acrobot_urdf_text
    msg = _raises(RobotDescriptionError, load_robot, tmp_urdf(bad), match="mass")
    assert "link1" in msg and "-1.0" in msg


def test_nan_mass(tmp_urdf, acrobot_urdf_text) -> None:
    bad = acrobot_urdf_text.replace('<mass value="1.0"/>', '<mass value="nan"/>', 1)
    _raises(RobotDescriptionError, load_robot, tmp_urdf(bad), match="mass")


# ---------------------------------------------------------------------------------- sidecar
def test_unknown_passive_joint(tmp_urdf, acrobot_urdf_text) -> None:
    side = '[joints]\npassive = ["sholder"]\n'
    msg = _raises(SidecarError, load_robot, tmp_urdf(acrobot_urdf_text, side), match="sholder")
    assert "shoulder" in msg and "elbow" in msg  # lists the valid coordinates


def test_unknown_locked_joint(tmp_urdf, acrobot_urdf_text) -> None:
    side = GOOD_SIDECAR + "locked = { knee = 0.0 }\n"
    msg = _raises(SidecarError, load_robot, tmp_urdf(acrobot_urdf_text, side), match="knee")
    assert "shoulder" in msg and "elbow" in msg


def test_unknown_contact_frame(tmp_urdf, acrobot_urdf_text) -> None:
    side = GOOD_SIDECAR + '[contact]\nframe = "foot"\n'
    msg = _raises(SidecarError, load_robot, tmp_urdf(acrobot_urdf_text, side), match="foot")
    assert "tip" in msg  # lists the frames


def test_unknown_frame_lookup(acrobot) -> None:
    msg = _raises(SidecarError, acrobot.frame_id, "hand", match="hand")
    assert "tip" in msg


def test_malformed_sidecar_toml(tmp_urdf, acrobot_urdf_text) -> None:
    side = "[joints\npassive = 1\n"
    _raises(SidecarError, load_robot, tmp_urdf(acrobot_urdf_text, side), match="malformed TOML")


def test_unknown_sidecar_table(tmp_urdf, acrobot_urdf_text) -> None:
    side = GOOD_SIDECAR + "[jionts]\nx = 1\n"
    msg = _raises(SidecarError, load_robot, tmp_urdf(acrobot_urdf_text, side), match="jionts")
    assert "joints" in msg


def test_sidecar_wrong_types(tmp_urdf, acrobot_urdf_text) -> None:
    side = '[joints]\npassive = "shoulder"\n'
    _raises(SidecarError, load_robot, tmp_urdf(acrobot_urdf_text, side), match="passive")
    side = '[joints]\nlocked = { elbow = "straight" }\n'
    _raises(SidecarError, load_robot, tmp_urdf(acrobot_urdf_text, side), match="locked")


def test_sidecar_seed_map_wrong_shape(tmp_urdf, acrobot_urdf_text) -> None:
    side = GOOD_SIDECAR + "[seed]\nT = [[1.0, 0.0, 0.0]]\n"
    _raises(SidecarError, load_robot, tmp_urdf(acrobot_urdf_text, side), match="2x2")


def test_energy_reference_wrong_length(tmp_urdf, acrobot_urdf_text) -> None:
    side = GOOD_SIDECAR + "[energy]\nreference_q = [0.0]\n"
    _raises(StateError, load_robot, tmp_urdf(acrobot_urdf_text, side), match="length 2")


# ---------------------------------------------------------------------------------- states
@pytest.mark.parametrize(
    "q, v, match",
    [
        ([0.0], [0.0, 0.0], "length 2"),
        ([0.0, 0.0, 0.0], [0.0, 0.0], "length 2"),
        ([0.0, 0.0], [0.0], "length 2"),
        ([math.nan, 0.0], [0.0, 0.0], "NaN"),
        ([0.0, 0.0], [0.0, math.inf], "infinity"),
    ],
)
def test_bad_state(acrobot, q, v, match) -> None:
    msg = _raises(StateError, acrobot.check_state, q, v, match=match)
    if "length" in match:
        assert "shoulder" in msg and "elbow" in msg  # names the coordinates
    _raises(StateError, simulate, acrobot, ZeroTorque(1), q, v, 0.1, match=match)


def test_bad_state_is_a_value_error(acrobot) -> None:
    with pytest.raises(ValueError):
        acrobot.check_state(np.full(2, np.nan))


@pytest.mark.parametrize(
    "name, nv, mass", [("talos_reduced", 38, 90.27), ("g1_29dof_rev_1_0", 35, 33.34)]
)
def test_example_robot_data_with_free_flyer_root(name: str, nv: int, mass: float) -> None:
    """Talos and G1 load as floating-base robots: 6 passive root dofs, M positive definite."""
    from impctl.robot import load_robot

    r = load_robot(name, free_flyer=True)
    assert r.nv == nv and r.nq == nv + 1
    assert list(r.passive_idx) == list(range(6))
    assert r.total_mass == pytest.approx(mass, abs=0.01)
    q = r.neutral()
    M = r.mass_matrix(q)
    assert np.linalg.eigvalsh(M).min() > 0
    # the root block's mass entries equal the total mass (translation rows of a free flyer)
    assert M[0, 0] == pytest.approx(r.total_mass, rel=1e-12)
