"""The point-foot fall as Crocoddyl differential action models (for :mod:`.box_fddp`).

Two implementations of the same running model, q̈ = ABA(q, v, S u) and
ℓ = ½ w_u Σ (u/τ̄)² + ½ w_b Σ ((|v_a| − b)₊ / v̄)², b = (1 − margin) v̄:

* :func:`compiled_running_model` — Crocoddyl's own ``DifferentialActionModelFreeFwdDynamics``
  (compiled Pinocchio inside), its control and state residuals; the default where
  :func:`~impctl.safe_fall.ocp.pairing.require_compiled_dynamics` passes (Crocoddyl runs on the
  Pinocchio it was built for);
* ``FallDynamics`` (:func:`solver_types`) — the same model written in Python on ``pin.aba`` and
  ``pin.computeABADerivatives``: the checked fallback (tests compare it with the compiled one
  and with M⁻¹(τ − h)), and the terminal model of both (ψ and φ at the event, Eqs. 5.4, 5.17,
  evaluated once per iteration).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.safe_fall.ocp.common import FallTask, fall_angles, import_crocoddyl
from impctl.safe_fall.point_foot.online import wrap_angle

__all__ = [
    "DYNAMICS",
    "compiled_running_model",
    "compiled_terminal_model",
    "control_bounds",
    "solver_types",
    "turned_state",
]

FloatArray = NDArray[np.float64]

#: (180/π)²: the terminal residuals in rad, their cost in deg².
_DEG2 = math.degrees(1.0) ** 2

#: The running dynamics ``FallOCP(dynamics=...)`` accepts: ``"auto"`` (compiled when the guard
#: passes, else Python with a one-line note), ``"compiled"`` (refused on a mismatch), ``"python"``.
DYNAMICS = ("auto", "compiled", "python")


def control_bounds(task: FallTask, *, compiled: bool, coast: bool = False) -> tuple:
    """The control box (lower, upper) of a running node [N·m].

    The Python model's controls are the active torques (± effort); the compiled model's are all
    nv joint torques (``ActuationModelFull``), the passive ones boxed to zero, which box-FDDP's
    projection keeps exactly. A coast node's box is zero.
    """
    n = task.model.nv if compiled else task.na
    lo, hi = np.zeros(n), np.zeros(n)
    if not coast:
        idx = np.asarray(task.a, int) if compiled else np.arange(task.na)
        lo[idx], hi[idx] = -task.effort, task.effort
    return lo, hi


def compiled_running_model(
    task: FallTask, *, effort_weight: float, barrier_weight: float, margin: float
) -> Any:
    """Crocoddyl's compiled running model of the fall (module docstring).

    ``DifferentialActionModelFreeFwdDynamics`` on ``StateMultibody(task.model)`` with
    ``ActuationModelFull`` (τ = u; the passive torques are boxed to zero by
    :func:`control_bounds`), a control cost ``ResidualModelControl`` with
    ``ActivationModelWeightedQuad`` (weights w_u/τ̄² on the active joints; on the passive ones
    w_u / max τ̄², which only regularises their clamped Hessian block) and, per distinct velocity
    limit v̄, a state cost ``ResidualModelState`` (x_ref = 0) with an
    ``ActivationModelQuadraticBarrier`` on v_j ∈ [−b_j, b_j] for the active joints j of that
    limit and weight w_b / v̄² (the same sum as one term per joint). Crocoddyl 3.2.1's
    ``ActivationModelWeightedQuadraticBarrier`` is not used: its value is ½ Σ (w (r − b))² but
    its Hessian w, not w² (measured), which would make a wrong Gauss–Newton model.

    Args:
        task: The fall task (model, active joints, effort and velocity limits).
        effort_weight: w_u of the running cost.
        barrier_weight: w_b of the velocity barrier.
        margin: The barrier starts at (1 − margin) v̄.

    Returns:
        The differential action model (nu = nv).
    """
    cr = import_crocoddyl()
    m = task.model
    state = cr.StateMultibody(m)
    nu = m.nv
    costs = cr.CostModelSum(state, nu)
    a = np.asarray(task.a, int)
    if effort_weight > 0.0:
        w = np.full(nu, effort_weight / float(np.max(task.effort)) ** 2)
        w[a] = effort_weight / task.effort**2
        costs.addCost(
            "effort",
            cr.CostModelResidual(
                state, cr.ActivationModelWeightedQuad(w), cr.ResidualModelControl(state, nu)
            ),
            1.0,
        )
    if barrier_weight > 0.0:
        bound = (1.0 - margin) * task.vel
        nx = m.nq + m.nv
        # one barrier per distinct velocity limit (the same sum as one per joint: each cost term
        # is a whole nx state residual and its Hessian)
        for g, vbar in enumerate(sorted(set(float(x) for x in task.vel))):
            lo, hi = np.full(nx, -np.inf), np.full(nx, np.inf)
            for k, j in enumerate(a):
                if float(task.vel[k]) == vbar:
                    lo[m.nq + j], hi[m.nq + j] = -bound[k], bound[k]
            costs.addCost(
                f"velocity_{g}",
                cr.CostModelResidual(
                    state,
                    cr.ActivationModelQuadraticBarrier(cr.ActivationBounds(lo, hi)),
                    cr.ResidualModelState(state, np.zeros(nx), nu),
                ),
                barrier_weight / vbar**2,
            )
    return cr.DifferentialActionModelFreeFwdDynamics(state, cr.ActuationModelFull(state), costs)


def turned_state(task: FallTask, angle: float) -> FloatArray:
    """The state at φ̄_A turned by ``angle`` [rad] about the vertical through the pivot.

    The pivot's first Euler angle α is that rotation (Eq. 5.2): α += angle turns every body, so
    ψ(q) shifts by ``angle`` and the dynamics are unchanged (gravity is vertical).
    """
    q = np.array(task.q_A, float)
    q[int(task.model.joints[task.model.getJointId("alpha")].idx_q)] += angle
    return np.concatenate([q, task.v_A])


def compiled_terminal_model(
    task: FallTask, *, barrier_weight: float, margin: float, phi_weight: float, rho: float
) -> Any:
    """A compiled terminal node for ψ* in the world turned by −ψ* (:func:`turned_state`).

    There ψ − ψ* and φ − φ̄_E at the event are, to first order, the CoM's lateral offset r_y
    and height r_z from the pivot over the horizontal lean ρ (φ = φ̄_E = 90°), so
    ½ (180/π)² [(r_y/ρ)² + w_φ (r_z/ρ)²] — Crocoddyl's ``ResidualModelCoMPosition`` with a
    diagonal ``ActivationModelWeightedQuad`` — is the Python terminal's Gauss–Newton model at
    the target, and nothing of the iteration runs in Python. Away from the target it is a
    different cost (a lateral distance, not an angle); what is reported is the replay.

    Args:
        task: The fall task (``c0``: the pivot).
        barrier_weight: w_b of the velocity barrier at the node.
        margin: The barrier starts at (1 − margin) v̄.
        phi_weight: w_φ.
        rho: The horizontal lean ρ [m].

    Returns:
        The differential action model (nu = nv).
    """
    cr = import_crocoddyl()
    dam = compiled_running_model(
        task, effort_weight=0.0, barrier_weight=barrier_weight, margin=margin
    )
    state = dam.state
    w = _DEG2 / rho**2 * np.array([0.0, 1.0, float(phi_weight)])
    dam.costs.addCost(
        "direction",
        cr.CostModelResidual(
            state,
            cr.ActivationModelWeightedQuad(w),
            cr.ResidualModelCoMPosition(state, np.asarray(task.c0, float), dam.nu),
        ),
        1.0,
    )
    return dam


@functools.lru_cache(maxsize=1)
def solver_types() -> type:
    """The differential action model class, defined once Crocoddyl is imported."""
    crocoddyl = import_crocoddyl()
    base: Any = crocoddyl.DifferentialActionModelAbstract

    class FallDynamics(base):
        """ẍ of the point-foot fall and the OCP's costs in Python on Pinocchio (module docstring).

        Running (``terminal=False``): q̈ = ABA(q, v, S u) with S selecting the active joints
        (the passive pivot joints get no torque and have no control) and
        ℓ = ½ w_u Σ (u/τ̄)² + ½ w_b Σ ((|v_a| − b)₊ / v̄)², b = (1 − margin) v̄.
        Terminal: ℓ = ½ (180/π)² [wrap(ψ(q) − ψ*)² + w_φ (φ(q) − φ̄_E)²] + ½ w_bT Σ (…)₊²,
        ψ, φ and their gradients from :func:`~impctl.safe_fall.ocp.common.fall_angles` (Eqs. 5.4,
        5.17), Gauss–Newton Hessians.
        """

        def __init__(
            self,
            task: FallTask,
            *,
            terminal: bool,
            effort_weight: float,
            barrier_weight: float,
            margin: float,
            psi_target: float = 0.0,
            phi_weight: float = 0.0,
        ) -> None:
            m = task.model
            super().__init__(crocoddyl.StateVector(m.nq + m.nv), task.na, 1)
            self.model, self.pdata = m, m.createData()
            self.nq, self.nv = m.nq, m.nv
            self.active = np.asarray(task.a, int)
            self.effort, self.vel = task.effort, task.vel
            self.bound = (1.0 - margin) * task.vel
            self.c0 = task.c0
            self.phi_E = task.phi_E
            self.terminal = terminal
            self.w_u, self.w_b = effort_weight, barrier_weight
            self.psi_target, self.w_phi = float(psi_target), phi_weight
            self.u_lb, self.u_ub = -task.effort.copy(), task.effort.copy()

        def _tau(self, u: FloatArray | None) -> FloatArray:
            tau = np.zeros(self.nv)
            if u is not None and not self.terminal:
                tau[self.active] = u
            return tau

        def _excess(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
            va = x[self.nq + self.active]
            return np.maximum(np.abs(va) - self.bound, 0.0) / self.vel, np.sign(va)

        def _angles(self, x: FloatArray, gradient: bool) -> Any:
            return fall_angles(self.model, self.pdata, x[: self.nq], self.c0, gradient=gradient)

        def calc(self, data: Any, x: FloatArray, u: FloatArray | None = None) -> None:
            q, v = x[: self.nq], x[self.nq :]
            data.xout[:] = pin.aba(self.model, self.pdata, q, v, self._tau(u))
            e, _ = self._excess(x)
            with np.errstate(over="ignore", invalid="ignore"):  # a diverged trial: cost inf
                cost = 0.5 * self.w_b * float(e @ e)
            if self.terminal:
                phi, psi = self._angles(x, False)
                r_psi = wrap_angle(psi - self.psi_target)
                cost += 0.5 * _DEG2 * (r_psi**2 + self.w_phi * (phi - self.phi_E) ** 2)
            elif u is not None:
                cost += 0.5 * self.w_u * float(np.sum((u / self.effort) ** 2))
            data.cost = cost

        def calcDiff(self, data: Any, x: FloatArray, u: FloatArray | None = None) -> None:
            q, v = x[: self.nq], x[self.nq :]
            nq, nv = self.nq, self.nv
            ddq_dq, ddq_dv, minv = pin.computeABADerivatives(
                self.model, self.pdata, q, v, self._tau(u)
            )
            minv = np.triu(minv) + np.triu(minv, 1).T
            data.Fx[:, :nv] = ddq_dq
            data.Fx[:, nv:] = ddq_dv
            data.Fu[:, :] = 0.0 if self.terminal else minv[:, self.active]
            e, sgn = self._excess(x)
            Lx = np.zeros(nq + nv)
            Lxx = np.zeros((nq + nv, nq + nv))
            iv = nq + self.active
            Lx[iv] = self.w_b * e * sgn / self.vel
            Lxx[iv, iv] = self.w_b * (e > 0) / self.vel**2
            if self.terminal:
                phi, psi, dphi, dpsi = self._angles(x, True)
                r_psi = wrap_angle(psi - self.psi_target)
                r_phi = phi - self.phi_E
                Lx[:nq] += _DEG2 * (r_psi * dpsi + self.w_phi * r_phi * dphi)
                Lxx[:nq, :nq] += _DEG2 * (np.outer(dpsi, dpsi) + self.w_phi * np.outer(dphi, dphi))
                data.Lu[:] = 0.0
                data.Luu[:, :] = 0.0
            elif u is not None:
                data.Lu[:] = self.w_u * u / self.effort**2
                data.Luu[:, :] = np.diag(self.w_u / self.effort**2)
            data.Lx[:] = Lx
            data.Lxx[:, :] = Lxx
            data.Lxu[:, :] = 0.0

    return FallDynamics
