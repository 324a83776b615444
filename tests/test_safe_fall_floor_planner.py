"""The floor planner: knot profiles, their rollouts, the CEM, the library, the CLI's bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("mujoco.rollout")

from conftest import cached_robot  # noqa: E402
from impctl.cli import main  # noqa: E402
from impctl.errors import (  # noqa: E402
    LibraryError,
    UnpromisedLandingError,
    UnreachableTargetError,
)
from impctl.safe_fall.floor.cem import cem_search, random_search, scale_search  # noqa: E402
from impctl.safe_fall.floor.floor_library import (  # noqa: E402
    MEMBERS,
    SCALES,
    FloorLibrary,
    read_floor_library,
    write_floor_library,
)
from impctl.safe_fall.floor.landing import crossings, curve_pieces, piece_reach  # noqa: E402
from impctl.safe_fall.floor.mujoco_model import build_contact_model  # noqa: E402
from impctl.safe_fall.floor.profiles import FloorRollouts, knot_controls  # noqa: E402
from impctl.safe_fall.floor.robustness import (  # noqa: E402
    NOISE,
    VARIANTS,
    ensemble_draws,
    evaluate_floor_library,
    variant_model,
)
from impctl.safe_fall.run import initial_state  # noqa: E402


def test_knot_controls_interpolate_the_knots_and_stop_at_T():
    knots = np.array([[[0.0, 1.0, -1.0]], [[0.5, 0.5, 0.5]]])  # (B=2, n_a=1, K=3)
    u = knot_controls(knots, np.array([10.0]), T=0.2, dt=0.01, nstep=30)
    assert u.shape == (2, 30, 1)
    assert u[0, 0, 0] == 0.0 and u[0, 10, 0] == pytest.approx(10.0)  # t = T/2: knot 1
    assert u[0, 5, 0] == pytest.approx(5.0)  # linear between knots
    assert np.all(u[:, 20:, 0] == 0.0)  # from T on: no motor torque (the brakes act)
    assert np.allclose(u[1, :20, 0], 5.0)


@pytest.fixture(scope="module")
def rollouts():
    robot = cached_robot("humanoid7_foot")
    cm = build_contact_model(robot, every_body_pushes=True, timestep=1e-3)
    q, v = initial_state(robot)
    return FloorRollouts(cm, q, v)


def test_rollouts_torque_scale_and_default_fall(rollouts):
    fr = rollouts
    assert np.all(fr.torque_scale <= fr.effort + 1e-12) and np.all(fr.torque_scale > 0)
    assert fr.duration == pytest.approx(0.5 * fr.t_default)
    # the limp fall's hip passes its limit (-3.0 rad) before the torso lands: that excess is
    # the reference the plans are held to
    assert fr.default_excess[0] == fr.default.violation[0] == pytest.approx(0.081, abs=0.005)
    zero = np.zeros((1, len(fr.effort), fr.knots))
    assert fr._run(zero, brake=False).violation[0] == 0.0
    assert math.degrees(fr.psi_default) == pytest.approx(math.degrees(fr.psi_reference), abs=0.05)
    # the same profile twice: the engine is deterministic
    k = np.full((2, len(fr.effort), fr.knots), 0.2)
    b = fr.run(k)
    assert b.psi[0] == b.psi[1]


def test_cem_returns_the_best_profile_it_saw(rollouts):
    res = cem_search(rollouts, ("extreme", 1), population=8, elites=3, iterations=2, sigma=0.3)
    assert res.rollouts == 16 and list(res.history) == sorted(res.history, reverse=True)
    again = rollouts.run(res.knots[None])
    assert again.psi[0] == pytest.approx(res.psi)
    rnd = random_search(rollouts, ("extreme", 1), rollouts=8, batch=8)
    assert rnd.rollouts == 8 and np.all(np.abs(rnd.knots) <= 0.3)


def test_scale_search_brackets_a_root_and_steps_over_a_jump():
    calls = []

    def errors(s):
        calls.append(len(s))
        # e(s) = 20 s - 7 [deg], with a jump of -30 deg for s > 0.6 (another body lands first)
        return np.where(s > 0.6, 20.0 * s - 37.0, 20.0 * s - 7.0)

    # from s = 0.2 (e = -3), Newton's step on a wrong slope (10 deg) lands at 0.5 (e = +3):
    # a bracket [0.2, 0.5] or tighter, then regula falsi on the line hits the root 0.35
    s, e, n = scale_search(errors, 0.2, -3.0, slope=10.0, rounds=3, batch=4)
    assert s == pytest.approx(0.35, abs=1e-9) and abs(e) < 1e-6
    assert n == sum(calls) and all(c <= 4 for c in calls)
    # the sign change across the jump (e(0.6) = +5, e(0.61) = -24.8) is not taken for a root:
    # the bracket with the smaller errors is filled
    s, e, _ = scale_search(errors, 0.58, 4.6, slope=20.0, rounds=3, batch=4, width=0.3)
    assert s == pytest.approx(0.35, abs=1e-6)
    # an infeasible scale (inf) is never best; the start is kept if nothing is better
    s, e, n = scale_search(lambda s: np.full(len(s), np.inf), 0.1, 2.0, rounds=2, batch=3)
    assert (s, e) == (0.1, 2.0) and n == 4  # scales already measured are not rolled out again


def _synthetic_library() -> FloorLibrary:
    """Two states whose change is 10 s [deg] (state 0) and 10 s with a jump at s > 0.5 (state 1)."""
    n, na, K = 2, 3, 4
    change = np.vstack([10.0 * SCALES, np.where(SCALES > 0.5, 10.0 * SCALES + 30.0, 10.0 * SCALES)])
    arrays = {
        "q": np.array([[0.0] * 6, [0.1] * 6]),
        "v": np.zeros((n, 6)),
        "u_plus": np.ones((n, na, K)),
        "u_minus": -np.ones((n, na, K)),
        "scales": SCALES.copy(),
        "change": change,
        "feasible": np.ones((n, len(SCALES))),
        "psi_default": np.zeros(n),
        "t_default": np.ones(n),
        "psi_reference": np.zeros(n),
        "torque_scale": np.ones((n, na)),
    }
    return FloorLibrary(arrays, {"robot": "synthetic", "friction": 0.8})


def test_library_look_up_interpolates_and_respects_jumps():
    """The old look-up (``promise=False``): the nearest state that serves, its smallest |s|."""
    lib = _synthetic_library()
    assert set(lib.arrays) == set(MEMBERS)
    assert lib.range_deg == (-10.0, 25.0)  # medians of the curves' ends: (-10, 10), (-10, 40)
    d = lib.decide(np.zeros(6), np.zeros(6), 4.0, promise=False)
    assert d.index == 0 and d.scale == pytest.approx(0.4) and np.allclose(d.knots, 0.4)
    assert lib.scale_for(1, 7.0) is None  # inside state 1's jump: not interpolated
    d = lib.decide(np.full(6, 0.1), np.zeros(6), 7.0, promise=False)  # 1 cannot: state 0 serves
    assert d.index == 0 and d.scale == pytest.approx(0.7)
    assert lib.decide(np.full(6, 0.1), np.zeros(6), 4.0, promise=False).index == 1  # nearest
    assert lib.decide(np.zeros(6), np.zeros(6), 38.0, promise=False).index == 1  # past the jump
    with pytest.raises(UnreachableTargetError, match=r"in a hole of .* \[-10.00, 25.00\]"):
        lib.decide(np.zeros(6), np.zeros(6), 12.0, promise=False)  # in both curves' holes
    with pytest.raises(UnreachableTargetError, match=r"outside .* \[-10.00, 25.00\]"):
        lib.decide(np.zeros(6), np.zeros(6), 45.0, promise=False)
    assert lib.served(4.0) and not lib.served(12.0)


def test_curve_pieces_crossings_and_margins_in_closed_form():
    """|10 s| up to a jump after s = 0.5: a V-shaped piece; the margin is the way to the jump."""
    change = np.where(SCALES > 0.5, 10.0 * SCALES + 30.0, np.abs(10.0 * SCALES))
    ok = np.ones(len(SCALES))
    ok[-1] = 0.0  # s = 1 outside the limits
    (a, b) = curve_pieces(change, ok)
    assert (a.low, a.high, b.low, b.high) == ("extreme", "jump", "jump", "limits")
    assert SCALES[a.k1] == pytest.approx(0.5) and SCALES[b.k0] == pytest.approx(0.525)
    hits = crossings(SCALES, change, a, 3.0)  # at s = -0.3 and s = 0.3
    assert [h[0] for h in hits] == pytest.approx([-0.3, 0.3])
    assert [h[1] for h in hits] == pytest.approx([8.0, 2.0])  # 3 down to 0 and up to 5; 5 - 3
    assert crossings(SCALES, change, b, 36.0) == [(pytest.approx(0.6), pytest.approx(0.75))]
    assert piece_reach(change, a, 1.0) == pytest.approx((0.0, 10.0))  # the jump end trimmed
    assert piece_reach(change, b, 1.0) == pytest.approx((36.25, 39.75))  # limits end: kept
    assert piece_reach(change, b, 10.0) is None


def test_the_promise_and_the_margin_to_the_nearest_jump():
    lib = _synthetic_library()
    promised = lib.promised(np.zeros(6), np.zeros(6))
    assert promised == [pytest.approx((-10.0, 10.0)), pytest.approx((36.25, 40.0))]
    # state 1 is nearest, but 4 deg lies 1 deg from its jump: state 0 (no jump) is chosen
    d = lib.decide(np.full(6, 0.1), np.zeros(6), 4.0)
    assert d.index == 0 and d.scale == pytest.approx(0.4) and d.margin_deg == math.inf
    assert lib.best_crossing(1, 4.0) == (pytest.approx(0.4), pytest.approx(1.0))
    assert lib.best_crossing(1, 4.5, 1.0) is None  # 0.5 deg from the jump: not promised by 1
    with pytest.raises(
        UnpromisedLandingError, match=r"promises \[-10.00, 10.00\], \[36.25, 40.00\]"
    ) as e:
        lib.decide(np.zeros(6), np.zeros(6), 12.0)
    assert e.value.intervals == promised and e.value.range_deg == pytest.approx((-10.0, 40.0))
    with pytest.raises(UnpromisedLandingError):
        lib.decide(np.zeros(6), np.zeros(6), 36.0)  # 0.75 deg past the jump
    assert lib.decide(np.zeros(6), np.zeros(6), 36.0, promise=False).index == 1
    assert lib.decide(np.zeros(6), np.zeros(6), 38.0).margin_deg == pytest.approx(2.75)
    # the heading alpha of the lean (a level floor does not see it) is not in the distance
    lib2 = FloorLibrary(lib.arrays, {**lib.meta, "heading_index": 0})
    q = np.zeros(6)
    q[0] = 5.0
    assert lib2.distances(q, np.zeros(6))[0] == 0.0 < lib.distances(q, np.zeros(6))[0]


class _LinearFloor:
    """Stand-in rollouts whose landing changes by 10° per unit mean knot (no engine)."""

    q0, v0, psi_reference = np.full(6, 0.1), np.zeros(6), 0.0

    def run(self, X, brake=1.0):
        X = np.asarray(X, float)
        psi = np.radians(10.0 * X.reshape(len(X), -1).mean(axis=1))
        return type("B", (), {"psi": psi, "violation": np.zeros(len(X))})()


def test_the_refinement_prefers_a_margin_to_the_jump():
    """Both states land 4° exactly; state 1 (nearest) is 1° from its jump, state 0 has none."""
    lib = _synthetic_library()
    old = lib.decide(np.full(6, 0.1), np.zeros(6), 4.0, promise=False)
    assert old.index == 1
    dec, achieved, n = lib.refine(_LinearFloor(), old, 4.0)
    assert dec.index == 0 and dec.margin_deg == math.inf and achieved == pytest.approx(4.0)
    assert lib.refine(_LinearFloor(), old, 4.0, margin=False)[0].index == 1


class _SensitiveFloor(_LinearFloor):
    """The linear floor; a draw adds 20° per unit of the first joint's knots minus the mean.

    A plan of equal knots lands where it does on every draw; an uneven one moves.
    """

    def __init__(self, shift: float = 0.0) -> None:
        self.shift = shift

    def moved(self, cm=None, q0=None, v0=None):
        return _SensitiveFloor(1.0 if cm is not None else 0.0)

    def run(self, X, brake=1.0):
        X = np.asarray(X, float)
        b = super().run(X, brake)
        uneven = X[:, 0, :].mean(axis=1) - X.reshape(len(X), -1).mean(axis=1)
        b.psi = b.psi + np.radians(20.0 * self.shift * uneven)
        return b


def test_the_robust_selection_picks_the_plan_the_draws_move_least():
    """Both states land 4° nominally; state 0 (no jump: the nominal rule's pick) moves 4° on
    every draw, state 1 (1° from its jump) does not move: the robust selection picks 1."""
    lib = _synthetic_library()
    uneven = np.ones((3, 4))
    uneven[0] = 2.0  # the first joint pushes harder; the mean knot stays 4/3
    lib.arrays["u_plus"][0] = uneven * 0.75  # mean knot 1: 10° per unit scale, as the table
    lib = FloorLibrary(lib.arrays, lib.meta)
    floor = _SensitiveFloor()
    old = lib.decide(np.full(6, 0.1), np.zeros(6), 4.0, promise=False)
    assert lib.refine(floor, old, 4.0)[0].index == 0  # the margin rule alone
    draws = [(object(), np.zeros(6), np.zeros(6))] * 3
    misses = lib.ensemble_misses(floor, np.array([lib.profile(0, 0.4), lib.profile(1, 0.4)]),
                                 4.0, draws)  # fmt: skip
    assert misses == pytest.approx([20.0 * 0.4 * (1.5 - 1.0), 0.0])
    dec, achieved, n = lib.robust_refine(floor, old, 4.0, draws)
    assert dec.index == 1 and achieved == pytest.approx(4.0)
    assert lib.robust_refine(floor, old, 4.0, [])[0].index == 0  # no draws: the margin rule


def test_a_level_floor_does_not_see_the_heading_of_the_lean(rollouts):
    """The landing change from the lean direction is the same for a detection state turned by
    any heading alpha about the vertical through the pivot (what the look-up's distance drops)."""
    fr = rollouts
    X = np.random.default_rng(3).uniform(-0.3, 0.3, (3, len(fr.effort), fr.knots))
    q = fr.q0.copy()
    q[fr.cm.robot.passive_idx[0]] += math.radians(10.0)
    turned = FloorRollouts(fr.cm, q, fr.v0, knots=fr.knots)
    a, b = fr.run(X), turned.run(X)
    assert turned.psi_reference - fr.psi_reference == pytest.approx(math.radians(10.0))
    assert np.allclose(a.psi - fr.psi_reference, b.psi - turned.psi_reference, atol=1e-6,
                       equal_nan=True)  # fmt: skip
    # a replay from the same start on the same model is the plan's own rollout
    same = fr.moved()
    assert np.array_equal(same.run(X).psi, a.psi, equal_nan=True) and same.datas is not fr.datas
    half = fr.moved(variant_model(fr.cm, "half step"))
    assert half.nstep == 2 * fr.nstep and half.duration == fr.duration


def test_piece_through_zero_names_what_ends_it():
    lib = _synthetic_library()
    assert lib.piece_through_zero(0) == pytest.approx((-10.0, 10.0, "extreme", "extreme"))
    lo, hi, c_lo, c_hi = lib.piece_through_zero(1)  # 10 s up to the jump after s = 0.5
    assert (lo, hi, c_lo, c_hi) == (pytest.approx(-10.0), pytest.approx(5.0), "extreme", "jump")
    lib.arrays["feasible"][0, SCALES < -0.3] = 0.0  # out of the limits below s = -0.3
    assert (
        lib.piece_through_zero(0)[0] == pytest.approx(-3.0)
        and lib.piece_through_zero(0)[2] == "limits"
    )


def test_library_file_round_trip_and_tampering(tmp_path):
    lib = _synthetic_library()
    path = tmp_path / "floor.npz"
    write_floor_library(path, lib)
    back = read_floor_library(path)
    assert all(np.array_equal(back.arrays[k], lib.arrays[k]) for k in MEMBERS)
    edited = FloorLibrary(dict(lib.arrays, change=lib.arrays["change"] + 1.0), lib.meta)
    write_floor_library(path, edited)
    raw = dict(np.load(path, allow_pickle=False))
    raw["change"] = lib.arrays["change"]  # an edit after writing: the hash no longer matches
    np.savez(path, **raw)
    with pytest.raises(LibraryError, match="hash"):
        read_floor_library(path)
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(LibraryError):
        read_floor_library(tmp_path / "junk.npz")


def test_variants_change_one_engine_setting_each():
    robot = cached_robot("humanoid7_foot")
    cm = build_contact_model(robot, every_body_pushes=True, timestep=1e-3)
    m = {name: variant_model(cm, name).model for name in VARIANTS}
    assert m["pyramidal"].opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    assert m["half step"].opt.timestep == pytest.approx(5e-4)
    assert np.allclose(m["mu -20%"].geom_friction[:, 0], 0.8 * cm.model.geom_friction[:, 0])
    assert np.allclose(m["soft contact"].geom_solref[:, 0], 2 * cm.model.geom_solref[:, 0])
    assert cm.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC  # the nominal model untouched


def test_the_ensemble_draws_are_seeded_and_none_is_a_validation_variant():
    """Every draw changes solref, solimp, μ and the start at once, within its ranges; the same
    seed gives the same draws; no draw is one of the one-setting validation variants."""
    robot = cached_robot("humanoid7_foot")
    cm = build_contact_model(robot, every_body_pushes=True, timestep=1e-3)
    draws, again = ensemble_draws(cm), ensemble_draws(cm)
    base = cm.model
    for (m, dq, dv), (m2, dq2, _) in zip(draws, again, strict=True):
        ref = m.model.geom_solref[:, 0] / base.geom_solref[:, 0]
        mu = m.model.geom_friction[:, 0] / base.geom_friction[:, 0]
        assert np.allclose(ref, ref[0]) and 0.5 <= ref[0] <= 2.0 and ref[0] != 1.0
        assert 0.75 <= mu[0] <= 1.25 and mu[0] != 1.0  # two settings changed: not a variant
        assert np.all((0.9 <= m.model.geom_solimp[:, 0]) & (m.model.geom_solimp[:, 0] <= 0.99))
        assert np.all(np.abs(dq[robot.passive_idx]) <= NOISE[0]) and np.any(dq != 0)
        assert np.all(np.abs(dv[robot.passive_idx]) <= NOISE[1])
        assert np.array_equal(m.model.geom_solref, m2.model.geom_solref)
        assert np.array_equal(dq, dq2)
    with pytest.raises(LibraryError, match="not one of robust, nominal"):
        evaluate_floor_library(_synthetic_library(), cm, np.zeros(6), np.zeros(6),
                               selection="best")  # fmt: skip


def test_floor_cli_bad_input_is_one_line_exit_2(tmp_path, capsys):
    assert (
        main(["safe-fall", "floor", "run", "humanoid7_foot", "--change", "2", "--friction", "0"])
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "friction" in err[0]
    assert main(["safe-fall", "floor", "run", "humanoid7", "--change", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no <collision> geometry" in err[0]
    path = tmp_path / "lib.npz"
    synthetic = _synthetic_library()  # states of humanoid7_foot's size, labelled as its
    write_floor_library(path, FloorLibrary(synthetic.arrays, {"robot": "humanoid7_foot"}))
    args = ["safe-fall", "floor", "run", "humanoid7_foot", "--change", "60", "--library", str(path)]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the floor promises [-10.00, 10.00], [36.25, 40.00] deg" in err[0]
    assert main([*args, "--no-promise"]) == 2  # the old look-up: the library's range
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "outside the floor library's measured range [-10.00, 25.00]" in err[0]


def _rewrite(path, arrays, meta_text: str, *, encrypt: bool = False) -> None:
    """Write a floor library's members as given (a forger who recomputes nothing)."""
    import io
    import zipfile

    members = {f"{k}.npy": v for k, v in arrays.items()}
    members["meta.npy"] = np.frombuffer(meta_text.encode(), np.uint8)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, a in members.items():
            b = io.BytesIO()
            np.save(b, a)
            z.writestr(name, b.getvalue())
    path.write_bytes(buf.getvalue())
    if encrypt:
        from test_hostile_inputs import _encrypted_flag

        _encrypted_flag(path)


def test_hostile_floor_libraries_are_refused_in_one_line(tmp_path):
    """Files a forger makes: encrypted members, metadata nested 50,000 deep or with NaN,
    numbers of 1e300 under a recomputed hash, arrays that do not fit together."""
    import json

    from impctl.safe_fall.floor.floor_library import _digest

    lib = _synthetic_library()
    meta = dict(lib.meta, format="impctl-floor-library-1")
    path = tmp_path / "f.npz"

    def signed(arrays, m):
        m = dict(m)
        m["sha256"] = _digest(arrays, m)
        return json.dumps(m)

    cases = {
        "encrypted": (lib.arrays, signed(lib.arrays, meta), True),
        "deep": (lib.arrays, '{"x": ' + "[" * 50_000 + "]" * 50_000 + "}", False),
        "nan": (lib.arrays, signed(lib.arrays, meta)[:-1] + ', "x": NaN}', False),
        "huge": (
            (a := dict(lib.arrays, u_plus=np.full_like(lib.arrays["u_plus"], 1e300))),
            signed(a, meta),
            False,
        ),
        "shapes": (
            (b := dict(lib.arrays, torque_scale=np.ones((2, 7)))),
            signed(b, meta),
            False,
        ),
    }
    import os

    fifo, zero = tmp_path / "fifo.npz", tmp_path / "zero.npz"
    os.mkfifo(fifo)  # reading it would block forever
    zero.symlink_to("/dev/zero")  # reading it would never end
    for special in (fifo, zero):
        with pytest.raises(LibraryError, match="not a regular file"):
            read_floor_library(special)
    for name, (arrays, text, encrypt) in cases.items():
        _rewrite(path, arrays, text, encrypt=encrypt)
        with pytest.raises(LibraryError) as info:
            read_floor_library(path)
        assert "\n" not in str(info.value), name


def test_a_floor_library_of_another_robot_is_refused(tmp_path, capsys):
    path = tmp_path / "lib.npz"
    write_floor_library(path, _synthetic_library())  # robot "synthetic"
    args = ["safe-fall", "floor", "run", "humanoid7_foot", "--change", "1", "--library", str(path)]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "built for 'synthetic'" in err[0], err


def test_floor_run_writes_all_its_outputs_or_none(tmp_path, capsys):
    """A figure that cannot be written fails the run and leaves the JSON unwritten too."""
    lib = tmp_path / "lib.npz"
    argv = ["safe-fall", "floor", "plan", "humanoid7_foot", "--states", "1", "--population", "4"]
    assert main([*argv, "--iterations", "1", "--knots", "2", "--out", str(lib)]) == 0
    out = tmp_path / "o"
    (tmp_path / "afile").write_text("x")
    bad = tmp_path / "afile" / "b.png"  # a path under a file: cannot be made
    args = ["safe-fall", "floor", "run", "humanoid7_foot", "--change", "0.1", "--library", str(lib)]
    capsys.readouterr()
    assert main([*args, "--no-refine", "--json", str(out / "a.json"), "--plot", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--plot" in err[0], err
    assert not (out / "a.json").exists() and not bad.exists()
