"""A distrustful reader of the libraries' ``.npz`` archives (arrays plus JSON metadata).

Every library file impctl reads is an archive it did not necessarily write. Before any array
is read: a regular file (not a FIFO or a device), the exact members, a size cap, no encrypted
member and no compression but stored or deflated, a compression-ratio cap (no zip bomb), and
each ``.npy`` header (its dtype, no objects, the size it declares). The metadata is bounded in
size and depth and may not hold NaN or Infinity. Shapes that must share dimensions are
checked by :func:`check_shapes`.
Every refusal is one :class:`~impctl.errors.LibraryError` line.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from impctl.errors import LibraryError
from impctl.safe_fall.library import libfile

__all__ = ["read_npz_archive", "check_shapes"]

#: Largest metadata member accepted [bytes].
MAX_META_BYTES = 1 << 16
#: Deepest metadata accepted (a table of numbers and strings is 1 or 2 deep).
MAX_META_DEPTH = 8


def read_npz_archive(
    path: Path, names: Sequence[str], *, max_bytes: int, what: str
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The float64 arrays ``names`` and the metadata table of the archive at ``path``.

    Raises:
        LibraryError: Not such an archive, or a check of the module docstring fails; the
            message names ``what`` (e.g. ``"floor library"``).
    """
    if not path.is_file():  # a FIFO would block the read forever, a device never end
        raise LibraryError(f"{what} file not found (or not a regular file): {path}")
    try:
        if path.stat().st_size > max_bytes:
            raise LibraryError(f"{path}: larger than the cap of {max_bytes} bytes")
        with zipfile.ZipFile(path) as z:
            arrays, raw = _members(z, path, names, max_bytes, what)
        if len(raw) > MAX_META_BYTES:
            raise LibraryError(f"{path}: its metadata is larger than {MAX_META_BYTES} bytes")
        meta = json.loads(raw.decode(), parse_constant=libfile._refuse_constant)
        if not isinstance(meta, dict) or libfile._depth(meta, MAX_META_DEPTH) > MAX_META_DEPTH:
            raise LibraryError(f"{path}: its metadata is not a flat table")
    except LibraryError:
        raise
    except (RecursionError, OverflowError, MemoryError) as exc:
        raise LibraryError(f"{path}: metadata or array sizes out of range ({exc})") from exc
    except (OSError, EOFError, ValueError, NotImplementedError, RuntimeError,
            zipfile.BadZipFile, zlib.error, UnicodeDecodeError) as exc:  # fmt: skip
        raise LibraryError(f"{path} is not a readable impctl {what} ({exc})") from exc
    return arrays, meta


def _members(
    z: zipfile.ZipFile, path: Path, names: Sequence[str], max_bytes: int, what: str
) -> tuple[dict[str, np.ndarray], bytes]:
    infos = {i.filename: i for i in z.infolist()}
    if set(infos) != {f"{k}.npy" for k in (*names, "meta")}:
        raise LibraryError(f"{path} is not an impctl {what} (members differ)")
    if sum(i.file_size for i in infos.values()) > max_bytes:
        raise LibraryError(f"{path}: larger than the cap of {max_bytes} bytes")
    for i in infos.values():
        if i.flag_bits & 0x1:
            raise LibraryError(f"{path}: member {i.filename} is encrypted; libraries are not")
        if i.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise LibraryError(f"{path}: member {i.filename} uses another compression method")
        if i.file_size > libfile.MAX_RATIO * max(i.compress_size, 1) + 4096:
            raise LibraryError(f"{path}: member {i.filename} expands too much (a zip bomb?)")
    arrays: dict[str, np.ndarray] = {}
    raw = b""
    for k in (*names, "meta"):
        info = infos[f"{k}.npy"]
        with z.open(info) as st:
            shape, dtype, fortran, _ = libfile._header(st, f"{path}: {k}")
        want = "|u1" if k == "meta" else "<f8"
        if dtype.str != want or fortran or (k == "meta" and len(shape) != 1):
            raise LibraryError(f"{path}: member {k} is {dtype.str}, not {want}")
        a = libfile._read_member(z, info, shape, want, f"{path}: {k}")
        if k == "meta":
            raw = a.tobytes()
        else:
            arrays[k] = a
    return arrays, raw


def check_shapes(
    arrays: Mapping[str, np.ndarray], dims: Mapping[str, tuple[str, ...]], path: Path
) -> None:
    """Each array has the named dimensions of ``dims``; a name means one size throughout.

    ``dims = {"q": ("n", "nq"), "change": ("n", "S")}`` requires both to have as many rows,
    at least one.

    Raises:
        LibraryError: A rank or a shared dimension differs, or a dimension is 0.
    """
    size: dict[str, int] = {}
    for name, want in dims.items():
        got = arrays[name].shape
        ok = len(got) == len(want) and all(g > 0 for g in got)
        for d, g in zip(want, got):
            ok = ok and size.setdefault(d, g) == g
        if not ok:
            raise LibraryError(f"{path}: the arrays do not fit together ({name} is {got})")
