"""Torque-limited optimal control of the safe-fall task: the baseline for the impulse sets.

The same task as the two impulse sets of Sec. 5.4, posed as an optimal control problem on the
same point-foot model: from the state at φ̄_A, choose the active torques τ(t) within the URDF
effort limits, the active velocities staying within the URDF velocity limits, to change the
fall direction ψ at φ̄_E (Eqs. 5.4, 5.17) — to a target, or as far as possible either way.

Transcription (direct single shooting): τ is piecewise constant on ``n_knots`` equal intervals
of the horizon (default: the zero-torque fall's time from φ̄_A to φ̄_E), zero after it; the fall
is integrated by RK4 with a fixed step until φ = φ̄_E (crossing interpolated linearly), so ψ_E
is a smooth function of the knots. SciPy's SLSQP solves it with forward-difference gradients,
the torque limits as bounds and the velocity limits as inequality constraints on a smooth
upper bound of the largest |v_a| / v̄ of each torque interval (and of the rest of the fall):
the Kreisselmeier–Steinhauser aggregate KS_ρ(r) = max r + ln Σ exp(ρ (r − max r)) / ρ, ρ = 200,
which exceeds the maximum by at most ln(N)/ρ (< 2.5 % for the N ≤ 150 steps of an interval). A
plain maximum has a kink wherever the step holding it changes, and SLSQP's line search stalled
on it (humanoid7: "Iteration limit reached" after 60 and 300 iterations at the same ψ). The
result reports SLSQP's status and the first-order (KKT) residual at its answer: the largest
component of ∇f − Jᵀλ not held by an active torque bound (λ: SLSQP's multipliers, J by forward
differences).

Solvers (``FallOCP(..., solver=)``): ``"crocoddyl"`` poses the task for Crocoddyl's box-FDDP
(:mod:`impctl.safe_fall.ocp.box_fddp`, the ``ocp`` extra: ``pip install 'impctl[ocp]'``, which
pairs crocoddyl 3.2.1 with the pin 4.0.0 its compiled libraries were built against);
``"slsqp"`` is the transcription above, with no extra dependency; ``"auto"`` (default) takes
Crocoddyl when it imports and SLSQP otherwise. Both report the change measured by the same
event-based replay, :meth:`FallOCP.rollout`. With Crocoddyl, the running dynamics are its
compiled ones when the guard of :mod:`impctl.safe_fall.ocp.pairing` passes at start-up (random
non-singular states of this robot: Crocoddyl vs ``pin.aba`` and a contact model vs a KKT solve),
else impctl's Python model (``dynamics=``).
"""

from __future__ import annotations

import math
import sys
import time
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.optimize import minimize

from impctl.errors import CrocoddylMismatchError, OcpSolverError, UnreachableTargetError
from impctl.safe_fall.ocp.common import OcpResult, fall_angles, resolve_solver
from impctl.safe_fall.ocp.dynamics import DYNAMICS
from impctl.safe_fall.point_foot.online import wrap_angle
from impctl.safe_fall.point_foot.settings import settings_for

if TYPE_CHECKING:
    from impctl.robot import Robot
    from impctl.safe_fall.ocp.pairing import DynamicsCheck

__all__ = ["OcpResult", "FallOCP"]

FloatArray = NDArray[np.float64]


#: Sharpness ρ of the KS aggregate of the velocity ratios.
KS_RHO = 200.0


def _ks(r: FloatArray) -> float:
    """Kreisselmeier–Steinhauser smooth maximum of r (≥ max r, ≤ max r + ln(len r)/ρ)."""
    m = float(np.max(r))
    return m + math.log(float(np.sum(np.exp(KS_RHO * (r - m))))) / KS_RHO


class FallOCP:
    """The torque-limited safe-fall OCP from a state at φ̄_A (see the module docstring).

    Args:
        robot: The point-foot robot (passive contact joints, active joints with effort limits).
        q_A: Configuration at φ̄_A [rad].
        v_A: Velocity at φ̄_A [rad/s].
        n_knots: Number of torque intervals.
        horizon: Length of the torque horizon [s] (default: the zero-torque fall from A to E).
        dt: RK4 step [s].
        solver: ``"auto"`` (Crocoddyl's box-FDDP if ``import crocoddyl`` works, else SLSQP with
            a one-line note on stderr), ``"crocoddyl"`` or ``"slsqp"`` (module docstring).
        effort_factor: The torque box is ± ``effort_factor`` × the URDF effort limits (1: the
            rated torque; e.g. the impulse sets' ``torque_factor`` for a comparison within the
            same peak torque).
        dynamics: Crocoddyl's running dynamics: ``"auto"`` (its compiled model when
            :func:`~impctl.safe_fall.ocp.pairing.require_compiled_dynamics` passes, else the
            Python model with that check's one line on stderr), ``"compiled"`` (refused on a
            mismatch) or ``"python"``; ignored by SLSQP.

    Attributes:
        dynamics: ``"compiled"`` or ``"python"`` (Crocoddyl), ``""`` (SLSQP).
        dynamics_check: The guard's :class:`~impctl.safe_fall.ocp.pairing.DynamicsCheck`, or
            None when it did not run.

    Raises:
        OcpSolverMissingError: ``solver="crocoddyl"`` and Crocoddyl does not import.
        OcpSolverError: An unknown ``dynamics``, or ``effort_factor`` not a positive number.
        CrocoddylMismatchError: ``dynamics="compiled"`` and Crocoddyl's compiled dynamics are
            not Pinocchio's (the installed versions and the pairing named).
        UnreachableTargetError: An active joint has no effort limit, or the zero-torque fall
            does not reach φ̄_E.
    """

    def __init__(
        self,
        robot: Robot,
        q_A: FloatArray,
        v_A: FloatArray,
        *,
        n_knots: int = 8,
        horizon: float | None = None,
        dt: float = 2e-3,
        solver: str = "auto",
        effort_factor: float = 1.0,
        dynamics: str = "auto",
    ) -> None:
        if not (math.isfinite(effort_factor) and effort_factor > 0):
            raise OcpSolverError(f"effort_factor must be a positive number, got {effort_factor}")
        if dynamics not in DYNAMICS:
            raise OcpSolverError(f"unknown dynamics {dynamics!r}: use one of {', '.join(DYNAMICS)}")
        self.solver = resolve_solver(solver)
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.q_A = np.asarray(q_A, float)
        self.v_A = np.asarray(v_A, float)
        self.a = np.asarray(robot.active_idx)
        self.na = len(self.a)
        self.effort_factor = float(effort_factor)
        self.effort = self.effort_factor * np.asarray(robot.effort_limit[self.a], float)  # [N·m]
        self.vel = np.asarray(robot.velocity_limit[self.a], float)
        if np.any(self.effort <= 0):
            raise UnreachableTargetError(f"{robot.name}: an active joint has no effort limit")
        s = settings_for(robot)
        self.phi_E = math.radians(s.phi_E_deg)
        self.t_max = 3.0
        self.dt = float(dt)
        self.n_knots = int(n_knots)
        self.c0 = robot.contact_point(robot.neutral())
        self.rollouts = 0
        zero = self.rollout(np.zeros(self.n_knots * self.na), horizon=math.inf)
        if not math.isfinite(zero[0]):
            raise UnreachableTargetError(f"{robot.name} does not reach phi_E from this state")
        self.psi_ref = zero[0]
        self.horizon = zero[1] if horizon is None else float(horizon)
        self.dynamics, self.dynamics_check = self._choose_dynamics(dynamics)

    def _choose_dynamics(self, dynamics: str) -> tuple[str, DynamicsCheck | None]:
        """Crocoddyl's running dynamics after the guard (class docstring)."""
        if self.solver != "crocoddyl":
            return "", None
        if dynamics == "python":
            return "python", None
        from impctl.safe_fall.ocp.pairing import require_compiled_dynamics

        try:
            check = require_compiled_dynamics(
                self.model, robot_name=self.robot.name, q_ref=self.q_A
            )
        except CrocoddylMismatchError as exc:
            if dynamics == "compiled":
                raise
            sys.stderr.write(f"impctl: note: {exc}; the OCP uses impctl's Python dynamics\n")
            return "python", None
        return "compiled", check

    def angles(self, q: FloatArray) -> tuple[float, float]:
        """(φ, ψ) of a configuration about the pivot (Eqs. 5.4, 5.17) [rad]."""
        return fall_angles(self.model, self.data, q, self.c0)  # type: ignore[return-value]

    def rollout(
        self,
        u: FloatArray,
        horizon: float | None = None,
        *,
        n_knots: int | None = None,
        dt: float | None = None,
    ) -> tuple[float, float, FloatArray, FloatArray, float]:
        """Simulate the fall under the knot torques ``u`` (flattened (n_knots, n_a)).

        Each RK4 step holds the torque of the interval its midpoint lies in (zero from the
        horizon on), so a replay whose step divides the interval applies every interval
        exactly. ``n_knots`` and ``dt`` override the instance's (e.g. the replay of
        Crocoddyl's per-node torques).

        Returns:
            (ψ_E [rad] (nan if φ̄_E is not reached), t_E [s], active velocities at every step
            (k, n_a), ∫|τ| dt per joint [N·m·s], positive work [J]).
        """
        self.rollouts += 1
        T = self.horizon if horizon is None else horizon
        nk = self.n_knots if n_knots is None else int(n_knots)
        U = np.asarray(u, float).reshape(nk, self.na)
        n = self.robot.nv
        q, v = self.q_A.copy(), self.v_A.copy()
        h = self.dt if dt is None else float(dt)
        tau_full = np.zeros(n)
        model, data = self.model, self.data
        vs = []
        imp = np.zeros(self.na)
        work = 0.0
        phi_prev, psi_prev = self.angles(q)
        t = 0.0
        i = 0
        while t < self.t_max:
            mid = (i + 0.5) * h
            k = int(mid / T * nk) if mid < T else -1
            tau_full[:] = 0.0
            if k >= 0:
                tau_full[self.a] = U[min(k, nk - 1)]

            def f(qq: FloatArray, vv: FloatArray) -> FloatArray:
                return pin.aba(model, data, qq, vv, tau_full)

            a1 = f(q, v)
            a2 = f(q + 0.5 * h * v, v + 0.5 * h * a1)
            a3 = f(q + 0.5 * h * (v + 0.5 * h * a1), v + 0.5 * h * a2)
            a4 = f(q + h * (v + 0.5 * h * a2), v + h * a3)
            tau_a = tau_full[self.a]
            imp += np.abs(tau_a) * h
            work += max(float(tau_a @ v[self.a]), 0.0) * h
            q = q + h * v + h * h / 6.0 * (a1 + a2 + a3)
            v = v + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
            i += 1
            t = i * h
            vs.append(v[self.a].copy())
            phi, psi = self.angles(q)
            if phi >= self.phi_E:
                s = (self.phi_E - phi_prev) / (phi - phi_prev)
                dpsi = wrap_angle(psi - psi_prev)
                return psi_prev + s * dpsi, t - h + s * h, np.array(vs), imp, work
            phi_prev, psi_prev = phi, psi
        return math.nan, math.nan, np.array(vs), imp, work

    def solve(
        self,
        *,
        target_change_deg: float | None = None,
        direction: int = +1,
        effort_weight: float = 1e-4,
        max_iter: int = 100,
        ftol: float = 1e-6,
        x0: FloatArray | None = None,
        **options,
    ) -> OcpResult:
        """Solve for a target change (tracking) or the extreme change in ``direction``.

        Args:
            target_change_deg: ψ_E − ψ_ref to reach [deg]; None: maximise direction · change.
            direction: +1 or −1 (without a target).
            effort_weight: Weight of the normalised ∑(τ/τ_max)² of the tracking cost.
            max_iter: Solver iterations (Crocoddyl: per solve of its weight continuation).
            ftol: SLSQP's tolerance on the cost [deg or deg²] (SLSQP only).
            x0: Start, knot torques / effort limits (n_knots · n_a values in [−1, 1]);
                default zero (e.g. :meth:`impulse_start` warm-starts from an impulse set).
                Crocoddyl takes it as the start of its per-node controls, each knot's value
                held over its nodes.
            options: Keywords of :meth:`~impctl.safe_fall.ocp.box_fddp.CrocoddylFallOCP.solve`
                (Crocoddyl only; e.g. ``nodes``, ``integrator``).
        """
        if self.solver == "crocoddyl":
            from impctl.safe_fall.ocp.box_fddp import CrocoddylFallOCP

            keys = ("nodes", "integrator", "dynamics", "terminal", "threads")
            ctor = {k: options.pop(k) for k in keys if k in options}
            return CrocoddylFallOCP(self, **ctor).solve(
                target_change_deg=target_change_deg,
                direction=direction,
                effort_weight=effort_weight,
                max_iter=max_iter,
                x0=x0,
                **options,
            )
        if options:
            raise TypeError(f"SLSQP takes no option(s) {', '.join(sorted(options))}")
        return self._solve_slsqp(target_change_deg, direction, effort_weight, max_iter, ftol, x0)

    def _solve_slsqp(
        self,
        target_change_deg: float | None,
        direction: int,
        effort_weight: float,
        max_iter: int,
        ftol: float,
        x0: FloatArray | None,
    ) -> OcpResult:
        t0 = time.perf_counter()
        n0 = self.rollouts
        scale = np.tile(self.effort, self.n_knots)
        memo: dict[bytes, tuple] = {}

        def run(x: FloatArray) -> tuple:
            key = x.tobytes()
            if key not in memo:
                memo.clear() if len(memo) > 512 else None
                memo[key] = self.rollout(x * scale)
            return memo[key]

        def change_deg(x: FloatArray) -> float:
            psi = run(x)[0]
            return math.degrees(wrap_angle(psi - self.psi_ref)) if math.isfinite(psi) else math.nan

        def cost(x: FloatArray) -> float:
            c = change_deg(x)
            if not math.isfinite(c):
                return 1e6
            if target_change_deg is None:
                return -direction * c
            return (c - target_change_deg) ** 2 + effort_weight * float(x @ x)

        # the steps of each torque interval (fixed: the step and the horizon are), the rest after
        per = self.horizon / self.n_knots

        def vel_cons(x: FloatArray) -> FloatArray:
            ratio = np.abs(run(x)[2]) / self.vel
            k = np.minimum(((np.arange(len(ratio)) + 1) * self.dt / per).astype(int), self.n_knots)
            out = np.ones((self.n_knots + 1, self.na))
            for i in range(self.n_knots + 1):
                sel = ratio[k == i]
                if len(sel):
                    out[i] = [1.0 - _ks(sel[:, j]) for j in range(self.na)]
            return out.ravel()

        xs = np.zeros(self.n_knots * self.na) if x0 is None else np.clip(np.asarray(x0), -1, 1)
        eps = 1e-4
        res = minimize(
            cost,
            xs,
            method="SLSQP",
            bounds=[(-1.0, 1.0)] * len(xs),
            constraints=[{"type": "ineq", "fun": vel_cons}],
            options={"maxiter": max_iter, "eps": eps, "ftol": ftol},
        )
        x = np.clip(res.x, -1.0, 1.0)
        kkt = self._kkt(cost, vel_cons, x, res, eps)
        psi, tE, vs, imp, work = run(x)
        return OcpResult(
            change_deg=change_deg(x),
            torques=(x * scale).reshape(self.n_knots, self.na),
            t_E=float(tE),
            impulse_Nms=imp,
            work_J=float(work),
            max_torque_ratio=float(np.max(np.abs(x))) if len(x) else 0.0,
            max_velocity_ratio=float(np.max(np.abs(vs) / self.vel)) if len(vs) else 0.0,
            solve_seconds=time.perf_counter() - t0,
            rollouts=self.rollouts - n0,
            success=bool(res.success),
            message=str(res.message),
            iterations=int(res.nit),
            kkt_residual=kkt,
            solver="slsqp",
            predicted_change_deg=change_deg(x),
        )

    @staticmethod
    def _kkt(cost, cons, x: FloatArray, res, eps: float) -> float:
        """Largest stationarity residual ∇f − Jᵀλ off the active torque bounds (FD, SLSQP's λ)."""
        mult = getattr(res, "multipliers", None)
        if isinstance(mult, dict):
            mult = mult.get("ineq")
        lam = np.asarray([] if mult is None else mult, float).reshape(-1)
        f0, g0 = cost(x), cons(x)
        grad = np.zeros(len(x))
        J = np.zeros((len(g0), len(x)))
        for j in range(len(x)):
            xp = x.copy()
            h = eps if xp[j] + eps <= 1.0 else -eps
            xp[j] += h
            grad[j] = (cost(xp) - f0) / h
            J[:, j] = (cons(xp) - g0) / h
        r = grad - (J.T @ lam if len(lam) == len(g0) else 0.0)
        r = np.where(x >= 1.0 - 1e-9, np.maximum(r, 0.0), r)  # −∇f may push out of an active bound
        r = np.where(x <= -1.0 + 1e-9, np.minimum(r, 0.0), r)
        return float(np.max(np.abs(r))) if len(r) else 0.0

    def impulse_start(self, impulse: FloatArray) -> FloatArray:
        """Knot torques (normalised) of an impulse Ī spread over the first torque interval.

        τ = Ī / (horizon / n_knots), clipped to the effort limits: the warm start from the
        first impulse set of the two-set algorithm.
        """
        tau = np.asarray(impulse, float) / (self.horizon / self.n_knots)
        x = np.zeros((self.n_knots, self.na))
        x[0] = np.clip(tau / self.effort, -1.0, 1.0)
        return x.ravel()

    def reachable_range(self, **kwargs) -> tuple[OcpResult, OcpResult]:
        """The extreme changes either way within the limits (local optima: an inner estimate)."""
        return self.solve(direction=-1, **kwargs), self.solve(direction=+1, **kwargs)
