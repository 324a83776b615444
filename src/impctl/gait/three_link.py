"""Why the point-foot three-link biped has no energy-conserving gait (Sec. 7.3.2), numerically.

1. No impact (7.4 / 7.30) with the legs symmetric at touchdown (θᶠ = β/2, θᶠ + ψᶠ = −β/2) is
   the 2×2 linear system (7.31) in (θ̇ᶠ, ψ̇ᶠ); its matrix — the swing foot's Jacobian columns
   for θ and ψ, taken from Pinocchio — is nonsingular for every β ≠ 0, so θ̇ᶠ = 0 and, by
   (7.3), θ̇ⁱ = 0: every step starts and ends at rest.
2. A step from rest needs the centre of mass ahead of the stance foot (in the walking
   direction) at its start: margin m(L) > 0 for a torso lean L. The end configuration is the
   mirror image (7.2), which after the interchange is the start of the next step with lean −L,
   so walking on needs m(L) > 0 and m(−L) > 0. The torso shifts the COM by an odd function of L,
   m(L) + m(−L) = 2 m(0), and m(0) < 0 (upright torso, symmetric legs: the COM is above the hip,
   behind the stance foot), so at most one of two consecutive steps can start: the biped can
   only roll back and forth. impctl evaluates m on the URDF for every lean in (−90°, 90°).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.robot.model import Robot

__all__ = ["NoGaitEvidence", "no_impact_matrix", "no_gait_evidence"]

FloatArray = NDArray[np.float64]


def no_impact_matrix(robot: Robot, beta: float, phi: float = math.pi) -> FloatArray:
    """Swing-foot velocity per (θ̇, ψ̇) at the symmetric touchdown, shape (2, 2) (Eq. 7.31)."""
    q = np.array([beta / 2.0, phi, -beta])  # (θ, φ, ψ): θᶠ = β/2, θᶠ + ψᶠ = −β/2
    fid = robot.frame_id(robot.sidecar.tables.get("gait", {}).get("swing_foot_frame", "swing_foot"))
    J = pin.computeFrameJacobian(robot.model, robot.data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    i_th = robot.coordinate_names.index("stance")
    i_ps = robot.coordinate_names.index("swing")
    return np.array(J[[0, 2]][:, [i_th, i_ps]])


@dataclass
class NoGaitEvidence:
    """The numbers behind the impossibility."""

    betas: FloatArray
    min_singular_values: FloatArray
    torso_leans: FloatArray
    starts_forward: NDArray[np.bool_]
    next_step_backward: NDArray[np.bool_]
    com_margin_start: FloatArray
    com_margin_next: FloatArray

    @property
    def gait_possible(self) -> bool:
        """True only if θ̇ᶠ ≠ 0 were allowed or some lean walked on (never, Sec. 7.3.2)."""
        forced_rest = bool(np.all(self.min_singular_values > 1e-9))
        walks_on = bool(np.any(~self.next_step_backward & self.starts_forward))
        return (not forced_rest) or walks_on


def no_gait_evidence(
    robot: Robot,
    betas: Sequence[float] = tuple(np.radians(np.arange(5.0, 61.0, 5.0))),
    beta: float = math.radians(22.5),
    leans: Sequence[float] = tuple(np.radians(np.linspace(-89.0, 89.0, 179))),
) -> NoGaitEvidence:
    """Evaluate both parts of the argument (module docstring) on ``robot``.

    The torso's absolute lean at the start of the step is swept over ``leans`` (the mirror
    condition (7.2) turns it into −lean at the end). Walking direction: θ increasing, the hip
    moving towards −x.
    """
    sv = np.array(
        [np.linalg.svd(no_impact_matrix(robot, b), compute_uv=False).min() for b in betas]
    )
    fw, back, m0, m1 = [], [], [], []
    foot = robot.sidecar.tables.get("gait", {}).get("swing_foot_frame", "swing_foot")
    for lean in leans:
        # start: θ = −β/2, torso absolute lean θ + φ − π = lean, legs symmetric (ψ = β);
        # end: the mirror image (7.2), q_f = −q_i (mod 2π)
        qi = np.array([-beta / 2.0, math.pi + float(lean) + beta / 2.0, beta])
        qf = np.array([beta / 2.0, math.pi - float(lean) - beta / 2.0, -beta])
        d = -1.0  # walking towards −x
        x_com_i = robot.com(qi)[0]
        x_com_f = robot.com(qf)[0]
        x_foot_f = robot.frame_placement(qf, foot).translation[0]
        m0.append(d * x_com_i)
        m1.append(d * (x_com_f - x_foot_f))
        fw.append(d * x_com_i > 0.0)
        back.append(d * (x_com_f - x_foot_f) < 0.0)
    return NoGaitEvidence(
        betas=np.asarray(betas, float),
        min_singular_values=sv,
        torso_leans=np.asarray(leans, float),
        starts_forward=np.array(fw),
        next_step_backward=np.array(back),
        com_margin_start=np.array(m0),
        com_margin_next=np.array(m1),
    )
