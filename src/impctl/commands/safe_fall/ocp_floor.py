"""``impctl safe-fall ocp ROBOT --floor``: the floor contact OCP for a request, replayed in MuJoCo.

The contact OCP of :mod:`impctl.safe_fall.ocp.floor_ocp` (Crocoddyl's contact and friction-cone
models, box-FDDP) on the floor planner's contact model (every body pushes, ``--friction`` μ),
from the detection state: a requested change ``--change`` of the landing direction from the lean
direction at detection, or with ``--range`` both ends of the reachable range. Every solution is
replayed in MuJoCo open loop and with the solution's own Riccati feedback, and the landing is
measured as the floor planner measures it (:mod:`impctl.safe_fall.floor.landing`: at the first
impact of a non-foot body), each beside the zero-torque fall.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from impctl._io import write_json
from impctl._optional import require
from impctl._output_batch import write_outputs
from impctl.errors import ContactEngineMissingError, OcpSolverError

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    from impctl.robot import Robot

    FloatArray = NDArray[np.float64]

__all__ = ["floor_ocp_command", "floor_ocp_record"]

#: Time step of the floor planner's contact model [s] (``safe-fall floor``'s).
PLAN_TIMESTEP = 1e-3

#: The landing measures printed and written beside the zero-torque fall's.
MEASURES = (
    "com_azimuth_deg",
    "point_azimuth_deg",
    "t_impact",
    "body",
    "normal_speed",
    "peak_force",
    "psi_E_deg",
)

SEED_NOTE = (
    "psi_E_deg: the seed's number, psi at phi_E (Eq. 5.4) on the way down, not the landing; "
    "null where the replay does not reach phi_E"
)


def _refuse_point_foot_options(args: Any) -> None:
    """The point-foot comparison's options that have no meaning on the floor: one line."""
    if args.solver == "slsqp":
        raise OcpSolverError(
            "--floor: the floor contact OCP is Crocoddyl's box-FDDP only (drop --solver slsqp)"
        )
    if args.same_peak_torque:
        raise OcpSolverError(
            "--floor: the floor contact OCP holds the torques to 1 x effort; --same-peak-torque "
            "belongs to the point-foot comparison with the impulse sets"
        )
    if args.change is None and not args.range:
        raise OcpSolverError("--floor needs a request: --change C [deg], or --range")


def _solve_entry(ocp: Any, r: Any) -> dict[str, Any]:
    out = r.to_dict()
    out["within_limits"] = ocp.within_limits(r)
    out["feedback_within_limits"] = ocp.within_limits(r, feedback=True)
    fb = out["feedback"]["landing"] if out["feedback"] is not None else {}
    default = ocp.default.to_dict()
    out["beside_default"] = {  # each landing measure: open loop, with the feedback, zero torque
        k: {"open_loop": out["landing"][k], "feedback": fb.get(k), "zero_torque": default[k]}
        for k in MEASURES
    }
    return out


def floor_ocp_record(
    robot: Robot, q0: FloatArray, v0: FloatArray, *, friction: float, change: float | None,
    ranges: bool,
) -> dict[str, Any]:  # fmt: skip
    """The measurements of ``safe-fall ocp --floor`` (module docstring) as a JSON-able dict.

    A range is computed only with ``ranges``; a ``change`` is solved directly, never refused
    for lying outside a range.

    Raises:
        OcpSolverMissingError: Crocoddyl is not installed.
        CrocoddylMismatchError: Crocoddyl's compiled dynamics are not Pinocchio's (the guard).
        ContactModelError: The robot cannot stand on the floor (e.g. no collision geometry).
        OcpSolverError: The robot cannot be posed as a floor OCP.
    """
    from impctl.safe_fall.floor.mujoco_model import build_contact_model
    from impctl.safe_fall.ocp.common import import_crocoddyl
    from impctl.safe_fall.ocp.floor_ocp import FloorOCP

    cm = build_contact_model(robot, friction, every_body_pushes=True, timestep=PLAN_TIMESTEP)
    import_crocoddyl()
    ocp = FloorOCP(cm, q0, v0)
    rec: dict[str, Any] = {
        "robot": robot.name,
        "friction": friction,
        "lean_direction_deg": ocp.psi_ref,
        "nodes": ocp.N,
        "node_dt_s": ocp.node_dt,
        "default_phases": [list(p) for p in ocp.fm.phases()],
        "dynamics_check": {
            "aba_error": ocp.dynamics_check.aba_error,
            "contact_error": ocp.dynamics_check.contact_error,
        },
        "default": ocp.default.to_dict(),
        "default_change_deg": ocp._change(ocp.default),
        "seed_psi_E_note": SEED_NOTE,
        "request_deg": change,
    }
    if change is not None:
        rec["tracked"] = _solve_entry(ocp, ocp.solve(target_change_deg=change))
    if ranges:
        ends = [ocp.solve(direction=d) for d in (-1, +1)]
        rec["range"] = {"min": _solve_entry(ocp, ends[0]), "max": _solve_entry(ocp, ends[1])}
    return rec


def _landing_line(label: str, change: float, land: dict[str, Any]) -> str:
    if not land["landed"]:
        return f"    {label}: does not land within the horizon"
    psi = land["psi_E_deg"]
    seed = "n/a" if psi is None else f"{psi:+.2f} deg"
    return (
        f"    {label}: change {change:+.2f} deg; CoM azimuth {land['com_azimuth_deg']:+.2f} deg, "
        f"impact point {land['point_azimuth_deg']:+.2f} deg; {land['body']} at "
        f"{land['t_impact']:.3f} s, {land['normal_speed']:.2f} m/s, peak {land['peak_force']:.0f} "
        f"N; seed's psi(phi_E) {seed}"
    )


def _solve_lines(name: str, s: dict[str, Any]) -> list[str]:
    ok = "within the limits" if s["within_limits"] else "LIMITS BROKEN"
    fb_ok = "within the limits" if s["feedback_within_limits"] else "LIMITS BROKEN"
    fb = s["feedback"]
    lines = [
        f"  {name} (request {s['request_deg']:+.2f} deg): OCP predicts "
        f"{s['predicted_change_deg']:+.2f} deg; {s['iterations']} iterations "
        f"({'converged' if s['converged'] else 'not converged'}), {s['solve_seconds']:.1f} s; "
        f"max |tau|/effort {s['max_torque_ratio']:.2f}",
        _landing_line(
            f"MuJoCo open loop ({ok}, max |v|/limit {s['max_velocity_ratio']:.2f})",
            s["change_deg"],
            s["landing"],
        ),
    ]
    if fb is not None:
        lines.append(
            _landing_line(
                f"MuJoCo with the feedback ({fb_ok}, max |v|/limit {fb['max_velocity_ratio']:.2f})",
                fb["change_deg"],
                fb["landing"],
            )
        )
    return lines


def floor_summary(rec: dict[str, Any]) -> str:
    """The printed summary of :func:`floor_ocp_record`."""
    chk = rec["dynamics_check"]
    contact = (
        f"{chk['contact_error']:.0e}"
        if math.isfinite(chk["contact_error"])
        else "not checked (no well-conditioned contact state)"
    )
    lines = [
        f"robot {rec['robot']} on the floor, mu = {rec['friction']:g}: lean direction at "
        f"detection {rec['lean_direction_deg']:+.2f} deg; {rec['nodes']} nodes of "
        f"{1e3 * rec['node_dt_s']:.1f} ms; the guard: Crocoddyl vs pin.aba "
        f"{chk['aba_error']:.0e}, contact vs KKT {contact}",
        _landing_line("zero-torque fall", rec["default_change_deg"], rec["default"]),
    ]
    if "tracked" in rec:
        lines += _solve_lines("tracked", rec["tracked"])
    if "range" in rec:
        lines += _solve_lines("range end -", rec["range"]["min"])
        lines += _solve_lines("range end +", rec["range"]["max"])
    return "\n".join(lines)


def floor_ocp_command(args: Any) -> int:
    """``safe-fall ocp --floor`` (module docstring); the outputs are checked by the caller."""
    _refuse_point_foot_options(args)
    require("mujoco", "safe-fall ocp --floor", error=ContactEngineMissingError)
    from impctl.commands.safe_fall.common import _load

    robot, q0, v0 = _load(args)
    rec = floor_ocp_record(
        robot, q0, v0, friction=args.friction, change=args.change, ranges=args.range
    )
    print(floor_summary(rec))
    written = write_outputs(
        [(args.json_out, lambda p: write_json(p, rec, "--json"), "--json")]
    )  # fmt: skip
    for path in written:
        print(f"wrote {path}")
    return 0
