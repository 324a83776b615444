"""Safe-fall performance: online decision latency and library throughput.

Run on demand: ``PYTHONPATH=src python bench/bench_safe_fall.py [--sizes 1000 10000 100000]``.

* latency of the online decision (nearest look-up, Eq. 5.15, + first impulse, Eq. 5.16) for
  libraries of 1e3, 1e4, 1e5 states, p50/p99 over queries at perturbed fall states — versus the
  baseline of a brute-force linear scan measured in the same run;
* library build throughput (solutions per second) on 1 vs. 2 worker processes;
* peak memory (tracemalloc) of a library and its KD-tree.

Large libraries are made by replicating a built library with small perturbations (the look-up
cost depends on the size and the geometry of the point cloud, not on how it was computed).
"""

from __future__ import annotations

import argparse
import math
import time
import tracemalloc

import numpy as np

from impctl.robot import load_robot
from impctl.safe_fall.library.offline import Library, LibrarySpec, build_library
from impctl.safe_fall.point_foot.nominal import nominal_fall
from impctl.safe_fall.point_foot.online import SafeFallPlanner
from impctl.safe_fall.run import initial_state


def _grow(lib: Library, n: int, rng) -> Library:
    reps = int(math.ceil(n / len(lib)))

    def rep(a, scale):
        out = np.repeat(a, reps, axis=0)[:n]
        return out + scale * rng.standard_normal(out.shape) if scale else out

    return Library(
        rep(lib.qB, 0.02),
        rep(lib.vB, 0.2),
        rep(lib.qE, 0),
        rep(lib.vE, 0),
        rep(lib.vC, 0),
        np.arange(n),
        rep(lib.tBE, 0),
        dict(lib.meta),
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000])
    ap.add_argument("--queries", type=int, default=2000)
    ap.add_argument("--build", type=int, nargs=2, default=[64, 16], help="floor x brake")
    args = ap.parse_args()
    robot = load_robot("humanoid7")
    q0, v0 = initial_state(robot)
    nf = nominal_fall(robot, q0, v0, 20.0)
    spec = LibrarySpec(
        math.degrees(nf.psi_target),
        args.build[0],
        args.build[1],
        tuple(nf.q_E),
        tuple(nf.v_E),
        tuple(nf.v_C_active),
    )
    print("== library build throughput (humanoid7, +20 deg) ==")
    base = None
    for w in (1, 2):
        t0 = time.perf_counter()
        lib = build_library(robot, spec, workers=w)
        el = time.perf_counter() - t0
        attempts = spec.n_floor * spec.n_brake
        rate = len(lib) / el
        base = base or rate
        print(
            f"workers={w}: {len(lib)} solutions of {attempts} attempts in {el:.2f} s = "
            f"{rate:.0f} solutions/s ({attempts / el:.0f} attempts/s); ratio vs 1 worker "
            f"{rate / base:.2f}"
        )
    rng = np.random.default_rng(0)
    print("\n== online decision latency (look-up + Eq. 5.16) ==")
    for n in args.sizes:
        big = _grow(lib, n, rng)
        tracemalloc.start()
        planner = SafeFallPlanner(robot, big)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        lib_bytes = sum(
            getattr(big, k).nbytes for k in ("qB", "vB", "qE", "vE", "vC", "index", "tBE")
        )
        # queries: the nominal state at A perturbed (a family of falls), plus 10 % far queries
        qs = []
        for i in range(args.queries):
            s = 0.02 if i % 10 else 0.5
            qs.append(
                (nf.q_A + s * rng.standard_normal(6), nf.v_A + 10 * s * rng.standard_normal(6))
            )
        for q, v in qs[:50]:
            planner.decide(q, v)
        lat = np.array([planner.decide(q, v).decision_us for q, v in qs])
        exact = SafeFallPlanner(robot, big, approx_eps=0.0)
        lat_exact = np.array([exact.decide(q, v).decision_us for q, v in qs])
        X = planner.tree.data
        t_lin = []
        for q, v in qs[:200]:
            t0 = time.perf_counter()
            x = planner.key(q, v)
            int(np.argmin(((X - x) ** 2).sum(axis=1)))
            t_lin.append((time.perf_counter() - t0) * 1e6)
        p50, p99 = np.percentile(lat, [50, 99])
        e50, e99 = np.percentile(lat_exact, [50, 99])
        l50 = float(np.median(t_lin))
        print(
            f"N={n:>7}: eps=1 p50 {p50:6.1f} µs p99 {p99:7.1f} µs | exact p50 {e50:6.1f} µs "
            f"p99 {e99:7.1f} µs | linear scan p50 {l50:8.1f} µs (ratio {l50 / p50:5.1f}x) | "
            f"library {lib_bytes / 1e6:.1f} MB, peak alloc while indexing {peak / 1e6:.1f} MB"
        )


if __name__ == "__main__":
    main()
