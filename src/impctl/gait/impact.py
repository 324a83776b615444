"""Swing-foot touchdown as a rigid plastic impact, to verify that a gait has none.

The stance-pinned model is extended by a planar floating base (x, z) at the stance foot,
q_e = (x, z, q), built by Pinocchio from the same URDF with a composite PX–PZ root joint.
At touchdown the swing foot's contact point stops (plastic impact) and the old stance foot is
released (single-support assumption A1), so with J the swing-foot Jacobian (x, z rows):

    M_e (q̇_e⁺ − q̇_e⁻) = Jᵀ F,   J q̇_e⁺ = 0

(the standard impact model of point-foot walking). If the pre-impact foot velocity is zero
(Eq. 7.4) the solution is F = 0, q̇⁺ = q̇⁻: no impact and no energy loss.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import GaitError
from impctl.robot.model import Robot

__all__ = ["ImpactResult", "touchdown_impact"]

FloatArray = NDArray[np.float64]

_EXTENDED: dict[str, tuple[pin.Model, pin.Data]] = {}


@dataclass
class ImpactResult:
    """Result of the touchdown impact.

    Attributes:
        v_plus: Joint velocities after the impact (URDF coordinates), shape (nv,).
        base_velocity_plus: (ẋ, ż) of the old stance foot after the impact [m/s] (ż ≥ 0: it
            lifts off, as assumption A1 needs).
        impulse: Ground impulse on the swing foot (F_x, F_z) [N·s].
        foot_velocity_minus: Swing-foot velocity before the impact [m/s].
        energy_loss: ½ v⁻ᵀ M v⁻ − ½ v⁺ᵀ M v⁺ [J] (≥ 0).
        velocity_change: max |q̇⁺ − q̇⁻| over the joints [rad/s].
    """

    v_plus: FloatArray
    base_velocity_plus: FloatArray
    impulse: FloatArray
    foot_velocity_minus: FloatArray
    energy_loss: float
    velocity_change: float


def _extended(robot: Robot) -> tuple[pin.Model, pin.Data]:
    key = robot.description_hash()  # same URDF, sidecar and locks: same extended model
    if key not in _EXTENDED:
        if robot.mimics or robot.locked or robot.free_flyer:
            raise GaitError(
                f"the touchdown impact model needs a fixed-base point-foot biped; {robot.name} "
                "has rolling (mimic), locked or free-flyer joints"
            )
        root = pin.JointModelComposite(2)
        root.addJoint(pin.JointModelPX())
        root.addJoint(pin.JointModelPZ())
        model = pin.buildModelFromXML(robot.urdf_text, root, mimic=False)
        _EXTENDED[key] = (model, model.createData())
    return _EXTENDED[key]


def touchdown_impact(
    robot: Robot, q: FloatArray, v_minus: FloatArray, swing_frame: str | None = None
) -> ImpactResult:
    """Plastic impact of the swing foot at configuration q (module docstring).

    Args:
        robot: Fixed-base point-foot biped (URDF coordinates).
        q: Configuration at touchdown.
        v_minus: Joint velocities just before touchdown.
        swing_frame: Swing-foot frame (default: sidecar ``[gait] swing_foot_frame``).

    Raises:
        GaitError: Not a point-foot fixed-base robot, or no swing-foot frame known.
    """
    frame = swing_frame or robot.sidecar.tables.get("gait", {}).get("swing_foot_frame")
    if frame is None:
        raise GaitError(f"robot {robot.name} names no swing foot: set [gait] swing_foot_frame")
    model, data = _extended(robot)
    fid = model.getFrameId(frame)
    qe = np.concatenate(([0.0, 0.0], q))
    ve = np.concatenate(([0.0, 0.0], v_minus))
    M = pin.crba(model, data, qe)
    M = np.triu(M) + np.triu(M, 1).T
    J = pin.computeFrameJacobian(model, data, qe, fid, pin.LOCAL_WORLD_ALIGNED)[[0, 2], :]
    n = model.nv
    K = np.zeros((n + 2, n + 2))
    K[:n, :n] = M
    K[:n, n:] = -J.T
    K[n:, :n] = J
    rhs = np.concatenate((M @ ve, np.zeros(2)))
    sol = np.linalg.solve(K, rhs)
    vp = sol[:n]
    return ImpactResult(
        v_plus=vp[2:],
        base_velocity_plus=vp[:2],
        impulse=sol[n:],
        foot_velocity_minus=J @ ve,
        energy_loss=float(0.5 * ve @ M @ ve - 0.5 * vp @ M @ vp),
        velocity_change=float(np.max(np.abs(vp[2:] - v_minus))),
    )
