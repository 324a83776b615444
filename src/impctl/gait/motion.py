"""The motion of a biped constrained to a gait step, and the torques that produce it.

With the actuated seed coordinates tied to the passive one, q_seed = Φ(s) (Eq. 7.13), the
passive row of M q̈ + N q̇ + G = S τ (Eq. 7.1; in the URDF's coordinates the passive generalized
force is zero, which is the sum of the rows of Eq. 7.1 with T of Eq. 7.33 — the seed's
𝕹/𝔻 of Eq. 7.38) reduces to

    α(s) s̈ + β(s) ṡ² + γ(s) = 0,   α = M_p q',  β = M_p q'' + [N(q, q') q']_p,  γ = G_p,

a linear ODE in z = ṡ²: dz/ds = −2 (β z + γ)/α. impctl integrates it in s (DOP853, rtol 1e-12;
the stall and singularity events are located on each step's dense output by
:func:`impctl.events.locate_crossing`) together with t(s), the actuator work W = ∫ τ^θ ds
(Eq. 7.46, with τ^θ = Σ_j τ_j dq_j/ds over the actuated URDF joints — the motor angles) and
∫|τ^θ| ds. The step fails if ṡ reaches zero before s_f (Fig. 7.3: "θ̇ changes sign before the
step is completed"). Torques along the motion are the inverse dynamics τ = (M q̈ + h)_active
with q̈ = q'' ṡ² + q' s̈ (Figs. 7.4, 7.8, 7.11, 7.14).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import DOP853, OdeSolution

from impctl.errors import GaitError
from impctl.events import crossed, locate_crossing
from impctl.gait.trajectory_family import GaitStep
from impctl.robot.model import Robot

__all__ = ["StepMotion", "constrained_motion", "reduced_coefficients"]

FloatArray = NDArray[np.float64]


@dataclass
class StepMotion:
    """A step of constrained motion, sampled in s.

    Attributes:
        completed: True if s reached s_f with ṡ never vanishing.
        singular: True if the step stopped where α(s) = 0 (the passive row cannot be solved
            for s̈; the constraint cannot be imposed there).
        s: Passive coordinate samples [rad], shape (N,).
        t: Time [s], shape (N,).
        q, v, a: URDF coordinates, velocities, accelerations, shape (N, nv).
        q_seed, v_seed: The same in the seed's coordinates.
        tau: Active (motor) torques, shape (N, na) [N·m].
        tau_passive: Passive generalized force by inverse dynamics (≈ 0), shape (N,).
        tau_theta: τ^θ(s) = Σ τ_j dq_j/ds (Eq. 7.46) [N·m], shape (N,).
        tau_theta_joint: Its per-joint terms τ_j dq_j/ds, shape (N, na) (Eqs. 7.28–7.29).
        work: W = ∫ τ^θ ds over the step [J] (integrated with the ODE).
        work_abs: ∫ |τ^θ| ds [J].
        work_joint: ∫ τ_j dq_j over the step, per actuated joint [J], shape (na,).
        sdot_i, sdot_f: ṡ at the beginning and end [rad/s].
        s_end: s where the integration stopped (s_f if completed).
        duration: Step time [s].
    """

    completed: bool
    singular: bool
    s: FloatArray
    t: FloatArray
    q: FloatArray
    v: FloatArray
    a: FloatArray
    q_seed: FloatArray
    v_seed: FloatArray
    tau: FloatArray
    tau_passive: FloatArray
    tau_theta: FloatArray
    tau_theta_joint: FloatArray
    work: float
    work_abs: float
    work_joint: FloatArray
    sdot_i: float
    sdot_f: float
    s_end: float
    duration: float


def _single_passive(robot: Robot) -> int:
    if len(robot.passive_idx) != 1:
        raise GaitError(
            f"gait design needs exactly one passive coordinate (the stance ankle); "
            f"{robot.name} has {robot.passive_names}"
        )
    return int(robot.passive_idx[0])


def _urdf_path(robot: Robot, step: GaitStep, s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    Ti = robot._seed_T_inv  # q = T⁻¹ (q_seed − c)
    return (
        Ti @ (step.phi(s) - robot.seed_c),
        Ti @ step.dphi(s),
        Ti @ step.ddphi(s),
    )


def reduced_coefficients(robot: Robot, step: GaitStep, s: float) -> tuple[float, float, float]:
    """(α, β, γ) of α s̈ + β ṡ² + γ = 0 at s (module docstring)."""
    p = _single_passive(robot)
    q, dq, ddq = _urdf_path(robot, step, s)
    M = robot.mass_matrix(q)
    G = robot.gravity(q)
    nq = robot.bias(q, dq) - G  # N(q, q') q'
    return float(M[p] @ dq), float(M[p] @ ddq + nq[p]), float(G[p])


def _state_at(robot: Robot, step: GaitStep, s: float, z: float, sign: float):
    q, dq, ddq = _urdf_path(robot, step, s)
    M = robot.mass_matrix(q)
    G = robot.gravity(q)
    nq = robot.bias(q, dq) - G
    p = _single_passive(robot)
    alpha = float(M[p] @ dq)
    beta = float(M[p] @ ddq + nq[p])
    sdd = -(beta * z + G[p]) / alpha
    sd = sign * math.sqrt(max(z, 0.0))
    v = dq * sd
    a = ddq * z + dq * sdd
    gen = M @ a + z * nq + G  # M q̈ + N(q, q̇) q̇ + G, with N(q, q̇) q̇ = z N(q, q') q'
    return q, v, a, gen, dq, alpha, sdd


def constrained_motion(
    robot: Robot,
    step: GaitStep,
    sdot_i: float,
    n_samples: int = 401,
    rtol: float = 1e-12,
) -> StepMotion:
    """Integrate the motion of ``robot`` constrained to ``step`` from ṡ(s_i) = sdot_i.

    Args:
        robot: A robot with one passive coordinate whose seed coordinates start with it.
        step: The gait step Φ(s).
        sdot_i: Initial passive velocity [rad/s]; its sign must move s towards s_f.
        n_samples: Samples in s for the returned arrays.
        rtol: Relative tolerance of the integration in s.

    Raises:
        GaitError: Wrong number of coordinates, ṡ_i of the wrong sign, or α(s) = 0 on the way.
    """
    if step.n != robot.nv:
        raise GaitError(f"the step has {step.n} coordinates but {robot.name} has {robot.nv}")
    direction = math.copysign(1.0, step.s_f - step.s_i)
    if sdot_i * direction <= 0.0:
        raise GaitError(
            f"initial passive velocity {sdot_i} rad/s does not move s from {step.s_i:.4f} "
            f"towards {step.s_f:.4f}; its sign must be {'+' if direction > 0 else '-'}"
        )
    act = robot.active_idx

    def rhs(s: float, y: FloatArray) -> FloatArray:
        z = y[0]
        q, v, a, gen, dq, alpha, sdd = _state_at(robot, step, s, z, direction)
        ttheta_j = gen[act] * dq[act]
        ttheta = float(np.sum(ttheta_j))
        return np.concatenate(([2.0 * sdd, ttheta, direction * abs(ttheta)], ttheta_j))

    def stall(s: float, y: FloatArray) -> float:
        return y[0]  # ṡ² = 0: the passive velocity changes sign (Fig. 7.3)

    alpha_i = reduced_coefficients(robot, step, step.s_i)[0]
    if abs(alpha_i) < 1e-9:
        raise GaitError(f"the reduced dynamics is singular (α = 0) at s_i = {step.s_i} rad")

    def singular(s: float, y: FloatArray) -> float:
        # α → 0 makes s̈ unbounded; stop when |α| falls to 1e-3 of its initial value
        return reduced_coefficients(robot, step, s)[0] / alpha_i - 1e-3

    y0 = np.concatenate(([sdot_i**2, 0.0, 0.0], np.zeros(len(act))))
    sol = _integrate_until(
        rhs, step.s_i, y0, step.s_f, ((stall, -1), (singular, 0)), rtol=rtol, atol=1e-14,
        max_step=abs(step.s_f - step.s_i) / 50.0,
    )  # fmt: skip
    completed = sol.status == 0
    # status −1: the step size collapsed, i.e. s̈ grows without bound (α → 0): singular too
    is_singular = bool(sol.status == -1 or sol.event == 1)
    if sol.sol is None:
        raise GaitError(f"the constrained motion cannot start at s = {step.s_i}: {sol.message}")
    s_end = float(sol.t[-1])
    ss = np.linspace(step.s_i, s_end, n_samples)
    Y = sol.sol(ss)
    times = _times(sol.sol, ss)
    nv = robot.nv
    Q, V, A, TAU, TP, TT, TTJ = [], [], [], [], [], [], []
    for k, s in enumerate(ss):
        q, v, a, gen, dq, _, _ = _state_at(robot, step, float(s), float(Y[0, k]), direction)
        Q.append(q)
        V.append(v)
        A.append(a)
        TAU.append(gen[act])
        TP.append(float(gen[robot.passive_idx[0]]))
        TTJ.append(gen[act] * dq[act])
        TT.append(float(np.sum(gen[act] * dq[act])))
    Q_, V_ = np.array(Q), np.array(V)
    yend = sol.y[:, -1]
    return StepMotion(
        completed=completed,
        singular=is_singular,
        s=ss,
        t=times,
        q=Q_,
        v=V_,
        a=np.array(A).reshape(-1, nv),
        q_seed=Q_ @ robot.seed_T.T + robot.seed_c,
        v_seed=V_ @ robot.seed_T.T,
        tau=np.array(TAU),
        tau_passive=np.array(TP),
        tau_theta=np.array(TT),
        tau_theta_joint=np.array(TTJ),
        work=float(yend[1]),
        work_abs=float(yend[2]),
        work_joint=np.array(yend[3:]),
        sdot_i=float(sdot_i),
        sdot_f=float(direction * math.sqrt(max(yend[0], 0.0))),
        s_end=s_end,
        duration=float(times[-1]),
    )


@dataclass
class _Integration:
    """What :func:`_integrate_until` returns (the fields of ``solve_ivp``'s result it needs)."""

    t: FloatArray
    y: FloatArray
    sol: OdeSolution | None  # None if not a single step was accepted
    status: int  # 0: reached the end, 1: stopped at an event, −1: integrator failure
    event: int | None  # index of the event that stopped it
    message: str


def _integrate_until(rhs, t0: float, y0: FloatArray, t_bound: float, events, **options):
    """DOP853 from t0 towards t_bound, stopped at the first event (guard, direction) crossed.

    Guards are checked after every accepted step; a crossing is located on that step's dense
    output by :func:`impctl.events.locate_crossing` (direction in integration order, as in
    :func:`impctl.events.crossed`), and the state returned there is the dense output's.
    """
    solver = DOP853(rhs, t0, y0, t_bound, **options)
    tol = 4.0 * float(np.finfo(float).eps)  # as SciPy's own event location
    ts, ys, dense = [float(t0)], [np.array(y0, dtype=float)], []
    g_prev = [float(g(t0, y0)) for g, _ in events]
    status, event, message = None, None, "the integration reached its end"
    while status is None:
        message = solver.step() or message
        if solver.status == "failed":
            status = -1
            break
        t_old, t_new = float(solver.t_old), float(solver.t)
        seg = solver.dense_output()
        g_new = [float(g(t_new, solver.y)) for g, _ in events]
        first = None
        for k, (g, d) in enumerate(events):
            if crossed(g_prev[k], g_new[k], d):
                c = locate_crossing(
                    g, seg, t_old, t_new, state_before=ys[-1], state_after=solver.y,
                    g_before=g_prev[k], g_after=g_new[k], tol=tol * (1.0 + abs(t_new)),
                )  # fmt: skip
                if first is None or (c.t - first[1].t) * (t_new - t_old) < 0:
                    first = (k, c)
        dense.append(seg)  # on failure nothing is appended: the failed step is not accepted
        if first is not None:
            status, event = 1, first[0]
            ts.append(first[1].t)
            ys.append(np.asarray(first[1].state, dtype=float))
            message = "a termination event occurred"
            break
        ts.append(t_new)
        ys.append(np.array(solver.y))
        g_prev = g_new
        if solver.status == "finished":
            status = 0
    t_arr = np.array(ts)
    return _Integration(
        t=t_arr, y=np.array(ys).T, sol=OdeSolution(t_arr, dense) if dense else None,
        status=status, event=event, message=message,
    )  # fmt: skip


def _times(sol: OdeSolution, ss: FloatArray) -> FloatArray:
    """t(s) = ∫ |ds| / ṡ by Gauss–Legendre quadrature between samples (ṡ = √z).

    The integrand 1/√z is singular only where z → 0, i.e. at the end of a failed step, where
    the quadrature stays finite (t is then the time to the stall, a lower bound).
    """
    x, w = np.polynomial.legendre.leggauss(16)
    out = np.zeros(len(ss))
    for k in range(1, len(ss)):
        a, b = ss[k - 1], ss[k]
        nodes = 0.5 * (b - a) * x + 0.5 * (a + b)
        z = np.maximum(sol(nodes)[0], 1e-300)
        out[k] = out[k - 1] + 0.5 * abs(b - a) * float(np.sum(w / np.sqrt(z)))
    return out
