"""The staged swing-up controller: stages run in order, then LQR."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.errors import ControllerNotStartedError, ImpctlError
from impctl.hybrid import ActiveVelocityTarget, Guard, Reset, Terminate
from impctl.linear import LinearStateFeedback, equilibrium_torque, linearize, lqr
from impctl.swingup.energy_pumping import potential_rate
from impctl.swingup.holding import held_torque, torque_for_active_acceleration
from impctl.swingup.xin_kaneda import (
    capture_measure,
)

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "StagedController",
    "ActiveJointTransfer",
    "HoldUntilPotentialMax",
    "upright_lqr",
    "LinearStage",
]

FloatArray = NDArray[np.float64]


Q_UP = np.array([np.pi / 2, 0.0])


class StagedController:
    """A controller that runs stages in order (see the module docstring).

    Attributes:
        transitions: (time, phase entered) for every stage entered, in order.
    """

    def __init__(self, stages: Sequence[Any]) -> None:
        if not stages:
            raise ImpctlError("a StagedController needs at least one stage")
        self.stages = list(stages)
        self.i = 0
        self.transitions: list[tuple[float, str]] = []
        self._started = False

    @property
    def stage(self) -> Any:
        """The current stage."""
        return self.stages[self.i]

    @property
    def phase(self) -> str:
        """The current stage's phase name."""
        return str(self.stage.phase)

    def start(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Enter the first stage (skipping stages that are done on entry)."""
        self._started = True
        self._enter(t, q, v)

    def _enter(self, t: float, q: FloatArray, v: FloatArray) -> None:
        while True:
            self.transitions.append((float(t), self.phase))
            self.stage.enter(t, q, v)
            if not self.stage.done or self.i == len(self.stages) - 1:
                return
            self.i += 1

    def _need_start(self) -> None:
        if not self._started:
            raise ControllerNotStartedError(
                "StagedController was not started: call start(t0, q0, v0) before simulating "
                "(it enters the first stage, e.g. schedules the first impulse), or drive it "
                "with impctl.policy(...), which starts it on the first call"
            )

    def goto(self, index: int, t: float, q: FloatArray, v: FloatArray) -> None:
        """Re-enter stage ``index`` (a robust hand-over falling back to regulation).

        Raises:
            ImpctlError: ``index`` is not a stage index.
        """
        if not 0 <= index < len(self.stages):
            raise ImpctlError(f"stage index {index} out of range 0..{len(self.stages) - 1}")
        self.i = int(index)
        self._enter(t, q, v)

    def time_entered(self, phase_prefix: str) -> float | None:
        """First time a phase starting with ``phase_prefix`` was entered."""
        for t, p in self.transitions:
            if p.startswith(phase_prefix):
                return t
        return None

    def last_time_entered(self, phase_prefix: str) -> float | None:
        """Last time a phase starting with ``phase_prefix`` was entered."""
        for t, p in reversed(self.transitions):
            if p.startswith(phase_prefix):
                return t
        return None

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """The current stage's torque.

        Raises:
            ControllerNotStartedError: :meth:`start` was not called.
        """
        self._need_start()
        return self.stage.torque(t, q, v)

    def guards(self) -> Sequence[Guard]:
        """The current stage's guards.

        Raises:
            ControllerNotStartedError: :meth:`start` was not called.
        """
        self._need_start()
        return self.stage.guards()

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> Sequence[Reset]:
        """Delegate to the current stage."""
        self._before = self.phase
        return self.stage.on_guard(name, t, q, v)

    def on_reset_done(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Delegate, then advance while stages are done."""
        before = getattr(self, "_before", self.phase)
        self.stage.on_reset_done(t, q, v)
        back = getattr(self.stage, "fallback", None)
        if self.stage.done and back is not None:  # hand-over refused: back to regulation
            self.stage.fallback = None
            self.goto(int(back), t, q, v)
        elif self.stage.done and self.i < len(self.stages) - 1:
            self.i += 1
            self._enter(t, q, v)
        elif self.phase != before:
            self.transitions.append((float(t), self.phase))


class ActiveJointTransfer:
    """Stage: move the active joint to ``target`` along a quintic in ``duration``, then brake.

    Collocated partial feedback linearisation (the active acceleration is imposed with the
    passive rows free, as in Eq. 3.11): v̇_a = q̈_d + k_d (q̇_d − v_a) + k_p (q_d − q_a). Used for
    step 2 of the Pendubot algorithm (Sec. 2.2: "drive the first link ... θ̇1 = 0"); the seed
    does not say how, so this is impctl's choice.
    """

    phase = "transfer"

    def __init__(
        self, robot: Robot, target: float, duration: float, kp: float = 400.0, kd: float = 40.0
    ) -> None:
        if not duration > 0.0:
            raise ImpctlError(f"transfer duration must be > 0 s, got {duration}")
        self.robot = robot
        self.k = int(robot.active_idx[0])
        self.target, self.T, self.kp, self.kd = float(target), float(duration), kp, kd
        self.done = False
        self._t0 = 0.0
        self._x0 = 0.0
        self._braked = False

    def enter(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Start the quintic from the current active position."""
        self._t0, self._x0 = float(t), float(q[self.k])

    def _ref(self, t: float) -> tuple[float, float, float]:
        s = min(max((t - self._t0) / self.T, 0.0), 1.0)
        d = self.target - self._x0
        p = 10 * s**3 - 15 * s**4 + 6 * s**5
        dp = (30 * s**2 - 60 * s**3 + 30 * s**4) / self.T
        ddp = (60 * s - 180 * s**2 + 120 * s**3) / self.T**2
        return self._x0 + d * p, d * dp, d * ddp

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """PFL tracking torque."""
        x, dx, ddx = self._ref(t)
        acc = ddx + self.kd * (dx - v[self.k]) + self.kp * (x - q[self.k])
        return torque_for_active_acceleration(self.robot, q, v, [acc])

    def guards(self) -> Sequence[Guard]:
        """End of the transfer."""
        t_end = self._t0 + self.T
        return [Guard("arrived", lambda t, q, v: t - t_end, +1)]

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> list[Reset]:
        """Impulsive brake of the residual active velocity."""
        self._braked = True
        return [ActiveVelocityTarget([0.0], "brake_transfer")]

    def on_reset_done(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Done after the brake."""
        self.done = self._braked


class HoldUntilPotentialMax:
    """Stage: holding torque (3.6) until the potential energy reaches a local maximum.

    Sec. 3.3.2 step 3: "the first link will behave like a pendulum and reach its configuration
    with maximum potential energy in finite time ... Invoke the linear controller".

    Args:
        robot: One-actuator robot.
        hold_gains: (k_p, k_d) holding the active joint by feedback about where it is on
            entry (:func:`~impctl.swingup.holding.held_torque`); None: Eq. (3.6) as printed.
    """

    phase = "hold"

    def __init__(self, robot: Robot, hold_gains: tuple[float, float] | None = None) -> None:
        self.robot = robot
        self.hold_gains = hold_gains
        self.done = False
        self._hit = False
        self._anchor = 0.0

    def enter(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Anchor the hold (re-entrant: a refused hand-over may come back here)."""
        self.done = False
        self._hit = False
        self._anchor = float(q[int(self.robot.active_idx[0])])

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Holding torque."""
        return held_torque(self.robot, q, v, self._anchor, self.hold_gains)

    def guards(self) -> Sequence[Guard]:
        """Ṗ falling through zero."""
        r = self.robot
        return [Guard("potential_max", lambda t, q, v: potential_rate(r, q, v), -1)]

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> list[Reset]:
        """Switch to the next stage (the linear controller)."""
        self._hit = True
        return []

    def on_reset_done(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Done at the maximum."""
        self.done = self._hit


def upright_lqr(
    robot: Robot, q_up: ArrayLike = Q_UP, Q: ArrayLike | None = None, R: float = 1.0
) -> LinearStateFeedback:
    """LQR about the upright equilibrium (Secs. 2.2 / 3.3.2 step 1; the seed gives no gains).

    impctl's choice: Q = I (4×4), R = 1, angles wrapped.
    """
    qe = np.asarray(q_up, float)
    A, B = linearize(robot, qe)
    Qm = np.eye(2 * robot.nv) if Q is None else np.asarray(Q, float)
    K = lqr(A, B, Qm, np.array([[R]]))
    return LinearStateFeedback(
        K, qe, equilibrium_torque(robot, qe), angle_wrap=tuple(range(robot.nq))
    )


class LinearStage:
    """Stage: the linear stabiliser (never done)."""

    phase = "linear"

    def __init__(self, feedback: LinearStateFeedback, diverge_at: float = 2.0) -> None:
        self.feedback = feedback
        self.diverge_at = float(diverge_at)
        self.done = False

    def enter(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Nothing to prepare."""

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """τ = τ_eq − K x̃."""
        return self.feedback(t, q, v)

    def guards(self) -> Sequence[Guard]:
        """Divergence: the state left the neighbourhood the linear controller is meant for."""
        qe, lim = self.feedback.q_eq, self.diverge_at
        return [Guard("diverged", lambda t, q, v: capture_measure(q, v, qe) - lim, +1)]

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> list[Reset]:
        """Stop the simulation: the linear controller failed."""
        return [Terminate("linear_diverged")]

    def on_reset_done(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Never called."""
