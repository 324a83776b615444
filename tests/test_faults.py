"""Faults: a killed parent leaves no worker behind, Ctrl-C ends a parallel study in seconds and
keeps what it finished. Subprocess tests (a real process group, real signals)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _impctl(args: list[str], cwd: Path) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=SRC, PYTHONFAULTHANDLER="1")
    return subprocess.Popen(
        [sys.executable, "-m", "impctl", *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a shell gives a job
        # SIGINT at its default, as under a terminal: a runner started in the background
        # inherits it ignored, and Python then installs no KeyboardInterrupt handler
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait_for_workers(proc: subprocess.Popen[str], n: int, timeout: float = 90.0) -> list[int]:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        kids = [k for k in _children(proc.pid) if _alive(k)]
        # the pool's workers (a resource tracker may be a child too)
        if len(kids) >= n:
            time.sleep(1.0)  # let them import and start their first task
            return [k for k in _children(proc.pid) if _alive(k)]
        if proc.poll() is not None:
            pytest.fail(
                f"exited early: {proc.returncode} {proc.stderr.read() if proc.stderr else ''}"
            )
        time.sleep(0.2)
    pytest.fail("the workers did not start")


STUDIES = {
    "reproduce": lambda out: [
        "reproduce",
        "acrobot_swingup_rest_to_rest",
        "pendubot_p2_swingup",
        "--out",
        str(out / "rep"),
        "--workers",
        "2",
        "--no-figures",
    ],
    "plan": lambda out: [
        "safe-fall",
        "plan",
        "humanoid7",
        "--change",
        "5",
        "--samples",
        "512x16",
        "--workers",
        "2",
        "--out",
        str(out / "lib.npz"),
    ],
    "robustness": lambda out: [
        "robustness",
        "acrobot_xin_kaneda",
        "--runs",
        "40",
        "--periods",
        "5",
        "--workers",
        "2",
    ],
}


@pytest.mark.slow
@pytest.mark.parametrize("study", sorted(STUDIES))
def test_kill_9_of_the_parent_leaves_no_worker(study: str, tmp_path: Path) -> None:
    proc = _impctl(STUDIES[study](tmp_path), tmp_path)
    try:
        kids = _wait_for_workers(proc, 2)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        t0 = time.monotonic()
        while any(_alive(k) for k in kids) and time.monotonic() - t0 < 5.0:
            time.sleep(0.1)
        assert not [k for k in kids if _alive(k)], f"orphaned workers of {study}"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.mark.slow
@pytest.mark.parametrize("study", sorted(STUDIES))
def test_ctrl_c_ends_a_parallel_study_within_seconds(study: str, tmp_path: Path) -> None:
    proc = _impctl(STUDIES[study](tmp_path), tmp_path)
    try:
        kids = _wait_for_workers(proc, 2)
        t0 = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C at a terminal does
        _out, err = proc.communicate(timeout=30)
        took = time.monotonic() - t0
        assert proc.returncode == 130, err
        assert took < 6.0, f"{study} took {took:.1f} s to stop"
        assert "Traceback" not in err and "Fatal Python error" not in err, err
        assert "interrupted" in err
        time.sleep(0.5)
        assert not [k for k in kids if _alive(k)]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.mark.slow
def test_repeated_ctrl_c_of_a_parallel_plan_never_crashes(tmp_path: Path) -> None:
    """Ctrl-C at random moments of ``safe-fall plan --workers 2``, faulthandler on: always exit
    130 within seconds, never a fatal signal (a SIGSEGV was seen once in 8 before the workers
    ignored SIGINT and were terminated by the pool)."""
    import random

    rng = random.Random(3)
    for k in range(5):
        d = tmp_path / str(k)
        d.mkdir()
        proc = _impctl(STUDIES["plan"](d), d)
        try:
            _wait_for_workers(proc, 2)
            time.sleep(rng.uniform(0.0, 3.0))
            os.killpg(proc.pid, signal.SIGINT)
            _out, err = proc.communicate(timeout=30)
            assert "Fatal Python error" not in err and "Traceback" not in err, err
            if proc.returncode == 0:  # the plan had finished when the Ctrl-C came: a whole file
                assert (d / "lib.npz").stat().st_size > 0 and "interrupted" not in err
            else:  # interrupted: exit 130, and nothing written unless the message names it
                assert proc.returncode == 130, (proc.returncode, err)
                last = err.strip().splitlines()[-1]
                if (d / "lib.npz").exists():
                    assert "already written" in last and "lib.npz" in last, last
                else:
                    assert last == "impctl: interrupted", last
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)


def test_an_interrupted_study_keeps_its_finished_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C after the first batch: the rows of the finished runs come with the interrupt."""
    import impctl.runners.robustness as rb
    from impctl.errors import StudyInterrupted

    def fake_run(s, p, k, **kw):  # noqa: ANN001, ANN003, ANN202 - stands in for a 8 s run
        return {"rng_seed": k, "success": True, "swingup_time_s": 1.0, "peak_torque_Nm": 2.0}

    monkeypatch.setattr(rb, "robustness_run", fake_run)
    calls = []

    def progress(done: int, total: int) -> None:
        calls.append(done)
        if done >= 20:
            raise KeyboardInterrupt

    with pytest.raises(StudyInterrupted) as info:
        rb.robustness_table(["acrobot_xin_kaneda"], runs=50, periods=[5e-3], progress=progress)
    assert info.value.done == 20 and info.value.total == 50
    (row,) = info.value.rows
    assert row["runs"] == 20 and [r["rng_seed"] for r in row["results"]] == list(range(20))


def test_the_robustness_cli_writes_the_finished_runs_when_interrupted(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import impctl.runners.robustness as rb
    from impctl.cli import main

    n = {"runs": 0}

    def fake_run(s, p, k, **kw):  # noqa: ANN001, ANN003, ANN202
        n["runs"] += 1
        if n["runs"] > 10:
            raise KeyboardInterrupt
        return {"rng_seed": k, "success": False, "swingup_time_s": None, "peak_torque_Nm": 2.0}

    monkeypatch.setattr(rb, "robustness_run", fake_run)
    out = tmp_path / "r.json"
    code = main(
        ["robustness", "acrobot_xin_kaneda", "--runs", "30", "--workers", "1", "--json", str(out)]
    )
    err = capsys.readouterr().err
    assert code == 130 and "interrupted after 10/90 runs" in err, err
    data = json.loads(out.read_text())
    assert data["interrupted"] is True and sum(r["runs"] for r in data["rows"]) == 10


def test_a_ctrl_c_inside_a_c_extension_import_is_an_interrupt(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """SIGINT while a C extension initialises surfaces as ``ImportError: initialization
    failed`` (seen with SciPy's HiGHS under an early Ctrl-C of ``safe-fall plan``): exit 130."""
    import impctl.commands.robots as robots
    from impctl.cli import main

    def interrupted_import(args):  # noqa: ANN001, ANN202
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)  # the handler raises here
        except KeyboardInterrupt:
            raise ImportError("initialization failed") from None
        return 0

    monkeypatch.setattr(robots, "_robots", interrupted_import)
    # Python's own handler, as under a terminal: a job started in the background (a CI runner
    # may be one) inherits SIGINT ignored, and then no Ctrl-C reaches any command.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        code = main(["robots"])
        assert code == 130 and "impctl: interrupted" in capsys.readouterr().err
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    finally:
        signal.signal(signal.SIGINT, previous)


def test_a_ctrl_c_after_an_output_is_in_place_names_it(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A Ctrl-C that lands after a file was renamed into place (before the command returns)
    exits 130 and says which output is already there, whole, rather than "interrupted" alone."""
    import impctl._io as io
    from impctl.cli import main

    out = tmp_path / "t.json"
    replace = os.replace

    def interrupted_replace(src, dst, *a, **kw):  # noqa: ANN001, ANN002, ANN003, ANN202
        replace(src, dst, *a, **kw)
        if Path(dst) == out:  # the output is in place; the command has not returned yet
            raise KeyboardInterrupt

    monkeypatch.setattr(io.os, "replace", interrupted_replace)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        code = main(["run", "iot_table_8_1", "--json", str(out)])
    finally:
        signal.signal(signal.SIGINT, previous)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 130 and err[-1].startswith("impctl: interrupted (already written"), err
    assert str(out) in err[-1]
    assert json.loads(out.read_text())["scenario"] == "iot_table_8_1"  # whole
    assert [p.name for p in tmp_path.iterdir()] == ["t.json"]  # no temporary left


_TEARDOWN_CTRL_C = """
import os, signal, sys
import impctl.cli


class _AtTeardown:  # collected while the interpreter finalises, after main has returned
    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)


sys.modules["builtins"]._impctl_test_ctrl_c = _AtTeardown()
sys.argv = ["impctl", "robots"]
raise SystemExit(impctl.cli.main())
"""


def test_a_ctrl_c_while_the_interpreter_finalises_keeps_the_commands_status(
    tmp_path: Path,
) -> None:
    """The command has returned 0; a Ctrl-C during the interpreter's teardown (when Python has
    put SIGINT back to its default action) must not turn that into a death by SIGINT."""
    proc = subprocess.run(
        [sys.executable, "-c", _TEARDOWN_CTRL_C],
        cwd=tmp_path,
        env=dict(os.environ, PYTHONPATH=SRC),
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr


def _sleep_long(x: float, payload: bytes = b"") -> float:
    time.sleep(x)
    return x


def test_a_terminated_pool_leaves_no_thread_for_the_interpreter_to_wait_on() -> None:
    """After ``terminate`` (what an interrupted run does) the pool's manager thread has ended
    and its wake-up pipe is closed, so the interpreter's exit hook neither waits on the thread
    nor writes to a pipe being closed. A property of the end state: the two races behind it
    (a hang and an ``OSError: Bad file descriptor`` at exit, each seen once in about 60
    random Ctrl-Cs) depend on timing and are exercised by the fault campaign, not here."""
    from impctl._parallel import process_pool

    pool = process_pool(2)
    # more tasks than workers, each bigger than a pipe's buffer: the thread feeding the queue
    # is blocked writing the next one while the workers sleep
    futures = [pool.submit(_sleep_long, 30.0, bytes(8 << 20)) for _ in range(6)]
    time.sleep(1.0)
    manager, wakeup = pool._executor_manager_thread, pool._executor_manager_thread_wakeup
    t0 = time.monotonic()
    pool.terminate()
    assert time.monotonic() - t0 < 4.0
    assert not manager.is_alive()
    assert wakeup._closed
    assert all(f.done() for f in futures)


def _half_a_result() -> None:
    """In a pool worker: write the start of a result message, then hang (a worker killed
    while it sends its result)."""
    import struct

    frame = sys._getframe()
    while frame is not None and "result_queue" not in frame.f_locals:
        frame = frame.f_back
    assert frame is not None, "not in a process-pool worker"
    writer = frame.f_locals["result_queue"]._writer
    writer._send(struct.pack("!i", 1000) + b"x" * 10)  # a length of 1000, then 10 bytes
    time.sleep(60.0)


def test_a_worker_killed_while_it_sends_its_result_does_not_hang_the_pool() -> None:
    """The manager thread is reading a half-written result when ``terminate`` kills the
    worker: it must not wait for the rest forever (the interpreter joins it at exit)."""
    from impctl._parallel import process_pool

    pool = process_pool(1)
    future = pool.submit(_half_a_result)
    manager = pool._executor_manager_thread
    time.sleep(1.0)  # the half message is in the pipe, the manager is reading it
    pool.terminate()
    assert not manager.is_alive(), "the pool's manager thread still waits for the result"
    assert future.done()


def test_a_broken_pool_leaves_a_cancelled_future_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    """A future cancelled while queued (``Executor.map`` does it when interrupted), then a
    worker killed: the pool's thread must not fail setting an exception on the cancelled one
    (``InvalidStateError: CANCELLED`` printed at a Ctrl-C under Python 3.11)."""
    import threading

    from impctl._parallel import process_pool

    errors: list[BaseException] = []
    monkeypatch.setattr(threading, "excepthook", lambda a: errors.append(a.exc_value))
    pool = process_pool(1)
    busy = pool.submit(_sleep_long, 30.0)
    queued = [pool.submit(_sleep_long, 30.0) for _ in range(4)]
    time.sleep(0.5)
    cancelled = [f for f in queued if f.cancel()]
    assert cancelled, "no queued future could be cancelled"
    manager = pool._executor_manager_thread
    for p in list(pool._processes.values()):
        p.kill()  # the pool breaks
    manager.join(10.0)
    assert not manager.is_alive()
    assert not errors, errors
    assert busy.done() and all(f.cancelled() for f in cancelled)
    pool.terminate()
