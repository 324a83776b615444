"""Energy-conserving gaits of the five-dof point-foot biped, evaluated (Secs. 7.4–7.5).

For a designed gait (:mod:`impctl.gait.solve`), every step is run as the constrained motion of
:mod:`impctl.gait.motion` and checked:

* torques τ2…τ5 by inverse dynamics (Figs. 7.8, 7.11, 7.14) and τ^θ (Eq. 7.46, Figs. 7.9,
  7.12, 7.15) with zero work per step, |∫τ^θ dθ1| ≤ 1e-6 ∫|τ^θ| dθ1;
* the sufficient conditions (7.34)–(7.36) (:func:`impctl.gait.conditions.check_step`);
* no impact at touchdown: the plastic contact impulse (:mod:`impctl.gait.impact`) is zero and
  the post-impact velocity equals the pre-impact one;
* continuity through the leg interchange (the next step starts where this one ends);
* swing-foot clearance (no scuffing: the foot stays above the ground between lift-off and
  touchdown) and the mechanical cost of transport C_mt of Eq. (1.1).

Eq. (7.46) is written with the absolute link angles, Σ τ_j dθ_j/dθ1; the actuator power is
Σ τ_j q̇_j with the *relative* (motor) angles q_j = θ_j − θ_{j−1} (T of Eq. 7.33), which is what
impctl integrates; the literal absolute-angle integral is reported separately.
"""

from __future__ import annotations

import math
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import simpson

from impctl.angles import wrap_angle
from impctl.errors import GaitError
from impctl.gait.conditions import ConditionReport, check_step, swing_contact_point
from impctl.gait.impact import ImpactResult, touchdown_impact
from impctl.gait.motion import StepMotion, constrained_motion
from impctl.gait.solve import GaitDesign, interchange_seed
from impctl.robot.model import Robot

__all__ = [
    "StepEvaluation",
    "GaitEvaluation",
    "evaluate_gait",
    "interchanged_robot",
    "plot_gait",
]

FloatArray = NDArray[np.float64]
G_ACC = 9.81


@dataclass
class StepEvaluation:
    """Checks of one step (see the module docstring)."""

    motion: StepMotion
    conditions: ConditionReport
    impact: ImpactResult
    interchange_residual: float
    min_clearance_mid: float
    min_clearance_interior: float
    step_length: float
    work_literal_absolute: float

    @property
    def work_ratio(self) -> float:
        """|∫τ^θ dθ1| / ∫|τ^θ| dθ1."""
        return abs(self.motion.work) / max(self.motion.work_abs, 1e-300)


@dataclass
class GaitEvaluation:
    """All steps of a gait and its totals."""

    design: GaitDesign
    steps: list[StepEvaluation]
    c_mt: float
    c_mt_absolute: float
    notes: list[str] = field(default_factory=list)

    def metrics(self) -> dict[str, Any]:
        """JSON-able metrics (per step with suffix _1, _2)."""
        out: dict[str, Any] = {k: float(v) for k, v in self.design.parameters().items()}
        out["beta_hat_over_pi"] = out["beta_hat"] / math.pi if "beta_hat" in out else None
        if out["beta_hat_over_pi"] is None:
            del out["beta_hat_over_pi"]
        zero_work = no_impact = no_scuff = completed = True
        for k, ev in enumerate(self.steps, start=1):
            m = ev.motion
            res = ev.conditions.max_residuals()
            out[f"work_J_{k}"] = m.work
            out[f"work_abs_J_{k}"] = m.work_abs
            out[f"work_ratio_{k}"] = ev.work_ratio
            out[f"work_literal_absolute_angles_J_{k}"] = ev.work_literal_absolute
            out[f"step_time_s_{k}"] = m.duration
            out[f"sdot_i_deg_s_{k}"] = math.degrees(m.sdot_i)
            out[f"sdot_f_deg_s_{k}"] = math.degrees(m.sdot_f)
            out[f"peak_torque_Nm_{k}"] = float(np.max(np.abs(m.tau)))
            out[f"eq_7_2_residual_{k}"] = res["eq_7_2_potential_rad"]
            out[f"eq_7_3_residual_{k}"] = res["eq_7_3_kinetic_rad_s"]
            out[f"eq_7_4_residual_{k}"] = res["eq_7_4_no_impact_m_s"]
            out[f"touchdown_height_m_{k}"] = res["touchdown_height_m"]
            out[f"impact_impulse_Ns_{k}"] = float(np.max(np.abs(ev.impact.impulse)))
            out[f"impact_velocity_change_{k}"] = ev.impact.velocity_change
            out[f"impact_energy_loss_J_{k}"] = ev.impact.energy_loss
            out[f"interchange_residual_{k}"] = ev.interchange_residual
            out[f"min_clearance_mid_m_{k}"] = ev.min_clearance_mid
            out[f"min_clearance_interior_m_{k}"] = ev.min_clearance_interior
            out[f"step_length_m_{k}"] = ev.step_length
            completed &= m.completed
            zero_work &= ev.work_ratio <= 1e-6
            no_impact &= ev.impact.velocity_change <= 1e-9 and res["eq_7_4_no_impact_m_s"] <= 1e-9
            no_scuff &= ev.min_clearance_mid > 0.0 and ev.min_clearance_interior > -1e-9
        out.update(
            steps_completed=bool(completed),
            zero_work=bool(zero_work),
            no_impact=bool(no_impact),
            no_scuffing=bool(no_scuff),
            c_mt=self.c_mt,
            c_mt_absolute_work=self.c_mt_absolute,
        )
        return out


def interchanged_robot(robot: Robot) -> Robot:
    """The biped with its legs' roles exchanged (Table 7.3, 'j (2nd step)').

    The sidecar's ``[gait] interchange`` lists link pairs (stance link, swing link). The swing
    link's mass, inertia and length move to the stance link and vice versa; the COM offsets are
    measured from the other end, since a stance link points from the foot up and a swing link
    from the hip down (new stance z = L_sw + z_sw, new swing z = z_st − L_st).

    Raises:
        GaitError: The sidecar has no ``[gait] interchange`` table or it names unknown links.
    """
    pairs = robot.sidecar.tables.get("gait", {}).get("interchange")
    if not pairs:
        raise GaitError(f"robot {robot.name} has no [gait] interchange link pairs in its sidecar")
    root = ET.fromstring(robot.urdf_text)
    links = {ln.get("name"): ln for ln in root.iter("link")}
    child_joint: dict[str | None, ET.Element] = {}
    for j in root.iter("joint"):
        child_joint.setdefault(j.find("parent").get("link"), j)  # type: ignore[union-attr]
    for st_name, sw_name in pairs:
        if st_name not in links or sw_name not in links:
            raise GaitError(
                f"[gait] interchange names unknown link(s) {st_name!r}/{sw_name!r}; links are: "
                + ", ".join(sorted(str(k) for k in links))
            )
        st, sw = links[st_name], links[sw_name]
        j_st, j_sw = child_joint[st_name], child_joint[sw_name]
        L_st = float(j_st.find("origin").get("xyz").split()[2])  # type: ignore[union-attr]
        L_sw = -float(j_sw.find("origin").get("xyz").split()[2])  # type: ignore[union-attr]
        st_children = [c for c in st if c.tag in ("inertial", "visual")]
        sw_children = [c for c in sw if c.tag in ("inertial", "visual")]
        for c in st_children:
            st.remove(c)
        for c in sw_children:
            sw.remove(c)
        for c in sw_children:
            _shift_z(c, lambda z, L=L_sw: L + z)
            st.append(c)
        for c in st_children:
            _shift_z(c, lambda z, L=L_st: z - L)
            sw.append(c)
        _set_z(j_st, L_sw)
        _set_z(j_sw, -L_st)
    text = ET.tostring(root, encoding="unicode")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{robot.name}.urdf"
        path.write_text(text, encoding="utf-8")
        return Robot(path, robot.sidecar, name=f"{robot.name}_interchanged")


def _shift_z(el: ET.Element, f: Any) -> None:
    org = el.find("origin")
    if org is None:
        return
    x, y, z = (float(t) for t in org.get("xyz", "0 0 0").split())
    org.set("xyz", f"{x} {y} {f(z)}")


def _set_z(joint: ET.Element, z: float) -> None:
    org = joint.find("origin")
    x, y, _ = (float(t) for t in org.get("xyz", "0 0 0").split())  # type: ignore[union-attr]
    org.set("xyz", f"{x} {y} {z}")  # type: ignore[union-attr]


def _clearance(robot: Robot, m: StepMotion) -> tuple[float, float, FloatArray]:
    heights = np.array([swing_contact_point(robot, q, v)[0][1] for q, v in zip(m.q, m.v)])
    half = abs(m.s[0])
    mid = np.abs(m.s) <= 0.9 * half
    interior = heights[1:-1]
    return float(np.min(heights[mid])), float(np.min(interior)), heights


def evaluate_gait(design: GaitDesign, sdot_i: float, n_samples: int = 401) -> GaitEvaluation:
    """Run every step of ``design`` from θ̇1ⁱ = ``sdot_i`` and check it (module docstring).

    Args:
        design: A one- or two-step design.
        sdot_i: Initial stance-ankle velocity of the first step [rad/s] (negative: walking
            in +x, θ1 from β/2 to −β/2).
        n_samples: Samples per step.

    Raises:
        GaitError: A step fails (ṡ vanishes or the reduced dynamics is singular).
    """
    evals: list[StepEvaluation] = []
    sdot = sdot_i
    n = len(design.steps)
    motions = []
    for k, (step, robot) in enumerate(zip(design.steps, design.robots)):
        m = constrained_motion(robot, step, sdot, n_samples=n_samples)
        if not m.completed:
            raise GaitError(
                f"step {k + 1} does not complete: the stance ankle velocity vanishes at "
                f"theta1 = {m.s_end:.4f} rad (singular reduced dynamics: {m.singular})"
            )
        motions.append(m)
        # the next step starts with the relabelled end state
        qs_f, vs_f = robot.to_seed(m.q[-1], m.v[-1])
        _, v_next = interchange_seed(qs_f, vs_f)
        sdot = float(v_next[0])
    total_work = total_abs = total_len = 0.0
    mass = design.robots[0].total_mass
    for k, (m, robot) in enumerate(zip(motions, design.robots)):
        cond = check_step(robot, m.q[0], m.v[0], m.q[-1], m.v[-1])
        imp = touchdown_impact(robot, m.q[-1], m.v[-1])
        # interchange: relabel the post-impact state and compare with the next step's start
        nxt = motions[(k + 1) % n]
        r_next = design.robots[(k + 1) % n]
        qs_f, _ = robot.to_seed(m.q[-1], m.v[-1])
        qs_n, vs_n = interchange_seed(qs_f, robot.seed_T @ imp.v_plus)
        q0s, v0s = r_next.to_seed(nxt.q[0], nxt.v[0])
        resid = float(max(np.max(np.abs(wrap_angle(qs_n - q0s))), np.max(np.abs(vs_n - v0s))))
        mid, interior, _ = _clearance(robot, m)
        step_len = float(swing_contact_point(robot, m.q[-1], m.v[-1])[0][0])
        dth = np.gradient(m.q_seed[:, robot.active_idx], m.s, axis=0)
        lit = float(simpson(np.sum(m.tau * dth, axis=1), x=m.s))
        evals.append(StepEvaluation(m, cond, imp, resid, mid, interior, step_len, lit))
        total_work += m.work
        total_abs += m.work_abs
        total_len += abs(step_len)
    weight = mass * G_ACC
    return GaitEvaluation(
        design,
        evals,
        c_mt=total_work / (weight * total_len),
        c_mt_absolute=total_abs / (weight * total_len),
    )


def _segments(robot: Robot, q: FloatArray) -> list[tuple[FloatArray, FloatArray]]:
    """Line segments joint-to-joint and joint-to-tip frames, world (x, z)."""
    import pinocchio as pin

    model, data = robot.model, robot.data
    pin.forwardKinematics(model, data, robot.full_q(q))
    pin.updateFramePlacements(model, data)
    segs = []
    for j in range(2, model.njoints):
        p = model.parents[j]
        if p == 0:
            continue
        segs.append((data.oMi[p].translation[[0, 2]], data.oMi[j].translation[[0, 2]]))
    for fid, f in enumerate(model.frames):
        if f.type == pin.FrameType.FIXED_JOINT and f.parentJoint != 0:
            segs.append(
                (data.oMi[f.parentJoint].translation[[0, 2]], data.oMf[fid].translation[[0, 2]])
            )
    return segs


def plot_gait(evaluation: GaitEvaluation, path: Path, title: str = "") -> None:
    """Torques (Figs. 7.8/7.11/7.14), τ^θ (7.9/7.12/7.15) and stick figures (7.10/7.13/7.16)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 11))
    axes = fig.subplots(3, 1)
    t0 = 0.0
    x0 = 0.0
    for k, ev in enumerate(evaluation.steps):
        m = ev.motion
        robot = evaluation.design.robots[k]
        for j, name in enumerate(robot.active_names):
            axes[0].plot(
                t0 + m.t, m.tau[:, j], color=f"C{j}", label=f"τ{j + 2} ({name})" if k == 0 else None
            )
        axes[1].plot(m.s, m.tau_theta, label=f"step {k + 1}: ∫ = {m.work:.1e} J")
        for q in m.q[:: max(1, len(m.q) // 8)]:
            for a, b in _segments(robot, q):
                axes[2].plot([x0 + a[0], x0 + b[0]], [a[1], b[1]], color=f"C{k}", lw=1.2)
        t0 += m.t[-1]
        x0 += ev.step_length
    axes[0].set(xlabel="t [s]", ylabel="motor torque [N·m]")
    axes[0].legend(fontsize=8)
    axes[1].set(xlabel="θ1 [rad]", ylabel="τ^θ [N·m] (Eq. 7.46)")
    axes[1].axhline(0.0, color="k", lw=0.5)
    axes[1].legend(fontsize=8)
    axes[2].axhline(0.0, color="k", lw=1)
    axes[2].set(xlabel="x [m]", ylabel="z [m]", aspect="equal")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
