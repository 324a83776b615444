"""impctl: impulsive control of underactuated mechanical systems.

The robot is a URDF (+ TOML sidecar) loaded through Pinocchio (:class:`Robot`); impulses are
computed from the block partition of the mass matrix (:mod:`impctl.impulse`); controllers
(:mod:`impctl.swingup`, :mod:`impctl.roa`, :mod:`impctl.safe_fall`, :mod:`impctl.swb`,
:mod:`impctl.gait`) run in the hybrid simulator (:func:`simulate`) and produce a
:class:`Trajectory`; :func:`policy` runs a controller in any other loop. The layers:
``docs/architecture.md``.
"""

from typing import TYPE_CHECKING

from impctl._lazy import lazy_names
from impctl._version import __version__

# Public names are imported on first use (PEP 562), so that ``import impctl`` and the command
# line's ``--help``/``--version`` stay fast: Pinocchio and SciPy load only when needed.
_LAZY = {
    "ImpctlError": "impctl.errors",
    "ActiveVelocityTarget": "impctl.hybrid",
    "Guard": "impctl.hybrid",
    "LockJoints": "impctl.hybrid",
    "PassiveVelocityTarget": "impctl.hybrid",
    "SwitchRobot": "impctl.hybrid",
    "Terminate": "impctl.hybrid",
    "UnlockJoints": "impctl.hybrid",
    "VelocityJump": "impctl.hybrid",
    "ZeroTorque": "impctl.hybrid",
    "energy_jump": "impctl.impulse",
    "impulse_line": "impctl.impulse",
    "impulse_vector": "impctl.impulse",
    "jump_from_active_velocities": "impctl.impulse",
    "jump_from_passive_velocities": "impctl.impulse",
    "partition": "impctl.impulse",
    "Robot": "impctl.robot",
    "bundled_robots": "impctl.robot",
    "load_robot": "impctl.robot",
    "SimOptions": "impctl.simulate",
    "integrate_flow": "impctl.simulate",
    "simulate": "impctl.simulate",
    "ImpulseEvent": "impctl.trajectory",
    "Trajectory": "impctl.trajectory",
    "Policy": "impctl.policies",
    # built from a scenario on the runner floor, re-exported lazily (no library import of it)
    "policy": "impctl.runners.policy",
    "scenario_controller": "impctl.runners.policy",
}

if TYPE_CHECKING:  # pragma: no cover
    from impctl.errors import ImpctlError
    from impctl.hybrid import (
        ActiveVelocityTarget,
        Guard,
        LockJoints,
        PassiveVelocityTarget,
        SwitchRobot,
        Terminate,
        UnlockJoints,
        VelocityJump,
        ZeroTorque,
    )
    from impctl.impulse import (
        energy_jump,
        impulse_line,
        impulse_vector,
        jump_from_active_velocities,
        jump_from_passive_velocities,
        partition,
    )
    from impctl.policies import Policy
    from impctl.robot.loading import load_robot
    from impctl.robot.model import Robot
    from impctl.robot.sources import bundled_robots
    from impctl.simulate import SimOptions, integrate_flow, simulate
    from impctl.trajectory import ImpulseEvent, Trajectory


__getattr__, __dir__ = lazy_names(__name__, globals(), _LAZY)


__all__ = [
    "__version__",
    "ImpctlError",
    "Robot",
    "load_robot",
    "bundled_robots",
    "partition",
    "jump_from_active_velocities",
    "jump_from_passive_velocities",
    "impulse_vector",
    "energy_jump",
    "impulse_line",
    "simulate",
    "integrate_flow",
    "SimOptions",
    "Trajectory",
    "ImpulseEvent",
    "Guard",
    "ActiveVelocityTarget",
    "PassiveVelocityTarget",
    "VelocityJump",
    "SwitchRobot",
    "LockJoints",
    "UnlockJoints",
    "Terminate",
    "ZeroTorque",
    "Policy",
    "policy",
    "scenario_controller",
]
