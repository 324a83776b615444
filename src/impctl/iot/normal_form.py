"""Normal form of a minimum-phase SISO system, Eqs. (8.25)–(8.29) and (8.35).

``D(s) = Q(s)N(s) + R(s)`` (Eq. (8.26)); ``ζ̄ = [ȳ, ẏ̄, …, ȳ^{(ρ−1)}]`` is a chain of
integrators driven by ``γᵀζ̄ − β₁C₀η̄ + β₁ū`` and the internal state η̄ obeys
``η̄' = A₀η̄ + B₀C_cζ̄`` with ``(A₀, B₀, C₀)`` a realisation of ``R(s)/N(s)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from impctl.errors import SystemDescriptionError
from impctl.iot._validate import FloatArray, as_siso_state_space, as_siso_transfer_function

__all__ = ["NormalForm", "normal_form", "normal_form_transform"]


@dataclass(frozen=True)
class NormalForm:
    """State-space matrices of Eqs. (8.28), (8.29) and (8.35).

    Attributes:
        beta1: Leading numerator coefficient β₁ ≠ 0 of Eq. (8.25).
        rho: Relative degree ρ = n − m.
        q: Quotient coefficients ``[1/β₁, q₁, …, q_ρ]`` of Eq. (8.27).
        A0: Zero-dynamics matrix, shape (m, m); its eigenvalues are the zeros.
        B0: Shape (m, 1).
        C0: Shape (1, m).
        Ac: Integrator chain, shape (ρ, ρ).
        Bc: Shape (ρ, 1).
        Cc: Shape (1, ρ).
        gamma: ``γᵀ = −β₁[q_ρ, …, q₁]``, shape (1, ρ).
        A: ``Ā`` of Eq. (8.35), shape (n, n), state ``[η̄, ζ̄]``.
        B: ``B̄`` of Eq. (8.35), shape (n, 1).
        C: ``C̄`` of Eq. (8.35), shape (1, n).
    """

    beta1: float
    rho: int
    q: FloatArray
    A0: FloatArray
    B0: FloatArray
    C0: FloatArray
    Ac: FloatArray
    Bc: FloatArray
    Cc: FloatArray
    gamma: FloatArray
    A: FloatArray
    B: FloatArray
    C: FloatArray

    @property
    def m(self) -> int:
        """Dimension of the internal state η̄ (number of zeros)."""
        return int(self.A0.shape[0])


def normal_form(num: npt.ArrayLike, den: npt.ArrayLike) -> NormalForm:
    """Normal form of ``N(s)/D(s)`` (Eq. (8.25)) following Eqs. (8.26)–(8.29), (8.35).

    Args:
        num: ``N(s)`` coefficients, highest power first (``β₁`` first).
        den: ``D(s)`` coefficients, highest power first.

    Returns:
        The :class:`NormalForm`.

    Raises:
        SystemDescriptionError: If the transfer function is improper or not SISO.
    """
    n_arr, d_arr = as_siso_transfer_function(num, den)
    beta1 = float(n_arr[0])
    n = d_arr.size - 1
    m = n_arr.size - 1
    rho = n - m
    q, r = np.polydiv(d_arr, n_arr)  # Eq. (8.26): D = Q N + R
    r = np.atleast_1d(r)
    q = np.asarray(q, dtype=float)
    ac = np.eye(rho, k=1)
    bc = np.zeros((rho, 1))
    bc[-1, 0] = 1.0
    cc = np.zeros((1, rho))
    cc[0, 0] = 1.0
    gamma = (-beta1 * q[1:][::-1]).reshape(1, rho)  # Eq. (8.29)
    # (A0, B0, C0): controllable canonical realisation of R/N, N normalised to be monic
    a0 = np.zeros((m, m))
    b0 = np.zeros((m, 1))
    c0 = np.zeros((1, m))
    if m > 0:
        nn = n_arr / beta1
        rr = np.zeros(m)
        r_trim = r[-m:] if r.size >= m else np.concatenate([np.zeros(m - r.size), r])
        rr[:] = r_trim / beta1
        a0[0, :] = -nn[1:]
        a0[1:, :-1] = np.eye(m - 1)
        b0[0, 0] = 1.0
        c0[0, :] = rr
    a_bar = np.block([[a0, b0 @ cc], [-beta1 * bc @ c0, ac + bc @ gamma]])  # Eq. (8.35)
    b_bar = np.vstack([np.zeros((m, 1)), beta1 * bc])
    c_bar = np.hstack([np.zeros((1, m)), cc])
    return NormalForm(
        beta1=beta1,
        rho=rho,
        q=np.asarray(q, dtype=np.float64),
        A0=a0,
        B0=b0,
        C0=c0,
        Ac=ac,
        Bc=bc,
        Cc=cc,
        gamma=np.asarray(gamma, dtype=np.float64),
        A=a_bar,
        B=b_bar,
        C=c_bar,
    )


def _ctrb(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.hstack([np.linalg.matrix_power(a, k) @ b for k in range(a.shape[0])])


def normal_form_transform(
    A: npt.ArrayLike, B: npt.ArrayLike, C: npt.ArrayLike, nf: NormalForm
) -> FloatArray:
    """Similarity T with ``x_nf = T x`` from a realisation ``(A, B, C)`` to the normal form.

    ``T = 𝒞_nf 𝒞⁻¹`` (controllability matrices); both realisations must be minimal.

    Args:
        A: State matrix, shape (n, n).
        B: Input column, shape (n, 1).
        C: Output row, shape (1, n).
        nf: Normal form of the same transfer function.

    Returns:
        T, shape (n, n).

    Raises:
        SystemDescriptionError: If ``(A, B)`` is not controllable or the realisations do not
            describe the same transfer function (e.g. a pole-zero cancellation).
    """
    a, b, c = as_siso_state_space(A, B, C)
    ctrb = _ctrb(a, b)
    if np.linalg.cond(ctrb) > 1e12:
        raise SystemDescriptionError(
            "the DE system is not controllable (pole-zero cancellation); the normal-form "
            "controller needs a minimal DE realisation"
        )
    t = _ctrb(nf.A, nf.B) @ np.linalg.inv(ctrb)
    scale = max(1.0, float(np.max(np.abs(nf.A))))
    if np.max(np.abs(t @ a - nf.A @ t)) > 1e-6 * scale * max(
        1.0, float(np.max(np.abs(t)))
    ) or np.max(np.abs(c - nf.C @ t)) > 1e-6 * max(1.0, float(np.max(np.abs(c)))):
        raise SystemDescriptionError(
            "the realisation and the normal form differ (non-minimal DE system); "
            "cancel common pole-zero factors first"
        )
    return np.asarray(t, dtype=float)
