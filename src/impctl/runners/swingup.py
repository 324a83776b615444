"""Swing-up phase machines of Chapters 2–3 and the switch into a linear stabiliser.

Coordinates: q = (θ1, θ2), θ1 of link 1 from the horizontal, θ2 relative, counter-clockwise
positive; hanging (−π/2, 0), upright (π/2, 0) — for both ``urdf/acrobot`` (active θ2) and
``urdf/pendubot_p2`` (active θ1). Energy: the robot's total energy with the potential zero at
the hanging equilibrium (sidecar ``[energy] reference_q``), so E_des = E(upright) = 49.05 J for
the Acrobot of Eq. (3.32) and 5.330 J for the Pendubot P-2 of Eq. (2.1).

A swing-up is a :class:`StagedController`: a list of *stages*, each an object with ``phase``,
``done``, ``enter(t, q, v)``, ``torque(t, q, v)``, ``guards()``, ``on_guard(name, t, q, v)`` and
``on_reset_done(t, q, v)`` (the :mod:`impctl.hybrid` controller protocol plus ``enter``/``done``).
When a stage is done (checked after each event), the next one is entered. Stages:

* :class:`ActiveJointTransfer` — Pendubot step 2 (Sec. 2.2): collocated feedback linearisation
  of the active joint along a quintic to a target, then an impulsive brake (θ̇1 = 0);
* :class:`~impctl.swingup.rest_to_rest.RestToRest` — Secs. 2.2 step 3, 3.3.2 step 2;
* :class:`~impctl.swingup.energy_pumping.ImpulsivePumping`, :class:`~.energy_pumping.Release`
  — Sec. 3.3.3 step 2;
* :class:`HoldUntilPotentialMax` — holding torque (3.6) until P is maximal (Sec. 3.3.2 step 3);
* :class:`~impctl.swingup.xin_kaneda.StorageFunctionSwingUp` — Secs. 3.4.1–3.4.3;
* :class:`LinearStage` — LQR about the upright equilibrium (:mod:`impctl.linear`).

Angle conventions: :class:`LinearStage` wraps its error (any convention); the holding torque
and :class:`HoldUntilPotentialMax` are 2π-periodic; :class:`ActiveJointTransfer`, the
pumping bounds ±γ and the rest-to-rest interval need a continuous active angle, as do the
storage-function laws (:mod:`impctl.swingup.xin_kaneda`). :class:`impctl.policies.Policy`
unwraps sampled angles, so callers may wrap or not. ``params["handover"] = "roa"`` replaces
the seed's switches by the verified region-of-attraction rule of
:mod:`impctl.swingup.handover`; ``params["adapt"]`` (``"identify"``, ``"apex"``,
``"identify+apex"``) wraps the controller in :class:`~impctl.swingup.adapt.EnergyAdaptation`
(active when driven as a policy); :func:`build_swingup` returns a scenario's controller without
simulating.

The scenario runners (``run_*``) build these for the scenarios in ``scenarios/`` (the builders
live in :mod:`impctl.runners.swingup_build`, the declared ``[params]`` in
:mod:`impctl.runners.swingup_params`) and compute the metrics the seed reports (swing-up time
= the time the linear controller is switched in).
``params["impulses"]`` is ``"ideal"`` or ``"high-gain"`` (the simulator's realisations) or
``"saturated"``: every impulse realised inside the controller by
:class:`~impctl.runners.sweeps.SaturatedImpulses` with ``impulse_cap_Nm`` (default ∞), ``gain``,
``impulse_tol`` [rad/s] and ``impulse_timeout_s`` (beyond the seed: Chapter 2's peak-torque
argument).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from impctl.runners.params import ParamValues
from impctl.runners.scenario import RunResult, Scenario
from impctl.runners.swingup_build import (
    BUILDERS,
    SwingUp,
    build_swingup,
    storage_parts,
    swingup_values,
)
from impctl.runners.swingup_metrics import swingup_metrics
from impctl.runners.swingup_params import SWINGUP_PARAMS
from impctl.simulate import simulate
from impctl.swingup.staged import Q_UP, StagedController
from impctl.swingup.xin_kaneda import singularity_margin, storage_function, theorem_3_4_1_check
from impctl.trajectory import RealisedImpulse, Trajectory

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "swingup_metrics",
    "run_pendubot_p2",
    "run_acrobot_rest_to_rest",
    "run_acrobot_impulsive",
    "run_storage_function",
    "SwingUp",
    "build_swingup",
    "SCENARIO_PARAMS",
]

FloatArray = NDArray[np.float64]

#: Declared ``[params]`` of the runners of this module (:mod:`impctl.runners.swingup_params`).
SCENARIO_PARAMS = SWINGUP_PARAMS


def _sim(
    robot: Robot, ctrl: StagedController, pv: ParamValues
) -> tuple[Trajectory, list[RealisedImpulse] | None]:
    """The scenario's simulation and, for ``impulses = "saturated"``, the realised impulses."""
    q0 = np.asarray(pv.value("q0"), float)
    v0 = np.asarray(pv.value("v0"), float)
    t0 = pv.number("t0")
    ctrl.start(t0, *robot.check_state(q0, v0))
    mode = str(pv.text("impulses"))
    if mode == "saturated":
        # impulses realised inside the controller, torque capped (impctl.runners.sweeps)
        from impctl.runners.sweeps import SaturatedImpulses

        wrapped = SaturatedImpulses(
            robot,
            ctrl,
            cap=pv.number("impulse_cap_Nm"),
            gain=pv.number("gain"),
            tol=pv.number("impulse_tol"),
            timeout=pv.number("impulse_timeout_s"),
        )
        traj = simulate(robot, wrapped, q0, v0, pv.number("t_end"), t0=t0)
        return traj, wrapped.records
    kw: dict[str, Any] = {"impulses": mode}
    if pv.given("gain"):  # else the simulator's own gain
        kw["gain"] = pv.number("gain")
    return simulate(robot, ctrl, q0, v0, pv.number("t_end"), t0=t0, **kw), None


def _plotter(robot: Robot, traj: Trajectory, ctrl: StagedController, title: str, E_des: float):
    def plot(path) -> None:
        from impctl.viz.figures_swingup import plot_swingup

        plot_swingup(
            robot, traj, path, title=title, E_des=E_des, t_switch=ctrl.time_entered("linear")
        )

    return plot


def _animator(robot: Robot, traj: Trajectory):
    def animate(path) -> None:
        from impctl.viz.animation import animate_trajectory  # written by another engineer

        animate_trajectory(robot, traj, path)

    return animate


# ----------------------------------------------------------------------- runners
def run_pendubot_p2(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """Pendubot P-2 swing-up, Sec. 2.2 with α = 0.175 rad (Sec. 2.3, Fig. 2.2)."""
    su = BUILDERS["run_pendubot_p2"](params, scenario)
    pv = swingup_values(params, "run_pendubot_p2")
    robot, ctrl, E_des, rr = su.robot, su.controller, su.E_des, su.stages["rest_to_rest"]
    traj, realised = _sim(robot, ctrl, pv)
    m = swingup_metrics(robot, ctrl, traj, realised=realised)
    m["E_des_J"] = E_des
    center = float(Q_UP[robot.active_idx[0]])
    t_pump = ctrl.time_entered("pumping")
    m["link1_upright_time_s"] = t_pump
    starts = rr.maneuver_starts
    m["pumping_start_time_s"] = starts[0] if starts else float("nan")
    m["n_rest_to_rest"] = rr.n_maneuvers
    brakes = _impulse_events(realised, traj, "brake")
    th1 = [q[0] for _, q in brakes]
    m["link1_oscillation_amplitude_deg"] = (
        float(np.degrees(max(abs(x - center) for x in th1))) if th1 else 0.0
    )
    return RunResult(
        m,
        _plotter(robot, traj, ctrl, scenario.title, E_des),
        _animator(robot, traj),
        notes=[
            "link-1 transfer duration taken from Fig. 2.2 (1.1 s → 3.0 s); "
            "k2/m ratios, δ and LQR weights are impctl's choices"
        ],
    )


def _impulse_events(
    realised: list[RealisedImpulse] | None, traj: Trajectory, label: str, prefix: bool = False
) -> list[tuple[float, FloatArray]]:
    """(time, q) of the impulses labelled ``label`` (or starting with it), however realised.

    Ideal and high-gain impulses are Trajectory events; saturated ones are realised inside the
    controller (``realised``, returned by :func:`_sim`), and q is read from the trajectory at
    their start.
    """

    def match(lb: str) -> bool:
        return lb.startswith(label) if prefix else lb == label

    if realised is None:
        return [(e.t, np.asarray(e.q, float)) for e in traj.events if match(e.label)]
    out = []
    for r in realised:
        if match(r.label):
            i = min(int(np.searchsorted(traj.t, r.t)), len(traj.t) - 1)
            out.append((float(r.t), np.asarray(traj.q[i], float)))
    return out


def _state_after(
    traj: Trajectory, realised: list[RealisedImpulse] | None, label: str
) -> tuple[FloatArray, FloatArray] | None:
    """State right after the first impulse ``label`` (ideal: v⁺; saturated: end of phase)."""
    if realised is None:
        ev = traj.events_labelled(label)
        return (np.asarray(ev[0].q, float), np.asarray(ev[0].v_plus, float)) if ev else None
    for r in realised:
        if r.label == label:
            i = min(int(np.searchsorted(traj.t, r.t + r.duration)), len(traj.t) - 1)
            return np.asarray(traj.q[i], float), np.asarray(traj.v[i], float)
    return None


def run_acrobot_rest_to_rest(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """Acrobot swing-up by rest-to-rest maneuvers of link 2, Sec. 3.3.2 (Fig. 3.3)."""
    su = BUILDERS["run_acrobot_rest_to_rest"](params, scenario)
    pv = swingup_values(params, "run_acrobot_rest_to_rest")
    robot, ctrl, E_des, rr = su.robot, su.controller, su.E_des, su.stages["rest_to_rest"]
    traj, realised = _sim(robot, ctrl, pv)
    m = swingup_metrics(robot, ctrl, traj, realised=realised)
    m["E_des_J"] = E_des
    m["n_rest_to_rest"] = rr.n_maneuvers
    m["n_retries"] = rr.n_retries
    m["initial_energy_J"] = robot.energy(
        np.asarray(params["q0"], float), np.asarray(params["v0"], float)
    )
    return RunResult(m, _plotter(robot, traj, ctrl, scenario.title, E_des), _animator(robot, traj))


def run_acrobot_impulsive(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """Acrobot swing-up by impulsive energy pumping, Sec. 3.3.3 with Eq. (3.34) (Fig. 3.5)."""
    su = BUILDERS["run_acrobot_impulsive"](params, scenario)
    pv = swingup_values(params, "run_acrobot_impulsive")
    robot, ctrl, E_des, rr = su.robot, su.controller, su.E_des, su.stages["rest_to_rest"]
    traj, realised = _sim(robot, ctrl, pv)
    m = swingup_metrics(robot, ctrl, traj, realised=realised)
    m["E_des_J"] = E_des
    pumps = _impulse_events(realised, traj, "pump", prefix=True)
    m["n_pumping_impulses"] = len(pumps)
    if realised is None:
        ev = [e for e in traj.events if e.label.startswith("pump")]
        m["energy_after_pumping_J"] = robot.energy(ev[-1].q, ev[-1].v_plus) if ev else float("nan")
    else:
        last = [r for r in realised if r.label.startswith("pump")]
        if last:
            i = min(int(np.searchsorted(traj.t, last[-1].t + last[-1].duration)), len(traj.t) - 1)
            m["energy_after_pumping_J"] = robot.energy(traj.q[i], traj.v[i])
        else:
            m["energy_after_pumping_J"] = float("nan")
    br = _impulse_events(realised, traj, "brake_potential_max")
    m["brake_time_s"] = br[0][0] if br else float("nan")
    after = _state_after(traj, realised, "brake_potential_max")
    m["energy_after_brake_J"] = robot.energy(*after) if after else float("nan")
    t_hold = ctrl.time_entered("hold")
    m["rest_to_rest_done_time_s"] = t_hold if t_hold is not None else float("nan")
    m["n_rest_to_rest"] = rr.n_maneuvers
    return RunResult(m, _plotter(robot, traj, ctrl, scenario.title, E_des), _animator(robot, traj))


def run_storage_function(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """Xin–Kaneda (3.38) or alternate (3.69) law, with or without impulses (Figs. 3.6, 3.7)."""
    su = BUILDERS["run_storage_function"](params, scenario)
    pv = swingup_values(params, "run_storage_function")
    robot, ctrl, E_des = su.robot, su.controller, su.E_des
    g, law = storage_parts(pv)
    traj, realised = _sim(robot, ctrl, pv)
    m = swingup_metrics(robot, ctrl, traj, realised=realised)
    m["E_des_J"] = E_des
    q0, v0 = np.asarray(params["q0"], float), np.asarray(params["v0"], float)
    m["V0"] = storage_function(robot, q0, v0, g, E_des)
    sm = singularity_margin(robot, g, E_des)
    m["eq_3_40_kd_min_b"] = sm["kd_min_b"]
    m["eq_3_40_ke_E_des"] = sm["ke_E_des"]
    m["eq_3_40_printed_holds"] = sm["printed_holds"]
    m["denominator_min_exact"] = sm["exact_min"]
    m["never_singular"] = sm["exact_holds"]
    if pv.flag("impulsive") or pv.flag("theorem_check"):
        chk = theorem_3_4_1_check(robot, g, E_des, q0, v0, law=law)
        m["omega_equilibria"] = chk.omega
        m["S2_points"] = chk.S2
        m["S2_min_V"] = min((p["V"] for p in chk.S2), default=float("inf"))
        m["S2_empty_below_V0"] = chk.S2_empty_below_V0
        m["theorem_3_4_1_condition_holds"] = chk.condition_holds
    return RunResult(m, _plotter(robot, traj, ctrl, scenario.title, E_des), _animator(robot, traj))
