"""Safe fall (Chapter 5): flows, the library invariant (Remark 5.4.1), online step, CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from impctl.angles import wrap_angle
from impctl.cli import main
from impctl.errors import LibraryError, SidecarError, StateError, UnreachableTargetError
from impctl.hybrid import ZeroTorque
from impctl.impulse import partition
from impctl.robot import load_robot
from impctl.safe_fall.library.offline import LibrarySpec, build_library, load_library
from impctl.safe_fall.point_foot.flow import FallFlow
from impctl.safe_fall.point_foot.nominal import nominal_fall
from impctl.safe_fall.point_foot.online import SafeFallPlanner
from impctl.safe_fall.point_foot.settings import settings_for
from impctl.safe_fall.run import initial_state, run_safe_fall
from impctl.simulate import simulate


@pytest.fixture(scope="module")
def robot():
    return load_robot("humanoid7")


@pytest.fixture(scope="module")
def state(robot):
    return initial_state(robot)


@pytest.fixture(scope="module")
def nominal(robot, state):
    return nominal_fall(robot, *state, 20.0)


@pytest.fixture(scope="module")
def small_library(robot, nominal):
    spec = LibrarySpec(
        math.degrees(nominal.psi_target),
        8,
        4,
        tuple(nominal.q_E),
        tuple(nominal.v_E),
        tuple(nominal.v_C_active),
        seed=3,
    )
    return build_library(robot, spec, workers=1)


def test_initial_state_matches_eq_5_18(robot, state):
    q, v = state
    np.testing.assert_allclose(np.degrees(q), [90, 10, 0, -10, 0, 0], atol=1e-12)
    np.testing.assert_allclose(np.degrees(v), [0, 5, 0, 0, 0, 0], atol=1e-12)
    phi, psi = robot.lean_line_angles(q)
    assert math.degrees(phi) == pytest.approx(6.8668, abs=1e-3)
    assert psi == pytest.approx(0.0, abs=1e-12)


def test_free_fall_flow_matches_simulator(robot, state):
    """FallFlow (the library's hot loop) and simulate() agree on the fall to phi_A."""
    flow = FallFlow(robot, rtol=1e-11)
    a = flow.to_phi(*state, math.radians(30.0))
    from impctl.hybrid import Guard

    g = Guard("phi", lambda t, q, v: flow.phi(q) - math.radians(30.0), 1)
    tr = simulate(robot, ZeroTorque(3, [g]), *state, 5.0, rtol=1e-12, atol=1e-12)
    assert tr.t[-1] == pytest.approx(a.dt, abs=1e-6)
    np.testing.assert_allclose(tr.q[-1], a.q, atol=1e-6)
    np.testing.assert_allclose(tr.v[-1], a.v, atol=1e-5)


def test_locked_flow_backward_then_forward(robot, state):
    flow = FallFlow(robot, rtol=1e-11)
    a = flow.to_phi(*state, math.radians(30.0))
    v = a.v.copy()
    v[robot.active_idx] = 0.0
    e = flow.to_phi(a.q, v, math.radians(90.0), locked=True)
    assert np.all(e.v[robot.active_idx] == 0.0)
    np.testing.assert_allclose(e.q[robot.active_idx], a.q[robot.active_idx])
    back = flow.to_phi(e.q, e.v, math.radians(30.0), locked=True, backward=True)
    np.testing.assert_allclose(back.q, a.q, atol=1e-7)
    np.testing.assert_allclose(back.v[robot.passive_idx], v[robot.passive_idx], atol=1e-6)


def test_library_states_land_on_target(robot, small_library):
    """Remark 5.4.1: every state at B falls (free to C, brake, locked) onto psi*."""
    assert len(small_library) > 0
    planner = SafeFallPlanner(robot)
    for i in range(min(6, len(small_library))):
        shot = planner.shoot(small_library.qB[i], small_library.vB[i])
        assert shot.ok
        assert abs(wrap_angle(shot.psi_E - small_library.target_psi)) < 1e-5
        assert math.degrees(planner.flow.phi(small_library.qB[i])) == pytest.approx(30.0, abs=1e-6)


def test_braking_relation_5_14(robot, small_library):
    """v_p,C = v_p,D − M̂₁⁻¹M̂₂ θ̇_C reverses into braking: braking C gives v_a = 0."""
    planner = SafeFallPlanner(robot)
    shot = planner.shoot(small_library.qB[0], small_library.vB[0])
    part = partition(robot.mass_matrix(shot.q_C), robot.passive_idx, robot.active_idx)
    np.testing.assert_allclose(part.M[robot.passive_idx] @ (shot.v_D - shot.v_C), 0, atol=1e-10)
    np.testing.assert_allclose(shot.v_D[robot.active_idx], 0.0)


def test_library_roundtrip_and_refusals(robot, small_library, tmp_path):
    p = small_library.save(tmp_path / "lib.npz")
    lib = load_library(p, robot)
    np.testing.assert_array_equal(lib.qB, small_library.qB)
    assert lib.meta["robot_hash"] == robot.description_hash()
    # another description (knee locked elsewhere) is refused
    other = robot.locked_robot({"knee": 0.1})
    with pytest.raises(LibraryError, match="another description"):
        load_library(p, other)
    with pytest.raises(LibraryError, match="target_psi_deg"):
        load_library(p, robot, expect={"target_psi_deg": 5.0})
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(LibraryError, match="not an impctl"):
        load_library(bad, robot)
    empty = type(small_library)(
        **{
            k: getattr(small_library, k)[:0] for k in ("qB", "vB", "qE", "vE", "vC", "index", "tBE")
        },
        meta=dict(small_library.meta),
    )
    pe = empty.save(tmp_path / "empty.npz")
    with pytest.raises(LibraryError, match="empty"):
        load_library(pe, robot)


def test_library_is_reproducible_with_two_processes(robot, nominal, small_library):
    spec = LibrarySpec(
        math.degrees(nominal.psi_target),
        8,
        4,
        tuple(nominal.q_E),
        tuple(nominal.v_E),
        tuple(nominal.v_C_active),
        seed=3,
    )
    lib2 = build_library(robot, spec, workers=2, chunk=3)
    np.testing.assert_array_equal(lib2.index, small_library.index)
    np.testing.assert_allclose(lib2.qB, small_library.qB, rtol=0, atol=0)


def test_library_on_dask_localcluster_equals_local(robot, nominal, small_library):
    distributed = pytest.importorskip("dask.distributed")
    spec = LibrarySpec(
        math.degrees(nominal.psi_target),
        8,
        4,
        tuple(nominal.q_E),
        tuple(nominal.v_E),
        tuple(nominal.v_C_active),
        seed=3,
    )
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        lib = build_library(robot, spec, scheduler=cluster.scheduler_address, chunk=3)
    np.testing.assert_array_equal(lib.index, small_library.index)
    np.testing.assert_array_equal(lib.qB, small_library.qB)
    np.testing.assert_array_equal(lib.vB, small_library.vB)


def test_decision_keeps_passive_momentum(robot, state, small_library):
    planner = SafeFallPlanner(robot, small_library, lookup="nearest")
    a = planner.flow.to_phi(*state, planner.phi_A)
    d = planner.decide(a.q, a.v)
    M = robot.mass_matrix(a.q)
    np.testing.assert_allclose(M[robot.passive_idx] @ (d.v_plus - a.v), 0.0, atol=1e-9)
    # M̂₂ has full rank here, so Eq. (5.12) reaches the library's passive velocities exactly
    np.testing.assert_allclose(
        d.v_plus[robot.passive_idx], small_library.vB[d.library_index][robot.passive_idx], atol=1e-9
    )
    assert d.residual < 1e-9


@pytest.mark.parametrize("change", [20.0, -10.0])
def test_two_impulse_sets_reach_the_change(robot, state, change):
    run = run_safe_fall(robot, *state, change_deg=change, samples=(8, 4), cache=False)
    m = run.metrics
    assert abs(m["error_deg"]) < 1.0
    assert abs(m["baseline_change_deg"]) < 1e-6  # the seed's one-brake baseline: no change
    labels = [e.label for e in run.controlled.events]
    assert labels == ["first set", "braking set"]
    # active joints are at rest after the braking set and stay locked to the floor
    assert np.max(np.abs(run.controlled.v[-1][robot.active_idx])) < 1e-6


def test_high_gain_realisation_close_to_ideal(robot, state):
    ideal = run_safe_fall(robot, *state, change_deg=20.0, samples=(8, 4), cache=False)
    hg = run_safe_fall(
        robot,
        *state,
        change_deg=20.0,
        samples=(8, 4),
        cache=False,
        realisation="high-gain",
        gain=1e5,
    )
    assert hg.metrics["impulses"][0]["kind"] == "high-gain"
    assert hg.metrics["impulses"][0]["peak_torque_Nm"] > 0
    assert abs(hg.metrics["psi_final_deg"] - ideal.metrics["psi_final_deg"]) < 2.0


def test_settings_need_a_contact_frame():
    with pytest.raises(SidecarError, match="contact frame"):
        settings_for(load_robot("acrobot"))


def test_bad_change_and_state(robot, state):
    with pytest.raises(UnreachableTargetError):
        run_safe_fall(robot, *state, change_deg=200.0, samples=(8, 4), cache=False)
    with pytest.raises(StateError):
        initial_state(robot, [float("nan")] * 6, [0.0] * 6)
    with pytest.raises(StateError):
        initial_state(robot, [0.0] * 5, [0.0] * 6)


# ------------------------------------------------------------------------------ CLI
def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("impctl: ")
    assert "\n" not in err and "Traceback" not in err
    return err


def test_cli_bad_inputs(tmp_path, capsys):
    assert main(["safe-fall", "run", "humanoid7", "--change", "200"]) == 2
    assert "(-180, 180]" in _one_line_error(capsys)
    nan = tmp_path / "nan.json"
    nan.write_text(
        json.dumps({"q_deg": [float("nan")] * 6, "v_deg_s": [0] * 6}).replace("NaN", "NaN")
    )
    assert main(["safe-fall", "run", "humanoid7", "--change", "20", "--state", str(nan)]) == 2
    assert "NaN" in _one_line_error(capsys)
    assert main(["safe-fall", "run", "acrobot", "--change", "20"]) == 2
    assert "contact frame" in _one_line_error(capsys)
    stale = tmp_path / "stale.npz"
    stale.write_bytes(b"garbage")
    out = tmp_path / "m.json"
    assert main(["safe-fall", "run", "humanoid7", "--library", str(stale), "--json", str(out)]) == 2
    assert "not an impctl" in _one_line_error(capsys)
    assert not out.exists()  # no half-written file
    assert main(["safe-fall", "run", "humanoid7", "--library", str(tmp_path / "none.npz")]) == 2
    assert "not found" in _one_line_error(capsys)


def test_cli_plan_and_run_with_library(tmp_path, capsys):
    lib = tmp_path / "lib.npz"
    assert (
        main(
            [
                "safe-fall",
                "plan",
                "humanoid7",
                "--change",
                "20",
                "--out",
                str(lib),
                "--samples",
                "8x4",
                "--workers",
                "1",
            ]
        )
        == 0
    )
    assert lib.is_file()
    out = tmp_path / "m.json"
    png = tmp_path / "f.png"
    assert (
        main(
            [
                "safe-fall",
                "run",
                "humanoid7",
                "--library",
                str(lib),
                "--json",
                str(out),
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    m = json.loads(out.read_text())
    for key in (
        "psi_default_deg",
        "psi_final_deg",
        "change_deg",
        "error_deg",
        "impulses",
        "max_active_velocity_jump",
        "online_decision_us",
        "online_decision_warm_us",
    ):
        assert key in m
    assert abs(m["error_deg"]) < 1.0
    # the first call runs on cold caches; the repeats time the same decision again
    assert 0.0 < m["online_decision_warm_us"] < 10 * m["online_decision_us"]
    assert png.stat().st_size > 10_000
    assert not list(Path(tmp_path).glob(".*"))  # no temporary files left
