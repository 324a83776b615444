"""The safe-fall OCP on Crocoddyl's compiled dynamics vs impctl's Python differential model.

The same problem both ways, in the same run: :class:`impctl.safe_fall.ocp.box_fddp.CrocoddylFallOCP`
with ``dynamics="compiled"`` (Crocoddyl's ``DifferentialActionModelFreeFwdDynamics``, its
control and state residuals) and ``dynamics="python"`` (``FallDynamics`` on ``pin.aba`` and
``pin.computeABADerivatives``). The two models are equal term by term
(``tests/test_safe_fall_ocp_crocoddyl.py``), so box-FDDP takes the same iterations to the same
torques up to rounding, which the iterations amplify; the bench prints, per robot:

* ``node``: one RK4 node's ``calc`` + ``calcDiff`` [µs] (the running model only);
* ``solve``: one box-FDDP solve of one shooting problem (tracking ψ_ref + ``--change``, the
  continuation's first problem: barrier weight 1e3, no coast), from zero torques, same
  iterations both ways [CPU s];
* ``FallOCP.solve``: the whole tracked request (barrier continuation, coast, target
  correction and the event-based replays in Python, which do not change with the dynamics)
  [CPU s];

each with the ratio python / compiled, and the solve's torque difference relative to its peak;
``terminal``: the share of the compiled solve's CPU time spent inside the terminal node's
Python ``calc`` / ``calcDiff`` bodies (ψ and φ at the event, the same code in both variants;
the crossing from C++ into Python and back is not counted, so this is a lower bound of what a
compiled terminal would save);
``compiled terminal``: the same solve and ``FallOCP.solve`` with ``terminal="compiled"``
(:func:`~impctl.safe_fall.ocp.dynamics.compiled_terminal_model`: nothing in Python per
iteration), its ratio to the Python model, and the replayed change.
``--integrator euler`` poses the same nodes with explicit Euler, whose derivative is the
model's alone: it shows how much of a node's time is RK4's own chain rule, the same C++ code
for both dynamics.
Medians of ``--repeat`` runs, CPU time (``time.process_time``); one process, one thread.

Run: ``PYTHONPATH=src python bench/bench_ocp_dynamics.py [--robots NAME ...] [--change DEG]``
(needs the ``ocp`` extra; 5–10 min on 2 loaded cores, Talos the longest).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from typing import Any

import numpy as np

from impctl.robot import load_robot
from impctl.safe_fall.ocp.box_fddp import CrocoddylFallOCP
from impctl.safe_fall.ocp.common import import_crocoddyl
from impctl.safe_fall.ocp.dynamics import solver_types
from impctl.safe_fall.ocp.pairing import installed_versions
from impctl.safe_fall.ocp.problem import FallOCP
from impctl.safe_fall.point_foot.nominal import default_fall_direction
from impctl.safe_fall.run import initial_state

ROBOTS = ("humanoid7_foot", "g1_29dof_rev_1_0", "talos_reduced", "icub_reduced")


def _cpu(f: Any, repeat: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeat):
        c0 = time.process_time()
        out = f()
        times.append(time.process_time() - c0)
    return statistics.median(times), out


def _node_us(c: CrocoddylFallOCP, problem: Any, n: int) -> float:
    model = problem.runningModels[0]
    data = model.createData()
    x = np.asarray(problem.x0)
    u = np.zeros(c.nu)
    c0 = time.process_time()
    for _ in range(n):
        model.calc(data, x, u)
        model.calcDiff(data, x, u)
    return 1e6 * (time.process_time() - c0) / n


def _terminal_share(c: CrocoddylFallOCP, problem: Any, max_iter: int) -> float:
    """Share of one compiled solve's CPU time in the Python terminal node (module docstring)."""
    cr = import_crocoddyl()
    cls = solver_types()
    spent = [0.0]
    calc, calc_diff = cls.calc, cls.calcDiff

    def timed(f: Any) -> Any:
        def g(self: Any, data: Any, x: Any, u: Any = None) -> None:
            c0 = time.process_time()
            f(self, data, x, u)
            spent[0] += time.process_time() - c0

        return g

    cls.calc, cls.calcDiff = timed(calc), timed(calc_diff)
    try:
        solver = cr.SolverBoxFDDP(problem)
        us = [np.zeros(c.nu)] * c.N
        c0 = time.process_time()
        solver.solve(list(problem.rollout(us)), us, max_iter, True, 1e-9)
        total = time.process_time() - c0
    finally:
        cls.calc, cls.calcDiff = calc, calc_diff
    return spent[0] / total


def bench_robot(
    name: str, change: float, repeat: int, max_iter: int, integrator: str
) -> dict[str, Any]:
    """Both dynamics on one robot's tracked request (module docstring)."""
    cr = import_crocoddyl()
    robot = load_robot(name)
    _, qA, vA = default_fall_direction(robot, *initial_state(robot))
    task = FallOCP(robot, qA, vA, solver="crocoddyl")
    out: dict[str, Any] = {"robot": name, "nv": robot.nv, "guard": task.dynamics_check}
    for variant in ("compiled", "python", "compiled_terminal"):
        dyn = "python" if variant == "python" else "compiled"
        term = "compiled" if variant == "compiled_terminal" else "python"
        c = CrocoddylFallOCP(task, dynamics=dyn, integrator=integrator, terminal=term)
        problem = c._problem(task.psi_ref + math.radians(change), 1e-4, 1e3, 1.0, 0.005, (0, 0.0))

        def solve(c: CrocoddylFallOCP = c, problem: Any = problem) -> tuple[int, np.ndarray]:
            solver = cr.SolverBoxFDDP(problem)
            us = [np.zeros(c.nu)] * c.N
            solver.solve(list(problem.rollout(us)), us, max_iter, True, 1e-9)
            return solver.iter, c._active([np.array(u) for u in solver.us])

        t_solve, (it, U) = _cpu(solve, repeat)
        t_full, res = _cpu(
            lambda dyn=dyn, term=term: task.solve(
                target_change_deg=change, dynamics=dyn, integrator=integrator, terminal=term
            ),
            repeat,
        )
        out[variant] = {
            "terminal_share": _terminal_share(c, problem, max_iter),
            "node_us": _node_us(c, problem, 200),
            "solve_s": t_solve,
            "iterations": it,
            "torques": U,
            "full_s": t_full,
            "full": res,
            "nodes": c.N,
        }
    return out


def main() -> None:
    """Run the bench and print the table (module docstring)."""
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
    print(
        f"crocoddyl {v['crocoddyl']} / libcrocoddyl {v['libcrocoddyl']}, pin {v['pin']} / "
        f"libpinocchio {v['libpinocchio']}; {args.integrator} nodes; CPU s, median of "
        f"{args.repeat}"
    )
    head = (
        "robot", "nv", "N", "guard aba/contact", "node µs c/py (×)", "solve s c/py (×)",
        "iters", "max|ΔU|/max|U|", "FallOCP.solve s c/py (×)", "change c/py [deg]",
        "terminal % of the compiled solve",
        "compiled terminal: solve s (× py), FallOCP.solve s (× py), change",
    )  # fmt: skip
    print(" | ".join(head))
    ratios, ratios_t = [], []
    for name in args.robots:
        r = bench_robot(name, args.change, args.repeat, args.max_iter, args.integrator)
        c, p, t = r["compiled"], r["python"], r["compiled_terminal"]
        # the models agree to rounding, which box-FDDP's iterations amplify (iCub: 1e-14 in the
        # first cost, 2e-6 in the last): the torques' difference relative to their peak
        diff = float(np.max(np.abs(c["torques"] - p["torques"]))) / max(
            1e-300, float(np.max(np.abs(p["torques"])))
        )
        g = r["guard"]
        ratios.append((p["solve_s"] / c["solve_s"], p["full_s"] / c["full_s"]))
        print(
            f"{name} | {r['nv']} | {c['nodes']} | {g.aba_error:.0e}/{g.contact_error:.0e} | "
            f"{c['node_us']:.0f}/{p['node_us']:.0f} ({p['node_us'] / c['node_us']:.1f}×) | "
            f"{c['solve_s']:.3f}/{p['solve_s']:.3f} ({ratios[-1][0]:.1f}×) | "
            f"{c['iterations']}/{p['iterations']} | {diff:.0e} | "
            f"{c['full_s']:.2f}/{p['full_s']:.2f} ({ratios[-1][1]:.1f}×) | "
            f"{c['full'].change_deg:+.3f}/{p['full'].change_deg:+.3f} | "
            f"{100 * c['terminal_share']:.0f} % | "
            f"{t['solve_s']:.3f} ({p['solve_s'] / t['solve_s']:.1f}×), "
            f"{t['full_s']:.2f} ({p['full_s'] / t['full_s']:.1f}×), {t['full'].change_deg:+.3f}"
        )
        ratios_t.append((p["solve_s"] / t["solve_s"], p["full_s"] / t["full_s"]))
    geo = [
        math.exp(statistics.fmean(math.log(x) for x in col)) for col in zip(*ratios, strict=True)
    ]
    print(f"geometric mean ratio: solve {geo[0]:.1f}×, FallOCP.solve {geo[1]:.1f}×")
    geo = [
        math.exp(statistics.fmean(math.log(x) for x in col)) for col in zip(*ratios_t, strict=True)
    ]
    print(
        f"with the compiled terminal: solve {geo[0]:.1f}×, FallOCP.solve {geo[1]:.1f}× "
        "(python / compiled terminal)"
    )


if __name__ == "__main__":
    main()
