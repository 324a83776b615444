"""Step A of the safe-fall algorithm: the offline library of states at B (Sec. 5.4).

Over 400 lines: building, hashing and loading a library belong together.

For a target fall direction ψ* (absolute, in the world frame):

A.1  sample *floor configurations* at E — the active joint angles, the free passive angles and
     the passive velocities; the yaw and tilt joints are solved so that the lean line lies on
     the floor (φ = φ̄_E) pointing at ψ* — and integrate **backward** with the active joints
     locked until φ = φ̄_C: the state D;
A.2  for a range of active velocities θ̇_C, undo the braking impulse, Eq. (5.14):
     v_p,C = v_p,D − M̂₁⁻¹(q_D) M̂₂(q_D) θ̇_C, v_a,C = θ̇_C (q unchanged): the state C;
A.3  integrate **backward** in free fall from C until φ = φ̄_A: the state B.

Every B reached this way falls, under the algorithm's second half (free fall to φ̄_C, brake,
locked to the floor), exactly onto a floor configuration pointing at ψ* (Remark 5.4.1).

Sampling is a scrambled Sobol sequence (seeded, so the library is reproducible) over boxes
centred on a *nominal* solution: impctl first solves the nominal fall (from the seed's initial
state, or the user's) by forward shooting (:meth:`SafeFallPlanner.refine`), and samples floor
states and braking velocities around its floor state and its active velocities at C. The
library then covers the neighbourhood of the nominal fall — falls from perturbed initial
states — which is what it is for: answering in microseconds when the fall is detected.

The library is an ``.npz`` file loaded with ``allow_pickle=False``; its metadata (JSON) holds
the robot's hash (URDF + sidecar + locked joints), the φ̄ angles, the target, the sampling box
and sizes, and the build time. Loading it for another robot or other parameters is refused.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from impctl._io import atomic_write
from impctl._parallel import dask_client, process_pool, resolve_workers
from impctl.errors import LibraryError
from impctl.safe_fall.library.backward import (
    ChunkJob,
    floor_configuration,
    reference_floor_state,
    sampling_halfwidths,
    solve_chunk,
)
from impctl.safe_fall.library.libfile import FORMAT_VERSION, MAX_LIBRARY_BYTES, read_library_file
from impctl.safe_fall.library.region import region_from_meta
from impctl.safe_fall.point_foot.settings import settings_for

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "Library",
    "LibrarySpec",
    "build_libraries",
    "build_library",
    "floor_configuration",
    "load_library",
    "reference_floor_state",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LibrarySpec:
    """What a library is built from (everything that goes into its metadata).

    Attributes:
        target_psi_deg: Absolute fall direction ψ* at the floor [deg].
        n_floor: Number of floor configurations sampled at E (step A.1).
        n_brake: Number of active-velocity samples at C per floor configuration (A.2).
        centre_q: Reference floor configuration (before rotation to ψ*) [rad].
        centre_v: Reference floor velocity [rad/s].
        centre_vC: Centre of the active velocities sampled at C [rad/s] (default zeros).
        seed: Seed of the scrambled Sobol sequence.
        rtol: Integrator tolerance of the backward flows (2e-8: chosen by the measured landing
            error, which is then below the one-at-a-time integrator's at 1e-7;
            ``bench/README.md``).
        halfwidths: Half-widths of the sampling box (active angles [deg], free passive angles
            [deg], passive velocities at E [deg/s], active velocities at C [deg/s]); None: the
            robot's ``[safe_fall]`` settings. Region libraries use a box fitted to the spread of
            their nominal falls.
    """

    target_psi_deg: float
    n_floor: int
    n_brake: int
    centre_q: tuple[float, ...]
    centre_v: tuple[float, ...]
    centre_vC: tuple[float, ...] | None = None
    seed: int = 0
    rtol: float = 2e-8
    extra: dict[str, Any] = field(default_factory=dict)
    halfwidths: tuple[float, float, float, float] | None = None


@dataclass
class Library:
    """A safe-fall library: states at B (and where they came from) plus metadata.

    Attributes:
        qB, vB: States at B, shape (N, n) each.
        qE, vE: Their floor states, shape (N, n).
        vC: Active velocities at C (before braking), shape (N, n_a).
        index: Index of each solution in the Sobol design (for reproducibility checks).
        tBE: Time from B to the floor [s].
        meta: Metadata (robot hash, φ̄ angles, target, sampling box and sizes, build time...).
        psiE: Landing direction of each state [rad], shape (N,): the target for a library of
            one direction (the default), each row's own target for a range library.
        planes: The look-up's tangent planes, one per state (``centre``, ``normals``,
            ``solve`` and the ``neighbours`` and ``velocity_scale`` of the fit; see
            :func:`impctl.safe_fall.point_foot.online.attach_planes`), or None; saved with the
            library.
    """

    qB: FloatArray
    vB: FloatArray
    qE: FloatArray
    vE: FloatArray
    vC: FloatArray
    index: NDArray[np.int_]
    tBE: FloatArray
    meta: dict[str, Any]
    psiE: FloatArray | None = None
    planes: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        if self.psiE is None:
            self.psiE = np.full(len(self.qB), math.radians(float(self.meta["target_psi_deg"])))

    def __len__(self) -> int:
        return int(self.qB.shape[0])

    @property
    def is_range(self) -> bool:
        """Whether the library serves a range of requested directions (one ψ_E per state)."""
        return self.meta.get("psi_range_deg") is not None

    @property
    def region(self):
        """The region of initial states it serves (None: built from one initial state).

        A :class:`~impctl.safe_fall.library.region.RegionEnvelope`, checked as the loader does.
        """
        nv = int(self.qB.shape[1])
        return region_from_meta(self.meta, nv, nv, nv - int(self.vC.shape[1]))

    @property
    def target_psi(self) -> float:
        """Target fall direction ψ* [rad]."""
        return math.radians(float(self.meta["target_psi_deg"]))

    def save(self, path: str | Path) -> Path:
        """Write the library atomically (temp file in the same directory, then rename)."""
        path = Path(path)
        device = path.exists() and not path.is_file()  # /dev/null, a FIFO: written through
        if path.suffix != ".npz" and not device:
            path = (
                path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
            )

        def write(tmp: Path) -> None:
            from impctl.safe_fall.library.libfile import write_library_file

            arrays = {k: getattr(self, k) for k in ("qB", "vB", "qE", "vE", "vC", "index", "tBE")}
            arrays["psiE"] = self.psiE
            meta = dict(self.meta)
            if self.planes is not None:
                for k in ("centre", "normals", "solve"):
                    arrays[f"planes_{k}"] = self.planes[k]
                meta["planes"] = {k: self.planes[k] for k in ("neighbours", "velocity_scale")}
            with open(tmp, "wb") as fh:
                write_library_file(fh, arrays, meta)

        return atomic_write(path, write)


def load_library(
    path: str | Path,
    robot: Robot | None = None,
    *,
    expect: dict[str, Any] | None = None,
    max_bytes: int = MAX_LIBRARY_BYTES,
) -> Library:
    """Load a library that distrusts its file, and check it fits ``robot`` (and ``expect``).

    The file is verified before use (:mod:`~impctl.safe_fall.library.libfile`: members, sizes and
    ``.npy`` headers against the metadata before any array is read, a size cap, CRC, the hash
    of arrays and metadata, finiteness); then the robot's description hash, its ``nv``/``na``
    and its safe-fall settings are compared with the library's.

    Args:
        path: The ``.npz`` file.
        robot: The robot it must have been built for (None: no robot checks).
        expect: Metadata values it must have (e.g. ``{"target_psi_deg": 20.0}``).
        max_bytes: Cap on the uncompressed size [bytes].

    Raises:
        LibraryError: Missing, corrupt, edited, oversized, empty, or built for another robot
            or other parameters (one line naming the mismatch).
    """
    path = Path(path)
    if not path.is_file():
        raise LibraryError(f"library file not found: {path}")
    arrays, meta = read_library_file(path, max_bytes=max_bytes)
    meta.pop("arrays", None)
    for key in ("target_psi_deg",):
        val = meta.get(key)
        if not isinstance(val, (int, float)) or not math.isfinite(val):
            raise LibraryError(f"{path}: metadata {key} = {val!r} is not a finite number")
    if not isinstance(meta.get("settings", {}), dict):
        raise LibraryError(f"{path}: metadata settings is not a table")
    planes = meta.pop("planes", None)
    if planes is not None:  # checked by the reader: the arrays are there, sizes and hash hold
        planes = {
            **{k: arrays.pop(f"planes_{k}") for k in ("centre", "normals", "solve")},
            "neighbours": int(planes["neighbours"]),
            "velocity_scale": float(planes["velocity_scale"]),
        }
    lib = Library(meta=meta, planes=planes, **arrays)
    nv = int(lib.qB.shape[1])
    region_from_meta(meta, nv, nv, nv - int(lib.vC.shape[1]))  # a malformed region: refused
    if len(lib) == 0:
        raise LibraryError(
            f"{path}: the library is empty (no state at B was found); rebuild it "
            "with more samples or wider sampling ranges"
        )
    if robot is not None:
        if (meta.get("nv"), meta.get("na")) != (robot.nv, robot.na):
            raise LibraryError(
                f"{path} was built for robot {meta.get('robot')!r} with {meta.get('nv')} "
                f"coordinates ({meta.get('na')} active); {robot.name} has {robot.nv} "
                f"({robot.na} active): rebuild it with 'impctl safe-fall plan'"
            )
        if meta.get("robot_hash") != robot.description_hash():
            raise LibraryError(
                f"{path} was built for robot {meta.get('robot')!r} with another description "
                f"(hash {str(meta.get('robot_hash'))[:12]}…); {robot.name} has hash "
                f"{robot.description_hash()[:12]}…: rebuild it with 'impctl safe-fall plan'"
            )
        try:
            current = settings_for(robot).as_dict()
        except Exception:  # noqa: BLE001 - reported by the planner itself
            current = None
        if current is not None:
            built = meta.get("settings", {})
            for key, want in current.items():
                have = built.get(key)
                if isinstance(want, tuple):
                    have = tuple(have) if isinstance(have, list) else have
                if have != want:
                    raise LibraryError(
                        f"{path} was built with {key} = {have}, the robot's settings say "
                        f"{want}: rebuild the library"
                    )
    for key, want in (expect or {}).items():
        have = meta.get(key)
        if isinstance(want, float) and isinstance(have, (int, float)):
            ok = abs(float(have) - want) <= 1e-9
        else:
            ok = have == want
        if not ok:
            raise LibraryError(f"{path} was built for {key} = {have}, requested {want}: rebuild it")
    return lib


def _progress_printer(total: int) -> Callable[[int], None]:
    state = {"done": 0, "t0": time.perf_counter()}
    tty = sys.stderr.isatty()

    def update(k: int) -> None:
        state["done"] += k
        d = state["done"]
        frac = d / total if total else 1.0
        bar = "#" * int(30 * frac)
        el = time.perf_counter() - state["t0"]
        line = f"\rlibrary [{bar:<30}] {d}/{total} floor states  {el:5.1f} s"
        if tty or d == total:
            sys.stderr.write(line + ("\n" if d == total else ""))
            sys.stderr.flush()

    return update


def build_library(
    robot: Robot,
    spec: LibrarySpec,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    chunk: int | None = None,
    progress: bool | Callable[[int], None] = False,
    method: str = "batch",
) -> Library:
    """Build a safe-fall library (Step A) with local processes or a Dask cluster.

    Args:
        robot: The robot (its URDF and sidecar paths are sent to the workers).
        spec: Target, sample sizes, sampling centre, seed.
        workers: Local worker processes (1: in this process; capped at the machine's cores, with
            a warning, unless a scheduler is given). They exit when this process dies.
        scheduler: ``tcp://HOST:PORT`` of a Dask scheduler: the same chunks run there instead.
            A malformed address raises :class:`~impctl.errors.ParallelError` at once, an
            unreachable one :class:`~impctl.errors.SchedulerError` within seconds.
        chunk: Floor samples per task (each task integrates its chunk × ``n_brake`` states as
            one batch). None: two tasks per local worker, 16 to 64 floor samples each (larger
            batches cost less per state: 1.17× the solutions per CPU second at 64 than at 16),
            and 16 on Dask. The library does not depend on it.
        progress: True for a progress bar on stderr, or a callable receiving increments.
        method: ``"batch"`` integrates the braked states of a chunk together (A.3,
            :func:`~impctl.safe_fall.point_foot._batch_flow.free_fall_to_phi_batch`); ``"scalar"``
            one at a
            time through :meth:`FallFlow.to_phi` (the reference the benchmark compares with).

    Returns:
        The library; identical (same rows, same order) whatever ``workers``/``scheduler``.
    """
    return build_libraries(
        robot,
        [spec],
        workers=workers,
        scheduler=scheduler,
        chunk=chunk,
        progress=progress,
        method=method,
    )[0]


def build_libraries(
    robot: Robot,
    specs: list[LibrarySpec],
    *,
    workers: int = 1,
    scheduler: str | None = None,
    chunk: int | None = None,
    progress: bool | Callable[[int], None] = False,
    method: str = "batch",
) -> list[Library]:
    """:func:`build_library` for several specs at once: one pool (or cluster) for all chunks.

    A region library has one spec per (initial state, direction), hundreds of small libraries;
    one pool for all of them avoids starting workers hundreds of times, and with at least two
    specs per worker each task is one spec's chunk of up to 64 floor samples (the cheaper
    batches) unless ``chunk`` says otherwise. Each library is the one
    :func:`build_library` returns for its spec (``build_seconds`` is the whole set's wall time,
    shared in proportion to the floor samples).
    """
    s = settings_for(robot)
    for spec in specs:
        if spec.n_floor < 1 or spec.n_brake < 1:
            raise LibraryError(
                f"n_floor and n_brake must be ≥ 1, got {spec.n_floor}, {spec.n_brake}"
            )
        if spec.halfwidths is not None and (
            len(spec.halfwidths) != 4
            or not all(math.isfinite(x) and x >= 0.0 for x in spec.halfwidths)
        ):
            raise LibraryError(
                f"sampling half-widths {spec.halfwidths}: need 4 finite numbers >= 0 "
                "(active angles, free passive angles [deg], velocities [deg/s], at C [deg/s])"
            )
    workers, note = resolve_workers(workers, scheduler=scheduler)
    if note:
        warnings.warn(note, RuntimeWarning, stacklevel=2)
    if method not in ("batch", "scalar"):
        raise LibraryError(f"unknown library build method {method!r}; valid: batch, scalar")
    if chunk is not None and chunk < 1:
        raise LibraryError(f"chunk must be >= 1 floor sample, got {chunk}")
    t_start = time.perf_counter()
    p, a = robot.passive_idx, robot.active_idx
    d_floor = len(a) + (len(p) - 2) + len(p)
    jobs: list[ChunkJob] = []
    owner: list[int] = []
    for which, spec in enumerate(specs):
        ch = chunk
        if ch is None and len(specs) >= 2 * workers and not scheduler:
            ch = min(64, spec.n_floor)  # enough tasks already: the larger batches
        elif ch is None:
            ch = 16 if scheduler else max(16, min(64, -(-spec.n_floor // (2 * workers))))
        from scipy.stats import qmc  # seconds to import: only where a library is built

        floor_u = qmc.Sobol(d_floor, scramble=True, seed=spec.seed).random(spec.n_floor)
        brake_u = qmc.Sobol(len(a), scramble=True, seed=spec.seed + 1).random(spec.n_brake)
        for i in range(0, spec.n_floor, ch):
            jobs.append(
                ChunkJob(
                    urdf=str(robot.urdf_path),
                    sidecar=str(robot.sidecar.path) if robot.sidecar.path else None,
                    locked=tuple(sorted(robot.locked.items())),
                    settings=s.as_dict(),
                    floor_rows=floor_u[i : i + ch].tolist(),
                    brake_rows=brake_u.tolist(),
                    psi_target=math.radians(spec.target_psi_deg),
                    centre_q=list(spec.centre_q),
                    centre_v=list(spec.centre_v),
                    centre_vC=(
                        list(spec.centre_vC) if spec.centre_vC is not None else [0.0] * len(a)
                    ),
                    first_index=i,
                    rtol=spec.rtol,
                    method=method,
                    halfwidths=spec.halfwidths,
                )
            )
            owner.append(which)
    total_floor = sum(spec.n_floor for spec in specs)
    update = (
        progress if callable(progress) else (_progress_printer(total_floor) if progress else None)
    )
    results: list[dict[str, Any]] = []
    if scheduler:
        with dask_client(scheduler) as client:
            from dask.distributed import as_completed

            futures = client.map(solve_chunk, jobs, pure=False)
            order = {f.key: i for i, f in enumerate(futures)}
            slots: list[dict[str, Any] | None] = [None] * len(jobs)
            for fut in as_completed(futures):
                slots[order[fut.key]] = fut.result()
                if update:
                    update(len(jobs[order[fut.key]].floor_rows))
            results = [r for r in slots if r is not None]
    elif workers > 1:
        with process_pool(workers) as ex:
            for job, res in zip(jobs, ex.map(solve_chunk, jobs)):
                results.append(res)
                if update:
                    update(len(job.floor_rows))
    else:
        for job in jobs:
            results.append(solve_chunk(job))
            if update:
                update(len(job.floor_rows))
    build_s = time.perf_counter() - t_start
    n = robot.nv
    libs: list[Library] = []
    for which, spec in enumerate(specs):
        mine = [r for r, o in zip(results, owner) if o == which]
        cat = {
            key: (np.concatenate([r[key] for r in mine]) if mine else np.zeros((0, n)))
            for key in ("qB", "vB", "qE", "vE", "vC", "index", "tBE")
        }
        meta = {
            "format": FORMAT_VERSION,
            "robot": robot.name,
            "robot_hash": robot.description_hash(),
            "settings": s.as_dict(),
            "target_psi_deg": float(spec.target_psi_deg),
            "n_floor": spec.n_floor,
            "n_brake": spec.n_brake,
            "seed": spec.seed,
            "rtol": spec.rtol,
            "method": method,
            "centre_q": list(spec.centre_q),
            "centre_v": list(spec.centre_v),
            "centre_vC": list(spec.centre_vC) if spec.centre_vC is not None else None,
            "halfwidths": list(sampling_halfwidths(s, spec.halfwidths)),
            "n_solutions": int(len(cat["qB"])),
            "build_seconds": build_s * spec.n_floor / max(total_floor, 1),
            "workers": workers,
            "scheduler": scheduler,
            "built_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            **spec.extra,
        }
        libs.append(Library(meta=meta, **cat))  # type: ignore[arg-type]
    return libs
