"""Small I/O helpers: atomic writes, JSON/TOML state files."""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import re
import shutil
import stat
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from impctl.errors import ImpctlError, OutputPathError, StateError

__all__ = [
    "atomic_write",
    "recording_outputs",
    "check_output_path",
    "safe_name",
    "write_json",
    "read_state_file",
    "jsonable",
]


#: Longest file-name component and path accepted for an output (POSIX NAME_MAX, PATH_MAX).
NAME_MAX = 255
PATH_MAX = 4096


def check_output_path(path: str | Path, what: str = "output") -> Path:
    """Check an output path against impctl's one rule for every writer, before any work.

    The rule (JSON, PNG, HTML, NPZ, report files alike):

    * missing parent directories are created when the file is written (and removed again if
      the write fails); a parent that exists but is not a directory is refused;
    * an existing directory, socket or block device is refused; an existing regular file is
      replaced atomically (temporary file beside it, then rename), so a reader never sees a
      half-written file and Ctrl-C leaves the old file and no temporary behind;
    * an existing character device or FIFO (``/dev/null``, ``/dev/stdout``, a named pipe) is
      written through, never replaced;
    * a symbolic link is followed: its target is written by the rules above, the link itself
      stays a link (a dangling link's target is created);
    * empty names, names longer than 255 bytes per component or 4096 in total are refused.

    Args:
        path: The output path given by the user.
        what: How the message names it (e.g. ``"--json"``).

    Returns:
        The path to write (symbolic links resolved).

    Raises:
        OutputPathError: One line naming the path and what is wrong with it.
    """
    text = os.fspath(path)
    if not text.strip():
        raise OutputPathError(f"{what}: empty path; give a file name")
    if "\0" in text:
        raise OutputPathError(f"{what}: path contains a NUL byte")
    raw = os.fsencode(text)
    if len(raw) > PATH_MAX or any(len(c) > NAME_MAX for c in raw.split(b"/")):
        raise OutputPathError(
            f"{what}: path too long ({len(raw)} bytes; at most {NAME_MAX} per name and "
            f"{PATH_MAX} in total)"
        )
    if text.endswith(os.sep):
        raise OutputPathError(f"{what} {text}: names a directory; give a file name")
    p = Path(text)
    try:
        if p.is_symlink():
            try:
                os.path.realpath(p, strict=True)
            except FileNotFoundError:
                pass  # a dangling link: its target is created
            except OSError as exc:
                if exc.errno == errno.ELOOP:
                    raise OutputPathError(
                        f"{what} {text}: a symbolic link loop (it resolves to itself)"
                    ) from exc
                raise
            p = Path(os.path.realpath(p))
        if p.exists():
            mode = p.stat().st_mode
            if stat.S_ISDIR(mode):
                raise OutputPathError(f"{what} {text}: is a directory; give a file name")
            if not (stat.S_ISREG(mode) or stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)):
                raise OutputPathError(
                    f"{what} {text}: not a regular file, character device or FIFO"
                )
            if not os.access(p, os.W_OK):
                raise OutputPathError(f"{what} {text}: not writable")
            if stat.S_ISREG(mode) and not os.access(p.parent, os.W_OK | os.X_OK):
                raise OutputPathError(f"{what} {text}: directory {p.parent} is not writable")
            return p
        parent = p.parent
        while not parent.exists():
            if parent.is_symlink():
                raise OutputPathError(f"{what} {text}: {parent} is a dangling symbolic link")
            parent = parent.parent
        if not parent.is_dir():
            raise OutputPathError(f"{what} {text}: {parent} is not a directory")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise OutputPathError(f"{what} {text}: directory {parent} is not writable")
    except OSError as exc:
        raise OutputPathError(f"{what} {text}: {exc.strerror or exc}") from exc
    return p


def _make_parents(parent: Path) -> list[Path]:
    """Create missing directories; return the ones created (deepest last)."""
    missing = []
    d = parent
    while not d.exists():
        missing.append(d)
        d = d.parent
    for d in reversed(missing):
        d.mkdir()
    return list(reversed(missing))


def _write_through(target: Path, writer: Callable[[Path], object], what: str) -> None:
    """Write into a character device or FIFO: render to a temporary file, then stream it."""
    flags = os.O_WRONLY | (os.O_NONBLOCK if stat.S_ISFIFO(target.stat().st_mode) else 0)
    try:
        fd = os.open(target, flags)
    except OSError as exc:
        raise OutputPathError(f"{what} {target}: cannot open ({exc.strerror})") from exc
    try:
        os.set_blocking(fd, True)
        with tempfile.TemporaryDirectory(prefix="impctl-") as d:
            tmp = Path(d) / f"out{target.suffix}"
            writer(tmp)
            with open(tmp, "rb") as src:
                while chunk := src.read(1 << 16):
                    os.write(fd, chunk)
    finally:
        os.close(fd)


#: Files :func:`atomic_write` put in place while :func:`recording_outputs` is active.
_committed: list[Path] | None = None


@contextlib.contextmanager
def recording_outputs() -> Iterator[list[Path]]:
    """Record the files :func:`atomic_write` puts in place inside the ``with`` block.

    The command line uses it to say, when a Ctrl-C ends a command, which of its outputs were
    already complete (each whole: a write is all or nothing).
    """
    global _committed
    previous, _committed = _committed, []
    try:
        yield _committed
    finally:
        _committed = previous


def put_in_place(temporary: Path, target: Path) -> None:
    """Rename a finished temporary onto its target (recorded by :func:`recording_outputs`).

    The target is recorded before the rename, so a Ctrl-C that lands just after it still
    finds it; the record is dropped again if the rename did not happen (the temporary is
    still there).
    """
    if _committed is not None:
        _committed.append(target)
    try:
        os.replace(temporary, target)
    except BaseException:
        if _committed is not None and os.path.lexists(temporary):
            _committed.remove(target)
        raise


def atomic_write(path: str | Path, writer: Callable[[Path], object], what: str = "output") -> Path:
    """Call ``writer(tmp)`` on a temporary file beside ``path`` and rename it into place.

    ``tmp`` has the target's file name inside a private hidden directory beside the target;
    files the writer puts next to ``tmp`` (companion figures) are moved beside the target too.

    Follows the output-path rule of :func:`check_output_path`: missing parents are created
    (and removed again on failure), character devices and FIFOs are written through, symbolic
    links are followed. Nothing is left behind if ``writer`` fails or the user presses Ctrl-C:
    no half-written file, no temporary, no new directory. The temporary directory is locked
    (``flock``) until its file is renamed, and temporaries of earlier writes to ``path`` that no
    process holds any more (a run killed during its save, even by SIGKILL) are removed first.

    Raises:
        OutputPathError: The path breaks the rule, or the file system refuses the write (full
            disk, permissions, read-only file system).
    """
    target = check_output_path(path, what)
    if target.exists() and not target.is_file():
        try:
            _write_through(target, writer, what)
        except OSError as exc:  # e.g. /dev/full
            raise OutputPathError(f"{what} {path}: cannot write ({exc.strerror or exc})") from exc
        return Path(path)
    try:
        created = _make_parents(target.parent)
    except OSError as exc:
        raise OutputPathError(
            f"{what} {path}: cannot create {target.parent} ({exc.strerror})"
        ) from exc
    remove_stale_temporaries(target)
    tmpdir = None
    lock_fd = -1
    try:
        # A private directory beside the target holds the file under its final name, so a
        # writer that also writes companions (``<stem>_velocity_plane.png``) names them right.
        tmpdir = tempfile.mkdtemp(prefix=f".{target.name[:200]}.", suffix=".tmp", dir=target.parent)
        lock_fd = os.open(tmpdir, os.O_RDONLY)
        _lock(lock_fd)  # held until the rename: a live temporary is never taken for stale
        tmp = Path(tmpdir) / target.name
        writer(tmp)
        if not tmp.is_file():
            raise OutputPathError(f"{what} {path}: the writer produced no file")
        umask = os.umask(0)
        os.umask(umask)
        for f in sorted(Path(tmpdir).iterdir(), key=lambda f: f.name == target.name):
            if f.is_file():
                os.chmod(f, 0o666 & ~umask)
                put_in_place(f, target.parent / f.name)  # the target itself last
        os.rmdir(tmpdir)
    except BaseException as exc:
        if tmpdir is not None:
            shutil.rmtree(tmpdir, ignore_errors=True)
        for d in reversed(created):
            try:
                d.rmdir()
            except OSError:
                pass
        if isinstance(exc, OSError) and not isinstance(exc, ImpctlError):
            raise OutputPathError(f"{what} {path}: cannot write ({exc.strerror or exc})") from exc
        raise
    finally:
        if lock_fd >= 0:
            os.close(lock_fd)
    return Path(path)


def safe_name(name: str) -> str:
    """A file name made from untrusted text (a scenario's ``name``): one path component.

    Separators, ``..``, leading dots, control characters and anything but letters, digits,
    ``-``, ``_`` and ``.`` become ``_``; the result is at most 100 characters and never empty.
    """
    out = re.sub(r"[^A-Za-z0-9._-]", "_", name)
    out = out.lstrip(".") or "_"
    return out[:100]


def jsonable(x: Any) -> Any:
    """Convert numpy scalars/arrays (and non-finite floats → None) for JSON."""
    import numpy as np  # on first use (``impctl --help`` imports this module), once per call

    def conv(x: Any) -> Any:
        if isinstance(x, dict):
            return {str(k): conv(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [conv(v) for v in x]
        if isinstance(x, np.ndarray):
            return conv(x.tolist())
        if isinstance(x, (np.floating, float)):
            f = float(x)
            return f if math.isfinite(f) else None
        if isinstance(x, (np.integer,)):
            return int(x)
        if isinstance(x, np.bool_):
            return bool(x)
        return x

    return conv(x)


def write_json(path: str | Path, data: Any, what: str = "output") -> Path:
    """Write JSON atomically (:func:`atomic_write`)."""
    text = json.dumps(jsonable(data), indent=2, sort_keys=False)

    def _write(p: Path) -> None:
        p.write_text(text + "\n", encoding="utf-8")

    return atomic_write(path, _write, what)


#: Largest |angle| [deg] or |angular velocity| [deg/s] a state file may hold.
MAX_STATE_DEG = 1e5


def read_state_file(path: str | Path) -> tuple[list[float], list[float]]:
    """Read ``q_deg`` and ``v_deg_s`` from a JSON or TOML file (Eq. 5.18 units).

    Raises:
        StateError: Missing, larger than 1 MiB, not UTF-8, unparsable, missing keys, or values
            that are not lists of finite numbers within ±:data:`MAX_STATE_DEG`.
    """
    p = Path(path)
    if not p.is_file():
        raise StateError(f"state file not found: {p}")
    if p.stat().st_size > 1 << 20:
        raise StateError(f"state file {p}: larger than 1 MiB; a state file holds two short lists")
    from impctl._inputs import read_text_input

    text = read_text_input(p, "state file", StateError)
    try:
        data = tomllib.loads(text) if p.suffix == ".toml" else json.loads(text)
    except (ValueError, RecursionError, tomllib.TOMLDecodeError) as exc:
        raise StateError(f"state file {p}: cannot parse ({exc})") from exc
    if not isinstance(data, dict) or "q_deg" not in data or "v_deg_s" not in data:
        raise StateError(f"state file {p}: needs keys 'q_deg' and 'v_deg_s' (lists of numbers)")
    out = []
    for key in ("q_deg", "v_deg_s"):
        vals = data[key]
        if not isinstance(vals, list) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in vals
        ):
            raise StateError(
                f"state file {p}: {key} must be a list of numbers, got {_short_repr(vals)}"
            )
        if not all(math.isfinite(float(x)) for x in vals):
            raise StateError(f"state file {p}: {key} contains NaN or infinity")
        if not all(abs(float(x)) <= MAX_STATE_DEG for x in vals):
            raise StateError(
                f"state file {p}: {key} has a value beyond ±{MAX_STATE_DEG:g} (degrees or deg/s)"
            )
        out.append([float(x) for x in vals])
    return out[0], out[1]


def _short_repr(x: Any) -> str:
    s = repr(x)
    return s if len(s) <= 40 else s[:37] + "..."


def _lock(fd: int, *, wait: bool = True) -> bool:
    """Exclusive advisory lock on an open file or directory; False if not taken."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no locks, no stale-file detection
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True


def _temporary_pattern(path: Path) -> re.Pattern[str]:
    return re.compile(rf"^\.{re.escape(path.name[:200])}\.[A-Za-z0-9_]{{8}}\.tmp$")


def remove_stale_temporaries(path: str | Path) -> list[Path]:
    """Remove the temporaries that :func:`atomic_write` left beside ``path`` in killed runs.

    A temporary of ``path`` is a hidden directory ``.<name>.<8 characters>.tmp``
    (``tempfile.mkdtemp``); a live writer holds a lock on it until its file is renamed, so one
    that can be locked belongs to no running process and is deleted. Symbolic links and other
    files are never touched.

    Returns:
        The temporaries removed.
    """
    path = Path(path)
    pattern = _temporary_pattern(path)
    removed: list[Path] = []
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return removed
    for entry in entries:
        if not pattern.match(entry.name) or not entry.is_dir(follow_symlinks=False):
            continue
        try:
            fd = os.open(entry.path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
        except OSError:
            continue
        try:
            if _lock(fd, wait=False):
                shutil.rmtree(entry.path, ignore_errors=True)
                removed.append(Path(entry.path))
        finally:
            os.close(fd)
    return removed
