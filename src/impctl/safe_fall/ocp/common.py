"""What the safe-fall OCP's two solvers share (SLSQP in ``problem``, box-FDDP in ``box_fddp``).

The result of a solve, the fall angles φ and ψ with their gradients (Eqs. 5.4, 5.17), the task
a solver works on (:class:`FallTask`, implemented by :class:`~impctl.safe_fall.ocp.problem.FallOCP`)
and the choice of the solver (Crocoddyl is optional).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import OcpSolverError, OcpSolverMissingError

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "CROCODDYL_INSTALL",
    "SOLVERS",
    "FallTask",
    "OcpResult",
    "crocoddyl_available",
    "fall_angles",
    "import_crocoddyl",
    "resolve_solver",
    "set_threads",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class OcpResult:
    """One solved optimal-control problem.

    Attributes:
        change_deg: ψ_E − ψ_ref reached [deg].
        torques: Knot torques, shape (n_knots, n_a) [N·m].
        t_E: Time from φ̄_A to φ̄_E [s].
        impulse_Nms: ∫|τ| dt per joint [N·m·s] (compare with the impulse sets' impulses).
        work_J: Positive mechanical work of the motors ∫ max(τ·v_a, 0) dt [J].
        max_torque_ratio: max |τ| / the torque box (``effort_factor`` × effort);
            max_velocity_ratio: max |v_a| / velocity limit.
        solve_seconds: Wall time of the solve [s]; rollouts: simulated falls used.
        success: SLSQP's flag; message: its message.
        iterations: Solver iterations; kkt_residual: first-order residual (SLSQP: module
            docstring, deg per normalised torque; Crocoddyl: its stopping criterion).
        solver: ``"slsqp"`` or ``"crocoddyl"``.
        predicted_change_deg: The change the solver's own transcription predicts (Crocoddyl:
            ψ(q_T) at the end of its horizon; SLSQP: the replay itself) [deg].
    """

    change_deg: float
    torques: FloatArray
    t_E: float
    impulse_Nms: FloatArray
    work_J: float
    max_torque_ratio: float
    max_velocity_ratio: float
    solve_seconds: float
    rollouts: int
    success: bool
    message: str
    iterations: int = 0
    kkt_residual: float = math.nan
    solver: str = "slsqp"
    predicted_change_deg: float = math.nan


#: The OCP solvers ``FallOCP(solver=...)`` accepts.
SOLVERS = ("auto", "crocoddyl", "slsqp")


def fall_angles(
    model: pin.Model, data: pin.Data, q: FloatArray, c0: FloatArray, *, gradient: bool = False
) -> tuple[float, float] | tuple[float, float, FloatArray, FloatArray]:
    """Lean angle φ and fall direction ψ of the COM about the pivot c0 (Eqs. 5.4, 5.17).

    With r = c(q) − c0: φ = atan2(‖r_xy‖, r_z), ψ = atan2(r_y, r_x). With ``gradient``, also
    ∂φ/∂q and ∂ψ/∂q (shape (nv,)) from J = ``pin.jacobianCenterOfMass``:
    ∂ψ = (r_x J_y − r_y J_x) / ‖r_xy‖², ∂φ = (r_z ∂ρ − ρ J_z) / ‖r‖², ∂ρ = (r_x J_x + r_y J_y) / ρ.
    """
    if not gradient:
        r = pin.centerOfMass(model, data, q) - c0
        return math.atan2(math.hypot(r[0], r[1]), r[2]), math.atan2(r[1], r[0])
    J = pin.jacobianCenterOfMass(model, data, q)
    r = data.com[0] - c0
    rho2 = r[0] ** 2 + r[1] ** 2
    rho = math.sqrt(rho2)
    dpsi = (r[0] * J[1] - r[1] * J[0]) / rho2
    drho = (r[0] * J[0] + r[1] * J[1]) / rho
    dphi = (r[2] * drho - rho * J[2]) / (rho2 + r[2] ** 2)
    return math.atan2(rho, r[2]), math.atan2(r[1], r[0]), dphi, dpsi


class FallTask(Protocol):
    """The OCP's task as a solver sees it (:class:`~impctl.safe_fall.ocp.problem.FallOCP`)."""

    robot: Robot
    model: pin.Model
    q_A: FloatArray
    v_A: FloatArray
    a: NDArray[np.int64]
    na: int
    effort: FloatArray
    vel: FloatArray
    phi_E: float
    dt: float
    n_knots: int
    c0: FloatArray
    psi_ref: float
    horizon: float
    rollouts: int
    dynamics: str

    def angles(self, q: FloatArray) -> tuple[float, float]:
        """(φ, ψ) of a configuration [rad]."""
        ...

    def rollout(
        self,
        u: FloatArray,
        horizon: float | None = None,
        *,
        n_knots: int | None = None,
        dt: float | None = None,
    ) -> tuple[float, float, FloatArray, FloatArray, float]:
        """The event-based replay of knot torques (see ``FallOCP.rollout``)."""
        ...


#: The install command of the optional solver: the ``ocp`` extra pins Crocoddyl beside the
#: libpinocchio its compiled libraries were built against.
CROCODDYL_INSTALL = "pip install 'impctl[ocp]'"


def crocoddyl_available() -> bool:
    """True when ``import crocoddyl`` works."""
    try:
        import crocoddyl  # noqa: F401
    except ImportError:
        return False
    return True


def import_crocoddyl() -> Any:
    """The ``crocoddyl`` module; :class:`~impctl.errors.OcpSolverMissingError` names the install."""
    try:
        import crocoddyl
    except ImportError as exc:
        raise OcpSolverMissingError(
            f"the Crocoddyl OCP solver is not installed: {CROCODDYL_INSTALL} "
            "(or use --solver slsqp)"
        ) from exc
    return crocoddyl


def resolve_solver(name: str) -> str:
    """``"crocoddyl"`` or ``"slsqp"`` for a requested solver (``"auto"``: Crocoddyl if it imports).

    Raises:
        OcpSolverError: Not one of :data:`SOLVERS`.
        OcpSolverMissingError: ``"crocoddyl"`` without Crocoddyl installed.
    """
    if name not in SOLVERS:
        raise OcpSolverError(f"unknown OCP solver {name!r}: use one of {', '.join(SOLVERS)}")
    if name == "crocoddyl":
        import_crocoddyl()
        return name
    if name == "auto":
        if crocoddyl_available():
            return "crocoddyl"
        sys.stderr.write(
            "impctl: note: Crocoddyl is not installed, the OCP uses SciPy's SLSQP "
            f"({CROCODDYL_INSTALL})\n"
        )
        return "slsqp"
    return name


def set_threads(problem: Any, threads: int) -> int:
    """Ask a ``ShootingProblem`` for ``threads`` OpenMP threads; the number it runs with.

    Crocoddyl 3.2.1's wheel is built with OpenMP over the nodes (a new problem's default: 2
    threads here), but once a problem holding a Python-derived model exists in the process it
    runs every problem on one thread (the GIL) and refuses more with a warning on stderr. More
    than one thread is asked for only where a new problem of the same models still gets more
    than one by default, so a request that cannot be granted is not made and nothing is printed.
    """
    if threads > 1:
        cr = import_crocoddyl()
        fresh = cr.ShootingProblem(problem.x0, [problem.runningModels[0]], problem.terminalModel)
        if fresh.nthreads <= 1:
            return int(problem.nthreads)
    if problem.nthreads != threads:
        problem.nthreads = threads
    return int(problem.nthreads)
