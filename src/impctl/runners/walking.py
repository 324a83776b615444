"""Scenario runners for closed-loop walking (beyond the seed).

``scenarios/biped5_walking_closed_loop.toml``: the five-dof biped tracks its one-step
energy-conserving gait (Eq. 7.45) under the virtual-constraint controller of
:mod:`impctl.gait.walking`, with plastic impacts at touchdown, for ``n_steps`` steps: once with
the nominal plant, once with the link masses × ``mass_factor`` (the controller keeps the nominal
model), and once more with the mass error at the lower gain ``omega_low`` to show how the
sensitivity depends on the tracking bandwidth.
``scenarios/swb_walking_closed_loop.toml``: the same for the Synthetic-Wheel Biped on its gait
(7.26)–(7.27), with the rolling impact of :class:`impctl.gait.walking.RollingArcContact`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from impctl.errors import ScenarioError
from impctl.gait.motion import constrained_motion
from impctl.gait.solve import GaitDesign, design_one_step
from impctl.gait.trajectory_family import swb_step
from impctl.gait.walking import G_ACC, WalkResult, perturbed_masses, sampled_power, walk
from impctl.robot.loading import load_robot
from impctl.runners.scenario import RunResult, Scenario

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = ["run_biped5_walking", "run_swb_walking", "plot_walks", "trajectory_work"]


def _get(params: Mapping[str, Any], key: str) -> Any:
    if key not in params:
        raise ScenarioError(f"scenario parameter {key!r} is missing")
    return params[key]


def trajectory_work(res: WalkResult) -> float:
    """Σ_steps ∫ Σ_j τ_j q̇_j dt by trapezoidal quadrature of the recorded samples [J]."""
    robots = {r.name: r for r in res.system.plants}
    total = 0.0
    for sl in res.step_slices():
        t, P = sampled_power(res.traj, robots, sl)
        total += float(np.trapezoid(np.sum(P, axis=1), t))
    return total


def _per_step(res: WalkResult) -> dict[str, list[float]]:
    w = res.mass * G_ACC
    return {
        "cot": [r.net_work / (w * abs(r.step_length)) for r in res.steps],
        "loss": [r.impact.energy_loss for r in res.steps],
        "err": [r.max_tracking_error for r in res.steps],
        "sdot": [math.degrees(r.sdot_minus) for r in res.steps],
    }


def plot_walks(walks: dict[str, WalkResult], path: Path, title: str = "") -> None:
    """C_mt per step, impact losses, tracking errors and θ̇1 at touchdown, per walk."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 7))
    axes = fig.subplots(2, 2)
    for c, (label, res) in enumerate(walks.items()):
        d = _per_step(res)
        n = np.arange(1, len(res.steps) + 1)
        kw = dict(color=f"C{c}", marker="o", ms=3, label=label)
        axes[0, 0].plot(n, d["cot"], **kw)
        axes[0, 1].semilogy(n, np.maximum(d["loss"], 1e-18), **kw)
        axes[1, 1].plot(n, d["sdot"], **kw)
        ctrl = res.system.ctrls[0]
        tr = res.traj
        errs = [float(np.max(np.abs(ctrl.output(q, v)[0]))) for q, v in zip(tr.q, tr.v)]
        axes[1, 0].semilogy(tr.t, np.maximum(errs, 1e-16), color=f"C{c}", lw=0.8, label=label)
    axes[0, 0].axhline(0.005, color="k", ls="--", lw=0.7, label="goal |C_mt| < 0.005")
    axes[0, 0].axhline(-0.005, color="k", ls="--", lw=0.7)
    axes[0, 0].set(xlabel="step", ylabel="C_mt of the step (Eq. 1.1, net work)")
    axes[0, 1].set(xlabel="step", ylabel="impact kinetic-energy loss [J]")
    axes[1, 0].set(xlabel="t [s]", ylabel="max_j |y_j| (virtual-constraint error) [rad]")
    axes[1, 1].set(xlabel="step", ylabel="θ̇1 just before touchdown [deg/s]")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _walks(
    robot: Robot, design, sdot: float, params: Mapping[str, Any]
) -> tuple[dict[str, Any], dict[str, WalkResult], list[str]]:
    """Nominal, mass-error and low-gain mass-error walks; their metrics and notes."""
    n = int(_get(params, "n_steps"))
    omega = float(_get(params, "omega"))
    zeta = float(_get(params, "zeta"))
    factor = float(_get(params, "mass_factor"))
    omega_low = float(_get(params, "omega_low"))
    plant = perturbed_masses(robot, factor)
    nominal = walk(design, sdot, n, omega=omega, zeta=zeta)
    perturbed = walk(design, sdot, n, plants=[plant], omega=omega, zeta=zeta)
    low = walk(design, sdot, n, plants=[plant], omega=omega_low, zeta=zeta)
    metrics: dict[str, Any] = dict(nominal.metrics())
    metrics["cost_of_transport_magnitude"] = abs(nominal.cost_of_transport())
    metrics["work_trajectory_J"] = trajectory_work(nominal)
    metrics["work_balance_residual_J"] = abs(trajectory_work(nominal) - nominal.net_work)
    for key, res in (("mass_error", perturbed), ("mass_error_omega_low", low)):
        m = res.metrics()
        metrics[f"steps_completed_{key}"] = m["steps_completed"]
        metrics[f"stop_reason_{key}"] = m["stop_reason"]
        metrics[f"cost_of_transport_{key}"] = m["cost_of_transport"]
        metrics[f"cost_of_transport_magnitude_{key}"] = abs(m["cost_of_transport"])
        metrics[f"net_work_J_{key}"] = m["net_work_J"]
        metrics[f"impact_loss_total_J_{key}"] = m["impact_loss_total_J"]
        metrics[f"impact_loss_max_J_{key}"] = m["impact_loss_max_J"]
        metrics[f"max_tracking_error_rad_{key}"] = m["max_tracking_error_rad"]
        metrics[f"thetadot_f_deg_s_last_{key}"] = m["thetadot_f_deg_s_last"]
        metrics[f"work_balance_residual_J_{key}"] = abs(trajectory_work(res) - res.net_work)
    zd = constrained_motion(plant, design.steps[0], sdot)
    metrics["zero_dynamics_work_ratio_mass_error"] = abs(zd.work) / max(zd.work_abs, 1e-300)
    metrics["impact_losses_J"] = nominal.impact_losses()
    metrics["impact_losses_J_mass_error"] = perturbed.impact_losses()
    pct = f"{100 * (factor - 1):g} %"
    notes = [
        "Eq. (1.1) defines C_mt with the net mechanical energy required by the gait "
        "(regeneration allowed); cost_of_transport is that, from the energy balance of each "
        "step. The positive-work (Srinivasan-Ruina) and absolute-work (Hobbelen-Wisse) "
        f"variants are {metrics['cost_of_transport_positive_work']:.3g} and "
        f"{metrics['cost_of_transport_absolute_work']:.3g}: the zero-work gait moves energy "
        "between the joints, the actuators' net work is zero but their positive work is not.",
        f"Link masses x {factor:g} ({pct} error, inertias unchanged), controller nominal: at "
        f"omega = {omega:g} rad/s {metrics['steps_completed_mass_error']} steps "
        f"({metrics['stop_reason_mass_error']}, C_mt = "
        f"{metrics['cost_of_transport_mass_error']:.3g}), at omega = {omega_low:g} rad/s "
        f"{metrics['steps_completed_mass_error_omega_low']} steps "
        f"({metrics['stop_reason_mass_error_omega_low']}, C_mt = "
        f"{metrics['cost_of_transport_mass_error_omega_low']:.3g}). On the perturbed plant the "
        "constrained motion itself still does no net work (|W|/W_abs = "
        f"{metrics['zero_dynamics_work_ratio_mass_error']:.1e}): the losses come from the "
        "tracking error the model error leaves (the actuators absorb energy every step).",
    ]
    walks = {
        f"nominal, ω = {omega:g}": nominal,
        f"masses × {factor:g}, ω = {omega:g}": perturbed,
        f"masses × {factor:g}, ω = {omega_low:g}": low,
    }
    return metrics, walks, notes


def _result(robot: Robot, metrics, walks, notes, scenario: Scenario, n: int) -> RunResult:
    nominal = next(iter(walks.values()))

    def plot(path: Path) -> None:
        plot_walks(walks, path, scenario.title)

    def animate(path: Path) -> None:
        from impctl.runners.gait_animation import animate_walk

        animate_walk(nominal, path, f"{robot.name}: closed-loop walk, {n} steps")

    return RunResult(metrics=metrics, plot=plot, animate=animate, notes=notes)


def run_biped5_walking(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """Closed-loop walking of the five-dof biped on its Eq. (7.45) gait (module docstring)."""
    robot = load_robot(scenario.robot or "biped5")
    beta = math.radians(float(_get(params, "beta_deg")))
    design = design_one_step(
        robot, beta, float(_get(params, "a2")), float(_get(params, "a3")), float(_get(params, "C"))
    )
    sdot = math.radians(float(_get(params, "sdot_i_deg_s")))
    metrics, walks, notes = _walks(robot, design, sdot, params)
    notes.insert(
        1,
        "The designed swing foot lands tangentially (h = h' = 0 at theta1_f, Eq. 7.4) and "
        "grazes the ground at theta1 = 0; the touchdown guard is armed after theta1 passes "
        "-beta/4 and fires at the first zero of min(h, theta1 - theta1_f).",
    )
    return _result(robot, metrics, walks, notes, scenario, int(params["n_steps"]))


def run_swb_walking(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """Closed-loop walking of the SWB on its gait (7.26)–(7.27) with rolling impacts."""
    robot = load_robot(scenario.robot or "swb_ch7")
    beta = math.radians(float(_get(params, "beta_deg")))
    step = swb_step(beta, float(_get(params, "A")))
    design = GaitDesign("swb", [step], [robot])
    sdot = math.radians(float(_get(params, "thetadot_i_deg_s")))
    metrics, walks, notes = _walks(robot, design, sdot, params)
    metrics.pop("old_stance_foot_lifts_off", None)  # both arcs stay on the ground
    metrics.pop("min_mid_step_height_m", None)  # the swing arc's lowest point is at z = 0
    notes.insert(
        1,
        "Touchdown = the stance arc's end (theta = beta/2); the swing arc, whose lowest point is "
        "always on the ground, starts rolling through a plastic impact on its contact point "
        "(RollingArcContact), zero when psi_dot^f = 0 (Eq. 7.17).",
    )
    return _result(robot, metrics, walks, notes, scenario, int(params["n_steps"]))


# ------------------------------------------------------------------ declared [params]
def _declared() -> dict[str, tuple[Any, ...]]:
    from impctl.runners.params import Param

    pos: dict[str, Any] = {"lo": 0.0, "lo_open": True}
    loop = (
        Param("n_steps", "int", lo=1, hi=200, required=True, doc="steps walked"),
        Param(
            "omega",
            "float",
            unit="rad/s",
            **pos,
            hi=1e3,
            required=True,
            doc="natural frequency of the virtual-constraint error dynamics",
        ),
        Param("zeta", "float", **pos, hi=10.0, required=True, doc="damping ratio"),
        Param(
            "mass_factor",
            "float",
            lo=0.5,
            hi=2.0,
            required=True,
            doc="plant link masses × this factor (model error)",
        ),
        Param(
            "omega_low",
            "float",
            unit="rad/s",
            **pos,
            hi=1e3,
            required=True,
            doc="a lower tracking bandwidth with the same model error",
        ),
    )
    beta = Param(
        "beta_deg", "float", unit="deg", **pos, hi=180.0, required=True, doc="step angle β"
    )
    coef: dict[str, Any] = {"lo": -100.0, "hi": 100.0, "required": True}
    return {
        "run_biped5_walking": (
            beta,
            Param("a2", "float", **coef, doc="a2 (Eq. 7.45)"),
            Param("a3", "float", **coef, doc="a3 (Eq. 7.45)"),
            Param("C", "float", **coef, doc="torso amplitude C (Eq. 7.45)"),
            Param(
                "sdot_i_deg_s",
                "float",
                unit="deg/s",
                lo=-3600.0,
                hi=3600.0,
                required=True,
                doc="initial stance-ankle velocity (Sec. 7.4.4)",
            ),
        )
        + loop,
        "run_swb_walking": (
            beta,
            Param(
                "A",
                "float",
                lo=-1.0,
                hi=1.0,
                required=True,
                doc="torso amplitude of the gait (Eq. 7.26)",
            ),
            Param(
                "thetadot_i_deg_s",
                "float",
                unit="deg/s",
                lo=-3600.0,
                hi=3600.0,
                required=True,
                doc="initial θ̇ (Sec. 7.3.1.4)",
            ),
        )
        + loop,
    }


#: Declared ``[params]`` of the runners of this module (see :mod:`impctl.runners.params`).
SCENARIO_PARAMS = _declared()
