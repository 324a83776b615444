"""Building safe-fall libraries fast and safely: the batch flow, worker pools, Dask, killed runs."""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from impctl._io import atomic_write, remove_stale_temporaries
from impctl._parallel import machine_cores, parse_scheduler, resolve_workers
from impctl.cli import main
from impctl.errors import ParallelError, SchedulerError
from impctl.impulse import jump_from_active_velocities, partition
from impctl.robot import load_robot
from impctl.safe_fall.library.offline import LibrarySpec, build_library
from impctl.safe_fall.point_foot._batch_flow import free_fall_to_phi_batch
from impctl.safe_fall.point_foot.flow import FallFlow
from impctl.safe_fall.point_foot.nominal import nominal_fall
from impctl.safe_fall.run import initial_state

SRC = Path(__file__).resolve().parents[1] / "src"


@pytest.fixture(scope="module")
def robot():
    return load_robot("humanoid7")


@pytest.fixture(scope="module")
def spec(robot):
    nf = nominal_fall(robot, *initial_state(robot), -12.0)
    return LibrarySpec(
        math.degrees(nf.psi_target),
        8,
        4,
        tuple(nf.q_E),
        tuple(nf.v_E),
        tuple(nf.v_C_active),
        seed=11,
    )


def _braked_states(robot, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """States at C as step A.2 makes them: a floor state locked back to phi_C, then braked."""
    rng = np.random.default_rng(seed)
    flow = FallFlow(robot, rtol=1e-10)
    q0, v0 = initial_state(robot)
    a = flow.to_phi(q0, v0, math.radians(30.0))
    v = a.v.copy()
    v[robot.active_idx] = 0.0
    e = flow.to_phi(a.q, v, math.radians(90.0), locked=True)
    d = flow.to_phi(e.q, e.v, math.radians(70.0), locked=True, backward=True)
    part = partition(robot.mass_matrix(d.q), robot.passive_idx, robot.active_idx)
    qs, vs = [], []
    for _ in range(n):
        vC = jump_from_active_velocities(part, d.v, rng.uniform(-2.0, 2.0, robot.na))
        qs.append(d.q)
        vs.append(vC)
    return np.array(qs), np.array(vs)


@pytest.mark.parametrize("seed", [0, 1])
def test_batch_free_fall_matches_one_at_a_time(robot, seed):
    """Step A.3 in a batch lands where FallFlow.to_phi lands, on phi_A to round-off."""
    q, v = _braked_states(robot, 12, seed)
    ref = FallFlow(robot, rtol=1e-12, max_step=0.05)
    phi_A = math.radians(30.0)
    flow = FallFlow(robot)
    got = free_fall_to_phi_batch(flow, q, v, phi_A, backward=True, t_max=0.5, rtol=1e-10)
    for qi, vi, b in zip(q, v, got):
        r = ref.to_phi(qi, vi, phi_A, backward=True, t_max=0.5)
        assert (r is None) == (b is None)
        if b is None:
            continue
        assert flow.phi(b.q) == pytest.approx(phi_A, abs=1e-12)
        assert b.dt == pytest.approx(r.dt, abs=1e-8)
        np.testing.assert_allclose(b.q, r.q, atol=1e-7)
        np.testing.assert_allclose(b.v, r.v, atol=1e-6)
        # and the flow is reversible: forward from B for the same time returns to C
        fwd = ref.to_phi(b.q, b.v, math.radians(70.0), t_max=0.5)
        np.testing.assert_allclose(fwd.q, qi, atol=1e-6)


def test_batch_result_does_not_depend_on_the_batch(robot):
    """A state's solution is bit-for-bit the same alone, in a sub-batch or in the whole batch."""
    q, v = _braked_states(robot, 10, 2)
    flow = FallFlow(robot)
    phi_A = math.radians(30.0)
    full = free_fall_to_phi_batch(flow, q, v, phi_A, backward=True, t_max=0.5)
    rows = [1, 4, 7]
    part = free_fall_to_phi_batch(flow, q[rows], v[rows], phi_A, backward=True, t_max=0.5)
    for i, p in zip(rows, part):
        alone = free_fall_to_phi_batch(flow, q[i : i + 1], v[i : i + 1], phi_A, backward=True)[0]
        for other in (p, alone):
            assert (full[i] is None) == (other is None)
            if other is not None:
                assert full[i].dt == other.dt
                assert np.array_equal(full[i].q, other.q) and np.array_equal(full[i].v, other.v)


def test_batch_free_fall_on_another_robot():
    """The batch flow is robot-agnostic: the planar five-link biped toppling about its foot."""
    biped = load_robot("biped5")
    flow = FallFlow(biped, rtol=1e-12)
    rng = np.random.default_rng(5)
    q = biped.neutral() + rng.uniform(-0.05, 0.05, (6, biped.nq))
    v = rng.uniform(-0.3, 0.3, (6, biped.nv))
    phi0 = np.array([flow.phi(qi) for qi in q])
    target = float(np.max(phi0)) + math.radians(5.0)
    got = free_fall_to_phi_batch(flow, q, v, target, t_max=2.0, rtol=1e-10)
    assert sum(b is not None for b in got) >= 3
    for qi, vi, b in zip(q, v, got):
        r = flow.to_phi(qi, vi, target, t_max=2.0)
        assert (r is None) == (b is None)
        if b is not None:
            assert b.dt == pytest.approx(r.dt, abs=1e-8)
            np.testing.assert_allclose(b.q, r.q, atol=1e-7)


def test_batch_free_fall_edge_cases(robot):
    flow = FallFlow(robot)
    q, v = _braked_states(robot, 2, 3)
    on = free_fall_to_phi_batch(flow, q, v, flow.phi(q[0]), backward=True)
    assert on[0].dt == 0.0 and np.array_equal(on[0].q, q[0])
    # too little time: no crossing within t_max gives None, as FallFlow.to_phi does
    short = free_fall_to_phi_batch(flow, q, v, math.radians(30.0), backward=True, t_max=1e-3)
    assert short == [None, None]
    assert flow.to_phi(q[1], v[1], math.radians(30.0), backward=True, t_max=1e-3) is None
    assert free_fall_to_phi_batch(flow, q[:0], v[:0], 0.5) == []


def test_batch_library_lands_on_target_and_equals_scalar_rows(robot, spec):
    """Remark 5.4.1 for the batch build; same rows as the one-at-a-time build."""
    lib = build_library(robot, spec)
    ref = build_library(robot, spec, method="scalar")
    assert len(lib) > 0
    np.testing.assert_array_equal(lib.index, ref.index)
    np.testing.assert_allclose(lib.qB, ref.qB, atol=1e-5)
    flow = FallFlow(robot, rtol=1e-11, max_step=0.01)
    for i in range(0, len(lib), max(1, len(lib) // 5)):
        c = flow.to_phi(lib.qB[i], lib.vB[i], math.radians(70.0), t_max=1.0)
        np.testing.assert_allclose(c.v[robot.active_idx], lib.vC[i], atol=1e-6)
        part = partition(robot.mass_matrix(c.q), robot.passive_idx, robot.active_idx)
        braked = jump_from_active_velocities(part, c.v, np.zeros(robot.na))
        e = flow.to_phi(c.q, braked, math.radians(90.0), locked=True, t_max=1.0)
        assert abs(math.remainder(flow.psi(e.q) - lib.target_psi, math.tau)) < 1e-7
        np.testing.assert_allclose(e.q, lib.qE[i], atol=1e-6)
    with pytest.raises(Exception, match="valid: batch, scalar"):
        build_library(robot, spec, method="rk4")
    # the chunk size (the batch) changes nothing, bit for bit
    for chunk in (1, 5):
        other = build_library(robot, spec, chunk=chunk)
        assert np.array_equal(other.qB, lib.qB) and np.array_equal(other.vB, lib.vB)
    with pytest.raises(Exception, match="chunk must be >= 1"):
        build_library(robot, spec, chunk=0)


# ----------------------------------------------------------------------------- workers
def test_workers_are_checked_and_capped():
    cores = machine_cores()
    assert resolve_workers(None) == (min(2, cores), None)
    assert resolve_workers(1) == (1, None)
    n, note = resolve_workers(cores + 7)
    assert n == cores and f"--workers {cores + 7}" in note and f"{cores} cores" in note
    assert resolve_workers(cores + 7, scheduler="tcp://127.0.0.1:8786") == (cores + 7, None)
    for bad in (0, -3, True, 2.5):
        with pytest.raises(ParallelError, match=">= 1"):
            resolve_workers(bad)  # type: ignore[arg-type]


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    return err


def test_cli_workers(tmp_path, capsys):
    out = tmp_path / "lib.npz"
    args = ["safe-fall", "plan", "humanoid7", "--change", "10", "--out", str(out)]
    assert main([*args, "--workers", "0"]) == 2
    assert ">= 1" in _one_line(capsys)
    assert not out.exists()
    assert main([*args, "--samples", "2x2", "--workers", "1000000"]) == 0
    err = capsys.readouterr().err
    assert f"--workers 1000000 is more than this machine's {machine_cores()} cores" in err
    assert out.is_file()


# ----------------------------------------------------------------------------- Dask
@pytest.mark.parametrize(
    "address",
    ["garbage", "tcp://127.0.0.1", "tcp://127.0.0.1:0", "tcp://127.0.0.1:99999", "http://x:1", ""],
)
def test_malformed_scheduler_is_refused(address):
    with pytest.raises(ParallelError, match="tcp://HOST:PORT"):
        parse_scheduler(address)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_cli_unreachable_scheduler_fails_fast(tmp_path, capsys):
    out = tmp_path / "lib.npz"
    args = ["safe-fall", "plan", "humanoid7", "--change", "10", "--out", str(out), "--scheduler"]
    assert main([*args, "tcp://127.0.0.1:not-a-port"]) == 2
    assert "not a Dask scheduler address" in _one_line(capsys)
    t0 = time.monotonic()
    assert main([*args, f"tcp://127.0.0.1:{_closed_port()}"]) == 2
    assert time.monotonic() - t0 < 10.0
    assert "cannot reach the Dask scheduler" in _one_line(capsys)
    assert not out.exists()


def test_a_server_that_is_not_dask_is_refused(robot, spec):
    """A TCP peer that talks garbage (here: one that sends 8 bytes of 0xff and hangs up)."""
    pytest.importorskip("dask.distributed")
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    stop = threading.Event()

    def serve() -> None:
        srv.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except OSError:
                continue
            conn.sendall(b"\xff" * 8)
            conn.close()

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    try:
        t0 = time.monotonic()
        with pytest.raises(SchedulerError, match="does not answer as a Dask scheduler"):
            build_library(robot, spec, scheduler=f"tcp://127.0.0.1:{srv.getsockname()[1]}")
        assert time.monotonic() - t0 < 15.0
    finally:
        stop.set()
        th.join()
        srv.close()


# ----------------------------------------------------------------------------- killed runs
def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + os.pathsep + env.get("PYTHONPATH", "")
    return env


@pytest.mark.skipif(machine_cores() < 2, reason="needs two cores for a worker pool")
def test_kill_9_of_plan_leaves_no_orphan_workers(tmp_path):
    psutil = pytest.importorskip("psutil")
    cmd = [sys.executable, "-m", "impctl.cli", "safe-fall", "plan", "humanoid7", "--change"]
    cmd += ["20", "--samples", "2048x16", "--workers", "2", "--out", str(tmp_path / "l.npz")]
    proc = subprocess.Popen(cmd, env=_env(), stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    try:
        parent = psutil.Process(proc.pid)
        deadline = time.monotonic() + 60
        workers = []
        while time.monotonic() < deadline and len(workers) < 2:
            workers = parent.children(recursive=True)
            time.sleep(0.05)
        assert len(workers) >= 2, "the worker pool never started"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    _, alive = psutil.wait_procs(workers, timeout=10)
    for p in alive:
        p.kill()
    assert not alive, f"orphan workers still running: {[p.pid for p in alive]}"
    assert not (tmp_path / "l.npz").exists()


def test_stale_temporaries_are_removed_live_ones_kept(tmp_path):
    import fcntl

    out = tmp_path / "lib.npz"

    def temporary(name: str) -> Path:
        d = tmp_path / name
        d.mkdir()
        (d / "lib.npz").write_bytes(b"half")
        return d

    stale = temporary(".lib.npz.abcd1234.tmp")
    live = temporary(".lib.npz.efgh5678.tmp")
    other = temporary(".other.npz.abcd1234.tmp")
    link = tmp_path / ".lib.npz.link0000.tmp"
    target = tmp_path / "precious"
    target.mkdir()
    (target / "keep").write_bytes(b"keep")
    link.symlink_to(target, target_is_directory=True)
    fd = os.open(live, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        atomic_write(out, lambda p: p.write_bytes(b"new"))
        assert live.exists()
    finally:
        os.close(fd)
    assert out.read_bytes() == b"new"
    assert not stale.exists() and other.exists() and link.is_symlink()
    assert (target / "keep").exists()
    assert remove_stale_temporaries(out) == [live]


def test_kill_during_save_then_next_run_cleans_up(tmp_path, capsys):
    """SIGKILL while the library is being written; the next plan to that path removes the temp."""
    out = tmp_path / "lib.npz"
    script = textwrap.dedent(
        f"""
        import time, numpy as np
        from impctl.safe_fall.library.offline import Library
        real = np.savez_compressed
        def slow(fh, **arrays):
            fh.write(b"PK partial")
            fh.flush()
            print("writing", flush=True)
            time.sleep(60)
        np.savez_compressed = slow
        z = np.zeros((1, 6))
        lib = Library(z, z, z, z, np.zeros((1, 3)), np.zeros(1, int), np.zeros(1),
                      {{"target_psi_deg": 0.0}})
        lib.save({str(out)!r})
        """
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script], env=_env(), stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "writing"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    temps = list(tmp_path.glob(".lib.npz.*"))
    assert len(temps) == 1 and not out.exists()
    args = ["safe-fall", "plan", "humanoid7", "--change", "10", "--out", str(out)]
    assert main([*args, "--samples", "2x2", "--workers", "1"]) == 0
    assert out.is_file()
    assert list(tmp_path.glob(".lib.npz.*")) == []
