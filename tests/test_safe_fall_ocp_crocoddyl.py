"""The OCP baseline on Crocoddyl's box-FDDP (impctl.safe_fall.ocp.box_fddp) and its command."""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pinocchio as pin
import pytest

from conftest import cached_robot
from impctl.errors import OcpSolverError, OcpSolverMissingError
from impctl.safe_fall.ocp import box_fddp as ocp_crocoddyl
from impctl.safe_fall.ocp import common as ocp_common
from impctl.safe_fall.ocp import dynamics as ocp_dynamics
from impctl.safe_fall.ocp.common import fall_angles
from impctl.safe_fall.ocp.problem import FallOCP

needs_crocoddyl = pytest.mark.skipif(
    not ocp_common.crocoddyl_available(), reason="crocoddyl is not installed"
)


def _state_at_A(name):
    from impctl.safe_fall.point_foot.nominal import default_fall_direction
    from impctl.safe_fall.run import initial_state

    robot = cached_robot(name)
    q0, v0 = initial_state(robot)
    _, qA, vA = default_fall_direction(robot, q0, v0)
    return robot, qA, vA


def test_fall_angle_gradients_match_finite_differences():
    robot, qA, _ = _state_at_A("humanoid7_foot")
    model, data = robot.model, robot.model.createData()
    c0 = robot.contact_point(robot.neutral())
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = qA + rng.normal(0.0, 0.2, robot.nq)
        phi, psi, dphi, dpsi = fall_angles(model, data, q, c0, gradient=True)
        assert (phi, psi) == pytest.approx(fall_angles(model, data, q, c0), abs=1e-14)
        h = 1e-6
        for j in range(robot.nv):
            e = np.zeros(robot.nv)
            e[j] = h
            p1, s1 = fall_angles(model, data, q + e, c0)
            p0, s0 = fall_angles(model, data, q - e, c0)
            assert dphi[j] == pytest.approx((p1 - p0) / (2 * h), abs=1e-7)
            assert dpsi[j] == pytest.approx((s1 - s0) / (2 * h), abs=1e-7)


def test_an_unknown_solver_and_a_missing_crocoddyl_are_one_line_errors(monkeypatch, capsys):
    with pytest.raises(OcpSolverError, match="use one of auto, crocoddyl, slsqp"):
        ocp_common.resolve_solver("ipopt")
    monkeypatch.setitem(sys.modules, "crocoddyl", None)  # import crocoddyl -> ImportError
    with pytest.raises(OcpSolverMissingError) as exc:
        ocp_common.resolve_solver("crocoddyl")
    assert ocp_common.CROCODDYL_INSTALL in str(exc.value) and "\n" not in str(exc.value)
    assert ocp_common.resolve_solver("auto") == "slsqp"
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "SLSQP" in err


@needs_crocoddyl
def test_the_differential_model_is_pinocchio_aba_with_gravity_and_exact_derivatives():
    robot, qA, vA = _state_at_A("humanoid7_foot")
    task = FallOCP(robot, qA, vA, solver="crocoddyl", dynamics="python")
    Dyn = ocp_dynamics.solver_types()
    rng = np.random.default_rng(5)
    model, data = robot.model, robot.model.createData()
    for terminal in (False, True):
        dam = Dyn(task, terminal=terminal, effort_weight=0.3, barrier_weight=50.0, margin=0.0,
                  psi_target=task.psi_ref + 0.1, phi_weight=2.0)  # fmt: skip
        dd = dam.createData()
        # fast enough that the velocity barrier is active on some joints
        x = np.concatenate([qA, vA + rng.normal(0.0, 6.0, robot.nv)])
        u = rng.uniform(-1, 1, robot.na) * task.effort
        dam.calc(dd, x, u)
        dam.calcDiff(dd, x, u)
        tau = np.zeros(robot.nv)
        if not terminal:
            tau[robot.active_idx] = u
        M = pin.crba(model, data, x[: robot.nq])
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.rnea(model, data, x[: robot.nq], x[robot.nq :], np.zeros(robot.nv))
        assert np.allclose(dd.xout, np.linalg.solve(M, tau - h), atol=1e-8)
        eps = 1e-6
        for j in range(len(x)):
            dx = np.zeros(len(x))
            dx[j] = eps
            d1, d0 = dam.createData(), dam.createData()
            dam.calc(d1, x + dx, u)
            dam.calc(d0, x - dx, u)
            fd = (np.asarray(d1.xout) - np.asarray(d0.xout)) / (2 * eps)
            assert np.allclose(np.asarray(dd.Fx)[:, j], fd, rtol=1e-4, atol=1e-4)
            assert dd.Lx[j] == pytest.approx((d1.cost - d0.cost) / (2 * eps), rel=1e-4, abs=1e-4)
        for j in range(robot.na):
            du = np.zeros(robot.na)
            du[j] = eps
            d1, d0 = dam.createData(), dam.createData()
            dam.calc(d1, x, u + du)
            dam.calc(d0, x, u - du)
            fd = (np.asarray(d1.xout) - np.asarray(d0.xout)) / (2 * eps)
            assert np.allclose(np.asarray(dd.Fu)[:, j], fd, rtol=1e-4, atol=1e-6)
    # at rest the fall accelerates (gravity), which a mismatched compiled build does not show
    dam.calc(dd, np.concatenate([qA, np.zeros(robot.nv)]), np.zeros(robot.na))
    assert np.max(np.abs(dd.xout)) > 1.0


@needs_crocoddyl
@pytest.mark.parametrize("name", ["humanoid7_foot", "icub_reduced"])
def test_the_compiled_running_model_is_the_python_one_term_by_term(name):
    """Crocoddyl's compiled model (nv controls, passive boxed to 0) vs the Python fallback."""
    robot, qA, vA = _state_at_A(name)
    task = FallOCP(robot, qA, vA, solver="crocoddyl")
    assert task.dynamics == "compiled"
    kw = {"effort_weight": 0.3, "barrier_weight": 50.0, "margin": 0.01}
    py = ocp_dynamics.solver_types()(task, terminal=False, **kw)
    cc = ocp_dynamics.compiled_running_model(task, **kw)
    dp, dc = py.createData(), cc.createData()
    a = np.asarray(robot.active_idx)
    rng = np.random.default_rng(11)
    for _ in range(3):
        # fast enough that the velocity barrier is active on some joints
        x = np.concatenate([qA, vA + rng.normal(0.0, 6.0, robot.nv)])
        u = rng.uniform(-1, 1, robot.na) * task.effort
        full = np.zeros(robot.nv)
        full[a] = u
        py.calc(dp, x, u)
        py.calcDiff(dp, x, u)
        cc.calc(dc, x, full)
        cc.calcDiff(dc, x, full)
        assert dc.cost == pytest.approx(dp.cost, rel=1e-12, abs=1e-12) and dp.cost > 0
        for got, want in [
            (dc.xout, dp.xout),
            (dc.Fx, dp.Fx),
            (np.asarray(dc.Fu)[:, a], dp.Fu),
            (dc.Lx, dp.Lx),
            (dc.Lxx, dp.Lxx),
            (np.asarray(dc.Lu)[a], dp.Lu),
            (np.asarray(dc.Luu)[np.ix_(a, a)], dp.Luu),
        ]:
            assert np.allclose(got, want, rtol=1e-10, atol=1e-10)
    lo, hi = ocp_dynamics.control_bounds(task, compiled=True)
    passive = np.setdiff1d(np.arange(robot.nv), a)
    assert np.all(lo[passive] == 0) and np.all(hi[passive] == 0) and np.all(hi[a] == task.effort)


@needs_crocoddyl
def test_compiled_and_python_dynamics_give_the_same_solve():
    robot, qA, vA = _state_at_A("humanoid7_foot")
    task = FallOCP(robot, qA, vA, solver="crocoddyl")
    c = task.solve(target_change_deg=2.0, dynamics="compiled")
    p = task.solve(target_change_deg=2.0, dynamics="python")
    assert "compiled dynamics" in c.message and "python dynamics" in p.message
    assert c.iterations == p.iterations and c.change_deg == pytest.approx(p.change_deg, abs=1e-6)
    assert np.allclose(c.torques, p.torques, atol=1e-6 * float(np.max(task.effort)))


def test_turning_the_pivot_turns_the_fall_direction_by_the_same_angle():
    robot, qA, vA = _state_at_A("g1_29dof_rev_1_0")
    task = FallOCP(robot, qA, vA, solver="slsqp")
    x = ocp_dynamics.turned_state(task, math.radians(25.0))
    phi, psi = task.angles(x[: robot.nq])
    phi0, psi0 = task.angles(qA)
    assert math.degrees(psi - psi0) == pytest.approx(25.0, abs=1e-9)
    assert phi == pytest.approx(phi0, abs=1e-12) and np.array_equal(x[robot.nq :], vA)


@needs_crocoddyl
def test_the_compiled_terminal_tracks_like_the_python_one():
    """The CoM-position terminal in the turned world replays the request as the angle
    terminal does (humanoid7_foot +2°: +2.000° both; fewer iterations, no Python node)."""
    robot, qA, vA = _state_at_A("humanoid7_foot")
    task = FallOCP(robot, qA, vA, solver="crocoddyl", dynamics="compiled")
    py = task.solve(target_change_deg=2.0)
    comp = task.solve(target_change_deg=2.0, terminal="compiled")
    assert comp.change_deg == pytest.approx(2.0, abs=0.02)
    assert comp.change_deg == pytest.approx(py.change_deg, abs=0.02)
    assert comp.predicted_change_deg == pytest.approx(comp.change_deg, abs=0.05)
    assert comp.max_velocity_ratio <= 1.01 and comp.max_torque_ratio <= 1.0 + 1e-9
    # the same problem on the Python dynamics (the bench's comparison): the same solve
    same = task.solve(target_change_deg=2.0, terminal="compiled", dynamics="python")
    assert same.iterations == comp.iterations
    assert same.change_deg == pytest.approx(comp.change_deg, abs=1e-6)
    assert np.allclose(same.torques, comp.torques, atol=1e-6 * float(np.max(task.effort)))
    # without the guard's pass (Python dynamics chosen) the compiled terminal is refused
    unguarded = FallOCP(robot, qA, vA, solver="crocoddyl", dynamics="python")
    with pytest.raises(OcpSolverError, match="where the task's guard passed"):
        ocp_crocoddyl.CrocoddylFallOCP(unguarded, terminal="compiled")


@needs_crocoddyl
def test_the_shooting_problem_runs_the_threads_asked_for():
    """``threads=1`` (default) sets ``ShootingProblem.nthreads`` to 1 whatever the wheel's
    default; a count that is not a whole number >= 1 is refused."""
    robot, qA, vA = _state_at_A("humanoid7_foot")
    task = FallOCP(robot, qA, vA, solver="crocoddyl", dynamics="compiled")
    c = ocp_crocoddyl.CrocoddylFallOCP(task, terminal="compiled")
    problem = c._problem(task.psi_ref, 1e-4, 1e3, 1.0, 0.005, (0, 0.0))
    assert problem.nthreads == 1
    assert ocp_common.set_threads(problem, 1) == 1
    # more threads only where the process still grants them (no Python model's problem yet),
    # and never a warning; back to one on request
    granted = ocp_common.set_threads(problem, 2)
    assert granted in (1, 2) and problem.nthreads == granted
    assert ocp_common.set_threads(problem, 1) == 1 and problem.nthreads == 1
    for bad in (0, -2, 1.5, True):
        with pytest.raises(OcpSolverError, match="threads must be a whole number"):
            ocp_crocoddyl.CrocoddylFallOCP(task, threads=bad)


@needs_crocoddyl
@pytest.mark.slow  # 30-55 s on 2 loaded cores (an SLSQP solve)
def test_crocoddyl_and_slsqp_track_the_same_change_within_the_box_and_the_replay_is_reported():
    robot, qA, vA = _state_at_A("humanoid7_foot")
    croc = FallOCP(robot, qA, vA, solver="crocoddyl")
    r = croc.solve(target_change_deg=2.0)
    s = FallOCP(robot, qA, vA, solver="slsqp").solve(target_change_deg=2.0, max_iter=40)
    assert r.solver == "crocoddyl" and s.solver == "slsqp" and r.success
    assert r.change_deg == pytest.approx(2.0, abs=0.05)
    assert s.change_deg == pytest.approx(r.change_deg, abs=0.1)
    # the box holds for every node; the soft velocity barrier within its tolerance
    assert np.all(np.abs(r.torques) <= croc.effort * (1 + 1e-9))
    assert r.max_torque_ratio <= 1.0 + 1e-9 and r.max_velocity_ratio <= 1.01
    # what is reported is the event-based replay of the returned torques
    c = ocp_crocoddyl.CrocoddylFallOCP(croc)
    psi, tE, vs, imp, work = c.replay(r.torques)
    assert math.degrees(psi - croc.psi_ref) == pytest.approx(r.change_deg, abs=1e-9)
    assert tE == pytest.approx(r.t_E) and np.allclose(imp, r.impulse_Nms)
    assert work == pytest.approx(r.work_J)
    # RK4 nodes agree with the finer replay; the prediction is the event's ψ
    assert r.predicted_change_deg == pytest.approx(r.change_deg, abs=0.05)


@needs_crocoddyl
def test_tracking_is_robot_agnostic_on_another_urdf():
    """iCub (example-robot-data): 4 active joints, its own limits; two requests either way."""
    robot, qA, vA = _state_at_A("icub_reduced")
    ocp = FallOCP(robot, qA, vA, solver="crocoddyl")
    for want in (-2.0, 1.0):
        t = ocp.solve(target_change_deg=want)
        assert t.change_deg == pytest.approx(want, abs=0.05) and t.torques.shape[1] == 4
        assert np.all(np.abs(t.torques) <= ocp.effort * (1 + 1e-9))
        assert t.max_velocity_ratio <= 1.01 and t.impulse_Nms.shape == (4,)


def test_safe_fall_ocp_refuses_conflicting_options_and_unknown_robots(capsys):
    from impctl.cli import main

    assert main(["safe-fall", "ocp", "humanoid7_foot", "--change", "1", "--range"]) == 2
    assert main(["safe-fall", "ocp", "no_such_robot_xyz"]) == 2
    assert main(["safe-fall", "ocp", "humanoid7_foot", "--solver", "ipopt"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("impctl: ") for line in err)


@needs_crocoddyl
@pytest.mark.slow  # 20-45 s on 2 loaded cores (both reachable ranges)
def test_safe_fall_ocp_writes_both_ranges_and_refuses_a_request_outside(tmp_path, capsys):
    from impctl.cli import main

    out = tmp_path / "ocp.json"
    assert main(["safe-fall", "ocp", "humanoid7_foot", "--range", "--json", str(out)]) == 0
    m = json.loads(out.read_text())
    (ilo, ihi), (olo, ohi) = m["impulse_sets"]["range_deg"], m["ocp"]["range_deg"]
    assert m["solver"] == "crocoddyl" and m["request_deg"] is None
    assert olo < ilo < 0 < ihi < ohi  # the torques act over the whole fall
    assert m["ocp"]["max"]["max_velocity_ratio"] <= 1.01
    capsys.readouterr()
    assert main(["safe-fall", "ocp", "humanoid7_foot", "--change", "30"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "outside the range reachable within the joint limits" in err


@needs_crocoddyl
def test_safe_fall_ocp_change_computes_no_range(monkeypatch, tmp_path):
    """``--change C`` tracks C both ways; neither reachable range is computed."""
    from impctl.cli import main
    from impctl.safe_fall.limits import within_limits

    def no_range(*args, **kwargs):
        pytest.fail("a reachable range was computed for --change")

    monkeypatch.setattr(within_limits, "reachable_range_detail", no_range)
    monkeypatch.setattr(FallOCP, "reachable_range", no_range)
    out = tmp_path / "ocp.json"
    assert main(["safe-fall", "ocp", "humanoid7_foot", "--change", "1", "--json", str(out)]) == 0
    m = json.loads(out.read_text())
    assert m["request_deg"] == 1.0 and m["dynamics"] == "compiled"
    assert "range_deg" not in m["impulse_sets"] and "range_deg" not in m["ocp"]
    assert m["ocp"]["tracked"]["change_deg"] == pytest.approx(1.0, abs=0.05)
    assert m["impulse_sets"]["tracked"]["change_deg"] == pytest.approx(1.0, abs=0.5)


@needs_crocoddyl
def test_safe_fall_ocp_refuses_a_request_the_ocp_misses(monkeypatch, capsys):
    from dataclasses import replace

    from impctl.cli import main

    real = FallOCP.solve

    def short(self, **kw):
        return replace(real(self, **kw), change_deg=kw["target_change_deg"] - 1.0)

    monkeypatch.setattr(FallOCP, "solve", short)
    assert main(["safe-fall", "ocp", "humanoid7_foot", "--change", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the OCP within the limits lands at 0.00 deg" in err


def test_the_ocp_torque_box_scales_with_effort_factor_and_refuses_a_bad_one():
    from impctl.errors import OcpSolverError

    robot, qA, vA = _state_at_A("humanoid7_foot")
    one = FallOCP(robot, qA, vA, solver="slsqp")
    ten = FallOCP(robot, qA, vA, solver="slsqp", effort_factor=10.0)
    assert np.allclose(ten.effort, 10.0 * one.effort) and np.allclose(
        one.effort, robot.effort_limit[robot.active_idx]
    )
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(OcpSolverError, match="effort_factor must be a positive number"):
            FallOCP(robot, qA, vA, solver="slsqp", effort_factor=bad)


@needs_crocoddyl
def test_safe_fall_ocp_holds_both_to_one_peak_torque(tmp_path, capsys):
    """``--same-peak-torque``: the OCP's box and the impulse sets' budget both at C × effort."""
    from impctl.cli import main

    out = tmp_path / "ocp.json"
    args = ["safe-fall", "ocp", "humanoid7_foot", "--change", "0.5", "--same-peak-torque"]
    assert main([*args, "--torque-factor", "10", "--json", str(out)]) == 0
    m = json.loads(out.read_text())
    assert m["ocp"]["effort_factor"] == 10.0 and m["impulse_sets"]["torque_factor"] == 10.0
    assert m["ocp"]["tracked"]["max_torque_ratio"] <= 1.0 + 1e-9  # of the 10 x box
    assert "peak torque: OCP 10 x effort, impulse sets 10 x effort" in capsys.readouterr().out


@needs_crocoddyl
@pytest.mark.slow  # 25-30 s on 2 loaded cores (the OCP's range)
def test_safe_fall_ocp_range_at_the_rated_torque_keeps_the_ocp_range(tmp_path, capsys):
    """At 1 x effort for both no first impulse set fits humanoid7's budget; the OCP reaches."""
    from impctl.cli import main

    out = tmp_path / "ocp.json"
    args = ["safe-fall", "ocp", "humanoid7_foot", "--range", "--torque-factor", "1"]
    args.append("--same-peak-torque")
    assert main([*args, "--json", str(out)]) == 0
    m = json.loads(out.read_text())
    assert m["impulse_sets"]["range_deg"] is None
    assert "no first impulse set found" in m["impulse_sets"]["unreachable"]
    lo, hi = m["ocp"]["range_deg"]
    assert lo < -1.0 and hi > 1.0 and m["ocp"]["effort_factor"] == 1.0
    assert "two impulse sets none" in capsys.readouterr().out
