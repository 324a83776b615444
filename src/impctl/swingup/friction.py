"""Joint friction in the swing-up laws: the URDF's ``<dynamics damping friction>``.

The laws of Chapters 2–3 assume a frictionless chain, M v̇ + h = S τ, and Pinocchio's dynamics
ignore the URDF's ``damping`` and ``friction`` too. A real joint (and RealAIGym's plant) has

    M(q) v̇ + h(q, v) + F(v) = S τ,   F_i(v) = b_i v_i + c_i s(v_i),   s(v) = (2/π) atan(v / v_s)

with b the viscous damping [N·m·s], c the Coulomb friction [N·m] (the URDF's ``friction``: the
torque at speed, s → ±1) and s a smooth sign (v_s = :data:`COULOMB_VELOCITY`; RealAIGym's
cf·atan(100 v) is this law with c = (π/2) cf). The energy then obeys

    Ė = v_aᵀ τ − vᵀ F(v)

(the actuator's work minus the dissipation of every joint). :class:`FrictionModel` is the
robot with F added to its bias h, so every stage built on it uses friction where it uses the
dynamics:

* the holding torque (3.6) and every law written as "torque for an active acceleration"
  (rest-to-rest 3.31, the pulses' feedback) **compensate** the active joint's friction:
  τ = M_a v̇ + h_a + F_a with the passive rows M_p v̇ + h_p + F_p = 0;
* a(q, v) of Eq. (3.39) and the rollouts of the deficit strokes' prediction and of the
  hand-over include the **passive joint's dissipation**, so the energy they predict at a
  maneuver's end is the one the plant reaches.

The energy E(q, v) itself is the frictionless chain's (mechanical energy). The coefficients come
from the URDF (:func:`urdf_friction`) or from the samples
(:class:`~impctl.swingup.identify.EnergyIdentifier` with ``friction=True``: b and c enter the
integrated energy balance linearly).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.angles import wrap_angle
from impctl.errors import ImpctlError

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "COULOMB_VELOCITY",
    "FRICTION_MODES",
    "JointFriction",
    "smooth_sign",
    "urdf_friction",
    "FrictionModel",
    "with_friction",
    "COAST_LOSSES",
    "coast_dissipation",
]

FloatArray = NDArray[np.float64]

#: Friction in the swing-up laws: none (the seed's frictionless chain), the URDF's
#: ``<dynamics damping friction>``, or those identified online from the samples (a policy).
FRICTION_MODES = ("none", "urdf", "identify")
#: Energy targets of the rest-to-rest regulation: the upright's (seed), or the upright's plus
#: what the passive joint's friction dissipates on the coast to it (:func:`coast_dissipation`).
COAST_LOSSES = ("none", "friction")
#: v_s of the smooth sign s(v) = (2/π) atan(v / v_s) [rad/s] (RealAIGym's atan(100 v)).
COULOMB_VELOCITY = 0.01


def smooth_sign(v: ArrayLike) -> FloatArray:
    """s(v) = (2/π) atan(v / v_s), elementwise: ±1 at speed, 0 at rest."""
    return np.asarray((2.0 / math.pi) * np.arctan(np.asarray(v, float) / COULOMB_VELOCITY))


@dataclass(frozen=True)
class JointFriction:
    """Viscous damping b [N·m·s] and Coulomb friction c [N·m] per joint (shape (nv,) each)."""

    damping: FloatArray
    coulomb: FloatArray

    def __post_init__(self) -> None:
        b = np.asarray(self.damping, float).reshape(-1)
        c = np.asarray(self.coulomb, float).reshape(-1)
        if b.shape != c.shape or not (np.all(np.isfinite(b)) and np.all(np.isfinite(c))):
            raise ImpctlError(
                f"joint friction needs finite damping and friction of one length, got {b}, {c}"
            )
        object.__setattr__(self, "damping", b)
        object.__setattr__(self, "coulomb", c)

    def torque(self, v: ArrayLike) -> FloatArray:
        """F(v) = b v + c s(v) [N·m], shape (nv,)."""
        va = np.asarray(v, float).reshape(-1)
        return np.asarray(self.damping * va + self.coulomb * smooth_sign(va), float)

    def power(self, v: ArrayLike) -> float:
        """Dissipated power vᵀ F(v) [W] (≥ 0 for b, c ≥ 0)."""
        return float(np.asarray(v, float).reshape(-1) @ self.torque(v))

    @property
    def any(self) -> bool:
        """Some coefficient is non-zero."""
        return bool(np.any(self.damping != 0.0) or np.any(self.coulomb != 0.0))


def urdf_friction(robot: Robot) -> JointFriction:
    """The ``<dynamics damping friction>`` of the robot's joints (Pinocchio's model fields)."""
    model = robot.model
    return JointFriction(np.asarray(model.damping, float), np.asarray(model.friction, float))


class FrictionModel:
    """The robot with joint friction F(v) in its dynamics (module docstring).

    ``bias`` is h(q, v) + F(v) and ``forward_dynamics`` solves M v̇ = τ − h − F; every other
    attribute (mass matrix, gravity, energy, actuation, names) is the wrapped robot's.
    """

    def __init__(self, robot: Robot, friction: JointFriction) -> None:
        if friction.damping.shape != (robot.nv,):
            raise ImpctlError(
                f"joint friction has {friction.damping.size} entries, robot {robot.name} nv = "
                f"{robot.nv}"
            )
        self._robot = robot
        self.friction = friction

    def __getattr__(self, name: str) -> Any:
        if name == "_robot":
            raise AttributeError(name)
        return getattr(self._robot, name)

    def bias(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """h(q, v) + F(v), shape (nv,)."""
        return np.asarray(self._robot.bias(q, v), float) + self.friction.torque(v)

    def forward_dynamics(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
        """v̇ = M⁻¹ (τ − h − F)."""
        M = self._robot.mass_matrix(q)
        return np.asarray(np.linalg.solve(M, np.asarray(tau, float) - self.bias(q, v)), float)


def with_friction(robot: Robot, friction: JointFriction | None = None) -> Any:
    """``robot`` with the friction given (default: its URDF's); the robot itself when none."""
    fr = urdf_friction(robot) if friction is None else friction
    return FrictionModel(robot, fr) if fr.any else robot


def coast_dissipation(
    robot: Robot, friction: JointFriction, q: ArrayLike, v: ArrayLike, n: int = 97
) -> float:
    """Energy the passive joint's friction dissipates on the held coast to its potential maximum.

    With the active joint held (v_a = 0, as the holds of the swing-ups do) the passive link is a
    pendulum: E = ½ M_pp v_p² + P(q) with M_pp constant along the coast (the active angle is
    fixed). From the passive angle in ``q`` to the angle of the highest potential, the shorter
    way (the final approach: a link heading away from the top first swings through more
    maneuvers, whose own targets count its last approach), the friction dissipates
    ∫ (b v_p² + c |v_p|) dt = ∫ (b |v_p(θ)| + c) |dθ|, evaluated to first order along the
    frictionless orbit that just reaches the top, ½ M_pp v_p(θ)² = P_max − P(θ)
    (the error is of order D²/P_max). The held joint does no work and its friction is
    compensated by the hold, so only the passive joint's F contributes. A negative b or c (a
    joint that feeds energy in) gives a negative dissipation.

    Args:
        robot: One-actuator robot (``mass_matrix``, ``energy``, ``active_idx``, ``passive_idx``).
        friction: Its joint friction (the passive entries are used).
        q: Configuration, shape (nq,) [rad].
        v: Velocity, shape (nv,) [rad/s] (its length only: the coast starts at rest in v_a).
        n: Quadrature points over the path.

    Returns:
        D [J] (0 when the passive joint has no friction).
    """
    p = int(robot.passive_idx[0])
    b, c = float(friction.damping[p]), float(friction.coulomb[p])
    if b == 0.0 and c == 0.0:
        return 0.0
    qq = np.array(q, float)
    zero = np.zeros(len(np.asarray(v, float).reshape(-1)))

    def potential(x: float) -> float:
        qq[p] = x
        return float(robot.energy(qq, zero))

    x0 = float(np.asarray(q, float)[p])
    grid = x0 + np.linspace(-math.pi, math.pi, 721)
    pot = np.array([potential(x) for x in grid])
    top = float(grid[int(np.argmax(pot))])
    to_top = float(wrap_angle(top - x0))  # the shorter way, signed
    length, sgn = abs(to_top), (1.0 if to_top >= 0.0 else -1.0)
    xs = x0 + sgn * np.linspace(0.0, length, n)
    p_max = potential(top)
    m_pp = float(np.asarray(robot.mass_matrix(qq))[p, p])
    speed = np.sqrt(np.maximum(2.0 * (p_max - np.array([potential(x) for x in xs])), 0.0) / m_pp)
    h = length / (n - 1)
    return float(b * h * (speed.sum() - 0.5 * (speed[0] + speed[-1])) + c * length)
