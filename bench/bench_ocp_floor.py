"""The contact OCP on the floor beside the floor planner: reachable landing directions, replayed.

Run on demand (the ``ocp`` and ``validate`` extras):
``PYTHONPATH=src python bench/bench_ocp_floor.py [ROBOT ...] [--requests 10 -10]``
(humanoid7_foot about 10 min, G1 about 20 min on 2 loaded cores).

For each robot at μ = 0.8, on the floor planner's contact model (every body pushes, 1 ms
step), from the detection state of ``safe-fall floor``:

* **contact OCP** (:class:`~impctl.safe_fall.ocp.floor_ocp.FloorOCP`, box-FDDP): both range
  ends (far targets ψ_ref ± 60°) and the tracked requests (default +10°, −10°), each on the
  default fall's contact sets and on either end of the edge; every solution replayed in MuJoCo, the
  landing measured at the first non-foot impact beside the OCP's prediction, open loop and with
  the solution's Riccati feedback; the range is that of the replays that keep the limits
  (max |v_a|/v̄ ≤ 1.05, position excess ≤ the default fall's + 0.05 rad);
* **floor planner**: the CEM's two extremes on the same state (``cem_search``, 6 × 48
  rollouts each), its planning time beside the OCP's solve time.

``--impulses`` runs each robot twice in the same run, without and with the impact nodes of
:func:`~impctl.safe_fall.ocp.floor_problem.impulse_model` (where a contact begins mid-fall in
the default schedule; the header line counts them). Prints one line per solve and a Markdown
table row per robot. ``--threads-probe`` only times the default problem's ``calc`` +
``calcDiff`` over its nodes with 1 and 2 OpenMP threads (wall and CPU time).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from impctl.robot import load_robot
from impctl.safe_fall.floor.cem import cem_search
from impctl.safe_fall.floor.mujoco_model import build_contact_model
from impctl.safe_fall.floor.profiles import FloorRollouts
from impctl.safe_fall.ocp.floor_ocp import FloorOCP
from impctl.safe_fall.run import initial_state

#: The floor planner's contact step (``impctl safe-fall floor``) [s].
PLAN_TIMESTEP = 1e-3


def _fmt(r, ok: bool, fb_ok: bool) -> str:
    return (
        f"request {r.request_deg:+6.1f}: MuJoCo open loop {r.change_deg:+7.2f}, with the "
        f"feedback {r.feedback_change_deg:+7.2f} (max|v|/v̄ {r.feedback_velocity_ratio:.2f}, "
        f"q excess {r.feedback_position_excess:.3f} rad, "
        f"{'within limits' if fb_ok else 'LIMITS BROKEN'}); OCP {r.predicted_change_deg:+7.2f}; "
        f"{r.phases[0][1]}; max|v|/v̄ {r.max_velocity_ratio:.2f}, q excess "
        f"{r.max_position_excess:.3f} rad, cone violation {r.max_cone_violation:.2f} N, "
        f"barrier {r.limit_weight:.0e}; {r.iterations} it, {r.solve_seconds:.1f} s; "
        f"open loop {'within limits' if ok else 'LIMITS BROKEN'}; lands on {r.landing.body} at "
        f"{r.landing.t_impact:.3f} s"
    )


def threads_probe(name: str, repeat: int = 20) -> None:
    """Wall and CPU time of the floor problem's calc + calcDiff over its nodes, 1 and 2 threads.

    The wheel's OpenMP loop over the nodes (``ShootingProblem.nthreads``): nothing of this
    problem runs in Python, so both counts are granted in a fresh process.
    """
    from impctl.safe_fall.ocp.common import set_threads
    from impctl.safe_fall.ocp.floor_problem import shooting_problem

    robot = load_robot(name)
    q0, v0 = initial_state(robot)
    cm = build_contact_model(robot, 0.8, every_body_pushes=True, timestep=PLAN_TIMESTEP)
    ocp = FloorOCP(cm, q0, v0)
    problem, _ = shooting_problem(ocp, ocp.psi_ref, 1e4, 1e-3)
    us = [np.zeros(m.nu) for m in problem.runningModels]
    xs = list(problem.rollout(us))
    out = []
    for threads in (1, 2, 1, 2):
        granted = set_threads(problem, threads)
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(repeat):
            problem.calc(xs, us)
            problem.calcDiff(xs, us)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        out.append(f"{granted} thread(s): {1e3 * wall / repeat:.1f} ms wall, "
                   f"{1e3 * cpu / repeat:.1f} ms CPU")  # fmt: skip
    print(f"{name}: {ocp.N} nodes, calc + calcDiff per pass: " + "; ".join(out))


def bench(name: str, requests: list[float], impulses: bool = False, cem: bool = True) -> None:
    robot = load_robot(name)
    q0, v0 = initial_state(robot)
    cm = build_contact_model(robot, 0.8, every_body_pushes=True, timestep=PLAN_TIMESTEP)
    t0 = time.perf_counter()
    ocp = FloorOCP(cm, q0, v0, impulses=impulses)
    sched = ocp.fm.schedule
    begins = sum(1 for j in range(1, len(sched)) if set(sched[j]) - set(sched[j - 1]))
    print(
        f"{name}: {ocp.N} nodes of {1e3 * ocp.node_dt:.1f} ms to the default landing at "
        f"{ocp.t_landing:.3f} s; default contact phases {ocp.fm.phases()}; set-up "
        f"{time.perf_counter() - t0:.1f} s; default fall's position excess "
        f"{ocp.default_excess:.3f} rad; impact nodes {'on' if impulses else 'off'} "
        f"({begins} contact(s) begin mid-fall in the default schedule)"
    )
    rows = []
    goals = [dict(direction=-1), dict(direction=+1)]
    goals += [dict(target_change_deg=r) for r in requests]
    for goal in goals:
        for stance in (None, 0, 1):
            r = ocp.solve(stances=(stance,), **goal)
            ok, fb_ok = ocp.within_limits(r), ocp.within_limits(r, feedback=True)
            rows.append((r, ok, fb_ok))
            print(f"  stance {stance}: {_fmt(r, ok, fb_ok)}", flush=True)

    def span(xs: list[float]) -> str:
        return f"[{min(xs):+.2f}°, {max(xs):+.2f}°]" if xs else "none"

    good = [r.change_deg for r, ok, _ in rows if ok and math.isfinite(r.change_deg)]
    fb_good = [
        r.feedback_change_deg for r, _, ok in rows if ok and math.isfinite(r.feedback_change_deg)
    ]
    # a replay that never lands has no miss (NaN would make the sort, and the median, arbitrary)
    miss = sorted(
        x for r, _, _ in rows if math.isfinite(x := abs(r.change_deg - r.predicted_change_deg))
    ) or [math.nan]
    fb_miss = sorted(
        x
        for r, _, _ in rows
        if math.isfinite(x := abs(r.feedback_change_deg - r.predicted_change_deg))
    ) or [math.nan]
    t_ocp = sorted(r.solve_seconds for r, _, _ in rows)
    fr = FloorRollouts(cm, q0, v0)
    ends = [(math.nan, False), (math.nan, False)]
    t1 = time.perf_counter()
    for i, d in enumerate((-1, 1) if cem else ()):
        res = cem_search(fr, ("extreme", d), iterations=6, population=48)
        ends[i] = (math.degrees(res.change), res.feasible)
    t_cem = (time.perf_counter() - t1) / 2
    print(f"  floor planner (CEM) extremes: {ends}, {t_cem:.1f} s each")
    n = len(rows)
    print(
        f"| {name} | open loop {span(good)} ({len(good)} of {n} within limits), with the "
        f"feedback {span(fb_good)} ({len(fb_good)} of {n}) | median |MuJoCo − OCP| open loop "
        f"{miss[len(miss) // 2]:.2f}° (of {len(miss)} landed), with the feedback "
        f"{fb_miss[len(fb_miss) // 2]:.2f}° (of {len(fb_miss)}) | CEM "
        f"[{ends[0][0]:+.2f}°, {ends[1][0]:+.2f}°] (feasible {ends[0][1]}/{ends[1][1]}) | OCP "
        f"solve median {t_ocp[n // 2]:.1f} s (max {t_ocp[-1]:.1f} s); CEM {t_cem:.1f} s per "
        "extreme |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("robots", nargs="*", default=["humanoid7_foot"])
    ap.add_argument("--requests", type=float, nargs="*", default=[10.0, -10.0])
    ap.add_argument(
        "--impulses",
        action="store_true",
        help="each robot twice, without and with the impact nodes where a contact begins",
    )
    ap.add_argument("--no-cem", action="store_true", help="skip the floor planner's extremes")
    ap.add_argument(
        "--threads-probe",
        action="store_true",
        help="only time the problem's calc + calcDiff with 1 and 2 OpenMP threads",
    )
    args = ap.parse_args()
    if args.threads_probe:
        for name in args.robots:
            threads_probe(name)
        return
    for name in args.robots:
        for imp in (False, True) if args.impulses else (False,):
            bench(name, args.requests, impulses=imp, cem=not args.no_cem)


if __name__ == "__main__":
    main()
