"""``impctl sweep peak-torque|tune``: realisable impulses and Sec. 3.3.3 tuning (beyond the seed).

* ``impctl sweep peak-torque [NAMES...] [--factors 1000,100,30,10] [--workers N] [--json OUT]``
  prints the cap table of :func:`impctl.runners.sweeps.peak_torque_sweep`;
* ``impctl sweep tune [--trials N] [--rng-seed N] [--workers N] [--json OUT]`` runs
  :func:`impctl.runners.sweeps.tune_impulsive_pumping` and prints the best admissible trial vs.
  the seed's 5.35 s.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from impctl._cli_types import add_rng_seed, bounded_float, bounded_int
from impctl._io import check_output_path, write_json
from impctl.commands.safe_fall.common import MIN_GAIN
from impctl.errors import SweepCliError

#: Largest number of random trials of ``sweep tune`` (each is one swing-up simulation).
MAX_TRIALS = 100_000

__all__ = [
    "add_commands",
]


def _progress(what: str):
    def report(done: int, total: int) -> None:
        sys.stderr.write(f"\r{what}: {done}/{total} runs")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return report


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``sweep`` with the ``peak-torque`` and ``tune`` actions."""
    p = sub.add_parser(
        "sweep",
        help="peak-torque cap sweep of the swing-ups; Sec. 3.3.3 tuning",
        description="Beyond the seed: swing-up under an impulse peak-torque cap, "
        "and a random search of (λ, γ, α, first impulse) of Sec. 3.3.3.",
    )
    s = p.add_subparsers(dest="sweep", metavar="ACTION")
    pk = s.add_parser("peak-torque", help="swing-up time/success as the impulse cap falls")
    pk.add_argument("names", nargs="*", help="swing-up scenarios (default: all of Chs. 2-3)")
    pk.add_argument(
        "--factors",
        default="1000,100,30,10",
        help="caps as multiples of the ideal run's max continuous torque",
    )
    pk.add_argument(
        "--gain",
        type=bounded_float(MIN_GAIN, 1e6, unit="1/s"),
        default=1e4,
        help=f"high-gain k [1/s], {MIN_GAIN:g} to 1e6 (below, an impulse is no longer short: "
        "the high-gain runs take minutes and realise nothing impulsive)",
    )
    pk.add_argument("--workers", type=bounded_int(1, 1024), default=min(2, os.cpu_count() or 1))
    pk.add_argument("--json", type=Path, dest="json_out")
    pk.set_defaults(func=_peak)
    tu = s.add_parser("tune", help="search λ, γ, α, v_first for the fastest Acrobot swing-up")
    tu.add_argument("--trials", type=bounded_int(1, MAX_TRIALS), default=256)
    tu.add_argument(
        "--refine",
        type=bounded_int(0, MAX_TRIALS),
        default=96,
        help="second-stage trials near the best",
    )
    add_rng_seed(tu, type=bounded_int(0, 2**32 - 1), help="seed of the random trials (default 0)")
    tu.add_argument("--workers", type=bounded_int(1, 1024), default=min(2, os.cpu_count() or 1))
    tu.add_argument("--json", type=Path, dest="json_out")
    tu.set_defaults(func=_tune)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _peak(args: argparse.Namespace) -> int:
    from impctl.runners.sweeps import SWINGUP_SCENARIOS, format_cap_table, peak_torque_sweep

    try:
        factors = [float(x) for x in str(args.factors).split(",") if x.strip()]
    except ValueError as exc:
        raise SweepCliError(
            f"--factors must be comma-separated numbers, got {args.factors!r}"
        ) from exc
    if not factors or len(factors) > 100 or not all(0 < f <= 1e6 for f in factors):
        raise SweepCliError(
            f"--factors {args.factors!r}: give 1 to 100 comma-separated numbers in (0, 1e6]"
        )
    if args.json_out is not None:
        check_output_path(args.json_out, "--json")
    args.workers = min(args.workers, os.cpu_count() or 1)
    rows = peak_torque_sweep(
        args.names or SWINGUP_SCENARIOS,
        factors,
        gain=args.gain,
        workers=args.workers,
        progress=_progress("peak-torque sweep"),
    )
    print(format_cap_table(rows))
    if args.json_out:
        write_json(args.json_out, {"rows": rows})
    return 0


def _tune(args: argparse.Namespace) -> int:
    from impctl.runners.sweeps import tune_impulsive_pumping

    if args.json_out is not None:
        check_output_path(args.json_out, "--json")
    args.workers = min(args.workers, os.cpu_count() or 1)

    res = tune_impulsive_pumping(
        args.trials, args.rng_seed, args.workers, n_refine=args.refine, progress=_progress("tuning")
    )
    b, s0 = res["best"], res["seed_point"]
    if s0:
        print(
            f"seed point (2.5, 60°, 5°, 3 rad/s): t = {s0.get('swingup_time_s')} s, "
            f"τ_c = {s0.get('max_continuous_torque_Nm')} N·m, stabilised {s0.get('stabilized')}"
        )
    if b:
        print(
            f"best of {len(res['trials'])} ({res['n_admissible']} admissible): λ = {b['lam']}, "
            f"γ = {b['gamma_deg']}°, α = {b['alpha_deg']}°, v_first = {b['v_first']} rad/s → "
            f"{b['swingup_time_s']:.3f} s, τ_c = {b['max_continuous_torque_Nm']:.2f} N·m "
            f"(seed: {res['seed_time_s']} s)"
        )
    else:
        print(f"no admissible trial among {len(res['trials'])} (τ_c ≤ 12.5 N·m and stabilised)")
    print(f"wall time {res['wall_s']:.1f} s")
    if args.json_out:
        write_json(args.json_out, res)
    return 0
