"""The point-foot fall as a Crocoddyl differential action model (for ``ocp_crocoddyl``).

Dynamics and costs are computed by pin 4.1 in Python rather than by Crocoddyl's compiled
multibody models: :func:`dynamics_consistent` shows why.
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

__all__ = ["dynamics_consistent", "solver_types"]

FloatArray = NDArray[np.float64]

#: (180/π)²: the terminal residuals in rad, their cost in deg².
_DEG2 = math.degrees(1.0) ** 2


def dynamics_consistent(model: pin.Model) -> float:
    """Largest |q̈| difference of Crocoddyl's compiled forward dynamics against ``pin.aba`` [rad/s²].

    The check that keeps this module off Crocoddyl's compiled multibody code: the 3.2.1 wheels,
    installed with ``--no-deps`` beside pin 4.1, are built against other Pinocchio headers and
    read pin 4.1's model without its gravity (q̈ = 0 for a body at rest); ``pin.aba`` agrees
    with M⁻¹(τ − h) from ``pin.crba`` and ``pin.rnea``.
    """
    cr = import_crocoddyl()
    state = cr.StateMultibody(model)
    dam = cr.DifferentialActionModelFreeFwdDynamics(
        state, cr.ActuationModelFull(state), cr.CostModelSum(state, model.nv)
    )
    dd = dam.createData()
    data = model.createData()
    q = pin.neutral(model)
    dam.calc(dd, np.concatenate([q, np.zeros(model.nv)]), np.zeros(model.nv))
    a = pin.aba(model, data, q, np.zeros(model.nv), np.zeros(model.nv))
    return float(np.max(np.abs(np.asarray(dd.xout) - a)))


@functools.lru_cache(maxsize=1)
def solver_types() -> type:
    """The differential action model class, defined once Crocoddyl is imported."""
    crocoddyl = import_crocoddyl()
    base: Any = crocoddyl.DifferentialActionModelAbstract

    class FallDynamics(base):
        """ẍ of the point-foot fall and the OCP's costs, in Python Pinocchio (module docstring).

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
