"""Public names of a package imported on first use (PEP 562).

A package ``__init__`` lists its public names and the module that defines each, then::

    __getattr__, __dir__ = lazy_names(__name__, globals(), _LAZY)

so ``import impctl`` (and the command line's ``--help``) does not load Pinocchio or SciPy.

A public name may share its name with the submodule that defines it (``impctl.simulate`` the
function, in ``impctl/simulate.py``). Importing that submodule binds the submodule to the
package attribute; the package then binds the public name instead, exactly as an eager
``from impctl.simulate import simulate`` in ``__init__`` would.
"""

from __future__ import annotations

import importlib
import sys
import types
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

    mod = sys.modules[package]

    class _Package(type(mod)):  # type: ignore[misc]
        def __setattr__(self, attr: str, value: Any) -> None:
            if (
                isinstance(value, types.ModuleType)
                and names.get(attr) == value.__name__ == f"{package}.{attr}"
                and hasattr(value, attr)
            ):
                value = getattr(value, attr)  # the public name, not its same-named submodule
            super().__setattr__(attr, value)

        def __reduce__(self) -> tuple[Any, tuple[str]]:
            # By reference, as for a plain module: Dask returns ``__import__("impctl")`` results
            # and pickles functions' globals, and this class is local to ``lazy_names``.
            return importlib.import_module, (self.__name__,)

    mod.__class__ = _Package
    return __getattr__, __dir__
