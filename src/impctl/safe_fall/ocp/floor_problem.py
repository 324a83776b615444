"""The floor OCP as a Crocoddyl shooting problem (see :mod:`.floor_ocp` for the task).

Per node: Crocoddyl's contact dynamics (``DifferentialActionModelContactFwdDynamics``) with the
node's contact set — a flat sole as one ``ContactModel6D`` with a wrench cone
(``ResidualModelContactWrenchCone``: friction μ, centre of pressure inside the sole's
rectangle), an edge's two ends or a corner as ``ContactModel3D`` with a friction cone each
(``ResidualModelContactFrictionCone``: F_z ≥ 0 inside it) — integrated by Euler over the node
interval, the torques boxed at ± the URDF effort (box-FDDP's control bounds). An edge's two point
contacts constrain one distance twice (rank 5 of 6): the contact solve is damped
(:data:`CONTACT_DAMPING`), the force along the edge split by least norm.

Costs, all Crocoddyl residuals (nothing runs in Python per iteration): quadratic barriers on the
active joints' velocities and positions at (1 − margin) of the URDF limits, on the cones' linear
facets (4 facets, inner approximation; a facet violated by :data:`FORCE_SCALE` × m g costs as
one unit beyond a limit) and on the height of every sole point out of contact (z ≥ 0;
:data:`DEPTH_SCALE` below costs as much), Σ (τ/τ̄)²; terminal: ``ResidualModelCoMPosition``
in the world turned by −ψ* (:mod:`.floor_ocp`).

**Impacts** (``impulses=True``): where a node's contact set holds a point the node before it
did not (a contact that begins mid-fall: the foot rolling onto its edge, its sole or a corner),
an ``ActionModelImpulseFwdDynamics`` node comes first — Crocoddyl's plastic impact
(restitution 0) on the new set, ``ImpulseModel6D`` for a sole and ``ImpulseModel3D`` per point:
v⁺ = v⁻ + M⁻¹Jᵀ Λ with J v⁺ = 0, q unchanged (:func:`impulse_model`). Without it the contact
dynamics absorb the approach velocity through the Baumgarte term over a node.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.safe_fall.ocp.common import set_threads

__all__ = [
    "BAUMGARTE",
    "CONTACT_DAMPING",
    "DEPTH_SCALE",
    "FORCE_SCALE",
    "impulse_model",
    "shooting_problem",
]

FloatArray = NDArray[np.float64]

#: Damping of the contact solve (J M⁻¹ Jᵀ + δ I): an edge's two point contacts are rank 5.
CONTACT_DAMPING = 1e-8
#: Baumgarte gains (position, velocity) of the contact models [1/s², 1/s].
BAUMGARTE = (0.0, 20.0)
#: A cone facet violated by this share of the robot's weight costs as a limit exceeded by one
#: unit (rad or rad/s) [-].
FORCE_SCALE = 0.01
#: A sole point out of contact this far below the floor costs as a limit exceeded by one unit [m].
DEPTH_SCALE = 0.01


def shooting_problem(
    self: Any,
    psi_target_deg: float,
    w_limits: float,
    w_u: float,
    end: int | None = None,
    *,
    impulses: bool = False,
) -> tuple[Any, FloatArray]:
    """The box-FDDP problem of a floor OCP for the landing direction ψ* (module docstring).

    Args:
        self: The floor OCP (its model, limits, schedule, pivot and weights).
        psi_target_deg: ψ* [deg] (world).
        w_limits: Weight of the velocity, position, cone and non-penetration barriers.
        w_u: Weight of Σ (τ/τ̄)².
        end: The stance (:meth:`~impctl.safe_fall.ocp.floor_model.FloorModel.schedule_on`).
        impulses: An impact node before each node whose contact set gains a point (module
            docstring); those nodes have no control (``nu == 0``).

    Returns:
        (the shooting problem, its start state in the turned world).
    """
    cr = self.cr
    fm = self.fm
    theta = -math.radians(psi_target_deg)
    x0 = fm.turned(fm.x0, self.pivot, theta)
    state = cr.StateMultibody(fm.model)
    actuation = cr.ActuationModelFloatingBase(state)
    nu = actuation.nu
    nv = fm.model.nv
    # limits on the active joints as barriers on x ⊖ x_ref (x_ref: zero joints, base free)
    xref = state.zero()
    big = 1e6
    lb = np.full(state.ndx, -big)
    ub = np.full(state.ndx, big)
    ia = np.asarray(fm.active)
    s = 1.0 - self.margin
    mid, half = 0.5 * (self.upper + self.lower), 0.5 * (self.upper - self.lower)
    lb[6 + ia] = mid - s * half
    ub[6 + ia] = mid + s * half
    lb[nv + 6 + ia] = -s * self.vmax
    ub[nv + 6 + ia] = s * self.vmax
    limits = cr.CostModelResidual(
        state,
        cr.ActivationModelQuadraticBarrier(cr.ActivationBounds(lb, ub)),
        cr.ResidualModelState(state, xref, nu),
    )
    u_scale = np.zeros(nu)
    u_scale[ia] = 1.0 / self.effort
    effort = cr.CostModelResidual(
        state,
        cr.ActivationModelWeightedQuad(u_scale**2),
        cr.ResidualModelControl(state, nu),
    )
    models = []
    cache: dict[tuple[int, ...], Any] = {}
    schedule = fm.schedule_on(end)
    for j, sched in enumerate(schedule):
        if impulses and j > 0 and set(sched) - set(schedule[j - 1]):
            models.append(impulse_model(self, state, sched, x0))
        if sched not in cache:
            cache[sched] = _node(self, state, actuation, sched, x0, limits, effort, w_limits, w_u)
        models.append(cache[sched])
    # terminal: the CoM on the ray ψ* at the default landing's distance (turned world)
    target = np.array([self.pivot[0] + self.rho, self.pivot[1], 0.0])
    terminal_costs = cr.CostModelSum(state, nu)
    terminal_costs.addCost(
        "landing",
        cr.CostModelResidual(
            state,
            cr.ActivationModelWeightedQuad(np.array([self.radial_weight, 1.0, 0.0])),
            cr.ResidualModelCoMPosition(state, target, nu),
        ),
        1.0 / 0.01**2,  # 1 cm off the ray costs 1
    )
    terminal_costs.addCost("limits", limits, w_limits)
    last = schedule[-1]
    dam = _dam(self, state, actuation, last, x0, terminal_costs, w_limits)
    terminal = cr.IntegratedActionModelEuler(dam, 0.0)
    problem = cr.ShootingProblem(x0, models, terminal)
    # one OpenMP thread: the wheel's default 2 took twice the time on 2 shared cores
    # (``bench_ocp_floor.py --threads-probe``)
    set_threads(problem, 1)
    return problem, x0


def _contacts(self: Any, state: Any, actuation: Any, sched: tuple[int, ...], x0: FloatArray):
    """The contact models of a node's set and their cone residuals (module docstring)."""
    cr = self.cr
    fm = self.fm
    nu = actuation.nu
    contacts = cr.ContactModelMultiple(state, nu)
    cones = []
    if len(sched) >= 3:
        fid, M, span = fm.sole_frame(sched, x0)
        contacts.addContact(
            "sole", cr.ContactModel6D(state, fid, M, pin.LOCAL, nu, np.array(BAUMGARTE))
        )
        cone = cr.WrenchCone(np.eye(3), self.mu, span, 4, True)
        cones.append(("sole", cr.ResidualModelContactWrenchCone(state, fid, cone, nu), cone))
    else:
        pin.framesForwardKinematics(fm.model, fm.data, x0[: fm.model.nq])
        for i in sched:
            fid = fm.point_frames[i]
            xref = fm.data.oMf[fid].translation.copy()
            xref[2] = 0.0
            contacts.addContact(
                f"point_{i}",
                cr.ContactModel3D(
                    state, fid, xref, pin.LOCAL_WORLD_ALIGNED, nu, np.array(BAUMGARTE)
                ),
            )
            cone = cr.FrictionCone(np.eye(3), self.mu, 4, True)
            cones.append(
                (f"point_{i}", cr.ResidualModelContactFrictionCone(state, fid, cone, nu), cone)
            )
    return contacts, cones


def _dam(self: Any, state, actuation, sched, x0, costs, w_limits) -> Any:
    """A node's contact dynamics with its cones and the other sole points above the floor."""
    cr = self.cr
    contacts, cones = _contacts(self, state, actuation, sched, x0)
    force_scale = FORCE_SCALE * self.weight  # [N]
    for name, res, cone in cones:
        costs.addCost(
            f"cone_{name}",
            cr.CostModelResidual(
                state,
                cr.ActivationModelQuadraticBarrier(cr.ActivationBounds(cone.lb, cone.ub)),
                res,
            ),
            w_limits / force_scale**2,
        )
    big = 1e6
    above = cr.ActivationBounds(np.array([-big, -big, 0.0]), np.array([big, big, big]))
    for i, fid in enumerate(self.fm.point_frames):  # the sole's other points stay above
        if i in sched:
            continue
        costs.addCost(
            f"above_{i}",
            cr.CostModelResidual(
                state,
                cr.ActivationModelQuadraticBarrier(above),
                cr.ResidualModelFrameTranslation(state, fid, np.zeros(3), actuation.nu),
            ),
            w_limits / DEPTH_SCALE**2,
        )
    return cr.DifferentialActionModelContactFwdDynamics(
        state, actuation, contacts, costs, CONTACT_DAMPING, True
    )


def _node(self: Any, state, actuation, sched, x0, limits, effort, w_limits, w_u) -> Any:
    """A running node: limits, effort, the contact dynamics, Euler over Δt, the torque box."""
    cr = self.cr
    costs = cr.CostModelSum(state, actuation.nu)
    costs.addCost("limits", limits, w_limits)
    costs.addCost("effort", effort, w_u)
    dam = _dam(self, state, actuation, sched, x0, costs, w_limits)
    run = cr.IntegratedActionModelEuler(dam, self.node_dt)
    lim = np.zeros(actuation.nu)
    lim[np.asarray(self.fm.active)] = self.effort
    run.u_lb, run.u_ub = -lim, lim
    return run


def impulse_model(self: Any, state: Any, sched: tuple[int, ...], x0: FloatArray) -> Any:
    """The plastic impact of the contact set ``sched`` as it begins (module docstring).

    Args:
        self: The floor OCP (its model and sole frames).
        state: The problem's ``StateMultibody``.
        sched: The contact set (point indices; three or more: a flat sole, one 6D impulse).
        x0: A state the sole frame is placed from (as :func:`_contacts`).

    Returns:
        Crocoddyl's ``ActionModelImpulseFwdDynamics`` (no control, no cost).
    """
    cr = self.cr
    fm = self.fm
    impulses = cr.ImpulseModelMultiple(state)
    if len(sched) >= 3:
        fid, _, _ = fm.sole_frame(sched, x0)
        impulses.addImpulse("sole", cr.ImpulseModel6D(state, fid, pin.LOCAL))
    else:
        for i in sched:
            impulses.addImpulse(
                f"point_{i}",
                cr.ImpulseModel3D(state, fm.point_frames[i], pin.LOCAL_WORLD_ALIGNED),
            )
    costs = cr.CostModelSum(state, 0)
    return cr.ActionModelImpulseFwdDynamics(state, impulses, costs, 0.0, CONTACT_DAMPING, True)
