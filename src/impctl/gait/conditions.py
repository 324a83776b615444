"""The sufficient conditions (7.2)–(7.4) for an energy-conserving step, checked for any biped.

For a step from (qⁱ, q̇ⁱ) to (qᶠ, q̇ᶠ) of a planar biped (seed coordinates, Sec. 7.2.2):

* (7.2) equal potential energies: θ_jᶠ = −θ_jⁱ (mod 2π, since b_j = k π, Eq. 7.39);
* (7.3) equal kinetic energies: θ̇_jᶠ = θ̇_jⁱ;
* (7.4) no impact at touchdown: the swing foot's contact point has zero velocity,
  V_xᶠ = V_yᶠ = 0. For a point foot this is the foot; for an arc foot of radius R centred at a
  frame (the SWB), the material point at the bottom of the arc, whose horizontal velocity is
  R ψ̇ (Eq. 7.17).

Every residual is reported, with the energy difference and the touchdown height (the foot must
be on the ground at the end of the step).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from impctl.angles import wrap_angle
from impctl.errors import GaitError
from impctl.robot.model import Robot

__all__ = ["ConditionReport", "check_step", "swing_contact_point"]

FloatArray = NDArray[np.float64]


def _foot_spec(robot: Robot, frame: str | None, radius: float | None) -> tuple[str, float]:
    table = robot.sidecar.tables.get("gait", {})
    f = frame if frame is not None else table.get("swing_foot_frame")
    if f is None:
        raise GaitError(
            f"robot {robot.name} names no swing foot: set [gait] swing_foot_frame in its sidecar"
        )
    r = radius if radius is not None else float(table.get("foot_radius", 0.0))
    robot.frame_id(f)  # raises SidecarError listing the frames
    return str(f), float(r)


def swing_contact_point(
    robot: Robot,
    q: FloatArray,
    v: FloatArray,
    frame: str | None = None,
    radius: float | None = None,
) -> tuple[FloatArray, FloatArray]:
    """World position and velocity (x, z) of the swing foot's contact point [m, m/s].

    The contact point is the frame origin (point foot, radius 0) or the lowest point of the
    arc of ``radius`` centred at the frame origin; its velocity is that of the material point
    of the foot's link located there, v_o + ω × (p − o).
    """
    f, r = _foot_spec(robot, frame, radius)
    fid = robot.frame_id(f)
    model, data = robot.model, robot.data
    pin.forwardKinematics(model, data, robot.full_q(q), robot.full_v(v))
    pin.updateFramePlacements(model, data)
    o = np.array(data.oMf[fid].translation)
    vel = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    p = o - np.array([0.0, 0.0, r])
    vp = np.array(vel.linear) + np.cross(np.array(vel.angular), p - o)
    return p[[0, 2]], vp[[0, 2]]


@dataclass
class ConditionReport:
    """Residuals of the sufficient conditions for one step.

    Attributes:
        potential: θᶠ + θⁱ wrapped to [−π, π) per seed coordinate (Eq. 7.2) [rad].
        kinetic: θ̇ᶠ − θ̇ⁱ per seed coordinate (Eq. 7.3) [rad/s].
        no_impact: (V_x, V_y) of the swing foot's contact point at the end (Eq. 7.4) [m/s].
        energy_difference: E(end) − E(start) [J].
        touchdown_height: Height of the swing contact point at the end [m].
        start_height: Height of the swing contact point at the start [m].
    """

    potential: FloatArray
    kinetic: FloatArray
    no_impact: FloatArray
    energy_difference: float
    touchdown_height: float
    start_height: float

    def max_residuals(self) -> dict[str, float]:
        """The largest residual of each condition."""
        return {
            "eq_7_2_potential_rad": float(np.max(np.abs(self.potential))),
            "eq_7_3_kinetic_rad_s": float(np.max(np.abs(self.kinetic))),
            "eq_7_4_no_impact_m_s": float(np.max(np.abs(self.no_impact))),
            "energy_difference_J": float(self.energy_difference),
            "touchdown_height_m": float(self.touchdown_height),
        }

    def satisfied(self, tol: float = 1e-6) -> dict[str, bool]:
        """Whether each condition holds within ``tol`` (SI units)."""
        r = self.max_residuals()
        return {
            "eq_7_2": r["eq_7_2_potential_rad"] <= tol,
            "eq_7_3": r["eq_7_3_kinetic_rad_s"] <= tol,
            "eq_7_4": r["eq_7_4_no_impact_m_s"] <= tol,
            "touchdown_on_ground": abs(r["touchdown_height_m"]) <= tol,
        }

    def as_dict(self) -> dict[str, object]:
        """JSON-able form."""
        return {
            "potential_rad": self.potential.tolist(),
            "kinetic_rad_s": self.kinetic.tolist(),
            "no_impact_m_s": self.no_impact.tolist(),
            **self.max_residuals(),
            "start_height_m": self.start_height,
            "satisfied": self.satisfied(),
        }


def check_step(
    robot: Robot,
    q_i: ArrayLike,
    v_i: ArrayLike,
    q_f: ArrayLike,
    v_f: ArrayLike,
    *,
    frame: str | None = None,
    radius: float | None = None,
) -> ConditionReport:
    """Check Eqs. (7.2)–(7.4) for a step from (q_i, v_i) to (q_f, v_f), URDF coordinates.

    Args:
        robot: The biped, fixed at its stance foot.
        q_i: Configuration at the beginning of the step.
        v_i: Velocities at the beginning of the step.
        q_f: Configuration at the end of the step (just before touchdown).
        v_f: Velocities at the end of the step.
        frame: Swing-foot frame (default: sidecar ``[gait] swing_foot_frame``).
        radius: Foot arc radius centred at ``frame`` (default: ``[gait] foot_radius`` or 0).

    Raises:
        GaitError: No swing-foot frame is known.
        StateError: Wrong-length or non-finite state.
    """
    qi, vi = robot.check_state(q_i, v_i)
    qf, vf = robot.check_state(q_f, v_f)
    si, sdi = robot.to_seed(qi, vi)
    sf, sdf = robot.to_seed(qf, vf)
    p_f, vel_f = swing_contact_point(robot, qf, vf, frame, radius)
    p_i, _ = swing_contact_point(robot, qi, vi, frame, radius)
    return ConditionReport(
        potential=np.asarray(wrap_angle(sf + si)),
        kinetic=sdf - sdi,
        no_impact=vel_f,
        energy_difference=robot.energy(qf, vf) - robot.energy(qi, vi),
        touchdown_height=float(p_f[1]),
        start_height=float(p_i[1]),
    )
