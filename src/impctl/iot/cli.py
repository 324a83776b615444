"""``impctl iot de`` and ``impctl iot search``: discrete equivalents and DEMP search (Ch. 8)."""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from impctl.iot._validate import tf_to_state_space
from impctl.iot.discrete_equivalent import discrete_equivalent_tf
from impctl.iot.search import search_switching_parameters

__all__ = ["add_commands", "write_json_atomic"]


def write_json_atomic(path: str | Path, data: Any) -> None:
    """Write ``data`` as JSON to ``path`` atomically (temp file in the same directory, replace)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2)
            fh.write("\n")
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _fmt_zeros(zeros: np.ndarray) -> str:
    if zeros.size == 0:
        return "none"
    return ", ".join(
        f"{z.real:.4f}" if abs(z.imag) < 1e-9 else f"{z.real:.4f}{z.imag:+.4f}i" for z in zeros
    )


def _cmd_de(args: argparse.Namespace) -> int:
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


def _cmd_search(args: argparse.Namespace) -> int:
    a, b, c = tf_to_state_space(args.num, args.den)
    res = search_switching_parameters(
        a, b, c,
        deltas=np.linspace(args.delta_min, args.delta_max, args.delta_n),
        ps=np.linspace(args.p_min, args.p_max, args.p_n),
        margin=args.margin,
        stabilise=args.stabilise,
    )
    rec = res.recommended()
    print(f"DEMP search: {int(res.feasible.sum())} of {res.feasible.size} grid points feasible, "
          f"{len(res.regions)} region(s)")
    for note in res.notes:
        print(f"  {note}")
    for i, r in enumerate(res.regions, start=1):
        print(f"  region {i}: {r.size} points, delta in [{r.delta_range[0]:.3g}, "
              f"{r.delta_range[1]:.3g}], p in [{r.p_range[0]:.3g}, {r.p_range[1]:.3g}], "
              f"best margin {r.best_margin:.3g} at delta = {r.best_margin_point[0]:.3g}, "
              f"p = {r.best_margin_point[1]:.3g}")
    print("  trade-off (Remark 8.4.3): delta, p, error factor")
    for t in res.tradeoff:
        print(f"    {t.delta:8.4g} {t.p:6.3g} {t.error_factor:10.4g}")
    print(f"  smallest predicted error: delta = {rec.delta:.4g}, p = {rec.p:.3g}")
    if args.json:
        write_json_atomic(args.json, res.as_dict())
        print(f"wrote {args.json}")
    return 0


def _add_tf(p: argparse.ArgumentParser) -> None:
    p.add_argument("--num", type=float, nargs="+", required=True,
                   help="numerator coefficients, highest power first")
    p.add_argument("--den", type=float, nargs="+", required=True,
                   help="denominator coefficients, highest power first")
    p.add_argument("--json", metavar="OUT", help="also write the result as JSON to OUT")


def add_commands(subparsers: Any) -> None:
    """Add ``iot de`` and ``iot search`` to the ``impctl`` parser."""
    iot = subparsers.add_parser(
        "iot", help="intermittent output tracking (Chapter 8)",
        description="Discrete equivalents of switched-input linear SISO systems (Ch. 8).",
    )
    sub = iot.add_subparsers(dest="iot_command", metavar="SUBCOMMAND",
                             parser_class=type(iot))
    de = sub.add_parser(
        "de", help="DE system (Eq. 8.7): B_bar, zeros, gain",
        description="Print the discrete equivalent of num/den for (delta, p); with --json, "
                    "write B_bar, zeros ([re, im] pairs), gain and minimum_phase to OUT.",
    )
    _add_tf(de)
    de.add_argument("--delta", type=float, required=True, help="switching period [s] (> 0)")
    de.add_argument("--p", type=float, required=True, help="duty fraction in (0, 1)")
    de.set_defaults(func=_cmd_de)
    se = sub.add_parser(
        "search", help="search (delta, p) for a minimum-phase DE system",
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
    se.add_argument("--margin", type=float, default=0.0,
                    help="required distance of the DE zeros from the imaginary axis [1/s]")
    se.add_argument("--stabilise", action="store_true",
                    help="pre-stabilise an unstable plant by pole placement (Remark 8.4.2)")
    se.set_defaults(func=_cmd_search)
    iot.set_defaults(func=lambda _args: (iot.print_help() or 2))
