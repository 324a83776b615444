"""The record of a hybrid simulation; everything downstream reads only Trajectories."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Trajectory", "ImpulseEvent", "LogEntry", "RealisedImpulse"]

FloatArray = NDArray[np.float64]


@dataclass
class ImpulseEvent:
    """One velocity reset (impulse, braking, disturbance).

    Attributes:
        t: Time [s] (for high-gain impulses, the start of the impulse).
        label: What the controller called it ("brake", "first set", "disturbance"...).
        q: Configuration at the impulse.
        v_minus: Velocity before.
        v_plus: Velocity after.
        impulse: Generalized impulse M(q)(v⁺ − v⁻), shape (nv,) [N·m·s]; zero on passive
            rows for an actuator impulse, non-zero for a disturbance.
        energy_jump: Change of kinetic energy [J].
        kind: "ideal", "high-gain", "disturbance" or "lock" (a LockJoints brake).
        duration: Duration of a high-gain realisation [s] (0 for ideal).
        peak_torque: Peak |τ| during a high-gain realisation [N·m] (inf for ideal).
        residual: Eq. (5.12) residual for passive-velocity targets (0 otherwise).
    """

    t: float
    label: str
    q: FloatArray
    v_minus: FloatArray
    v_plus: FloatArray
    impulse: FloatArray
    energy_jump: float
    kind: str = "ideal"
    duration: float = 0.0
    peak_torque: float = float("inf")
    residual: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """JSON-able dictionary."""
        return {
            "t": self.t,
            "label": self.label,
            "kind": self.kind,
            "q": self.q.tolist(),
            "v_minus": self.v_minus.tolist(),
            "v_plus": self.v_plus.tolist(),
            "impulse": self.impulse.tolist(),
            "energy_jump": self.energy_jump,
            "duration": self.duration,
            "peak_torque": None if not np.isfinite(self.peak_torque) else self.peak_torque,
            "residual": self.residual,
        }


@dataclass
class LogEntry:
    """An event of the phase machine (guard fired, phase changed, robot switched...)."""

    t: float
    kind: str
    label: str
    data: dict[str, Any] = field(default_factory=dict)


@dataclass
class Trajectory:
    """Samples of a hybrid trajectory.

    Attributes:
        t: Times, shape (N,) [s]; monotone in the direction of integration. At a reset the
            time appears twice (pre- and post-reset samples).
        q: Configurations, shape (N, nq).
        v: Velocities, shape (N, nv).
        tau: Active torques, shape (N, na) [N·m].
        phase: Phase name of each sample, length N.
        events: The impulse events in order.
        log: The event log.
        robot: Name of the robot per sample (changes at a SwitchRobot reset), length N.
        coordinate_names: Names of the coordinates of q and v.
        status: "finished" (reached t_end), "terminated" (a Terminate reset) or "max_events".
    """

    t: FloatArray
    q: FloatArray
    v: FloatArray
    tau: FloatArray
    phase: list[str]
    events: list[ImpulseEvent]
    log: list[LogEntry]
    robot: list[str]
    coordinate_names: list[str]
    status: str = "finished"

    @property
    def final_state(self) -> tuple[FloatArray, FloatArray]:
        """(q, v) at the last sample."""
        return self.q[-1].copy(), self.v[-1].copy()

    @property
    def duration(self) -> float:
        """|t_end − t_start| [s]."""
        return float(abs(self.t[-1] - self.t[0]))

    def phase_mask(self, name: str) -> NDArray[np.bool_]:
        """Boolean mask of the samples in phase ``name``."""
        return np.array([p == name for p in self.phase])

    def first_time_in_phase(self, name: str) -> float | None:
        """First time the trajectory is in phase ``name`` (None if never)."""
        for ti, p in zip(self.t, self.phase):
            if p == name:
                return float(ti)
        return None

    def events_labelled(self, label: str) -> list[ImpulseEvent]:
        """The impulse events with a given label."""
        return [e for e in self.events if e.label == label]

    def as_dict(self) -> dict[str, Any]:
        """JSON-able dictionary (arrays as nested lists)."""
        return {
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "v": self.v.tolist(),
            "tau": self.tau.tolist(),
            "phase": list(self.phase),
            "robot": list(self.robot),
            "coordinate_names": list(self.coordinate_names),
            "status": self.status,
            "events": [e.as_dict() for e in self.events],
            "log": [{"t": e.t, "kind": e.kind, "label": e.label} for e in self.log],
        }


@dataclass(frozen=True)
class RealisedImpulse:
    """One impulse realised as a finite torque pulse (high-gain, Eq. (3.11), or saturated).

    Written by the controllers that turn an impulse request into torque themselves — a
    :class:`~impctl.policies.Policy` and the saturated-impulse wrapper of the sweeps.

    Attributes:
        t: Start time [s].
        label: The controller's reset label (e.g. ``"pump"``, ``"brake"``).
        duration: Length of the pulse [s].
        peak_torque: Largest |τ| commanded during it [N·m] (within the cap; when an integrator
            evaluates the controller, its trial stages are included).
        v_active_des: Requested active velocity [rad/s].
        final_error: max |v_a − v_a,des| at its end [rad/s].
        timed_out: Whether it ended by its timeout rather than by reaching its tolerance.
    """

    t: float
    label: str
    duration: float
    peak_torque: float
    v_active_des: tuple[float, ...]
    final_error: float
    timed_out: bool
