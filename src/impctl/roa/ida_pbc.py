"""IDA-PBC stabiliser of the ball and beam, Sec. 4.5.2 of the seed (Eqs. 4.46–4.51).

For the normalised plant (Eq. 4.48: M = 1, J = L², J_b = 0) with momenta p₁ = ṙ,
p₂ = (L² + r²) θ̇ (Eq. 4.47), the beam torque is Eq. (4.46)::

    τ = r/(√2 (L²+r²)) [−p₁² √(L²+r²) + √2 p₁p₂ + p₂²/√(L²+r²)] + g r cos θ
        − k_p √((L²+r²)/2) [θ − arcsinh(r/L)/√2] − g √(2(L²+r²)) sin θ
        + k_v/(L²+r²) [p₁ − p₂ √(2/(L²+r²))]

and the Lyapunov function is the desired Hamiltonian V = ½ Pᵀ M_d⁻¹ P + V_d (Eqs. 4.49–4.50),
M_d = [[√2/√(L²+r²), 1], [1, √(2(L²+r²))]], V_d = g(1 − cos θ) + k_p/2 [θ − arcsinh(r/L)/√2]².
Ω̄ (Eq. 4.51) is V < k_p g / (8 (2k_p + g)); the seed prints the k_p/2 term of (4.51) without
its square (a typo: it is V_d's term).

Computed in the seed's coordinates (r, θ) (Eq. 4.43) through the robot's ``[seed]`` map.

``hamiltonian_momenta = "velocities"`` evaluates V with P = (θ̇, ṙ) in place of the momenta of
(4.47) (the torque keeps (4.47)): the reading under which the seed's printed V0 and V̇0 of the
ball and beam come out (1.114 / −2.439 and 0.689); the default is Eq. (4.47) as printed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from impctl.errors import RoaConfigError
from impctl.roa.supervisor import SeedCoordinateStabilizer

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = ["BallBeamParameters", "BallBeamIdaPbc"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BallBeamParameters:
    """Constants of Eq. (4.52): L = 1 m, k_p = 1, k_v = 2; g [m/s²]."""

    L: float = 1.0
    kp: float = 1.0
    kv: float = 2.0
    g: float = 9.81
    hamiltonian_momenta: str = "eq_4_47"

    def __post_init__(self) -> None:
        """Validate the reading of P in V (Eq. 4.49)."""
        if self.hamiltonian_momenta not in ("eq_4_47", "velocities"):
            raise RoaConfigError(
                f"hamiltonian_momenta must be 'eq_4_47' or 'velocities', "
                f"got {self.hamiltonian_momenta!r}"
            )


class BallBeamIdaPbc(SeedCoordinateStabilizer):
    """Eqs. (4.46)–(4.51) as a :class:`~impctl.roa.supervisor.LyapunovStabilizer`."""

    def __init__(self, robot: Robot, params: BallBeamParameters | None = None) -> None:
        self.robot = robot
        self.p = params or BallBeamParameters()
        self._u_seed = np.array([0.0, 1.0])  # τ acts on θ (Eq. 4.43)

    def momenta(self, r: float, dr: float, dth: float) -> tuple[float, float]:
        """(p₁, p₂) = (ṙ, (L² + r²) θ̇), Eq. (4.47)."""
        return dr, (self.p.L**2 + r**2) * dth

    def tau(self, r: float, dr: float, th: float, dth: float) -> float:
        """Beam torque of Eq. (4.46) [N·m]."""
        L, kp, kv, g = self.p.L, self.p.kp, self.p.kv, self.p.g
        s2 = L**2 + r**2
        s = math.sqrt(s2)
        p1, p2 = self.momenta(r, dr, dth)
        e = th - math.asinh(r / L) / math.sqrt(2.0)
        return (
            r / (math.sqrt(2.0) * s2) * (-(p1**2) * s + math.sqrt(2.0) * p1 * p2 + p2**2 / s)
            + g * r * math.cos(th)
            - kp * math.sqrt(s2 / 2.0) * e
            - g * math.sqrt(2.0 * s2) * math.sin(th)
            + kv / s2 * (p1 - p2 * math.sqrt(2.0 / s2))
        )

    def seed_input(self, x1: float, dx1: float, x2: float, dx2: float) -> float:
        """The beam torque of Eq. (4.46), (r, ṙ, θ, θ̇) → τ [N·m]."""
        return self.tau(x1, dx1, x2, dx2)

    def V_seed(self, r: float, dr: float, th: float, dth: float) -> float:  # noqa: N802
        """Desired Hamiltonian, Eqs. (4.49)–(4.50)."""
        L, kp, g = self.p.L, self.p.kp, self.p.g
        s = math.sqrt(L**2 + r**2)
        if self.p.hamiltonian_momenta == "velocities":
            p1, p2 = dth, dr  # P = (θ̇, ṙ): the reading that gives the seed's V0, V̇0
        else:
            p1, p2 = self.momenta(r, dr, dth)
        # M_d⁻¹ (det M_d = 1): [[√2 s, −1], [−1, √2/s]]
        kin = 0.5 * (math.sqrt(2.0) * s * p1**2 - 2.0 * p1 * p2 + math.sqrt(2.0) / s * p2**2)
        e = th - math.asinh(r / L) / math.sqrt(2.0)
        return kin + g * (1.0 - math.cos(th)) + 0.5 * kp * e**2

    @property
    def region_level(self) -> float:
        """k_p g / (8 (2 k_p + g)), Eq. (4.51)."""
        return self.p.kp * self.p.g / (8.0 * (2.0 * self.p.kp + self.p.g))

    # ------------------------------------------------------------------ the protocol
    def region_margin(self, q: FloatArray, v: FloatArray) -> float:
        """V − k_p g/(8(2k_p + g)): > 0 outside Ω̄ (Eq. 4.51)."""
        return self.V(q, v) - self.region_level

    def in_region(self, q: FloatArray, v: FloatArray) -> bool:
        """Whether (q, q̇) ∈ Ω̄ (Eq. 4.51)."""
        return self.region_margin(q, v) < 0.0
