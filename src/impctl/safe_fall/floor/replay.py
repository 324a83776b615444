"""One planned safe fall replayed on a floor in MuJoCo: a real foot, impulse sets, lock.

:func:`simulate_contact` runs the floating-base contact model of
:mod:`~impctl.safe_fall.floor.mujoco_model` from the planner's initial state (placed so the
stance foot's lowest point, the pivot edge, touches the floor) through the planner's instants:
the first set when the lean angle φ (Eq. 5.4, the lean line from the pivot site to the centre
of mass) reaches φ̄_A, the braking set at φ̄_C, the active joints locked from there to φ̄_E
(Eq. 5.17). The first set drives the active joints to the planner's post-impulse velocities
v̂_a⁺, the braking set to zero, realised (:mod:`~impctl.safe_fall.floor.jumps`)

* ``"ideal"``: ``qvel`` edited once by the actuator impulse Ī of Eqs. (5.11)/(5.13) that
  takes the point-foot model from the current state to the target (Δqvel = M⁻¹ S Ī on the
  floating base); MuJoCo resolves the contact in the following steps — the floor supplies the
  pivot impulse the planner assumes only if it can (it pushes, within friction);
* ``"rigid"``: the same actuator impulse with the floor's impulse at the instant solved as a
  rigid inelastic impact with Coulomb friction at the stance contacts;
* ``"high-gain"``: torque pulses v̇_a = −k (v_a − v̂_a) (Eqs. 4.3–4.5), the computed torque of
  the point-foot model clipped to the URDF effort limits, until the velocity error is below
  0.1 % of its start (k is capped at 1/(2 Δt) for the step Δt of the simulation).

Measured per run: ψ at φ̄_E (same definition as the planner), the slip of the pivot
(horizontal displacement of the pivot site) [m], lift-off of the stance foot (no foot–floor
contact for 2 ms or more), and the first other body whose collision geometry reaches the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from impctl.safe_fall.floor.jumps import ideal_jump, pulse_torque, rigid_jump
from impctl.safe_fall.floor.mujoco_model import ContactModel, placed_on_floor
from impctl.safe_fall.point_foot.settings import settings_for

__all__ = ["ContactRun", "simulate_contact"]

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
        realisation: "ideal", "rigid" (:func:`~impctl.safe_fall.floor.jumps.rigid_jump`) or
            "high-gain".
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
            jump = ideal_jump if realisation == "ideal" else rigid_jump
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
                tau = pulse_torque(cm, d, pulse["target"], k)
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
