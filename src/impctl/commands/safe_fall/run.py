"""``impctl safe-fall run``: the default fall, the one-brake baseline and the two impulse sets."""

from __future__ import annotations

import math
import sys
from typing import Any

from impctl._io import atomic_write, check_output_path, write_json
from impctl.commands.safe_fall.common import LOW_GAIN, _load, _workers
from impctl.errors import LibraryError


def _deg(x: float | None) -> str:
    return "no landing" if x is None else f"{x:+.2f} deg"


def missed_by(m: dict[str, Any]) -> float | None:
    """|error| [deg] when the simulated fall misses the request beyond the plan's tolerance.

    None when it lands within it, or when no tolerance applies (``--no-refine``: the library's
    answer alone; ``--realisation high-gain``: the plan is for ideal impulses).
    """
    tol = m.get("tolerance_deg")
    if tol is None or m.get("realisation") != "ideal":
        return None
    err = abs(float(m["error_deg"]))
    return err if err > tol else None


def _landing(m: dict[str, Any]) -> str:
    tol = m.get("tolerance_deg")
    by = "--within-limits" if m.get("within_limits") else "the shooting correction"
    if tol is None:
        return "no correction, no tolerance"
    if missed_by(m) is not None:
        return f"MISSED: beyond the {tol:g} deg tolerance of {by}"
    if m.get("realisation") != "ideal":
        return f"{m['realisation']} impulses; the {tol:g} deg tolerance of {by} is for ideal ones"
    return f"within the {tol:g} deg tolerance of {by}"


def _limit_note(e: dict[str, Any], limits: list[float]) -> str:
    """What ``exceeds URDF velocity limits`` refers to: the velocity after the set, or its jump."""
    if not e["exceeds_velocity_limits"]:
        return ""
    after, jump = e["active_velocity_after_rad_s"], e["active_velocity_jump_rad_s"]
    what = []
    if any(abs(a) > lim for a, lim in zip(after, limits)):
        what.append(
            "velocities after it " + ", ".join(f"{math.degrees(a):+.0f}" for a in after) + " deg/s"
        )
    if any(abs(j) > lim for j, lim in zip(jump, limits)):
        what.append("its jumps")
    bounds = ", ".join(f"{math.degrees(lim):.0f}" for lim in limits)
    return f"  [exceeds the URDF velocity limits +-({bounds}) deg/s: {' and '.join(what)}]"


def _summary(m: dict[str, Any]) -> str:
    lines = [
        f"robot {m['robot']}: default fall lands at psi = {m['psi_default_deg']:.2f} deg",
        f"  baseline (one braking set at phi_A): psi = {m['psi_baseline_deg']:.2f} deg "
        f"(change {m['baseline_change_deg']:+.2f} deg)",
        f"  two impulse sets: psi = {m['psi_final_deg']:.2f} deg, change "
        f"{m['change_deg']:+.3f} deg (desired {m['desired_change_deg']:+.1f}, error "
        f"{m['error_deg']:+.3f} deg; {_landing(m)})",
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
            + _limit_note(e, m["velocity_limits_rad_s"])
        )
    if m.get("decision_in_region") is False:
        lines.append(
            "  warning: the state at A is outside the library's region; its answer may be far "
            "off (the correction, if on, still aims at the request)"
        )
    lines.append(
        f"  online decision {m['online_decision_us']:.0f} µs (look-up + first impulse set; "
        f"first call, {m['online_decision_warm_us']:.0f} µs repeated); "
        f"correction {m['refine_ms']:.1f} ms; library of {m['library_size']} states"
    )
    return "\n".join(lines)


def _run(args) -> int:
    from impctl.safe_fall.library.offline import load_library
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
        from impctl.safe_fall.point_foot.figures import plot_safe_fall

        plot_safe_fall(run, args.plot)
        print(f"wrote {args.plot}")
    if args.animate:
        from impctl.runners.safe_fall_animation import animate_safe_fall

        atomic_write(args.animate, lambda p: animate_safe_fall(run, p), "--animate")
        print(f"wrote {args.animate}")
    miss = missed_by(m)
    if miss is not None:  # the outputs are written; the run still reports the miss
        print(
            f"impctl: the fall misses the requested change {m['desired_change_deg']:+.2f} deg by "
            f"{miss:.2f} deg, beyond the plan's {m['tolerance_deg']:g} deg tolerance",
            file=sys.stderr,
        )
        return 1
    return 0
