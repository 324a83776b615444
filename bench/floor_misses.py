"""Why held-out falls of the floor planner miss: each miss classified by a scan around its plan.

Run on demand (minutes)::

    PYTHONPATH=src python bench/floor_misses.py --library LIB [--robot humanoid7_foot]
        [--falls 40] [--seed 2000] [--selection robust|nominal] [--record REC] [--json OUT]

The held-out falls of :func:`~impctl.safe_fall.floor.robustness.evaluate_floor_library`
(requests from each state's promise, refined; or the falls of a ``floor_study.py --json``
record, ``--record``), then per miss one batch of the plan's knots
times 1 ± 0.1 (11 plans; along a family s·u, the scales s (1 ± 0.1)), on the nominal model for a
nominal miss (|error| > 1°), on the variant's model (or noisy start) for a variant miss
(|error| > 3°). A nominal miss is

* ``not landed``: the plan does not land within the limits;
* ``jump at the request``: the scan's errors change sign across a step larger than
  :data:`~impctl.safe_fall.floor.landing.GAP_DEG` (the request sits in a jump of the landing);
* ``bracket not closed``: they change sign smoothly (more refinement would reach it);
* ``no bracket``: they do not change sign (the family does not reach the request from here).

A variant miss (of a plan within 1° nominally; else ``nominal missed``) is ``not landed
within the horizon`` (the variant's fall does not land within the planned horizon in
seconds, a miss of 180°), ``jump near the plan`` if the variant's scan has a step larger
than GAP_DEG within 3 steps (± 6 %) of the plan, else ``smooth shift``.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

#: The scan: the plan's knots times 1 + d.
SCAN = np.linspace(-0.1, 0.1, 11)


def classify(errs: np.ndarray, gap: float) -> str:
    """A nominal miss's cause from the scan's errors [deg] (see the module docstring)."""
    ok = np.isfinite(errs)
    if not ok[len(errs) // 2]:
        return "not landed"
    for a, b in zip(range(len(errs) - 1), range(1, len(errs)), strict=True):
        if ok[a] and ok[b] and errs[a] * errs[b] < 0:
            return "jump at the request" if abs(errs[b] - errs[a]) > gap else "bracket not closed"
    return "no bracket"


def near_jump(errs: np.ndarray, gap: float) -> bool:
    """Whether the scan has a step above ``gap`` within 3 steps of its middle."""
    mid = len(errs) // 2
    e = np.where(np.isfinite(errs), errs, 1e3)
    return bool(np.any(np.abs(np.diff(e[mid - 3 : mid + 3])) > gap))


def misses(robot_name: str, library: Path, falls: int, seed: int, selection: str,
           record: Path | None = None) -> dict[str, Any]:  # fmt: skip
    """Run the held-out falls (or read them from a ``floor_study.py --json`` record) and
    classify every miss."""
    from floor_study import study_model

    from impctl.angles import wrap_angle
    from impctl.commands.safe_fall.floor import _check_fits
    from impctl.safe_fall.floor.floor_library import read_floor_library, sample_states
    from impctl.safe_fall.floor.landing import GAP_DEG
    from impctl.safe_fall.floor.profiles import FloorRollouts
    from impctl.safe_fall.floor.robustness import (
        NOISE,
        VARIANTS,
        evaluate_floor_library,
        variant_model,
    )

    robot, cm, q0, v0 = study_model(robot_name)
    lib = _check_fits(read_floor_library(library), robot, len(q0), len(v0))
    if record is not None:
        rec = json.loads(record.read_text(encoding="utf-8"))
        seed, selection = rec["held_out_seed"], rec["selection"]
        ev = {"falls": rec["held_out_falls"], "summaries": rec["held_out"]}
        falls = len(ev["falls"])
    else:
        ev = evaluate_floor_library(lib, cm, q0, v0, falls=falls, rng_seed=seed,
                                    measures=("promised",), selection=selection)  # fmt: skip
    Q, V = sample_states(q0, v0, robot.passive_idx, falls + 1, seed)
    models = {v: variant_model(cm, v) for v in VARIANTS if v != "state noise"}
    nominal: collections.Counter[str] = collections.Counter()
    per_variant: dict[str, collections.Counter[str]] = {v: collections.Counter() for v in VARIANTS}
    rng = np.random.default_rng(seed + 1)  # the scan's own noisy start (not the evaluation's)
    for f, row in enumerate(ev["falls"], start=1):
        if "promised" not in row:
            continue
        p = row["promised"]
        fr = FloorRollouts(cm, Q[f], V[f], knots=int(lib.arrays["u_plus"].shape[2]))
        knots = np.array([np.asarray(p["knots"]) * (1.0 + d) for d in SCAN])
        target = fr.psi_reference + math.radians(p["change_deg"])

        def scan(frx: Any, knots: np.ndarray = knots, target: float = target) -> np.ndarray:
            b = frx.run(knots, 1.0)
            e = np.degrees(np.asarray(wrap_angle(b.psi - target), float))
            return np.where(np.isfinite(b.psi) & (b.violation == 0), e, np.nan)

        nominal_ok = abs(p["error_deg"]) <= 1.0 if math.isfinite(p["error_deg"]) else False
        if not nominal_ok:
            nominal[classify(scan(fr), GAP_DEG)] += 1
        for v in VARIANTS:
            e = p["variants"][v]
            if math.isfinite(e) and abs(e) <= 3.0:
                continue
            if not nominal_ok:
                per_variant[v]["nominal missed"] += 1
                continue
            if not math.isfinite(e):
                per_variant[v]["not landed within the horizon"] += 1
                continue
            if v == "state noise":
                qn, vn = fr.q0.copy(), fr.v0.copy()
                qn[robot.passive_idx] += rng.uniform(-NOISE[0], NOISE[0], len(robot.passive_idx))
                vn[robot.passive_idx] += rng.uniform(-NOISE[1], NOISE[1], len(robot.passive_idx))
                fv = fr.moved(q0=qn, v0=vn)
            else:
                fv = fr.moved(models[v])
            cause = "jump near the plan" if near_jump(scan(fv), GAP_DEG) else "smooth shift"
            per_variant[v][cause] += 1
    s = ev["summaries"]["promised"]["plans"]["refined"]
    return {"robot": robot.name, "seed": seed, "selection": selection, "falls": falls,
            "within_1deg_nominal": s["nominal_abs_error_deg"]["within_1deg"],
            "within_3deg_variants": s["variants_abs_error_deg"]["within_3deg"],
            "per_variant_within_3deg": s["per_variant_within_3deg"],
            "refine_s_median": ev["summaries"]["promised"]["refine_s_median"],
            "refine_s_p99": ev["summaries"]["promised"]["refine_s_p99"],
            "refine_rollouts": ev["summaries"]["promised"]["refine_rollouts"],
            "nominal_misses": dict(nominal),
            "variant_misses": {v: dict(c) for v, c in per_variant.items()}}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Classify and print; ``--json`` writes the record."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="humanoid7_foot")
    ap.add_argument("--library", type=Path, required=True)
    ap.add_argument("--falls", type=int, default=40)
    ap.add_argument("--seed", type=int, default=2000, help="held-out seed (develop off 1000)")
    ap.add_argument("--selection", default="robust", choices=("robust", "nominal"))
    ap.add_argument("--record", type=Path, help="classify a floor_study.py --json record's falls")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    rec = misses(args.robot, args.library, args.falls, args.seed, args.selection, args.record)
    print(json.dumps(rec, indent=1))
    if args.json is not None:
        args.json.write_text(json.dumps(rec, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
