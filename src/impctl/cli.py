"""The ``impctl`` command line.

Subcommands are contributed by the domain modules listed in ``_COMMAND_MODULES``; each has a
function ``add_commands(subparsers)`` that adds its parsers and sets ``func`` on them, a callable
``func(args) -> int``. Every :class:`~impctl.errors.ImpctlError` becomes one line on stderr and
exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
from collections.abc import Sequence

from impctl._version import __version__
from impctl.errors import ImpctlError

_COMMAND_MODULES = (
    "impctl.commands.robots",
    "impctl.commands.run",
    "impctl.commands.roa",
    "impctl.commands.sweeps",
    "impctl.commands.safe_fall",
    "impctl.commands.gait",
    "impctl.commands.iot",
    "impctl.commands.robot_init",
    "impctl.commands.robustness",
)


#: A negative number, also with an exponent or as -inf/-nan (a value, never an option).
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.I)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER  # `--change -1e-9` is a value

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"impctl: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every available subcommand."""
    parser = _Parser(
        prog="impctl",
        description="Impulsive control of underactuated mechanical systems.",
    )
    parser.add_argument("--version", action="version", version=f"impctl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in _COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name or (exc.name and name.startswith(exc.name + ".")):
                continue  # that domain is not built (yet)
            raise
        module.add_commands(sub)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    """Warnings as one line, ``impctl: warning: ...`` (no source line)."""
    print(f"impctl: warning: {message}", file=file or sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    if args_list == ["--version"]:  # answered before the subcommands (and their imports) load
        print(f"impctl {__version__}")
        return 0
    import warnings

    warnings.showwarning = _show_warning
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse's own one-line errors (exit 2) and --help (exit 0)
        return int(exc.code or 0)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except ImpctlError as exc:
        print(f"impctl: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `impctl inspect ... | head`
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print("impctl: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
