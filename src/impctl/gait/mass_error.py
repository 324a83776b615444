"""A biped with mass errors: the plant a walking controller meets when its model is off.

The controller of :mod:`impctl.gait.walking` uses the nominal URDF; the simulated plant may have
every link mass (or some) scaled by a factor, e.g. 1.01 for a 1 % error, to measure how robust
the closed-loop walk is.
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

from impctl.errors import GaitError
from impctl.robot.model import Robot

__all__ = ["perturbed_masses"]


def perturbed_masses(robot: Robot, factor: float, links: list[str] | None = None) -> Robot:
    """The robot with its link masses multiplied by ``factor`` (inertias unchanged).

    The URDF's ``<mass value>`` elements are edited and the result loaded from a temporary file
    with the same sidecar.

    Args:
        robot: Nominal robot.
        factor: Mass factor (1.01 for a 1 % error).
        links: Links to scale (default: every link with an ``<inertial>``).

    Raises:
        GaitError: A factor that is not positive, or an unknown link name.
    """
    if not factor > 0.0:
        raise GaitError(f"mass factor must be positive, got {factor}")
    root = ET.fromstring(robot.urdf_text)
    names = [ln.get("name") for ln in root.iter("link")]
    if links is not None:
        bad = [n for n in links if n not in names]
        if bad:
            raise GaitError(f"unknown link(s) {bad}; links are: {', '.join(map(str, names))}")
    for ln in root.iter("link"):
        if links is not None and ln.get("name") not in links:
            continue
        mass = ln.find("inertial/mass")
        if mass is not None:
            mass.set("value", repr(float(mass.get("value", "0")) * factor))
    text = ET.tostring(root, encoding="unicode")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{robot.name}.urdf"
        path.write_text(text, encoding="utf-8")
        return Robot(path, robot.sidecar, name=f"{robot.name}_mass_x{factor:g}")
