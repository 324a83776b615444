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
    "MeshRefusedError",
    "RobotNotFoundError",
    "SidecarError",
    "StateError",
    "ScenarioError",
    "SimulationError",
    "LibraryError",
    "RegionError",
    "OutsideRegionError",
    "UnreachableTargetError",
    "UnpromisedLandingError",
    "SystemDescriptionError",
    "OutputPathError",
    "ParallelError",
    "SchedulerError",
    "RoaConfigError",
    "RoaMapError",
    "ControllerNotStartedError",
    "HandoverError",
    "SweepError",
    "GaitError",
    "EventLocationError",
    "AnimationError",
    "MeshDecimationError",
    "RoaCliError",
    "SweepCliError",
    "RobustnessCliError",
    "LoopError",
    "PolicyError",
    "UnknownOptionError",
    "AdaptationError",
    "RobustnessError",
    "MissingExtraError",
    "DaskMissingError",
    "ContactEngineMissingError",
    "ContactModelError",
    "OcpSolverError",
    "OcpSolverMissingError",
    "CrocoddylMismatchError",
    "RobotModelWarning",
    "StudyInterrupted",
]


class ImpctlError(Exception):
    """Base class of every error impctl raises on bad input or an impossible request."""


class RobotDescriptionError(ImpctlError, ValueError):
    """A URDF is malformed, physically invalid (e.g. inertia not positive definite) or unusable."""


class MeshRefusedError(RobotDescriptionError):
    """A URDF mesh comes from outside the places a mesh may come from, or is not a mesh file.

    The places are the URDF's own package tree and the explicitly named package roots (see
    :mod:`impctl.robot._urdf_visuals`). An animation leaves such a mesh out and lists it.
    """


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


class RegionError(LibraryError):
    """A library's region of initial states is declared wrongly (negative, NaN, too large)."""


class OutsideRegionError(LibraryError):
    """A state lies outside the region of initial states a library was built for.

    Attributes:
        excess: Largest |x − centre| / half-width over the coordinates (> 1 outside).
    """

    def __init__(self, message: str, excess: float) -> None:
        super().__init__(message)
        self.excess = excess


class UnreachableTargetError(ImpctlError, ValueError):
    """A requested target (e.g. a fall direction) cannot be reached; the closest one is attached.

    Attributes:
        closest: The closest reachable target (e.g. the fall direction ψ_E [deg]), if known.
        closest_change: The closest reachable change of the target from its reference
            (e.g. the fall direction change [deg]), if known.
        range_deg: The reachable range ``(low, high)`` of that change [deg], if known.
    """

    def __init__(
        self,
        message: str,
        closest: float | None = None,
        *,
        closest_change: float | None = None,
        range_deg: tuple[float, float] | None = None,
    ) -> None:
        super().__init__(message)
        self.closest = closest
        self.closest_change = closest_change
        self.range_deg = range_deg


class UnpromisedLandingError(UnreachableTargetError):
    """A landing direction the floor planner does not promise from this detection state.

    Attributes:
        intervals: The promised changes as disjoint intervals ``[(low, high), ...]`` [deg].
    """

    def __init__(self, message: str, intervals: list[tuple[float, float]]) -> None:
        lo = min((a for a, _ in intervals), default=None)
        hi = max((b for _, b in intervals), default=None)
        rng = None if lo is None or hi is None else (lo, hi)
        super().__init__(message, range_deg=rng)
        self.intervals = list(intervals)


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


class RoaConfigError(ImpctlError, ValueError):
    """A supervisor or search option is out of range."""


class RoaMapError(ImpctlError, ValueError):
    """Bad arguments to a ROA map (box, grid size, scheduler address)."""


class ControllerNotStartedError(ImpctlError, RuntimeError):
    """A :class:`StagedController` was used before :meth:`StagedController.start`."""


class HandoverError(ImpctlError, ValueError):
    """A hand-over option is out of range (fraction, level, stage index)."""


class SweepError(ImpctlError, ValueError):
    """Bad sweep or saturated-impulse arguments (cap, gain, tolerance, factors)."""


class GaitError(ImpctlError, ValueError):
    """A gait cannot be designed or evaluated.

    Bad parameters, an unknown robot family, or a boundary-value problem without a solution;
    the message says which and what is valid.
    """


class EventLocationError(ImpctlError, ValueError):
    """The guard does not change sign on the bracket, or is not finite there."""


class AnimationError(ImpctlError, ValueError):
    """An animation request is malformed (no frames, bad fps or opacity, mismatched shapes)."""


class MeshDecimationError(ImpctlError, ImportError):
    """Mesh decimation (``mesh_max_faces=``) was requested but ``fast-simplification`` is absent."""


class RoaCliError(ImpctlError, ValueError):
    """Bad ``roa-map`` arguments (unknown robot/scenario, malformed box)."""


class SweepCliError(ImpctlError, ValueError):
    """Malformed sweep command-line arguments."""


class RobustnessCliError(ImpctlError, ValueError):
    """Malformed ``impctl robustness`` arguments."""


class LoopError(ImpctlError, ValueError):
    """A loop option is out of range."""


class PolicyError(ImpctlError, ValueError):
    """A policy option is out of range, or the controller asks for a reset no torque realises."""


class UnknownOptionError(PolicyError, TypeError):
    """A policy was given an option (or scenario parameter) it does not know.

    Args:
        message: The one-line message (names the unknown options and the valid ones).
        unknown: The unknown names, sorted.
        valid: Every valid name, sorted.
    """

    def __init__(self, message: str, unknown: tuple[str, ...], valid: tuple[str, ...]) -> None:
        super().__init__(message)
        self.unknown = unknown
        self.valid = valid


class AdaptationError(ImpctlError, ValueError):
    """Energy identification or adaptation cannot apply: not a 2R chain, or a bad option."""


class RobustnessError(ImpctlError, ValueError):
    """A robustness option is out of range or names an unknown case."""


class MissingExtraError(ImpctlError, ImportError):
    """A feature needs an optional extra that is not installed (the install command named)."""


class DaskMissingError(ParallelError, MissingExtraError):
    """``--scheduler`` needs Dask distributed, which is not installed."""


class ContactEngineMissingError(MissingExtraError):
    """``impctl safe-fall validate`` needs MuJoCo, which is not installed."""


class ContactModelError(ImpctlError, ValueError):
    """The robot cannot be put on a floor (no stance-foot collision geometry, bad friction)."""


class OcpSolverError(ImpctlError, ValueError):
    """An unknown optimal-control solver was asked for (the valid names are given)."""


class OcpSolverMissingError(OcpSolverError, MissingExtraError):
    """The Crocoddyl OCP solver was asked for but ``import crocoddyl`` fails (install named)."""


class CrocoddylMismatchError(ImpctlError, RuntimeError):
    """Crocoddyl's compiled dynamics disagree with Pinocchio's: a binary mismatch (pairing named).

    Attributes:
        aba_error: Relative difference of the free forward dynamics from ``pin.aba``.
        contact_error: Relative difference of the contact dynamics from a KKT solve (nan if
            not compared).
    """

    def __init__(self, message: str, *, aba_error: float, contact_error: float) -> None:
        super().__init__(message)
        self.aba_error = aba_error
        self.contact_error = contact_error


class StudyInterrupted(KeyboardInterrupt):
    """A long study was interrupted (Ctrl-C); it carries what it had finished.

    Not an :class:`ImpctlError` (nothing was wrong with the input): the command line writes the
    finished part and exits with status 130, as for any interrupt.

    Attributes:
        rows: The study's result over the runs that finished (same form as a full result).
        done: Runs finished.
        total: Runs asked for.
    """

    def __init__(self, rows: list[dict[str, object]], done: int, total: int) -> None:
        super().__init__(f"interrupted after {done}/{total} runs")
        self.rows = rows
        self.done = done
        self.total = total
