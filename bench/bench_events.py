"""Event location in the safe-fall hot loop: ``FallFlow.to_phi`` with impctl's event utility.

Run on demand: ``PYTHONPATH=src python bench/bench_events.py [--samples 200] [--repeats 5]``.

The workload is the library build's inner loop (step A.2–A.3): from the nominal floor state of
humanoid7 (+20° fall direction), the locked flow backward to φ̄_C, then ``--samples`` braking
sets v_C drawn in the library's box, each followed by the free fall backward to φ̄_A. Both
variants run the same integrations; they differ only in how the crossing is located on the
Hermite interpolant of the last step:

* ``events``: :func:`impctl.events.locate_crossing` (what ``FallFlow`` does);
* ``brentq`` (baseline): SciPy's ``brentq`` on the same interpolant, xtol = rtol = 1e-13, the
  root finder ``FallFlow`` used before the event utility existed.

Runs are interleaved round-robin after a warm-up (who goes first alternates), so a change in
machine load hits both alike;
the ratio (events / brentq) is the number to read, never an absolute time from another run.
It also prints the largest difference of the located times and end states between the two.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
from scipy.optimize import brentq

from impctl.impulse import jump_from_active_velocities, partition
from impctl.robot import load_robot
from impctl.safe_fall.point_foot.flow import FallFlow, FlowResult
from impctl.safe_fall.point_foot.nominal import nominal_fall
from impctl.safe_fall.point_foot.settings import SafeFallSettings
from impctl.safe_fall.run import initial_state


class BrentqFallFlow(FallFlow):
    """The baseline: the crossing located by ``brentq`` on the same Hermite interpolant."""

    @staticmethod
    def _crossing_time(phi, phi_target, hit, n):
        t0, t1 = float(hit["t0"]), float(hit["t1"])
        y0, y1 = hit["y0"], hit["y1"]
        q0, q1, v0, v1 = y0[:n], y1[:n], y0[n:], y1[n:]
        h = t1 - t0

        def qh(t):
            s = (t - t0) / h
            h00 = 2 * s**3 - 3 * s**2 + 1
            h10 = s**3 - 2 * s**2 + s
            h01 = -2 * s**3 + 3 * s**2
            h11 = s**3 - s**2
            return h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1

        def g(t):
            return phi(qh(t)) - phi_target

        ga, gb = g(t0), g(t1)
        if ga == 0.0:
            return t0
        if ga * gb > 0:
            return t1
        return float(brentq(g, min(t0, t1), max(t0, t1), xtol=1e-13, rtol=1e-13))


class RecordingFallFlow(FallFlow):
    """FallFlow keeping the arguments of every crossing it locates (for the locate-only bench)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.hits: list[tuple] = []

    def _crossing_time(self, phi, phi_target, hit, n):  # type: ignore[override]
        self.hits.append((phi, phi_target, dict(hit), n))
        return FallFlow._crossing_time(phi, phi_target, hit, n)


def _workload(flow: FallFlow, qC, vCs, phi_A: float, t_max: float) -> list[FlowResult | None]:
    return [flow.to_phi(qC, vC, phi_A, backward=True, t_max=t_max) for vC in vCs]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    robot = load_robot("humanoid7")
    s = SafeFallSettings()
    q0, v0 = initial_state(robot)
    nf = nominal_fall(robot, q0, v0, 20.0)
    flows = {
        "events": FallFlow(robot, max_step=0.05),
        "brentq": BrentqFallFlow(robot, max_step=0.05),
    }
    phi_A, phi_C = math.radians(s.phi_A_deg), math.radians(s.phi_C_deg)
    d = flows["events"].to_phi(nf.q_E, nf.v_E, phi_C, locked=True, backward=True, t_max=s.t_max)
    if d is None:
        raise SystemExit("the nominal floor state does not reach phi_C backward")
    part = partition(robot.mass_matrix(d.q), robot.passive_idx, robot.active_idx)
    rng = np.random.default_rng(0)
    hw = math.radians(s.active_velocity_C_halfwidth_deg_s)
    vCs = [
        jump_from_active_velocities(part, d.v, nf.v_C_active + hw * rng.uniform(-1, 1, robot.na))
        for _ in range(args.samples)
    ]
    res = {k: _workload(f, d.q, vCs, phi_A, s.t_max) for k, f in flows.items()}  # warm-up
    times: dict[str, list[float]] = {k: [] for k in flows}
    order = list(flows)
    for r in range(args.repeats):
        for k in order if r % 2 == 0 else order[::-1]:  # alternate who runs first
            t0 = time.perf_counter()
            _workload(flows[k], d.q, vCs, phi_A, s.t_max)
            times[k].append(time.perf_counter() - t0)
    ratios = [a / b for a, b in zip(times["events"], times["brentq"])]
    ok = [i for i, (a, b) in enumerate(zip(res["events"], res["brentq"])) if a and b]
    n_none = sum(1 for a, b in zip(res["events"], res["brentq"]) if (a is None) != (b is None))
    dt = max((abs(res["events"][i].dt - res["brentq"][i].dt) for i in ok), default=0.0)
    dy = max(
        (float(np.max(np.abs(np.r_[res["events"][i].q - res["brentq"][i].q,
                                   res["events"][i].v - res["brentq"][i].v]))) for i in ok),
        default=0.0,
    )  # fmt: skip
    rec = RecordingFallFlow(robot, max_step=0.05)
    _workload(rec, d.q, vCs, phi_A, s.t_max)
    locate = {"events": FallFlow._crossing_time, "brentq": BrentqFallFlow._crossing_time}
    loc_times: dict[str, list[float]] = {k: [] for k in locate}
    for r in range(4 * args.repeats):
        for k in order if r % 2 == 0 else order[::-1]:
            t0 = time.perf_counter()
            for h in rec.hits:
                locate[k](*h)
            loc_times[k].append((time.perf_counter() - t0) / len(rec.hits))
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"== FallFlow.to_phi, backward free fall C -> A, {args.samples} braking sets ==")
    print(f"{len(ok)} reach phi_A in both variants; {n_none} reach it in only one")
    for k in flows:
        print(
            f"{k:>7}: median {1e3 * med[k]:8.1f} ms per workload "
            f"({1e6 * med[k] / args.samples:6.0f} us per to_phi), runs {len(times[k])}"
        )
    print(
        f"ratio events / brentq: {med['events'] / med['brentq']:.3f} (medians); per round "
        f"median {statistics.median(ratios):.3f}, min {min(ratios):.3f}, max {max(ratios):.3f}"
    )
    loc = {k: statistics.median(v) for k, v in loc_times.items()}
    print(f"== the crossing location alone, {len(rec.hits)} recorded last steps ==")
    for k in locate:
        print(f"{k:>7}: median {1e6 * loc[k]:6.1f} us per crossing")
    print(f"ratio events / brentq: {loc['events'] / loc['brentq']:.3f}")
    print(f"max |dt| between the variants: {dt:.2e} s; max |state difference|: {dy:.2e}")


if __name__ == "__main__":
    main()
