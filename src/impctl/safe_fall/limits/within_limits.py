"""The first impulse set chosen within the robot's joint velocity limits and a torque budget.

The solve of one request: the SQP from its starts, the reachable-range fallback, the
bisection and the polish, with the messages of each way it can fail. The SQP is kept because
it is measured faster than SciPy's SLSQP (3.9x less CPU) and trust-constr (15x) on the same
problems, all solving every request (bench/bench_within_limits.py).

The problem is composed of limit objects that each give their constraint rows
(:mod:`~impctl.safe_fall.limits.joint_limits`: the velocity boxes, the impulse budgets, the
velocity at C; :mod:`~impctl.safe_fall.limits.friction_cone`: the friction cone and the sole),
stacked on one cached shot by :class:`~impctl.safe_fall.limits.problem.WithinLimitsProblem`
(which also builds the :class:`WithinLimitsResult`);
the reachable range is :mod:`~impctl.safe_fall.limits.reachable`.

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

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from impctl.angles import wrap_angle
from impctl.errors import UnreachableTargetError
from impctl.safe_fall.limits.friction_cone import ContactLimits
from impctl.safe_fall.limits.problem import WithinLimitsProblem, WithinLimitsResult, result_at
from impctl.safe_fall.limits.reachable import (
    IMPULSE_DURATION,
    TORQUE_FACTOR,
    ReachableRange,
    default_psi,
    reachable_range,
    reachable_range_detail,
    search_range,
)
from impctl.safe_fall.point_foot.online import SafeFallPlanner
from impctl.safe_fall.point_foot.shooting import newton_step, shooting_iterations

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

_MERIT_WEIGHT = 100.0  # deg of direction error per unit of limit-ratio excess


def _qp_step(
    prob: WithinLimitsProblem, x: FloatArray, y: FloatArray, J: FloatArray, F: float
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
    prob: WithinLimitsProblem, x0: FloatArray, psi_target: float, tol_deg: float, max_iter: int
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
    prob = WithinLimitsProblem(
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
        res = result_at(prob, x, psi_target, tol_deg, total_it, "sqp", hist)
        if res.feasible:
            return res
        if best is None or (prob.feasible(x, y) and abs(res.error_deg) < abs(best.error_deg)):
            best = res
    if reachable is not None:
        rr = reachable
        psi_ref = math.radians(rr.psi_ref_deg)
    else:
        psi_ref = default_psi(planner, q_A, v_A) if psi_reference is None else psi_reference
        rr = search_range(prob, psi_ref, starts, rng_seed, 40)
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
                f"pivot's impulses and force up to phi = {prob.until_deg():.1f} deg "
                f"inside the friction cone of mu = {prob.contact.friction:g}"
                f"{' and the joint limits' if prob.limited() else ''}"
                f"{', the sole above the floor' if prob.sole_points() else ''}, "
                f"[{lo:.2f}, {hi:.2f}] deg "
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
    res = result_at(
        prob, x_mid, psi_target, tol_deg, total_it + n_bis, "sqp+bisection", [], (lo, hi)
    )
    if res.feasible:
        return res
    # the segment left the nonlinear limits at C: polish with the SQP from the bisection point
    x, y, it, hist = _sqp(prob, x_mid, psi_target, tol_deg, max_iter)
    res = result_at(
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
    prob = WithinLimitsProblem(
        planner, q_A, v_A, torque_factor, impulse_duration, True, velocity_limit, contact=contact
    )
    x = np.asarray(v_plus, float)[prob.a]
    _, y = prob.evaluate(x)
    return prob.ratios(x, y)
