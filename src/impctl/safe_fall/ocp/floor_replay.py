"""The MuJoCo replay of a floor OCP's torques: open loop, or with the solution's feedback.

The replay runs on the floor planner's contact model (every body pushes) from its start state;
the landing is the floor package's measure
(:func:`~impctl.safe_fall.floor.landing.landing_of`), with the largest velocity ratio and
position excess of the active joints before it.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout
from numpy.typing import NDArray

from impctl.safe_fall.floor.landing import Landing, landing_of

__all__ = ["replay"]

FloatArray = NDArray[np.float64]


def replay(
    self: Any, torques: FloatArray, tracking: tuple[Any, list, list, float] | None = None
) -> tuple[Landing, float, float]:
    """Replay per-node active torques (N, n_a) in MuJoCo: each node's torque held, zero after.

    Args:
        self: The floor OCP (its contact model, rollouts, nodes, limits and model).
        torques: Per-node active torques [N·m].
        tracking: None (open loop, ``mujoco.rollout``), or (Crocoddyl state, the OCP's
            states, its feedback gains K, the world's turn [rad]): then each MuJoCo step
            applies τ_k − K_k (x ⊖ x_k) of its node k (x: the MuJoCo state as the OCP's, in
            the turned world), clipped to the effort box — the solution's own Riccati
            feedback, the same law box-FDDP's forward pass rolls out.

    Returns:
        (the landing, max |v_a| / v̄ before it, max excess beyond the position limits
        before it [rad]).
    """
    fr, cm = self.fr, self.cm
    U = np.asarray(torques, float).reshape(self.N, self.na)
    steps = fr.nstep
    t = (np.arange(steps) + 0.5) * fr.dt
    k = np.minimum((t / self.node_dt).astype(int), self.N)
    motor = np.vstack([U, np.zeros((1, self.na))])[k]
    if tracking is None:
        ctrl = np.concatenate([motor, np.zeros_like(motor)], axis=1)[None]
        states, sens = mj_rollout.rollout(cm.model, fr.datas[:1], fr.start[None], ctrl)
        states, sens = states[0], sens[0]
    else:
        states, sens = _tracked(self, motor, k, tracking)
    landing = landing_of(cm, fr.start, states, sens, self.phi_E)
    end = int(round(landing.t_impact / fr.dt)) if landing.landed else steps
    qa = states[:end][:, 1 + cm.active_qpos]
    va = states[:end][:, 1 + cm.model.nq + cm.active_dof]
    vratio = float(np.max(np.abs(va) / self.vmax)) if end else 0.0
    excess = float(np.max(np.maximum(qa - self.upper, self.lower - qa))) if end else 0.0
    return landing, vratio, max(excess, 0.0)


def _tracked(
    self: Any, motor: FloatArray, node: NDArray[np.int_], tracking: tuple[Any, list, list, float]
) -> tuple[FloatArray, FloatArray]:
    """The MuJoCo fall under the OCP's torques and feedback, recorded as by ``mujoco.rollout``.

    That is: the state after each step, the sensors of the state each step starts from.
    """
    state, xs, K, angle = tracking
    fr, cm, fm = self.fr, self.cm, self.fm
    m = cm.model
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, fr.start, int(fr.state_spec))
    n = len(motor)
    nstate = mujoco.mj_stateSize(m, int(fr.state_spec))
    states = np.empty((n, nstate))
    sens = np.empty((n, m.nsensordata))
    ia = np.asarray(fm.active)
    for i in range(n):
        j = int(node[i])
        tau = motor[i].copy()
        if j < self.N:
            x = fm.turned(fm.state_of(d.qpos, d.qvel), self.pivot, angle)
            dx = state.diff(np.asarray(xs[j]), x)
            tau = np.clip(tau - (np.asarray(K[j]) @ dx)[ia], -self.effort, self.effort)
        d.ctrl[: self.na] = tau
        d.ctrl[self.na :] = 0.0
        mujoco.mj_step(m, d)
        sens[i] = d.sensordata
        mujoco.mj_getState(m, d, states[i], int(fr.state_spec))
    return states, sens
