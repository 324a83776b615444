"""Meshcat geometry of URDF visuals: primitives, mesh files, decimation and bounding boxes.

A box, sphere or cylinder becomes the meshcat primitive (a cylinder turned from three.js's +y
axis to URDF's +z); an STL file is embedded as it is; a COLLADA file is converted to one binary
STL triangle mesh (its ``<up_axis>`` applied). With a face budget (``mesh_max_faces``) a larger
mesh is simplified by quadric edge collapse (``fast_simplification``, the ``viz`` extra) before
it is embedded. Every converted or decimated mesh is cached per file, so a mesh shared by
several visuals, robots or ghosts is read once.
"""

from __future__ import annotations

import io
import warnings
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from impctl.errors import AnimationError, MeshDecimationError
from impctl.robot._urdf_visuals import MESH_FORMATS, Visual
from impctl.viz._meshcat_scene import mc_geom

FloatArray = NDArray[np.float64]

#: Rotation taking three.js's cylinder axis (+y) to URDF's (+z): +90° about x.
_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])


#: Rotations taking a COLLADA document's up axis to +z.
_UP_TO_Z = {
    "Y_UP": np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]]),
    "X_UP": np.array([[0.0, 0, -1, 0], [0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1]]),
}


def _collada_up_axis(path: Path) -> str:
    """The ``<up_axis>`` of a COLLADA file's asset (``Z_UP`` when absent)."""
    with path.open("rb") as fh:
        head = fh.read(8192).decode("utf-8", errors="replace")
    start = head.find("<up_axis>")
    if start < 0:
        return "Z_UP"
    return head[start + 9 : head.find("</up_axis>", start)].strip()


@lru_cache(maxsize=256)
def _mesh_geometry(path: Path) -> Any:
    """Meshcat geometry of a mesh file.

    COLLADA files are converted to one binary STL triangle mesh (trimesh + pycollada, the
    document's node transforms applied): the viewer's own COLLADA path merges the document's
    geometries and fails on files whose geometries carry different vertex attributes (iCub's
    meshes), leaving the whole page without a scene. Without trimesh the file is embedded as it
    is.
    """
    fmt = MESH_FORMATS[path.suffix.lower()]
    if fmt == "stl":
        return mc_geom.StlMeshGeometry.from_file(str(path))
    if fmt == "dae":
        try:
            import trimesh

            mesh: Any = trimesh.load(str(path), force="mesh")
            up = _collada_up_axis(path)
            if up in _UP_TO_Z:  # trimesh ignores <up_axis>; URDF viewers apply it
                mesh.apply_transform(_UP_TO_Z[up])
            if len(mesh.faces):
                data: Any = mesh.export(file_type="stl")
                return mc_geom.StlMeshGeometry.from_stream(io.BytesIO(bytes(data)))
        except Exception as exc:  # noqa: BLE001 - any loader failure: embed the file itself
            warnings.warn(
                f"{path}: cannot convert to STL ({type(exc).__name__}: {exc}); embedding it as "
                "COLLADA",
                RuntimeWarning,
                stacklevel=2,
            )
    return mc_geom.MeshGeometry(path.read_text(encoding="utf-8", errors="replace"), fmt)


def check_mesh_max_faces(mesh_max_faces: int | None) -> int | None:
    """Validate ``mesh_max_faces`` and, when set, that the decimation backend is importable."""
    if mesh_max_faces is None:
        return None
    if (
        isinstance(mesh_max_faces, bool)
        or not isinstance(mesh_max_faces, (int, np.integer))
        or (mesh_max_faces < 4)
    ):
        raise AnimationError(
            f"mesh_max_faces must be an integer ≥ 4 (or None for the meshes as they are), "
            f"got {mesh_max_faces!r}"
        )
    try:
        import fast_simplification  # noqa: F401
    except ImportError as exc:
        raise MeshDecimationError(
            "mesh_max_faces needs the optional package fast-simplification; "
            'install it with: pip install "impctl[viz]"'
        ) from exc
    return int(mesh_max_faces)


def _weld(verts: FloatArray, faces: NDArray[np.int_], tol: float):
    """Merge vertices closer than about ``tol`` (grid snapping); drop degenerate/repeated faces."""
    keys = np.round(verts / tol).astype(np.int64)
    _, first, inv = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    f = inv.reshape(-1)[faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    if len(f):
        f = f[np.unique(np.sort(f, axis=1), axis=0, return_index=True)[1]]
    return verts[first], f


def _decimate(verts: FloatArray, faces: NDArray[np.int_], max_faces: int):
    """At most ``max_faces`` triangles approximating the mesh (quadric edge collapse).

    STL files are triangle soups whose copies of one vertex differ in the last digits, and
    collapses stop at the resulting seams; so vertices are first welded at 0.1 % of the mesh
    size (then 0.2 %, 0.4 %... while the simplifier cannot reach the budget).
    """
    import fast_simplification

    size = float(np.linalg.norm(np.ptp(verts, axis=0))) or 1.0
    tol = 1e-3 * size
    v, f = verts, faces
    for _ in range(12):
        wv, wf = _weld(verts, faces, tol)
        if len(wf) <= max_faces:
            return wv, wf
        reduction = min(1.0 - max_faces / len(wf), 0.999)
        v, f = fast_simplification.simplify(wv, wf.astype(np.int32), reduction)[:2]
        if 0 < len(f) <= max_faces:
            return np.asarray(v, dtype=float), np.asarray(f)
        tol *= 2.0
    raise AnimationError(  # pragma: no cover - welding at 4 times the mesh size leaves nothing
        f"cannot decimate a mesh of {len(faces)} triangles to {max_faces}"
    )


@lru_cache(maxsize=256)
def _decimated_geometry(path: Path, max_faces: int) -> Any:
    """Meshcat geometry of the mesh at ``path`` with at most ``max_faces`` triangles.

    A mesh within the budget is embedded as it is (:func:`_mesh_geometry`); a larger one is
    loaded with trimesh, simplified by quadric edge collapse (``fast_simplification``, see
    :func:`_decimate`) and embedded as binary STL bytes. A file trimesh cannot read as one
    triangle mesh (e.g. a DAE without pycollada) is embedded unchanged, with a warning.
    Cached per (path, max_faces): a mesh shared by several visuals, robots or ghosts is
    decimated once.
    """
    import trimesh

    try:
        mesh: Any = trimesh.load(str(path), force="mesh")
        faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
        verts = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3)
    except Exception as exc:  # noqa: BLE001 - any loader failure: keep the original mesh
        warnings.warn(
            f"{path}: cannot decimate ({type(exc).__name__}: {exc}); embedding it unchanged",
            RuntimeWarning,
            stacklevel=2,
        )
        return _mesh_geometry(path)
    if len(faces) <= max_faces or len(verts) == 0:
        return _mesh_geometry(path)
    v, f = _decimate(verts, faces, max_faces)
    data: Any = trimesh.Trimesh(vertices=v, faces=f, process=False).export(file_type="stl")
    return mc_geom.StlMeshGeometry.from_stream(io.BytesIO(bytes(data)))


def geometry(v: Visual, mesh_max_faces: int | None = None) -> tuple[Any, FloatArray]:
    """Meshcat geometry and its intrinsic transform (applied after the visual origin)."""
    if v.kind == "box":
        return mc_geom.Box(list(v.size)), np.eye(4)
    if v.kind == "sphere":
        return mc_geom.Sphere(v.size[0]), np.eye(4)
    if v.kind == "cylinder":
        return mc_geom.Cylinder(v.size[1], v.size[0]), _Y_TO_Z
    if v.mesh is None:  # pragma: no cover - read_visuals guarantees a file for meshes
        raise AnimationError(f"visual of link {v.link!r} has no mesh file")
    if mesh_max_faces is not None:
        return _decimated_geometry(v.mesh, mesh_max_faces), np.diag([*v.size, 1.0])
    return _mesh_geometry(v.mesh), np.diag([*v.size, 1.0])


def local_corners(v: Visual) -> FloatArray | None:
    """Corners of a visual's bounding box in its own frame (before the visual origin)."""
    if v.kind == "box":
        half = np.asarray(v.size) / 2
    elif v.kind == "cylinder":
        half = np.array([v.size[0], v.size[0], v.size[1] / 2])
    elif v.kind == "sphere":
        half = np.full(3, v.size[0])
    elif v.mesh is not None and v.mesh.suffix.lower() == ".stl":
        lo_hi = _stl_bounds(v.mesh)
        if lo_hi is None:
            return None
        lo, hi = lo_hi[0] * np.asarray(v.size), lo_hi[1] * np.asarray(v.size)
        return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                         for z in (lo[2], hi[2])])  # fmt: skip
    else:
        return None
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return signs * half


@lru_cache(maxsize=256)
def _stl_bounds(path: Path) -> tuple[FloatArray, FloatArray] | None:
    """(min, max) vertex of a binary STL file, or None for an ASCII or unreadable one."""
    data = path.read_bytes()
    if len(data) < 84 or data[:5].lower() == b"solid" and b"facet" in data[:400]:
        return None
    n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
    if len(data) < 84 + 50 * n or n == 0:
        return None
    rec = np.frombuffer(data, dtype=np.uint8, count=50 * n, offset=84).reshape(n, 50)
    verts = rec[:, 12:48].copy().view("<f4").reshape(-1, 3).astype(float)
    return verts.min(axis=0), verts.max(axis=0)
