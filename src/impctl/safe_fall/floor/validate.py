"""Validation of a planned safe fall in MuJoCo: a real foot on a real floor.

The planner (Sec. 5.4) assumes a fixed pivot and ideal impulses. :func:`validate_safe_fall`
plans the fall with :func:`~impctl.safe_fall.run.run_safe_fall` (or a contact-feasible plan of
:mod:`~impctl.safe_fall.floor.contact_plan`) and replays its two impulse sets on the
floating-base contact model with :func:`~impctl.safe_fall.floor.replay.simulate_contact` —
ideal jumps, a rigid impact, saturated torque pulses — beside MuJoCo's own default fall and a
pinned-pivot reference. Measured per run: ψ at φ̄_E, the change from the planner's default
fall and from MuJoCo's own default fall, the error to the request, slip, lift-off and the
first other body on the floor (:class:`~impctl.safe_fall.floor.replay.ContactRun`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from impctl.errors import LibraryError, UnreachableTargetError
from impctl.safe_fall.floor.foot_pivot import rerooted_at_support, support_pivot
from impctl.safe_fall.floor.mujoco_model import (
    PIN_SOLREF,
    TIMESTEP,
    ContactModel,
    build_contact_model,
)
from impctl.safe_fall.floor.replay import ContactRun, simulate_contact
from impctl.safe_fall.point_foot.online import wrap_angle

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "ContactRun",
    "Validation",
    "simulate_contact",
    "support_pivot",
    "rerooted_at_support",
    "validate_safe_fall",
]

FloatArray = NDArray[np.float64]


@dataclass
class Validation:
    """A planned fall and its MuJoCo replays."""

    robot: Robot
    plan: Any  # SafeFallRun
    contact: ContactModel
    default: ContactRun
    runs: dict[str, ContactRun]
    metrics: dict[str, Any]


def validate_safe_fall(
    robot: Robot,
    q0: FloatArray,
    v0: FloatArray,
    *,
    change_deg: float | None = None,
    library=None,
    within_limits: bool = False,
    friction: float = 0.8,
    realisations: tuple[str, ...] = ("ideal", "rigid", "high-gain"),
    gain: float = 1e4,
    t_max: float = 5.0,
    pivot: str = "support",
    contact_feasible: bool = False,
    contact_until_deg: float | None = None,
    contact_sole: bool = True,
    contact_pivot: str = "edge-end",
    contact_sole_lift: float = 0.0,
    pin_time_constant: float = PIN_SOLREF,
    **plan_kwargs: Any,
) -> Validation:
    """Plan a safe fall (point-foot model) and replay it on a floor in MuJoCo.

    Args:
        robot: The robot (passive ``alpha, beta, gamma`` at the contact point).
        q0: Initial configuration (robot coordinates) [rad].
        v0: Initial velocity [rad/s].
        change_deg: Requested change of the fall direction [deg] (or ``library``).
        library: A library built by ``impctl safe-fall plan``.
        within_limits: Plan the first impulse set within the URDF limits.
        friction: Coulomb friction μ of the foot–floor contact (> 0).
        realisations: Which impulse realisations to replay.
        gain: High-gain k [1/s].
        t_max: Longest MuJoCo fall [s].
        pivot: "support" — plan about the point the foot really tips over
            (:func:`rerooted_at_support`, for re-rooted example-robot-data robots) — or
            "sidecar" — the sidecar's contact point as it is.
        contact_feasible: Plan with
            :func:`~impctl.safe_fall.floor.contact_plan.plan_contact_feasible` (the pivot's impulses
            and force inside the friction cone of ``friction`` up to ``contact_until_deg``,
            default φ̄_C) instead of :func:`~impctl.safe_fall.run.run_safe_fall`; needs
            ``change_deg``.
        contact_until_deg: Lean angle up to which a contact-feasible plan stays in the cone.
        contact_sole: A contact-feasible plan also keeps the stance sole above the floor.
        contact_pivot: "edge-end" (a contact-feasible plan pivots from φ̄_A on about the end
            of the edge the foot rolls onto; the MuJoCo pivot site is there) or "point".
        contact_sole_lift: Height [m] the sole away from the pivot must keep after the first
            sample (the foot clearly rolls onto its pivot).
        pin_time_constant: Time constant of the pinned-pivot reference's pin and joint locks
            [s]; its step is a tenth of it (at most the contact model's step).
        **plan_kwargs: Passed to :func:`~impctl.safe_fall.run.run_safe_fall` (with
            ``contact_feasible``: ``torque_factor`` and ``impulse_duration`` only).

    Raises:
        ContactModelError: Friction ≤ 0, no stance-foot collision geometry.
        UnreachableTargetError: The request is outside the reachable range.
        LibraryError: ``library`` was built for the sidecar's pivot, but the support pivot
            differs (use ``pivot="sidecar"``).
    """
    from impctl.safe_fall.run import run_safe_fall

    if pivot not in ("support", "sidecar"):
        raise ValueError(f"pivot must be 'support' or 'sidecar', got {pivot!r}")
    t0 = time.perf_counter()
    cm = build_contact_model(robot, friction, detectors=False)
    support, moved = support_pivot(cm, q0, v0)
    rerooted = False
    if pivot == "support":
        moved_robot = rerooted_at_support(robot, cm, q0, v0)
        if moved_robot is not None:
            if library is not None:
                raise LibraryError(
                    f"the library was built for {robot.name} pivoting at its sidecar's contact "
                    f"point, but the foot tips over a point {moved * 1e3:.0f} mm away: validate "
                    "with --pivot sidecar, or with --change to plan about the support point"
                )
            robot, rerooted = moved_robot, True
    cm = build_contact_model(robot, friction)
    t_model = time.perf_counter() - t0
    t0 = time.perf_counter()
    contact_record: dict[str, Any] | None = None
    if contact_feasible:
        if change_deg is None or library is not None:
            raise LibraryError(
                "a contact-feasible plan is made for a change of direction (--change), "
                "not from a library"
            )
        from impctl.safe_fall.floor.contact_plan import plan_contact_feasible

        opts = {
            k: plan_kwargs[k] for k in ("torque_factor", "impulse_duration") if k in plan_kwargs
        }
        plan, robot_after, contact_record = plan_contact_feasible(
            robot,
            q0,
            v0,
            change_deg,
            friction=friction,
            within_limits=within_limits,
            until_deg=contact_until_deg,
            sole=contact_sole,
            pivot=contact_pivot,
            sole_lift=contact_sole_lift,
            cm=cm,
            **opts,
        )
        if robot_after is not robot:  # replay about the pivot the plan uses after A
            robot = robot_after
            cm = build_contact_model(robot, friction)
    else:
        plan = run_safe_fall(
            robot,
            q0,
            v0,
            change_deg=change_deg,
            library=library,
            within_limits=within_limits,
            **plan_kwargs,
        )
    t_plan = time.perf_counter() - t0
    pm = plan.metrics
    first = [e for e in plan.controlled.events if e.label == "first set"]
    if not first:
        raise UnreachableTargetError(f"the planned fall of {robot.name} has no first impulse set")
    va_plus = np.array(first[0].v_plus[robot.active_idx], float)
    t0 = time.perf_counter()
    default = simulate_contact(cm, q0, v0, None, t_max=t_max)
    runs = {
        rz: simulate_contact(cm, q0, v0, va_plus, realisation=rz, gain=gain, t_max=t_max)
        for rz in realisations
    }
    # reference: the same replay with the pivot pinned (bilateral, no slip), ideal impulses;
    # not for a plan that moves its pivot to the edge's end at A (one pin is not that model)
    pinned: ContactRun | None = None
    if not (contact_record and str(contact_record.get("pivot", "")).startswith("edge end")):
        cm_pin = build_contact_model(
            robot,
            friction,
            detectors=False,
            pinned=True,
            pin_time_constant=pin_time_constant,
            timestep=min(TIMESTEP, pin_time_constant / 10.0),
        )
        pinned = simulate_contact(cm_pin, q0, v0, va_plus, realisation="ideal", t_max=t_max)
    t_contact = time.perf_counter() - t0
    psi_def = pm["psi_default_deg"]
    desired = pm["desired_change_deg"]

    def change(psi: float, ref: float) -> float:
        return math.degrees(wrap_angle(math.radians(psi - ref)))

    from impctl.safe_fall.limits.contact_check import ground_reaction, impulse_reactions

    # from the first set on (the fall before it is the default fall's, reported beside)
    holds, why = ground_reaction(robot, plan.controlled).holds_until(friction, first[0].t)
    holds_def, why_def = ground_reaction(robot, plan.default).holds_until(friction)
    per_run: dict[str, Any] = {}
    for rz, run in runs.items():
        ach = change(run.psi_E_deg, psi_def)
        per_run[rz] = {
            **run.as_dict(),
            "change_deg": ach,
            "change_from_contact_default_deg": change(run.psi_E_deg, default.psi_E_deg),
            "error_deg": ach - desired,
            "difference_to_plan_deg": ach - pm["change_deg"],
        }
    metrics: dict[str, Any] = {
        "robot": robot.name,
        "friction": friction,
        "desired_change_deg": desired,
        "within_limits": within_limits,
        "pivot": {
            "mode": pivot,
            "support_point_distance_m": moved,
            "rerooted_at_support": rerooted,
            "contact_offset": robot.sidecar.tables.get("contact", {}).get("offset"),
        },
        "planned": {
            "psi_default_deg": psi_def,
            "psi_final_deg": pm["psi_final_deg"],
            "change_deg": pm["change_deg"],
            "error_deg": pm["error_deg"],
            "first_set_active_velocities_rad_s": va_plus.tolist(),
            "impulses": pm["impulses"],
        },
        "contact_feasible_plan": contact_record,
        "planned_contact": {
            "holds_until_phi_deg": holds,
            "reason": why,
            "default_holds_until_phi_deg": holds_def,
            "default_reason": why_def,
            "impulse_reactions": impulse_reactions(robot, plan.controlled),
        },
        "contact_default": {
            **default.as_dict(),
            "difference_to_planned_default_deg": change(default.psi_E_deg, psi_def),
        },
        "contact": per_run,
        "pinned_pivot_ideal": None
        if pinned is None
        else {
            "change_deg": change(pinned.psi_E_deg, psi_def),
            "difference_to_plan_deg": change(pinned.psi_E_deg, psi_def) - pm["change_deg"],
            "reached_phi_E": pinned.reached_phi_E,
            "pin_time_constant_s": pin_time_constant,
        },
        "seconds": {
            "contact_model": t_model,
            "plan": t_plan,
            "contact_runs": t_contact,
            "validation": t_model + t_contact,
        },
    }
    return Validation(robot, plan, cm, default, runs, metrics)
