"""Touchdown of a walking biped: its guard, its plastic impact and the leg interchange.

**Touchdown guard.** The designed swing foot is on the ground twice: it grazes it at s = 0
(Φ(0) = (0, 0, 0, π, π): legs straight and together, a finding of the gait scenarios) and lands
at s = s_f with zero velocity (Eq. 7.4), i.e. *tangentially*: h(s_f) = h'(s_f) = 0, h'' > 0, so
the height alone need not change sign at touchdown. The guard is armed only after s passes
``arm_fraction`` of the way from the midpoint to s_f (ignoring the graze;
:class:`~impctl.gait.walking_system.WalkingSystem`) and then fires at the first zero of
min(h(q), ℓ·(s − s_f)·sgn(s_i − s_f)), ℓ = 1 m/rad: the foot reaches the ground, or the stance
angle reaches the designed touchdown angle (where the foot height is the tracking error; it is
reported as ``touchdown_height``).

**Impact and interchange.** At the guard the plant's plastic impact gives q̇⁺ (the swing foot
stops, the old stance foot is released, assumption A1); the state is relabelled with
:func:`impctl.gait.solve.interchange_seed` and the simulation continues on the next step's plant
(:class:`~impctl.hybrid.SwitchRobot`). This is :class:`PointFootContact`; the Synthetic-Wheel
Biped's arc feet use :class:`RollingArcContact` (touchdown at the stance arc's end, rolling
impact of the swing arc, its own relabelling); :func:`contact_model` picks one per robot.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from impctl.gait.conditions import swing_contact_point
from impctl.gait.impact import ImpactResult, touchdown_impact
from impctl.gait.solve import interchange_seed
from impctl.gait.trajectory_family import GaitStep
from impctl.robot.model import Robot

__all__ = ["PointFootContact", "RollingArcContact", "contact_model"]

FloatArray = NDArray[np.float64]


class PointFootContact:
    """Touchdown of a point-foot biped (the five-dof biped): module docstring.

    Guard min(h, ℓ (s − s_f) sgn(s_i − s_f)); plastic impact :func:`~impctl.gait.impact.
    touchdown_impact`; relabelling :func:`~impctl.gait.solve.interchange_seed`; the stance foot
    advances to the swing foot.
    """

    name = "point foot"
    fall_height = 0.5  #: the COM below this height [m]: the biped has fallen
    foot_guard = True  #: the guard includes the swing-foot height

    def height(self, plant: Robot, q: FloatArray) -> float:
        """Swing-foot height [m]."""
        return float(swing_contact_point(plant, q, np.zeros_like(q))[0][1])

    def touchdown_fn(self, plant: Robot, step: GaitStep, s: float, q: FloatArray) -> float:
        """Guard function (fires + → −)."""
        return min(self.height(plant, q), math.copysign(1.0, step.s_i - step.s_f) * (s - step.s_f))

    def impact(self, plant: Robot, q: FloatArray, v: FloatArray) -> ImpactResult:
        """The plastic impact at the swing foot."""
        return touchdown_impact(plant, q, v)

    def interchange(
        self, plant: Robot, nxt: Robot, q: FloatArray, v: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """The post-impact state relabelled for the next step, in ``nxt``'s coordinates."""
        qs, vs = plant.to_seed(q, v)
        qn_s, vn_s = interchange_seed(qs, vs)
        return nxt.from_seed(qn_s, vn_s)

    def step_length(self, plant: Robot, q: FloatArray, nxt: Robot, qn: FloatArray) -> float:
        """World x by which the model's root (the stance foot) advances [m]."""
        return float(swing_contact_point(plant, q, np.zeros_like(q))[0][0])


class RollingArcContact(PointFootContact):
    """Touchdown of the Synthetic-Wheel Biped (Sec. 7.3.1): arc feet rolling without slip.

    The hip stays at height R (both arcs are centred at it), so the swing arc's lowest point is
    always at ground level; the step ends when the stance arc runs out, at s = s_f = β/2 (the
    guard is the stance angle alone). At that instant the swing arc starts to roll: a plastic
    impact makes its contact point's horizontal velocity zero (the old stance arc is released),

        M_e (q̇_e⁺ − q̇_e⁻) = J_cᵀ λ,   J_c q̇_e⁺ = 0,

    on the model with the rolling joint x free (q_e = (x, θ, φ, ψ)); with ψ̇ᶠ = 0 (Eq. 7.17) the
    impulse vanishes. Leg interchange (seed coordinates of Eq. 7.14): θ⁺ = θ + ψ (the old
    swing leg becomes the stance leg), φ⁺ = φ − ψ (torso relative to it), ψ⁺ = −ψ.
    """

    name = "rolling arc feet"
    fall_height = -math.inf  # the hip cannot fall in this model
    foot_guard = False

    def touchdown_fn(self, plant: Robot, step: GaitStep, s: float, q: FloatArray) -> float:
        """Guard function: the stance arc's end, s − s_f (fires + → −)."""
        return math.copysign(1.0, step.s_i - step.s_f) * (s - step.s_f)

    def impact(self, plant: Robot, q: FloatArray, v: FloatArray) -> ImpactResult:
        """The plastic rolling impact of the swing arc (class docstring)."""
        import pinocchio as pin

        model, data = plant.model, plant.data
        table = plant.sidecar.tables.get("gait", {})
        R = float(table.get("foot_radius", 0.0))
        fid = model.getFrameId(str(table.get("swing_foot_frame")))
        qe, ve = plant.full_q(q), plant.full_v(v)
        M = pin.crba(model, data, qe)
        M = np.triu(M) + np.triu(M, 1).T
        J6 = pin.computeFrameJacobian(model, data, qe, fid, pin.LOCAL_WORLD_ALIGNED)
        # x velocity of the arc's lowest point, R below the frame origin: v_x + ω_y (−R)
        Jc = (J6[0] - R * J6[4]).reshape(1, -1)
        n = model.nv
        K = np.zeros((n + 1, n + 1))
        K[:n, :n] = M
        K[:n, n:] = -Jc.T
        K[n:, :n] = Jc
        sol = np.linalg.solve(K, np.concatenate((M @ ve, [0.0])))
        vp = sol[:n]
        v_plus = vp[1:] if plant.mimics else vp
        # slip velocity of the released stance arc: ẋ⁺ − (−R θ̇⁺)
        slip = float(vp[0] - plant.full_v(v_plus)[0])
        return ImpactResult(
            v_plus=np.array(v_plus),
            base_velocity_plus=np.array([slip, 0.0]),
            impulse=np.array([float(sol[n]), 0.0]),
            foot_velocity_minus=np.array([float(Jc[0] @ ve), 0.0]),
            energy_loss=float(0.5 * ve @ M @ ve - 0.5 * vp @ M @ vp),
            velocity_change=float(np.max(np.abs(np.array(v_plus) - v))),
        )

    def interchange(
        self, plant: Robot, nxt: Robot, q: FloatArray, v: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """(θ, φ, ψ) → (θ + ψ, φ − ψ, −ψ), velocities alike (seed coordinates)."""
        qs, vs = plant.to_seed(q, v)
        P = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, -1.0], [0.0, 0.0, -1.0]])
        return nxt.from_seed(P @ qs, P @ vs)

    def step_length(self, plant: Robot, q: FloatArray, nxt: Robot, qn: FloatArray) -> float:
        """World shift keeping the hip in place across the relabelling [m]."""
        return float(
            plant.frame_placement(q, "hip").translation[0]
            - nxt.frame_placement(qn, "hip").translation[0]
        )


def contact_model(robot: Robot) -> PointFootContact:
    """The touchdown model for a biped: rolling arc feet if it has a rolling (mimic) joint."""
    return RollingArcContact() if robot.mimics else PointFootContact()
