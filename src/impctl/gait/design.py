"""One entry point for gait design by robot family, shared by the CLI and the scenarios."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from impctl.errors import GaitError
from impctl.gait.five_dof import evaluate_gait, interchanged_robot
from impctl.gait.solve import design_one_step, design_two_step
from impctl.gait.swb_gait import swb_gait_step
from impctl.robot.model import Robot

__all__ = ["DesignOptions", "DEFAULTS", "design_for_robot"]

#: The seed's choices: Eq. (7.45) one-step, (7.55) and (7.57) two-step, Sec. 7.3.1.4 SWB.
DEFAULTS: dict[str, dict[str, Any]] = {
    "one_step": dict(beta_deg=45.0, a2=1.2, a3=0.0, C=-0.55, sdot_deg=-100.0),
    "two_step": dict(beta_deg=45.0, a2=1.2, a3=-0.3, a4=-1.5, C=-0.5, cv=1.0, sdot_deg=-100.0),
    "two_step_dissimilar": dict(
        beta_deg=45.0, a2=1.2, a3=-0.3, a4=-0.8, C=-0.55, cv=1.0, sdot_deg=-130.0
    ),
    "swb": dict(beta_deg=22.5, A=0.0, sdot_deg=45.0),
}


@dataclass
class DesignOptions:
    """Overrides of the defaults (None: the seed's choice)."""

    kind: str | None = None
    values: dict[str, float] = field(default_factory=dict)


def _family(robot: Robot) -> str:
    if robot.mimics and robot.nv == 3:
        return "swb"
    if robot.nv == 3:
        return "three_link"
    if robot.nv == 5:
        return "five_dof"
    raise GaitError(
        f"no gait family for {robot.name} ({robot.nv} dof); gaits exist for the SWB "
        "(3 dof, rolling feet) and five-dof point-foot bipeds"
    )


def design_for_robot(robot: Robot, options: DesignOptions | None = None) -> dict[str, Any]:
    """Design (and check) the seed's gait for ``robot``; returns a JSON-able report.

    Raises:
        GaitError: No gait family for the robot, the three-link point-foot biped (Sec. 7.3.2:
            no energy-conserving gait exists), an unknown kind or option.
    """
    opts = options or DesignOptions()
    fam = _family(robot)
    if fam == "three_link":
        raise GaitError(
            f"{robot.name}: a point-foot three-link biped has no energy-conserving gait "
            "(Sec. 7.3.2; run scenario biped3_no_gait for the evidence)"
        )
    if fam == "swb":
        kind = opts.kind or "swb"
        if kind != "swb":
            raise GaitError(f"{robot.name} takes only --kind swb (Eqs. 7.26-7.27), got {kind!r}")
    else:
        kind = opts.kind or ("two_step" if "dissimilar" in robot.name else "one_step")
        if kind not in ("one_step", "two_step"):
            raise GaitError(f"unknown gait kind {kind!r}; valid kinds are: one_step, two_step")
    key = "two_step_dissimilar" if kind == "two_step" and "dissimilar" in robot.name else kind
    vals = dict(DEFAULTS[key])
    for k, v in opts.values.items():
        if k not in vals:
            raise GaitError(
                f"option {k!r} does not apply to a {kind} gait; "
                f"options are: {', '.join(sorted(vals))}"
            )
        vals[k] = float(v)
    beta = math.radians(vals["beta_deg"])
    sdot = math.radians(vals["sdot_deg"])
    if fam == "swb":
        m, cond = swb_gait_step(robot, vals["A"], sdot, beta)
        return {
            "robot": robot.name,
            "kind": kind,
            "inputs": vals,
            "parameters": {
                "beta": beta,
                "A": vals["A"],
                "a1": -1.0,
                "B": 2 * math.pi / beta,
                "a2": 0.0,
                "C": -beta,
                "D": math.pi / beta,
            },
            "residuals": cond.as_dict(),
            "work_J": m.work_joint.tolist(),
            "work_abs_J": m.work_abs,
        }
    if kind == "one_step":
        design = design_one_step(robot, beta, vals["a2"], vals["a3"], vals["C"])
    else:
        robot2 = (
            interchanged_robot(robot)
            if robot.sidecar.tables.get("gait", {}).get("interchange")
            else robot
        )
        design = design_two_step(
            robot, robot2, beta, vals["a2"], vals["a3"], vals["a4"], vals["C"], vals["cv"]
        )
    ev = evaluate_gait(design, sdot)
    params = {k: float(v) for k, v in design.parameters().items()}
    out: dict[str, Any] = {
        "robot": robot.name,
        "kind": kind,
        "inputs": vals,
        "parameters": params,
        "residuals": [s.conditions.as_dict() for s in ev.steps],
        "metrics": ev.metrics(),
    }
    out.update({k: params[k] for k in ("a5", "G", "A", "E")})
    if "beta_hat" in params:
        out["beta_hat"] = params["beta_hat"]
        out["beta_hat_over_pi"] = params["beta_hat"] / math.pi
    return out
