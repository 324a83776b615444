"""Accuracy of the library look-up without (and with) the shooting correction.

Run on demand (builds a range library: minutes on 2 cores)::

    PYTHONPATH=src python bench/bench_lookup_accuracy.py [--samples 128x16] [--span 0.5 1 2]

humanoid7, one range library of changes −30…30° (step 5°) from the seed's initial state
(Eq. 5.18). Prints |ψ_E − ψ*| [deg] of the tangent-plane look-up, of the seed's nearest step
and of the look-up followed by impctl's correction:

* from the seed's initial state, for every change −30…30° in steps of 2.5°;
* from random initial states q0 ± span [deg], v0 ± 2.5 span [deg/s], with a random change in
  −30…30° (requests outside what the library covers from that state are skipped).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from impctl.errors import ImpctlError
from impctl.robot import load_robot
from impctl.safe_fall.nominal import default_fall_direction
from impctl.safe_fall.online import SafeFallPlanner, wrap_angle
from impctl.safe_fall.run import initial_state, range_library


def _err(planner: SafeFallPlanner, qA, vA, target: float) -> tuple[float, np.ndarray]:
    d = planner.decide(qA, vA, target)
    s = planner.shoot(qA, d.v_plus)
    return (abs(math.degrees(wrap_angle(s.psi_E - target))) if s.ok else math.nan), d.v_plus


def _stats(name: str, e: list[float]) -> None:
    a = np.asarray(e, float)
    f = a[np.isfinite(a)]
    print(
        f"  {name:<20} n {len(a):3d} no landing {int(np.sum(~np.isfinite(a)))}  p50 "
        f"{np.percentile(f, 50):6.3f}  p90 {np.percentile(f, 90):6.3f}  max {f.max():6.3f}  "
        f"< 1 deg {np.mean(f < 1):4.0%}  < 0.05 deg {np.mean(f < 0.05):4.0%}"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", default="128x16", help="FLOORxBRAKE per change")
    ap.add_argument("--span", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    ap.add_argument("--states", type=int, default=40)
    args = ap.parse_args()
    nf, nb = (int(x) for x in args.samples.split("x"))
    robot = load_robot("humanoid7")
    q0, v0 = initial_state(robot)
    lib = range_library(robot, q0, v0, -30.0, 30.0, step_deg=5.0, samples=(nf, nb), workers=2)
    print(f"range library: {len(lib)} states")
    planes = SafeFallPlanner(robot, lib)
    nearest = SafeFallPlanner(robot, lib, lookup="nearest")
    psi_def, qA, vA = default_fall_direction(robot, q0, v0)
    ep, en = [], []
    for ch in np.arange(-30.0, 30.0 + 1e-9, 2.5):
        t = wrap_angle(psi_def + math.radians(ch))
        ep.append(_err(planes, qA, vA, t)[0])
        en.append(_err(nearest, qA, vA, t)[0])
    print("seed's initial state, changes -30...30 step 2.5 deg:")
    _stats("tangent planes", ep)
    _stats("seed's nearest step", en)
    rng = np.random.default_rng(0)
    for span in args.span:
        ep, en, ec = [], [], []
        for _ in range(args.states):
            q = q0 + np.radians(rng.uniform(-span, span, robot.nq))
            v = v0 + np.radians(rng.uniform(-2.5 * span, 2.5 * span, robot.nv))
            try:
                psi_d, qa, va = default_fall_direction(robot, q, v)
                t = wrap_angle(psi_d + math.radians(rng.uniform(-30.0, 30.0)))
                planes.request(t)
            except ImpctlError:
                continue
            e, vp = _err(planes, qa, va, t)
            ep.append(e)
            en.append(_err(nearest, qa, va, t)[0])
            try:
                _, shot, _, _ = planes.refine_best(qa, va, t, vp)
                ec.append(abs(math.degrees(wrap_angle(shot.psi_E - t))))
            except ImpctlError:
                ec.append(math.nan)
        print(f"random initial states q0 +- {span} deg, v0 +- {2.5 * span} deg/s:")
        _stats("tangent planes", ep)
        _stats("seed's nearest step", en)
        _stats("planes + correction", ec)


if __name__ == "__main__":
    main()
