"""Energy-conserving gaits for point-foot passive-ankle planar bipeds (Chapter 7 of the seed).

* :mod:`~impctl.gait.trajectory_family` — the family (7.13) with sinusoidal odd parts;
* :mod:`~impctl.gait.motion` — motion constrained to a step, torques by inverse dynamics;
* :mod:`~impctl.gait.conditions` — the sufficient conditions (7.2)–(7.4);
* :mod:`~impctl.gait.solve` — free parameters from the boundary conditions (7.36, 7.41–7.54);
* :mod:`~impctl.gait.impact` — the touchdown contact impulse;
* :mod:`~impctl.gait.walking` — closed-loop walking (beyond the seed): virtual constraints,
  touchdown models, the hybrid walker and its result;
* :mod:`~impctl.gait.five_dof`, :mod:`~impctl.gait.swb_gait`, :mod:`~impctl.gait.three_link` —
  the case studies of Secs. 7.3–7.5; :mod:`~impctl.runners.gait` — scenario runners.
"""

from typing import TYPE_CHECKING

from impctl._lazy import lazy_names

# Public names are imported on first use (PEP 562): the command line's --help stays fast.
_LAZY = {
    "GaitError": "impctl.errors",
    "ConditionReport": "impctl.gait.conditions",
    "check_step": "impctl.gait.conditions",
    "StepMotion": "impctl.gait.motion",
    "constrained_motion": "impctl.gait.motion",
    "GaitDesign": "impctl.gait.solve",
    "design_one_step": "impctl.gait.solve",
    "design_two_step": "impctl.gait.solve",
    "GaitStep": "impctl.gait.trajectory_family",
    "SinusoidalJoint": "impctl.gait.trajectory_family",
    "five_dof_step": "impctl.gait.trajectory_family",
    "swb_step": "impctl.gait.trajectory_family",
}

if TYPE_CHECKING:  # pragma: no cover
    from impctl.errors import GaitError
    from impctl.gait.conditions import ConditionReport, check_step
    from impctl.gait.motion import StepMotion, constrained_motion
    from impctl.gait.solve import GaitDesign, design_one_step, design_two_step
    from impctl.gait.trajectory_family import GaitStep, SinusoidalJoint, five_dof_step, swb_step


__getattr__, __dir__ = lazy_names(__name__, globals(), _LAZY)


__all__ = [
    "ConditionReport",
    "GaitDesign",
    "GaitError",
    "GaitStep",
    "SinusoidalJoint",
    "StepMotion",
    "check_step",
    "constrained_motion",
    "design_one_step",
    "design_two_step",
    "five_dof_step",
    "swb_step",
]
