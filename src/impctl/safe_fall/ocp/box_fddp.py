"""The safe-fall OCP (:mod:`impctl.safe_fall.ocp.problem`) posed for Crocoddyl's box-FDDP.

The task is :class:`~impctl.safe_fall.ocp.problem.FallOCP`'s: from the state at φ̄_A, active torques
within the URDF effort limits and active velocities within the URDF velocity limits change the
fall direction ψ at φ̄_E (Eqs. 5.4, 5.17). Transcription (multiple shooting):

* N nodes of Δt = T/N on the torque horizon T = ``FallOCP.horizon`` (the zero-torque fall's
  A → E time), one control per node, then a coast of zero-torque nodes (controls boxed to 0)
  up to the replay's event time t_E (a fixed point: re-posed after each solve until the end of
  the coast is within ``coast_tol`` of t_E), so the terminal node *is* the event φ = φ̄_E;
* dynamics and running costs: Crocoddyl's compiled ``DifferentialActionModelFreeFwdDynamics``
  (:func:`~impctl.safe_fall.ocp.dynamics.compiled_running_model`: nv controls, the passive
  ones boxed to zero) where the guard of :mod:`impctl.safe_fall.ocp.pairing` passes — Crocoddyl
  on the Pinocchio it was built for —, else the Python ``FallDynamics``
  (:func:`~impctl.safe_fall.ocp.dynamics.solver_types`: a ``DifferentialActionModelAbstract``
  on a ``StateVector``, q̈ = ``pin.aba``(q, v, S u), S selecting ``robot.active_idx``, with
  ``pin.computeABADerivatives``), the same model term by term; the terminal node is
  ``FallDynamics`` (ψ, φ, once per iteration), or with ``terminal="compiled"`` Crocoddyl's
  CoM-position residual in the world turned by −ψ*
  (:func:`~impctl.safe_fall.ocp.dynamics.compiled_terminal_model`, its first-order model).
  Integrated by Crocoddyl's RK4 (``IntegratedActionModelRK``) or explicit Euler;
* control box = ± ``robot.effort_limit`` (box-FDDP's projected Newton step);
* velocity limits as a soft quadratic barrier ½ w_b Σ ((|v_a| − (1 − margin) v̄)₊ / v̄)² at every
  node, w_b raised ×10 (warm-started) until the replay keeps max |v_a|/v̄ ≤ 1 + ``velocity_tol``;
  at ``barrier_max`` the nodes hold the bound but the replay's peak lies between them, so the
  node interval is halved (up to ``refine`` × N), then the bound tightened;
* terminal cost ½ (180/π)² [wrap(ψ(q) − ψ*)² + w_φ (φ(q) − φ̄_E)²] (deg²), ψ, φ and their
  exact gradients from ``pin.jacobianCenterOfMass``
  (:func:`~impctl.safe_fall.ocp.common.fall_angles`),
  Gauss–Newton Hessian; running cost ½ w_u Σ (τ/τ̄)² with w_u = 2 ``effort_weight`` n_knots / T,
  the same regularisation as SLSQP's ``effort_weight`` Σ over its knots.

What is *reported* is always the event-based replay of :meth:`FallOCP.rollout` (torques held per
node, zero after the horizon, RK4 with a step that divides Δt, until φ = φ̄_E), as SLSQP's; of
the solves of the continuation, the best replay within the velocity tolerance is returned. A
tracking miss of the replay is removed by shifting the tracked target and re-solving from the
last answer (``corrections`` times at most). A range end is a far target ψ_ref ± ``far_deg``
tracked within the box and the barrier (the quadratic's gradient is nearly constant there:
almost a linear terminal cost). More controls than SLSQP's 8 knots (one per ~5 ms): the
optimum can be larger.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import OcpSolverError
from impctl.safe_fall.ocp.common import FallTask, OcpResult, import_crocoddyl, set_threads
from impctl.safe_fall.ocp.dynamics import (
    compiled_running_model,
    compiled_terminal_model,
    control_bounds,
    solver_types,
    turned_state,
)
from impctl.safe_fall.point_foot.online import wrap_angle

__all__ = ["CrocoddylFallOCP"]

FloatArray = NDArray[np.float64]


class CrocoddylFallOCP:
    """The task of a :class:`~impctl.safe_fall.ocp.problem.FallOCP` on Crocoddyl (module docstring).

    Args:
        task: The task (robot, state at φ̄_A, horizon, ψ_ref, the replay).
        nodes: Shooting nodes N of the torque horizon (default: one per ~5 ms, at least 8).
        integrator: ``"rk4"`` or ``"euler"``.
        dynamics: ``"compiled"`` or ``"python"`` running models (default: the task's choice,
            ``FallOCP.dynamics``, made by its guard).
        terminal: ``"python"`` (``FallDynamics``: ψ and φ exactly, the default) or
            ``"compiled"`` (:func:`~impctl.safe_fall.ocp.dynamics.compiled_terminal_model`: a
            CoM-position residual in the world turned by −ψ*; only where the task's guard
            passed, ``task.dynamics == "compiled"``; with ``dynamics="python"`` it poses the
            same problem as the compiled dynamics with it, for the bench's comparison).
        threads: OpenMP threads over the nodes (:func:`.common.set_threads`); default 1:
            the wheel's default 2 made the solve slower on 2 shared cores (bench).
    """

    def __init__(
        self,
        task: FallTask,
        *,
        nodes: int | None = None,
        integrator: str = "rk4",
        dynamics: str | None = None,
        terminal: str = "python",
        threads: int = 1,
    ) -> None:
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise OcpSolverError(f"threads must be a whole number >= 1, got {threads!r}")
        self.threads = threads
        if integrator not in ("rk4", "euler"):
            raise OcpSolverError(f"unknown integrator {integrator!r}: use rk4 or euler")
        self.crocoddyl = import_crocoddyl()
        if task.model.nq != task.model.nv:
            raise OcpSolverError(
                f"{task.robot.name}: the Crocoddyl OCP needs a model with nq = nv (revolute and "
                f"prismatic joints only), this one has nq = {task.model.nq}, nv = "
                f"{task.model.nv}: use --solver slsqp"
            )
        self.task = task
        self.dynamics = task.dynamics if dynamics is None else dynamics
        if self.dynamics not in ("compiled", "python"):
            raise OcpSolverError(f"unknown dynamics {self.dynamics!r}: use compiled or python")
        self.compiled = self.dynamics == "compiled"
        if terminal not in ("python", "compiled") or (
            terminal == "compiled" and task.dynamics != "compiled"
        ):
            raise OcpSolverError(
                f"terminal {terminal!r}: use python, or compiled where the task's guard passed "
                "(FallOCP.dynamics == 'compiled')"
            )
        self.terminal = terminal
        self.turn = 0.0  # [rad] the world's turn of the last problem (compiled terminal)
        self.nu = task.model.nv if self.compiled else task.na
        self.T = float(task.horizon)
        n = max(8, round(self.T / 0.005)) if nodes is None else int(nodes)
        if n < 1:
            raise OcpSolverError(f"nodes must be >= 1, got {n}")
        self._set_nodes(n)
        self.integrator = integrator

    def _set_nodes(self, n: int) -> None:
        self.N = n
        self.node_dt = self.T / n
        # replay step: the largest that divides the node interval and is <= the task's step
        self.substeps = max(1, math.ceil(self.node_dt / self.task.dt - 1e-9))
        self.replay_dt = self.node_dt / self.substeps

    def _problem(
        self,
        psi_target: float,
        effort_weight: float,
        barrier_weight: float,
        phi_weight: float,
        margin: float,
        coast: tuple[int, float],
    ) -> Any:
        cr = self.crocoddyl
        task = self.task
        Dynamics = solver_types()
        # SLSQP's effort_weight Σ over n_knots of (τ/τ̄)² as an integral: × n_knots / T, and
        # ½ w in the model's cost
        w_u = 2.0 * effort_weight * task.n_knots / self.T

        def integrated(dam: Any, dt: float) -> Any:
            if self.integrator == "rk4":
                return cr.IntegratedActionModelRK(dam, cr.RKType.four, dt)
            return cr.IntegratedActionModelEuler(dam, dt)

        def running(w: float) -> Any:
            if self.compiled:
                return compiled_running_model(
                    task, effort_weight=w, barrier_weight=barrier_weight, margin=margin
                )
            return Dynamics(
                task, terminal=False, effort_weight=w, barrier_weight=barrier_weight, margin=margin
            )

        run = integrated(running(w_u), self.node_dt)
        run.u_lb, run.u_ub = control_bounds(task, compiled=self.compiled)
        models = [run] * self.N
        if coast[0] > 0:
            free = integrated(running(0.0), coast[1])
            free.u_lb, free.u_ub = control_bounds(task, compiled=self.compiled, coast=True)
            models += [free] * coast[0]
        if self.terminal == "compiled":
            self.turn = -psi_target
            c = pin.centerOfMass(task.model, task.model.createData(), task.q_A)
            end = compiled_terminal_model(
                task,
                barrier_weight=barrier_weight * self.node_dt,
                margin=margin,
                phi_weight=phi_weight,
                rho=float(np.linalg.norm(c - np.asarray(task.c0))),
            )
            x0 = turned_state(task, self.turn)
            problem = cr.ShootingProblem(x0, models, integrated(end, 0.0))
            set_threads(problem, self.threads)
            return problem
        end = Dynamics(
            task,
            terminal=True,
            effort_weight=0.0,
            barrier_weight=barrier_weight * self.node_dt,
            margin=margin,
            psi_target=psi_target,
            phi_weight=phi_weight,
        )
        x0 = np.concatenate([task.q_A, task.v_A])
        problem = cr.ShootingProblem(x0, models, integrated(end, 0.0))
        set_threads(problem, self.threads)
        return problem

    def _coast(self, t_end: float) -> tuple[int, float]:
        """(nodes, step) of the zero-torque coast from the horizon T to ``t_end``."""
        if t_end <= self.T + 1e-9:
            return 0, 0.0
        n_c = max(1, math.ceil((t_end - self.T) / self.node_dt - 1e-9))
        return n_c, (t_end - self.T) / n_c

    def _control(self, tau_active: FloatArray) -> FloatArray:
        """A node's control from the active torques (the compiled model's nv torques)."""
        if not self.compiled:
            return np.asarray(tau_active, float).copy()
        u = np.zeros(self.nu)
        u[np.asarray(self.task.a, int)] = tau_active
        return u

    def _active(self, us: list[FloatArray]) -> FloatArray:
        """The active torques (N, n_a) of per-node controls."""
        U = np.array(us, float).reshape(len(us), self.nu)
        return U[:, np.asarray(self.task.a, int)] if self.compiled else U

    def replay(self, us: FloatArray) -> tuple[float, float, FloatArray, FloatArray, float]:
        """:meth:`FallOCP.rollout` of per-node torques ``us`` (N, n_a): the measured fall."""
        return self.task.rollout(np.asarray(us, float).ravel(), n_knots=self.N, dt=self.replay_dt)

    def solve(
        self,
        *,
        target_change_deg: float | None = None,
        direction: int = +1,
        effort_weight: float = 1e-4,
        max_iter: int = 100,
        x0: FloatArray | None = None,
        phi_weight: float | None = None,
        far_deg: float = 60.0,
        margin: float = 0.005,
        velocity_tol: float = 0.01,
        barrier_start: float = 1e3,
        barrier_max: float = 1e6,
        corrections: int = 4,
        tol_deg: float = 0.02,
        coast_tol: float = 2e-4,
        max_coast: int = 3,
        refine: int = 4,
        max_solves: int = 12,
    ) -> OcpResult:
        """Box-FDDP for a target change (tracking) or the extreme change in ``direction``.

        Args:
            target_change_deg: ψ_E − ψ_ref to reach [deg]; None: the extreme in ``direction``.
            direction: +1 or −1 (without a target).
            effort_weight: Torque regularisation (the same meaning as SLSQP's, module docstring).
            max_iter: Box-FDDP iterations per solve.
            x0: Start, normalised knot torques (n_knots · n_a) held over their nodes.
            phi_weight: Weight w_φ of (φ(q_T) − φ̄_E)² relative to (ψ_T − ψ*)². Default: 100
                for a range end, whose far target is otherwise reached by a terminal node past
                the event (the predicted ψ_T then overstates the replay: G1 +13.95° predicted,
                +12.30° replayed with 1, +19.49° replayed with 100), and 1 for tracking, whose
                target correction absorbs the prediction's error while a strong pin holds the
                event at the horizon's end (Talos −2.67° requested: about −2.6° reached with
                100, −2.67° with 1).
            far_deg: Distance of the far target of a range end from ψ_ref [deg].
            margin: The barrier starts at (1 − margin) v̄.
            velocity_tol: Accepted replayed max |v_a|/v̄ − 1 (the barrier is soft).
            barrier_start: First barrier weight w_b.
            barrier_max: Largest barrier weight w_b.
            corrections: Re-solves with the target shifted by the replay's miss (tracking).
            tol_deg: The miss below which no correction is made [deg].
            coast_tol: Accepted |t_E − end of the coast| [s].
            max_coast: Re-posings of the coast at most (a longer fall turns ψ further, so the
                fixed point creeps; each replay is kept if it is better).
            refine: The node interval may be halved until N is ``refine`` times the first N
                when the replay exceeds the velocity limits at the largest barrier weight; then
                the barrier's bound is tightened by the excess (at most by 20 %).
            max_solves: Box-FDDP solves at most (coast, barrier and target updates).
        """
        t0, c0 = time.perf_counter(), time.process_time()
        task = self.task
        n0 = task.rollouts
        cr = self.crocoddyl
        if x0 is None:
            us = [np.zeros(self.nu) for _ in range(self.N)]
        else:
            knots = np.clip(np.asarray(x0, float), -1, 1).reshape(task.n_knots, task.na)
            node_knot = np.minimum(
                ((np.arange(self.N) + 0.5) / self.N * task.n_knots).astype(int), task.n_knots - 1
            )
            us = [self._control(knots[k] * task.effort) for k in node_knot]
        if target_change_deg is None:
            aim = direction * far_deg
            corrections = 0
        else:
            aim = float(target_change_deg)
        if phi_weight is None:
            phi_weight = 100.0 if target_change_deg is None else 1.0
        w_bar = barrier_start
        n_first = self.N
        total_it = 0
        coast = (0, 0.0)
        coast_updates = 0
        best: tuple[float, dict[str, Any]] | None = None
        last: dict[str, Any] = {}
        for _ in range(max_solves):
            problem = self._problem(
                task.psi_ref + math.radians(aim), effort_weight, w_bar, phi_weight, margin, coast
            )
            solver = cr.SolverBoxFDDP(problem)
            uu = us[: self.N] + [np.zeros(self.nu)] * coast[0]
            converged = bool(solver.solve(list(problem.rollout(uu)), uu, max_iter, True, 1e-9))
            total_it += solver.iter
            us = [np.array(u) for u in solver.us][: self.N]
            psi, tE, vs, imp, work = self.replay(self._active(us))
            vmax = float(np.max(np.abs(vs) / task.vel)) if len(vs) else 0.0
            qT = np.asarray(solver.xs[-1])[: task.model.nq]
            last = {
                "us": self._active(us),
                "replay": (psi, tE, imp, work, vmax),
                "converged": converged,
                "stop": float(solver.stop),
                "th_stop": float(solver.th_stop),
                "w_bar": w_bar,
                "margin": margin,
                "predicted": math.degrees(
                    wrap_angle(task.angles(qT)[1] - self.turn - task.psi_ref)
                ),
            }
            if not math.isfinite(psi):  # the replay never reaches φ̄_E: too violent a fall
                if w_bar >= barrier_max:
                    break
                w_bar = min(10.0 * w_bar, barrier_max)
                us = [np.zeros(self.nu) for _ in range(self.N)]
                continue
            change = math.degrees(wrap_angle(psi - task.psi_ref))
            if vmax <= 1.0 + velocity_tol:  # every replay is a real fall: keep the best one
                score = (
                    direction * change
                    if target_change_deg is None
                    else -abs(change - target_change_deg)
                )
                if best is None or score > best[0]:
                    best = (score, last)
            again = False
            # the coast after the torque horizon: to the replay's event (fixed point)
            if (
                coast_updates < max_coast
                and abs(max(tE, self.T) - self.T - coast[0] * coast[1]) > coast_tol
            ):
                coast = self._coast(max(tE, self.T))
                coast_updates += 1
                again = True
            if vmax > 1.0 + velocity_tol:
                if w_bar < barrier_max:
                    w_bar = min(10.0 * w_bar, barrier_max)
                elif self.N < refine * n_first:
                    # the barrier holds at the nodes, the peak lies between them (or the node's
                    # RK4 step is too coarse at that speed): halve the node interval
                    us = [u for u in us for _ in range(2)]
                    t_end = self.T + coast[0] * coast[1]
                    self._set_nodes(2 * self.N)
                    coast = self._coast(t_end)
                else:
                    margin = min(margin + (vmax - 1.0), 0.2)
                again = True
            if corrections > 0 and target_change_deg is not None:
                miss = change - target_change_deg
                if abs(miss) > tol_deg:
                    aim -= miss
                    corrections -= 1
                    again = True
            if not again:
                break
        pick = last if best is None else best[1]
        psi, tE, imp, work, vmax = pick["replay"]
        U = pick["us"]
        change = math.degrees(wrap_angle(psi - task.psi_ref)) if math.isfinite(psi) else math.nan
        return OcpResult(
            change_deg=change,
            torques=U,
            t_E=float(tE),
            impulse_Nms=imp,
            work_J=float(work),
            max_torque_ratio=float(np.max(np.abs(U) / task.effort)) if U.size else 0.0,
            max_velocity_ratio=vmax,
            solve_seconds=time.perf_counter() - t0,
            rollouts=task.rollouts - n0,
            success=pick["converged"],
            message=(
                f"box-FDDP {'converged' if pick['converged'] else 'stopped'} (stop "
                f"{pick['stop']:.2e}, th_stop {pick['th_stop']:.0e}); barrier weight "
                f"{pick['w_bar']:.0e}, margin {pick['margin']:.3f}; {self.N} nodes "
                f"{self.integrator}, {self.dynamics} dynamics; CPU "
                f"{time.process_time() - c0:.2f} s"
            ),
            iterations=int(total_it),
            kkt_residual=pick["stop"],
            solver="crocoddyl",
            predicted_change_deg=pick["predicted"],
        )
