"""The safe-fall OCP on Crocoddyl's compiled dynamics vs impctl's Python differential model.

The same problem both ways, in the same run: :class:`impctl.safe_fall.ocp.box_fddp.CrocoddylFallOCP`
with ``dynamics="compiled"`` (Crocoddyl's ``DifferentialActionModelFreeFwdDynamics``, its
control and state residuals) and ``dynamics="python"`` (``FallDynamics`` on ``pin.aba`` and
``pin.computeABADerivatives``). The running models are equal term by term
(``tests/test_safe_fall_ocp_crocoddyl.py``), so box-FDDP takes the same iterations (printed for
both) to the same torques up to rounding. One solve is one box-FDDP solve of the tracked request's
first problem (ψ_ref + ``--change``, barrier weight 1e3, no coast) from zero torques.

**Single-threaded** (``ShootingProblem.nthreads = 1``; CPU time, ``time.process_time``), per
robot, two problems, each posed with both dynamics:

* ``angle terminal``: the default problem, its terminal node ψ and φ in Python (``FallDynamics``)
  for both;
* ``CoM terminal``: ``terminal="compiled"``
  (:func:`~impctl.safe_fall.ocp.dynamics.compiled_terminal_model`) for both, so that with the
  compiled dynamics nothing of an iteration runs in Python;

and **Amdahl's bound** of each: with T_c, T_p the two solve times, c, p one differential model's
``calc`` + ``calcDiff`` (µs, at the solve's start state), the solve makes
k = (T_p − T_c) / (p − c) model evaluations, so T_c − k c of the compiled solve is not the
dynamics (the integrator's chain rule, the backward pass, the line search, the terminal) and
T_p / (T_c − k c) is the ratio a free dynamics would reach. ``node``: one integrated node's
``calc`` + ``calcDiff`` (µs) both ways.

**Threads** (measured first, wall time, ``time.perf_counter``): the CoM-terminal problem on the
compiled dynamics with ``nthreads`` = 1 and = the machine's cores, against the single-threaded
Python model. The wheel parallelises ``calc`` / ``calcDiff`` over the nodes with OpenMP, but
only until a problem holding a Python model exists in the process (from then on every problem
runs on one thread), so this part runs before any other; the threads actually granted are
printed. The angle terminal (a Python node) and the Python model run on one thread only (GIL).

Medians of ``--repeat`` runs. Run: ``PYTHONPATH=src python bench/bench_ocp_dynamics.py
[--robots NAME ...] [--change DEG] [--integrator euler]`` (needs the ``ocp`` extra; 10–45 min on
2 loaded cores, Talos the longest).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from typing import Any

import numpy as np

from impctl.robot import load_robot
from impctl.safe_fall.ocp.box_fddp import CrocoddylFallOCP
from impctl.safe_fall.ocp.common import import_crocoddyl
from impctl.safe_fall.ocp.pairing import installed_versions
from impctl.safe_fall.ocp.problem import FallOCP
from impctl.safe_fall.point_foot.nominal import default_fall_direction
from impctl.safe_fall.run import initial_state

ROBOTS = ("humanoid7_foot", "g1_29dof_rev_1_0", "talos_reduced", "icub_reduced")


def _median(f: Any, repeat: int) -> tuple[float, float, Any]:
    """Median CPU and wall time of ``repeat`` calls [s], and the last answer."""
    cpu, wall, out = [], [], None
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        out = f()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return statistics.median(cpu), statistics.median(wall), out


def _task(name: str) -> FallOCP:
    robot = load_robot(name)
    _, qA, vA = default_fall_direction(robot, *initial_state(robot))
    return FallOCP(robot, qA, vA, solver="crocoddyl")


def _posed(task: FallOCP, dyn: str, term: str, integrator: str, change: float, threads: int):
    c = CrocoddylFallOCP(task, dynamics=dyn, integrator=integrator, terminal=term, threads=threads)
    problem = c._problem(task.psi_ref + math.radians(change), 1e-4, 1e3, 1.0, 0.005, (0, 0.0))
    return c, problem


def _solver(c: CrocoddylFallOCP, problem: Any, max_iter: int) -> Any:
    cr = import_crocoddyl()
    solver = cr.SolverBoxFDDP(problem)
    us = [np.zeros(c.nu)] * c.N
    solver.solve(list(problem.rollout(us)), us, max_iter, True, 1e-9)
    return solver


def _per_call_us(f: Any, n: int) -> float:
    best = math.inf
    for _ in range(3):
        c0 = time.process_time()
        for _ in range(n):
            f()
        best = min(best, (time.process_time() - c0) / n)
    return 1e6 * best


def _node_us(problem: Any, differential: bool, n: int = 200) -> float:
    """One node's (or its differential model's) calc + calcDiff at the start state [µs]."""
    model = problem.runningModels[0]
    if differential:
        model = model.differential
    data = model.createData()
    x = np.asarray(problem.x0)
    u = np.zeros(model.nu)

    def f() -> None:
        model.calc(data, x, u)
        model.calcDiff(data, x, u)

    return _per_call_us(f, n)


def bench_threads(
    name: str, change: float, repeat: int, max_iter: int, integrator: str, cores: int
) -> dict[str, Any]:
    """Wall time of the CoM-terminal solve on the compiled dynamics, 1 and ``cores`` threads."""
    task = _task(name)
    out: dict[str, Any] = {}
    for threads in (cores, 1):
        c, problem = _posed(task, "compiled", "compiled", integrator, change, threads)
        granted = int(problem.nthreads)
        cpu, wall, solver = _median(lambda c=c, p=problem: _solver(c, p, max_iter), repeat)
        out[threads] = {"granted": granted, "wall_s": wall, "cpu_s": cpu, "iterations": solver.iter}
    return out


def bench_robot(
    name: str, change: float, repeat: int, max_iter: int, integrator: str
) -> dict[str, Any]:
    """Both dynamics on the two problems of one robot, one thread (module docstring)."""
    task = _task(name)
    out: dict[str, Any] = {"robot": name, "nv": task.robot.nv, "guard": task.dynamics_check}
    for term in ("python", "compiled"):
        row: dict[str, Any] = {}
        for dyn in ("compiled", "python"):
            c, problem = _posed(task, dyn, term, integrator, change, 1)
            t, wall, solver = _median(lambda c=c, p=problem: _solver(c, p, max_iter), repeat)
            row[dyn] = {
                "solve_s": t,
                "wall_s": wall,
                "iterations": solver.iter,
                "torques": c._active([np.array(u) for u in solver.us]),
                "node_us": _node_us(problem, False),
                "model_us": _node_us(problem, True),
                "threads": int(problem.nthreads),
                "nodes": c.N,
            }
        cc, pp = row["compiled"], row["python"]
        k = (pp["solve_s"] - cc["solve_s"]) / max(1e-12, 1e-6 * (pp["model_us"] - cc["model_us"]))
        rest = cc["solve_s"] - k * 1e-6 * cc["model_us"]
        row["evaluations"] = k
        row["rest_s"] = rest
        row["bound"] = pp["solve_s"] / rest if rest > 0 else math.inf
        out[term] = row
    return out


def _geo(xs: list[float]) -> float:
    return math.exp(statistics.fmean(math.log(x) for x in xs))


def main() -> None:
    """Run the bench and print the tables (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS))
    ap.add_argument("--change", type=float, default=2.0, help="tracked change [deg]")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--max-iter", type=int, default=100, help="box-FDDP iterations per solve")
    ap.add_argument(
        "--integrator",
        choices=("rk4", "euler"),
        default="rk4",
        help="the nodes' integrator (rk4: FallOCP's default; euler: without RK4's own chain rule)",
    )
    args = ap.parse_args()
    v = installed_versions()
    cores = os.cpu_count() or 1
    print(
        f"crocoddyl {v['crocoddyl']} / libcrocoddyl {v['libcrocoddyl']}, pin {v['pin']} / "
        f"libpinocchio {v['libpinocchio']}; {args.integrator} nodes; median of {args.repeat}; "
        f"{cores} cores, load average {os.getloadavg()[0]:.1f} at the start"
    )
    threaded = {
        n: bench_threads(n, args.change, args.repeat, args.max_iter, args.integrator, cores)
        for n in args.robots
    }
    rows = {n: bench_robot(n, args.change, args.repeat, args.max_iter, args.integrator)
            for n in args.robots}  # fmt: skip
    print("\nsingle-threaded, CPU s per solve (compiled / Python, same problem, same run)")
    print(
        "robot | nv | N | guard aba/contact | terminal | iterations c/py | solve s c/py (×) | "
        "node µs c/py (×) | model µs c/py (×) | max|ΔU|/max|U| | model evaluations | "
        "compiled solve outside the dynamics | Amdahl bound"
    )
    ratios: dict[str, list[float]] = {"python": [], "compiled": []}
    for name, r in rows.items():
        g = r["guard"]
        for term in ("python", "compiled"):
            row = r[term]
            c, p = row["compiled"], row["python"]
            diff = float(np.max(np.abs(c["torques"] - p["torques"]))) / max(
                1e-300, float(np.max(np.abs(p["torques"])))
            )
            ratio = p["solve_s"] / c["solve_s"]
            ratios[term].append(ratio)
            print(
                f"{name} | {r['nv']} | {c['nodes']} | {g.aba_error:.0e}/{g.contact_error:.0e} | "
                f"{'angle (Python)' if term == 'python' else 'CoM (compiled)'} | "
                f"{c['iterations']}/{p['iterations']} | "
                f"{c['solve_s']:.3f}/{p['solve_s']:.3f} ({ratio:.1f}×) | "
                f"{c['node_us']:.0f}/{p['node_us']:.0f} ({p['node_us'] / c['node_us']:.1f}×) | "
                f"{c['model_us']:.0f}/{p['model_us']:.0f} ({p['model_us'] / c['model_us']:.1f}×) | "
                f"{diff:.0e} | {row['evaluations']:.0f} | "
                f"{100 * row['rest_s'] / c['solve_s']:.0f} % | {row['bound']:.1f}×"
            )
    print(
        f"geometric mean per solve: angle terminal {_geo(ratios['python']):.1f}×, "
        f"CoM terminal {_geo(ratios['compiled']):.1f}×"
    )
    print(
        f"\nthreads: CoM terminal, compiled dynamics with nthreads = 1 and {cores} (granted), "
        "wall s per solve, vs the Python model's wall s (one thread)"
    )
    wall_ratios = []
    for name, t in threaded.items():
        one, many = t[1], t[cores]
        p = rows[name]["compiled"]["python"]
        wall_ratios.append(p["wall_s"] / many["wall_s"])
        print(
            f"{name} | granted {one['granted']}/{many['granted']} | wall {one['wall_s']:.3f} / "
            f"{many['wall_s']:.3f} s (CPU {one['cpu_s']:.3f} / {many['cpu_s']:.3f} s) | "
            f"iterations {one['iterations']}/{many['iterations']} | Python {p['wall_s']:.3f} s: "
            f"{p['wall_s'] / one['wall_s']:.1f}× / {wall_ratios[-1]:.1f}×"
        )
    print(f"geometric mean, {cores} threads vs the Python model: {_geo(wall_ratios):.1f}×")


if __name__ == "__main__":
    main()
