"""Input validation shared by the intermittent-output-tracking modules (private)."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from scipy import signal

from impctl.errors import SystemDescriptionError

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]


#: Longest switching period accepted [s] (the seed's are below 2 s; δ enters exponentials).
MAX_DELTA = 1e3


def check_switching(delta: float, p: float) -> tuple[float, float]:
    """Validate the switching parameters of Eq. (8.2).

    Args:
        delta: Switching period δ [s]; must be finite and > 0.
        p: Duty fraction p; must lie in the open interval (0, 1).

    Returns:
        ``(delta, p)`` as floats.

    Raises:
        SystemDescriptionError: If δ ≤ 0 (or not finite) or p ∉ (0, 1).
    """
    delta = float(delta)
    p = float(p)
    if not math.isfinite(delta) or not 0.0 < delta <= MAX_DELTA:
        raise SystemDescriptionError(
            f"switching period delta = {delta:g} is invalid; it must be a finite number in "
            f"(0, {MAX_DELTA:g}] s"
        )
    if not math.isfinite(p) or not 0.0 < p < 1.0:
        raise SystemDescriptionError(
            f"duty fraction p = {p:g} is invalid; it must lie in the open interval (0, 1)"
        )
    return delta, p


def as_siso_state_space(
    A: npt.ArrayLike, B: npt.ArrayLike, C: npt.ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return ``(A, B, C)`` of Eq. (8.1) as float arrays of shapes (n, n), (n, 1), (1, n).

    Raises:
        SystemDescriptionError: If the shapes are inconsistent, the system is not SISO or an
            entry is NaN or infinite.
    """
    a = np.atleast_2d(np.asarray(A, dtype=float))
    b = np.asarray(B, dtype=float)
    c = np.asarray(C, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] == 0:
        raise SystemDescriptionError(f"A must be a non-empty square matrix; got shape {a.shape}")
    n = a.shape[0]
    if b.ndim == 1:
        b = b.reshape(-1, 1)
    if c.ndim == 1:
        c = c.reshape(1, -1)
    if b.shape != (n, 1):
        raise SystemDescriptionError(f"system must be SISO: B has shape {b.shape}; need ({n}, 1)")
    if c.shape != (1, n):
        raise SystemDescriptionError(f"system must be SISO: C has shape {c.shape}; need (1, {n})")
    for name, m in (("A", a), ("B", b), ("C", c)):
        if not np.all(np.isfinite(m)):
            raise SystemDescriptionError(f"{name} contains NaN or infinity; entries must be finite")
    return a, b, c


def as_siso_transfer_function(
    num: npt.ArrayLike, den: npt.ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Return a strictly proper SISO transfer function with monic denominator.

    Args:
        num: Numerator coefficients, highest power first.
        den: Denominator coefficients, highest power first.

    Returns:
        ``(num, den)`` with leading zeros removed and ``den[0] == 1``.

    Raises:
        SystemDescriptionError: If either polynomial is not one-dimensional (not SISO), the
            denominator is zero, the numerator is zero, or deg num ≥ deg den (not strictly
            proper).
    """
    n_arr = np.asarray(num, dtype=float)
    d_arr = np.asarray(den, dtype=float)
    if n_arr.ndim == 2 and n_arr.shape[0] == 1:
        n_arr = n_arr[0]
    if n_arr.ndim != 1 or d_arr.ndim != 1:
        raise SystemDescriptionError(
            "transfer function must be SISO: num and den must be 1-D coefficient lists; "
            f"got shapes {n_arr.shape} and {d_arr.shape}"
        )
    if not (np.all(np.isfinite(n_arr)) and np.all(np.isfinite(d_arr))):
        raise SystemDescriptionError("transfer function coefficients must be finite numbers")
    n_arr = np.trim_zeros(n_arr, "f")
    d_arr = np.trim_zeros(d_arr, "f")
    if d_arr.size == 0:
        raise SystemDescriptionError("denominator is zero; give its coefficients, highest first")
    if n_arr.size == 0:
        raise SystemDescriptionError("numerator is zero; the system has no input-output path")
    if n_arr.size >= d_arr.size:
        raise SystemDescriptionError(
            "transfer function must be strictly proper (deg num < deg den); "
            f"got deg num = {n_arr.size - 1}, deg den = {d_arr.size - 1}"
        )
    lead = d_arr[0]
    return n_arr / lead, d_arr / lead


def tf_to_state_space(
    num: npt.ArrayLike, den: npt.ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Controllable canonical realisation ``(A, B, C)`` of a strictly proper SISO transfer function.

    Raises:
        SystemDescriptionError: See :func:`as_siso_transfer_function`.
    """
    n_arr, d_arr = as_siso_transfer_function(num, den)
    a, b, c, _ = signal.tf2ss(n_arr, d_arr)
    return as_siso_state_space(a, b, c)
