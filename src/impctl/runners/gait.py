"""Scenario runners for Chapter 7.

``scenarios/swb_gait.toml``, ``biped3_no_gait.toml``, ``biped5_gait_one_step.toml``,
``biped5_gait_two_step.toml``, ``biped5_dissimilar_gait_two_step.toml``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from impctl.errors import ScenarioError
from impctl.gait.five_dof import evaluate_gait, interchanged_robot, plot_gait
from impctl.gait.solve import design_one_step, design_two_step
from impctl.gait.swb_gait import (
    amplitude_sweep,
    critical_amplitude,
    plot_swb,
    swb_gait_step,
    with_com,
)
from impctl.gait.three_link import no_gait_evidence
from impctl.robot.loading import load_robot
from impctl.runners.params import ParamValues
from impctl.runners.scenario import RunResult, Scenario

__all__ = ["run_swb_gait", "run_biped3_no_gait", "run_five_dof_gait"]


def _get(params: Mapping[str, Any], key: str) -> Any:
    if key in params:
        return params[key]
    raise ScenarioError(f"scenario parameter {key!r} is missing")


def _tag(A: float) -> str:
    return f"{A:.2f}".replace(".", "_").replace("-", "m")


def run_swb_gait(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """SWB gait (7.26–7.27): the 𝒜 sweep of Fig. 7.3 and the zero-work gait of Figs. 7.4–7.5."""
    robot = load_robot(scenario.robot or "swb_ch7")
    # Torso COM: "appendix_b" = the URDF (Appendix B with Table 7.1: l_t - d_t from the hip), or
    # a distance from the hip [m] (d_t = 0.307 m is the reading that reproduces Fig. 7.3).
    com = ParamValues(params, SCENARIO_PARAMS["run_swb_gait"]).value("torso_com_from_hip")
    if com != "appendix_b":
        if isinstance(com, bool) or not isinstance(com, (int, float)) or not 0.0 < com < 1.0:
            raise ScenarioError(
                f"swb_gait: torso_com_from_hip must be 'appendix_b' or a distance in (0, 1) m, "
                f"got {com!r}"
            )
        robot = with_com(robot, "torso_link", (0.0, 0.0, -float(com)))
    beta = math.radians(float(_get(params, "beta_deg")))
    if abs(math.radians(float(_get(params, "theta_i_deg"))) + beta / 2.0) > 1e-12:
        raise ScenarioError("swb_gait: theta_i_deg must be -beta_deg/2 (Eq. 7.24)")
    thd = math.radians(float(_get(params, "thetadot_i_deg_s")))
    amps = [float(a) for a in _get(params, "amplitudes")]
    sweep = amplitude_sweep(robot, amps, thd, beta)
    metrics: dict[str, Any] = {}
    for p in sweep:
        metrics[f"completes_step_A_{_tag(p.A)}"] = bool(p.completed)
        metrics[f"min_thetadot_deg_s_A_{_tag(p.A)}"] = float(math.degrees(np.min(p.motion.v[:, 0])))
    lo, hi = (float(x) for x in _get(params, "critical_bracket"))
    metrics["critical_A"] = critical_amplitude(robot, thd, lo, hi, beta)
    # what-if: torso COM at d_t from the hip instead of l_t - d_t (Appendix B)
    d_t = float(_get(params, "whatif_torso_com_from_hip"))
    alt = with_com(robot, "torso_link", (0.0, 0.0, -d_t))
    metrics["critical_A_torso_com_at_d_t"] = critical_amplitude(alt, thd, 0.0, hi, beta)
    m, cond = swb_gait_step(robot, float(_get(params, "gait_A")), thd, beta)
    res = cond.max_residuals()
    ratios = np.abs(m.work_joint) / np.maximum(
        [
            float(np.trapezoid(np.abs(m.tau_theta_joint[:, j]), np.abs(m.s - m.s[0])))
            for j in range(m.tau.shape[1])
        ],
        1e-300,
    )
    metrics.update(
        work_W2_J=float(m.work_joint[0]),
        work_W3_J=float(m.work_joint[1]),
        work_ratio_max=float(np.max(ratios)),
        zero_work=bool(np.all(ratios <= 1e-6)),
        eq_7_15_residual=res["eq_7_2_potential_rad"],
        eq_7_16_residual=res["eq_7_3_kinetic_rad_s"],
        eq_7_17_residual=res["eq_7_4_no_impact_m_s"],
        step_time_s=m.duration,
        peak_torque_Nm=float(np.max(np.abs(m.tau))),
    )

    def plot(path: Path) -> None:
        plot_swb(sweep, m, path)

    here = (
        "Appendix B with Table 7.1 (torso COM l_t - d_t = 0.150 m from the hip)"
        if com == "appendix_b"
        else f"the torso COM {float(com)} m from the hip"
    )
    notes = [
        f"This run uses {here}: the step fails only above A = {metrics['critical_A']:.4f} "
        "(seed: between 0.06 and 0.08). "
        f"With the COM d_t = {d_t} m from the hip the threshold is "
        f"{metrics['critical_A_torso_com_at_d_t']:.4f}, inside the seed's bracket.",
    ]
    return RunResult(metrics=metrics, plot=plot, notes=notes)


def run_biped3_no_gait(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """Sec. 7.3.2: the point-foot three-link biped has no energy-conserving gait."""
    robot = load_robot(scenario.robot or "biped3_pointfoot")
    beta = math.radians(float(_get(params, "beta_deg")))
    ev = no_gait_evidence(robot, beta=beta)
    m0, m1 = ev.com_margin_start, ev.com_margin_next
    metrics = {
        "gait_possible": ev.gait_possible,
        "no_impact_min_singular_value": float(np.min(ev.min_singular_values)),
        "forced_thetadot_f_zero": bool(np.all(ev.min_singular_values > 1e-9)),
        "leans_starting_forward": int(np.sum(ev.starts_forward)),
        "leans_walking_on": int(np.sum(ev.starts_forward & ~ev.next_step_backward)),
        "max_com_margin_sum_m": float(np.max(m0 + m1)),
    }

    def plot(path: Path) -> None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(7, 4))
        ax = fig.subplots()
        L = np.degrees(ev.torso_leans)
        ax.plot(L, m0, label="COM margin, this step (start)")
        ax.plot(L, m1, label="COM margin, next step (after interchange)")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set(
            xlabel="torso lean at the start [deg]",
            ylabel="COM ahead of stance foot [m]",
            title="Point-foot three-link biped: no two consecutive steps (Sec. 7.3.2)",
        )
        ax.legend()
        fig.tight_layout()
        fig.savefig(path, dpi=110)

    return RunResult(metrics=metrics, plot=plot)


def run_five_dof_gait(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """Five-dof gaits: one-step (7.44–7.45) or two-step (7.47–7.58), evaluated step by step."""
    robot = load_robot(scenario.robot or "biped5")
    kind = str(_get(params, "kind"))
    beta = math.radians(float(_get(params, "beta_deg")))
    sdot = math.radians(float(_get(params, "sdot_i_deg_s")))
    if kind == "one_step":
        design = design_one_step(
            robot, beta, float(params["a2"]), float(params["a3"]), float(params["C"])
        )
    elif kind == "two_step":
        robot2 = (
            interchanged_robot(robot)
            if ParamValues(params, SCENARIO_PARAMS["run_five_dof_gait"]).flag(
                "interchange_parameters"
            )
            else robot
        )
        design = design_two_step(
            robot,
            robot2,
            beta,
            float(params["a2"]),
            float(params["a3"]),
            float(params["a4"]),
            float(params["C"]),
            float(_get(params, "c_v")),
        )
    else:
        raise ScenarioError(f"kind must be 'one_step' or 'two_step', got {kind!r}")
    ev = evaluate_gait(design, sdot)
    metrics = ev.metrics()
    notes = []
    if kind == "one_step":
        notes.append("G from (7.41)/(7.43); Eq. (7.45) prints -0.739 (a transposition).")
    notes.append(
        "Every gait of the family (7.40) has Phi(0) = (0, 0, 0, pi, pi): at theta1 = 0 both legs "
        "are straight and together, so with l1 + l2 = l4 + l5 the swing foot touches the ground "
        "(height exactly 0) mid-step while moving horizontally: it grazes the ground."
    )

    def plot(path: Path) -> None:
        plot_gait(ev, path, scenario.title)

    def animate(path: Path) -> None:
        from impctl.runners.gait_animation import animate_design

        # four steps (two cycles of a two-step gait), the stance foot advancing each step
        animate_design(design, sdot, path, n_steps=4, title=scenario.title)

    return RunResult(metrics=metrics, plot=plot, animate=animate, notes=notes)


# ------------------------------------------------------------------ declared [params]
def _declared() -> dict[str, tuple[Any, ...]]:
    from impctl.runners.params import Param

    pos: dict[str, Any] = {"lo": 0.0, "lo_open": True}
    beta = Param(
        "beta_deg",
        "float",
        unit="deg",
        **pos,
        hi=180.0,
        required=True,
        doc="step angle β (Tables 7.1-7.3)",
    )
    sdot = Param(
        "sdot_i_deg_s",
        "float",
        unit="deg/s",
        lo=-3600.0,
        hi=3600.0,
        required=True,
        doc="initial stance-ankle velocity (Secs. 7.4.4, 7.5.3)",
    )
    coef: dict[str, Any] = {"lo": -100.0, "hi": 100.0}
    return {
        "run_swb_gait": (
            beta,
            Param(
                "theta_i_deg",
                "float",
                unit="deg",
                lo=-180.0,
                hi=180.0,
                required=True,
                doc="θ^i = -β/2 (Eq. 7.24)",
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
            Param(
                "amplitudes",
                "floats",
                length=(1, 50),
                lo=-1.0,
                hi=1.0,
                required=True,
                doc="torso amplitudes A of the Fig. 7.3 sweep",
            ),
            Param(
                "gait_A",
                "float",
                lo=-1.0,
                hi=1.0,
                required=True,
                doc="A of the zero-work gait (Figs. 7.4-7.5)",
            ),
            Param(
                "critical_bracket",
                "floats",
                length=2,
                lo=-1.0,
                hi=1.0,
                required=True,
                doc="bisection bracket of the failure threshold of A",
            ),
            Param(
                "whatif_torso_com_from_hip",
                "float",
                unit="m",
                **pos,
                hi=10.0,
                required=True,
                doc="what-if torso COM distance from the hip",
            ),
            Param(
                "torso_com_from_hip",
                "any",
                unit="m",
                default="appendix_b",
                doc="torso COM distance from the hip: 'appendix_b' (Appendix B with Table 7.1) "
                "or a distance in (0, 1) m",
            ),
        ),
        "run_biped3_no_gait": (beta,),
        "run_five_dof_gait": (
            Param(
                "kind",
                "str",
                choices=("one_step", "two_step"),
                required=True,
                doc="one-step (7.44) or two-step (7.47) gait",
            ),
            beta,
            Param("a2", "float", **coef, required=True, doc="a2 (Eqs. 7.44/7.47)"),
            Param("a3", "float", **coef, required=True, doc="a3 (Eqs. 7.44/7.47)"),
            Param("a4", "float", **coef, doc="a4 (two-step gaits, Eq. 7.47)"),
            Param("C", "float", **coef, required=True, doc="torso amplitude C"),
            Param("c_v", "float", **coef, doc="c_v of Eq. (7.49) (two-step gaits)"),
            Param(
                "interchange_parameters",
                "bool",
                default=False,
                doc="the legs exchange their parameters (Table 7.3)",
            ),
            sdot,
        ),
    }


#: Declared ``[params]`` of the runners of this module (see :mod:`impctl.runners.params`).
SCENARIO_PARAMS = _declared()
