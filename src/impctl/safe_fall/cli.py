"""``impctl safe-fall plan`` and ``impctl safe-fall run``.

Over 400 lines: the argument parsers and printed summaries of `plan`, `run` and `validate`; to
split per subcommand (plan/run vs. validate).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from impctl._cli_types import add_rng_seed
from impctl._io import atomic_write, check_output_path, read_state_file, write_json
from impctl.errors import ContactEngineMissingError, LibraryError

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "add_commands",
]


def _samples(text: str) -> tuple[int, int]:
    """N (total, split as floor × 16 braking samples) or FLOORxBRAKE."""
    try:
        if "x" in text:
            a, b = text.split("x")
            out = (int(a), int(b))
        else:
            n = int(text)
            out = (max(1, n // 16), 16)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"--samples {text!r}: give a number of solutions (e.g. 2048) or FLOORxBRAKE (128x16)"
        ) from exc
    if out[0] < 1 or out[1] < 1:
        raise argparse.ArgumentTypeError("--samples must be positive")
    if out[0] * out[1] > MAX_SAMPLES:
        raise argparse.ArgumentTypeError(
            f"--samples {text}: at most {MAX_SAMPLES} solutions (e.g. 4096x256)"
        )
    return out


#: Largest library (floor states × braking velocities) the command line builds.
MAX_SAMPLES = 1 << 20
#: Below this high-gain k [1/s] the impulse lasts longer than ~14 ms (ln 1e6 / k): warned.
LOW_GAIN = 1000.0
#: Largest high-gain k [1/s] accepted (the integrator's step shrinks as 1/k).
MAX_GAIN = 1e7


def _gain(text: str) -> float:
    try:
        k = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--gain {text!r} is not a number [1/s]") from exc
    if not math.isfinite(k) or not 0.0 < k <= MAX_GAIN:
        raise argparse.ArgumentTypeError(
            f"{text}: the high-gain k must be in (0, {MAX_GAIN:g}] [1/s]"
        )
    return k


def _number(text: str) -> float:
    """A float (NaN and infinities are refused later, in one line naming the option)."""
    try:
        return float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from exc


def _change(text: str) -> float:
    try:
        x = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--change {text!r} is not a number of degrees") from exc
    if not math.isfinite(x) or not -180.0 < x <= 180.0:
        raise argparse.ArgumentTypeError(
            f"--change {text}: the change of fall direction must be in (-180, 180] degrees"
        )
    return x


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``safe-fall`` with its ``plan`` and ``run`` subcommands."""
    p = sub.add_parser(
        "safe-fall",
        help="safe fall of humanoids (Chapter 5): build libraries, simulate falls",
        description="Change the fall direction of a humanoid with two sets of impulses (Ch. 5).",
    )
    ss = p.add_subparsers(dest="safe_fall_command", metavar="SUBCOMMAND", parser_class=type(p))
    pl = ss.add_parser(
        "plan",
        help="build an offline library (Step A) and write it to LIB (.npz)",
        description="Build the offline library of states at B (Step A.1–A.3) for a change of "
        "fall direction, centred on the nominal fall from the initial state; writes LIB (.npz, "
        "loaded without pickle, with the robot's hash and the parameters in its metadata).",
    )
    pl.add_argument("robot", help="bundled robot name or URDF path")
    pg = pl.add_mutually_exclusive_group(required=True)
    pg.add_argument("--change", type=_change, help="desired change of direction [deg]")
    pg.add_argument(
        "--range",
        type=_change,
        nargs=2,
        metavar=("LO", "HI"),
        dest="change_range",
        help="one library serving every change in [LO, HI] deg (the request is chosen at "
        "decision time by 'safe-fall run --library LIB --change X'); prints its coverage",
    )
    pl.add_argument(
        "--step",
        type=_change,
        default=5.0,
        help="spacing of the built changes of --range [deg] (default 5)",
    )
    pl.add_argument(
        "--region-deg",
        type=_number,
        default=None,
        metavar="DEG",
        help="with --range: serve every initial state within +-DEG of the initial state on "
        "every angle (robot coordinates); Step A is sampled around the nominal falls of "
        "--region-states initial states of the box; runs from outside it are refused",
    )
    pl.add_argument(
        "--region-deg-s",
        type=_number,
        default=None,
        metavar="DEG_S",
        help="half-width of the region on every velocity [deg/s] (default 2.5 x --region-deg)",
    )
    pl.add_argument(
        "--region-states",
        type=int,
        default=64,
        metavar="K",
        help="initial states sampled in the region (the centre and K-1 Sobol points; default 64)",
    )
    pl.add_argument(
        "--region-box",
        type=_number,
        default=0.5,
        metavar="F",
        help="Step A's sampling box around each nominal fall of a region library, as a "
        "fraction in (0, 1] of the robot's [safe_fall] half-widths (default 0.5)",
    )
    pl.add_argument("--out", required=True, type=Path, help="library file to write (.npz)")
    pl.add_argument(
        "--samples",
        type=_samples,
        default=None,
        help="solutions to try: N or FLOORxBRAKE (default 128x16; per nominal fall of a "
        "region library: 64x8)",
    )
    pl.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local worker processes (default: 2; at most the machine's cores)",
    )
    pl.add_argument(
        "--scheduler",
        default=None,
        help="Dask scheduler address tcp://HOST:PORT (start one with 'dask scheduler' and "
        "'dask worker ADDRESS'); the library is the same as a local build",
    )
    pl.add_argument("--state", type=Path, help="initial state file (JSON/TOML: q_deg, v_deg_s)")
    add_rng_seed(pl, type=int, help="seed of the scrambled Sobol samples (default 0)", dest="seed")
    pl.set_defaults(func=_plan)

    rn = ss.add_parser(
        "run",
        help="simulate the default, baseline and controlled falls",
        description="Simulate the default fall, the one-brake baseline and the two-impulse-set "
        "fall from the seed's initial state (or --state). Prints a summary; --json writes the "
        "metrics, --plot Figs. 5.4–5.6, --animate a self-contained meshcat HTML.",
    )
    rn.add_argument("robot", help="bundled robot name or URDF path")
    rn.add_argument("--library", type=Path, help="library built by 'impctl safe-fall plan'")
    rn.add_argument(
        "--change",
        type=_change,
        help="desired change [deg]: builds a default library (cached in the user's cache "
        "directory), or picks the request from a --range library",
    )
    rn.add_argument("--state", type=Path, help="initial state file (JSON/TOML: q_deg, v_deg_s)")
    rn.add_argument("--json", type=Path, dest="json_out", help="write metrics JSON here")
    rn.add_argument("--plot", type=Path, help="write Figs. 5.4–5.6 as PNG here")
    rn.add_argument("--animate", type=Path, help="write a browser animation (HTML) here")
    rn.add_argument(
        "--realisation",
        choices=("ideal", "high-gain"),
        default="ideal",
        help="impulses as ideal jumps or high-gain torques (Eqs. 4.3–4.5)",
    )
    rn.add_argument(
        "--gain",
        type=_gain,
        default=1e4,
        help="high-gain k [1/s] in (0, 1e7] (default 1e4; below 1000 the impulse is not short "
        "against the fall and a warning is printed)",
    )
    rn.add_argument(
        "--no-refine",
        action="store_true",
        help="the library's answer only (no shooting correction)",
    )
    rn.add_argument(
        "--lookup",
        choices=("planes", "nearest"),
        default="planes",
        help="library look-up: 'planes' (impctl: tangent planes of the library, default) or "
        "'nearest' (the seed's Step B.1-B.2: nearest state and Eq. 5.16)",
    )
    rn.add_argument(
        "--within-limits",
        action="store_true",
        help="choose the first impulse set within the URDF velocity limits (after it, its jump, "
        "at the braking set) and the torque budget |impulse| <= c x effort x dt of both sets "
        "(bounded SQP); exit 2 with the reachable range if the change is outside it",
    )
    rn.add_argument(
        "--torque-factor",
        type=float,
        default=10.0,
        help="c of the torque budget of --within-limits (default 10)",
    )
    rn.add_argument(
        "--impulse-duration",
        type=float,
        default=0.02,
        help="dt [s] of the torque budget of --within-limits (default 0.02)",
    )
    rn.add_argument(
        "--samples",
        type=_samples,
        default=(128, 16),
        help="size of the default library (with --change)",
    )
    rn.add_argument("--workers", type=int, default=None, help="local worker processes")
    rn.set_defaults(func=_run)
    _add_validate(ss)


def _friction(text: str) -> float:
    try:
        x = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--friction {text!r} is not a number") from exc
    if not math.isfinite(x) or x <= 0.0:
        raise argparse.ArgumentTypeError(
            f"--friction {text}: the friction coefficient must be a finite number > 0"
        )
    return x


def _add_validate(ss) -> None:
    """``impctl safe-fall validate``: the planned fall replayed on a floor in MuJoCo."""
    va = ss.add_parser(
        "validate",
        help="replay a planned fall on a floor in MuJoCo (real foot, friction, lift-off)",
        description="Plan a fall (point-foot model) and replay its two impulse sets on a "
        "floating-base MuJoCo model whose stance foot stands on a floor (its collision "
        "geometry; a box sole for meshes), as ideal velocity jumps and as torque pulses within "
        "the URDF effort limits. Prints planned vs achieved change of direction, slip, "
        "lift-off and the first body on the floor; --json writes them, --animate the MuJoCo "
        "fall beside the planner's.",
    )
    va.add_argument("robot", help="bundled robot name or URDF path")
    g = va.add_mutually_exclusive_group(required=True)
    g.add_argument("--change", type=_change, help="desired change of direction [deg]")
    g.add_argument("--library", type=Path, help="library built by 'impctl safe-fall plan'")
    va.add_argument(
        "--within-limits",
        action="store_true",
        help="plan the first impulse set within the URDF velocity limits and torque budget",
    )
    va.add_argument(
        "--friction", type=_friction, default=0.8, help="foot-floor friction (default 0.8)"
    )
    va.add_argument(
        "--contact-feasible",
        action="store_true",
        help="plan the first impulse set so that the pivot's impulses and its force up to "
        "--contact-until stay inside the friction cone of --friction (a foot that only pushes "
        "and does not slip); exit 2 with the contact-feasible range if the change is outside it",
    )
    va.add_argument(
        "--contact-pivot",
        choices=("edge-end", "point"),
        default="edge-end",
        help="with --contact-feasible: pivot from phi_A on about the end of the sole's edge the "
        "foot rolls onto, the sole kept above the floor (default), or about the robot's "
        "contact point throughout",
    )
    va.add_argument(
        "--sole-lift",
        type=float,
        default=0.0,
        metavar="MM",
        help="with --contact-feasible: height [mm] the sole away from the pivot must keep from "
        "the second sample on, so the foot clearly rolls onto its pivot (default 0)",
    )
    va.add_argument(
        "--contact-until",
        type=float,
        default=None,
        metavar="DEG",
        help="lean angle [deg] up to which --contact-feasible keeps the fall in the cone "
        "(default phi_C)",
    )
    va.add_argument(
        "--pivot",
        choices=("support", "sidecar"),
        default="support",
        help="plan about the point the foot tips over (default) or the sidecar's contact point",
    )
    va.add_argument(
        "--realisation",
        choices=("all", "both", "ideal", "rigid", "high-gain"),
        default="all",
        help="impulse realisations to replay: ideal (velocity jump, the floor's impulse left "
        "to MuJoCo), rigid (the floor's impulse solved as a rigid frictional impact), "
        "high-gain (torque pulses); both = ideal and high-gain; default all",
    )
    va.add_argument("--state", type=Path, help="initial state file (JSON/TOML: q_deg, v_deg_s)")
    va.add_argument("--json", type=Path, dest="json_out", help="write the measurements here")
    va.add_argument("--animate", type=Path, help="write the MuJoCo and planned falls (HTML)")
    va.add_argument("--workers", type=int, default=None, help="local worker processes")
    va.set_defaults(func=_validate)


def _validate_summary(m: dict[str, Any]) -> str:
    p = m["planned"]
    lines = [
        f"robot {m['robot']} (friction {m['friction']:g}): planned change "
        f"{p['change_deg']:+.2f} deg (desired {m['desired_change_deg']:+.1f})",
    ]
    cd = m["contact_default"]
    lines.append(
        f"  MuJoCo default fall: psi differs from the planned default by "
        f"{cd['difference_to_planned_default_deg']:+.2f} deg"
    )
    for rz, x in m["contact"].items():
        lift = f"at phi = {x['lift_off_phi_deg']:.1f} deg" if x["lift_off"] else "no"
        lines.append(
            f"  {rz}: achieved {x['change_deg']:+.2f} deg (error {x['error_deg']:+.2f}, "
            f"vs plan {x['difference_to_plan_deg']:+.2f}); slip {x['slip_m'] * 1e3:.0f} mm; "
            f"lift-off {lift}; first on the floor: {x['first_touch'] or 'none'}"
        )
    pp = m["pinned_pivot_ideal"]
    if pp is not None:
        lines.append(
            f"  reference, pivot pinned to the floor (ideal): {pp['change_deg']:+.2f} deg "
            f"(vs plan {pp['difference_to_plan_deg']:+.2f})"
        )
    cf = m.get("contact_feasible_plan")
    if cf is not None:
        need = ", ".join(f"{k} {v:.2f}" for k, v in cf["required_friction"].items())
        sole = cf.get("sole_clearance_m")
        lines.append(
            f"  contact-feasible plan up to phi = {cf['until_deg']:.1f} deg, pivot {cf['pivot']}: "
            f"required friction {need} (mu {cf['friction']:g}, margin {cf['margin']:g})"
            + ("" if sole is None else f"; sole {sole * 1e3:+.1f} mm above the floor at least")
        )
    pc = m["planned_contact"]
    if pc["holds_until_phi_deg"] is not None:
        lines.append(
            f"  point-foot reaction leaves the friction cone at phi = "
            f"{pc['holds_until_phi_deg']:.1f} deg: {pc['reason']}"
        )
    lines.append(
        f"  validation {m['seconds']['validation']:.2f} s (plan {m['seconds']['plan']:.2f} s)"
    )
    return "\n".join(lines)


def _validate(args) -> int:
    try:
        import mujoco  # noqa: F401
    except ImportError as exc:
        raise ContactEngineMissingError(
            "safe-fall validate needs MuJoCo: pip install 'impctl[validate]'"
        ) from exc
    from impctl.runners.safe_fall_animation import animate_validation
    from impctl.safe_fall.library import load_library
    from impctl.safe_fall.validate import validate_safe_fall

    robot, q0, v0 = _load(args)
    lib = load_library(args.library, robot) if args.library else None
    rz = {
        "all": ("ideal", "rigid", "high-gain"),
        "both": ("ideal", "high-gain"),
    }.get(args.realisation, (args.realisation,))
    val = validate_safe_fall(
        robot,
        q0,
        v0,
        change_deg=args.change,
        library=lib,
        within_limits=args.within_limits,
        friction=args.friction,
        realisations=rz,
        pivot=args.pivot,
        contact_feasible=args.contact_feasible,
        contact_until_deg=args.contact_until,
        contact_pivot=args.contact_pivot,
        contact_sole_lift=args.sole_lift * 1e-3,
        **({} if args.contact_feasible else {"workers": args.workers, "progress": True}),
    )
    print(_validate_summary(val.metrics))
    if args.json_out:
        write_json(args.json_out, val.metrics)
        print(f"wrote {args.json_out}")
    if args.animate:
        animate_validation(val, args.animate)
        print(f"wrote {args.animate}")
    return 0


def _load(args):
    from impctl.robot.loading import load_robot
    from impctl.safe_fall.run import initial_state

    robot = load_robot(args.robot)
    if args.state is not None:
        qd, vd = read_state_file(args.state)
        q0, v0 = initial_state(robot, qd, vd)
    else:
        q0, v0 = initial_state(robot)
    return robot, q0, v0


def _workers(args, scheduler: str | None = None) -> int:
    """``--workers`` checked and capped at the machine's cores (one line on stderr if capped)."""
    from impctl._parallel import parse_scheduler, resolve_workers

    if scheduler is not None:
        parse_scheduler(scheduler)
    workers, note = resolve_workers(args.workers, scheduler=scheduler)
    if note:
        print(f"impctl: {note}", file=sys.stderr)
    return workers


def _region(args):
    """The --region-* options as an InitialRegion (None without --region-deg).

    Raises:
        RegionError: A bad value, or a region option without --region-deg / --range.
    """
    from impctl.errors import RegionError
    from impctl.safe_fall.region import InitialRegion

    if args.region_deg is None:
        if args.region_deg_s is not None:
            raise RegionError("--region-deg-s needs --region-deg (the half-width on the angles)")
        return None
    if args.change_range is None:
        raise RegionError("--region-deg needs --range LO HI (a region library serves a range)")
    vs = 2.5 * args.region_deg if args.region_deg_s is None else args.region_deg_s
    return InitialRegion(args.region_deg, vs, args.region_states, args.region_box)


def _plan_range(args, robot: Robot, q0, v0, workers: int, region) -> int:
    from impctl.safe_fall.run import range_library

    lo, hi = args.change_range
    default = (128, 16) if region is None else (64, 8)
    lib = range_library(
        robot,
        q0,
        v0,
        lo,
        hi,
        step_deg=args.step,
        samples=args.samples or default,
        workers=workers,
        scheduler=args.scheduler,
        progress=True,
        rng_seed=args.seed,
        region=region,
    )
    out = lib.save(args.out)
    m = lib.meta
    cov = m["coverage"]
    built = [c for c in cov if c["states"] > 0]
    if region is None:
        print(
            f"library {out}: {len(lib)} states at B for {robot.name}, changes {lo:+.1f} to "
            f"{hi:+.1f} deg: {len(built)} of {len(cov)} built, in {m['build_seconds']:.1f} s"
        )
        for c in cov:
            why = f"  ({c['reason']})" if c["states"] == 0 else ""
            print(f"  change {c['change_deg']:+7.2f} deg: {c['states']:6d} states{why}")
        return 0
    cl, ch = m["changes_covered_deg"]
    sl, sh = m["psi_default_spread_deg"]
    print(
        f"library {out}: {len(lib)} states at B for {robot.name} over the region q0 +- "
        f"{region.q_halfwidth_deg:g} deg, v0 +- {region.v_halfwidth_deg_s:g} deg/s "
        f"({m['initial_states_falling']} of {region.n_states} sampled initial states fall); "
        f"changes {cl:+.2f} to {ch:+.2f} deg covered from every initial state of the box "
        f"(requested {lo:+.1f} to {hi:+.1f}); built in {m['build_seconds']:.1f} s "
        f"({len(lib) / max(m['build_seconds'], 1e-9):.0f} solutions/s) after "
        f"{m['nominal_seconds']:.1f} s of nominal falls"
    )
    print(f"  default fall direction over the region: {sl:+.2f} to {sh:+.2f} deg from the centre's")
    for c in cov:
        print(
            f"  direction {c['change_deg']:+7.2f} deg from the centre's default: "
            f"{c['initial_states']:4d} nominal falls, {c['states']:7d} states"
        )
    if cl > lo + 1e-6 or ch < hi - 1e-6:
        print(
            f"impctl: warning: changes {lo:+.1f} to {hi:+.1f} deg are not all covered from every "
            f"initial state of the region (only {cl:+.2f} to {ch:+.2f})",
            file=sys.stderr,
        )
    return 0


def _plan(args) -> int:
    from impctl.safe_fall.run import default_library

    check_output_path(args.out, "--out")  # refuse a bad path before the build, not after
    region = _region(args)  # bad region options: one line, before any build
    workers = _workers(args, args.scheduler)
    robot, q0, v0 = _load(args)
    if args.change_range is not None:
        return _plan_range(args, robot, q0, v0, workers, region)
    lib = default_library(
        robot,
        q0,
        v0,
        args.change,
        samples=args.samples or (128, 16),
        workers=workers,
        scheduler=args.scheduler,
        progress=True,
        cache=False,
        rng_seed=args.seed,
    )
    out = lib.save(args.out)
    m = lib.meta
    print(
        f"library {out}: {len(lib)} states at B for {robot.name}, target psi = "
        f"{m['target_psi_deg']:.2f} deg (change {args.change:+.1f} deg), built in "
        f"{m['build_seconds']:.1f} s ({len(lib) / max(m['build_seconds'], 1e-9):.0f} solutions/s)"
    )
    return 0


def _deg(x: float | None) -> str:
    return "no landing" if x is None else f"{x:+.2f} deg"


def _summary(m: dict[str, Any]) -> str:
    lines = [
        f"robot {m['robot']}: default fall lands at psi = {m['psi_default_deg']:.2f} deg",
        f"  baseline (one braking set at phi_A): psi = {m['psi_baseline_deg']:.2f} deg "
        f"(change {m['baseline_change_deg']:+.2f} deg)",
        f"  two impulse sets: psi = {m['psi_final_deg']:.2f} deg, change "
        f"{m['change_deg']:+.3f} deg (desired {m['desired_change_deg']:+.1f}, error "
        f"{m['error_deg']:+.3f} deg)",
    ]
    if m.get("library_only_change_deg") is not None:
        lines.append(
            f"  library alone, no correction ({m.get('library_only_lookup')} look-up): change "
            f"{m['library_only_change_deg']:+.2f} deg; the seed's Step B.1-B.2 (nearest by "
            f"Eq. 5.15): {_deg(m.get('seed_metric_change_deg'))}; nearest in impctl's "
            f"invariant metric: {_deg(m.get('nearest_invariant_change_deg'))}"
        )
    for e in m["impulses"]:
        lines.append(
            f"  {e['label']} at phi = {e['phi_deg']:.1f} deg: impulses "
            + ", ".join(f"{x:+.3f}" for x in e["impulse_Nms"])
            + " N·m·s; active velocity jumps "
            + ", ".join(f"{math.degrees(x):+.0f}" for x in e["active_velocity_jump_rad_s"])
            + " deg/s"
            + ("  [exceeds URDF velocity limits]" if e["exceeds_velocity_limits"] else "")
        )
    if m.get("decision_in_region") is False:
        lines.append(
            "  warning: the state at A is outside the library's region; its answer may be far "
            "off (the correction, if on, still aims at the request)"
        )
    lines.append(
        f"  online decision {m['online_decision_us']:.0f} µs (look-up + first impulse set); "
        f"correction {m['refine_ms']:.1f} ms; library of {m['library_size']} states"
    )
    return "\n".join(lines)


def _run(args) -> int:
    from impctl.safe_fall.library import load_library
    from impctl.safe_fall.run import run_safe_fall

    if args.within_limits and args.no_refine:
        raise LibraryError("--within-limits and --no-refine exclude each other: pick one")
    for flag, path in (
        ("--json", args.json_out),
        ("--plot", args.plot),
        ("--animate", args.animate),
    ):
        if path is not None:
            check_output_path(path, flag)  # refuse a bad path before the run, not after
    if args.realisation == "high-gain" and args.gain < LOW_GAIN:
        sys.stderr.write(
            f"impctl: warning: --gain {args.gain:g} 1/s makes each impulse last about "
            f"{math.log(1e6) / args.gain:.2g} s (ln 1e6 / k), not short against the fall; "
            f"the result is far from the ideal impulses (use k >= {LOW_GAIN:g})\n"
        )
    if args.library is None and args.change is None:
        raise LibraryError("give --library LIB, --change DEG, or both (for a range library)")
    robot, q0, v0 = _load(args)
    lib = load_library(args.library, robot) if args.library else None
    if lib is not None:
        qlib = lib.meta.get("q0")
        if qlib is not None and args.state is None and len(qlib) != robot.nq:
            raise LibraryError(f"library {args.library} does not fit {robot.name}")
    run = run_safe_fall(
        robot,
        q0,
        v0,
        change_deg=args.change,
        library=lib,
        refine=not args.no_refine,
        realisation=args.realisation,
        gain=args.gain,
        samples=args.samples,
        workers=_workers(args),
        progress=True,
        within_limits=args.within_limits,
        torque_factor=args.torque_factor,
        impulse_duration=args.impulse_duration,
        lookup=args.lookup,
    )
    m = run.metrics
    print(_summary(m))
    if args.json_out:
        write_json(args.json_out, m)
        print(f"wrote {args.json_out}")
    if args.plot:
        from impctl.safe_fall.figures import plot_safe_fall

        plot_safe_fall(run, args.plot)
        print(f"wrote {args.plot}")
    if args.animate:
        from impctl.runners.safe_fall_animation import animate_safe_fall

        atomic_write(args.animate, lambda p: animate_safe_fall(run, p), "--animate")
        print(f"wrote {args.animate}")
    return 0
