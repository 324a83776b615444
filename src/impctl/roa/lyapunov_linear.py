"""Pole placement with a quadratic Lyapunov function, Eqs. (4.19)–(4.20) of the seed.

The linearisation about the equilibrium (q_eq, 0) gives (A, B); the gain K places the poles of
A − B K (Secs. 4.4.1.2, 4.4.2.1, 4.4.3.1); P solves (A − BK)ᵀ P + P (A − BK) + Q = 0 with
Q = I; V = Xᵀ P X with X = (q − q_eq, q̇). V̇ is evaluated along the *nonlinear* closed loop,
V̇ = 2 Xᵀ P Ẋ, which is what makes V̇ ≥ 0 possible away from the equilibrium (Sec. 4.5).

Q = I is invariant under a permutation of the state, so the seed's ordering
X = (θ1, θ̇1, θ2, θ̇2) and impctl's (q, q̇) give the same V.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.linear import (
    LinearStateFeedback,
    equilibrium_torque,
    linearize,
    lyapunov_matrix,
    place,
)

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = ["LinearLyapunovStabilizer"]

FloatArray = NDArray[np.float64]


class LinearLyapunovStabilizer:
    """τ = τ_eq − K X with V = Xᵀ P X (Eqs. 4.19–4.20); a ROA ``LyapunovStabilizer``.

    Args:
        robot: The :class:`~impctl.robot.model.Robot`.
        q_eq: Equilibrium configuration (robot coordinates), shape (n,) [rad or m].
        poles: Desired closed-loop poles of the linearisation, length 2n.
        Q: Weight of the Lyapunov equation (default identity, Sec. 4.4.1.2).

    Attributes:
        A, B: Linearisation, shapes (2n, 2n), (2n, n_a).
        K: Gain, shape (n_a, 2n).
        P: Lyapunov matrix, shape (2n, 2n).
    """

    def __init__(
        self,
        robot: Robot,
        q_eq: ArrayLike,
        poles: ArrayLike,
        Q: ArrayLike | None = None,  # noqa: N803
    ) -> None:
        self.robot = robot
        self.q_eq = np.asarray(q_eq, float)
        n = robot.nv
        self.tau_eq = equilibrium_torque(robot, self.q_eq)
        self.A, self.B = linearize(robot, self.q_eq, self.tau_eq)
        self.poles = np.asarray(poles, float)
        self.K = place(self.A, self.B, self.poles)
        self.Q = np.eye(2 * n) if Q is None else np.asarray(Q, float)
        self.P = lyapunov_matrix(self.A - self.B @ self.K, self.Q)
        self.feedback = LinearStateFeedback(self.K, self.q_eq, self.tau_eq)

    def state_error(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """X = (q − q_eq, q̇), shape (2n,)."""
        return np.concatenate([np.asarray(q, float) - self.q_eq, np.asarray(v, float)])

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Active torques τ_eq − K X, shape (n_a,) [N·m]."""
        return self.feedback(t, q, v)

    def V(self, q: FloatArray, v: FloatArray) -> float:  # noqa: N802 - the seed's symbol
        """V = Xᵀ P X, Eq. (4.19)."""
        x = self.state_error(q, v)
        return float(x @ self.P @ x)

    def Vdot(self, q: FloatArray, v: FloatArray) -> float:  # noqa: N802
        """V̇ = 2 Xᵀ P Ẋ along the nonlinear closed loop (no impulses)."""
        x = self.state_error(q, v)
        acc = self.robot.forward_dynamics(q, v, self.robot.S @ self.torque(0.0, q, v))
        return float(2.0 * x @ self.P @ np.concatenate([v, acc]))
