"""Push recovery of the Synthetic-Wheel Biped (Sec. 6.4): one run."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from impctl.errors import ScenarioError
from impctl.robot.loading import load_robot
from impctl.simulate import simulate
from impctl.swb.controller import (
    Disturbance,
    PushRecoveryController,
    UprightLQR,
    design_upright_lqr,
)
from impctl.swb.symmetric_gait import SymmetricGaitGains
from impctl.trajectory import Trajectory

__all__ = [
    "PushRecoveryRun",
    "simulate_push_recovery",
    "DEFAULTS",
]

#: The value of each optional parameter :func:`simulate_push_recovery` reads when the table
#: does not give it (the scenario runner declares these defaults).
DEFAULTS: dict[str, Any] = {
    "start_robot": "swb_ch6",
    "v0_alpha_des_sign": -1.0,  # sign of α_des in X0
    "disturbance_mode": "v_plus",
    "rtol": 1e-9,
    "atol": 1e-9,
}


DEG = math.pi / 180.0


class PushRecoveryRun:
    """One simulated push recovery: trajectory, controller record and settings."""

    def __init__(
        self,
        traj: Trajectory,
        controller: PushRecoveryController,
        robots: dict,
        lqr: dict[str, UprightLQR],
        params: Mapping[str, Any],
        beta: float,
        gamma: float,
    ) -> None:
        self.traj = traj
        self.controller = controller
        self.robots = robots
        self.lqr = lqr
        self.params = params
        self.beta = beta
        self.gamma = gamma

    def seed_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """q, v of every sample in the seed's coordinates of the robot then in stance."""
        qs, vs = [], []
        for q, v, name in zip(self.traj.q, self.traj.v, self.traj.robot):
            a, b = self.robots[name].to_seed(q, v)
            qs.append(a)
            vs.append(b)
        return np.array(qs), np.array(vs)

    def hip_positions(self) -> np.ndarray:
        """Continuous hip abscissa [m] of every sample (the world x of the rolling hip).

        Each robot's ``<mimic>`` gives x = −R θ for its own stance leg; at a leg interchange θ
        jumps by ψ, so the offset is carried on to keep the hip where it was.
        """
        R = float(next(iter(self.robots.values())).sidecar.tables["gait"]["R"])
        qs, _ = self.seed_arrays()
        x = np.empty(len(qs))
        offset = 0.0
        for i, th in enumerate(qs[:, 0]):
            if i and self.traj.robot[i] != self.traj.robot[i - 1]:
                offset += R * (th - qs[i - 1, 0])
            x[i] = -R * th + offset
        return x


def _get(params: Mapping[str, Any], key: str) -> Any:
    if key in params:
        return params[key]
    if key in DEFAULTS:
        return DEFAULTS[key]
    raise ScenarioError(f"SWB push-recovery scenario needs params.{key}")


def simulate_push_recovery(
    params: Mapping[str, Any], start_robot: str | None = None
) -> PushRecoveryRun:
    """Run the algorithm of Sec. 6.4 with the scenario's parameters.

    Raises:
        ScenarioError: Missing or malformed parameters.
    """
    start = str(start_robot or _get(params, "start_robot"))
    first = load_robot(start)
    other_name = first.sidecar.tables.get("gait", {}).get("interchange_robot")
    if other_name is None:
        raise ScenarioError(f"robot {start} has no [gait] interchange_robot in its sidecar")
    robots = {start: first, other_name: load_robot(other_name)}
    second = robots[other_name]
    if not (np.allclose(first.seed_T, second.seed_T) and np.allclose(first.seed_c, second.seed_c)):
        raise ScenarioError(f"robots {start} and {other_name} must share the [seed] map T, c")
    gait = first.sidecar.tables["gait"]
    beta = float(gait["beta_deg"]) * DEG  # Table 6.1
    eta = float(_get(params, "eta_over_beta")) * beta  # Eqs. (6.33), (6.35): η = β/3
    alpha_mag = float(_get(params, "alpha_des_deg")) * DEG
    gamma = float(_get(params, "gamma_deg")) * DEG
    gains = SymmetricGaitGains(kp=tuple(_get(params, "kp")), kd=tuple(_get(params, "kd")))
    Q = np.diag(np.asarray(_get(params, "lqr_q_diag"), float))
    R = np.diag(np.asarray(_get(params, "lqr_r_diag"), float))
    sign_v0 = float(_get(params, "v0_alpha_des_sign"))
    lqr = {n: design_upright_lqr(r, Q, R, eta, sign_v0 * alpha_mag) for n, r in robots.items()}
    mode = str(_get(params, "disturbance_mode"))
    dist = [
        Disturbance(float(d["t"]), tuple(float(x) for x in d["velocity"]), mode)  # type: ignore[arg-type]
        for d in params.get("disturbances", [])
    ]
    ctrl = PushRecoveryController(
        robots,
        start,
        beta=beta,
        alpha_mag=alpha_mag,
        gamma=gamma,
        gains=gains,
        lqr=lqr,
        disturbances=dist,
    )
    q0 = np.asarray(_get(params, "q0"), float)
    v0 = np.asarray(_get(params, "v0"), float)
    ctrl.start(0.0, q0, v0)
    traj = simulate(
        first,
        ctrl,
        q0,
        v0,
        float(_get(params, "t_end")),
        rtol=float(_get(params, "rtol")),
        atol=float(_get(params, "atol")),
    )
    return PushRecoveryRun(traj, ctrl, robots, lqr, params, beta, gamma)
