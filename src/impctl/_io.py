"""Small I/O helpers: atomic writes, JSON/TOML state files."""

from __future__ import annotations

import json
import math
import os
import re
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from impctl.errors import StateError

__all__ = ["atomic_write", "write_json", "read_state_file", "jsonable"]


def atomic_write(path: str | Path, writer: Callable[[Path], None]) -> Path:
    """Call ``writer(tmp)`` on a temporary file beside ``path`` and rename it into place.

    Nothing is left behind if ``writer`` fails: no half-written file. The temporary file is
    locked (``flock``) until it is renamed, and temporaries of earlier writes to ``path`` that no
    process holds any more (a run killed during its save, even by SIGKILL) are removed first.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    _lock(fd)
    try:
        writer(Path(tmp))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    finally:
        os.close(fd)
    return path


def jsonable(x: Any) -> Any:
    """Convert numpy scalars/arrays (and non-finite floats → None) for JSON."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        f = float(x)
        return f if math.isfinite(f) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def write_json(path: str | Path, data: Any) -> Path:
    """Write JSON atomically."""
    text = json.dumps(jsonable(data), indent=2, sort_keys=False)

    def _write(p: Path) -> None:
        p.write_text(text + "\n", encoding="utf-8")

    return atomic_write(path, _write)


def read_state_file(path: str | Path) -> tuple[list[float], list[float]]:
    """Read ``q_deg`` and ``v_deg_s`` from a JSON or TOML file (Eq. 5.18 units).

    Raises:
        StateError: Missing file, unparsable, or missing keys.
    """
    p = Path(path)
    if not p.is_file():
        raise StateError(f"state file not found: {p}")
    text = p.read_text(encoding="utf-8")
    try:
        data = tomllib.loads(text) if p.suffix == ".toml" else json.loads(text)
    except (ValueError, tomllib.TOMLDecodeError) as exc:
        raise StateError(f"state file {p}: cannot parse ({exc})") from exc
    if not isinstance(data, dict) or "q_deg" not in data or "v_deg_s" not in data:
        raise StateError(f"state file {p}: needs keys 'q_deg' and 'v_deg_s' (lists of numbers)")
    try:
        q = [float(x) for x in data["q_deg"]]
        v = [float(x) for x in data["v_deg_s"]]
    except (TypeError, ValueError) as exc:
        raise StateError(f"state file {p}: q_deg and v_deg_s must be lists of numbers") from exc
    return q, v


def _lock(fd: int, *, wait: bool = True) -> bool:
    """Exclusive advisory lock on an open file; False if ``wait`` is off and it is held."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no locks, no stale-file detection
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True


def remove_stale_temporaries(path: str | Path) -> list[Path]:
    """Remove the temporaries that :func:`atomic_write` left beside ``path`` in killed runs.

    A temporary of ``path`` is named ``.<name>.<8 characters><suffix>`` (``tempfile.mkstemp``);
    a live writer holds a lock on it until the rename, so one that can be locked belongs to no
    running process and is deleted. Symbolic links and other files are never touched.

    Returns:
        The files removed.
    """
    path = Path(path)
    pattern = re.compile(rf"^\.{re.escape(path.name)}\.[A-Za-z0-9_]{{8}}{re.escape(path.suffix)}$")
    removed: list[Path] = []
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return removed
    for entry in entries:
        if not pattern.match(entry.name) or not entry.is_file(follow_symlinks=False):
            continue
        try:
            fd = os.open(entry.path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
        except OSError:
            continue
        try:
            if _lock(fd, wait=False):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            pass
        finally:
            os.close(fd)
    return removed
