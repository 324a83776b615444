"""Online safe-fall decision: latency of the tangent-plane look-up vs. the seed's nearest step.

Run on demand: ``PYTHONPATH=src python bench/bench_online.py [--sizes 100000 1000000]``.

For each library size N, in the same run and on the same queries (90 % near the nominal fall's
state at A, 10 % far, as ``bench_safe_fall.py``):

* baseline: the seed's step (nearest state in the invariant metric, approximate KD-tree
  eps = 1, + Eq. 5.16) — the current default before the tangent planes;
* impctl's tangent-plane look-up (``lookup="planes"``), approximate (eps = 1), on SciPy's
  ``cKDTree`` and on the compiled tree (:mod:`impctl.safe_fall.point_foot.kdtree`, the default from
  10 000 states per direction), and with ``--exact`` the exact search on both;

p50/p99 of the decision time (look-up + first impulse set): wall time as
``Decision.decision_us``, and the thread's CPU time (``time.thread_time_ns``), which a loaded
machine does not inflate by descheduling; the ratios to the baseline, and the memory per
state (library arrays, planes and trees, measured by tracemalloc while the planner is built).
The machine's own interruptions (gaps in a tight timer loop, per second and their median) are
printed first: a decision of T µs is hit by one with probability ≈ rate × T, which sets how much
of a one-pass p99 is the machine's. ``--repeats R`` also prints the p50/p99 over queries of
each query's fastest of R passes (CPU): the cost of the query itself, without the
interruptions a loaded machine adds.

The planes are fitted when the first planner is made and kept with the library (as a library
file keeps them); the start of a planner from a library that carries its planes is timed too.
``--region-library LIB`` instead times the decision on a saved region library from random
states of its own region with random requests (the seed's step, and the median planes on
SciPy's and on the compiled tree). Large libraries replicate a built one with small
perturbations (the look-up cost depends on size and geometry, not on how the points were
made).
"""

from __future__ import annotations

import argparse
import os
import time
import tracemalloc

import numpy as np
from bench_safe_fall import _grow  # the same enlarged library as the safe-fall bench

from impctl.robot import load_robot
from impctl.safe_fall.library.offline import Library
from impctl.safe_fall.point_foot.nominal import default_fall_direction
from impctl.safe_fall.point_foot.online import SafeFallPlanner
from impctl.safe_fall.run import default_library, initial_state


def _build(robot, lib: Library, **kw) -> tuple[SafeFallPlanner, float, float]:
    tracemalloc.start()
    t0 = time.perf_counter()
    planner = SafeFallPlanner(robot, lib, **kw)
    el = time.perf_counter() - t0
    cur, _ = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return planner, el, cur


def load() -> float:
    """The 1-minute load average."""
    return os.getloadavg()[0]


def interruptions(seconds: float = 1.0) -> tuple[float, float]:
    """(gaps > 5 µs per second, their median [µs]) in a tight timer loop: the machine's own
    interruptions (timer ticks, the hypervisor), which a one-pass p99 cannot avoid."""
    pc = time.perf_counter_ns
    t = [pc()]
    end = t[0] + int(seconds * 1e9)
    while t[-1] < end:
        t.append(pc())
    d = np.diff(np.asarray(t))
    gaps = d[d > 5000]
    return len(gaps) / seconds, float(np.median(gaps) / 1e3) if len(gaps) else 0.0


def region_latency(path: str, queries: int, repeats: int) -> None:
    """Decision latency on a saved region library, from random states of its own region."""
    import math

    from impctl.errors import ImpctlError
    from impctl.safe_fall.library.offline import load_library

    robot = load_robot("humanoid7")
    lib = load_library(path, robot)
    env = lib.region
    if env is None:
        raise SystemExit(f"{path}: not a region library")
    lo, hi = lib.meta["changes_covered_deg"]
    hq, hv = math.radians(env.region.q_halfwidth_deg), math.radians(env.region.v_halfwidth_deg_s)
    rng = np.random.default_rng(2)
    qs = []
    while len(qs) < queries:
        q = env.q0 + rng.uniform(-hq, hq, len(env.q0))
        v = env.v0 + rng.uniform(-hv, hv, len(env.v0))
        try:
            psi, qa, va = default_fall_direction(robot, q, v)
        except ImpctlError:
            continue
        qs.append((qa, va, psi + math.radians(rng.uniform(lo, hi))))
    sizes = [len(sh.rows) for sh in SafeFallPlanner(robot, lib, lookup="nearest")._sheets]
    print(
        f"region library {path}: {len(lib)} states, {len(sizes)} directions of "
        f"{min(sizes)}–{max(sizes)} states; {queries} random states of its region, random "
        f"changes in {lo:+.1f}…{hi:+.1f} deg (load average {load():.1f})"
    )
    for label, kw in (
        ("seed's step, SciPy tree [baseline]", {"lookup": "nearest", "index": "scipy"}),
        ("median planes, SciPy tree", {"index": "scipy"}),
        ("median planes, compiled", {"index": "compiled"}),
    ):
        planner = SafeFallPlanner(robot, lib, **kw)
        for qa, va, t in qs[:20]:
            planner.decide(qa, va, t)
        lat = np.full((repeats, len(qs)), np.inf)
        for r in range(repeats):
            for k, (qa, va, t) in enumerate(qs):
                lat[r, k] = planner.decide(qa, va, t).decision_us
        p50, p99 = np.percentile(lat[0], [50, 99])
        m50, m99 = np.percentile(lat.min(axis=0), [50, 99])
        print(
            f"  {label:<36} wall p50 {p50:7.1f} p99 {p99:8.1f} µs | fastest of {repeats}: "
            f"p50 {m50:7.1f} p99 {m99:8.1f} µs"
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "--region-library",
        default=None,
        metavar="LIB",
        help="instead: the decision on this saved region library (humanoid7), from its region",
    )
    ap.add_argument("--sizes", type=int, nargs="+", default=[100_000, 1_000_000])
    ap.add_argument("--queries", type=int, default=3000)
    ap.add_argument("--exact", action="store_true", help="also the exact KD-tree search")
    ap.add_argument("--repeats", type=int, default=1, help="passes over the queries (min)")
    args = ap.parse_args()
    if args.region_library:
        region_latency(args.region_library, min(args.queries, 500), max(args.repeats, 1))
        return
    robot = load_robot("humanoid7")
    q0, v0 = initial_state(robot)
    base = default_library(robot, q0, v0, 20.0, workers=2)
    _, qA, vA = default_fall_direction(robot, q0, v0)
    rng = np.random.default_rng(0)
    qs = []
    for i in range(args.queries):
        s = 0.02 if i % 10 else 0.5  # 90 % near, 10 % far
        qs.append((qA + s * rng.standard_normal(6), vA + 10 * s * rng.standard_normal(6)))
    print(f"library of {len(base)} states grown to each N; {args.queries} queries, 10 % far")
    rate, gap = interruptions()
    print(f"this machine's interruptions: {rate:.0f} per s of median {gap:.1f} µs")
    for n in args.sizes:
        big = _grow(base, n, rng)
        lib_bytes = sum(
            getattr(big, k).nbytes for k in ("qB", "vB", "qE", "vE", "vC", "index", "tBE", "psiE")
        )
        rows = []
        variants: list[tuple[str, dict]] = [
            ("seed's step (nearest, eps=1)  [baseline]", {"lookup": "nearest", "index": "scipy"}),
            ("tangent planes, eps=1, SciPy tree", {"lookup": "planes", "index": "scipy"}),
            ("tangent planes, eps=1, compiled", {"lookup": "planes", "index": "compiled"}),
        ]
        if args.exact:
            variants.append(("tangent planes, exact, SciPy", {"approx_eps": 0.0, "index": "scipy"}))
            variants.append(
                ("tangent planes, exact, compiled", {"approx_eps": 0.0, "index": "compiled"})
            )
        for label, kw in variants:
            planner, build_s, mem = _build(robot, big, **kw)
            for q, v in qs[:100]:  # warm-up
                planner.decide(q, v)
            ds, cpu = [], np.full((args.repeats, len(qs)), np.inf)
            for r in range(args.repeats):
                for k, (q, v) in enumerate(qs):
                    c0 = time.thread_time_ns()
                    d = planner.decide(q, v)
                    cpu[r, k] = (time.thread_time_ns() - c0) / 1e3
                    if r == 0:
                        ds.append(d)
            lat = np.array([d.decision_us for d in ds])
            p50, p99 = np.percentile(lat, [50, 99])
            c50, c99 = np.percentile(cpu[0], [50, 99])
            m50, m99 = np.percentile(cpu.min(axis=0), [50, 99])
            far = np.array([not d.in_region for d in ds])
            if far.any():
                split = ""
                if (~far).sum() >= 10 and far.sum() >= 10:  # the two paths' own wall p50/p99
                    a50, a99 = np.percentile(lat[~far], [50, 99])
                    f50, f99 = np.percentile(lat[far], [50, 99])
                    split = (
                        f"; inside p50 {a50:.1f} p99 {a99:.1f} µs ({(~far).sum()} queries), "
                        f"outside p50 {f50:.1f} p99 {f99:.1f} µs"
                    )
                print(
                    f"  ({label}: {far.mean():.0%} of the queries outside the library's "
                    f"region{split})"
                )
            rows.append((label, p50, p99, c50, c99, build_s, mem, m50, m99))
            del planner
        t0 = time.process_time()
        SafeFallPlanner(robot, big)  # the planes are the library's now: no refit
        start_s = time.process_time() - t0
        b50, b99, bc50, bc99 = rows[0][1:5]
        print(f"\nN = {n}: library arrays {lib_bytes / n:.0f} B/state (load average {load():.1f})")
        for label, p50, p99, c50, c99, build_s, mem, m50, m99 in rows:
            print(
                f"  {label:<42} wall p50 {p50:6.1f} p99 {p99:7.1f} µs (x{p50 / b50:4.2f} / "
                f"x{p99 / b99:4.2f}) | CPU p50 {c50:6.1f} p99 {c99:6.1f} µs (x{c50 / bc50:4.2f} / "
                f"x{c99 / bc99:4.2f}) | index {mem / n:4.0f} B/state, built in {build_s:5.1f} s"
            )
            if args.repeats > 1:
                print(
                    f"  {'':<42} fastest of {args.repeats} passes: "
                    f"CPU p50 {m50:6.1f} p99 {m99:6.1f} µs"
                )
        print(f"  planner start from a library carrying its planes: {start_s:.1f} s CPU (no refit)")


if __name__ == "__main__":
    main()
