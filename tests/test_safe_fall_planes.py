"""The tangent-plane look-up's hot path and its planes in the library file.

The decision is checked against the general formulas written here independently (fancy-indexed
blocks of M, ``np.linalg.solve``, the sheet's rows searched by ``np.searchsorted``), and the
planes read back from a file against a refit: both must give the same decisions.
"""

from __future__ import annotations

import io
import json
import math
import zipfile

import numpy as np
import pytest

import impctl.safe_fall.point_foot.online as online
from impctl.errors import LibraryError
from impctl.robot import load_robot
from impctl.safe_fall.library.libfile import ARRAYS, PLANE_ARRAYS, digest
from impctl.safe_fall.library.offline import Library, load_library
from impctl.safe_fall.point_foot.online import SafeFallPlanner, attach_planes
from impctl.safe_fall.run import initial_state


@pytest.fixture(scope="module")
def robot():
    return load_robot("humanoid7")


def _library(robot, n: int, seed: int, psi: tuple[float, ...] = (0.3,)) -> Library:
    """States scattered around the initial state, one sheet per direction in ``psi``."""
    q0, v0 = initial_state(robot)
    rng = np.random.default_rng(seed)
    nv = robot.nv
    qB = q0 + 0.05 * rng.standard_normal((n, nv))
    vB = v0 + 2.0 * rng.standard_normal((n, nv))
    z = np.zeros((n, nv))
    psiE = np.array([psi[i % len(psi)] for i in range(n)])
    meta = {"target_psi_deg": math.degrees(float(np.mean(psi)))}
    return Library(qB, vB, z, z, z[:, : robot.na], np.arange(n), np.zeros(n), meta, psiE)


def _queries(robot, n: int, seed: int):
    q0, v0 = initial_state(robot)
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        s = 1.0 if i % 10 else 10.0  # every tenth query far from the library
        out.append(
            (q0 + s * 0.05 * rng.standard_normal(robot.nv), v0 + s * rng.standard_normal(robot.nv))
        )
    return out


def _reference(planner: SafeFallPlanner, q, v, psi):
    """The tangent-plane decision by the general formulas (the path before the hot path)."""
    r = planner.robot
    p, a = np.asarray(r.passive_idx), np.asarray(r.active_idx)
    M = r.mass_matrix(q)
    M1, M2 = M[np.ix_(p, p)], M[np.ix_(p, a)]
    u = v[p] + np.linalg.solve(M1, M2 @ v[a])
    key = np.concatenate([q, u]) * planner.weights
    va = np.zeros(len(a))
    inside_all, best = True, (math.inf, -1)
    for sheet, w in planner._bracket(planner.request(psi)):
        d, i, inside = sheet.nearest(key, planner.approx_eps)
        x0 = np.concatenate([q, u, planner.library.vB[i][a]])
        loc = int(np.searchsorted(sheet.rows, i))
        x, _ = sheet.planes.solve(x0, loc, planner.projections if inside else 1, eps=1.0)
        va += w * x[len(x) - len(a) :]
        inside_all = inside_all and inside
        best = min(best, (d, i))
    vp = np.empty_like(v)
    vp[a] = va
    vp[p] = u - np.linalg.solve(M1, M2 @ va)
    return vp, best[1], inside_all


@pytest.mark.parametrize("psi", [(0.3,), (0.2, 0.4)])
@pytest.mark.parametrize("blocks", ["slices", "index arrays"])
def test_hot_path_equals_the_general_formulas(robot, psi, blocks):
    lib = _library(robot, 400, 1, psi)
    planner = SafeFallPlanner(robot, lib)
    if blocks == "index arrays":  # the path of robots whose blocks are not contiguous
        planner._ps, planner._as = planner._p, planner._a
    flags = []
    for k, (q, v) in enumerate(_queries(robot, 60, 2)):
        req = psi[0] if len(psi) == 1 else psi[0] + (psi[1] - psi[0]) * (k % 7) / 6
        d = planner.decide(q, v, req)
        vp, idx, inside = _reference(planner, q, v, req)
        np.testing.assert_allclose(d.v_plus, vp, rtol=0, atol=1e-12)
        assert (d.library_index, d.in_region, d.lookup) == (idx, inside, "planes")
        # exact on the passive momentum (Eq. 5.11)
        M = robot.mass_matrix(q)
        assert d.residual < 1e-9
        np.testing.assert_allclose(M[robot.passive_idx] @ (d.v_plus - v), 0.0, atol=1e-9)
        flags.append(d.in_region)
    assert any(flags) and not all(flags)  # both paths exercised


def test_keys_from_the_features_are_the_metric_keys(robot):
    lib = _library(robot, 50, 3)
    planner = SafeFallPlanner(robot, lib)
    keys = np.array([planner.key(q, v) for q, v in zip(lib.qB, lib.vB)])
    np.testing.assert_array_equal(planner.tree.data, keys)


def test_planes_round_trip_through_the_file_without_refit(robot, tmp_path, monkeypatch):
    for psi in ((0.3,), (0.2, 0.4)):
        lib = _library(robot, 300, 4, psi)
        assert lib.planes is None
        assert attach_planes(robot, lib)
        path = lib.save(tmp_path / f"lib{len(psi)}.npz")
        with zipfile.ZipFile(path) as z:
            assert {f"{k}.npy" for k in PLANE_ARRAYS} <= set(z.namelist())
        refit = SafeFallPlanner(robot, _library(robot, 300, 4, psi))  # no planes: fitted
        back = load_library(path)
        for k in ("centre", "normals", "solve"):
            np.testing.assert_array_equal(back.planes[k], lib.planes[k])
        assert "planes" not in back.meta
        with monkeypatch.context() as m:  # loading and starting the planner must not refit
            m.setattr(online, "fit_local_planes", lambda *a, **k: pytest.fail("refitted"))
            stored = SafeFallPlanner(robot, back)
        for q, v in _queries(robot, 40, 5):
            a = stored.decide(q, v, psi[-1])
            b = refit.decide(q, v, psi[-1])
            np.testing.assert_array_equal(a.v_plus, b.v_plus)
            assert (a.library_index, a.in_region) == (b.library_index, b.in_region)
        # planes of other fit parameters are not used: refitted (and the stored kept)
        other = SafeFallPlanner(robot, back, neighbours=32)
        assert other._sheets[0].planes.k == 32 and back.planes["neighbours"] != 32


def test_file_without_planes_is_read_and_refitted(robot, tmp_path):
    lib = _library(robot, 200, 6)
    path = lib.save(tmp_path / "old.npz")  # as written before the planes were stored
    with zipfile.ZipFile(path) as z:
        assert not any(n.startswith("planes_") for n in z.namelist())
    back = load_library(path)
    assert back.planes is None
    planner = SafeFallPlanner(robot, back)
    assert planner._sheets[0].planes is not None and back.planes is not None


def _members(path):
    with zipfile.ZipFile(path) as z:
        return {i.filename: z.read(i) for i in z.infolist()}


def _write(path, members):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members.items():
            z.writestr(name, data)


def _npy(a) -> bytes:
    b = io.BytesIO()
    np.save(b, a, allow_pickle=False)
    return b.getvalue()


def _meta(m):
    return json.loads(np.load(io.BytesIO(m["meta.npy"])).tobytes())


def _arrays(m):
    names = ARRAYS + tuple(k for k in PLANE_ARRAYS if f"{k}.npy" in m)
    return {k: np.load(io.BytesIO(m[f"{k}.npy"])) for k in names}


def _rehash(m, meta):
    meta["sha256"] = digest(_arrays(m), meta)
    m["meta.npy"] = _npy(np.frombuffer(json.dumps(meta).encode(), np.uint8))


@pytest.fixture
def planes_file(robot, tmp_path):
    lib = _library(robot, 120, 7)
    attach_planes(robot, lib)
    return lib.save(tmp_path / "lib.npz")


def test_damaged_or_incomplete_planes_are_refused(planes_file):
    m = _members(planes_file)
    # an edited plane array fails the hash
    n = np.load(io.BytesIO(m["planes_normals.npy"]))
    n[0, 0, 0] += 1e-6
    m2 = dict(m, **{"planes_normals.npy": _npy(n)})
    _write(planes_file, m2)
    with pytest.raises(LibraryError, match="hash"):
        load_library(planes_file)
    # NaN in a plane array, with the hash recomputed: refused by the finiteness check
    n[1, 1, 1] = np.nan
    m2 = dict(m, **{"planes_normals.npy": _npy(n)})
    _rehash(m2, _meta(m2))
    _write(planes_file, m2)
    with pytest.raises(LibraryError, match="planes_normals contains NaN"):
        load_library(planes_file)
    # two of the three plane members: not a library
    m2 = {k: v for k, v in m.items() if k != "planes_solve.npy"}
    _write(planes_file, m2)
    with pytest.raises(LibraryError, match="unexpected"):
        load_library(planes_file)
    # plane members without their metadata, and metadata without the members
    meta = _meta(m)
    meta.pop("planes")
    m2 = dict(m)
    _rehash(m2, meta)
    _write(planes_file, m2)
    with pytest.raises(LibraryError, match="does not describe the plane arrays"):
        load_library(planes_file)
    m2 = {k: v for k, v in m.items() if not k.startswith("planes_")}
    _rehash(m2, _meta(m2))
    _write(planes_file, m2)
    with pytest.raises(LibraryError, match="does not describe the plane arrays"):
        load_library(planes_file)


def test_plane_shapes_are_checked_before_reading(planes_file):
    m = _members(planes_file)
    s = np.load(io.BytesIO(m["planes_solve.npy"]))
    m2 = dict(m, **{"planes_solve.npy": _npy(s[:, :2].copy())})
    meta = _meta(m2)
    meta["arrays"]["planes_solve"]["shape"] = [len(s), 2, 2]
    _rehash(m2, meta)
    _write(planes_file, m2)
    with pytest.raises(LibraryError, match="planes_solve"):
        load_library(planes_file)


def test_invariant_features_are_their_formula(robot):
    """z = (q, u_p, v_a), u_p = v_p + M̂₁⁻¹M̂₂ v_a (Eqs. 5.8–5.9), the same numbers bit for bit."""
    lib = _library(robot, 30, 8)
    z = online.invariant_features(robot, lib.qB, lib.vB)
    p, a = np.asarray(robot.passive_idx), np.asarray(robot.active_idx)
    for zi, q, v in zip(z, lib.qB, lib.vB):
        M = robot.mass_matrix(q)
        u = v[p] + np.linalg.solve(M[np.ix_(p, p)], M[np.ix_(p, a)] @ v[a])
        np.testing.assert_array_equal(zi, np.concatenate([q, u, v[a]]))


def test_median_of_the_plane_steps_is_numpys_bit_for_bit():
    from impctl.safe_fall.point_foot.lookup import _median

    rng = np.random.default_rng(4)
    for _ in range(500):
        a = rng.standard_normal((int(rng.integers(1, 17)), int(rng.integers(1, 5)))) * 10.0
        assert np.array_equal(_median(a), np.median(a, axis=0))
