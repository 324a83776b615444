"""Torque-knot profiles and their rollouts in the contact engine (``mujoco.rollout``).

A profile gives each active joint K torque knots u_jk ∈ [−1, 1] at the instants
t_k = k T / (K − 1), k = 0 … K − 1, linear in between; from T on the joints' brakes are on at a
level b ∈ [0, 1] (:mod:`.mujoco_model`: a damper saturated at the effort limit — the seed's
braking set and locked joints, Sec. 5.4, as torques a motor can give) until the landing. Zero
knots with b = 0 are the default (zero-torque) fall. T is
:data:`ACTIVE_FRACTION` of the default fall's landing time at the detection state, so the same
knots mean the same phase of the fall for every state. The torque is τ_j = u_j · τ_s,j with
τ_s,j = min(τ̄_j, M_jj(q₀) v̄_j / T): the URDF effort limit τ̄_j, or, where that is larger, the
torque that takes the joint (inertia M_jj at the detection state) from rest to its velocity
limit v̄_j within T (humanoid7_foot's 100 N·m would spin its light arms past 8 rad/s in a few
tens of ms, so a search in effort fractions finds nothing feasible).

Position and velocity limits are the URDF's: a rollout whose active joints exceed a position or
velocity limit before the landing by more than the default (limp, unbraked) fall does is
infeasible, with that excess reported (rad, rad/s); a diverged rollout is infeasible. The engine
does not clip positions (no joint stops): a stop would be a contact the URDF does not describe.

:class:`FloorRollouts` holds the contact model, the MjData of its threads and the start state,
and turns a batch of knot arrays into landing directions (the planners' cost) or whole landing
records (:mod:`.landing`).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout
from numpy.typing import NDArray

from impctl.errors import ContactModelError
from impctl.safe_fall.floor.landing import (
    STATE_SPEC,
    Landing,
    landing_directions,
    landing_of,
    state_of,
)
from impctl.safe_fall.floor.mujoco_model import ContactModel, placed_on_floor

__all__ = ["FloorRollouts", "RolloutBatch", "knot_controls"]

FloatArray = NDArray[np.float64]

#: Share of the default fall's landing time during which the knots act (then the brakes).
ACTIVE_FRACTION = 0.5
#: Horizon of a rollout as a multiple of the default fall's landing time.
HORIZON_FACTOR = 1.6
#: Longest rollout [s] (a fall that has not landed by then is refused as a plan).
MAX_HORIZON = 4.0


def knot_controls(
    knots: FloatArray, effort: FloatArray, T: float, dt: float, nstep: int
) -> FloatArray:
    """Motor torques of knot profiles at every step (see the module docstring).

    Args:
        knots: Knots, shape (B, n_a, K), each in [−1, 1].
        effort: Torque of a unit knot per active joint, shape (n_a,) [N·m] (≤ the effort limit).
        T: Profile duration [s].
        dt: Step [s].
        nstep: Number of steps.

    Returns:
        Torques, shape (B, nstep, n_a) [N·m] (zero from T on).
    """
    knots = np.clip(np.asarray(knots, float), -1.0, 1.0)
    B, na, K = knots.shape
    t = np.arange(nstep) * dt
    s = np.clip(t / T, 0.0, 1.0) * (K - 1)
    i0 = np.minimum(np.floor(s).astype(int), K - 2)
    w = (s - i0)[None, None, :]
    u = knots[:, :, i0] * (1.0 - w) + knots[:, :, i0 + 1] * w  # (B, na, nstep)
    u[:, :, t >= T] = 0.0
    return np.ascontiguousarray(np.transpose(u, (0, 2, 1)) * effort[None, None, :])


@dataclass(frozen=True)
class RolloutBatch:
    """Outcome of a batch of profiles from one start.

    Attributes:
        psi: Landing direction per profile [rad] (NaN: no landing within the horizon).
        violation: Worst excess over the position [rad] or velocity [rad/s] limits before the
            landing, per profile (0: feasible).
        states, sensordata: The raw rollouts (B, nstep, ·).
    """

    psi: FloatArray
    violation: FloatArray
    states: FloatArray
    sensordata: FloatArray


class FloorRollouts:
    """Rollouts of torque-knot profiles from one detection state in a contact model.

    Args:
        cm: Contact model with ``every_body_pushes=True``.
        q0, v0: Detection state in robot coordinates [rad, rad/s].
        knots: Knots per active joint (K ≥ 2).
        nthread: Threads of ``mujoco.rollout``.
        duration: Profile duration T [s] (default: :data:`ACTIVE_FRACTION` of the default
            fall's landing time).

    Raises:
        ContactModelError: K < 2, or the default fall does not land within the longest horizon.
    """

    def __init__(
        self,
        cm: ContactModel,
        q0: FloatArray,
        v0: FloatArray,
        knots: int = 4,
        nthread: int = 2,
        duration: float | None = None,
    ) -> None:
        if knots < 2:
            raise ContactModelError(f"a profile needs at least 2 knots per joint, got {knots}")
        self.cm = cm
        self.knots = int(knots)
        r = cm.robot
        a = r.active_idx
        self.effort = np.asarray(r.effort_limit[a], float)
        self.lower = np.asarray(r.lower_limit[a], float)
        self.upper = np.asarray(r.upper_limit[a], float)
        self.vmax = np.asarray(r.velocity_limit[a], float)
        self.default_excess = np.zeros(1)
        self.datas = [mujoco.MjData(cm.model) for _ in range(max(1, int(nthread)))]
        self.q0, self.v0 = np.asarray(q0, float).copy(), np.asarray(v0, float).copy()
        d = placed_on_floor(cm, self.q0, self.v0)
        self.start = state_of(cm, d)
        self.pivot = np.array(d.site_xpos[cm.pivot_site], float)
        lean = d.subtree_com[0] - self.pivot
        self.psi_reference = math.atan2(float(lean[1]), float(lean[0]))  # ψ₀ (Eq. 5.4) [rad]
        self.dt = float(cm.model.opt.timestep)
        self.nstep = round(MAX_HORIZON / self.dt)
        zero = np.zeros((1, len(a), self.knots))
        first = self._run(zero, duration=1.0, brake=0.0)
        if np.isnan(first.psi[0]):
            raise ContactModelError(
                f"{r.name}: the default fall does not land within {MAX_HORIZON} s on this floor"
            )
        k = int(np.flatnonzero(np.any(first.sensordata[0][:, cm.body_sensors] > 0, axis=1))[0])
        self.t_default = k * self.dt  # [s]
        self.duration = (
            float(duration) if duration is not None else ACTIVE_FRACTION * self.t_default
        )
        M = np.asarray(r.mass_matrix(np.asarray(q0, float)), float)
        self.torque_scale = np.minimum(
            self.effort, np.diag(M)[a] * self.vmax / self.duration
        )  # [N·m]
        self.nstep = min(self.nstep, math.ceil(HORIZON_FACTOR * self.t_default / self.dt))
        self.default = self._run(zero, brake=0.0)
        self.default_excess = self.default.violation.copy()  # the limp fall's own excess
        if np.isnan(self.run(zero).psi[0]):  # the braked fall may land later than the limp one
            self.nstep = round(MAX_HORIZON / self.dt)

    def moved(
        self, cm: ContactModel | None = None, q0: FloatArray | None = None,
        v0: FloatArray | None = None,
    ) -> FloorRollouts:  # fmt: skip
        """The same profiles on another contact model or from another start (replays).

        Duration, torque scale, horizon (in seconds) and the limp fall's excess are this
        object's; the start is placed on the floor of ``cm`` (default: this model and start).
        The default fall is not rolled out again: a plan is replayed as it was planned.
        """
        out = copy.copy(self)
        out.cm = self.cm if cm is None else cm
        out.q0 = self.q0.copy() if q0 is None else np.asarray(q0, float).copy()
        out.v0 = self.v0.copy() if v0 is None else np.asarray(v0, float).copy()
        out.datas = [mujoco.MjData(out.cm.model) for _ in self.datas]
        d = placed_on_floor(out.cm, out.q0, out.v0)
        out.start = state_of(out.cm, d)
        out.pivot = np.array(d.site_xpos[out.cm.pivot_site], float)
        lean = d.subtree_com[0] - out.pivot
        out.psi_reference = math.atan2(float(lean[1]), float(lean[0]))
        out.dt = float(out.cm.model.opt.timestep)
        out.nstep = math.ceil(self.nstep * self.dt / out.dt - 1e-9)
        return out

    def _run(
        self, knots: FloatArray, duration: float | None = None, brake: Any = 1.0
    ) -> RolloutBatch:
        m = self.cm.model
        T = self.duration if duration is None else duration
        scale = self.effort if duration is not None else self.torque_scale
        motor = knot_controls(knots, scale, T, self.dt, self.nstep)
        on = (np.arange(self.nstep) * self.dt >= T).astype(float)
        level = np.broadcast_to(np.clip(np.asarray(brake, float), 0.0, 1.0), (len(knots),))
        brakes = np.broadcast_to(level[:, None, None] * on[None, :, None], motor.shape)
        ctrl = np.ascontiguousarray(np.concatenate([motor, brakes], axis=2))
        start = np.tile(self.start, (len(knots), 1))
        states, sens = mj_rollout.rollout(m, self.datas, start, ctrl)
        psi, k = landing_directions(self.cm, sens, self.pivot)
        viol = self._violation(states, k.astype(np.int_))
        return RolloutBatch(psi, viol, states, sens)

    def _violation(self, states: FloatArray, k: NDArray[Any]) -> FloatArray:
        cm = self.cm
        qa = states[:, :, 1 + cm.active_qpos]
        va = states[:, :, 1 + cm.model.nq + cm.active_dof]
        over = np.maximum(np.maximum(qa - self.upper, self.lower - qa), np.abs(va) - self.vmax).max(
            axis=2
        )  # (B, nstep)
        steps = np.arange(states.shape[1])[None, :]
        end = np.where(k >= 0, k, states.shape[1])[:, None]
        worst = np.where(steps < end, over, -np.inf).max(axis=1)
        worst = np.where(np.isfinite(states).all(axis=(1, 2)), worst, np.inf)  # diverged
        return np.maximum(worst - self.default_excess, 0.0)

    def run(self, knots: FloatArray, brake: Any = 1.0) -> RolloutBatch:
        """Roll out profiles: knots (B, n_a, K) in torque-scale units, brake level(s) b (B,)."""
        return self._run(np.asarray(knots, float), brake=brake)

    def landing(self, knots: FloatArray | None, phi_E: float, brake: float = 1.0) -> Landing:
        """The whole landing record of one profile (knots (n_a, K); None: the default fall)."""
        if knots is None:
            b = self.default
        else:
            b = self.run(np.asarray(knots, float)[None], brake=brake)
        return landing_of(self.cm, self.start, b.states[0], b.sensordata[0], phi_E)

    @property
    def psi_default(self) -> float:
        """Landing direction of the default (zero-torque, unbraked) fall [rad]."""
        return float(self.default.psi[0])

    @property
    def state_spec(self) -> int:
        """The state layout of :attr:`start` (MuJoCo's full physics)."""
        return int(STATE_SPEC)
