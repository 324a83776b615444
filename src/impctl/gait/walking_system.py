"""The hybrid walker: a gait's controllers and the touchdown resets, one step after another.

:class:`WalkingSystem` is what :func:`impctl.simulate.simulate` runs for a closed-loop walk
(:func:`impctl.gait.walking.walk`): the current step's virtual-constraint controller
(:mod:`impctl.gait.virtual_constraints`), the touchdown guard armed half-way through the step,
and at touchdown the plant's impact and the leg interchange (:mod:`impctl.gait.touchdown`),
each completed step kept as a :class:`StepRecord`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from impctl.errors import GaitError
from impctl.gait.impact import ImpactResult
from impctl.gait.solve import GaitDesign
from impctl.gait.touchdown import contact_model
from impctl.gait.virtual_constraints import VirtualConstraintController
from impctl.hybrid import Guard, Reset, SwitchRobot, Terminate, VelocityJump
from impctl.robot.model import Robot

__all__ = ["StepRecord", "WalkingSystem"]

FloatArray = NDArray[np.float64]


@dataclass
class StepRecord:
    """One completed step of the closed-loop walk.

    Attributes:
        index: Step number (0-based).
        t_start, t_touchdown: Start and touchdown times [s].
        touchdown_by: "foot" (h reached 0) or "angle" (θ1 reached θ1ᶠ first).
        touchdown_height: Swing-foot height at touchdown [m].
        touchdown_theta1: θ1 at touchdown [rad].
        step_length: Swing-foot x at touchdown relative to the stance foot [m].
        energy_start, energy_touchdown: Plant mechanical energy [J].
        net_work: Actuator work over the step, energy balance [J].
        impact: The plastic impact.
        sdot_minus: θ̇1 just before touchdown [rad/s].
        max_tracking_error: max |y| over the step [rad].
        min_mid_height: Smallest swing-foot height away from the step's ends (5 % margins) [m].
        positive_work: Σ_j ∫ max(τ_j q̇_j, 0) dt from the samples [J].
        absolute_work: Σ_j ∫ |τ_j q̇_j| dt from the samples [J].
    """

    index: int
    t_start: float
    t_touchdown: float
    touchdown_by: str
    touchdown_height: float
    touchdown_theta1: float
    step_length: float
    energy_start: float
    energy_touchdown: float
    net_work: float
    impact: ImpactResult
    sdot_minus: float = 0.0
    max_tracking_error: float = 0.0
    min_mid_height: float = math.inf
    positive_work: float = 0.0
    absolute_work: float = 0.0


class WalkingSystem:
    """The hybrid walker for :func:`impctl.simulate.simulate`: controller + touchdown resets.

    Phases "swing" (guard armed off) and "landing" (touchdown guard armed). The touchdown reset
    applies the plant's plastic impact as a :class:`~impctl.hybrid.VelocityJump` (recorded as an
    event with its energy jump) and the leg interchange as a :class:`~impctl.hybrid.SwitchRobot`.

    Args:
        design: The gait (one step, or two alternating steps).
        plants: The simulated bipeds per step of the cycle (same length as ``design.robots``).
        n_steps: Steps to walk before terminating.
        omega, zeta: Controller gains.
        arm_fraction: The touchdown guard is armed at s = s_mid + arm_fraction (s_f − s_mid).
        hip_min: Terminate (fall) if the centre of mass drops below this height [m] (default:
            the contact model's ``fall_height``).
    """

    def __init__(
        self,
        design: GaitDesign,
        plants: list[Robot],
        n_steps: int,
        omega: float = 30.0,
        zeta: float = 1.0,
        arm_fraction: float = 0.5,
        hip_min: float | None = None,
    ) -> None:
        if len(plants) != len(design.robots):
            raise GaitError(f"{len(plants)} plants for a {len(design.robots)}-step gait")
        self.design = design
        self.plants = plants
        self.n_steps = int(n_steps)
        self.ctrls = [
            VirtualConstraintController(r, st, omega, zeta)
            for r, st in zip(design.robots, design.steps)
        ]
        self.arm_fraction = arm_fraction
        self.contact = contact_model(plants[0])
        self.hip_min = self.contact.fall_height if hip_min is None else hip_min
        self.k = 0  # step counter
        self.phase = "swing"
        self.records: list[StepRecord] = []
        self.t_start = 0.0
        self.e_start = math.nan
        self.stop_reason = "running"

    @property
    def cycle(self) -> int:
        """Index of the current step in the gait's cycle."""
        return self.k % len(self.design.steps)

    @property
    def ctrl(self) -> VirtualConstraintController:
        """The controller of the current step."""
        return self.ctrls[self.cycle]

    @property
    def plant(self) -> Robot:
        """The plant of the current step."""
        return self.plants[self.cycle]

    def start(self, q: FloatArray, v: FloatArray, t: float = 0.0) -> None:
        """Record the start of the first step."""
        self.t_start = t
        self.e_start = self.plant.energy(q, v)

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Torques of the current step's controller."""
        return self.ctrl.torque(t, q, v)

    def guards(self) -> list[Guard]:
        """Arming (swing) or touchdown (landing) guard, plus stall and fall guards."""
        st = self.ctrl.step
        sgn = math.copysign(1.0, st.s_f - st.s_i)  # direction of travel of s
        s_mid = 0.5 * (st.s_i + st.s_f)
        s_arm = s_mid + self.arm_fraction * (st.s_f - s_mid)
        ctrl = self.ctrl
        out = [
            Guard("stall", lambda t, q, v: sgn * ctrl.phase_variable(q, v)[1], -1),
            Guard("fall", lambda t, q, v: self._hip_height(q) - self.hip_min, -1),
        ]
        if self.phase == "swing":
            out.append(
                Guard("arm", lambda t, q, v: sgn * (ctrl.phase_variable(q, v)[0] - s_arm), 1)
            )
        else:
            out.append(Guard("touchdown", lambda t, q, v: self._touchdown_fn(q, v), -1))
        return out

    def _hip_height(self, q: FloatArray) -> float:
        # the centre of mass height stands in for the hip: below hip_min the biped has fallen
        return float(self.plant.com(q)[2])

    def _touchdown_fn(self, q: FloatArray, v: FloatArray) -> float:
        s, _ = self.ctrl.phase_variable(q, v)
        return self.contact.touchdown_fn(self.plant, self.ctrl.step, s, q)

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> list[Reset]:
        """Arm the touchdown guard; at touchdown, impact + interchange (+ stop after n_steps)."""
        if name == "arm":
            self.phase = "landing"
            return []
        if name in ("stall", "fall"):
            self.stop_reason = name
            return [Terminate(name)]
        # touchdown
        plant = self.plant
        st = self.ctrl.step
        s, sd = self.ctrl.phase_variable(q, v)
        h = self.contact.height(plant, q)
        angle = math.copysign(1.0, st.s_i - st.s_f) * (s - st.s_f)
        by = "foot" if self.contact.foot_guard and h <= angle else "angle"
        imp = self.contact.impact(plant, q, v)
        e_td = plant.energy(q, v)
        nxt = self.plants[(self.k + 1) % len(self.design.steps)]
        qn, vn = self.contact.interchange(plant, nxt, q, imp.v_plus)
        self.records.append(
            StepRecord(
                index=self.k,
                t_start=self.t_start,
                t_touchdown=t,
                touchdown_by=by,
                touchdown_height=h,
                touchdown_theta1=s,
                step_length=self.contact.step_length(plant, q, nxt, qn),
                energy_start=self.e_start,
                energy_touchdown=e_td,
                net_work=e_td - self.e_start,
                impact=imp,
                sdot_minus=sd,
            )
        )
        self.k += 1
        self.phase = "swing"
        self.t_start = t
        self.e_start = nxt.energy(qn, vn)
        resets: list[Reset] = [
            VelocityJump(v_plus=imp.v_plus, label=f"touchdown {self.k}"),
            SwitchRobot(nxt, qn, vn, label="leg interchange", data={"step": self.k}),
        ]
        if self.k >= self.n_steps:
            self.stop_reason = "steps done"
            resets.append(Terminate("steps done"))
        return resets
