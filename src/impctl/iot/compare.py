"""Comparison with zero-order-hold sampling (Åström, Hagander & Sternby 1984, ref. [142]).

The ZOH discretisation of ``(A, B, C)`` with period δ (scipy ``cont2discrete``) has zeros in
the z-plane: the images ``≈ e^{z_i δ}`` of the continuous zeros plus ``ρ − 1`` sampling zeros
that tend, as δ → 0, to the roots of the Euler–Fröbenius polynomial ``B_ρ(z)``; for ρ ≥ 3 one
of them lies outside the unit circle, so the sampled system is non-minimum phase (Sec. 8.1,
after Table 8.1). The DE system of Eq. (8.7) is a continuous-time system; it is minimum phase
when its zeros are in the open LHP.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla
from scipy import signal

from impctl.iot._validate import ComplexArray, as_siso_state_space, check_switching
from impctl.iot.discrete_equivalent import discrete_equivalent

__all__ = ["ZohComparison", "euler_frobenius_zeros", "zoh_zeros", "compare_zoh_de"]


def _sorted(z: npt.ArrayLike) -> ComplexArray:
    arr = np.asarray(z, dtype=complex)
    return arr[np.lexsort((arr.imag, arr.real))]


def euler_frobenius_zeros(rho: int) -> ComplexArray:
    """Limiting sampling zeros for relative degree ρ: roots of ``B_ρ(z)`` (ref. [142]).

    ``B_ρ(z) = Σ_{k=0}^{ρ−1} b_k z^{ρ−1−k}``, ``b_k = Σ_{l=0}^{k} (−1)^l C(ρ+1, l)(k+1−l)^ρ``
    (Eulerian numbers): ρ = 2 → −1; ρ = 3 → −2 ± √3.
    """
    if rho < 2:
        return np.zeros(0, dtype=complex)
    coeffs = [
        sum((-1) ** l * math.comb(rho + 1, l) * (k + 1 - l) ** rho for l in range(k + 1))
        for k in range(rho)
    ]
    return _sorted(np.roots(coeffs))


def zoh_zeros(A: npt.ArrayLike, B: npt.ArrayLike, C: npt.ArrayLike, delta: float) -> ComplexArray:
    """z-plane zeros of the ZOH discretisation (``cont2discrete(..., method="zoh")``).

    Args:
        A: State matrix, shape (n, n).
        B: Input column, shape (n, 1).
        C: Output row, shape (1, n).
        delta: Sampling period δ [s].

    Returns:
        The zeros, sorted by real then imaginary part.
    """
    a, b, c = as_siso_state_space(A, B, C)
    check_switching(delta, 0.5)
    ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, np.zeros((1, 1))), delta, method="zoh")
    # invariant zeros: finite generalised eigenvalues of the Rosenbrock pencil (scale-free,
    # unlike the numerator of ss2tf whose coefficients are O(δ^ρ))
    n = ad.shape[0]
    pencil = np.block([[ad, bd], [cd, dd]])
    mass = np.zeros((n + 1, n + 1))
    mass[:n, :n] = np.eye(n)
    ev = sla.eigvals(pencil, mass)
    ev = ev[np.isfinite(ev) & (np.abs(ev) < 1e12)]
    return _sorted(ev)


@dataclass(frozen=True)
class ZohComparison:
    """ZOH sampling zeros next to the DE zeros for one (δ, p).

    Attributes:
        zoh_zeros: z-plane zeros of the ZOH model.
        zoh_minimum_phase: All ZOH zeros strictly inside the unit circle.
        de_zeros: s-plane zeros of the DE system (Eq. (8.7)).
        de_minimum_phase: All DE zeros in the open LHP.
        limiting_zeros: Euler–Fröbenius zeros for the plant's relative degree.
    """

    zoh_zeros: ComplexArray
    zoh_minimum_phase: bool
    de_zeros: ComplexArray
    de_minimum_phase: bool
    limiting_zeros: ComplexArray

    def as_dict(self) -> dict[str, object]:
        """JSON-able form (complex numbers as ``[re, im]``)."""

        def pairs(z: ComplexArray) -> list[list[float]]:
            return [[float(v.real), float(v.imag)] for v in z]

        return {
            "zoh_zeros": pairs(self.zoh_zeros),
            "zoh_zeros_abs": [float(abs(v)) for v in self.zoh_zeros],
            "zoh_minimum_phase": self.zoh_minimum_phase,
            "de_zeros": pairs(self.de_zeros),
            "de_minimum_phase": self.de_minimum_phase,
            "limiting_zeros": pairs(self.limiting_zeros),
        }


def compare_zoh_de(
    A: npt.ArrayLike, B: npt.ArrayLike, C: npt.ArrayLike, delta: float, p: float
) -> ZohComparison:
    """ZOH zeros (period δ) and DE zeros (δ, p) of the same plant.

    Raises:
        SystemDescriptionError: Non-SISO plant, δ ≤ 0 or p ∉ (0, 1).
    """
    a, b, c = as_siso_state_space(A, B, C)
    zz = zoh_zeros(a, b, c, delta)
    de = discrete_equivalent(a, b, c, delta, p)
    return ZohComparison(
        zoh_zeros=zz,
        zoh_minimum_phase=bool(np.all(np.abs(zz) < 1.0)),
        de_zeros=de.zeros,
        de_minimum_phase=de.minimum_phase,
        limiting_zeros=euler_frobenius_zeros(de.den.size - 1 - _num_degree(a, b, c)),
    )


def _num_degree(
    a: npt.NDArray[np.float64], b: npt.NDArray[np.float64], c: npt.NDArray[np.float64]
) -> int:
    """Degree of the plant's numerator (n − ρ), from the Markov parameters C A^k B."""
    n = a.shape[0]
    v = b.ravel()
    scale = max(1.0, float(np.linalg.norm(a, 2))) ** np.arange(n)
    for k in range(n):
        if abs(float(c.ravel() @ v)) > 1e-10 * scale[k] * np.linalg.norm(c) * np.linalg.norm(b):
            return n - 1 - k
        v = a @ v
    return 0
