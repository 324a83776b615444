"""A fixed-step simulation loop that drives a policy the way a user's simulator or robot does.

``run_loop(robot, policy, q0, v0, t_end, control_period=1e-3)`` samples the state every
``control_period`` seconds (optionally with Gaussian noise on the measured angles), asks the
policy for a torque and holds it constant over the period (zero-order hold) while the plant —
any :class:`~impctl.robot.model.Robot`, e.g. one with perturbed link parameters — is integrated by
RK4 or semi-implicit (symplectic) Euler with ``substeps`` steps per period. Nothing here
locates events: the policy sees only the samples. The policy is anything with
``get_control_output(x, t) -> tau`` (generalized torques, shape (nv,)).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.errors import LoopError

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "LoopResult",
    "run_loop",
    "METHODS",
]

FloatArray = NDArray[np.float64]
METHODS = ("rk4", "euler")


@dataclass
class LoopResult:
    """Samples of a fixed-step run (one row per control period).

    Attributes:
        t: Sample times, shape (N,) [s].
        q: True configurations at the samples, shape (N, nq).
        v: True velocities, shape (N, nv).
        tau: Torques held over the period after each sample, shape (N, nv).
        phase: The policy's phase after each sample (if it has ``phase``).
        status: ``"finished"``, ``"stopped"`` (``stop`` returned True) or ``"diverged"``
            (non-finite state).
    """

    t: FloatArray
    q: FloatArray
    v: FloatArray
    tau: FloatArray
    phase: list[str] = field(default_factory=list)
    status: str = "finished"

    @property
    def final_state(self) -> tuple[FloatArray, FloatArray]:
        """(q, v) of the last sample."""
        return self.q[-1], self.v[-1]


def run_loop(
    robot: Robot,
    policy: Any,
    q0: ArrayLike,
    v0: ArrayLike,
    t_end: float,
    *,
    control_period: float = 1e-3,
    substeps: int | None = None,
    method: str = "rk4",
    t0: float = 0.0,
    angle_noise: float = 0.0,
    rng: np.random.Generator | None = None,
    stop: Callable[[float, FloatArray, FloatArray], bool] | None = None,
) -> LoopResult:
    """Drive ``policy`` on ``robot`` with the control held over each period.

    Args:
        robot: The plant (:class:`~impctl.robot.model.Robot`).
        policy: Object with ``get_control_output(x, t)`` returning torques, shape (nv,).
        q0: Initial configuration, shape (nq,) [rad].
        v0: Initial velocity, shape (nv,) [rad/s].
        t_end: Final time [s].
        control_period: Sampling and hold period [s].
        substeps: Integrator steps per period (default: enough for steps ≤ 1 ms).
        method: ``"rk4"`` or ``"euler"`` (semi-implicit: v first, then q with the new v).
        t0: Initial time [s].
        angle_noise: Standard deviation of Gaussian noise added to the measured q [rad].
        rng: Random generator for the noise (default: ``np.random.default_rng(0)``).
        stop: Optional ``stop(t, q, v) -> bool`` checked at each sample (true state).

    Returns:
        :class:`LoopResult`.

    Raises:
        LoopError: Non-positive period, substeps or horizon, negative noise, unknown method.
    """
    if method not in METHODS:
        raise LoopError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not (control_period > 0 and math.isfinite(control_period)):
        raise LoopError(f"control_period must be > 0 s, got {control_period}")
    if not t_end > t0:
        raise LoopError(f"t_end must be > t0 = {t0}, got {t_end}")
    if not angle_noise >= 0:
        raise LoopError(f"angle_noise must be ≥ 0 rad, got {angle_noise}")
    n_sub = max(1, math.ceil(control_period / 1e-3 - 1e-9)) if substeps is None else substeps
    if n_sub < 1:
        raise LoopError(f"substeps must be ≥ 1, got {substeps}")
    q, v = robot.check_state(q0, v0)
    q, v = np.array(q, float), np.array(v, float)
    rng = rng or np.random.default_rng(0)
    h = control_period / n_sub
    n_steps = int(math.ceil((t_end - t0) / control_period - 1e-9))
    nq, nv = robot.nq, robot.nv
    T = np.empty(n_steps + 1)
    Q = np.empty((n_steps + 1, nq))
    Vv = np.empty((n_steps + 1, nv))
    TAU = np.zeros((n_steps + 1, nv))
    phases: list[str] = []
    fd = robot.forward_dynamics
    status = "finished"
    k = 0
    for k in range(n_steps + 1):
        t = t0 + k * control_period
        T[k], Q[k], Vv[k] = t, q, v
        if k == n_steps:
            phases.append(str(getattr(policy, "phase", "")))
            break
        if stop is not None and stop(t, q, v):
            phases.append(str(getattr(policy, "phase", "")))
            status = "stopped"
            break
        qm = q + rng.normal(0.0, angle_noise, nq) if angle_noise > 0 else q
        tau = np.asarray(policy.get_control_output(np.concatenate([qm, v]), t), float)
        TAU[k] = tau
        phases.append(str(getattr(policy, "phase", "")))
        for _ in range(n_sub):
            if method == "rk4":
                a1 = fd(q, v, tau)
                q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
                a2 = fd(q2, v2, tau)
                q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
                a3 = fd(q3, v3, tau)
                q4, v4 = q + h * v3, v + h * a3
                a4 = fd(q4, v4, tau)
                q = q + h / 6.0 * (v + 2 * v2 + 2 * v3 + v4)
                v = v + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
            else:
                v = v + h * fd(q, v, tau)
                q = q + h * v
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            status = "diverged"
            k += 1
            T[k], Q[k], Vv[k] = t + control_period, q, v
            phases.append(str(getattr(policy, "phase", "")))
            break
    m = k + 1
    return LoopResult(T[:m], Q[:m], Vv[:m], TAU[:m], phases[:m], status)
