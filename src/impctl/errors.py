"""The exception tree of impctl.

Every error a user can cause is an :class:`ImpctlError`; subclasses also inherit the
built-in exception that fits, so ``except ValueError`` keeps working. Messages are one
line and name what is wrong and what would be valid. The CLI prints ``impctl: <message>``
and exits with status 2 for any of them.
"""

from __future__ import annotations

__all__ = [
    "ImpctlError",
    "RobotDescriptionError",
    "RobotNotFoundError",
    "SidecarError",
    "StateError",
    "ScenarioError",
    "SimulationError",
    "LibraryError",
    "UnreachableTargetError",
    "SystemDescriptionError",
    "OutputPathError",
    "ParallelError",
    "SchedulerError",
]


class ImpctlError(Exception):
    """Base class of every error impctl raises on bad input or an impossible request."""


class RobotDescriptionError(ImpctlError, ValueError):
    """A URDF is malformed, physically invalid (e.g. inertia not positive definite) or unusable."""


class RobotNotFoundError(ImpctlError, FileNotFoundError):
    """Neither a bundled robot name nor an existing URDF path."""


class SidecarError(ImpctlError, ValueError):
    """The TOML sidecar of a robot names an unknown joint or frame, or is malformed."""


class StateError(ImpctlError, ValueError):
    """A state vector has the wrong length or contains NaN or infinity."""


class ScenarioError(ImpctlError, ValueError):
    """A scenario file or a ``--set`` override is malformed or names an unknown key."""


class SimulationError(ImpctlError, RuntimeError):
    """The hybrid simulation could not proceed (integrator failure, Zeno behaviour...)."""


class LibraryError(ImpctlError, ValueError):
    """A safe-fall library is empty, stale (built for another robot or parameters) or corrupt."""


class UnreachableTargetError(ImpctlError, ValueError):
    """A requested target (e.g. a fall direction) cannot be reached; the closest one is attached."""

    def __init__(self, message: str, closest: float | None = None) -> None:
        super().__init__(message)
        self.closest = closest


class SystemDescriptionError(ImpctlError, ValueError):
    """A linear system description is improper, not SISO, or has invalid parameters."""


class RobotModelWarning(UserWarning):
    """A URDF was modelled with an assumption the user should know (e.g. a regularised inertia)."""
class OutputPathError(ImpctlError, ValueError):
    """An output path cannot be written (a directory, a missing device, too long, not writable)."""
class ParallelError(ImpctlError, ValueError):
    """A worker count or a Dask scheduler address is invalid (the valid range is named)."""


class SchedulerError(ImpctlError, ConnectionError):
    """A Dask scheduler cannot be reached, or its cluster was lost during a run."""
