"""Optional extras, imported only by the feature that needs them.

The core install (``pip install impctl``) runs every feature of the seed; a few features need a
package that not everyone wants (MuJoCo for contact-engine validation, Crocoddyl for the OCP
baseline, Dask for a remote scheduler). Each such feature calls :func:`require` at its start,
before it computes or writes anything, so a missing extra is one line naming the install::

    impctl: safe-fall validate needs MuJoCo: pip install 'impctl[validate]'

:data:`EXTRAS` is the one table of those packages; ``tests/test_optional_extras.py`` checks that
no public entry point (``import impctl``, every ``--help``, the README's main command) imports
any of them.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType

from impctl.errors import MissingExtraError

__all__ = ["EXTRAS", "Extra", "available", "require"]


@dataclass(frozen=True)
class Extra:
    """An optional dependency: its import name, display name and the pip extra that installs it."""

    module: str
    display: str
    extra: str


#: Every optional dependency impctl may import, by import name.
EXTRAS: dict[str, Extra] = {
    "mujoco": Extra("mujoco", "MuJoCo", "validate"),
    "crocoddyl": Extra("crocoddyl", "Crocoddyl", "ocp"),
    "distributed": Extra("distributed", "Dask distributed", "dist"),
    "dask": Extra("dask", "Dask", "dist"),
    "fast_simplification": Extra("fast_simplification", "fast-simplification", "viz"),
}


def install_hint(module: str) -> str:
    """``pip install 'impctl[EXTRA]'`` for an optional module."""
    return f"pip install 'impctl[{EXTRAS[module].extra}]'"


def available(module: str) -> bool:
    """True when the optional ``module`` imports."""
    try:
        importlib.import_module(module)
    except ImportError:
        return False
    return True


def require(
    module: str, feature: str, *, error: type[MissingExtraError] = MissingExtraError
) -> ModuleType:
    """Import the optional ``module`` for ``feature``, or raise one line naming the install.

    Args:
        module: An import name listed in :data:`EXTRAS`.
        feature: What needs it, as the user asked for it (``"safe-fall validate"``).
        error: The :class:`~impctl.errors.MissingExtraError` subclass to raise.

    Returns:
        The imported module.

    Raises:
        MissingExtraError: ``module`` does not import (its reason in parentheses).
    """
    spec = EXTRAS[module]
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise error(f"{feature} needs {spec.display}: {install_hint(module)} ({reason})") from exc
