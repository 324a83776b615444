"""The robot model: URDF + sidecar through Pinocchio (Secs. 3.2, 4.2, 5.2).

* :mod:`~impctl.robot.model` — :class:`Robot`, the one wrapper around Pinocchio;
* :mod:`~impctl.robot.loading` — :func:`load_robot` by bundled name, example-robot-data
  name or URDF path;
* :mod:`~impctl.robot.sources` — where bundled and example-robot-data URDFs come from;
* :mod:`~impctl.robot.urdf_xml` — parsing, checking and preparing a URDF's XML;
* :mod:`~impctl.robot.structure` — locked joints, the mimic map, passive and active coordinates;
* :mod:`~impctl.robot.seed_coordinates` — the seed's coordinates ``q_seed = T q + c``;
* :mod:`~impctl.robot.sidecar` — the TOML sidecar (passive joints, seed map, contact);
* :mod:`~impctl.robot.reroot` — re-rooting a URDF at a foot contact point.
"""

from __future__ import annotations

from impctl.robot.loading import load_robot
from impctl.robot.model import MimicCoupling, Robot
from impctl.robot.sources import EXAMPLE_ROBOT_DATA, bundled_robots, example_robot_data_urdfs

__all__ = [
    "Robot",
    "load_robot",
    "bundled_robots",
    "MimicCoupling",
    "EXAMPLE_ROBOT_DATA",
    "example_robot_data_urdfs",
]
