"""Solvers for the free gait parameters from the boundary conditions (Secs. 7.4.3, 7.5.2).

* One-step gait (Eq. 7.44): a4 = −a2 from (7.42); a5, 𝒢 from (7.41) θ5ⁱ = π − θ1ⁱ and (7.43)
  θ̇5ᶠ = θ̇1ⁱ (both linear in a5, 𝒢); 𝒜, ℰ from the no-impact condition (7.36).
* Two-step gait, first step (Eq. 7.47): a5, 𝒢 from (7.48) — swing foot on the ground at the
  start, solved on the robot's own kinematics — and (7.49) θ̇5ᶠ = c_v θ̇1ⁱ; 𝒜, ℰ from (7.36).
* Second step (Eq. 7.50): β̂ = 2 θ1^{i(2)} (7.51) and â3, 𝒞̂ (7.52), â2, â4 (7.53), â5, 𝒢̂ (7.54)
  from continuity through the leg interchange; 𝒜̂, ℰ̂ from (7.36) on the second-step robot.

(7.36) is solved on the URDF through Pinocchio: the swing foot's velocity at the end of the
step, J(qᶠ) Φ'(s_f) ṡ, must vanish (it is linear in 𝒜, ℰ, since qᶠ does not depend on them).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from impctl.angles import wrap_angle, wrap_angle_positive
from impctl.errors import GaitError
from impctl.gait.conditions import swing_contact_point
from impctl.gait.trajectory_family import GaitStep, five_dof_step
from impctl.robot.model import Robot

__all__ = [
    "GaitDesign",
    "solve_a5_G_symmetric",
    "solve_a5_G_on_ground",
    "solve_no_impact",
    "design_one_step",
    "design_two_step",
    "interchange_seed",
]

FloatArray = NDArray[np.float64]
H_FACTOR = 2.5  # H = 2.5 π/β (Sec. 7.4.3)


@dataclass
class GaitDesign:
    """A designed gait: one step (one-step periodic) or two (two-step periodic).

    Attributes:
        kind: "one_step" or "two_step".
        steps: The steps, in order.
        robots: The robot of each step (the dissimilar biped swaps its legs, Table 7.3).
        c_v: Velocity ratio of Eq. (7.49) (1 for the one-step gait).
        notes: Remarks on the solution (branch choices).
    """

    kind: str
    steps: list[GaitStep]
    robots: list[Robot]
    c_v: float = 1.0
    notes: list[str] = field(default_factory=list)

    def parameters(self) -> dict[str, float]:
        """The gait parameters with the seed's names; second-step ones carry the suffix _hat."""
        out = dict(self.steps[0].params)
        if len(self.steps) > 1:
            p2 = self.steps[1].params
            out["beta_hat"] = p2["beta"]
            out.update({f"{k}_hat": v for k, v in p2.items() if k != "beta"})
        return out


def solve_a5_G_symmetric(beta: float, h_factor: float = H_FACTOR) -> tuple[float, float]:
    """a5 and 𝒢 of the one-step gait from Eqs. (7.41) and (7.43).

    θ5(θ1) = a5 θ1 + π + 𝒢 sin(Hθ1), θ1ⁱ = β/2 = −θ1ᶠ, H = h_factor π/β:
    (7.41) θ5ⁱ = π − θ1ⁱ and (7.43) dθ5/dθ1 (θ1ᶠ) = 1 (θ̇1ᶠ = θ̇1ⁱ).
    """
    s = beta / 2.0
    H = h_factor * math.pi / beta
    A = np.array([[s, math.sin(H * s)], [1.0, H * math.cos(-H * s)]])
    a5, G = np.linalg.solve(A, [-s, 1.0])
    return float(a5), float(G)


def _theta5_on_ground(robot: Robot, seed_q: FloatArray, frame: str | None) -> float:
    """θ5 ∈ (π/2, π) [foot behind the stance leg] that puts the swing foot on the ground."""

    def height(t5: float) -> float:
        qs = seed_q.copy()
        qs[4] = t5
        q, _ = robot.from_seed(qs)
        return float(swing_contact_point(robot, q, np.zeros(robot.nv), frame, 0.0)[0][1])

    lo, hi = math.pi / 2.0, math.pi
    if height(lo) * height(hi) > 0:
        raise GaitError(
            "Eq. (7.48): no swing-shin angle in (pi/2, pi) puts the swing foot on the ground at "
            "the start of the step; choose a2, a4 so that the swing knee is below the shin length"
        )
    return float(brentq(height, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps))


def solve_a5_G_on_ground(
    robot: Robot,
    beta: float,
    a2: float,
    a3: float,
    a4: float,
    c_v: float,
    *,
    theta1_i: float | None = None,
    h_factor: float = H_FACTOR,
    frame: str | None = None,
) -> tuple[float, float]:
    """a5 and 𝒢 of a two-step gait's first step from Eqs. (7.48) and (7.49).

    (7.48): the swing foot is on the ground at the start (θ5ⁱ found on the robot's kinematics);
    (7.49): dθ5/dθ1 (θ1ᶠ) = c_v.

    Raises:
        GaitError: c_v ≤ 0 or no ground contact possible.
    """
    if not c_v > 0:
        raise GaitError(f"c_v of Eq. (7.49) must be > 0, got {c_v}")
    s = beta / 2.0 if theta1_i is None else theta1_i
    # θⁱ does not depend on 𝒜, 𝒞, ℰ: their sinusoids sin(2π/β · β/2) = sin(π) vanish there
    seed_q = np.array([s, a2 * s, a3 * s, a4 * s + math.pi, 0.0])
    t5 = _theta5_on_ground(robot, seed_q, frame)
    H = h_factor * math.pi / beta
    A = np.array([[s, math.sin(H * s)], [1.0, H * math.cos(-H * s)]])
    a5, G = np.linalg.solve(A, [t5 - math.pi, c_v])
    return float(a5), float(G)


def solve_no_impact(
    robot: Robot,
    make_step: Callable[[FloatArray], GaitStep],
    x0: FloatArray,
    *,
    frame: str | None = None,
    radius: float | None = None,
    tol: float = 1e-13,
) -> FloatArray:
    """Solve the no-impact condition (7.36) for two step parameters x (Newton, FD Jacobian).

    The residual is the swing contact point's velocity at s_f per unit ṡ, J(qᶠ) Φ'(s_f).

    Raises:
        GaitError: Newton does not converge (the conditions cannot be met with these unknowns).
    """

    def residual(x: FloatArray) -> FloatArray:
        st = make_step(x)
        qs = st.phi(st.s_f)
        vs = st.dphi(st.s_f)
        q, v = robot.from_seed(qs, vs)
        return swing_contact_point(robot, q, v, frame, radius)[1]

    x = np.asarray(x0, dtype=float).copy()
    for _ in range(30):
        r = residual(x)
        if np.max(np.abs(r)) < tol:
            return x
        h = 1e-6
        Jm = np.column_stack([(residual(x + h * e) - r) / h for e in np.eye(len(x))])
        try:
            dx = np.linalg.solve(Jm, -r)
        except np.linalg.LinAlgError as exc:
            raise GaitError("Eq. (7.36) is singular in the chosen unknowns") from exc
        x = x + dx
    if np.max(np.abs(residual(x))) < 1e-9:
        return x
    raise GaitError("Eq. (7.36): Newton did not converge for the no-impact parameters")


def design_one_step(
    robot: Robot,
    beta: float = math.pi / 4.0,
    a2: float = 1.2,
    a3: float = 0.0,
    C: float = -0.55,
) -> GaitDesign:
    """One-step periodic five-dof gait of Eq. (7.44) (defaults: the choice of Eq. 7.45)."""
    a5, G = solve_a5_G_symmetric(beta)

    def make(x: FloatArray) -> GaitStep:
        return five_dof_step(beta, a2, a3, -a2, a5, float(x[0]), C, float(x[1]), G)

    A, E = solve_no_impact(robot, make, np.array([0.3, 0.0]))
    return GaitDesign("one_step", [make(np.array([A, E]))], [robot])


def interchange_seed(qs: FloatArray, vs: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Relabel a five-dof state at touchdown for the next step (Sec. 7.5.2.2, Eqs. 7.51–7.54).

    The swing shin becomes the stance shin (θ1 ← θ5 − π), the thighs exchange
    (θ2 ← θ4 − π, θ4 ← θ2 + π), the torso keeps its angle, the old stance shin swings
    (θ5 ← θ1 + π); angular velocities follow the links.
    """
    perm = [4, 3, 2, 1, 0]
    off = np.array([-math.pi, -math.pi, 0.0, math.pi, math.pi])
    q_new = np.asarray(qs)[perm] + off
    q_new = np.asarray(wrap_angle(q_new))  # wrap to [−π, π) ...
    q_new[3:] = wrap_angle_positive(q_new[3:])  # ... but keep the swing links near π, in [0, 2π)
    return q_new, np.asarray(vs)[perm].copy()


def design_two_step(
    robot: Robot,
    robot2: Robot | None = None,
    beta: float = math.pi / 4.0,
    a2: float = 1.2,
    a3: float = -0.3,
    a4: float = -1.5,
    C: float = -0.5,
    c_v: float = 1.0,
) -> GaitDesign:
    """Two-step periodic five-dof gait of Eqs. (7.47)–(7.54) (defaults: Eq. 7.55).

    Args:
        robot: The biped for the first step.
        robot2: The biped for the second step (legs interchanged; default ``robot``).
        beta: Step angle β of the first step [rad].
        a2: Linear coefficient of θ2 (first step).
        a3: Linear coefficient of θ3 (torso).
        a4: Linear coefficient of θ4.
        C: Torso amplitude 𝒞.
        c_v: Velocity ratio of Eq. (7.49).

    Raises:
        GaitError: No solution of the boundary conditions.
    """
    robot2 = robot if robot2 is None else robot2
    a5, G = solve_a5_G_on_ground(robot, beta, a2, a3, a4, c_v)

    def make1(x: FloatArray) -> GaitStep:
        return five_dof_step(beta, a2, a3, a4, a5, float(x[0]), C, float(x[1]), G)

    A, E = solve_no_impact(robot, make1, np.array([0.3, 0.0]))
    st1 = make1(np.array([A, E]))
    # ---- second step: continuity through the interchange, Eqs. (7.51)-(7.54)
    qf, vf = interchange_seed(st1.phi(st1.s_f), st1.dphi(st1.s_f))  # vf per unit ṡ1
    beta_h = 2.0 * qf[0]  # (7.51)
    if not 0.0 < beta_h < math.pi:
        raise GaitError(
            f"Eq. (7.51) gives a second step angle beta_hat = {beta_h:.4f} rad, not in (0, pi)"
        )
    s2 = beta_h / 2.0
    w2 = 2.0 * math.pi / beta_h
    # velocities of step 2 per unit ṡ2 = c_v ṡ1
    d2 = vf / c_v
    a3h = qf[2] / s2  # (7.52), θ3^{i(2)} = θ3^{f(1)}
    Ch = (a3h - d2[2]) / w2  # (7.52), θ̇3^{i(2)} = θ̇3^{f(1)} (cos(π) = −1)
    a2h = qf[1] / s2  # (7.53)
    a4h = (qf[3] - math.pi) / s2  # (7.53)
    H2 = H_FACTOR * math.pi / beta_h
    M = np.array([[s2, math.sin(H2 * s2)], [1.0, H2 * math.cos(H2 * s2)]])
    a5h, Gh = np.linalg.solve(M, [qf[4] - math.pi, d2[4]])  # (7.54)

    def make2(x: FloatArray) -> GaitStep:
        return five_dof_step(
            beta_h, a2h, a3h, a4h, float(a5h), float(x[0]), Ch, float(x[1]), float(Gh)
        )

    Ah, Eh = solve_no_impact(robot2, make2, np.array([A, E]))
    st2 = make2(np.array([Ah, Eh]))
    return GaitDesign("two_step", [st1, st2], [robot, robot2], c_v=c_v)
