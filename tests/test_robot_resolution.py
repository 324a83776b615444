"""Robot names and paths resolve by one rule: a folder never shadows a robot's name."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import pytest

from impctl import _urdf_checks
from impctl.cli import main
from impctl.errors import RobotModelWarning, RobotNotFoundError
from impctl.robot.loading import _resolve

URDF = Path(__file__).resolve().parents[1] / "urdf"


@pytest.fixture
def folder_named_like_a_robot(tmp_path, monkeypatch):
    """``acrobot/acrobot.urdf`` in the current folder, as ``impctl robot init --out`` writes."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(_urdf_checks, "_ISSUED", set())  # warnings are once per process
    (tmp_path / "acrobot").mkdir()
    shutil.copyfile(URDF / "pendubot.urdf", tmp_path / "acrobot" / "acrobot.urdf")
    return tmp_path


def test_a_bare_name_is_the_robot_even_beside_a_folder_of_that_name(folder_named_like_a_robot):
    with pytest.warns(RobotModelWarning, match=r"also a folder here; using the bundled robot"):
        urdf, side = _resolve("acrobot")
    assert urdf == URDF / "acrobot.urdf" and side == URDF / "acrobot.toml"


def test_the_warning_names_the_path_of_the_other_one(folder_named_like_a_robot, capsys):
    assert main(["inspect", "acrobot"]) == 0
    err = capsys.readouterr().err
    assert "impctl: warning: 'acrobot' is the bundled robot acrobot" in err
    assert "./acrobot/acrobot.urdf" in err


def test_a_path_is_the_file(folder_named_like_a_robot):
    urdf, side = _resolve("acrobot/acrobot.urdf")
    assert urdf == Path("acrobot/acrobot.urdf") and side is None


def test_a_folder_spelt_as_a_path_is_refused_with_its_urdfs(folder_named_like_a_robot, capsys):
    with pytest.raises(RobotNotFoundError, match=r"is a folder, not a URDF file; its URDFs: "):
        _resolve("./acrobot")
    assert main(["safe-fall", "run", "./acrobot", "--change", "5"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("impctl: ./acrobot is a folder") and "\n" not in err


def test_a_bare_word_that_is_no_name_is_a_file_here(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copyfile(URDF / "pendubot.urdf", tmp_path / "mybot")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RobotModelWarning)
        urdf, _ = _resolve("mybot")
    assert urdf == Path("mybot")


def test_no_warning_without_a_clash(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RobotModelWarning)
        assert _resolve("acrobot")[0] == URDF / "acrobot.urdf"


def test_an_unknown_name_lists_the_robots(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(RobotNotFoundError, match=r"unknown robot 'nobot'.*acrobot"):
        _resolve("nobot")
