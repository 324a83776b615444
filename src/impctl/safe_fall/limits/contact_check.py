"""Can a real foot carry the planned fall? The ground reaction of the point-foot model.

The planner's pivot (Sec. 5.2) is bilateral and infinitely rough: it pulls as well as pushes,
and never slips. A foot on a floor only pushes, within the friction cone. Everything the
floor does to the robot shows in the motion of its centre of mass, so the reaction the pivot
must supply follows from the planned trajectory alone:

* during a flow, F = m (c̈ − g), c̈ from Pinocchio's centre-of-mass acceleration of the free
  (all torques zero) or locked (v_a ≡ 0) dynamics of Sec. 5.4;
* at an impulse set, Λ = m (ċ⁺ − ċ⁻) [N·s] (the active impulses are internal, Eq. 5.13).

The contact holds while F_z ≥ 0 and ‖F_xy‖ ≤ μ F_z (and likewise for Λ). This is the
friction-cone check the contact validation (:mod:`~impctl.safe_fall.floor.validate`) motivates; it
predicts where a real foot lifts off or slips without a contact simulation.

The pivot impulse of an impulse set follows from the momentum balance alone. On the
floating-base model (the point-foot model on a free translation of its pivot, coordinates
(p, v)), an actuator impulse S Ī with the pivot held by a contact impulse Λ is

    M_fb Δv_fb = S Ī + J_pᵀ Λ,   J_p Δv_fb = 0,

with J_p = [I₃ 0] (the pivot moves only with p). Its first three rows are the linear momentum,
m Δċ = Λ (S Ī has no rows on p: the actuators are internal); with Δp = 0 the remaining rows are
the point-foot model's M Δv = S Ī, Eqs. (5.11)/(5.13). Hence Λ = m J_c(q) Δv, J_c the
centre-of-mass Jacobian of the point-foot model, and for the first set Δv = V (v_a⁺ − v_a⁻)
with V the jump map of Eq. (5.11) — Λ is linear in the chosen active velocities
(:func:`pivot_impulse_map`). ``tests/test_safe_fall_validate.py`` checks it against the
floating-base KKT solve.

:func:`sampled_shot` is the planner's shot (free fall A → C, braking set, locked C → E) that
also stops at a grid of lean angles, so the reaction can be constrained along the fall
(:mod:`~impctl.safe_fall.limits.within_limits`, ``friction``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.impulse import jump_from_active_velocities, partition
from impctl.safe_fall.point_foot.flow import FallFlow

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "GroundReaction",
    "ground_reaction",
    "impulse_reactions",
    "pivot_impulse",
    "pivot_impulse_map",
    "reaction_force",
    "required_friction",
    "cone_rows",
    "sampled_shot",
    "SampledShot",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class GroundReaction:
    """The pivot's reaction along a planned fall.

    Attributes:
        t: Sample times [s]; phi_deg: lean angle φ there [deg].
        force: Reaction force on the robot, shape (N, 3) [N].
        friction_ratio: ‖F_xy‖ / F_z (inf where F_z ≤ 0).
    """

    t: FloatArray
    phi_deg: FloatArray
    force: FloatArray
    friction_ratio: FloatArray

    def holds_until(
        self, mu: float, after_t: float | None = None
    ) -> tuple[float | None, str | None]:
        """First φ [deg] where a foot with friction μ no longer holds, and why (None: never).

        ``after_t``: only samples after this time [s] (e.g. those after the first set).
        """
        for i in range(len(self.t)):
            if after_t is not None and self.t[i] <= after_t:
                continue
            if self.force[i, 2] <= 0.0:
                return float(self.phi_deg[i]), "lift-off (the pivot would have to pull)"
            if self.friction_ratio[i] > mu:
                return float(self.phi_deg[i]), f"slip (needs friction {self.friction_ratio[i]:.2f})"
        return None, None


def ground_reaction(robot: Robot, traj) -> GroundReaction:
    """Reaction force of the pivot along a simulated safe fall (free or locked phases).

    Args:
        robot: The point-foot robot.
        traj: A :class:`~impctl.trajectory.Trajectory` of a fall (phases "locked" use the
            locked flow, every other phase the free fall).

    Returns:
        The reaction at every sample.
    """
    flow = FallFlow(robot)
    model, data = robot.model, robot.model.createData()
    mass = float(sum(model.inertias[i].mass for i in range(model.njoints)))
    g = np.array(model.gravity.linear, float)
    n = robot.nv
    F = np.zeros((len(traj.t), 3))
    phi = np.zeros(len(traj.t))
    for i, (q, v) in enumerate(zip(traj.q, traj.v)):
        y = np.concatenate([q, v])
        if traj.phase[i] == "locked":
            a = flow.rhs_locked(0.0, y)[n:]
        else:
            a = flow.rhs_free(0.0, y)[n:]
        pin.centerOfMass(model, data, q, v, a)
        F[i] = mass * (np.array(data.acom[0]) - g)
        phi[i] = math.degrees(flow.phi(q))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(F[:, 2] > 0, np.hypot(F[:, 0], F[:, 1]) / F[:, 2], np.inf)
    return GroundReaction(np.asarray(traj.t, float), phi, F, ratio)


def impulse_reactions(robot: Robot, traj) -> list[dict[str, Any]]:
    """The pivot's impulse Λ = m (ċ⁺ − ċ⁻) at each impulse event of a fall [N·s].

    Returns:
        Per event: label, φ [deg], Λ (3,), its vertical part and ‖Λ_xy‖ / Λ_z (inf if Λ_z ≤ 0).
    """
    model, data = robot.model, robot.model.createData()
    flow = FallFlow(robot)
    out = []
    for e in traj.events:
        pin.centerOfMass(model, data, e.q, e.v_minus)
        c_minus = np.array(data.vcom[0])
        pin.centerOfMass(model, data, e.q, e.v_plus)
        lam = robot.total_mass * (np.array(data.vcom[0]) - c_minus)
        ratio = float(np.hypot(lam[0], lam[1]) / lam[2]) if lam[2] > 0 else math.inf
        out.append(
            {
                "label": e.label,
                "phi_deg": math.degrees(flow.phi(e.q)),
                "impulse_Ns": lam.tolist(),
                "vertical_Ns": float(lam[2]),
                "friction_ratio": ratio,
            }
        )
    return out


def pivot_impulse(
    robot: Robot, q: FloatArray, v_minus: FloatArray, v_plus: FloatArray
) -> FloatArray:
    """The pivot's impulse Λ = m J_c(q) (v⁺ − v⁻) of an impulse set [N·s] (module docstring)."""
    model = robot.model
    J = pin.jacobianCenterOfMass(model, model.createData(), np.asarray(q, float))
    return np.asarray(robot.total_mass * J @ (np.asarray(v_plus) - np.asarray(v_minus)))


def pivot_impulse_map(robot: Robot, q: FloatArray, v_minus: FloatArray) -> FloatArray:
    """P with Λ = P (v_a⁺ − v_a⁻) for the first set at (q, v⁻), shape (3, n_a) [N·s/(rad/s)].

    The columns are Λ of unit jumps of each active velocity (Eq. 5.11), so the map is exact.
    """
    part = partition(robot.mass_matrix(q), robot.passive_idx, robot.active_idx)
    vm = np.asarray(v_minus, float)
    xa = vm[robot.active_idx]
    model = robot.model
    mJ = robot.total_mass * pin.jacobianCenterOfMass(
        model, model.createData(), np.asarray(q, float)
    )
    cols = [  # pivot_impulse of each unit jump, with the COM Jacobian evaluated once
        np.asarray(mJ @ (np.asarray(jump_from_active_velocities(part, vm, xa + e)) - vm))
        for e in np.eye(robot.na)
    ]
    return np.column_stack(cols)


def reaction_force(
    robot: Robot, flow: FallFlow, q: FloatArray, v: FloatArray, locked: bool
) -> FloatArray:
    """The pivot's force F = m (c̈ − g) at one state of the free or locked flow [N]."""
    y = np.concatenate([q, v])
    a = (flow.rhs_locked if locked else flow.rhs_free)(0.0, y)[robot.nv :]
    data = flow.model.createData()
    pin.centerOfMass(flow.model, data, q, v, a)
    return np.asarray(
        robot.total_mass * (np.array(data.acom[0]) - np.array(flow.model.gravity.linear))
    )


def required_friction(f: FloatArray) -> float:
    """Smallest μ whose cone holds the force or impulse f: ‖f_xy‖ / f_z (inf if f_z ≤ 0).

    A zero f (no impulse) is the cone's apex: 0.
    """
    if f[2] > 0:
        return float(math.hypot(f[0], f[1]) / f[2])
    return 0.0 if not np.any(f) else math.inf


def cone_rows(mu: float, facets: int = 16) -> FloatArray:
    """Rows C (facets × 3) with C f ≥ 0 ⇔ f in the pyramid inscribed in the cone ‖f_xy‖ ≤ μ f_z.

    Facet k: μ cos(π/N) f_z − (cos θ_k, sin θ_k) · f_xy ≥ 0, θ_k = 2πk/N (the polygon's
    apothem is μ cos(π/N) f_z, so the pyramid lies inside the cone and touches it on N rays).
    """
    th = 2 * math.pi * np.arange(facets) / facets
    return np.column_stack(
        [-np.cos(th), -np.sin(th), np.full(facets, mu * math.cos(math.pi / facets))]
    )


@dataclass(frozen=True)
class SampledShot:
    """A shot of the planner that also stopped at a grid of lean angles.

    Attributes:
        psi_E: ψ at φ̄_E [rad] (nan if the fall did not get there).
        q_C, v_C, v_D, q_E, v_E, t_C, t_E: As in :class:`~impctl.safe_fall.point_foot.online.Shot`.
        phi: Lean angles of the samples [rad]; q, v: states there; locked: phase of each.
        braking_impulse: The pivot's impulse of the braking set [N·s] (None if not reached).
    """

    psi_E: float
    q_C: FloatArray | None
    v_C: FloatArray | None
    v_D: FloatArray | None
    q_E: FloatArray | None
    v_E: FloatArray | None
    t_C: float
    t_E: float
    phi: list[float]
    q: list[FloatArray]
    v: list[FloatArray]
    locked: list[bool]
    braking_impulse: FloatArray | None


def sampled_shot(planner, q_A: FloatArray, v_plus: FloatArray, phis: FloatArray) -> SampledShot:
    """Free fall from (q_A, v⁺) to φ̄_C, braking set, locked fall to φ̄_E, stopping at ``phis``.

    ``phis`` [rad] are sample lean angles in (φ̄_A, φ̄_E); the state right after the first set
    (φ̄_A) is always the first sample. Same flows and tolerances as ``planner.shoot``; the
    stops only split the integration.
    """
    robot, flow, s = planner.robot, planner.flow, planner.settings
    q, v = np.asarray(q_A, float), np.asarray(v_plus, float)
    out_phi, out_q, out_v, out_l = [flow.phi(q)], [q], [v], [False]
    nan = float("nan")
    t = 0.0
    grid = sorted(float(p) for p in phis)

    def run(stops: list[float], locked: bool) -> bool:
        nonlocal q, v, t
        for ph in stops:
            r = flow.to_phi(q, v, ph, locked=locked, t_max=s.t_max)
            if r is None:
                return False
            q, v, t = r.q, r.v, t + r.dt
            out_phi.append(ph)
            out_q.append(q)
            out_v.append(v)
            out_l.append(locked)
        return True

    def fail(q_C=None, v_C=None, v_D=None, t_C=nan, braking_impulse=None) -> SampledShot:
        return SampledShot(nan, q_C, v_C, v_D, None, None, t_C, nan, out_phi, out_q, out_v,
                           out_l, braking_impulse)  # fmt: skip

    if not run([p for p in grid if p < planner.phi_C] + [planner.phi_C], False):
        return fail()
    # the last stop is φ̄_C itself, not a sample of the free fall
    q_C, v_C, t_C = q, v, t
    for lst in (out_phi, out_q, out_v, out_l):
        lst.pop()
    part = partition(robot.mass_matrix(q_C), robot.passive_idx, robot.active_idx)
    v_D = jump_from_active_velocities(part, v_C, np.zeros(robot.na))
    lam = pivot_impulse(robot, q_C, v_C, v_D)
    v = v_D
    if not run([p for p in grid if planner.phi_C < p < planner.phi_E] + [planner.phi_E], True):
        return fail(q_C=q_C, v_C=v_C, v_D=v_D, t_C=t_C, braking_impulse=lam)
    for lst in (out_phi, out_q, out_v, out_l):
        lst.pop()
    return SampledShot(flow.psi(q), q_C, v_C, v_D, q, v, t_C, t, out_phi, out_q, out_v, out_l,
                       lam)  # fmt: skip
