"""Can a real foot carry the planned fall? The ground reaction of the point-foot model.

The planner's pivot (Sec. 5.2) is bilateral and infinitely rough: it pulls as well as pushes,
and never slips. A foot on a floor only pushes, within the friction cone. Everything the
floor does to the robot shows in the motion of its centre of mass, so the reaction the pivot
must supply follows from the planned trajectory alone:

* during a flow, F = m (c̈ − g), c̈ from Pinocchio's centre-of-mass acceleration of the free
  (all torques zero) or locked (v_a ≡ 0) dynamics of Sec. 5.4;
* at an impulse set, Λ = m (ċ⁺ − ċ⁻) [N·s] (the active impulses are internal, Eq. 5.13).

The contact holds while F_z ≥ 0 and ‖F_xy‖ ≤ μ F_z (and likewise for Λ). This is the
friction-cone check the contact validation (:mod:`~impctl.safe_fall.validate`) motivates; it
predicts where a real foot lifts off or slips without a contact simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.safe_fall.flow import FallFlow

__all__ = ["GroundReaction", "ground_reaction", "impulse_reactions"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class GroundReaction:
    """The pivot's reaction along a planned fall.

    Attributes:
        t: Sample times [s]; phi_deg: lean angle φ there [deg].
        force: Reaction force on the robot, shape (N, 3) [N].
        friction_ratio: ‖F_xy‖ / F_z (inf where F_z ≤ 0).
    """

    t: FloatArray
    phi_deg: FloatArray
    force: FloatArray
    friction_ratio: FloatArray

    def holds_until(self, mu: float) -> tuple[float | None, str | None]:
        """First φ [deg] where a foot with friction μ no longer holds, and why (None: never)."""
        for i in range(len(self.t)):
            if self.force[i, 2] <= 0.0:
                return float(self.phi_deg[i]), "lift-off (the pivot would have to pull)"
            if self.friction_ratio[i] > mu:
                return float(self.phi_deg[i]), f"slip (needs friction {self.friction_ratio[i]:.2f})"
        return None, None


def ground_reaction(robot, traj) -> GroundReaction:
    """Reaction force of the pivot along a simulated safe fall (free or locked phases).

    Args:
        robot: The point-foot robot.
        traj: A :class:`~impctl.trajectory.Trajectory` of a fall (phases "locked" use the
            locked flow, every other phase the free fall).

    Returns:
        The reaction at every sample.
    """
    flow = FallFlow(robot)
    model, data = robot.model, robot.model.createData()
    mass = float(sum(model.inertias[i].mass for i in range(model.njoints)))
    g = np.array(model.gravity.linear, float)
    n = robot.nv
    F = np.zeros((len(traj.t), 3))
    phi = np.zeros(len(traj.t))
    for i, (q, v) in enumerate(zip(traj.q, traj.v)):
        y = np.concatenate([q, v])
        if traj.phase[i] == "locked":
            a = flow.rhs_locked(0.0, y)[n:]
        else:
            a = flow.rhs_free(0.0, y)[n:]
        pin.centerOfMass(model, data, q, v, a)
        F[i] = mass * (np.array(data.acom[0]) - g)
        phi[i] = math.degrees(flow.phi(q))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(F[:, 2] > 0, np.hypot(F[:, 0], F[:, 1]) / F[:, 2], np.inf)
    return GroundReaction(np.asarray(traj.t, float), phi, F, ratio)


def impulse_reactions(robot, traj) -> list[dict[str, Any]]:
    """The pivot's impulse Λ = m (ċ⁺ − ċ⁻) at each impulse event of a fall [N·s].

    Returns:
        Per event: label, φ [deg], Λ (3,), its vertical part and ‖Λ_xy‖ / Λ_z (inf if Λ_z ≤ 0).
    """
    model, data = robot.model, robot.model.createData()
    flow = FallFlow(robot)
    out = []
    for e in traj.events:
        pin.centerOfMass(model, data, e.q, e.v_minus)
        c_minus = np.array(data.vcom[0])
        pin.centerOfMass(model, data, e.q, e.v_plus)
        lam = robot.total_mass * (np.array(data.vcom[0]) - c_minus)
        ratio = float(np.hypot(lam[0], lam[1]) / lam[2]) if lam[2] > 0 else math.inf
        out.append(
            {
                "label": e.label,
                "phi_deg": math.degrees(flow.phi(e.q)),
                "impulse_Ns": lam.tolist(),
                "vertical_Ns": float(lam[2]),
                "friction_ratio": ratio,
            }
        )
    return out
