"""Argument types and shared helpers of the ``impctl safe-fall`` subcommands."""

from __future__ import annotations

import argparse
import math
import sys

from impctl._io import read_state_file


def _samples(text: str) -> tuple[int, int]:
    """N (total, split as floor × 16 braking samples) or FLOORxBRAKE."""
    try:
        if "x" in text:
            a, b = text.split("x")
            out = (int(a), int(b))
        else:
            n = int(text)
            out = (max(1, n // 16), 16)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"--samples {text!r}: give a number of solutions (e.g. 2048) or FLOORxBRAKE (128x16)"
        ) from exc
    if out[0] < 1 or out[1] < 1:
        raise argparse.ArgumentTypeError("--samples must be positive")
    if out[0] * out[1] > MAX_SAMPLES:
        raise argparse.ArgumentTypeError(
            f"--samples {text}: at most {MAX_SAMPLES} solutions (e.g. 4096x256)"
        )
    return out


#: Largest library (floor states × braking velocities) the command line builds.
MAX_SAMPLES = 1 << 20


#: Below this high-gain k [1/s] the impulse lasts longer than ~14 ms (ln 1e6 / k): warned.
LOW_GAIN = 1000.0


#: Largest high-gain k [1/s] accepted (the integrator's step shrinks as 1/k).
MAX_GAIN = 1e7


def _gain(text: str) -> float:
    try:
        k = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--gain {text!r} is not a number [1/s]") from exc
    if not math.isfinite(k) or not 0.0 < k <= MAX_GAIN:
        raise argparse.ArgumentTypeError(
            f"{text}: the high-gain k must be in (0, {MAX_GAIN:g}] [1/s]"
        )
    return k


def _number(text: str) -> float:
    """A float (NaN and infinities are refused later, in one line naming the option)."""
    try:
        return float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from exc


def _change(text: str) -> float:
    try:
        x = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--change {text!r} is not a number of degrees") from exc
    if not math.isfinite(x) or not -180.0 < x <= 180.0:
        raise argparse.ArgumentTypeError(
            f"--change {text}: the change of fall direction must be in (-180, 180] degrees"
        )
    return x


def _load(args):
    from impctl.robot.loading import load_robot
    from impctl.safe_fall.run import initial_state

    robot = load_robot(args.robot)
    if args.state is not None:
        qd, vd = read_state_file(args.state)
        q0, v0 = initial_state(robot, qd, vd)
    else:
        q0, v0 = initial_state(robot)
    return robot, q0, v0


def _workers(args, scheduler: str | None = None) -> int:
    """``--workers`` checked and capped at the machine's cores (one line on stderr if capped)."""
    from impctl._parallel import parse_scheduler, resolve_workers

    if scheduler is not None:
        parse_scheduler(scheduler)
    workers, note = resolve_workers(args.workers, scheduler=scheduler)
    if note:
        print(f"impctl: {note}", file=sys.stderr)
    return workers


def _positive_number(flag: str, what: str):
    """An argparse type: a finite number > 0, else one line naming ``flag`` and ``what``."""

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"{flag} {text!r} is not a number") from exc
        if not math.isfinite(x) or x <= 0.0:
            raise argparse.ArgumentTypeError(f"{flag} {text}: {what}")
        return x

    return parse


def add_torque_budget(parser: argparse.ArgumentParser) -> None:
    """``--torque-factor`` and ``--impulse-duration``: the budget |I| <= c x effort x dt.

    The within-limits planner's refusals advise raising them, so every command that plans
    within the limits accepts them (defaults: ``TORQUE_FACTOR``, ``IMPULSE_DURATION`` of
    :mod:`impctl.safe_fall.limits.within_limits`).
    """
    parser.add_argument(
        "--torque-factor",
        type=_positive_number("--torque-factor", "the torque factor c must be a number > 0"),
        default=10.0,
        metavar="C",
        help="c of the impulse sets' torque budget |impulse| <= c x effort x dt (default 10)",
    )
    parser.add_argument(
        "--impulse-duration",
        type=_positive_number("--impulse-duration", "the impulse duration must be > 0 s"),
        default=0.02,
        metavar="S",
        help="dt [s] of the impulse sets' torque budget (default 0.02)",
    )
