"""The metrics every swing-up scenario reports (Chs. 2–3): switch time, torques, impulses."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from impctl.angles import wrap_angle
from impctl.swingup.staged import Q_UP, StagedController
from impctl.trajectory import RealisedImpulse, Trajectory

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = ["swingup_metrics"]


def swingup_metrics(
    robot: Robot,
    ctrl: StagedController,
    traj: Trajectory,
    q_up: ArrayLike = Q_UP,
    realised: list[RealisedImpulse] | None = None,
) -> dict[str, Any]:
    """Metrics shared by the swing-up scenarios.

    ``realised`` are the impulses realised inside the controller (``impulses = "saturated"``,
    returned by the simulation); without them the impulses are the Trajectory's events.

    ``swingup_time_s`` is when the linear controller is switched in (the last time, if a
    robust hand-over left and re-entered it); ``max_continuous_torque_Nm``
    is max |τ| over the samples before it, excluding high-gain impulse samples (Sec. 3.3.3.2
    compares continuous torques); ``stabilized`` is |Δq| < 1e-3 rad and |v| < 1e-3 rad/s at the
    end of the run.
    """
    t_lin = ctrl.last_time_entered("linear")
    pre = np.array(
        [(t_lin is None or ti < t_lin) and ph != "impulse" for ti, ph in zip(traj.t, traj.phase)]
    )
    tau = np.abs(traj.tau[:, 0])
    lin = np.array([ph == "linear" for ph in traj.phase])
    qf, vf = traj.final_state
    err_q = float(np.max(np.abs(wrap_angle(qf - np.asarray(q_up)))))
    err_v = float(np.max(np.abs(vf)))
    impulses = [e for e in traj.events if e.kind != "disturbance"]
    out: dict[str, Any] = {
        "swingup_time_s": t_lin if t_lin is not None else float("nan"),
        "switched_to_linear": t_lin is not None,
        "stabilized": bool(t_lin is not None and err_q < 1e-3 and err_v < 1e-3),
        "final_error_q_rad": err_q,
        "final_error_v_rad_s": err_v,
        "max_continuous_torque_Nm": float(tau[pre].max()) if pre.any() else float("nan"),
        "max_linear_torque_Nm": float(tau[lin].max()) if lin.any() else float("nan"),
        "n_impulses": len(impulses),
        "impulse_times_s": [round(e.t, 6) for e in impulses],
        "impulse_labels": [e.label for e in impulses],
        "impulse_energy_jumps_J": [round(e.energy_jump, 6) for e in impulses],
        "max_impulse_peak_torque_Nm": (
            float(max(e.peak_torque for e in impulses)) if impulses else 0.0
        ),
        "status": traj.status,
        "phases": [[round(t, 6), p] for t, p in ctrl.transitions],
    }
    if realised is not None:  # impulses = "saturated": realised inside the controller
        out["n_impulses"] = len(realised)
        out["impulse_times_s"] = [round(r.t, 6) for r in realised]
        out["impulse_labels"] = [r.label for r in realised]
        imp = np.array([ph == "impulse" for ph in traj.phase])
        out["max_impulse_peak_torque_Nm"] = float(tau[imp].max()) if imp.any() else 0.0
        out["max_impulse_duration_s"] = max((r.duration for r in realised), default=0.0)
        out["n_impulse_timeouts"] = sum(r.timed_out for r in realised)
    if t_lin is not None:
        i = int(np.argmax(traj.t >= t_lin))
        out["energy_at_switch_J"] = robot.energy(traj.q[i], traj.v[i])
        out["potential_at_switch_J"] = robot.potential_energy(traj.q[i])
        out["state_at_switch"] = [*traj.q[i].tolist(), *traj.v[i].tolist()]
    return out
