"""Collocated acceleration control of a robot with passive joints: holding torque, Eq. (3.6).

Coordinates and conventions (both swing-up robots of Chapters 2–3): ``q = (θ1, θ2)``, θ1 the
angle of link 1 from the horizontal, θ2 the relative angle of link 2, positive
counter-clockwise (``urdf/acrobot.urdf``, ``urdf/pendubot_p2.urdf``); hanging is (−π/2, 0),
upright (π/2, 0). The Acrobot actuates θ2 (passive θ1), the Pendubot θ1 (passive θ2): every
function here takes the split from :class:`~impctl.robot.model.Robot` (``passive_idx``,
``active_idx``) and serves both.

Eliminating the passive accelerations from ``M v̇ + h = S τ`` gives the active accelerations
as an affine function of the active torque (Eq. 3.8 for the Acrobot)::

    v̇_a = a(q, v) + B(q) τ,   B = (M⁻¹)_aa,   a = −(M⁻¹ h)_a

For the Acrobot a = h2/(q1q2 − q3²C2²) and b = (q1 + q2 + 2q3C2)/(q1q2 − q3²C2²) (Eq. 3.39, with
the printed q1q1 corrected to q1q2). The torque producing a desired active acceleration follows
by solving for τ; with v̇_a = 0 and v_a = 0 it is the holding torque of Eq. (3.6).
The *effective inertia* of the active coordinate, ``B⁻¹`` (the Schur complement
M_aa − M_ap M_pp⁻¹ M_pa; (q1q2 − q3²C2²)/(q1 + q2 + 2q3C2) for the Acrobot), is the factor in
the energy jumps (3.23), (3.25), the rest-to-rest gain bound (3.30) and the impulse (3.47).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.errors import ImpctlError

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "active_acceleration_affine",
    "effective_inertia",
    "torque_for_active_acceleration",
    "holding_torque",
    "held_torque",
    "active_acceleration",
]

FloatArray = NDArray[np.float64]


def _single(robot: Robot) -> None:
    if robot.na != 1 or len(robot.passive_idx) == 0:
        raise ImpctlError(
            f"robot {robot.name} has {robot.na} actuators and {len(robot.passive_idx)} passive "
            "joints; the swing-up controllers need exactly one actuator and a passive joint"
        )


def active_acceleration_affine(robot: Robot, q: FloatArray, v: FloatArray) -> tuple[float, float]:
    """(a, b) with v̇_a = a + b τ for a one-actuator robot, Eqs. (3.8), (3.39).

    Args:
        robot: A :class:`~impctl.robot.model.Robot` with one active coordinate.
        q: Configuration, shape (nq,) [rad].
        v: Velocity, shape (nv,) [rad/s].

    Returns:
        a [rad/s²] (the active acceleration at zero torque) and b > 0 [rad/(s²·N·m)].

    Raises:
        ImpctlError: The robot does not have exactly one actuator.
    """
    _single(robot)
    M = robot.mass_matrix(q)
    h = robot.bias(q, v)
    Minv = np.linalg.inv(M)
    k = int(robot.active_idx[0])
    return float(-(Minv @ h)[k]), float(Minv[k, k])


def effective_inertia(robot: Robot, q: FloatArray) -> float:
    """1/b = (q1q2 − q3²C2²)/(q1 + q2 + 2q3C2) for the Acrobot, Eqs. (3.23), (3.30) [kg·m²]."""
    _single(robot)
    M = robot.mass_matrix(q)
    k = int(robot.active_idx[0])
    return float(1.0 / np.linalg.inv(M)[k, k])


def torque_for_active_acceleration(
    robot: Robot, q: FloatArray, v: FloatArray, a_des: ArrayLike
) -> FloatArray:
    """Active torque giving v̇_a = a_des with the passive rows free (Eqs. 3.5, 3.11, 4.3).

    Returns:
        τ, shape (na,) [N·m].
    """
    M = robot.mass_matrix(q)
    h = robot.bias(q, v)
    p, a = robot.passive_idx, robot.active_idx
    acc = np.empty(robot.nv)
    acc[a] = np.asarray(a_des, float).reshape(-1)
    acc[p] = -np.linalg.solve(M[np.ix_(p, p)], M[np.ix_(p, a)] @ acc[a] + h[p])
    return M[a, :] @ acc + h[a]


def holding_torque(robot: Robot, q: FloatArray, v: FloatArray) -> FloatArray:
    """Torque keeping the active joints at constant velocity (at rest: fixed), Eq. (3.6).

    For the Acrobot with θ̇2 = 0 this is
    τ2h = q3 S2 θ̇1² + g[(q1 + q3C2) q5 C12 − (q2 + q3C2) q4 C1]/(q1 + q2 + 2q3C2).

    Returns:
        τ, shape (na,) [N·m].
    """
    return torque_for_active_acceleration(robot, q, v, np.zeros(robot.na))


def held_torque(
    robot: Robot,
    q: FloatArray,
    v: FloatArray,
    anchor: float,
    gains: tuple[float, float] | None,
) -> FloatArray:
    """The holding torque (3.6), or with ``gains = (k_p, k_d)`` the same law held by feedback.

    Eq. (3.6) imposes v̇_a = 0 through the *model's* a(q, v), b(q); on a plant that differs
    from the model the held joint drifts (the residual active acceleration integrates twice)
    and, with it, the energy. With gains it imposes v̇_a = −k_d v_a − k_p (q_a − anchor)
    instead: the same torque at the anchor at rest, and the joint returns to the anchor on
    any plant. A joint at rest does no work (Ė = θ̇_a τ), so holding it this way keeps the
    energy as the seed's hold does on the exact model. ``gains=None``: Eq. (3.6).
    """
    if gains is None:
        return holding_torque(robot, q, v)
    kp, kd = gains
    k = int(robot.active_idx[0])
    acc = -kd * float(v[k]) - kp * (float(q[k]) - anchor)
    return torque_for_active_acceleration(robot, q, v, [acc])


def active_acceleration(robot: Robot, q: FloatArray, v: FloatArray, tau: ArrayLike) -> FloatArray:
    """Active accelerations v̇_a under the active torques τ, shape (na,) [rad/s²]."""
    return robot.forward_dynamics(q, v, robot.S @ np.asarray(tau, float).reshape(-1))[
        robot.active_idx
    ]
