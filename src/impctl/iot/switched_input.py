"""The periodic switched input of Eq. (8.2) and exact responses of linear systems to it.

Between switching instants the input is constant, so the response is propagated exactly with
``x(t+τ) = e^{Aτ}x(t) + Φ(τ)Bu`` (Eq. (8.4)); no ODE solver is involved.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from impctl.iot._validate import FloatArray, as_siso_state_space, check_switching
from impctl.iot.discrete_equivalent import integrated_exponential

__all__ = ["switched_input", "PiecewiseResponse", "piecewise_constant_response"]


def switched_input(
    t: npt.ArrayLike, delta: float, p: float, amplitude: float = 1.0, t0: float = 0.0
) -> FloatArray:
    """Value of the switched input of Eq. (8.2): ``M`` on ``[(j−1)δ, (j−1+p)δ)``, else 0.

    Args:
        t: Time(s) [s].
        delta: Switching period δ [s].
        p: Duty fraction p ∈ (0, 1).
        amplitude: ``M``.
        t0: Start time t₀ [s].

    Returns:
        Input values with the shape of ``t``.
    """
    delta, p = check_switching(delta, p)
    phase = np.mod(np.asarray(t, dtype=float) - t0, delta) / delta
    return np.where(phase < p, float(amplitude), 0.0)


@dataclass(frozen=True)
class PiecewiseResponse:
    """Sampled response of ``ẋ = Ax + Bu`` to a piecewise-constant input.

    Attributes:
        t: Sample times [s], shape (N,).
        x: States, shape (N, n).
        u: Input on the segment that starts at each sample, shape (N,).
    """

    t: FloatArray
    x: FloatArray
    u: FloatArray


def piecewise_constant_response(
    A: npt.ArrayLike,
    B: npt.ArrayLike,
    x0: npt.ArrayLike,
    breaks: npt.ArrayLike,
    values: npt.ArrayLike,
    samples_per_segment: int = 10,
) -> PiecewiseResponse:
    """Exact response to an input equal to ``values[k]`` on ``[breaks[k], breaks[k+1])``.

    Args:
        A: State matrix, shape (n, n).
        B: Input column, shape (n, 1).
        x0: State at ``breaks[0]``, shape (n,).
        breaks: Increasing segment boundaries [s], shape (K+1,).
        values: Input on each segment, shape (K,).
        samples_per_segment: Samples per segment (≥ 1); every break is a sample.

    Returns:
        The :class:`PiecewiseResponse`, sampled at the breaks and inside each segment.
    """
    a, b, _ = as_siso_state_space(A, B, np.zeros((1, np.asarray(A).shape[0])))
    brk = np.asarray(breaks, dtype=float)
    vals = np.asarray(values, dtype=float)
    x = np.asarray(x0, dtype=float).reshape(-1).copy()
    ts: list[float] = []
    xs: list[FloatArray] = []
    us: list[float] = []
    cache: dict[float, tuple[FloatArray, FloatArray]] = {}
    for k in range(vals.size):
        h = (brk[k + 1] - brk[k]) / samples_per_segment
        key = round(h, 15)
        if key not in cache:
            e, phi = integrated_exponential(a, h)
            cache[key] = (e, (phi @ b).ravel())
        e, g = cache[key]
        for i in range(samples_per_segment):
            ts.append(brk[k] + i * h)
            xs.append(x.copy())
            us.append(float(vals[k]))
            x = e @ x + g * vals[k]
    ts.append(float(brk[-1]))
    xs.append(x.copy())
    us.append(float(vals[-1]) if vals.size else 0.0)
    return PiecewiseResponse(np.asarray(ts), np.asarray(xs), np.asarray(us))
