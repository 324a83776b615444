"""Impulses realised as saturated torque pulses: the high-gain law (Eqs. 3.11, 3.12, 4.3–4.5).

An impulse request (:class:`~impctl.hybrid.ActiveVelocityTarget` or
:class:`~impctl.hybrid.PassiveVelocityTarget`) names the active velocities v_a,des right after
it: given directly, or from the passive ones by the jump of Eq. (5.12). A torque realises it
by the high-gain law v̇_a = −k (v_a − v_a,des) with the passive rows free, clipped at the
actuators' effort limit. :class:`TorquePulse` is one such pulse in progress — its target, its
torque, its error and its record — shared by the two realisations that run it: the sampled
:class:`~impctl.policies.Policy` and the simulator-side
:class:`~impctl.runners.sweeps.SaturatedImpulses` (each decides when a pulse ends).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.hybrid import ActiveVelocityTarget, PassiveVelocityTarget
from impctl.trajectory import RealisedImpulse

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = ["TorquePulse", "active_target"]

FloatArray = NDArray[np.float64]


def active_target(
    robot: Robot,
    request: ActiveVelocityTarget | PassiveVelocityTarget,
    q: FloatArray,
    v: FloatArray,
) -> FloatArray:
    """v_a,des of an impulse request, shape (na,) [rad/s].

    An :class:`~impctl.hybrid.ActiveVelocityTarget` gives it; for a
    :class:`~impctl.hybrid.PassiveVelocityTarget` it is the active part of the jump to the
    requested passive velocities (Eq. 5.12, least squares if not reachable exactly).
    """
    if isinstance(request, ActiveVelocityTarget):
        return np.asarray(request.v_active, float).reshape(-1)
    from impctl.impulse import jump_from_passive_velocities, partition

    part = partition(robot.mass_matrix(q), robot.passive_idx, robot.active_idx)
    pj = jump_from_passive_velocities(part, np.asarray(v, float), request.v_passive)
    return np.asarray(pj.v_plus, float)[robot.active_idx]


@dataclass
class TorquePulse:
    """One impulse being realised by a saturated high-gain torque.

    Attributes:
        robot: The :class:`~impctl.robot.model.Robot` (the model the law is computed on).
        target: v_a,des, shape (na,) [rad/s].
        label: The request's label (``"pump"``, ``"brake"`` ...).
        t_start: Start time [s].
        peak: Largest |τ| commanded so far [N·m].
    """

    robot: Robot
    target: FloatArray
    label: str
    t_start: float
    peak: float = 0.0

    @classmethod
    def start(
        cls,
        robot: Robot,
        request: ActiveVelocityTarget | PassiveVelocityTarget,
        t: float,
        q: FloatArray,
        v: FloatArray,
    ) -> TorquePulse:
        """A pulse for ``request`` from the state (q, v) at time t."""
        return cls(robot, active_target(robot, request, q, v), request.label, float(t))

    def error(self, v: FloatArray) -> float:
        """The pulse's error max |v_a − v_a,des| [rad/s]."""
        return float(np.max(np.abs(np.asarray(v, float)[self.robot.active_idx] - self.target)))

    def torque(
        self, q: FloatArray, v: FloatArray, gain: float, limit: ArrayLike
    ) -> tuple[FloatArray, bool]:
        """clip(τ, ±limit) with τ imposing v̇_a = −gain (v_a − v_a,des) (Eqs. 3.11, 4.3).

        Args:
            q: Configuration, shape (nq,).
            v: Velocity, shape (nv,).
            gain: k [1/s].
            limit: Effort limit per actuator [N·m] (a number or shape (na,); ∞: none).

        Returns:
            (actuator torques, shape (na,), whether any was clipped).
        """
        from impctl.swingup.holding import torque_for_active_acceleration

        va = np.asarray(v, float)[self.robot.active_idx]
        raw = torque_for_active_acceleration(self.robot, q, v, -gain * (va - self.target))
        lim = np.asarray(limit, float)
        tau = np.clip(raw, -lim, lim)
        self.peak = max(self.peak, float(np.max(np.abs(tau))))
        return tau, bool(np.any(tau != raw))

    def record(self, t: float, v: FloatArray, timed_out: bool) -> RealisedImpulse:
        """The finished pulse as a :class:`~impctl.trajectory.RealisedImpulse` (ends at t)."""
        return RealisedImpulse(
            self.t_start,
            self.label,
            float(t) - self.t_start,
            self.peak,
            tuple(self.target.tolist()),
            self.error(v),
            bool(timed_out),
        )
