"""The within-limits planner's problem: hand-written SQP vs. SciPy SLSQP and trust-constr.

:func:`impctl.safe_fall.limits.within_limits.plan_within_limits` lands the fall direction ψ_E at a
target ψ* by choosing the active velocities after the first impulse set, x = v_a⁺, within
the URDF velocity limits (after the first set and at C) and the torque budget c · τ̄ · Δt of
both impulse sets. Its first stage is a hand-written SQP (``_sqp``): minimum-norm steps onto
the linearised surface ψ_E = ψ* within the linearised limits, backtracking on the merit
|ψ_E − ψ*| + 100 Σ max(0, ratio − 1), stopping once |ψ_E − ψ*| < tol and every limit holds.

This bench solves the same problem, from the same start (no impulse, x = v_a⁻ clipped into
the box), on the same shooting function, finite-difference Jacobian and constraints (one
``WithinLimitsProblem`` per solver, so no solver reuses another's shots), with

* ``sqp``: the hand-written SQP with the planner's tolerance (0.5 deg);
* ``sqp-tight``: the same SQP asked for 1e-3 deg, the accuracy the SciPy solvers reach (they
  solve ψ_E = ψ* to convergence), so that time and agreement compare like with like;
* ``slsqp``: ``scipy.optimize.minimize(method="SLSQP")`` on
  min ½‖x − x₀‖² s.t. ψ_E(x) − ψ* = 0 [deg], the limits h(x) ≥ 0, the box;
* ``trust-constr``: the same NLP with ``method="trust-constr"``.

The adapter lives here (it imports ``WithinLimitsProblem`` and the module's private
``_sqp``); the planner itself is unchanged. Printed per request: CPU time
(``time.process_time``), iterations, shots (forward simulations to the floor; Jacobians
included, ``na`` shots each), the landing error, the largest limit ratio, success (every
limit holds and |error| < 0.5 deg), the step ‖x − x₀‖
(the objective: smaller is the better answer to the NLP) and agreement with ``sqp-tight``
(‖x − x_tight‖ and the ψ_E difference); then per robot and overall the ratio of each solver's
CPU time and shots to the SQP's in the same run. The problem is underdetermined (n_a unknowns,
one equation), so different solvers may land at different, equally valid x.

Run: ``PYTHONPATH=src python bench/bench_within_limits.py [--robots NAME ...] [--changes DEG ...]``
(about 2–4 min on 2 cores; Talos and G1 need example-robot-data).
"""

from __future__ import annotations

import argparse
import math
import os
import time
from typing import Any

import numpy as np
from scipy.optimize import Bounds, NonlinearConstraint, minimize

from impctl.angles import wrap_angle
from impctl.robot import load_robot
from impctl.safe_fall.limits.problem import WithinLimitsProblem as _Problem
from impctl.safe_fall.limits.within_limits import (
    IMPULSE_DURATION,
    TORQUE_FACTOR,
    _sqp,
    reachable_range_detail,
)
from impctl.safe_fall.point_foot.nominal import default_fall_direction
from impctl.safe_fall.point_foot.online import SafeFallPlanner
from impctl.safe_fall.run import initial_state

ROBOTS = ("humanoid7", "talos_reduced", "g1_29dof_rev_1_0")
#: Requests at these fractions of the way through the reachable range, lower to upper edge
#: (the range need not contain 0: Talos's fall without impulses breaks a velocity limit at C).
FRACTIONS = (0.15, 0.4, 0.6, 0.85)
TOL_DEG = 0.5
MAX_ITER = 20  # plan_within_limits' default SQP iterations per start
MARGIN = 1e-3  # plan_within_limits' default
#: The SQP asked for the accuracy the SciPy solvers reach (they solve ψ_E = ψ* to convergence).
TIGHT_TOL_DEG = 1e-3
METHODS = ("sqp", "sqp-tight", "slsqp", "trust-constr")


def _problem(planner, qA, vA) -> _Problem:
    return _Problem(planner, qA, vA, TORQUE_FACTOR, IMPULSE_DURATION, True, None, MARGIN, True)


def _scipy(method: str, prob: _Problem, x0: np.ndarray, psi_target: float) -> tuple[Any, int]:
    """The NLP with SciPy; the shooting function, Jacobian and limits are ``prob``'s."""
    na = prob.na
    n_ineq = 4 * na + 2 * na  # first-set impulse, v_a at C, braking impulse (both signs)

    def f(x):
        d = x - x0
        return 0.5 * float(d @ d)

    def g(x):
        return x - x0

    def ceq(x):
        _, y = prob.evaluate(x)
        return np.array([1e3 if y is None else math.degrees(wrap_angle(y[0] - psi_target))])

    def ceq_jac(x):
        _, y = prob.evaluate(x)
        if y is None:
            return np.zeros((1, na))
        return math.degrees(1.0) * prob.jacobian(x, y)[:1]

    def cin(x):
        _, y = prob.evaluate(x)
        if y is None:
            return -np.ones(n_ineq)
        return prob.lin_ineq(x, y, np.zeros((len(y), na)))[1]

    def cin_jac(x):
        _, y = prob.evaluate(x)
        if y is None:
            return np.zeros((n_ineq, na))
        return prob.lin_ineq(x, y, prob.jacobian(x, y))[0]

    if method == "slsqp":
        res = minimize(
            f,
            x0,
            jac=g,
            method="SLSQP",
            bounds=prob.box(),
            constraints=[
                {"type": "eq", "fun": ceq, "jac": ceq_jac},
                {"type": "ineq", "fun": cin, "jac": cin_jac},
            ],
            options={"maxiter": 100, "ftol": 1e-9},
        )
    else:
        res = minimize(
            f,
            x0,
            jac=g,
            hess=lambda x: np.eye(na),
            method="trust-constr",
            bounds=Bounds(prob.lo, prob.hi),
            constraints=[
                NonlinearConstraint(ceq, 0.0, 0.0, jac=ceq_jac),
                NonlinearConstraint(cin, 0.0, np.inf, jac=cin_jac),
            ],
            options={"maxiter": 200, "xtol": 1e-8, "gtol": 1e-8},
        )
    return res, int(res.nit)


def _outcome(prob: _Problem, x, psi_target: float) -> dict[str, Any]:
    x = prob.clip(x)
    _, y = prob.evaluate(x)
    err = math.nan if y is None else math.degrees(wrap_angle(y[0] - psi_target))
    ratio = max(prob.ratios(x, y).values())
    return {
        "x": x,
        "error_deg": err,
        "max_ratio": ratio,
        "ok": bool(prob.feasible(x, y) and abs(err) < TOL_DEG),
    }


def solve_all(planner, qA, vA, psi_target: float) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for method in METHODS:
        prob = _problem(planner, qA, vA)
        x0 = prob.clip(prob.xA)
        t0 = time.process_time()
        try:
            if method == "sqp":
                x, _, it, _ = _sqp(prob, x0, psi_target, TOL_DEG, MAX_ITER)
            elif method == "sqp-tight":
                x, _, it, _ = _sqp(prob, x0, psi_target, TIGHT_TOL_DEG, MAX_ITER)
            else:
                res, it = _scipy(method, prob, x0, psi_target)
                x = res.x
            cpu = time.process_time() - t0
            rec = _outcome(prob, x, psi_target)
            rec["step"] = float(np.linalg.norm(rec["x"] - x0))
            rec.update(cpu_s=cpu, iterations=it, shots=prob.evaluations, failure=None)
        except Exception as exc:  # noqa: BLE001 - a solver failure is a result of the bench
            rec = {
                "cpu_s": time.process_time() - t0,
                "iterations": 0,
                "shots": prob.evaluations,
                "ok": False,
                "error_deg": math.nan,
                "max_ratio": math.nan,
                "x": None,
                "step": math.nan,
                "failure": f"{type(exc).__name__}: {exc}",
            }
        out[method] = rec
    ref = out["sqp-tight"]  # agreement at the accuracy the SciPy solvers reach
    for rec in out.values():
        if rec["x"] is None or ref["x"] is None:
            rec["dx"] = rec["dpsi_deg"] = math.nan
        else:
            rec["dx"] = float(np.linalg.norm(rec["x"] - ref["x"]))
            rec["dpsi_deg"] = rec["error_deg"] - ref["error_deg"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS))
    ap.add_argument(
        "--changes",
        nargs="+",
        type=float,
        default=None,
        help="requested direction changes from the default fall [deg] (default: 15, 40, 60 and "
        "85 %% of the way through the range reachable within the limits)",
    )
    a = ap.parse_args()
    print(
        f"load average {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores); CPU time per solve; "
        f"tol {TOL_DEG} deg, torque factor {TORQUE_FACTOR:g}, impulse {IMPULSE_DURATION:g} s"
    )
    totals: dict[str, list[float]] = {m: [0.0, 0.0, 0, 0] for m in METHODS}
    for name in a.robots:
        try:
            robot = load_robot(name)
        except Exception as exc:  # noqa: BLE001 - e.g. example-robot-data absent
            print(f"\n{name}: skipped ({exc})")
            continue
        q0, v0 = initial_state(robot)
        psi_def, qA, vA = default_fall_direction(robot, q0, v0)
        planner = SafeFallPlanner(robot)
        t0 = time.process_time()
        rr = reachable_range_detail(planner, qA, vA, starts=2)
        lo, hi = rr.min_change_deg, rr.max_change_deg
        print(
            f"\n{name} (na = {robot.na}, default psi_E {math.degrees(psi_def):.2f} deg; reachable "
            f"change [{lo:+.2f}, {hi:+.2f}] deg, {time.process_time() - t0:.1f} s CPU)"
        )
        changes = a.changes or [lo + f * (hi - lo) for f in FRACTIONS]
        print(
            f"  {'change':>7} {'solver':<13} {'cpu s':>7} {'iter':>5} {'shots':>6} "
            f"{'err deg':>9} {'ratio':>6} {'ok':>3} {'|x-x0|':>7} {'|dx|':>9} {'dpsi':>7}  failure"
        )
        per: dict[str, list[float]] = {m: [0.0, 0.0] for m in totals}
        for ch in changes:
            res = solve_all(planner, qA, vA, psi_def + math.radians(ch))
            for m, r in res.items():
                print(
                    f"  {ch:+7.1f} {m:<13} {r['cpu_s']:7.3f} {r['iterations']:5d} "
                    f"{r['shots']:6d} {r['error_deg']:+9.4f} {r['max_ratio']:6.3f} "
                    f"{'yes' if r['ok'] else 'NO':>3} {r['step']:7.3f} {r['dx']:9.2e} "
                    f"{r['dpsi_deg']:+7.3f}  "
                    f"{r['failure'] or ''}"
                )
                per[m][0] += r["cpu_s"]
                per[m][1] += r["shots"]
                totals[m][0] += r["cpu_s"]
                totals[m][1] += r["shots"]
                totals[m][2] += int(r["ok"])
                totals[m][3] += 1
        base = per["sqp"]
        print(
            "  ratio vs sqp (CPU, shots): "
            + ", ".join(
                f"{m} {per[m][0] / base[0]:.2f}x / {per[m][1] / max(base[1], 1):.2f}x"
                for m in METHODS[1:]
            )
        )
    base = totals["sqp"]
    print("\noverall (CPU s, shots, solved):")
    for m, (cpu, shots, ok, n) in totals.items():
        print(
            f"  {m:<13} {cpu:8.2f} s {int(shots):7d} shots  {ok}/{n} solved  "
            f"({cpu / base[0]:.2f}x CPU, {shots / max(base[1], 1):.2f}x shots vs sqp)"
        )
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
