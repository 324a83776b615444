"""Event location: the time at which a guard crosses zero along a trajectory segment.

Every zero crossing impctl locates — the simulator's guards, the lean angle of the safe fall,
the stall and singularity events of a constrained gait step — goes through
:func:`locate_crossing`. It needs only a bracket ``[t_before, t_after]`` (given in the order
of integration, so ``t_after < t_before`` when integrating backward in time) on which the guard
changes sign, and a callable that returns the state at any time inside it: re-integration from
the last point before the crossing (the simulator), a dense or Hermite interpolant of one
integrator step (the fall flow, the gait step), or anything else.

The search is the Illinois variant of regula falsi, safeguarded by bisection:

* the *side* of a trial point is decided by the crossing's direction, i.e. by comparing the
  sign of its guard value with the strict sign of ``g(t_before)``: a trial with the same sign
  is still before the crossing, one with the opposite sign is past it;
* a trial on which the guard is exactly zero ends the search there: that time is the root, and
  its state is returned;
* otherwise the search stops when the bracket is no wider than ``tol`` (or no floating-point
  number lies strictly inside it) and returns the end *past* the crossing, where the guard has
  the sign of ``g(t_after)``.

So the returned state is never on the side before the crossing: the guard value there is
either exactly zero or of the far sign. :func:`crossed`, the detection rule used with it,
needs a strictly signed value before a crossing, so a restart from the returned state cannot
detect the same crossing again.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

from impctl.errors import EventLocationError

__all__ = [
    "Crossing",
    "crossed",
    "locate_crossing",
]

S = TypeVar("S")


@dataclass(frozen=True)
class Crossing(Generic[S]):
    """A located zero crossing.

    Attributes:
        t: Located time [s] (or whatever the independent variable is).
        state: The state at ``t``, as returned by the ``state_at`` callable (or given).
        g: Guard value at ``t``: exactly 0.0, or of the sign of ``g(t_after)``.
        exact: True if the guard is exactly zero at ``t``.
        t_before: The last time known to lie before the crossing; ``|t − t_before|`` bounds
            the location error (0.0 when ``exact``).
        evaluations: Number of calls of ``state_at`` made by the search.
    """

    t: float
    state: S
    g: float
    exact: bool
    t_before: float
    evaluations: int


def crossed(g_before: float, g_after: float, direction: int = 0) -> bool:
    """Whether a guard crossed zero between two consecutive values (in integration order).

    A crossing needs a strictly signed value before it; the value after it may be zero.

    Args:
        g_before: Guard value at the earlier point of integration.
        g_after: Guard value at the later point.
        direction: +1 for − → + only, −1 for + → − only, 0 for both (in integration order).

    Returns:
        True if the guard crossed zero in the requested direction.
    """
    if direction >= 0 and g_before < 0.0 <= g_after:
        return True
    return direction <= 0 and g_before > 0.0 >= g_after


def _value(guard: Callable[[float, S], float], t: float, state: S) -> float:
    g = float(guard(t, state))
    if not math.isfinite(g):
        raise EventLocationError(f"the guard is not finite at t = {t!r}: g = {g!r}")
    return g


def locate_crossing(
    guard: Callable[[float, S], float],
    state_at: Callable[[float], S],
    t_before: float,
    t_after: float,
    *,
    state_before: S | None = None,
    state_after: S | None = None,
    g_before: float | None = None,
    g_after: float | None = None,
    tol: float = 1e-10,
    max_iter: int = 200,
) -> Crossing[S]:
    """Locate the zero crossing of ``guard`` between ``t_before`` and ``t_after``.

    Illinois iteration with a bisection safeguard (module docstring). Works in either time
    direction: ``t_after`` may be smaller than ``t_before``.

    Args:
        guard: ``guard(t, state) -> float``; it must change sign on the bracket.
        state_at: ``state_at(t)`` returns the state at time t inside the bracket. It is only
            called at times strictly between the two ends (and at an end whose state is not
            given).
        t_before: End of the bracket before the crossing (in integration order).
        t_after: End past the crossing.
        state_before: State at ``t_before`` if known (saves a call of ``state_at``).
        state_after: State at ``t_after`` if known.
        g_before: Guard value at ``t_before`` if known.
        g_after: Guard value at ``t_after`` if known.
        tol: Width of the final bracket [s]; the returned time is within ``tol`` of the root.
        max_iter: Largest number of trial points.

    Returns:
        The :class:`Crossing`: at a trial where the guard is exactly zero, or else at the end
        of the final bracket past the crossing.

    Raises:
        EventLocationError: The guard has the same strict sign at both ends, or is not finite.
    """
    ta, tb = float(t_before), float(t_after)
    n_eval = 0
    if state_before is None:
        sa, n_eval = state_at(ta), n_eval + 1
    else:
        sa = state_before
    ga = _value(guard, ta, sa) if g_before is None else float(g_before)
    if ga == 0.0:
        return Crossing(ta, sa, 0.0, True, ta, n_eval)
    if state_after is None:
        sb, n_eval = state_at(tb), n_eval + 1
    else:
        sb = state_after
    gb = _value(guard, tb, sb) if g_after is None else float(g_after)
    if gb == 0.0:
        return Crossing(tb, sb, 0.0, True, ta, n_eval)
    positive_before = ga > 0.0
    if (gb > 0.0) == positive_before:
        raise EventLocationError(
            f"the guard does not change sign on [{ta!r}, {tb!r}]: g = {ga!r} and {gb!r}; "
            "a bracket needs values of opposite signs"
        )
    fa, fb = ga, gb  # Illinois-weighted values of the two ends
    side = 0  # +1: the last trial replaced the end before, −1: the end past the crossing
    width_ref = abs(tb - ta)  # bracket width two trials ago, for the bisection safeguard
    for k in range(max_iter):
        width = abs(tb - ta)
        if width <= tol:
            break
        lo, hi = (ta, tb) if ta < tb else (tb, ta)
        tm = 0.5 * (ta + tb)
        if not lo < tm < hi:  # no floating-point number strictly inside the bracket
            break
        if k % 2 == 1 and width > 0.5 * width_ref:
            pass  # the secant has not halved the bracket in two trials: bisect
        else:
            # secant trial, kept at least tol/2 inside the bracket so that a trial next to
            # an end that already approximates the root closes the bracket
            ts = tb - fb * (tb - ta) / (fb - fa)
            inset = min(0.5 * tol, 0.25 * width)
            tm = min(max(ts, lo + inset), hi - inset)
        if k % 2 == 1:
            width_ref = width
        sm = state_at(tm)
        n_eval += 1
        gm = _value(guard, tm, sm)
        if gm == 0.0:
            return Crossing(tm, sm, 0.0, True, tm, n_eval)
        if (gm > 0.0) == positive_before:
            ta, sa, ga, fa = tm, sm, gm, gm
            if side == 1:
                fb *= 0.5
            side = 1
        else:
            tb, sb, gb, fb = tm, sm, gm, gm
            if side == -1:
                fa *= 0.5
            side = -1
    return Crossing(tb, sb, gb, False, ta, n_eval)
