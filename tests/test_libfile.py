"""The safe-fall library file (safe_fall.library.libfile): what it keeps and what it refuses.

Synthetic libraries (random arrays of the right shapes) written by ``write_library_file`` and
then edited member by member in the zip archive: each edit is refused with its own one-line
reason before any library is used.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from impctl.errors import LibraryError
from impctl.safe_fall.library.libfile import (
    ARRAYS,
    FORMAT_VERSION,
    PLANE_ARRAYS,
    read_library_file,
    write_library_file,
)

NV, NA = 6, 3


def _arrays(n: int = 40, planes: bool = False, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    out = {k: rng.normal(size=(n, NV)) for k in ("qB", "vB", "qE", "vE")}
    out["vC"] = rng.normal(size=(n, NA))
    out["index"] = np.arange(n, dtype=np.int64)
    out["tBE"] = rng.uniform(0.1, 0.5, size=n)
    out["psiE"] = np.full(n, 0.25)
    if planes:
        out["planes_centre"] = rng.normal(size=(n, 2 * NV))
        out["planes_normals"] = rng.normal(size=(n, 2, 2 * NV))
        out["planes_solve"] = rng.normal(size=(n, NA, 2))
    return out


def _write(path: Path, arrays=None, meta=None, planes: bool = False) -> Path:
    arrays = _arrays(planes=planes) if arrays is None else arrays
    meta = {"robot": "test"} if meta is None else meta
    if planes and "planes" not in meta:
        meta = {**meta, "planes": {"neighbours": 8, "velocity_scale": 0.05}}
    with open(path, "wb") as fh:
        write_library_file(fh, arrays, meta)
    return path


def _members(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as z:
        return {i.filename: z.read(i) for i in z.infolist()}


def _rezip(path: Path, members: dict[str, bytes], stored: bool = False) -> Path:
    method = zipfile.ZIP_STORED if stored else zipfile.ZIP_DEFLATED
    with zipfile.ZipFile(path, "w", method) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return path


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=False)
    return buf.getvalue()


def _meta(path: Path) -> dict:
    raw = np.load(io.BytesIO(_members(path)["meta.npy"]))
    return json.loads(raw.tobytes().decode())


def _with_meta(path: Path, meta: dict) -> Path:
    m = _members(path)
    m["meta.npy"] = _npy(np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8))
    return _rezip(path, m)


def _refused(path: Path, match: str, **kw) -> None:
    with pytest.raises(LibraryError, match=match):
        read_library_file(path, **kw)


# ------------------------------------------------------------------ what it keeps
@pytest.mark.parametrize("planes", [False, True])
def test_a_written_library_reads_back_exactly(tmp_path, planes) -> None:
    arrays = _arrays(planes=planes)
    path = _write(tmp_path / "lib.npz", arrays, planes=planes)
    got, meta = read_library_file(path)
    assert set(got) == set(ARRAYS) | (set(PLANE_ARRAYS) if planes else set())
    for k, a in arrays.items():
        assert np.array_equal(got[k], a) and got[k].dtype == (np.int64 if k == "index" else float)
    assert meta["robot"] == "test" and meta["format"] == FORMAT_VERSION
    assert (meta["nv"], meta["na"], meta["n_solutions"]) == (NV, NA, 40)
    assert meta["arrays"]["vC"] == {"shape": [40, NA], "dtype": "<f8"}
    assert len(meta["sha256"]) == 64


def test_an_empty_library_reads_back(tmp_path) -> None:
    got, meta = read_library_file(_write(tmp_path / "e.npz", _arrays(n=0)))
    assert got["qB"].shape == (0, NV) and meta["n_solutions"] == 0


def test_planes_are_written_all_or_none(tmp_path) -> None:
    a = _arrays(planes=True)
    del a["planes_solve"]
    with pytest.raises(ValueError, match="all of PLANE_ARRAYS"):
        _write(tmp_path / "p.npz", a, meta={"planes": {"neighbours": 8, "velocity_scale": 0.05}})
    with pytest.raises(ValueError, match="meta\\['planes'\\]"):
        _write(tmp_path / "p.npz", _arrays(planes=True), meta={"robot": "x"}, planes=False)


# ------------------------------------------------------------------ edits and damage
def test_an_edited_array_fails_the_hash(tmp_path) -> None:
    path = _write(tmp_path / "lib.npz")
    m = _members(path)
    q = np.load(io.BytesIO(m["qB.npy"]))
    q[3, 2] += 1e-12
    m["qB.npy"] = _npy(q)
    _refused(_rezip(path, m), "do not match the library's hash")


def test_edited_metadata_fails_the_hash(tmp_path) -> None:
    path = _write(tmp_path / "lib.npz")
    meta = _meta(path)
    meta["robot"] = "another"
    _refused(_with_meta(path, meta), "do not match the library's hash")


def test_non_finite_values_are_refused_but_not_in_the_index(tmp_path) -> None:
    a = _arrays()
    a["tBE"][5] = np.nan
    _refused(_write(tmp_path / "nan.npz", a), "tBE contains NaN or infinity")
    a = _arrays()
    a["planes_solve"] = np.full((40, NA, 2), np.inf)
    a["planes_centre"] = np.zeros((40, 2 * NV))
    a["planes_normals"] = np.zeros((40, 2, 2 * NV))
    _refused(_write(tmp_path / "inf.npz", a, planes=True), "planes_solve contains NaN")
    a = _arrays()
    a["index"] = np.full(40, -1, dtype=np.int64)  # any integer is finite
    read_library_file(_write(tmp_path / "idx.npz", a))


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"extra.npy": b"x"}, r"unexpected \['extra.npy'\]"),
        ({"vC.npy": None}, r"missing \['vC.npy'\]"),
        ({"psiE.npy": None}, "library format 1"),
        ({"planes_centre.npy": _npy(np.zeros((40, 2 * NV)))}, "unexpected"),
    ],
)
def test_the_members_must_be_exactly_the_libraries(tmp_path, change, match) -> None:
    path = _write(tmp_path / "lib.npz")
    m = _members(path)
    for k, v in change.items():
        if v is None:
            del m[k]
        else:
            m[k] = v
    _refused(_rezip(path, m), match)


def test_a_header_that_disagrees_with_the_metadata_is_refused(tmp_path) -> None:
    path = _write(tmp_path / "lib.npz")
    m = _members(path)
    q = np.load(io.BytesIO(m["qB.npy"]))
    m["qB.npy"] = _npy(q[:-1])  # one state fewer than the metadata says
    _refused(_rezip(path, m), r"array header says shape \(39, 6\)")
    m["qB.npy"] = _npy(np.asfortranarray(q))
    _refused(_rezip(path, m), "Fortran order")
    m["qB.npy"] = _npy(q.astype(np.float32))
    _refused(_rezip(path, m), "<f4")


def test_trailing_bytes_after_the_array_are_refused(tmp_path) -> None:
    path = _write(tmp_path / "lib.npz")
    m = _members(path)
    m["tBE.npy"] += b"\0" * 8
    _refused(_rezip(path, m), "member of .* bytes, its header implies")


def test_object_arrays_are_never_unpickled(tmp_path) -> None:
    path = _write(tmp_path / "lib.npz")
    m = _members(path)
    buf = io.BytesIO()
    np.save(buf, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    m["qB.npy"] = buf.getvalue()
    _refused(_rezip(path, m), "object arrays are refused")


def test_metadata_must_be_a_json_object_of_this_format(tmp_path) -> None:
    path = _write(tmp_path / "lib.npz")
    meta = _meta(path)
    _refused(_with_meta(path, {**meta, "format": 1}), "library format 1, this impctl reads 2")
    _refused(_with_meta(path, {**meta, "na": NV + 1}), "na=7 are invalid")
    _refused(_with_meta(path, {**meta, "nv": 0}), "nv=0")
    m = _members(path)
    m["meta.npy"] = _npy(np.frombuffer(b"[1, 2]", dtype=np.uint8))
    _refused(_rezip(path, m), "not a JSON object")
    m["meta.npy"] = _npy(np.zeros(3))
    _refused(_rezip(path, m), "expected bytes")
    bad_spec = {**meta, "arrays": {**meta["arrays"], "index": {"shape": [40], "dtype": "<f8"}}}
    _refused(_with_meta(path, bad_spec), "metadata declares index")


def test_plane_metadata_must_describe_the_plane_arrays(tmp_path) -> None:
    path = _write(tmp_path / "p.npz", planes=True)
    meta = _meta(path)
    _refused(_with_meta(path, {k: v for k, v in meta.items() if k != "planes"}), "planes = None")
    for bad in ({"neighbours": 8.0, "velocity_scale": 0.05}, {"neighbours": 8}, [8, 0.05]):
        _refused(_with_meta(path, {**meta, "planes": bad}), "does not describe the plane arrays")
    _refused(
        _with_meta(path, {**meta, "planes": {"neighbours": 8, "velocity_scale": float("inf")}}),
        "does not describe",
    )
    plain = _write(tmp_path / "plain.npz")
    meta = _meta(plain)
    _refused(
        _with_meta(plain, {**meta, "planes": {"neighbours": 8, "velocity_scale": 0.05}}), "absent"
    )


# ------------------------------------------------------------------ sizes and bombs
def test_the_size_cap_applies_to_the_file_and_to_what_it_inflates_to(tmp_path) -> None:
    path = _write(tmp_path / "lib.npz", _arrays(n=2000))
    size = path.stat().st_size
    total = sum(len(v) for v in _members(path).values())
    read_library_file(path, max_bytes=total)
    _refused(path, f": {size} bytes, more than the cap", max_bytes=size - 1)  # not opened
    _refused(path, "bytes uncompressed, more than the cap", max_bytes=total - 1)


def test_a_decompression_bomb_is_refused_from_the_directory(tmp_path) -> None:
    n = 30_000  # qB of zeros: 1.44 MB that deflate over 200x
    a = _arrays(n=n)
    a["qB"] = np.zeros((n, NV))
    _refused(_write(tmp_path / "bomb.npz", a), "decompression bomb")
    # the same zeros stored without compression are not a bomb
    path = _write(tmp_path / "ok.npz", a)
    _rezip(path, _members(path), stored=True)
    read_library_file(path)


def test_psiE_may_repeat_one_value_but_not_outgrow_qB(tmp_path) -> None:
    n = 200_000  # psiE: 1.6 MB of one value (a region library's few directions)
    read_library_file(_write(tmp_path / "region.npz", _arrays(n=n)))
    path = _write(tmp_path / "lib.npz")
    m = _members(path)
    m["psiE.npy"] = _npy(np.full(n, 0.25))
    _refused(_rezip(path, m), "larger than qB.npy")


def test_not_a_library_at_all(tmp_path) -> None:
    single = tmp_path / "one.npy"
    np.save(single, np.zeros(3))
    _refused(single, "single .npy array")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"PK\x03\x04 not a zip")
    _refused(junk, "not an impctl safe-fall library")
    _refused(tmp_path / "absent.npz", "cannot read library")
