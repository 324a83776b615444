"""Controlled-Lagrangian stabiliser of the inverted pendulum on a cart on a slope, Sec. 4.5.1.

The control force (Eq. 4.37, from the seed's reference [25])::

    F = −γ g sin ψ + { κβ[α sin(φ−ψ) φ̇² + D cos(φ−ψ) sin φ] − B ∂H/∂s + B c γ ẏ }
                     / { α − β²/γ (κ+1) cos²(φ−ψ) }

with (Eq. 4.38) κ = 1/σ, B = (αγ − β² cos²(φ−ψ))/(ργ), D = −m g l,
H = m g l cos φ + ε D γ²/(2β²) y², y = s + β/γ (κ + (ρ−1)/ρ)[sin(φ−ψ) + sin ψ]; the Lyapunov
function is the controlled energy (Eq. 4.39) and Ω = {V ≤ c̄} (Eq. 4.40), c̄ = 0.26 for the
parameters (4.41)–(4.42).

Seed typo: Eq. (4.39) prints −½ α φ² as its second term; it is −½ α φ̇² (a kinetic term of
the controlled energy). With φ̇² the seed's V₀ = 0.564 and 0.251 of Sec. 4.5.1.3 are reproduced
(0.5640, 0.2515) and V̇₀ = −2.669, −0.528 as well (−2.6689, −0.5280); with φ² they are not
(0.615, 0.300).

Everything is computed in the seed's coordinates (φ, s) (Eq. 4.33) through the robot's
``[seed]`` map, so the controller works on the bundled ``cart_pendulum_slope`` URDF, whose
joint order is (s, φ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from impctl.roa.supervisor import SeedCoordinateStabilizer

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = ["CartSlopeParameters", "CartSlopeControlledLagrangian"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CartSlopeParameters:
    """Plant and controller constants (Eqs. 4.35, 4.41, 4.42, 4.40).

    Attributes:
        m: Pendulum point mass [kg] (0.14).
        M: Cart mass [kg] (0.44).
        l: Pendulum length [m] (0.215).
        psi: Slope angle [rad] (π/9).
        kappa: κ = 1/σ (20).
        rho: ρ (−0.02).
        eps: ε (1e-5).
        c: Damping constant c (0.015).
        c_bar: Level of Ω (0.26, Sec. 4.5.1.3).
        g: Gravity [m/s²].
    """

    m: float = 0.14
    M: float = 0.44
    l: float = 0.215  # noqa: E741 - the seed's symbol
    psi: float = math.pi / 9
    kappa: float = 20.0
    rho: float = -0.02
    eps: float = 1e-5
    c: float = 0.015
    c_bar: float = 0.26
    g: float = 9.81


class CartSlopeControlledLagrangian(SeedCoordinateStabilizer):
    """Eqs. (4.37)–(4.40) as a :class:`~impctl.roa.supervisor.LyapunovStabilizer`.

    Args:
        robot: The ``cart_pendulum_slope`` robot (or any robot whose seed map gives (φ, s)).
        params: Constants (defaults: Eqs. 4.41–4.42).
    """

    def __init__(self, robot: Robot, params: CartSlopeParameters | None = None) -> None:
        self.robot = robot
        self.p = params or CartSlopeParameters()
        p = self.p
        self.gam = p.M + p.m
        self.alp = p.m * p.l**2
        self.bet = p.m * p.l
        self.D = -p.m * p.g * p.l
        # index of s in the seed coordinates, for the force → generalized-force map
        self._u_seed = np.array([0.0, 1.0])

    # ------------------------------------------------------------------ seed-coordinate core
    def y(self, phi: float, s: float) -> float:
        """Y of Eq. (4.38)."""
        p = self.p
        k = p.kappa + (p.rho - 1.0) / p.rho
        return s + self.bet / self.gam * k * (math.sin(phi - p.psi) + math.sin(p.psi))

    def force(self, phi: float, dphi: float, s: float, ds: float) -> float:
        """F of Eq. (4.37) [N]."""
        p = self.p
        a, b, gm = self.alp, self.bet, self.gam
        cc, sn = math.cos(phi - p.psi), math.sin(phi - p.psi)
        B = (a * gm - b**2 * cc**2) / (p.rho * gm)
        dH_ds = p.eps * self.D * gm**2 / b**2 * self.y(phi, s)
        ydot = ds + b / gm * (p.kappa + (p.rho - 1.0) / p.rho) * cc * dphi
        num = p.kappa * b * (a * sn * dphi**2 + self.D * cc * math.sin(phi))
        num += -B * dH_ds + B * p.c * gm * ydot
        den = a - b**2 / gm * (p.kappa + 1.0) * cc**2
        return -gm * p.g * math.sin(p.psi) + num / den

    def seed_input(self, x1: float, dx1: float, x2: float, dx2: float) -> float:
        """The cart force of Eq. (4.37), (φ, φ̇, s, ṡ) → F [N]."""
        return self.force(x1, dx1, x2, dx2)

    def V_seed(self, phi: float, dphi: float, s: float, ds: float) -> float:  # noqa: N802
        """Eq. (4.39) with the −½ α φ̇² correction (module docstring)."""
        p = self.p
        a, b, gm, k = self.alp, self.bet, self.gam, p.kappa
        cc = math.cos(phi - p.psi)
        yv = self.y(phi, s)
        H = p.m * p.g * p.l * math.cos(phi) + p.eps * self.D * gm**2 / (2 * b**2) * yv**2
        w = ds + k / gm * b * cc * dphi
        z = ds + (k + 1.0) * b / gm * cc * dphi
        return (
            p.m * p.g * p.l
            - 0.5 * a * dphi**2
            - b * cc * w * dphi
            - 0.5 * gm * w**2
            + k / (2 * gm) * b**2 * cc**2 * dphi**2
            - 0.5 * (p.rho - 1.0) * gm * z**2
            - H
        )

    # ------------------------------------------------------------------ the protocol
    def region_margin(self, q: FloatArray, v: FloatArray) -> float:
        """V − c̄: > 0 outside Ω_c̄ of Eq. (4.40)."""
        return self.V(q, v) - self.p.c_bar

    def in_region(self, q: FloatArray, v: FloatArray) -> bool:
        """Whether (q, q̇) ∈ Ω_c̄ (Eq. 4.40)."""
        return self.region_margin(q, v) <= 0.0
