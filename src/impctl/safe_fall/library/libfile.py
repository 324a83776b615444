"""The safe-fall library file: an ``.npz`` read by a loader that trusts nothing in it.

Format (version 2). A zip archive of uncompressed-header ``.npy`` members, deflated:

* ``qB, vB, qE, vE`` float64 (N, n); ``vC`` float64 (N, n_a); ``tBE, psiE`` float64 (N,);
  ``index`` int64 (N,);
* optionally the look-up's tangent planes (:mod:`~impctl.safe_fall.point_foot.lookup`), one per
  state, all
  or none: ``planes_centre`` float64 (N, 2n), ``planes_normals`` float64 (N, 2, 2n),
  ``planes_solve`` float64 (N, n_a, 2), with ``planes`` in the metadata (the neighbours per fit
  and the velocity scale τ they were fitted with); a file without them is read as before and
  its planes are fitted when the planner is made;
* ``meta``: uint8 (bytes of a UTF-8 JSON object) with, besides the build parameters,
  ``format``, ``impctl_version``, ``nv``, ``na``, ``n_solutions``, a region library's
  ``region`` (:mod:`~impctl.safe_fall.library.region`), ``arrays`` (shape and dtype
  of every member) and ``sha256`` (of the metadata without that key and of every array's
  name, shape, dtype and bytes).

Reading, before any array is allocated: the zip directory must list exactly these members; each
member's declared size must be the one its ``.npy`` header and the metadata imply, the total
below ``max_bytes`` and the compression ratio below :data:`MAX_RATIO` (a bomb of compressed zeros
is refused from the directory alone; ``psiE``, a few distinct values by construction, may not
be larger than ``qB`` instead); the ``.npy`` headers are parsed by numpy's header reader
(``allow_pickle`` never arises: object dtypes are refused). Then the CRC (zipfile), the hash,
and finiteness. The hash detects damage and edits, not a forger who recomputes it: libraries
are data, never code, so a forged one can at worst be a wrong library for the same robot.
"""

from __future__ import annotations

import hashlib
import json
import math
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from impctl.errors import LibraryError

__all__ = [
    "ARRAYS",
    "FORMAT_VERSION",
    "PLANE_ARRAYS",
    "MAX_LIBRARY_BYTES",
    "MAX_RATIO",
    "read_library_file",
    "write_library_file",
]

#: Version of this file layout (part of the cache key of default libraries).
FORMAT_VERSION = 2
#: Arrays of a library file, in hashing order.
ARRAYS = ("qB", "vB", "qE", "vE", "vC", "index", "tBE", "psiE")
#: Optional arrays of the tangent planes, all or none, hashed after :data:`ARRAYS`.
PLANE_ARRAYS = ("planes_centre", "planes_normals", "planes_solve")
#: Largest uncompressed size of a library file accepted by default [bytes] (1 GiB: about
#: 4.5 million states of a six-dof robot, 1.8 million with their tangent planes).
MAX_LIBRARY_BYTES = 1 << 30
#: Largest metadata member [bytes].
MAX_META_BYTES = 1 << 20
#: Largest deflate ratio of a member above 1 MiB (float data compresses 1–3×; zeros ~1000×).
MAX_RATIO = 200.0

_DTYPES = {"index": "<i8"}
#: Members exempt from the deflate-ratio check: ``psiE`` holds one value per built direction
#: (a region library of 220,000 states has 14; it deflates over 600×). Each is one column of
#: N rows, so it may not be larger than ``qB.npy`` (N × nv, ratio-checked).
_REPEATING = frozenset({"psiE.npy"})
_NPY_MAGIC = b"\x93NUMPY"


def _widths(name: str, nv: int, na: int) -> tuple[int, ...]:
    if name in ("qB", "vB", "qE", "vE"):
        return (nv,)
    if name == "vC":
        return (na,)
    if name == "planes_centre":  # x = (q, u_p, v_a): nq + n_p + n_a = 2 nv (nq == nv)
        return (2 * nv,)
    if name == "planes_normals":
        return (2, 2 * nv)
    if name == "planes_solve":
        return (na, 2)
    return ()


def _names(arrays: dict[str, Any]) -> tuple[str, ...]:
    """The members of a library: :data:`ARRAYS`, and :data:`PLANE_ARRAYS` if it has planes."""
    return ARRAYS + (PLANE_ARRAYS if PLANE_ARRAYS[0] in arrays else ())


def digest(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> str:
    """SHA-256 of the metadata (without ``sha256``) and of every array (name, shape, bytes)."""
    h = hashlib.sha256()
    body = {k: v for k, v in meta.items() if k != "sha256"}
    h.update(json.dumps(body, sort_keys=True).encode())
    for name in _names(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"\0{name}{a.shape}{a.dtype.str}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write_library_file(fh: Any, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    """Write the arrays and the metadata (completed with sizes, dtypes and hash) to ``fh``.

    The plane arrays are written if ``arrays`` has them (all three, with ``meta["planes"]``).
    """
    from impctl._version import __version__

    if any(k in arrays for k in PLANE_ARRAYS) and not (
        all(k in arrays for k in PLANE_ARRAYS) and isinstance(meta.get("planes"), dict)
    ):
        raise ValueError("tangent planes need all of PLANE_ARRAYS and meta['planes']")
    out = {}
    for name in _names(arrays):
        a = np.asarray(arrays[name], dtype=_DTYPES.get(name, "<f8"))
        out[name] = np.ascontiguousarray(a)
    m = dict(meta)
    m.update(
        format=FORMAT_VERSION,
        impctl_version=__version__,
        nv=int(out["qB"].shape[1]),
        na=int(out["vC"].shape[1]),
        n_solutions=int(out["qB"].shape[0]),
        arrays={k: {"shape": list(v.shape), "dtype": v.dtype.str} for k, v in out.items()},
    )
    m["sha256"] = digest(out, m)
    text = json.dumps(m, sort_keys=True).encode()
    out["meta"] = np.frombuffer(text, dtype=np.uint8)
    np.savez_compressed(fh, **out)  # type: ignore[arg-type]


def _header(stream: Any, where: str) -> tuple[tuple[int, ...], np.dtype, bool, int]:
    """Parse one ``.npy`` header from a stream: (shape, dtype, fortran, header length)."""
    try:
        major, minor = np.lib.format.read_magic(stream)
        if (major, minor) == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(stream)
        elif (major, minor) in ((2, 0), (3, 0)):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(stream)
        else:
            raise ValueError(f"npy version {major}.{minor}")
    except (ValueError, EOFError, OSError, SyntaxError) as exc:
        raise LibraryError(f"{where}: unreadable array header ({exc})") from exc
    if dtype.hasobject:
        raise LibraryError(f"{where}: object arrays are refused (nothing is unpickled)")
    return tuple(int(s) for s in shape), dtype, bool(fortran), int(stream.tell())


def _read_member(
    z: zipfile.ZipFile, info: zipfile.ZipInfo, shape: tuple[int, ...], dtype: str, where: str
) -> np.ndarray:
    """Read a member whose header must declare ``shape`` and ``dtype`` (checked first)."""
    with z.open(info) as st:
        got_shape, got_dtype, fortran, hlen = _header(st, where)
        if got_shape != shape or got_dtype.str != dtype or fortran:
            raise LibraryError(
                f"{where}: array header says shape {got_shape} {got_dtype.str}"
                f"{' (Fortran order)' if fortran else ''}, the metadata says {shape} {dtype}"
            )
        nbytes = int(np.prod(shape, dtype=np.int64)) * np.dtype(dtype).itemsize
        if info.file_size != hlen + nbytes:
            raise LibraryError(
                f"{where}: member of {info.file_size} bytes, its header implies {hlen + nbytes}"
            )
        buf = st.read(nbytes)
        if len(buf) != nbytes or st.read(1):
            raise LibraryError(f"{where}: truncated or oversized array data")
    return np.frombuffer(buf, dtype=dtype).reshape(shape).copy()


def read_library_file(
    path: Path, *, max_bytes: int = MAX_LIBRARY_BYTES
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read and verify a library file (see the module docstring); returns (arrays, meta).

    Raises:
        LibraryError: Not a library, another format, damaged, edited, oversized, non-finite.
    """
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            magic = fh.read(6)
    except OSError as exc:
        raise LibraryError(f"cannot read library {path}: {exc.strerror or exc}") from exc
    if magic == _NPY_MAGIC:
        raise LibraryError(
            f"{path} is a single .npy array, not an impctl safe-fall library (.npz archive)"
        )
    if size > max_bytes:
        raise LibraryError(f"{path}: {size} bytes, more than the cap of {max_bytes} bytes")
    try:
        with zipfile.ZipFile(path) as z:
            return _read_zip(z, path, max_bytes)
    except LibraryError:
        raise
    except (zipfile.BadZipFile, zlib.error) as exc:  # a bit flip may break the deflate stream
        raise LibraryError(
            f"{path} is not an impctl safe-fall library or is damaged ({exc})"
        ) from exc
    except (OSError, EOFError, ValueError, NotImplementedError) as exc:
        raise LibraryError(f"{path} is not an impctl safe-fall library ({exc})") from exc


def _read_zip(
    z: zipfile.ZipFile, path: Path, max_bytes: int
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    infos = {i.filename: i for i in z.infolist()}
    want = {f"{k}.npy" for k in (*ARRAYS, "meta")}
    with_planes = want | {f"{k}.npy" for k in PLANE_ARRAYS}
    if set(infos) == with_planes:
        want = with_planes
    if set(infos) != want:
        if "meta.npy" in infos and set(infos) == want - {"psiE.npy"}:
            raise LibraryError(
                f"{path}: library format 1 (an older impctl); rebuild it with "
                "'impctl safe-fall plan'"
            )
        extra = sorted(set(infos) - want)
        missing = sorted(want - set(infos))
        raise LibraryError(
            f"{path} is not an impctl safe-fall library (members: missing {missing}, "
            f"unexpected {extra})"
        )
    total = sum(i.file_size for i in infos.values())
    if total > max_bytes:
        raise LibraryError(
            f"{path}: {total} bytes uncompressed, more than the cap of {max_bytes} bytes"
        )
    for i in infos.values():
        if i.filename in _REPEATING:
            # a few distinct values by construction: bounded by qB's size instead (N × nv)
            if i.file_size > (1 << 20) and i.file_size > infos["qB.npy"].file_size:
                raise LibraryError(
                    f"{path}: member {i.filename} of {i.file_size} bytes is larger than qB.npy "
                    f"({infos['qB.npy'].file_size}): refused"
                )
        elif i.file_size > (1 << 20) and i.file_size > MAX_RATIO * max(i.compress_size, 1):
            raise LibraryError(
                f"{path}: member {i.filename} inflates {i.compress_size} bytes to "
                f"{i.file_size} (ratio over {MAX_RATIO:.0f}): refused as a decompression bomb"
            )
    mi = infos["meta.npy"]
    if mi.file_size > MAX_META_BYTES + 256:
        raise LibraryError(f"{path}: metadata of {mi.file_size} bytes (max {MAX_META_BYTES})")
    with z.open(mi) as st:
        shape, dtype, _, _ = _header(st, f"{path} meta")
    if len(shape) != 1 or dtype.str not in ("|u1", "<u1"):
        raise LibraryError(
            f"{path}: metadata is {dtype.str} {shape}, expected bytes (format {FORMAT_VERSION})"
        )
    raw = _read_member(z, mi, shape, dtype.str, f"{path} meta")
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise LibraryError(f"{path}: corrupt metadata ({exc})") from exc
    if not isinstance(meta, dict):
        raise LibraryError(f"{path}: corrupt metadata (not a JSON object)")
    if meta.get("format") != FORMAT_VERSION:
        raise LibraryError(
            f"{path}: library format {meta.get('format')}, this impctl reads {FORMAT_VERSION}: "
            "rebuild it with 'impctl safe-fall plan'"
        )
    try:
        n, nv, na = (int(meta[k]) for k in ("n_solutions", "nv", "na"))
        spec = meta["arrays"]
    except (KeyError, TypeError, ValueError) as exc:
        raise LibraryError(f"{path}: metadata lacks the array sizes ({exc})") from exc
    if n < 0 or nv < 1 or na < 0 or na > nv:
        raise LibraryError(f"{path}: metadata sizes N={n}, nv={nv}, na={na} are invalid")
    names = ARRAYS + (PLANE_ARRAYS if want == with_planes else ())
    planes = meta.get("planes")
    if (planes is not None) != (want == with_planes) or (
        planes is not None
        and not (
            isinstance(planes, dict)
            and isinstance(planes.get("neighbours"), int)
            and isinstance(planes.get("velocity_scale"), (int, float))
            and math.isfinite(planes["velocity_scale"])
        )
    ):
        raise LibraryError(
            f"{path}: metadata planes = {planes!r} does not describe the plane arrays "
            f"({'present' if want == with_planes else 'absent'}); expected "
            "{'neighbours': int, 'velocity_scale': number} with them, nothing without"
        )
    arrays: dict[str, np.ndarray] = {}
    for name in names:
        shape = (n, *_widths(name, nv, na))
        dt = _DTYPES.get(name, "<f8")
        if not isinstance(spec, dict) or spec.get(name) != {"shape": list(shape), "dtype": dt}:
            raise LibraryError(
                f"{path}: metadata declares {name} as "
                f"{spec.get(name) if isinstance(spec, dict) else spec}, expected shape "
                f"{list(shape)} {dt}"
            )
        arrays[name] = _read_member(z, infos[f"{name}.npy"], shape, dt, f"{path} {name}")
    if digest(arrays, meta) != meta.get("sha256"):
        raise LibraryError(
            f"{path}: the arrays or metadata do not match the library's hash (edited or "
            "damaged): rebuild it"
        )
    for name in names:
        if name != "index" and not np.all(np.isfinite(arrays[name])):
            raise LibraryError(f"{path}: {name} contains NaN or infinity")
    return arrays, meta
