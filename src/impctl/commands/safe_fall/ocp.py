"""``impctl safe-fall ocp``: the torque-limited OCP baseline against two impulse sets within limits.

Per robot, from the default fall's state at φ̄_A: a tracked request (``--change``, default the
middle of the impulse sets' range) planned by the OCP
(:class:`~impctl.safe_fall.ocp.problem.FallOCP`) and by two impulse sets within the same limits
(:func:`~impctl.safe_fall.limits.within_limits.plan_within_limits`, the torque budget of
``--within-limits``): torque and energy used, and the planning CPU time of each; or, with
``--range``, the change of fall direction reachable within the URDF limits both ways. A range
is computed only when asked for (``--range``) or needed (the default request's middle).
``--floor`` solves the floor contact OCP instead (:mod:`.ocp_floor`).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from impctl._io import check_output_path, write_json
from impctl.commands.safe_fall.common import _change, _load, add_torque_budget
from impctl.commands.safe_fall.validate import _friction
from impctl.errors import UnreachableTargetError

if TYPE_CHECKING:
    from impctl.robot import Robot


def _add_ocp(ss) -> None:
    """``impctl safe-fall ocp``: the OCP baseline's range, torque and time vs the impulse sets."""
    oc = ss.add_parser(
        "ocp",
        help="the torque-limited optimal-control baseline vs two impulse sets within limits",
        description="From the default fall's state at phi_A, compare the optimal-control "
        "baseline (active torques within the URDF effort limits, velocities within the URDF "
        "limits, Crocoddyl's box-FDDP or SciPy's SLSQP) with two impulse sets within the same "
        "limits (implied --within-limits): the reachable change of fall direction, the torque "
        "and energy of a tracked request and the planning time.",
    )
    oc.add_argument("robot", help="bundled robot name or URDF path")
    g = oc.add_mutually_exclusive_group()
    g.add_argument(
        "--change",
        type=_change,
        help="the request to track [deg] (default: the middle of the impulse sets' range); "
        "no range is computed; exit 2 if either planner cannot land it",
    )
    g.add_argument(
        "--range",
        action="store_true",
        help="only the two reachable ranges (no tracked request; the OCP's costs minutes); "
        "with --floor: the floor OCP's two range ends",
    )
    oc.add_argument(
        "--solver",
        choices=("auto", "crocoddyl", "slsqp"),
        default="auto",
        help="OCP solver: Crocoddyl's box-FDDP, SciPy's SLSQP, or auto (Crocoddyl if it is "
        "installed; default)",
    )
    add_torque_budget(oc)
    oc.add_argument(
        "--same-peak-torque",
        action="store_true",
        help="hold the OCP to the impulse sets' peak torque: its torque box is +-c x effort with "
        "c = --torque-factor (default: the OCP within 1 x effort)",
    )
    oc.add_argument(
        "--floor",
        action="store_true",
        help="the floor contact OCP instead (Crocoddyl's contact and friction-cone models, "
        "box-FDDP, within the URDF limits) for --change (or --range), each solution replayed "
        "in MuJoCo open loop and with its feedback, the landing measured at the first "
        "non-foot impact beside the zero-torque fall",
    )
    oc.add_argument(
        "--friction",
        type=_friction,
        default=0.8,
        help="floor friction mu of --floor (default 0.8)",
    )
    oc.add_argument("--state", type=Path, help="initial state file (JSON/TOML: q_deg, v_deg_s)")
    oc.add_argument("--json", type=Path, dest="json_out", help="write the measurements here")
    oc.set_defaults(func=_ocp)


def _timed(f, *args, **kwargs) -> tuple[Any, float]:
    c0 = time.process_time()
    out = f(*args, **kwargs)
    return out, time.process_time() - c0


def _ocp_entry(r) -> dict[str, Any]:
    return {
        "change_deg": r.change_deg,
        "predicted_change_deg": r.predicted_change_deg,
        "impulse_Nms": [float(x) for x in r.impulse_Nms],
        "work_J": r.work_J,
        "max_torque_ratio": r.max_torque_ratio,
        "max_velocity_ratio": r.max_velocity_ratio,
        "iterations": r.iterations,
        "converged": r.success,
        "first_order": r.kkt_residual,
        "message": r.message,
        "wall_s": r.solve_seconds,
    }


#: The largest |reached − requested| change the OCP's tracked request may miss [deg]: the
#: tolerance of the impulse sets' planner (``plan_within_limits(tol_deg=0.5)``), so that both
#: sides of the comparison accept the same landing.
TRACK_TOL_DEG = 0.5


def ocp_comparison(
    robot: Robot,
    q0,
    v0,
    *,
    change: float | None,
    ranges_only: bool,
    solver: str,
    torque_factor: float = 10.0,
    impulse_duration: float = 0.02,
    same_peak_torque: bool = False,
) -> dict[str, Any]:
    """The measurements of ``impctl safe-fall ocp`` (module docstring) as a JSON-able dict.

    ``torque_factor`` c and ``impulse_duration`` Δt set the impulse sets' torque budget
    |I| ≤ c τ̄ Δt (``--torque-factor``, ``--impulse-duration``); the OCP keeps |τ| ≤ τ̄, or
    |τ| ≤ c τ̄ with ``same_peak_torque`` (one peak torque for both).

    A reachable range is computed only when it is needed: both with ``ranges_only``; the
    impulse sets' alone without ``change`` (the default request is its middle); none for a
    ``change``, which each planner tracks directly (the impulse sets' planner computes its
    range only to refuse a request it cannot land).

    With ``ranges_only``, impulse sets that find no first set within the budget give the range
    None (``unreachable``: why) beside the OCP's.

    Raises:
        UnreachableTargetError: The request is outside the impulse sets' range, or the OCP's
            tracked fall misses it by more than :data:`TRACK_TOL_DEG`.
    """
    import numpy as np

    from impctl.safe_fall.limits.within_limits import plan_within_limits, reachable_range_detail
    from impctl.safe_fall.ocp.problem import FallOCP
    from impctl.safe_fall.point_foot.nominal import default_fall_direction
    from impctl.safe_fall.point_foot.online import SafeFallPlanner, wrap_angle

    budget = {"torque_factor": torque_factor, "impulse_duration": impulse_duration}
    c_ocp = torque_factor if same_peak_torque else 1.0
    psi_def, qA, vA = default_fall_direction(robot, q0, v0)
    planner = SafeFallPlanner(robot)
    m: dict[str, Any] = {
        "robot": robot.name,
        "solver": None,
        "dynamics": None,
        "psi_default_deg": math.degrees(psi_def),
        "impulse_sets": {"torque_factor": torque_factor, "impulse_duration_s": impulse_duration},
        "ocp": {"effort_factor": c_ocp},
        "request_deg": None,
    }
    mid = math.nan
    if ranges_only or change is None:
        c0 = time.process_time()
        try:
            rr = reachable_range_detail(
                planner, qA, vA, torque_factor=torque_factor, impulse_duration=impulse_duration
            )
        except UnreachableTargetError as exc:
            if not ranges_only:  # the default request is the middle of this range
                raise
            # no first set within the budget: an empty range, and the OCP's is still measured
            m["impulse_sets"].update(range_deg=None, unreachable=str(exc))
        else:
            m["impulse_sets"]["range_deg"] = [rr.min_change_deg, rr.max_change_deg]
            mid = 0.5 * (rr.min_change_deg + rr.max_change_deg)
        m["impulse_sets"]["range_cpu_s"] = time.process_time() - c0
    if ranges_only:
        ocp = FallOCP(robot, qA, vA, solver=solver, effort_factor=c_ocp)
        (lo, hi), t_range = _timed(ocp.reachable_range)
        m.update(solver=ocp.solver, dynamics=ocp.dynamics or None)
        m["ocp"].update(
            range_deg=[lo.change_deg, hi.change_deg],
            range_cpu_s=t_range,
            min=_ocp_entry(lo),
            max=_ocp_entry(hi),
        )
        return m
    want = mid if change is None else change
    target = wrap_angle(psi_def + math.radians(want))
    wl, t_wl = _timed(plan_within_limits, planner, qA, vA, target, **budget)
    ocp = FallOCP(robot, qA, vA, solver=solver, effort_factor=c_ocp)
    tr, t_tr = _timed(ocp.solve, target_change_deg=want)
    if not abs(tr.change_deg - want) <= TRACK_TOL_DEG:
        raise UnreachableTargetError(
            f"fall direction change {want:.2f} deg: the OCP within the limits lands at "
            f"{tr.change_deg:.2f} deg (accepted miss {TRACK_TOL_DEG:g} deg); ask --range for "
            "its reachable range, or for a --change nearer",
            closest_change=tr.change_deg if math.isfinite(tr.change_deg) else None,
        )
    m.update(solver=ocp.solver, dynamics=ocp.dynamics or None, request_deg=want)
    m["impulse_sets"]["tracked"] = {
        "change_deg": wl.psi_deg - math.degrees(psi_def),
        "first_set_impulse_Nms": [float(x) for x in np.abs(wl.impulse)],
        "limit_ratios": wl.ratios,
        "method": wl.method,
        "cpu_s": t_wl,
    }
    m["ocp"]["tracked"] = {**_ocp_entry(tr), "cpu_s": t_tr}
    return m


def _summary(m: dict[str, Any]) -> str:
    imp, oc = m["impulse_sets"], m["ocp"]
    dyn = f" ({m['dynamics']} dynamics)" if m["dynamics"] else ""
    lines = [
        f"robot {m['robot']}: default fall lands at psi = {m['psi_default_deg']:.2f} deg; "
        f"OCP solver {m['solver']}{dyn}; peak torque: OCP {oc['effort_factor']:g} x effort, "
        f"impulse sets {imp['torque_factor']:g} x effort for {imp['impulse_duration_s']:g} s",
    ]
    if "range_deg" in imp:
        rng = imp["range_deg"]
        reach = "none" if rng is None else f"[{rng[0]:+.2f}, {rng[1]:+.2f}] deg"
        line = (
            f"  reachable change within the limits: two impulse sets {reach} "
            f"({imp['range_cpu_s']:.2f} s CPU)"
        )
        if "range_deg" in oc:
            line += (
                f", OCP [{oc['range_deg'][0]:+.2f}, {oc['range_deg'][1]:+.2f}] deg "
                f"({oc['range_cpu_s']:.2f} s CPU; max |v|/limit "
                f"{oc['min']['max_velocity_ratio']:.3f} / {oc['max']['max_velocity_ratio']:.3f})"
            )
        lines.append(line)
    if m["request_deg"] is not None:
        t, o = imp["tracked"], oc["tracked"]
        lines += [
            f"  request {m['request_deg']:+.2f} deg: impulse sets {t['change_deg']:+.2f} deg, "
            "first set |I| "
            + ", ".join(f"{x:.2f}" for x in t["first_set_impulse_Nms"])
            + f" N·m·s, planned in {t['cpu_s']:.2f} s CPU",
            f"    OCP {o['change_deg']:+.2f} deg, integral |tau| dt "
            + ", ".join(f"{x:.2f}" for x in o["impulse_Nms"])
            + f" N·m·s, positive work {o['work_J']:.1f} J, max |tau|/effort "
            f"{o['max_torque_ratio']:.2f}, max |v|/limit {o['max_velocity_ratio']:.3f}, "
            f"{o['iterations']} iterations ({'converged' if o['converged'] else 'not converged'}"
            f"), solved in {o['cpu_s']:.2f} s CPU",
        ]
    return "\n".join(lines)


def _ocp(args) -> int:
    if args.json_out is not None:
        check_output_path(args.json_out, "--json")
    if args.floor:
        from impctl.commands.safe_fall.ocp_floor import floor_ocp_command

        return floor_ocp_command(args)
    robot, q0, v0 = _load(args)
    m = ocp_comparison(
        robot,
        q0,
        v0,
        change=args.change,
        ranges_only=args.range,
        solver=args.solver,
        torque_factor=args.torque_factor,
        impulse_duration=args.impulse_duration,
        same_peak_torque=args.same_peak_torque,
    )
    print(_summary(m))
    if args.json_out:
        write_json(args.json_out, m)
        print(f"wrote {args.json_out}")
    return 0
