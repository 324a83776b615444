"""Swing-up phase machines of Chapters 2–3 and the switch into a linear stabiliser.

Over 400 lines: the Chapter 2-3 scenario runners share their set-up helpers.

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

The scenario runners (``run_*``) build these for the scenarios in ``scenarios/`` and compute the
metrics the seed reports (swing-up time = the time the linear controller is switched in).
``params["impulses"]`` is ``"ideal"`` or ``"high-gain"`` (the simulator's realisations) or
``"saturated"``: every impulse realised inside the controller by
:class:`~impctl.runners.sweeps.SaturatedImpulses` with ``impulse_cap_Nm`` (default ∞), ``gain``,
``impulse_tol`` [rad/s] and ``impulse_timeout_s`` (beyond the seed: Chapter 2's peak-torque
argument).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from impctl.errors import ScenarioError
from impctl.robot.loading import load_robot
from impctl.runners.scenario import RunResult, Scenario
from impctl.runners.swingup_metrics import swingup_metrics
from impctl.simulate import simulate
from impctl.swingup.alternate import alternate_torque
from impctl.swingup.energy_pumping import ImpulsivePumping, KickFromHanging, Release
from impctl.swingup.rest_to_rest import RestToRest
from impctl.swingup.staged import (
    Q_UP,
    ActiveJointTransfer,
    HoldUntilPotentialMax,
    LinearStage,
    StagedController,
    upright_lqr,
)
from impctl.swingup.xin_kaneda import (
    StorageFunctionSwingUp,
    StorageGains,
    singularity_margin,
    storage_function,
    theorem_3_4_1_check,
)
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
]

FloatArray = NDArray[np.float64]


def _sim(
    robot: Robot, ctrl: StagedController, p: Mapping[str, Any]
) -> tuple[Trajectory, list[RealisedImpulse] | None]:
    """The scenario's simulation and, for ``impulses = "saturated"``, the realised impulses."""
    q0 = np.asarray(p["q0"], float)
    v0 = np.asarray(p["v0"], float)
    t0 = float(p.get("t0", 0.0))
    ctrl.start(t0, *robot.check_state(q0, v0))
    mode = str(p.get("impulses", "ideal"))
    if mode == "saturated":
        # impulses realised inside the controller, torque capped (impctl.runners.sweeps)
        from impctl.runners.sweeps import SaturatedImpulses

        wrapped = SaturatedImpulses(
            robot,
            ctrl,
            cap=float(p.get("impulse_cap_Nm", math.inf)),
            gain=float(p.get("gain", 1e4)),
            tol=float(p.get("impulse_tol", 1e-3)),
            timeout=float(p.get("impulse_timeout_s", 1.0)),
        )
        traj = simulate(robot, wrapped, q0, v0, float(p["t_end"]), t0=t0)
        return traj, wrapped.records
    kw: dict[str, Any] = {"impulses": mode}
    if "gain" in p:
        kw["gain"] = float(p["gain"])
    return simulate(robot, ctrl, q0, v0, float(p["t_end"]), t0=t0, **kw), None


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


def _need(p: Mapping[str, Any], *keys: str) -> None:
    missing = [k for k in keys if k not in p]
    if missing:
        raise ScenarioError(f"scenario params lack {', '.join(missing)}")


# ----------------------------------------------------------------------- builders
@dataclass
class SwingUp:
    """A scenario's swing-up controller, built without simulating (see :func:`build_swingup`).

    Attributes:
        robot: The :class:`~impctl.robot.model.Robot` the controller is designed on.
        controller: The hybrid controller (a :class:`StagedController`, or a
            :class:`~impctl.swingup.handover.RoaHandover` around one).
        staged: The :class:`StagedController` itself.
        stages: The stages by role (``"pump"``, ``"rest_to_rest"``, ``"storage"`` ...).
        params: The scenario parameters used.
        E_des: Desired energy [J].
    """

    robot: Robot
    controller: Any
    staged: StagedController
    stages: dict[str, Any]
    params: dict[str, Any]
    E_des: float

    @property
    def q0(self) -> FloatArray:
        """Initial configuration of the scenario."""
        return np.asarray(self.params["q0"], float)

    @property
    def v0(self) -> FloatArray:
        """Initial velocity of the scenario."""
        return np.asarray(self.params["v0"], float)


HANDOVERS = ("seed", "roa")


def _handover(
    robot: Robot,
    staged: StagedController,
    p: Mapping[str, Any],
    regulate_from: int,
    restart_from: int | None = None,
):
    ctrl = _roa_handover(robot, staged, p, regulate_from, restart_from)
    adapt = str(p.get("adapt", "none"))
    from impctl.swingup.adapt import ADAPT_MODES, EnergyAdaptation

    if adapt not in ADAPT_MODES:
        raise ScenarioError(f"adapt must be one of {', '.join(ADAPT_MODES)}, got {adapt!r}")
    if adapt == "none":
        return ctrl
    return EnergyAdaptation(
        ctrl,
        staged,
        robot,
        mode=adapt,
        gain=float(p.get("apex_gain", 1.0)),
        rollout_model=str(p.get("rollout_model", "nominal")),
    )


def _roa_handover(
    robot: Robot,
    staged: StagedController,
    p: Mapping[str, Any],
    regulate_from: int,
    restart_from: int | None = None,
):
    mode = str(p.get("handover", "seed"))
    if mode not in HANDOVERS:
        raise ScenarioError(f"handover must be one of {', '.join(HANDOVERS)}, got {mode!r}")
    if mode == "seed":
        return staged
    from impctl.swingup.handover import RoaHandover, upright_roa

    roa = upright_roa(
        robot,
        staged.stages[-1].feedback,
        torque_limit=float(p.get("torque_limit", math.inf)),
        enter_fraction=float(p.get("enter_fraction", 0.5)),
        method=str(p.get("roa_method", "simulation")),
    )
    return RoaHandover(
        staged,
        roa,
        regulate_from,
        robot=robot,
        rollout=bool(p.get("rollout", True)),
        restart_from=restart_from,
    )


#: (k_p, k_d) of ``hold="feedback"`` [1/s², 1/s]: ω_n = 20 rad/s, critically damped (the gains
#: of :class:`~impctl.swingup.staged.ActiveJointTransfer`).
HOLD_GAINS = (400.0, 40.0)
HOLDS = ("seed", "feedback")
#: How the storage-function swing-ups end: the seed's capture (``"storage"``) or, once the law
#: stalls short of E_des, rest-to-rest regulation with deficit strokes (``"rest_to_rest"``).
FINISHES = ("storage", "rest_to_rest")


def _hold_gains(p: Mapping[str, Any]) -> tuple[float, float] | None:
    mode = str(p.get("hold", "seed"))
    if mode not in HOLDS:
        raise ScenarioError(f"hold must be one of {', '.join(HOLDS)}, got {mode!r}")
    return HOLD_GAINS if mode == "feedback" else None


def _opt(p: Mapping[str, Any], key: str) -> float | None:
    x = p.get(key)
    return None if x is None else float(x)


def _opt_deg(p: Mapping[str, Any]) -> float | None:
    x = p.get("alpha_max_deg")
    return None if x is None else math.radians(float(x))


def _rr_options(p: Mapping[str, Any], alpha: float, alpha_max: float | None) -> dict[str, Any]:
    """Keyword arguments of :class:`RestToRest` beyond the seed's (hold, stroke)."""
    from impctl.swingup.rest_to_rest import STROKES

    stroke = str(p.get("stroke", "fixed"))
    if stroke not in STROKES:
        raise ScenarioError(f"stroke must be one of {', '.join(STROKES)}, got {stroke!r}")
    if alpha_max is not None and not alpha_max >= alpha:
        raise ScenarioError(f"alpha_max must be ≥ alpha, got {alpha_max} < {alpha}")
    return {
        "hold_gains": _hold_gains(p),
        "stroke": stroke,
        "alpha_max": alpha_max if stroke == "deficit" else None,
        "torque_limit": float(p.get("torque_limit", math.inf)),
    }


def _build_pendubot_p2(
    params: Mapping[str, Any], scenario: Scenario, robot: Robot | None = None
) -> SwingUp:
    _need(params, "q0", "v0", "t_end", "alpha", "delta", "transfer_duration")
    robot = robot or load_robot(scenario.robot or "pendubot_p2")
    E_des = robot.energy(Q_UP, np.zeros(2))
    center = float(Q_UP[robot.active_idx[0]])
    stages: list[Any] = [
        ActiveJointTransfer(robot, center, float(params["transfer_duration"])),
        RestToRest(
            robot,
            center,
            float(params["alpha"]),
            E_des,
            float(params["delta"]),
            float(params.get("k2_ratio_up", 2.0)),
            float(params.get("k2_ratio_down", 0.5)),
            name="pumping",
            held_target=bool(params.get("held_target", True)),
            **_rr_options(params, float(params["alpha"]), _opt(params, "alpha_max")),
        ),
        HoldUntilPotentialMax(robot, _hold_gains(params)),
        LinearStage(upright_lqr(robot)),
    ]
    staged = StagedController(stages)
    return SwingUp(
        robot,
        _handover(robot, staged, params, 1),
        staged,
        {"transfer": stages[0], "rest_to_rest": stages[1]},
        dict(params),
        E_des,
    )


def _build_acrobot_rest_to_rest(
    params: Mapping[str, Any], scenario: Scenario, robot: Robot | None = None
) -> SwingUp:
    _need(params, "q0", "v0", "t_end", "alpha", "delta")
    robot = robot or load_robot(scenario.robot or "acrobot")
    E_des = robot.energy(Q_UP, np.zeros(2))
    rr = RestToRest(
        robot,
        0.0,
        float(params["alpha"]),
        E_des,
        float(params["delta"]),
        float(params.get("k2_ratio_up", 2.0)),
        float(params.get("k2_ratio_down", 0.5)),
        **_rr_options(params, float(params["alpha"]), _opt(params, "alpha_max")),
    )
    staged = StagedController(
        [rr, HoldUntilPotentialMax(robot, _hold_gains(params)), LinearStage(upright_lqr(robot))]
    )
    return SwingUp(
        robot,
        _handover(robot, staged, params, 0),
        staged,
        {"rest_to_rest": rr},
        dict(params),
        E_des,
    )


def _build_acrobot_impulsive(
    params: Mapping[str, Any], scenario: Scenario, robot: Robot | None = None
) -> SwingUp:
    _need(params, "q0", "v0", "t_end", "lam", "gamma_deg", "alpha_deg", "delta", "v_first")
    robot = robot or load_robot(scenario.robot or "acrobot")
    E_des = robot.energy(Q_UP, np.zeros(2))
    pump = ImpulsivePumping(
        robot,
        E_des,
        float(params["lam"]),
        math.radians(float(params["gamma_deg"])),
        float(params["v_first"]),
        between=str(params.get("pumping_torque", "hold")),
        kick_below=(
            abs(float(params["v_first"]))
            if str(params.get("first_kick", "rest")) == "slow"
            else 1e-12
        ),
    )
    rr = RestToRest(
        robot,
        0.0,
        math.radians(float(params["alpha_deg"])),
        E_des,
        float(params["delta"]),
        float(params.get("k2_ratio_up", 2.0)),
        float(params.get("k2_ratio_down", 0.5)),
        **_rr_options(params, math.radians(float(params["alpha_deg"])), _opt_deg(params)),
    )
    hold = HoldUntilPotentialMax(robot, _hold_gains(params))
    staged = StagedController([pump, Release(robot), rr, hold, LinearStage(upright_lqr(robot))])
    return SwingUp(
        robot,
        _handover(robot, staged, params, 2),
        staged,
        {"pump": pump, "rest_to_rest": rr},
        dict(params),
        E_des,
    )


def _storage_parts(params: Mapping[str, Any]) -> tuple[StorageGains, Any]:
    g = StorageGains(
        float(params["kp"]),
        float(params["kd"]),
        float(params["ke"]),
        float(params["kc"]),
        float(params.get("kc_V", 0.0)),
    )
    law_name = str(params["law"])
    if law_name not in ("xin_kaneda", "alternate"):
        raise ScenarioError(f"law must be 'xin_kaneda' or 'alternate', got {law_name!r}")
    return g, (alternate_torque if law_name == "alternate" else None)


def _build_storage_function(
    params: Mapping[str, Any], scenario: Scenario, robot: Robot | None = None
) -> SwingUp:
    _need(params, "q0", "v0", "t_end", "kp", "kd", "ke", "kc", "law", "impulsive", "capture_eps")
    robot = robot or load_robot(scenario.robot or "acrobot")
    E_des = robot.energy(Q_UP, np.zeros(2))
    g, law = _storage_parts(params)
    finish = str(params.get("finish", "storage"))
    if finish not in FINISHES:
        raise ScenarioError(f"finish must be one of {', '.join(FINISHES)}, got {finish!r}")
    sf = StorageFunctionSwingUp(
        robot,
        g,
        E_des,
        law=law,
        impulsive=bool(params["impulsive"]),
        capture_eps=float(params["capture_eps"]),
        stall_exit=finish == "rest_to_rest",
        stall_band=float(params.get("finish_band", 0.2)),
    )
    # first_kick = "slow": one impulse first if the robot starts at rest near hanging
    kick: list[Any] = []
    if str(params.get("first_kick", "none")) == "slow":
        kick = [KickFromHanging(robot, float(params.get("v_first", 3.0)))]
    n = len(kick)
    if finish == "storage":
        staged = StagedController([*kick, sf, LinearStage(upright_lqr(robot))])
        return SwingUp(
            robot,
            _handover(robot, staged, params, n),
            staged,
            {"storage": sf},
            dict(params),
            E_des,
        )
    # the storage law until it stalls, then Sec. 3.3.3's regulation (deficit strokes, held
    # joint) and the potential maximum; a refused hand-over returns to the regulation
    alpha = math.radians(float(params.get("finish_alpha_deg", 5.0)))
    rr = RestToRest(
        robot,
        0.0,
        alpha,
        E_des,
        float(params.get("finish_delta", 0.1)),
        hold_gains=HOLD_GAINS,
        stroke="deficit",
        alpha_max=math.radians(float(params.get("finish_alpha_max_deg", 30.0))),
        torque_limit=float(params.get("torque_limit", math.inf)),
    )
    stages = [
        *kick,
        sf,
        rr,
        HoldUntilPotentialMax(robot, HOLD_GAINS),
        LinearStage(upright_lqr(robot)),
    ]
    staged = StagedController(stages)
    return SwingUp(
        robot,
        _handover(robot, staged, params, n + 1, restart_from=n),
        staged,
        {"storage": sf, "rest_to_rest": rr},
        dict(params),
        E_des,
    )


_BUILDERS = {
    "run_pendubot_p2": _build_pendubot_p2,
    "run_acrobot_rest_to_rest": _build_acrobot_rest_to_rest,
    "run_acrobot_impulsive": _build_acrobot_impulsive,
    "run_storage_function": _build_storage_function,
}


def build_swingup(
    scenario: Scenario | str, *, robot: Robot | None = None, **overrides: Any
) -> SwingUp:
    """The controller of a swing-up scenario, not started and not simulated.

    Args:
        scenario: A :class:`~impctl.runners.scenario.Scenario` or a scenario name/path (one of the
            swing-ups of Chs. 2–3, runner ``impctl.runners.swingup:run_*``).
        robot: Design on this robot instead of the scenario's (same coordinates: hanging
            (−π/2, 0), upright (π/2, 0)); E_des is its upright energy.
        **overrides: Declared scenario parameters to replace (``handover="seed"|"roa"``,
            ``torque_limit`` [N·m] used to verify the ROA, ``enter_fraction`` ...), checked
            against the runner's declaration.

    Raises:
        ScenarioError: Not a swing-up scenario, or bad parameters.
    """
    from impctl.runners.scenario import load_scenario

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    mod, _, fn = sc.runner.partition(":")
    if mod != __name__ or fn not in _BUILDERS:
        raise ScenarioError(
            f"scenario {sc.name!r} is not a swing-up (runner {sc.runner!r}); swing-up runners "
            f"are {', '.join(f'{__name__}:{k}' for k in _BUILDERS)}"
        )
    params = {**sc.params, **overrides}
    from impctl.runners.params import validate

    validate(params, SCENARIO_PARAMS[fn], sc.name)
    return _BUILDERS[fn](params, sc, robot)


# ----------------------------------------------------------------------- runners
def run_pendubot_p2(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """Pendubot P-2 swing-up, Sec. 2.2 with α = 0.175 rad (Sec. 2.3, Fig. 2.2)."""
    su = _build_pendubot_p2(params, scenario)
    robot, ctrl, E_des, rr = su.robot, su.controller, su.E_des, su.stages["rest_to_rest"]
    traj, realised = _sim(robot, ctrl, params)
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
    su = _build_acrobot_rest_to_rest(params, scenario)
    robot, ctrl, E_des, rr = su.robot, su.controller, su.E_des, su.stages["rest_to_rest"]
    traj, realised = _sim(robot, ctrl, params)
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
    su = _build_acrobot_impulsive(params, scenario)
    robot, ctrl, E_des, rr = su.robot, su.controller, su.E_des, su.stages["rest_to_rest"]
    traj, realised = _sim(robot, ctrl, params)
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
    su = _build_storage_function(params, scenario)
    robot, ctrl, E_des = su.robot, su.controller, su.E_des
    g, law = _storage_parts(params)
    traj, realised = _sim(robot, ctrl, params)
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
    if bool(params["impulsive"]) or bool(params.get("theorem_check", False)):
        chk = theorem_3_4_1_check(robot, g, E_des, q0, v0, law=law)
        m["omega_equilibria"] = chk.omega
        m["S2_points"] = chk.S2
        m["S2_min_V"] = min((p["V"] for p in chk.S2), default=float("inf"))
        m["S2_empty_below_V0"] = chk.S2_empty_below_V0
        m["theorem_3_4_1_condition_holds"] = chk.condition_holds
    return RunResult(m, _plotter(robot, traj, ctrl, scenario.title, E_des), _animator(robot, traj))


# ------------------------------------------------------------------ declared [params]
def _declared() -> dict[str, tuple[Any, ...]]:
    from impctl.runners.params import Param, duration_param, gain_param, q0_param, v0_param

    pos: dict[str, Any] = {"lo": 0.0, "lo_open": True}
    common = (
        q0_param(length=2, required=True),
        v0_param(length=2, required=True),
        duration_param(required=True),
        Param(
            "t0",
            "float",
            unit="s",
            lo=-1000.0,
            hi=1000.0,
            default=0.0,
            doc="time origin of the run",
        ),
        Param(
            "impulses",
            "str",
            default="ideal",
            choices=("ideal", "high-gain", "saturated"),
            doc="impulse realisation: ideal jumps, high-gain torques, capped torques",
        ),
        gain_param(default=1e4),
        Param(
            "impulse_cap_Nm",
            "float",
            unit="N·m",
            **pos,
            hi=1e6,
            inf_ok=True,
            doc="peak-torque cap of impulses = 'saturated' (inf: no cap)",
        ),
        Param(
            "impulse_tol",
            "float",
            unit="rad/s",
            **pos,
            hi=10.0,
            default=1e-3,
            doc="velocity tolerance ending a 'saturated' impulse",
        ),
        Param(
            "impulse_timeout_s",
            "float",
            unit="s",
            **pos,
            hi=10.0,
            default=1.0,
            doc="longest 'saturated' impulse",
        ),
        Param(
            "handover",
            "str",
            default="seed",
            choices=("seed", "roa"),
            doc="switch to the linear controller by the seed's rule or only inside its "
            "verified region of attraction (Ch. 4)",
        ),
        Param(
            "torque_limit",
            "float",
            unit="N·m",
            **pos,
            hi=1e6,
            inf_ok=True,
            doc="effort limit used to verify the linear controller's region of attraction",
        ),
        Param(
            "enter_fraction",
            "float",
            **pos,
            hi=1.0,
            default=0.5,
            doc="enter the linear controller when V < enter_fraction·c",
        ),
        Param(
            "roa_method",
            "str",
            default="simulation",
            choices=("simulation", "vdot"),
            doc="how the level c of the region of attraction is estimated",
        ),
        Param(
            "rollout",
            "bool",
            default=True,
            doc="also enter when a rollout of the nominal linear loop converges",
        ),
        Param(
            "adapt",
            "str",
            default="none",
            choices=("none", "apex", "identify", "identify+apex"),
            doc="as a policy: correct the energy target at passive apexes ('apex'), after "
            "identifying the energy from the samples ('identify')",
        ),
        Param(
            "rollout_model",
            "str",
            default="nominal",
            choices=("nominal", "identified"),
            doc="with adapt = 'identify...': run the hand-over's rollout test on the nominal "
            "or the identified model",
        ),
        Param(
            "apex_gain",
            "float",
            **pos,
            hi=1.99,
            default=1.0,
            doc="fraction of the apex energy deficit added to the target per apex",
        ),
    )
    regulation = (
        Param(
            "hold",
            "str",
            default="seed",
            choices=("seed", "feedback"),
            doc="hold the active joint by Eq. (3.6) as printed, or by Eq. (3.6) plus feedback "
            "about where it rests (k_p = 400, k_d = 40), which holds it on a plant that "
            "differs from the model",
        ),
        Param(
            "stroke",
            "str",
            default="fixed",
            choices=("fixed", "deficit"),
            doc="rest-to-rest maneuvers to the far bound (seed), or started where the torque "
            "moves the joint now and ended where the predicted energy meets the target",
        ),
    )
    ratios = regulation + (
        Param(
            "k2_ratio_up",
            "float",
            default=2.0,
            **pos,
            hi=100.0,
            doc="k2 = ratio·max m when adding energy (Eqs. 3.30-3.31)",
        ),
        Param(
            "k2_ratio_down",
            "float",
            default=0.5,
            **pos,
            hi=100.0,
            doc="k2 = ratio·min m when removing energy (Eqs. 3.30-3.31)",
        ),
    )
    delta = Param(
        "delta",
        "float",
        unit="J",
        **pos,
        hi=100.0,
        required=True,
        doc="energy band of the rest-to-rest maneuvers (Sec. 3.3.2)",
    )
    alpha_max = Param(
        "alpha_max",
        "float",
        unit="rad",
        **pos,
        hi=1.5,
        doc="stroke = 'deficit': half-width of the range the maneuvers may use (default alpha)",
    )
    storage = (
        Param("kp", "float", **pos, hi=1e4, required=True, doc="k_p of Eq. (3.38)"),
        Param("kd", "float", **pos, hi=1e4, required=True, doc="k_d of Eq. (3.38)"),
        Param("ke", "float", **pos, hi=1e4, required=True, doc="k_e of Eq. (3.38)"),
        Param("kc", "float", lo=0.0, hi=1e4, required=True, doc="k_c of Eq. (3.38)"),
        Param(
            "kc_V", "float", lo=0.0, hi=1e4, default=0.0, doc="k_c = kc/(1 + kc_V V(x)) (Eq. 3.65)"
        ),
        Param(
            "law",
            "str",
            choices=("xin_kaneda", "alternate"),
            required=True,
            doc="Eq. (3.38) or Eq. (3.69)",
        ),
        Param("impulsive", "bool", required=True, doc="add impulsive braking (Sec. 3.4)"),
        Param("theorem_check", "bool", default=False, doc="evaluate Theorem 3.4.1's sets"),
        Param(
            "finish",
            "str",
            choices=("storage", "rest_to_rest"),
            default="storage",
            doc="end by the storage law's capture (seed), or, once the law stalls short of "
            "E_des, by rest-to-rest regulation with deficit strokes and a held joint",
        ),
        Param(
            "finish_alpha_deg",
            "float",
            unit="deg",
            **pos,
            hi=90.0,
            default=5.0,
            doc="finish = 'rest_to_rest': alpha of the regulation (Eq. 3.34)",
        ),
        Param(
            "finish_alpha_max_deg",
            "float",
            unit="deg",
            **pos,
            hi=90.0,
            default=30.0,
            doc="finish = 'rest_to_rest': largest half-width of the deficit strokes",
        ),
        Param(
            "finish_band",
            "float",
            **pos,
            hi=1.0,
            default=0.2,
            doc="finish = 'rest_to_rest': hand over once the storage law stalls with "
            "|E_des - E| below this fraction of E_des",
        ),
        Param(
            "finish_delta",
            "float",
            unit="J",
            **pos,
            hi=100.0,
            default=0.1,
            doc="finish = 'rest_to_rest': energy band of the regulation (Eq. 3.34)",
        ),
        Param(
            "capture_eps",
            "float",
            **pos,
            hi=10.0,
            required=True,
            doc="switch to LQR below this distance from upright",
        ),
    )
    return {
        "run_pendubot_p2": common
        + ratios
        + (
            Param(
                "alpha",
                "float",
                unit="rad",
                **pos,
                hi=1.5,
                required=True,
                doc="half-width of the rest-to-rest range (Sec. 2.3)",
            ),
            delta,
            alpha_max,
            Param(
                "transfer_duration",
                "float",
                unit="s",
                **pos,
                hi=100.0,
                required=True,
                doc="duration of step 2, link 1 to upright (Sec. 2.2)",
            ),
            Param(
                "held_target",
                "bool",
                default=True,
                doc="regulate E to the highest potential reachable with link 1 held",
            ),
        ),
        "run_acrobot_rest_to_rest": common
        + ratios
        + (
            Param(
                "alpha",
                "float",
                unit="rad",
                **pos,
                hi=1.5,
                required=True,
                doc="half-width of the rest-to-rest range (Sec. 3.3.2.2)",
            ),
            alpha_max,
            delta,
        ),
        "run_acrobot_impulsive": common
        + ratios
        + (
            Param("lam", "float", **pos, hi=100.0, required=True, doc="λ of Eq. (3.34)"),
            delta,
            Param(
                "gamma_deg",
                "float",
                unit="deg",
                **pos,
                hi=180.0,
                required=True,
                doc="γ of Eq. (3.34)",
            ),
            Param(
                "alpha_deg",
                "float",
                unit="deg",
                **pos,
                hi=90.0,
                required=True,
                doc="α of Eq. (3.34)",
            ),
            Param(
                "alpha_max_deg",
                "float",
                unit="deg",
                **pos,
                hi=90.0,
                doc="stroke = 'deficit': half-width of the range the maneuvers may use "
                "(default alpha_deg)",
            ),
            Param(
                "v_first",
                "float",
                unit="rad/s",
                lo=-100.0,
                hi=100.0,
                required=True,
                doc="elbow velocity after the first impulse (Sec. 3.3.3.2)",
            ),
            Param(
                "pumping_torque",
                "str",
                choices=("hold", "zero"),
                default="hold",
                doc="torque between pumping impulses",
            ),
            Param(
                "first_kick",
                "str",
                choices=("rest", "slow"),
                default="rest",
                doc="first impulse when the elbow starts exactly at rest (seed) or slower than "
                "v_first (noise-proof in a sampled loop)",
            ),
        ),
        "run_storage_function": common
        + storage
        + (
            Param(
                "first_kick",
                "str",
                choices=("none", "slow"),
                default="none",
                doc="at rest within 0.05 rad of hanging (where the law gives τ = 0), first an "
                "impulse to v_a = v_first ('slow'), or the law as printed ('none')",
            ),
            Param(
                "v_first",
                "float",
                unit="rad/s",
                lo=-100.0,
                hi=100.0,
                default=3.0,
                doc="first_kick = 'slow': active velocity after the kick",
            ),
        ),
    }


#: Declared ``[params]`` of the runners of this module (see :mod:`impctl.runners.params`).
SCENARIO_PARAMS = _declared()
