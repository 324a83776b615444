"""Several outputs of one command written all or nothing.

A command with ``--json``, ``--plot`` and ``--animate`` must not leave the JSON behind when the
animation cannot be written (a full disk, a file system that refuses the name): an exit 2 or a
failed write promises that nothing was written. :func:`write_outputs` renders every output
first — regular files into locked temporaries beside their targets (as
:func:`impctl._io.atomic_write` does), character devices and FIFOs last, since what is streamed
into them cannot be taken back — and renames the files into place only when every output has
been rendered.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

from impctl._io import (
    _lock,
    _make_parents,
    atomic_write,
    check_output_path,
    put_in_place,
    remove_stale_temporaries,
)
from impctl.errors import OutputPathError

__all__ = ["Output", "write_outputs"]

#: One output: (path or None to skip, writer called with the file to write, how to name it).
Output = tuple["str | Path | None", Callable[[Path], object], str]


def write_outputs(outputs: Sequence[Output]) -> list[Path]:
    """Write every output whose path is given, all or nothing (module docstring).

    Args:
        outputs: ``(path, writer, what)``: ``writer(p)`` writes the file ``p``; ``what`` names
            the option in messages (``"--json"``).

    Returns:
        The paths written, in the order given.

    Raises:
        OutputPathError: A path breaks the output-path rule or a write fails; then no regular
            file was written (a device written before the failure stays written).
    """
    todo = [(Path(p), w, what) for p, w, what in outputs if p is not None]
    targets = [check_output_path(p, what) for p, _, what in todo]  # every path before any work
    staged: list[tuple[str, int, Path]] = []  # (temporary folder, its lock, target)
    created: list[Path] = []
    devices = []
    try:
        for (p, writer, what), target in zip(todo, targets):
            if target.exists() and not target.is_file():
                devices.append((p, writer, what))
                continue
            try:
                created += _make_parents(target.parent)
            except OSError as exc:
                raise OutputPathError(f"{what} {p}: cannot create {target.parent} ({exc})") from exc
            remove_stale_temporaries(target)
            try:
                d = tempfile.mkdtemp(
                    prefix=f".{target.name[:200]}.", suffix=".tmp", dir=target.parent
                )
                fd = os.open(d, os.O_RDONLY)
            except OSError as exc:
                raise OutputPathError(f"{what} {p}: cannot write ({exc.strerror or exc})") from exc
            staged.append((d, fd, target))
            _lock(fd)
            try:
                writer(Path(d) / target.name)
            except OSError as exc:  # a full disk, a read-only file system
                raise OutputPathError(f"{what} {p}: cannot write ({exc.strerror or exc})") from exc
            if not (Path(d) / target.name).is_file():
                raise OutputPathError(f"{what} {p}: the writer produced no file")
        for p, writer, what in devices:  # streamed: after every file has been rendered
            atomic_write(p, writer, what)
        umask = os.umask(0)
        os.umask(umask)
        for d, _fd, target in staged:
            for f in sorted(Path(d).iterdir(), key=lambda f: f.name == target.name):
                if f.is_file():
                    os.chmod(f, 0o666 & ~umask)
                    put_in_place(f, target.parent / f.name)  # companions first, the target last
    except BaseException:
        for d, _fd, _target in staged:
            shutil.rmtree(d, ignore_errors=True)
        for c in reversed(created):
            try:
                c.rmdir()
            except OSError:
                pass
        raise
    finally:
        for d, fd, _target in staged:
            os.close(fd)
            shutil.rmtree(d, ignore_errors=True)
    return [p for p, _, _ in todo]
