"""``impctl safe-fall``: the parsers of ``plan``, ``run``, ``validate``, ``ocp`` and ``floor``.

The handlers live in one module per subcommand (``plan_cli``, ``run_cli``, ``validate_cli``,
``ocp_cli``), their shared argument types in ``common_cli``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from impctl._cli_types import add_rng_seed, add_scheduler, bounded_float, bounded_int
from impctl.commands.safe_fall.common import _change, _gain, _number, _samples
from impctl.commands.safe_fall.floor import _add_floor
from impctl.commands.safe_fall.ocp import _add_ocp
from impctl.commands.safe_fall.plan import _plan
from impctl.commands.safe_fall.run import _run
from impctl.commands.safe_fall.validate import _add_validate

__all__ = [
    "add_commands",
]


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``safe-fall`` with its ``plan`` and ``run`` subcommands."""
    p = sub.add_parser(
        "safe-fall",
        help="safe fall of humanoids (Chapter 5): build libraries, simulate falls",
        description="Change the fall direction of a humanoid with two sets of impulses (Ch. 5).",
    )
    ss = p.add_subparsers(dest="safe_fall_command", metavar="SUBCOMMAND", parser_class=type(p))
    pl = ss.add_parser(
        "plan",
        help="build an offline library (Step A) and write it to LIB (.npz)",
        description="Build the offline library of states at B (Step A.1–A.3) for a change of "
        "fall direction, centred on the nominal fall from the initial state; writes LIB (.npz, "
        "loaded without pickle, with the robot's hash and the parameters in its metadata).",
    )
    pl.add_argument("robot", help="bundled robot name or URDF path")
    pg = pl.add_mutually_exclusive_group(required=True)
    pg.add_argument("--change", type=_change, help="desired change of direction [deg]")
    pg.add_argument(
        "--range",
        type=_change,
        nargs=2,
        metavar=("LO", "HI"),
        dest="change_range",
        help="one library serving every change in [LO, HI] deg (the request is chosen at "
        "decision time by 'safe-fall run --library LIB --change X'); prints its coverage",
    )
    pl.add_argument(
        "--step",
        type=_change,
        default=5.0,
        help="spacing of the built changes of --range [deg] (default 5)",
    )
    pl.add_argument(
        "--region-deg",
        type=_number,
        default=None,
        metavar="DEG",
        help="with --range: serve every initial state within +-DEG of the initial state on "
        "every angle (robot coordinates); Step A is sampled around the nominal falls of "
        "--region-states initial states of the box; runs from outside it are refused",
    )
    pl.add_argument(
        "--region-deg-s",
        type=_number,
        default=None,
        metavar="DEG_S",
        help="half-width of the region on every velocity [deg/s] (default 2.5 x --region-deg)",
    )
    pl.add_argument(
        "--region-states",
        type=int,
        default=64,
        metavar="K",
        help="initial states sampled in the region (the centre and K-1 Sobol points; default 64)",
    )
    pl.add_argument(
        "--region-box",
        type=_number,
        default=0.5,
        metavar="F",
        help="Step A's sampling box around each nominal fall of a region library, as a "
        "fraction in (0, 1] of the robot's [safe_fall] half-widths (default 0.5)",
    )
    pl.add_argument(
        "--check",
        type=bounded_int(0, 10_000),
        default=None,
        metavar="N",
        help="with --region-deg: measure the look-up without the correction on N held-out "
        "random initial states of the region and random changes; printed and kept in the "
        "library file (default 40; 0: skip)",
    )
    pl.add_argument("--out", required=True, type=Path, help="library file to write (.npz)")
    pl.add_argument(
        "--samples",
        type=_samples,
        default=None,
        help="solutions to try: N or FLOORxBRAKE (default 128x16; per nominal fall of a "
        "region library: 64x8)",
    )
    pl.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local worker processes (default: 2; at most the machine's cores)",
    )
    add_scheduler(pl, "instead of local processes; the library is the same as a local build")
    pl.add_argument("--state", type=Path, help="initial state file (JSON/TOML: q_deg, v_deg_s)")
    add_rng_seed(pl, type=int, help="seed of the scrambled Sobol samples (default 0)", dest="seed")
    pl.set_defaults(func=_plan)

    rn = ss.add_parser(
        "run",
        help="simulate the default, baseline and controlled falls",
        description="Simulate the default fall, the one-brake baseline and the two-impulse-set "
        "fall from the seed's initial state (or --state). Prints a summary; --json writes the "
        "metrics, --plot Figs. 5.4–5.6, --animate a self-contained meshcat HTML. The summary "
        "gives the landing tolerance of the plan (of the shooting correction, or of "
        "--within-limits); a fall that misses the request beyond it exits 1 (outputs written). "
        "An impulse set marked as exceeding the URDF velocity limits names what does: the "
        "velocities after it, or its jumps.",
    )
    rn.add_argument("robot", help="bundled robot name or URDF path")
    rn.add_argument("--library", type=Path, help="library built by 'impctl safe-fall plan'")
    rn.add_argument(
        "--change",
        type=_change,
        help="desired change [deg]: builds a default library (cached in the user's cache "
        "directory), or picks the request from a --range library",
    )
    rn.add_argument("--state", type=Path, help="initial state file (JSON/TOML: q_deg, v_deg_s)")
    rn.add_argument("--json", type=Path, dest="json_out", help="write metrics JSON here")
    rn.add_argument("--plot", type=Path, help="write Figs. 5.4–5.6 as PNG here")
    rn.add_argument("--animate", type=Path, help="write a browser animation (HTML) here")
    rn.add_argument(
        "--realisation",
        choices=("ideal", "high-gain"),
        default="ideal",
        help="impulses as ideal jumps or high-gain torques (Eqs. 4.3–4.5)",
    )
    rn.add_argument(
        "--gain",
        type=_gain,
        default=1e4,
        help="high-gain k [1/s] in [10, 1e7] (default 1e4; below 1000 the impulse is not short "
        "against the fall and a warning is printed)",
    )
    rn.add_argument(
        "--no-refine",
        action="store_true",
        help="the library's answer only (no shooting correction); exit 1 if it misses the "
        "request by more than --tolerance",
    )
    rn.add_argument(
        "--tolerance",
        type=bounded_float(0.0, 180.0, lo_open=True, unit="deg"),
        default=10.0,
        metavar="DEG",
        help="with --no-refine: the largest miss of the requested change that passes "
        "(default 10 deg; the correction, without --no-refine, lands within 0.05 deg)",
    )
    rn.add_argument(
        "--lookup",
        choices=("planes", "nearest"),
        default="planes",
        help="library look-up: 'planes' (impctl: tangent planes of the library, default) or "
        "'nearest' (the seed's Step B.1-B.2: nearest state and Eq. 5.16)",
    )
    rn.add_argument(
        "--within-limits",
        action="store_true",
        help="choose the first impulse set within the URDF velocity limits (after it, its jump, "
        "at the braking set) and the torque budget |impulse| <= c x effort x dt of both sets "
        "(bounded SQP); exit 2 with the reachable range if the change is outside it",
    )
    rn.add_argument(
        "--torque-factor",
        type=bounded_float(0.0, 1e3, lo_open=True),
        default=10.0,
        help="c of the torque budget of --within-limits (default 10)",
    )
    rn.add_argument(
        "--impulse-duration",
        type=bounded_float(0.0, 1.0, lo_open=True, unit="s"),
        default=0.02,
        help="dt [s] of the torque budget of --within-limits (default 0.02)",
    )
    rn.add_argument(
        "--samples",
        type=_samples,
        default=(128, 16),
        help="size of the default library (with --change)",
    )
    rn.add_argument("--workers", type=int, default=None, help="local worker processes")
    rn.set_defaults(func=_run)
    _add_validate(ss)
    _add_ocp(ss)
    _add_floor(ss)
