"""The trajectory family of Eq. (7.13): actuated joints as odd functions of the passive one.

Theorem 7.2.1 makes the actuated joint trajectories an odd function plus a constant of the
passive coordinate s (θ₁ for the five-dof biped, θ for the SWB):
θ_j(s) = f_j°(s) + a_j s + b_j (7.13), with b_j = k_j π (7.21, 7.39) so that s̈ is odd in s.
impctl takes sinusoidal odd parts, θ_j(s) = a_j s + b_j + A_j sin(B_j s) (7.22–7.23, 7.40).
A :class:`GaitStep` is one step: the seed-coordinate vector Φ(s) = (s, θ₂(s), …, θ_n(s)) on
s ∈ [s_i, s_f].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from impctl.errors import GaitError

__all__ = ["SinusoidalJoint", "GaitStep", "five_dof_step", "swb_step"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SinusoidalJoint:
    """θ(s) = a s + b + amp · sin(freq · s), one actuated joint of Eq. (7.13).

    Attributes:
        a: Linear coefficient a_j (part of the odd function).
        b: Constant b_j = k π [rad] (Eq. 7.39).
        amp: Amplitude of the sinusoidal odd part [rad].
        freq: Its angular frequency in s [1/rad].
    """

    a: float
    b: float = 0.0
    amp: float = 0.0
    freq: float = 0.0

    def value(self, s: float) -> float:
        """θ_j(s) [rad]."""
        return self.a * s + self.b + self.amp * math.sin(self.freq * s)

    def d1(self, s: float) -> float:
        """dθ_j/ds."""
        return self.a + self.amp * self.freq * math.cos(self.freq * s)

    def d2(self, s: float) -> float:
        """d²θ_j/ds²."""
        return -self.amp * self.freq**2 * math.sin(self.freq * s)


@dataclass(frozen=True)
class GaitStep:
    """One step of a gait: Φ(s) in the seed's coordinates, passive coordinate first.

    Attributes:
        joints: The actuated seed coordinates 2..n as functions of s.
        s_i: Passive coordinate at the beginning of the step [rad].
        s_f: Passive coordinate at the end of the step [rad] (A5: s_f = −s_i).
        params: The named parameters that built the step (for reports).
    """

    joints: tuple[SinusoidalJoint, ...]
    s_i: float
    s_f: float
    params: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.s_i) and math.isfinite(self.s_f)) or self.s_i == self.s_f:
            raise GaitError(f"a step needs finite s_i != s_f, got s_i={self.s_i}, s_f={self.s_f}")

    @property
    def n(self) -> int:
        """Number of seed coordinates."""
        return 1 + len(self.joints)

    def phi(self, s: float) -> FloatArray:
        """Φ(s): seed coordinates on the gait, shape (n,)."""
        return np.array([s] + [j.value(s) for j in self.joints])

    def dphi(self, s: float) -> FloatArray:
        """Φ'(s), shape (n,)."""
        return np.array([1.0] + [j.d1(s) for j in self.joints])

    def ddphi(self, s: float) -> FloatArray:
        """Φ''(s), shape (n,)."""
        return np.array([0.0] + [j.d2(s) for j in self.joints])

    def is_odd_plus_constant(self, n_samples: int = 41) -> float:
        """Largest |θ_j(s) + θ_j(−s) − 2 b_j| on [−|s_i|, |s_i|] (zero for Eq. 7.13)."""
        s = np.linspace(-abs(self.s_i), abs(self.s_i), n_samples)
        return float(max(abs(j.value(x) + j.value(-x) - 2 * j.b) for j in self.joints for x in s))


def five_dof_step(
    beta: float,
    a2: float,
    a3: float,
    a4: float,
    a5: float,
    A: float,
    C: float,
    E: float,
    G: float,
    h_factor: float = 2.5,
) -> GaitStep:
    """Five-dof step of Eq. (7.47) (Eq. 7.44 when a4 = −a2), θ₁ from β/2 to −β/2.

    B = D = F = 2π/β and H = 2.5π/β (Sec. 7.4.3); b2 = b3 = 0, b4 = b5 = π.

    Args:
        beta: Step angle β [rad] (θ₁ⁱ = −θ₁ᶠ = β/2).
        a2: Linear coefficient of θ₂.
        a3: Linear coefficient of θ₃.
        a4: Linear coefficient of θ₄.
        a5: Linear coefficient of θ₅.
        A: Amplitude of θ₂'s sinusoid [rad].
        C: Amplitude of θ₃'s sinusoid [rad].
        E: Amplitude of θ₄'s sinusoid [rad].
        G: Amplitude of θ₅'s sinusoid [rad].
        h_factor: H = h_factor · π/β (2.5 in the seed).

    Raises:
        GaitError: β not in (0, π).
    """
    if not 0.0 < beta < math.pi:
        raise GaitError(f"step angle beta must be in (0, pi) rad, got {beta}")
    w = 2.0 * math.pi / beta
    joints = (
        SinusoidalJoint(a2, 0.0, A, w),
        SinusoidalJoint(a3, 0.0, C, w),
        SinusoidalJoint(a4, math.pi, E, w),
        SinusoidalJoint(a5, math.pi, G, h_factor * math.pi / beta),
    )
    params = dict(beta=beta, a2=a2, a3=a3, a4=a4, a5=a5, A=A, C=C, E=E, G=G)
    return GaitStep(joints, beta / 2.0, -beta / 2.0, params)


def swb_step(beta: float, A: float) -> GaitStep:
    """SWB step of Eqs. (7.26)–(7.27), θ from −β/2 to β/2 (Eq. 7.24).

    φ(θ) = π − θ + 𝒜 sin(2πθ/β), ψ(θ) = −β sin(πθ/β).

    Raises:
        GaitError: β not in (0, π).
    """
    if not 0.0 < beta < math.pi:
        raise GaitError(f"foot arc angle beta must be in (0, pi) rad, got {beta}")
    joints = (
        SinusoidalJoint(-1.0, math.pi, A, 2.0 * math.pi / beta),
        SinusoidalJoint(0.0, 0.0, -beta, math.pi / beta),
    )
    return GaitStep(joints, -beta / 2.0, beta / 2.0, dict(beta=beta, A=A))
