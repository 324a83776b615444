"""The stated set-ups of Chapter 4 ROA maps and their scenario glue."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from impctl.errors import RoaMapError
from impctl.roa.maps import seed_origin

__all__ = [
    "spec_from_scenario",
    "MapSetup",
    "MAP_SETUPS",
    "map_setup",
]

FloatArray = NDArray[np.float64]


# ----------------------------------------------------------------------------- set-ups
def spec_from_scenario(name_or_path: str, **overrides: Any) -> dict[str, Any]:
    """The picklable case ``spec`` of a Chapter 4 scenario (``roa_*``): robot, params, t_end.

    Raises:
        RoaMapError: The scenario's runner is not :func:`~impctl.runners.roa.run_roa`.
    """
    from impctl.runners.scenario import load_scenario

    sc = load_scenario(name_or_path)
    if not str(sc.runner).endswith(":run_roa"):
        raise RoaMapError(
            f"scenario {sc.name!r} is not a region-of-attraction case (runner {sc.runner}); "
            "use a roa_* scenario"
        )
    from impctl.runners.params import ParamValues
    from impctl.runners.roa import SCENARIO_PARAMS

    p = dict(sc.params)
    pv = ParamValues(p, SCENARIO_PARAMS["run_roa"])
    robot = str(pv.text("robot") if pv.given("robot") else sc.robot)
    if "q_eq" not in p:  # Sec. 4.5 stabilisers: the equilibrium is the seed's origin
        p["q_eq"] = (seed_origin(robot) + 0.0).tolist()
    spec: dict[str, Any] = {
        "robot": robot,
        "params": p,
        "t_end": pv.number("t_end"),
        "divergence_level": pv.number("divergence_level"),
        "stabilized_V_tol": pv.number("stabilized_V_tol"),
        "scenario": sc.name,
    }
    if "search" in p:
        spec["search"] = dict(p["search"])
    spec.update(overrides)
    return spec


@dataclass(frozen=True)
class MapSetup:
    """The stated box and slice of a ROA map (offsets from the equilibrium (q_eq, 0)).

    Attributes:
        scenario: The ``roa_*`` scenario giving robot, stabiliser and Ω.
        half_width: Half-widths of the Monte-Carlo box in x = (q, q̇) about (q_eq, 0).
        slice_axes: The two varied components of the slice (2, 3: the velocity plane of Fig. 4.4).
        slice_half_width: Half-widths of the slice's two ranges about the base state.
        slice_base: "initial" (the scenario's (q0, v0)) or "equilibrium".
        labels: Axis labels of the slice.
    """

    scenario: str
    half_width: tuple[float, ...]
    slice_axes: tuple[int, int] = (2, 3)
    slice_half_width: tuple[float, float] = (3.0, 3.0)
    slice_base: str = "initial"
    labels: tuple[str, str] = ("dθ1/dt [rad/s]", "dθ2/dt [rad/s]")

    def box(self, spec: Mapping[str, Any]) -> tuple[FloatArray, FloatArray]:
        """(lo, hi) of the Monte-Carlo box."""
        q_eq = np.asarray(spec["params"]["q_eq"], float)
        c = np.concatenate([q_eq, np.zeros(q_eq.size)])
        hw = np.asarray(self.half_width, float)
        return c - hw, c + hw

    def base(self, spec: Mapping[str, Any]) -> FloatArray:
        """The fixed state of the slice."""
        p = spec["params"]
        if self.slice_base == "equilibrium":
            return np.concatenate([np.asarray(p["q_eq"], float), np.zeros(len(p["q_eq"]))])
        return np.concatenate([np.asarray(p["q0"], float), np.asarray(p["v0"], float)])

    def ranges(self, spec: Mapping[str, Any]) -> tuple[tuple[float, float], tuple[float, float]]:
        """The slice's two ranges."""
        xb = self.base(spec)
        i, j = self.slice_axes
        a, b = self.slice_half_width
        return (xb[i] - a, xb[i] + a), (xb[j] - b, xb[j] + b)


#: impctl's stated boxes (the seed states none): ±0.2 rad in each angle and ±1 rad/s (Pendubot)
#: or ±0.25 rad and ±1.5 rad/s (Acrobot) about the upright equilibrium; slices in the velocity
#: plane at the scenario's initial configuration, like Fig. 4.4.
MAP_SETUPS: dict[str, MapSetup] = {
    "roa_pendubot_1": MapSetup("roa_pendubot_1", (0.2, 0.2, 1.0, 1.0), slice_half_width=(2.0, 2.0)),
    "roa_acrobot_1": MapSetup("roa_acrobot_1", (0.25, 0.25, 1.5, 1.5), slice_half_width=(3.0, 3.0)),
}


def map_setup(name: str, spec: Mapping[str, Any]) -> MapSetup:
    """The stated set-up of ``name``, or a default: ±0.2 in each q, ±1 in each q̇."""
    if name in MAP_SETUPS:
        return MAP_SETUPS[name]
    nv = len(spec["params"]["q_eq"])
    return MapSetup(
        name,
        (0.2,) * nv + (1.0,) * nv,
        slice_axes=(nv, nv + 1) if nv >= 2 else (0, 1),
        slice_half_width=(2.0, 2.0),
        labels=("x_a", "x_b"),
    )
