"""The swing-up controllers of the Chapter 2–3 scenarios, built without simulating.

:func:`build_swingup` turns a scenario of :mod:`impctl.runners.swingup` into its
:class:`SwingUp`: the stages of its :class:`~impctl.swingup.staged.StagedController`, wrapped,
where the parameters ask, in the region-of-attraction hand-over
(:class:`~impctl.swingup.handover.RoaHandover`, ``handover = "roa"``) and the energy adaptation
(:class:`~impctl.swingup.adapt.EnergyAdaptation`, ``adapt``); declarations: :mod:`~.swingup_params`.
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
from impctl.runners.params import ParamValues
from impctl.runners.scenario import Scenario
from impctl.runners.swingup_params import SWINGUP_PARAMS
from impctl.swingup.alternate import alternate_torque
from impctl.swingup.energy_pumping import ImpulsivePumping, KickFromHanging, Release
from impctl.swingup.friction import with_friction
from impctl.swingup.rest_to_rest import RestToRest
from impctl.swingup.staged import (
    Q_UP,
    ActiveJointTransfer,
    HoldUntilPotentialMax,
    LinearStage,
    StagedController,
    upright_lqr,
)
from impctl.swingup.xin_kaneda import StorageFunctionSwingUp, StorageGains

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = ["SwingUp", "build_swingup", "swingup_values", "storage_parts", "HOLD_GAINS"]

FloatArray = NDArray[np.float64]

#: The module whose runners these builders serve (scenario files name it).
RUNNER_MODULE = "impctl.runners.swingup"

#: (k_p, k_d) of ``hold="feedback"`` [1/s², 1/s]: ω_n = 20 rad/s, critically damped (the gains
#: of :class:`~impctl.swingup.staged.ActiveJointTransfer`).
HOLD_GAINS = (400.0, 40.0)


def swingup_values(params: Mapping[str, Any], runner: str) -> ParamValues:
    """``params`` read through the declaration of the swing-up runner ``runner``.

    Raises:
        ScenarioError: A parameter the runner's declaration requires is missing.
    """
    decl = SWINGUP_PARAMS[runner]
    missing = [p.name for p in decl if p.required and p.name not in params]
    if missing:
        raise ScenarioError(f"scenario params lack {', '.join(missing)}")
    return ParamValues(params, decl)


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


def _handover(
    robot: Robot,
    staged: StagedController,
    pv: ParamValues,
    regulate_from: int,
    restart_from: int | None = None,
):
    ctrl = _roa_handover(robot, staged, pv, regulate_from, restart_from)
    from impctl.swingup.adapt import EnergyAdaptation, adaptation_plan

    plan = adaptation_plan(str(pv.text("adapt")), _friction(pv), robot)
    if plan is None:
        return ctrl
    mode, kw = plan
    return EnergyAdaptation(
        ctrl,
        staged,
        robot,
        mode=mode,
        gain=pv.number("apex_gain"),
        rollout_model=str(pv.text("rollout_model")),
        **kw,
        linear_model=str(pv.text("linear_model")),
    )


def _roa_handover(
    robot: Robot,
    staged: StagedController,
    pv: ParamValues,
    regulate_from: int,
    restart_from: int | None = None,
):
    if str(pv.text("handover")) == "seed":
        return staged
    from impctl.swingup.handover import RoaHandover, upright_roa

    roa = upright_roa(
        robot,
        staged.stages[-1].feedback,
        torque_limit=pv.number("torque_limit"),
        enter_fraction=pv.number("enter_fraction"),
        method=str(pv.text("roa_method")),
    )
    return RoaHandover(
        staged,
        roa,
        regulate_from,
        robot=robot,
        rollout=pv.flag("rollout"),
        restart_from=restart_from,
        exit=str(pv.text("roa_exit")),
    )


def _friction(pv: ParamValues) -> str:
    """The ``friction`` parameter ("none" for a runner that does not declare it)."""
    return str(pv.text("friction")) if pv.declares("friction") else "none"


def _stage_robot(robot: Robot, pv: ParamValues) -> Any:
    """The model the swing-up stages use: with the URDF's joint friction (``friction``)."""
    return with_friction(robot) if _friction(pv) != "none" else robot


def _hold_gains(pv: ParamValues) -> tuple[float, float] | None:
    return HOLD_GAINS if str(pv.text("hold")) == "feedback" else None


def _optional(pv: ParamValues, key: str) -> float | None:
    """A ``float`` parameter whose declared default is None (then None)."""
    return None if (x := pv.value(key)) is None else float(x)


def _rr_options(pv: ParamValues, alpha: float, alpha_max: float | None) -> dict[str, Any]:
    """Keyword arguments of :class:`RestToRest` beyond the seed's (hold, stroke)."""
    stroke = str(pv.text("stroke"))
    if alpha_max is not None and not alpha_max >= alpha:
        raise ScenarioError(f"alpha_max must be ≥ alpha, got {alpha_max} < {alpha}")
    return {
        "hold_gains": _hold_gains(pv),
        "stroke": stroke,
        "alpha_max": alpha_max if stroke == "deficit" else None,
        "torque_limit": pv.number("torque_limit"),
        "coast_loss": pv.text("coast_loss") == "friction",
        "wrong_way": str(pv.text("wrong_way")),
    }


def _rest_to_rest(
    robot: Robot,
    pv: ParamValues,
    center: float,
    alpha: float,
    alpha_max: float | None,
    E_des: float,
    **kw: Any,
) -> RestToRest:
    """The rest-to-rest regulation of Secs. 2.2 step 3 and 3.3.2 (k2 ratios of Eq. 3.31)."""
    return RestToRest(
        robot,
        center,
        alpha,
        E_des,
        pv.number("delta"),
        pv.number("k2_ratio_up"),
        pv.number("k2_ratio_down"),
        **kw,
        **_rr_options(pv, alpha, alpha_max),
    )


def _design(scenario: Scenario, robot: Robot | None, default: str) -> tuple[Robot, float]:
    """The robot to design on (given, the scenario's, or ``default``) and its E_des [J]."""
    robot = robot or load_robot(scenario.robot or default)
    return robot, robot.energy(Q_UP, np.zeros(2))


def _swingup(
    robot: Robot,
    stages: list[Any],
    pv: ParamValues,
    params: Mapping[str, Any],
    E_des: float,
    roles: dict[str, Any],
    regulate_from: int,
    restart_from: int | None = None,
) -> SwingUp:
    """The stages chained, wrapped as the parameters ask (hand-over, adaptation)."""
    staged = StagedController(stages)
    ctrl = _handover(robot, staged, pv, regulate_from, restart_from)
    return SwingUp(robot, ctrl, staged, roles, dict(params), E_des)


def _build_pendubot_p2(
    params: Mapping[str, Any], scenario: Scenario, robot: Robot | None = None
) -> SwingUp:
    pv = swingup_values(params, "run_pendubot_p2")
    robot, E_des = _design(scenario, robot, "pendubot_p2")
    center = float(Q_UP[robot.active_idx[0]])
    sr = _stage_robot(robot, pv)
    stages: list[Any] = [
        ActiveJointTransfer(sr, center, pv.number("transfer_duration")),
        _rest_to_rest(
            sr,
            pv,
            center,
            pv.number("alpha"),
            _optional(pv, "alpha_max"),
            E_des,
            name="pumping",
            held_target=pv.flag("held_target"),
        ),
        HoldUntilPotentialMax(sr, _hold_gains(pv)),
        LinearStage(upright_lqr(robot)),
    ]
    roles = {"transfer": stages[0], "rest_to_rest": stages[1]}
    return _swingup(robot, stages, pv, params, E_des, roles, 1)


def _build_acrobot_rest_to_rest(
    params: Mapping[str, Any], scenario: Scenario, robot: Robot | None = None
) -> SwingUp:
    pv = swingup_values(params, "run_acrobot_rest_to_rest")
    robot, E_des = _design(scenario, robot, "acrobot")
    sr = _stage_robot(robot, pv)
    rr = _rest_to_rest(sr, pv, 0.0, pv.number("alpha"), _optional(pv, "alpha_max"), E_des)
    # first_kick = "slow": hanging at rest is an equilibrium of the rest-to-rest law too
    slow = pv.text("first_kick") == "slow"
    kick = [KickFromHanging(sr, pv.number("v_first"))] if slow else []
    hold = HoldUntilPotentialMax(sr, _hold_gains(pv))
    stages = [*kick, rr, hold, LinearStage(upright_lqr(robot))]
    return _swingup(robot, stages, pv, params, E_des, {"rest_to_rest": rr}, len(kick))


def _build_acrobot_impulsive(
    params: Mapping[str, Any], scenario: Scenario, robot: Robot | None = None
) -> SwingUp:
    pv = swingup_values(params, "run_acrobot_impulsive")
    robot, E_des = _design(scenario, robot, "acrobot")
    sr = _stage_robot(robot, pv)
    v_first = pv.number("v_first")
    pump = ImpulsivePumping(
        sr,
        E_des,
        pv.number("lam"),
        math.radians(pv.number("gamma_deg")),
        v_first,
        between=str(pv.text("pumping_torque")),
        kick_below=abs(v_first) if pv.text("first_kick") == "slow" else 1e-12,
        size=str(pv.text("pump_size")),
    )
    alpha_max = _optional(pv, "alpha_max_deg")
    rr = _rest_to_rest(
        sr,
        pv,
        0.0,
        math.radians(pv.number("alpha_deg")),
        None if alpha_max is None else math.radians(alpha_max),
        E_des,
    )
    hold = HoldUntilPotentialMax(sr, _hold_gains(pv))
    stages = [pump, Release(sr), rr, hold, LinearStage(upright_lqr(robot))]
    return _swingup(robot, stages, pv, params, E_des, {"pump": pump, "rest_to_rest": rr}, 2)


def storage_parts(pv: ParamValues) -> tuple[StorageGains, Any]:
    """The gains of Eq. (3.38) (k_c of Eq. 3.65) and the law: None for (3.38), else (3.69)."""
    g = StorageGains(
        pv.number("kp"), pv.number("kd"), pv.number("ke"), pv.number("kc"), pv.number("kc_V")
    )
    return g, (alternate_torque if pv.text("law") == "alternate" else None)


def _build_storage_function(
    params: Mapping[str, Any], scenario: Scenario, robot: Robot | None = None
) -> SwingUp:
    pv = swingup_values(params, "run_storage_function")
    robot, E_des = _design(scenario, robot, "acrobot")
    g, law = storage_parts(pv)
    finish = str(pv.text("finish"))
    sf = StorageFunctionSwingUp(
        robot,
        g,
        E_des,
        law=law,
        impulsive=pv.flag("impulsive"),
        capture_eps=pv.number("capture_eps"),
        stall_exit=finish == "rest_to_rest",
        stall_band=pv.number("finish_band"),
    )
    # first_kick = "slow": one impulse first if the robot starts at rest near hanging
    kick: list[Any] = []
    if pv.text("first_kick") == "slow":
        kick = [KickFromHanging(robot, pv.number("v_first"))]
    n = len(kick)
    if finish == "storage":
        stages = [*kick, sf, LinearStage(upright_lqr(robot))]
        return _swingup(robot, stages, pv, params, E_des, {"storage": sf}, n)
    # the storage law until it stalls, then Sec. 3.3.3's regulation (deficit strokes, held
    # joint) and the potential maximum; a refused hand-over returns to the regulation
    rr = RestToRest(
        robot,
        0.0,
        math.radians(pv.number("finish_alpha_deg")),
        E_des,
        pv.number("finish_delta"),
        hold_gains=HOLD_GAINS,
        stroke="deficit",
        alpha_max=math.radians(pv.number("finish_alpha_max_deg")),
        torque_limit=pv.number("torque_limit"),
    )
    stages = [
        *kick,
        sf,
        rr,
        HoldUntilPotentialMax(robot, HOLD_GAINS),
        LinearStage(upright_lqr(robot)),
    ]
    roles = {"storage": sf, "rest_to_rest": rr}
    return _swingup(robot, stages, pv, params, E_des, roles, n + 1, restart_from=n)


BUILDERS = {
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
    if mod != RUNNER_MODULE or fn not in BUILDERS:
        raise ScenarioError(
            f"scenario {sc.name!r} is not a swing-up (runner {sc.runner!r}); swing-up runners "
            f"are {', '.join(f'{RUNNER_MODULE}:{k}' for k in BUILDERS)}"
        )
    params = {**sc.params, **overrides}
    from impctl.runners.params import validate

    validate(params, SWINGUP_PARAMS[fn], sc.name)
    return BUILDERS[fn](params, sc, robot)
