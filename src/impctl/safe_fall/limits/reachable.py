"""The range of fall directions reachable within the limits (an inner estimate).

:func:`reachable_range` — min and max of ψ_E − ψ_ref subject to all the limits of
:mod:`~impctl.safe_fall.limits.within_limits`, by SLSQP from ``starts`` starting points (no
impulse clipped into the velocity box, then, seeded and alternating, impulses uniform in the
budget box mapped to velocities by Eq. 5.13 and velocities uniform in the velocity box),
keeping the best feasible optimum of each side. A local method: the range is an inner estimate
that can grow with more starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from impctl.angles import wrap_angle
from impctl.errors import UnreachableTargetError
from impctl.safe_fall.limits.friction_cone import ContactLimits
from impctl.safe_fall.limits.problem import WithinLimitsProblem
from impctl.safe_fall.point_foot.online import SafeFallPlanner

__all__ = [
    "ReachableRange",
    "reachable_range",
    "reachable_range_detail",
    "default_psi",
    "search_range",
]

FloatArray = NDArray[np.float64]

#: Default peak-torque multiple c of the effort limits.
TORQUE_FACTOR = 10.0
#: Default impulse duration Δt [s] of the torque budget c · τ̄ · Δt.
IMPULSE_DURATION = 0.02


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


def default_psi(planner: SafeFallPlanner, q_A: FloatArray, v_A: FloatArray) -> float:
    """ψ of the default (zero-torque) fall from A to φ̄_E [rad]."""
    e = planner.flow.to_phi(q_A, v_A, planner.phi_E, t_max=planner.settings.t_max)
    if e is None:
        raise UnreachableTargetError(
            f"{planner.robot.name}'s default fall from this state does not reach phi_E",
            closest=None,
        )
    return planner.flow.psi(e.q)


def search_range(
    prob: WithinLimitsProblem, psi_ref: float, starts: int, rng_seed: int, max_iter: int
) -> ReachableRange:
    """The reachable range of ``prob`` by SLSQP from ``starts`` starts (module docstring).

    Raises:
        UnreachableTargetError: No start found a feasible first impulse set.
    """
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
                f"{'the joint limits, ' if prob.limited() else ''}the pivot's impulses and "
                f"force up to phi = {prob.until_deg():.1f} deg inside the friction cone "
                f"of mu = {prob.contact.friction:g}"
                f"{' and the sole above the floor' if prob.sole_points() else ''} (tried {starts} "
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
    psi_ref = default_psi(planner, q_A, v_A) if psi_reference is None else psi_reference
    return search_range(prob, psi_ref, starts, rng_seed, max_iter)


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
