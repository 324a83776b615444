"""The friction cone of a contact-feasible first impulse set: its constraints and their rows.

:class:`ContactLimits` states the request (μ, the lean angle up to which the fall must stay
in the cone, the sampling, the stance sole); :class:`FrictionCone` is that request at one
state at A: it samples the planned fall, appends the sampled quantities to the shot's outputs
y(x) and gives, like the joint limits (:mod:`~impctl.safe_fall.limits.joint_limits`), its
ratios, its violation and its linearised rows of G s + h ≥ 0. The rows keep every
constrained vector f (pivot impulse or force) in the pyramid C f ≥ 0 inscribed in the cone
‖f_xy‖ ≤ μ (1 − margin) f_z
(:func:`~impctl.safe_fall.limits.contact_check.cone_rows`), each scaled by its magnitude
(m g for a force, m · 1 m/s for an impulse), and the sole's sampled points above the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import SimulationError, StateError
from impctl.safe_fall.limits.contact_check import (
    cone_rows,
    pivot_impulse_map,
    reaction_force,
    required_friction,
    sampled_shot,
)
from impctl.safe_fall.point_foot.online import Shot

if TYPE_CHECKING:
    from impctl.safe_fall.point_foot.online import SafeFallPlanner

__all__ = ["ContactLimits", "FrictionCone"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ContactLimits:
    """The friction-cone constraints of a contact-feasible plan (a unilateral, Coulomb pivot).

    Constrained to lie in the pyramid inscribed in the cone ‖f_xy‖ ≤ μ (1 − margin) f_z
    (``facets`` faces, :func:`~impctl.safe_fall.limits.contact_check.cone_rows`):

    * the pivot impulse of the first set, Λ_A = P (v_a⁺ − v_a⁻) (linear in the unknowns,
      :func:`~impctl.safe_fall.limits.contact_check.pivot_impulse_map`);
    * the pivot impulse of the braking set, if φ̄_C ≤ ``until_deg``;
    * the pivot force F = m (c̈ − g) right after the first set and at lean angles every
      ``step_deg`` up to ``until_deg`` (default φ̄_C) along the planned fall.

    Attributes:
        friction: Coulomb friction μ of the foot on the floor (> 0).
        until_deg: Lean angle up to which the fall must stay in the cone [deg] (None: φ̄_C).
        step_deg: Spacing of the sampled lean angles [deg].
        margin: Relative friction margin (the cone of μ (1 − margin) is used).
        facets: Faces of the inscribed pyramid.
        sole_joint, sole_points, floor_z: The stance sole: points of its collision geometry
            in the frame of Pinocchio joint ``sole_joint`` [m] and the floor's height in the
            planner's world [m]. Given, the sole must stay above the floor, z ≥ ``floor_z``,
            at every sample: a finite foot cannot rotate through the floor about the point
            foot's pivot, it rolls onto an edge or corner instead (points at the pivot stay
            at z = 0 and are harmless).
        sole_lift: Height [m] the sole's points away from the pivot (over 1 mm from it) must
            keep from the second sample on: the foot must clearly roll onto its pivot rather
            than stay on the edge of the hinge mode, where a real contact may roll back onto
            the other end (0: only above the floor).
    """

    friction: float
    until_deg: float | None = None
    step_deg: float = 2.5
    margin: float = 0.05
    facets: int = 16
    sole_joint: int | None = None
    sole_points: tuple[tuple[float, float, float], ...] = ()
    floor_z: float = 0.0
    sole_lift: float = 0.0

    def check(self) -> None:
        """Refuse μ ≤ 0 (or not finite), a margin outside [0, 1), a step ≤ 0, < 3 facets."""
        if not (math.isfinite(self.friction) and self.friction > 0.0):
            raise StateError(
                f"friction must be a finite number > 0 (Coulomb mu), got {self.friction}"
            )
        if not 0.0 <= self.margin < 1.0:
            raise StateError(f"friction margin must be in [0, 1), got {self.margin}")
        if not (self.step_deg > 0.0 and self.facets >= 3):
            raise StateError(
                f"contact sampling step must be > 0 deg and facets >= 3, got {self.step_deg} "
                f"and {self.facets}"
            )


class FrictionCone:
    """:class:`ContactLimits` at one state at A: the sampled fall and its constraint rows.

    Its outputs follow the joint limits' in y: the braking set's pivot impulse Λ_C (if φ̄_C is
    in the window), the pivot force at each sample (3 each), the sole's heights at each
    sample (``n_sole`` each).

    Args:
        contact: The request.
        planner: The planner (robot, settings, flows).
        q_A, v_A: The state at A.
        offset: Index in y of the first of its outputs (1 + 2 n_a).

    Raises:
        StateError: A bad request (:meth:`ContactLimits.check`), or ``until_deg`` outside
            (φ̄_A, φ̄_E].
    """

    def __init__(
        self,
        contact: ContactLimits,
        planner: SafeFallPlanner,
        q_A: FloatArray,
        v_A: FloatArray,
        offset: int,
    ) -> None:
        contact.check()
        r = planner.robot
        s = planner.settings
        self.contact = contact
        self.planner = planner
        self.robot = r
        self.friction = contact.friction
        self.offset = offset
        self.x_A = np.asarray(v_A, float)[np.asarray(r.active_idx)].copy()
        until_deg = contact.until_deg if contact.until_deg is not None else s.phi_C_deg
        until = math.radians(until_deg)
        if not planner.phi_A < until <= planner.phi_E:
            raise StateError(
                f"the lean angle up to which the fall must stay in the friction cone "
                f"(--contact-until) must be in (phi_A, phi_E] = ({s.phi_A_deg:g}, "
                f"{s.phi_E_deg:g}] deg, got {math.degrees(until):g}"
            )
        step = math.radians(contact.step_deg)
        k = max(1, int(math.ceil((until - planner.phi_A) / step - 1e-9)))
        grid = planner.phi_A + (until - planner.phi_A) * np.arange(1, k + 1) / k
        # φ̄_C itself is the braking instant, not a sample of either flow
        self.phis = np.array([p for p in grid if abs(p - planner.phi_C) > 1e-9])
        self.until = until
        self.brake_in_window = planner.phi_C <= until + 1e-12
        self.n_samples = 1 + len(self.phis)  # + the state right after the first set
        mu_eff = contact.friction * (1.0 - contact.margin)
        self.cone = cone_rows(mu_eff, contact.facets)
        self.P = pivot_impulse_map(r, q_A, v_A)  # Λ_A = P (x − x_A)
        self.w_force = r.total_mass * 9.81  # [N] scale of the force excess
        self.w_impulse = r.total_mass * 1.0  # [N·s] scale of the impulse excess (1 m/s)
        self.sample_phi_deg: list[float] = []
        self.sole = np.asarray(contact.sole_points, float).reshape(-1, 3)
        self.n_sole = len(self.sole) if contact.sole_joint is not None else 0
        self._kin = planner.flow.model.createData()
        self.w_height = 0.01  # [m] scale of the sole's penetration
        away = np.linalg.norm(self.sole, axis=1) > 1e-3  # the pivot is the joint's origin
        target = np.tile(np.where(away, contact.sole_lift, 0.0), (self.n_samples, 1))
        target[0] = 0.0  # right after the first set the sole has not moved yet
        self.sole_target = target.ravel() if self.n_sole else np.zeros(0)

    # -------------------------------------------------------------- the sampled shot
    def shoot(self, q_A: FloatArray, v_plus: FloatArray) -> tuple[Shot, list[FloatArray]]:
        """The shot from v⁺ sampled along the fall, and its outputs (empty if it fails)."""
        ss = sampled_shot(self.planner, q_A, v_plus, self.phis)
        shot = Shot(ss.psi_E, ss.q_C, ss.v_C, ss.v_D, ss.q_E, ss.v_E, ss.t_C, ss.t_E)
        extra: list[FloatArray] = []
        if shot.ok:
            if self.brake_in_window:
                if ss.braking_impulse is None:
                    raise SimulationError("a sampled shot braked without its pivot impulse")
                extra.append(ss.braking_impulse)
            keep = [i for i, p in enumerate(ss.phi) if p <= self.until + 1e-12]
            self.sample_phi_deg = [math.degrees(ss.phi[i]) for i in keep]
            extra += [
                reaction_force(self.robot, self.planner.flow, ss.q[i], ss.v[i], ss.locked[i])
                for i in keep
            ]
            extra += [self.sole_heights(ss.q[i]) for i in keep]
        return shot, extra

    def sole_heights(self, q: FloatArray) -> FloatArray:
        """Height of each sole point above the floor at q [m] (empty without a sole)."""
        if self.n_sole == 0 or self.contact.sole_joint is None:
            return np.zeros(0)
        pin.forwardKinematics(self.planner.flow.model, self._kin, q)
        M = self._kin.oMi[self.contact.sole_joint]
        return np.asarray((self.sole @ M.rotation.T + M.translation)[:, 2] - self.contact.floor_z)

    # -------------------------------------------------------------- its outputs in y
    def _parts(self, y: FloatArray) -> tuple[FloatArray | None, FloatArray]:
        """(Λ of the braking set or None, sampled forces (K, 3)) from y."""
        o = self.offset
        lam = None
        if self.brake_in_window:
            lam, o = y[o : o + 3], o + 3
        return lam, y[o : o + 3 * self.n_samples].reshape(-1, 3)

    def _heights(self, y: FloatArray, J: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Sampled sole heights (K · n_sole) and their Jacobian rows from y and J."""
        n = self.n_samples * self.n_sole
        return y[len(y) - n :], J[len(y) - n :]

    def sole_clearance(self, y: FloatArray) -> float:
        """Lowest sampled height of the sole above the floor [m] (inf without a sole)."""
        h, _ = self._heights(y, np.zeros((len(y), 0)))
        return float(np.min(h)) if len(h) else math.inf

    def _vectors(
        self, x: FloatArray, y: FloatArray, J: FloatArray
    ) -> list[tuple[FloatArray, FloatArray, float]]:
        """(vector, its Jacobian in x, scale) of every constrained pivot impulse and force."""
        out = [(self.P @ (x - self.x_A), self.P, self.w_impulse)]
        o = self.offset
        if self.brake_in_window:
            out.append((y[o : o + 3], J[o : o + 3], self.w_impulse))
            o += 3
        for k in range(self.n_samples):
            i = o + 3 * k
            out.append((y[i : i + 3], J[i : i + 3], self.w_force))
        return out

    # -------------------------------------------------------------- the constraints
    def ratios(self, x: FloatArray, y: FloatArray | None) -> dict[str, float]:
        """Required μ / μ of the first set's, the braking set's and the path's vectors."""
        mu = self.friction
        out = {
            "contact_first_set": required_friction(self.P @ (x - self.x_A)) / mu,
            "contact_braking": math.inf if self.brake_in_window else 0.0,
            "contact_path": math.inf,
        }
        if y is not None:
            lam, forces = self._parts(y)
            if lam is not None:
                out["contact_braking"] = required_friction(lam) / mu
            out["contact_path"] = max(required_friction(f) / mu for f in forces)
        return out

    def excess(self, x: FloatArray, y: FloatArray | None) -> float:
        """Σ of each constrained vector's largest pyramid-facet violation / scale.

        Plus the sole's largest penetration / 1 cm; inf if the shot failed.
        """
        if y is None:
            return math.inf
        zero = np.zeros((len(y), len(x)))
        tot = 0.0
        for f, _, w in self._vectors(x, y, zero):
            tot += max(0.0, -float(np.min(self.cone @ f)) / w)
        if self.n_sole:
            h, _ = self._heights(y, np.zeros((len(y), 0)))
            tot += max(0.0, -float(np.min(h - self.sole_target))) / self.w_height
        return tot

    def n_rows(self) -> int:
        """Rows of :meth:`rows`."""
        n = len(self.cone) * (1 + int(self.brake_in_window) + self.n_samples)
        return n + self.n_samples * self.n_sole

    def rows(
        self, x: FloatArray, y: FloatArray, J: FloatArray
    ) -> tuple[list[FloatArray], list[FloatArray]]:
        """The linearised rows (G blocks, h blocks).

        C J_f s / w + C f / w ≥ 0 per vector, (J_h s + h − h_min) / 1 cm ≥ 0 for the sole.
        """
        G, h = [], []
        for f, jf, w in self._vectors(x, y, J):
            G.append(self.cone @ jf / w)
            h.append(self.cone @ f / w)
        if self.n_sole:
            hs, jh = self._heights(y, J)
            G.append(jh / self.w_height)
            h.append((hs - self.sole_target) / self.w_height)
        return G, h
