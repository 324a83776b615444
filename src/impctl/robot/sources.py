"""Where robots come from: the bundled URDFs and example-robot-data."""

from __future__ import annotations

from pathlib import Path

from impctl._paths import example_robot_data_dir, urdf_dir

__all__ = [
    "bundled_robots",
]


#: example-robot-data robots with a bundled sidecar (``urdf/example_robot_data/<name>.toml``),
#: relative to its ``robots/`` folder. Any other URDF of example-robot-data loads by its file
#: stem too (:func:`example_robot_data_urdfs`), without a sidecar.
EXAMPLE_ROBOT_DATA = {
    "talos_reduced": "talos_data/robots/talos_reduced.urdf",
    "g1_29dof_rev_1_0": "g1_description/urdf/g1_29dof_rev_1_0.urdf",
    "romeo": "romeo_description/urdf/romeo.urdf",
    "icub_reduced": "icub_description/robots/icub_reduced.urdf",
    "bolt": "bolt_description/robots/bolt.urdf",
}


def example_robot_data_urdfs() -> dict[str, Path]:
    """Every URDF of the installed example-robot-data by name (file stem), e.g. ``"romeo"``.

    Names found in two packages (e.g. ``anymal``) are left out; use their path. Empty when
    example-robot-data is not installed.
    """
    base = example_robot_data_dir()
    if base is None:
        return {}
    found: dict[str, list[Path]] = {}
    for p in sorted(base.glob("*/*/*.urdf")):
        found.setdefault(p.stem, []).append(p)
    for name, rel in EXAMPLE_ROBOT_DATA.items():
        found[name] = [base / rel]
    return {k: v[0] for k, v in found.items() if len(v) == 1}


def bundled_robots() -> list[str]:
    """Names of the robots shipped in ``urdf/``, sorted."""
    return sorted(p.stem for p in urdf_dir().glob("*.urdf"))
