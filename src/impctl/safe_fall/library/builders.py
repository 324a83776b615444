"""The libraries a safe-fall run uses: one per request (cached), per range, per region.

Over 400 lines: the three builders share the cache key, the Step A spec around a nominal fall
and the worker pool; the region builder's nominal-fall jobs run in that pool.

A library for one request is cached; a range library serves every change in [LO, HI]; a region
library serves them from every initial state of a box.

Each is the offline Step A of Sec. 5.4 (:func:`~impctl.safe_fall.library.offline.build_library`)
around
nominal falls solved by shooting (:mod:`~impctl.safe_fall.point_foot.nominal`); the cache key
covers the
robot, its settings, the initial state, the request, the sample sizes, the library format and
the impctl version.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from impctl._parallel import process_pool
from impctl._paths import cache_dir
from impctl._version import __version__
from impctl.angles import wrap_angle
from impctl.errors import ImpctlError, LibraryError, StateError, UnreachableTargetError
from impctl.safe_fall.library.backward import sampling_halfwidths
from impctl.safe_fall.library.offline import (
    FORMAT_VERSION,
    Library,
    LibrarySpec,
    build_libraries,
    build_library,
    load_library,
)
from impctl.safe_fall.library.region import (
    InitialRegion,
    RegionEnvelope,
    linear_extent,
)
from impctl.safe_fall.point_foot.lookup import invariant_features
from impctl.safe_fall.point_foot.nominal import default_fall_direction, nominal_fall
from impctl.safe_fall.point_foot.online import SafeFallPlanner, attach_planes
from impctl.safe_fall.point_foot.settings import settings_for

if TYPE_CHECKING:
    from impctl.robot import Robot


FloatArray = NDArray[np.float64]

#: Default library size (floor states × braking velocities) for `--change` without a library.
DEFAULT_SAMPLES = (128, 16)


def _library_key(robot: Robot, q0, v0, change_deg: float, samples: tuple[int, int]) -> str:
    """Cache key: package version, library format, robot, settings, state, request, size."""
    h = hashlib.sha256()
    h.update(f"impctl {__version__} library format {FORMAT_VERSION}\0".encode())
    h.update(robot.description_hash().encode())
    h.update(json.dumps(settings_for(robot).as_dict(), sort_keys=True).encode())
    h.update(
        json.dumps(
            [np.round(q0, 12).tolist(), np.round(v0, 12).tolist(), change_deg, list(samples)]
        ).encode()
    )
    return h.hexdigest()[:24]


def _spec_around(nf, samples: tuple[int, int], rng_seed: int, extra=None) -> LibrarySpec:
    """The Step A sampling of a library centred on the nominal fall ``nf`` (A.1-A.3)."""
    return LibrarySpec(
        target_psi_deg=math.degrees(nf.psi_target),
        n_floor=samples[0],
        n_brake=samples[1],
        centre_q=tuple(nf.q_E),
        centre_v=tuple(nf.v_E),
        centre_vC=tuple(nf.v_C_active),
        seed=rng_seed,
        extra=dict(extra or {}),
    )


def default_library(
    robot: Robot,
    q0: FloatArray,
    v0: FloatArray,
    change_deg: float,
    *,
    samples: tuple[int, int] = DEFAULT_SAMPLES,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    cache: bool = True,
    rng_seed: int = 0,
) -> Library:
    """Build (or load from the user's cache) the library for a change of direction.

    The sampling boxes are centred on the nominal fall solved by shooting
    (:func:`~impctl.safe_fall.point_foot.nominal.nominal_fall`).
    """
    lib, _ = default_library_and_planner(
        robot,
        q0,
        v0,
        change_deg,
        samples=samples,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        cache=cache,
        rng_seed=rng_seed,
    )
    return lib


def default_library_and_planner(
    robot: Robot,
    q0: FloatArray,
    v0: FloatArray,
    change_deg: float,
    *,
    samples: tuple[int, int] = DEFAULT_SAMPLES,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    cache: bool = True,
    rng_seed: int = 0,
    lookup: str = "planes",
    planner: SafeFallPlanner | None = None,
    default_fall: tuple[float, FloatArray, FloatArray] | None = None,
) -> tuple[Library, SafeFallPlanner]:
    """:func:`default_library` and the planner on it, each built once.

    The planner on the library (``lookup``) is the one that fits its tangent planes before it
    is cached, so a run does not build a second one to fit them.

    Args:
        robot: The robot.
        q0: Initial configuration [rad].
        v0: Initial velocity [rad/s].
        change_deg: The change of direction from the default fall [deg].
        samples: Floor states and braking velocities of the library.
        workers: Worker processes (default: up to 2).
        scheduler: A Dask scheduler address, if any.
        progress: A progress bar on stderr.
        cache: Reuse / store the library in the user's cache directory.
        rng_seed: Seed of the Sobol scramble.
        lookup: The look-up of the planner on the library.
        planner: A planner without a library for the nominal fall (default: a new one).
        default_fall: The default fall from (q0, v0), if already computed
            (:func:`~impctl.safe_fall.point_foot.nominal.default_fall_direction`).

    Raises:
        LibraryError: The library came out empty.
    """
    path = (
        cache_dir()
        / "safe_fall"
        / f"{robot.name}-{_library_key(robot, q0, v0, change_deg, samples)}.npz"
    )
    try:
        cached = cache and path.is_file()
    except OSError:  # e.g. an unreadable cache directory: bypass it
        cached = False
    if cached:
        try:
            lib = load_library(path, robot)
            return lib, SafeFallPlanner(robot, lib, lookup=lookup)
        except LibraryError as exc:  # damaged or stale entry: heal it (rebuild, replace)
            warnings.warn(
                f"ignoring the cached library {path} ({exc}); rebuilding it",
                RuntimeWarning,
                stacklevel=2,
            )
    nf = nominal_fall(robot, q0, v0, change_deg, planner=planner, default_fall=default_fall)
    spec = _spec_around(
        nf,
        samples,
        rng_seed,
        extra={
            "change_deg": change_deg,
            "psi_default_deg": math.degrees(nf.psi_default),
            "q0": list(map(float, q0)),
            "v0": list(map(float, v0)),
        },
    )
    w = workers if workers is not None else min(2, os.cpu_count() or 1)
    lib = build_library(robot, spec, workers=w, scheduler=scheduler, progress=progress)
    if len(lib) == 0:
        raise LibraryError(
            f"the library for {robot.name} came out empty: no sampled floor state falls back to "
            "phi_A; widen the [safe_fall] sampling ranges or raise --samples"
        )
    # the look-up's tangent planes travel with the library: the planner fits them into it
    on_library = SafeFallPlanner(robot, lib, lookup=lookup)
    if lookup != "planes":
        attach_planes(robot, lib)
    if cache:
        try:
            lib.save(path)
        except (OSError, ImpctlError) as exc:  # read-only or invalid cache dir: keep the result
            warnings.warn(
                f"cannot write the library cache {path} ({exc}); "
                "the library is used without caching it",
                RuntimeWarning,
                stacklevel=2,
            )
    return lib, on_library


def range_library(
    robot: Robot,
    q0: FloatArray,
    v0: FloatArray,
    change_lo_deg: float,
    change_hi_deg: float,
    *,
    step_deg: float = 5.0,
    samples: tuple[int, int] = (64, 16),
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    rng_seed: int = 0,
    region: InitialRegion | None = None,
) -> Library:
    """One library serving every change of direction in [lo, hi] (impctl, beyond the seed).

    The requested changes lo, lo + step, …, hi each get their nominal fall and a library of
    ``samples`` centred on it (Step A, as :func:`default_library`); the union carries each
    state's landing direction (``psiE``), so the tangent-plane look-up
    (:mod:`~impctl.safe_fall.point_foot.lookup`) interpolates between them and the online step
    picks the
    request at decision time. ``meta["coverage"]`` lists, per change, the states found (0 and
    the reason where the change is unreachable from the initial state).

    With ``region``, the library serves the changes from every initial state of the region
    instead (:func:`region_library`).

    Raises:
        LibraryError: The range is empty or inverted, or no change in it could be built.
    """
    if not (
        math.isfinite(change_lo_deg) and math.isfinite(change_hi_deg) and math.isfinite(step_deg)
    ):
        raise LibraryError("--range and its step must be finite numbers of degrees")
    if not -180.0 < change_lo_deg < change_hi_deg <= 180.0 or step_deg <= 0.0:
        raise LibraryError(
            f"range of changes [{change_lo_deg}, {change_hi_deg}] deg (step {step_deg}): need "
            "-180 < LO < HI <= 180 and a positive step"
        )
    n_steps = int(math.ceil((change_hi_deg - change_lo_deg) / step_deg - 1e-9))
    if n_steps > 360:
        raise LibraryError(f"--range with step {step_deg} deg makes {n_steps} libraries (max 360)")
    w = workers if workers is not None else min(2, os.cpu_count() or 1)
    if region is not None:
        lib = region_library(
            robot,
            q0,
            v0,
            change_lo_deg,
            change_hi_deg,
            region,
            step_deg=step_deg,
            samples=samples,
            workers=w,
            scheduler=scheduler,
            progress=progress,
            rng_seed=rng_seed,
        )
        attach_planes(robot, lib)  # the look-up's tangent planes travel with the library
        return lib
    span = change_hi_deg - change_lo_deg
    changes = [change_lo_deg + span * k / n_steps for k in range(n_steps + 1)]
    parts: list[Library] = []
    coverage: list[dict[str, Any]] = []
    psi_default = None
    for k, ch in enumerate(changes):
        try:
            nf = nominal_fall(robot, q0, v0, ch)
        except UnreachableTargetError as exc:
            coverage.append({"change_deg": ch, "states": 0, "reason": str(exc)})
            continue
        psi_default = math.degrees(nf.psi_default)
        spec = _spec_around(nf, samples, rng_seed)
        lib = build_library(robot, spec, workers=w, scheduler=scheduler, progress=progress)
        lib.index = lib.index + k * samples[0] * samples[1]
        coverage.append({"change_deg": ch, "states": len(lib)})
        if len(lib):
            parts.append(lib)
    if not parts or psi_default is None:
        raise LibraryError(
            f"no change in [{change_lo_deg}, {change_hi_deg}] deg could be built for {robot.name}"
            + (f": {coverage[0].get('reason')}" if coverage else "")
        )
    psi = np.concatenate([p.psiE for p in parts])  # type: ignore[misc]
    centre = float(np.mean(psi))
    psi = centre + np.array([wrap_angle(x - centre) for x in psi])
    meta = dict(parts[0].meta)
    for key in ("target_psi_deg", "centre_q", "centre_v", "centre_vC", "build_seconds"):
        meta.pop(key, None)
    meta.update(
        target_psi_deg=math.degrees(centre),
        psi_range_deg=[math.degrees(float(psi.min())), math.degrees(float(psi.max()))],
        change_range_deg=[change_lo_deg, change_hi_deg],
        change_step_deg=(change_hi_deg - change_lo_deg) / n_steps,
        psi_default_deg=psi_default,
        coverage=coverage,
        n_solutions=int(len(psi)),
        build_seconds=float(sum(p.meta["build_seconds"] for p in parts)),
        q0=list(map(float, q0)),
        v0=list(map(float, v0)),
    )
    cat = {
        key: np.concatenate([getattr(p, key) for p in parts])
        for key in ("qB", "vB", "qE", "vE", "vC", "index", "tBE")
    }
    lib = Library(
        cat["qB"], cat["vB"], cat["qE"], cat["vE"], cat["vC"], cat["index"], cat["tBE"], meta, psi
    )
    attach_planes(robot, lib)  # the look-up's tangent planes travel with the library
    return lib


def region_library(
    robot: Robot,
    q0: FloatArray,
    v0: FloatArray,
    change_lo_deg: float,
    change_hi_deg: float,
    region: InitialRegion,
    *,
    step_deg: float = 5.0,
    samples: tuple[int, int] = (64, 8),
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    rng_seed: int = 0,
) -> Library:
    """A range library over a region of initial states (:mod:`~impctl.safe_fall.library.region`).

    The region's ``n_states`` initial states (centre first) each fall to φ̄_A. The built
    directions are absolute, ψ_j on a grid of spacing ≤ ``step_deg`` from
    min ψ_default + lo to max ψ_default + hi over the sampled states, so that every change in
    [lo, hi] from every sampled state is a direction the library serves. For each ψ_j and each
    initial state the nominal fall is solved by shooting from its state at A (warm-started by
    the centre's solution for ψ_j, then from no impulse), and Step A samples ``samples``
    solutions around it in a box ``region.box_scale`` times the robot's half-widths. The
    states of one ψ_j form one sheet of the look-up, whatever initial state they come from.

    ``meta["coverage"]`` lists, per built direction, the initial states whose nominal fall was
    solved and the states found; ``meta["region"]`` the box and the envelope at A;
    ``meta["changes_covered_deg"]`` the changes served from every initial state of the box
    (by the default directions' extent over the box: the samples' and their linear fit's).

    Raises:
        LibraryError: The centre does not fall, or no direction could be built.
    """
    t0 = time.perf_counter()
    planner = SafeFallPlanner(robot)
    starts = region.sample(q0, v0, rng_seed)
    falls: list[tuple[float, FloatArray, FloatArray]] = []
    starts_ok: list[tuple[FloatArray, FloatArray]] = []
    for k, (q, v) in enumerate(starts):
        try:
            q, v = robot.check_state(q, v)
            falls.append(default_fall_direction(robot, q, v))
            starts_ok.append((q, v))
        except (UnreachableTargetError, StateError) as exc:
            if k == 0:
                raise LibraryError(f"the region's centre does not fall: {exc}") from exc
    psi_c = falls[0][0]
    rel = np.array([wrap_angle(f[0] - psi_c) for f in falls])
    offsets = np.array([region.offsets(q0, v0, q, v) for q, v in starts_ok])
    # the default direction over the whole box (samples and their linear fit), so that the
    # changes from initial states between the samples are served too
    rel_lo, rel_hi = (float(x) for x in linear_extent(rel, offsets))
    abs_lo = psi_c + rel_lo + math.radians(change_lo_deg)
    abs_hi = psi_c + rel_hi + math.radians(change_hi_deg)
    n_t = int(math.ceil(math.degrees(abs_hi - abs_lo) / step_deg - 1e-9))
    if n_t > 360:
        raise LibraryError(f"the region needs {n_t} built directions (max 360): a larger --step")
    targets = [abs_lo + (abs_hi - abs_lo) * j / n_t for j in range(n_t + 1)]
    s = settings_for(robot)
    box = tuple(region.box_scale * x for x in sampling_halfwidths(s, None))
    specs: list[LibrarySpec] = []
    coverage: list[dict[str, Any]] = []
    solved_by: list[list[int]] = []
    # the centre's nominal fall per direction (from no impulse), then every other initial
    # state's, warm-started by it (in worker processes: the shooting is most of the work)
    warm: list[list[float] | None] = []
    for t in targets:
        try:
            warm.append(planner.refine(falls[0][1], falls[0][2], t)[0].tolist())
        except UnreachableTargetError:
            warm.append(None)
    w = max(1, workers or 1)
    others = list(range(1, len(falls)))
    per_task = max(1, -(-len(others) // (4 * w)))
    jobs = [
        _NominalJob(
            urdf=str(robot.urdf_path),
            sidecar=str(robot.sidecar.path) if robot.sidecar.path else None,
            locked=tuple(sorted(robot.locked.items())),
            states=[(falls[k][1].tolist(), falls[k][2].tolist()) for k in others[i : i + per_task]],
            targets=list(targets),
            warm=warm,
        )
        for i in range(0, len(others), per_task)
    ]
    centre_job = _NominalJob("", None, (), [], list(targets), warm)
    solved: list[list[tuple[list[float], list[float], list[float]] | None]]
    solved = [_solve_nominals(centre_job, robot, [(falls[0][1], falls[0][2])])[0]]
    if w > 1 and len(jobs) > 1:
        with process_pool(min(w, len(jobs))) as ex:
            for res in ex.map(_solve_nominals, jobs):
                solved.extend(res)
    else:
        for job in jobs:
            solved.extend(_solve_nominals(job, robot))
    for j, t in enumerate(targets):
        done: list[int] = []
        for k, rows in enumerate(solved):
            sol = rows[j]
            if sol is None:
                continue
            done.append(k)
            specs.append(
                LibrarySpec(
                    target_psi_deg=math.degrees(t),
                    n_floor=samples[0],
                    n_brake=samples[1],
                    centre_q=tuple(sol[0]),
                    centre_v=tuple(sol[1]),
                    centre_vC=tuple(sol[2]),
                    seed=rng_seed + 2 * k,
                    halfwidths=box,  # type: ignore[arg-type]
                )
            )
        solved_by.append(done)
        coverage.append(
            {
                "psi_deg": math.degrees(t),
                "change_deg": math.degrees(t - psi_c),
                "initial_states": len(done),
                "states": 0,
            }
        )
    nominal_s = time.perf_counter() - t0
    libs = build_libraries(
        robot, specs, workers=workers or 1, scheduler=scheduler, progress=progress
    )
    parts: list[Library] = []
    i = 0
    per = samples[0] * samples[1]
    for j, done in enumerate(solved_by):
        for _ in done:
            lib = libs[i]
            lib.index = lib.index + i * per
            coverage[j]["states"] += len(lib)
            if len(lib):
                parts.append(lib)
            i += 1
    if not parts:
        raise LibraryError(
            f"no direction for the changes [{change_lo_deg}, {change_hi_deg}] deg could be "
            f"built over the region for {robot.name}"
        )
    # the changes served from every initial state of the box: the built directions (with
    # states) around its default direction, whose extent over the box is [rel_lo, rel_hi]
    built = [c["psi_deg"] for c in coverage if c["states"] > 0]
    psi_lo, psi_hi = math.radians(min(built)), math.radians(max(built))
    cov_lo = math.degrees(psi_lo - psi_c - rel_lo)
    cov_hi = math.degrees(psi_hi - psi_c - rel_hi)
    n_p = len(robot.passive_idx)
    z = invariant_features(robot, np.array([f[1] for f in falls]), np.array([f[2] for f in falls]))
    envelope = RegionEnvelope.from_states_at_A(region, q0, v0, z[:, : robot.nq + n_p], offsets)
    psi = np.concatenate([p.psiE for p in parts])  # type: ignore[misc]
    meta = dict(parts[0].meta)
    for key in ("target_psi_deg", "centre_q", "centre_v", "centre_vC", "build_seconds", "seed"):
        meta.pop(key, None)
    build_s = time.perf_counter() - t0 - nominal_s
    meta.update(
        target_psi_deg=math.degrees(float(np.mean(psi))),
        psi_range_deg=[math.degrees(float(psi.min())), math.degrees(float(psi.max()))],
        change_range_deg=[change_lo_deg, change_hi_deg],
        change_step_deg=math.degrees(abs_hi - abs_lo) / n_t,
        changes_covered_deg=[cov_lo, cov_hi],
        psi_default_deg=math.degrees(psi_c),
        psi_default_spread_deg=[math.degrees(rel_lo), math.degrees(rel_hi)],
        coverage=coverage,
        region=envelope.to_meta(),
        initial_states_falling=len(falls),
        seed=rng_seed,
        n_solutions=int(len(psi)),
        nominal_seconds=nominal_s,
        build_seconds=build_s,
        q0=list(map(float, q0)),
        v0=list(map(float, v0)),
    )
    qB, vB, qE, vE, vC, index, tBE = (
        np.concatenate([getattr(p, key) for p in parts])
        for key in ("qB", "vB", "qE", "vE", "vC", "index", "tBE")
    )
    return Library(qB, vB, qE, vE, vC, index, tBE, meta, psiE=psi)


@dataclass(frozen=True)
class _NominalJob:
    """Nominal falls of some initial states of a region, for every built direction."""

    urdf: str
    sidecar: str | None
    locked: tuple[tuple[str, float], ...]
    states: list[tuple[list[float], list[float]]]  # (q, v) at A
    targets: list[float]  # [rad]
    warm: list[list[float] | None]  # the centre's v⁺ per target (warm start)


def _solve_nominals(
    job: _NominalJob, robot: Robot | None = None, states=None
) -> list[list[tuple[list[float], list[float], list[float]] | None]]:
    """Per state and target: the nominal fall's (q_E, v_E, active v_C), or None (unreachable).

    Shooting (:meth:`SafeFallPlanner.refine`) from the state at A, warm-started by the
    centre's solution for the target, then from no impulse.
    """
    if robot is None:
        from impctl.safe_fall.library.backward import robot_from_job

        robot = robot_from_job(job)  # type: ignore[arg-type]
    planner = SafeFallPlanner(robot)
    a = robot.active_idx
    out = []
    for qA, vA in states if states is not None else job.states:
        qA, vA = np.asarray(qA, float), np.asarray(vA, float)
        rows: list[tuple[list[float], list[float], list[float]] | None] = []
        for t, w in zip(job.targets, job.warm):
            shot = None
            tries = ([np.asarray(w, float)] if w is not None else []) + [None]
            for start in tries:
                try:
                    _, shot, _, _ = planner.refine(qA, vA, t, start)
                    break
                except UnreachableTargetError:
                    shot = None
            if shot is None or shot.q_E is None or shot.v_E is None or shot.v_C is None:
                rows.append(None)
            else:
                rows.append((shot.q_E.tolist(), shot.v_E.tolist(), shot.v_C[a].tolist()))
        out.append(rows)
    return out
