"""The nominal solution a library is centred on (impctl's choice where the seed is silent).

The seed samples "a wide range" of floor states and braking velocities (Sec. 5.5) without
saying where; impctl centres the boxes on the solution of the nominal fall found by shooting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from impctl.angles import wrap_angle
from impctl.errors import UnreachableTargetError
from impctl.safe_fall.point_foot.online import SafeFallPlanner

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = ["NominalFall", "nominal_fall", "default_fall_direction"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class NominalFall:
    """State at A, the default landing direction, and the shooting solution for a change."""

    q_A: FloatArray
    v_A: FloatArray
    psi_default: float
    psi_target: float
    q_E: FloatArray
    v_E: FloatArray
    v_C_active: FloatArray
    v_plus: FloatArray


def default_fall_direction(
    robot: Robot, q0: FloatArray, v0: FloatArray, planner: SafeFallPlanner | None = None
) -> tuple[float, FloatArray, FloatArray]:
    """ψ at the floor for the uncontrolled (zero-torque) fall, and the state at φ̄_A.

    Args:
        robot: The robot.
        q0: Initial configuration [rad].
        v0: Initial velocity [rad/s].
        planner: A planner of ``robot`` whose flows to use (default: a new one).

    Raises:
        UnreachableTargetError: The fall does not reach φ̄_A within t_detect, or φ̄_E.
    """
    planner = SafeFallPlanner(robot) if planner is None else planner
    a = planner.flow.to_phi(q0, v0, planner.phi_A, t_max=planner.settings.t_detect)
    if a is None:
        raise UnreachableTargetError(
            f"{robot.name} does not fall to phi_A = {planner.settings.phi_A_deg} deg from this "
            f"state within t_detect = {planner.settings.t_detect:g} s; no fall to control: "
            "start it leaning further or faster ([safe_fall] q0_deg and v0_deg_s in its "
            "sidecar, or a state file: 'impctl safe-fall run ROBOT --state FILE' with q_deg, "
            "v_deg_s)"
        )
    e = planner.flow.to_phi(a.q, a.v, planner.phi_E, t_max=planner.settings.t_max)
    if e is None:
        raise UnreachableTargetError(f"{robot.name}'s default fall does not reach phi_E")
    return planner.flow.psi(e.q), a.q, a.v


def change_not_reached(
    robot_name: str, psi_default: float, change_deg: float, exc: UnreachableTargetError
) -> UnreachableTargetError:
    """The shooting correction's refusal said as changes of the fall direction, with what to try.

    Args:
        robot_name: The robot's name.
        psi_default: ψ of the default fall [rad].
        change_deg: The requested change [deg].
        exc: The refusal of :meth:`SafeFallPlanner.refine` (``closest``: ψ_E reached [deg]).

    Returns:
        An :class:`UnreachableTargetError` with ``closest`` (ψ_E [deg]) and ``closest_change``.
    """
    tol_deg = (SafeFallPlanner.refine.__kwdefaults__ or {}).get("tol_deg")
    head = (
        f"{robot_name}: the requested change of fall direction {change_deg:+.2f} deg is not reached"
    )
    if exc.closest is None:
        return UnreachableTargetError(
            f"{head}: no first impulse set found lands on the floor; try a smaller --change, "
            "or another initial state (--state FILE, q_deg and v_deg_s)",
            closest=None,
        )
    reached = math.degrees(wrap_angle(math.radians(exc.closest) - psi_default))
    miss = reached - change_deg
    inside = math.trunc(reached * 10.0) / 10.0  # rounded towards the default fall, not past it
    return UnreachableTargetError(
        f"{head}: the closest found is a change of {reached:+.2f} deg, {abs(miss):.2f} deg "
        f"{'short' if abs(reached) < abs(change_deg) else 'off'}"
        + (f" (tolerance {tol_deg:g} deg)" if tol_deg is not None else "")
        + f"; try --change {inside:+.1f} or one nearer 0 (the default fall, psi = "
        f"{math.degrees(psi_default) + 0.0:+.2f} deg), or another initial state (--state FILE)",
        closest=exc.closest,
        closest_change=reached,
    )


def nominal_fall(
    robot: Robot,
    q0: FloatArray,
    v0: FloatArray,
    change_deg: float,
    *,
    planner: SafeFallPlanner | None = None,
    default_fall: tuple[float, FloatArray, FloatArray] | None = None,
) -> NominalFall:
    """Solve the nominal fall for a change of direction (shooting from the state at A).

    Args:
        robot: The robot.
        q0: Initial configuration [rad].
        v0: Initial velocity [rad/s].
        change_deg: The change of direction from the default fall [deg].
        planner: A planner of ``robot`` to shoot with (default: a new one).
        default_fall: :func:`default_fall_direction` of (q0, v0), if already computed.

    Raises:
        UnreachableTargetError: No fall from A lands on the requested direction (said as
            changes from the default fall, the closest attached).
    """
    planner = SafeFallPlanner(robot) if planner is None else planner
    if default_fall is None:
        default_fall = default_fall_direction(robot, q0, v0, planner)
    psi_def, qA, vA = default_fall
    target = wrap_angle(psi_def + math.radians(change_deg))
    try:
        vp, shot, _, _ = planner.refine(qA, vA, target)
    except UnreachableTargetError as exc:
        raise change_not_reached(robot.name, psi_def, change_deg, exc) from exc
    if shot.q_E is None or shot.v_E is None or shot.v_C is None:
        raise UnreachableTargetError(f"{robot.name}: the nominal fall does not reach the floor")
    return NominalFall(qA, vA, psi_def, target, shot.q_E, shot.v_E, shot.v_C[robot.active_idx], vp)
