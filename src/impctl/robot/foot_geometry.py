"""The stance foot's sole from a URDF's geometry: where a contact point on its front edge is.

Used by ``impctl robot init`` to place the passive z-x-z joints (Eq. 5.2) of a re-rooted robot:
the corner points of each collision (or visual) box, cylinder, sphere or mesh bounding box of
the stance link, expressed in its frame, and the front sole edge they span.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from impctl.errors import RobotDescriptionError
from impctl.robot.reroot import _origin_se3

if TYPE_CHECKING:  # pragma: no cover
    import pinocchio as pin

FloatArray = NDArray[np.float64]


def _geometry_points(
    geom: ET.Element, urdf: Path, mesh_base: Path, unread: list[str] | None = None
) -> FloatArray | None:
    """Corner points of a geometry's bounding box in its own frame, or None.

    A mesh that cannot be read gives None and, with ``unread``, the reason appended to it.
    """
    shape = geom[0] if len(geom) else None
    if shape is None:
        return None
    if shape.tag == "box":
        half = np.array([float(s) for s in shape.get("size", "0 0 0").split()]) / 2
    elif shape.tag == "cylinder":
        r, h = float(shape.get("radius", "0")), float(shape.get("length", "0"))
        half = np.array([r, r, h / 2])
    elif shape.tag == "sphere":
        half = np.full(3, float(shape.get("radius", "0")))
    elif shape.tag == "mesh":
        from impctl.robot._urdf_visuals import MeshRefused, resolve_mesh

        try:
            path = resolve_mesh(str(shape.get("filename", "")), urdf, mesh_base)
            import trimesh

            mesh = trimesh.load(path, force="mesh")
            if mesh.bounds is None:  # trimesh's answer to an empty or unparsable file
                raise ValueError("no vertices: empty or not a mesh")
            lo, hi = np.asarray(mesh.bounds[0], float), np.asarray(mesh.bounds[1], float)
        except (
            RobotDescriptionError,
            MeshRefused,
            ImportError,
            ValueError,
            OSError,
            IndexError,
        ) as exc:
            if unread is not None:
                unread.append(f"{shape.get('filename', '')} ({exc})")
            return None
        scale = np.array([float(s) for s in shape.get("scale", "1 1 1").split()])
        c = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        return c * scale
    else:
        return None
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return signs * half


def sole_front_edge(
    root: ET.Element, stance: str, urdf: Path, R_foot: FloatArray, mesh_base: Path
) -> tuple[FloatArray, str]:
    """Contact point on the stance foot's front sole edge, in the stance link's frame [m].

    Args:
        root: The parsed URDF.
        stance: The stance link.
        urdf: The URDF file (mesh look-up).
        R_foot: Orientation of the stance link in the root's frame at the zero pose.
        mesh_base: Folder relative mesh paths start from.

    Returns:
        The offset and which geometry it came from ("collision" or "visual").

    Raises:
        RobotDescriptionError: The stance foot (with the links welded to it) has no geometry.
    """
    import pinocchio as pin

    links = {str(lk.get("name")): lk for lk in root.findall("link")}
    # the stance link plus the links welded to it by fixed joints, placed in its frame
    placed: dict[str, pin.SE3] = {stance: pin.SE3.Identity()}
    grew = True
    while grew:
        grew = False
        for j in root.findall("joint"):
            if j.get("type") != "fixed":
                continue
            p, c = str(j.find("parent").get("link")), str(j.find("child").get("link"))  # type: ignore[union-attr]
            X = _origin_se3(j.find("origin"))
            if p in placed and c not in placed:
                placed[c] = placed[p] * X
                grew = True
            elif c in placed and p not in placed:
                placed[p] = placed[c] * X.inverse()
                grew = True
    unread: list[str] = []
    for tag in ("collision", "visual"):
        pts = []
        for name, X in placed.items():
            for el in links[name].findall(tag):
                geom = el.find("geometry")
                if geom is None:
                    continue
                corners = _geometry_points(geom, urdf, mesh_base, unread)
                if corners is None:
                    continue
                Y = X * _origin_se3(el.find("origin"))
                pts.append(corners @ Y.rotation.T + Y.translation)
        if pts:
            P = np.vstack(pts) @ np.asarray(R_foot).T  # root-aligned frame at the foot
            lo, hi = P.min(axis=0), P.max(axis=0)
            point = np.array([hi[0], 0.5 * (lo[1] + hi[1]), lo[2]])
            return np.asarray(np.asarray(R_foot).T @ point, dtype=np.float64), tag
    if unread:
        raise RobotDescriptionError(
            f"stance link {stance!r}: none of its meshes could be read to find its sole "
            f"({len(unread)} unread; first: {unread[0]}); give the contact point with "
            "--offset X,Y,Z (metres, in that link's frame)"
        )
    raise RobotDescriptionError(
        f"stance link {stance!r} has no collision or visual geometry to find its sole; "
        "give the contact point with --offset X,Y,Z (metres, in that link's frame)"
    )
