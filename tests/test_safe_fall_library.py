"""Safe-fall library files: cache key, format, and loading that distrusts its input."""

from __future__ import annotations

import numpy as np
import pytest

import impctl.safe_fall.run as sf_run
from impctl.robot import load_robot
from impctl.safe_fall.run import initial_state


@pytest.fixture(scope="module")
def robot():
    return load_robot("humanoid7")


def test_cache_key_has_package_and_format_version(robot, monkeypatch):
    q0, v0 = initial_state(robot)
    key = sf_run._library_key(robot, q0, v0, 20.0, (8, 4))
    assert key == sf_run._library_key(robot, q0, v0, 20.0, (8, 4))
    monkeypatch.setattr(sf_run, "__version__", "0.0.0-other")
    assert sf_run._library_key(robot, q0, v0, 20.0, (8, 4)) != key
    monkeypatch.undo()
    monkeypatch.setattr(sf_run, "FORMAT_VERSION", sf_run.FORMAT_VERSION + 1)
    assert sf_run._library_key(robot, q0, v0, 20.0, (8, 4)) != key
    monkeypatch.undo()
    v1 = np.array(v0)
    v1[1] += 1e-6
    assert sf_run._library_key(robot, q0, v1, 20.0, (8, 4)) != key
