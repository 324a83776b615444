"""What Step B returns: a forward shot (:class:`Shot`) and a decision (:class:`Decision`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["Decision", "Shot"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Shot:
    """One forward shot of the second half of the algorithm from the post-impulse state at A.

    Attributes:
        psi_E: Fall direction when φ reaches φ̄_E [rad] (nan if the fall never gets there).
        q_C, v_C: State at φ̄_C before braking.
        v_D: Velocity after braking.
        q_E, v_E: State on the floor.
        t_C, t_E: Times from A to C and from A to E [s].
    """

    psi_E: float
    q_C: FloatArray | None = None
    v_C: FloatArray | None = None
    v_D: FloatArray | None = None
    q_E: FloatArray | None = None
    v_E: FloatArray | None = None
    t_C: float = float("nan")
    t_E: float = float("nan")

    @property
    def ok(self) -> bool:
        """Whether the shot reached the floor."""
        return math.isfinite(self.psi_E)


@dataclass
class Decision:
    """The online decision at A.

    Attributes:
        v_plus: Velocity after the first impulse set.
        library_index: Row of the nearest library state (−1 without a library).
        distance: Its Eq. (5.15) distance.
        residual: Seed's step: Eq. (5.12) residual ‖v_p⁺ − v̂_p,B‖; tangent planes: the
            passive-momentum residual ‖M̂₁Δv_p + M̂₂Δv_a‖ (zero up to rounding).
        decision_us: Wall time of look-up + impulse computation [µs].
        in_region: Whether a library state was near (see ``Sheet``) and, for a library built
            over a region of initial states, whether (q, u_p) is inside the region's envelope
            at A (:mod:`~impctl.safe_fall.library.region`); False: the state is outside the
            library's
            region and the answer may be far off.
        lookup: The look-up that answered: "planes" or "nearest" (the seed's step; also the
            answer of "planes" on a library with too few states per direction for a fit).
    """

    v_plus: FloatArray
    library_index: int
    distance: float
    residual: float
    decision_us: float
    in_region: bool = True
    lookup: str = "nearest"
