"""Argument types of the command line: numbers that are finite and inside a stated range.

``argparse`` calls them on the text of one option; a bad value becomes argparse's one-line
error (exit status 2) naming the option, the value and the valid range.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = [
    "bounded_float",
    "bounded_int",
    "output_path",
    "add_rng_seed",
    "add_scheduler",
    "scheduler_address",
    "SCHEDULER_WARNING",
]

#: What ``--scheduler`` means for security (in every ``--help`` that offers it, and the docs).
SCHEDULER_WARNING = (
    "Dask exchanges pickled functions and results with the scheduler and its workers: whoever "
    "runs or can reach that scheduler can run any code in this process and on the workers. "
    "Give only a scheduler you run yourself on a network you trust (tls:// to encrypt)."
)


def _range(lo: float | None, hi: float | None, lo_open: bool) -> str:
    left = "" if lo is None else f"{lo:g} {'<' if lo_open else '≤'} "
    right = "" if hi is None else f" ≤ {hi:g}"
    return f"{left}x{right}"


def bounded_float(
    lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, unit: str = ""
) -> Callable[[str], float]:
    """A finite float with ``lo ≤ x ≤ hi`` (``lo < x`` if ``lo_open``)."""

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from exc
        bad = not math.isfinite(x) or (lo is not None and (x < lo or (lo_open and x == lo)))
        if bad or (hi is not None and x > hi):
            u = f" [{unit}]" if unit else ""
            raise argparse.ArgumentTypeError(
                f"{text}: give a finite number with {_range(lo, hi, lo_open)}{u}"
            )
        return x

    parse.__name__ = "number"
    return parse


def bounded_int(lo: int | None = None, hi: int | None = None) -> Callable[[str], int]:
    """An integer with ``lo ≤ n ≤ hi`` (decimal digits only: ``1e3`` and ``0x10`` are refused)."""

    def parse(text: str) -> int:
        try:
            n = int(text, 10)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from exc
        if (lo is not None and n < lo) or (hi is not None and n > hi):
            raise argparse.ArgumentTypeError(
                f"{text}: give an integer with {_range(lo, hi, False)}"
            )
        return n

    parse.__name__ = "integer"
    return parse


def output_path(text: str) -> Path:
    """An output path given on the command line: not empty (``Path("")`` would mean ``.``)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("empty path; give a file or directory name")
    return Path(text)


class _DeprecatedAlias(argparse.Action):
    """An old spelling of an option: stores into the new option's dest and says so on stderr."""

    def __init__(self, option_strings: list[str], dest: str, *, new: str, **kwargs: Any) -> None:
        self.new = new
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        sys.stderr.write(f"impctl: {option_string} is deprecated; use {self.new}\n")
        setattr(namespace, self.dest, values)


def add_rng_seed(
    parser: argparse.ArgumentParser,
    *,
    type: Callable[[str], Any] = str,
    default: Any = 0,
    help: str = "seed of the random number generator (default 0)",
    dest: str = "rng_seed",
) -> None:
    """Add ``--rng-seed N`` and its deprecated spelling ``--seed N`` (hidden; same ``dest``).

    In impctl "seed" names the dissertation; a random-number seed is ``--rng-seed``. ``--seed``
    keeps old command lines working for one release and prints a deprecation line on stderr.
    """
    parser.add_argument("--rng-seed", dest=dest, type=type, default=default, metavar="N", help=help)
    parser.add_argument(
        "--seed",
        dest=dest,
        type=type,
        default=argparse.SUPPRESS,
        help=argparse.SUPPRESS,
        metavar="N",
        action=_DeprecatedAlias,
        new="--rng-seed",
    )


def scheduler_address(text: str) -> str:
    """A Dask scheduler address, checked by :func:`impctl._parallel.parse_scheduler`."""
    from impctl._parallel import parse_scheduler
    from impctl.errors import ParallelError

    try:
        parse_scheduler(text)
    except ParallelError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--scheduler ")) from exc
    return text.strip()


def add_scheduler(
    parser: argparse.ArgumentParser, what: str = "instead of local processes"
) -> None:
    """Add ``--scheduler ADDR`` with its address check and the security warning in its help."""
    parser.add_argument(
        "--scheduler",
        type=scheduler_address,
        default=None,
        metavar="ADDR",
        help=f"Dask scheduler address tcp://HOST:PORT or tls://HOST:PORT, {what} (start one "
        "with 'dask scheduler' and workers with 'dask worker ADDR'). "
        + SCHEDULER_WARNING.replace("%", "%%"),
    )
