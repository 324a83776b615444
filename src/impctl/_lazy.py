"""Public names of a package imported on first use (PEP 562).

A package ``__init__`` lists its public names and the module that defines each, then::

    __getattr__, __dir__ = lazy_names(__name__, globals(), _LAZY)

so ``import impctl`` (and the command line's ``--help``) does not load Pinocchio or SciPy.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_names(
    package: str, namespace: dict[str, Any], names: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """Module ``__getattr__`` and ``__dir__`` importing ``names`` (name → module) on first use."""

    def __getattr__(name: str) -> Any:
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(names))

    return __getattr__, __dir__
