"""``impctl robots`` and ``impctl inspect``."""

from __future__ import annotations

import argparse
import json
import math
from typing import TYPE_CHECKING, Any

from impctl._io import jsonable
from impctl.errors import StateError

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = ["add_commands"]


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``robots`` and ``inspect``."""
    p = sub.add_parser(
        "robots",
        help="list the bundled robots",
        description="List the bundled robots: dofs, passive/active joints, source in the seed.",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_robots)
    i = sub.add_parser(
        "inspect",
        help="dynamics of a robot at a state",
        description="Print M (CRBA), bias forces, energies, centre of mass, lean line and the "
        "impulse-partition blocks of a robot at a state. ROBOT is a bundled name or a URDF path.",
    )
    i.add_argument("robot")
    i.add_argument("--q", type=float, nargs="+", help="configuration [rad/m] (default neutral)")
    i.add_argument("--v", type=float, nargs="+", help="velocity [rad/s] (default zero)")
    i.add_argument("--json", action="store_true", help="print JSON")
    i.add_argument(
        "--free-flyer",
        action="store_true",
        help="load the URDF with a free-flyer root (e.g. Talos, G1 as floating base)",
    )
    i.set_defaults(func=_inspect)


def _robots(args) -> int:
    from impctl.robot.loading import load_robot
    from impctl.robot.sources import EXAMPLE_ROBOT_DATA, bundled_robots

    rows: list[dict[str, Any]] = []
    for name in bundled_robots():
        r = load_robot(name)
        rows.append(
            {
                "name": name,
                "nv": r.nv,
                "passive": r.passive_names,
                "active": r.active_names,
                "locked": sorted(r.locked),
                "source": r.sidecar.source,
            }
        )
    if args.json:
        print(
            json.dumps({"robots": rows, "example_robot_data": sorted(EXAMPLE_ROBOT_DATA)}, indent=2)
        )
        return 0
    w = max(len(r["name"]) for r in rows) if rows else 4
    print(f"{'robot':<{w}}  dof  passive / active (locked)  — source in the seed")
    for row in rows:
        locked = f" (locked: {', '.join(row['locked'])})" if row["locked"] else ""
        print(
            f"{row['name']:<{w}}  {row['nv']:>3}  {', '.join(row['passive'])} / "
            f"{', '.join(row['active'])}{locked}  — {row['source']}"
        )
    print("also by name from example-robot-data: " + ", ".join(sorted(EXAMPLE_ROBOT_DATA)))
    return 0


def inspect_robot(robot: Robot, q=None, v=None) -> dict:
    """The dictionary ``impctl inspect`` prints (JSON-able)."""
    import numpy as np

    from impctl.impulse import partition

    q0 = robot.neutral() if q is None else q
    v0 = np.zeros(robot.nv) if v is None else v
    q0, v0 = robot.check_state(q0, v0)
    M = robot.mass_matrix(q0)
    part = partition(M, robot.passive_idx, robot.active_idx)
    out = {
        "robot": robot.name,
        "coordinates": robot.coordinate_names,
        "passive": robot.passive_names,
        "active": robot.active_names,
        "q": q0,
        "v": v0,
        "mass_matrix": M,
        "bias": robot.bias(q0, v0),
        "gravity": robot.gravity(q0),
        "kinetic_energy": robot.kinetic_energy(q0, v0),
        "potential_energy": robot.potential_energy(q0),
        "energy": robot.energy(q0, v0),
        "com": robot.com(q0),
        "total_mass": robot.total_mass,
        "M1_passive_passive": part.M1,
        "M2_passive_active": part.M2,
        "Mbar_active_rows": part.Mbar,
        "M2_rank": int(np.linalg.matrix_rank(part.M2)) if part.M2.size else 0,
    }
    if robot.contact_frame is not None:
        phi, psi = robot.lean_line_angles(q0)
        out["contact_point"] = robot.contact_point(q0)
        out["lean_line_deg"] = {"phi": math.degrees(phi), "psi": math.degrees(psi)}
    return out


def _inspect(args) -> int:
    import numpy as np

    from impctl.robot.loading import load_robot

    robot = load_robot(args.robot, free_flyer=args.free_flyer)
    if args.q is not None and len(args.q) != robot.nq:
        raise StateError(
            f"--q needs {robot.nq} values ({', '.join(robot.coordinate_names)}), got {len(args.q)}"
        )
    if args.v is not None and len(args.v) != robot.nv:
        raise StateError(
            f"--v needs {robot.nv} values ({', '.join(robot.coordinate_names)}), got {len(args.v)}"
        )
    d = inspect_robot(robot, args.q, args.v)
    if args.json:
        print(json.dumps(jsonable(d), indent=2))
        return 0
    np.set_printoptions(precision=5, suppress=True, linewidth=120)
    print(
        f"{d['robot']}: coordinates {d['coordinates']}; "
        f"passive {d['passive']}, active {d['active']}"
    )
    print(f"q = {np.asarray(d['q'])}\nv = {np.asarray(d['v'])}")
    print(f"M(q) (CRBA) =\n{d['mass_matrix']}")
    print(f"h(q, v) = N v + G = {d['bias']}\nG(q) = {d['gravity']}")
    print(
        f"energy: kinetic {d['kinetic_energy']:.6g} J, potential {d['potential_energy']:.6g} J, "
        f"total {d['energy']:.6g} J"
    )
    print(f"centre of mass {d['com']} m, total mass {d['total_mass']:.4g} kg")
    if "lean_line_deg" in d:
        print(
            f"lean line (Eq. 5.4): phi = {d['lean_line_deg']['phi']:.4f} deg, "
            f"psi = {d['lean_line_deg']['psi']:.4f} deg"
        )
    print(
        f"impulse partition (Eqs. 5.8-5.13): M1 =\n{d['M1_passive_passive']}\nM2 =\n"
        f"{d['M2_passive_active']} (rank {d['M2_rank']})"
    )
    return 0
