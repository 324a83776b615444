"""A closed-loop walk's result: its steps, distance, work and cost of transport.

**Cost of transport.** Eq. (1.1) of the seed defines C_mt = Σ_i ∫ τ_i θ̇_i dt / (m g d) — the
*net* mechanical energy required by the gait (regeneration allowed, Sec. 1.6, after discussing
[84, 85]); the motor power is Σ τ_j q̇_j over the actuated (relative) joints. impctl computes the
net work of each step exactly from the energy balance W_k = E(end of flow) − E(start) (the
passive ankle does no work) and reports also the positive-work (Srinivasan–Ruina) and
absolute-work (Hobbelen–Wisse) variants from the sampled power. Over a periodic walk the net
work replaces the impact losses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from impctl.gait.walking_system import StepRecord, WalkingSystem
from impctl.robot.model import Robot
from impctl.trajectory import Trajectory

__all__ = ["WalkResult", "sampled_power", "G_ACC"]

FloatArray = NDArray[np.float64]
G_ACC = 9.81


@dataclass
class WalkResult:
    """A closed-loop walk and its figures of merit."""

    traj: Trajectory
    system: WalkingSystem
    steps: list[StepRecord]
    mass: float
    stop_reason: str
    notes: list[str] = field(default_factory=list)

    @property
    def steps_completed(self) -> int:
        """Touchdowns reached."""
        return len(self.steps)

    @property
    def distance(self) -> float:
        """Σ step lengths [m]."""
        return float(sum(abs(r.step_length) for r in self.steps))

    @property
    def net_work(self) -> float:
        """Σ net actuator work (energy balance) [J]."""
        return float(sum(r.net_work for r in self.steps))

    def cost_of_transport(self) -> float:
        """C_mt of Eq. (1.1): net actuator work / (m g d)."""
        return self.net_work / (self.mass * G_ACC * max(self.distance, 1e-300))

    def cost_of_transport_positive(self) -> float:
        """Σ_j ∫ max(τ_j q̇_j, 0) dt / (m g d) (Srinivasan–Ruina [85])."""
        w = sum(r.positive_work for r in self.steps)
        return float(w / (self.mass * G_ACC * max(self.distance, 1e-300)))

    def cost_of_transport_absolute(self) -> float:
        """Σ ∫|τ_j q̇_j| dt / (m g d) (Hobbelen–Wisse [84])."""
        w = sum(r.absolute_work for r in self.steps)
        return float(w / (self.mass * G_ACC * max(self.distance, 1e-300)))

    def impact_losses(self) -> list[float]:
        """Kinetic energy lost at each touchdown [J]."""
        return [r.impact.energy_loss for r in self.steps]

    def metrics(self) -> dict[str, Any]:
        """JSON-able summary."""
        losses = self.impact_losses()
        return {
            "steps_completed": self.steps_completed,
            "stop_reason": self.stop_reason,
            "cost_of_transport": self.cost_of_transport(),
            "cost_of_transport_positive_work": self.cost_of_transport_positive(),
            "cost_of_transport_absolute_work": self.cost_of_transport_absolute(),
            "net_work_J": self.net_work,
            "absolute_work_J": float(sum(r.absolute_work for r in self.steps)),
            "distance_m": self.distance,
            "impact_loss_total_J": float(sum(losses)),
            "impact_loss_max_J": float(max(losses, default=0.0)),
            "impact_loss_last_J": float(losses[-1]) if losses else 0.0,
            "max_tracking_error_rad": float(
                max((r.max_tracking_error for r in self.steps), default=0.0)
            ),
            "touchdowns_by_angle": sum(r.touchdown_by == "angle" for r in self.steps),
            "max_touchdown_height_m": float(
                max((abs(r.touchdown_height) for r in self.steps), default=0.0)
            ),
            "min_mid_step_height_m": float(
                min((r.min_mid_height for r in self.steps), default=0.0)
            ),
            "max_impact_impulse_Ns": float(
                max((np.max(np.abs(r.impact.impulse)) for r in self.steps), default=0.0)
            ),
            "old_stance_foot_lifts_off": bool(
                all(r.impact.base_velocity_plus[1] >= -1e-9 for r in self.steps)
            ),
            "step_time_s_last": (self.steps[-1].t_touchdown - self.steps[-1].t_start)
            if self.steps
            else 0.0,
            "thetadot_f_deg_s_first": float(math.degrees(self.steps[0].sdot_minus))
            if self.steps
            else 0.0,
            "thetadot_f_deg_s_last": float(math.degrees(self.steps[-1].sdot_minus))
            if self.steps
            else 0.0,
        }

    def step_slices(self) -> list[slice]:
        """Sample ranges of the trajectory belonging to each completed step (flow only)."""
        tr = self.traj
        out = []
        for r in self.steps:
            i0 = int(np.searchsorted(tr.t, r.t_start, side="right")) - 1
            i1 = int(np.searchsorted(tr.t, r.t_touchdown, side="left"))
            out.append(slice(max(i0, 0), i1 + 1))
        return out


def sampled_power(
    traj: Trajectory, robots: dict[str, Robot], sl: slice
) -> tuple[FloatArray, FloatArray]:
    """(t, per-joint motor power τ_j q̇_j) on the samples ``sl`` of a walking trajectory."""
    t = traj.t[sl]
    P = []
    for k in range(sl.start, sl.stop):
        r = robots[traj.robot[k]]
        P.append(traj.tau[k] * traj.v[k][r.active_idx])
    return t, np.array(P)
