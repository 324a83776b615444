"""Zero shift of the DE system, Sec. 8.3.

* distinct poles: residues ``c_i`` (Eq. (8.13)), gains ``h_i`` (Eq. (8.17)) and the DE zero
  polynomial ``Z̄(s)`` of Eqs. (8.19)–(8.21);
* second-order systems: the sufficient conditions of Theorem 8.3.1 (with Lemma 8.3.1);
* repeated poles (Sec. 8.3.3): the seed gives no closed form; here the Jordan-chain
  generalisation of Eq. (8.18) — for a pole λ of multiplicity m with partial-fraction
  coefficients ``c_1 … c_m`` of ``1/(s−λ)^k`` the DE coefficients are
  ``c̄_k = Σ_{l=0}^{m−k} h^{(l)}(λ)/l! · c_{k+l}`` (``h(J)`` of a Jordan block is the upper
  triangular Toeplitz matrix of the Taylor coefficients of h).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import signal

from impctl.errors import SystemDescriptionError
from impctl.iot._validate import (
    ComplexArray,
    FloatArray,
    as_siso_transfer_function,
    check_switching,
)
from impctl.iot.discrete_equivalent import switching_gain

__all__ = [
    "distinct_pole_residues",
    "de_zero_polynomial",
    "de_zero_polynomial_expanded",
    "SecondOrderConditions",
    "second_order_conditions",
    "switching_gain_taylor",
    "de_transfer_function_repeated",
]


def distinct_pole_residues(
    num: npt.ArrayLike, den: npt.ArrayLike
) -> tuple[ComplexArray, ComplexArray]:
    """Poles ``λ_i`` and residues ``c_i`` of the partial-fraction expansion of Eq. (8.13).

    ``c_i = N(λ_i)/D'(λ_i)`` for the strictly proper ``N/D`` with distinct poles.

    Args:
        num: Numerator coefficients, highest power first.
        den: Denominator coefficients, highest power first.

    Returns:
        ``(poles, residues)``, complex arrays of length n.

    Raises:
        SystemDescriptionError: If the transfer function is improper/non-SISO or has repeated
            poles (use :func:`de_transfer_function_repeated`).
    """
    n_arr, d_arr = as_siso_transfer_function(num, den)
    poles = np.roots(d_arr).astype(complex)
    gaps = np.abs(poles[:, None] - poles[None, :])
    np.fill_diagonal(gaps, np.inf)
    if poles.size > 1 and np.min(gaps) < 1e-6 * max(1.0, float(np.max(np.abs(poles)))):
        raise SystemDescriptionError(
            "Eqs. (8.19)-(8.21) need distinct poles; this system has repeated poles "
            "(use de_transfer_function_repeated, Sec. 8.3.3)"
        )
    residues = np.polyval(n_arr, poles) / np.polyval(np.polyder(d_arr), poles)
    return poles, np.asarray(residues, dtype=np.complex128)


def de_zero_polynomial(
    poles: npt.ArrayLike, residues: npt.ArrayLike, delta: float, p: float
) -> ComplexArray:
    """DE zero polynomial ``Z̄(s)`` of Eq. (8.19), coefficients ``b̄_1 … b̄_n`` (highest first).

    ``Z̄(s) = Σ_i c_i h_i Π_{j≠i}(s − λ_j)``, built by polynomial products.

    Args:
        poles: Distinct poles ``λ_i``, length n.
        residues: Residues ``c_i`` of Eq. (8.13), length n.
        delta: Switching period δ [s].
        p: Duty fraction p ∈ (0, 1).

    Returns:
        The n coefficients ``b̄_1 … b̄_n`` of Eq. (8.20) (complex; real for real systems).
    """
    lam = np.asarray(poles, dtype=complex)
    c = np.asarray(residues, dtype=complex)
    h = switching_gain(lam, delta, p)
    out = np.zeros(lam.size, dtype=complex)
    for i in range(lam.size):
        others = np.delete(lam, i)
        out += c[i] * h[i] * np.poly(others) if others.size else c[i] * h[i]
    return out


def de_zero_polynomial_expanded(
    poles: npt.ArrayLike, residues: npt.ArrayLike, delta: float, p: float
) -> ComplexArray:
    """Coefficients ``b̄_m`` of Eq. (8.21), by the explicit elementary symmetric sums.

    ``b̄_1 = Σ c_i h_i``; ``b̄_m = (−1)^{m−1} Σ_i (Σ_{j_1<…<j_{m−1}, j_k≠i} λ_{j_1}⋯λ_{j_{m−1}})
    c_i h_i``.

    Args:
        poles: Distinct poles ``λ_i``, length n.
        residues: Residues ``c_i``, length n.
        delta: Switching period δ [s].
        p: Duty fraction p ∈ (0, 1).

    Returns:
        ``[b̄_1, …, b̄_n]`` (Eq. (8.20)).
    """
    lam = np.asarray(poles, dtype=complex)
    c = np.asarray(residues, dtype=complex)
    h = switching_gain(lam, delta, p)
    n = lam.size
    b = np.zeros(n, dtype=complex)
    for m in range(1, n + 1):
        total = 0.0 + 0.0j
        for i in range(n):
            others = [lam[j] for j in range(n) if j != i]
            sym = (
                sum(
                    (np.prod(comb) for comb in itertools.combinations(others, m - 1)),
                    start=0.0 + 0.0j,
                )
                if m > 1
                else 1.0
            )
            total += sym * c[i] * h[i]
        b[m - 1] = (-1) ** (m - 1) * total
    return b


@dataclass(frozen=True)
class SecondOrderConditions:
    """The sufficient conditions of Theorem 8.3.1 for a second-order system, Eq. (8.22).

    Attributes:
        h1: ``h(λ_1)`` of Eq. (8.17) for the slower pole λ_1 (λ_2 < λ_1 < 0).
        h2: ``h(λ_2)``; Lemma 8.3.1 says ``h2 < h1``.
        b1_bar: ``b̄_1`` of Eq. (8.24).
        b2_bar: ``b̄_2`` of Eq. (8.24).
        a: Condition (a): ``c1·c2 > 0``.
        b: Condition (b): ``c1·c2 < 0`` and ``|c1| ≥ |c2|``.
        c: Condition (c): ``c1·c2 < 0``, ``|c1| ≤ |c2|`` and ``c1·b̄1 > 0``.
        de_minimum_phase: Whether the DE zero ``−b̄2/b̄1`` is in the open LHP (direct check).
    """

    h1: float
    h2: float
    b1_bar: float
    b2_bar: float
    a: bool
    b: bool
    c: bool
    de_minimum_phase: bool

    @property
    def sufficient(self) -> bool:
        """Whether any of the conditions (a), (b), (c) of Theorem 8.3.1 holds."""
        return self.a or self.b or self.c


def second_order_conditions(
    lambda1: float, lambda2: float, c1: float, c2: float, delta: float, p: float
) -> SecondOrderConditions:
    """Evaluate Theorem 8.3.1 for ``(b1 s + b2)/((s−λ1)(s−λ2)) = c1/(s−λ1) + c2/(s−λ2)``.

    Args:
        lambda1: Slower real pole λ_1 < 0 [1/s].
        lambda2: Faster real pole λ_2 < λ_1 [1/s].
        c1: Residue at λ_1.
        c2: Residue at λ_2.
        delta: Switching period δ [s].
        p: Duty fraction p ∈ (0, 1).

    Returns:
        The :class:`SecondOrderConditions`.

    Raises:
        SystemDescriptionError: If not ``λ2 < λ1 < 0``, δ ≤ 0 or p ∉ (0, 1).
    """
    delta, p = check_switching(delta, p)
    if not lambda2 < lambda1 < 0.0:
        raise SystemDescriptionError(
            f"Theorem 8.3.1 needs real poles lambda2 < lambda1 < 0; got lambda1 = {lambda1:g}, "
            f"lambda2 = {lambda2:g}"
        )
    h1, h2 = (float(v.real) for v in switching_gain([lambda1, lambda2], delta, p))
    b1 = c1 * h1 + c2 * h2  # Eq. (8.24)
    b2 = -(c1 * h1 * lambda2 + c2 * h2 * lambda1)
    mp = b1 != 0.0 and -b2 / b1 < 0.0
    return SecondOrderConditions(
        h1=h1,
        h2=h2,
        b1_bar=b1,
        b2_bar=b2,
        a=c1 * c2 > 0.0,
        b=c1 * c2 < 0.0 and abs(c1) >= abs(c2),
        c=c1 * c2 < 0.0 and abs(c1) <= abs(c2) and c1 * b1 > 0.0,
        de_minimum_phase=bool(mp),
    )


def switching_gain_taylor(
    lam: complex, delta: float, p: float, order: int, n_points: int = 64
) -> ComplexArray:
    """Taylor coefficients ``h^{(l)}(λ)/l!``, l = 0 … order, of the gain of Eq. (8.17).

    Computed by the Cauchy integral on a circle around λ (trapezoidal rule, exponentially
    accurate); the radius stays clear of the poles ``2πik/δ`` of h.

    Args:
        lam: Mode λ [1/s].
        delta: Switching period δ [s].
        p: Duty fraction p ∈ (0, 1).
        order: Highest derivative order.
        n_points: Quadrature points on the circle.

    Returns:
        Complex array of length ``order + 1``.
    """
    delta, p = check_switching(delta, p)
    radius = 0.25 * np.pi / delta
    theta = 2.0 * np.pi * np.arange(n_points) / n_points
    w = radius * np.exp(1j * theta)
    hv = switching_gain(lam + w, delta, p)
    return np.array([np.mean(hv * w ** (-k)) for k in range(order + 1)])


def de_transfer_function_repeated(
    num: npt.ArrayLike, den: npt.ArrayLike, delta: float, p: float
) -> tuple[FloatArray, FloatArray]:
    """DE transfer function of a system with repeated poles (Sec. 8.3.3), via Jordan chains.

    Expands ``num/den`` in partial fractions ``Σ_λ Σ_k c_{λ,k}/(s−λ)^k`` (scipy ``residue``),
    maps the coefficients by ``c̄_k = Σ_l h^{(l)}(λ)/l!·c_{k+l}`` and recombines. Reduces to
    Eq. (8.18) for simple poles.

    Args:
        num: Numerator coefficients, highest power first.
        den: Denominator coefficients, highest power first.
        delta: Switching period δ [s].
        p: Duty fraction p ∈ (0, 1).

    Returns:
        ``(num_bar, den)``, real coefficient arrays (den monic).

    Raises:
        SystemDescriptionError: Improper/non-SISO system, δ ≤ 0 or p ∉ (0, 1).
    """
    n_arr, d_arr = as_siso_transfer_function(num, den)
    delta, p = check_switching(delta, p)
    r, poles, _ = signal.residue(n_arr, d_arr, tol=1e-4)
    # group the (pole, order) entries: scipy lists repeated poles consecutively, orders 1..m
    groups: list[tuple[complex, list[complex]]] = []
    for res, pole in zip(r, poles):
        if groups and abs(groups[-1][0] - pole) < 1e-6 * max(1.0, abs(pole)):
            groups[-1][1].append(res)
        else:
            groups.append((complex(pole), [complex(res)]))
    new_r: list[complex] = []
    new_p: list[complex] = []
    for pole, coeffs in groups:
        m = len(coeffs)
        taylor = switching_gain_taylor(pole, delta, p, m - 1)
        for k in range(m):
            new_r.append(sum(taylor[l] * coeffs[k + l] for l in range(m - k)))
            new_p.append(pole)
    b_bar, a_bar = signal.invres(new_r, new_p, [], tol=1e-4)
    b_bar = np.real_if_close(b_bar, tol=1e6).real
    a_bar = np.real_if_close(a_bar, tol=1e6).real
    return np.asarray(b_bar, dtype=float), np.asarray(a_bar, dtype=float)
