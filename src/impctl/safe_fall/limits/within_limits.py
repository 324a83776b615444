"""The first impulse set chosen within the robot's joint velocity limits and a torque budget.

Over 400 lines: the within-limits problem (velocity limits, torque budget, contact constraints)
and its hand-written SQP share one cached shooting state. The SQP is kept because it is measured
faster than SciPy's SLSQP (3.9x less CPU) and trust-constr (15x) on the same problems, all
solving every request (bench/bench_within_limits.py).

Eq. (5.12) picks the first impulse set by a plain pseudo-inverse, and the shooting correction
of :meth:`~impctl.safe_fall.point_foot.online.SafeFallPlanner.refine` by an unconstrained Newton
iteration; neither looks at the URDF's limits (Remark 5.5.1 only checks them afterwards).
Here the active velocities after the first set, x = v_a⁺ (n_a unknowns; the passive ones follow
from Eq. 5.11), are chosen subject to

* **velocity after the first set**: |x_j| ≤ v̄_j, v̄ = ``robot.velocity_limit[robot.active_idx]``,
  and its jump |x_j − v_a,A,j| ≤ v̄_j (``limit_first_jump``, as
  :func:`~impctl.safe_fall.point_foot.planner.fall_metrics` flags a jump larger than the limit too);
* **velocity at C** (before the braking set): |v_a,C,j(x)| ≤ v̄_j — the braking set jumps the
  active velocities from v_a,C to 0 (Step B.4), so this keeps the braking jump within the
  limits too (the free fall between A and C can make the active joints *faster*);
* **peak-torque budget** of the first set: |Ī_j| ≤ c · τ̄_j · Δt with Ī = M̄ (v⁺ − v⁻)
  (Eq. 5.13), τ̄ = ``robot.effort_limit[robot.active_idx]``, c = ``torque_factor`` (default
  10) and Δt = ``impulse_duration`` (default 0.02 s): an impulse of magnitude c τ̄ Δt is what
  a rectangular torque pulse of c times the rated effort delivers in Δt. The same budget is
  applied to the braking set at C (``limit_braking=True``), whose impulse depends on x through
  the state at C.

Only the end points of the free fall A → C are constrained (the active velocities in between
are not sampled). All limits are enforced with a relative ``margin`` (default 1e-3) so that the
simulated fall, whose state at C differs from the planner's shot by the integrators'
tolerances, stays within them. Methods:

* :func:`plan_within_limits` — a sequential quadratic programme on the shooting function
  ψ_E(x) (finite-difference Jacobian of ψ_E, v_a,C and the braking impulse, forward steps of
  1e-4 rad/s as in :meth:`SafeFallPlanner.refine`): each step is the minimum-norm step onto
  the linearised surface ψ_E = ψ* subject to the linearised limits (a small QP solved by
  ``scipy.optimize.minimize(method="SLSQP")``; when the limits are inactive it is exactly
  the Newton step −F ∇ψ/‖∇ψ‖² of ``refine``, so both give the same answer), with backtracking
  on the merit |ψ_E − ψ*| [deg] + 100 · Σ max(0, ratio − 1). If that does not land, the
  reachable range is computed; a target outside it raises
  :class:`~impctl.errors.UnreachableTargetError` with ``closest`` at the range's edge, a target
  inside it is found by bisection on the segment between the two range end points, then
  polished by the SQP (the first-set constraints are linear, hence convex along the segment;
  those at C are not, so a bisection point can violate them).
* :func:`reachable_range` — min and max of ψ_E − ψ_ref subject to all the limits, by SLSQP
  from ``starts`` starting points (no impulse clipped into the velocity box, then, seeded and
  alternating, impulses uniform in the budget box mapped to velocities by Eq. 5.13 and
  velocities uniform in the velocity box), keeping the best feasible optimum of each side.
  A local method: the range is an inner estimate that can grow with more starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.optimize import minimize

from impctl.angles import wrap_angle
from impctl.errors import SimulationError, StateError, UnreachableTargetError
from impctl.impulse import impulse_vector, jump_from_active_velocities, partition
from impctl.safe_fall.limits.contact_check import (
    cone_rows,
    pivot_impulse_map,
    reaction_force,
    required_friction,
    sampled_shot,
)
from impctl.safe_fall.point_foot.online import SafeFallPlanner, Shot
from impctl.safe_fall.point_foot.shooting import fd_jacobian, newton_step, shooting_iterations

__all__ = [
    "ContactLimits",
    "WithinLimitsResult",
    "ReachableRange",
    "plan_within_limits",
    "reachable_range",
    "reachable_range_detail",
    "limit_ratios",
]

FloatArray = NDArray[np.float64]

#: Default peak-torque multiple c of the effort limits.
TORQUE_FACTOR = 10.0
#: Default impulse duration Δt [s] of the torque budget c · τ̄ · Δt.
IMPULSE_DURATION = 0.02
#: Feasibility tolerance on the limit ratios (|value| / limit ≤ 1 + FEAS_TOL).
FEAS_TOL = 1e-6
_MERIT_WEIGHT = 100.0  # deg of direction error per unit of limit-ratio excess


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


@dataclass
class WithinLimitsResult:
    """The first impulse set chosen within the limits.

    Attributes:
        v_plus: Velocity after the first impulse set, shape (n,).
        shot: The forward shot from it (ψ_E, state at C, after braking, on the floor).
        psi_deg: Achieved fall direction ψ_E [deg].
        error_deg: ψ_E − ψ* [deg] (wrapped).
        ratios: Largest |value| / limit of each constraint group: ``post_impulse`` (|v_a⁺|/v̄),
            ``first_jump`` (|v_a⁺ − v_a⁻|/v̄),
            ``at_C`` (|v_a,C|/v̄ = braking jump / v̄), ``impulse`` (|Ī|/budget of the first set),
            ``braking_impulse`` (|Ī| at C / budget).
        iterations: SQP iterations (plus bisection steps, if used).
        feasible: Every limit holds (ratios ≤ 1 + 1e-6) and |error| < tol.
        method: "sqp" or "sqp+bisection".
        impulse: Active impulses of the first set Ī [N·m·s].
        impulse_budget: c · τ̄ · Δt [N·m·s].
        range_deg: The reachable range of ψ_E − ψ_ref [deg], if it was computed.
        history_deg: ψ_E after each SQP iteration [deg].
        contact_info: With :class:`ContactLimits`: the required friction of the first and
            braking pivot impulses and the largest along the sampled fall (``path``), the
            sampled lean angles [deg] and the sole's lowest height above the floor [m].
    """

    v_plus: FloatArray
    shot: Shot
    psi_deg: float
    error_deg: float
    ratios: dict[str, float]
    iterations: int
    feasible: bool
    method: str = "sqp"
    impulse: FloatArray | None = None
    impulse_budget: FloatArray | None = None
    range_deg: tuple[float, float] | None = None
    history_deg: list[float] = field(default_factory=list)
    contact_info: dict[str, Any] | None = None

    @property
    def max_ratio(self) -> float:
        """Largest limit ratio over all groups."""
        return max(self.ratios.values())


@dataclass
class ReachableRange:
    """Range of ψ_E − ψ_ref reachable within the limits, with its end points.

    Attributes:
        min_change_deg, max_change_deg: The range [deg].
        x_min, x_max: Active velocities after the first set at the two ends.
        psi_ref_deg: ψ_ref [deg] (the default fall from A unless given).
        evaluations: Number of forward shots used.
        method: Description of the method.
    """

    min_change_deg: float
    max_change_deg: float
    x_min: FloatArray
    x_max: FloatArray
    psi_ref_deg: float
    evaluations: int
    method: str


class _Problem:
    """Shooting function and limits of one state at A (shots cached by x)."""

    def __init__(
        self,
        planner: SafeFallPlanner,
        q_A: FloatArray,
        v_A: FloatArray,
        torque_factor: float,
        impulse_duration: float,
        limit_braking: bool,
        velocity_limit: FloatArray | None = None,
        margin: float = 0.0,
        limit_first_jump: bool = True,
        fd_step: float = 1e-4,
        contact: ContactLimits | None = None,
    ) -> None:
        r = planner.robot
        if not (torque_factor > 0 and impulse_duration > 0):
            raise StateError(
                f"torque_factor and impulse_duration must be > 0, got {torque_factor} and "
                f"{impulse_duration}"
            )
        self.planner = planner
        self.robot = r
        self.q_A = np.asarray(q_A, float)
        self.v_A = np.asarray(v_A, float)
        self.a = np.asarray(r.active_idx)
        self.na = len(self.a)
        self.vlim_true = np.asarray(
            r.velocity_limit[self.a] if velocity_limit is None else velocity_limit, float
        ).reshape(-1)
        if not 0.0 <= margin < 1.0:
            raise StateError(f"margin must be in [0, 1), got {margin}")
        self.vlim = self.vlim_true * (1.0 - margin)
        if self.vlim.shape != (self.na,):
            raise StateError(
                f"velocity_limit needs {self.na} values (one per active joint), "
                f"got {self.vlim.size}"
            )
        self.budget_true = (
            torque_factor * np.asarray(r.effort_limit[self.a], float) * impulse_duration
        )
        self.budget = self.budget_true * (1.0 - margin)
        if not (np.all(self.vlim > 0) and np.all(self.budget > 0)):
            raise StateError(
                f"{r.name}: every active joint needs a positive URDF velocity and effort limit "
                f"(velocity {self.vlim.tolist()}, effort {r.effort_limit[self.a].tolist()})"
            )
        self.limit_braking = limit_braking
        self.limit_first_jump = limit_first_jump
        self.fd_step = fd_step
        self.part = partition(r.mass_matrix(self.q_A), r.passive_idx, self.a)
        self.xA = self.v_A[self.a].copy()
        # box of x: |x| ≤ v̄ and, with limit_first_jump, |x − x_A| ≤ v̄ (the jump of the first set)
        self.lo, self.hi = -self.vlim.copy(), self.vlim.copy()
        if limit_first_jump:
            self.lo = np.maximum(self.lo, self.xA - self.vlim)
            self.hi = np.minimum(self.hi, self.xA + self.vlim)
            if np.any(self.lo > self.hi):
                bad = [
                    f"{r.active_names[k]} {self.xA[k]:+.3f} rad/s (limit {self.vlim[k]:.3f})"
                    for k in np.flatnonzero(self.lo > self.hi)
                ]
                raise UnreachableTargetError(
                    f"{r.name}: at phi_A the default fall already moves {', '.join(bad)} faster "
                    "than twice the URDF velocity limit, so no first impulse set of one limit's "
                    "jump brings it within the limit; make other joints active (impctl robot init "
                    "URDF --stance LINK --active J1,J2,...) or run without --within-limits",
                    closest=None,
                )
        # Ī(x) = A_imp (x − x_A): Eq. (5.13) with v⁺ from Eq. (5.11), linear in x
        self.A_imp = np.column_stack(
            [
                impulse_vector(
                    self.part,
                    self.v_A,
                    jump_from_active_velocities(self.part, self.v_A, self.xA + e),
                )
                for e in np.eye(self.na)
            ]
        )
        self._cache: dict[bytes, tuple[Shot, FloatArray | None]] = {}
        self.evaluations = 0
        self.contact = contact
        if contact is not None:
            contact.check()
            s = planner.settings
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
            self.P = pivot_impulse_map(r, self.q_A, self.v_A)  # Λ_A = P (x − x_A)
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

    # -------------------------------------------------------------- evaluation
    def v_plus(self, x: FloatArray) -> FloatArray:
        return jump_from_active_velocities(self.part, self.v_A, x)

    def evaluate(self, x: FloatArray) -> tuple[Shot, FloatArray | None]:
        """Shot from x and y = [ψ_E, v_a,C (n_a), Ī_brake (n_a)] (None if it fails)."""
        key = np.asarray(x, float).tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        self.evaluations += 1
        extra: list[FloatArray] = []
        if self.contact is None:
            shot = self.planner.shoot(self.q_A, self.v_plus(x))
        else:
            ss = sampled_shot(self.planner, self.q_A, self.v_plus(x), self.phis)
            shot = Shot(ss.psi_E, ss.q_C, ss.v_C, ss.v_D, ss.q_E, ss.v_E, ss.t_C, ss.t_E)
            if shot.ok:
                if self.brake_in_window:
                    assert ss.braking_impulse is not None
                    extra.append(ss.braking_impulse)
                keep = [i for i, p in enumerate(ss.phi) if p <= self.until + 1e-12]
                self.sample_phi_deg = [math.degrees(ss.phi[i]) for i in keep]
                extra += [
                    reaction_force(self.robot, self.planner.flow, ss.q[i], ss.v[i], ss.locked[i])
                    for i in keep
                ]
                extra += [self.sole_heights(ss.q[i]) for i in keep]
        if not shot.ok:
            out: tuple[Shot, FloatArray | None] = (shot, None)
        else:
            if shot.q_C is None or shot.v_C is None or shot.v_D is None:
                raise SimulationError("a shot reached the floor without its braking state at C")
            pc = partition(self.robot.mass_matrix(shot.q_C), self.robot.passive_idx, self.a)
            ib = impulse_vector(pc, shot.v_C, shot.v_D)
            out = (shot, np.concatenate([[shot.psi_E], shot.v_C[self.a], ib, *extra]))
        self._cache[key] = out
        return out

    def jacobian(self, x: FloatArray, y: FloatArray) -> FloatArray:
        """Forward-difference Jacobian of y (ψ_E wrapped around y[0]); as in refine."""
        return fd_jacobian(lambda xx: self.evaluate(xx)[1], x, y, self.fd_step)

    # -------------------------------------------------------------- constraints
    def ratios(self, x: FloatArray, y: FloatArray | None, true: bool = True) -> dict[str, float]:
        """Largest |value| / limit per constraint group (inf where the shot failed).

        ``true``: relative to the URDF limits and budget; else to the ones constrained (with
        the margin).
        """
        na = self.na
        vl, bu = (self.vlim_true, self.budget_true) if true else (self.vlim, self.budget)
        x = np.asarray(x, float)
        imp = self.A_imp @ (x - self.xA)
        out = {
            "post_impulse": float(np.max(np.abs(x) / vl)),
            "first_jump": float(np.max(np.abs(x - self.xA) / vl)),
            "impulse": float(np.max(np.abs(imp) / bu)),
            "at_C": math.inf,
            "braking_impulse": math.inf,
        }
        if y is not None:
            out["at_C"] = float(np.max(np.abs(y[1 : 1 + na]) / vl))
            out["braking_impulse"] = float(np.max(np.abs(y[1 + na : 1 + 2 * na]) / bu))
        if self.contact is not None:
            mu = self.contact.friction
            out["contact_first_set"] = required_friction(self.P @ (x - self.xA)) / mu
            out["contact_braking"] = math.inf if self.brake_in_window else 0.0
            out["contact_path"] = math.inf
            if y is not None:
                lam, forces = self._contact_parts(y)
                if lam is not None:
                    out["contact_braking"] = required_friction(lam) / mu
                out["contact_path"] = max(required_friction(f) / mu for f in forces)
        return out

    # -------------------------------------------------------------- contact (friction cone)
    def sole_heights(self, q: FloatArray) -> FloatArray:
        """Height of each sole point above the floor at q [m] (empty without a sole)."""
        if self.n_sole == 0:
            return np.zeros(0)
        assert self.contact is not None and self.contact.sole_joint is not None
        pin.forwardKinematics(self.planner.flow.model, self._kin, q)
        M = self._kin.oMi[self.contact.sole_joint]
        return np.asarray((self.sole @ M.rotation.T + M.translation)[:, 2] - self.contact.floor_z)

    def _contact_parts(self, y: FloatArray) -> tuple[FloatArray | None, FloatArray]:
        """(Λ of the braking set or None, sampled forces (K, 3)) from y."""
        o = 1 + 2 * self.na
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

    def _contact_vectors(
        self, x: FloatArray, y: FloatArray, J: FloatArray
    ) -> list[tuple[FloatArray, FloatArray, float]]:
        """(vector, its Jacobian in x, scale) of every constrained pivot impulse and force."""
        out = [(self.P @ (x - self.xA), self.P, self.w_impulse)]
        o = 1 + 2 * self.na
        if self.brake_in_window:
            out.append((y[o : o + 3], J[o : o + 3], self.w_impulse))
            o += 3
        for k in range(self.n_samples):
            i = o + 3 * k
            out.append((y[i : i + 3], J[i : i + 3], self.w_force))
        return out

    def contact_excess(self, x: FloatArray, y: FloatArray) -> float:
        """Σ over the constrained vectors of their largest pyramid-facet violation / scale."""
        zero = np.zeros((len(y), self.na))
        tot = 0.0
        for f, _, w in self._contact_vectors(x, y, zero):
            tot += max(0.0, -float(np.min(self.cone @ f)) / w)
        if self.n_sole:
            h, _ = self._heights(y, np.zeros((len(y), 0)))
            tot += max(0.0, -float(np.min(h - self.sole_target))) / self.w_height
        return tot

    def n_ineq(self) -> int:
        """Number of rows of :meth:`lin_ineq`."""
        n = 4 * self.na + (2 * self.na if self.limit_braking else 0)
        if self.contact is not None:
            n += len(self.cone) * (1 + int(self.brake_in_window) + self.n_samples)
            n += self.n_samples * self.n_sole
        return n

    def violation(self, x: FloatArray, y: FloatArray | None) -> float:
        """Σ over constrained groups of max(0, ratio − 1) (inf if the shot failed)."""
        r = self.ratios(x, y, true=False)
        keys = ["post_impulse", "impulse", "at_C"]
        keys += ["braking_impulse"] if self.limit_braking else []
        keys += ["first_jump"] if self.limit_first_jump else []
        out = float(sum(max(0.0, r[k] - 1.0) for k in keys))
        if self.contact is not None:
            out += math.inf if y is None else self.contact_excess(x, y)
        return out

    def feasible(self, x: FloatArray, y: FloatArray | None) -> bool:
        return y is not None and self.violation(x, y) <= FEAS_TOL

    def lin_ineq(
        self, x: FloatArray, y: FloatArray, J: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """(G, h) with G s + h ≥ 0 the linearised nonlinear + linear constraints at x (step s)."""
        na = self.na
        rows_G = []
        rows_h = []
        imp = self.A_imp @ (x - self.xA)
        groups = [(imp, self.A_imp, self.budget), (y[1 : 1 + na], J[1 : 1 + na], self.vlim)]
        if self.limit_braking:
            groups.append((y[1 + na : 1 + 2 * na], J[1 + na : 1 + 2 * na], self.budget))
        for val, jac, lim in groups:
            rows_G += [-jac / lim[:, None], jac / lim[:, None]]
            rows_h += [1.0 - val / lim, 1.0 + val / lim]
        if self.contact is not None:
            for f, jf, w in self._contact_vectors(x, y, J):
                rows_G.append(self.cone @ jf / w)
                rows_h.append(self.cone @ f / w)
        if self.contact is not None and self.n_sole:
            h, jh = self._heights(y, J)
            rows_G.append(jh / self.w_height)
            rows_h.append((h - self.sole_target) / self.w_height)
        return np.vstack(rows_G), np.concatenate(rows_h)

    def box(self) -> list[tuple[float, float]]:
        return [(float(lo), float(hi)) for lo, hi in zip(self.lo, self.hi)]

    def clip(self, x: FloatArray) -> FloatArray:
        return np.clip(np.asarray(x, float), self.lo, self.hi)


def _limited(prob: _Problem) -> bool:
    """Whether the joint limits are the URDF's (not lifted for a contact-only plan)."""
    return bool(np.all(prob.vlim_true <= prob.robot.velocity_limit[prob.a] * (1 + 1e-12)))


def _qp_step(
    prob: _Problem, x: FloatArray, y: FloatArray, J: FloatArray, F: float
) -> FloatArray | None:
    """Minimum-norm step onto the linearised ψ_E = ψ* within the linearised limits.

    Falls back to the step that minimises the linearised |ψ_E − ψ*| within the limits when the
    surface cannot be reached. Returns None if the QP fails.
    """
    g = J[0]
    s_newton = newton_step(g, F)
    if s_newton is None:
        return None
    gg = float(g @ g)
    G, h = prob.lin_ineq(x, y, J)
    lo = prob.lo - x
    hi = prob.hi - x
    if (
        np.all(s_newton >= lo - 1e-12)
        and np.all(s_newton <= hi + 1e-12)
        and np.all(G @ s_newton + h >= -1e-12)
    ):
        return s_newton  # limits inactive: exactly the Newton step of SafeFallPlanner.refine
    bounds = list(zip(lo, hi))
    ineq = {"type": "ineq", "fun": lambda s: G @ s + h, "jac": lambda s: G}
    s0 = np.clip(np.zeros_like(x), lo, hi)
    res = minimize(
        lambda s: float(s @ s),
        s0,
        jac=lambda s: 2 * s,
        method="SLSQP",
        bounds=bounds,
        constraints=[
            {"type": "eq", "fun": lambda s: np.array([g @ s + F]), "jac": lambda s: g[None, :]},
            ineq,
        ],
        options={"maxiter": 100, "ftol": 1e-14},
    )
    if res.success and abs(g @ res.x + F) < 1e-6 * max(1.0, abs(F)):
        return np.clip(res.x, lo, hi)
    # target surface not reachable within the linearised limits: get as close as possible
    scale = 1.0 / gg
    res = minimize(
        lambda s: float((g @ s + F) ** 2 / (F * F + 1e-30) + 1e-8 * scale * (s @ s)),
        s0,
        jac=lambda s: 2 * (g @ s + F) * g / (F * F + 1e-30) + 2e-8 * scale * s,
        method="SLSQP",
        bounds=bounds,
        constraints=[ineq],
        options={"maxiter": 100, "ftol": 1e-14},
    )
    if not np.all(np.isfinite(res.x)):
        return None
    return np.clip(res.x, lo, hi)


def _sqp(
    prob: _Problem, x0: FloatArray, psi_target: float, tol_deg: float, max_iter: int
) -> tuple[FloatArray, FloatArray | None, int, list[float]]:
    """SQP iterations from x0: the shooting step with the QP's step.

    Returns the best iterate by the merit |ψ_E − ψ*| [deg] + 100 · violation.
    """
    x = prob.clip(x0)
    _, y = prob.evaluate(x)
    if y is None:
        return x, None, 0, []

    def merit(xx: FloatArray, yy: FloatArray) -> float:
        return abs(math.degrees(wrap_angle(yy[0] - psi_target))) + _MERIT_WEIGHT * prob.violation(
            xx, yy
        )

    return shooting_iterations(
        lambda xx: prob.evaluate(xx)[1],
        x,
        y,
        psi_target,
        tol_deg=tol_deg,
        max_iter=max_iter,
        jacobian=prob.jacobian,
        step=lambda xx, yy, J, F: _qp_step(prob, xx, yy, J, F),
        merit=merit,
        done=prob.feasible,
        project=prob.clip,
    )


def _result(
    prob: _Problem,
    x: FloatArray,
    psi_target: float,
    tol_deg: float,
    it: int,
    method: str,
    hist: list[float],
    rng: tuple[float, float] | None = None,
) -> WithinLimitsResult:
    shot, y = prob.evaluate(x)
    psi = math.degrees(shot.psi_E) if shot.ok else math.nan
    err = math.degrees(wrap_angle(shot.psi_E - psi_target)) if shot.ok else math.nan
    ok = prob.feasible(x, y) and abs(err) < tol_deg
    info = None
    if prob.contact is not None and y is not None:
        mu = prob.contact.friction
        r = prob.ratios(x, y)
        info = {
            "required_friction": {
                k.removeprefix("contact_"): v * mu for k, v in r.items() if k.startswith("contact_")
            },
            "sample_phi_deg": list(prob.sample_phi_deg),
            "sole_clearance_m": prob.sole_clearance(y) if prob.n_sole else None,
        }
    return WithinLimitsResult(
        prob.v_plus(x),
        shot,
        psi,
        err,
        prob.ratios(x, y),
        it,
        bool(ok),
        method,
        prob.A_imp @ (x - prob.xA),
        prob.budget.copy(),
        rng,
        hist,
        info,
    )


def _psi_reference(planner: SafeFallPlanner, q_A: FloatArray, v_A: FloatArray) -> float:
    """ψ of the default (zero-torque) fall from A to φ̄_E [rad]."""
    e = planner.flow.to_phi(q_A, v_A, planner.phi_E, t_max=planner.settings.t_max)
    if e is None:
        raise UnreachableTargetError(
            f"{planner.robot.name}'s default fall from this state does not reach phi_E",
            closest=None,
        )
    return planner.flow.psi(e.q)


def _range(
    prob: _Problem, psi_ref: float, starts: int, rng_seed: int, max_iter: int
) -> ReachableRange:
    rng = np.random.default_rng(rng_seed)
    x_starts = [prob.clip(prob.xA)]
    for k in range(max(0, starts - 1)):
        if k % 2 == 0:
            # impulses uniform in the torque budget box, mapped to velocities by Eq. (5.13)
            imp = rng.uniform(-prob.budget, prob.budget)
            x_starts.append(prob.clip(prob.xA + np.linalg.lstsq(prob.A_imp, imp, rcond=None)[0]))
        else:
            x_starts.append(rng.uniform(prob.lo, prob.hi))
    na = prob.na
    best: dict[int, tuple[float, FloatArray]] = {}
    for sign in (+1, -1):  # +1: maximise the change, −1: minimise it

        def fun(x: FloatArray, sign: int = sign) -> float:
            _, y = prob.evaluate(x)
            return 1e3 if y is None else -sign * math.degrees(wrap_angle(y[0] - psi_ref))

        def jac(x: FloatArray, sign: int = sign) -> FloatArray:
            _, y = prob.evaluate(x)
            if y is None:
                return np.zeros(na)
            return -sign * math.degrees(1.0) * prob.jacobian(x, y)[0]

        def cons(x: FloatArray) -> FloatArray:
            _, y = prob.evaluate(x)
            if y is None:
                return -np.ones(prob.n_ineq())
            G, h = prob.lin_ineq(x, y, np.zeros((len(y), na)))
            return h

        def cons_jac(x: FloatArray) -> FloatArray:
            _, y = prob.evaluate(x)
            if y is None:
                return np.zeros((prob.n_ineq(), na))
            G, _ = prob.lin_ineq(x, y, prob.jacobian(x, y))
            return G

        for x0 in x_starts:
            res = minimize(
                fun,
                x0,
                jac=jac,
                method="SLSQP",
                bounds=prob.box(),
                constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                options={"maxiter": max_iter, "ftol": 1e-9},
            )
            # SLSQP may stop at an infeasible point: also consider the best feasible point seen
            for x in (prob.clip(res.x), prob.clip(x0)):
                _, y = prob.evaluate(x)
                if y is None or not prob.feasible(x, y):
                    continue
                val = sign * math.degrees(wrap_angle(y[0] - psi_ref))
                if sign not in best or val > best[sign][0]:
                    best[sign] = (val, x)
    if prob.contact is not None:
        # with the friction cone SLSQP often ends infeasible (its line search stalls at the
        # cone's apex): every shot it took is a real fall, so keep the best feasible one
        for key, (_, y) in list(prob._cache.items()):
            x = np.frombuffer(key, dtype=float).copy()
            if y is None or not prob.feasible(x, y):
                continue
            ch = math.degrees(wrap_angle(y[0] - psi_ref))
            for sign in (+1, -1):
                if sign not in best or sign * ch > best[sign][0]:
                    best[sign] = (sign * ch, x)
    if +1 not in best:
        if prob.contact is not None:
            raise UnreachableTargetError(
                f"{prob.robot.name}: no first impulse set found that keeps "
                f"{'the joint limits, ' if _limited(prob) else ''}the pivot's impulses and "
                f"force up to phi = {math.degrees(prob.until):.1f} deg inside the friction cone "
                f"of mu = {prob.contact.friction:g}"
                f"{' and the sole above the floor' if prob.n_sole else ''} (tried {starts} "
                "starts); raise --friction, or lower --contact-until (the lean angle the fall "
                "must stay physical to)",
                closest=None,
            )
        raise UnreachableTargetError(
            f"{prob.robot.name}: no first impulse set found that keeps the active velocities at "
            "A and C within the URDF velocity limits and the impulses within the torque budget "
            f"(tried {starts} starts); raise --torque-factor or --impulse-duration",
            closest=None,
        )
    return ReachableRange(
        -best[-1][0],
        best[+1][0],
        best[-1][1],
        best[+1][1],
        math.degrees(psi_ref),
        prob.evaluations,
        f"SLSQP max/min of psi_E - psi_ref from {starts} starts (no impulse clipped, then "
        f"random impulses in the budget box / velocities in the limit box, rng_seed {rng_seed}), "
        "finite-difference gradients",
    )


def reachable_range_detail(
    planner: SafeFallPlanner,
    q_A: FloatArray,
    v_A: FloatArray,
    *,
    psi_reference: float | None = None,
    torque_factor: float = TORQUE_FACTOR,
    impulse_duration: float = IMPULSE_DURATION,
    limit_braking: bool = True,
    velocity_limit: FloatArray | None = None,
    margin: float = 1e-3,
    limit_first_jump: bool = True,
    starts: int = 4,
    rng_seed: int = 0,
    max_iter: int = 40,
    contact: ContactLimits | None = None,
) -> ReachableRange:
    """:func:`reachable_range` with the end points and the method.

    ``velocity_limit`` overrides the URDF's limits of the active joints [rad/s]; the other
    keywords are those of :func:`plan_within_limits`.

    Raises:
        UnreachableTargetError: No feasible first impulse set was found.
    """
    prob = _Problem(
        planner,
        q_A,
        v_A,
        torque_factor,
        impulse_duration,
        limit_braking,
        velocity_limit,
        margin,
        limit_first_jump,
        contact=contact,
    )
    psi_ref = _psi_reference(planner, q_A, v_A) if psi_reference is None else psi_reference
    return _range(prob, psi_ref, starts, rng_seed, max_iter)


def reachable_range(
    planner: SafeFallPlanner,
    q_A: FloatArray,
    v_A: FloatArray,
    **kwargs: Any,
) -> tuple[float, float]:
    """Range of direction changes ψ_E − ψ_ref reachable within the limits [deg].

    Maximises and minimises ψ_E(v_a⁺) − ψ_ref subject to all limits of the module docstring by
    SLSQP from several starts (see :func:`reachable_range_detail` for the keywords:
    ``psi_reference`` (default: the zero-torque fall from A), ``torque_factor``,
    ``impulse_duration``, ``limit_braking``, ``starts``, ``rng_seed``, ``max_iter``). Being a local
    method, the range is an inner estimate.

    Returns:
        (min_change_deg, max_change_deg).

    Raises:
        UnreachableTargetError: No feasible first impulse set was found.
    """
    r = reachable_range_detail(planner, q_A, v_A, **kwargs)
    return r.min_change_deg, r.max_change_deg


def plan_within_limits(
    planner: SafeFallPlanner,
    q_A: FloatArray,
    v_A: FloatArray,
    psi_target: float,
    *,
    torque_factor: float = TORQUE_FACTOR,
    impulse_duration: float = IMPULSE_DURATION,
    tol_deg: float = 0.5,
    starts: int = 4,
    v_plus0: FloatArray | None = None,
    limit_braking: bool = True,
    velocity_limit: FloatArray | None = None,
    margin: float = 1e-3,
    limit_first_jump: bool = True,
    psi_reference: float | None = None,
    reachable: ReachableRange | None = None,
    max_iter: int = 20,
    rng_seed: int = 0,
    contact: ContactLimits | None = None,
) -> WithinLimitsResult:
    """First impulse set at A that lands at ψ* within the velocity limits and torque budget.

    Args:
        planner: The planner (robot, settings, flows).
        q_A: Configuration at A.
        v_A: Velocity at A (before the first set).
        psi_target: ψ* [rad].
        torque_factor: c of the impulse budget |Ī_j| ≤ c τ̄_j Δt (default 10).
        impulse_duration: Δt [s] of the budget (default 0.02 s).
        tol_deg: Landing tolerance |ψ_E − ψ*| [deg].
        starts: SLSQP starts of the reachable-range computation (used only if the SQP from
            ``v_plus0`` and from no impulse does not land).
        v_plus0: Optional warm start (e.g. the library's decision, Eq. 5.16). The SQP runs
            from the starts (v_plus0, no impulse, the ends of ``reachable``) in the order of
            how near their shot lands to ψ*.
        limit_braking: Also keep the braking set's impulse within the budget.
        velocity_limit: Override of the URDF's velocity limits of the active joints [rad/s].
        margin: The limits and budgets are enforced as (1 − margin) times their value, so that
            the simulated fall (whose state at C differs from the planner's shot by the
            integrators' tolerances) stays within them; ratios are reported against the
            full values.
        limit_first_jump: Also bound the jump of the first set, |v_a⁺ − v_a⁻| ≤ v̄ (as
            :func:`~impctl.safe_fall.point_foot.planner.fall_metrics` checks jumps and values).
        psi_reference: ψ_ref [rad] of the changes in messages (default: zero-torque fall from A).
        reachable: A range computed beforehand (e.g. offline, by :func:`reachable_range_detail`
            at the nominal state at A, with the same limits): used instead of computing it
            online when the SQP does not land, which takes seconds; its end points are extra
            SQP starts and bracket the bisection.
        max_iter: SQP iterations per start.
        rng_seed: Seed of the random starts.
        contact: Also keep the pivot's impulses and force along the fall inside the friction
            cone (:class:`ContactLimits`): a plan a real foot with friction μ can carry.

    Returns:
        A feasible :class:`WithinLimitsResult` (``feasible`` is True).

    Raises:
        UnreachableTargetError: ψ* is outside the range reachable within the limits; ``closest``
            is the nearest reachable ψ_E [deg] (the range's edge), ``closest_change`` that
            edge as a change from ψ_ref [deg] and ``range_deg`` the range.
    """
    prob = _Problem(
        planner,
        q_A,
        v_A,
        torque_factor,
        impulse_duration,
        limit_braking,
        velocity_limit,
        margin,
        limit_first_jump,
        contact=contact,
    )
    best: WithinLimitsResult | None = None
    total_it = 0
    x_starts = [prob.clip(np.asarray(v_plus0, float)[prob.a])] if v_plus0 is not None else []
    x_starts.append(prob.clip(prob.xA))
    if reachable is not None:
        x_starts += [prob.clip(reachable.x_min), prob.clip(reachable.x_max)]
    if len(x_starts) > 1:
        # the start that lands nearest the target (one shot each, cached) goes first
        def miss(x0: FloatArray) -> float:
            _, y0 = prob.evaluate(x0)
            return math.inf if y0 is None else abs(wrap_angle(y0[0] - psi_target))

        x_starts.sort(key=miss)
    for x0 in x_starts:
        x, y, it, hist = _sqp(prob, x0, psi_target, tol_deg, max_iter)
        total_it += it
        if y is None:
            continue
        res = _result(prob, x, psi_target, tol_deg, total_it, "sqp", hist)
        if res.feasible:
            return res
        if best is None or (prob.feasible(x, y) and abs(res.error_deg) < abs(best.error_deg)):
            best = res
    if reachable is not None:
        rr = reachable
        psi_ref = math.radians(rr.psi_ref_deg)
    else:
        psi_ref = _psi_reference(planner, q_A, v_A) if psi_reference is None else psi_reference
        rr = _range(prob, psi_ref, starts, rng_seed, 40)
    lo, hi = rr.min_change_deg, rr.max_change_deg
    want = math.degrees(wrap_angle(psi_target - psi_ref))
    if not lo - tol_deg < want < hi + tol_deg:
        edge = hi if want >= hi else lo
        if prob.contact is None:
            msg = (
                f"fall direction change {want:.2f} deg is outside the range reachable within "
                f"the joint limits, [{lo:.2f}, {hi:.2f}] deg (torque budget --torque-factor "
                f"{torque_factor:g} x effort x --impulse-duration {impulse_duration:g} s); the "
                f"closest is {edge:.2f} deg: ask for --change in that range, or raise "
                "--torque-factor or --impulse-duration"
            )
        else:
            msg = (
                f"fall direction change {want:.2f} deg is outside the range reachable with the "
                f"pivot's impulses and force up to phi = {math.degrees(prob.until):.1f} deg "
                f"inside the friction cone of mu = {prob.contact.friction:g}"
                f"{' and the joint limits' if _limited(prob) else ''}"
                f"{', the sole above the floor' if prob.n_sole else ''}, [{lo:.2f}, {hi:.2f}] deg "
                f"(an inner estimate); the closest is {edge:.2f} deg: ask for --change in that "
                "range, or lower --contact-until or raise --friction"
            )
        exc = UnreachableTargetError(
            msg, closest=math.degrees(psi_ref) + edge, closest_change=edge, range_deg=(lo, hi)
        )
        raise exc
    # inside the range: bisection on the segment x_min → x_max (ψ_E continuous along it)
    a_, b_ = 0.0, 1.0

    def ch(t: float) -> tuple[FloatArray, float | None]:
        x = (1 - t) * rr.x_min + t * rr.x_max
        _, y = prob.evaluate(x)
        return x, None if y is None else math.degrees(wrap_angle(y[0] - psi_ref))

    fa, fb = lo - want, hi - want
    x_mid = rr.x_min if abs(fa) < abs(fb) else rr.x_max
    n_bis = 0
    while min(abs(fa), abs(fb)) >= tol_deg and n_bis < 40:  # fa < 0 < fb here
        n_bis += 1
        t = 0.5 * (a_ + b_)
        x_mid, c = ch(t)
        if c is None:
            break
        fc = c - want
        if abs(fc) < 0.25 * tol_deg:
            break
        if fc < 0:
            a_, fa = t, fc
        else:
            b_, fb = t, fc
    res = _result(prob, x_mid, psi_target, tol_deg, total_it + n_bis, "sqp+bisection", [], (lo, hi))
    if res.feasible:
        return res
    # the segment left the nonlinear limits at C: polish with the SQP from the bisection point
    x, y, it, hist = _sqp(prob, x_mid, psi_target, tol_deg, max_iter)
    res = _result(
        prob, x, psi_target, tol_deg, total_it + n_bis + it, "sqp+bisection", hist, (lo, hi)
    )
    if res.feasible:
        return res
    closest = best if best is not None else res
    exc = UnreachableTargetError(
        f"fall direction change {want:.2f} deg lies in the estimated reachable range "
        f"[{lo:.2f}, {hi:.2f}] deg but no feasible first impulse set landing within {tol_deg} deg "
        f"was found; the closest is {closest.psi_deg - math.degrees(psi_ref):.2f} deg (raise "
        "--torque-factor or --impulse-duration, or ask for a smaller --change)",
        closest=closest.psi_deg,
        closest_change=closest.psi_deg - math.degrees(psi_ref),
        range_deg=(lo, hi),
    )
    raise exc


def limit_ratios(
    planner: SafeFallPlanner,
    q_A: FloatArray,
    v_A: FloatArray,
    v_plus: FloatArray,
    *,
    torque_factor: float = TORQUE_FACTOR,
    impulse_duration: float = IMPULSE_DURATION,
    velocity_limit: FloatArray | None = None,
    contact: ContactLimits | None = None,
) -> dict[str, float]:
    """Limit ratios (see :attr:`WithinLimitsResult.ratios`) of any first impulse set.

    E.g. of the unconstrained Newton answer of :meth:`SafeFallPlanner.refine`; with
    ``contact``, also its friction ratios (required μ / μ) of the pivot impulses and force.
    """
    prob = _Problem(
        planner, q_A, v_A, torque_factor, impulse_duration, True, velocity_limit, contact=contact
    )
    x = np.asarray(v_plus, float)[prob.a]
    _, y = prob.evaluate(x)
    return prob.ratios(x, y)
