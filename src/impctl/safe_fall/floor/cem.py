"""Searches over torque-knot profiles for a landing direction: the cross-entropy method (CEM).

The cost of a profile u (knots as effort fractions, :mod:`.profiles`) for a goal is

* **a direction** ψ*: |wrap(ψ_L(u) − ψ*)| [rad];
* **an extreme** (the reachable range's edge on side s = ±1): −s · wrap(ψ_L(u) − ψ₀), with ψ₀
  the lean direction at detection (Eq. 5.4),

plus :data:`VIOLATION_WEIGHT` times the worst excess over the URDF's position [rad] and velocity
[rad/s] limits before the landing, and :data:`NO_LANDING_COST` if the fall does not land within
the horizon (or the engine diverged). The CEM samples a population from a Gaussian over the
knots (clipped to the effort limits), keeps the elite fraction, and refits mean and standard
deviation (smoothed); the best feasible profile seen is returned. :func:`random_search` draws the
same number of profiles uniformly in a box of the same initial spread: the baseline the CEM is
measured against (``bench/bench_floor_planner.py``). :func:`scale_search` is the online
refinement's search: a batched bracketing of the landing error's zero along one family's scale.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from impctl.angles import wrap_angle
from impctl.safe_fall.floor.profiles import FloorRollouts

__all__ = ["SearchResult", "cem_search", "random_search", "scale_search"]

FloatArray = NDArray[np.float64]

#: Cost per radian (or rad/s) of limit excess [rad of direction per rad].
VIOLATION_WEIGHT = 10.0
#: Cost of a fall that does not land within the horizon [rad].
NO_LANDING_COST = 10.0


@dataclass(frozen=True)
class SearchResult:
    """The best profile of a search.

    Attributes:
        knots: Best knots (effort fractions), shape (n_a, K).
        psi: Its landing direction [rad]; change: ψ_L − ψ₀ wrapped [rad].
        feasible: Within the position and velocity limits before the landing.
        cost: Its cost; rollouts: profiles rolled out; history: best cost per iteration.
    """

    knots: FloatArray
    psi: float
    change: float
    feasible: bool
    cost: float
    rollouts: int
    history: tuple[float, ...]


def _wrap(x: FloatArray) -> FloatArray:
    return np.asarray(wrap_angle(x), float)


def costs(
    fr: FloorRollouts, psi: FloatArray, violation: FloatArray, goal: tuple[str, float]
) -> FloatArray:
    """Cost of each rollout for ``goal`` = ("direction", ψ*) or ("extreme", ±1)."""
    kind, value = goal
    change = _wrap(psi - fr.psi_reference)
    c = np.abs(_wrap(psi - value)) if kind == "direction" else -value * change
    c = c + VIOLATION_WEIGHT * violation
    return np.where(np.isfinite(c), c, NO_LANDING_COST)


def _best(fr: FloorRollouts, X: FloatArray, psi: FloatArray, viol: FloatArray, c: FloatArray,
          best: tuple[float, FloatArray, float, float] | None):  # fmt: skip
    i = int(np.argmin(c))
    if best is None or c[i] < best[0]:
        return float(c[i]), X[i].copy(), float(psi[i]), float(viol[i])
    return best


def _result(fr: FloorRollouts, best, n: int, history: list[float]) -> SearchResult:
    cost, knots, psi, viol = best
    change = float(_wrap(psi - fr.psi_reference)) if math.isfinite(psi) else math.nan
    return SearchResult(knots, psi, change, viol == 0.0, cost, n, tuple(history))


def cem_search(
    fr: FloorRollouts,
    goal: tuple[str, float],
    *,
    population: int = 48,
    elites: int = 8,
    iterations: int = 10,
    sigma: float = 0.15,
    smoothing: float = 0.7,
    mean: FloatArray | None = None,
    rng_seed: int = 0,
    tolerance: float | None = None,
) -> SearchResult:
    """Cross-entropy search over the knots of ``fr`` for ``goal`` (see the module docstring).

    Args:
        fr: Rollouts from the detection state.
        goal: ("direction", ψ* [rad]) or ("extreme", +1 | −1).
        population: Profiles per iteration.
        elites: Profiles kept to refit the Gaussian.
        iterations: Iterations (the budget is population × iterations rollouts).
        sigma: Initial standard deviation (knot units).
        smoothing: Weight of the new fit against the previous mean and deviation.
        mean: Initial mean knots, shape (n_a, K) (default zero: the default fall).
        rng_seed: Random-number seed.
        tolerance: Stop once a feasible profile's direction cost is below it [rad].

    Returns:
        The best profile found.
    """
    rng = np.random.default_rng(rng_seed)
    shape = (len(fr.effort), fr.knots)
    mu = np.zeros(shape) if mean is None else np.asarray(mean, float).copy()
    sd = np.full(shape, float(sigma))
    best = None
    history: list[float] = []
    n = 0
    for _ in range(iterations):
        X = np.clip(mu + sd * rng.standard_normal((population, *shape)), -1.0, 1.0)
        X[0] = mu  # the current mean is always evaluated
        b = fr.run(X)
        n += population
        c = costs(fr, b.psi, b.violation, goal)
        best = _best(fr, X, b.psi, b.violation, c, best)
        history.append(best[0])
        order = np.argsort(c)[:elites]
        mu = smoothing * X[order].mean(axis=0) + (1 - smoothing) * mu
        sd = smoothing * X[order].std(axis=0) + (1 - smoothing) * sd + 1e-3
        if tolerance is not None and best[3] == 0.0 and best[0] < tolerance:
            break
    return _result(fr, best, n, history)


def random_search(
    fr: FloorRollouts,
    goal: tuple[str, float],
    *,
    rollouts: int = 480,
    spread: float = 0.3,
    batch: int = 48,
    rng_seed: int = 0,
) -> SearchResult:
    """Uniform random profiles in [−spread, spread] (effort fractions): the CEM's baseline."""
    rng = np.random.default_rng(rng_seed)
    shape = (len(fr.effort), fr.knots)
    best = None
    history: list[float] = []
    n = 0
    while n < rollouts:
        X = rng.uniform(-spread, spread, (min(batch, rollouts - n), *shape))
        b = fr.run(X)
        n += len(X)
        c = costs(fr, b.psi, b.violation, goal)
        best = _best(fr, X, b.psi, b.violation, c, best)
        history.append(best[0])
    return _result(fr, best, n, history)


def scale_search(
    errors: Callable[[FloatArray], FloatArray],
    s0: float,
    e0: float,
    *,
    slope: float | None = None,
    width: float = 0.1,
    rounds: int = 3,
    batch: int = 4,
    tolerance: float = 0.05,
) -> tuple[float, float, int]:
    """A batched bracketing search for the zero of a 1-D landing error e(s) on s ∈ [−1, 1].

    The online refinement's search along a profile family's scale s (:mod:`.floor_library`).
    Each round rolls out one batch of ``batch`` scales (one ``errors`` call):

    * if two neighbouring measured scales have errors of opposite signs, the batch fills that
      bracket — its regula-falsi point first, the rest evenly inside; of several brackets, the
      one whose two errors are smallest (a sign change across a jump of the landing has a large
      error on at least one side, a root has small ones on both);
    * otherwise the batch spans [s − w, s + w] around the best scale s, its first point the
      Newton step s − e / slope (the library curve's slope, the first round only), and w halves.

    The best measured scale is returned; an infinite error (no landing, outside the limits) is
    never best. The search stops early once |e| ≤ ``tolerance``.

    Args:
        errors: e(s) for a batch of scales, shape (n,) → (n,) [deg]; ∞ for an infeasible scale.
        s0: Starting scale (measured).
        e0: Its error [deg].
        slope: de/ds at s0 from the library's tabulated curve [deg] (None: no Newton step).
        width: Half-width of the first round's span [-].
        rounds: Batches rolled out at most.
        batch: Scales per batch.
        tolerance: |e| at which the search stops [deg].

    Returns:
        (best scale, its error [deg], scales rolled out).
    """
    pts: dict[float, float] = {float(s0): float(e0)}
    n = 0
    w = float(width)
    for r in range(rounds):
        s_best = min(pts, key=lambda s: abs(pts[s]))
        if abs(pts[s_best]) <= tolerance:
            break
        ss = sorted(p for p in pts if math.isfinite(pts[p]))
        pairs = [(a, b) for a, b in zip(ss, ss[1:], strict=False) if pts[a] * pts[b] < 0]
        if pairs:
            a, b = min(pairs, key=lambda ab: max(abs(pts[ab[0]]), abs(pts[ab[1]])))
            ea, eb = pts[a], pts[b]
            rf = a - ea * (b - a) / (eb - ea)
            new = [rf, *np.linspace(a, b, batch + 1)[1:-1][: batch - 1]]
        else:
            new = list(np.linspace(s_best - w, s_best + w, batch))
            if r == 0 and slope is not None and slope != 0.0 and math.isfinite(pts[s_best]):
                new[0] = s_best - pts[s_best] / slope
            w /= 2.0
        cand = np.unique(np.clip(np.asarray(new, float), -1.0, 1.0))
        cand = np.array([s for s in cand if float(s) not in pts])
        if len(cand) == 0:
            break
        e = np.asarray(errors(cand), float)
        n += len(cand)
        for s, es in zip(cand, e, strict=True):
            pts[float(s)] = float(es) if math.isfinite(es) else math.inf
    s_best = min(pts, key=lambda s: abs(pts[s]))
    return s_best, pts[s_best], n
