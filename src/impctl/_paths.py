"""Where bundled data lives.

The repository's ``urdf/`` and ``scenarios/`` in a checkout or an editable install,
``impctl/_data/`` in a wheel.
"""

from __future__ import annotations

import os
import sysconfig
from pathlib import Path

_PKG = Path(__file__).resolve().parent


def _data_dir(name: str) -> Path:
    wheel = _PKG / "_data" / name
    if wheel.is_dir():
        return wheel
    return _PKG.parents[1] / name


def urdf_dir() -> Path:
    """Directory of the bundled URDF files and their TOML sidecars."""
    return _data_dir("urdf")


def scenarios_dir() -> Path:
    """Directory of the bundled scenario files."""
    return _data_dir("scenarios")


def example_robot_data_dir() -> Path | None:
    """The ``robots/`` directory of the installed example-robot-data, or None."""
    for base in {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}:
        p = Path(base) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if p.is_dir():
            return p
    env = os.environ.get("CMAKE_PREFIX_PATH", "")
    for base in env.split(os.pathsep):
        p = Path(base) / "share" / "example-robot-data" / "robots"
        if base and p.is_dir():
            return p
    return None


def cache_dir() -> Path:
    """The user's cache directory for impctl (libraries built on demand)."""
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "impctl"
