"""The two simulations of Sec. 6.5 run through their scenario files and report their checks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import bundled_scenario_run
from impctl.runners.scenario import load_scenario

DEG = np.pi / 180


@pytest.fixture(scope="module")
def results():
    out = {}
    for name in ("swb_push_recovery_1", "swb_push_recovery_2"):
        sc = load_scenario(name)
        res, checks = bundled_scenario_run(name)
        out[name] = (sc, res, {c.metric: c for c in checks})
    return out


@pytest.mark.parametrize("name", ["swb_push_recovery_1", "swb_push_recovery_2"])
def test_scenario_runs_and_reports_every_check(results, name, tmp_path):
    sc, res, checks = results[name]
    assert set(checks) == set(sc.expected)
    assert all(c.value is not None for c in checks.values())
    json.dumps(res.metrics)  # JSON-able
    m = res.metrics
    assert m["status"] == "finished"
    assert m["disturbance_times_s"] == [0.0] + [d["t"] for d in sc.params["disturbances"]]
    assert len(m["swing_leg_braking_impulses"]) == m["steps_negative"] + m["steps_positive"]
    # every braking impulse is a pure actuator impulse (I1 = 0) at the stance bound
    for imp in m["swing_leg_braking_impulses"]:
        assert abs(abs(imp["theta_deg"]) - 11.25) < 1e-5
    png = tmp_path / f"{name}.png"
    res.plot(png)
    assert png.stat().st_size > 10_000


def test_sim1_walks_both_ways_and_is_stabilised(results):
    _, res, checks = results["swb_push_recovery_1"]
    m = res.metrics
    assert checks["steps_negative"].passed and checks["steps_positive"].passed
    # negative steps before the second disturbance, positive ones right after it (Sec. 6.5);
    # with the outer leg first one more negative step follows at 5.4 s, before the hand-over
    steps = list(zip(m["step_times_s"], m["step_directions"]))
    assert all(d == -1 for t, d in steps if t < 2.0)
    after = [d for t, d in steps if t >= 2.0]
    assert after[:3] == [1, 1, 1]
    assert checks["stabilized"].passed and checks["c4_held"].passed


def test_sim2_walks_forward_without_torso_impulses(results):
    _, res, checks = results["swb_push_recovery_2"]
    for metric in (
        "steps_negative",
        "steps_positive",
        "torso_braking_count",
        "all_steps_at_positive_bound",
        "c4_held",
        "stabilized",
    ):
        assert checks[metric].passed, checks[metric]


@pytest.mark.parametrize("name", ["swb_push_recovery_1", "swb_push_recovery_2"])
def test_linear_controller_time_depends_on_the_leg_in_stance_first(results, name):
    """Outer leg first (the default) reproduces 6.04 s / 12.3 s; the inner leg first does not."""
    sc, res, checks = results[name]
    assert sc.params["start_robot"] == "swb_ch6_swapped"
    assert checks["linear_controller_time_s"].passed
    alt = res.metrics["linear_controller_time_s_alternative_start"]
    assert res.metrics["alternative_start_robot"] == "swb_ch6"
    assert alt < 0.95 * checks["linear_controller_time_s"].seed
    assert not checks["linear_controller_time_s_alternative_start"].passed
    # the variant inner_leg_first is the same run with the roles swapped
    vres, _ = bundled_scenario_run(name, "inner_leg_first")
    assert vres.metrics["linear_controller_time_s"] == pytest.approx(alt, rel=1e-9)


def test_sim1_torso_bounds_depend_on_the_gains(results):
    """K_p = 100, K_d = 20: the torso stays inside gamma = 10 deg (no torso impulse); with
    K_p = 49, K_d = 14 it reaches both bounds as Sec. 6.5 says, but the hand-over is early."""
    sc, res, checks = results["swb_push_recovery_1"]
    m = res.metrics
    assert m["max_abs_alpha_deg"] < sc.params["gamma_deg"]
    assert m["torso_braking_count"] == 0
    assert not checks["torso_lower_bound_after_first_disturbance"].passed
    vres, vchecks = bundled_scenario_run("swb_push_recovery_1", "torso_gains_49_14")
    vc = {c.metric: c for c in vchecks}
    assert vc["torso_lower_bound_after_first_disturbance"].passed
    assert vc["torso_upper_bound_after_second_disturbance"].passed
    assert vres.metrics["torso_braking_count"] >= 2
    assert vres.metrics["max_abs_alpha_deg"] == pytest.approx(sc.params["gamma_deg"], abs=1e-6)
    assert not vc["linear_controller_time_s"].passed


@pytest.mark.parametrize("name", ["swb_push_recovery_1", "swb_push_recovery_2"])
def test_c3_is_broken_just_after_a_disturbance(results, name):
    """Step 2(b) interchanges at theta = beta/2 whatever psi is: C3 (6.30) breaks right after a
    disturbance, when psi + 2 theta < 0 (the seed's figures keep C3)."""
    sc, res, checks = results[name]
    m = res.metrics
    t = m["c3_first_violation_s"]
    assert t is not None and not checks["c3_held"].passed
    since = [t - d for d in m["disturbance_times_s"] if d <= t]
    assert 0.0 < min(since) < 0.5
    assert m["max_abs_theta_deg"] > 11.25  # |theta| exceeded beta/2 = 11.25 deg


def test_disturbances_are_velocity_jumps_at_their_instants(results):
    _, res, _ = results["swb_push_recovery_2"]
    # the runner's trajectory is not in the metrics: re-run the controller through the runner API
    from impctl.swb.push_recovery import simulate_push_recovery

    sc = load_scenario("swb_push_recovery_2")
    run = simulate_push_recovery(sc.params)
    dist = [e for e in run.traj.events if e.kind == "disturbance"]
    assert [e.t for e in dist] == pytest.approx([2.0, 4.0, 6.0, 8.0], abs=1e-9)
    for e in dist:
        assert np.allclose(e.v_plus, [-0.5, 6.0, -2.0])  # Eq. (6.34), read as post-jump values
    assert res.metrics["linear_controller_time_s"] == pytest.approx(
        run.controller.record.linear_times[-1]
    )


def test_torso_braking_in_the_phase_machine():
    """With softer gains (ω = 7 rad/s) the torso reaches ±γ in sim 1 and is braked (6.29)."""
    from impctl.runners.swb import _metrics
    from impctl.swb.push_recovery import simulate_push_recovery

    sc = load_scenario("swb_push_recovery_1")
    params = dict(sc.params, kp=[49.0, 49.0], kd=[14.0, 14.0], t_end=7.0)
    run = simulate_push_recovery(params)
    brakes = run.traj.events_labelled("torso_braking")
    assert len(brakes) >= 2
    gamma = 10 * DEG
    for e in brakes:
        alpha = e.q[0] + e.q[1] - np.pi
        assert abs(abs(alpha) - gamma) < 1e-7
        vp = e.v_plus
        assert vp[0] + vp[1] == pytest.approx(0.0, abs=1e-9)  # α̇⁺ = 0
        assert vp[2] == pytest.approx(-2 * vp[0], abs=1e-9)  # ψ̇⁺ = −2θ̇⁺
        assert abs(e.impulse[0]) < 1e-9  # a pure actuator impulse (Eq. 6.25) ...
        M = run.robots[_robot_at(run, e.t)].mass_matrix_seed(e.q)
        assert M[0] @ vp == pytest.approx(M[0] @ e.v_minus, rel=1e-9, abs=1e-9)  # ... M̂₁ q̇ kept
    m = _metrics(run)
    assert m["c4_held"]
    assert m["torso_braking_bounds"][:2] == ["lower", "upper"]


def _robot_at(run, t):
    """Name of the robot in stance at time t (before any reset at t)."""
    i = int(np.searchsorted(run.traj.t, t))
    return run.traj.robot[max(i - 1, 0)]


def test_hip_is_continuous_across_leg_interchanges():
    from impctl.swb.push_recovery import simulate_push_recovery

    sc = load_scenario("swb_push_recovery_1")
    run = simulate_push_recovery(dict(sc.params, t_end=3.0))
    x = run.hip_positions()
    jumps = np.abs(np.diff(x))[np.diff(run.traj.t) == 0.0]  # resets happen at one instant
    assert jumps.size >= 5 and jumps.max() < 1e-12
    # walking in the negative theta direction moves the hip towards +x (x_hip = -R theta)
    i2 = int(np.searchsorted(run.traj.t, 2.0))
    assert x[i2] > x[0] + 0.2


def test_controller_refuses_high_gain_impulses():
    from impctl.errors import SimulationError
    from impctl.simulate import simulate
    from impctl.swb.push_recovery import simulate_push_recovery

    sc = load_scenario("swb_push_recovery_1")
    run = simulate_push_recovery(dict(sc.params, t_end=0.01))
    ctrl = run.controller
    robot = run.robots["swb_ch6"]
    q0, v0 = np.asarray(sc.params["q0"]), np.asarray(sc.params["v0"])
    with pytest.raises(SimulationError, match="ideal"):
        simulate(
            robot,
            type(ctrl)(
                run.robots,
                "swb_ch6",
                beta=run.beta,
                alpha_mag=5 * DEG,
                gamma=run.gamma,
                gains=ctrl.gains,
                lqr=run.lqr,
            ),
            q0,
            v0,
            1.0,
            impulses="high-gain",
            gain=1e3,
        )
