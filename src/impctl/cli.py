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
from typing import TYPE_CHECKING

from impctl._version import __version__
from impctl.errors import ImpctlError

if TYPE_CHECKING:
    from pathlib import Path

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


#: What a numeric option declared with a plain ``type=float`` / ``type=int`` accepts: finite
#: numbers of magnitude at most this (options with a physical range declare their own
#: :func:`~impctl._cli_types.bounded_float`). 1e308 squared is infinity: no option needs it.
PLAIN_NUMBER_MAX = 1e9


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER  # `--change -1e-9` is a value

    def add_argument(self, *args, **kwargs):  # type: ignore[no-untyped-def, override]
        """Every numeric option is bounded: a plain ``float``/``int`` type becomes a finite one."""
        from impctl._cli_types import bounded_float, bounded_int

        if kwargs.get("type") is float:
            kwargs["type"] = bounded_float(-PLAIN_NUMBER_MAX, PLAIN_NUMBER_MAX)
        elif kwargs.get("type") is int:
            kwargs["type"] = bounded_int(-int(PLAIN_NUMBER_MAX), int(PLAIN_NUMBER_MAX))
        return super().add_argument(*args, **kwargs)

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


class _Interrupts:
    """Counts SIGINTs while the command runs, raising KeyboardInterrupt as Python's handler does.

    A Ctrl-C that lands while a C extension initialises (an ``import`` of SciPy's HiGHS,
    Pinocchio, Numba...) surfaces as ``ImportError: initialization failed`` instead of
    ``KeyboardInterrupt``; with the count the command line still reports an interrupt (exit 130)
    rather than a traceback.
    """

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, signum: int, frame: object) -> None:
        self.count += 1
        raise KeyboardInterrupt


def _interrupted(written: Sequence[Path] = ()) -> int:
    """Report a Ctrl-C (exit 130), naming the outputs that were already complete.

    ``written`` may hold files of a nested write (a staging folder) that were moved on or
    removed since; only those still in place are named.
    """
    there = list(dict.fromkeys(str(p) for p in written if p.is_file()))
    done = f" (already written, each whole: {', '.join(there)})" if there else ""
    print(f"impctl: interrupted{done}", file=sys.stderr)
    return 130


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status.

    With ``argv`` None (the process's own command line: the console script, ``python -m
    impctl``), SIGINT is ignored once the command has returned: its status is decided, and a
    Ctrl-C during the interpreter's teardown would otherwise end the process by the signal
    itself (Python restores the default action while it finalises), reporting an interrupt
    the command never had.
    """
    args_list = list(sys.argv[1:] if argv is None else argv)
    if args_list == ["--version"]:  # answered before the subcommands (and their imports) load
        print(f"impctl {__version__}")
        return 0
    import signal
    import threading
    import warnings

    from impctl._io import recording_outputs

    warnings.showwarning = _show_warning
    interrupts = _Interrupts()
    previous = None
    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous = signal.signal(signal.SIGINT, interrupts)
    with recording_outputs() as written:
        try:
            parser = build_parser()
            try:
                args = parser.parse_args(argv)
            except SystemExit as exc:  # argparse's one-line errors (exit 2) and --help (exit 0)
                return int(exc.code or 0)
            if not getattr(args, "func", None):
                parser.print_help()
                return 2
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
            return _interrupted(written)
        except ImportError:
            if interrupts.count:  # a Ctrl-C inside a C extension's initialisation
                return _interrupted(written)
            raise
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, signal.SIG_IGN if argv is None else previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
