"""One call that runs the safe-fall experiment of Sec. 5.5 on any robot (CLI, scenario, tests).

The libraries it uses come from :mod:`~impctl.safe_fall.library.builders` (re-exported here).

It simulates, from the same initial state, the default fall, the one-brake baseline and the
two-impulse-set algorithm, and returns their trajectories and the metrics the CLI writes
(``psi_default_deg``, ``psi_final_deg``, ``change_deg``, ``error_deg``, impulses,
``max_active_velocity_jump``, ``online_decision_us`` (the first call) and
``online_decision_warm_us`` (the median of repeats) ...).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from impctl.angles import wrap_angle
from impctl.errors import LibraryError, StateError, UnreachableTargetError
from impctl.safe_fall.library.offline import (
    Library,
)
from impctl.safe_fall.library.region import (
    region_from_meta,
)
from impctl.safe_fall.limits.within_limits import plan_within_limits
from impctl.safe_fall.point_foot.nominal import change_not_reached, default_fall_direction
from impctl.safe_fall.point_foot.online import SafeFallPlanner
from impctl.safe_fall.point_foot.planner import SafeFallController, fall_metrics
from impctl.safe_fall.point_foot.settings import settings_for
from impctl.simulate import SimOptions, simulate

if TYPE_CHECKING:
    from impctl.robot import Robot
from impctl.safe_fall.library.builders import (
    DEFAULT_SAMPLES,
    default_library,
    default_library_and_planner,
    range_library,
    region_library,
)

__all__ = [
    "SafeFallRun",
    "run_safe_fall",
    "default_library",
    "range_library",
    "region_library",
    "initial_state",
    "DEFAULT_SAMPLES",
]

FloatArray = NDArray[np.float64]

#: Repeats of the online decision timed after the first call (``online_decision_warm_us``):
#: the first call runs on cold caches and costs 5-10 times the steady state.
WARM_REPEATS = 25


def initial_state(robot: Robot, q_deg=None, v_deg_s=None) -> tuple[FloatArray, FloatArray]:
    """Initial state in the robot's coordinates from seed-coordinate degrees (Eq. 5.18).

    Defaults to the sidecar's ``[safe_fall] q0_deg / v0_deg_s``.

    Raises:
        StateError: Missing, wrong length or non-finite.
    """
    s = settings_for(robot)
    qd = s.q0_deg if q_deg is None else q_deg
    vd = s.v0_deg_s if v_deg_s is None else v_deg_s
    if qd is None or vd is None:
        raise StateError(
            f"no initial state for {robot.name}: set [safe_fall] q0_deg and v0_deg_s in its "
            "sidecar, or give a state file ('impctl safe-fall run ROBOT --state FILE', with "
            "q_deg and v_deg_s)"
        )
    qs = np.radians(np.asarray(qd, float))
    vs = np.radians(np.asarray(vd, float))
    if qs.shape != (robot.nq,) or vs.shape != (robot.nv,):
        raise StateError(
            f"state of {robot.name} needs {robot.nq} angles and {robot.nv} velocities "
            f"({', '.join(robot.seed_coordinates)}), got {qs.size} and {vs.size}"
        )
    if not (np.all(np.isfinite(qs)) and np.all(np.isfinite(vs))):
        raise StateError(f"state of {robot.name} contains NaN or infinity")
    q, v = robot.from_seed(qs, vs)
    return robot.check_state(q, v)


def _check_initial_state(library: Library, q0: FloatArray, v0: FloatArray) -> None:
    """Refuse a library built from another initial state (its target is relative to it).

    A region library accepts every initial state inside its box.

    Raises:
        LibraryError: The library's recorded q0/v0 differ from this run's.
        OutsideRegionError: Outside a region library's box.
    """
    env = region_from_meta(
        library.meta, len(q0), len(v0), len(library.vB[0]) - int(library.vC.shape[1])
    )
    if env is not None:
        env.check_initial(q0, v0)
        return
    lq, lv = library.meta.get("q0"), library.meta.get("v0")
    if lq is None or lv is None:
        return
    try:
        lq_a = np.asarray(lq, dtype=float)
        lv_a = np.asarray(lv, dtype=float)
        same = (
            lq_a.shape == q0.shape
            and lv_a.shape == v0.shape
            and bool(np.all(np.abs(lq_a - q0) <= 1e-9))
            and bool(np.all(np.abs(lv_a - v0) <= 1e-9))
        )
    except (TypeError, ValueError):
        same = False
    if not same:
        raise LibraryError(
            "the library was built from another initial state (q0 = "
            + ", ".join(f"{math.degrees(float(x)):.3f}" for x in np.ravel(np.asarray(lq, float)))
            + " deg); this run starts at "
            + ", ".join(f"{math.degrees(float(x)):.3f}" for x in q0)
            + " deg: build a library for this state ('impctl safe-fall plan ... --state FILE')"
        )


def _change_of(psi_deg: float | None, psi_default_deg: float) -> float | None:
    """Change of direction [deg] of a landing direction relative to the default fall."""
    if psi_deg is None:
        return None
    return math.degrees(wrap_angle(math.radians(psi_deg - psi_default_deg)))


@dataclass
class SafeFallRun:
    """Trajectories and metrics of the three falls."""

    robot: Robot
    default: Any
    baseline: Any
    controlled: Any
    metrics: dict[str, Any]
    library: Library | None = None
    notes: list[str] = field(default_factory=list)


def _tolerance_deg(within_limits: bool, refine: bool) -> float | None:
    """The landing tolerance [deg] of the planner that chose the first set (None: no correction).

    Read from the defaults of :meth:`SafeFallPlanner.refine` and :func:`plan_within_limits`
    (``tol_deg``), the values :func:`run_safe_fall` runs them with.
    """
    import inspect

    if within_limits:
        return float(inspect.signature(plan_within_limits).parameters["tol_deg"].default)
    if refine:
        return float(inspect.signature(SafeFallPlanner.refine).parameters["tol_deg"].default)
    return None


def run_safe_fall(
    robot: Robot,
    q0: FloatArray,
    v0: FloatArray,
    *,
    change_deg: float | None = None,
    library: Library | None = None,
    refine: bool = True,
    realisation: str = "ideal",
    gain: float = 1e4,
    samples: tuple[int, int] = DEFAULT_SAMPLES,
    workers: int | None = None,
    progress: bool = False,
    cache: bool = True,
    within_limits: bool = False,
    torque_factor: float = 10.0,
    impulse_duration: float = 0.02,
    lookup: str = "planes",
) -> SafeFallRun:
    """Simulate the default fall, the baseline and the two-impulse-set algorithm.

    Args:
        robot: The robot.
        q0: Initial configuration (robot coordinates) [rad].
        v0: Initial velocity [rad/s].
        change_deg: Desired change of the fall direction relative to the default fall [deg]
            (needed unless ``library`` is given; then the library's target is used).
        library: A library built for this robot; None builds the default one (cached).
        refine: Apply impctl's shooting correction after the library look-up.
        realisation: "ideal" or "high-gain" impulses in the simulation.
        gain: High-gain k [1/s].
        samples: Size of the default library (floor states, braking velocities).
        workers: Worker processes for the default library (default: up to 2).
        progress: Progress bar on stderr while building.
        cache: Reuse / store the default library in the user's cache directory.
        within_limits: Choose the first impulse set within the URDF's velocity limits and the
            torque budget |Ī| ≤ torque_factor · effort · impulse_duration
            (:func:`~impctl.safe_fall.limits.within_limits.plan_within_limits`, warm-started by the
            library's answer) instead of the unconstrained shooting correction.
        torque_factor: c of the torque budget (with ``within_limits``).
        impulse_duration: Δt [s] of the torque budget (with ``within_limits``).
        lookup: The library look-up before any correction: "planes" (impctl's tangent-plane
            solve) or "nearest" (the seed's Step B.1–B.2). The metrics also report the seed's
            Eq. (5.15) nearest state (``seed_metric_change_deg``) and the nearest state in the
            invariant metric (``nearest_invariant_change_deg``), each without correction.

    Raises:
        UnreachableTargetError: The requested direction cannot be reached (closest attached).
        LibraryError: Empty or stale library.
        StateError: Bad initial state.
    """
    q0, v0 = robot.check_state(q0, v0)
    if change_deg is not None and not -180.0 < change_deg <= 180.0:
        raise UnreachableTargetError(
            f"change of fall direction must be in (-180, 180] deg, got {change_deg}"
        )
    if change_deg is None and library is None:
        raise LibraryError("give a change of direction or a library")
    opts = SimOptions(impulses=realisation, gain=gain, rtol=1e-10, atol=1e-10)
    # one planner without a library (the default fall, the nominal fall, the limits' check)
    # and one on the library: each built once, the default fall computed once
    shooter = SafeFallPlanner(robot)
    fall = default_fall_direction(robot, q0, v0, shooter)
    psi_def, qA, vA = fall
    wl_opts: dict[str, Any] = {
        "torque_factor": torque_factor,
        "impulse_duration": impulse_duration,
        "psi_reference": psi_def,
    }
    if within_limits and change_deg is not None:
        # refuse a target outside the range reachable within the limits before building a
        # library (whose nominal fall uses the unconstrained Newton correction)
        plan_within_limits(
            shooter,
            qA,
            vA,
            wrap_angle(psi_def + math.radians(change_deg)),
            **wl_opts,
        )
    planner: SafeFallPlanner | None = None
    if library is None:
        library, planner = default_library_and_planner(
            robot,
            q0,
            v0,
            float(change_deg or 0.0),
            samples=samples,
            workers=workers,
            progress=progress,
            cache=cache,
            lookup=lookup,
            planner=shooter,
            default_fall=fall,
        )
    _check_initial_state(library, q0, v0)
    if library.is_range:
        if change_deg is None:
            raise LibraryError(
                "this library serves a range of changes "
                f"{library.meta.get('change_range_deg')} deg: give the change (--change)"
            )
        target = wrap_angle(psi_def + math.radians(change_deg))
    elif change_deg is None:
        target = library.target_psi
        change_deg = math.degrees(wrap_angle(target - psi_def))
    elif abs(wrap_angle(library.target_psi - psi_def - math.radians(change_deg))) > math.radians(
        1e-6
    ):
        raise LibraryError(
            f"library target psi = {math.degrees(library.target_psi):.3f} deg, but the default "
            f"fall lands at "
            f"{math.degrees(psi_def):.3f} deg and the change requested is {change_deg} deg: "
            "rebuild the library for this change and initial state"
        )
    else:
        target = library.target_psi
    if planner is None:
        planner = SafeFallPlanner(robot, library, lookup=lookup)
    planner.request(target)  # a request the library does not serve: one line, before anything
    info: dict[str, Any] = {}

    def decide(q: FloatArray, v: FloatArray) -> FloatArray:
        d = planner.decide(q, v, target)
        info["lookup_used"] = d.lookup
        # the seed's own Step B.1-B.2 (nearest state, Eq. 5.15 distance, Eq. 5.16) and the
        # nearest state in impctl's invariant metric, reported beside the chosen look-up
        for name, metric in (("seed_metric", "seed"), ("nearest_invariant", "invariant")):
            other = SafeFallPlanner(robot, library, metric=metric, lookup="nearest")
            so = other.shoot(q, other.decide(q, v, target).v_plus)
            info[f"psi_{name}_deg"] = math.degrees(so.psi_E) if so.ok else None
        # the first call pays for cold caches; the steady state is the median of repeats
        warm = [planner.decide(q, v, target).decision_us for _ in range(WARM_REPEATS)]
        info.update(
            decision_in_region=d.in_region,
            decision_us=d.decision_us,
            decision_warm_us=float(np.median(warm)),
            library_index=d.library_index,
            library_distance=d.distance,
            residual=d.residual,
        )
        vp = d.v_plus
        shot = planner.shoot(q, vp)
        info["psi_library_only_deg"] = math.degrees(shot.psi_E) if shot.ok else None
        if within_limits:
            t0 = time.perf_counter()
            wl = plan_within_limits(planner, q, v, target, v_plus0=vp, **wl_opts)
            vp = wl.v_plus
            info.update(
                refine_ms=(time.perf_counter() - t0) * 1e3,
                refine_iterations=wl.iterations,
                refine_history_deg=wl.history_deg,
                limit_ratios=wl.ratios,
                within_limits_method=wl.method,
            )
        elif refine:
            t0 = time.perf_counter()
            try:
                vp, shot, it, hist = planner.refine_best(q, v, target, vp)
            except UnreachableTargetError as exc:
                asked = math.degrees(wrap_angle(target - psi_def))
                raise change_not_reached(robot.name, psi_def, asked, exc) from exc
            info.update(
                refine_ms=(time.perf_counter() - t0) * 1e3,
                refine_iterations=it,
                refine_history_deg=hist,
            )
        return vp[robot.active_idx]

    default = simulate(robot, SafeFallController(robot, "default"), q0, v0, 10.0, options=opts)
    baseline = simulate(robot, SafeFallController(robot, "baseline"), q0, v0, 10.0, options=opts)
    ctrl = SafeFallController(robot, "two_sets", decide)
    controlled = simulate(robot, ctrl, q0, v0, 10.0, options=opts)
    md, mb, mc = (fall_metrics(robot, tr) for tr in (default, baseline, controlled))
    psi_default = md.psi_final_deg
    achieved = math.degrees(wrap_angle(math.radians(mc.psi_final_deg - psi_default)))
    metrics: dict[str, Any] = {
        "robot": robot.name,
        "psi_default_deg": psi_default,
        "psi_baseline_deg": mb.psi_final_deg,
        "baseline_change_deg": math.degrees(
            wrap_angle(math.radians(mb.psi_final_deg - psi_default))
        ),
        "psi_final_deg": mc.psi_final_deg,
        "desired_change_deg": float(change_deg),
        "change_deg": achieved,
        "error_deg": achieved - float(change_deg),
        "library_only_change_deg": _change_of(info.get("psi_library_only_deg"), psi_default),
        "library_only_lookup": info.get("lookup_used", lookup),
        "seed_metric_change_deg": _change_of(info.get("psi_seed_metric_deg"), psi_default),
        "nearest_invariant_change_deg": _change_of(
            info.get("psi_nearest_invariant_deg"), psi_default
        ),
        "impulses": mc.impulses,
        "baseline_impulses": mb.impulses,
        "max_active_velocity_jump": mc.max_active_velocity_jump,
        "max_active_velocity_jump_deg_s": math.degrees(mc.max_active_velocity_jump),
        "velocity_limits_rad_s": robot.velocity_limit[robot.active_idx].tolist(),
        "exceeds_velocity_limits": mc.exceeds_velocity_limits,
        "online_decision_us": info.get("decision_us"),
        "online_decision_warm_us": info.get("decision_warm_us"),
        "decision_in_region": info.get("decision_in_region"),
        "refine_ms": info.get("refine_ms", 0.0),
        "refine_iterations": info.get("refine_iterations", 0),
        "library_size": len(library),
        "library_distance": info.get("library_distance"),
        "t_floor_default_s": md.t_floor,
        "t_floor_controlled_s": mc.t_floor,
        "realisation": realisation,
        "refined": refine,
        "within_limits": within_limits,
        # how close the plan lands by construction [deg]: the shooting correction's or the
        # within-limits SQP's tolerance on |psi_E - psi*| (None: the library's answer alone)
        "tolerance_deg": _tolerance_deg(within_limits, refine),
        "torque_factor": torque_factor if within_limits else None,
        "impulse_duration_s": impulse_duration if within_limits else None,
        "limit_ratios": info.get("limit_ratios"),
    }
    return SafeFallRun(robot, default, baseline, controlled, metrics, library)
