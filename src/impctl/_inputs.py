"""The one reader of text inputs (sidecars, scenario and state files) and of TOML ones.

A file that is not UTF-8, larger than the cap, a folder or unreadable, and TOML that is malformed
or nested too deeply for the parser, are each the same one-line refusal, raised as the
:class:`~impctl.errors.ImpctlError` subclass of the input that was read.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from impctl.errors import ImpctlError

__all__ = ["MAX_TEXT_INPUT", "read_text_input", "read_toml_input"]


#: Largest text input read (sidecars, scenario files, state files) [bytes].
MAX_TEXT_INPUT = 1 << 20


def read_text_input(
    path: str | Path,
    what: str,
    error: type[ImpctlError],
    max_bytes: int = MAX_TEXT_INPUT,
) -> str:
    """The text of an input file: UTF-8 (a BOM allowed), at most ``max_bytes``; else one line.

    Every text input impctl reads (sidecars, scenario and state files) goes through here, so a
    file that is not UTF-8, too large, a folder or unreadable is the same one-line refusal.

    Args:
        path: The file.
        what: How messages name it (e.g. ``"sidecar"``).
        error: The :class:`~impctl.errors.ImpctlError` subclass to raise.
        max_bytes: Largest size accepted.

    Raises:
        error: Unreadable, larger than ``max_bytes``, or not UTF-8 (the byte and offset named).
    """
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            raw = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"{what} {p}: cannot read ({exc.strerror or exc})") from exc
    if len(raw) > max_bytes:
        raise error(f"{what} {p}: larger than {max_bytes} bytes")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(
            f"{what} {p}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); "
            "save it as UTF-8"
        ) from exc


def read_toml_input(
    path: str | Path, what: str, error: type[ImpctlError], max_bytes: int = MAX_TEXT_INPUT
) -> dict[str, Any]:
    """A TOML input file read by :func:`read_text_input` and parsed; malformed is one line.

    Deeply nested arrays or tables (which exhaust the parser's recursion) are malformed too.
    """
    text = read_text_input(path, what, error, max_bytes)
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError, ValueError) as exc:
        reason = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)[:160]
        raise error(f"{what} {path}: malformed TOML ({reason})") from exc
