"""A region library's own accuracy: the look-up alone on held-out initial states (beyond the seed).

A library over a region of initial states (:mod:`~impctl.safe_fall.library.region`) is built from
``n_states`` sampled initial states; a user's state is any state of the box. How far the
look-up alone (Step B without impctl's shooting correction) lands from the request on such a
state is what decides whether the correction is needed, so the library measures it: random
initial states uniform in the box (not the Sobol samples it was built from), each falls to
φ̄_A, a random change uniform in the range covered from every state of the box is requested
from the state's own default direction, the planner decides, and the fall is shot to φ_E.

The result is a distribution, not a promise: it is the error on ``queries`` draws, reported
with the draws' seed, so that a user can rerun it (``impctl safe-fall plan ... --check N``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from impctl.errors import ImpctlError, LibraryError

if TYPE_CHECKING:
    from impctl.robot import Robot
    from impctl.safe_fall.library.offline import Library

__all__ = ["HELD_OUT_MIN_SHARE", "held_out_accuracy", "held_out_summary", "held_out_warning"]

#: Share of held-out falls the look-up alone should land within 1 deg of the request; below it
#: ``safe-fall plan`` warns (the correction still aims at the request).
HELD_OUT_MIN_SHARE = 0.95


def held_out_accuracy(
    robot: Robot,
    library: Library,
    queries: int = 40,
    rng_seed: int = 0,
    planner: Any = None,
) -> dict[str, Any]:
    """|ψ_E − ψ*| of the look-up without the correction, from held-out states of the region.

    Args:
        robot: The library's robot.
        library: A region library (``library.region`` set).
        queries: Random (initial state, change) pairs to try.
        rng_seed: Seed of the draws.
        planner: The :class:`~impctl.safe_fall.point_foot.online.SafeFallPlanner` to measure
        (default:
            one with the library's defaults).

    Returns:
        ``{"queries", "measured", "no_landing", "p50_deg", "p90_deg", "max_deg",
        "share_below_1_deg", "rng_seed", "errors_deg"}`` (JSON-ready: None where nothing
        landed); ``measured`` counts the pairs whose state fell to φ̄_A and whose request the
        library serves, ``no_landing`` those whose fall did not reach φ_E (failures in the
        share; the percentiles and ``errors_deg`` are over the landings).

    Raises:
        LibraryError: The library has no region, or ``queries`` < 1.
    """
    from impctl.angles import wrap_angle
    from impctl.safe_fall.point_foot.nominal import default_fall_direction
    from impctl.safe_fall.point_foot.online import SafeFallPlanner

    env = library.region
    if env is None:
        raise LibraryError(
            "the held-out check needs a region library (built with --range and --region-deg)"
        )
    if queries < 1:
        raise LibraryError(f"the held-out check needs at least 1 query, got {queries}")
    if planner is None:
        planner = SafeFallPlanner(robot, library)
    lo, hi = library.meta["changes_covered_deg"]
    hq = math.radians(env.region.q_halfwidth_deg)
    hv = math.radians(env.region.v_halfwidth_deg_s)
    rng = np.random.default_rng(rng_seed)
    errors: list[float] = []
    no_landing = 0
    for _ in range(queries):
        q = env.q0 + rng.uniform(-hq, hq, len(env.q0))
        v = env.v0 + rng.uniform(-hv, hv, len(env.v0))
        change = rng.uniform(lo, hi)
        try:
            psi_d, qA, vA = default_fall_direction(robot, q, v)
            target = wrap_angle(psi_d + math.radians(change))
            d = planner.decide(qA, vA, target)
        except ImpctlError:  # the state does not fall to A, or the request is not served
            continue
        shot = planner.shoot(qA, d.v_plus)
        if not shot.ok:
            no_landing += 1
            continue
        errors.append(abs(math.degrees(wrap_angle(shot.psi_E - target))))
    e = np.asarray(errors, dtype=float)
    measured = len(e) + no_landing

    def pct(p: float) -> float | None:
        return float(np.percentile(e, p)) if len(e) else None

    return {
        "queries": int(queries),
        "measured": measured,
        "no_landing": no_landing,
        "p50_deg": pct(50),
        "p90_deg": pct(90),
        "max_deg": float(e.max()) if len(e) else None,
        "share_below_1_deg": float(np.sum(e < 1.0) / measured) if measured else None,
        "rng_seed": int(rng_seed),
        "errors_deg": [float(x) for x in e],
    }


def held_out_summary(h: dict[str, Any]) -> str:
    """One line of a :func:`held_out_accuracy` result."""
    head = (
        f"held-out check, look-up without the correction ({h['measured']} of {h['queries']} "
        f"random initial states of the region with a random change, draws seed {h['rng_seed']})"
    )
    if not h["measured"]:
        return head + ": no state fell to A with a served request"
    if h["max_deg"] is None:
        return head + f": none of the {h['measured']} falls reached phi_E"
    miss = f", {h['no_landing']} did not reach phi_E" if h["no_landing"] else ""
    return (
        f"{head}: |error| p50 {h['p50_deg']:.3f}, p90 {h['p90_deg']:.3f}, max "
        f"{h['max_deg']:.3f} deg; {h['share_below_1_deg']:.1%} < 1 deg{miss}"
    )


def held_out_warning(h: dict[str, Any]) -> str | None:
    """A warning if the look-up alone lands within 1 deg for less than :data:`HELD_OUT_MIN_SHARE`.

    None when the check measured nothing (the summary says why) or the share is high enough.
    """
    share = h.get("share_below_1_deg")
    if not h.get("measured") or share is None or share >= HELD_OUT_MIN_SHARE:
        return None
    return (
        f"the look-up alone lands within 1 deg for only {share:.1%} of the held-out falls "
        f"(< {HELD_OUT_MIN_SHARE:.0%}); keep the correction on (safe-fall run's default) or "
        "build with a smaller --region-deg or more --region-states"
    )
