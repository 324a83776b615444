"""A URDF's XML as impctl reads it: parsing, tree checks, ``<mimic>`` couplings, preparation.

The URDF is parsed with :mod:`xml.etree.ElementTree` (entity declarations refused), checked to
be a tree, and its ``<mimic>`` couplings read (``q[joint] = multiplier q[master] + offset``);
:func:`prepare_urdf` also regularises point-mass inertials and re-roots the tree at a foot contact
(:mod:`impctl.robot.reroot`) before Pinocchio builds the model from the text.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from impctl import _urdf_checks
from impctl._paths import example_robot_data_dir
from impctl.errors import RobotDescriptionError, RobotNotFoundError

__all__ = [
    "MimicCoupling",
    "parse_urdf",
    "check_tree",
    "mimic_table",
    "prepare_urdf",
    "read_urdf",
    "read_mimics",
    "zero_effort_joints",
]


@dataclass(frozen=True)
class MimicCoupling:
    """``q[joint] = multiplier * q[master] + offset`` from a URDF ``<mimic>`` tag."""

    joint: str
    master: str
    multiplier: float
    offset: float


def parse_urdf(text: str, where: str) -> ET.Element:
    """Parse a URDF's text; refuse DOCTYPEs and entities, malformed XML and a root not <robot>."""
    if "<!ENTITY" in text or "<!DOCTYPE" in text:
        raise RobotDescriptionError(
            f"{where}: the URDF declares a DOCTYPE or XML entities; a URDF needs neither "
            "(entity expansion is refused)"
        )
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotDescriptionError(f"{where}: malformed XML ({exc})") from exc
    if root.tag != "robot":
        raise RobotDescriptionError(f"{where}: root element is <{root.tag}>, expected <robot>")
    _urdf_checks.check_depth(root, where)
    _urdf_checks.check_numbers(root, where)
    return root


def check_tree(root: ET.Element, where: str) -> None:
    """Refuse kinematic loops (a link that is the child of two joints) and dangling joints."""
    links = {str(lk.get("name")) for lk in root.findall("link")}
    parent_of: dict[str, str] = {}
    for j in root.findall("joint"):
        p, c = j.find("parent"), j.find("child")
        if p is None or c is None:
            raise RobotDescriptionError(
                f"{where}: joint {j.get('name')!r} needs a <parent> and a <child>"
            )
        for el in (p, c):
            if el.get("link") not in links:
                raise RobotDescriptionError(
                    f"{where}: joint {j.get('name')!r} names unknown link {el.get('link')!r}"
                )
        child = str(c.get("link"))
        if child in parent_of:
            raise RobotDescriptionError(
                f"{where}: kinematic loop: link {child!r} is the child of joints "
                f"{parent_of[child]!r} and {j.get('name')!r}; a URDF must describe a tree"
            )
        parent_of[child] = str(j.get("name"))


def mimic_table(root: ET.Element, where: str) -> dict[str, tuple[str, float, float]]:
    """``{follower: (leader, multiplier, offset)}`` of the URDF's ``<mimic>`` tags."""
    out: dict[str, tuple[str, float, float]] = {}
    names = {str(j.get("name")) for j in root.findall("joint")}
    for j in root.findall("joint"):
        m = j.find("mimic")
        if m is None:
            continue
        jn, leader = str(j.get("name")), str(m.get("joint", ""))
        if leader == jn:
            raise RobotDescriptionError(
                f"{where}: joint {jn!r} mimics itself; <mimic joint=...> must name another joint"
            )
        if leader not in names:
            raise RobotDescriptionError(f"{where}: joint {jn!r} mimics unknown joint {leader!r}")
        try:
            mult, off = float(m.get("multiplier", "1")), float(m.get("offset", "0"))
        except ValueError as exc:
            raise RobotDescriptionError(
                f"{where}: joint {jn!r}: <mimic> multiplier and offset must be numbers"
            ) from exc
        if not (math.isfinite(mult) and math.isfinite(off)):
            raise RobotDescriptionError(f"{where}: joint {jn!r}: <mimic> values must be finite")
        out[jn] = (leader, mult, off)
    for jn, (leader, _, _) in out.items():
        if leader in out:
            raise RobotDescriptionError(
                f"{where}: joint {jn!r} mimics {leader!r}, which itself mimics "
                f"{out[leader][0]!r}; chains of <mimic> are not supported"
            )
    return out


@lru_cache(maxsize=16)
def prepare_urdf(
    raw: bytes,
    where: str,
    link: str | None,
    offset: tuple[float, ...],
    frame: str,
    source: str,
) -> tuple[str, bool, tuple[str, ...]]:
    """Decode, check, regularise and (with a contact ``link``) re-root a URDF's bytes.

    Returns:
        The URDF text to build the model from, whether it was re-rooted, and the point-mass
        links that were regularised. Cached: :meth:`Robot.locked_robot` and repeated loads of
        one robot do the work once.
    """
    text = _urdf_checks.decode_urdf(raw, where)
    xml = parse_urdf(text, where)
    check_tree(xml, where)
    regularised = _urdf_checks.check_inertials(xml, where)
    rerooted = False
    if link is not None and not any(lk.get("name") == frame for lk in xml.iter("link")):
        from impctl.robot.reroot import reroot_urdf

        text = reroot_urdf(
            ET.tostring(xml, encoding="unicode"),
            link,
            np.array(offset, dtype=float),
            contact_frame=frame,
            source=source,
        )
        rerooted = True
    elif regularised:
        text = '<?xml version="1.0"?>\n' + ET.tostring(xml, encoding="unicode") + "\n"
    return text, rerooted, tuple(regularised)


def read_mimics(xml: ET.Element, present: Sequence[str]) -> list[MimicCoupling]:
    """The ``<mimic>`` couplings of the joints in ``present`` (both follower and leader there)."""
    out = []
    for j in xml.iter("joint"):
        m = j.find("mimic")
        if m is None or j.get("name") not in present:
            continue
        master = m.get("joint", "")
        if master not in present:
            raise RobotDescriptionError(f"joint {j.get('name')!r} mimics unknown joint {master!r}")
        out.append(
            MimicCoupling(
                str(j.get("name")),
                master,
                float(m.get("multiplier", "1")),
                float(m.get("offset", "0")),
            )
        )
    return out


def zero_effort_joints(xml: ET.Element, skip: set[str]) -> list[str]:
    """Moving joints with ``<limit effort="0">`` (the passive joints of a sidecar-less URDF)."""
    out = []
    for j in xml.iter("joint"):
        if j.get("type") in ("fixed", None) or j.get("name") in skip:
            continue
        lim = j.find("limit")
        if lim is not None and float(lim.get("effort", "1")) == 0.0:
            out.append(str(j.get("name")))
    return out


def source_label(path: Path) -> str:
    """Where a URDF comes from, for messages and re-rooted names (example-robot-data or file)."""
    base = example_robot_data_dir()
    if base is not None:
        try:
            return f"example-robot-data {path.resolve().relative_to(base.resolve())}"
        except ValueError:
            pass
    return path.name


def read_urdf(
    path: Path,
    link: str | None,
    offset: tuple[float, ...],
    frame: str,
    *,
    free_flyer: bool,
) -> tuple[str, ET.Element, bool, list[str]]:
    """Read, check, regularise and (with a contact ``link``) re-root the URDF file ``path``.

    Returns:
        The URDF text Pinocchio builds the model from, its parsed XML, whether it was re-rooted,
        and the warnings to issue (regularised point masses; a floating-base robot bolted to the
        world).

    Raises:
        RobotNotFoundError: The file cannot be read.
        RobotDescriptionError: The URDF is malformed or physically invalid.
    """
    where = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise RobotNotFoundError(f"cannot read URDF {where}: {exc.strerror}") from exc
    text, rerooted, regularised = prepare_urdf(raw, where, link, offset, frame, source_label(path))
    xml = parse_urdf(text, where)
    messages = []
    if regularised:
        messages.append(
            f"{where}: link(s) {', '.join(regularised)} have mass but a (near-)zero inertia "
            f"(not positive definite, every entry <= {_urdf_checks.POINT_MASS_INERTIA:g} "
            f"kg·m²): given the inertia of a solid sphere of radius "
            f"{_urdf_checks.POINT_MASS_RADIUS:g} m"
        )
    floating = _urdf_checks.floating_root(xml)
    if floating is not None and not rerooted and not free_flyer:
        messages.append(
            f"{where}: root link {floating!r} carries the legs of a floating-base robot but "
            "is modelled as bolted to the world; re-root it at a foot with [contact] link = "
            '"<foot link>" in the sidecar (`impctl robot init URDF --stance LINK` writes '
            "one), or load it with --free-flyer"
        )
    return text, xml, rerooted, messages
