"""``impctl robustness``: swing-up success under model error, noise and sampled control.

* ``impctl robustness SCENARIO [SCENARIO ...] [--runs N] [--periods 1,2,5] [--handover roa]
  [--adapt MODE] [--set KEY=VALUE ...] [--workers N | --scheduler ADDR] [--json OUT]
  [--markdown OUT]`` prints the table of :func:`impctl.runners.robustness.robustness_table`
  (``all`` = every swing-up of Chs. 2–3) and writes
  it, with every run, as JSON and/or Markdown.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from impctl._cli_types import add_rng_seed, add_scheduler
from impctl.errors import RobustnessCliError

__all__ = [
    "add_commands",
]


def _progress(done: int, total: int) -> None:
    sys.stderr.write(f"\rrobustness: {done}/{total} runs")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``robustness``."""
    from impctl.robustness_cases import CASES

    p = sub.add_parser(
        "robustness",
        help="swing-up success rate with ±5 %% link parameters, noise, ZOH control",
        description="Run each swing-up as a policy in a fixed-step loop on plants with link "
        "parameters perturbed by ±5 %, angle noise σ = 0.002 rad, control held over 1, 2 and "
        "5 ms, torques limited to 10 × the seed's continuous torque; print success rate, "
        "swing-up time and peak torque. Writes nothing unless --json/--markdown is given. "
        f"Scenarios: {', '.join(CASES)}, or 'all'.",
    )
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="swing-up scenario or 'all'")
    p.add_argument("--runs", default="50", help="perturbed runs per cell (default 50)")
    p.add_argument("--periods", default="1,2,5", help="control periods in ms (default 1,2,5)")
    p.add_argument(
        "--handover",
        default="roa",
        choices=("roa", "seed"),
        help="robust ROA hand-over (default) or the seed's switch",
    )
    p.add_argument(
        "--adapt",
        default="none",
        choices=("none", "apex", "identify", "identify+apex"),
        help="energy adaptation of the swing-up (default none: the seed's laws)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        dest="options",
        help="scenario parameter or policy option for every run, e.g. --set stroke=deficit "
        "(repeatable; numbers and true/false are converted)",
    )
    add_rng_seed(p, default="0", help="seed of the first run (default 0)", dest="seed")
    p.add_argument(
        "--workers",
        default=str(min(2, os.cpu_count() or 1)),
        help="local processes (default min(2, cores); 1: in this process)",
    )
    add_scheduler(p)
    p.add_argument("--json", type=Path, dest="json_out", help="write the rows and every run")
    p.add_argument("--markdown", type=Path, dest="md_out", help="write the Markdown table")
    p.set_defaults(func=_run)


#: Most runs per cell: a bound on one study's length (100 000 runs take hours, not years).
MAX_RUNS = 100_000


def _int(text: str, what: str, lo: int, hi: int | None = None) -> int:
    valid = f"an integer ≥ {lo}" + (f" and ≤ {hi}" if hi is not None else "")
    try:
        val = int(str(text), 10)
    except ValueError:
        raise RobustnessCliError(f"{what} must be {valid}, got {str(text)[:40]!r}") from None
    if val < lo or (hi is not None and val > hi):
        raise RobustnessCliError(f"{what} must be {valid}, got {str(text)[:40]!r}")
    return val


def _options(items: list[str]) -> dict[str, object]:
    out: dict[str, object] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise RobustnessCliError(f"--set needs KEY=VALUE, got {item!r}")
        val: object = text
        if text.lower() in ("true", "false"):
            val = text.lower() == "true"
        else:
            try:
                val = float(text)
            except ValueError:
                pass
        out[key.strip()] = val
    return out


def _run(args: argparse.Namespace) -> int:
    from impctl.runners.robustness import CASES, robustness_table

    names = list(CASES) if args.scenarios == ["all"] else list(args.scenarios)
    bad = [n for n in names if n not in CASES]
    if bad:
        raise RobustnessCliError(f"unknown swing-up {bad[0]!r}; valid: {', '.join(CASES)} or 'all'")
    from impctl._io import check_output_path
    from impctl._parallel import resolve_workers

    runs = _int(args.runs, "--runs", 1, MAX_RUNS)
    options = _options(list(args.options))
    seed = _int(args.seed, "--rng-seed", 0, 2**32 - 1 - MAX_RUNS)
    workers, note = resolve_workers(
        _int(args.workers, "--workers", 1, 4096), scheduler=args.scheduler
    )
    try:
        periods = [float(x) * 1e-3 for x in str(args.periods).split(",") if x.strip()]
    except ValueError:
        raise RobustnessCliError(
            f"--periods must be comma-separated milliseconds > 0, got {args.periods!r}"
        ) from None
    if not periods or any(not (p > 0 and math.isfinite(p)) for p in periods):
        raise RobustnessCliError(
            f"--periods must be comma-separated milliseconds > 0, got {args.periods!r}"
        )
    if len(periods) > 64 or any(p > 10.0 for p in periods):
        raise RobustnessCliError(
            f"--periods: give at most 64 control periods of at most 10000 ms, got {args.periods!r}"
        )
    for out, flag in ((args.json_out, "--json"), (args.md_out, "--markdown")):
        if out is not None:
            check_output_path(out, flag)  # before any run: an exit 2 writes nothing
    if note:
        print(f"impctl: {note}", file=sys.stderr)
    from impctl.errors import StudyInterrupted

    try:
        rows = robustness_table(
            names,
            runs=runs,
            periods=periods,
            handover=args.handover,
            adapt=args.adapt,
            rng_seed=seed,
            workers=workers,
            scheduler=args.scheduler,
            progress=_progress,
            options=options,
        )
    except StudyInterrupted as exc:  # keep what finished, then exit as interrupted
        sys.stderr.write("\n")
        if exc.rows:
            _write_outputs(args, exc.rows, runs, options, interrupted=True)
        written = [str(p) for p in (args.json_out, args.md_out) if p is not None and exc.rows]
        print(
            f"impctl: interrupted after {exc.done}/{exc.total} runs"
            + (f"; the finished runs are in {', '.join(written)}" if written else ""),
            file=sys.stderr,
        )
        return 130
    _write_outputs(args, rows, runs, options, interrupted=False)
    return 0


def _write_outputs(
    args: argparse.Namespace,
    rows: list[dict[str, object]],
    runs: int,
    options: dict[str, object],
    *,
    interrupted: bool,
) -> None:
    from impctl._io import write_json
    from impctl._output_batch import write_outputs
    from impctl.runners.robustness import format_table

    table = format_table(rows)
    print(table)
    data: dict[str, object] = {
        "rows": rows,
        "runs": runs,
        "handover": args.handover,
        "adapt": args.adapt,
        "options": options,
    }
    if interrupted:
        data["interrupted"] = True  # the rows hold only the runs that finished

    def _md(p: Path) -> None:
        p.write_text(table + "\n", encoding="utf-8")

    write_outputs(  # all or nothing
        [
            (args.json_out, lambda p: write_json(p, data, "--json"), "--json"),
            (args.md_out, _md, "--markdown"),
        ]
    )
