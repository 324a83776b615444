"""The seed's online step (Step B.1–B.2) under test, without the shooting correction.

Every check here is computed independently of :mod:`impctl.safe_fall.point_foot.online`: the
distances by
a brute-force scan written from Eq. (5.15), the locked-equivalent velocity from its definition
(the passive velocity left after an ideal impulse brakes every active joint, Eq. 5.11 with
θ̇_a⁺ = 0), the first impulse set from Eq. (5.12).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from impctl.angles import wrap_angle
from impctl.errors import LibraryError
from impctl.impulse import jump_from_active_velocities, partition
from impctl.robot import load_robot
from impctl.safe_fall.library.offline import Library
from impctl.safe_fall.point_foot.nominal import default_fall_direction
from impctl.safe_fall.point_foot.online import SafeFallPlanner
from impctl.safe_fall.run import initial_state, range_library, run_safe_fall

TAU = 0.05  # [s] velocity weight of the planner's default distance


@pytest.fixture(scope="module")
def robot():
    return load_robot("humanoid7")


@pytest.fixture(scope="module")
def state_A(robot):
    planner = SafeFallPlanner(robot)
    a = planner.flow.to_phi(*initial_state(robot), planner.phi_A)
    return a.q, a.v


def _synthetic_library(robot, q, v, n: int, seed: int) -> Library:
    """States scattered around (q, v): the look-up only reads qB and vB."""
    rng = np.random.default_rng(seed)
    nv = robot.nv
    qB = q + 0.05 * rng.standard_normal((n, nv))
    vB = v + 2.0 * rng.standard_normal((n, nv))
    z = np.zeros((n, nv))
    return Library(
        qB, vB, z, z, z[:, : robot.na], np.arange(n), np.zeros(n), {"target_psi_deg": 0.0}
    )


def _u_p_by_definition(robot, q, v):
    """Passive velocity after an ideal impulse that brakes every active joint (Eq. 5.11)."""
    part = partition(robot.mass_matrix(q), robot.passive_idx, robot.active_idx)
    return jump_from_active_velocities(part, v, np.zeros(robot.na))[robot.passive_idx]


def _brute_force(robot, lib, q, v, metric):
    if metric == "seed":  # Eq. (5.15): s_i = ||W (Q_A - Q_B,i)||, W = diag(1, tau)
        dq = lib.qB - q
        dv = lib.vB - v
    else:  # the same norm on the impulse invariants (q, u_p)
        dq = lib.qB - q
        u = _u_p_by_definition(robot, q, v)
        uB = np.array([_u_p_by_definition(robot, a, b) for a, b in zip(lib.qB, lib.vB)])
        dv = uB - u
    return np.sqrt((dq**2).sum(axis=1) + TAU**2 * (dv**2).sum(axis=1))


def _queries(robot, q, v, n, seed):
    rng = np.random.default_rng(seed)
    return [
        (q + 0.05 * rng.standard_normal(robot.nv), v + 2.0 * rng.standard_normal(robot.nv))
        for _ in range(n)
    ]


@pytest.mark.parametrize("metric", ["seed", "invariant"])
def test_nearest_state_is_the_brute_force_minimum(robot, state_A, metric):
    """Exact look-up = argmin of the brute-force scan; reported distance = that row's."""
    lib = _synthetic_library(robot, *state_A, 300, seed=1)
    exact = SafeFallPlanner(
        robot, lib, metric=metric, approx_eps=0.0, velocity_scale=TAU, lookup="nearest"
    )
    approx = SafeFallPlanner(robot, lib, metric=metric, velocity_scale=TAU, lookup="nearest")
    angle_only_differs = 0
    for q, v in _queries(robot, *state_A, 40, seed=2):
        s = _brute_force(robot, lib, q, v, metric)
        d = exact.decide(q, v)
        assert d.library_index == int(np.argmin(s))
        assert d.distance == pytest.approx(float(s.min()), rel=1e-9)
        # the approximate tree returns a row within (1 + eps) of the nearest, and its distance
        da = approx.decide(q, v)
        assert da.distance == pytest.approx(float(s[da.library_index]), rel=1e-9)
        assert s[da.library_index] <= (1.0 + approx.approx_eps) * s.min() * (1 + 1e-12)
        angle_only_differs += int(np.argmin(((lib.qB - q) ** 2).sum(axis=1)) != np.argmin(s))
    # the velocities matter for these queries: a metric without them picks other rows
    assert angle_only_differs >= 10


def test_locked_equivalent_velocity_is_its_definition(robot, state_A):
    planner = SafeFallPlanner(robot)
    for q, v in _queries(robot, *state_A, 10, seed=3):
        np.testing.assert_allclose(
            planner.locked_equivalent_velocity(q, v), _u_p_by_definition(robot, q, v), atol=1e-12
        )


@settings(max_examples=25, deadline=None)
@given(
    dv=st.lists(st.floats(-20.0, 20.0), min_size=3, max_size=3),
    seed=st.integers(0, 2**16),
)
def test_locked_equivalent_velocity_is_impulse_invariant(robot, state_A, dv, seed):
    """Any active impulse (Eq. 5.11) leaves u_p and so the invariant key unchanged."""
    planner = SafeFallPlanner(robot)
    q, v = _queries(robot, *state_A, 1, seed)[0]
    part = partition(robot.mass_matrix(q), robot.passive_idx, robot.active_idx)
    v_plus = jump_from_active_velocities(part, v, v[robot.active_idx] + np.asarray(dv))
    u0 = planner.locked_equivalent_velocity(q, v)
    np.testing.assert_allclose(planner.locked_equivalent_velocity(q, v_plus), u0, atol=1e-9)
    np.testing.assert_allclose(planner.key(q, v_plus), planner.key(q, v), atol=1e-9)


@pytest.mark.parametrize("metric", ["seed", "invariant"])
def test_first_impulse_set_reaches_the_chosen_row(robot, state_A, metric):
    """Eq. (5.16): after the set, the passive velocities are the chosen row's, momentum kept."""
    lib = _synthetic_library(robot, *state_A, 50, seed=4)
    planner = SafeFallPlanner(robot, lib, metric=metric, approx_eps=0.0, lookup="nearest")
    p = robot.passive_idx
    for q, v in _queries(robot, *state_A, 5, seed=5):
        d = planner.decide(q, v)
        M = robot.mass_matrix(q)
        np.testing.assert_allclose(M[p] @ (d.v_plus - v), 0.0, atol=1e-9)
        np.testing.assert_allclose(d.v_plus[p], lib.vB[d.library_index][p], atol=1e-9)
        assert math.isclose(d.residual, 0.0, abs_tol=1e-9)


# ------------------------------------------------ impctl's tangent-plane look-up, range libraries


@pytest.fixture(scope="module")
def seed_state(robot):
    return initial_state(robot)


@pytest.fixture(scope="module")
def range_lib(robot, seed_state):
    return range_library(
        robot, *seed_state, -10.0, 10.0, step_deg=10.0, samples=(32, 16), workers=1
    )


def test_range_library_coverage_and_refusals(robot, range_lib):
    cov = range_lib.meta["coverage"]
    assert [c["change_deg"] for c in cov] == [-10.0, 0.0, 10.0]
    assert all(c["states"] > 0 for c in cov) and sum(c["states"] for c in cov) == len(range_lib)
    assert range_lib.is_range and len(np.unique(range_lib.psiE)) == 3
    planner = SafeFallPlanner(robot, range_lib)
    lo, hi = planner.psi_range
    assert math.degrees(hi - lo) == pytest.approx(20.0, abs=1e-6)
    with pytest.raises(LibraryError, match="outside the directions"):
        planner.request(hi + math.radians(1.0))
    with pytest.raises(LibraryError, match="give the request"):
        planner.request(None)


@pytest.mark.parametrize("change", [-10.0, -4.0, 3.0, 10.0])
def test_planes_land_within_a_degree_without_correction(robot, seed_state, range_lib, change):
    """Issue's bar for the look-up alone: < 1 deg; the seed's nearest step is reported too."""
    psi_def, qA, vA = default_fall_direction(robot, *seed_state)
    target = wrap_angle(psi_def + math.radians(change))
    planes = SafeFallPlanner(robot, range_lib)
    d = planes.decide(qA, vA, target)
    # exact on the passive momentum (Eq. 5.11), q untouched
    M = robot.mass_matrix(qA)
    np.testing.assert_allclose(M[robot.passive_idx] @ (d.v_plus - vA), 0.0, atol=1e-10)
    shot = planes.shoot(qA, d.v_plus)
    assert shot.ok
    assert abs(math.degrees(wrap_angle(shot.psi_E - target))) < 1.0


def test_no_refine_known_cases(robot, seed_state):
    """--no-refine of the seed's state: the simulated fall is the library's answer, pinned.

    Values measured with 32x8-state libraries; the simulated controlled fall must land where
    the planner's own shot says (the look-up's answer, nothing corrected).
    """
    got = {}
    for change in (20.0, -12.0):
        for lookup in ("nearest", "planes"):
            m = run_safe_fall(
                robot,
                *seed_state,
                change_deg=change,
                refine=False,
                lookup=lookup,
                samples=(32, 8),
                cache=False,
                workers=1,
            ).metrics
            assert m["change_deg"] == pytest.approx(m["library_only_change_deg"], abs=1e-5)
            got[change, lookup] = m["change_deg"]
            got[change, "seed"] = m["seed_metric_change_deg"]
    want = {
        (20.0, "nearest"): 25.676,
        (-12.0, "nearest"): -11.307,
        (20.0, "planes"): 19.489,
        (-12.0, "planes"): -11.475,
        (20.0, "seed"): 22.414,
        (-12.0, "seed"): -20.002,
    }
    for k, v in want.items():
        assert got[k] == pytest.approx(v, abs=0.02), (k, got[k])


def test_cli_plan_range_and_run_at_decision_time(tmp_path, capsys):
    from impctl.cli import main

    lib = tmp_path / "range.npz"
    args = ["safe-fall", "plan", "humanoid7", "--range", "-10", "10", "--step", "10"]
    assert main([*args, "--samples", "16x8", "--workers", "1", "--out", str(lib)]) == 0
    out = capsys.readouterr().out
    assert "3 of 3 built" in out and "change  +10.00 deg" in out
    js = tmp_path / "m.json"
    run = ["safe-fall", "run", "humanoid7", "--library", str(lib), "--no-refine"]
    assert main([*run, "--change", "4", "--json", str(js)]) == 0
    capsys.readouterr()
    m = json.loads(js.read_text())
    assert m["desired_change_deg"] == 4.0 and m["library_only_lookup"] == "planes"
    assert m["change_deg"] == pytest.approx(m["library_only_change_deg"], abs=1e-5)
    assert main(run) == 2  # a range library needs the request
    assert "give the change" in capsys.readouterr().err
    assert main([*run, "--change", "25"]) == 2  # outside what it covers
    err = capsys.readouterr().err.strip()
    assert "outside the directions the library covers" in err and "\n" not in err
