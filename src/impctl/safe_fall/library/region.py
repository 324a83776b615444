"""The region of initial states a safe-fall library serves (impctl, beyond the seed).

The seed builds its library around one fall (Sec. 5.5, from the initial state of Eq. 5.18).
A fall detected at A comes from an initial state known only roughly, and the fall to φ̄_A
amplifies the difference: on humanoid7 a ±2° / ±5°/s box of initial states spreads the default
fall direction over about 9° and the states at A by tens of degrees. A *region library* is
sampled over a declared box of initial states

    |q0 − q̄0| ≤ q_halfwidth (each coordinate),  |v0 − v̄0| ≤ v_halfwidth,

(robot coordinates, degrees and degrees per second): ``n_states`` initial states (the centre
and a scrambled Sobol sample of the box), each falling to A, each with its nominal fall per
built direction (Step A sampled around each, in a box ``box_scale`` times the robot's
``[safe_fall]`` half-widths), so every state at A reached from the region has library states
from a nearby nominal fall.

The library file keeps the region (:meth:`InitialRegion.to_meta`) and the *envelope at A*: a
box on the impulse invariants (q, u_p) (Eqs. 5.6–5.9) at A holding the sampled initial states'
states at A and the box's linearised image (:func:`linear_extent`), widened by
:data:`ENVELOPE_MARGIN` of its extent on each side. A decision whose
(q, u_p) falls outside the envelope is flagged (``Decision.in_region = False``); a run from an
initial state outside the box is refused (:class:`~impctl.errors.OutsideRegionError`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from impctl.errors import LibraryError, OutsideRegionError, RegionError

__all__ = [
    "ENVELOPE_MARGIN",
    "linear_extent",
    "MAX_Q_HALFWIDTH_DEG",
    "MAX_V_HALFWIDTH_DEG_S",
    "InitialRegion",
    "RegionEnvelope",
    "region_from_meta",
]

FloatArray = NDArray[np.float64]

#: Largest half-width of the box on the angles [deg] (beyond it the falls differ in kind).
MAX_Q_HALFWIDTH_DEG = 20.0
#: Largest half-width of the box on the velocities [deg/s].
MAX_V_HALFWIDTH_DEG_S = 200.0
#: Largest number of sampled initial states.
MAX_STATES = 4096
#: Widening of the envelope at A on each side, as a fraction of its extent per coordinate.
ENVELOPE_MARGIN = 0.25


def _finite_positive(name: str, x: Any, hi: float) -> float:
    try:
        val = float(x)
    except (TypeError, ValueError) as exc:
        raise RegionError(f"{name} = {x!r} is not a number") from exc
    if not math.isfinite(val) or not 0.0 < val <= hi:
        raise RegionError(f"{name} = {x!r}: need a finite number in (0, {hi:g}]")
    return val


@dataclass(frozen=True)
class InitialRegion:
    """A box of initial states around the library's initial state (robot coordinates).

    Attributes:
        q_halfwidth_deg: Half-width on every angle [deg], in (0, 20].
        v_halfwidth_deg_s: Half-width on every velocity [deg/s], in (0, 200].
        n_states: Initial states sampled (the centre and ``n_states − 1`` Sobol points).
        box_scale: Step A's sampling box around each nominal fall, as a fraction of the
            robot's ``[safe_fall]`` half-widths, in (0, 1].

    Raises:
        RegionError: A value is not finite, not positive or absurdly large.
    """

    q_halfwidth_deg: float
    v_halfwidth_deg_s: float
    n_states: int = 64
    box_scale: float = 0.5

    def __post_init__(self) -> None:
        # named with the option of the command that sets them ('safe-fall plan'), also when a
        # library file's region is read back under 'safe-fall run'
        q = _finite_positive(
            "the region's half-width on the angles ('impctl safe-fall plan --region-deg')",
            self.q_halfwidth_deg,
            MAX_Q_HALFWIDTH_DEG,
        )
        v = _finite_positive(
            "the region's half-width on the velocities ('impctl safe-fall plan --region-deg-s')",
            self.v_halfwidth_deg_s,
            MAX_V_HALFWIDTH_DEG_S,
        )
        b = _finite_positive("region box scale", self.box_scale, 1.0)
        if isinstance(self.n_states, bool) or not isinstance(self.n_states, (int, np.integer)):
            raise RegionError(
                f"the region's initial states ('impctl safe-fall plan --region-states') = "
                f"{self.n_states!r} is not an integer"
            )
        if not 1 <= int(self.n_states) <= MAX_STATES:
            raise RegionError(
                f"the region's initial states ('impctl safe-fall plan --region-states') = "
                f"{self.n_states}: need 1 to {MAX_STATES} initial states"
            )
        object.__setattr__(self, "q_halfwidth_deg", q)
        object.__setattr__(self, "v_halfwidth_deg_s", v)
        object.__setattr__(self, "box_scale", b)
        object.__setattr__(self, "n_states", int(self.n_states))

    def sample(
        self, q0: FloatArray, v0: FloatArray, rng_seed: int = 0
    ) -> list[tuple[FloatArray, FloatArray]]:
        """The centre (q0, v0) and ``n_states − 1`` scrambled-Sobol initial states of the box."""
        from scipy.stats import qmc

        out = [(np.array(q0, float), np.array(v0, float))]
        if self.n_states > 1:
            m = 1 << (self.n_states - 2).bit_length()  # a power of 2 (Sobol's balance), ≥ n − 1
            u = qmc.Sobol(len(q0) + len(v0), scramble=True, seed=rng_seed + 7).random(m)
            u = u[: self.n_states - 1]
            hq = math.radians(self.q_halfwidth_deg)
            hv = math.radians(self.v_halfwidth_deg_s)
            for row in u:
                out.append(
                    (
                        q0 + hq * (2 * row[: len(q0)] - 1),
                        v0 + hv * (2 * row[len(q0) :] - 1),
                    )
                )
        return out

    def offsets(self, q0c: FloatArray, v0c: FloatArray, q: FloatArray, v: FloatArray) -> FloatArray:
        """(q − q0c, v − v0c) in half-widths (in [−1, 1] inside the box)."""
        dq = np.degrees(np.asarray(q, float) - q0c) / self.q_halfwidth_deg
        dv = np.degrees(np.asarray(v, float) - v0c) / self.v_halfwidth_deg_s
        return np.concatenate([dq, dv])

    def excess(self, q0c: FloatArray, v0c: FloatArray, q: FloatArray, v: FloatArray) -> float:
        """The largest |x − centre| / half-width over the coordinates (≤ 1: inside the box)."""
        dq = np.degrees(np.abs(np.asarray(q, float) - q0c)) / self.q_halfwidth_deg
        dv = np.degrees(np.abs(np.asarray(v, float) - v0c)) / self.v_halfwidth_deg_s
        return float(max(dq.max(initial=0.0), dv.max(initial=0.0)))

    def check(self, q0c: FloatArray, v0c: FloatArray, q: FloatArray, v: FloatArray) -> None:
        """Raise :class:`~impctl.errors.OutsideRegionError` if (q, v) is outside the box."""
        x = self.excess(q0c, v0c, q, v)
        if x > 1.0 + 1e-9:
            raise OutsideRegionError(
                f"the initial state is outside the library's region (q0 ± "
                f"{self.q_halfwidth_deg:g} deg, v0 ± {self.v_halfwidth_deg_s:g} deg/s): "
                f"{x:.2f} times the half-width; build a library for it or over a larger region "
                "('impctl safe-fall plan ... --region-deg X')",
                excess=x,
            )

    def to_meta(self) -> dict[str, Any]:
        """The declared box as library metadata (JSON)."""
        return {
            "q_halfwidth_deg": self.q_halfwidth_deg,
            "v_halfwidth_deg_s": self.v_halfwidth_deg_s,
            "n_states": self.n_states,
            "box_scale": self.box_scale,
        }


@dataclass(frozen=True)
class RegionEnvelope:
    """The region as a library file holds it: the box of initial states and the envelope at A.

    Attributes:
        region: The declared box.
        q0, v0: Its centre (robot coordinates) [rad, rad/s].
        lo, hi: Bounds of (q, u_p) at A [rad, rad/s], shape (nq + n_p,) each.
    """

    region: InitialRegion
    q0: FloatArray
    v0: FloatArray
    lo: FloatArray
    hi: FloatArray

    @classmethod
    def from_states_at_A(
        cls,
        region: InitialRegion,
        q0: FloatArray,
        v0: FloatArray,
        z: FloatArray,
        offsets: FloatArray | None = None,
    ) -> RegionEnvelope:
        """Envelope of the invariants ``z`` (rows (q, u_p) at A) of the sampled initial states.

        Args:
            region: The box.
            q0: Its centre's angles [rad].
            v0: Its centre's velocities [rad/s].
            z: (q, u_p) at A of the sampled initial states, shape (K, d).
            offsets: Their offsets from the centre in half-widths, shape (K, 2n) (in [−1, 1]).
                With more samples than 2n + 1, z is fitted linearly on them and the envelope
                also holds the box's whole linearised image: centre ± Σⱼ|Jᵢⱼ| + the largest
                residual, per coordinate (the sampled states alone miss corners of the box).

        The bounds are widened by :data:`ENVELOPE_MARGIN` of their extent on each side.
        """
        lo, hi = linear_extent(z, offsets)
        w = ENVELOPE_MARGIN * (hi - lo)
        return cls(region, np.asarray(q0, float), np.asarray(v0, float), lo - w, hi + w)

    def contains_at_A(self, z: FloatArray) -> bool:
        """Whether the invariants (q, u_p) of a state at A are inside the envelope."""
        return bool(np.all(z >= self.lo) and np.all(z <= self.hi))

    def check_initial(self, q: FloatArray, v: FloatArray) -> None:
        """Raise :class:`~impctl.errors.OutsideRegionError` outside the box of initial states."""
        self.region.check(self.q0, self.v0, q, v)

    def to_meta(self) -> dict[str, Any]:
        """Library metadata ``region`` (JSON)."""
        return {
            **self.region.to_meta(),
            "q0": self.q0.tolist(),
            "v0": self.v0.tolist(),
            "envelope_lo": self.lo.tolist(),
            "envelope_hi": self.hi.tolist(),
        }


def linear_extent(y: FloatArray, offsets: FloatArray | None) -> tuple[FloatArray, FloatArray]:
    """Bounds of ``y`` (rows: samples) over the box, from the samples and their linear fit.

    The samples' own bounds, widened (with more samples than ``offsets`` has columns + 1) to
    the bounds of the least-squares affine fit y ≈ c + J·δ over the whole box |δ| ≤ 1
    (c ± Σⱼ|Jᵢⱼ|), plus the fit's largest residual.
    """
    y = np.asarray(y, float)
    y2 = y.reshape(len(y), -1)
    lo, hi = y2.min(axis=0), y2.max(axis=0)
    if offsets is not None and len(y2) > offsets.shape[1] + 1:
        A = np.hstack([np.ones((len(y2), 1)), np.asarray(offsets, float)])
        coef, *_ = np.linalg.lstsq(A, y2, rcond=None)
        res = np.abs(y2 - A @ coef).max(axis=0)
        half = np.abs(coef[1:]).sum(axis=0) + res
        lo = np.minimum(lo, coef[0] - half)
        hi = np.maximum(hi, coef[0] + half)
    return lo.reshape(y.shape[1:]), hi.reshape(y.shape[1:])


def region_from_meta(meta: dict[str, Any], nq: int, nv: int, n_p: int) -> RegionEnvelope | None:
    """The region of a library's metadata (None: a library of one initial state).

    Raises:
        LibraryError: The ``region`` entry is malformed (one line naming the key).
    """
    raw = meta.get("region")
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise LibraryError("library metadata region is not a table")
    try:
        region = InitialRegion(
            raw.get("q_halfwidth_deg"),  # type: ignore[arg-type]
            raw.get("v_halfwidth_deg_s"),  # type: ignore[arg-type]
            raw.get("n_states"),  # type: ignore[arg-type]
            raw.get("box_scale"),  # type: ignore[arg-type]
        )
    except RegionError as exc:
        raise LibraryError(f"library metadata region: {exc}") from exc
    arrays = {}
    for key, size in (("q0", nq), ("v0", nv), ("envelope_lo", nq + n_p), ("envelope_hi", nq + n_p)):
        try:
            a = np.asarray(raw.get(key), dtype=float)
        except (TypeError, ValueError) as exc:
            raise LibraryError(f"library metadata region {key} is not a list of numbers") from exc
        if a.shape != (size,) or not np.all(np.isfinite(a)):
            raise LibraryError(
                f"library metadata region {key} must be {size} finite numbers, got {raw.get(key)!r}"
            )
        arrays[key] = a
    if np.any(arrays["envelope_lo"] > arrays["envelope_hi"]):
        raise LibraryError("library metadata region envelope has a lower bound above its upper")
    return RegionEnvelope(
        region, arrays["q0"], arrays["v0"], arrays["envelope_lo"], arrays["envelope_hi"]
    )
