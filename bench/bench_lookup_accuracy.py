"""Accuracy of the library look-up without (and with) the shooting correction.

Run on demand (builds range libraries: minutes to tens of minutes on 2 cores)::

    PYTHONPATH=src python bench/bench_lookup_accuracy.py [--samples 128x16] [--region 0.5 2]
        [--region-states 64] [--region-samples 64x8] [--queries 60] [--save DIR | --load DIR]
        [--index auto|scipy|compiled] [--eps E]

humanoid7, changes −30…30° (step 5°). In one run:

* the single-state range library (one nominal fall per change from the seed's initial state,
  Eq. 5.18, ``--samples`` per change);
* for every ``--region`` size r, the region library over q0 ± r [deg], v0 ± 2.5 r [deg/s]
  (``--region-states`` initial states, ``--region-samples`` per nominal fall), with its build
  time (CPU seconds of this process and its workers, solutions per CPU second).

Printed: |ψ_E − ψ*| [deg] of the tangent-plane look-up alone (no correction) from the seed's
initial state (every change −30…30 step 2.5), and from random initial states uniform in each
region with a random change uniform in −30…30 — the same queries for the single-state library,
the region library (each with the median of 8 planes' steps, the region library's default,
and with one plane, the single-state library's) and the region library followed by impctl's
correction; then how many
queries from outside the region (1.5×, 3× its half-widths) the decision flags as outside.
Queries a library does not serve (its directions do not cover the request) are counted apart.
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import time

import numpy as np

from impctl.angles import wrap_angle
from impctl.errors import ImpctlError
from impctl.robot import load_robot
from impctl.safe_fall.library.offline import load_library
from impctl.safe_fall.library.region import InitialRegion
from impctl.safe_fall.point_foot.nominal import default_fall_direction
from impctl.safe_fall.point_foot.online import SafeFallPlanner
from impctl.safe_fall.run import initial_state, range_library


def _cpu() -> float:
    """CPU seconds (user + system) of this process and its finished children."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + ch.ru_utime + ch.ru_stime


def _err(planner: SafeFallPlanner, qA, vA, target: float):
    """(|error| [deg] or nan, v_plus, decision) of the look-up alone; None if not served."""
    try:
        planner.request(target)
    except ImpctlError:
        return None
    d = planner.decide(qA, vA, target)
    s = planner.shoot(qA, d.v_plus)
    e = abs(math.degrees(wrap_angle(s.psi_E - target))) if s.ok else math.nan
    return e, d.v_plus, d


def _stats(name: str, e: list[float], skipped: int = 0) -> None:
    a = np.asarray(e, float)
    f = a[np.isfinite(a)]
    if not len(f):
        print(f"  {name:<24} n {len(a):3d}: no landing")
        return
    print(
        f"  {name:<24} n {len(a):3d} (not served {skipped}, no landing "
        f"{int(np.sum(~np.isfinite(a)))})  p50 {np.percentile(f, 50):6.3f}  p90 "
        f"{np.percentile(f, 90):6.3f}  p99 {np.percentile(f, 99):6.3f}  max {f.max():6.3f}  "
        f"< 1 deg {np.mean(f < 1):5.1%}  < 0.05 deg {np.mean(f < 0.05):5.1%}"
    )


def _random_state(rng, q0, v0, hq_deg: float, hv_deg_s: float):
    q = q0 + np.radians(rng.uniform(-hq_deg, hq_deg, len(q0)))
    v = v0 + np.radians(rng.uniform(-hv_deg_s, hv_deg_s, len(v0)))
    return q, v


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", default="128x16", help="FLOORxBRAKE per change (single state)")
    ap.add_argument("--region", type=float, nargs="+", default=[0.5, 2.0], help="q half-widths")
    ap.add_argument("--region-states", type=int, default=64)
    ap.add_argument("--region-samples", default="64x8", help="FLOORxBRAKE per nominal fall")
    ap.add_argument("--box-scale", type=float, default=0.5)
    ap.add_argument("--queries", type=int, default=60)
    ap.add_argument("--outside", type=int, default=30, help="queries per outside factor")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--index", default="auto", choices=("auto", "scipy", "compiled"), help="planners' KD-tree"
    )
    ap.add_argument("--eps", type=float, default=1.0, help="KD-tree approximation (0: exact)")
    ap.add_argument("--save", default=None, help="directory to write the region libraries to")
    ap.add_argument(
        "--load", default=None, help="directory of region libraries written by --save (no build)"
    )
    args = ap.parse_args()
    nf, nb = (int(x) for x in args.samples.split("x"))
    rf, rb = (int(x) for x in args.region_samples.split("x"))
    robot = load_robot("humanoid7")
    q0, v0 = initial_state(robot)
    print(f"load average at start: {os.getloadavg()}")
    c0 = _cpu()
    single = range_library(
        robot, q0, v0, -30.0, 30.0, step_deg=5.0, samples=(nf, nb), workers=args.workers
    )
    c1 = _cpu()
    print(
        f"single-state library: {len(single)} states, {c1 - c0:.1f} CPU s "
        f"({len(single) / (c1 - c0):.0f} solutions per CPU s, nominal falls included)"
    )
    p_single = SafeFallPlanner(
        robot, single, median_planes=8, index=args.index, approx_eps=args.eps
    )
    p_single1 = SafeFallPlanner(
        robot, single, index=args.index, approx_eps=args.eps
    )  # the default for it: one plane
    psi_def, qA, vA = default_fall_direction(robot, q0, v0)
    for span in args.region:
        region = InitialRegion(span, 2.5 * span, args.region_states, args.box_scale)
        c0, w0 = _cpu(), time.perf_counter()
        if args.load:
            lib = load_library(os.path.join(args.load, f"region-{span:g}.npz"), robot)
            region = lib.region.region
        else:
            lib = range_library(
                robot,
                q0,
                v0,
                -30.0,
                30.0,
                step_deg=5.0,
                samples=(rf, rb),
                workers=args.workers,
                region=region,
            )
        c1, w1 = _cpu(), time.perf_counter()
        if args.save:
            lib.save(os.path.join(args.save, f"region-{span:g}.npz"))
        m = lib.meta
        p_region = SafeFallPlanner(robot, lib, index=args.index, approx_eps=args.eps)
        p_region1 = SafeFallPlanner(
            robot, lib, median_planes=1, index=args.index, approx_eps=args.eps
        )
        c2 = _cpu()
        print(
            f"\nregion q0 ± {span} deg, v0 ± {2.5 * span} deg/s: {len(lib)} states from "
            f"{m['initial_states_falling']} initial states, {len(m['coverage'])} directions "
            f"(default direction spread {m['psi_default_spread_deg'][0]:+.2f} … "
            f"{m['psi_default_spread_deg'][1]:+.2f} deg), changes covered from every sampled "
            f"state {m['changes_covered_deg'][0]:+.2f} … {m['changes_covered_deg'][1]:+.2f} deg"
        )
        if not args.load:
            print(
                f"  build {c1 - c0:.1f} CPU s ({w1 - w0:.1f} s wall, nominal falls "
                f"{m['nominal_seconds']:.1f} s wall): {len(lib) / (c1 - c0):.0f} solutions per "
                f"CPU s; load {os.getloadavg()}"
            )
        print(f"  two planners (tangent planes) {c2 - c1:.1f} CPU s")
        solved = [c["initial_states"] for c in m["coverage"]]
        print(f"  nominal falls solved per direction: min {min(solved)} max {max(solved)}")
        ep, en = [], []
        for ch in np.arange(-30.0, 30.0 + 1e-9, 2.5):
            t = wrap_angle(psi_def + math.radians(ch))
            r = _err(p_region, qA, vA, t)
            s = _err(p_single1, qA, vA, t)
            ep.append(r[0] if r else math.nan)
            en.append(s[0] if s else math.nan)
        print("  seed's initial state, changes -30...30 step 2.5 deg (no correction, defaults):")
        _stats("single-state, one plane", en)
        _stats("region, median 8", ep)
        rng = np.random.default_rng(1)
        es, es1, er, er1, ec = [], [], [], [], []
        skip_s = skip_r = 0
        flagged_in = 0
        while len(er) + skip_r < args.queries:
            q, v = _random_state(rng, q0, v0, span, 2.5 * span)
            try:
                psi_d, qa, va = default_fall_direction(robot, q, v)
            except ImpctlError:
                continue
            t = wrap_angle(psi_d + math.radians(rng.uniform(-30.0, 30.0)))
            r = _err(p_region, qa, va, t)
            if r is None:
                skip_r += 1
                continue
            er.append(r[0])
            er1.append(_err(p_region1, qa, va, t)[0])  # type: ignore[index]
            flagged_in += int(not r[2].in_region)
            s = _err(p_single, qa, va, t)
            if s is None:
                skip_s += 1
            else:
                es.append(s[0])
                es1.append(_err(p_single1, qa, va, t)[0])  # type: ignore[index]
            try:
                _, shot, _, _ = p_region.refine_best(qa, va, t, r[1])
                ec.append(abs(math.degrees(wrap_angle(shot.psi_E - t))))
            except ImpctlError:
                ec.append(math.nan)
        print(
            f"  random initial states inside the region, random change in -30...30 deg "
            f"({len(er) + skip_r} queries):"
        )
        _stats("single-state, one plane", es1, skip_s)
        _stats("single-state, median 8", es, skip_s)
        _stats("region, one plane", er1, skip_r)
        _stats("region, median 8", er, skip_r)
        _stats("region + correction", ec, skip_r)
        print(f"  inside queries flagged outside the region: {flagged_in} of {len(er)}")
        for factor in (1.5, 3.0):
            n = out = 0
            while n < args.outside:
                q, v = _random_state(rng, q0, v0, factor * span, factor * 2.5 * span)
                if region.excess(q0, v0, q, v) <= 1.0:
                    continue
                try:
                    psi_d, qa, va = default_fall_direction(robot, q, v)
                    t = wrap_angle(psi_d + math.radians(rng.uniform(-30.0, 30.0)))
                    p_region.request(t)
                except ImpctlError:
                    continue
                n += 1
                out += int(not p_region.decide(qa, va, t).in_region)
            print(
                f"  states from {factor} x the half-widths (outside the box): {out} of {n} "
                "flagged outside"
            )
    print(f"load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
