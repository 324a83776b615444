"""The floor planner's library: detection states → torque profiles → achieved landing directions.

Over 400 lines: the build, the look-up with its promise, the refinement and the file share one
format (the arrays of :data:`SHAPES`).

Offline (:func:`build_floor_library`), like Step A but in the contact engine: detection states are
sampled around the robot's ``[safe_fall]`` initial state (uniform in a box of
:data:`STATE_BOX` half-widths on the passive angles and velocities, ``rng_seed``); at each, the
CEM (:mod:`.cem`) finds the profiles u₊ and u₋ that turn the landing direction (:mod:`.landing`)
furthest to either side within the URDF's limits (brakes on after the knots), and the family
u(s) = s·u₊ (s ≥ 0), |s|·u₋ (s < 0), brakes on — s = 0 brakes only, s = ±1 the extremes — is
rolled out at :data:`SCALES` scales: the achieved change Δψ_L(s) of the landing direction from
the state's lean direction ψ₀ (Eq. 5.4 at detection), and whether each stays within the limits.
The default (zero-torque, unbraked) fall's landing is stored beside: a limp humanoid7_foot
jack-knifes at the hip and lands up to ±20° off ψ₀ from states 0.5° apart, so it is reported,
not used as the reference of a request.

Online (:meth:`FloorLibrary.decide`), before any rollout: the **promise** of the detection state
(:meth:`FloorLibrary.promised`) — the changes that the landing curves of its
:data:`PROMISE_NEIGHBOURS` nearest library states (angles [rad], the heading α aside: a level
floor does not see it, and velocities times :data:`VELOCITY_WEIGHT` [s]) reach at least
:data:`PROMISE_MARGIN_DEG` from a jump of the landing (another body lands first; the curves
split at the jumps by :func:`~.landing.curve_pieces`), a union of intervals. A request outside
it is refused with those intervals (:class:`~impctl.errors.UnpromisedLandingError`); inside, the
crossing with the largest margin to the nearer jump (up to :data:`MARGIN_CAP_DEG`) is chosen,
its scale interpolated linearly between tabulated scales. ``promise=False`` is the old look-up
(the nearest state that serves the request at all). :meth:`FloorLibrary.refine` optionally rolls
out, from the actual state and in one batch, the answers of the nearest states that reach the
request, keeps the one of least |error| plus a cost of margin short of the cap, and brackets
the zero of its landing error along that family's scale in a few more batches (its time and
rollouts are reported).

The file (:func:`write_floor_library`, :func:`read_floor_library`): an ``.npz`` read as
distrustfully as Step A's (:mod:`~impctl.safe_fall.library.archive`), with a SHA-256.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from impctl.angles import wrap_angle
from impctl.errors import LibraryError, UnpromisedLandingError, UnreachableTargetError
from impctl.safe_fall.floor.cem import cem_search, scale_search
from impctl.safe_fall.floor.landing import (
    crossings_in,
    curve_pieces,
    pair_table,
    piece_reach,
    union,
)
from impctl.safe_fall.floor.mujoco_model import ContactModel
from impctl.safe_fall.floor.profiles import FloorRollouts

__all__ = [
    "FloorDecision",
    "FloorLibrary",
    "build_floor_library",
    "read_floor_library",
    "write_floor_library",
]

FloatArray = NDArray[np.float64]

#: Half-widths of the sampled detection states around the initial state: passive angles [rad]
#: (α, the heading of the lean, which a level floor does not see; β, γ) and passive velocities
#: [rad/s] — the point-foot planner's region convention (``--region-deg 0.5``, velocities
#: 2.5 × that in deg/s).
STATE_BOX = {"angle": math.radians(0.5), "alpha": math.radians(10.0), "rate": math.radians(1.25)}
#: Scales of the family u(s) tabulated per library state.
SCALES = np.linspace(-1.0, 1.0, 81)
#: Library states whose landing curves make a detection state's promise (the nearest).
PROMISE_NEIGHBOURS = 3
#: Least margin [deg] to a jump of the landing of what is promised (the nominal tolerance).
PROMISE_MARGIN_DEG = 1.0
#: Margin [deg] beyond which a larger one is not preferred (the tolerance under the variants).
MARGIN_CAP_DEG = 3.0
#: Cost of a degree of margin short of :data:`MARGIN_CAP_DEG` in the refinement's choice
#: [deg of landing error per deg].
MARGIN_WEIGHT = 1.0
#: Library answers rolled out in one batch by :meth:`FloorLibrary.refine`.
CANDIDATES = 8
#: Refined candidate plans :meth:`FloorLibrary.robust_refine` compares.
ROBUST_CANDIDATES = 8
#: CEM iterations (of 32 rollouts) of :meth:`FloorLibrary.robust_refine`'s rescue (0: none).
RESCUE_ITERATIONS = 8
#: |error| [deg] a fall that does not land within the horizon counts as (the largest there is).
NOT_LANDED_DEG = 180.0
#: Weight of velocities in the look-up distance [s].
VELOCITY_WEIGHT = 0.1
#: Members of a floor library file.
MEMBERS = ("q", "v", "u_plus", "u_minus", "scales", "change", "feasible", "psi_default",
           "t_default", "psi_reference", "torque_scale")  # fmt: skip
#: The arrays' dimensions: n states, S scales, na active joints, K knots.
SHAPES = {"q": ("n", "nq"), "v": ("n", "nv"), "u_plus": ("n", "na", "K"),
          "u_minus": ("n", "na", "K"), "scales": ("S",), "change": ("n", "S"),
          "feasible": ("n", "S"), "psi_default": ("n",), "t_default": ("n",),
          "psi_reference": ("n",), "torque_scale": ("n", "na")}  # fmt: skip
#: Largest uncompressed floor library accepted [bytes].
MAX_BYTES = 1 << 28


@dataclass(frozen=True)
class FloorDecision:
    """The online decision for one request.

    Attributes:
        index: Library state used; scale: s of the family; knots: the profile (n_a, K).
        predicted_change_deg: The library's change at s for its state [deg].
        decide_s: Time of the look-up [s].
        margin_deg: The way the landing has to go along that state's curve to its nearer
            jump [deg] (∞: no jump on that piece; :func:`~.landing.crossings`).
    """

    index: int
    scale: float
    knots: FloatArray
    predicted_change_deg: float
    decide_s: float
    margin_deg: float = math.inf


@dataclass
class FloorLibrary:
    """Arrays of a floor library (see the module docstring) and its metadata."""

    arrays: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Precompute the look-up's keys and every curve's pieces between jumps."""
        a = self.arrays
        q = np.array(a["q"], float)
        heading = self.meta.get("heading_index")
        if heading is not None:  # a level floor does not see the heading α of the lean
            q[:, int(heading)] = 0.0
        self._keys = np.hstack([q, VELOCITY_WEIGHT * a["v"]])
        self._pieces = [curve_pieces(ch, ok) for ch, ok in zip(a["change"], a["feasible"],
                                                                strict=True)]  # fmt: skip
        self._pairs = [pair_table(a["scales"], ch, p)
                       for ch, p in zip(a["change"], self._pieces, strict=True)]  # fmt: skip
        self._reach = [[r for p in pieces if (r := piece_reach(ch, p, PROMISE_MARGIN_DEG))]
                       for ch, pieces in zip(a["change"], self._pieces, strict=True)]  # fmt: skip

    def segments(self, i: int) -> list[tuple[float, float, float, float]]:
        """Pieces of library state i's curve between jumps: (s₀, s₁, Δψ₀, Δψ₁) [-, deg].

        Consecutive feasible scales whose changes differ by at most :data:`GAP_DEG`; a larger
        step is a jump of the landing (another body lands first) that no scale in between is
        trusted to fill.
        """
        sc, ch = self.arrays["scales"], self.arrays["change"][i]
        return [(float(sc[k]), float(sc[k + 1]), float(ch[k]), float(ch[k + 1]))
                for p in self._pieces[i] for k in range(p.k0, p.k1)]  # fmt: skip

    def best_crossing(self, i: int, change_deg: float, least_margin: float = 0.0,
                      margin: bool = True) -> tuple[float, float] | None:  # fmt: skip
        """Library state i's scale for a change: (s, margin [deg]), or None.

        With ``margin``, of the crossings at least ``least_margin`` from a jump, the one with
        the largest margin up to :data:`MARGIN_CAP_DEG` (then the smallest |s|); without, the
        smallest |s| (the look-up's old rule).
        """
        s, m = crossings_in(self._pairs[i], change_deg)
        s, m = s[m >= least_margin], m[m >= least_margin]
        if len(s) == 0:
            return None
        key = (
            np.lexsort((np.abs(s), -np.minimum(m, MARGIN_CAP_DEG)))
            if margin
            else np.argsort(np.abs(s), kind="stable")
        )
        return float(s[key[0]]), float(m[key[0]])

    def scale_for(self, i: int, change_deg: float) -> float | None:
        """The smallest |s| whose tabulated change at library state i is the request (or None)."""
        hit = self.best_crossing(i, change_deg, margin=False)
        return None if hit is None else hit[0]

    def served(self, change_deg: float) -> bool:
        """Whether some library state's curve serves the request (what the look-up answers)."""
        return any(self.scale_for(i, change_deg) is not None for i in range(len(self.arrays["q"])))

    @property
    def range_deg(self) -> tuple[float, float]:
        """The measured range [deg]: medians over states of each curve's lowest and highest change.

        Pieces between jumps only (:meth:`segments`). Inside the range, a request in a hole of
        every curve (the landing jumps there: another body or another corner of the sole lands
        first) cannot be served; :meth:`promised` says what a detection state is promised.
        """
        lows, highs = [], []
        for i, pieces in enumerate(self._pieces):
            if pieces:
                ch = self.arrays["change"][i]
                lows.append(min(float(ch[p.k0 : p.k1 + 1].min()) for p in pieces))
                highs.append(max(float(ch[p.k0 : p.k1 + 1].max()) for p in pieces))
        if not lows:
            return math.nan, math.nan
        return float(np.median(lows)), float(np.median(highs))

    def piece_through_zero(self, i: int) -> tuple[float, float, str, str]:
        """The stretch of state i's curve through s = 0 (brakes only) without a jump.

        The changes reachable by turning the scale continuously from the brakes-only fall
        without a jump of the landing. Each end's cause: ``"extreme"`` (s = ±1, the CEM's
        extreme profile), ``"limits"`` (the next scale leaves the URDF limits or does not
        land) or ``"jump"`` (the next scale lands more than :data:`GAP_DEG` away).

        Returns:
            (lowest, highest change [deg], cause at the low end, cause at the high end).
        """
        sc, ch, ok = self.arrays["scales"], self.arrays["change"][i], self.arrays["feasible"][i]
        k0 = int(np.argmin(np.abs(sc)))
        if ok[k0] == 0:
            return math.nan, math.nan, "limits", "limits"
        for p in curve_pieces(ch, ok):
            if p.k0 <= k0 <= p.k1:
                piece = ch[p.k0 : p.k1 + 1]
                return float(piece.min()), float(piece.max()), p.low, p.high
        n = len(sc)  # s = 0 alone: both neighbours jump or leave the limits
        side = ["extreme" if not 0 <= k < n else "limits" if ok[k] == 0 else "jump"
                for k in (k0 - 1, k0 + 1)]  # fmt: skip
        return float(ch[k0]), float(ch[k0]), side[0], side[1]

    def _key(self, q: FloatArray, v: FloatArray) -> FloatArray:
        q = np.array(q, float)
        heading = self.meta.get("heading_index")
        if heading is not None:
            q[int(heading)] = 0.0
        return np.concatenate([q, VELOCITY_WEIGHT * np.asarray(v, float)])

    def distances(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """Scaled squared distances of (q, v) to every library state (the heading α aside)."""
        return np.asarray(np.sum((self._keys - self._key(q, v)) ** 2, axis=1), float)

    def neighbours(self, q: FloatArray, v: FloatArray, n: int = PROMISE_NEIGHBOURS) -> list[int]:
        """The n library states nearest to (q, v), nearest first."""
        return [int(i) for i in np.argsort(self.distances(q, v), kind="stable")[:n]]

    def promised(self, q: FloatArray, v: FloatArray) -> list[tuple[float, float]]:
        """The changes the floor promises from detection state (q, v), before any rollout [deg].

        The union, as disjoint intervals, of the changes the :data:`PROMISE_NEIGHBOURS`
        nearest library states' curves reach at least :data:`PROMISE_MARGIN_DEG` from a jump
        of the landing (:func:`~.landing.piece_reach`).
        """
        return union([r for i in self.neighbours(q, v) for r in self._reach[i]])

    def profile(self, i: int, s: float) -> FloatArray:
        """Knots of the family of library state i at scale s."""
        a = self.arrays
        return np.asarray(s * a["u_plus"][i] if s >= 0 else -s * a["u_minus"][i], float)

    def decide(self, q: FloatArray, v: FloatArray, change_deg: float, *,
               promise: bool = True) -> FloorDecision:  # fmt: skip
        """The online decision: a library state whose curve reaches the request, and its scale.

        With ``promise`` (the default), of the :data:`PROMISE_NEIGHBOURS` nearest states'
        crossings at least :data:`PROMISE_MARGIN_DEG` from a jump, the one with the largest
        margin up to :data:`MARGIN_CAP_DEG` (then the nearest state, the smallest |s|); a
        request outside :meth:`promised` is refused. Without, the old look-up: the nearest
        state whose curve serves the request at all, its smallest |s|.

        Raises:
            UnpromisedLandingError: ``promise`` and the request is not promised (the promised
                intervals in the message and the exception).
            UnreachableTargetError: No library state serves the request (range in the message).
        """
        t0 = time.perf_counter()
        if promise:
            best: tuple[tuple[float, int, float], int, float, float] | None = None
            for rank, i in enumerate(self.neighbours(q, v)):
                hit = self.best_crossing(i, change_deg, PROMISE_MARGIN_DEG - 1e-9)
                if hit is not None:
                    key = (-min(hit[1], MARGIN_CAP_DEG), rank, abs(hit[0]))
                    if best is None or key < best[0]:
                        best = (key, i, hit[0], hit[1])
            if best is not None:
                _, i, s, m = best
                return FloorDecision(i, s, self.profile(i, s), change_deg,
                                     time.perf_counter() - t0, m)  # fmt: skip
            shown = ", ".join(f"[{a:.2f}, {b:.2f}]" for a, b in self.promised(q, v)) or "none"
            raise UnpromisedLandingError(
                f"a change of {change_deg:.2f} deg is not promised from this detection state; "
                f"the floor promises {shown} deg (the {PROMISE_NEIGHBOURS} nearest library "
                f"states' landing curves, {PROMISE_MARGIN_DEG:g} deg clear of their jumps)",
                self.promised(q, v),
            )
        for i in np.argsort(self.distances(q, v)):
            hit = self.best_crossing(int(i), change_deg, margin=False)
            if hit is not None:
                s = hit[0]
                return FloorDecision(int(i), s, self.profile(int(i), s), change_deg,
                                     time.perf_counter() - t0, hit[1])  # fmt: skip
        lo, hi = self.range_deg
        where = "outside" if not lo <= change_deg <= hi else "in a hole of"
        raise UnreachableTargetError(
            f"a change of {change_deg:.2f} deg is {where} the floor library's measured range "
            f"[{lo:.2f}, {hi:.2f}] deg (no library state lands there within the limits)",
            range_deg=(lo, hi),
        )

    def candidates(self, fr: FloorRollouts, decision: FloorDecision, change_deg: float,
                   candidates: int = CANDIDATES, margin: bool = True
                   ) -> tuple[list[tuple[int, float, float]], FloatArray, FloatArray]:  # fmt: skip
        """The answers of the nearest states that reach the request, rolled out in one batch.

        The decision first, then the best crossing of each next-nearest state, ``candidates``
        in all: (state, scale, margin) each, their landing errors [deg] (∞ outside the limits
        or without a landing) and costs |error| + :data:`MARGIN_WEIGHT` · max(0,
        :data:`MARGIN_CAP_DEG` − margin) (with ``margin``; else |error|).
        """
        picks = [(decision.index, decision.scale, decision.margin_deg)]
        for k in np.argsort(self.distances(fr.q0, fr.v0)):
            if len(picks) >= candidates:
                break
            hit = self.best_crossing(int(k), change_deg, margin=margin)
            if hit is not None and int(k) != decision.index:
                picks.append((int(k), *hit))
        b = fr.run(np.array([self.profile(k, sk) for k, sk, _ in picks]), brake=1.0)
        e_all = _errors(fr, change_deg, b.psi, b.violation)
        short = np.array([max(0.0, MARGIN_CAP_DEG - m) for _, _, m in picks]) if margin else 0.0
        return picks, e_all, np.abs(e_all) + MARGIN_WEIGHT * short

    def refine(
        self,
        fr: FloorRollouts,
        decision: FloorDecision,
        change_deg: float,
        steps: int = 3,
        candidates: int = CANDIDATES,
        batch: int = 4,
        margin: bool = True,
    ) -> tuple[FloorDecision, float, int]:
        """Refine a decision by rollouts from the actual detection state (nominal model).

        First one batch (one ``mujoco.rollout`` call) of the answers of the ``candidates``
        nearest library states that reach the request; the one kept has the least cost
        |error| + :data:`MARGIN_WEIGHT` · max(0, :data:`MARGIN_CAP_DEG` − margin) (with
        ``margin``; else |error|), the margin its library curve's to the nearer jump. Then
        ``steps`` batches of ``batch`` scales on that state's family, bracketing the zero of the
        landing error (:func:`~impctl.safe_fall.floor.cem.scale_search`, its first step
        Newton's on the library curve's slope). A scale out of the limits or without a landing
        is never kept.

        Returns:
            (decision, achieved change [deg], rollouts).
        """
        picks, e_all, cost = self.candidates(fr, decision, change_deg, candidates, margin)
        best = int(np.argmin(cost))
        i, s, m = picks[best]
        e, n = float(e_all[best]), len(picks)
        if math.isfinite(e) and steps > 0:
            sc, ch = self.arrays["scales"], self.arrays["change"][i]
            j = int(np.clip(np.searchsorted(sc, s), 1, len(sc) - 1))
            slope = float((ch[j] - ch[j - 1]) / (sc[j] - sc[j - 1]))

            def along(scales: FloatArray) -> FloatArray:
                bb = fr.run(np.array([self.profile(i, float(x)) for x in scales]), brake=1.0)
                return _errors(fr, change_deg, bb.psi, bb.violation)

            s, e, k = scale_search(along, s, e, slope=slope, rounds=steps, batch=batch)
            n += k
        out = FloorDecision(i, s, self.profile(i, s), decision.predicted_change_deg,
                            decision.decide_s, m)  # fmt: skip
        return out, change_deg + e, n

    def robust_refine(
        self,
        fr: FloorRollouts,
        decision: FloorDecision,
        change_deg: float,
        draws: list[tuple[Any, FloatArray, FloatArray]],
        *,
        candidates: int = ROBUST_CANDIDATES,
        tolerance: float = 1.0,
        rescue: int = RESCUE_ITERATIONS,
    ) -> tuple[FloorDecision, float, int]:
        """The refined plan whose worst miss over contact-model draws is smallest.

        One batch of the library's answers (:meth:`FloorLibrary.candidates`); the ``candidates``
        of least |error| + margin cost are each refined along their family
        (:meth:`FloorLibrary.refine`); of those within ``tolerance`` of the request nominally
        (else the nearest), the one whose largest |error| over ``draws``
        (:func:`~.robustness.ensemble_draws`; a fall that does not land: 180°) is smallest,
        then the smallest nominal |error|. If none is within ``tolerance`` (the library's
        families do not reach the request from the actual state), a CEM over the knots from
        the actual state (:func:`~.cem.cem_search`, 32 × ``rescue`` rollouts at most, from the
        nearest plan, stopping at 0.25°) is kept if it lands nearer (its scale NaN: not on a
        family).

        Returns:
            (decision, achieved change [deg], rollouts), as :meth:`FloorLibrary.refine`.
        """
        picks, _, cost = self.candidates(fr, decision, change_deg)
        n = len(picks)
        plans = []
        for j in np.argsort(cost, kind="stable")[:candidates]:
            if not math.isfinite(cost[j]):
                continue
            i, s, m = picks[j]
            start = FloorDecision(i, s, self.profile(i, s), decision.predicted_change_deg,
                                  decision.decide_s, m)  # fmt: skip
            dec, achieved, k = self.refine(fr, start, change_deg, candidates=1)
            plans.append((dec, achieved, abs(achieved - change_deg)))
            n += k
        if not plans:
            return self.refine(fr, decision, change_deg)
        near = [p for p in plans if p[2] <= tolerance]
        if not near and rescue > 0:  # no family reaches the request from here: search the knots
            dec = min(plans, key=lambda p: p[2])[0]
            target = fr.psi_reference + math.radians(change_deg)
            res = cem_search(fr, ("direction", target), population=32, iterations=rescue,
                             sigma=0.15, mean=dec.knots, tolerance=math.radians(0.25))  # fmt: skip
            n += res.rollouts
            e = float(_errors(fr, change_deg, np.array([res.psi]),
                              np.array([0.0 if res.feasible else 1.0]))[0])  # fmt: skip
            if abs(e) < min(p[2] for p in plans):
                plans.append((FloorDecision(dec.index, math.nan, res.knots,
                                            decision.predicted_change_deg, decision.decide_s,
                                            dec.margin_deg), change_deg + e, abs(e)))  # fmt: skip
        near = near or [min(plans, key=lambda p: p[2])]
        if len(near) == 1:
            return near[0][0], near[0][1], n
        worst = self.ensemble_misses(fr, np.array([p[0].knots for p in near]), change_deg, draws)
        n += len(near) * len(draws)
        best = min(range(len(near)), key=lambda j: (worst[j], near[j][2]))
        return near[best][0], near[best][1], n

    @staticmethod
    def ensemble_misses(fr: FloorRollouts, knots: FloatArray, change_deg: float,
                        draws: list[tuple[Any, FloatArray, FloatArray]]) -> FloatArray:  # fmt: skip
        """Largest |landing error| [deg] of plans (B, n_a, K) over the draws (no landing: 180°)."""
        worst = np.zeros(len(knots))
        for cm_d, dq, dv in draws:
            psi = fr.moved(cm_d, q0=fr.q0 + dq, v0=fr.v0 + dv).run(knots, 1.0).psi
            err = np.abs(_errors(fr, change_deg, psi, np.zeros(len(psi))))
            worst = np.maximum(worst, np.where(np.isfinite(err), err, NOT_LANDED_DEG))
        return worst


def _errors(fr: FloorRollouts, change_deg: float, psi: FloatArray, violation: FloatArray
            ) -> FloatArray:  # fmt: skip
    """Landing errors from the request [deg]; ∞ outside the limits or without a landing."""
    target = fr.psi_reference + math.radians(change_deg)
    e = np.degrees(np.asarray(wrap_angle(psi - target), float))
    return np.where(np.isfinite(psi) & (violation == 0), e, np.inf)


def sample_states(q0: FloatArray, v0: FloatArray, passive: NDArray[np.int_], n: int,
                  rng_seed: int) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """Detection states around (q0, v0): the first is (q0, v0), the others in :data:`STATE_BOX`."""
    rng = np.random.default_rng(rng_seed)
    Q = np.tile(np.asarray(q0, float), (n, 1))
    V = np.tile(np.asarray(v0, float), (n, 1))
    for j, idx in enumerate(passive):
        half = STATE_BOX["alpha"] if j == 0 else STATE_BOX["angle"]
        Q[1:, idx] += rng.uniform(-half, half, n - 1)
        V[1:, idx] += rng.uniform(-STATE_BOX["rate"], STATE_BOX["rate"], n - 1)
    return Q, V


def build_floor_library(
    cm: ContactModel,
    q0: FloatArray,
    v0: FloatArray,
    *,
    states: int = 8,
    knots: int = 4,
    population: int = 48,
    iterations: int = 8,
    rng_seed: int = 0,
    nthread: int = 2,
) -> FloorLibrary:
    """Build the floor library (see the module docstring).

    Args:
        cm: Contact model (every body pushes).
        q0: Centre of the sampled detection states, configuration (robot coordinates) [rad].
        v0: Its velocity [rad/s].
        states: Detection states.
        knots: Knots per active joint.
        population: CEM profiles per iteration.
        iterations: CEM iterations per extreme (population × iterations rollouts).
        rng_seed: Seed of the sampled states and of the CEM.
        nthread: Threads of ``mujoco.rollout``.
    """
    r = cm.robot
    Q, V = sample_states(q0, v0, r.passive_idx, states, rng_seed)
    na = len(r.active_idx)
    out: dict[str, list[Any]] = {k: [] for k in MEMBERS if k != "scales"}
    rollouts = 0
    for i in range(states):
        fr = FloorRollouts(cm, Q[i], V[i], knots=knots, nthread=nthread)
        ext = [cem_search(fr, ("extreme", side), population=population, iterations=iterations,
                          sigma=0.3, rng_seed=rng_seed + 7 * i + (side > 0))  # fmt: skip
               for side in (1, -1)]  # fmt: skip
        fam = np.array([s * ext[0].knots if s >= 0 else -s * ext[1].knots for s in SCALES])
        b = fr.run(fam, brake=1.0)
        rollouts += sum(e.rollouts for e in ext) + len(SCALES) + 2
        change = np.degrees(wrap_angle(b.psi - fr.psi_reference))
        out["q"].append(Q[i])
        out["v"].append(V[i])
        out["u_plus"].append(ext[0].knots.reshape(na, knots))
        out["u_minus"].append(ext[1].knots.reshape(na, knots))
        out["change"].append(np.nan_to_num(change))
        out["feasible"].append(((b.violation == 0) & np.isfinite(b.psi)).astype(float))
        out["psi_default"].append(fr.psi_default)
        out["psi_reference"].append(fr.psi_reference)
        out["t_default"].append(fr.t_default)
        out["torque_scale"].append(fr.torque_scale)
    arrays = {k: np.asarray(v, float) for k, v in out.items()}
    arrays["scales"] = SCALES.copy()
    meta = {"robot": r.name, "friction": cm.friction, "timestep": float(cm.model.opt.timestep),
            "knots": knots, "states": states, "population": population,
            "iterations": iterations, "rng_seed": rng_seed, "rollouts": rollouts,
            "heading_index": int(r.passive_idx[0])}  # fmt: skip
    return FloorLibrary(arrays, meta)


def _digest(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> str:
    h = hashlib.sha256(json.dumps({k: v for k, v in meta.items() if k != "sha256"},
                                  sort_keys=True).encode())  # fmt: skip
    for k in MEMBERS:
        a = np.ascontiguousarray(arrays[k], dtype="<f8")
        h.update(f"\0{k}{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write_floor_library(path: Path, lib: FloorLibrary) -> None:
    """Write a floor library file atomically (arrays, metadata with its SHA-256)."""
    from impctl._io import atomic_write

    meta = dict(lib.meta, format="impctl-floor-library-1")
    meta["sha256"] = _digest(lib.arrays, meta)

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, meta=np.frombuffer(json.dumps(meta).encode(), np.uint8),
                                **{k: np.asarray(lib.arrays[k], "<f8") for k in MEMBERS})  # type: ignore[arg-type]  # fmt: skip

    atomic_write(path, write, "--out")  # no temporary left, even on Ctrl-C


def read_floor_library(path: Path, *, max_bytes: int = MAX_BYTES) -> FloorLibrary:
    """Read and verify a floor library file, distrusting it as Step A's reader does.

    The archive's checks (:func:`~impctl.safe_fall.library.archive.read_npz_archive`), then
    the hash, the shapes the arrays share (:data:`SHAPES`), and finite, bounded values.

    Raises:
        LibraryError: Not a floor library, damaged, edited, oversized or non-finite.
    """
    from impctl.safe_fall.library.archive import check_shapes, read_npz_archive

    arrays, meta = read_npz_archive(Path(path), MEMBERS, max_bytes=max_bytes, what="floor library")
    fmt_ok = meta.get("format") == "impctl-floor-library-1"
    if not fmt_ok or meta.get("sha256") != _digest(arrays, meta):
        raise LibraryError(f"{path}: the floor library's hash does not match (damaged or edited)")
    check_shapes(arrays, SHAPES, Path(path))
    if not all(np.all(np.isfinite(a)) for a in arrays.values()):
        raise LibraryError(f"{path}: the floor library holds non-finite numbers")
    if max(float(np.max(np.abs(a), initial=0.0)) for a in arrays.values()) > MAX_ABS_VALUE:
        raise LibraryError(f"{path}: the floor library holds numbers above {MAX_ABS_VALUE:g}")
    return FloorLibrary(arrays, meta)


#: Largest magnitude of any number in a floor library (angles, speeds, torque knots).
MAX_ABS_VALUE = 1e9
