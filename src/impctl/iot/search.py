"""Search of the switching parameters (δ, p) for a DEMP system, Remarks 8.3.1, 8.4.2, 8.4.3.

A grid over δ × p is scanned; a point is *feasible* when every DE zero has a real part below
``−margin`` (the DE system is minimum phase, "DEMP"). Connected feasible sets are reported as
regions. For each feasible point the averaging-error factor of Lemma 8.4.1,
``F(δ, p) = sup_{τ∈[0,δ]} |C e^{Aτ} B̄| δ²`` (the bound of Eq. (8.39) per unit Lipschitz
constant of ū), divided by the DE high-frequency gain |β̄₁| (ū of Eq. (8.32) carries a factor
1/β₁, so this makes points with different p comparable), quantifies the IOT error side of the
trade-off of Remark 8.4.3; ``1/δ`` is the switching-frequency side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from impctl.errors import SystemDescriptionError
from impctl.iot._validate import FloatArray, as_siso_state_space, check_switching
from impctl.iot.discrete_equivalent import de_input_matrix, integrated_exponential
from impctl.iot.discrete_equivalent import discrete_equivalent as _de
from impctl.iot.stabilise import is_hurwitz, pole_placement_gain

__all__ = [
    "FeasibleRegion",
    "TradeoffPoint",
    "SwitchingSearch",
    "averaging_error_factor",
    "search_switching_parameters",
]


def averaging_error_factor(
    A: npt.ArrayLike, B_bar: npt.ArrayLike, C: npt.ArrayLike, delta: float, n_tau: int = 64
) -> float:
    """``sup_{τ∈[0,δ]} |C e^{Aτ} B̄| · δ²``, the output bound of Eq. (8.39) divided by L.

    Args:
        A: ``Ā``, shape (n, n).
        B_bar: ``B̄``, shape (n, 1).
        C: ``C̄``, shape (1, n).
        delta: Switching period δ [s].
        n_tau: Samples of τ (the supremum is taken over them).

    Returns:
        The factor [output unit · s² per input unit/s].
    """
    a = np.asarray(A, dtype=float)
    step, _ = integrated_exponential(a, delta / n_tau)
    v = np.asarray(B_bar, dtype=float).ravel()
    c = np.asarray(C, dtype=float).ravel()
    best = abs(float(c @ v))
    for _ in range(n_tau):
        v = step @ v
        best = max(best, abs(float(c @ v)))
    return best * delta**2


@dataclass(frozen=True)
class FeasibleRegion:
    """A connected set of feasible grid points.

    Attributes:
        size: Number of grid points.
        delta_range: ``(min δ, max δ)`` over the region [s].
        p_range: ``(min p, max p)`` over the region.
        best_margin_point: ``(δ, p)`` whose DE zeros are farthest left.
        best_margin: ``−max Re(zero)`` there [1/s].
    """

    size: int
    delta_range: tuple[float, float]
    p_range: tuple[float, float]
    best_margin_point: tuple[float, float]
    best_margin: float


@dataclass(frozen=True)
class TradeoffPoint:
    """Best feasible p for one δ (Remark 8.4.3).

    Attributes:
        delta: Switching period δ [s].
        p: Feasible p with the smallest averaging-error factor.
        switching_frequency: ``1/δ`` [Hz].
        error_factor: Lemma 8.4.1 factor ``F(δ, p)/|β̄₁|``.
        zeros: DE zeros ``[re, im]`` pairs.
    """

    delta: float
    p: float
    switching_frequency: float
    error_factor: float
    zeros: list[list[float]]


@dataclass
class SwitchingSearch:
    """Result of :func:`search_switching_parameters`.

    Attributes:
        deltas: Grid of δ [s], shape (Nd,).
        ps: Grid of p, shape (Np,).
        max_zero_real: Largest DE-zero real part per grid point, shape (Nd, Np)
            (−inf when the DE has no finite zero).
        feasible: DEMP mask, shape (Nd, Np).
        error_factor: Lemma 8.4.1 factor ``F/|β̄₁|``, NaN where infeasible, shape (Nd, Np).
        regions: Connected feasible regions, largest first.
        tradeoff: Pareto front of (1/δ, error factor) over feasible points, by increasing δ.
        K: Pre-stabilising gain used (Remark 8.4.2), shape (1, n), zeros if none.
        notes: Remarks for the report.
    """

    deltas: FloatArray
    ps: FloatArray
    max_zero_real: FloatArray
    feasible: npt.NDArray[np.bool_]
    error_factor: FloatArray
    regions: list[FeasibleRegion]
    tradeoff: list[TradeoffPoint]
    K: FloatArray
    notes: list[str] = field(default_factory=list)

    def is_feasible(
        self,
        delta: float,
        p: float,
        A: FloatArray,
        B: FloatArray,
        C: FloatArray,
        margin: float = 0.0,
    ) -> bool:
        """Direct check of one point off the grid (plant already pre-stabilised by K)."""
        de = _de(A - B @ self.K, B, C, delta, p)
        return bool(de.max_zero_real_part() < -margin)

    def recommended(self, max_error_factor: float | None = None) -> TradeoffPoint:
        """Pick a point on the trade-off curve (Remark 8.4.3).

        Args:
            max_error_factor: If given, the largest δ (lowest switching frequency) whose factor
                does not exceed it; otherwise the point with the smallest factor.

        Raises:
            SystemDescriptionError: If no trade-off point satisfies the bound.
        """
        if max_error_factor is None:
            return min(self.tradeoff, key=lambda t: t.error_factor)
        ok = [t for t in self.tradeoff if t.error_factor <= max_error_factor]
        if not ok:
            raise SystemDescriptionError(
                f"no DEMP point has an averaging-error factor <= {max_error_factor:g}; the "
                f"smallest is {min(t.error_factor for t in self.tradeoff):g}"
            )
        return max(ok, key=lambda t: t.delta)

    def as_dict(self) -> dict[str, object]:
        """JSON-able summary (regions, trade-off, counts)."""
        return {
            "n_grid": int(self.feasible.size),
            "n_feasible": int(self.feasible.sum()),
            "delta_grid": [float(self.deltas[0]), float(self.deltas[-1]), int(self.deltas.size)],
            "p_grid": [float(self.ps[0]), float(self.ps[-1]), int(self.ps.size)],
            "K": self.K.ravel().tolist(),
            "regions": [r.__dict__ for r in self.regions],
            "tradeoff": [t.__dict__ for t in self.tradeoff],
        }


def _pareto(points: list[TradeoffPoint]) -> list[TradeoffPoint]:
    """Keep points not dominated in (larger δ, smaller error factor)."""
    front: list[TradeoffPoint] = []
    best = np.inf
    for t in sorted(points, key=lambda t: -t.delta):
        if t.error_factor < best:
            front.append(t)
            best = t.error_factor
    return sorted(front, key=lambda t: t.delta)


def search_switching_parameters(
    A: npt.ArrayLike,
    B: npt.ArrayLike,
    C: npt.ArrayLike,
    deltas: npt.ArrayLike | None = None,
    ps: npt.ArrayLike | None = None,
    margin: float = 0.0,
    K: npt.ArrayLike | None = None,
    stabilise: bool = False,
    stabilising_poles: npt.ArrayLike | None = None,
) -> SwitchingSearch:
    """Scan (δ, p) for DEMP systems of the (pre-stabilised) plant (Remarks 8.3.1, 8.4.3).

    Args:
        A: Plant state matrix, shape (n, n).
        B: Plant input column, shape (n, 1).
        C: Plant output row, shape (1, n).
        deltas: Grid of δ [s] (all > 0); default 60 values in [0.05, 3].
        ps: Grid of p (all in (0, 1)); default 0.05, 0.10, …, 0.95.
        margin: Required distance of the DE zeros from the imaginary axis [1/s].
        K: Pre-stabilising gain (1, n), Eq. (8.49); overrides ``stabilise``.
        stabilise: If the plant is not Hurwitz and no K is given, compute K by pole placement
            (Remark 8.4.2; mirrored unstable poles unless ``stabilising_poles``).
        stabilising_poles: Closed-loop poles for the pre-stabilising feedback.

    Returns:
        The :class:`SwitchingSearch`.

    Raises:
        SystemDescriptionError: Non-SISO plant, invalid grid values, an unstable plant without
            stabilisation (or not stabilisable), or no DEMP point in the searched range.
    """
    a, b, c = as_siso_state_space(A, B, C)
    n = a.shape[0]
    d_grid = np.linspace(0.05, 3.0, 60) if deltas is None else np.asarray(deltas, dtype=float)
    p_grid = np.linspace(0.05, 0.95, 19) if ps is None else np.asarray(ps, dtype=float)
    if d_grid.size == 0 or p_grid.size == 0:
        raise SystemDescriptionError("the delta and p grids must be non-empty")
    for dv in d_grid:
        check_switching(dv, 0.5)
    for pv in p_grid:
        check_switching(1.0, pv)
    notes: list[str] = []
    if K is not None:
        k = np.asarray(K, dtype=float).reshape(1, n)
    elif stabilise or stabilising_poles is not None:
        k = pole_placement_gain(a, b, stabilising_poles)
        notes.append(
            "pre-stabilising feedback (Remark 8.4.2): closed-loop poles "
            f"{np.round(np.sort_complex(np.linalg.eigvals(a - b @ k)), 4).tolist()}"
        )
    else:
        k = np.zeros((1, n))
    a_s = a - b @ k
    if not is_hurwitz(a_s):
        if K is None and not stabilise:
            pole_placement_gain(a, b)  # raises if not stabilisable
        raise SystemDescriptionError(
            "the plant is not Hurwitz; pass stabilise=True (CLI --stabilise) or a stabilising K "
            "(Remarks 8.3.3, 8.4.2)"
        )
    max_re = np.full((d_grid.size, p_grid.size), np.nan)
    factor = np.full_like(max_re, np.nan)
    zeros_at: dict[tuple[int, int], list[list[float]]] = {}
    for i, dv in enumerate(d_grid):
        for j, pv in enumerate(p_grid):
            de = _de(a_s, b, c, float(dv), float(pv))
            max_re[i, j] = de.max_zero_real_part()
            if not (math.isfinite(de.gain) and de.gain != 0.0):
                max_re[i, j] = np.nan  # the DE gain underflowed to zero: nothing to track with
            if max_re[i, j] < -margin:
                factor[i, j] = averaging_error_factor(a_s, de.B_bar, c, float(dv)) / abs(de.gain)
                zeros_at[(i, j)] = [[float(z.real), float(z.imag)] for z in de.zeros]
    feasible = max_re < -margin
    if not feasible.any():
        raise SystemDescriptionError(
            f"no DEMP system found for delta in [{d_grid.min():g}, {d_grid.max():g}] and p in "
            f"[{p_grid.min():g}, {p_grid.max():g}] (margin {margin:g}); widen the ranges or "
            "relocate the poles with state feedback (Remark 8.4.2)"
        )
    labels, n_lab = ndimage.label(feasible)
    regions: list[FeasibleRegion] = []
    for lab in range(1, n_lab + 1):
        idx = np.argwhere(labels == lab)
        ii, jj = idx[:, 0], idx[:, 1]
        k_best = int(np.argmin(max_re[ii, jj]))
        regions.append(
            FeasibleRegion(
                size=int(idx.shape[0]),
                delta_range=(float(d_grid[ii].min()), float(d_grid[ii].max())),
                p_range=(float(p_grid[jj].min()), float(p_grid[jj].max())),
                best_margin_point=(float(d_grid[ii[k_best]]), float(p_grid[jj[k_best]])),
                best_margin=float(-max_re[ii[k_best], jj[k_best]]),
            )
        )
    regions.sort(key=lambda r: -r.size)
    per_delta: list[TradeoffPoint] = []
    for i, dv in enumerate(d_grid):
        if feasible[i].any():
            j = int(np.nanargmin(factor[i]))
            per_delta.append(
                TradeoffPoint(
                    float(dv),
                    float(p_grid[j]),
                    float(1.0 / dv),
                    float(factor[i, j]),
                    zeros_at[(i, j)],
                )
            )
    return SwitchingSearch(
        deltas=d_grid,
        ps=p_grid,
        max_zero_real=max_re,
        feasible=feasible,
        error_factor=factor,
        regions=regions,
        tradeoff=_pareto(per_delta),
        K=k,
        notes=notes,
    )


# ``de_input_matrix`` is re-exported for callers that want B̄ without the transfer function.
_ = de_input_matrix
