"""Angle wrapping: the one function that maps an angle to its representative in [−π, π).

Every difference of angles in impctl (a fall direction's miss ψ_E − ψ*, a state error from an
equilibrium, the gait's condition residuals) is wrapped here, so all of them share one
interval. An angle that must stay near π rather than near 0 (the swing links of the biped
after a leg interchange) is wrapped to [0, 2π) by :func:`wrap_angle_positive`; a sampled
angle is unwrapped next to the previous sample by :func:`unwrap_near`.
"""

from __future__ import annotations

import math
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["wrap_angle", "wrap_angle_positive", "unwrap_near"]

FloatArray = NDArray[np.float64]

_TWO_PI = 2.0 * math.pi


@overload
def wrap_angle(x: float) -> float: ...


@overload
def wrap_angle(x: ArrayLike) -> float | FloatArray: ...


def wrap_angle(x: ArrayLike) -> float | FloatArray:
    """Wrap an angle, or each of an array's, to [−π, π): ``(x + π) mod 2π − π``.

    The interval is half-open on the right: π itself maps to −π. The result differs from
    ``x`` by a multiple of 2π (up to rounding of ``x + π``).

    Args:
        x: An angle [rad], or an array of them.

    Returns:
        A float for a scalar (a Python or NumPy number, or a 0-d array), else an array of
        ``x``'s shape.
    """
    if isinstance(x, float | int):  # the hot path: Python floats and NumPy float64 scalars
        return float((float(x) + math.pi) % _TWO_PI - math.pi)
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        return float((float(a) + math.pi) % _TWO_PI - math.pi)
    return np.asarray((a + math.pi) % _TWO_PI - math.pi, dtype=np.float64)


def wrap_angle_positive(x: ArrayLike) -> FloatArray:
    """Wrap each angle of an array to [0, 2π): ``x mod 2π``.

    For angles that live near π (where :func:`wrap_angle` would cut them in two). The
    interval is half-open on the right: 2π itself maps to 0, and so does a negative angle
    too small for ``x + 2π`` to differ from 2π in floating point.

    Args:
        x: Angles [rad].

    Returns:
        An array of ``x``'s shape.
    """
    w = np.mod(np.asarray(x, dtype=float), _TWO_PI)
    return np.asarray(np.where(w < _TWO_PI, w, 0.0), dtype=np.float64)


def unwrap_near(x: ArrayLike, reference: ArrayLike) -> FloatArray:
    """Move each angle by the multiple of 2π that brings it nearest ``reference``.

    ``x − 2π·round((x − reference) / 2π)``: the result lies in [reference − π, reference + π]
    (a difference of exactly ±π, a tie, rounds to the even multiple). This is how a sampled
    revolute coordinate is made continuous between samples (a sensor that reports angles in
    [−π, π) jumps by 2π when the link passes ±π).

    Args:
        x: Angles [rad].
        reference: The angles to stay near (e.g. the previous sample), broadcast against ``x``.

    Returns:
        An array of the broadcast shape.
    """
    a = np.asarray(x, dtype=float)
    return np.asarray(a - _TWO_PI * np.round((a - np.asarray(reference, float)) / _TWO_PI))
