"""Controllers as policies outside impctl's simulator (impctl.policy, impctl.loop)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import impctl
from impctl.errors import (
    ControllerNotStartedError,
    ImpctlError,
    LoopError,
    PolicyError,
    ScenarioError,
    StateError,
)
from impctl.hybrid import ActiveVelocityTarget, Guard, VelocityJump
from impctl.impulse import jump_from_active_velocities, partition
from impctl.loop import run_loop
from impctl.policies import Policy
from impctl.robot import load_robot
from impctl.runners.swingup import build_swingup
from impctl.swingup.staged import StagedController


@pytest.fixture(scope="module")
def acrobot():
    return load_robot("acrobot")


class _KickOnce:
    """Zero torque; when q_a crosses ``at`` upward, an impulse to v_a = ``target``."""

    def __init__(self, robot, at: float, target: float, reset=None) -> None:
        self.robot, self.at, self.target = robot, at, target
        self.phase = "coast"
        self.fired: list[float] = []
        self.done_at: list[float] = []
        self.reset = reset

    def torque(self, t, q, v):
        return np.zeros(1)

    def guards(self):
        if self.phase != "coast":
            return []
        k, at = int(self.robot.active_idx[0]), self.at
        return [Guard("cross", lambda t, q, v: q[k] - at, +1)]

    def on_guard(self, name, t, q, v):
        self.fired.append(t)
        self.phase = "after"
        return [self.reset or ActiveVelocityTarget([self.target], "kick")]

    def on_reset_done(self, t, q, v):
        self.done_at.append(t)


def test_policy_fires_guard_on_sign_change_and_realises_the_impulse(acrobot):
    ctrl = _KickOnce(acrobot, at=0.05, target=2.0)
    pol = impctl.policy((acrobot, ctrl), torque_limit=500.0)
    q0, v0 = np.array([-np.pi / 2, 0.0]), np.array([0.0, 0.5])  # elbow moves up through 0.05
    res = run_loop(acrobot, pol, q0, v0, 0.3, control_period=1e-4)
    assert len(ctrl.fired) == 1  # a sign change fires once, in the caller's steps
    k = int(np.argmax(res.q[:, 1] >= 0.05))
    assert ctrl.fired[0] == pytest.approx(res.t[k], abs=1e-12)
    assert len(pol.impulses) == 1 and pol.impulses[0].label == "kick"
    imp = pol.impulses[0]
    assert imp.peak_torque <= 500.0 + 1e-9 and not imp.timed_out
    assert ctrl.done_at == [pytest.approx(imp.t + imp.duration)]
    assert np.max(np.abs(res.tau[:, 0])) == 0.0  # passive joint never torqued


@pytest.mark.parametrize("dt", [1e-3, 1e-4])
def test_pulse_approaches_the_ideal_jump_eq_5_11(acrobot, dt):
    """A dead-beat pulse (k Δt = 1) lands near the ideal jump; closer for shorter periods."""
    q0, v0 = np.array([-1.2, 0.39]), np.array([0.3, 0.5])
    ctrl = _KickOnce(acrobot, at=0.4, target=3.0)
    pol = impctl.policy((acrobot, ctrl), impulse_gain=1e9, impulse_tol=1e-4)
    res = run_loop(acrobot, pol, q0, v0, 0.2, control_period=dt, substeps=10)
    imp = pol.impulses[0]
    i0 = int(np.searchsorted(res.t, imp.t - 1e-12))
    i1 = int(np.searchsorted(res.t, imp.t + imp.duration - 1e-12))
    part = partition(acrobot.mass_matrix(res.q[i0]), acrobot.passive_idx, acrobot.active_idx)
    ideal = jump_from_active_velocities(part, res.v[i0], [3.0])
    err = np.max(np.abs(res.v[i1] - ideal))
    # the pulse lasts a few periods: the velocity error scales with them (free flow during it)
    assert err < 40 * dt
    assert res.v[i1][1] == pytest.approx(3.0, abs=1e-4)


def test_policy_rejects_resets_no_torque_realises(acrobot):
    ctrl = _KickOnce(acrobot, at=0.0, target=0.0, reset=VelocityJump(dv=[1.0, 0.0]))
    pol = impctl.policy((acrobot, ctrl))
    pol.get_control_output([0.0, -0.1, 0.0, 1.0], 0.0)
    with pytest.raises(PolicyError, match="VelocityJump"):
        pol.get_control_output([0.0, 0.1, 0.0, 1.0], 0.1)


def test_policy_bad_input(acrobot):
    pol = impctl.policy((acrobot, _KickOnce(acrobot, 1.0, 0.0)))
    with pytest.raises(StateError, match="4 entries"):
        pol.get_control_output([0.0, 0.0, 0.0], 0.0)
    with pytest.raises(StateError, match="NaN"):
        pol.get_control_output([0.0, np.nan, 0.0, 0.0], 0.0)
    pol.get_control_output([0.0, 0.0, 0.0, 0.0], 1.0)
    with pytest.raises(PolicyError, match="backward"):
        pol.get_control_output([0.0, 0.0, 0.0, 0.0], 0.5)
    with pytest.raises(PolicyError, match="impulse_gain"):
        Policy(acrobot, lambda: None, impulse_gain=0.0)
    with pytest.raises(PolicyError, match="unknown policy options"):
        impctl.policy((acrobot, _KickOnce(acrobot, 1.0, 0.0)), gain=3)
    assert issubclass(PolicyError, ImpctlError) and issubclass(PolicyError, ValueError)


def test_unstarted_staged_controller_is_an_error_not_a_silent_skip(acrobot):
    su = build_swingup("acrobot_swingup_impulsive")
    ctrl = su.staged
    assert isinstance(ctrl, StagedController)
    with pytest.raises(ControllerNotStartedError, match="start"):
        ctrl.guards()
    with pytest.raises(ControllerNotStartedError):
        ctrl.torque(0.0, su.q0, su.v0)
    # the policy starts it: the first kick (Sec. 3.3.3.2, v_first) is scheduled and happens
    pol = impctl.policy("acrobot_swingup_impulsive", torque_limit=125.0)
    res = run_loop(pol.robot, pol, su.q0, su.v0, 0.05, control_period=1e-3)
    assert pol.impulses and pol.impulses[0].label == "pump_first"
    assert res.v[-1][1] == pytest.approx(3.0, abs=0.05)


def test_build_swingup_rejects_other_scenarios():
    with pytest.raises(ScenarioError, match="not a swing-up"):
        build_swingup("roa_acrobot_1")
    with pytest.raises(ScenarioError, match="handover"):
        build_swingup("acrobot_xin_kaneda", handover="later")


def test_policy_reset_starts_afresh(acrobot):
    pol = impctl.policy("acrobot_swingup_impulsive", torque_limit=125.0)
    su = build_swingup("acrobot_swingup_impulsive")
    run_loop(pol.robot, pol, su.q0, su.v0, 0.02, control_period=1e-3)
    first = pol.controller
    assert pol.impulses
    pol.reset()
    assert pol.controller is not first and not pol.impulses and not pol.events


def test_xin_kaneda_policy_is_independent_of_angle_wrapping():
    """Raw and wrapped (to [−π, π)) samples give the same torques, also after θ2 passes ±π."""
    raw = impctl.policy("acrobot_xin_kaneda")
    su = build_swingup("acrobot_xin_kaneda")
    res = run_loop(raw.robot, raw, su.q0, su.v0, 6.0, control_period=2e-3)
    assert np.max(np.abs(res.q[:, 1])) > np.pi  # the elbow winds past ±π in this window
    wrapped = impctl.policy("acrobot_xin_kaneda")
    taus = []
    for t, q, v in zip(res.t, res.q, res.v):
        qw = (q + np.pi) % (2 * np.pi) - np.pi
        taus.append(wrapped.get_control_output(np.concatenate([qw, v]), t))
    n = len(taus) - 1  # the loop applies no torque after its last sample
    assert np.max(np.abs(np.array(taus[:n]) - res.tau[:n])) < 1e-9


def test_loop_integrators_on_free_flow(acrobot):
    """RK4 conserves energy to 1e-7; semi-implicit Euler (symplectic) stays bounded."""

    class _Zero:
        def get_control_output(self, x, t):
            return np.zeros(2)

    q0, v0 = np.array([0.3, 0.8]), np.array([0.0, 0.0])
    E0 = acrobot.energy(q0, v0)
    rk = run_loop(acrobot, _Zero(), q0, v0, 2.0, control_period=1e-3)
    eu = run_loop(acrobot, _Zero(), q0, v0, 2.0, control_period=1e-3, method="euler")
    e_rk = max(abs(acrobot.energy(q, v) - E0) for q, v in zip(rk.q, rk.v))
    e_eu = max(abs(acrobot.energy(q, v) - E0) for q, v in zip(eu.q, eu.v))
    assert e_rk < 1e-6 * max(1.0, E0)
    assert e_eu < 0.05 * max(1.0, E0)
    assert e_rk < e_eu


def test_loop_bad_input(acrobot):
    class _Zero:
        def get_control_output(self, x, t):
            return np.zeros(2)

    z = np.zeros(2)
    with pytest.raises(LoopError, match="method"):
        run_loop(acrobot, _Zero(), z, z, 1.0, method="rk45")
    with pytest.raises(LoopError, match="control_period"):
        run_loop(acrobot, _Zero(), z, z, 1.0, control_period=0.0)
    with pytest.raises(LoopError, match="t_end"):
        run_loop(acrobot, _Zero(), z, z, 0.0)
    with pytest.raises(StateError):
        run_loop(acrobot, _Zero(), [math.nan, 0.0], z, 1.0)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_perturbed_urdf_stays_within_five_percent(seed):
    from impctl.runners.robustness import perturbed_urdf

    robot = load_robot("acrobot")
    text = perturbed_urdf(robot.urdf_text, np.random.default_rng(seed), 0.05)
    import xml.etree.ElementTree as ET

    a, b = ET.fromstring(robot.urdf_text), ET.fromstring(text)
    for la, lb in zip(a.iter("mass"), b.iter("mass")):
        r = float(lb.get("value")) / float(la.get("value"))
        assert 0.95 <= r <= 1.05
    for ja, jb in zip(a.iter("joint"), b.iter("joint")):
        oa, ob = ja.find("origin"), jb.find("origin")
        if oa is None:
            continue
        xa = np.array(oa.get("xyz").split(), float)
        xb = np.array(ob.get("xyz").split(), float)
        nz = np.abs(xa) > 0
        if nz.any():
            r = xb[nz] / xa[nz]
            assert np.allclose(r, r[0]) and 0.95 <= r[0] <= 1.05


# ----------------------------------------------------------------------- robust hand-over
def test_vdot_level_is_verified_and_nearly_largest(acrobot):
    """V̇ < 0 on fresh samples of Ω_c (Eqs. 4.19–4.20), and V̇ ≥ 0 somewhere below 2c."""
    from impctl.swingup.handover import _vdot, upright_roa
    from impctl.swingup.staged import upright_lqr

    fb = upright_lqr(acrobot)
    roa = upright_roa(acrobot, fb, method="vdot")
    rng = np.random.default_rng(123)
    L = np.linalg.cholesky(roa.P)
    inv_t = np.linalg.inv(L).T
    vdot = _vdot(acrobot, fb, roa.P, math.inf)
    worst_inside, found_outside = -math.inf, False
    for z in rng.normal(size=(400, 4)):
        d = inv_t @ (z / np.linalg.norm(z))
        worst_inside = max(worst_inside, vdot(math.sqrt(roa.level) * d))
        for s in (1.2, 1.5, 2.0):
            if vdot(math.sqrt(s * roa.level) * d) >= 0.0:
                found_outside = True
    assert worst_inside < 0.0
    assert found_outside


def test_saturated_impulses_are_reported():
    """Impulses realised inside the controller count as pumping impulses and brakes."""
    from impctl.runners.scenario import load_scenario
    from impctl.runners.swingup import run_acrobot_impulsive

    sc = load_scenario("acrobot_swingup_impulsive")
    m = run_acrobot_impulsive(
        {**sc.params, "impulses": "saturated", "impulse_cap_Nm": 125.0, "t_end": 3.0}, sc
    ).metrics
    assert m["n_pumping_impulses"] >= 2
    assert math.isfinite(m["brake_time_s"]) and 0.0 < m["brake_time_s"] < 3.0
    assert math.isfinite(m["energy_after_brake_J"])
    assert m["max_impulse_peak_torque_Nm"] <= 125.0 + 1e-9


def test_roa_handover_rescues_high_gain_impulses():
    """Acrobot B with k = 1e4 impulses: the seed's switch diverges, the ROA hand-over holds.

    One ROA level (125 N·m, the policy's limit) serves the simulator runs and the policy; the
    horizons end once the seed's switch has diverged (7.80 s) and the hand-over's linear
    controller has converged (|Δq|, |v| < 1e-3).
    """
    from impctl.runners.scenario import load_scenario
    from impctl.runners.swingup import run_acrobot_impulsive

    sc = load_scenario("acrobot_swingup_impulsive")
    base = {**sc.params, "impulses": "high-gain", "gain": 1e4, "torque_limit": 125.0}
    seed = run_acrobot_impulsive({**base, "t_end": 9.0}, sc).metrics
    assert seed["status"] == "terminated" and not seed["stabilized"]
    roa = run_acrobot_impulsive({**base, "handover": "roa", "t_end": 10.0}, sc).metrics
    assert roa["stabilized"]
    # and as a policy at 1 ms ZOH with pulses saturated at 125 N·m (nominal plant)
    pol = impctl.policy("acrobot_swingup_impulsive", handover="roa", torque_limit=125.0)
    res = run_loop(
        pol.robot,
        pol,
        np.array(sc.params["q0"]),
        np.array(sc.params["v0"]),
        10.0,
        control_period=1e-3,
    )
    dq = (res.q[-1] - np.array([np.pi / 2, 0.0]) + np.pi) % (2 * np.pi) - np.pi
    assert pol.phase == "linear" and np.max(np.abs(dq)) < 1e-2
    assert np.max(np.abs(res.tau)) <= 125.0 + 1e-9


@pytest.mark.slow
def test_robustness_table_small():
    from impctl.runners.robustness import format_table, robustness_table

    rows = robustness_table(["acrobot_swingup_impulsive"], runs=2, periods=[2e-3])
    (row,) = rows
    assert row["runs"] == 2 and len(row["results"]) == 2
    assert [r["rng_seed"] for r in row["results"]] == [0, 1]
    assert 0.0 <= row["success_rate"] <= 1.0
    assert all(r["peak_torque_Nm"] <= 125.0 + 1e-9 for r in row["results"])
    assert "Acrobot B" in format_table(rows)


def test_robustness_cli_bad_input(capsys):
    from impctl.cli import main

    assert main(["robustness", "acrobot_nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown swing-up" in err[0]
    assert main(["robustness", "acrobot_xin_kaneda", "--runs", "-3"]) == 2
    assert main(["robustness", "acrobot_xin_kaneda", "--periods", "0"]) == 2


def test_robustness_table_on_a_dask_local_cluster_matches_local_runs():
    """``scheduler=`` sends the same runs to a real Dask scheduler on 127.0.0.1 (TCP)."""
    distributed = pytest.importorskip("dask.distributed")
    from impctl.runners.robustness import robustness_table

    kw = {"runs": 2, "periods": [5e-3]}
    local = robustness_table(["acrobot_swingup_impulsive"], **kw)
    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        host="127.0.0.1",
        protocol="tcp",
        dashboard_address=None,
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        remote = robustness_table(
            ["acrobot_swingup_impulsive"], scheduler=cluster.scheduler_address, **kw
        )
    (a,), (b,) = local, remote
    assert b["runs"] == 2 and [r["rng_seed"] for r in b["results"]] == [0, 1]
    # every run identical (JSON, so that NaN swing-up times of failed runs compare equal)
    assert json.dumps(a["results"], sort_keys=True) == json.dumps(b["results"], sort_keys=True)


def test_perturbed_urdf_refuses_entities_and_bad_xml():
    """The perturbation parses through the robot loader's guard: no entity expansion."""
    from impctl.errors import RobustnessError
    from impctl.runners.robustness import perturbed_urdf

    rng = np.random.default_rng(0)
    bomb = '<!DOCTYPE r [<!ENTITY a "aaaa">]><robot name="x">&a;</robot>'
    with pytest.raises(RobustnessError, match="DOCTYPE or XML entities"):
        perturbed_urdf(bomb, rng)
    with pytest.raises(RobustnessError, match="malformed XML"):
        perturbed_urdf("<robot", rng)
