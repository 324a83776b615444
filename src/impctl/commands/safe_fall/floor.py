"""``impctl safe-fall floor plan|run|validate``: the safe fall planned in the contact engine.

The point-foot commands (``plan``, ``run``) reproduce Chapter 5 on its model; these plan on a
floor where every body pushes (MuJoCo) and measure where the robot lands: the landing direction
at the first impact of a non-foot body (:mod:`impctl.safe_fall.floor.landing`).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from impctl._cli_types import add_rng_seed, bounded_int
from impctl._io import check_output_path, write_json
from impctl._optional import require
from impctl._output_batch import write_outputs
from impctl.commands.safe_fall.common import _change
from impctl.commands.safe_fall.validate import _friction
from impctl.errors import ContactEngineMissingError

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = ["_add_floor"]

#: Time step of the floor planner's contact model [s] (the robustness check halves it).
PLAN_TIMESTEP = 1e-3


def _add_floor(ss: Any) -> None:
    """Add ``safe-fall floor`` with ``plan``, ``run`` and ``validate``."""
    fl = ss.add_parser(
        "floor",
        help="plan the fall on a floor in MuJoCo and measure where the robot lands",
        description="The safe fall planned in the contact engine: every body pushes on a "
        "frictional floor, the fall direction is measured at the first impact of a non-foot "
        "body (the COM's azimuth from the initial pivot), torque-knot profiles within the "
        "URDF's effort, velocity and position limits are searched by a CEM over "
        "mujoco.rollout.",
    )
    fs = fl.add_subparsers(dest="floor_command", metavar="SUBCOMMAND", parser_class=type(fl))
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("robot", help="bundled robot name or URDF path")
    common.add_argument(
        "--friction", type=_friction, default=0.8, help="floor friction mu (default 0.8)"
    )
    common.add_argument("--state", type=Path, help="detection state file (JSON/TOML)")
    common.add_argument("--json", type=Path, dest="json_out", help="write the measures here")
    pl = fs.add_parser(
        "plan",
        parents=[common],
        help="build a floor library from contact-engine rollouts and write it to LIB",
        description="Sample detection states around the initial state, find by CEM the "
        "profiles that turn the landing furthest to each side within the limits, tabulate "
        "the scaled family; writes LIB (.npz, verified on reading) and prints the measured "
        "range of changes.",
    )
    pl.add_argument("--out", type=Path, required=True, help="library file to write (.npz)")
    pl.add_argument(
        "--states", type=bounded_int(1, 10_000), default=12, help="detection states (default 12)"
    )
    pl.add_argument("--knots", type=bounded_int(2, 32), default=4, help="knots per joint")
    pl.add_argument(
        "--population",
        type=bounded_int(4, 4096),
        default=32,
        help="CEM profiles per iteration (default 32)",
    )
    pl.add_argument(
        "--iterations",
        type=bounded_int(1, 1000),
        default=6,
        help="CEM iterations per extreme (default 6)",
    )
    add_rng_seed(pl, type=int, help="seed of the sampled states and the CEM (default 0)")
    pl.set_defaults(func=_plan)
    rn = fs.add_parser(
        "run",
        parents=[common],
        help="plan one fall on the floor (CEM, or a look-up in --library) and simulate it",
        description="Plan a fall for a change of the landing direction from the lean "
        "direction at detection (Eq. 5.4): a CEM for this state, or with --library the "
        "look-up (and a short refinement unless --no-refine), which refuses a change outside "
        "what the floor promises from this state and prints the promised intervals. Prints "
        "the landing of the "
        "planned and the default fall; --json writes the measures, --plot a top view of "
        "both landings, --animate the MuJoCo fall.",
    )
    rn.add_argument("--change", type=_change, required=True, help="requested change [deg]")
    rn.add_argument("--library", type=Path, help="floor library from 'safe-fall floor plan'")
    rn.add_argument("--no-refine", action="store_true", help="the library's answer only")
    _add_selection(rn)
    rn.add_argument(
        "--no-promise",
        action="store_true",
        help="the old look-up: plan any change some library state serves, the nearest such "
        "state (default: refuse a change outside what the floor promises from this state)",
    )
    rn.add_argument(
        "--budget",
        type=bounded_int(32, 100_000),
        default=480,
        help="CEM rollouts without --library (default 480)",
    )
    rn.add_argument("--plot", type=Path, help="write a top view of the landings (PNG)")
    rn.add_argument("--animate", type=Path, help="write the MuJoCo fall, impact marked (HTML)")
    add_rng_seed(rn, type=int, help="seed of the CEM (default 0)")
    rn.set_defaults(func=_run)
    va = fs.add_parser(
        "validate",
        parents=[common],
        help="held-out falls of a floor library under contact-model variants",
        description="Sample held-out detection states, request a change from each state's "
        "promise (and, the old measure, one in the library's whole range, counting the share "
        "the promise refuses), and re-simulate each plan nominally and under the cone, step, "
        "solref, "
        "solimp, friction and state-noise variants; prints the shares within 1 deg / 3 deg.",
    )
    va.add_argument("--library", type=Path, required=True, help="floor library")
    va.add_argument("--falls", type=bounded_int(1, 100_000), default=20, help="held-out falls")
    va.add_argument("--no-refine", action="store_true", help="the library's answer only")
    _add_selection(va)
    add_rng_seed(va, type=int, default=1000, help="seed of the held-out falls (default 1000)")
    va.set_defaults(func=_validate)


def _add_selection(p: Any) -> None:
    p.add_argument(
        "--selection",
        choices=("robust", "nominal"),
        default="robust",
        help="the refinement: robust (the best of several refined answers over seeded "
        "contact-model draws, a CEM from the actual state if none lands within 1 deg; "
        "default) or nominal (the old: one answer refined on the nominal model)",
    )


def _model(args: Any):
    require("mujoco", f"safe-fall floor {args.floor_command}", error=ContactEngineMissingError)
    from impctl.commands.safe_fall.common import _load
    from impctl.safe_fall.floor.mujoco_model import build_contact_model

    robot, q0, v0 = _load(args)
    cm = build_contact_model(robot, args.friction, every_body_pushes=True, timestep=PLAN_TIMESTEP)
    return robot, cm, q0, v0


def _outputs_checked(args: Any, *flags: str) -> None:
    """Every output path given passes the output-path rule before any work is done."""
    for flag in flags:
        path = getattr(args, {"--json": "json_out"}.get(flag, flag.lstrip("-")), None)
        if path is not None:
            check_output_path(path, flag)


def _plan(args: Any) -> int:
    _outputs_checked(args, "--out", "--json")
    robot, cm, q0, v0 = _model(args)
    from impctl.safe_fall.floor.floor_library import build_floor_library, write_floor_library

    t0 = time.perf_counter()
    lib = build_floor_library(
        cm,
        q0,
        v0,
        states=args.states,
        knots=args.knots,
        population=args.population,
        iterations=args.iterations,
        rng_seed=args.rng_seed,
    )
    wall = time.perf_counter() - t0
    lo, hi = lib.range_deg
    record = {"robot": robot.name, "range_deg": [lo, hi], "wall_s": wall, **lib.meta}
    write_outputs(  # all or nothing
        [
            (args.out, lambda p: write_floor_library(p, lib), "--out"),
            (args.json_out, lambda p: write_json(p, record, "--json"), "--json"),
        ]
    )
    shown = ", ".join(f"[{a:.2f}, {b:.2f}]" for a, b in lib.promised(q0, v0)) or "nothing"
    print(
        f"{robot.name}: floor library of {args.states} states, {lib.meta['rollouts']} "
        f"rollouts in {wall:.1f} s; measured range [{lo:.2f}, {hi:.2f}] deg, promised from "
        f"the initial state {shown} deg; wrote {args.out}"
    )
    return 0


def _check_fits(lib: Any, robot: Robot, nq: int, nv: int) -> Any:
    """Refuse a floor library built for another robot (its name or its state's size).

    Returns:
        The library, told which coordinate is the robot's heading α if its file predates that
        record (the look-up's distance leaves α aside: a level floor does not see it).

    Raises:
        LibraryError: The library's robot or state dimensions are not this robot's.
    """
    from impctl.errors import LibraryError
    from impctl.safe_fall.floor.floor_library import FloorLibrary

    built, robot_name = lib.meta.get("robot"), robot.name
    q, v = lib.arrays["q"], lib.arrays["v"]
    if built != robot_name or q.shape[1] != nq or v.shape[1] != nv:
        raise LibraryError(
            f"the floor library was built for {built!r} (states of {q.shape[1]} + {v.shape[1]}), "
            f"not for {robot_name!r} ({nq} + {nv}): build one with 'safe-fall floor plan "
            f"{robot_name}'"
        )
    if "heading_index" not in lib.meta:
        return FloorLibrary(lib.arrays, {**lib.meta, "heading_index": int(robot.passive_idx[0])})
    return lib


def _run(args: Any) -> int:
    _outputs_checked(args, "--json", "--plot", "--animate")
    robot, cm, q0, v0 = _model(args)
    from impctl.safe_fall.floor.cem import cem_search
    from impctl.safe_fall.floor.floor_library import read_floor_library
    from impctl.safe_fall.floor.profiles import FloorRollouts

    phi_E = math.radians(float(robot.sidecar.tables.get("safe_fall", {}).get("phi_E_deg", 90.0)))
    fr = FloorRollouts(cm, q0, v0)
    info: dict[str, Any] = {
        "robot": robot.name,
        "friction": args.friction,
        "change_deg": args.change,
    }
    t0 = time.perf_counter()
    if args.library is not None:
        lib = read_floor_library(args.library)
        lib = _check_fits(lib, robot, len(q0), len(v0))
        fr = FloorRollouts(cm, q0, v0, knots=int(lib.arrays["u_plus"].shape[2]))
        dec = lib.decide(q0, v0, args.change, promise=not args.no_promise)
        info.update(
            planner="library",
            decide_s=dec.decide_s,
            library_state=dec.index,
            scale=dec.scale,
            promised_deg=lib.promised(q0, v0),
            margin_deg=dec.margin_deg,
        )
        if not args.no_refine:
            t1 = time.perf_counter()
            if args.selection == "robust":
                from impctl.safe_fall.floor.robustness import ensemble_draws

                dec, _, n = lib.robust_refine(fr, dec, args.change, ensemble_draws(cm))
            else:
                dec, _, n = lib.refine(fr, dec, args.change)
            info.update(refine_s=time.perf_counter() - t1, refine_rollouts=n)
        knots, brake = dec.knots, 1.0
    else:
        target = fr.psi_reference + math.radians(args.change)
        iters = max(1, args.budget // 48)
        res = cem_search(
            fr,
            ("direction", target),
            iterations=iters,
            rng_seed=args.rng_seed,
            sigma=0.3,
            tolerance=math.radians(0.1),
        )
        info.update(planner="cem", rollouts=res.rollouts, feasible=res.feasible)
        knots, brake = res.knots, 1.0
    info["plan_s"] = time.perf_counter() - t0
    planned = fr.landing(knots, phi_E, brake)
    default = fr.landing(None, phi_E)
    target_deg = math.degrees(fr.psi_reference) + args.change
    from impctl.angles import wrap_angle

    err = math.degrees(float(wrap_angle(math.radians(planned.com_azimuth_deg - target_deg))))
    info.update(
        lean_direction_deg=math.degrees(fr.psi_reference),
        target_deg=target_deg,
        error_deg=err,
        knots=knots.tolist(),
        brake_level=brake,
        torque_scale=fr.torque_scale.tolist(),
        profile_s=fr.duration,
        planned=planned.to_dict(),
        default=default.to_dict(),
        seed_psi_E_note="psi_E_deg: the seed's psi at phi_E (Eq. 5.4), not the landing",
    )
    print(
        f"{robot.name}: landing {planned.com_azimuth_deg:+.2f} deg (request "
        f"{target_deg:+.2f}, error {err:+.2f}) on {planned.body} at {planned.t_impact:.3f} s, "
        f"{planned.normal_speed:.2f} m/s, peak {planned.peak_force:.0f} N; default fall "
        f"{default.com_azimuth_deg:+.2f} deg on {default.body} at {default.t_impact:.3f} s, "
        f"{default.normal_speed:.2f} m/s, peak {default.peak_force:.0f} N"
    )
    from impctl.runners.floor_figure import animate_floor_fall, landing_figure

    written = write_outputs(  # all or nothing
        [
            (args.json_out, lambda p: write_json(p, info, "--json"), "--json"),
            (args.plot, lambda p: landing_figure(fr, knots, planned, default, p, brake=brake),
             "--plot"),
            (args.animate,
             lambda p: animate_floor_fall(fr, knots, planned, default, p, brake=brake),
             "--animate"),
        ]
    )  # fmt: skip
    for path in written:
        print(f"wrote {path}")
    return 0


def _validate(args: Any) -> int:
    _outputs_checked(args, "--json")
    robot, cm, q0, v0 = _model(args)
    from impctl.safe_fall.floor.floor_library import read_floor_library
    from impctl.safe_fall.floor.robustness import evaluate_floor_library

    lib = read_floor_library(args.library)
    lib = _check_fits(lib, robot, len(q0), len(v0))
    ev = evaluate_floor_library(
        lib,
        cm,
        q0,
        v0,
        falls=args.falls,
        refine=not args.no_refine,
        rng_seed=args.rng_seed,
        selection=args.selection,
    )
    lo, hi = ev["range_deg"]
    old = f"the old measure, requests in [{lo:.2f}, {hi:.2f}]"
    for measure, what in (("promised", "requests from each state's promise"), ("range", old)):
        s = ev["summaries"][measure]
        if not s.get("falls"):
            print(f"{robot.name}: no held-out state is promised a landing direction")
            continue
        refused = s.get("share_not_promised")
        print(
            f"{robot.name}: {s['falls']} held-out falls, {what}: "
            f"{100 * s['within_1deg_nominal']:.0f} % within 1 deg nominal, "
            f"{100 * s['within_3deg_under_variants']:.0f} % within 3 deg under the variants"
            + ("" if args.no_refine else " (refined)")
            + ("" if refused is None else f"; {100 * refused:.0f} % not promised")
        )
        if not args.no_refine:
            p = s["plans"]["lookup"]
            print(
                f"  look-up only: {100 * p['nominal_abs_error_deg']['within_1deg']:.0f} % / "
                f"{100 * p['variants_abs_error_deg']['within_3deg']:.0f} %; refinement median "
                f"{1e3 * s['refine_s_median']:.0f} ms, p99 {1e3 * s['refine_s_p99']:.0f} ms, "
                f"{s['refine_rollouts']['median']:.0f} rollouts (median)"
            )
    if args.json_out:
        write_json(args.json_out, ev)
        print(f"wrote {args.json_out}")
    return 0
