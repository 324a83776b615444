"""Pre-stabilising state feedback, Remarks 8.3.3 and 8.4.2.

An unstable (or badly placed) plant is first closed with ``u = −Kx + v`` so that ``A − BK`` is
Hurwitz; the switching parameters are then searched for ``(A − BK, B, C)`` and the switched
input ``v`` follows Eq. (8.49).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla

from impctl.errors import SystemDescriptionError
from impctl.iot._validate import FloatArray, as_siso_state_space

__all__ = ["is_hurwitz", "is_stabilisable", "mirrored_poles", "pole_placement_gain"]


def is_hurwitz(A: npt.ArrayLike) -> bool:
    """Whether every eigenvalue of A has a negative real part."""
    return bool(np.all(np.linalg.eigvals(np.asarray(A, dtype=float)).real < 0.0))


def is_stabilisable(A: npt.ArrayLike, B: npt.ArrayLike, tol: float = 1e-9) -> bool:
    """PBH test: ``rank[λI − A, B] = n`` for every eigenvalue λ with Re λ ≥ 0."""
    a = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float).reshape(a.shape[0], -1)
    n = a.shape[0]
    for lam in np.linalg.eigvals(a):
        if lam.real >= 0.0:
            m = np.hstack([lam * np.eye(n) - a, b])
            s = np.linalg.svd(m, compute_uv=False)
            if s[-1] <= tol * max(1.0, s[0]):
                return False
    return True


def mirrored_poles(A: npt.ArrayLike) -> npt.NDArray[np.complex128]:
    """Eigenvalues of A with the closed-RHP ones mirrored, ``λ → −|Re λ| + i Im λ``.

    A zero eigenvalue becomes −1. This is the choice of Sec. 8.5 (poles 1, 2 → −1, −2).
    """
    lam = np.linalg.eigvals(np.asarray(A, dtype=float))
    re = -np.abs(lam.real)
    re = np.where(re == 0.0, -1.0, re)
    return re + 1j * lam.imag


def pole_placement_gain(
    A: npt.ArrayLike, B: npt.ArrayLike, poles: npt.ArrayLike | None = None
) -> FloatArray:
    """State-feedback gain K (shape (1, n)) with ``eig(A − BK)`` at ``poles`` (Eq. (8.49)).

    Ackermann's formula on the controllable part (Kalman decomposition); uncontrollable modes
    keep their eigenvalues, so they must already be stable. Repeated poles are allowed.

    Args:
        A: State matrix, shape (n, n).
        B: Input column, shape (n, 1).
        poles: Desired closed-loop poles of the controllable part (conjugate pairs complete);
            default :func:`mirrored_poles` restricted to the controllable part.

    Returns:
        K, shape (1, n).

    Raises:
        SystemDescriptionError: If the system is not SISO, not stabilisable, or the number of
            poles differs from the dimension of the controllable subspace.
    """
    a, b, _ = as_siso_state_space(A, B, np.zeros((1, np.asarray(A).shape[0])))
    n = a.shape[0]
    if not is_stabilisable(a, b):
        raise SystemDescriptionError(
            "the plant is unstable and not stabilisable (an unstable mode is uncontrollable); "
            "the IOT design needs (A, B) stabilisable"
        )
    ctrb = np.hstack([np.linalg.matrix_power(a, k) @ b for k in range(n)])
    u, s, _ = np.linalg.svd(ctrb)
    r = int(np.sum(s > 1e-9 * s[0]))
    t = u  # orthonormal; first r columns span the controllable subspace
    at = t.T @ a @ t
    bt = t.T @ b
    a11, b1 = at[:r, :r], bt[:r]
    if poles is None:
        target = mirrored_poles(a11)
    else:
        target = np.asarray(poles, dtype=complex).ravel()
    if target.size != r:
        raise SystemDescriptionError(
            f"need {r} closed-loop poles (dimension of the controllable subspace); "
            f"got {target.size}"
        )
    coeffs = np.real_if_close(np.poly(target), tol=1e6).real
    phi = sum(c * np.linalg.matrix_power(a11, r - k) for k, c in enumerate(coeffs))
    ctrb1 = np.hstack([np.linalg.matrix_power(a11, k) @ b1 for k in range(r)])
    e_last = np.zeros((1, r))
    e_last[0, -1] = 1.0
    k1 = e_last @ sla.solve(ctrb1, phi)
    k_full = np.zeros((1, n))
    k_full[:, :r] = k1
    return np.asarray(k_full @ t.T, dtype=float)
