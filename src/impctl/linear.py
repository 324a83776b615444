"""Linear controllers about an equilibrium: linearisation, LQR, pole placement, Lyapunov.

Used by every chapter as the final stabiliser (Secs. 2.2, 3.3, 4.4, 6.2.4) and by the ROA
supervisor (Eqs. 4.19–4.20: A_cl = A − B K, Aᵀ_cl P + P A_cl = −Q, V = xᵀ P x).
The state is x = (q − q_eq, v) and the input the active torques τ (shape n_a).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from impctl.angles import wrap_angle
from impctl.errors import ScenarioError

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "linearize",
    "lqr",
    "place",
    "lyapunov_matrix",
    "equilibrium_torque",
    "LinearStateFeedback",
]

FloatArray = NDArray[np.float64]


def equilibrium_torque(robot: Robot, q_eq: ArrayLike) -> FloatArray:
    """Active torques holding q_eq at rest (least squares on S τ = G(q_eq))."""
    g = robot.gravity(np.asarray(q_eq, float))
    return np.asarray(np.linalg.lstsq(robot.S, g, rcond=None)[0], dtype=np.float64)


def linearize(
    robot: Robot, q_eq: ArrayLike, tau_eq: ArrayLike | None = None, eps: float = 1e-6
) -> tuple[FloatArray, FloatArray]:
    """Linearise ẋ = f(x, τ) about (q_eq, 0, τ_eq) by central finite differences.

    Returns:
        (A, B): shapes (2n, 2n) and (2n, n_a).
    """
    q0 = np.asarray(q_eq, float)
    n = robot.nv
    u0 = equilibrium_torque(robot, q0) if tau_eq is None else np.asarray(tau_eq, float)

    def f(x: FloatArray, u: FloatArray) -> FloatArray:
        q, v = q0 + x[:n], x[n:]
        return np.concatenate([v, robot.forward_dynamics(q, v, robot.S @ u)])

    x0 = np.zeros(2 * n)
    A = np.zeros((2 * n, 2 * n))
    for i in range(2 * n):
        dx = np.zeros(2 * n)
        dx[i] = eps
        A[:, i] = (f(x0 + dx, u0) - f(x0 - dx, u0)) / (2 * eps)
    B = np.zeros((2 * n, robot.na))
    for j in range(robot.na):
        du = np.zeros(robot.na)
        du[j] = eps
        B[:, j] = (f(x0, u0 + du) - f(x0, u0 - du)) / (2 * eps)
    return A, B


def lqr(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> FloatArray:
    """Continuous-time LQR gain K (u = −K x) from the algebraic Riccati equation."""
    A_, B_ = np.asarray(A, float), np.asarray(B, float)
    R_ = np.atleast_2d(np.asarray(R, float))
    P = scipy.linalg.solve_continuous_are(A_, B_, np.asarray(Q, float), R_)
    return np.linalg.solve(R_, B_.T @ P)


def place(A: ArrayLike, B: ArrayLike, poles: ArrayLike) -> FloatArray:
    """State-feedback gain K placing the eigenvalues of A − B K (Eq. 4.19).

    Raises:
        ScenarioError: Not one pole per state, a pole repeated more often than B's rank, or a
            system that is not controllable enough to place them.
    """
    A_, B_, p_ = np.asarray(A, float), np.asarray(B, float), np.asarray(poles)
    if p_.ndim != 1 or p_.size != A_.shape[0]:
        raise ScenarioError(
            f"pole placement needs {A_.shape[0]} poles (one per state), got {p_.size}"
        )
    try:
        res = scipy.signal.place_poles(A_, B_, p_)
    except ValueError as exc:  # repeated poles beyond rank(B), complex poles not in pairs...
        raise ScenarioError(f"pole placement failed for poles {p_.tolist()}: {exc}") from exc
    return np.asarray(res.gain_matrix, float)


def lyapunov_matrix(A_cl: ArrayLike, Q: ArrayLike) -> FloatArray:
    """P solving A_clᵀ P + P A_cl = −Q (Eq. 4.20); V(x) = xᵀ P x."""
    A_ = np.asarray(A_cl, float)
    return scipy.linalg.solve_continuous_lyapunov(A_.T, -np.asarray(Q, float))


@dataclass
class LinearStateFeedback:
    """τ = τ_eq − K (x − x_eq), with x = (q, v) and optional saturation.

    Attributes:
        K: Gain, shape (n_a, 2n).
        q_eq: Equilibrium configuration.
        tau_eq: Equilibrium torque.
        tau_max: Symmetric saturation [N·m] (None: none).
        angle_wrap: Indices of q wrapped to [−π, π) around q_eq before feedback.
    """

    K: FloatArray
    q_eq: FloatArray
    tau_eq: FloatArray
    tau_max: float | None = None
    angle_wrap: tuple[int, ...] = ()

    def error(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """State error x − x_eq (angles wrapped where requested)."""
        dq = np.asarray(q, float) - self.q_eq
        for i in self.angle_wrap:
            dq[i] = wrap_angle(dq[i])
        return np.concatenate([dq, v])

    def __call__(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Active torques τ, shape (n_a,)."""
        u = self.tau_eq - self.K @ self.error(q, v)
        if self.tau_max is not None:
            u = np.clip(u, -self.tau_max, self.tau_max)
        return u
