"""The ``<visual>`` elements of a URDF, read per link, with mesh files resolved on disk.

Only what a browser view needs: the shape (box, cylinder, sphere, or a mesh file with its scale),
its placement in the link frame, and its colour.

**Which mesh files are read** (their bytes end up inside an HTML page a user may share, so a
URDF must not be able to name any file of the machine):

* ``package://PKG/rest`` is looked up in example-robot-data's install (``share/PKG``,
  ``robots/PKG``, see :func:`impctl._paths.example_robot_data_dir`) and in the folders named
  ``PKG`` above the URDF's folder; the file must lie inside that ``PKG`` folder.
* A relative path starts from the *mesh folder* (the URDF's folder, or the sidecar's
  ``[viz] mesh_dir``) and must stay inside the *package tree*: the mesh folder, or its parent
  when the mesh folder is named ``urdf`` or ``robots`` (the usual ``PKG/urdf`` + ``PKG/meshes``).
* Absolute paths and ``file://`` URIs are refused.
* "Inside" is decided on the real path, after ``..`` and symlinks are resolved: ``../meshes/x.stl``
  from ``PKG/urdf`` is inside ``PKG``; a ``..`` or a symlink that leads out of the tree is
  refused.
* The file must parse as its format (binary or ASCII STL, COLLADA XML, Wavefront OBJ) and be at
  most :data:`MAX_MESH_BYTES`.

A refused mesh is not drawn: :func:`read_visuals_checked` returns it with the reason, and the
animation page lists every embedded file and every refused one.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl._paths import example_robot_data_dir
from impctl.errors import MeshRefusedError, RobotDescriptionError

__all__ = [
    "Visual",
    "MeshRefused",
    "MAX_MESH_BYTES",
    "read_visuals",
    "read_visuals_checked",
    "resolve_mesh",
]

FloatArray = NDArray[np.float64]

#: The name the viewers and the foot geometry catch (the class lives in impctl.errors).
MeshRefused = MeshRefusedError

#: Colour of a visual whose URDF gives none (a light steel blue).
DEFAULT_RGBA = (0.69, 0.77, 0.87, 1.0)

#: Largest mesh file embedded in a page [bytes].
MAX_MESH_BYTES = 64 * 2**20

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


def _inside(path: Path, root: Path) -> bool:
    try:
        path.resolve().relative_to(root.resolve())
    except ValueError:
        return False
    return True


def _check_mesh_file(path: Path, uri: str) -> None:
    suffix = path.suffix.lower()
    if suffix not in MESH_FORMATS:
        raise MeshRefused(
            f"mesh {uri!r}: format {suffix!r} is not supported; use one of "
            + ", ".join(sorted(MESH_FORMATS))
        )
    size = path.stat().st_size
    if size > MAX_MESH_BYTES:
        raise MeshRefused(f"mesh {uri!r}: {size} bytes, above {MAX_MESH_BYTES}")
    with path.open("rb") as fh:
        head = fh.read(4096)
    fmt = MESH_FORMATS[suffix]
    ok = False
    if fmt == "stl":
        if head[:5].lower() == b"solid" and b"facet" in head:
            ok = True
        elif size >= 84:
            n = int.from_bytes(head[80:84], "little")
            ok = n > 0 and size == 84 + 50 * n
    elif fmt == "dae":
        ok = b"<COLLADA" in head or b"<collada" in head
    elif fmt == "obj":
        try:
            text = head.decode("ascii")
        except UnicodeDecodeError:
            text = ""
        lines = [ln.split(maxsplit=1)[0] for ln in text.splitlines() if ln.strip()]
        known = {"v", "vt", "vn", "f", "o", "g", "s", "usemtl", "mtllib", "#", "l", "vp"}
        ok = bool(lines) and "v" in lines and all(w in known or w.startswith("#") for w in lines)
    if not ok:
        raise MeshRefused(f"mesh {uri!r}: {path.name} does not parse as {fmt.upper()}")


def resolve_mesh(uri: str, urdf_path: Path, mesh_dir: Path | None = None) -> Path:
    """Find the file a URDF mesh URI names, by the package-tree rule of the module docstring.

    Args:
        uri: ``package://PKG/rest`` or a relative path.
        urdf_path: The URDF file the URI comes from.
        mesh_dir: Folder relative paths start from (default: the URDF's folder).

    Returns:
        The existing file (not yet checked to be a mesh: see :func:`read_visuals_checked`).

    Raises:
        MeshRefused: An absolute path, ``file://``, or a file outside its tree (after ``..`` and
            symlinks are resolved).
        RobotDescriptionError: No candidate exists (the message lists where it looked).
    """
    base = (mesh_dir or urdf_path.parent).resolve()
    candidates: list[tuple[Path, Path]] = []  # (file, the tree it must lie in)
    if uri.startswith("file://") or Path(uri).is_absolute():
        raise MeshRefused(f"mesh {uri!r}: absolute paths and file:// URIs are not embedded")
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        pkg, _, sub = rest.partition("/")
        if not pkg or pkg == "..":
            raise MeshRefused(f"mesh {uri!r}: package:// needs a package name")
        erd = example_robot_data_dir()
        if erd is not None:
            for root in (erd.parent.parent / pkg, erd / pkg, erd.parent / pkg):
                candidates.append((root / sub, root))
        for up in [base, *base.parents]:
            if up.name == pkg:
                candidates.append((up / sub, up))
            candidates.append((up / rest, up / pkg))
    else:
        tree = base.parent if base.name in ("urdf", "robots") else base
        candidates.append((base / uri, tree))
        if tree != base:
            candidates.append((tree / uri, tree))
    for c, tree in candidates:
        if c.is_file():
            if not _inside(c, tree):
                raise MeshRefused(f"mesh {uri!r}: {c} leads outside its package tree {tree}")
            return c.resolve()
    tried = ", ".join(str(c) for c, _ in candidates[:4])
    raise RobotDescriptionError(f"{urdf_path}: mesh {uri!r} not found (looked at {tried})")


def read_visuals(urdf_text: str, urdf_path: Path, mesh_dir: Path | None = None) -> list[Visual]:
    """Parse every link's ``<visual>`` elements; refused meshes are left out.

    See :func:`read_visuals_checked` (this returns its first element).
    """
    return read_visuals_checked(urdf_text, urdf_path, mesh_dir)[0]


def read_visuals_checked(
    urdf_text: str, urdf_path: Path, mesh_dir: Path | None = None
) -> tuple[list[Visual], list[tuple[str, str]]]:
    """Parse every link's ``<visual>`` elements and check every mesh file.

    Args:
        urdf_text: The URDF's XML.
        urdf_path: Its file (for relative mesh paths and messages).
        mesh_dir: Folder relative mesh paths start from (default: the URDF's folder).

    Returns:
        The visuals in document order (without the refused meshes), and the refused meshes as
        (URI, reason) pairs.

    Raises:
        RobotDescriptionError: Malformed numbers, an unknown geometry, or a missing mesh file.
    """
    refused: list[tuple[str, str]] = []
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
                uri = str(shape.get("filename", ""))
                try:
                    mesh = resolve_mesh(uri, urdf_path, mesh_dir)
                    _check_mesh_file(mesh, uri)
                except MeshRefused as exc:
                    refused.append((uri, str(exc)))
                    continue
            else:
                raise RobotDescriptionError(
                    f"{w}: unknown geometry <{shape.tag}>; valid: box, cylinder, sphere, mesh"
                )
            out.append(Visual(lname, shape.tag, origin, size, mesh, tuple(rgba)))  # type: ignore[arg-type]
    return out, refused
