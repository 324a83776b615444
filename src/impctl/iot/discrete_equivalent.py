"""Discrete Equivalent (DE) of a switched-input linear system, Sec. 8.2.

The plant of Eq. (8.1) driven by the periodic switched input of Eq. (8.2) (value ``M`` during
the first fraction ``p`` of every period ``δ``, zero after) and the DE system of Eq. (8.3)
driven by the constant input ``M`` have identical states at ``t = t0 + jδ`` (Definition 8.2.1)
when ``Ā = A``, ``C̄ = C`` and ``B̄`` is given by Eq. (8.7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla
from scipy import signal

from impctl.errors import SystemDescriptionError
from impctl.iot._validate import (
    ComplexArray,
    FloatArray,
    as_siso_state_space,
    check_switching,
    tf_to_state_space,
)

__all__ = [
    "DiscreteEquivalent",
    "switching_gain",
    "integrated_exponential",
    "de_input_matrix",
    "discrete_equivalent",
    "discrete_equivalent_tf",
    "transfer_function",
]


def switching_gain(lam: npt.ArrayLike, delta: float, p: float) -> ComplexArray:
    """Scalar DE input gain ``h(λ)`` of Eq. (8.17), for real or complex modes.

    ``h(λ) = (e^{λδ} − e^{λ(1−p)δ}) / (e^{λδ} − 1)``, evaluated as
    ``e^{λ(1−p)δ}·expm1(λpδ)/expm1(λδ)``; its removable singularity at ``λ = 0`` has the value
    ``p``.

    Args:
        lam: Mode(s) λ [1/s], any shape.
        delta: Switching period δ [s].
        p: Duty fraction p ∈ (0, 1).

    Returns:
        ``h(λ)`` with the shape of ``lam`` (complex dtype).

    Raises:
        SystemDescriptionError: If δ ≤ 0 or p ∉ (0, 1).
    """
    delta, p = check_switching(delta, p)
    z = np.asarray(lam, dtype=complex) * delta
    small = np.abs(z) < 1e-8
    zs = np.where(small, 1.0, z)
    full = np.exp(zs * (1.0 - p)) * np.expm1(zs * p) / np.expm1(zs)
    series = p + 0.5 * p * (1.0 - p) * z  # Taylor expansion around λ = 0
    return np.where(small, series, full)


def integrated_exponential(A: npt.ArrayLike, t: float) -> tuple[FloatArray, FloatArray]:
    """Return ``(e^{At}, Φ(t))`` with ``Φ(t) = ∫₀ᵗ e^{Aτ} dτ`` (Van Loan block exponential).

    ``Φ(t) = A⁻¹(e^{At} − I)`` when A is invertible (the form used in Eq. (8.4)); the block
    exponential also covers singular A.

    Args:
        A: Square matrix, shape (n, n).
        t: Time [s].

    Returns:
        ``e^{At}`` and ``Φ(t)``, both of shape (n, n).
    """
    a = np.asarray(A, dtype=float)
    n = a.shape[0]
    big = np.zeros((2 * n, 2 * n))
    big[:n, :n] = a
    big[:n, n:] = np.eye(n)
    e = sla.expm(big * t)
    return e[:n, :n], e[:n, n:]


def de_input_matrix(A: npt.ArrayLike, B: npt.ArrayLike, delta: float, p: float) -> FloatArray:
    """Input matrix ``B̄`` of the DE system, Eq. (8.7).

    Computed as ``B̄ = Φ(δ)⁻¹ e^{A(1−p)δ} Φ(pδ) B`` with ``Φ(t) = ∫₀ᵗ e^{Aτ}dτ``, which equals
    ``(e^{Aδ} − I)⁻¹(e^{Aδ} − e^{A(1−p)δ}) B`` of Eq. (8.7) when A is invertible, and stays
    defined for a pole at the origin (then the mode's gain is ``p``, the limit of Eq. (8.17)).

    Args:
        A: State matrix, shape (n, n).
        B: Input matrix, shape (n, 1) (or (n,)).
        delta: Switching period δ [s], > 0.
        p: Duty fraction p ∈ (0, 1).

    Returns:
        ``B̄``, shape (n, 1).

    Raises:
        SystemDescriptionError: If δ ≤ 0, p ∉ (0, 1), B is not a column, or ``λδ = 2πik``
            (k ≠ 0) for an eigenvalue λ of A, which makes ``e^{Aδ} − I`` singular on a mode that
            no constant DE input can reach.
    """
    delta, p = check_switching(delta, p)
    a = np.atleast_2d(np.asarray(A, dtype=float))
    b = np.asarray(B, dtype=float)
    if b.ndim == 1:
        b = b.reshape(-1, 1)
    if b.shape != (a.shape[0], 1):
        raise SystemDescriptionError(
            f"system must be SISO: B has shape {b.shape}; need ({a.shape[0]}, 1)"
        )
    _, phi_full = integrated_exponential(a, delta)
    e_off, _ = integrated_exponential(a, (1.0 - p) * delta)
    _, phi_on = integrated_exponential(a, p * delta)
    rhs = e_off @ phi_on @ b
    eig = np.linalg.eigvals(a)
    resonant = (np.abs(np.expm1(eig * delta)) < 1e-9) & (np.abs(eig * delta) > 1e-6)
    if np.any(resonant):
        raise SystemDescriptionError(
            f"delta = {delta:g} is resonant with a mode of A (eigenvalues {np.round(eig, 4)}): "
            "lambda*delta = 2*pi*i*k makes exp(A*delta) - I singular; choose another delta"
        )
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            out = np.linalg.solve(phi_full, rhs)
    except np.linalg.LinAlgError as exc:
        out = np.full_like(rhs, np.nan)
        cause: Exception | None = exc
    else:
        cause = None
    if not np.all(np.isfinite(out)):
        lam = float(np.max(np.abs(eig))) if eig.size else 0.0
        raise SystemDescriptionError(
            f"switching period delta = {delta:g} s is beyond what the discrete equivalent can be "
            f"computed for (e^(λδ) with |λ| up to {lam:.3g} 1/s is singular or overflows); give "
            f"delta ≤ {700.0 / max(lam, 1e-300):.3g} s"
        ) from cause
    return out


def transfer_function(
    A: npt.ArrayLike, B: npt.ArrayLike, C: npt.ArrayLike, rtol: float = 1e-10
) -> tuple[FloatArray, FloatArray]:
    """Transfer function ``C(sI − A)⁻¹B`` as ``(num, den)``, highest power first.

    The denominator is the monic characteristic polynomial of A (degree n). Leading numerator
    coefficients below ``rtol·max|den|`` are round-off and are dropped (Remark 8.3.2: the DE
    zero polynomial may have a lower degree than the plant's).

    Args:
        A: State matrix, shape (n, n).
        B: Input matrix, shape (n, 1).
        C: Output matrix, shape (1, n).
        rtol: Relative threshold for dropping leading numerator coefficients.

    Returns:
        ``num`` (length ≤ n) and ``den`` (length n + 1).
    """
    num, den = signal.ss2tf(A, B, C, np.zeros((1, 1)))
    num = np.asarray(num[0], dtype=float)
    scale = float(np.max(np.abs(den)))
    k = 0
    while k < num.size - 1 and abs(num[k]) <= rtol * scale:
        k += 1
    return num[k:], np.asarray(den, dtype=float)


@dataclass(frozen=True)
class DiscreteEquivalent:
    """DE system ``(Ā, B̄, C̄) = (A, B̄, C)`` of Eq. (8.7) with its transfer function.

    Attributes:
        A: ``Ā = A``, shape (n, n).
        B_bar: ``B̄`` of Eq. (8.7), shape (n, 1).
        C: ``C̄ = C``, shape (1, n).
        delta: Switching period δ [s].
        p: Duty fraction p.
        num: Numerator of ``Ḡ(s)`` of Eq. (8.12)/(8.18), highest power first.
        den: Monic denominator (characteristic polynomial of A).
        zeros: DE zeros (roots of ``num``), sorted by real then imaginary part.
        poles: Eigenvalues of A (identical for plant and DE).
        gain: Leading numerator coefficient (the high-frequency gain, e.g. −0.17 in Eq. (8.53)).
    """

    A: FloatArray
    B_bar: FloatArray
    C: FloatArray
    delta: float
    p: float
    num: FloatArray
    den: FloatArray
    zeros: ComplexArray
    poles: ComplexArray
    gain: float

    @property
    def minimum_phase(self) -> bool:
        """Whether every DE zero lies in the open left half-plane (Remark 8.3.1)."""
        return bool(np.all(self.zeros.real < 0.0))

    @property
    def relative_degree(self) -> int:
        """Relative degree ρ = n − m of the DE transfer function (Eq. (8.27))."""
        return int(self.den.size - self.num.size)

    def max_zero_real_part(self) -> float:
        """Largest real part of the DE zeros (−inf if there are none)."""
        return float(np.max(self.zeros.real)) if self.zeros.size else float("-inf")


def _sorted(z: npt.ArrayLike) -> ComplexArray:
    arr = np.asarray(z, dtype=complex)
    return arr[np.lexsort((arr.imag, arr.real))]


def discrete_equivalent(
    A: npt.ArrayLike, B: npt.ArrayLike, C: npt.ArrayLike, delta: float, p: float
) -> DiscreteEquivalent:
    """DE system of the plant ``(A, B, C)`` for switching parameters ``(δ, p)``, Eq. (8.7).

    Args:
        A: State matrix, shape (n, n).
        B: Input matrix, shape (n, 1).
        C: Output matrix, shape (1, n).
        delta: Switching period δ [s], > 0.
        p: Duty fraction p ∈ (0, 1).

    Returns:
        The :class:`DiscreteEquivalent`, with its zeros and gain.

    Raises:
        SystemDescriptionError: If the system is not SISO, δ ≤ 0, p ∉ (0, 1), or δ is resonant.
    """
    a, b, c = as_siso_state_space(A, B, C)
    delta, p = check_switching(delta, p)
    with np.errstate(over="ignore", invalid="ignore"):
        b_bar = de_input_matrix(a, b, delta, p)  # refuses a delta that overflows it
    num, den = transfer_function(a, b_bar, c)
    zeros = _sorted(np.roots(num)) if num.size > 1 else np.zeros(0, dtype=complex)
    return DiscreteEquivalent(
        A=a,
        B_bar=b_bar,
        C=c,
        delta=delta,
        p=p,
        num=num,
        den=den,
        zeros=zeros,
        poles=_sorted(np.linalg.eigvals(a)),
        gain=float(num[0]),
    )


def discrete_equivalent_tf(
    num: npt.ArrayLike, den: npt.ArrayLike, delta: float, p: float
) -> DiscreteEquivalent:
    """DE system of a strictly proper SISO transfer function ``num/den`` (Eq. (8.7)).

    The DE transfer function does not depend on the realisation (``B̄ = f(A)B`` for an analytic
    matrix function f), so a controllable canonical realisation is used.

    Args:
        num: Numerator coefficients, highest power first.
        den: Denominator coefficients, highest power first.
        delta: Switching period δ [s], > 0.
        p: Duty fraction p ∈ (0, 1).

    Returns:
        The :class:`DiscreteEquivalent`.

    Raises:
        SystemDescriptionError: Improper or non-SISO transfer function, δ ≤ 0 or p ∉ (0, 1).
    """
    a, b, c = tf_to_state_space(num, den)
    return discrete_equivalent(a, b, c, delta, p)
