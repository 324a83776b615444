"""Closed-loop walking: a biped tracking its energy-conserving gait, with real impacts.

Beyond the seed (its Ch. 7 gaits are open-loop designs): the biped of a
:class:`~impctl.gait.solve.GaitDesign` is simulated by :func:`impctl.simulate.simulate` under a
virtual-constraint controller (:mod:`impctl.gait.virtual_constraints`), with a rigid plastic
impact (:mod:`impctl.gait.impact`) at each touchdown and the leg interchange of Sec. 7.5.2.2
after it (:mod:`impctl.gait.touchdown`); :class:`~impctl.gait.walking_system.WalkingSystem` is
the hybrid system that ties them together, step after step. The result
(:class:`~impctl.gait.walk_result.WalkResult`) carries each step's record and the cost of
transport of Eq. (1.1); :func:`~impctl.gait.mass_error.perturbed_masses` gives a plant whose
masses differ from the controller's model.
"""

from __future__ import annotations

import math

import numpy as np

from impctl.gait.mass_error import perturbed_masses
from impctl.gait.solve import GaitDesign
from impctl.gait.touchdown import PointFootContact, RollingArcContact, contact_model
from impctl.gait.virtual_constraints import VirtualConstraintController, gait_initial_state
from impctl.gait.walk_result import G_ACC, WalkResult, sampled_power
from impctl.gait.walking_system import StepRecord, WalkingSystem
from impctl.robot.model import Robot
from impctl.simulate import simulate

__all__ = [
    "VirtualConstraintController",
    "PointFootContact",
    "RollingArcContact",
    "contact_model",
    "sampled_power",
    "WalkingSystem",
    "StepRecord",
    "WalkResult",
    "perturbed_masses",
    "walk",
    "gait_initial_state",
    "G_ACC",
]


def walk(
    design: GaitDesign,
    sdot_i: float,
    n_steps: int = 10,
    plants: list[Robot] | None = None,
    omega: float = 30.0,
    zeta: float = 1.0,
    max_step: float = 0.002,
    t_max: float | None = None,
) -> WalkResult:
    """Simulate the closed-loop walk (module docstring) from the gait's initial state.

    Args:
        design: The gait the controller tracks (its robots are the controller's models).
        sdot_i: Initial stance-ankle velocity [rad/s].
        n_steps: Steps to walk.
        plants: Simulated bipeds per step of the cycle (default: the design's robots).
        omega: Natural frequency of the output error dynamics [rad/s].
        zeta: Its damping ratio.
        max_step: Integrator step bound [s] (also the sampling of the recorded trajectory).
        t_max: Time limit [s] (default 3 s per step).

    Raises:
        GaitError: Mismatched plants.
    """
    plants = list(plants) if plants is not None else list(design.robots)
    sys_ = WalkingSystem(design, plants, n_steps, omega, zeta)
    q0, v0 = gait_initial_state(design.robots[0], design.steps[0], sdot_i)
    sys_.start(q0, v0)
    traj = simulate(
        plants[0],
        sys_,
        q0,
        v0,
        t_max if t_max is not None else 3.0 * n_steps,
        max_step=max_step,
        rtol=1e-10,
        atol=1e-10,
    )
    res = WalkResult(traj, sys_, sys_.records, plants[0].total_mass, sys_.stop_reason)
    robots = {r.name: r for r in plants}
    for rec, sl in zip(res.steps, res.step_slices()):
        t, P = sampled_power(traj, robots, sl)
        rec.positive_work = float(np.sum(np.trapezoid(np.maximum(P, 0.0), t, axis=0)))
        rec.absolute_work = float(np.sum(np.trapezoid(np.abs(P), t, axis=0)))
        ctrl = sys_.ctrls[rec.index % len(design.steps)]
        errs, hmid = [], []
        for k in range(sl.start, sl.stop):
            y, _ = ctrl.output(traj.q[k], traj.v[k])
            errs.append(float(np.max(np.abs(y))))
            s, _ = ctrl.phase_variable(traj.q[k], traj.v[k])
            st = ctrl.step
            if abs(s - st.s_i) > 0.05 * abs(st.s_f - st.s_i) and abs(s - st.s_f) > 0.05 * abs(
                st.s_f - st.s_i
            ):
                hmid.append(sys_.contact.height(robots[traj.robot[k]], traj.q[k]))
        rec.max_tracking_error = max(errs) if errs else 0.0
        rec.min_mid_height = min(hmid) if hmid else math.inf
    return res
