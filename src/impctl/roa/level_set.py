"""Level sets of a Lyapunov function: sampling Ω_c = {V ≤ c} and checking V̇ < 0 on it.

Sec. 4.3 estimates the region of attraction of a stabiliser by a level set Ω_c on which V̇ < 0
(without the equilibrium); Sec. 4.4 decides membership of the region of attraction by
simulation. These are the two tests, shared by the ROA maps (:func:`impctl.roa.maps.sublevel_check`)
and the swing-up's verified hand-over (:mod:`impctl.swingup.handover`):

* :func:`scale_to_level` — states on the level set V = c along given directions, for any V
  (secant steps on the scale);
* :func:`ellipsoid_states` — states of Ω_c of a quadratic V = x̃ᵀ P x̃, uniform in its volume,
  optionally some on its boundary;
* :func:`vdot_check` — V̇ (or V̇/V) at such states: how many are negative, and the largest;
* :func:`closed_loop_rhs` — the saturated closed loop of a linear controller as ẋ = f(x̃, t);
* :func:`rollout_converges` — Sec. 4.4's test for one state: does the closed loop of a linear
  state feedback, torque saturated, converge from it?
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from impctl.linear import LinearStateFeedback
    from impctl.robot.model import Robot

__all__ = [
    "closed_loop_rhs",
    "LevelSetCheck",
    "scale_to_level",
    "ellipsoid_states",
    "vdot_check",
    "rollout_converges",
]

FloatArray = NDArray[np.float64]


def scale_to_level(
    V: Callable[[FloatArray], float], directions: ArrayLike, level: float, steps: int = 3
) -> FloatArray:
    """States s·d with V(s·d) ≈ ``level``, one per direction d.

    From s = 1e-3, each step multiplies s by √(level / V(s·d)) (exact for a quadratic V, a
    secant step on log V otherwise).

    Args:
        V: The Lyapunov function of the state error x̃, shape (2n,).
        directions: Directions d, shape (m, 2n).
        level: c.
        steps: Secant steps.

    Returns:
        The states, shape (m, 2n).
    """
    out = []
    for d in np.asarray(directions, float):
        s = 1e-3
        for _ in range(steps):
            val = V(s * d)
            s *= math.sqrt(level / val) if val > 0 else 1.0
        out.append(s * d)
    return np.asarray(out, float).reshape(np.shape(directions))


def ellipsoid_states(
    P: ArrayLike, level: float, n: int, rng: np.random.Generator, n_boundary: int = 0
) -> FloatArray:
    """``n`` states of Ω_c = {x̃ᵀ P x̃ ≤ c}, uniform in its volume; the first ``n_boundary`` on V = c.

    Directions are uniform on the sphere (normal samples, normalised) mapped onto the
    ellipsoid by L⁻ᵀ (P = L Lᵀ); radii are u^(1/dim), u uniform (the radii of the boundary
    states are drawn too, then set to 1, so ``rng`` advances alike).

    Args:
        P: Positive definite matrix of V, shape (dim, dim).
        level: c > 0.
        n: Number of states.
        rng: The generator (drawn from: n·dim normals, then n uniforms).
        n_boundary: States on the boundary, where V̇ ≥ 0 first appears.

    Returns:
        The states x̃, shape (n, dim).
    """
    P = np.asarray(P, float)
    dim = P.shape[0]
    Linv_t = np.linalg.inv(np.linalg.cholesky(P)).T  # x = L⁻ᵀ z has V = |z|²
    z = rng.normal(size=(n, dim))
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    r = rng.uniform(size=(n, 1)) ** (1.0 / dim)
    r[:n_boundary] = 1.0
    return np.asarray((math.sqrt(level) * r * z) @ Linv_t.T, float)


@dataclass(frozen=True)
class LevelSetCheck:
    """V̇ at sampled states of a level set (:func:`vdot_check`).

    Attributes:
        n: States checked (fewer than given when the check stopped at a violation).
        n_negative: States with V̇ < 0.
        worst: The largest V̇/V (V given) or V̇ over the states checked.
    """

    n: int
    n_negative: int
    worst: float

    @property
    def holds(self) -> bool:
        """V̇ < 0 at every state checked."""
        return self.n_negative == self.n

    @property
    def fraction_negative(self) -> float:
        """Share of the states checked with V̇ < 0."""
        return self.n_negative / self.n if self.n else math.nan


def vdot_check(
    Vdot: Callable[[FloatArray], float],
    states: Iterable[FloatArray],
    *,
    V: Callable[[FloatArray], float] | None = None,
    stop_at_violation: bool = False,
) -> LevelSetCheck:
    """Whether V̇ < 0 at each of ``states`` (of a level set: V = c, or inside Ω_c).

    Args:
        Vdot: V̇ along the closed loop at a state error x̃.
        states: The states x̃.
        V: If given, V̇/V is evaluated (scale-free; its sign is V̇'s where V > 0).
        stop_at_violation: Stop at the first state with V̇ ≥ 0 (for a yes/no answer).

    Returns:
        The counts and the largest value.
    """
    n = neg = 0
    worst = -math.inf
    for x in states:
        val = Vdot(x) / V(x) if V is not None else Vdot(x)
        n += 1
        neg += val < 0.0
        worst = max(worst, val)
        if stop_at_violation and not val < 0.0:
            break
    return LevelSetCheck(n, int(neg), float(worst))


def closed_loop_rhs(
    robot: Robot, feedback: LinearStateFeedback, torque_limit: float
) -> Callable[[FloatArray, float], FloatArray]:
    """ẋ = (v, v̇) of ``feedback`` about its equilibrium, torque clipped at ±``torque_limit``.

    x is the state error x̃ = (q − q_eq, v). The same arithmetic as ``feedback(t, q, v)`` and
    :meth:`~impctl.robot.model.Robot.forward_dynamics`, step for step (so the verified levels
    do not move by a rounding), with the controller's attributes read once: the level checks
    evaluate it hundreds of thousands of times, where attribute look-ups and ``np.clip``'s
    wrapper cost more than the dynamics.
    """
    n = robot.nv
    q_eq = np.asarray(feedback.q_eq, float)
    tau_eq = np.asarray(feedback.tau_eq, float)
    K = np.asarray(feedback.K, float)
    wrap = np.asarray(feedback.angle_wrap, dtype=int)
    inner = math.inf if feedback.tau_max is None else float(feedback.tau_max)
    lim = float(torque_limit)
    S = robot.S
    dynamics = robot.forward_dynamics
    two_pi = 2.0 * math.pi

    def f(x: FloatArray, t: float) -> FloatArray:
        q, v = q_eq + x[:n], x[n:]
        dq = q - q_eq
        if wrap.size:
            dq[wrap] = (dq[wrap] + math.pi) % two_pi - math.pi
        u = tau_eq - K @ np.concatenate([dq, v])
        u = np.minimum(np.maximum(u, -inner), inner)
        u = np.minimum(np.maximum(u, -lim), lim)
        return np.concatenate([v, dynamics(q, v, S @ u)])

    return f


def rollout_converges(
    robot: Robot,
    feedback: LinearStateFeedback,
    P: FloatArray,
    x0: FloatArray,
    torque_limit: float,
    horizon: float,
    drop: float = 1e-4,
) -> bool:
    """Whether the closed loop from x̃0 reaches V < drop · V(x̃0) within ``horizon`` s (Sec. 4.4).

    The loop is ``feedback`` about its equilibrium, torque clipped at ±``torque_limit``,
    integrated by :func:`scipy.integrate.odeint` (LSODA) and read at 9 times. This driver stays
    beside :func:`impctl.simulate.simulate` (which the ROA maps use for supervised runs)
    because the loop is one smooth vector field with no guards, resets or phases for the hybrid
    simulator's event loop to handle, asked thousands of times while one level is verified;
    and another integrator would move the verified levels the swing-up scenarios report. A
    loop that blows up (odeint fails, or V grows 1e3-fold) does not converge.

    Args:
        robot: The model (:class:`~impctl.robot.model.Robot`) the controller is designed on.
        feedback: The linear controller (its ``error`` wraps angles).
        P: Matrix of V = x̃ᵀ P x̃, shape (2n, 2n).
        x0: Initial state error x̃0, shape (2n,).
        torque_limit: Saturation [N·m] (∞: none).
        horizon: Simulated time [s].
        drop: Required fall of V.
    """
    from scipy.integrate import odeint

    n = robot.nv
    V0 = float(x0 @ P @ x0)
    fb = feedback
    f = closed_loop_rhs(robot, fb, torque_limit)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a diverging loop makes odeint complain: not converged
        xs, info = odeint(
            f, x0, np.linspace(0.0, horizon, 9), rtol=1e-6, atol=1e-8, mxstep=5000, full_output=True
        )
    if info.get("message") != "Integration successful." or not np.all(np.isfinite(xs)):
        return False
    err = np.array([fb.error(fb.q_eq + x[:n], x[n:]) for x in xs])
    Vs = np.einsum("ij,jk,ik->i", err, P, err)
    return bool(Vs[-1] < drop * V0 and np.max(Vs) < 1e3 * max(V0, 1.0))
