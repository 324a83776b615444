"""The vocabulary shared by controllers and the simulator: guards and resets.

Controllers import this module, never :mod:`impctl.simulate`; the simulator imports this
module, never a controller. A controller is any object with

* ``phase: str`` — the current phase name (recorded in the Trajectory);
* ``torque(t, q, v) -> NDArray`` — active torques τ, shape (n_a,) [N·m or N];
* ``guards() -> Sequence[Guard]`` — the guards active in the current phase;
* ``on_guard(name, t, q, v) -> Sequence[Reset]`` — what happens when guard ``name`` fires
  (the controller may change its phase here).

A controller may also define ``on_reset_done(t, q, v)`` (called after all resets of an event
are applied, e.g. after a high-gain impulse has settled).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "Guard",
    "Reset",
    "ActiveVelocityTarget",
    "PassiveVelocityTarget",
    "VelocityJump",
    "SwitchRobot",
    "LockJoints",
    "UnlockJoints",
    "Terminate",
    "Controller",
    "ZeroTorque",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Guard:
    """A zero crossing of ``fn(t, q, v)`` that triggers an event.

    Attributes:
        name: Passed back to ``controller.on_guard``.
        fn: Scalar guard function.
        direction: +1 fires only on − → + in forward time, −1 only on + → −, 0 on both. In
            backward integration the roles swap (a +1 guard fires on + → − as time runs
            backward), so one guard serves forward and backward runs alike.
    """

    name: str
    fn: Callable[[float, FloatArray, FloatArray], float]
    direction: int = 0


class Reset:
    """Base class of the resets a controller can request at an event."""


@dataclass(frozen=True)
class ActiveVelocityTarget(Reset):
    """Impulse taking the active velocities to ``v_active`` (Eq. 5.11, 3.11, 4.3).

    Realised ideally (instantaneous jump) or by high-gain torques, as the simulator is told.
    """

    v_active: ArrayLike
    label: str = "impulse"


@dataclass(frozen=True)
class PassiveVelocityTarget(Reset):
    """Impulse aiming the passive velocities at ``v_passive`` (Eq. 5.12, 5.16)."""

    v_passive: ArrayLike
    label: str = "impulse"


@dataclass(frozen=True)
class VelocityJump(Reset):
    """An arbitrary velocity jump (a disturbance), ``v⁺ = v_plus`` or ``v⁺ = v⁻ + dv``."""

    v_plus: ArrayLike | None = None
    dv: ArrayLike | None = None
    label: str = "disturbance"


@dataclass(frozen=True)
class SwitchRobot(Reset):
    """Continue with another robot and state (leg interchange, parameter swap, relabelling)."""

    robot: Robot
    q: ArrayLike
    v: ArrayLike
    label: str = "switch"
    data: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class LockJoints(Reset):
    """Lock coordinates (a brake / locking mechanism, Sec. 5.4 step B.4).

    If they move, an ideal braking impulse on exactly those coordinates stops them first
    (Eq. 5.11 with the locked set in the role of the active one); afterwards the flow keeps
    ``v[i] ≡ 0`` for every locked index ``i`` — the constraint torque replaces the controller's
    torque there. Indices are coordinate indices of ``v``; names are accepted too.
    """

    joints: tuple[int | str, ...]
    label: str = "lock"


@dataclass(frozen=True)
class UnlockJoints(Reset):
    """Release coordinates locked by :class:`LockJoints` (all of them if ``joints`` is empty)."""

    joints: tuple[int | str, ...] = ()
    label: str = "unlock"


@dataclass(frozen=True)
class Terminate(Reset):
    """Stop the simulation."""

    label: str = "terminate"


class Controller(Protocol):
    """What the simulator needs from a controller (see the module docstring)."""

    @property
    def phase(self) -> str:
        """Name of the current phase (recorded in the Trajectory)."""
        ...

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Active torques τ, shape (n_a,)."""
        ...

    def guards(self) -> Sequence[Guard]:
        """Guards active in the current phase."""
        ...

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> Sequence[Reset]:
        """Resets requested when guard ``name`` fires."""
        ...


class ZeroTorque:
    """Free flow: zero torque, no guards (optionally with extra guards that terminate)."""

    def __init__(self, na: int, guards: Sequence[Guard] = ()) -> None:
        self.phase = "free"
        self._tau = np.zeros(na)
        self._guards = tuple(guards)

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Zero active torque."""
        return self._tau

    def guards(self) -> Sequence[Guard]:
        """The guards given at construction."""
        return self._guards

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> Sequence[Reset]:
        """Every guard terminates the free flow."""
        return [Terminate(name)]
