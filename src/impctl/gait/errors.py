"""The error raised for an impossible or malformed gait request (part of the ImpctlError tree)."""

from __future__ import annotations

from impctl.errors import ImpctlError

__all__ = ["GaitError"]


class GaitError(ImpctlError, ValueError):
    """A gait cannot be designed or evaluated.

    Bad parameters, an unknown robot family, or a boundary-value problem without a solution;
    the message says which and what is valid.
    """
