"""The floor planner's numbers: library ranges, held-out accuracy, look-up and refinement time.

Run on demand (2 threads of ``mujoco.rollout``; minutes)::

    PYTHONPATH=src python bench/floor_study.py [--robot humanoid7_foot] [--falls 40]
        [--library LIB | --save LIB] [--json OUT]

In one run, on one machine:

* **library**: built as ``impctl safe-fall floor plan ROBOT`` builds it by default (12 detection
  states, 4 knots, CEM 32 × 6 per extreme, seed 0, step 1 ms, μ = 0.8), or read from
  ``--library``; its build time and rollouts;
* **ranges**: the library's measured range (medians over states of the lowest and highest change
  any hole-free piece of a state's curve serves) and the **connected range** (medians over states
  of the hole-free stretch through s = 0, the brakes-only fall: what turning the profile's scale
  continuously reaches without a jump of the landing), with what ends that stretch at each side
  (``extreme``: s = ±1, the CEM's extreme; ``limits``; ``jump``: another body or corner lands
  first), counted over the states; the same stretches as turns from each state's brakes-only
  landing (medians over states of its low and high end minus the change at s = 0);
* **the promise** (:meth:`~impctl.safe_fall.floor.floor_library.FloorLibrary.promised`) of the
  initial state and, over the held-out states, its median total width, lowest and highest end;
* **held-out accuracy** (:func:`~impctl.safe_fall.floor.robustness.evaluate_floor_library`):
  ``--falls`` detection states drawn from the library's box with another seed (1000; the library
  uses 0), per state two requests: one drawn uniformly from that state's promise (the measure
  of the claims) and one uniform in the library's measured range (the old measure: a request
  in a hole of every curve redrawn, counted; the share the promise would refuse counted; one
  it would refuse planned by the old look-up), each decided by the look-up alone and by the
  look-up refined on the nominal model from the actual state (``--selection robust``, the
  default: the 4 best of the 8 nearest answers each refined, a CEM from the actual state if
  none lands within 1°, the one of smallest worst miss over 8 seeded contact-model draws;
  ``nominal``, the old rule: one batch of the 8 nearest answers, then 3 batches of 4 scales
  bracketing the error's zero), all replayed nominally and
  under the 8 contact-model variants; |error| distributions (median, p90, max) and the shares
  within 1° (nominal) and 3° (variants), the refinement's time (median, p99) and rollouts; the
  peak impact force, impact speed and time of the planned and the default falls (p10, median,
  p90, median per-fall ratio);
  The **nominal state's extremes**: the tabulated changes at s = −1 and +1 of the library's
  first state (the sidecar's initial state), the CEM's extreme profiles (32 × 6 rollouts each);
* **online decision**: p50/p99 of :meth:`FloorLibrary.decide` on 2000 held-out queries (states
  of the library's box, seed 4242; each request drawn from its state's promise), wall and
  thread CPU time, and the p99 of the promise itself.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

#: The library the command line builds by default (``impctl safe-fall floor plan``).
LIBRARY = {"states": 12, "knots": 4, "population": 32, "iterations": 6, "rng_seed": 0}
#: Seed of the held-out falls (the library's states use ``LIBRARY["rng_seed"]``).
HELD_OUT_SEED = 1000
#: Seed of the look-up timing queries.
QUERY_SEED = 4242


def study_model(robot_name: str) -> tuple[Any, Any, Any, Any]:
    """The study's robot, its contact model (every body pushes, μ = 0.8, 1 ms) and initial state."""
    from impctl.robot import load_robot
    from impctl.safe_fall.floor.mujoco_model import build_contact_model
    from impctl.safe_fall.run import initial_state

    robot = load_robot(robot_name)
    cm = build_contact_model(robot, 0.8, every_body_pushes=True, timestep=1e-3)
    q0, v0 = initial_state(robot)
    return robot, cm, q0, v0


def lookup_times(lib: Any, robot: Any, q0: Any, v0: Any, queries: int) -> dict[str, float]:
    """Wall p50/p99 and thread CPU p99 of ``lib.decide`` on held-out queries [µs].

    Each query state's request is drawn from its promise (what the decision answers; the
    promise itself, computed before any rollout, is timed beside it).
    """
    from impctl.safe_fall.floor.floor_library import sample_states
    from impctl.safe_fall.floor.robustness import draw_from

    Q, V = sample_states(q0, v0, robot.passive_idx, queries + 1, QUERY_SEED)
    rng = np.random.default_rng(QUERY_SEED)
    us, cpu, promise_us = [], [], []
    for i in range(queries):
        t0 = time.perf_counter()
        promise = lib.promised(Q[i + 1], V[i + 1])
        promise_us.append(1e6 * (time.perf_counter() - t0))
        if not promise:
            continue
        c0 = time.thread_time_ns()
        d = lib.decide(Q[i + 1], V[i + 1], draw_from(promise, rng))
        cpu.append((time.thread_time_ns() - c0) / 1e3)
        us.append(1e6 * d.decide_s)
    p50, p99 = np.percentile(us, [50, 99]) if us else (math.nan, math.nan)
    return {"queries_timed": len(us), "p50_us": float(p50), "p99_us": float(p99),
            "thread_cpu_p99_us": float(np.percentile(cpu, 99)) if cpu else math.nan,
            "promise_p99_us": float(np.percentile(promise_us, 99))}  # fmt: skip


def floor_study(
    robot_name: str = "humanoid7_foot",
    *,
    falls: int = 40,
    library: Path | None = None,
    save: Path | None = None,
    validate: bool = True,
    queries: int = 2000,
    held_out_seed: int = HELD_OUT_SEED,
    selection: str = "robust",
) -> dict[str, Any]:
    """Run the study (see the module docstring); returns its JSON-ready record."""
    from impctl.safe_fall.floor.floor_library import (
        build_floor_library,
        read_floor_library,
        write_floor_library,
    )
    from impctl.safe_fall.floor.robustness import evaluate_floor_library

    robot, cm, q0, v0 = study_model(robot_name)
    out: dict[str, Any] = {"robot": robot.name}
    t0 = time.perf_counter()
    if library is not None:
        from impctl.commands.safe_fall.floor import _check_fits

        lib = _check_fits(read_floor_library(library), robot, len(q0), len(v0))
    else:
        lib = build_floor_library(cm, q0, v0, nthread=2, **LIBRARY)
        out["build_s"] = time.perf_counter() - t0
        if save is not None:
            write_floor_library(save, lib)
    keys = ("states", "knots", "population", "iterations", "rng_seed", "rollouts")
    out["library"] = {k: lib.meta.get(k) for k in keys}
    lo, hi = lib.range_deg
    pieces = [lib.piece_through_zero(i) for i in range(len(lib.arrays["q"]))]
    out["range_deg"] = [lo, hi]
    out["connected_range_deg"] = [
        float(np.nanmedian([p[0] for p in pieces])),
        float(np.nanmedian([p[1] for p in pieces])),
    ]
    out["connected_range_ends"] = {
        "low": dict(collections.Counter(p[2] for p in pieces)),
        "high": dict(collections.Counter(p[3] for p in pieces)),
    }
    out["connected_pieces_deg"] = [[p[0], p[1]] for p in pieces]
    # the same stretches as turns from the brakes-only fall of each state (s = 0)
    c0 = lib.arrays["change"][:, int(np.argmin(np.abs(lib.arrays["scales"])))]
    out["connected_turn_deg"] = [
        float(np.nanmedian([p[0] - c for p, c in zip(pieces, c0, strict=True)])),
        float(np.nanmedian([p[1] - c for p, c in zip(pieces, c0, strict=True)])),
    ]
    # state 0 is the sidecar's initial state; s = ∓1 are the CEM's extremes from it
    out["nominal_extremes_deg"] = [float(lib.arrays["change"][0, 0]),
                                   float(lib.arrays["change"][0, -1])]  # fmt: skip
    print(
        f"{robot.name}: library {len(pieces)} states ({out['library']['rollouts']} rollouts"
        + (f", {out['build_s']:.0f} s" if "build_s" in out else "")
        + f"); range [{lo:+.2f}, {hi:+.2f}] deg; connected range through s = 0 "
        f"[{out['connected_range_deg'][0]:+.2f}, {out['connected_range_deg'][1]:+.2f}] deg "
        f"(turns from the brakes-only fall {out['connected_turn_deg'][0]:+.2f} / "
        f"{out['connected_turn_deg'][1]:+.2f} deg), "
        f"ends low {out['connected_range_ends']['low']} high {out['connected_range_ends']['high']}"
        f"; nominal state's extremes {out['nominal_extremes_deg'][0]:+.2f} / "
        f"{out['nominal_extremes_deg'][1]:+.2f} deg",
        flush=True,
    )
    out["promised_at_initial_state_deg"] = lib.promised(q0, v0)
    print(f"  promised from the initial state: {out['promised_at_initial_state_deg']}", flush=True)
    out["lookup"] = lookup_times(lib, robot, q0, v0, queries)
    print(f"  look-up: {out['lookup']}", flush=True)
    if validate:
        t0 = time.perf_counter()
        ev = evaluate_floor_library(lib, cm, q0, v0, falls=falls, refine=True,
                                    rng_seed=held_out_seed, selection=selection)  # fmt: skip
        out["held_out_seed"], out["selection"] = held_out_seed, selection
        out["held_out_s"] = time.perf_counter() - t0
        out["held_out"] = {m: {k: v for k, v in s.items() if k != "decide_s"}
                           for m, s in ev["summaries"].items()}  # fmt: skip
        out["held_out_falls"] = ev["falls"]
        widths = [sum(b - a for a, b in f["promised_deg"]) for f in ev["falls"]]
        ends = [(f["promised_deg"][0][0], f["promised_deg"][-1][1]) for f in ev["falls"]
                if f["promised_deg"]]  # fmt: skip
        out["held_out_promise"] = {
            "total_width_deg_median": float(np.median(widths)),
            "lowest_deg_median": float(np.median([e[0] for e in ends])) if ends else None,
            "highest_deg_median": float(np.median([e[1] for e in ends])) if ends else None,
            "intervals_median": float(np.median([len(f["promised_deg"]) for f in ev["falls"]])),
        }
        print(f"  held-out promises: {out['held_out_promise']}", flush=True)
        for measure, s in ev["summaries"].items():
            if not s.get("falls"):
                print(f"  {measure}: no held-out state is promised anything", flush=True)
                continue
            for which, p in s["plans"].items():
                n, va = p["nominal_abs_error_deg"], p["variants_abs_error_deg"]
                print(
                    f"  {measure:<8} {which:<8} {s['falls']} held-out falls: nominal |error| "
                    f"median {n['median']:.2f} p90 {n['p90']:.2f} deg, within 1 deg "
                    f"{100 * n['within_1deg']:.0f} %"
                    f"; variants median {va['median']:.2f} p90 {va['p90']:.2f} deg, within 3 deg "
                    f"{100 * va['within_3deg']:.0f} %",
                    flush=True,
                )
            print(
                f"  {measure}: refinement median {1e3 * s['refine_s_median']:.0f} ms, p99 "
                f"{1e3 * s['refine_s_p99']:.0f} ms, rollouts {s['refine_rollouts']}; per "
                f"variant within 3 deg {s['per_variant_within_3deg']}; not promised "
                f"{s.get('share_not_promised')}, in holes {s.get('requests_in_holes_refused')}, "
                f"states promised nothing {s.get('states_promised_nothing')}",
                flush=True,
            )
            print(f"  {measure}: impact {s['impact']}", flush=True)
        print(f"  held-out: {out['held_out_s']:.0f} s", flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the study and print it; ``--json`` writes the whole record."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="humanoid7_foot")
    ap.add_argument("--falls", type=int, default=40)
    ap.add_argument("--library", type=Path, help="read this floor library instead of building")
    ap.add_argument("--save", type=Path, help="write the built library here")
    ap.add_argument("--no-validate", action="store_true", help="ranges and look-up only")
    ap.add_argument("--json", type=Path, help="write the record here")
    ap.add_argument(
        "--held-out-seed",
        type=int,
        default=HELD_OUT_SEED,
        help=f"seed of the held-out falls (default {HELD_OUT_SEED})",
    )
    ap.add_argument(
        "--selection",
        choices=("robust", "nominal"),
        default="robust",
        help="the refinement: robust (ensemble, CEM rescue; default) or nominal (old)",
    )
    args = ap.parse_args(argv)
    rec = floor_study(args.robot, falls=args.falls, library=args.library, save=args.save,
                      validate=not args.no_validate, held_out_seed=args.held_out_seed,
                      selection=args.selection)  # fmt: skip
    if args.json is not None:
        args.json.write_text(json.dumps(rec, indent=1, default=float), encoding="utf-8")
    return 0 if all(math.isfinite(x) for x in rec["range_deg"]) else 1


if __name__ == "__main__":
    sys.exit(main())
