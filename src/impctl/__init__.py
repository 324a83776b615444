"""impctl: impulsive control of underactuated mechanical systems.

The robot is a URDF (+ TOML sidecar) loaded through Pinocchio (:class:`Robot`); impulses are
computed from the block partition of the mass matrix (:mod:`impctl.impulse`); controllers
(:mod:`impctl.control`) run in the hybrid simulator (:func:`simulate`) and produce a
:class:`Trajectory`.
"""

from impctl._version import __version__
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
from impctl.policies import Policy, policy, scenario_controller
from impctl.robot import Robot, bundled_robots, load_robot
from impctl.simulate import SimOptions, integrate_flow, simulate
from impctl.trajectory import ImpulseEvent, Trajectory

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
