"""Shared fixtures of the foundation tests.

* :func:`cached_robot` loads each bundled robot once per session (a robot whose URDF does not
  load raises inside the test that asks for it, never at collection time).
* ``tmp_urdf`` writes a URDF (and optionally its sidecar) into a temporary directory, for the
  bad-input tests.
* ``acrobot_urdf_text`` is the bundled Acrobot URDF, a valid base to corrupt.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from impctl._paths import urdf_dir
from impctl.robot import Robot, bundled_robots, load_robot

# CI runs the property tests derandomized: a red CI run is then reproducible on any machine
# (locally hypothesis explores new examples each run, and keeps failures in .hypothesis/).
settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI"):
    settings.load_profile("ci")

#: Bundled robot names, read once at collection (a directory listing: cannot fail on a bad URDF).
BUNDLED = bundled_robots()


@functools.cache
def cached_robot(name: str) -> Robot:
    """Load a bundled robot once per session (errors propagate to the calling test)."""
    return load_robot(name)


def random_configuration(robot: Robot, rng: np.random.Generator, span: float = np.pi) -> np.ndarray:
    """A random configuration inside the joint limits, each coordinate within ±span of zero."""
    lo = np.maximum(robot.lower_limit, -span)
    hi = np.minimum(robot.upper_limit, span)
    lo = np.where(np.isfinite(lo), lo, -span)
    hi = np.where(np.isfinite(hi), hi, span)
    return rng.uniform(lo, hi)


@pytest.fixture
def tmp_urdf(tmp_path: Path) -> Callable[..., Path]:
    """Factory ``tmp_urdf(text, sidecar=None, name="robot") -> Path`` of a URDF in tmp_path."""

    def make(text: str, sidecar: str | None = None, name: str = "robot") -> Path:
        p = tmp_path / f"{name}.urdf"
        p.write_text(text, encoding="utf-8")
        if sidecar is not None:
            p.with_suffix(".toml").write_text(sidecar, encoding="utf-8")
        return p

    return make


@pytest.fixture(scope="session")
def acrobot_urdf_text() -> str:
    """Text of the bundled ``urdf/acrobot.urdf``."""
    return (urdf_dir() / "acrobot.urdf").read_text(encoding="utf-8")


@pytest.fixture(scope="session")
def acrobot() -> Robot:
    """The bundled Acrobot (Eq. 3.32)."""
    return cached_robot("acrobot")


@pytest.fixture(scope="session", autouse=True)
def _temporary_cache(tmp_path_factory: pytest.TempPathFactory):
    """Point impctl's cache (``XDG_CACHE_HOME``) at a temporary directory for the whole session.

    Tests never read or write the user's ``~/.cache/impctl``; the variable is inherited by the
    subprocesses of CLI tests too.
    """
    cache = tmp_path_factory.mktemp("xdg-cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("XDG_CACHE_HOME", str(cache))
        yield cache


@functools.cache
def bundled_scenario_run(name: str, variant: str | None = None):
    """Run a bundled scenario (or one of its variants) once per session, shared by modules.

    Returns ``(RunResult, list[Check])``.
    """
    from impctl.runners.scenario import load_scenario, run_scenario, with_variant

    sc = load_scenario(name)
    return run_scenario(sc if variant is None else with_variant(sc, variant))
