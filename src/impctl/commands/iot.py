"""``impctl iot de`` and ``impctl iot search``: discrete equivalents and DEMP search (Ch. 8)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from impctl._io import atomic_write, check_output_path
from impctl.errors import SystemDescriptionError

if TYPE_CHECKING:
    import numpy as np

__all__ = ["add_commands", "write_json_atomic"]


def write_json_atomic(path: str | Path, data: Any) -> None:
    """Write ``data`` as JSON to ``path`` by impctl's output-path rule (``_io.atomic_write``)."""
    text = json.dumps(data, indent=2) + "\n"
    atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"), "--json")


def _fmt_zeros(zeros: np.ndarray) -> str:
    if zeros.size == 0:
        return "none"
    return ", ".join(
        f"{z.real:.4f}" if abs(z.imag) < 1e-9 else f"{z.real:.4f}{z.imag:+.4f}i" for z in zeros
    )


def _cmd_de(args: argparse.Namespace) -> int:
    import numpy as np

    from impctl.iot.discrete_equivalent import discrete_equivalent_tf

    _check_common(args)
    de = discrete_equivalent_tf(args.num, args.den, args.delta, args.p)
    data = {
        "delta": de.delta,
        "p": de.p,
        "B_bar": de.B_bar.ravel().tolist(),
        "num": de.num.tolist(),
        "den": de.den.tolist(),
        "zeros": [[float(z.real), float(z.imag)] for z in de.zeros],
        "poles": [[float(z.real), float(z.imag)] for z in de.poles],
        "gain": de.gain,
        "minimum_phase": de.minimum_phase,
    }
    print(f"discrete equivalent (Eq. 8.7), delta = {de.delta:g} s, p = {de.p:g}")
    b_bar = np.round(de.B_bar.ravel(), 6).tolist()
    print(f"  B_bar (controllable canonical realisation) = {b_bar}")
    print(f"  gain  = {de.gain:.6g}")
    print(f"  zeros = {_fmt_zeros(de.zeros)}")
    print(f"  poles = {_fmt_zeros(de.poles)}")
    print(f"  minimum phase: {'yes' if de.minimum_phase else 'no'}")
    if args.json:
        write_json_atomic(args.json, data)
        print(f"wrote {args.json}")
    return 0


#: Longest polynomial (degree + 1) the Chapter 8 commands accept.
MAX_POLY_LENGTH = 13
#: Largest grid size per axis of ``iot search``.
MAX_GRID = 500


def _check_common(args: argparse.Namespace) -> None:
    """Refuse unbounded or meaningless input before any computation (one line each)."""
    for flag, coeffs in (("--num", args.num), ("--den", args.den)):
        if len(coeffs) > MAX_POLY_LENGTH:
            raise SystemDescriptionError(
                f"{flag}: {len(coeffs)} coefficients; at most {MAX_POLY_LENGTH} (degree 12)"
            )
        if not all(math.isfinite(x) and abs(x) <= 1e12 for x in coeffs):
            raise SystemDescriptionError(f"{flag}: coefficients must be finite, |c| <= 1e12")
    if args.json:
        check_output_path(args.json, "--json")


def _check_search(args: argparse.Namespace) -> None:
    _check_common(args)
    for flag, n in (("--delta-n", args.delta_n), ("--p-n", args.p_n)):
        if not 1 <= n <= MAX_GRID:
            raise SystemDescriptionError(f"{flag} {n}: give a grid size from 1 to {MAX_GRID}")
    for flag, x in (
        ("--delta-min", args.delta_min),
        ("--delta-max", args.delta_max),
        ("--p-min", args.p_min),
        ("--p-max", args.p_max),
        ("--margin", args.margin),
    ):
        if not math.isfinite(x):
            raise SystemDescriptionError(f"{flag} {x}: must be a finite number")
    if not 0 < args.delta_min <= args.delta_max <= 100.0:
        raise SystemDescriptionError(
            f"--delta-min {args.delta_min:g}, --delta-max {args.delta_max:g}: need "
            "0 < delta-min <= delta-max <= 100 [s]"
        )
    if not 0 < args.p_min <= args.p_max < 1:
        raise SystemDescriptionError(
            f"--p-min {args.p_min:g}, --p-max {args.p_max:g}: need 0 < p-min <= p-max < 1"
        )
    if args.margin < 0:
        raise SystemDescriptionError(f"--margin {args.margin:g}: must be >= 0 [1/s]")


def _cmd_search(args: argparse.Namespace) -> int:
    import numpy as np

    from impctl.iot._validate import tf_to_state_space
    from impctl.iot.search import search_switching_parameters

    _check_search(args)
    a, b, c = tf_to_state_space(args.num, args.den)
    res = search_switching_parameters(
        a,
        b,
        c,
        deltas=np.linspace(args.delta_min, args.delta_max, args.delta_n),
        ps=np.linspace(args.p_min, args.p_max, args.p_n),
        margin=args.margin,
        stabilise=args.stabilise,
    )
    rec = res.recommended()
    print(
        f"DEMP search: {int(res.feasible.sum())} of {res.feasible.size} grid points feasible, "
        f"{len(res.regions)} region(s)"
    )
    for note in res.notes:
        print(f"  {note}")
    for i, r in enumerate(res.regions, start=1):
        print(
            f"  region {i}: {r.size} points, delta in [{r.delta_range[0]:.3g}, "
            f"{r.delta_range[1]:.3g}], p in [{r.p_range[0]:.3g}, {r.p_range[1]:.3g}], "
            f"best margin {r.best_margin:.3g} at delta = {r.best_margin_point[0]:.3g}, "
            f"p = {r.best_margin_point[1]:.3g}"
        )
    print("  trade-off (Remark 8.4.3): delta, p, error factor")
    for t in res.tradeoff:
        print(f"    {t.delta:8.4g} {t.p:6.3g} {t.error_factor:10.4g}")
    print(f"  smallest predicted error: delta = {rec.delta:.4g}, p = {rec.p:.3g}")
    if args.json:
        write_json_atomic(args.json, res.as_dict())
        print(f"wrote {args.json}")
    return 0


def _add_tf(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--num",
        type=float,
        nargs="+",
        required=True,
        help="numerator coefficients, highest power first",
    )
    p.add_argument(
        "--den",
        type=float,
        nargs="+",
        required=True,
        help="denominator coefficients, highest power first",
    )
    p.add_argument("--json", metavar="OUT", help="also write the result as JSON to OUT")


def add_commands(subparsers: Any) -> None:
    """Add ``iot de`` and ``iot search`` to the ``impctl`` parser."""
    iot = subparsers.add_parser(
        "iot",
        help="intermittent output tracking (Chapter 8)",
        description="Discrete equivalents of switched-input linear SISO systems (Ch. 8).",
    )
    sub = iot.add_subparsers(dest="iot_command", metavar="SUBCOMMAND", parser_class=type(iot))
    de = sub.add_parser(
        "de",
        help="DE system (Eq. 8.7): B_bar, zeros, gain",
        description="Print the discrete equivalent of num/den for (delta, p); with --json, "
        "write B_bar, zeros ([re, im] pairs), gain and minimum_phase to OUT.",
    )
    _add_tf(de)
    de.add_argument("--delta", type=float, required=True, help="switching period [s] (> 0)")
    de.add_argument("--p", type=float, required=True, help="duty fraction in (0, 1)")
    de.set_defaults(func=_cmd_de)
    se = sub.add_parser(
        "search",
        help="search (delta, p) for a minimum-phase DE system",
        description="Scan a (delta, p) grid for DEMP systems; print feasible regions and the "
        "Remark 8.4.3 trade-off; with --json, write them to OUT.",
    )
    _add_tf(se)
    se.add_argument("--delta-min", type=float, default=0.05)
    se.add_argument("--delta-max", type=float, default=2.0)
    se.add_argument("--delta-n", type=int, default=40)
    se.add_argument("--p-min", type=float, default=0.05)
    se.add_argument("--p-max", type=float, default=0.95)
    se.add_argument("--p-n", type=int, default=19)
    se.add_argument(
        "--margin",
        type=float,
        default=0.0,
        help="required distance of the DE zeros from the imaginary axis [1/s]",
    )
    se.add_argument(
        "--stabilise",
        action="store_true",
        help="pre-stabilise an unstable plant by pole placement (Remark 8.4.2)",
    )
    se.set_defaults(func=_cmd_search)
    iot.set_defaults(func=lambda _args: iot.print_help() or 2)
