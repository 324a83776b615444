"""The floor planner: its rollout rate vs bare ``mujoco.rollout``, its online decision vs the
point-foot look-up, and the CEM vs random search on the same budget.

Run on demand: ``PYTHONPATH=src python bench/bench_floor_planner.py [--library LIB]``.

In one run, on one machine:

* **rollout rate**: batches of 64 profiles from the detection state through
  :meth:`FloorRollouts.run` (knots → controls, ``mujoco.rollout``, landing directions and limit
  checks) against ``mujoco.rollout`` alone on the same start states and precomputed controls,
  interleaved, 2 threads each; prints rollouts per second and their ratio (impctl / bare);
* **online decision**: p50/p99 of :meth:`FloorLibrary.decide` (a look-up, no rollout) on
  held-out states of the library's box and random requests inside its range, beside the
  point-foot planner's ``SafeFallPlanner.decide`` (the seed's Step B on its default library)
  timed in the same run; ratio of the p99s;
* **optimiser comparison**: the CEM and uniform random search with the same rollout budget,
  for both extremes of the range and for three direction requests on the nominal state.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from impctl.robot import load_robot
from impctl.safe_fall.floor.cem import cem_search, random_search
from impctl.safe_fall.floor.floor_library import read_floor_library
from impctl.safe_fall.floor.mujoco_model import build_contact_model
from impctl.safe_fall.floor.profiles import FloorRollouts, knot_controls
from impctl.safe_fall.point_foot.nominal import default_fall_direction
from impctl.safe_fall.point_foot.online import SafeFallPlanner
from impctl.safe_fall.run import default_library, initial_state


def rollout_rate(fr: FloorRollouts, batches: int, rng: np.random.Generator) -> None:
    """impctl's rollouts per second vs bare mujoco.rollout (same states, same controls)."""
    m = fr.cm.model
    shape = (64, len(fr.effort), fr.knots)
    t_ours, t_bare = [], []
    for _ in range(batches):
        X = rng.uniform(-0.3, 0.3, shape)
        motor = knot_controls(X, fr.torque_scale, fr.duration, fr.dt, fr.nstep)
        on = (np.arange(fr.nstep) * fr.dt >= fr.duration).astype(float)
        ctrl = np.ascontiguousarray(
            np.concatenate([motor, np.broadcast_to(on[None, :, None], motor.shape)], axis=2)
        )
        start = np.tile(fr.start, (64, 1))
        t0 = time.perf_counter()
        mj_rollout.rollout(m, fr.datas, start, ctrl)
        t_bare.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        fr.run(X)
        t_ours.append(time.perf_counter() - t0)
    ours, bare = 64 / np.median(t_ours), 64 / np.median(t_bare)
    print(
        f"rollouts of {fr.nstep} steps ({fr.nstep * fr.dt:.2f} s), batches of 64, 2 threads, "
        f"median of {batches}: impctl {ours:.1f}/s, bare mujoco.rollout {bare:.1f}/s, "
        f"ratio {ours / bare:.3f}"
    )


def online(lib_path: Path, robot, cm, q0, v0, queries: int, rng: np.random.Generator) -> None:
    """p50/p99 of the floor look-up beside the point-foot decision, same run."""
    from floor_study import lookup_times  # this folder's script (run from here)

    from impctl.commands.safe_fall.floor import _check_fits

    lib = _check_fits(read_floor_library(lib_path), robot, len(q0), len(v0))
    lk = lookup_times(lib, robot, q0, v0, queries)  # requests from each state's promise
    point = load_robot("humanoid7")
    pq, pv = initial_state(point)
    base = default_library(point, pq, pv, 20.0, workers=2)
    planner = SafeFallPlanner(point, base)
    _, qA, vA = default_fall_direction(point, pq, pv)
    pf_us, pf_cpu = [], []
    for i in range(queries):
        s = 0.02 if i % 10 else 0.5
        q, v = qA + s * rng.standard_normal(6), vA + 10 * s * rng.standard_normal(6)
        c0 = time.thread_time_ns()
        d = planner.decide(q, v)
        pf_cpu.append((time.thread_time_ns() - c0) / 1e3)
        pf_us.append(d.decision_us)
    p50, p99 = np.percentile(pf_us, [50, 99])
    f99 = lk["p99_us"]
    print(
        f"online decision, {lk['queries_timed']} held-out floor queries ({len(lib.arrays['q'])} "
        f"states) / {queries} point-foot queries ({len(base)} states): floor look-up p50 "
        f"{lk['p50_us']:.1f} µs p99 {f99:.1f} µs; point-foot decide p50 {p50:.1f} µs p99 "
        f"{p99:.1f} µs; p99 ratio floor/point-foot {f99 / p99:.2f}"
    )
    c99 = np.percentile(pf_cpu, 99)
    print(
        f"  thread CPU time (what descheduling does not inflate): floor p99 "
        f"{lk['thread_cpu_p99_us']:.1f} µs; point-foot p99 {c99:.1f} µs; p99 ratio "
        f"{lk['thread_cpu_p99_us'] / c99:.2f}"
    )


def optimisers(fr: FloorRollouts, budget: int) -> None:
    """The CEM vs uniform random search on the same rollout budget."""
    pop = 32
    iters = max(1, budget // pop)
    goals = [("extreme", 1.0), ("extreme", -1.0)] + [
        ("direction", fr.psi_default + math.radians(d)) for d in (-4.0, 2.0, 6.0)
    ]
    for goal in goals:
        t0 = time.perf_counter()
        c = cem_search(fr, goal, population=pop, iterations=iters, sigma=0.3)
        tc = time.perf_counter() - t0
        t0 = time.perf_counter()
        r = random_search(fr, goal, rollouts=pop * iters, spread=0.3, batch=pop)
        tr = time.perf_counter() - t0
        what = (
            f"extreme {goal[1]:+.0f}"
            if goal[0] == "extreme"
            else f"request {math.degrees(goal[1] - fr.psi_default):+.1f} deg"
        )
        unit = "change" if goal[0] == "extreme" else "miss"
        cv = math.degrees(c.change if goal[0] == "extreme" else c.cost)
        rv = math.degrees(r.change if goal[0] == "extreme" else r.cost)
        print(
            f"  {what:<20} {pop * iters} rollouts: CEM {unit} {cv:+7.2f} deg "
            f"(feasible {c.feasible}, {tc:.1f} s) | random {unit} {rv:+7.2f} deg "
            f"(feasible {r.feasible}, {tr:.1f} s)"
        )


def main() -> None:
    """Run the three measurements (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="humanoid7_foot")
    ap.add_argument("--library", type=Path, help="a floor library (safe-fall floor plan)")
    ap.add_argument("--batches", type=int, default=5)
    ap.add_argument("--queries", type=int, default=2000)
    ap.add_argument("--budget", type=int, default=192)
    args = ap.parse_args()
    robot = load_robot(args.robot)
    cm = build_contact_model(robot, every_body_pushes=True, timestep=1e-3)
    q0, v0 = initial_state(robot)
    fr = FloorRollouts(cm, q0, v0)
    rng = np.random.default_rng(0)
    print(f"{robot.name}, MuJoCo {mujoco.__version__}")
    rollout_rate(fr, args.batches, rng)
    if args.library is not None:
        online(args.library, robot, cm, q0, v0, args.queries, rng)
    print("optimisers on the nominal detection state (CEM population 32; random in +-0.3):")
    optimisers(fr, args.budget)


if __name__ == "__main__":
    main()
