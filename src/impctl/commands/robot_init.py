"""``impctl robot init``: a starting sidecar that re-roots a URDF at a stance foot.

Over 400 lines: `robot init` chooses the stance foot's contact point (from
:mod:`impctl.robot.foot_geometry`) and the joints, and writes a checked sidecar atomically; the
sidecar text and its checks are one unit.

The sidecar it writes (format: ``docs/sidecar.md``) makes the URDF the seed's Sec. 5.2 model:
three passive z-x-z Euler joints ``alpha, beta, gamma`` at a contact point of the stance foot,
the named active joints, every other joint locked at zero (or at its nearest limit when zero is
outside them; ``<mimic>`` followers are held with their leaders), default ``[safe_fall]``
angles (Eq. 5.17) and a push. The contact point is the middle of the stance sole's **front
edge**: the bounding box of the stance foot's collision geometry (visual geometry when it has
none), in a frame aligned with the robot's root in its zero pose, at its largest x (forward),
smallest z (the sole) and mid y. The default push tilts the robot 10° forward over that edge.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np
    from numpy.typing import NDArray

    from impctl.robot import Robot

    FloatArray = NDArray[np.float64]

from impctl._io import put_in_place
from impctl.errors import RobotNotFoundError, SidecarError

__all__ = ["add_commands", "init_robot", "sidecar_text"]


_MOVING = ("revolute", "continuous", "prismatic")

#: Default active joints need a URDF velocity limit of at least this [rad/s or m/s]: the
#: impulses of Eq. (5.11) jump active velocities by hundreds of deg/s, and a slow joint (Romeo's
#: hip yaw, 0.32 rad/s) leaves --within-limits nothing to work with.
MIN_ACTIVE_VELOCITY = 1.0

#: Above this lean-line angle in the URDF's zero pose [deg] the robot is not standing on its
#: stance foot (e.g. a model drawn lying, y up): ``robot init`` warns.
STANDING_LEAN_DEG = 20.0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``robot init``."""
    p = sub.add_parser(
        "robot",
        help="add a robot by URDF: write a starting sidecar",
        description="Tools to add a robot by URDF.",
    )
    ss = p.add_subparsers(dest="robot_command", metavar="SUBCOMMAND", parser_class=type(p))
    i = ss.add_parser(
        "init",
        help="copy a URDF and write a sidecar re-rooting it at a stance foot",
        description="Copy URDF (a path or an example-robot-data name such as romeo) to OUT and "
        "write OUT/NAME.toml beside it: passive z-x-z contact joints alpha, beta, gamma at the "
        "front edge of the stance foot's sole, the active joints, every other joint locked at "
        "zero, default [safe_fall] angles and a 10 deg forward push. Then 'impctl inspect "
        "OUT/NAME.urdf' and 'impctl safe-fall run OUT/NAME.urdf --change 5' work without edits.",
    )
    i.add_argument("urdf", metavar="URDF", help="URDF path or example-robot-data name")
    i.add_argument("--stance", required=True, metavar="LINK", help="the stance foot link")
    i.add_argument(
        "--active",
        metavar="J1,J2,...",
        help="comma-separated joints that take part in the impulses (default: the four moving "
        "joints nearest the root, off the stance leg, with effort > 0 and a velocity limit "
        ">= 1 rad/s)",
    )
    i.add_argument(
        "--offset",
        metavar="X,Y,Z",
        help="contact point in the stance link's frame [m] (default: front edge of the sole); "
        "write --offset=-0.1,0,0 when the first value is negative",
    )
    i.add_argument(
        "--out", type=Path, default=Path("."), help="output folder (default: the current one)"
    )
    i.add_argument("--name", help="robot name, the stem of both files (default: the URDF's)")
    i.add_argument("--force", action="store_true", help="replace existing files in OUT")
    i.set_defaults(func=_init)


def _resolve_urdf(spec: str) -> Path:
    """The URDF of a path or a robot name, by :func:`impctl.robot.loading.resolve_urdf`'s rule."""
    from impctl.robot.loading import resolve_urdf

    try:
        return resolve_urdf(spec)
    except RobotNotFoundError:
        raise
    except OSError as exc:  # e.g. a name too long for the file system
        raise RobotNotFoundError(
            f"URDF {spec[:60]!r}...: not a usable path ({exc.strerror})"
        ) from exc


def _floats(text: str, what: str) -> FloatArray:
    import numpy as np

    try:
        a = np.array([float(s) for s in text.split(",")], dtype=float)
    except ValueError as exc:
        raise SidecarError(f"{what} {text!r}: expected three comma-separated numbers") from exc
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise SidecarError(f"{what} {text!r}: expected three finite comma-separated numbers")
    return a


def _default_active(root: ET.Element, stance_path: set[str], mimic: set[str]) -> list[str]:
    joints = root.findall("joint")
    children = {str(j.find("child").get("link")) for j in joints}  # type: ignore[union-attr]
    top = next(str(lk.get("name")) for lk in root.findall("link") if lk.get("name") not in children)
    out: list[str] = []
    frontier = [top]
    while frontier and len(out) < 4:
        nxt = []
        for link in frontier:
            for j in joints:
                if j.find("parent").get("link") != link:  # type: ignore[union-attr]
                    continue
                jn = str(j.get("name"))
                nxt.append(str(j.find("child").get("link")))  # type: ignore[union-attr]
                lim = j.find("limit")
                usable = lim is None or (
                    float(lim.get("effort", "1")) > 0
                    and float(lim.get("velocity", "1")) >= MIN_ACTIVE_VELOCITY
                )
                if (
                    j.get("type") in _MOVING
                    and jn not in stance_path
                    and jn not in mimic
                    and usable
                    and len(out) < 4
                ):
                    out.append(jn)
        frontier = nxt
    return out


def sidecar_text(
    urdf: Path,
    stance: str,
    active: list[str] | None = None,
    offset: FloatArray | None = None,
    *,
    mesh_dir: Path | None = None,
) -> tuple[str, dict[str, object]]:
    """The text of a starting sidecar for ``urdf`` re-rooted at ``stance``.

    Args:
        urdf: The URDF file.
        stance: The stance foot link.
        active: Joints that take part in the impulses (default: see the module docstring).
        offset: Contact point in the stance link's frame [m] (default: the sole's front edge).
        mesh_dir: Value of ``[viz] mesh_dir`` (set when the URDF is copied away from its meshes).

    Returns:
        The TOML text and a summary (active, locked, offset, where the offset came from).

    Raises:
        RobotDescriptionError: Malformed URDF or a stance foot without geometry.
        SidecarError: Unknown stance link, an active joint that is unknown, fixed or a mimic
            follower.
    """
    import numpy as np
    import pinocchio as pin

    from impctl import _urdf_checks
    from impctl.robot._build import build_model
    from impctl.robot.urdf_xml import check_tree, mimic_table, parse_urdf

    where = str(urdf)
    text = _urdf_checks.decode_urdf(urdf.read_bytes(), where)
    root = parse_urdf(text, where)
    check_tree(root, where)
    mimic = mimic_table(root, where)
    links = [str(lk.get("name")) for lk in root.findall("link")]
    if stance not in links:
        raise SidecarError(
            f"--stance {stance!r} is not a link of {where}; links are: " + ", ".join(links)
        )
    joints = {str(j.get("name")): j for j in root.findall("joint")}
    moving = [n for n, j in joints.items() if j.get("type") in _MOVING and n not in mimic]
    parent_joint = {str(j.find("child").get("link")): j for j in joints.values()}  # type: ignore[union-attr]
    stance_path: set[str] = set()
    link = stance
    while link in parent_joint:
        j = parent_joint[link]
        stance_path.add(str(j.get("name")))
        link = str(j.find("parent").get("link"))  # type: ignore[union-attr]
    if active is None:
        active = _default_active(root, stance_path, set(mimic))
        if not active:
            raise SidecarError(f"{where}: no moving joint off the stance leg; name --active")
    for jn in active:
        if jn not in joints:
            raise SidecarError(
                f"--active {jn!r} is not a joint of {where}; moving joints are: "
                + ", ".join(moving)
            )
        if jn in mimic:
            raise SidecarError(
                f"--active {jn!r} mimics {mimic[jn][0]!r} (it moves with it, locked with it); "
                "moving joints are: " + ", ".join(moving)
            )
        if jn not in moving:
            raise SidecarError(
                f"--active {jn!r} is a {joints[jn].get('type')} joint; moving joints are: "
                + ", ".join(moving)
            )
    if len(set(active)) != len(active):
        raise SidecarError(f"--active names a joint twice: {', '.join(active)}")
    locked: dict[str, float] = {}
    clamped: list[str] = []
    for jn in moving:
        if jn in active:
            continue
        lim = joints[jn].find("limit")
        value = 0.0
        if lim is not None and joints[jn].get("type") != "continuous":
            lo, hi = float(lim.get("lower", "0")), float(lim.get("upper", "0"))
            if lo < hi and not lo <= 0.0 <= hi:
                value = min(max(0.0, lo), hi)
                clamped.append(jn)
        locked[jn] = value
    model = build_model(text, where)
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    R_foot = np.array(data.oMf[model.getFrameId(stance)].rotation)
    base = mesh_dir or urdf.resolve().parent
    source = "given with --offset"
    if offset is None:
        from impctl.robot.foot_geometry import sole_front_edge  # (impctl.robot loads Pinocchio)

        offset, tag = sole_front_edge(root, stance, urdf, R_foot, base)
        source = f"middle of the front edge of the sole, from the {tag} geometry's bounding box"
    n = 3 + len(active)
    q0 = [90.0, 10.0, -90.0] + [0.0] * len(active)
    v0 = [0.0, 5.0, 0.0] + [0.0] * len(active)

    def fmt(x: float) -> str:
        return f"{x:.6g}"

    lock_items = ", ".join(f"{json.dumps(k)} = {fmt(v)}" for k, v in locked.items())
    lines = [
        f"# Sidecar of {urdf.name}, written by `impctl robot init` (format: docs/sidecar.md).",
        f"# Re-rooted at {stance}: passive z-x-z Euler joints alpha, beta, gamma at the contact",
        "# point (Eq. 5.2); the active joints take part in the impulses; every other joint is",
        "# locked (at zero, or its nearest limit), <mimic> followers with their leaders.",
        "",
        "[robot]",
        "source = "
        + json.dumps(f"{urdf.name} (URDF inertias and limits); sidecar by impctl robot init"),
        "description = "
        + json.dumps(f"{urdf.stem} re-rooted at {stance}; active: " + ", ".join(active)),
        "",
        "[joints]",
        'passive = ["alpha", "beta", "gamma"]',
        "# active: " + ", ".join(active),
    ]
    if clamped:
        lines.append(
            "# zero is outside the limits of " + ", ".join(clamped) + ": locked at the"
            " nearest limit"
        )
    lines += [
        f"locked = {{ {lock_items} }}",
        "",
        "[contact]",
        'frame = "foot_contact"',
        f"# {source}; forward = the root's x axis in the zero pose",
        f"link = {json.dumps(stance)}",
        f"offset = [{', '.join(fmt(float(x)) for x in offset)}]",
        "",
        "[safe_fall]",
        "# Eq. (5.17), as for humanoid7",
        "phi_A_deg = 30.0",
        "phi_C_deg = 70.0",
        "phi_E_deg = 90.0",
        "# push: tilted 10 deg forward over the contact edge (alpha = 90, gamma = -90 keep the",
        "# foot facing +x), 5 deg/s tilt rate",
        f"# q = [alpha, beta, gamma, {', '.join(active)}]",
        f"q0_deg = [{', '.join(fmt(x) for x in q0)}]",
        f"v0_deg_s = [{', '.join(fmt(x) for x in v0)}]",
    ]
    if mesh_dir is not None:
        lines += [
            "",
            "[viz]",
            "# relative mesh paths of the URDF start here",
            f"mesh_dir = {str(mesh_dir)!r}".replace("'", '"'),
        ]
    parents = {str(j.find("parent").get("link")) for j in joints.values()}  # type: ignore[union-attr]
    summary: dict[str, object] = {
        "active": active,
        "locked": locked,
        "offset": offset,
        "offset_source": source,
        "nq": n,
        # the moving joints between the root and the stance link (none: no leg to stand on)
        "stance_leg": sorted(stance_path & set(moving)),
        # the links ending a chain, lowest first in the zero pose (feet before hands and sensors)
        "chain_ends": sorted(
            (lk for lk in links if lk not in parents and model.existFrame(lk)),
            key=lambda lk: float(data.oMf[model.getFrameId(lk)].translation[2]),
        )[:4],
    }
    return "\n".join(lines) + "\n", summary


def _default_fall_problem(robot: Robot) -> str | None:
    """Why the sidecar's push gives no fall to control (None: it falls from phi_A to phi_E)."""
    from impctl.errors import ImpctlError
    from impctl.safe_fall.point_foot.nominal import default_fall_direction
    from impctl.safe_fall.run import initial_state

    try:
        q0, v0 = initial_state(robot)
        default_fall_direction(robot, q0, v0)
    except ImpctlError as exc:
        return str(exc)
    return None


def _has_relative_meshes(urdf: Path) -> bool:
    text = urdf.read_text(encoding="utf-8", errors="replace")
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return False  # not XML: the URDF checks that follow say what is wrong, in one line
    for m in root.iter("mesh"):
        fn = str(m.get("filename", ""))
        if not fn.startswith(("package://", "file://", "/")):
            return True
    return False


def init_robot(
    spec: str,
    stance: str,
    out: Path,
    *,
    active: list[str] | None = None,
    offset: FloatArray | None = None,
    name: str | None = None,
    force: bool = False,
) -> tuple[Path, Path, dict[str, object]]:
    """Copy a URDF to ``out`` and write its starting sidecar; check both load.

    Nothing is written when anything fails (the files are built in a temporary folder inside
    ``out`` and moved into place only after :class:`~impctl.robot.model.Robot` has loaded them).

    Returns:
        (URDF copy, sidecar, summary).

    Raises:
        RobotNotFoundError: Unknown URDF.
        SidecarError: Bad stance link or active joints, or the files exist (without ``force``).
    """
    from impctl.robot.model import Robot
    from impctl.robot.sidecar import load_sidecar

    src = _resolve_urdf(spec)
    stem = name or src.stem
    if not stem or "/" in stem or stem.startswith("."):
        raise SidecarError(f"--name {stem!r}: give a plain file stem")
    try:
        if out.exists() and not out.is_dir():
            raise SidecarError(f"--out {out}: not a folder")
        urdf_out, side_out = out / f"{stem}.urdf", out / f"{stem}.toml"
        same = urdf_out.exists() and urdf_out.resolve() == src.resolve()
        if not force:
            for p in [side_out] if same else [urdf_out, side_out]:
                if p.exists():
                    raise SidecarError(f"{p} exists; pass --force to replace it")
        mesh_dir = None
        if not same and src.resolve().parent != out.resolve() and _has_relative_meshes(src):
            mesh_dir = src.resolve().parent
    except (OSError, RuntimeError) as exc:  # a name too long, a path under a file, a loop
        reason = getattr(exc, "strerror", None) or "a symbolic link loop"
        raise SidecarError(f"--out {str(out)[:80]}: not a usable folder ({reason})") from exc
    text, summary = sidecar_text(src, stance, active, offset, mesh_dir=mesh_dir)
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=out, prefix=".robot-init-"))
    except OSError as exc:
        raise SidecarError(f"--out {out}: cannot write there ({exc.strerror})") from exc
    done = False
    try:
        t_urdf, t_side = tmp / f"{stem}.urdf", tmp / f"{stem}.toml"
        if same:
            os.symlink(src.resolve(), t_urdf)
        else:
            shutil.copyfile(src, t_urdf)
        t_side.write_text(text, encoding="utf-8")
        robot = Robot(t_urdf, load_sidecar(t_side), name=stem)  # must load as written
        phi, _ = robot.lean_line_angles(robot.neutral())
        summary["lean_deg"] = math.degrees(phi)
        from impctl._urdf_checks import warn

        how = (
            f"set [safe_fall] q0_deg and v0_deg_s in {side_out} (q = alpha, beta, gamma, "
            f"{', '.join(summary['active'])}; degrees), or give a state file to "  # type: ignore[arg-type]
            f"'impctl safe-fall run {urdf_out} --state FILE' (q_deg, v_deg_s)"
        )
        if not summary["stance_leg"]:
            warn(
                f"{src}: no moving joint lies between the root and --stance {stance}: the robot "
                f"stands on its {stance} (a torso or pelvis, not a leg), and its fall is that of "
                "a rigid block; name a foot with --stance (the lowest links ending a chain: "
                + ", ".join(summary["chain_ends"])  # type: ignore[arg-type]
                + ")"
            )
        if math.degrees(phi) > STANDING_LEAN_DEG:
            warn(
                f"{src}: in the URDF's zero pose the robot does not stand on {stance}: its lean "
                f"line is {math.degrees(phi):.1f} deg from the vertical (+z taken as up), so the "
                f"default push does not start a usable fall; {how}"
            )
        else:
            problem = _default_fall_problem(robot)
            summary["default_fall"] = problem
            if problem is not None:
                warn(
                    f"{src}: the default push (10 deg over the contact edge, 5 deg/s) gives no "
                    f"usable fall: {problem.split(': ', 1)[0]}; {how}"
                )
        if not same:
            put_in_place(t_urdf, urdf_out)
        put_in_place(t_side, side_out)
        done = True
    except OSError as exc:
        raise SidecarError(f"--out {out}: cannot write there ({exc.strerror})") from exc
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if created and not done:
            shutil.rmtree(out, ignore_errors=True)
    return urdf_out, side_out, summary


def _init(args) -> int:
    import numpy as np

    active = None
    if args.active is not None:
        active = [s.strip() for s in args.active.split(",") if s.strip()]
        if not active:
            raise SidecarError("--active: give at least one joint name")
    offset = _floats(args.offset, "--offset") if args.offset else None
    urdf, side, summary = init_robot(
        args.urdf,
        args.stance,
        args.out,
        active=active,
        offset=offset,
        name=args.name,
        force=args.force,
    )
    off = ", ".join(f"{x:.4g}" for x in np.asarray(summary["offset"], float))
    print(f"wrote {urdf} and {side}")
    print(f"  passive alpha, beta, gamma at {args.stance} + [{off}] m ({summary['offset_source']})")
    print(f"  active {', '.join(summary['active'])}; {len(summary['locked'])} joints locked")  # type: ignore[arg-type]
    print(f"next: impctl inspect {urdf}   |   impctl safe-fall run {urdf} --change 5")
    return 0
