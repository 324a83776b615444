"""Per-robot safe-fall report for the example-robot-data humanoids.

For ``talos_reduced`` and ``g1_29dof_rev_1_0`` (re-rooted at the left toe,
:mod:`impctl.robot.reroot`):

* the default fall direction from the push stated in the sidecar (``[safe_fall] q0_deg,
  v0_deg_s``), ψ at φ̄_E of the zero-torque fall;
* the range of direction changes reachable within limits
  (:func:`impctl.safe_fall.limits.within_limits.reachable_range_detail`: URDF velocity limits after
  the first set and at C, impulses ≤ c · effort · Δt with c = 10, Δt = 0.02 s for both sets),
  and for comparison with the velocity limits only (no torque budget);
* a +20° request: within limits if reachable, else the closest reachable change, and the
  unconstrained Newton correction (``SafeFallPlanner.refine``) with its limit ratios;
* the active velocity jumps of both impulse sets vs. the velocity limits, from a simulation
  (:func:`impctl.simulate.simulate`, ideal impulses) of the within-limits fall;
* the online decision latency (library look-up + Eq. 5.16, p50/p99 over perturbed states at A)
  and the library size and build time (default sampling 128 × 16, 2 workers);
* a meshcat animation with the robot's own meshes: ``viz/erd/<robot>_fall.html``.

Writes ``viz/erd/report.md`` and ``viz/erd/report.json``. Run:
``PYTHONPATH=src python bench/report_erd.py [--robots NAME ...] [--starts N] [--samples FxB]``.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from impctl.angles import wrap_angle
from impctl.errors import UnreachableTargetError
from impctl.robot import load_robot
from impctl.safe_fall.limits.within_limits import (
    IMPULSE_DURATION,
    TORQUE_FACTOR,
    limit_ratios,
    plan_within_limits,
    reachable_range_detail,
)
from impctl.safe_fall.point_foot.nominal import default_fall_direction
from impctl.safe_fall.point_foot.online import SafeFallPlanner
from impctl.safe_fall.point_foot.planner import SafeFallController, fall_metrics
from impctl.safe_fall.point_foot.settings import settings_for
from impctl.safe_fall.run import default_library, initial_state
from impctl.simulate import simulate

ROBOTS = ("talos_reduced", "g1_29dof_rev_1_0")
OUT = Path(__file__).resolve().parents[1] / "viz" / "erd"
#: Triangles per embedded mesh (quadric decimation; keeps each page < 3.5 MB).
MESH_MAX_FACES = 2000
REQUEST_DEG = 20.0


def _r(x: float, n: int = 3) -> float:
    return float(round(float(x), n))


def _latency(planner: SafeFallPlanner, qA, vA, n: int, seed: int) -> dict[str, float]:
    """decide() (KD-tree look-up + Eq. 5.16) on states near A: 1° and 5°/s perturbations."""
    rng = np.random.default_rng(seed)
    for _ in range(200):  # warm-up
        planner.decide(qA, vA)
    gc.collect()
    us = []
    for _ in range(n):
        q = qA + np.radians(rng.normal(0.0, 1.0, qA.shape))
        v = vA + np.radians(rng.normal(0.0, 5.0, vA.shape))
        us.append(planner.decide(q, v).decision_us)
    a = np.asarray(us)
    return {
        "p50_us": _r(np.percentile(a, 50), 1),
        "p90_us": _r(np.percentile(a, 90), 1),
        "p99_us": _r(np.percentile(a, 99), 1),
        "queries": n,
        "load_average_1min": _r(os.getloadavg()[0], 2),
        "cpus": os.cpu_count(),
    }


def report_robot(name: str, starts: int, samples: tuple[int, int], animate: bool) -> dict[str, Any]:
    """All numbers of one robot (see the module docstring)."""
    robot = load_robot(name)
    s = settings_for(robot)
    a = robot.active_idx
    vlim = robot.velocity_limit[a]
    q0, v0 = initial_state(robot)
    psi_def, qA, vA = default_fall_direction(robot, q0, v0)
    planner = SafeFallPlanner(robot)
    out: dict[str, Any] = {
        "robot": name,
        "coordinates": list(robot.coordinate_names),
        "active_joints": [robot.coordinate_names[i] for i in a],
        "velocity_limits_rad_s": vlim.tolist(),
        "effort_limits_Nm": robot.effort_limit[a].tolist(),
        "impulse_budget_Nms": (TORQUE_FACTOR * robot.effort_limit[a] * IMPULSE_DURATION).tolist(),
        "torque_factor": TORQUE_FACTOR,
        "impulse_duration_s": IMPULSE_DURATION,
        "push": {"q0_deg": list(s.q0_deg), "v0_deg_s": list(s.v0_deg_s)},
        "phi_deg": [s.phi_A_deg, s.phi_C_deg, s.phi_E_deg],
        "psi_default_deg": _r(math.degrees(psi_def)),
        "no_impulse_limit_ratios": {k: _r(v) for k, v in limit_ratios(planner, qA, vA, vA).items()},
    }
    # ------------------------------------------------------------ reachable ranges
    t0 = time.perf_counter()
    rr = reachable_range_detail(planner, qA, vA, starts=starts)
    out["range_within_limits_deg"] = [_r(rr.min_change_deg), _r(rr.max_change_deg)]
    out["range_method"] = rr.method
    out["range_time_s"] = _r(time.perf_counter() - t0, 2)
    out["range_shots"] = rr.evaluations
    t0 = time.perf_counter()
    rv = reachable_range_detail(
        planner, qA, vA, starts=starts, torque_factor=1e9, limit_braking=False
    )
    out["range_velocity_limits_only_deg"] = [_r(rv.min_change_deg), _r(rv.max_change_deg)]
    out["range_velocity_limits_only_time_s"] = _r(time.perf_counter() - t0, 2)
    # ------------------------------------------------------------ +20° request
    target = psi_def + math.radians(REQUEST_DEG)
    req: dict[str, Any] = {"desired_change_deg": REQUEST_DEG}
    t0 = time.perf_counter()
    try:
        wl = plan_within_limits(planner, qA, vA, target, starts=starts)
        req["within_limits"] = "reached"
        plan_change = REQUEST_DEG
    except UnreachableTargetError as exc:
        req["within_limits"] = "unreachable"
        req["closest_change_deg"] = _r(exc.closest_change)
        req["message"] = str(exc)
        # plan 0.1° inside the edge, so that the state at A of the simulation (equal to the
        # one here up to the integrator's tolerance) still has the target in range
        edge = float(exc.closest_change)
        plan_change = edge - math.copysign(0.1, REQUEST_DEG - edge)
        wl = plan_within_limits(
            planner,
            qA,
            vA,
            psi_def + math.radians(plan_change),
            starts=starts,
            v_plus0=jump_rr(planner, qA, vA, rr, plan_change),
        )
    req["plan_time_s"] = _r(time.perf_counter() - t0, 2)
    req["within_limits_change_deg"] = _r(wl.psi_deg - math.degrees(psi_def))
    req["within_limits_error_deg"] = _r(wl.psi_deg - math.degrees(psi_def) - REQUEST_DEG)
    req["within_limits_ratios"] = {k: _r(v) for k, v in wl.ratios.items()}
    req["within_limits_first_set_impulse_Nms"] = np.round(wl.impulse, 3).tolist()
    try:
        vp_n, shot_n, it_n, _ = planner.refine(qA, vA, target, tol_deg=0.05)
        req["unconstrained"] = {
            "reached": True,
            "change_deg": _r(math.degrees(wrap_angle(shot_n.psi_E - psi_def))),
            "error_deg": _r(math.degrees(wrap_angle(shot_n.psi_E - target))),
            "iterations": it_n,
            "limit_ratios": {k: _r(v) for k, v in limit_ratios(planner, qA, vA, vp_n).items()},
            "active_velocity_after_first_set_rad_s": np.round(vp_n[a], 3).tolist(),
            "active_velocity_at_C_rad_s": np.round(shot_n.v_C[a], 3).tolist(),
        }
    except UnreachableTargetError as exc:
        req["unconstrained"] = {
            "reached": False,
            "closest_change_deg": None
            if exc.closest is None
            else _r(math.degrees(wrap_angle(math.radians(exc.closest) - psi_def))),
            "message": str(exc),
        }
    out["request_plus20"] = req
    # ------------------------------------------------------------ simulated within-limits fall
    opts = {"impulses": "ideal", "rtol": 1e-10, "atol": 1e-10}
    info: dict[str, Any] = {}
    psi_plan = psi_def + math.radians(plan_change)

    def decide(q, v):
        t1 = time.perf_counter()
        res = plan_within_limits(planner, q, v, psi_plan, starts=starts, v_plus0=wl.v_plus)
        info.update(ms=(time.perf_counter() - t1) * 1e3, feasible=res.feasible, it=res.iterations)
        return res.v_plus[a]

    default = simulate(robot, SafeFallController(robot, "default"), q0, v0, 10.0, **opts)
    baseline = simulate(robot, SafeFallController(robot, "baseline"), q0, v0, 10.0, **opts)
    controlled = simulate(
        robot, SafeFallController(robot, "two_sets", decide), q0, v0, 10.0, **opts
    )
    md, mb, mc = (fall_metrics(robot, tr) for tr in (default, baseline, controlled))
    jumps = []
    for ev in mc.impulses:
        j = np.asarray(ev["active_velocity_jump_rad_s"])
        after = np.asarray(ev["active_velocity_after_rad_s"])
        jumps.append(
            {
                "label": ev["label"],
                "phi_deg": _r(ev["phi_deg"], 2),
                "jump_rad_s": np.round(j, 3).tolist(),
                "after_rad_s": np.round(after, 3).tolist(),
                "jump_over_limit": np.round(np.abs(j) / vlim, 3).tolist(),
                "after_over_limit": np.round(np.abs(after) / vlim, 3).tolist(),
                "impulse_Nms": np.round(ev["impulse_Nms"], 3).tolist(),
                "exceeds_velocity_limits": ev["exceeds_velocity_limits"],
            }
        )
    change_sim = math.degrees(wrap_angle(math.radians(mc.psi_final_deg - md.psi_final_deg)))
    out["simulated_within_limits_fall"] = {
        "planned_change_deg": _r(plan_change),
        "psi_default_sim_deg": _r(md.psi_final_deg),
        "psi_baseline_sim_deg": _r(mb.psi_final_deg),
        "psi_final_deg": _r(mc.psi_final_deg),
        "change_deg": _r(change_sim),
        "error_vs_plan_deg": _r(change_sim - plan_change),
        "error_vs_request_deg": _r(change_sim - REQUEST_DEG),
        "impulse_sets": jumps,
        "max_active_velocity_jump_rad_s": _r(mc.max_active_velocity_jump),
        "exceeds_velocity_limits": mc.exceeds_velocity_limits,
        "online_within_limits_plan_ms": _r(info.get("ms", math.nan), 2),
        "t_floor_s": _r(mc.t_floor),
    }
    # ------------------------------------------------------------ library + latency
    t0 = time.perf_counter()
    lib = default_library(
        robot,
        q0,
        v0,
        plan_change,
        samples=samples,
        workers=min(2, os.cpu_count() or 1),
        cache=False,
    )
    build_s = time.perf_counter() - t0
    lp = SafeFallPlanner(robot, lib)
    lp.decide(qA, vA)  # warm-up
    out["library"] = {
        "change_deg": _r(plan_change),
        "samples": list(samples),
        "size": len(lib),
        "build_time_s": _r(build_s, 2),
        "workers": min(2, os.cpu_count() or 1),
        "latency": _latency(lp, qA, vA, 2000, 0),
    }
    d = lp.decide(qA, vA)
    shot_lib = lp.shoot(qA, d.v_plus)
    out["library"]["library_only_change_deg"] = (
        _r(math.degrees(wrap_angle(shot_lib.psi_E - psi_def))) if shot_lib.ok else None
    )
    out["library"]["library_only_limit_ratios"] = {
        k: _r(v) for k, v in limit_ratios(planner, qA, vA, d.v_plus).items()
    }
    t0 = time.perf_counter()
    ws = plan_within_limits(planner, qA, vA, psi_plan, starts=starts, v_plus0=d.v_plus)
    out["library"]["within_limits_from_library_ms"] = _r((time.perf_counter() - t0) * 1e3, 1)
    out["library"]["within_limits_from_library_change_deg"] = _r(ws.psi_deg - math.degrees(psi_def))
    out["library"]["within_limits_from_library_method"] = ws.method
    # ... and with the reachable range computed offline (at the nominal state at A)
    t0 = time.perf_counter()
    wr = plan_within_limits(
        planner, qA, vA, psi_plan, starts=starts, v_plus0=d.v_plus, reachable=rr
    )
    out["library"]["within_limits_offline_range_ms"] = _r((time.perf_counter() - t0) * 1e3, 1)
    out["library"]["within_limits_offline_range_change_deg"] = _r(
        wr.psi_deg - math.degrees(psi_def)
    )
    out["library"]["within_limits_offline_range_method"] = wr.method
    # the same online step for a target in the middle of the reachable range
    mid = 0.5 * (rr.min_change_deg + rr.max_change_deg)
    t0 = time.perf_counter()
    wm = plan_within_limits(
        planner, qA, vA, psi_def + math.radians(mid), starts=starts, v_plus0=d.v_plus
    )
    out["library"]["mid_range_target_deg"] = _r(mid)
    out["library"]["mid_range_within_limits_ms"] = _r((time.perf_counter() - t0) * 1e3, 1)
    out["library"]["mid_range_within_limits_change_deg"] = _r(wm.psi_deg - math.degrees(psi_def))
    out["library"]["mid_range_within_limits_method"] = wm.method
    out["load_average_1min"] = _r(os.getloadavg()[0], 2)
    # ------------------------------------------------------------ animation
    if animate:
        from impctl.viz.animation import Ghost, Markers, animate_trajectory

        # as impctl.runners.safe_fall_animation.animate_safe_fall, with a bounding-box ghost
        markers = Markers(
            impulses=True,
            lean_line=True,
            ground=0.0,
            desired_psi=psi_def + math.radians(REQUEST_DEG),
            reference_psi=psi_def,
        )
        title = (
            f"{name}: fall direction changed by {change_sim:.2f}° within joint limits "
            f"(requested {REQUEST_DEG:+.0f}°, reachable {rr.min_change_deg:+.1f}..."
            f"{rr.max_change_deg:+.1f}°); ghost (boxes): default fall"
        )
        path = animate_trajectory(
            robot,
            controlled,
            OUT / f"{name}_fall.html",
            ghosts=[Ghost(box_ghost(robot), default, opacity=0.3, label="default fall")],
            markers=markers,
            title=title,
            label="two impulse sets within limits",
            mesh_max_faces=MESH_MAX_FACES,
        )
        out["animation"] = {
            "path": str(path.relative_to(OUT.parents[1])),
            "bytes": path.stat().st_size,
        }
    return out


def _stl_bounds(path: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """(min, max) vertex of a binary STL file, or None for an ASCII/unreadable one."""
    data = path.read_bytes()
    if len(data) < 84:
        return None
    n = int(np.frombuffer(data, "<u4", 1, 80)[0])
    if len(data) != 84 + 50 * n or n == 0:
        return None
    tri = np.frombuffer(
        data, np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), n, 84
    )
    v = tri["v"].reshape(-1, 3).astype(float)
    return v.min(axis=0), v.max(axis=0)


def box_ghost(robot):
    """The robot with every STL visual replaced by its bounding box (a light ghost).

    The default fall is drawn as a ghost next to the controlled one; drawing it with the full
    meshes would store every mesh twice (G1: 18 MB instead of 9.5 MB), so the ghost is the
    same model with each mesh's axis-aligned bounding box as its visual.
    """
    import copy
    import xml.etree.ElementTree as ET

    from impctl.robot._urdf_visuals import resolve_mesh

    root = ET.fromstring(robot.urdf_text)
    for link in root.iter("link"):
        for vis in link.findall("visual"):
            geom = vis.find("geometry")
            mesh = None if geom is None else geom.find("mesh")
            if mesh is None:
                continue
            path = resolve_mesh(str(mesh.get("filename", "")), robot.urdf_path)
            b = _stl_bounds(path) if path.suffix.lower() == ".stl" else None
            if b is None:
                link.remove(vis)
                continue
            scale = np.array([float(x) for x in (mesh.get("scale") or "1 1 1").split()])
            lo, hi = b[0] * scale, b[1] * scale
            org = vis.find("origin")
            if org is None:
                org = ET.SubElement(vis, "origin")
            xyz = np.array([float(x) for x in (org.get("xyz") or "0 0 0").split()])
            rpy = [float(x) for x in (org.get("rpy") or "0 0 0").split()]
            R = pin.rpy.rpyToMatrix(*rpy)
            org.set("xyz", " ".join(f"{x:.6g}" for x in xyz + R @ (0.5 * (lo + hi))))
            geom.remove(mesh)
            ET.SubElement(geom, "box", size=" ".join(f"{x:.6g}" for x in np.maximum(hi - lo, 1e-3)))
    ghost = copy.copy(robot)
    ghost.urdf_text = ET.tostring(root, encoding="unicode")
    return ghost


def jump_rr(planner, qA, vA, rr, change_deg):
    """Warm start for the edge of the range: its end point as a full velocity."""
    from impctl.impulse import jump_from_active_velocities, partition

    r = planner.robot
    x = rr.x_max if change_deg >= 0.5 * (rr.min_change_deg + rr.max_change_deg) else rr.x_min
    part = partition(r.mass_matrix(qA), r.passive_idx, r.active_idx)
    return jump_from_active_velocities(part, vA, x)


def _markdown(rows: list[dict[str, Any]]) -> str:
    L = [
        "# Safe fall of the example-robot-data humanoids within joint limits",
        "",
        "Generated by `PYTHONPATH=src python bench/report_erd.py` (all numbers computed). "
        f"Limits: URDF velocity limits on the active velocities after the first impulse set "
        f"and at C (= the braking jump); impulse budget |Ī_j| ≤ c·τ̄_j·Δt with c = "
        f"{TORQUE_FACTOR:g}, Δt = {IMPULSE_DURATION:g} s, for both impulse sets. "
        "φ̄_A/φ̄_C/φ̄_E and the push are the sidecars' `[safe_fall]` values.",
        "",
    ]
    for o in rows:
        req = o["request_plus20"]
        sim = o["simulated_within_limits_fall"]
        lib = o["library"]
        L += [
            f"## {o['robot']}",
            "",
            f"* active joints: {', '.join(o['active_joints'])}; velocity limits "
            f"{o['velocity_limits_rad_s']} rad/s; impulse budget "
            f"{[round(x, 2) for x in o['impulse_budget_Nms']]} N·m·s",
            f"* push (seed coordinates): q0 = {o['push']['q0_deg']}°, "
            f"q̇0 = {o['push']['v0_deg_s']}°/s",
            f"* **default fall direction** ψ = {o['psi_default_deg']}° "
            f"(limit ratios of 'no impulse': {o['no_impulse_limit_ratios']})",
            f"* **reachable range within limits**: {o['range_within_limits_deg']}° "
            f"({o['range_time_s']} s, {o['range_shots']} shots; {o['range_method']}); "
            f"velocity limits only: {o['range_velocity_limits_only_deg']}°",
        ]
        if req["within_limits"] == "reached":
            L.append(
                f"* **+20° request**: reached within limits, change "
                f"{req['within_limits_change_deg']}° (error "
                f"{req['within_limits_error_deg']}°), ratios {req['within_limits_ratios']}"
            )
        else:
            L.append(
                f"* **+20° request**: not reachable within limits; closest "
                f"{req['closest_change_deg']}° (error {req['within_limits_error_deg']}°), "
                f"ratios there {req['within_limits_ratios']}"
            )
        un = req["unconstrained"]
        if un["reached"]:
            L.append(
                f"* unconstrained Newton (`refine`): change {un['change_deg']}° in "
                f"{un['iterations']} iterations, limit ratios {un['limit_ratios']}"
            )
        else:
            L.append(
                f"* unconstrained Newton (`refine`): not reached, closest "
                f"{un['closest_change_deg']}°"
            )
        L.append(
            f"* **simulated within-limits fall** (planned change "
            f"{sim['planned_change_deg']}°): change {sim['change_deg']}° "
            f"(vs plan {sim['error_vs_plan_deg']}°, vs +20° "
            f"{sim['error_vs_request_deg']}°); exceeds velocity limits: "
            f"{sim['exceeds_velocity_limits']}; online within-limits plan "
            f"{sim['online_within_limits_plan_ms']} ms (warm start)"
        )
        L += [
            "",
            "| impulse set | φ [°] | Δv_a [rad/s] | |Δv_a|/v̄ | |v_a⁺|/v̄ | Ī [N·m·s] |",
            "|---|---|---|---|---|---|",
        ]
        for j in sim["impulse_sets"]:
            L.append(
                f"| {j['label']} | {j['phi_deg']} | {j['jump_rad_s']} | "
                f"{j['jump_over_limit']} | {j['after_over_limit']} | {j['impulse_Nms']} |"
            )
        L += [
            "",
            f"* **library**: {lib['size']} states ({lib['samples'][0]}×{lib['samples'][1]} "
            f"samples) built in {lib['build_time_s']} s on {lib['workers']} workers; online "
            f"decision (look-up + Eq. 5.16) p50 {lib['latency']['p50_us']} µs, p90 "
            f"{lib['latency']['p90_us']} µs, p99 {lib['latency']['p99_us']} µs over "
            f"{lib['latency']['queries']} perturbed states (load average "
            f"{lib['latency']['load_average_1min']} on {lib['latency']['cpus']} CPUs); "
            f"library-only change {lib['library_only_change_deg']}° (ratios "
            f"{lib['library_only_limit_ratios']}); within-limits correction from the "
            f"library's answer: {lib['within_limits_from_library_change_deg']}° in "
            f"{lib['within_limits_from_library_ms']} ms "
            f"({lib['within_limits_from_library_method']}), with the range computed offline "
            f"{lib['within_limits_offline_range_change_deg']}° in "
            f"{lib['within_limits_offline_range_ms']} ms "
            f"({lib['within_limits_offline_range_method']}); for the mid-range target "
            f"{lib['mid_range_target_deg']}°: {lib['mid_range_within_limits_change_deg']}° in "
            f"{lib['mid_range_within_limits_ms']} ms ({lib['mid_range_within_limits_method']})",
        ]
        if "animation" in o:
            mb = o["animation"]["bytes"] / 1e6
            L.append(f"* animation: `{o['animation']['path']}` ({mb:.2f} MB)")
        L.append("")
    return "\n".join(L)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS))
    ap.add_argument("--starts", type=int, default=12, help="SLSQP starts of the range")
    ap.add_argument("--samples", default="128x16", help="library samples FLOORxBRAKE")
    ap.add_argument("--no-animate", action="store_true")
    args = ap.parse_args(argv)
    fb = tuple(int(x) for x in args.samples.split("x"))
    OUT.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in args.robots:
        t0 = time.perf_counter()
        rows.append(report_robot(name, args.starts, fb, not args.no_animate))
        print(f"{name}: done in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    (OUT / "report.json").write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
    (OUT / "report.md").write_text(_markdown(rows), encoding="utf-8")
    print((OUT / "report.md").read_text(encoding="utf-8"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
