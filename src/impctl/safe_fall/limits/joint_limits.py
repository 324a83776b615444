"""The joint limits of the first impulse set, each a group of constraints that gives its rows.

The unknowns are the active velocities after the first set, x = v_a⁺ (n_a of them); a forward
shot from x gives y(x) = [ψ_E, v_a,C (n_a), Ī_C (n_a), ...] with Ī_C the braking set's
impulse (:class:`~impctl.safe_fall.limits.problem.WithinLimitsProblem`). Each limit is a group
|value_j(x)| ≤ limit_j over the active joints, enforced as (1 − margin) times the limit:

* :class:`PostImpulseVelocity` — |x| ≤ v̄ (a box on x: bounds, no rows);
* :class:`FirstJump` — |x − v_a,A| ≤ v̄, the first set's jump (a box on x);
* :class:`FirstSetImpulse` — |Ī(x)| ≤ c τ̄ Δt with Ī = M̄ (v⁺ − v⁻) (Eq. 5.13), linear in x;
* :class:`VelocityAtC` — |v_a,C(x)| ≤ v̄, which is also the braking jump to 0 (Step B.4);
* :class:`BrakingImpulse` — |Ī_C(x)| ≤ c τ̄ Δt.

Each reports its ratio max_j |value_j| / limit_j (the URDF's limit, or the one constrained)
and, linearised at x for a step s, its rows of G s + h ≥ 0:
−J_v s / l + 1 − v / l ≥ 0 and J_v s / l + 1 + v / l ≥ 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from impctl.errors import SimulationError

__all__ = [
    "JointLimit",
    "PostImpulseVelocity",
    "FirstJump",
    "FirstSetImpulse",
    "VelocityAtC",
    "BrakingImpulse",
]

FloatArray = NDArray[np.float64]


@dataclass
class JointLimit:
    """A group |value_j(x)| ≤ limit_j over the active joints.

    Attributes:
        key: The name of its ratio (``WithinLimitsResult.ratios``).
        limit_true: The limit itself (URDF value or budget), shape (n_a,).
        limit: The limit constrained, (1 − margin) · ``limit_true``.
        enforced: Whether the problem constrains it (its ratio is reported either way).
    """

    key: str
    limit_true: FloatArray
    limit: FloatArray
    enforced: bool = True

    #: Whether it gives constraint rows (False: a box on x, given as bounds).
    has_rows = True

    def value(self, x: FloatArray, y: FloatArray | None) -> FloatArray | None:
        """The constrained quantity at x (None: it needs a shot that failed)."""
        raise NotImplementedError

    def jacobian(self, J: FloatArray) -> FloatArray:
        """D value / dx from the Jacobian J of y, shape (n_a, n_a)."""
        raise NotImplementedError

    def ratio(self, x: FloatArray, y: FloatArray | None, true: bool = True) -> float:
        """max_j |value_j| / limit_j (inf where the shot failed)."""
        v = self.value(x, y)
        if v is None:
            return math.inf
        return float(np.max(np.abs(v) / (self.limit_true if true else self.limit)))

    def n_rows(self) -> int:
        """Rows of :meth:`rows` (two per joint)."""
        return 2 * len(self.limit) if self.has_rows and self.enforced else 0

    def rows(
        self, x: FloatArray, y: FloatArray, J: FloatArray
    ) -> tuple[list[FloatArray], list[FloatArray]]:
        """The linearised rows (G blocks, h blocks) of both sides of the bound."""
        if not (self.has_rows and self.enforced):
            return [], []
        val = self.value(x, y)
        if val is None:
            raise SimulationError(f"{self.key}: no constraint rows without a shot")
        jac, lim = self.jacobian(J), self.limit
        return [-jac / lim[:, None], jac / lim[:, None]], [1.0 - val / lim, 1.0 + val / lim]


@dataclass
class PostImpulseVelocity(JointLimit):
    """|x| ≤ v̄: the active velocities right after the first set (a box on x)."""

    has_rows = False

    def value(self, x: FloatArray, y: FloatArray | None) -> FloatArray | None:  # noqa: D102
        return np.asarray(x, float)

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """(lo, hi) of x."""
        return -self.limit.copy(), self.limit.copy()


@dataclass
class FirstJump(JointLimit):
    """|x − v_a,A| ≤ v̄: the first set's jump of the active velocities (a box on x).

    Attributes:
        x_A: The active velocities before the first set, v_a,A.
    """

    x_A: FloatArray = field(default_factory=lambda: np.zeros(0))
    has_rows = False

    def value(self, x: FloatArray, y: FloatArray | None) -> FloatArray | None:  # noqa: D102
        return np.asarray(x, float) - self.x_A

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """(lo, hi) of x."""
        return self.x_A - self.limit, self.x_A + self.limit


@dataclass
class FirstSetImpulse(JointLimit):
    """|Ī(x)| ≤ c τ̄ Δt with Ī(x) = A (x − v_a,A) (Eq. 5.13 with v⁺ from Eq. 5.11).

    Attributes:
        A: The impulse per unit change of x, shape (n_a, n_a) [N·m·s per rad/s].
        x_A: v_a,A.
    """

    A: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    x_A: FloatArray = field(default_factory=lambda: np.zeros(0))

    def value(self, x: FloatArray, y: FloatArray | None) -> FloatArray | None:  # noqa: D102
        return np.asarray(self.A @ (np.asarray(x, float) - self.x_A))

    def jacobian(self, J: FloatArray) -> FloatArray:  # noqa: D102
        return self.A


@dataclass
class VelocityAtC(JointLimit):
    """|v_a,C(x)| ≤ v̄: the active velocities before the braking set, y[1 : 1 + n_a]."""

    def value(self, x: FloatArray, y: FloatArray | None) -> FloatArray | None:  # noqa: D102
        return None if y is None else y[1 : 1 + len(self.limit)]

    def jacobian(self, J: FloatArray) -> FloatArray:  # noqa: D102
        return J[1 : 1 + len(self.limit)]


@dataclass
class BrakingImpulse(JointLimit):
    """|Ī_C(x)| ≤ c τ̄ Δt: the braking set's impulse, y[1 + n_a : 1 + 2 n_a]."""

    def value(self, x: FloatArray, y: FloatArray | None) -> FloatArray | None:  # noqa: D102
        na = len(self.limit)
        return None if y is None else y[1 + na : 1 + 2 * na]

    def jacobian(self, J: FloatArray) -> FloatArray:  # noqa: D102
        na = len(self.limit)
        return J[1 + na : 1 + 2 * na]
