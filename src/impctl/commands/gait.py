"""``impctl gait design ROBOT [options] [--json OUT]``: design an energy-conserving gait.

With no options the seed's choices are used: Eq. (7.45) for ``biped5`` (one-step gait),
Eq. (7.57) for ``biped5_dissimilar`` (two-step gait), Sec. 7.3.1.4 for ``swb_ch7``. The command
prints the gait parameters and the residuals of the sufficient conditions (7.2)–(7.4) and
writes them as JSON (atomically) with ``--json``.

To watch a gait walk in a browser: ``impctl run biped5_gait_one_step --animate gait.html`` (the
designed gait, four steps) and ``impctl run biped5_walking_closed_loop --animate walk.html``
(ten steps in closed loop; ``swb_walking_closed_loop`` for the wheel biped); ``impctl run
--list`` says what each scenario animates.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from impctl._io import atomic_write, check_output_path
from impctl.errors import GaitError

__all__ = ["add_commands", "write_json_atomic"]

_OPTION_KEYS = ("beta_deg", "a2", "a3", "a4", "C", "cv", "A", "sdot_deg")
#: Accepted ranges of the options (the others: ±100): a step angle of 0.01° to 180°, an initial
#: ankle velocity within ±3600 deg/s.
_RANGES = {"beta_deg": (0.01, 180.0), "sdot_deg": (-3600.0, 3600.0)}


def write_json_atomic(data: Any, path: Path) -> None:
    """Write JSON to ``path`` by impctl's output-path rule (:func:`impctl._io.atomic_write`).

    Raises:
        OutputPathError: The path cannot be written (a directory, under a file, too long...).
    """
    text = json.dumps(data, indent=2, default=float) + "\n"
    atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"), "--json")


def _fmt(x: Any) -> str:
    return f"{x: .6f}" if isinstance(x, float) else str(x)


def _run(args: argparse.Namespace) -> int:
    from impctl.gait.design import DesignOptions, design_for_robot
    from impctl.robot.loading import load_robot

    values = {k: getattr(args, k) for k in _OPTION_KEYS if getattr(args, k) is not None}
    for k, v in values.items():
        if not math.isfinite(v):
            raise GaitError(f"--{k.replace('_', '-')} must be a finite number, got {v}")
        lo, hi = _RANGES.get(k, (-100.0, 100.0))
        if not lo <= v <= hi:
            raise GaitError(
                f"--{k.replace('_', '-')} {v:g} is out of range; valid: {lo:g} to {hi:g}"
            )
    if args.json is not None:
        check_output_path(args.json, "--json")
    robot = load_robot(args.robot)
    report = design_for_robot(robot, DesignOptions(kind=args.kind, values=values))
    print(f"{report['robot']}: {report['kind']} energy-conserving gait")
    print("parameters:")
    for k, v in report["parameters"].items():
        extra = f"   (= {v / math.pi:.4f} pi)" if k.startswith("beta") else ""
        print(f"  {k:10s} {_fmt(v)}{extra}")
    res = report["residuals"]
    for step, r in enumerate(res if isinstance(res, list) else [res], start=1):
        print(f"condition residuals, step {step}:")
        for name in (
            "eq_7_2_potential_rad",
            "eq_7_3_kinetic_rad_s",
            "eq_7_4_no_impact_m_s",
            "energy_difference_J",
            "touchdown_height_m",
        ):
            print(f"  {name:24s} {r[name]:.3e}")
    if "metrics" in report:
        m = report["metrics"]
        print(
            f"zero work: {m['zero_work']}, no impact: {m['no_impact']}, "
            f"no scuffing: {m['no_scuffing']}, C_mt = {m['c_mt']:.2e}"
        )
    if args.json is not None:
        write_json_atomic(report, Path(args.json))
        print(f"wrote {args.json}")
    return 0


def add_commands(subparsers: Any) -> None:
    """Add ``gait design`` to the impctl command line."""
    gait = subparsers.add_parser(
        "gait",
        help="energy-conserving gaits (Chapter 7)",
        description="Energy-conserving gaits (Chapter 7): 'impctl gait design' prints a gait's "
        "parameters. Walking animations (browser, HTML) come from the scenarios: 'impctl run "
        "biped5_gait_one_step --animate gait.html' (the designed gait, four steps), 'impctl run "
        "biped5_walking_closed_loop --animate walk.html' (ten steps in closed loop; "
        "swb_walking_closed_loop for the wheel biped); 'impctl run --list' says what each "
        "scenario animates.",
    )
    sub = gait.add_subparsers(dest="gait_command", metavar="COMMAND", parser_class=type(gait))
    p = sub.add_parser(
        "design",
        help="design a gait and print its parameters and condition residuals",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("robot", metavar="ROBOT", help="bundled robot name or URDF path")
    p.add_argument(
        "--kind",
        choices=("one_step", "two_step", "swb"),
        default=None,
        help="gait kind (default: the seed's for this robot)",
    )
    p.add_argument("--beta-deg", dest="beta_deg", type=float, help="step angle beta [deg]")
    p.add_argument("--a2", type=float, help="a2 (Eq. 7.44/7.47)")
    p.add_argument("--a3", type=float, help="a3")
    p.add_argument("--a4", type=float, help="a4 (two-step gaits)")
    p.add_argument("--C", dest="C", type=float, help="torso amplitude C")
    p.add_argument("--cv", type=float, help="c_v of Eq. (7.49) (two-step gaits)")
    p.add_argument("--A", dest="A", type=float, help="SWB torso amplitude A (Eq. 7.26)")
    p.add_argument(
        "--sdot-deg", dest="sdot_deg", type=float, help="initial stance-ankle velocity [deg/s]"
    )
    p.add_argument("--json", metavar="OUT", default=None, help="write the report as JSON to OUT")
    p.set_defaults(func=_run)

    def _no_sub(args: argparse.Namespace) -> int:
        gait.print_help()
        return 2

    gait.set_defaults(func=_no_sub)
