"""Parallel execution: local worker processes (capped, dying with their parent) or Dask.

Offline libraries and sweeps are embarrassingly parallel. impctl runs their chunks either in
local worker processes (:func:`process_pool`) or on a Dask cluster (:func:`dask_client`), the
same code path. This module holds the rules both share:

* a local worker count is at least 1 and at most the machine's cores (:func:`resolve_workers`);
  more processes than cores only slow the run down and, unbounded, exhaust the process table;
* a local worker exits by itself within a fraction of a second when its parent dies, even by
  ``kill -9`` (a parent-death check in the worker, :func:`exit_with_parent`), so a killed run
  leaves no orphan processes;
* a scheduler address is ``tcp://HOST:PORT`` or ``tls://HOST:PORT`` (or an in-process
  ``inproc://`` one); a malformed one is refused
  at once and an unreachable one within ``connect_timeout`` seconds, each with one line
  (:class:`~impctl.errors.ParallelError`, :class:`~impctl.errors.SchedulerError`).
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import threading
import time
from collections.abc import Iterator
from concurrent.futures import Future, InvalidStateError, ProcessPoolExecutor
from typing import Any

from impctl._optional import require
from impctl.errors import DaskMissingError, ParallelError, SchedulerError

__all__ = [
    "machine_cores",
    "resolve_workers",
    "process_pool",
    "WatchedPool",
    "exit_with_parent",
    "parse_scheduler",
    "dask_client",
]

_ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):([0-9]{1,5})$")


def machine_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def resolve_workers(
    workers: int | None, *, scheduler: str | None = None, default: int = 2
) -> tuple[int, str | None]:
    """The local worker count to use, and a one-line note when it was capped.

    Args:
        workers: Requested worker processes (None: ``default``, capped at the cores).
        scheduler: A Dask scheduler address; with one, the count is not capped (the cluster's
            workers do the work).
        default: Count used when ``workers`` is None.

    Returns:
        ``(count, note)``; ``note`` is None unless the request exceeded the machine's cores.

    Raises:
        ParallelError: ``workers`` is not a whole number ≥ 1.
    """
    cores = machine_cores()
    if workers is None:
        return min(default, cores), None
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParallelError(f"--workers must be a whole number >= 1, got {workers!r}")
    if scheduler is None and workers > cores:
        return cores, (
            f"--workers {workers} is more than this machine's {cores} cores: using {cores} "
            "(give --scheduler to run on a Dask cluster)"
        )
    return workers, None


def exit_with_parent(parent: int, interval: float = 0.2) -> None:
    """In a worker process: exit as soon as the process ``parent`` is no longer our parent.

    A daemon thread compares ``os.getppid()`` with ``parent`` every ``interval`` seconds; when
    the parent dies (even by SIGKILL, which no handler can catch) the worker is re-parented and
    exits with status 1 without running any more work.

    The worker also ignores SIGINT: a Ctrl-C at the terminal reaches the whole process group,
    and a worker that took it would report the interrupt as the result of its current task and
    go on with the next one; the parent handles it instead and stops the workers
    (:class:`WatchedPool`).
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while True:
            time.sleep(interval)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="impctl-parent-watch", daemon=True).start()


class _CancelTolerantFuture(Future):  # type: ignore[type-arg]
    """A pool future that takes no result or exception once it was cancelled.

    Python 3.11's pool, when it breaks (a worker killed), sets an exception on every pending
    future, also on one cancelled meanwhile (``Executor.map`` cancels the rest when its
    consumer is interrupted): ``InvalidStateError`` in the pool's thread, printed at a Ctrl-C.
    Python 3.12 ignores it the same way.
    """

    def set_exception(self, exception: BaseException | None) -> None:
        try:
            super().set_exception(exception)
        except InvalidStateError:
            if not self.cancelled():
                raise

    def set_result(self, result: Any) -> None:
        try:
            super().set_result(result)
        except InvalidStateError:
            if not self.cancelled():
                raise


class WatchedPool(ProcessPoolExecutor):
    """A process pool whose workers die with this process and stop at once on an error.

    Leaving its ``with`` block by an exception (a Ctrl-C, a failed task, a refused result)
    cancels the queued tasks and terminates the workers (SIGTERM, then SIGKILL after
    ``grace`` seconds) instead of waiting for the running tasks, so an interrupt ends a run in
    about a second whatever the length of a task.
    """

    grace = 1.0  # [s] from SIGTERM to SIGKILL

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[no-untyped-def]
        """Submit as the standard pool does; the future tolerates a cancel (see above)."""
        future = super().submit(fn, *args, **kwargs)
        future.__class__ = _CancelTolerantFuture
        return future

    def terminate(self) -> None:
        """Cancel what has not started and end every worker process now.

        Races of the standard pool's shutdown are closed here (seen under Ctrl-C at random
        moments). A worker killed while it writes a result leaves half a message in the result
        pipe, and the pool's manager thread waits for the rest forever (the interpreter, which
        joins that thread at exit, hangs): this process's copy of the pipe's write end is closed
        once the workers are gone, so the read ends. The thread feeding the task queue may be
        blocked writing to killed workers: it is not waited for. And the interpreter's exit
        hook wakes the manager through a pipe the manager may be closing at that moment
        (``OSError: Bad file descriptor`` printed at exit): the manager is given ``grace``
        seconds to finish before this returns.
        """
        procs = list((getattr(self, "_processes", None) or {}).values())
        manager = getattr(self, "_executor_manager_thread", None)  # shutdown() drops these
        call_queue = getattr(self, "_call_queue", None)
        result_queue = getattr(self, "_result_queue", None)
        if call_queue is not None:
            call_queue.cancel_join_thread()  # its feeder may be stuck on a killed worker
        self.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            with contextlib.suppress(Exception):
                p.terminate()
        deadline = time.monotonic() + self.grace
        for p in procs:
            with contextlib.suppress(Exception):
                p.join(max(0.0, deadline - time.monotonic()))
                if p.is_alive():
                    p.kill()
                    p.join(1.0)
        if result_queue is not None and not any(p.is_alive() for p in procs):
            with contextlib.suppress(Exception):
                result_queue._writer.close()  # a half-written result now reads as an end
        if manager is not None:
            manager.join(self.grace)

    def __exit__(self, exc_type, exc_val, exc_tb):  # type: ignore[no-untyped-def]
        if exc_type is not None:
            self.terminate()
            return False
        return super().__exit__(exc_type, exc_val, exc_tb)


def process_pool(workers: int) -> WatchedPool:
    """A process pool of ``workers`` processes that die with this process (every local pool).

    Workers exit by themselves when this process dies, even by ``kill -9``
    (:func:`exit_with_parent`), ignore SIGINT, and are terminated when the ``with`` block is
    left by an exception (:class:`WatchedPool`).
    """
    return WatchedPool(max_workers=workers, initializer=exit_with_parent, initargs=(os.getpid(),))


def parse_scheduler(address: Any) -> tuple[str, str, int]:
    """Check a Dask scheduler address; returns ``(scheme, host, port)``.

    ``inproc://…`` (a scheduler in this very process, e.g. ``LocalCluster(processes=False)``)
    is accepted as it is, with port 0.

    Raises:
        ParallelError: Not of the form ``tcp://HOST:PORT`` or ``tls://HOST:PORT`` with a port in
            1…65535.
    """
    text = str(address).strip() if isinstance(address, str) else None
    if text and text.startswith("inproc://") and len(text) > len("inproc://"):
        return "inproc", text[len("inproc://") :], 0  # a scheduler inside this process
    m = _ADDRESS.match(text) if text else None
    if m is None or not 1 <= int(m.group(3)) <= 65535:
        raise ParallelError(
            f"--scheduler {address!r} is not a Dask scheduler address; give tcp://HOST:PORT "
            "(or tls://HOST:PORT) with a port in 1..65535, e.g. tcp://127.0.0.1:8786"
        )
    return m.group(1), m.group(2).strip("[]"), int(m.group(3))


def _probe(address: str, timeout: float) -> str | None:
    """Open and close one Dask connection (its handshake) to ``address``; None if it works.

    A peer that accepts TCP but is not a Dask scheduler makes the handshake fail in any way
    (a timeout, a garbled length that Dask tries to allocate...); probing with a bare
    connection, not a ``Client``, keeps such a failure from leaving a half-built client whose
    clean-up blocks for seconds and prints tracebacks at exit.
    """
    import asyncio

    from distributed.comm import connect

    async def once() -> None:
        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        await comm.close()

    try:
        asyncio.run(once())
    except Exception as exc:  # noqa: BLE001 - whatever a non-Dask peer makes Dask raise
        return f"{type(exc).__name__}: {exc}"[:160]
    return None


@contextlib.contextmanager
def dask_client(
    address: str, *, connect_timeout: float = 3.0, timeout: float = 5.0
) -> Iterator[Any]:
    """A ``dask.distributed.Client`` on ``address``; failures become one-line errors.

    The address is checked first (:func:`parse_scheduler`) and, for ``tcp``, a plain TCP
    connection is tried with ``connect_timeout``, so a refused or unroutable address fails in
    seconds rather than after Dask's own 30 s; then the client connects with ``timeout``.
    Errors while the work runs (the cluster lost, workers killed, workers that cannot import
    impctl) are raised as :class:`~impctl.errors.SchedulerError` too.

    Raises:
        ParallelError: Malformed address, or Dask not installed.
        SchedulerError: Unreachable scheduler, or the cluster failed during the run.
    """
    scheme, host, port = parse_scheduler(address)
    require("distributed", "--scheduler", error=DaskMissingError)
    from dask.distributed import Client, KilledWorker

    if scheme == "tcp":
        try:
            socket.create_connection((host, port), timeout=connect_timeout).close()
        except OSError as exc:
            reason = exc.strerror or type(exc).__name__
            raise SchedulerError(
                f"cannot reach the Dask scheduler at {address} ({reason}); start one with "
                "'dask scheduler' and workers with 'dask worker ADDRESS', or check the address"
            ) from exc
    failure = _probe(address, timeout) if scheme != "inproc" else None
    if failure is not None:
        raise SchedulerError(
            f"{address} does not answer as a Dask scheduler within {timeout:g} s ({failure})"
        )
    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise SchedulerError(
            f"cannot connect to the Dask scheduler at {address} within {timeout:g} s ({exc})"
        ) from exc
    try:
        with client:
            yield client
    except ModuleNotFoundError as exc:
        raise SchedulerError(
            f"the Dask workers at {address} cannot import {exc.name!r}: install impctl "
            "where the workers run"
        ) from exc
    except (OSError, TimeoutError, KilledWorker) as exc:
        raise SchedulerError(f"lost the Dask cluster at {address} during the run ({exc})") from exc
