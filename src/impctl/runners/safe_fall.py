"""Scenario runner for the safe-fall simulation of Sec. 5.5 (``scenarios/safe_fall_*.toml``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from impctl.robot.loading import load_robot
from impctl.runners.params import ParamValues
from impctl.runners.scenario import RunResult, Scenario
from impctl.safe_fall.run import run_safe_fall

__all__ = ["run_safe_fall_scenario"]


def _round(x: float | None) -> float | None:
    return None if x is None else round(x, 2)


def run_safe_fall_scenario(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """The three falls of Sec. 5.5 from ``q0``/``v0`` (radians, URDF order)."""
    p = ParamValues(params, SCENARIO_PARAMS["run_safe_fall_scenario"])
    robot = load_robot(scenario.robot or str(p.text("robot")))
    q0 = np.asarray(params["q0"], float)
    v0 = np.asarray(params["v0"], float)
    samples = tuple(int(x) for x in p.value("samples"))
    run = run_safe_fall(
        robot,
        q0,
        v0,
        change_deg=float(params["change_deg"]),
        refine=p.flag("refine"),
        realisation=str(p.text("realisation")),
        samples=samples,  # type: ignore[arg-type]
    )
    m = dict(run.metrics)
    m["abs_error_deg"] = abs(m["error_deg"])
    m["first_set_exceeds_limits"] = (
        bool(m["impulses"][0]["exceeds_velocity_limits"]) if m["impulses"] else False
    )
    m["baseline_abs_change_deg"] = abs(m["baseline_change_deg"])
    lo = m.get("library_only_change_deg")
    m["library_only_error_deg"] = None if lo is None else lo - m["desired_change_deg"]

    def plot(path):
        from impctl.safe_fall.point_foot.figures import plot_safe_fall

        plot_safe_fall(run, path)

    def animate(path):
        from impctl.runners.safe_fall_animation import animate_safe_fall

        animate_safe_fall(run, path)

    notes = [
        "Figure 5.1 is missing from the seed: humanoid7's geometry is impctl's reconstruction "
        "(README).",
        f"library alone, no correction ({m['library_size']} states, impctl's tangent-plane "
        f"look-up in the invariants (q, u_p), narrowed sampling box): change "
        f"{lo if lo is None else round(lo, 2)} deg; the seed's Step B.1-B.2 (nearest state by "
        f"Eq. 5.15, Eq. 5.16): {_round(m.get('seed_metric_change_deg'))} deg; nearest state "
        f"in the invariant metric: {_round(m.get('nearest_invariant_change_deg'))} deg; with "
        f"impctl's shooting correction: {m['change_deg']:.3f} deg.",
    ]
    return RunResult(metrics=m, plot=plot, animate=animate, notes=notes)


# ------------------------------------------------------------------ declared [params]
def _declared() -> dict[str, tuple[Any, ...]]:
    from impctl.runners.params import Param, q0_param, v0_param

    return {
        "run_safe_fall_scenario": (
            Param("robot", "str", default="humanoid7", doc="robot (when the file names none)"),
            q0_param(required=True, doc="initial configuration [rad], URDF order (Eq. 5.18)"),
            v0_param(required=True, doc="initial velocity [rad/s], URDF order (Eq. 5.18)"),
            Param(
                "change_deg",
                "float",
                unit="deg",
                lo=-180.0,
                hi=180.0,
                required=True,
                doc="desired change of the fall direction (Sec. 5.5)",
            ),
            Param(
                "samples",
                "ints",
                length=2,
                lo=1,
                hi=4096,
                default=[128, 16],
                doc="library size: floor states × braking velocities (integers)",
            ),
            Param("refine", "bool", default=True, doc="impctl's shooting correction"),
            Param(
                "realisation",
                "str",
                choices=("ideal", "high-gain"),
                default="ideal",
                doc="impulses as ideal jumps or high-gain torques",
            ),
        ),
    }


#: Declared ``[params]`` of the runners of this module (see :mod:`impctl.runners.params`).
SCENARIO_PARAMS = _declared()
