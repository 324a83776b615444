"""The within-limits problem at one state at A: a cached shot and the limits composed on it.

The unknowns are x = v_a⁺, the active velocities after the first set (the passive ones follow
from Eq. 5.11). A forward shot from x (free fall to φ̄_C, braking, locked fall to φ̄_E) gives
y(x) = [ψ_E, v_a,C (n_a), Ī_C (n_a), the friction cone's samples]. The problem is the list of
its limits (:mod:`~impctl.safe_fall.limits.joint_limits`, and
:class:`~impctl.safe_fall.limits.friction_cone.FrictionCone` when a contact is asked for):
the boxes on x give the bounds, the others their rows, and the problem stacks them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from impctl.angles import wrap_angle
from impctl.errors import SimulationError, StateError, UnreachableTargetError
from impctl.impulse import impulse_vector, jump_from_active_velocities, partition
from impctl.safe_fall.limits.friction_cone import ContactLimits, FrictionCone
from impctl.safe_fall.limits.joint_limits import (
    BrakingImpulse,
    FirstJump,
    FirstSetImpulse,
    JointLimit,
    PostImpulseVelocity,
    VelocityAtC,
)
from impctl.safe_fall.point_foot.online import SafeFallPlanner, Shot
from impctl.safe_fall.point_foot.shooting import fd_jacobian

__all__ = ["FEAS_TOL", "WithinLimitsProblem", "WithinLimitsResult", "result_at"]

FloatArray = NDArray[np.float64]

#: Feasibility tolerance on the limit ratios (|value| / limit ≤ 1 + FEAS_TOL).
FEAS_TOL = 1e-6
#: The order of ``ratios``' keys (the joint limits'; the friction cone's follow).
RATIO_KEYS = ("post_impulse", "first_jump", "impulse", "at_C", "braking_impulse")


class WithinLimitsProblem:
    """Shooting function and limits of one state at A (shots cached by x).

    Args:
        planner: The planner (robot, settings, flows).
        q_A, v_A: The state at A (before the first set).
        torque_factor, impulse_duration: c and Δt of the impulse budget c τ̄ Δt.
        limit_braking: Also constrain the braking set's impulse.
        velocity_limit: Override of the URDF's velocity limits of the active joints [rad/s].
        margin: The limits are constrained as (1 − margin) times their value.
        limit_first_jump: Also constrain the first set's jump.
        fd_step: Finite-difference step of the Jacobian [rad/s].
        contact: The friction cone to keep, if any.

    Raises:
        StateError: A bad option, or an active joint without a positive limit.
        UnreachableTargetError: The default fall at A already breaks the velocity box.
    """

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
        vl, vt, bu, bt = self.vlim, self.vlim_true, self.budget, self.budget_true
        post = PostImpulseVelocity("post_impulse", vt, vl)
        jump = FirstJump("first_jump", vt, vl, limit_first_jump, x_A=self.xA)
        #: The joint limits, in the order their violations add up and their rows stack.
        self.limits: list[JointLimit] = [
            post,
            FirstSetImpulse("impulse", bt, bu, A=self.A_imp, x_A=self.xA),
            VelocityAtC("at_C", vt, vl),
            BrakingImpulse("braking_impulse", bt, bu, limit_braking),
            jump,
        ]
        # box of x: |x| ≤ v̄ and, with limit_first_jump, |x − x_A| ≤ v̄ (the first set's jump)
        self.lo, self.hi = post.bounds()
        if limit_first_jump:
            jlo, jhi = jump.bounds()
            self.lo, self.hi = np.maximum(self.lo, jlo), np.minimum(self.hi, jhi)
            if np.any(self.lo > self.hi):
                bad = [
                    f"{r.active_names[k]} {self.xA[k]:+.3f} rad/s (limit {self.vlim[k]:.3f})"
                    for k in np.flatnonzero(self.lo > self.hi)
                ]
                raise UnreachableTargetError(
                    f"{r.name}: at phi_A the default fall already moves {', '.join(bad)} faster "
                    "than twice the URDF velocity limit, so no first impulse set of one limit's "
                    "jump brings it within the limit; make other joints active (impctl robot init "
                    "URDF --stance LINK --active J1,J2,...) or plan without the URDF limits",
                    closest=None,
                )
        self._cache: dict[bytes, tuple[Shot, FloatArray | None]] = {}
        self.evaluations = 0
        self.contact = contact
        self.cone = (
            None
            if contact is None
            else FrictionCone(contact, planner, self.q_A, self.v_A, 1 + 2 * self.na)
        )

    # -------------------------------------------------------------- evaluation
    def v_plus(self, x: FloatArray) -> FloatArray:
        """v⁺ from x by Eq. (5.11)."""
        return jump_from_active_velocities(self.part, self.v_A, x)

    def evaluate(self, x: FloatArray) -> tuple[Shot, FloatArray | None]:
        """Shot from x and y = [ψ_E, v_a,C (n_a), Ī_brake (n_a), ...] (None if it fails)."""
        key = np.asarray(x, float).tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        self.evaluations += 1
        extra: list[FloatArray] = []
        if self.cone is None:
            shot = self.planner.shoot(self.q_A, self.v_plus(x))
        else:
            shot, extra = self.cone.shoot(self.q_A, self.v_plus(x))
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
        x = np.asarray(x, float)
        r = {lim.key: lim.ratio(x, y, true) for lim in self.limits}
        out = {k: r[k] for k in RATIO_KEYS}
        if self.cone is not None:
            out.update(self.cone.ratios(x, y))
        return out

    def violation(self, x: FloatArray, y: FloatArray | None) -> float:
        """Σ over constrained groups of max(0, ratio − 1) (inf if the shot failed)."""
        x = np.asarray(x, float)
        out = float(
            sum(max(0.0, lim.ratio(x, y, true=False) - 1.0) for lim in self.limits if lim.enforced)
        )
        if self.cone is not None:
            out += self.cone.excess(x, y)
        return out

    def feasible(self, x: FloatArray, y: FloatArray | None) -> bool:
        """Whether the shot reached the floor and every constrained limit holds."""
        return y is not None and self.violation(x, y) <= FEAS_TOL

    def n_ineq(self) -> int:
        """Number of rows of :meth:`lin_ineq`."""
        n = sum(lim.n_rows() for lim in self.limits)
        return n + (self.cone.n_rows() if self.cone is not None else 0)

    def lin_ineq(
        self, x: FloatArray, y: FloatArray, J: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """(G, h) with G s + h ≥ 0 the linearised nonlinear + linear constraints at x (step s)."""
        rows_G: list[FloatArray] = []
        rows_h: list[FloatArray] = []
        for lim in [*self.limits, self.cone]:
            if lim is not None:
                G, h = lim.rows(x, y, J)
                rows_G += G
                rows_h += h
        return np.vstack(rows_G), np.concatenate(rows_h)

    def box(self) -> list[tuple[float, float]]:
        """The bounds of x as (lo, hi) pairs."""
        return [(float(lo), float(hi)) for lo, hi in zip(self.lo, self.hi)]

    def clip(self, x: FloatArray) -> FloatArray:
        """X clipped into the box."""
        return np.clip(np.asarray(x, float), self.lo, self.hi)

    def limited(self) -> bool:
        """Whether the joint limits are the URDF's (not lifted for a contact-only plan)."""
        return bool(np.all(self.vlim_true <= self.robot.velocity_limit[self.a] * (1 + 1e-12)))

    def sole_points(self) -> int:
        """Sole points kept above the floor (0 without a friction cone or a sole)."""
        return self.cone.n_sole if self.cone is not None else 0

    def until_deg(self) -> float:
        """The lean angle up to which the fall must stay in the friction cone [deg]."""
        return math.degrees(self.cone.until) if self.cone is not None else math.nan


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


def result_at(
    prob: WithinLimitsProblem,
    x: FloatArray,
    psi_target: float,
    tol_deg: float,
    it: int,
    method: str,
    hist: list[float],
    rng: tuple[float, float] | None = None,
) -> WithinLimitsResult:
    """The result at x: its shot, ratios, impulses and, with a friction cone, its contact info."""
    shot, y = prob.evaluate(x)
    psi = math.degrees(shot.psi_E) if shot.ok else math.nan
    err = math.degrees(wrap_angle(shot.psi_E - psi_target)) if shot.ok else math.nan
    ok = prob.feasible(x, y) and abs(err) < tol_deg
    info = None
    if prob.contact is not None and prob.cone is not None and y is not None:
        mu = prob.contact.friction
        r = prob.ratios(x, y)
        info = {
            "required_friction": {
                k.removeprefix("contact_"): v * mu for k, v in r.items() if k.startswith("contact_")
            },
            "sample_phi_deg": list(prob.cone.sample_phi_deg),
            "sole_clearance_m": prob.cone.sole_clearance(y) if prob.cone.n_sole else None,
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
