"""Virtual constraints of a gait, tracked by feedback linearisation (beyond the seed).

The gait Φ(s) (Eq. 7.13) ties the actuated seed coordinates to the passive one s = θ1; in the
URDF's coordinates q_d(s) = T⁻¹(Φ(s) − c) (Eq. 7.33). The outputs are y = q_a − q_d,a(s), with
ẏ = H q̇, H = [−q_d,a'(s) e_sᵀ + E_a]. Feedback linearisation with the controller's *nominal*
model (M, h of the nominal URDF; the plant may differ):

    ÿ = H M⁻¹ (S τ − h) − q_d,a''(s) ṡ² = −K_p y − K_d ẏ
    ⇒  (H M⁻¹ S) τ = H M⁻¹ h + q_d,a'' ṡ² − K_p y − K_d ẏ.

On y ≡ 0 the motion is the constrained motion of :mod:`impctl.gait.motion` (the hybrid zero
dynamics) and the torques are its inverse-dynamics torques.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from impctl.errors import GaitError
from impctl.gait.trajectory_family import GaitStep
from impctl.robot.model import Robot

__all__ = ["VirtualConstraintController", "gait_initial_state"]

FloatArray = NDArray[np.float64]


def _desired(robot: Robot, step: GaitStep, s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    Ti = robot._seed_T_inv
    return Ti @ (step.phi(s) - robot.seed_c), Ti @ step.dphi(s), Ti @ step.ddphi(s)


def gait_initial_state(
    robot: Robot, step: GaitStep, sdot_i: float
) -> tuple[FloatArray, FloatArray]:
    """(q, q̇) at the start of ``step`` with stance-ankle velocity ``sdot_i`` (URDF coordinates)."""
    q, dq, _ = _desired(robot, step, step.s_i)
    return q, dq * sdot_i


class VirtualConstraintController:
    """Computed-torque tracking of y = q_a − q_d,a(θ1) → 0 (module docstring).

    Args:
        model: The controller's (nominal) model of the current step's biped.
        step: The gait step whose virtual constraints are imposed.
        omega: Natural frequency of the output error dynamics [rad/s].
        zeta: Damping ratio.
    """

    def __init__(self, model: Robot, step: GaitStep, omega: float = 30.0, zeta: float = 1.0):
        if len(model.passive_idx) != 1:
            raise GaitError(
                f"virtual constraints need one passive joint; {model.name} has "
                f"{model.passive_names}"
            )
        self.model = model
        self.step = step
        self.kp = omega**2
        self.kd = 2.0 * zeta * omega
        self._Ts = model.seed_T[0]
        self._cs = float(model.seed_c[0])
        self._act = model.active_idx
        self._S = model.S

    def phase_variable(self, q: FloatArray, v: FloatArray) -> tuple[float, float]:
        """(s, ṡ): the seed's passive coordinate θ1 and its rate."""
        return float(self._Ts @ q + self._cs), float(self._Ts @ v)

    def output(self, q: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(y, ẏ): the virtual-constraint errors of the actuated joints [rad, rad/s]."""
        s, sd = self.phase_variable(q, v)
        qd, dqd, _ = _desired(self.model, self.step, s)
        a = self._act
        return q[a] - qd[a], v[a] - dqd[a] * sd

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Motor torques (na,) [N·m] of the feedback-linearising law."""
        s, sd = self.phase_variable(q, v)
        qd, dqd, ddqd = _desired(self.model, self.step, s)
        a = self._act
        H = -np.outer(dqd[a], self._Ts)
        H[np.arange(len(a)), a] += 1.0
        y = q[a] - qd[a]
        yd = H @ v
        M = self.model.mass_matrix(q)
        h = self.model.bias(q, v)
        Minv_S = np.linalg.solve(M, self._S)
        Minv_h = np.linalg.solve(M, h)
        rhs = H @ Minv_h + ddqd[a] * sd**2 - self.kp * y - self.kd * yd
        return np.asarray(np.linalg.solve(H @ Minv_S, rhs), dtype=np.float64)
