"""Checks that keep a URDF from being silently mis-modelled.

* **Encoding.** A URDF is read as bytes and decoded by its XML declaration
  (``<?xml version="1.0" encoding="ISO-8859-1"?>`` is honoured); without a declaration it must be
  UTF-8, else one line says which byte is wrong and how to fix it.
* **Inertials.** Every ``<inertial>`` must have a finite ``<mass value>`` ≥ 0, a finite
  ``<origin>`` and finite ``<inertia>`` entries; urdfdom silently drops a malformed one (the link
  becomes massless), so impctl refuses it and, after Pinocchio has built the model, compares the
  URDF's total mass with the model's (:func:`check_model_mass`).
* **Point masses.** A link with mass > 0 whose inertia tensor is not positive definite and has
  every entry at most :data:`POINT_MASS_INERTIA` = 1e-12 kg·m² in magnitude (exact zeros, or
  rounding noise such as iCub's ``ixz = 2.4e-35``) is a point mass; Pinocchio's dynamics need a
  positive-definite inertia, so it gets the inertia of a solid sphere of radius
  :data:`POINT_MASS_RADIUS` = 1 cm (2/5 m r²) and a warning names each such link. A tiny but
  positive-definite inertia is kept as written (e.g. a ball modelled as a point, 1e-13 kg·m²);
  any other inertia that is not positive definite is an error.
* **Numbers.** Every numeric attribute a reader of impctl or urdfdom takes (``<origin xyz rpy>``,
  ``<axis xyz>``, geometry sizes, ``<mesh scale>``, ``<limit>``, ``<mimic>``, ``<dynamics>``,
  ``<color rgba>``) must be the right count of finite numbers, sizes ≥ 0
  (:func:`check_numbers`); ``radius="abc"`` is one line, not a crash in whichever reader
  meets it first. Masses are at most :data:`MAX_MASS` and inertia entries at most
  :data:`MAX_INERTIA`: a 1e12 kg link makes the dynamics so stiff that simulations crawl.
* **Floating roots.** A tree whose root body (the root link and what is welded to it) has mass
  and carries two or more moving subtrees (legs) is a floating-base robot; loaded without a
  contact it is modelled as bolted to the world, and a warning names the sidecar key that fixes
  it (``[contact] link``).
"""

from __future__ import annotations

import codecs
import math
import re
import warnings
import xml.etree.ElementTree as ET

import numpy as np

from impctl.errors import RobotDescriptionError, RobotModelWarning

__all__ = [
    "POINT_MASS_INERTIA",
    "POINT_MASS_RADIUS",
    "decode_urdf",
    "check_inertials",
    "check_numbers",
    "check_depth",
    "MAX_MASS",
    "MAX_INERTIA",
    "check_model_mass",
    "floating_root",
    "warn",
]

#: A massive link whose inertia entries are all at most this in magnitude is a point mass [kg·m²].
POINT_MASS_INERTIA = 1e-12
#: Radius of the solid sphere whose inertia a point mass receives [m].
POINT_MASS_RADIUS = 0.01

#: Heaviest link accepted [kg] (heavier than any robot; 1e12 kg made simulations crawl).
MAX_MASS = 1e5
#: Largest inertia entry accepted [kg·m²].
MAX_INERTIA = 1e5

#: Numeric attributes: element tag → {attribute: (count, non-negative, required)}.
_NUMERIC: dict[str, dict[str, tuple[int, bool, bool]]] = {
    "origin": {"xyz": (3, False, False), "rpy": (3, False, False)},
    "axis": {"xyz": (3, False, False)},
    "box": {"size": (3, True, True)},
    "cylinder": {"radius": (1, True, True), "length": (1, True, True)},
    "sphere": {"radius": (1, True, True)},
    "mesh": {"scale": (3, False, False)},
    "limit": {
        "lower": (1, False, False),
        "upper": (1, False, False),
        "effort": (1, True, False),
        "velocity": (1, True, False),
    },
    "mimic": {"multiplier": (1, False, False), "offset": (1, False, False)},
    "dynamics": {"damping": (1, True, False), "friction": (1, True, False)},
    "color": {"rgba": (4, True, False)},
}

_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_DECL = re.compile(rb"^\s*<\?xml[^>]*encoding\s*=\s*[\"']([A-Za-z0-9._-]+)[\"']")


_ISSUED: set[str] = set()


def warn(message: str) -> None:
    """Issue a :class:`~impctl.errors.RobotModelWarning` once per message and process.

    The CLI prints it as one line; a robot loaded again (e.g. with more joints locked) does not
    repeat it.
    """
    if message in _ISSUED:
        return
    _ISSUED.add(message)
    warnings.warn(message, RobotModelWarning, stacklevel=3)


def decode_urdf(raw: bytes, where: str) -> str:
    """Decode URDF bytes by their XML declaration (default UTF-8).

    Args:
        raw: The file's bytes.
        where: The file name, for messages.

    Returns:
        The text, without the XML declaration (it no longer describes a Python string).

    Raises:
        RobotDescriptionError: Undecodable bytes or an unknown declared encoding.
    """
    if raw.startswith(codecs.BOM_UTF8):
        raw = raw[len(codecs.BOM_UTF8) :]
    m = _DECL.match(raw)
    encoding = m.group(1).decode("ascii") if m else "utf-8"
    try:
        codecs.lookup(encoding)
    except LookupError as exc:
        raise RobotDescriptionError(
            f"{where}: unknown encoding {encoding!r} in the XML declaration; use UTF-8"
        ) from exc
    try:
        text = raw.decode(encoding)
    except UnicodeDecodeError as exc:
        hint = (
            'declare it, e.g. <?xml version="1.0" encoding="ISO-8859-1"?>, or re-save as UTF-8'
            if m is None
            else f"the file does not match its declared encoding {encoding!r}"
        )
        raise RobotDescriptionError(
            f"{where}: not valid {encoding} text (byte 0x{raw[exc.start]:02x} at offset "
            f"{exc.start}); {hint}"
        ) from exc
    return re.sub(r"^\s*<\?xml[^>]*\?>", "", text, count=1)


def _number(el: ET.Element, attr: str, default: str | None, where: str) -> float:
    text = el.get(attr, default)
    if text is None:
        raise RobotDescriptionError(f"{where}: <{el.tag}> has no {attr!r} value")
    try:
        x = float(text)
    except ValueError as exc:
        raise RobotDescriptionError(f"{where}: <{el.tag} {attr}={text!r}> is not a number") from exc
    if not math.isfinite(x):
        raise RobotDescriptionError(f"{where}: <{el.tag} {attr}={text!r}> is not finite")
    return x


#: Deepest element nesting accepted (a URDF is about four levels deep; the standard library's
#: serialiser recurses once per level).
MAX_DEPTH = 100


def check_depth(root: ET.Element, where: str) -> None:
    """Refuse elements nested deeper than :data:`MAX_DEPTH`.

    Raises:
        RobotDescriptionError: Names the depth limit.
    """
    stack = [(root, 1)]
    while stack:
        el, d = stack.pop()
        if d > MAX_DEPTH:
            raise RobotDescriptionError(
                f"{where}: elements nested deeper than {MAX_DEPTH} levels; a URDF needs about 4"
            )
        stack.extend((c, d + 1) for c in el)


def check_numbers(root: ET.Element, where: str) -> None:
    """Refuse a numeric attribute that is not the right count of finite numbers (module doc).

    Raises:
        RobotDescriptionError: Names the element, its link or joint, the attribute and value.
    """
    for owner in root:
        name = owner.get("name")
        for el in owner.iter():
            spec = _NUMERIC.get(el.tag)
            if spec is None:
                continue
            for attr, (count, non_negative, required) in spec.items():
                text = el.get(attr)
                if text is None:
                    if required:
                        raise RobotDescriptionError(
                            f"{where}: {owner.tag} {name!r} <{el.tag}> has no {attr!r}; "
                            f"give {'one number' if count == 1 else f'{count} numbers'}"
                        )
                    continue
                parts = text.split()
                try:
                    vals = [float(t) for t in parts]
                except ValueError:
                    vals = []
                ok = len(vals) == count and all(math.isfinite(v) for v in vals)
                if ok and non_negative:
                    ok = all(v >= 0 for v in vals)
                if not ok:
                    word = {1: "one", 3: "three", 4: "four"}.get(count, str(count))
                    what = f"{word} finite number" + ("s" if count > 1 else "")
                    raise RobotDescriptionError(
                        f"{where}: {owner.tag} {name!r} <{el.tag} {attr}={text[:60]!r}> is not "
                        f"{what}" + (" ≥ 0" if non_negative else "")
                    )


def check_inertials(root: ET.Element, where: str) -> list[str]:
    """Validate every ``<inertial>``; give point masses a sphere's inertia (in place).

    Args:
        root: The parsed ``<robot>`` element (modified: point-mass inertias are replaced).
        where: The file name, for messages.

    Returns:
        The names of the links that were regularised.

    Raises:
        RobotDescriptionError: A missing or non-finite mass, origin or inertia entry, a negative
            mass, or an inertia that is not positive definite (and not a point mass).
    """
    changed: list[str] = []
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        w = f"{where}: link {link.get('name')!r} <inertial>"
        mass_el = inertial.find("mass")
        if mass_el is None:
            raise RobotDescriptionError(f"{w} has no <mass value=...>; give one (kg, ≥ 0)")
        mass = _number(mass_el, "value", None, w)
        if mass < 0 or mass > MAX_MASS:
            raise RobotDescriptionError(
                f"{w}: mass {mass} kg; a mass must be ≥ 0 and at most {MAX_MASS:g} kg"
            )
        origin = inertial.find("origin")
        if origin is not None:
            for attr in ("xyz", "rpy"):
                vals = origin.get(attr, "0 0 0").split()
                try:
                    ok = len(vals) == 3 and all(math.isfinite(float(s)) for s in vals)
                except ValueError:
                    ok = False
                if not ok:
                    raise RobotDescriptionError(
                        f"{w}: origin {attr}={origin.get(attr)!r} is not three finite numbers"
                    )
        el = inertial.find("inertia")
        g = {k: 0.0 for k in _KEYS} if el is None else {k: _number(el, k, "0", w) for k in _KEYS}
        if max(abs(x) for x in g.values()) > MAX_INERTIA:
            raise RobotDescriptionError(
                f"{w}: an inertia entry is above {MAX_INERTIA:g} kg·m² in magnitude"
            )
        inertia = np.array(
            [
                [g["ixx"], g["ixy"], g["ixz"]],
                [g["ixy"], g["iyy"], g["iyz"]],
                [g["ixz"], g["iyz"], g["izz"]],
            ]
        )
        eig = np.linalg.eigvalsh(inertia)
        tiny = max(abs(x) for x in g.values()) <= POINT_MASS_INERTIA
        if mass > 0 and tiny and eig.min() <= 0:
            if el is None:
                el = ET.SubElement(inertial, "inertia")
            i = 0.4 * mass * POINT_MASS_RADIUS**2
            for k in _KEYS:
                el.set(k, f"{i:.12g}" if k in ("ixx", "iyy", "izz") else "0")
            changed.append(str(link.get("name")))
            continue
        if eig.min() < -1e-12 or (mass > 0 and eig.min() <= 0):
            raise RobotDescriptionError(
                f"{w}: inertia is not positive definite (eigenvalues "
                f"{np.round(eig, 9).tolist()}); a massive link needs all > 0"
            )
    return changed


def urdf_mass(root: ET.Element) -> float:
    """Sum of the ``<mass value>`` of every link [kg] (after :func:`check_inertials`)."""
    total = 0.0
    for link in root.iter("link"):
        mass_el = link.find("inertial/mass")
        if mass_el is not None:
            total += float(mass_el.get("value", "0"))
    return total


def check_model_mass(root: ET.Element, model_mass: float, where: str) -> None:
    """Compare the URDF's total mass with the mass of the built (full) model.

    Raises:
        RobotDescriptionError: They differ by more than 1e-9 relative (urdfdom dropped or
            altered an ``<inertial>``).
    """
    expected = urdf_mass(root)
    if abs(expected - model_mass) > 1e-9 * max(1.0, expected):
        raise RobotDescriptionError(
            f"{where}: the URDF's links weigh {expected:.9g} kg but the built model "
            f"{model_mass:.9g} kg: the URDF parser dropped an <inertial>; check each link's "
            "<inertial> (mass, origin, inertia)"
        )


def floating_root(root: ET.Element) -> str | None:
    """The root link's name if the tree looks like a floating-base robot, else None.

    The root body is the root link plus every link welded to it by fixed joints; the robot is
    taken as floating when that body has mass and at least two moving joints leave it.
    """
    joints = root.findall("joint")
    children = {str(c.get("link")) for j in joints if (c := j.find("child")) is not None}
    roots = [str(lk.get("name")) for lk in root.findall("link") if lk.get("name") not in children]
    if len(roots) != 1 or roots[0] == "world":
        return None
    body = {roots[0]}
    grew = True
    while grew:
        grew = False
        for j in joints:
            p, c = j.find("parent"), j.find("child")
            if p is None or c is None or j.get("type") != "fixed":
                continue
            if p.get("link") in body and c.get("link") not in body:
                body.add(str(c.get("link")))
                grew = True
    mass = 0.0
    for lk in root.findall("link"):
        m = lk.find("inertial/mass")
        if lk.get("name") in body and m is not None:
            mass += float(m.get("value", "0"))
    moving = [
        j
        for j in joints
        if j.get("type") != "fixed"
        and (p := j.find("parent")) is not None
        and str(p.get("link")) in body
    ]
    return roots[0] if mass > 0 and len(moving) >= 2 else None
