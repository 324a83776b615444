"""The seed's generalized coordinates as an affine map of a robot's: ``q_seed = T q + c``.

Controllers are written in the seed's coordinates (e.g. absolute link angles, Eq. 6.1's wheel
angle); where a URDF's joint coordinates differ, its sidecar declares ``[seed] T, c``
(:mod:`impctl.robot.sidecar`). With ``v_seed = T v`` the Lagrangian is invariant, so the
equations of motion ``M v̇ + h = f`` become ``M_s v̇_s + h_s = f_s`` with

* ``M_s = T⁻ᵀ M T⁻¹`` (mass matrix),
* ``h_s = T⁻ᵀ h``, ``G_s = T⁻ᵀ G`` and ``f_s = T⁻ᵀ f`` (bias, gravity, generalized forces and
  impulses are covectors), so ``f = Tᵀ f_s``.

:class:`SeedCoordinates` is that map; :class:`~impctl.robot.model.Robot` composes one
(``robot.seed_map``) and forwards ``to_seed``/``from_seed``/``mass_matrix_seed``/... to it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.errors import SidecarError

__all__ = ["SeedCoordinates"]

FloatArray = NDArray[np.float64]


class SeedCoordinates:
    """The affine map ``q_seed = T q + c``, ``v_seed = T v`` and its action on M, h and forces.

    Attributes:
        T: The map's matrix, shape (n, n), invertible.
        c: The map's offset, shape (n,) [rad or m].
        T_inv: ``T⁻¹``.
        names: Names of the seed's coordinates (the robot's coordinate names by default).
    """

    def __init__(
        self, T: ArrayLike, c: ArrayLike, names: Sequence[str], *, where: str = "[seed]"
    ) -> None:
        self.T: FloatArray = np.array(T, dtype=float)
        self.c: FloatArray = np.array(c, dtype=float)
        n = self.c.shape[0] if self.c.ndim == 1 else -1
        if self.T.shape != (n, n):
            raise SidecarError(
                f"{where}: [seed] T must be square with the length of c, got {self.T.shape} and "
                f"{self.c.shape}"
            )
        try:
            self.T_inv: FloatArray = np.asarray(np.linalg.inv(self.T), dtype=np.float64)
        except np.linalg.LinAlgError as exc:
            raise SidecarError(
                f"{where}: [seed] T must be invertible, got {self.T.tolist()}"
            ) from exc
        self.names = list(names)

    @classmethod
    def from_sidecar(
        cls,
        T: Sequence[Sequence[float]] | None,
        c: Sequence[float] | None,
        names: Sequence[str] | None,
        coordinate_names: Sequence[str],
        *,
        where: str,
    ) -> SeedCoordinates:
        """The sidecar's ``[seed] T, c, coordinates``; the identity map where they are absent.

        Raises:
            SidecarError: ``T`` is not n × n or ``c`` not of length n (n = number of coordinates).
        """
        n = len(coordinate_names)
        Ta = np.eye(n) if T is None else np.asarray(T, dtype=float)
        ca = np.zeros(n) if c is None else np.asarray(c, dtype=float)
        if Ta.shape != (n, n) or ca.shape != (n,):
            raise SidecarError(f"{where}: [seed] T must be {n}x{n} and c of length {n}")
        return cls(Ta, ca, names or coordinate_names, where=where)

    @property
    def n(self) -> int:
        """Number of coordinates."""
        return int(self.c.shape[0])

    def to_seed(self, q: ArrayLike, v: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
        """``(T q + c, T v)`` (``v`` zero when omitted)."""
        qa = np.asarray(q, float)
        va = np.zeros(self.n) if v is None else np.asarray(v, float)
        return self.T @ qa + self.c, self.T @ va

    def from_seed(
        self, q_seed: ArrayLike, v_seed: ArrayLike | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """``(T⁻¹ (q_seed − c), T⁻¹ v_seed)``, the inverse of :meth:`to_seed`."""
        qs = np.asarray(q_seed, float)
        vs = np.zeros(self.n) if v_seed is None else np.asarray(v_seed, float)
        return self.T_inv @ (qs - self.c), self.T_inv @ vs

    def mass_matrix(self, M: FloatArray) -> FloatArray:
        """A mass matrix in the seed's coordinates, ``T⁻ᵀ M T⁻¹``."""
        return self.T_inv.T @ M @ self.T_inv

    def force(self, f: FloatArray) -> FloatArray:
        """A generalized force, impulse, bias or gravity in the seed's coordinates, ``T⁻ᵀ f``.

        ``f`` may be a matrix of such columns: ``force(S)`` is the seed's actuation matrix.
        """
        return self.T_inv.T @ f

    def force_from_seed(self, f_seed: FloatArray) -> FloatArray:
        """A generalized force or impulse given in the seed's coordinates, ``Tᵀ f_seed``."""
        return self.T.T @ f_seed
