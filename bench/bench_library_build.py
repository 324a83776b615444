"""Safe-fall library build (Step A): throughput, landing error, and scaling on Dask.

Run on demand (not a test)::

    PYTHONPATH=src python bench/bench_library_build.py                 # about 2 min
    PYTHONPATH=src python bench/bench_library_build.py --part dask     # scheduler + worker pair
    PYTHONPATH=src python bench/bench_library_build.py --profile       # cProfile of one build

* ``throughput``: the same library (humanoid7, +20°, ``--build FLOOR BRAKE`` Sobol samples)
  built by the one-at-a-time integrator (``method="scalar"``, rtol 1e-7: the build as it was
  before the batch integrator) and by the batch integrator (``method="batch"``, the default,
  rtol 2e-8), on 1 and 2 local worker processes. The four builds are interleaved round-robin
  ``--repeats`` times, so load changes hit them alike; medians are printed with the ratio to the
  scalar build on 1 worker. Solutions per CPU second (this process and its reaped children) are
  printed too: on a loaded machine they are the steadier number.
* ``landing``: the landing error of each library: ``--landing`` of its states at B are sent
  forward through the algorithm's second half (free fall to φ̄_C, braking with v_a = 0, locked
  fall to φ̄_E) with DOP853 at rtol 1e-11, and the direction ψ at the floor is compared with
  the target ψ* and the floor configuration with the stored one.
* ``dask``: a real ``dask scheduler`` and ``dask worker --nworkers N --nthreads 1`` on
  127.0.0.1 (subprocesses of this script), the same build with N = 1 and 2 worker processes.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import math
import os
import pstats
import resource
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import replace

import numpy as np

from impctl.impulse import jump_from_active_velocities, partition
from impctl.robot import load_robot
from impctl.safe_fall.library.offline import Library, LibrarySpec, build_library
from impctl.safe_fall.point_foot.flow import FallFlow
from impctl.safe_fall.point_foot.nominal import nominal_fall
from impctl.safe_fall.run import initial_state

BUILDS = (  # (label, method, rtol, workers)
    ("scalar rtol 1e-7, 1 worker (before)", "scalar", 1e-7, 1),
    ("scalar rtol 1e-7, 2 workers (before)", "scalar", 1e-7, 2),
    ("batch rtol 2e-8, 1 worker", "batch", 2e-8, 1),
    ("batch rtol 2e-8, 2 workers", "batch", 2e-8, 2),
)


def _cpu() -> float:
    me = resource.getrusage(resource.RUSAGE_SELF)
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + ch.ru_utime + ch.ru_stime


def landing_errors(robot, lib: Library, k: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """|ψ_E − ψ*| [deg] and max |q_E − q_E,lib| [rad] of k library states sent forward."""
    flow = FallFlow(robot, rtol=1e-11, max_step=0.01)
    s = lib.meta["settings"]
    phi_C, phi_E = math.radians(s["phi_C_deg"]), math.radians(s["phi_E_deg"])
    rows = np.random.default_rng(seed).choice(len(lib), size=min(k, len(lib)), replace=False)
    dpsi, dq = [], []
    for i in rows:
        c = flow.to_phi(lib.qB[i], lib.vB[i], phi_C, t_max=1.0)
        if c is None:
            dpsi.append(np.inf)
            dq.append(np.inf)
            continue
        part = partition(robot.mass_matrix(c.q), robot.passive_idx, robot.active_idx)
        braked = jump_from_active_velocities(part, c.v, np.zeros(robot.na))
        e = flow.to_phi(c.q, braked, phi_E, locked=True, t_max=1.0)
        if e is None:
            dpsi.append(np.inf)
            dq.append(np.inf)
            continue
        dpsi.append(abs(math.degrees(math.remainder(flow.psi(e.q) - lib.target_psi, math.tau))))
        dq.append(float(np.abs(e.q - lib.qE[i]).max()))
    return np.array(dpsi), np.array(dq)


def _spec(robot, floor: int, brake: int) -> LibrarySpec:
    q0, v0 = initial_state(robot)
    nf = nominal_fall(robot, q0, v0, 20.0)
    return LibrarySpec(
        math.degrees(nf.psi_target),
        floor,
        brake,
        tuple(nf.q_E),
        tuple(nf.v_E),
        tuple(nf.v_C_active),
    )


def throughput(robot, spec: LibrarySpec, repeats: int, k_landing: int) -> None:
    """Interleaved builds; medians, ratios, landing errors."""
    print(f"== library build, humanoid7 +20 deg, {spec.n_floor}x{spec.n_brake} samples ==")
    print(f"(load average at start {os.getloadavg()[0]:.1f}; {os.cpu_count()} cores)")
    wall: dict[str, list[float]] = {b[0]: [] for b in BUILDS}
    cpu: dict[str, list[float]] = {b[0]: [] for b in BUILDS}
    libs: dict[str, Library] = {}
    for _ in range(repeats):
        for label, method, rtol, workers in BUILDS:
            c0, t0 = _cpu(), time.perf_counter()
            lib = build_library(robot, replace(spec, rtol=rtol), workers=workers, method=method)
            wall[label].append(time.perf_counter() - t0)
            cpu[label].append(_cpu() - c0)
            libs[label] = lib
    base = BUILDS[0][0]
    n_base = len(libs[base])
    rate_base = n_base / float(np.median(wall[base]))
    print("| build | solutions | median s | solutions/s | ratio | solutions per CPU-s |")
    print("|---|---|---|---|---|---|")
    for label, *_ in BUILDS:
        n = len(libs[label])
        med = float(np.median(wall[label]))
        print(
            f"| {label} | {n} | {med:.2f} | {n / med:.0f} | {n / med / rate_base:.2f} | "
            f"{n / float(np.median(cpu[label])):.0f} |"
        )
    if k_landing:
        print(f"\nlanding error of {k_landing} states per library (forward at rtol 1e-11):")
        print("| build | median abs(dpsi) deg | max abs(dpsi) deg | median dqE rad | max dqE rad |")
        print("|---|---|---|---|---|")
        for label in (BUILDS[0][0], BUILDS[2][0]):
            dpsi, dq = landing_errors(robot, libs[label], k_landing)
            print(
                f"| {label} | {np.median(dpsi):.1e} | {dpsi.max():.1e} | {np.median(dq):.1e} | "
                f"{dq.max():.1e} |"
            )


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def _dask_pair(nworkers: int) -> Iterator[tuple[str, int]]:
    """A ``dask scheduler`` and a ``dask worker`` with ``nworkers`` processes on loopback."""
    from dask.distributed import Client

    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ)
    procs = [
        subprocess.Popen(
            ["dask", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        procs.append(
            subprocess.Popen(
                [
                    "dask",
                    "worker",
                    addr,
                    "--nworkers",
                    str(nworkers),
                    "--nthreads",
                    "1",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                ],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(addr, timeout=5) as client:
                    client.wait_for_workers(nworkers, timeout=max(1.0, deadline - time.monotonic()))
                    client.run(
                        lambda: __import__("impctl.safe_fall.library.offline")
                    )  # warm imports
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        yield addr, procs[1].pid
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def dask_scaling(robot, spec: LibrarySpec, repeats: int) -> None:
    """The same build on a real scheduler + worker pair with 1 and 2 worker processes."""
    print(f"\n== Dask: dask scheduler + dask worker on 127.0.0.1, {spec.n_floor}x{spec.n_brake} ==")
    print(f"(load average at start {os.getloadavg()[0]:.1f}; {os.cpu_count()} cores)")
    local = build_library(robot, spec, workers=1)
    import psutil

    rates = {}
    for nw in (1, 2):
        with _dask_pair(nw) as (addr, nanny_pid):
            build_library(robot, spec, scheduler=addr)  # warm-up (imports on the workers)
            tree = psutil.Process(nanny_pid)

            def worker_cpu(tree=tree) -> float:
                procs = [tree, *tree.children(recursive=True)]
                return sum(sum(p.cpu_times()[:2]) for p in procs)

            times, cpus = [], []
            for _ in range(repeats):
                c0, t0 = worker_cpu(), time.perf_counter()
                lib = build_library(robot, spec, scheduler=addr)
                times.append(time.perf_counter() - t0)
                cpus.append(worker_cpu() - c0)
            same = np.array_equal(lib.qB, local.qB) and np.array_equal(lib.index, local.index)
            med = float(np.median(times))
            rates[nw] = len(lib) / med
            print(
                f"dask worker --nworkers {nw}: {len(lib)} solutions in {med:.2f} s (median of "
                f"{repeats}) = {rates[nw]:.0f} solutions/s; ratio vs 1 worker "
                f"{rates[nw] / rates[1]:.2f}; {len(lib) / float(np.median(cpus)):.0f} solutions "
                f"per worker CPU-s; identical to the local build: {same}"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--part", choices=("throughput", "dask", "all"), default="all")
    ap.add_argument("--build", type=int, nargs=2, default=[128, 16], help="floor x brake")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--landing", type=int, default=100, help="states per landing check")
    ap.add_argument("--profile", action="store_true", help="cProfile one batch build and exit")
    args = ap.parse_args()
    robot = load_robot("humanoid7")
    spec = _spec(robot, *args.build)
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        build_library(robot, spec, workers=1)
        prof.disable()
        pstats.Stats(prof, stream=sys.stdout).sort_stats("tottime").print_stats(20)
        return
    if args.part in ("throughput", "all"):
        throughput(robot, spec, args.repeats, args.landing)
    if args.part in ("dask", "all"):
        dask_scaling(robot, spec, args.repeats)


if __name__ == "__main__":
    main()
