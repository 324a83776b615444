"""URDF collision shapes read for the contact model: primitives, meshes, the foot's fixed links."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import ContactModelError

FloatArray = NDArray[np.float64]


def _floats(text: str | None, n: int, default: float) -> FloatArray:
    if text is None:
        return np.full(n, default)
    vals = [float(s) for s in text.split()]
    if len(vals) != n:
        raise ContactModelError(f"expected {n} numbers, got {text!r}")
    return np.array(vals)


def _origin(el: ET.Element | None) -> pin.SE3:
    if el is None:
        return pin.SE3.Identity()
    xyz = _floats(el.get("xyz"), 3, 0.0)
    rpy = _floats(el.get("rpy"), 3, 0.0)
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


@dataclass(frozen=True)
class _Collision:
    link: str
    kind: str  # box, sphere, cylinder, mesh
    size: tuple[float, ...]
    origin: pin.SE3
    mesh: Path | None = None


def _collisions(xml: ET.Element, urdf_path: Path) -> list[_Collision]:
    from impctl.robot._urdf_visuals import resolve_mesh

    out = []
    for link in xml.findall("link"):
        name = str(link.get("name"))
        for c in link.findall("collision"):
            g = c.find("geometry")
            if g is None or len(g) == 0:
                continue
            shape = g[0]
            org = _origin(c.find("origin"))
            if shape.tag == "box":
                out.append(_Collision(name, "box", tuple(_floats(shape.get("size"), 3, 0.0)), org))
            elif shape.tag == "sphere":
                out.append(_Collision(name, "sphere", (float(shape.get("radius", 0)),), org))
            elif shape.tag == "cylinder":
                size = (float(shape.get("radius", 0)), float(shape.get("length", 0)))
                out.append(_Collision(name, "cylinder", size, org))
            elif shape.tag == "mesh":
                path = resolve_mesh(str(shape.get("filename")), urdf_path)
                scale = tuple(_floats(shape.get("scale"), 3, 1.0))
                out.append(_Collision(name, "mesh", scale, org, path))
    return out


def _mesh_vertices(path: Path) -> FloatArray | None:
    """Vertices of a mesh file: binary STL directly, other formats through coal's loader.

    Returns None for a file neither can read.
    """
    data = path.read_bytes()
    binary_stl = path.suffix.lower() == ".stl" and not (
        data[:5].lower() == b"solid" and b"facet" in data[:400]
    )
    if binary_stl and len(data) >= 84:
        n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
        if n > 0 and len(data) >= 84 + 50 * n:
            rec = np.frombuffer(data, dtype=np.uint8, count=50 * n, offset=84).reshape(n, 50)
            return rec[:, 12:48].copy().view("<f4").reshape(-1, 3).astype(float)
    try:
        import coal  # Pinocchio's collision library (assimp inside)

        mesh = coal.MeshLoader().load(str(path), np.ones(3))
        verts = np.asarray(mesh.vertices(), dtype=float)
    except Exception:  # noqa: BLE001 - any loader failure: the mesh is not usable
        return None
    return verts if verts.ndim == 2 and len(verts) else None


def _fixed_component(xml: ET.Element, link: str) -> set[str]:
    """``link`` and every link joined to it by URDF fixed joints."""
    adj: dict[str, set[str]] = {}
    for j in xml.findall("joint"):
        if j.get("type") != "fixed":
            continue
        p, c = j.find("parent"), j.find("child")
        if p is None or c is None:
            continue
        a, b = str(p.get("link")), str(c.get("link"))
        adj.setdefault(a, set()).add(b)
        adj.setdefault(b, set()).add(a)
    seen, todo = {link}, [link]
    while todo:
        for nb in adj.get(todo.pop(), ()):
            if nb not in seen:
                seen.add(nb)
                todo.append(nb)
    return seen
