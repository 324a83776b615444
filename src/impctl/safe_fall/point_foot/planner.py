"""The three falls of Sec. 5.5 as controllers for :func:`impctl.simulate`, and their metrics.

* ``default``  — no control: zero torque until the body reaches φ̄_E;
* ``baseline`` — the seed's dashed lines (Figs. 5.4–5.5): one braking set at φ̄_A, then the
  active joints locked to the floor;
* ``two_sets`` — the algorithm of Sec. 5.4: first impulse set at φ̄_A (library look-up,
  Eqs. 5.15–5.16, optionally refined by shooting), free fall, braking set at φ̄_C, locked to φ̄_E.

While locked, the torque is the holding torque that keeps v_a ≡ 0 (computed from the dynamics,
so the locked flow of the simulator equals the reduced-model flow used to build the library).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from impctl.hybrid import ActiveVelocityTarget, Guard, Reset, Terminate
from impctl.safe_fall.point_foot.flow import FallFlow
from impctl.safe_fall.point_foot.settings import settings_for

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = ["SafeFallController", "fall_metrics"]

FloatArray = NDArray[np.float64]


class SafeFallController:
    """Phase machine of a fall (see the module docstring).

    Args:
        robot: The robot.
        mode: "default", "baseline" or "two_sets".
        decide: For "two_sets": callable (q_A, v_A) → active velocities after the first set.
    """

    def __init__(
        self,
        robot: Robot,
        mode: str = "two_sets",
        decide: Callable[[FloatArray, FloatArray], FloatArray] | None = None,
    ) -> None:
        if mode not in ("default", "baseline", "two_sets"):
            raise ValueError(f"mode must be default, baseline or two_sets, got {mode!r}")
        if mode == "two_sets" and decide is None:
            raise ValueError("two_sets needs a decide callable")
        self.robot = robot
        self.mode = mode
        self.decide = decide
        s = settings_for(robot)
        self.phi_A = math.radians(s.phi_A_deg)
        self.phi_C = math.radians(s.phi_C_deg)
        self.phi_E = math.radians(s.phi_E_deg)
        self.flow = FallFlow(robot)
        self.phase = "standing"
        self._zero = np.zeros(robot.na)
        self.decision_info: dict[str, Any] = {}

    def _phi_guard(self, name: str, phi: float) -> Guard:
        return Guard(name, lambda t, q, v: self.flow.phi(q) - phi, +1)

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Zero torque, or the holding torque while locked."""
        if self.phase == "locked":
            return self.flow.holding_torque(q, v)
        return self._zero

    def guards(self) -> Sequence[Guard]:
        """φ = φ̄_A, φ̄_C or φ̄_E, depending on the phase."""
        if self.phase == "standing" and self.mode != "default":
            return [self._phi_guard("phi_A", self.phi_A)]
        if self.phase == "free fall" and self.mode == "two_sets":
            return [self._phi_guard("phi_C", self.phi_C)]
        return [self._phi_guard("phi_E", self.phi_E)]

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> Sequence[Reset]:
        """Impulse sets and the landing."""
        if name == "phi_E":
            self.phase = "on the floor"
            return [Terminate("floor")]
        if name == "phi_A" and self.mode == "baseline":
            self.phase = "locked"
            return [ActiveVelocityTarget(np.zeros(self.robot.na), "brake at A")]
        if name == "phi_A":
            assert self.decide is not None
            va = self.decide(q, v)
            self.phase = "free fall"
            return [ActiveVelocityTarget(np.asarray(va, float), "first set")]
        if name == "phi_C":
            self.phase = "locked"
            return [ActiveVelocityTarget(np.zeros(self.robot.na), "braking set")]
        return []


@dataclass
class FallMetrics:
    """Summary of one simulated fall."""

    psi_final_deg: float
    t_floor: float
    impulses: list[dict[str, Any]] = field(default_factory=list)
    max_active_velocity_jump: float = 0.0
    exceeds_velocity_limits: bool = False


def fall_metrics(robot: Robot, traj) -> FallMetrics:
    """ψ at the floor, impulse vectors, active velocity jumps vs. the URDF's velocity limits."""
    flow = FallFlow(robot)
    q_end = traj.q[-1]
    a = robot.active_idx
    lim = robot.velocity_limit[a]
    imps = []
    max_jump = 0.0
    exceeds = False
    for e in traj.events:
        jump = e.v_plus[a] - e.v_minus[a]
        over = bool(np.any(np.abs(e.v_plus[a]) > lim)) or bool(np.any(np.abs(jump) > lim))
        exceeds = exceeds or over
        max_jump = max(max_jump, float(np.max(np.abs(jump))) if len(jump) else 0.0)
        imps.append(
            {
                "label": e.label,
                "t": e.t,
                "phi_deg": math.degrees(flow.phi(e.q)),
                "impulse_Nms": e.impulse[a].tolist(),
                "active_velocity_jump_rad_s": jump.tolist(),
                "active_velocity_after_rad_s": e.v_plus[a].tolist(),
                "exceeds_velocity_limits": over,
                "kind": e.kind,
                "duration_s": e.duration,
                "peak_torque_Nm": None if not np.isfinite(e.peak_torque) else e.peak_torque,
            }
        )
    return FallMetrics(math.degrees(flow.psi(q_end)), float(traj.t[-1]), imps, max_jump, exceeds)
