"""The impulse sets on a floor: ideal jumps, a rigid impact and high-gain torque pulses.

The three realisations :func:`~impctl.safe_fall.floor.replay.simulate_contact` replays a
planned impulse set with (Sec. 5.4's sets on the floating-base contact model of
:mod:`~impctl.safe_fall.floor.mujoco_model`):

* :func:`ideal_jump` — ``qvel`` edited once by the actuator impulse Ī of Eqs. (5.11)/(5.13),
  the contact left to MuJoCo;
* :func:`rigid_jump` — the same actuator impulse with the floor's impulse solved as a rigid
  inelastic impact with Coulomb friction at the stance contacts;
* :func:`pulse_torque` — the computed torque of v̇_a = −k (v_a − v̂_a) (Eqs. 4.3–4.5) of the
  point-foot model, for a finite high-gain pulse.
"""

from __future__ import annotations

import math
from itertools import combinations

import mujoco
import numpy as np
from numpy.typing import NDArray

from impctl.safe_fall.floor.mujoco_model import ContactModel

__all__ = ["ideal_jump", "pulse_torque", "rigid_jump", "robot_velocity"]

FloatArray = NDArray[np.float64]

#: Edges of the friction pyramid of the rigid impact.
PYRAMID = 16
#: Largest number of contact points whose stick/lift modes the rigid impact enumerates.
MAX_MODE_POINTS = 8


def robot_velocity(cm: ContactModel, data: mujoco.MjData, q: FloatArray) -> FloatArray:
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


def ideal_jump(cm: ContactModel, data: mujoco.MjData, va_des: FloatArray) -> FloatArray:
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
    v = robot_velocity(cm, data, q)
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


def rigid_jump(cm: ContactModel, data: mujoco.MjData, va_des: FloatArray) -> FloatArray:
    """The actuator impulse of :func:`ideal_jump` with the floor's impulse solved rigidly.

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

    impulse = ideal_jump(cm, data, va_des)  # v_free: the actuator impulse, no floor yet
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


def pulse_torque(cm: ContactModel, data: mujoco.MjData, va_des: FloatArray, k: float) -> FloatArray:
    """Computed torque of v̇_a = −k (v_a − v̂_a) on the point-foot model (Eqs. 4.3–4.5)."""
    r = cm.robot
    q, _ = cm.robot_q(data)
    v = robot_velocity(cm, data, q)
    act, pas = r.active_idx, r.passive_idx
    M = r.mass_matrix(q)
    h = r.bias(q, v)
    acc = np.empty(r.nv)
    acc[act] = -k * (v[act] - va_des)
    acc[pas] = -np.linalg.solve(M[np.ix_(pas, pas)], M[np.ix_(pas, act)] @ acc[act] + h[pas])
    return np.asarray(M[act, :] @ acc + h[act])
