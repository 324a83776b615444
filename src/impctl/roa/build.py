"""A Chapter 4 stabiliser and its state constraints from a parameter table."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from impctl.errors import ScenarioError
from impctl.roa.supervisor import StateConstraint

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "build_stabilizer",
    "build_constraints",
    "STABILIZERS",
    "DEFAULT_STABILIZER",
    "DEFAULT_KICK_BACK",
]

#: The stabilisers of Secs. 4.3-4.5 a parameter table may name.
STABILIZERS = ("pole_placement", "controlled_lagrangian", "ida_pbc")
#: The stabiliser of a table that names none (the scenario runner declares this default).
DEFAULT_STABILIZER = "pole_placement"
#: Whether a constraint kicks the state back when its entry does not say (Eq. 4.31).
DEFAULT_KICK_BACK = True


def build_stabilizer(robot: Robot, params: Mapping[str, Any]) -> Any:
    """The stabiliser named by ``params["stabilizer"]`` (see the module docstring).

    Raises:
        ScenarioError: Unknown stabiliser name or missing parameter.
    """
    kind = params.get("stabilizer", DEFAULT_STABILIZER)
    if kind == "pole_placement":
        from impctl.roa.lyapunov_linear import LinearLyapunovStabilizer

        try:
            return LinearLyapunovStabilizer(robot, params["q_eq"], params["poles"])
        except KeyError as exc:
            raise ScenarioError(f"pole_placement needs params {exc.args[0]!r}") from exc
    if kind == "controlled_lagrangian":
        from impctl.roa.controlled_lagrangian import (
            CartSlopeControlledLagrangian,
            CartSlopeParameters,
        )

        return CartSlopeControlledLagrangian(robot, CartSlopeParameters(**params.get("gains", {})))
    if kind == "ida_pbc":
        from impctl.roa.ida_pbc import BallBeamIdaPbc, BallBeamParameters

        return BallBeamIdaPbc(robot, BallBeamParameters(**params.get("gains", {})))
    raise ScenarioError(f"unknown stabilizer {kind!r}; valid: {', '.join(STABILIZERS)}")


_ConstraintFn = Callable[[NDArray[np.float64], NDArray[np.float64]], float]


def _abs_coordinate_h(i: int, bound: float) -> _ConstraintFn:
    """h(q, q̇) = |q_i| − bound."""
    return lambda q, v: abs(float(q[i])) - bound


def _abs_coordinate_hdot(i: int) -> _ConstraintFn:
    """ḣ(q, q̇) = sign(q_i) q̇_i of :func:`_abs_coordinate_h`."""
    return lambda q, v: math.copysign(1.0, float(q[i])) * float(v[i])


def build_constraints(robot: Robot, params: Mapping[str, Any]) -> list[StateConstraint]:
    """|q[coordinate]| − bound ≤ 0 constraints from ``params["constraints"]`` (Eq. 4.31).

    Each entry: ``{name, coordinate, bound, kick_back}`` with ``coordinate`` a joint name of
    the robot and ``bound`` in rad or m.

    Raises:
        ScenarioError: Unknown coordinate.
    """
    out = []
    for spec in params.get("constraints", []):
        coord = spec["coordinate"]
        if coord not in robot.coordinate_names:
            raise ScenarioError(
                f"constraint coordinate {coord!r} unknown; coordinates are: "
                + ", ".join(robot.coordinate_names)
            )
        i = robot.coordinate_names.index(coord)
        bound = float(spec["bound"])
        out.append(
            StateConstraint(
                str(spec.get("name", coord)),
                _abs_coordinate_h(i, bound),
                hdot=_abs_coordinate_hdot(i),
                kick_back=bool(spec.get("kick_back", DEFAULT_KICK_BACK)),
            )
        )
    return out
