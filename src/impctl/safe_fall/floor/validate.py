"""Validation of a planned safe fall in MuJoCo: a real foot on a real floor.

Over 400 lines: one contact-engine replay (`simulate_contact`: impulse instants, ideal jumps,
rigid impacts and torque pulses, slip and lift-off measurement) and the validation that drives it
share the contact model's state.

The planner (Sec. 5.4) assumes a fixed pivot and ideal impulses. :func:`validate_safe_fall`
plans the fall with :func:`~impctl.safe_fall.run.run_safe_fall` and replays its two impulse
sets on the floating-base contact model of :mod:`~impctl.safe_fall.floor.mujoco_model`:

* the MuJoCo run starts from the planner's initial state, placed so the stance foot's lowest
  point (the pivot edge) touches the floor;
* the instants are the planner's: the first set when the lean angle φ (Eq. 5.4, the lean
  line from the pivot site to the centre of mass) reaches φ̄_A, the braking set at φ̄_C, the
  active joints locked from there to φ̄_E (Eq. 5.17);
* the first set drives the active joints to the planner's post-impulse velocities v̂_a⁺, the
  braking set to zero, realised

  - ``"ideal"``: ``qvel`` edited once by the actuator impulse Ī of Eqs. (5.11)/(5.13) that
    takes the point-foot model from the current state to the target (Δqvel = M⁻¹ S Ī on the
    floating base); MuJoCo resolves the contact in the following steps — the floor supplies
    the pivot impulse the planner assumes only if it can (it pushes, within friction);
  - ``"rigid"``: the same actuator impulse with the floor's impulse at the instant solved as
    a rigid inelastic impact with Coulomb friction at the stance contacts
    (:func:`_rigid_jump`): the planner's ideal impulse on a rigid floor, without MuJoCo's soft
    contact resolving it over the next steps;
  - ``"high-gain"``: torque pulses v̇_a = −k (v_a − v̂_a) (Eqs. 4.3–4.5), the computed torque
    of the point-foot model clipped to the URDF effort limits, until the velocity error is
    below 0.1 % of its start (k is capped at 1/(2 Δt) for the step Δt of the simulation);

* measured per run: ψ at φ̄_E (same definition as the planner), the change from the planner's
  default fall and from MuJoCo's own default fall, the error to the request, the slip of the
  pivot (horizontal displacement of the pivot site) [m], lift-off of the stance foot (no
  foot–floor contact for 2 ms or more), and the first other body whose collision geometry
  reaches the floor.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from impctl.errors import LibraryError, UnreachableTargetError
from impctl.safe_fall.floor.foot_pivot import rerooted_at_support, support_pivot
from impctl.safe_fall.floor.mujoco_model import (
    PIN_SOLREF,
    TIMESTEP,
    ContactModel,
    build_contact_model,
    placed_on_floor,
)
from impctl.safe_fall.point_foot.online import wrap_angle
from impctl.safe_fall.point_foot.settings import settings_for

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

#: Remaining fraction of the velocity error that ends a high-gain pulse.
SETTLE = 1e-3
#: Longest high-gain pulse [s].
MAX_PULSE = 0.3
#: Foot without floor contact for this long counts as lift-off [s].
LIFT_OFF_TIME = 2e-3
#: Sliding speed of the pivot that marks the onset of slip [m/s].
SLIP_SPEED = 0.02
#: Sampling interval of the recorded motion (animation) [s].
RECORD_DT = 1.0 / 120.0
#: Edges of the friction pyramid of the rigid impact (``"rigid"`` realisation).
PYRAMID = 16
#: Largest number of contact points whose stick/lift modes the rigid impact enumerates.
MAX_MODE_POINTS = 8


@dataclass
class ContactRun:
    """One fall simulated in MuJoCo.

    Attributes:
        label: "default", "ideal", "rigid" or "high-gain".
        t: Recorded times [s]; q: robot configurations (N, nq); offset: pivot offset (N, 3).
        reached_phi_E: Whether φ reached φ̄_E within the time limit.
        psi_E_deg: ψ at φ̄_E (or at the end) [deg]; phi_end_deg: φ there [deg].
        t_E: Time of φ̄_E (or of the end) [s].
        slip_m: Horizontal displacement of the pivot at φ̄_E [m]; max_slip_m: its maximum.
        lift_off: Whether the stance foot left the floor; lift_off_t: when [s];
            lift_off_phi_deg: φ then [deg].
        slip_onset_phi_deg: φ when the pivot first slides faster than 2 cm/s (None: never) [deg].
        first_touch: First other link whose geometry reached the floor (None if none);
            first_touch_t, first_touch_phi_deg: when, and φ then.
        impulses: Per impulse set: instant, φ, target and achieved active velocities,
            duration, peak torque, whether the effort limit was reached, whether the pulse
            reached its target (``completed``; a first pulse still on at φ̄_C is cut there).
    """

    label: str
    t: FloatArray
    q: FloatArray
    offset: FloatArray
    reached_phi_E: bool
    psi_E_deg: float
    phi_end_deg: float
    t_E: float
    slip_m: float
    max_slip_m: float
    lift_off: bool
    lift_off_t: float | None
    lift_off_phi_deg: float | None
    slip_onset_phi_deg: float | None
    first_touch: str | None
    first_touch_t: float | None
    first_touch_phi_deg: float | None
    impulses: list[dict[str, Any]] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        """JSON-able summary (without the recorded motion)."""
        return {
            "reached_phi_E": self.reached_phi_E,
            "psi_E_deg": self.psi_E_deg,
            "phi_end_deg": self.phi_end_deg,
            "t_E_s": self.t_E,
            "slip_m": self.slip_m,
            "max_slip_m": self.max_slip_m,
            "lift_off": self.lift_off,
            "lift_off_t_s": self.lift_off_t,
            "lift_off_phi_deg": self.lift_off_phi_deg,
            "slip_onset_phi_deg": self.slip_onset_phi_deg,
            "first_touch": self.first_touch,
            "first_touch_t_s": self.first_touch_t,
            "first_touch_phi_deg": self.first_touch_phi_deg,
            "impulses": self.impulses,
        }


def _robot_v(cm: ContactModel, data: mujoco.MjData, q: FloatArray) -> FloatArray:
    """Robot velocity (Euler rates, active rates) of the MuJoCo state at configuration q."""
    r = cm.robot
    a, b = q[r.passive_idx[0]], q[r.passive_idx[1]]
    R = data.xmat[cm.root_body].reshape(3, 3)
    w = R @ data.qvel[3:6]
    E = np.array(
        [
            [0.0, math.cos(a), math.sin(a) * math.sin(b)],
            [0.0, math.sin(a), -math.cos(a) * math.sin(b)],
            [1.0, 0.0, math.cos(b)],
        ]
    )
    v = np.zeros(r.nv)
    v[r.passive_idx] = np.linalg.solve(E, w)
    v[r.active_idx] = data.qvel[cm.active_dof]
    return v


def _ideal_jump(cm: ContactModel, data: mujoco.MjData, va_des: FloatArray) -> FloatArray:
    """Apply the actuator impulse of Eqs. (5.11)/(5.13) at the current state; return it.

    The impulse Ī (active rows only) is the one that takes the point-foot model from the
    current state to the active velocities ``va_des``. It is applied to the floating-base
    model as a generalized impulse, Δqvel = M⁻¹ S Ī, with the contact left to MuJoCo: if the
    floor supplies the pivot impulse the planner assumes, the active velocities land on
    ``va_des``; if not (the floor cannot pull, friction is finite), they do not.
    """
    from impctl.impulse import jump_from_active_velocities, partition

    r = cm.robot
    q, _ = cm.robot_q(data)
    v = _robot_v(cm, data, q)
    M_pf = r.mass_matrix(q)
    v_plus = jump_from_active_velocities(
        partition(M_pf, r.passive_idx, r.active_idx), v, np.asarray(va_des, float)
    )
    impulse = (M_pf @ (v_plus - v))[r.active_idx]  # [N·m·s], Eq. (5.13)
    m = cm.model
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, data, M)
    gen = np.zeros(m.nv)
    gen[cm.active_dof] = impulse
    data.qvel[:] += np.linalg.solve(M, gen)
    return np.asarray(impulse)


def _rigid_jump(cm: ContactModel, data: mujoco.MjData, va_des: FloatArray) -> FloatArray:
    """The actuator impulse of :func:`_ideal_jump` with the floor's impulse solved rigidly.

    At the instant of the set, the stance foot's contact points (MuJoCo's current contacts on
    the stance geoms) take impulses Λ_i from a rigid, inelastic floor with Coulomb friction:

    1. stick or lift: for the subsets of the points, largest first, the held points' impulses
       from J v⁺ = 0 with v⁺ = v_free + M⁻¹ Jᵀ Λ, v_free = v⁻ + M⁻¹ S Ī (least-norm Λ of the
       Delassus system); the first subset whose Λ all lie in the cone (Λ_n ≥ 0,
       ‖Λ_t‖ ≤ μ Λ_n) and whose released points do not move into the floor is the impact
       (points of one subset stick, the others lift);
    2. if none does, the impact slides: Λ_i in the friction pyramid (``PYRAMID`` edges on the
       cone) of least kinetic energy after the impact (Anitescu's convex form), a bounded
       least-squares problem.

    A plan whose pivot impulse is inside the cone is realised exactly as planned by step 1
    (the pivot held, the other points lifting). MuJoCo continues from v⁺.
    """
    from scipy.optimize import lsq_linear

    impulse = _ideal_jump(cm, data, va_des)  # v_free: the actuator impulse, no floor yet
    m = cm.model
    stance = set(cm.stance_geoms)
    jac = []
    for i in range(data.ncon):
        c = data.contact[i]
        if c.geom1 in stance or c.geom2 in stance:
            body = int(m.geom_bodyid[c.geom1 if c.geom1 in stance else c.geom2])
            jp = np.zeros((3, m.nv))
            mujoco.mj_jac(m, data, jp, None, np.array(c.pos), body)
            jac.append(jp)
    if not jac:
        return impulse
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, data, M)
    Minv = np.linalg.inv(M)
    v_free = np.array(data.qvel)
    mu = cm.friction
    from itertools import combinations

    n = len(jac)
    for size in range(min(n, MAX_MODE_POINTS), 0, -1):
        for held in combinations(range(n), size):
            J = np.vstack([jac[k] for k in held])
            lam = -np.linalg.pinv(J @ Minv @ J.T, rcond=1e-10) @ (J @ v_free)
            lam3 = lam.reshape(-1, 3)
            if np.any(lam3[:, 2] < -1e-12) or np.any(
                np.hypot(lam3[:, 0], lam3[:, 1]) > mu * lam3[:, 2] + 1e-12
            ):
                continue
            v_plus = v_free + Minv @ (J.T @ lam)
            if any(float((jac[k] @ v_plus)[2]) < -1e-9 for k in range(n) if k not in held):
                continue  # a released point would move into the floor
            data.qvel[:] = v_plus
            return impulse
    th = 2 * math.pi * np.arange(PYRAMID) / PYRAMID
    D = np.vstack([mu * np.cos(th), mu * np.sin(th), np.ones(PYRAMID)])  # (3, K)
    A = np.hstack([jp.T @ D for jp in jac])  # generalized impulse of each pyramid edge
    L = np.linalg.cholesky(M)
    sol = lsq_linear(np.linalg.solve(L, A), -(L.T @ v_free), bounds=(0.0, np.inf), tol=1e-12)
    data.qvel[:] = v_free + Minv @ (A @ sol.x)
    return impulse


def _pulse_torque(
    cm: ContactModel, data: mujoco.MjData, va_des: FloatArray, k: float
) -> FloatArray:
    """Computed torque of v̇_a = −k (v_a − v̂_a) on the point-foot model (Eqs. 4.3–4.5)."""
    r = cm.robot
    q, _ = cm.robot_q(data)
    v = _robot_v(cm, data, q)
    act, pas = r.active_idx, r.passive_idx
    M = r.mass_matrix(q)
    h = r.bias(q, v)
    acc = np.empty(r.nv)
    acc[act] = -k * (v[act] - va_des)
    acc[pas] = -np.linalg.solve(M[np.ix_(pas, pas)], M[np.ix_(pas, act)] @ acc[act] + h[pas])
    return np.asarray(M[act, :] @ acc + h[act])


def simulate_contact(
    cm: ContactModel,
    q0: FloatArray,
    v0: FloatArray,
    first_set: FloatArray | None,
    *,
    realisation: str = "ideal",
    gain: float = 1e4,
    t_max: float = 5.0,
) -> ContactRun:
    """Simulate one fall on the floor (see the module docstring).

    Args:
        cm: The contact model.
        q0: Planner's initial configuration (robot coordinates) [rad].
        v0: Planner's initial velocity [rad/s].
        first_set: Active velocities after the first impulse set [rad/s]; None: the default
            fall (no impulses, no locking).
        realisation: "ideal", "rigid" (:func:`_rigid_jump`) or "high-gain".
        gain: k of the high-gain realisation [1/s].
        t_max: Longest simulated time [s].

    Returns:
        The run's measurements and its recorded motion.
    """
    if realisation not in ("ideal", "rigid", "high-gain"):
        raise ValueError(
            f"realisation must be 'ideal', 'rigid' or 'high-gain', got {realisation!r}"
        )
    r = cm.robot
    s = settings_for(r)
    phi_A, phi_C, phi_E = (math.radians(x) for x in (s.phi_A_deg, s.phi_C_deg, s.phi_E_deg))
    m = cm.model
    d = placed_on_floor(cm, q0, v0)
    dt = m.opt.timestep
    k = min(float(gain), 0.5 / dt)
    effort = np.asarray(r.effort_limit[r.active_idx], dtype=np.float64).copy()
    effort[effort <= 0] = np.inf
    pivot0 = np.array(d.site_xpos[cm.pivot_site])
    stance = set(cm.stance_geoms)
    detectors = list(cm.detector_geoms)

    phase = "standing" if first_set is not None else "default"
    pulse: dict[str, Any] | None = None
    impulses: list[dict[str, Any]] = []
    ts, qs, offs = [], [], []
    next_rec = 0.0
    max_slip = 0.0
    no_contact_since: float | None = None
    lift_off_t: float | None = None
    lift_off_phi: float | None = None
    no_contact_phi = 0.0
    slip_phi: float | None = None
    last_xy = np.array(pivot0[:2])
    touch: tuple[str, float, float] | None = None
    phi, psi = cm.lean_angles(d)
    steps = int(round(t_max / dt))
    reached = False

    def begin(label: str, target: FloatArray) -> None:
        nonlocal pulse
        rec = {
            "label": label,
            "t": float(d.time),
            "phi_deg": math.degrees(phi),
            "target_rad_s": np.asarray(target, float).tolist(),
            "before_rad_s": d.qvel[cm.active_dof].tolist(),
        }
        if realisation in ("ideal", "rigid"):
            jump = _ideal_jump if realisation == "ideal" else _rigid_jump
            rec["impulse_Nms"] = jump(cm, d, target).tolist()
            rec.update(duration_s=0.0, peak_torque_Nm=None, effort_saturated=False, completed=True)
            rec["achieved_rad_s"] = d.qvel[cm.active_dof].tolist()
            impulses.append(rec)
            if label == "braking set":
                lock()
        else:
            err0 = float(np.max(np.abs(d.qvel[cm.active_dof] - target)))
            pulse = {"rec": rec, "target": np.asarray(target, float), "err0": err0, "peak": 0.0,
                     "sat": False, "t0": float(d.time)}  # fmt: skip

    def finish(completed: bool) -> None:
        """End the running pulse (``completed``: its velocity target was reached)."""
        nonlocal pulse
        assert pulse is not None
        rec = pulse["rec"]
        rec.update(
            duration_s=float(d.time - pulse["t0"]),
            peak_torque_Nm=pulse["peak"],
            effort_saturated=pulse["sat"],
            completed=completed,
            achieved_rad_s=d.qvel[cm.active_dof].tolist(),
        )
        impulses.append(rec)
        d.ctrl[:] = 0.0
        if rec["label"] == "braking set":
            lock()
        pulse = None

    def lock() -> None:
        for i, eq in enumerate(cm.active_eq):
            m.eq_data[eq, :5] = [d.qpos[cm.active_qpos[i]], 0, 0, 0, 0]
        d.eq_active[cm.active_eq] = 1
        d.ctrl[:] = 0.0

    for step in range(steps + 1):
        # ---- measurements of the current state
        if d.time >= next_rec - 1e-12:
            q, off = cm.robot_q(d)
            ts.append(float(d.time))
            qs.append(q)
            offs.append(off)
            next_rec += RECORD_DT
        slip = float(np.hypot(*(d.site_xpos[cm.pivot_site][:2] - pivot0[:2])))
        max_slip = max(max_slip, slip)
        pxy = np.array(d.site_xpos[cm.pivot_site][:2])
        if slip_phi is None and step > 0 and np.hypot(*(pxy - last_xy)) > SLIP_SPEED * dt:
            slip_phi = math.degrees(phi)
        last_xy = pxy
        in_contact = any(
            (d.contact.geom1[i] in stance) or (d.contact.geom2[i] in stance) for i in range(d.ncon)
        )
        if in_contact:
            no_contact_since = None
        elif lift_off_t is None:
            if no_contact_since is None:
                no_contact_since, no_contact_phi = float(d.time), math.degrees(phi)
            if d.time - no_contact_since >= LIFT_OFF_TIME:
                lift_off_t, lift_off_phi = no_contact_since, no_contact_phi
        if touch is None and step % 5 == 0:
            for g, link in detectors:
                if mujoco.mj_geomDistance(m, d, cm.floor_geom, g, 0.05, None) < 0.0:
                    touch = (link, float(d.time), math.degrees(phi))
                    break
        # ---- phase machine on φ (Eq. 5.17)
        if phi >= phi_E:
            reached = True
            break
        if pulse is not None and phase == "free fall" and phi >= phi_C:
            finish(completed=False)  # the first pulse is still on at φ̄_C: brake now
        if pulse is None:
            if phase == "standing" and phi >= phi_A:
                assert first_set is not None
                phase = "free fall"
                begin("first set", first_set)
            elif phase == "free fall" and phi >= phi_C:
                phase = "locked"
                begin("braking set", np.zeros(len(cm.active_dof)))
        if pulse is not None:
            err = d.qvel[cm.active_dof] - pulse["target"]
            if float(np.max(np.abs(err))) <= SETTLE * max(pulse["err0"], 1e-12) or (
                d.time - pulse["t0"] >= MAX_PULSE
            ):
                finish(completed=float(np.max(np.abs(err))) <= SETTLE * max(pulse["err0"], 1e-12))
            else:
                tau = _pulse_torque(cm, d, pulse["target"], k)
                sat = bool(np.any(np.abs(tau) > effort))
                tau = np.clip(tau, -effort, effort)
                pulse["peak"] = max(pulse["peak"], float(np.max(np.abs(tau))))
                pulse["sat"] = pulse["sat"] or sat
                d.ctrl[:] = tau
        if step == steps:
            break
        mujoco.mj_step(m, d)
        phi, psi = cm.lean_angles(d)

    if pulse is not None:
        finish(completed=False)  # on the floor before the pulse ended
    q, off = cm.robot_q(d)
    ts.append(float(d.time))
    qs.append(q)
    offs.append(off)
    slip = float(np.hypot(*(d.site_xpos[cm.pivot_site][:2] - pivot0[:2])))
    return ContactRun(
        label="default" if first_set is None else realisation,
        t=np.array(ts),
        q=np.array(qs),
        offset=np.array(offs),
        reached_phi_E=reached,
        psi_E_deg=math.degrees(psi),
        phi_end_deg=math.degrees(phi),
        t_E=float(d.time),
        slip_m=slip,
        max_slip_m=max_slip,
        lift_off=lift_off_t is not None,
        lift_off_t=lift_off_t,
        lift_off_phi_deg=lift_off_phi,
        slip_onset_phi_deg=slip_phi,
        first_touch=None if touch is None else touch[0],
        first_touch_t=None if touch is None else touch[1],
        first_touch_phi_deg=None if touch is None else touch[2],
        impulses=impulses,
    )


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
