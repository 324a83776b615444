"""Ideal impulsive inputs: the block partition of M and the velocity jumps it allows.

An impulse applied over an infinitesimal interval leaves q unchanged and gives

    M(q) (v⁺ − v⁻) = I,   I = S Ī  (zero on the passive rows)        Eqs. (5.6), (4.8), (3.19)

With the passive rows ``p`` and active rows ``a`` of M (Eqs. 5.8–5.10)::

    M̂₁ = M[p, p],  M̂₂ = M[p, a]      (passive rows: M̂₁ Δv_p + M̂₂ Δv_a = 0)
    M̄  = M[a, :]                      (active rows:  M̄ Δv = Ī, Eq. 5.13)

Everything here is robot-agnostic: it takes M and the index sets, so it serves the Pendubot,
the Acrobot, the 6-dof humanoid and a 38-dof Talos alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import lapack

__all__ = [
    "Partition",
    "partition",
    "jump_from_active_velocities",
    "jump_from_passive_velocities",
    "locked_equivalent_velocity",
    "impulse_vector",
    "energy_jump",
    "impulse_line",
    "PassiveJump",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Partition:
    """Blocks of M(q) for a passive/active split (Eqs. 5.8–5.10, 5.13).

    Attributes:
        M: The full mass matrix, shape (n, n).
        passive: Passive indices, shape (n_p,).
        active: Active indices, shape (n_a,).
        M1: M̂₁ = M[p, p], shape (n_p, n_p).
        M2: M̂₂ = M[p, a], shape (n_p, n_a).
        Mbar: M̄ = M[a, :], shape (n_a, n).
    """

    M: FloatArray
    passive: NDArray[np.int_]
    active: NDArray[np.int_]
    M1: FloatArray
    M2: FloatArray
    Mbar: FloatArray

    @property
    def coupling(self) -> FloatArray:
        """−M̂₁⁻¹ M̂₂: passive velocity change per unit active velocity change (Eq. 5.11)."""
        return np.asarray(-np.linalg.solve(self.M1, self.M2), dtype=np.float64)


def partition(M: ArrayLike, passive: ArrayLike, active: ArrayLike) -> Partition:
    """Partition a mass matrix into the blocks of Eqs. (5.8)–(5.10) and (5.13)."""
    Mm = np.asarray(M, dtype=float)
    p = np.asarray(passive, dtype=int)
    a = np.asarray(active, dtype=int)
    return Partition(Mm, p, a, Mm[np.ix_(p, p)], Mm[np.ix_(p, a)], Mm[a, :])


def locked_equivalent_velocity(
    M1: FloatArray, M2: FloatArray, v_p: FloatArray, v_a: FloatArray
) -> FloatArray:
    """u_p = v_p + M̂₁⁻¹ M̂₂ v_a: the passive velocity with the active joints braked (Eqs. 5.8–5.9).

    An active impulse leaves M̂₁ v_p + M̂₂ v_a unchanged (the passive rows of Eq. 5.6), so u_p
    is invariant under it: the velocity the passive joints would have if an impulse stopped
    the active ones. The one implementation of it (the safe-fall look-up's keys, its
    tangent-plane features and its decision all call it). Solved by LAPACK's LU (``dgesv``,
    the routine ``np.linalg.solve`` calls, with the same numbers at a fifth of the call cost).

    Args:
        M1: M̂₁ = M[p, p], shape (n_p, n_p).
        M2: M̂₂ = M[p, a], shape (n_p, n_a).
        v_p: Passive velocities, shape (n_p,) [rad/s].
        v_a: Active velocities, shape (n_a,) [rad/s].

    Returns:
        u_p, shape (n_p,) [rad/s].

    Raises:
        numpy.linalg.LinAlgError: M̂₁ is singular.
    """
    _, _, x, info = lapack.dgesv(M1, M2 @ v_a)
    if info != 0:
        raise np.linalg.LinAlgError("singular matrix")
    return np.asarray(v_p + x, dtype=np.float64)


def jump_from_active_velocities(
    part: Partition, v_minus: ArrayLike, v_active_des: ArrayLike
) -> FloatArray:
    """Post-impulse velocities for desired active velocities, Eq. (5.11) / (4.11) / (3.19).

    Args:
        part: Blocks of M at the impulse configuration.
        v_minus: Pre-impulse velocity, shape (n,).
        v_active_des: Desired post-impulse active velocities, shape (n_a,).

    Returns:
        v_plus, shape (n,): active entries equal ``v_active_des``; passive entries from
        v_p⁺ = v_p⁻ − M̂₁⁻¹ M̂₂ (v_a,des − v_a⁻).
    """
    vm = np.asarray(v_minus, dtype=float)
    dva = np.asarray(v_active_des, dtype=float) - vm[part.active]
    vp = vm.copy()
    vp[part.active] += dva
    vp[part.passive] += part.coupling @ dva
    return vp


@dataclass(frozen=True)
class PassiveJump:
    """Result of Eq. (5.12): the jump that best reaches desired passive velocities.

    Attributes:
        v_plus: Post-impulse velocity, shape (n,), consistent with Eq. (5.11) (Remark 5.3.1).
        residual: ‖v_p⁺ − v_p,des‖, zero when M̂₂ has full row rank.
        rank: Rank of M̂₂.
    """

    v_plus: FloatArray
    residual: float
    rank: int


def jump_from_passive_velocities(
    part: Partition, v_minus: ArrayLike, v_passive_des: ArrayLike, rcond: float = 1e-10
) -> PassiveJump:
    """Post-impulse velocities for desired passive velocities, Eq. (5.12) with Remark 5.3.1.

    Δv_a = −M̂₂^# M̂₁ (v_p,des − v_p⁻) (minimum-norm least squares); the passive velocities are
    then recomputed from Eq. (5.11), so the result always satisfies the passive-row momentum
    balance, and ``residual`` reports how far it misses the request when M̂₂ is rank deficient.

    Args:
        part: Blocks of M.
        v_minus: Pre-impulse velocity, shape (n,).
        v_passive_des: Desired passive velocities, shape (n_p,).
        rcond: Singular values of M̂₂ below rcond·max(1, max|M|) count as zero.
    """
    vm = np.asarray(v_minus, dtype=float)
    dvp = np.asarray(v_passive_des, dtype=float) - vm[part.passive]
    # one absolute cut-off, relative to the scale of M, for both the inverse and the rank: a
    # numerically zero M̂₂ (e.g. 1e-12) is treated as zero, not inverted
    tol = rcond * max(1.0, float(np.abs(part.M).max()))
    U, sv, Vt = np.linalg.svd(part.M2, full_matrices=False)
    keep = sv > tol
    pinv = (Vt[keep].T / sv[keep]) @ U[:, keep].T
    dva = -pinv @ (part.M1 @ dvp)
    v_plus = jump_from_active_velocities(part, vm, vm[part.active] + dva)
    res = float(np.linalg.norm(v_plus[part.passive] - np.asarray(v_passive_des, float)))
    rank = int(np.count_nonzero(keep))
    return PassiveJump(v_plus, res, rank)


def impulse_vector(part: Partition, v_minus: ArrayLike, v_plus: ArrayLike) -> FloatArray:
    """Active impulses Ī = M̄ (v⁺ − v⁻), Eq. (5.13) [N·m·s], shape (n_a,)."""
    return part.Mbar @ (np.asarray(v_plus, float) - np.asarray(v_minus, float))


def energy_jump(M: ArrayLike, v_minus: ArrayLike, v_plus: ArrayLike) -> float:
    """Kinetic-energy change ½v⁺ᵀMv⁺ − ½v⁻ᵀMv⁻ (Eqs. 3.23, 3.25 for the Acrobot) [J]."""
    Mm = np.asarray(M, float)
    vp = np.asarray(v_plus, float)
    vm = np.asarray(v_minus, float)
    return float(0.5 * vp @ Mm @ vp - 0.5 * vm @ Mm @ vm)


def impulse_line(part: Partition, v_minus: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """The set of velocities reachable by one impulse, Eq. (4.13).

    Returns:
        (v_minus, D): reachable v⁺ = v⁻ + D s for s ∈ R^{n_a}; D has shape (n, n_a), with
        identity on the active rows and −M̂₁⁻¹M̂₂ on the passive rows. For one actuator this is
        the impulse line of Fig. 4.4; for more it is an n_a-dimensional affine subspace.
    """
    n = part.M.shape[0]
    D = np.zeros((n, len(part.active)))
    D[part.active, np.arange(len(part.active))] = 1.0
    D[part.passive, :] = part.coupling
    return np.asarray(v_minus, float).copy(), D
