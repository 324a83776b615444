"""Policies built from swing-up scenarios: ``impctl.policy(name, **options)``.

The library's :class:`~impctl.policies.Policy` wraps a (robot, controller) pair. Building the
controller of a swing-up scenario (Chs. 2–3) is runner-floor work, done here:

* :func:`scenario_controller` — a scenario's :class:`~impctl.runners.swingup.SwingUp` (robot,
  controller, stages), not simulated, optionally on **another robot** (``robot=``: a
  :class:`~impctl.robot.model.Robot`, a bundled name or a URDF path; the peer's double
  pendulum parameters through :func:`impctl.robot.double_pendulum.double_pendulum_robot`);
* :func:`policy` — a :class:`~impctl.policies.Policy` for a scenario (or for a controller).
  Every keyword is a policy option (:data:`impctl.policies.POLICY_OPTIONS`) or a parameter the
  scenario's runner declares (``impctl run SCENARIO --help-params``); anything else is refused
  with the valid names (:class:`~impctl.errors.UnknownOptionError`). Values are checked against
  the declarations (:func:`impctl.runners.params.validate`).

Defaults for a sampled loop (:data:`SAMPLED_DEFAULTS`, each applied where the scenario
declares it, each overridable): the region-of-attraction hand-over (``handover="roa"``; the
seed's exact switch is ``handover="seed"``) and a first kick for a slow joint
(``first_kick="slow"``; the seed's exact-rest test is ``first_kick="rest"``). The torque limit
defaults to the URDF's effort limit of the actuated joint, both for the pulses and for the
hand-over's region-of-attraction check.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from impctl.errors import UnknownOptionError
from impctl.policies import POLICY_OPTIONS, Policy, controller_policy

if TYPE_CHECKING:
    from impctl.robot.model import Robot
    from impctl.runners.swingup import SwingUp

__all__ = ["SAMPLED_DEFAULTS", "policy", "scenario_controller"]

#: Scenario parameters :func:`policy` sets for a sampled loop unless they are given (only
#: where the scenario's runner declares them).
SAMPLED_DEFAULTS: dict[str, Any] = {"handover": "roa", "first_kick": "slow"}


def _scenario(scenario: Any) -> Any:
    from impctl.runners.scenario import Scenario, load_scenario

    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def _robot(robot: Robot | str | Path | None, sc: Any) -> Robot:
    from impctl.robot.loading import load_robot
    from impctl.robot.model import Robot

    if isinstance(robot, Robot):
        return robot
    spec = robot if robot is not None else sc.robot
    if spec is None:
        from impctl.errors import ScenarioError

        raise ScenarioError(f"scenario {sc.name!r} names no robot; pass robot=")
    return load_robot(spec)


def scenario_controller(
    scenario: Any, *, robot: Robot | str | Path | None = None, **overrides: Any
) -> SwingUp:
    """The controller of a swing-up scenario (:class:`~impctl.runners.swingup.SwingUp`).

    Args:
        scenario: Scenario name, path or :class:`~impctl.runners.scenario.Scenario`.
        robot: The robot to design on instead of the scenario's: a
            :class:`~impctl.robot.model.Robot`, a bundled name or a URDF path (a planar
            two-link chain in the scenario's coordinates: hanging (−π/2, 0), upright (π/2, 0)).
        **overrides: Scenario parameters (e.g. ``handover="roa"``, ``torque_limit=125``).

    Raises:
        ScenarioError: Not a swing-up scenario, or bad parameters.
    """
    from impctl.runners.swingup import build_swingup

    sc = _scenario(scenario)
    return build_swingup(sc, robot=None if robot is None else _robot(robot, sc), **overrides)


def _declared_names(sc: Any) -> tuple[str, ...]:
    from impctl.runners.params import declaration_for

    decl = declaration_for(sc.runner) or ()
    return tuple(p.name for p in decl)


def policy(
    scenario_or_controller: Any, *, robot: Robot | str | Path | None = None, **options: Any
) -> Policy:
    """A :class:`~impctl.policies.Policy` for a swing-up scenario or for a controller.

    Args:
        scenario_or_controller: A swing-up scenario (name, path or
            :class:`~impctl.runners.scenario.Scenario`); or a ``(robot, controller)`` pair / a
            controller with a ``robot`` attribute (:func:`impctl.policies.controller_policy`).
        robot: For a scenario: design the controller on this robot (see
            :func:`scenario_controller`).
        **options: Policy options (``impulse_gain``, ``torque_limit``, ``impulse_tol``,
            ``impulse_timeout``, ``impulse_end``, ``unwrap_angles``, ``convention``,
            ``control_period``, ``deadbeat_fraction``, ``observer``, ``observer_noise``,
            ``delay``) and, for a scenario, the parameters its
            runner declares (``handover``, ``adapt``, ``alpha_deg`` ...). ``torque_limit``
            (default: the URDF's effort limit of the actuated joint) is also the scenario's
            limit for the region-of-attraction check.

    Raises:
        UnknownOptionError: A keyword that is neither a policy option nor a declared
            parameter of the scenario (the message lists both).
        PolicyError: Bad policy option, or an object that is neither a scenario nor a
            controller.
        ScenarioError: Bad scenario, robot or scenario parameter value.
    """
    from impctl.runners.scenario import Scenario

    obj = scenario_or_controller
    if not (isinstance(obj, (str, Scenario)) or hasattr(obj, "__fspath__")):
        if robot is not None:
            raise UnknownOptionError(
                "robot= applies to a scenario; a (robot, controller) pair carries its robot",
                ("robot",),
                tuple(sorted(POLICY_OPTIONS)),
            )
        return controller_policy(obj, **options)
    sc = _scenario(obj)
    declared = _declared_names(sc)
    unknown = tuple(sorted(k for k in options if k not in POLICY_OPTIONS and k not in declared))
    if unknown:
        valid = tuple(sorted(set(POLICY_OPTIONS) | set(declared)))
        raise UnknownOptionError(
            f"unknown option{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} for "
            f"scenario {sc.name!r}; policy options are: {', '.join(POLICY_OPTIONS)}; scenario "
            f"parameters are: {', '.join(sorted(declared))}",
            unknown,
            valid,
        )
    opts = {k: v for k, v in options.items() if k in POLICY_OPTIONS}
    params = {k: v for k, v in options.items() if k not in POLICY_OPTIONS}
    for key, value in SAMPLED_DEFAULTS.items():
        if key in declared:
            params.setdefault(key, value)
    rob = _robot(robot, sc)
    if "torque_limit" in opts:
        limit = float(np.max(np.asarray(opts["torque_limit"], float)))
    else:
        eff = np.asarray(rob.effort_limit, float)[rob.active_idx]
        limit = float(np.max(eff)) if np.all(eff > 0) else math.inf
    if "torque_limit" in declared:
        params.setdefault("torque_limit", limit)
    built: list[SwingUp] = []

    def factory() -> Any:
        swingup = scenario_controller(sc, robot=rob, **params)
        if not built:
            built.append(swingup)
        return swingup.controller

    # the Policy checks its own options before its first reset builds the controller (the
    # region-of-attraction check of a new robot takes seconds: a bad option is refused first)
    pol = Policy(rob, factory, **opts)
    pol.params = dict(built[0].params)
    return pol
