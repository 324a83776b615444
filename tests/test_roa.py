"""Chapter 4: the ROA supervisor (Secs. 4.3, 4.5), its scenarios and the ROA maps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import bundled_scenario_run
from impctl.impulse import impulse_line, partition
from impctl.roa.lyapunov_linear import LinearLyapunovStabilizer
from impctl.roa.supervisor import RoaSupervisor, SearchOptions, StateConstraint, search_impulse
from impctl.robot import load_robot
from impctl.runners.scenario import load_scenario

ROA_SCENARIOS = [
    "roa_pendubot_1",
    "roa_pendubot_2",
    "roa_acrobot_1",
    "roa_acrobot_2",
    "roa_rolling_acrobot_1",
    "roa_rolling_acrobot_2",
    "roa_rolling_acrobot_3",
    "roa_rolling_acrobot_4",
    "roa_cart_slope_1",
    "roa_cart_slope_2",
    "roa_ball_beam_1",
    "roa_ball_beam_2",
]


@pytest.fixture(scope="module")
def pendubot_case():
    """Pendubot of Sec. 4.4.1 with the pole-placement stabiliser and the first initial state."""
    robot = load_robot("pendubot")
    st = LinearLyapunovStabilizer(robot, [math.pi / 2, 0.0], [-0.5, -1.0, -1.2, -1.5])
    q0 = np.radians([85.0, 5.0])
    v0 = np.array([-0.45, 0.15])
    return robot, st, q0, v0


def test_search_impulse_satisfies_eq_4_12_on_the_impulse_line(pendubot_case) -> None:
    """V(q, v⁺) < V(q, v⁻), V̇(q, v⁺) < 0, v⁺ on the impulse line (4.13), best on the line."""
    robot, st, q, vm = pendubot_case
    assert st.Vdot(q, vm) > 0  # the seed's V̇0 = 2.7746 > 0: an impulse is due at t = 0
    ch = search_impulse(robot, st, q, vm)
    assert ch.feasible
    assert ch.V_plus < ch.V_minus
    assert ch.Vdot_plus < 0
    assert st.V(q, ch.v_plus) == pytest.approx(ch.V_plus)
    # on the impulse line: passive generalized momentum unchanged (Eq. 4.9)
    M = robot.mass_matrix(q)
    dp = (M @ (ch.v_plus - vm))[robot.passive_idx]
    assert np.abs(dp).max() < 1e-12
    part = partition(M, robot.passive_idx, robot.active_idx)
    _, D = impulse_line(part, vm)
    assert np.allclose(vm + D @ ch.s, ch.v_plus)
    # no admissible point of a finer sampling of the line is better by more than 1e-6
    for s in np.linspace(-20, 20, 4001):
        vp = vm + D[:, 0] * s
        if st.Vdot(q, vp) <= -1e-6:
            assert st.V(q, vp) >= ch.V_plus - 1e-6


def test_search_reports_infeasible_kick_back() -> None:
    """Remark 4.3.1: at the Rolling Acrobot's bound no impulse meets (4.14) with ḣ⁺ < 0."""
    robot = load_robot("rolling_acrobot_sim")
    st = LinearLyapunovStabilizer(robot, [0.0, math.pi], [-1.0, -1.5, -2.0, -2.5])
    eta = math.radians(15.0)
    c = StateConstraint("theta1", lambda q, v: abs(q[0]) - eta)
    q = np.array([eta, 2.9654191])
    v = np.array([0.2443303, -0.47975785])
    assert not search_impulse(robot, st, q, v, constraints=[c]).feasible
    # without the kick-back requirement an admissible impulse exists
    assert search_impulse(robot, st, q, v).feasible


def test_kick_back_segment_of_the_impulse_line() -> None:
    """Rolling case 3 at theta1 = eta1: V⁻ is not the minimum of V on the impulse line, but
    every point with V⁺ < V⁻ still moves the foot outwards (θ̇1⁺ > 0), so (4.14) fails."""
    robot = load_robot("rolling_acrobot_sim")
    st = LinearLyapunovStabilizer(robot, [0.0, math.pi], [-1.0, -1.5, -2.0, -2.5])
    q = np.array([math.radians(15.0), 2.9654191])
    vm = np.array([0.2443303, -0.47975785])
    part = partition(robot.mass_matrix(q), robot.passive_idx, robot.active_idx)
    _, D = impulse_line(part, vm)
    s = np.linspace(-2.0, 2.0, 40001)
    vp = vm[None, :] + s[:, None] * D[:, 0][None, :]
    V = np.array([st.V(q, v) for v in vp])
    Vm = st.V(q, vm)
    assert Vm == pytest.approx(0.2894, abs=1e-4)
    assert V.min() == pytest.approx(0.2871, abs=1e-4) and V.min() < Vm
    lower = vp[V < Vm]
    assert len(lower) > 100
    assert lower[:, 0].min() > 0.16  # θ̇1⁺ > 0 on the whole V⁺ < V⁻ segment
    assert D[0, 0] / D[1, 0] == pytest.approx(-0.331, abs=1e-3)


def test_rolling_case_4_count_does_not_depend_on_the_retry_interval() -> None:
    """1 impulse (seed 2) with the search repeated every 10 ms (default) or 50 ms (variant)."""
    res, checks = bundled_scenario_run("roa_rolling_acrobot_4")
    vres, _ = bundled_scenario_run("roa_rolling_acrobot_4", "retry_0_05")
    assert load_scenario("roa_rolling_acrobot_4").params["retry_interval"] == 0.01
    assert res.metrics["n_impulses"] == vres.metrics["n_impulses"] == 1
    assert res.metrics["failed_searches"] > vres.metrics["failed_searches"] > 0
    assert res.metrics["constraint_violated"] and vres.metrics["constraint_violated"]


def test_ball_beam_seed_numbers_use_velocities_in_V() -> None:  # noqa: N802
    """The seed's V0/V̇0 of Sec. 4.5.2.3 are Eq. (4.49) with P = (θ̇, ṙ), not (4.47)'s momenta."""
    want = {"roa_ball_beam_1": 1.113, "roa_ball_beam_2": 0.689}
    for name, V0 in want.items():
        res, _ = bundled_scenario_run(name)
        vres, _ = bundled_scenario_run(name, "v_with_velocities")
        assert abs(res.metrics["V0"] - V0) > 0.2 * V0  # the printed momenta: far off
        assert vres.metrics["V0"] == pytest.approx(V0, rel=2e-3)
        assert vres.metrics["n_impulses"] == 1 and vres.metrics["stabilized"]
    m1 = bundled_scenario_run("roa_ball_beam_1", "v_with_velocities")[0].metrics
    m2 = bundled_scenario_run("roa_ball_beam_2", "v_with_velocities")[0].metrics
    assert m1["Vdot0"] == pytest.approx(-2.439, abs=1e-3)
    assert m2["Vdot0"] == pytest.approx(-1.897, abs=1e-3)  # seed -1.98: not explained


def test_supervisor_is_a_hybrid_controller(pendubot_case) -> None:
    """Guards on V̇, the scheduled first check, resets are ActiveVelocityTarget."""
    from impctl.hybrid import ActiveVelocityTarget

    robot, st, q0, v0 = pendubot_case
    sup = RoaSupervisor(robot, st, divergence_level=1e4)
    names = [g.name for g in sup.guards()]
    assert names[0] == "vdot" and "check" in names and "diverged" in names
    resets = sup.on_guard("check", 1e-9, q0, v0)
    assert len(resets) == 1 and isinstance(resets[0], ActiveVelocityTarget)
    assert sup.torque(0.0, q0, v0).shape == (1,)


def test_search_options_validated() -> None:
    """Bad options raise an ImpctlError subclass."""
    from impctl.errors import ImpctlError

    with pytest.raises(ImpctlError):
        SearchOptions(max_jump=-1.0)


@pytest.fixture(scope="module")
def scenario_results():
    """Run every Chapter 4 scenario once (≈ 30 s in total)."""
    out = {}
    for name in ROA_SCENARIOS:
        out[name] = bundled_scenario_run(name)
    return out


@pytest.mark.parametrize("name", ROA_SCENARIOS)
def test_scenario_checks(name: str, scenario_results) -> None:
    """Every check passes, except the scenario file's findings, which must fail (strict)."""
    res, checks = scenario_results[name]
    assert checks, f"{name} has no [expected] checks"
    known = load_scenario(name).findings
    report = {c.metric: (c.seed, c.value, c.passed) for c in checks}
    for c in checks:
        if c.metric in known:
            assert not c.passed, f"{name}: {c.metric} now reproduces — remove the finding"
        else:
            assert c.passed, f"{name}: {c.metric} seed {c.seed} vs impctl {c.value}; {report}"
    for m in ("V0", "Vdot0", "n_impulses", "impulse_times_s", "stabilized", "baseline_stabilized"):
        assert m in res.metrics


@pytest.mark.parametrize("name", ROA_SCENARIOS)
def test_baseline_fails_where_the_seed_says(name: str, scenario_results) -> None:
    """Each case starts outside R_A: the stabiliser alone diverges or violates a constraint."""
    res, _ = scenario_results[name]
    m = res.metrics
    assert m["baseline_stabilized"] is False
    reason = m["baseline_status"]
    assert (
        "diverged" in reason
        or "violated" in reason
        or "integration failed" in reason
        or (reason == "finished" and m.get("baseline_constraint_violated") is not True)
    )


def test_every_supervised_impulse_decreases_V(scenario_results) -> None:
    """Eq. (4.12)/(4.14)/(4.32) holds at every impulse of every scenario."""
    for name, (res, _) in scenario_results.items():
        if res.metrics["n_impulses"]:
            assert res.metrics["every_impulse_decreases_V"], name


def test_rolling_acrobot_printed_d2_does_not_reproduce_V0() -> None:
    """Eq. (4.30)'s d2 = .05 gives V0 = 41.48 for the seed's 12.5; d2 = 0.5 gives 12.505."""
    x = dict(q=np.radians([25.0, 200.0]), v=np.zeros(2))
    vals = {}
    for name in ("rolling_acrobot", "rolling_acrobot_sim"):
        robot = load_robot(name)
        st = LinearLyapunovStabilizer(robot, [0.0, math.pi], [-0.5, -1.0, -1.5, -2.0])
        vals[name] = st.V(x["q"], x["v"])
    assert abs(vals["rolling_acrobot_sim"] - 12.5) / 12.5 < 0.01
    assert abs(vals["rolling_acrobot"] - 12.5) / 12.5 > 1.0


def test_ball_beam_printed_V_admits_no_decreasing_control() -> None:
    """Where ∂V/∂q̇·M⁻¹S = 0 the torque cannot affect V̇, and V̇ > 0 there (finding)."""
    from impctl.roa.ida_pbc import BallBeamIdaPbc

    robot = load_robot("ball_beam")
    st = BallBeamIdaPbc(robot)
    q = np.array([0.0118216247, 0.9009273927])  # (θ, r)
    base = np.array([0.0, 0.8972988943])  # (θ̇, ṙ)
    # find θ̇ with V̇ independent of τ: V̇ is affine in θ̇-direction torque effect b(θ̇)
    eps = 1e-6

    def b_of(th_dot: float) -> float:
        v = base + np.array([th_dot, 0.0])
        g = np.array([(st.V(q, v + eps * e) - st.V(q, v - eps * e)) / (2 * eps) for e in np.eye(2)])
        return float(g @ np.linalg.solve(robot.mass_matrix(q), robot.S[:, 0]))

    b0, b1 = b_of(0.0), b_of(1.0)
    v_star = base + np.array([-b0 / (b1 - b0), 0.0])
    vd_tau0 = st.Vdot(q, v_star)
    a0 = robot.forward_dynamics(q, v_star, np.zeros(2))
    a1 = robot.forward_dynamics(q, v_star, robot.S[:, 0] * 5.0)
    gv = np.array(
        [(st.V(q, v_star + eps * e) - st.V(q, v_star - eps * e)) / (2 * eps) for e in np.eye(2)]
    )
    assert abs(gv @ (a1 - a0)) < 1e-6  # τ has no effect on V̇ here
    assert vd_tau0 > 1e-3


def test_roa_map_local_processes() -> None:
    """A tiny slice and a tiny Monte-Carlo volume, in local processes."""
    from impctl.roa.maps import roa_slice, roa_volume
    from impctl.roa.statistics import wilson_interval

    spec = {
        "robot": "acrobot_roa",
        "params": {"q_eq": [math.pi / 2, 0.0], "poles": [-2, -3, -4, -5]},
        "t_end": 6.0,
    }
    x_base = [math.pi / 2, 0.0, 0.0, 0.0]
    sl = roa_slice(
        spec,
        x_base,
        (0, 1),
        (math.pi / 2 - 0.01, math.radians(95)),
        (0.0, math.radians(5)),
        n=(2, 2),
        workers=2,
        batch=1,
        progress=lambda d, t: None,
    )
    assert sl.baseline.shape == (2, 2)
    assert sl.baseline[0, 0] and sl.supervised[0, 0]  # near the equilibrium both converge
    # (95°, 5°) is the seed's first Acrobot case (Sec. 4.4.2.2): only with impulses
    assert sl.supervised[1, 1] and not sl.baseline[1, 1]
    vol = roa_volume(
        spec,
        [math.pi / 2 - 0.2, -0.2, 0, 0],
        [math.pi / 2 + 0.2, 0.2, 0, 0],
        n=4,
        workers=2,
        batch=2,
        progress=lambda d, t: None,
    )
    assert vol.n == 4 and 0.0 <= vol.baseline_fraction <= vol.supervised_fraction <= 1.0
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(3.8414588 / (10 + 3.8414588), rel=1e-6)


def test_roa_map_dask_local_cluster() -> None:
    """The same path through dask.distributed.Client(scheduler).map on a LocalCluster."""
    distributed = pytest.importorskip("dask.distributed")
    from impctl.roa.maps import roa_volume

    spec = {
        "robot": "acrobot_roa",
        "params": {"q_eq": [math.pi / 2, 0.0], "poles": [-2, -3, -4, -5]},
        "t_end": 4.0,
    }
    with distributed.LocalCluster(
        n_workers=1, processes=False, host="127.0.0.1", protocol="tcp://", dashboard_address=None
    ) as cluster:
        vol = roa_volume(
            spec,
            [math.pi / 2 - 0.05, 0, 0, 0],
            [math.pi / 2 + 0.05, 0, 0, 0],
            n=2,
            scheduler=cluster.scheduler_address,
            batch=1,
            progress=lambda d, t: None,
        )
    assert vol.baseline_fraction == 1.0 and vol.supervised_fraction == 1.0
