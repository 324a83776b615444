"""Angle wrapping: the one function that maps an angle to its representative in [−π, π).

Every difference of angles in impctl (a fall direction's miss ψ_E − ψ*, a state error from an
equilibrium, the gait's condition residuals) is wrapped here, so all of them share one
interval.
"""

from __future__ import annotations

import math
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["wrap_angle"]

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
