"""The planned-vs-achieved table of the MuJoCo validation (docs/validation.md), recomputed.

Every row is one ``impctl.safe_fall.floor.validate.validate_safe_fall`` call (the same as
``impctl safe-fall validate ROBOT --change C [--within-limits] [--friction MU]``): the plan on
the point-foot model, its replay with ideal jumps, the rigid impact and torque pulses on a
floor, and the reference with the pivot pinned. Prints a Markdown table (one line per row as
it finishes) and, with ``--json F``, the full metrics of every row.

Run: ``python bench/validation_table.py [--rows humanoid7_foot talos_reduced ...]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from impctl.errors import ImpctlError
from impctl.robot import load_robot
from impctl.safe_fall.floor.validate import validate_safe_fall
from impctl.safe_fall.run import initial_state

#: (robot, friction, request [deg], within limits) — the rows of docs/validation.md.
ROWS = [
    *[("humanoid7_foot", mu, c, False) for mu in (0.8, 5.0) for c in (10.0, -10.0, 20.0, -20.0)],
    *[("talos_reduced", 0.8, c, True) for c in (3.0, -3.0, -5.0)],
    *[("g1_29dof_rev_1_0", 0.8, c, True) for c in (5.0, -5.0, 7.0, -7.0)],
    *[("romeo", 0.8, c, False) for c in (10.0, 20.0)],
]

HEADER = (
    "| robot | μ | request | planned | pivot pinned, ideal (diff) | ideal: achieved (diff) | "
    "rigid: achieved (diff) | torque pulses: achieved (diff) | slip ideal / rigid / pulses [mm] "
    "| lift-off ideal / rigid / pulses (φ) | first on the floor (φ) | planned flow leaves the "
    "cone at φ | validation [s] |\n" + "|---" * 13 + "|"
)


def _deg(x: float | None) -> str:
    return "—" if x is None else f"{x:.0f}°"


def row(robot_name: str, friction: float, change: float, within: bool) -> tuple[str, dict]:
    """One validation and its table line."""
    robot = load_robot(robot_name)
    q0, v0 = initial_state(robot)
    t0 = time.perf_counter()
    val = validate_safe_fall(
        robot, q0, v0, change_deg=change, friction=friction, within_limits=within
    )
    wall = time.perf_counter() - t0
    m = val.metrics
    c = m["contact"]
    pin = m["pinned_pivot_ideal"]
    pc = m["planned_contact"]

    def ach(k: str) -> str:
        return f"{c[k]['change_deg']:+.2f}° ({c[k]['difference_to_plan_deg']:+.2f})"

    first = c["ideal"]
    touch = (
        "none"
        if first["first_touch"] is None
        else f"{first['first_touch']} ({first['first_touch_phi_deg']:.0f}°)"
    )
    cone = (
        "—"
        if pc["holds_until_phi_deg"] is None
        else f"{pc['holds_until_phi_deg']:.0f}° ({pc['reason'].split(' ')[0]})"
    )
    name = robot_name + (" (within limits)" if within else "")
    line = (
        f"| {name} | {friction:g} | {change:+.0f}° | {m['planned']['change_deg']:+.2f}° | "
        + (
            "—"
            if pin is None
            else f"{pin['change_deg']:+.2f}° ({pin['difference_to_plan_deg']:+.2f})"
        )
        + f" | {ach('ideal')} | {ach('rigid')} | {ach('high-gain')} | "
        + " / ".join(f"{c[k]['max_slip_m'] * 1e3:.0f}" for k in ("ideal", "rigid", "high-gain"))
        + " | "
        + " / ".join(_deg(c[k]["lift_off_phi_deg"]) for k in ("ideal", "rigid", "high-gain"))
        + f" | {touch} | {cone} | {wall:.1f} |"
    )
    return line, m


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", nargs="*", help="only the rows of these robots")
    ap.add_argument("--json", type=Path, help="write every row's metrics here")
    args = ap.parse_args(argv)
    rows = [r for r in ROWS if not args.rows or r[0] in args.rows]
    print(HEADER, flush=True)
    out = []
    for r in rows:
        try:
            line, m = row(*r)
        except ImpctlError as exc:
            line, m = f"| {r[0]} | {r[1]:g} | {r[2]:+.0f}° | {exc} |", {"error": str(exc)}
        print(line, flush=True)
        out.append({"robot": r[0], "friction": r[1], "change_deg": r[2], "within": r[3], **m})
    if args.json:
        args.json.write_text(json.dumps(out, indent=1, default=lambda o: None) + "\n")
    return 1 if any("error" in o for o in out) else 0


if __name__ == "__main__":
    sys.exit(main())
