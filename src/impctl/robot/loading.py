"""Loading a robot by bundled name, example-robot-data name or path."""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from impctl._paths import cache_dir, example_robot_data_dir, urdf_dir
from impctl.errors import RobotNotFoundError, SidecarError
from impctl.robot.model import Robot
from impctl.robot.sidecar import Sidecar, load_sidecar
from impctl.robot.sources import EXAMPLE_ROBOT_DATA, bundled_robots, example_robot_data_urdfs

__all__ = [
    "load_robot",
    "resolve_urdf",
    "rerooted_urdf_path",
    "load_rerooted",
]


def _is_path_spelling(s: str) -> bool:
    """``robot.urdf``, ``dir/robot``, ``./romeo``, ``~/x``: spelt as a path, never a name."""
    return (
        Path(s).suffix.lower() == ".urdf"
        or "/" in s
        or (os.sep != "/" and os.sep in s)
        or s.startswith((".", "~"))
    )


def _urdf_at(p: Path, s: str) -> tuple[Path, Path | None]:
    if not p.is_file():
        if p.is_dir():
            inside = sorted(x.name for x in p.glob("*.urdf"))
            hint = (
                "; its URDFs: " + ", ".join(f"{p / n}" for n in inside)
                if inside
                else "; it holds no .urdf file"
            )
            raise RobotNotFoundError(f"{s} is a folder, not a URDF file{hint}")
        raise RobotNotFoundError(f"URDF file not found: {s}")
    side = p.with_suffix(".toml")
    return p, side if side.is_file() else None


def _by_name(s: str) -> tuple[Path, Path | None, str] | None:
    """(URDF, sidecar or None, where it comes from) of a bundled or example-robot-data name."""
    bundled = urdf_dir() / f"{s}.urdf"
    if bundled.is_file():
        side = bundled.with_suffix(".toml")
        return bundled, side if side.is_file() else None, "the bundled robot"
    if s in EXAMPLE_ROBOT_DATA and example_robot_data_dir() is None:
        raise RobotNotFoundError(f"robot {s!r} needs example-robot-data, which is not installed")
    erd = example_robot_data_urdfs()
    if s in erd:
        # a bundled sidecar re-roots it at the contact it names ([contact] link)
        side = urdf_dir() / "example_robot_data" / f"{s}.toml"
        return erd[s], side if side.is_file() else None, "the example-robot-data robot"
    return None


def _resolve(spec: str | Path) -> tuple[Path, Path | None]:
    """Return (urdf path, sidecar path or None) for a bundled name, an e-r-d name or a path.

    One rule, so that a folder never shadows a name: a spec spelt as a path (ending in
    ``.urdf``, or with a ``/``, or starting with ``.`` or ``~``) is a path; a bare word is a
    robot name (bundled first, then example-robot-data) and only otherwise a file of that name
    in the current folder. When a bare word is both a name and a file or folder here, the name
    is used and a warning says so and how to spell the other.
    """
    s = str(spec)
    if len(s) > 4096 or any(len(c.encode()) > 255 for c in s.split("/")) or "\0" in s:
        raise RobotNotFoundError(
            f"robot {s[:40]!r}...: name or path too long (at most 255 bytes per file name)"
        )
    if isinstance(spec, Path) or _is_path_spelling(s):
        return _urdf_at(Path(s).expanduser(), s)
    p = Path(s)
    named = _by_name(s)
    if named is not None:
        urdf, side, where = named
        if p.exists():
            from impctl._urdf_checks import warn

            kind = "folder" if p.is_dir() else "file"
            local = p / f"{s}.urdf" if p.is_dir() else p
            warn(
                f"{s!r} is {where} {s} and also a {kind} here; using {where} (give "
                f"./{local.as_posix()} for the local one)"
            )
        return urdf, side
    if p.exists():
        return _urdf_at(p, s)
    erd = example_robot_data_urdfs()
    valid = ", ".join(bundled_robots() + sorted(EXAMPLE_ROBOT_DATA))
    more = (
        f"; or any of the {len(erd)} URDFs of example-robot-data by file stem (e.g. romeo)"
        if erd
        else ""
    )
    raise RobotNotFoundError(
        f"unknown robot {s!r}: not a URDF path; known robots are: {valid}{more}"
    )


def resolve_urdf(spec: str | Path) -> Path:
    """The URDF file a robot spec names: a path, a bundled or an example-robot-data name.

    A spec spelt as a path (a ``/``, a leading ``.`` or ``~``, a ``.urdf`` suffix) is a path; a
    bare word is a robot name, and only otherwise a file of that name here; a name that is also
    a file or folder here is used as the name, with a warning naming both.

    Raises:
        RobotNotFoundError: Neither (the message lists the known robots).
    """
    return _resolve(spec)[0]


def load_robot(
    spec: str | Path,
    *,
    sidecar: str | Path | None = None,
    locked: dict[str, float] | None = None,
    free_flyer: bool = False,
) -> Robot:
    """Load a robot by bundled name, example-robot-data name, or URDF path.

    Args:
        spec: ``"acrobot"``, ``"talos_reduced"`` or ``"path/to/robot.urdf"``.
        sidecar: Sidecar path overriding the one next to the URDF.
        locked: Extra joints to lock at given values [rad or m].
        free_flyer: Load the URDF as it is with a free-flyer root joint (6 passive dofs), with
            no sidecar — e.g. Talos or G1 as floating-base robots. By default an
            example-robot-data humanoid with a sidecar is re-rooted at its foot contact
            (:mod:`impctl.robot.reroot`).

    Raises:
        RobotNotFoundError: Unknown name or missing file (lists the known robots).
        RobotDescriptionError: Malformed or physically invalid URDF.
        SidecarError: Sidecar naming unknown joints or frames.
    """
    if free_flyer:
        s = str(spec)
        base = example_robot_data_dir()
        if s in EXAMPLE_ROBOT_DATA and base is not None:
            urdf = base / EXAMPLE_ROBOT_DATA[s]
        else:
            urdf, _ = _resolve(spec)
        from impctl.robot.reroot import regularise_point_masses

        text = regularise_point_masses(urdf.read_text(encoding="utf-8"))
        if text != urdf.read_text(encoding="utf-8"):
            from impctl._paths import cache_dir

            out = cache_dir() / "free_flyer" / hashlib.sha256(text.encode()).hexdigest()[:16]
            out.mkdir(parents=True, exist_ok=True)
            target = out / urdf.name
            if not target.is_file():
                from impctl._io import atomic_write

                def _write(p: Path) -> None:
                    p.write_text(text, encoding="utf-8")

                atomic_write(target, _write)
            urdf = target
        return Robot(urdf, Sidecar(root="free_flyer"), extra_locked=locked)
    urdf, side = _resolve(spec)
    if sidecar is not None:
        side = Path(sidecar)
        if not side.is_file():
            raise RobotNotFoundError(f"sidecar file not found: {sidecar}")
    return Robot(urdf, load_sidecar(side), extra_locked=locked)


def _erd(name: str) -> tuple[Path, Path]:
    from impctl.robot.sources import example_robot_data_urdfs

    if example_robot_data_dir() is None:
        raise RobotNotFoundError(f"robot {name!r} needs example-robot-data, which is not installed")
    urdfs = example_robot_data_urdfs()
    side = urdf_dir() / "example_robot_data" / f"{name}.toml"
    if name not in urdfs or not side.is_file():
        known = sorted(p.stem for p in (urdf_dir() / "example_robot_data").glob("*.toml"))
        raise RobotNotFoundError(
            f"example-robot-data robot {name!r} has no bundled sidecar; known: "
            + ", ".join(known)
            + " (write one for any URDF with `impctl robot init URDF --stance LINK`)"
        )
    return urdfs[name], side


def rerooted_urdf_path(name: str) -> Path:
    """Path of the re-rooted URDF of an example-robot-data robot (built into the cache on demand).

    The foot and contact point come from the sidecar ``urdf/example_robot_data/<name>.toml``
    (``[contact] frame, link, offset``); the text is the one :class:`~impctl.robot.model.Robot`
    builds when it loads the robot. The file name carries the content hash, so a changed
    sidecar or URDF gives a new file (``<cache>/reroot/<hash>/<name>.urdf``); it is written
    atomically (temporary file + rename).

    Raises:
        RobotNotFoundError: Unknown name, example-robot-data missing, no sidecar.
        SidecarError: ``[contact]`` lacks ``link`` or has a malformed ``offset``.
    """
    from impctl.robot.model import Robot

    src, side = _erd(name)
    sc = load_sidecar(side)
    if not isinstance(sc.tables.get("contact", {}).get("link"), str):
        raise SidecarError(
            f'sidecar {side}: re-rooting needs [contact] link = "<foot link>" and '
            "offset = [x, y, z] (contact point in that link's frame, m)"
        )
    text = Robot(src, sc, name=name).urdf_text
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    out_dir = cache_dir() / "reroot" / digest
    out = out_dir / f"{name}.urdf"  # stem = robot name, as load_robot names robots
    if not out.is_file():
        out_dir.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out_dir, suffix=".urdf.tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, out)
    return out


def load_rerooted(name: str, *, locked: dict[str, float] | None = None):
    """Load an example-robot-data humanoid re-rooted at its bundled sidecar's contact point.

    Same as ``load_robot(name, locked=locked)``; kept for the robots with a bundled sidecar.

    Args:
        name: ``"talos_reduced"``, ``"g1_29dof_rev_1_0"``, ``"romeo"``, …
        locked: Extra joints to lock [rad].

    Returns:
        A :class:`~impctl.robot.model.Robot` named ``name`` with passive ``alpha, beta, gamma``.
    """
    from impctl.robot.model import Robot

    src, side = _erd(name)
    return Robot(src, load_sidecar(side), name=name, extra_locked=locked)
