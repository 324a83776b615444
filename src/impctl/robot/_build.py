"""Pinocchio builds the model from a prepared URDF text; urdfdom's own messages are captured.

urdfdom prints ``Error:`` lines on the C++ stderr (file descriptor 2) before Pinocchio raises;
:func:`build_model` collects them, so the command line shows only impctl's one line, which
quotes them. Every place that builds a Pinocchio model from URDF text goes through here.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator
from typing import Any

from impctl import _urdf_checks
from impctl.errors import RobotDescriptionError

__all__ = ["build_model"]


@contextlib.contextmanager
def _captured_stderr(into: list[str]) -> Iterator[None]:
    """Collect what C++ code writes to file descriptor 2 (urdfdom's ``Error:`` lines)."""
    try:
        saved = os.dup(2)
    except OSError:  # no stderr at all: nothing to capture
        yield
        return
    with tempfile.TemporaryFile() as tmp:
        try:
            sys.stderr.flush()
            os.dup2(tmp.fileno(), 2)
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            into.extend(
                ln.strip() for ln in tmp.read(1 << 16).decode("utf-8", "replace").splitlines()
            )


def build_model(text: str, where: str, root_joint: Any = None) -> Any:
    """Pinocchio's model of a URDF text; urdfdom's messages become part of the one-line error.

    urdfdom prints its own ``Error:`` lines on the C++ stderr before Pinocchio raises; they are
    captured, so the command line shows only impctl's line, which quotes them.

    Args:
        text: The URDF (as prepared by :func:`prepare_urdf`).
        where: The file, for messages.
        root_joint: A Pinocchio root joint model (None: fixed to the world).

    Returns:
        The ``pinocchio.Model``.

    Raises:
        RobotDescriptionError: urdfdom or Pinocchio rejects the URDF.
    """
    import pinocchio as pin

    said: list[str] = []
    try:
        with _captured_stderr(said):
            if root_joint is None:
                model = pin.buildModelFromXML(text, mimic=False)
            else:
                model = pin.buildModelFromXML(text, root_joint, mimic=False)
    except (RuntimeError, ValueError, TypeError, OverflowError) as exc:
        detail = "; ".join(
            [ln for ln in said if ln and "Error" in ln][:3] or [ln for ln in said if ln][:2]
        )
        reason = str(exc).strip().replace("\n", " ")[:300]
        raise RobotDescriptionError(
            f"{where}: Pinocchio cannot build the model ({reason}"
            + (f"; urdfdom: {detail[:300]}" if detail else "")
            + ")"
        ) from exc
    notes = [ln for ln in said if ln]
    if notes:
        _urdf_checks.warn(f"{where}: urdfdom: {'; '.join(notes[:3])[:300]}")
    return model
