"""``impctl safe-fall plan``: build a library for one change, a range, or a region of states."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

from impctl._io import check_output_path

if TYPE_CHECKING:
    from impctl.robot import Robot
from impctl.commands.safe_fall.common import _load, _workers

#: Held-out queries of a region library's accuracy check (``--check``).
DEFAULT_CHECK = 40


def _region(args):
    """The --region-* options as an InitialRegion (None without --region-deg).

    Raises:
        RegionError: A bad value, or a region option without --region-deg / --range.
    """
    from impctl.errors import RegionError
    from impctl.safe_fall.library.region import InitialRegion

    if args.region_deg is None:
        if args.region_deg_s is not None:
            raise RegionError("--region-deg-s needs --region-deg (the half-width on the angles)")
        if getattr(args, "check", None) is not None:
            raise RegionError("--check needs --region-deg (it measures a region library)")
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
    n_check = DEFAULT_CHECK if args.check is None else args.check
    if region is not None and n_check > 0:
        from impctl.safe_fall.library.accuracy import held_out_accuracy

        lib.meta["held_out"] = held_out_accuracy(robot, lib, n_check, rng_seed=args.seed)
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
    if "held_out" in m:
        from impctl.safe_fall.library.accuracy import held_out_summary, held_out_warning

        print("  " + held_out_summary(m["held_out"]))
        warn = held_out_warning(m["held_out"])
        if warn:
            print(f"impctl: warning: {warn}", file=sys.stderr)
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
