"""The symmetric gait of the Synthetic-Wheel Biped by feedback linearisation (Secs. 6.2.2, 6.2.4).

The symmetric gait imposes the virtual constraints (Eqs. 6.4–6.5)::

    C1: α = θ + φ − π = α_des        (torso at a fixed angle from the vertical)
    C2: ψ = −2θ                      (swing leg the mirror image of the stance leg)

In the coordinates q̄ = (θ, v1, v2) of Eqs. (6.9)–(6.11), v1 = α − α_des, v2 = ψ + 2θ, the
constraints are q̂ = (v1, v2) = 0. Substituting q = q(q̄) into M q̈ + h = T (Eq. 6.12, q̈ = E q̄̈
with the constant Jacobian E) gives M̄ = M E; its first row carries no torque, which eliminates
θ̈ and leaves the fully actuated reduced system M̂ q̂̈ + ĥ = T̂ (Eq. 6.13, ĥ = N̂ q̂̇ + Ĝ lumps all
velocity and gravity terms). The control law (6.15)::

    T̂ = ĥ − M̂ (K_d q̂̇ + K_p q̂)

yields q̂̈ + K_d q̂̇ + K_p q̂ = 0 (Eq. 6.16).

Everything here works in the seed's coordinates (θ, φ, ψ) of Eq. (6.2); a
:class:`~impctl.robot.model.Robot` maps to and from them with its sidecar's ``[seed] T, c``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.errors import ImpctlError

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "E_JACOBIAN",
    "OUTPUT_MATRIX",
    "torso_angle",
    "gait_outputs",
    "gait_output_rates",
    "reduced_dynamics",
    "symmetric_gait_torque",
    "SymmetricGaitGains",
    "seed_state",
    "generalized_force_from_seed",
]

FloatArray = NDArray[np.float64]

#: q̇ = E q̄̇ for q̄ = (θ, v1, v2): φ = v1 − θ + π + α_des, ψ = v2 − 2θ (Eq. 6.11).
E_JACOBIAN: FloatArray = np.array([[1.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [-2.0, 0.0, 1.0]])

#: q̂ = C q + const for q̂ = (v1, v2) (Eq. 6.10): v1 = θ + φ − π − α_des, v2 = ψ + 2θ.
OUTPUT_MATRIX: FloatArray = np.array([[1.0, 1.0, 0.0], [2.0, 0.0, 1.0]])


@dataclass(frozen=True)
class SymmetricGaitGains:
    """Diagonal gains of Eq. (6.15) (the seed gives no values; see the scenario files).

    Attributes:
        kp: Diagonal of K_p for (v1, v2) [1/s²].
        kd: Diagonal of K_d for (v1, v2) [1/s].
    """

    kp: tuple[float, float] = (100.0, 100.0)
    kd: tuple[float, float] = (20.0, 20.0)

    def __post_init__(self) -> None:
        """Validate: K_p, K_d diagonal positive definite (Sec. 6.2.4)."""
        if len(self.kp) != 2 or len(self.kd) != 2 or min(*self.kp, *self.kd) <= 0.0:
            raise ImpctlError(
                f"symmetric-gait gains must be two positive numbers each; got kp={self.kp}, "
                f"kd={self.kd}"
            )


def torso_angle(q_seed: ArrayLike) -> float:
    """Torso angle from the vertical α = θ + φ − π, Eq. (6.5) [rad]."""
    q = np.asarray(q_seed, float)
    return float(q[0] + q[1] - np.pi)


def gait_outputs(q_seed: ArrayLike, alpha_des: float) -> FloatArray:
    """q̂ = (v1, v2) = (α − α_des, ψ + 2θ), Eq. (6.10), shape (2,) [rad]."""
    q = np.asarray(q_seed, float)
    return np.array([torso_angle(q) - alpha_des, q[2] + 2.0 * q[0]])


def gait_output_rates(v_seed: ArrayLike) -> FloatArray:
    """q̂̇ = (α̇, ψ̇ + 2θ̇), shape (2,) [rad/s]."""
    return OUTPUT_MATRIX @ np.asarray(v_seed, float)


def reduced_dynamics(M: ArrayLike, h: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The reduced-order model of Eqs. (6.12)–(6.13).

    Args:
        M: Mass matrix in the seed's coordinates (θ, φ, ψ), shape (3, 3).
        h: Bias N q̇ + G in the seed's coordinates, shape (3,).

    Returns:
        (M̂, ĥ, row): M̂ shape (2, 2), ĥ = N̂ q̂̇ + Ĝ shape (2,), and the θ-row of Eq. (6.12)
        as ``row = (M̄₁₁, M̄₁₂, M̄₁₃, h₁)`` (θ̈ = −(M̄₁₂ v̈1 + M̄₁₃ v̈2 + h₁)/M̄₁₁).
    """
    Mbar = np.asarray(M, float) @ E_JACOBIAN  # Eq. (6.12): substitution, no premultiplication
    hh = np.asarray(h, float)
    col = Mbar[1:, 0] / Mbar[0, 0]
    M_hat = Mbar[1:, 1:] - np.outer(col, Mbar[0, 1:])
    h_hat = hh[1:] - col * hh[0]
    return M_hat, h_hat, np.array([Mbar[0, 0], Mbar[0, 1], Mbar[0, 2], hh[0]])


def symmetric_gait_torque(
    M: ArrayLike,
    h: ArrayLike,
    q_seed: ArrayLike,
    v_seed: ArrayLike,
    alpha_des: float,
    gains: SymmetricGaitGains,
) -> FloatArray:
    """Feedback-linearising torques (τ2, τ3) of Eq. (6.15) [N·m], shape (2,).

    Args:
        M: Mass matrix in the seed's coordinates, shape (3, 3).
        h: Bias N q̇ + G in the seed's coordinates, shape (3,).
        q_seed: (θ, φ, ψ) [rad].
        v_seed: (θ̇, φ̇, ψ̇) [rad/s].
        alpha_des: Desired torso angle α_des [rad] (Eq. 6.4).
        gains: K_p, K_d.
    """
    M_hat, h_hat, _ = reduced_dynamics(M, h)
    y = gait_outputs(q_seed, alpha_des)
    yd = gait_output_rates(v_seed)
    a_des = -(np.asarray(gains.kd) * yd + np.asarray(gains.kp) * y)
    return h_hat + M_hat @ a_des


def seed_state(
    robot: Robot, q: FloatArray, v: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(q_seed, v_seed, M_seed, h_seed) of a robot state (sidecar map q_seed = T q + c)."""
    qs, vs = robot.to_seed(q, v)
    return qs, vs, robot.mass_matrix_seed(q), robot.bias_seed(q, v)


def generalized_force_from_seed(robot: Robot, tau_seed: ArrayLike) -> FloatArray:
    """Active torques τ of the robot for seed-coordinate torques (τ2, τ3) on (φ, ψ).

    The seed's generalized force is T_s = (0, τ2, τ3) (Eq. 6.2); the robot's is Tᵀ T_s.

    Raises:
        ImpctlError: If the seed's torques would act on a passive coordinate of the robot.
    """
    f_seed = np.concatenate([[0.0], np.asarray(tau_seed, float)])
    f = robot.seed_T.T @ f_seed
    if len(robot.passive_idx) and np.max(np.abs(f[robot.passive_idx])) > 1e-9 * (
        1.0 + np.max(np.abs(f))
    ):
        raise ImpctlError(
            f"robot {robot.name}: the seed map [seed] T mixes the passive coordinate with the "
            "actuated ones; the SWB needs theta passive and (phi, psi) actuated"
        )
    return f[robot.active_idx]
