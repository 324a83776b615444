"""Safe-fall library files: cache key, format, and loading that distrusts its input."""

from __future__ import annotations

import io
import json
import math
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

import impctl.safe_fall.library.builders as sf_builders
import impctl.safe_fall.run as sf_run
from impctl.cli import main
from impctl.errors import LibraryError
from impctl.robot import load_robot
from impctl.safe_fall.library.libfile import digest
from impctl.safe_fall.library.offline import Library, LibrarySpec, build_library, load_library
from impctl.safe_fall.point_foot.nominal import nominal_fall
from impctl.safe_fall.run import initial_state


@pytest.fixture(scope="module")
def robot():
    return load_robot("humanoid7")


def test_cache_key_has_package_and_format_version(robot, monkeypatch):
    q0, v0 = initial_state(robot)
    key = sf_builders._library_key(robot, q0, v0, 20.0, (8, 4))
    assert key == sf_builders._library_key(robot, q0, v0, 20.0, (8, 4))
    monkeypatch.setattr(sf_builders, "__version__", "0.0.0-other")
    assert sf_builders._library_key(robot, q0, v0, 20.0, (8, 4)) != key
    monkeypatch.undo()
    monkeypatch.setattr(sf_builders, "FORMAT_VERSION", sf_builders.FORMAT_VERSION + 1)
    assert sf_builders._library_key(robot, q0, v0, 20.0, (8, 4)) != key
    monkeypatch.undo()
    v1 = np.array(v0)
    v1[1] += 1e-6
    assert sf_builders._library_key(robot, q0, v1, 20.0, (8, 4)) != key


# ------------------------------------------------------------------ distrustful loading


_OLD_ARRAYS = ("qB", "vB", "qE", "vE", "vC", "index", "tBE")


@pytest.fixture(scope="module")
def small_library(robot):
    nf = nominal_fall(robot, *initial_state(robot), 20.0)
    spec = LibrarySpec(
        math.degrees(nf.psi_target), 4, 4, tuple(nf.q_E), tuple(nf.v_E), tuple(nf.v_C_active)
    )
    lib = build_library(robot, spec, workers=1)
    lib.meta.update(q0=list(map(float, initial_state(robot)[0])))
    return lib


@pytest.fixture
def lib_file(small_library, tmp_path):
    return small_library.save(tmp_path / "lib.npz")


def _members(path):
    with zipfile.ZipFile(path) as z:
        return {i.filename: z.read(i) for i in z.infolist()}


def _write_members(path, members, compress=zipfile.ZIP_DEFLATED):
    with zipfile.ZipFile(path, "w", compress) as z:
        for name, data in members.items():
            z.writestr(name, data)


def _flip_in_member(path, member="qB.npy"):
    """Flip one bit inside the compressed data of a member (not in a header field)."""
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(member)
    data = bytearray(path.read_bytes())
    n_name = int.from_bytes(data[info.header_offset + 26 : info.header_offset + 28], "little")
    n_extra = int.from_bytes(data[info.header_offset + 28 : info.header_offset + 30], "little")
    start = info.header_offset + 30 + n_name + n_extra
    data[start + info.compress_size // 2] ^= 0x10
    path.write_bytes(bytes(data))


def _npy(a) -> bytes:
    b = io.BytesIO()
    np.save(b, a, allow_pickle=False)
    return b.getvalue()


def _rewrite(path, small_library, **changes):
    """Re-save with changed arrays (keeping or recomputing the hash)."""
    arrays = {k: getattr(small_library, k) for k in ("qB", "vB", "qE", "vE", "vC", "index", "tBE")}
    arrays["psiE"] = small_library.psiE
    m = _members(path)
    meta = json.loads(np.load(io.BytesIO(m["meta.npy"])).tobytes())
    rehash = changes.pop("rehash", False)
    for k, v in changes.items():
        arrays[k] = v
        m[f"{k}.npy"] = _npy(v)
    if rehash:
        meta["sha256"] = digest(arrays, meta)
        m["meta.npy"] = _npy(np.frombuffer(json.dumps(meta).encode(), np.uint8))
    _write_members(path, m)


def test_roundtrip_is_exact_and_carries_versions(robot, small_library, lib_file):
    lib = load_library(lib_file, robot)
    for k in ("qB", "vB", "qE", "vE", "vC", "index", "tBE", "psiE"):
        np.testing.assert_array_equal(getattr(lib, k), getattr(small_library, k))
    assert lib.meta["format"] == 2 and lib.meta["impctl_version"]
    assert (lib.meta["nv"], lib.meta["na"]) == (robot.nv, robot.na)
    with zipfile.ZipFile(lib_file) as z:  # nothing that needs pickle: plain dtypes only
        for name in z.namelist():
            with z.open(name) as st:
                np.lib.format.read_magic(st)
                _, _, dtype = np.lib.format.read_array_header_1_0(st)
                assert not dtype.hasobject


@pytest.mark.parametrize("member", ["qB.npy", "meta.npy", "index.npy"])
def test_bit_flip_is_refused(robot, lib_file, member):
    _flip_in_member(lib_file, member)
    with pytest.raises(LibraryError, match="damaged|not an impctl|hash|header|metadata"):
        load_library(lib_file, robot)


def test_npy_renamed_npz_is_refused(robot, tmp_path):
    p = tmp_path / "x.npz"
    p.write_bytes(_npy(np.zeros((3, 6))))
    with pytest.raises(LibraryError, match="single .npy array"):
        load_library(p, robot)


def test_header_larger_than_metadata_is_refused_before_allocation(robot, lib_file):
    m = _members(lib_file)
    # a header declaring 1e12 elements followed by no data: refused from the header alone
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        hdr, {"descr": "<f8", "fortran_order": False, "shape": (10**12, 6)}
    )
    m["qB.npy"] = hdr.getvalue()
    _write_members(lib_file, m)
    with pytest.raises(LibraryError, match="header says shape"):
        load_library(lib_file, robot)


def test_compressed_zeros_bomb_is_refused_from_the_directory(robot, lib_file, tmp_path):
    m = _members(lib_file)
    m["vB.npy"] = b"\0" * (64 << 20)  # 64 MiB of zeros deflate to ~64 kB
    bomb = tmp_path / "bomb.npz"
    _write_members(bomb, m)
    assert bomb.stat().st_size < 1 << 20
    with pytest.raises(LibraryError, match="decompression bomb"):
        load_library(bomb, robot)
    with pytest.raises(LibraryError, match="cap"):
        load_library(lib_file, robot, max_bytes=1000)


def test_edited_array_fails_the_hash_and_nan_fails_finiteness(robot, small_library, lib_file):
    qB = small_library.qB.copy()
    qB[0, 0] += 1e-3
    _rewrite(lib_file, small_library, qB=qB)
    with pytest.raises(LibraryError, match="hash"):
        load_library(lib_file, robot)
    small_library.save(lib_file)
    vB = small_library.vB.copy()
    vB[1, 2] = np.nan
    _rewrite(lib_file, small_library, vB=vB, rehash=True)
    with pytest.raises(LibraryError, match="NaN"):
        load_library(lib_file, robot)


def test_shape_disagreeing_with_metadata_is_refused(robot, small_library, lib_file):
    _rewrite(lib_file, small_library, vC=small_library.vC[:, :2].copy(), rehash=True)
    with pytest.raises(LibraryError, match="vC"):
        load_library(lib_file, robot)


def test_library_of_another_robot_or_format_is_refused(robot, small_library, tmp_path):
    other = Library(
        small_library.qB[:, :4],
        small_library.vB[:, :4],
        small_library.qE[:, :4],
        small_library.vE[:, :4],
        small_library.vC[:, :2],
        small_library.index,
        small_library.tBE,
        dict(small_library.meta, robot="other"),
    )
    p = other.save(tmp_path / "other.npz")
    with pytest.raises(LibraryError, match="4 coordinates"):
        load_library(p, robot)
    old = tmp_path / "v1.npz"  # the previous format: no psiE, meta a unicode scalar
    with open(old, "wb") as fh:
        np.savez_compressed(
            fh,
            **{
                k: getattr(small_library, k) for k in ("qB", "vB", "qE", "vE", "vC", "index", "tBE")
            },
            meta=np.array(json.dumps({"format": 1})),
        )
    with pytest.raises(LibraryError, match="format 1"):
        load_library(old, robot)


def test_library_from_another_initial_state_is_refused(robot, small_library, tmp_path, capsys):
    lib = Library(
        **{k: getattr(small_library, k) for k in ("qB", "vB", "qE", "vE", "vC", "index", "tBE")},
        meta=dict(small_library.meta, q0=[0.0] * 6, v0=[0.0] * 6),
    )
    p = lib.save(tmp_path / "lib.npz")
    assert main(["safe-fall", "run", "humanoid7", "--library", str(p), "--no-refine"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("impctl: the library was built from another initial state")
    assert "\n" not in err


@pytest.mark.parametrize("damage", ["bitflip", "empty", "npy"])
def test_damaged_cache_entry_heals(robot, small_library, tmp_path, monkeypatch, damage):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    q0, v0 = initial_state(robot)
    lib = sf_run.default_library(robot, q0, v0, 20.0, samples=(4, 4), workers=1)
    entry = next((tmp_path / "cache").rglob("*.npz"))
    if damage == "bitflip":
        _flip_in_member(entry, "vB.npy")
    elif damage == "empty":
        entry.write_bytes(b"")
    else:
        entry.write_bytes(_npy(np.zeros(3)))
    with pytest.warns(RuntimeWarning, match="ignoring the cached library"):
        again = sf_run.default_library(robot, q0, v0, 20.0, samples=(4, 4), workers=1)
    np.testing.assert_array_equal(again.qB, lib.qB)
    load_library(entry, robot)  # healed: the entry is valid again
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sf_run.default_library(robot, q0, v0, 20.0, samples=(4, 4), workers=1)


@pytest.mark.parametrize("kind", ["file", "readonly", "proc"])
def test_unusable_cache_dir_is_bypassed_without_losing_the_result(
    robot, tmp_path, monkeypatch, kind
):
    import os

    base = tmp_path / "cache"
    if kind == "file":
        base.write_text("not a directory")
    elif kind == "proc":  # unwritable even for root
        base = Path("/proc/self/impctl-test-cache")
        if not Path("/proc/self").is_dir():
            pytest.skip("no /proc")
    else:
        (base / "impctl" / "safe_fall").mkdir(parents=True)
        os.chmod(base / "impctl" / "safe_fall", 0o500)
        if os.access(base / "impctl" / "safe_fall", os.W_OK):  # root ignores permissions
            pytest.skip("running as root: a read-only directory is still writable")
    monkeypatch.setenv("XDG_CACHE_HOME", str(base))
    q0, v0 = initial_state(robot)
    try:
        with pytest.warns(RuntimeWarning, match="cannot write the library cache"):
            lib = sf_run.default_library(robot, q0, v0, 20.0, samples=(4, 4), workers=1)
    finally:
        if kind == "readonly":
            os.chmod(base / "impctl" / "safe_fall", 0o700)
    assert len(lib) > 0


def test_cli_refuses_bad_library_files_in_one_line(robot, small_library, tmp_path, capsys):
    cases = {}
    p = small_library.save(tmp_path / "flip.npz")
    _flip_in_member(p, "vC.npy")
    cases["flip"] = p
    q = tmp_path / "arr.npz"
    q.write_bytes(_npy(np.zeros(4)))
    cases["npy"] = q
    for name, path in cases.items():
        out = tmp_path / f"{name}.json"
        code = main(["safe-fall", "run", "humanoid7", "--library", str(path), "--json", str(out)])
        err = capsys.readouterr().err.strip()
        assert code == 2, name
        assert err.startswith("impctl: ") and "\n" not in err and "Traceback" not in err
        assert not out.exists()
