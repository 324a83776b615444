"""Closed-loop walking: a biped tracking its energy-conserving gait, with real impacts.

Over 400 lines: the closed-loop walking controller of Sec. 7.6 with its phase machine is one unit.

Beyond the seed (its Ch. 7 gaits are open-loop designs): the biped of a
:class:`~impctl.gait.solve.GaitDesign` is simulated by :func:`impctl.simulate.simulate` under a
virtual-constraint controller, with a rigid plastic impact (:mod:`impctl.gait.impact`) at each
touchdown and the leg interchange of Sec. 7.5.2.2 after it.

**Controller.** The gait Φ(s) (Eq. 7.13) ties the actuated seed coordinates to the passive one
s = θ1; in the URDF's coordinates q_d(s) = T⁻¹(Φ(s) − c) (Eq. 7.33). The outputs are
y = q_a − q_d,a(s), with ẏ = H q̇, H = [−q_d,a'(s) e_sᵀ + E_a]. Feedback linearisation with the
controller's *nominal* model (M, h of the nominal URDF; the plant may differ):

    ÿ = H M⁻¹ (S τ − h) − q_d,a''(s) ṡ² = −K_p y − K_d ẏ
    ⇒  (H M⁻¹ S) τ = H M⁻¹ h + q_d,a'' ṡ² − K_p y − K_d ẏ.

On y ≡ 0 the motion is the constrained motion of :mod:`impctl.gait.motion` (the hybrid zero
dynamics) and the torques are its inverse-dynamics torques.

**Touchdown guard.** The designed swing foot is on the ground twice: it grazes it at s = 0
(Φ(0) = (0, 0, 0, π, π): legs straight and together, a finding of the gait scenarios) and lands
at s = s_f with zero velocity (Eq. 7.4), i.e. *tangentially*: h(s_f) = h'(s_f) = 0, h'' > 0, so
the height alone need not change sign at touchdown. The guard is armed only after s passes
``arm_fraction`` of the way from the midpoint to s_f (ignoring the graze) and then fires at the
first zero of min(h(q), ℓ·(s − s_f)·sgn(s_i − s_f)), ℓ = 1 m/rad: the foot reaches the ground, or
the stance angle reaches the designed touchdown angle (where the foot height is the tracking
error; it is reported as ``touchdown_height``).

**Impact and interchange.** At the guard the plant's plastic impact gives q̇⁺ (the swing foot
stops, the old stance foot is released, assumption A1); the state is relabelled with
:func:`impctl.gait.solve.interchange_seed` and the simulation continues on the next step's plant
(:class:`~impctl.hybrid.SwitchRobot`). This is :class:`PointFootContact`; the Synthetic-Wheel
Biped's arc feet use :class:`RollingArcContact` (touchdown at the stance arc's end, rolling
impact of the swing arc, its own relabelling); :func:`contact_model` picks one per robot.

**Cost of transport.** Eq. (1.1) of the seed defines C_mt = Σ_i ∫ τ_i θ̇_i dt / (m g d) — the
*net* mechanical energy required by the gait (regeneration allowed, Sec. 1.6, after discussing
[84, 85]); the motor power is Σ τ_j q̇_j over the actuated (relative) joints. impctl computes the
net work of each step exactly from the energy balance W_k = E(end of flow) − E(start) (the
passive ankle does no work) and reports also the positive-work (Srinivasan–Ruina) and
absolute-work (Hobbelen–Wisse) variants from the sampled power. Over a periodic walk the net
work replaces the impact losses.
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

from impctl.errors import GaitError
from impctl.gait.conditions import swing_contact_point
from impctl.gait.impact import ImpactResult, touchdown_impact
from impctl.gait.solve import GaitDesign, interchange_seed
from impctl.gait.trajectory_family import GaitStep
from impctl.hybrid import Guard, Reset, SwitchRobot, Terminate, VelocityJump
from impctl.robot.model import Robot
from impctl.simulate import simulate
from impctl.trajectory import Trajectory

__all__ = [
    "VirtualConstraintController",
    "PointFootContact",
    "RollingArcContact",
    "contact_model",
    "sampled_power",
    "WalkingSystem",
    "StepRecord",
    "WalkResult",
    "perturbed_masses",
    "walk",
    "gait_initial_state",
    "G_ACC",
]

FloatArray = NDArray[np.float64]
G_ACC = 9.81


def perturbed_masses(robot: Robot, factor: float, links: list[str] | None = None) -> Robot:
    """The robot with its link masses multiplied by ``factor`` (inertias unchanged).

    The URDF's ``<mass value>`` elements are edited and the result loaded from a temporary file
    with the same sidecar.

    Args:
        robot: Nominal robot.
        factor: Mass factor (1.01 for a 1 % error).
        links: Links to scale (default: every link with an ``<inertial>``).

    Raises:
        GaitError: A factor that is not positive, or an unknown link name.
    """
    if not factor > 0.0:
        raise GaitError(f"mass factor must be positive, got {factor}")
    root = ET.fromstring(robot.urdf_text)
    names = [ln.get("name") for ln in root.iter("link")]
    if links is not None:
        bad = [n for n in links if n not in names]
        if bad:
            raise GaitError(f"unknown link(s) {bad}; links are: {', '.join(map(str, names))}")
    for ln in root.iter("link"):
        if links is not None and ln.get("name") not in links:
            continue
        mass = ln.find("inertial/mass")
        if mass is not None:
            mass.set("value", repr(float(mass.get("value", "0")) * factor))
    text = ET.tostring(root, encoding="unicode")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{robot.name}.urdf"
        path.write_text(text, encoding="utf-8")
        return Robot(path, robot.sidecar, name=f"{robot.name}_mass_x{factor:g}")


def _desired(robot: Robot, step: GaitStep, s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    Ti = robot._seed_T_inv
    return Ti @ (step.phi(s) - robot.seed_c), Ti @ step.dphi(s), Ti @ step.ddphi(s)


def gait_initial_state(
    robot: Robot, step: GaitStep, sdot_i: float
) -> tuple[FloatArray, FloatArray]:
    """(q, q̇) at the start of ``step`` with stance-ankle velocity ``sdot_i`` (URDF coordinates)."""
    q, dq, _ = _desired(robot, step, step.s_i)
    return q, dq * sdot_i


class PointFootContact:
    """Touchdown of a point-foot biped (the five-dof biped): module docstring.

    Guard min(h, ℓ (s − s_f) sgn(s_i − s_f)); plastic impact :func:`~impctl.gait.impact.
    touchdown_impact`; relabelling :func:`~impctl.gait.solve.interchange_seed`; the stance foot
    advances to the swing foot.
    """

    name = "point foot"
    fall_height = 0.5  #: the COM below this height [m]: the biped has fallen
    foot_guard = True  #: the guard includes the swing-foot height

    def height(self, plant: Robot, q: FloatArray) -> float:
        """Swing-foot height [m]."""
        return float(swing_contact_point(plant, q, np.zeros_like(q))[0][1])

    def touchdown_fn(self, plant: Robot, step: GaitStep, s: float, q: FloatArray) -> float:
        """Guard function (fires + → −)."""
        return min(self.height(plant, q), math.copysign(1.0, step.s_i - step.s_f) * (s - step.s_f))

    def impact(self, plant: Robot, q: FloatArray, v: FloatArray) -> ImpactResult:
        """The plastic impact at the swing foot."""
        return touchdown_impact(plant, q, v)

    def interchange(
        self, plant: Robot, nxt: Robot, q: FloatArray, v: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """The post-impact state relabelled for the next step, in ``nxt``'s coordinates."""
        qs, vs = plant.to_seed(q, v)
        qn_s, vn_s = interchange_seed(qs, vs)
        return nxt.from_seed(qn_s, vn_s)

    def step_length(self, plant: Robot, q: FloatArray, nxt: Robot, qn: FloatArray) -> float:
        """World x by which the model's root (the stance foot) advances [m]."""
        return float(swing_contact_point(plant, q, np.zeros_like(q))[0][0])


class RollingArcContact(PointFootContact):
    """Touchdown of the Synthetic-Wheel Biped (Sec. 7.3.1): arc feet rolling without slip.

    The hip stays at height R (both arcs are centred at it), so the swing arc's lowest point is
    always at ground level; the step ends when the stance arc runs out, at s = s_f = β/2 (the
    guard is the stance angle alone). At that instant the swing arc starts to roll: a plastic
    impact makes its contact point's horizontal velocity zero (the old stance arc is released),

        M_e (q̇_e⁺ − q̇_e⁻) = J_cᵀ λ,   J_c q̇_e⁺ = 0,

    on the model with the rolling joint x free (q_e = (x, θ, φ, ψ)); with ψ̇ᶠ = 0 (Eq. 7.17) the
    impulse vanishes. Leg interchange (seed coordinates of Eq. 7.14): θ⁺ = θ + ψ (the old
    swing leg becomes the stance leg), φ⁺ = φ − ψ (torso relative to it), ψ⁺ = −ψ.
    """

    name = "rolling arc feet"
    fall_height = -math.inf  # the hip cannot fall in this model
    foot_guard = False

    def touchdown_fn(self, plant: Robot, step: GaitStep, s: float, q: FloatArray) -> float:
        """Guard function: the stance arc's end, s − s_f (fires + → −)."""
        return math.copysign(1.0, step.s_i - step.s_f) * (s - step.s_f)

    def impact(self, plant: Robot, q: FloatArray, v: FloatArray) -> ImpactResult:
        """The plastic rolling impact of the swing arc (class docstring)."""
        import pinocchio as pin

        model, data = plant.model, plant.data
        table = plant.sidecar.tables.get("gait", {})
        R = float(table.get("foot_radius", 0.0))
        fid = model.getFrameId(str(table.get("swing_foot_frame")))
        qe, ve = plant.full_q(q), plant.full_v(v)
        M = pin.crba(model, data, qe)
        M = np.triu(M) + np.triu(M, 1).T
        J6 = pin.computeFrameJacobian(model, data, qe, fid, pin.LOCAL_WORLD_ALIGNED)
        # x velocity of the arc's lowest point, R below the frame origin: v_x + ω_y (−R)
        Jc = (J6[0] - R * J6[4]).reshape(1, -1)
        n = model.nv
        K = np.zeros((n + 1, n + 1))
        K[:n, :n] = M
        K[:n, n:] = -Jc.T
        K[n:, :n] = Jc
        sol = np.linalg.solve(K, np.concatenate((M @ ve, [0.0])))
        vp = sol[:n]
        v_plus = vp[1:] if plant.mimics else vp
        # slip velocity of the released stance arc: ẋ⁺ − (−R θ̇⁺)
        slip = float(vp[0] - plant.full_v(v_plus)[0])
        return ImpactResult(
            v_plus=np.array(v_plus),
            base_velocity_plus=np.array([slip, 0.0]),
            impulse=np.array([float(sol[n]), 0.0]),
            foot_velocity_minus=np.array([float(Jc[0] @ ve), 0.0]),
            energy_loss=float(0.5 * ve @ M @ ve - 0.5 * vp @ M @ vp),
            velocity_change=float(np.max(np.abs(np.array(v_plus) - v))),
        )

    def interchange(
        self, plant: Robot, nxt: Robot, q: FloatArray, v: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """(θ, φ, ψ) → (θ + ψ, φ − ψ, −ψ), velocities alike (seed coordinates)."""
        qs, vs = plant.to_seed(q, v)
        P = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, -1.0], [0.0, 0.0, -1.0]])
        return nxt.from_seed(P @ qs, P @ vs)

    def step_length(self, plant: Robot, q: FloatArray, nxt: Robot, qn: FloatArray) -> float:
        """World shift keeping the hip in place across the relabelling [m]."""
        return float(
            plant.frame_placement(q, "hip").translation[0]
            - nxt.frame_placement(qn, "hip").translation[0]
        )


def contact_model(robot: Robot) -> PointFootContact:
    """The touchdown model for a biped: rolling arc feet if it has a rolling (mimic) joint."""
    return RollingArcContact() if robot.mimics else PointFootContact()


class VirtualConstraintController:
    """Computed-torque tracking of y = q_a − q_d,a(θ1) → 0 (module docstring).

    Args:
        model: The controller's (nominal) model of the current step's biped.
        step: The gait step whose virtual constraints are imposed.
        omega: Natural frequency of the output error dynamics [rad/s].
        zeta: Damping ratio.
    """

    def __init__(self, model: Robot, step: GaitStep, omega: float = 30.0, zeta: float = 1.0):
        if len(model.passive_idx) != 1:
            raise GaitError(
                f"virtual constraints need one passive joint; {model.name} has "
                f"{model.passive_names}"
            )
        self.model = model
        self.step = step
        self.kp = omega**2
        self.kd = 2.0 * zeta * omega
        self._Ts = model.seed_T[0]
        self._cs = float(model.seed_c[0])
        self._act = model.active_idx
        self._S = model.S

    def phase_variable(self, q: FloatArray, v: FloatArray) -> tuple[float, float]:
        """(s, ṡ): the seed's passive coordinate θ1 and its rate."""
        return float(self._Ts @ q + self._cs), float(self._Ts @ v)

    def output(self, q: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(y, ẏ): the virtual-constraint errors of the actuated joints [rad, rad/s]."""
        s, sd = self.phase_variable(q, v)
        qd, dqd, _ = _desired(self.model, self.step, s)
        a = self._act
        return q[a] - qd[a], v[a] - dqd[a] * sd

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Motor torques (na,) [N·m] of the feedback-linearising law."""
        s, sd = self.phase_variable(q, v)
        qd, dqd, ddqd = _desired(self.model, self.step, s)
        a = self._act
        H = -np.outer(dqd[a], self._Ts)
        H[np.arange(len(a)), a] += 1.0
        y = q[a] - qd[a]
        yd = H @ v
        M = self.model.mass_matrix(q)
        h = self.model.bias(q, v)
        Minv_S = np.linalg.solve(M, self._S)
        Minv_h = np.linalg.solve(M, h)
        rhs = H @ Minv_h + ddqd[a] * sd**2 - self.kp * y - self.kd * yd
        return np.asarray(np.linalg.solve(H @ Minv_S, rhs), dtype=np.float64)


@dataclass
class StepRecord:
    """One completed step of the closed-loop walk.

    Attributes:
        index: Step number (0-based).
        t_start, t_touchdown: Start and touchdown times [s].
        touchdown_by: "foot" (h reached 0) or "angle" (θ1 reached θ1ᶠ first).
        touchdown_height: Swing-foot height at touchdown [m].
        touchdown_theta1: θ1 at touchdown [rad].
        step_length: Swing-foot x at touchdown relative to the stance foot [m].
        energy_start, energy_touchdown: Plant mechanical energy [J].
        net_work: Actuator work over the step, energy balance [J].
        impact: The plastic impact.
        sdot_minus: θ̇1 just before touchdown [rad/s].
        max_tracking_error: max |y| over the step [rad].
        min_mid_height: Smallest swing-foot height away from the step's ends (5 % margins) [m].
        positive_work: Σ_j ∫ max(τ_j q̇_j, 0) dt from the samples [J].
        absolute_work: Σ_j ∫ |τ_j q̇_j| dt from the samples [J].
    """

    index: int
    t_start: float
    t_touchdown: float
    touchdown_by: str
    touchdown_height: float
    touchdown_theta1: float
    step_length: float
    energy_start: float
    energy_touchdown: float
    net_work: float
    impact: ImpactResult
    sdot_minus: float = 0.0
    max_tracking_error: float = 0.0
    min_mid_height: float = math.inf
    positive_work: float = 0.0
    absolute_work: float = 0.0


class WalkingSystem:
    """The hybrid walker for :func:`impctl.simulate.simulate`: controller + touchdown resets.

    Phases "swing" (guard armed off) and "landing" (touchdown guard armed). The touchdown reset
    applies the plant's plastic impact as a :class:`~impctl.hybrid.VelocityJump` (recorded as an
    event with its energy jump) and the leg interchange as a :class:`~impctl.hybrid.SwitchRobot`.

    Args:
        design: The gait (one step, or two alternating steps).
        plants: The simulated bipeds per step of the cycle (same length as ``design.robots``).
        n_steps: Steps to walk before terminating.
        omega, zeta: Controller gains.
        arm_fraction: The touchdown guard is armed at s = s_mid + arm_fraction (s_f − s_mid).
        hip_min: Terminate (fall) if the centre of mass drops below this height [m] (default:
            the contact model's ``fall_height``).
    """

    def __init__(
        self,
        design: GaitDesign,
        plants: list[Robot],
        n_steps: int,
        omega: float = 30.0,
        zeta: float = 1.0,
        arm_fraction: float = 0.5,
        hip_min: float | None = None,
    ) -> None:
        if len(plants) != len(design.robots):
            raise GaitError(f"{len(plants)} plants for a {len(design.robots)}-step gait")
        self.design = design
        self.plants = plants
        self.n_steps = int(n_steps)
        self.ctrls = [
            VirtualConstraintController(r, st, omega, zeta)
            for r, st in zip(design.robots, design.steps)
        ]
        self.arm_fraction = arm_fraction
        self.contact = contact_model(plants[0])
        self.hip_min = self.contact.fall_height if hip_min is None else hip_min
        self.k = 0  # step counter
        self.phase = "swing"
        self.records: list[StepRecord] = []
        self.t_start = 0.0
        self.e_start = math.nan
        self.stop_reason = "running"

    @property
    def cycle(self) -> int:
        """Index of the current step in the gait's cycle."""
        return self.k % len(self.design.steps)

    @property
    def ctrl(self) -> VirtualConstraintController:
        """The controller of the current step."""
        return self.ctrls[self.cycle]

    @property
    def plant(self) -> Robot:
        """The plant of the current step."""
        return self.plants[self.cycle]

    def start(self, q: FloatArray, v: FloatArray, t: float = 0.0) -> None:
        """Record the start of the first step."""
        self.t_start = t
        self.e_start = self.plant.energy(q, v)

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Torques of the current step's controller."""
        return self.ctrl.torque(t, q, v)

    def guards(self) -> list[Guard]:
        """Arming (swing) or touchdown (landing) guard, plus stall and fall guards."""
        st = self.ctrl.step
        sgn = math.copysign(1.0, st.s_f - st.s_i)  # direction of travel of s
        s_mid = 0.5 * (st.s_i + st.s_f)
        s_arm = s_mid + self.arm_fraction * (st.s_f - s_mid)
        ctrl = self.ctrl
        out = [
            Guard("stall", lambda t, q, v: sgn * ctrl.phase_variable(q, v)[1], -1),
            Guard("fall", lambda t, q, v: self._hip_height(q) - self.hip_min, -1),
        ]
        if self.phase == "swing":
            out.append(
                Guard("arm", lambda t, q, v: sgn * (ctrl.phase_variable(q, v)[0] - s_arm), 1)
            )
        else:
            out.append(Guard("touchdown", lambda t, q, v: self._touchdown_fn(q, v), -1))
        return out

    def _hip_height(self, q: FloatArray) -> float:
        # the centre of mass height stands in for the hip: below hip_min the biped has fallen
        return float(self.plant.com(q)[2])

    def _touchdown_fn(self, q: FloatArray, v: FloatArray) -> float:
        s, _ = self.ctrl.phase_variable(q, v)
        return self.contact.touchdown_fn(self.plant, self.ctrl.step, s, q)

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> list[Reset]:
        """Arm the touchdown guard; at touchdown, impact + interchange (+ stop after n_steps)."""
        if name == "arm":
            self.phase = "landing"
            return []
        if name in ("stall", "fall"):
            self.stop_reason = name
            return [Terminate(name)]
        # touchdown
        plant = self.plant
        st = self.ctrl.step
        s, sd = self.ctrl.phase_variable(q, v)
        h = self.contact.height(plant, q)
        angle = math.copysign(1.0, st.s_i - st.s_f) * (s - st.s_f)
        by = "foot" if self.contact.foot_guard and h <= angle else "angle"
        imp = self.contact.impact(plant, q, v)
        e_td = plant.energy(q, v)
        nxt = self.plants[(self.k + 1) % len(self.design.steps)]
        qn, vn = self.contact.interchange(plant, nxt, q, imp.v_plus)
        self.records.append(
            StepRecord(
                index=self.k,
                t_start=self.t_start,
                t_touchdown=t,
                touchdown_by=by,
                touchdown_height=h,
                touchdown_theta1=s,
                step_length=self.contact.step_length(plant, q, nxt, qn),
                energy_start=self.e_start,
                energy_touchdown=e_td,
                net_work=e_td - self.e_start,
                impact=imp,
                sdot_minus=sd,
            )
        )
        self.k += 1
        self.phase = "swing"
        self.t_start = t
        self.e_start = nxt.energy(qn, vn)
        resets: list[Reset] = [
            VelocityJump(v_plus=imp.v_plus, label=f"touchdown {self.k}"),
            SwitchRobot(nxt, qn, vn, label="leg interchange", data={"step": self.k}),
        ]
        if self.k >= self.n_steps:
            self.stop_reason = "steps done"
            resets.append(Terminate("steps done"))
        return resets


@dataclass
class WalkResult:
    """A closed-loop walk and its figures of merit."""

    traj: Trajectory
    system: WalkingSystem
    steps: list[StepRecord]
    mass: float
    stop_reason: str
    notes: list[str] = field(default_factory=list)

    @property
    def steps_completed(self) -> int:
        """Touchdowns reached."""
        return len(self.steps)

    @property
    def distance(self) -> float:
        """Σ step lengths [m]."""
        return float(sum(abs(r.step_length) for r in self.steps))

    @property
    def net_work(self) -> float:
        """Σ net actuator work (energy balance) [J]."""
        return float(sum(r.net_work for r in self.steps))

    def cost_of_transport(self) -> float:
        """C_mt of Eq. (1.1): net actuator work / (m g d)."""
        return self.net_work / (self.mass * G_ACC * max(self.distance, 1e-300))

    def cost_of_transport_positive(self) -> float:
        """Σ_j ∫ max(τ_j q̇_j, 0) dt / (m g d) (Srinivasan–Ruina [85])."""
        w = sum(r.positive_work for r in self.steps)
        return float(w / (self.mass * G_ACC * max(self.distance, 1e-300)))

    def cost_of_transport_absolute(self) -> float:
        """Σ ∫|τ_j q̇_j| dt / (m g d) (Hobbelen–Wisse [84])."""
        w = sum(r.absolute_work for r in self.steps)
        return float(w / (self.mass * G_ACC * max(self.distance, 1e-300)))

    def impact_losses(self) -> list[float]:
        """Kinetic energy lost at each touchdown [J]."""
        return [r.impact.energy_loss for r in self.steps]

    def metrics(self) -> dict[str, Any]:
        """JSON-able summary."""
        losses = self.impact_losses()
        return {
            "steps_completed": self.steps_completed,
            "stop_reason": self.stop_reason,
            "cost_of_transport": self.cost_of_transport(),
            "cost_of_transport_positive_work": self.cost_of_transport_positive(),
            "cost_of_transport_absolute_work": self.cost_of_transport_absolute(),
            "net_work_J": self.net_work,
            "absolute_work_J": float(sum(r.absolute_work for r in self.steps)),
            "distance_m": self.distance,
            "impact_loss_total_J": float(sum(losses)),
            "impact_loss_max_J": float(max(losses, default=0.0)),
            "impact_loss_last_J": float(losses[-1]) if losses else 0.0,
            "max_tracking_error_rad": float(
                max((r.max_tracking_error for r in self.steps), default=0.0)
            ),
            "touchdowns_by_angle": sum(r.touchdown_by == "angle" for r in self.steps),
            "max_touchdown_height_m": float(
                max((abs(r.touchdown_height) for r in self.steps), default=0.0)
            ),
            "min_mid_step_height_m": float(
                min((r.min_mid_height for r in self.steps), default=0.0)
            ),
            "max_impact_impulse_Ns": float(
                max((np.max(np.abs(r.impact.impulse)) for r in self.steps), default=0.0)
            ),
            "old_stance_foot_lifts_off": bool(
                all(r.impact.base_velocity_plus[1] >= -1e-9 for r in self.steps)
            ),
            "step_time_s_last": (self.steps[-1].t_touchdown - self.steps[-1].t_start)
            if self.steps
            else 0.0,
            "thetadot_f_deg_s_first": float(math.degrees(self.steps[0].sdot_minus))
            if self.steps
            else 0.0,
            "thetadot_f_deg_s_last": float(math.degrees(self.steps[-1].sdot_minus))
            if self.steps
            else 0.0,
        }

    def step_slices(self) -> list[slice]:
        """Sample ranges of the trajectory belonging to each completed step (flow only)."""
        tr = self.traj
        out = []
        for r in self.steps:
            i0 = int(np.searchsorted(tr.t, r.t_start, side="right")) - 1
            i1 = int(np.searchsorted(tr.t, r.t_touchdown, side="left"))
            out.append(slice(max(i0, 0), i1 + 1))
        return out


def sampled_power(
    traj: Trajectory, robots: dict[str, Robot], sl: slice
) -> tuple[FloatArray, FloatArray]:
    """(t, per-joint motor power τ_j q̇_j) on the samples ``sl`` of a walking trajectory."""
    t = traj.t[sl]
    P = []
    for k in range(sl.start, sl.stop):
        r = robots[traj.robot[k]]
        P.append(traj.tau[k] * traj.v[k][r.active_idx])
    return t, np.array(P)


def walk(
    design: GaitDesign,
    sdot_i: float,
    n_steps: int = 10,
    plants: list[Robot] | None = None,
    omega: float = 30.0,
    zeta: float = 1.0,
    max_step: float = 0.002,
    t_max: float | None = None,
) -> WalkResult:
    """Simulate the closed-loop walk (module docstring) from the gait's initial state.

    Args:
        design: The gait the controller tracks (its robots are the controller's models).
        sdot_i: Initial stance-ankle velocity [rad/s].
        n_steps: Steps to walk.
        plants: Simulated bipeds per step of the cycle (default: the design's robots).
        omega: Natural frequency of the output error dynamics [rad/s].
        zeta: Its damping ratio.
        max_step: Integrator step bound [s] (also the sampling of the recorded trajectory).
        t_max: Time limit [s] (default 3 s per step).

    Raises:
        GaitError: Mismatched plants.
    """
    plants = list(plants) if plants is not None else list(design.robots)
    sys_ = WalkingSystem(design, plants, n_steps, omega, zeta)
    q0, v0 = gait_initial_state(design.robots[0], design.steps[0], sdot_i)
    sys_.start(q0, v0)
    traj = simulate(
        plants[0],
        sys_,
        q0,
        v0,
        t_max if t_max is not None else 3.0 * n_steps,
        max_step=max_step,
        rtol=1e-10,
        atol=1e-10,
    )
    res = WalkResult(traj, sys_, sys_.records, plants[0].total_mass, sys_.stop_reason)
    robots = {r.name: r for r in plants}
    for rec, sl in zip(res.steps, res.step_slices()):
        t, P = sampled_power(traj, robots, sl)
        rec.positive_work = float(np.sum(np.trapezoid(np.maximum(P, 0.0), t, axis=0)))
        rec.absolute_work = float(np.sum(np.trapezoid(np.abs(P), t, axis=0)))
        ctrl = sys_.ctrls[rec.index % len(design.steps)]
        errs, hmid = [], []
        for k in range(sl.start, sl.stop):
            y, _ = ctrl.output(traj.q[k], traj.v[k])
            errs.append(float(np.max(np.abs(y))))
            s, _ = ctrl.phase_variable(traj.q[k], traj.v[k])
            st = ctrl.step
            if abs(s - st.s_i) > 0.05 * abs(st.s_f - st.s_i) and abs(s - st.s_f) > 0.05 * abs(
                st.s_f - st.s_i
            ):
                hmid.append(sys_.contact.height(robots[traj.robot[k]], traj.q[k]))
        rec.max_tracking_error = max(errs) if errs else 0.0
        rec.min_mid_height = min(hmid) if hmid else math.inf
    return res
