"""Impulsive energy pumping of the Acrobot, Sec. 3.3.3 (Eq. 3.33), robot-agnostic.

Stages (see :mod:`impctl.runners.swingup` for how stages are chained):

* :class:`ImpulsivePumping` — if the active joint starts at rest, a first impulse sets
  v_a = v_first (Eq. 3.11 with v_a,des ≠ 0; ΔE > 0 by 3.24); then, with τ = 0, each time the
  active coordinate reaches a bound of [c − γ, c + γ] from inside, an impulse sets
  v_a⁺ = −λ v_a⁻ (λ > 1, Eq. 3.33), raising E by ½ m (λ² − 1) v_a⁻² (3.23). Done as soon as
  E ≥ E_des after an impulse.
* :class:`KickFromHanging` — a first impulse for laws that never leave the hanging
  equilibrium (the storage-function laws give τ = 0 there), as the pumping's first impulse;
* :class:`Release` — τ = 0 (E constant) until the potential energy P reaches a local maximum
  (Ṗ = G(q)·v falls through 0, P̈ < 0), then an impulsive brake v_a⁺ = 0 (3.12, loss 3.25).

Energies are the robot's (:meth:`~impctl.robot.model.Robot.energy`, potential zero at hanging;
E_des = 49.05 J for Eq. 3.32). For the Acrobot c = 0 and the active coordinate is θ2.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from impctl.errors import ImpctlError
from impctl.hybrid import ActiveVelocityTarget, Guard, Reset
from impctl.swingup.holding import (
    effective_inertia,
    holding_torque,
    torque_for_active_acceleration,
)

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "ImpulsivePumping",
    "KickFromHanging",
    "Release",
    "potential_rate",
    "PUMPING_TORQUES",
    "PUMP_SIZES",
    "COAST_GAIN",
]

#: How large a pumping impulse is (:class:`ImpulsivePumping` ``size``).
PUMP_SIZES = ("lambda", "deficit")

#: Torques between pumping impulses (:class:`ImpulsivePumping` ``between``).
PUMPING_TORQUES = ("hold", "zero", "feedback")
#: k_d of ``between="feedback"`` [1/s]: the velocity loop of the held joint's k_d (the
#: critically damped ω_n = 20 rad/s of ``hold="feedback"``).
COAST_GAIN = 40.0

FloatArray = NDArray[np.float64]


def potential_rate(robot: Robot, q: FloatArray, v: FloatArray) -> float:
    """Ṗ = ∂P/∂q · q̇ = G(q)·v [W] (G of Eq. 3.3 is the gradient of P)."""
    return float(robot.gravity(q) @ v)


class ImpulsivePumping:
    """Stage: impulses at ±γ with v_a⁺ = −λ v_a⁻ until E ≥ E_des (Sec. 3.3.3.1, step 2).

    Args:
        robot: One-actuator robot.
        E_des: Desired energy [J].
        lam: λ > 1 of Eq. (3.33).
        gamma: γ [rad].
        v_first: Active velocity after the first impulse when the joint starts at rest [rad/s].
        center: Middle of the interval [rad] (0 for the Acrobot's θ2).
        kick_below: The first impulse fires when |v_a| < kick_below at the start [rad/s].
            The seed's "at rest" is exact (1e-12, the default); in a sampled loop the
            measured velocity carries noise, so a threshold relative to it is needed:
            ``kick_below = |v_first|`` (the scenarios' ``first_kick = "slow"``) kicks a joint
            slower than the first impulse would make it, which is noise-proof for any
            velocity noise well below v_first (ΔE > 0 by Eq. 3.24 whatever v_a⁻ was).
        between: Torque between impulses — the seed does not state it. ``"zero"`` (τ = 0):
            from hanging with v_first = 3 rad/s the free elbow turns back at |θ2| = 28.6° and
            never reaches γ = 60°, so pumping stalls after the first impulse. ``"hold"``
            (impctl's default): v̇_a = 0 (Eq. 3.5's holding condition, the torque of 3.6
            generalised to v_a ≠ 0), so the joint coasts to the bound at constant velocity.
            ``"feedback"``: v̇_a = −k_d (v_a − v_a⁺) with v_a⁺ the velocity the last impulse
            set (k_d = ``coast_gain``): the same torque as ``"hold"`` while the joint keeps
            v_a⁺, and on a plant that differs from the model (friction on the active joint,
            motor inertia, a torque offset) it still reaches the bound. Under ``"hold"`` an
            unmodelled torque τ_e decelerates the joint by b τ_e (b of Eq. 3.39): Coulomb
            friction of 0.06 N·m stops the elbow of RealAIGym's design C.1 from 3 rad/s before
            it reaches γ = 60°, and pumping stalls after the first impulse.
        coast_gain: k_d of ``between="feedback"`` [1/s].
        size: ``"lambda"`` (the seed): every impulse v_a⁺ = −λ v_a⁻. ``"deficit"``: the same,
            but never past the energy target: |v_a⁺| = min(λ |v_a⁻|, √(v_a⁻² + 2 (E_des −
            E)/m)) (Eq. 3.23 solved for the jump that ends at E_des, m the effective inertia).
            λ multiplies the kinetic energy of the active joint by λ² per impulse, so on a robot
            other than the seed's the last impulse overshoots: on RealAIGym's design C.1
            (E_des = 7.65 J) the third impulse of λ = 2.5 ends at 23 J, the joint spins
            through full turns and the brake at the potential maximum leaves 4.8 J for the
            rest-to-rest regulation to make up at a few tenths of a joule per maneuver.
    """

    phase = "pumping"

    def __init__(
        self,
        robot: Robot,
        E_des: float,
        lam: float,
        gamma: float,
        v_first: float,
        center: float = 0.0,
        between: str = "hold",
        kick_below: float = 1e-12,
        coast_gain: float = COAST_GAIN,
        size: str = "lambda",
    ) -> None:
        if size not in PUMP_SIZES:
            raise ImpctlError(f"size must be one of {', '.join(PUMP_SIZES)}, got {size!r}")
        self.size = size
        if not kick_below > 0.0:
            raise ImpctlError(f"kick_below must be > 0 rad/s, got {kick_below}")
        self.kick_below = float(kick_below)
        if between not in PUMPING_TORQUES:
            raise ImpctlError(
                f"between must be one of {', '.join(PUMPING_TORQUES)}, got {between!r}"
            )
        if not coast_gain > 0.0:
            raise ImpctlError(f"coast_gain must be > 0 1/s, got {coast_gain}")
        self.between = between
        self.coast_gain = float(coast_gain)
        self._v_set: float | None = None  # v_a after the last impulse (between = "feedback")
        self._capped = False  # the last impulse was sized to end at E_des (size = "deficit")
        if not lam > 1.0:
            raise ImpctlError(f"λ must be > 1 (Eq. 3.33), got {lam}")
        if not gamma > 0.0:
            raise ImpctlError(f"γ must be > 0, got {gamma}")
        self.robot = robot
        self.k = int(robot.active_idx[0])
        self.E_des, self.lam, self.gamma = float(E_des), float(lam), float(gamma)
        self.v_first, self.center = float(v_first), float(center)
        self.done = False
        self._kick_at: float | None = None

    def enter(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Schedule the first impulse (immediately) if |v_a| < ``kick_below`` (at rest).

        Entering resets the stage: a staged controller that comes back to it (a fall-back
        below the energy target) pumps again, from no impulse yet.
        """
        self._kick_at = t + 1e-9 if abs(v[self.k]) < self.kick_below else None
        self._capped = False
        self._v_set = None
        self.done = bool(self.robot.energy(q, v) >= self.E_des)

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Torque between impulses: v̇_a = 0, zero, or v̇_a = −k_d (v_a − v_a⁺) (``between``)."""
        if self.between == "feedback" and self._v_set is not None:
            acc = -self.coast_gain * (float(v[self.k]) - self._v_set)
            return torque_for_active_acceleration(self.robot, q, v, [acc])
        if self.between in ("hold", "feedback"):
            return holding_torque(self.robot, q, v)
        return np.zeros(1)

    def guards(self) -> Sequence[Guard]:
        """First impulse (time), or a bound of [c − γ, c + γ] reached from inside."""
        k, c, g = self.k, self.center, self.gamma
        if self._kick_at is not None:
            t_k = self._kick_at
            return [Guard("first", lambda t, q, v: t - t_k, +1)]
        return [
            Guard("upper", lambda t, q, v: q[k] - (c + g), +1),
            Guard("lower", lambda t, q, v: q[k] - (c - g), -1),
        ]

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> list[Reset]:
        """Impulse to v_first (first) or to −λ v_a⁻ (Eq. 3.33)."""
        if name == "first":
            self._kick_at = None
            self._v_set = self.v_first
            return [ActiveVelocityTarget([self.v_first], "pump_first")]
        self._v_set = -self.lam * float(v[self.k])
        if self.size == "deficit":
            va = float(v[self.k])
            gap = self.E_des - float(self.robot.energy(q, v))
            m = effective_inertia(self.robot, q)
            cap = float(np.sqrt(max(va * va + 2.0 * gap / m, 0.0)))
            self._capped = cap <= abs(self._v_set)
            self._v_set = float(np.sign(self._v_set)) * min(abs(self._v_set), cap)
        return [ActiveVelocityTarget([self._v_set], "pump")]

    def on_reset_done(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Done once E ≥ E_des, or after an impulse sized to end there (``size="deficit"``)."""
        if self._capped or self.robot.energy(q, v) >= self.E_des:
            self.done = True


class Release:
    """Stage: free swing (τ = 0) until P is maximal (Ṗ = 0, P̈ < 0), then brake (Sec. 3.3.3.1)."""

    phase = "release"

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.k = int(robot.active_idx[0])
        self.done = False
        self._braked = False

    def enter(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Nothing to prepare."""

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """τ = 0: the joint is free."""
        return np.zeros(1)

    def guards(self) -> Sequence[Guard]:
        """Ṗ falling through zero: a local maximum of the potential energy."""
        r = self.robot
        return [Guard("potential_max", lambda t, q, v: potential_rate(r, q, v), -1)]

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> list[Reset]:
        """Impulsive brake of the active joint (3.12)."""
        self._braked = True
        return [ActiveVelocityTarget([0.0], "brake_potential_max")]

    def on_reset_done(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Done after the brake."""
        self.done = self._braked


class KickFromHanging:
    """Stage: at rest near hanging, one impulse v_a⁺ = v_kick (Eq. 3.11; ΔE > 0 by Eq. 3.24).

    At the hanging equilibrium at rest the storage-function laws (Eqs. 3.38, 3.69) give τ = 0
    (a = 0, θ2 = c, v = 0), so the robot never moves. Placed before such a law, this stage
    fires one impulse if the start is within ``radius`` of hanging (the robot's energy
    reference) with ‖v‖∞ < |v_kick| — thresholds far above sensor noise — and is otherwise
    done on entry.

    Args:
        robot: One-actuator robot.
        v_kick: Active velocity after the impulse [rad/s], ≠ 0.
        radius: ‖q − q_hang‖∞ below which the start counts as hanging [rad].
    """

    phase = "kick"

    def __init__(self, robot: Robot, v_kick: float, radius: float = 0.05) -> None:
        if v_kick == 0.0 or not radius > 0.0:
            raise ImpctlError(f"kick needs v_kick ≠ 0 and radius > 0, got {v_kick}, {radius}")
        self.robot, self.v_kick, self.radius = robot, float(v_kick), float(radius)
        self.done = False
        self._kick_at = 0.0

    def enter(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Schedule the impulse (immediately) near hanging at rest; else done at once."""
        dq = float(np.max(np.abs(np.asarray(q, float) - self.robot.energy_reference_q)))
        self.done = not (dq < self.radius and float(np.max(np.abs(v))) < abs(self.v_kick))
        self._kick_at = t + 1e-9

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """τ = 0 until the impulse."""
        return np.zeros(1)

    def guards(self) -> Sequence[Guard]:
        """The impulse's time."""
        t_k = self._kick_at
        return [Guard("kick", lambda t, q, v: t - t_k, +1)]

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> list[Reset]:
        """The impulse to v_kick."""
        return [ActiveVelocityTarget([self.v_kick], "kick")]

    def on_reset_done(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Done after the impulse."""
        self.done = True
