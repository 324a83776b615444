"""Safe-fall libraries over a region of initial states (:mod:`impctl.safe_fall.library.region`).

One small region library of humanoid7 (8 initial states of q0 ± 2°, v0 ± 5°/s, changes −5…5°,
8 × 4 solutions per nominal fall, about 1 200 states) serves every test: its region survives
the library file, it lands a fall from inside the region where a single-state library of more
states misses, decisions and runs from outside the region are flagged or refused, and bad
region options are refused in one line.
"""

from __future__ import annotations

import io
import math
import zipfile

import numpy as np
import pytest

from impctl.angles import wrap_angle
from impctl.cli import main
from impctl.errors import LibraryError, OutsideRegionError, RegionError
from impctl.robot import load_robot
from impctl.safe_fall.library.libfile import write_library_file
from impctl.safe_fall.library.offline import load_library
from impctl.safe_fall.library.region import ENVELOPE_MARGIN, InitialRegion
from impctl.safe_fall.point_foot.nominal import default_fall_direction
from impctl.safe_fall.point_foot.online import SafeFallPlanner
from impctl.safe_fall.run import initial_state, range_library, run_safe_fall

SPAN = 2.0  # [deg] half-width of the region on the angles (2.5 × on the velocities [deg/s])


@pytest.fixture(scope="module")
def robot():
    return load_robot("humanoid7")


@pytest.fixture(scope="module")
def centre(robot):
    return initial_state(robot)


@pytest.fixture(scope="module")
def region_lib(robot, centre):
    q0, v0 = centre
    region = InitialRegion(SPAN, 2.5 * SPAN, n_states=8)
    return range_library(robot, q0, v0, -5.0, 5.0, step_deg=5.0, samples=(8, 4), region=region)


def _error_deg(planner, qA, vA, target):
    """|ψ_E − ψ*| [deg] of the look-up alone (inf: the fall does not reach the floor)."""
    d = planner.decide(qA, vA, target)
    shot = planner.shoot(qA, d.v_plus)
    if not shot.ok:
        return math.inf, d
    return abs(math.degrees(wrap_angle(shot.psi_E - target))), d


def test_region_round_trips_through_the_library_file(robot, centre, region_lib, tmp_path):
    path = region_lib.save(tmp_path / "region.npz")
    lib = load_library(path, robot)
    env = lib.region
    assert env is not None and region_lib.region is not None
    assert env.region == InitialRegion(SPAN, 2.5 * SPAN, n_states=8)
    np.testing.assert_array_equal(env.q0, centre[0])
    np.testing.assert_array_equal(env.v0, centre[1])
    np.testing.assert_array_equal(env.lo, region_lib.region.lo)
    np.testing.assert_array_equal(env.hi, region_lib.region.hi)
    # the envelope at A holds the sampled states' invariants with the declared margin: the
    # centre's state at A is inside it
    _, qA, vA = default_fall_direction(robot, *centre)
    planner = SafeFallPlanner(robot, lib)
    z = np.concatenate([qA, planner.locked_equivalent_velocity(qA, vA)])
    assert env.contains_at_A(z)
    assert ENVELOPE_MARGIN > 0
    # every sampled initial state fell, and each direction has states from several of them
    assert lib.meta["initial_states_falling"] == 8
    assert all(c["initial_states"] >= 2 and c["states"] > 0 for c in lib.meta["coverage"])
    lo, hi = lib.meta["changes_covered_deg"]
    assert lo <= -5.0 + 1e-9 and hi >= 5.0 - 1e-9


def _rewrite_meta(src, dst, **region_changes):
    """Copy a library file with its region metadata changed (and a valid hash)."""
    with zipfile.ZipFile(src) as z:
        arrays = {n[:-4]: np.load(io.BytesIO(z.read(n))) for n in z.namelist()}
    meta = __import__("json").loads(arrays.pop("meta").tobytes())
    meta["region"] = dict(meta["region"], **region_changes)
    with open(dst, "wb") as fh:
        write_library_file(fh, arrays, meta)


@pytest.mark.parametrize(
    "change",
    [
        {"q_halfwidth_deg": -1.0},
        {"v_halfwidth_deg_s": float("nan")},
        {"n_states": 0},
        {"envelope_lo": [0.0] * 3},
        {"q0": "nope"},
    ],
)
def test_malformed_region_metadata_is_refused_in_one_line(robot, region_lib, tmp_path, change):
    src = region_lib.save(tmp_path / "ok.npz")
    bad = tmp_path / "bad.npz"
    _rewrite_meta(src, bad, **change)
    with pytest.raises(LibraryError, match="region") as exc:
        load_library(bad, robot)
    assert "\n" not in str(exc.value)


def test_region_library_meets_a_bound_a_single_state_library_misses(robot, centre, region_lib):
    """From 30 random states inside the region with random changes in −5…5°, the region
    library (about 1 250 states) serves more requests than the single-state range library
    (1 536 states: 64 × 8 per change over the robot's whole sampling box, from the centre's
    falls only) and lands within 1° without the correction on at least 90 % of them; the
    single-state library on at most 75 % (measured with the default look-ups, the median of 8
    planes for the region library and one plane for the single-state one: 28 of 29 vs 14 of
    27, two of them not reaching the floor; 3 of its 30 requests are directions it was not
    built for). Draw 25: 0.72° vs 32°."""
    q0, v0 = centre
    single = range_library(robot, q0, v0, -5.0, 5.0, step_deg=5.0, samples=(64, 8))
    assert len(single) > len(region_lib)
    planners = (SafeFallPlanner(robot, region_lib), SafeFallPlanner(robot, single))
    errors: tuple[list[float], list[float]] = ([], [])
    rng = np.random.default_rng(3)
    for draw in range(30):
        q = q0 + np.radians(rng.uniform(-SPAN, SPAN, robot.nq))
        v = v0 + np.radians(rng.uniform(-2.5 * SPAN, 2.5 * SPAN, robot.nv))
        assert region_lib.region.region.excess(q0, v0, q, v) <= 1.0
        psi_d, qA, vA = default_fall_direction(robot, q, v)
        target = wrap_angle(psi_d + math.radians(rng.uniform(-5.0, 5.0)))
        for planner, errs in zip(planners, errors):
            try:
                planner.request(target)
            except LibraryError:
                continue
            e, d = _error_deg(planner, qA, vA, target)
            errs.append(e)
            if draw == 25:
                assert (e < 1.0) == (planner is planners[0])
            if planner is planners[0]:
                # (in_region is not asserted: with 8 initial states, fewer than 2 nv + 2, the
                # envelope at A is only the samples' box and flags some states inside)
                # the passive momentum is kept exactly (Eq. 5.11)
                M = robot.mass_matrix(qA)
                p, a = robot.passive_idx, robot.active_idx
                dv = d.v_plus - vA
                res = M[np.ix_(p, p)] @ dv[p] + M[np.ix_(p, a)] @ dv[a]
                assert np.linalg.norm(res) < 1e-9
    e_region, e_single = (np.array(e) for e in errors)
    assert len(e_region) > len(e_single)
    assert np.mean(e_region < 1.0) >= 0.9
    assert np.mean(e_single < 1.0) <= 0.75


def test_states_outside_the_region_are_flagged_and_runs_refused(robot, centre, region_lib):
    q0, v0 = centre
    planner = SafeFallPlanner(robot, region_lib)
    psi_c, qA, vA = default_fall_direction(robot, q0, v0)
    assert planner.decide(qA, vA, psi_c).in_region
    # an initial state 5 half-widths off on the hip: its state at A is off the envelope
    q = q0.copy()
    q[robot.coordinate_names.index("hip")] += math.radians(5 * SPAN)
    psi_d, qa, va = default_fall_direction(robot, q, v0)
    d = planner.decide(qa, va, planner.request(psi_d) or psi_d)
    assert not d.in_region
    with pytest.raises(OutsideRegionError, match="outside the library's region") as exc:
        run_safe_fall(robot, q, v0, change_deg=0.0, library=region_lib, refine=False)
    assert exc.value.excess == pytest.approx(5.0, rel=1e-6)
    assert "\n" not in str(exc.value)


def test_run_from_inside_the_region_is_accepted(robot, centre, region_lib):
    q0, v0 = centre
    q = q0 + np.radians(0.5 * SPAN)
    run = run_safe_fall(robot, q, v0, change_deg=3.0, library=region_lib, refine=False)
    assert run.metrics["decision_in_region"] is True
    assert abs(run.metrics["error_deg"]) < 1.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"q_halfwidth_deg": -1.0, "v_halfwidth_deg_s": 1.0}, "--region-deg"),
        ({"q_halfwidth_deg": float("nan"), "v_halfwidth_deg_s": 1.0}, "--region-deg"),
        ({"q_halfwidth_deg": 1e6, "v_halfwidth_deg_s": 1.0}, "--region-deg"),
        ({"q_halfwidth_deg": 1.0, "v_halfwidth_deg_s": float("inf")}, "--region-deg-s"),
        ({"q_halfwidth_deg": 1.0, "v_halfwidth_deg_s": 1.0, "n_states": 0}, "--region-states"),
        ({"q_halfwidth_deg": 1.0, "v_halfwidth_deg_s": 1.0, "box_scale": 2.0}, "box scale"),
    ],
)
def test_bad_region_values_raise_region_error(kwargs, match):
    with pytest.raises(RegionError, match=match):
        InitialRegion(**kwargs)


@pytest.mark.parametrize(
    "extra",
    [
        ["--region-deg", "-1"],
        ["--region-deg", "nan"],
        ["--region-deg", "1e9"],
        ["--region-deg", "1", "--region-deg-s", "-2"],
        ["--region-deg", "1", "--region-states", "0"],
        ["--region-deg-s", "3"],
        ["--check", "4"],  # the held-out check measures a region library
    ],
)
def test_cli_refuses_bad_region_options_in_one_line(tmp_path, capsys, extra):
    out = tmp_path / "lib.npz"
    code = main(["safe-fall", "plan", "humanoid7", "--range", "-5", "5", "--out", str(out), *extra])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("impctl: ") and "\n" not in err and "region" in err
    assert not out.exists()


def test_cli_region_needs_a_range(tmp_path, capsys):
    out = tmp_path / "lib.npz"
    code = main(
        ["safe-fall", "plan", "humanoid7", "--change", "5", "--region-deg", "1", "--out", str(out)]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and "--range" in err and "\n" not in err
    assert not out.exists()


def test_many_specs_in_one_pool_give_each_spec_its_own_library(robot, centre):
    """build_libraries (one task per spec chunk of up to 64 floor samples) returns, row for
    row, what build_library (chunks of 16) returns for each spec, half-widths included."""
    from dataclasses import replace

    from impctl.safe_fall.library.builders import _spec_around
    from impctl.safe_fall.library.offline import build_libraries, build_library
    from impctl.safe_fall.point_foot.nominal import nominal_fall

    nf = nominal_fall(robot, *centre, 10.0)
    specs = [
        replace(_spec_around(nf, (32, 4), seed), halfwidths=(7.5, 5.0, 15.0, 50.0))
        for seed in (0, 2, 4)
    ]
    many = build_libraries(robot, specs, workers=1)
    for spec, lib in zip(specs, many):
        one = build_library(robot, spec, workers=1)
        assert len(lib) == len(one) > 0
        for key in ("qB", "vB", "qE", "vE", "vC", "index", "tBE"):
            np.testing.assert_array_equal(getattr(lib, key), getattr(one, key))
        assert lib.meta["halfwidths"] == [7.5, 5.0, 15.0, 50.0]
        # the floor states lie in the half-width box around the nominal fall's
        a = robot.active_idx
        assert np.all(np.abs(np.degrees(lib.qE[:, a] - np.asarray(nf.q_E)[a])) <= 7.5 + 1e-9)


def _synthetic(n: int, nv: int = 6, na: int = 3, psi: float = 0.1):
    from impctl.safe_fall.library.offline import Library

    rng = np.random.default_rng(0)
    x = rng.standard_normal((n, nv))
    return Library(
        x,
        x + 1,
        x + 2,
        x + 3,
        x[:, :na],
        np.arange(n),
        rng.uniform(0.3, 0.5, n),
        {"target_psi_deg": 5.0},
        psiE=np.full(n, psi),
    )


def test_large_library_with_few_directions_loads_and_a_psie_bomb_is_refused(tmp_path):
    """psiE of a region library (220,000 states, 14 directions) deflates over 600×: it is
    bounded by qB's size, not by the deflate ratio; a psiE larger than qB is refused."""
    lib = _synthetic(140_000)  # psiE: 1.1 MB of one value
    path = lib.save(tmp_path / "big.npz")
    with zipfile.ZipFile(path) as z:
        info = z.getinfo("psiE.npy")
        assert info.file_size > (1 << 20) and info.file_size > 200 * info.compress_size
    back = load_library(path)
    np.testing.assert_array_equal(back.psiE, lib.psiE)
    # a psiE member of 64 MiB of zeros (deflating to ~64 kB): larger than qB, refused from the
    # directory
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    members["psiE.npy"] = b"\0" * (64 << 20)
    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members.items():
            z.writestr(name, data)
    with pytest.raises(LibraryError, match="larger than qB"):
        load_library(bomb)


def test_held_out_check_measures_the_look_up_on_fresh_states(robot, centre, region_lib):
    """The check's errors are the look-up's own (recomputed here) on states of the box."""
    from impctl.safe_fall.library.accuracy import held_out_accuracy, held_out_summary

    planner = SafeFallPlanner(robot, region_lib)
    h = held_out_accuracy(robot, region_lib, queries=6, rng_seed=3, planner=planner)
    assert h["queries"] == 6 and 1 <= h["measured"] <= 6 and h["rng_seed"] == 3
    assert len(h["errors_deg"]) == h["measured"] - h["no_landing"]
    e = np.asarray(h["errors_deg"])
    assert h["max_deg"] == pytest.approx(e.max()) and h["p50_deg"] == pytest.approx(np.median(e))
    assert h["share_below_1_deg"] == pytest.approx(np.sum(e < 1.0) / h["measured"])
    # the first draw, redone by hand: same state, same request, same error
    env = region_lib.region
    rng = np.random.default_rng(3)
    hq, hv = math.radians(SPAN), math.radians(2.5 * SPAN)
    q = env.q0 + rng.uniform(-hq, hq, len(env.q0))
    v = env.v0 + rng.uniform(-hv, hv, len(env.v0))
    lo, hi = region_lib.meta["changes_covered_deg"]
    change = rng.uniform(lo, hi)
    psi_d, qA, vA = default_fall_direction(robot, q, v)
    err, _ = _error_deg(planner, qA, vA, wrap_angle(psi_d + math.radians(change)))
    assert err == pytest.approx(h["errors_deg"][0], abs=1e-12)
    # the same draws give the same result; other draws, other states
    assert held_out_accuracy(robot, region_lib, 6, rng_seed=3, planner=planner) == h
    assert held_out_accuracy(robot, region_lib, 6, rng_seed=4, planner=planner) != h
    line = held_out_summary(h)
    assert "\n" not in line and "without the correction" in line and "< 1 deg" in line


def test_held_out_warning_below_the_share_and_not_otherwise():
    from impctl.safe_fall.library.accuracy import HELD_OUT_MIN_SHARE, held_out_warning

    base = {"queries": 40, "measured": 40, "no_landing": 0}
    low = held_out_warning({**base, "share_below_1_deg": HELD_OUT_MIN_SHARE - 0.01})
    assert low is not None and "\n" not in low and "94.0%" in low and "--region-deg" in low
    assert held_out_warning({**base, "share_below_1_deg": HELD_OUT_MIN_SHARE}) is None
    assert held_out_warning({**base, "share_below_1_deg": 1.0}) is None
    assert held_out_warning({**base, "measured": 0, "share_below_1_deg": None}) is None


def test_held_out_check_needs_a_region_library(robot, centre):
    from impctl.safe_fall.library.accuracy import held_out_accuracy
    from impctl.safe_fall.run import default_library

    q0, v0 = centre
    lib = default_library(robot, q0, v0, 10.0, samples=(8, 4), cache=False)
    with pytest.raises(LibraryError, match="needs a region library"):
        held_out_accuracy(robot, lib)


def test_cli_region_plan_reports_and_keeps_its_held_out_check(tmp_path, capsys, robot):
    out = tmp_path / "region.npz"
    code = main(
        [
            "safe-fall", "plan", "humanoid7", "--range", "-5", "5", "--region-deg", "1",
            "--region-states", "4", "--samples", "8x4", "--check", "3", "--workers", "1",
            "--out", str(out),
        ]
    )  # fmt: skip
    text = capsys.readouterr().out
    assert code == 0
    assert "held-out check, look-up without the correction" in text
    h = load_library(out, robot).meta["held_out"]
    assert h["queries"] == 3 and h["measured"] >= 1
