"""Scenario runners for Chapter 6: Synthetic-Wheel Biped push recovery (Sec. 6.5).

``scenarios/swb_push_recovery_1.toml`` (Eqs. 6.32–6.33, Fig. 6.3) and
``scenarios/swb_push_recovery_2.toml`` (Eqs. 6.34–6.35, Fig. 6.4) both call
:func:`run_swb_push_recovery`. The disturbance at t = 0 is the initial velocity ``v0`` (the
simulation starts at 0⁺); later ones are :class:`~impctl.hybrid.VelocityJump` resets. The
runner's ``animate`` callable writes the browser animation of
:mod:`impctl.runners.swb_animation` (``impctl run swb_push_recovery_1 --animate OUT.html``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from impctl.runners.scenario import RunResult, Scenario
from impctl.swb.push_recovery import DEFAULTS, DEG, PushRecoveryRun, simulate_push_recovery
from impctl.swb.symmetric_gait import torso_angle

__all__ = [
    "run_swb_push_recovery",
    "plot_push_recovery",
]


def _metrics(run: PushRecoveryRun) -> dict[str, Any]:
    tr, rec = run.traj, run.controller.record
    qs, _ = run.seed_arrays()
    theta = qs[:, 0]
    alpha = np.array([torso_angle(q) for q in qs])
    tol = 1e-7
    c3_bad = np.abs(theta) > run.beta / 2 + tol
    c4_bad = np.abs(alpha) > run.gamma + tol
    dist_times = [0.0] + [float(t) for t in rec.disturbances]
    last_dist = dist_times[-1]
    lin_after = [t for t in rec.linear_times if t >= last_dist]
    brakes = [
        {
            "t": e.t,
            "I2": float(e.impulse[1]),
            "I3": float(e.impulse[2]),
            "theta_deg": float(run.robots[tr.robot[0]].to_seed(e.q)[0][0] / DEG),
        }  # shared map
        for e in tr.events_labelled("swing_leg_braking")
    ]
    torso = [
        {"t": e.t, "I2": float(e.impulse[1]), "I3": float(e.impulse[2])}
        for e in tr.events_labelled("torso_braking")
    ]
    torso_bounds = [d for _, d in rec.torso_brakes]

    def bound_hit_between(sign: int, t0: float, t1: float) -> bool:
        return any(t0 <= t < t1 and d == sign for t, d in rec.torso_brakes)

    t_second = dist_times[1] if len(dist_times) > 1 else math.inf
    final_name = tr.robot[-1]
    q_end, v_end = tr.final_state
    V_end = run.lqr[final_name].value(q_end, v_end)
    # Stabilised (step 3): the run ends in the linear phase, V never increases after the last
    # capture, V has fallen below 5 % of its capture value and C3 holds under the LQR.
    lin_mask = tr.phase_mask("linear")
    stabilized = False
    V_capture = None
    if tr.phase[-1] == "linear" and lin_after:
        seg = lin_mask & (tr.t >= lin_after[-1])
        V = np.array([run.lqr[r].value(q, v) for q, v, r, s in zip(tr.q, tr.v, tr.robot, seg) if s])
        V_capture = float(V[0])
        stabilized = bool(
            np.all(np.diff(V) <= 1e-9 * V_capture)
            and V_end <= 0.05 * V_capture
            and not np.any(c3_bad & seg)
        )
    steps = rec.steps
    return {
        "linear_controller_time_s": lin_after[0] if lin_after else None,
        "linear_controller_times_s": list(rec.linear_times),
        "disturbance_times_s": dist_times,
        "steps_negative": sum(1 for _, d, _ in steps if d < 0),
        "steps_positive": sum(1 for _, d, _ in steps if d > 0),
        "step_times_s": [t for t, _, _ in steps],
        "step_directions": [d for _, d, _ in steps],
        "swing_leg_braking_impulses": brakes,
        "torso_braking_impulses": torso,
        "torso_braking_count": len(torso),
        "torso_braking_bounds": ["upper" if d > 0 else "lower" for d in torso_bounds],
        "torso_lower_bound_after_first_disturbance": bound_hit_between(-1, 0.0, t_second),
        "torso_upper_bound_after_second_disturbance": bound_hit_between(+1, t_second, math.inf),
        "all_steps_at_positive_bound": bool(steps) and all(d > 0 for _, d, _ in steps),
        "c3_held": not bool(np.any(c3_bad)),
        "c4_held": not bool(np.any(c4_bad)),
        "c3_first_violation_s": float(tr.t[np.argmax(c3_bad)]) if c3_bad.any() else None,
        "max_abs_theta_deg": float(np.max(np.abs(theta)) / DEG),
        "max_abs_alpha_deg": float(np.max(np.abs(alpha)) / DEG),
        "V0": {n: lqr.V0 for n, lqr in run.lqr.items()},
        "hip_displacement_m": float(run.hip_positions()[-1] - run.hip_positions()[0]),
        "V_capture": V_capture,
        "V_end": V_end,
        "stabilized": stabilized,
        "alpha_des_switches": len(rec.alpha_switches),
        "status": tr.status,
        "t_end_s": float(tr.t[-1]),
    }


def plot_push_recovery(run: PushRecoveryRun, path: Path, title: str = "") -> None:
    """Draw a figure like Figs. 6.3/6.4: angles, velocities and torques against time."""
    from matplotlib.figure import Figure

    tr = run.traj
    qs, vs = run.seed_arrays()
    alpha = qs[:, 0] + qs[:, 1] - np.pi
    fig = Figure(figsize=(8, 12))
    ax = fig.subplots(5, 1, sharex=True)
    ax[0].plot(tr.t, qs[:, 0], label=r"$\theta$")
    ax[0].plot(tr.t, qs[:, 2], "--", label=r"$\psi$")
    for s in (1, -1):
        ax[0].axhline(s * run.beta / 2, color="k", lw=0.6)
    ax[0].set_ylabel("legs [rad]")
    ax[1].plot(tr.t, alpha, color="C2", label=r"$\alpha=\theta+\phi-\pi$")
    for s in (1, -1):
        ax[1].axhline(s * run.gamma, color="k", lw=0.6)
    ax[1].set_ylabel("torso [rad]")
    ax[2].plot(tr.t, vs[:, 0], label=r"$\dot\theta$")
    ax[2].plot(tr.t, vs[:, 1], label=r"$\dot\phi$")
    ax[2].plot(tr.t, vs[:, 2], "--", label=r"$\dot\psi$")
    ax[2].set_ylabel("velocities [rad/s]")
    ax[3].plot(tr.t, tr.tau[:, 0], label=r"$\tau_2$")
    ax[3].plot(tr.t, tr.tau[:, 1], label=r"$\tau_3$")
    ax[3].set_ylabel("torque [N m]")
    for e in tr.events:
        if e.kind == "disturbance":
            for a in ax:
                a.axvline(e.t, color="r", lw=0.5, alpha=0.5)
            continue
        style = "o" if e.label == "swing_leg_braking" else "s"
        ax[4].plot([e.t, e.t], [0, e.impulse[1]], color="C0", lw=1.2)
        ax[4].plot([e.t], [e.impulse[1]], style, color="C0", ms=3)
        ax[4].plot([e.t, e.t], [0, e.impulse[2]], color="C1", lw=1.2)
        ax[4].plot([e.t], [e.impulse[2]], style, color="C1", ms=3)
    ax[4].plot([], [], "o-", color="C0", ms=3, label=r"$I_2$ (o swing brake, s torso brake)")
    ax[4].plot([], [], "o-", color="C1", ms=3, label=r"$I_3$")
    ax[4].axhline(0.0, color="k", lw=0.5)
    ax[4].set_ylabel("impulses [N m s]")
    t_lin = run.controller.record.linear_times
    for a in ax:
        for t in t_lin:
            a.axvline(t, color="k", ls="--", lw=1.0)
        a.legend(loc="upper right", fontsize=8)
        a.grid(alpha=0.3)
    ax[4].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def run_swb_push_recovery(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """Scenario runner: the Sec. 6.5 simulations (Eqs. 6.32–6.35)."""
    run = simulate_push_recovery(params)
    metrics = _metrics(run)
    notes = [
        "Gains K_p, K_d (6.15), LQR weights Q, R and the sign of alpha_des in X0 are not given "
        "by the seed; the scenario's [params] state the values used.",
        "Braking impulses are ideal jumps (6.28), (6.29); the t = 0 disturbance is v0.",
        "Eq. (6.21) corrected: 2 theta'' + psi'' = -k3 (2 theta' + psi') (for psi' = -2 theta').",
    ]
    alt = params.get("compare_start_robot")
    if alt:
        alt_run = simulate_push_recovery(params, start_robot=str(alt))
        alt_m = _metrics(alt_run)
        metrics["alternative_start_robot"] = str(alt)
        metrics["linear_controller_time_s_alternative_start"] = alt_m["linear_controller_time_s"]
        metrics["steps_alternative_start"] = [alt_m["steps_negative"], alt_m["steps_positive"]]
        metrics["torso_braking_count_alternative_start"] = alt_m["torso_braking_count"]
        metrics["stabilized_alternative_start"] = alt_m["stabilized"]
        notes.append(
            f"Which leg stands first is not stated; with {alt} in stance at t = 0 the linear "
            f"controller starts at {alt_m['linear_controller_time_s']} s."
        )

    def plot(path: Path) -> None:
        plot_push_recovery(run, Path(path), scenario.title)

    def animate(path: Path) -> None:
        from impctl.runners.swb_animation import animate_push_recovery

        animate_push_recovery(run, Path(path), title=scenario.title)

    return RunResult(metrics=metrics, plot=plot, animate=animate, notes=notes)


# ------------------------------------------------------------------ declared [params]
def _declared() -> dict[str, tuple[Any, ...]]:
    from impctl.runners.params import Param, duration_param, q0_param, v0_param

    pos: dict[str, Any] = {"lo": 0.0, "lo_open": True}
    return {
        "run_swb_push_recovery": (
            Param(
                "start_robot",
                "str",
                default=DEFAULTS["start_robot"],
                doc="robot in stance at t = 0",
            ),
            Param("compare_start_robot", "str", doc="repeat the run with this robot first"),
            q0_param(length=3, required=True),
            v0_param(length=3, required=True),
            Param(
                "disturbance_mode",
                "str",
                choices=("v_plus", "dv"),
                default=DEFAULTS["disturbance_mode"],
                doc="disturbances set (v_plus) or add to (dv) the velocities",
            ),
            Param(
                "disturbances",
                "tables",
                length=(0, 100),
                doc="velocity disturbances (Eqs. 6.32, 6.34)",
                fields=(
                    Param("t", "float", unit="s", lo=0.0, hi=1000.0, required=True),
                    Param(
                        "velocity",
                        "floats",
                        unit="rad/s",
                        length=3,
                        lo=-100.0,
                        hi=100.0,
                        required=True,
                    ),
                ),
            ),
            Param(
                "eta_over_beta", "float", **pos, hi=1.0, required=True, doc="η/β (Eqs. 6.33, 6.35)"
            ),
            Param(
                "alpha_des_deg",
                "float",
                unit="deg",
                lo=0.0,
                hi=90.0,
                required=True,
                doc="|α_des| (Eq. 6.33)",
            ),
            Param(
                "gamma_deg", "float", unit="deg", **pos, hi=90.0, required=True, doc="γ (Eq. 6.33)"
            ),
            Param("kp", "floats", length=2, **pos, hi=1e5, required=True, doc="K_p of Eq. (6.15)"),
            Param("kd", "floats", length=2, **pos, hi=1e5, required=True, doc="K_d of Eq. (6.15)"),
            Param(
                "lqr_q_diag",
                "floats",
                length=6,
                lo=0.0,
                hi=1e6,
                required=True,
                doc="LQR state weights Q",
            ),
            Param(
                "lqr_r_diag",
                "floats",
                length=2,
                **pos,
                hi=1e6,
                required=True,
                doc="LQR input weights R",
            ),
            Param(
                "v0_alpha_des_sign",
                "float",
                lo=-1.0,
                hi=1.0,
                default=DEFAULTS["v0_alpha_des_sign"],
                doc="sign of α_des in X0",
            ),
            duration_param(required=True),
            Param(
                "rtol", "float", lo=1e-13, hi=1e-3, default=DEFAULTS["rtol"], doc="integrator rtol"
            ),
            Param(
                "atol", "float", lo=1e-13, hi=1e-3, default=DEFAULTS["atol"], doc="integrator atol"
            ),
        ),
    }


#: Declared ``[params]`` of the runners of this module (see :mod:`impctl.runners.params`).
SCENARIO_PARAMS = _declared()
