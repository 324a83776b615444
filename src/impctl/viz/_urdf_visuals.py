"""The ``<visual>`` elements of a URDF, read per link, with mesh files resolved on disk.

Only what a browser view needs: the shape (box, cylinder, sphere, or a mesh file with its scale),
its placement in the link frame, and its colour. Mesh URIs ``package://PKG/rest`` are looked up
against example-robot-data's install (``share/PKG/rest`` and ``robots/PKG/rest``, see
:func:`impctl._paths.example_robot_data_dir`) and the folders above the URDF; ``file://`` and
relative paths against the URDF's folder.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl._paths import example_robot_data_dir
from impctl.errors import RobotDescriptionError

__all__ = ["Visual", "read_visuals", "resolve_mesh"]

FloatArray = NDArray[np.float64]

#: Colour of a visual whose URDF gives none (a light steel blue).
DEFAULT_RGBA = (0.69, 0.77, 0.87, 1.0)

#: Mesh formats the meshcat viewer can parse (file suffix → meshcat format name).
MESH_FORMATS = {".stl": "stl", ".dae": "dae", ".obj": "obj"}


@dataclass(frozen=True)
class Visual:
    """One ``<visual>`` of a link.

    Attributes:
        link: Name of the link it belongs to.
        kind: "box", "cylinder", "sphere" or "mesh".
        origin: Placement in the link frame, a 4×4 homogeneous matrix.
        size: Box edge lengths (3,), cylinder (radius, length), sphere (radius,) [m], or the
            mesh scale (3,).
        mesh: Resolved mesh file (kind "mesh" only).
        rgba: Colour and opacity, each in [0, 1].
    """

    link: str
    kind: str
    origin: FloatArray
    size: tuple[float, ...]
    mesh: Path | None
    rgba: tuple[float, float, float, float]


def _floats(text: str | None, n: int, default: float, where: str) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    try:
        vals = tuple(float(x) for x in text.split())
    except ValueError as exc:
        raise RobotDescriptionError(f"{where}: cannot read numbers from {text!r}") from exc
    if len(vals) != n:
        raise RobotDescriptionError(f"{where}: expected {n} numbers, got {text!r}")
    return vals


def _origin(el: ET.Element | None, where: str) -> FloatArray:
    M = np.eye(4)
    if el is None:
        return M
    xyz = _floats(el.get("xyz"), 3, 0.0, where)
    rpy = _floats(el.get("rpy"), 3, 0.0, where)
    M[:3, :3] = pin.rpy.rpyToMatrix(*rpy)
    M[:3, 3] = xyz
    return M


def _rgba(material: ET.Element | None, named: dict[str, tuple[float, ...]], where: str):
    if material is None:
        return DEFAULT_RGBA
    color = material.find("color")
    if color is not None and color.get("rgba"):
        return _floats(color.get("rgba"), 4, 1.0, where)
    name = material.get("name")
    if name in named:
        return named[name]
    return DEFAULT_RGBA


def resolve_mesh(uri: str, urdf_path: Path) -> Path:
    """Find the file a URDF mesh URI names.

    Args:
        uri: ``package://PKG/rest``, ``file:///abs/path`` or a path relative to the URDF.
        urdf_path: The URDF file the URI comes from.

    Returns:
        The existing file.

    Raises:
        RobotDescriptionError: No candidate exists (the message lists where it looked).
    """
    candidates: list[Path] = []
    base = urdf_path.resolve().parent
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        pkg, _, sub = rest.partition("/")
        erd = example_robot_data_dir()
        if erd is not None:
            candidates += [erd.parent.parent / rest, erd / rest, erd.parent / sub]
        for up in [base, *base.parents]:
            if up.name == pkg:
                candidates.append(up / sub)
            candidates.append(up / rest)
    elif uri.startswith("file://"):
        candidates.append(Path(uri[len("file://") :]))
    else:
        p = Path(uri)
        candidates.append(p if p.is_absolute() else base / p)
    for c in candidates:
        if c.is_file():
            return c
    tried = ", ".join(str(c) for c in candidates[:4])
    raise RobotDescriptionError(f"{urdf_path}: mesh {uri!r} not found (looked at {tried})")


def read_visuals(urdf_text: str, urdf_path: Path) -> list[Visual]:
    """Parse every link's ``<visual>`` elements.

    Args:
        urdf_text: The URDF's XML.
        urdf_path: Its file (for relative mesh paths and messages).

    Returns:
        The visuals in document order.

    Raises:
        RobotDescriptionError: Malformed numbers, an unknown geometry, a missing mesh file, or a
            mesh format the viewer cannot read.
    """
    where = str(urdf_path)
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as exc:
        raise RobotDescriptionError(f"{where}: malformed XML ({exc})") from exc
    named: dict[str, tuple[float, ...]] = {}
    for mat in root.findall("material"):
        color = mat.find("color")
        if mat.get("name") and color is not None and color.get("rgba"):
            named[str(mat.get("name"))] = _floats(color.get("rgba"), 4, 1.0, where)
    out: list[Visual] = []
    for link in root.iter("link"):
        lname = str(link.get("name"))
        for i, vis in enumerate(link.findall("visual")):
            w = f"{where}: link {lname!r} visual {i}"
            geom = vis.find("geometry")
            shape = None if geom is None or len(geom) == 0 else geom[0]
            if shape is None:
                raise RobotDescriptionError(f"{w} has no geometry; use box, cylinder, sphere, mesh")
            origin = _origin(vis.find("origin"), w)
            rgba = _rgba(vis.find("material"), named, w)
            mesh = None
            if shape.tag == "box":
                size = _floats(shape.get("size"), 3, 0.0, w)
            elif shape.tag == "cylinder":
                size = (float(shape.get("radius", "0")), float(shape.get("length", "0")))
            elif shape.tag == "sphere":
                size = (float(shape.get("radius", "0")),)
            elif shape.tag == "mesh":
                size = _floats(shape.get("scale"), 3, 1.0, w)
                mesh = resolve_mesh(str(shape.get("filename", "")), urdf_path)
                if mesh.suffix.lower() not in MESH_FORMATS:
                    raise RobotDescriptionError(
                        f"{w}: mesh format {mesh.suffix!r} is not supported; "
                        f"use one of {', '.join(sorted(MESH_FORMATS))}"
                    )
            else:
                raise RobotDescriptionError(
                    f"{w}: unknown geometry <{shape.tag}>; valid: box, cylinder, sphere, mesh"
                )
            out.append(Visual(lname, shape.tag, origin, size, mesh, tuple(rgba)))  # type: ignore[arg-type]
    return out
