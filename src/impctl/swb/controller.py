"""Disturbance rejection for the Synthetic-Wheel Biped (Chapter 6, Secs. 6.2.3–6.4).

Over 400 lines: the push-recovery controller's phase machine is one unit.

Pieces, each with its equation:

* leg interchange q_new = P q_old, q̇_new = P q̇_old (Eqs. 6.7–6.8), continued on the robot
  whose stance and swing (inner and outer) leg parameters are swapped (Table 6.1);
* swing-leg braking: ψ̇⁺ = 0, θ̇⁺ = θ̇⁻, φ̇⁺ = φ̇⁻ + (M₁₃/M₁₂) ψ̇⁻ (Eq. 6.28) and its high-gain
  torques (6.17–6.20);
* torso braking: α̇⁺ = 0, ψ̇⁺ = −2θ̇⁺ with θ̇⁺ from Eq. (6.29) and its high-gain torques (6.21,
  corrected: the second line must read 2θ̈ + ψ̈ = −k₃(2θ̇ + ψ̇) for the stated goal ψ̇ = −2θ̇);
* the LQR about the upright posture, V = Xᵀ S X and the capture level V₀ = X₀ᵀ S X₀ (step 1);
* the three-step algorithm of Sec. 6.4 as a phase machine (:class:`PushRecoveryController`):
  phase ``symmetric_gait`` (step 2: Eq. 6.15 with α_des = −sgn(θ̇)|α_des|, braking impulses at
  the bounds C₃ (6.30) and C₄ (6.31), leg interchange) and phase ``linear`` (step 3), with
  external disturbances as velocity jumps at given instants.

All formulas are written in the seed's coordinates q = (θ, φ, ψ) (Eq. 6.2).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from impctl.errors import ImpctlError, SimulationError
from impctl.hybrid import ActiveVelocityTarget, Guard, Reset, SwitchRobot, VelocityJump
from impctl.impulse import jump_from_active_velocities, partition
from impctl.linear import LinearStateFeedback, linearize
from impctl.robot.model import Robot
from impctl.swb.symmetric_gait import (
    OUTPUT_MATRIX,
    SymmetricGaitGains,
    generalized_force_from_seed,
    seed_state,
    symmetric_gait_torque,
    torso_angle,
)

__all__ = [
    "INTERCHANGE_P",
    "interchange",
    "swing_leg_braking_velocity",
    "torso_braking_velocity",
    "output_acceleration_torque",
    "swing_leg_braking_torque",
    "swing_leg_braking_torque_closed_form",
    "torso_braking_torque",
    "UprightLQR",
    "design_upright_lqr",
    "Disturbance",
    "PushRecoveryController",
]

FloatArray = NDArray[np.float64]

#: Eq. (6.8): relabelling of (θ, φ, ψ) at the interchange of stance and swing legs.
INTERCHANGE_P: FloatArray = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, -1.0], [0.0, 0.0, -1.0]])

#: Upright equilibrium (θ, φ, ψ) = (0, π, 0) of Sec. 6.4 step 1(a).
Q_UPRIGHT_SEED: FloatArray = np.array([0.0, np.pi, 0.0])


def interchange(q_seed: ArrayLike, v_seed: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Leg interchange (Eq. 6.7): (P q, P q̇). P is an involution (P² = I)."""
    return INTERCHANGE_P @ np.asarray(q_seed, float), INTERCHANGE_P @ np.asarray(v_seed, float)


def swing_leg_braking_velocity(M_seed: ArrayLike, v_seed: ArrayLike) -> FloatArray:
    """Velocities after the swing-leg braking impulse (Sec. 6.3.1, Eq. 6.28).

    ψ̇⁺ = 0 and θ̇⁺ = θ̇⁻; the passive-momentum row (6.25) gives φ̇⁺ = φ̇⁻ + (M₁₃/M₁₂) ψ̇⁻.

    Args:
        M_seed: Mass matrix in (θ, φ, ψ), shape (3, 3).
        v_seed: (θ̇⁻, φ̇⁻, ψ̇⁻) [rad/s].

    Returns:
        (θ̇⁺, φ̇⁺, ψ̇⁺), shape (3,).
    """
    M = np.asarray(M_seed, float)
    v = np.asarray(v_seed, float)
    return np.array([v[0], v[1] + M[0, 2] / M[0, 1] * v[2], 0.0])


def torso_braking_velocity(M_seed: ArrayLike, v_seed: ArrayLike) -> FloatArray:
    """Velocities after the torso braking impulse (Sec. 6.3.2, Eq. 6.29).

    α̇⁺ = θ̇⁺ + φ̇⁺ = 0 and ψ̇⁺ = −2θ̇⁺, with
    θ̇⁺ = (M₁₁θ̇⁻ + M₁₂φ̇⁻ + M₁₃ψ̇⁻) / (M₁₁ − M₁₂ − 2M₁₃).

    Returns:
        (θ̇⁺, −θ̇⁺, −2θ̇⁺), shape (3,).
    """
    M = np.asarray(M_seed, float)
    v = np.asarray(v_seed, float)
    th = (M[0] @ v) / (M[0, 0] - M[0, 1] - 2.0 * M[0, 2])
    return np.array([th, -th, -2.0 * th])


def output_acceleration_torque(
    M_seed: ArrayLike, h_seed: ArrayLike, C: ArrayLike, a_des: ArrayLike
) -> FloatArray:
    """Torques (τ2, τ3) giving C q̈ = a_des for M q̈ + h = (0, τ2, τ3) (solves 6.18 for τ).

    Args:
        M_seed: Mass matrix in (θ, φ, ψ), shape (3, 3).
        h_seed: Bias N q̇ + G, shape (3,).
        C: Output rows, shape (2, 3).
        a_des: Desired output accelerations, shape (2,).
    """
    M = np.asarray(M_seed, float)
    Cm = np.asarray(C, float)
    Minv = np.linalg.inv(M)
    A = Cm @ Minv[:, 1:]
    return np.linalg.solve(A, np.asarray(a_des, float) + Cm @ Minv @ np.asarray(h_seed, float))


def swing_leg_braking_torque(
    M_seed: ArrayLike, h_seed: ArrayLike, v_seed: ArrayLike, k1: float
) -> FloatArray:
    """High-gain swing-leg braking torques of Eqs. (6.17)–(6.20): θ̈ = 0, ψ̈ = −k₁ψ̇ [N·m]."""
    v = np.asarray(v_seed, float)
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return output_acceleration_torque(M_seed, h_seed, C, [0.0, -k1 * v[2]])


def swing_leg_braking_torque_closed_form(
    M_seed: ArrayLike, Nqd_seed: ArrayLike, G_seed: ArrayLike, v_seed: ArrayLike, k1: float
) -> FloatArray:
    """Eq. (6.20) as printed, with h₁, h₃ of Eq. (6.19) (A = M, B q̇ = N q̇; M₂₃ = 0).

    Valid for the SWB, whose N has zero second and third rows (Appendix B). Eq. (6.19)'s h₂
    has a typo (A₁₂A₁₃ for A₁₂A₃₃ in its first term) but (6.20) uses only h₁ and h₃.
    """
    A = np.asarray(M_seed, float)
    G = np.asarray(G_seed, float)
    b1 = float(np.asarray(Nqd_seed, float)[0])  # B₁₁θ̇ + B₁₂φ̇ + B₁₃ψ̇
    psid = float(np.asarray(v_seed, float)[2])
    A11, A12, A13, A22, A33 = A[0, 0], A[0, 1], A[0, 2], A[1, 1], A[2, 2]
    h1 = -A22 * A33 * b1 - A22 * A33 * G[0] + A12 * A33 * G[1] + A22 * A13 * G[2]
    h3 = A22 * A13 * b1 + A13 * A22 * G[0] - A12 * A13 * G[1] + (A12**2 - A11 * A22) * G[2]
    den = A13**2 * A22 + (A12**2 - A11 * A22) * A33
    tau2 = ((A12**2 * h1 - A22 * (A11 * h1 + A13 * h3)) / den + k1 * A13 * A22 * psid) / A12
    tau3 = (A13 * h1 + A33 * h3) / den - k1 * A33 * psid
    return np.array([tau2, tau3])


def torso_braking_torque(
    M_seed: ArrayLike, h_seed: ArrayLike, v_seed: ArrayLike, k2: float, k3: float
) -> FloatArray:
    """High-gain torso braking torques of Eq. (6.21), corrected [N·m].

    α̈ = −k₂ α̇ and 2θ̈ + ψ̈ = −k₃ (2θ̇ + ψ̇): the torso stops and the legs keep ψ̇ = −2θ̇.
    (The seed prints θ̈ + 2ψ̈ = −k₃(θ̇ + 2ψ̇), which would drive ψ̇ → −θ̇/2, contradicting
    its own goal ψ̇ = −2θ̇ and Eq. 6.29.)
    """
    y = OUTPUT_MATRIX @ np.asarray(v_seed, float)
    return output_acceleration_torque(M_seed, h_seed, OUTPUT_MATRIX, [-k2 * y[0], -k3 * y[1]])


@dataclass(frozen=True)
class UprightLQR:
    """LQR about the upright posture (Sec. 6.4 step 1) for one stance-leg assignment.

    Attributes:
        K: Gain, shape (2, 6), τ = −K x with x = (q − q_eq, q̇) in the robot's coordinates.
        S: Riccati solution, shape (6, 6); V = xᵀ S x (the seed orders X = [θ, θ̇, φ−π, φ̇, ψ, ψ̇];
            the quadratic form is the same).
        q_eq: Upright configuration in the robot's coordinates.
        V0: Capture level V₀ = X₀ᵀ S X₀ with X₀ = [η, 0, α_des − η, 0, −2η, 0] (step 1d).
        feedback: The state feedback τ(t, q, v).
    """

    K: FloatArray
    S: FloatArray
    q_eq: FloatArray
    V0: float
    feedback: LinearStateFeedback

    def value(self, q: FloatArray, v: FloatArray) -> float:
        """V(x) = xᵀ S x."""
        x = np.concatenate([np.asarray(q, float) - self.q_eq, v])
        return float(x @ self.S @ x)


def design_upright_lqr(
    robot: Robot, Q: ArrayLike, R: ArrayLike, eta: float, alpha_des_v0: float
) -> UprightLQR:
    """Step 1 of Sec. 6.4: linearise at (0, π, 0), LQR, V = Xᵀ S X and V₀.

    Args:
        robot: The SWB robot (one stance-leg assignment).
        Q: State weight, shape (6, 6), for x = (q − q_eq, q̇).
        R: Input weight, shape (2, 2).
        eta: η of step 1(d), 0 < η < β/2 [rad].
        alpha_des_v0: α_des used in X₀ [rad] (the seed does not fix its sign).
    """
    q_eq, _ = robot.from_seed(Q_UPRIGHT_SEED)
    A, B = linearize(robot, q_eq, tau_eq=np.zeros(robot.na))
    S = scipy.linalg.solve_continuous_are(A, B, np.asarray(Q, float), np.asarray(R, float))
    K = np.linalg.solve(np.asarray(R, float), B.T @ S)
    x0_seed = np.array([eta, alpha_des_v0 - eta, -2.0 * eta])  # (θ, φ − π, ψ), zero velocity
    q0, _ = robot.from_seed(Q_UPRIGHT_SEED + x0_seed)
    x0 = np.concatenate([q0 - q_eq, np.zeros(robot.nv)])
    fb = LinearStateFeedback(K=K, q_eq=q_eq, tau_eq=np.zeros(robot.na))
    return UprightLQR(K=K, S=S, q_eq=q_eq, V0=float(x0 @ S @ x0), feedback=fb)


@dataclass(frozen=True)
class Disturbance:
    """An external impulsive disturbance, a velocity jump at time ``t`` (Eqs. 6.32, 6.34).

    Attributes:
        t: Instant [s].
        velocity: (θ̇, φ̇, ψ̇) in the seed's coordinates of the stance leg at that instant.
        mode: "v_plus" (velocities set to ``velocity``) or "dv" (``velocity`` added).
    """

    t: float
    velocity: tuple[float, float, float]
    mode: str = "v_plus"

    def __post_init__(self) -> None:
        """Validate the mode."""
        if self.mode not in ("v_plus", "dv"):
            raise ImpctlError(f"disturbance mode must be 'v_plus' or 'dv', got {self.mode!r}")


def _time_guard(t_d: float):
    """Guard function t − t_d (a disturbance instant)."""

    def g(t: float, q: FloatArray, v: FloatArray) -> float:
        return t - t_d

    return g


@dataclass
class _Record:
    """What the controller logs for the metrics (in addition to the Trajectory)."""

    steps: list[tuple[float, int, str]] = field(default_factory=list)  # (t, direction, robot)
    linear_times: list[float] = field(default_factory=list)
    alpha_switches: list[tuple[float, float]] = field(default_factory=list)
    torso_brakes: list[tuple[float, int]] = field(default_factory=list)
    disturbances: list[float] = field(default_factory=list)


class PushRecoveryController:
    """The disturbance-rejection algorithm of Sec. 6.4 as a phase machine.

    Phases: ``symmetric_gait`` (step 2) and ``linear`` (step 3). In ``symmetric_gait`` the
    torque is Eq. (6.15) with α_des = −sgn(θ̇)|α_des| (switched by guards at θ̇ = 0, step 2a;
    when θ̇ = 0 exactly, the sign of θ̈ under α_des = 0 decides); at θ = ±β/2 (C₃) the swing
    leg is braked (6.28) and the legs interchanged (6.7) onto the swapped robot (step 2b); at
    α = ±γ (C₄) the torso is braked (6.29, step 2c); when V ≤ V₀ and C₃, C₄ hold the linear
    controller takes over (step 2d → 3). A disturbance (velocity jump) returns to step 2.
    Braking impulses are requested as ideal jumps (simulate with ``impulses="ideal"``); the
    high-gain torques of Eqs. (6.20)/(6.21) are :func:`swing_leg_braking_torque` and
    :func:`torso_braking_torque`.

    Args:
        robots: The two SWB robots by name; each robot's sidecar ``[gait] interchange_robot``
            names the other.
        start: Name of the robot in stance at t0.
        beta: Foot arc β [rad] (Table 6.1).
        alpha_mag: |α_des| [rad] (Eqs. 6.33, 6.35).
        gamma: Torso bound γ [rad] (Eq. 6.31).
        gains: K_p, K_d of Eq. (6.15).
        lqr: Upright LQR for each robot name (step 1).
        disturbances: Velocity jumps after t0 (at t0 itself, set v0 instead).
    """

    def __init__(
        self,
        robots: Mapping[str, Robot],
        start: str,
        *,
        beta: float,
        alpha_mag: float,
        gamma: float,
        gains: SymmetricGaitGains,
        lqr: Mapping[str, UprightLQR],
        disturbances: Sequence[Disturbance] = (),
    ) -> None:
        if start not in robots:
            raise ImpctlError(f"unknown start robot {start!r}; robots are: {', '.join(robots)}")
        for name, rb in robots.items():
            other = rb.sidecar.tables.get("gait", {}).get("interchange_robot")
            if other not in robots or name not in lqr:
                raise ImpctlError(
                    f"robot {name}: [gait] interchange_robot must name one of {', '.join(robots)} "
                    "and every robot needs an LQR design"
                )
        self.robots = dict(robots)
        self.robot = self.robots[start]
        self.beta = float(beta)
        self.alpha_mag = float(alpha_mag)
        self.gamma = float(gamma)
        self.gains = gains
        self.lqr = dict(lqr)
        self.disturbances = sorted(disturbances, key=lambda d: d.t)
        self.phase = "symmetric_gait"
        self.alpha_des = 0.0
        self.record = _Record()
        self._expected_after_reset: float | None = None

    # ------------------------------------------------------------------ helpers
    def _seed(self, q: FloatArray, v: FloatArray):
        return seed_state(self.robot, q, v)

    def value(self, q: FloatArray, v: FloatArray) -> float:
        """Lyapunov function V of the robot currently in stance (step 1c)."""
        return self.lqr[self.robot.name].value(q, v)

    def constraints_hold(self, q: FloatArray, tol: float = 1e-9) -> bool:
        """C₃ (6.30) and C₄ (6.31)."""
        qs, _ = self.robot.to_seed(q)
        return abs(qs[0]) <= self.beta / 2 + tol and abs(torso_angle(qs)) <= self.gamma + tol

    def _gait_torque(self, q: FloatArray, v: FloatArray, alpha_des: float) -> FloatArray:
        qs, vs, M, h = self._seed(q, v)
        tau_s = symmetric_gait_torque(M, h, qs, vs, alpha_des, self.gains)
        return generalized_force_from_seed(self.robot, tau_s)

    def _set_alpha_des(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Step 2(a): α_des = −sgn(θ̇)|α_des|; for θ̇ = 0, sgn(θ̈) under α_des = 0."""
        qs, vs, _, _ = self._seed(q, v)
        s = math.copysign(1.0, vs[0]) if vs[0] != 0.0 else 0.0
        if s == 0.0:
            tau = self._gait_torque(q, v, 0.0)
            gen = np.zeros(self.robot.nv)
            gen[self.robot.active_idx] = tau
            acc = self.robot.forward_dynamics(q, v, gen)
            acc_s = self.robot.seed_T @ acc
            s = math.copysign(1.0, acc_s[0]) if acc_s[0] != 0.0 else 1.0
        new = -s * self.alpha_mag
        if new != self.alpha_des:
            self.record.alpha_switches.append((t, new))
        self.alpha_des = new

    # ------------------------------------------------------------------ controller protocol
    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Active torques: Eq. (6.15) in step 2, the LQR in step 3 [N·m]."""
        if self.phase == "linear":
            return self.lqr[self.robot.name].feedback(t, q, v)
        return self._gait_torque(q, v, self.alpha_des)

    def start(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Initialise α_des at the start of the simulation (call before simulating)."""
        self._set_alpha_des(t, q, v)
        self._maybe_capture(t, q, v)

    def guards(self) -> Sequence[Guard]:
        """Disturbance instants always; the bounds, θ̇ = 0 and V = V₀ in step 2."""
        out = [
            Guard(f"disturbance_{k}", _time_guard(d.t), +1) for k, d in enumerate(self.disturbances)
        ]
        if self.phase != "symmetric_gait":
            return out
        rb = self.robot
        T, c = rb.seed_T, rb.seed_c
        half = self.beta / 2

        def theta(q):
            return float(T[0] @ q + c[0])

        def alpha(q):
            return float((T[0] + T[1]) @ q + c[0] + c[1] - np.pi)

        V0 = self.lqr[rb.name].V0
        out += [
            Guard("stance_bound_pos", lambda t, q, v: theta(q) - half, +1),
            Guard("stance_bound_neg", lambda t, q, v: theta(q) + half, -1),
            Guard("torso_bound_pos", lambda t, q, v: alpha(q) - self.gamma, +1),
            Guard("torso_bound_neg", lambda t, q, v: alpha(q) + self.gamma, -1),
            Guard("theta_dot_up", lambda t, q, v: float(T[0] @ v), +1),
            Guard("theta_dot_down", lambda t, q, v: float(T[0] @ v), -1),
            Guard("capture", lambda t, q, v: self.value(q, v) - V0, -1),
        ]
        return out

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> Sequence[Reset]:
        """The algorithm's reaction to each guard (steps 2a–2d)."""
        rb = self.robot
        if name.startswith("disturbance_"):
            d = self.disturbances[int(name.split("_")[1])]
            self.record.disturbances.append(t)
            _, vs = rb.to_seed(q, v)
            vs_new = np.asarray(d.velocity, float) + (vs if d.mode == "dv" else 0.0)
            _, v_new = rb.from_seed(rb.to_seed(q)[0], vs_new)
            self.phase = "symmetric_gait"
            return [VelocityJump(v_plus=v_new.tolist(), label="disturbance")]
        if name in ("theta_dot_up", "theta_dot_down"):
            new = (-1.0 if name == "theta_dot_up" else 1.0) * self.alpha_mag
            if new != self.alpha_des:
                self.record.alpha_switches.append((t, new))
            self.alpha_des = new
            return []
        if name == "capture":
            if self.constraints_hold(q):
                self.phase = "linear"
                self.record.linear_times.append(t)
            return []
        qs, vs, M, _ = self._seed(q, v)
        if name.startswith("torso_bound"):
            vs_plus = torso_braking_velocity(M, vs)
            _, v_plus = rb.from_seed(qs, vs_plus)
            self.record.torso_brakes.append((t, 1 if name.endswith("pos") else -1))
            return [ActiveVelocityTarget(v_plus[rb.active_idx], label="torso_braking")]
        if name.startswith("stance_bound"):
            vs_plus = swing_leg_braking_velocity(M, vs)
            _, v_plus = rb.from_seed(qs, vs_plus)
            va = v_plus[rb.active_idx]
            part = partition(rb.mass_matrix(q), rb.passive_idx, rb.active_idx)
            v_jump = jump_from_active_velocities(part, v, va)  # the simulator's jump (5.11)
            qs_j, vs_j = rb.to_seed(q, v_jump)
            qn_s, vn_s = interchange(qs_j, vs_j)
            other = self.robots[rb.sidecar.tables["gait"]["interchange_robot"]]
            qn, vn = other.from_seed(qn_s, vn_s)
            direction = 1 if name.endswith("pos") else -1
            self.record.steps.append((t, direction, other.name))
            self.robot = other
            self._expected_after_reset = t
            return [
                ActiveVelocityTarget(va, label="swing_leg_braking"),
                SwitchRobot(
                    other,
                    qn.tolist(),
                    vn.tolist(),
                    label="leg_interchange",
                    data={"direction": direction},
                ),
            ]
        raise ImpctlError(f"unknown guard {name!r} in phase {self.phase!r}")

    def _maybe_capture(self, t: float, q: FloatArray, v: FloatArray) -> None:
        if (
            self.phase == "symmetric_gait"
            and self.value(q, v) <= self.lqr[self.robot.name].V0
            and self.constraints_hold(q)
        ):
            self.phase = "linear"
            self.record.linear_times.append(t)

    def on_reset_done(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """After a jump: re-evaluate α_des (step 2a) and the capture test (step 2d).

        Raises:
            SimulationError: If the leg interchange did not start from the ideal braking jump
                (the simulator must realise impulses ``"ideal"``).
        """
        expected, self._expected_after_reset = self._expected_after_reset, None
        if expected is not None and t != expected:  # a high-gain impulse has taken time
            raise SimulationError(
                "PushRecoveryController needs impulses='ideal': the leg interchange state is "
                "computed from the ideal swing-leg braking jump (6.28)"
            )
        if self.phase == "symmetric_gait":
            self._set_alpha_des(t, q, v)
            self._maybe_capture(t, q, v)
