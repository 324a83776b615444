"""``impctl safe-fall validate``: the planned fall replayed in MuJoCo on a real foot."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from impctl._cli_types import bounded_float
from impctl._io import check_output_path, write_json
from impctl._optional import require
from impctl.commands.safe_fall.common import (
    _change,
    _load,
    _positive_number,
    _samples,
    add_torque_budget,
)
from impctl.errors import ContactEngineMissingError

if TYPE_CHECKING:
    from impctl.robot import Robot


_friction_positive = _positive_number(
    "--friction", "the friction coefficient must be a finite number > 0"
)

#: Shortest pin time constant accepted [s] (= ``floor.mujoco_model.MIN_PIN_TIME_CONSTANT``,
#: stated here so that ``--help`` needs no MuJoCo; a test keeps the two equal).
MIN_PIN_TIME_CONSTANT = 1e-5

#: Largest friction coefficient accepted (rubber on concrete is about 1; MuJoCo's contact
#: solver diverges at 1e300: NaN positions, and its warnings written to MUJOCO_LOG.TXT).
MAX_FRICTION = 10.0


def _friction(text: str) -> float:
    x = _friction_positive(text)
    if x > MAX_FRICTION:
        raise argparse.ArgumentTypeError(
            f"--friction {text}: the friction coefficient must be in (0, {MAX_FRICTION:g}]"
        )
    return x


@contextlib.contextmanager
def _mujoco_warnings(into: list[str]) -> Iterator[None]:
    """Collect MuJoCo's warnings (printed and appended to ./MUJOCO_LOG.TXT otherwise)."""
    import mujoco

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda msg: into.append(str(msg).strip()))
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


def _add_validate(ss) -> None:
    """``impctl safe-fall validate``: the planned fall replayed on a floor in MuJoCo."""
    va = ss.add_parser(
        "validate",
        help="replay a planned fall on a floor in MuJoCo (real foot, friction, lift-off)",
        description="Plan a fall (point-foot model) and replay its two impulse sets on a "
        "floating-base MuJoCo model whose stance foot stands on a floor (its collision "
        "geometry; a box sole for meshes), as ideal velocity jumps and as torque pulses within "
        "the URDF effort limits. Prints planned vs achieved change of direction, slip, "
        "lift-off and the first body on the floor; --json writes them, --animate the MuJoCo "
        "fall beside the planner's.",
    )
    va.add_argument("robot", help="bundled robot name or URDF path")
    g = va.add_mutually_exclusive_group(required=True)
    g.add_argument("--change", type=_change, help="desired change of direction [deg]")
    g.add_argument("--library", type=Path, help="library built by 'impctl safe-fall plan'")
    va.add_argument(
        "--within-limits",
        action="store_true",
        help="plan the first impulse set within the URDF velocity limits and torque budget",
    )
    va.add_argument(
        "--friction", type=_friction, default=0.8, help="foot-floor friction (default 0.8)"
    )
    va.add_argument(
        "--contact-feasible",
        action="store_true",
        help="plan the first impulse set so that the pivot's impulses and its force up to "
        "--contact-until stay inside the friction cone of --friction (a foot that only pushes "
        "and does not slip); exit 2 with the contact-feasible range if the change is outside it",
    )
    va.add_argument(
        "--contact-pivot",
        choices=("edge-end", "point"),
        default="edge-end",
        help="with --contact-feasible: pivot from phi_A on about the end of the sole's edge the "
        "foot rolls onto, the sole kept above the floor (default), or about the robot's "
        "contact point throughout",
    )
    va.add_argument(
        "--sole-lift",
        type=bounded_float(0.0, 100.0, unit="mm"),
        default=0.0,
        metavar="MM",
        help="with --contact-feasible: height [mm] the sole away from the pivot must keep from "
        "the second sample on, so the foot clearly rolls onto its pivot (default 0)",
    )
    va.add_argument(
        "--contact-until",
        type=bounded_float(0.0, 90.0, lo_open=True, unit="deg"),
        default=None,
        metavar="DEG",
        help="lean angle [deg] up to which --contact-feasible keeps the fall in the cone "
        "(default phi_C)",
    )
    va.add_argument(
        "--pin-ms",
        type=bounded_float(MIN_PIN_TIME_CONSTANT * 1e3, 1000.0, unit="ms"),
        default=2.0,
        metavar="MS",
        help="time constant [ms] of the pinned-pivot reference's pin (and joint locks), "
        f"{MIN_PIN_TIME_CONSTANT * 1e3:g} to 1000; its miss converges at first order in it "
        "(default 2)",
    )
    va.add_argument(
        "--pivot",
        choices=("support", "sidecar"),
        default="support",
        help="plan about the point the foot tips over (default) or the sidecar's contact point",
    )
    va.add_argument(
        "--realisation",
        choices=("all", "both", "ideal", "rigid", "high-gain"),
        default="all",
        help="impulse realisations to replay: ideal (velocity jump, the floor's impulse left "
        "to MuJoCo), rigid (the floor's impulse solved as a rigid frictional impact), "
        "high-gain (torque pulses); both = ideal and high-gain; default all",
    )
    add_torque_budget(va)
    va.add_argument(
        "--samples",
        type=_samples,
        default=(128, 16),
        help="size of the default library (with --change; not with --contact-feasible)",
    )
    va.add_argument("--state", type=Path, help="initial state file (JSON/TOML: q_deg, v_deg_s)")
    va.add_argument("--json", type=Path, dest="json_out", help="write the measurements here")
    va.add_argument("--animate", type=Path, help="write the MuJoCo and planned falls (HTML)")
    va.add_argument("--workers", type=int, default=None, help="local worker processes")
    va.set_defaults(func=_validate)


def _validate_summary(m: dict[str, Any]) -> str:
    p = m["planned"]
    lines = [
        f"robot {m['robot']} (friction {m['friction']:g}): planned change "
        f"{p['change_deg']:+.2f} deg (desired {m['desired_change_deg']:+.1f})",
    ]
    cd = m["contact_default"]
    lines.append(
        f"  MuJoCo default fall: psi differs from the planned default by "
        f"{cd['difference_to_planned_default_deg']:+.2f} deg"
    )
    for rz, x in m["contact"].items():
        lift = f"at phi = {x['lift_off_phi_deg']:.1f} deg" if x["lift_off"] else "no"
        lines.append(
            f"  {rz}: achieved {x['change_deg']:+.2f} deg (error {x['error_deg']:+.2f}, "
            f"vs plan {x['difference_to_plan_deg']:+.2f}); slip {x['slip_m'] * 1e3:.0f} mm; "
            f"lift-off {lift}; first on the floor: {x['first_touch'] or 'none'}"
        )
    pp = m["pinned_pivot_ideal"]
    if pp is not None:
        lines.append(
            f"  reference, pivot pinned to the floor (ideal, pin "
            f"{pp['pin_time_constant_s'] * 1e3:g} ms): {pp['change_deg']:+.2f} deg "
            f"(vs plan {pp['difference_to_plan_deg']:+.2f})"
        )
    cf = m.get("contact_feasible_plan")
    if cf is not None:
        need = ", ".join(f"{k} {v:.2f}" for k, v in cf["required_friction"].items())
        sole = cf.get("sole_clearance_m")
        lines.append(
            f"  contact-feasible plan up to phi = {cf['until_deg']:.1f} deg, pivot {cf['pivot']}: "
            f"required friction {need} (mu {cf['friction']:g}, margin {cf['margin']:g})"
            + ("" if sole is None else f"; sole {sole * 1e3:+.1f} mm above the floor at least")
        )
    pc = m["planned_contact"]
    sets = []
    for r in pc["impulse_reactions"]:
        if r["vertical_Ns"] <= 0.0:
            why = "the floor would have to pull"
        elif r["friction_ratio"] > m["friction"]:
            why = f"needs friction {r['friction_ratio']:.2f}"
        else:
            why = "inside the cone"
        sets.append(f"{r['label']} Lambda_z {r['vertical_Ns']:+.1f} N·s ({why})")
    if sets:
        lines.append("  pivot impulses the plan needs: " + "; ".join(sets))
    if pc["holds_until_phi_deg"] is not None:
        lines.append(
            f"  point-foot reaction leaves the friction cone at phi = "
            f"{pc['holds_until_phi_deg']:.1f} deg: {pc['reason']}"
        )
    lines.append(
        f"  validation {m['seconds']['validation']:.2f} s (plan {m['seconds']['plan']:.2f} s)"
    )
    return "\n".join(lines)


def _replay(args, robot: Robot, q0, v0, lib, rz, validate_fn):  # noqa: ANN001, ANN202
    return validate_fn(
        robot,
        q0,
        v0,
        change_deg=args.change,
        library=lib,
        within_limits=args.within_limits,
        friction=args.friction,
        realisations=rz,
        pivot=args.pivot,
        contact_feasible=args.contact_feasible,
        contact_until_deg=args.contact_until,
        contact_pivot=args.contact_pivot,
        contact_sole_lift=args.sole_lift * 1e-3,
        pin_time_constant=args.pin_ms * 1e-3,
        torque_factor=args.torque_factor,
        impulse_duration=args.impulse_duration,
        **(
            {}
            if args.contact_feasible
            else {"workers": args.workers, "progress": True, "samples": args.samples}
        ),
    )


def _validate(args) -> int:
    require("mujoco", "safe-fall validate", error=ContactEngineMissingError)
    from impctl.runners.safe_fall_animation import animate_validation
    from impctl.safe_fall.floor.validate import validate_safe_fall
    from impctl.safe_fall.library.offline import load_library

    for flag, path in (("--json", args.json_out), ("--animate", args.animate)):
        if path is not None:
            check_output_path(path, flag)  # before the run: a bad path is refused at once
    robot, q0, v0 = _load(args)
    lib = load_library(args.library, robot) if args.library else None
    rz = {
        "all": ("ideal", "rigid", "high-gain"),
        "both": ("ideal", "high-gain"),
    }.get(args.realisation, (args.realisation,))
    said: list[str] = []
    with _mujoco_warnings(said):
        val = _replay(args, robot, q0, v0, lib, rz, validate_safe_fall)
    if said:
        print(f"impctl: warning: MuJoCo: {said[0][:200]} ({len(said)} warnings)", file=sys.stderr)
    print(_validate_summary(val.metrics))
    from impctl._output_batch import write_outputs

    for p in write_outputs(  # all or nothing: a full disk under --animate leaves no JSON
        [
            (args.json_out, lambda p: write_json(p, val.metrics, "--json"), "--json"),
            (args.animate, lambda p: animate_validation(val, p), "--animate"),
        ]
    ):
        print(f"wrote {p}")
    return 0
