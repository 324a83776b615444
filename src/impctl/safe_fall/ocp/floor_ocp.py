"""The safe fall on a floor as a contact OCP (Crocoddyl), validated in MuJoCo.

The point-foot OCP (:mod:`.problem`) keeps the seed's pivot; this one poses the fall on the
floor of :mod:`impctl.safe_fall.floor`: the robot is a floating base (a free flyer on the
stance foot's body, where the planner has its z-x-z Euler angles, Eq. 5.2), the stance foot
touches the floor through Crocoddyl's contact models, and the torques act until the landing.

**Contact phases** (:mod:`.floor_model`): the contact set at each node is the one the default
(zero-torque) fall has in MuJoCo on the floor planner's model (every body pushes) at that
instant — a flat sole (``ContactModel6D`` with a wrench cone: μ and the centre of pressure
inside the sole), an edge's two ends or a corner (``ContactModel3D`` with F_z ≥ 0 inside the
friction cone), or flight — or, as an alternative stance, every edge replaced by one of its
ends: the corner the foot rolls onto, with the edge's other end kept above the floor. A robot
whose both feet are on the stance body (G1 and Talos with their legs locked) has both soles in
the set: double support as one support polygon.

**Limits** (:mod:`.floor_problem`): torques by box-FDDP's control bounds, ± the URDF effort;
velocities and positions of the active joints, the cones and the floor's non-penetration by
quadratic barriers, soft: the barrier weight grows ×10 up to :data:`BARRIER_MAX` and then its
margin by the replay's excess while the MuJoCo replay breaks the limits (max |v_a|/v̄ above
:data:`VELOCITY_TOL`, or positions beyond the default fall's own excess by :data:`POSITION_TOL`;
the default fall itself may pass the position limits — G1's limp arms by 4.9 rad — and the
floor planner accepts profiles no worse than it, so does this check, while the OCP's barrier
holds the limits themselves).

**Objective.** The landing direction ψ_L — the azimuth from the initial pivot p₀ of the centre
of mass at the first impact of a non-foot body (:mod:`impctl.safe_fall.floor.landing`) — at
the default fall's landing time t_L: the problem is posed in a world turned about the vertical
through p₀ by −ψ*, so ψ_L = ψ* is the CoM's y = p₀_y there. The terminal cost is Crocoddyl's
``ResidualModelCoMPosition`` to the point at the default landing's horizontal distance ρ_L on
that ray, weights (``radial_weight``, 1, 0): nothing of the cost runs in Python, and the radial
term keeps the solver from pulling the CoM back towards p₀ (where every azimuth is near). A
range end is a far target ψ_ref ± ``far_deg`` (the house's convention, :mod:`.box_fddp`).

**Validation** (:mod:`.floor_replay`). Every solution is replayed in MuJoCo (its per-node
torques held, no brakes), open loop and with the solution's own Riccati feedback, and the
landing is measured by :func:`~impctl.safe_fall.floor.landing.landing_of`: the landing measured
there is the result, the OCP's terminal azimuth its prediction. The OCP's floor is rigid,
non-slipping and only under the foot; MuJoCo's is soft, may slip and carries every body, so the
two differ (measured: ``docs/validation.md``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import OcpSolverError
from impctl.safe_fall.floor.landing import Landing
from impctl.safe_fall.floor.mujoco_model import ContactModel
from impctl.safe_fall.floor.profiles import FloorRollouts
from impctl.safe_fall.ocp.common import import_crocoddyl
from impctl.safe_fall.ocp.floor_model import FloorModel
from impctl.safe_fall.ocp.floor_problem import shooting_problem
from impctl.safe_fall.ocp.floor_replay import replay
from impctl.safe_fall.point_foot.settings import settings_for

__all__ = ["BARRIER_MAX", "POSITION_TOL", "VELOCITY_TOL", "FloorOCP", "FloorOcpResult"]

FloatArray = NDArray[np.float64]

#: A replay keeps the velocity limits if max |v_a| / v̄ is at most this [-].
VELOCITY_TOL = 1.05
#: ... and the position limits if it passes them by at most this beyond the default fall [rad].
POSITION_TOL = 0.05
#: Largest weight of the velocity and position barriers (×10 from ``limit_weight`` while the
#: replay breaks the limits).
BARRIER_MAX = 1e6


@dataclass(frozen=True)
class FloorOcpResult:
    """One solve of the floor OCP and its MuJoCo replay.

    Attributes:
        change_deg: ψ_L − ψ_ref measured in MuJoCo (the replay) [deg]; NaN if it never lands.
        predicted_change_deg: The OCP's own ψ_L − ψ_ref (the CoM's azimuth at t_L) [deg].
        request_deg: The tracked change (a range end: ± ``far_deg``) [deg].
        landing: The replay's whole landing record.
        torques: Per-node active torques, shape (N, n_a) [N·m] (robot order).
        max_torque_ratio: max |τ| / effort; max_velocity_ratio, max_position_excess: the
            replay's largest |v_a| / v̄ and excess beyond [q_min, q_max] [rad] before landing.
        max_cone_violation: The OCP's largest violation of a cone facet over its nodes [N].
        solve_seconds: Wall time of the box-FDDP solves [s]; iterations: their iterations.
        converged: Box-FDDP's flag (last solve); stop: its stopping criterion.
        phases: The contact phases as (first node, label), e.g. ``(0, "edge")``.
        limit_weight: The barriers' weight of the last solve; ocp_velocity_ratio: the OCP's own
            max |v_a| / v̄ over its nodes; margin: the barriers' margin of the last solve
            (raised by the replay's excess, twice at most, once the weight is at its largest).
        feedback_landing, feedback_change_deg, feedback_velocity_ratio,
            feedback_position_excess: the same replay with the solution's Riccati feedback
            (:meth:`FloorOCP.replay` with ``tracking``), the open-loop one's companion.
    """

    change_deg: float
    predicted_change_deg: float
    request_deg: float
    landing: Landing
    torques: FloatArray
    max_torque_ratio: float
    max_velocity_ratio: float
    max_position_excess: float
    max_cone_violation: float
    solve_seconds: float
    iterations: int
    converged: bool
    stop: float
    phases: tuple[tuple[int, str], ...]
    limit_weight: float = math.nan
    ocp_velocity_ratio: float = math.nan
    margin: float = math.nan
    feedback_landing: Landing | None = None
    feedback_change_deg: float = math.nan
    feedback_velocity_ratio: float = math.nan
    feedback_position_excess: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record."""
        return {
            "change_deg": self.change_deg,
            "predicted_change_deg": self.predicted_change_deg,
            "request_deg": self.request_deg,
            "landing": self.landing.to_dict(),
            "max_torque_ratio": self.max_torque_ratio,
            "max_velocity_ratio": self.max_velocity_ratio,
            "max_position_excess": self.max_position_excess,
            "max_cone_violation": self.max_cone_violation,
            "solve_seconds": self.solve_seconds,
            "iterations": self.iterations,
            "converged": self.converged,
            "stop": self.stop,
            "phases": [list(p) for p in self.phases],
            "limit_weight": self.limit_weight,
            "ocp_velocity_ratio": self.ocp_velocity_ratio,
            "margin": self.margin,
            "feedback": None
            if self.feedback_landing is None
            else {
                "landing": self.feedback_landing.to_dict(),
                "change_deg": self.feedback_change_deg,
                "max_velocity_ratio": self.feedback_velocity_ratio,
                "max_position_excess": self.feedback_position_excess,
            },
        }


def _wrap_deg(x: float) -> float:
    return (x + 180.0) % 360.0 - 180.0


class FloorOCP:
    """The contact OCP of the safe fall from a detection state (see the module docstring).

    Args:
        cm: The floor planner's contact model (``every_body_pushes=True``; its μ is the OCP's).
        q0, v0: Detection state in robot coordinates [rad, rad/s].
        node_dt: Node interval [s].
        margin: The velocity and position barriers start at (1 − margin) of the limits.
        radial_weight: Weight of the CoM's distance along the target ray (module docstring).
        impulses: An impact node where a contact begins mid-fall
            (:func:`~impctl.safe_fall.ocp.floor_problem.impulse_model`; default off).

    Raises:
        OcpSolverMissingError: Crocoddyl does not import.
        CrocoddylMismatchError: Crocoddyl's compiled dynamics are not Pinocchio's on this
            model (:func:`~impctl.safe_fall.ocp.pairing.require_compiled_dynamics`: the
            installed versions and the pairing to install named).
        OcpSolverError: The robot cannot be posed (no pivot joints, a foot off the stance
            body), or ``node_dt`` is not positive.
        ContactModelError: The default fall does not land (from :class:`FloorRollouts`).
    """

    def __init__(
        self,
        cm: ContactModel,
        q0: FloatArray,
        v0: FloatArray,
        *,
        node_dt: float = 0.01,
        margin: float = 0.02,
        radial_weight: float = 0.1,
        impulses: bool = False,
    ) -> None:
        if not (math.isfinite(node_dt) and node_dt > 0):
            raise OcpSolverError(f"node_dt must be a positive number, got {node_dt}")
        loose = [link for g, link in cm.foot_geoms if g not in cm.stance_geoms]
        if loose:
            raise OcpSolverError(
                f"{cm.robot.name}: the foot {loose[0]} is not on the stance foot's body (a "
                "moving second foot): the floor OCP poses feet on the stance body only"
            )
        self.cr = import_crocoddyl()
        self.cm = cm
        self.robot = cm.robot
        self.mu = float(cm.friction)
        self.margin = float(margin)
        self.radial_weight = float(radial_weight)
        self.impulses = bool(impulses)
        self.fr = FloorRollouts(cm, q0, v0)
        self.pivot = self.fr.pivot.copy()  # p₀ [m]
        self.psi_ref = math.degrees(self.fr.psi_reference)  # lean direction at detection [deg]
        # φ̄_E of the seed (Sec. 5.4): only the landings' ψ(φ̄_E), the seed's number, uses it
        self.phi_E = math.radians(settings_for(self.robot).phi_E_deg)
        self.default = self.fr.landing(None, self.phi_E)
        self.t_landing = float(self.default.t_impact)  # [s]
        rel = self.default.com[:2] - self.pivot[:2]
        self.rho = float(np.hypot(*rel))  # [m]
        self.N = max(2, math.ceil(self.t_landing / node_dt - 1e-9))
        self.node_dt = self.t_landing / self.N
        times = (np.arange(self.N) + 0.5) * self.node_dt
        self.fm = FloorModel(cm, self.fr, times)
        from impctl.safe_fall.ocp.pairing import require_compiled_dynamics

        # compiled contact dynamics at every node: the guard, with a 3D contact at a stance point
        point = next((s[0] for s in self.fm.schedule if s), 0)
        self.dynamics_check = require_compiled_dynamics(
            self.fm.model,
            robot_name=self.robot.name,
            q_ref=self.fm.x0[: self.fm.model.nq],
            contact_frame=(self.fm.point_frames[point], 3),
        )
        self.weight = float(pin.computeTotalMass(self.fm.model)) * 9.81  # m g [N]
        self.na = len(self.fm.active)
        a = np.asarray(self.robot.active_idx)
        self.effort = np.asarray(self.robot.effort_limit[a], float)
        self.vmax = np.asarray(self.robot.velocity_limit[a], float)
        self.lower = np.asarray(self.robot.lower_limit[a], float)
        self.upper = np.asarray(self.robot.upper_limit[a], float)

    def predicted_change(self, x_final: FloatArray, psi_target_deg: float) -> float:
        """ψ_L − ψ_ref of the OCP's final state (turned world) [deg]."""
        fm = self.fm
        c = pin.centerOfMass(fm.model, fm.data, np.asarray(x_final)[: fm.model.nq])
        az = math.degrees(math.atan2(c[1] - self.pivot[1], c[0] - self.pivot[0]))
        return _wrap_deg(az + psi_target_deg - self.psi_ref)

    def solve(
        self,
        *,
        target_change_deg: float | None = None,
        direction: int = +1,
        far_deg: float = 60.0,
        max_iter: int = 200,
        limit_weight: float = 1e4,
        effort_weight: float = 1e-3,
        stances: tuple[int | None, ...] = (None, 0, 1),
    ) -> FloorOcpResult:
        """Box-FDDP for a change of the landing direction, or a range end, then the replay.

        Each of ``stances`` is solved and replayed: None keeps the default fall's contact sets,
        0 or 1 puts the foot on that end of the edge instead (the corner it rolls onto). The
        answer is the replay nearest the request (a range end: the furthest in ``direction``)
        among those within the limits (:meth:`within_limits`), else the nearest of all.

        Args:
            target_change_deg: ψ_L − ψ_ref to reach [deg]; None: the end in ``direction``.
            direction: +1 or −1 (without a target).
            far_deg: Distance of a range end's far target from ψ_ref [deg].
            max_iter: Box-FDDP iterations per solve.
            limit_weight: Weight of the velocity and position barriers (per node, × Δt).
            effort_weight: Weight of Σ (τ/τ̄)² (per node, × Δt).
            stances: The contact schedules tried (above).

        Returns:
            The chosen solve and its MuJoCo replay; ``solve_seconds`` sums all solves.
        """
        request = direction * far_deg if target_change_deg is None else float(target_change_deg)
        has_edge = any(len(c) == 2 for c in self.fm.schedule)
        tried = [e for e in stances if e is None or has_edge]
        out = [self._solve_on(e, request, max_iter, limit_weight, effort_weight) for e in tried]
        wall = sum(r.solve_seconds for r in out)

        def score(r: FloorOcpResult) -> float:
            if not math.isfinite(r.change_deg):
                return -math.inf
            if target_change_deg is None:
                return direction * r.change_deg
            return -abs(r.change_deg - request)

        ok = [r for r in out if self.within_limits(r)]
        best = max(ok or out, key=score)
        return FloorOcpResult(**{**best.__dict__, "solve_seconds": wall})

    def within_limits(self, r: FloorOcpResult, *, feedback: bool = False) -> bool:
        """Whether a replay keeps the limits (:data:`VELOCITY_TOL`, :data:`POSITION_TOL`).

        Args:
            r: A result.
            feedback: Judge its replay with the Riccati feedback instead of the open-loop one.
        """
        v, p = r.max_velocity_ratio, r.max_position_excess
        if feedback:
            v, p = r.feedback_velocity_ratio, r.feedback_position_excess
        return v <= VELOCITY_TOL and p <= self.default_excess + POSITION_TOL

    @property
    def default_excess(self) -> float:
        """The default fall's own excess beyond the position limits before it lands [rad]."""
        if not hasattr(self, "_default_excess"):
            self._default_excess = self.replay(np.zeros((self.N, self.na)))[2]
        return self._default_excess

    def _solve_on(
        self,
        end: int | None,
        request: float,
        max_iter: int,
        limit_weight: float,
        effort_weight: float,
    ) -> FloorOcpResult:
        psi_t = self.psi_ref + request
        wall, iters = 0.0, 0
        us0: list[FloatArray] | None = None
        w = limit_weight
        margin0, tightened = self.margin, 0
        while True:  # the barriers are soft: stiffen them while the replay breaks the limits
            problem, _ = shooting_problem(
                self, psi_t, w, effort_weight, end, impulses=self.impulses
            )
            timed = [i for i, m in enumerate(problem.runningModels) if m.nu > 0]
            solver = self.cr.SolverBoxFDDP(problem)
            if us0 is None:
                us0 = [np.zeros(m.nu) for m in problem.runningModels]
            xs0 = list(problem.rollout(us0))
            t0 = time.perf_counter()
            converged = bool(solver.solve(xs0, us0, max_iter, False, 1e-9))
            wall += time.perf_counter() - t0
            iters += int(solver.iter)
            ia = np.asarray(self.fm.active)
            U = np.array([solver.us[i] for i in timed])[:, ia]  # the impact nodes have none
            X = np.array(solver.xs)
            ocp_v = float(np.max(np.abs(X[:, self.fm.model.nq + 6 + ia]) / self.vmax))
            landing, vratio, pexcess = self.replay(U)
            if vratio <= VELOCITY_TOL and pexcess <= self.default_excess + POSITION_TOL:
                break
            if w < BARRIER_MAX:
                w *= 10.0
            elif tightened < 2:  # the nodes keep the bound, the replay peaks between them
                tightened += 1
                self.margin = min(self.margin + max(vratio - 1.0, 0.0) + 0.02, 0.3)
            else:
                break
            us0 = [np.array(u) for u in solver.us]
        margin_used = self.margin
        self.margin = margin0
        cone = 0.0
        for m, d in zip(problem.runningModels, problem.runningDatas):
            if m.nu == 0:  # an impact node: no cone
                continue
            specs = m.differential.costs.costs.todict()
            for name, c in d.differential.costs.costs.todict().items():
                if name.startswith("cone_"):
                    r = np.asarray(c.residual.r)
                    b = specs[name].cost.activation.bounds
                    cone = max(cone, float(np.max(np.maximum(b.lb - r, r - b.ub))))
        measured = self._change(landing)
        turn = -math.radians(psi_t)
        xs, K = [solver.xs[i] for i in timed], [solver.K[i] for i in timed]
        fb = self.replay(U, (problem.runningModels[0].state, xs, K, turn))
        return FloorOcpResult(
            change_deg=measured,
            predicted_change_deg=self.predicted_change(solver.xs[-1], psi_t),
            request_deg=request,
            landing=landing,
            torques=U,
            max_torque_ratio=float(np.max(np.abs(U) / self.effort)),
            max_velocity_ratio=vratio,
            max_position_excess=pexcess,
            max_cone_violation=cone,
            solve_seconds=wall,
            iterations=iters,
            converged=converged,
            stop=float(solver.stop),
            phases=self.fm.phases(end),
            limit_weight=w,
            ocp_velocity_ratio=ocp_v,
            margin=margin_used,
            feedback_landing=fb[0],
            feedback_change_deg=self._change(fb[0]),
            feedback_velocity_ratio=fb[1],
            feedback_position_excess=fb[2],
        )

    def _change(self, landing: Landing) -> float:
        """ψ_L − ψ_ref of a landing [deg] (NaN: it never lands)."""
        if not landing.landed:
            return math.nan
        return _wrap_deg(landing.com_azimuth_deg - self.psi_ref)

    def replay(
        self, torques: FloatArray, tracking: tuple[Any, list, list, float] | None = None
    ) -> tuple[Landing, float, float]:
        """:func:`~impctl.safe_fall.ocp.floor_replay.replay` of per-node torques (N, n_a)."""
        return replay(self, torques, tracking)
