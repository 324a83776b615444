"""The TOML sidecar that completes a URDF with what the URDF cannot say.

A sidecar sits next to its URDF (``robot.urdf`` → ``robot.toml``) and every key is optional::

    [robot]
    source = "Eq. (3.32)"              # where the parameters come from (shown by `impctl robots`)
    description = "Acrobot, Xin-Kaneda parameters"

    [joints]
    passive = ["shoulder"]              # default: joints with <limit effort="0">, plus a free root
    locked = { knee = 0.0 }             # joints held at a value [rad or m]: removed from the model

    [contact]
    frame = "foot_contact"              # the frame the robot pivots on / stands on
    link = "left_sole_link"             # re-root the URDF at this link (impctl.robot.reroot)
    offset = [0.1, 0.0, 0.0]            # contact point in that link's frame [m] (default 0)

    [energy]
    reference_q = [0.0, 0.0]            # potential energy is zero here (default: all zeros)

    [seed]                              # q_seed = T q + c, v_seed = T v (default: identity)
    coordinates = ["theta1", "theta2"]
    T = [[1, 0], [1, 1]]
    c = [0.0, 0.0]

    [safe_fall]                         # planner settings (Chapter 5), read by impctl.safe_fall
    phi_A_deg = 30.0

The full reference, every key with its default, is ``docs/sidecar.md``. Unknown joint or frame
names raise :class:`~impctl.errors.SidecarError` listing the valid ones.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from impctl.errors import SidecarError

__all__ = ["Sidecar", "load_sidecar"]

_KNOWN_TABLES = {"robot", "joints", "contact", "energy", "seed", "safe_fall", "gait", "viz", "root"}


@dataclass
class Sidecar:
    """Parsed sidecar contents (see the module docstring)."""

    source: str = ""
    description: str = ""
    passive: list[str] | None = None
    locked: dict[str, float] = field(default_factory=dict)
    contact_frame: str | None = None
    energy_reference_q: list[float] | None = None
    seed_coordinates: list[str] | None = None
    seed_T: list[list[float]] | None = None
    seed_c: list[float] | None = None
    root: str = "fixed"
    tables: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None
    text: str = ""


#: Largest magnitude of a number in a sidecar's [contact], [energy], [seed], [joints] tables.
_MAX_SIDECAR_NUMBER = 1e6


def _check_numbers(path: Path, what: str, value: Any, shape: tuple[int, ...] | None) -> None:
    """``value`` absent, or a list of finite numbers (of length ``shape[0]`` if given)."""
    if value is None:
        return
    ok = isinstance(value, list) and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and abs(x) <= _MAX_SIDECAR_NUMBER
        for x in value
    )
    if ok and shape is not None:
        ok = len(value) == shape[0]
    if not ok:
        n = "" if shape is None else {3: "three "}.get(shape[0], f"{shape[0]} ")
        raise SidecarError(
            f"sidecar {path}: {what} must be {n}finite numbers (a list, within "
            f"±{_MAX_SIDECAR_NUMBER:g}), got {str(value)[:60]}"
        )


def load_sidecar(path: Path | None) -> Sidecar:
    """Read and validate the structure of a sidecar file; ``None`` gives the defaults.

    Raises:
        SidecarError: Malformed TOML, an unknown table, or a value of the wrong type.
    """
    if path is None or not path.is_file():
        return Sidecar()
    from impctl._inputs import read_text_input

    text = read_text_input(path, "sidecar", SidecarError)
    try:
        raw = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        reason = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)[:160]
        raise SidecarError(f"sidecar {path}: malformed TOML ({reason})") from exc
    unknown = set(raw) - _KNOWN_TABLES
    if unknown:
        raise SidecarError(
            f"sidecar {path}: unknown table(s) {sorted(unknown)}; valid tables are: "
            + ", ".join(sorted(_KNOWN_TABLES))
        )
    joints = raw.get("joints", {})
    seed = raw.get("seed", {})
    passive = joints.get("passive")
    if passive is not None and not (
        isinstance(passive, list) and all(isinstance(x, str) for x in passive)
    ):
        raise SidecarError(f"sidecar {path}: [joints] passive must be a list of joint names")
    locked = joints.get("locked", {})
    if not isinstance(locked, dict):
        raise SidecarError(f"sidecar {path}: [joints] locked must be a table joint = value")
    root = raw.get("root", {}).get("joint", "fixed")
    if root not in ("fixed", "free_flyer"):
        raise SidecarError(f"sidecar {path}: [root] joint must be 'fixed' or 'free_flyer'")
    safe_fall = raw.get("safe_fall", {})
    if not isinstance(safe_fall, dict):
        raise SidecarError(f"sidecar {path}: [safe_fall] must be a table")
    for key in ("phi_A_deg", "phi_C_deg", "phi_E_deg"):
        val = safe_fall.get(key, 0.0)
        if isinstance(val, bool) or not isinstance(val, (int, float)) or val != val:
            raise SidecarError(f"sidecar {path}: [safe_fall] {key} must be a number [deg]")
    contact = raw.get("contact", {})
    if not isinstance(contact, dict):
        raise SidecarError(f"sidecar {path}: [contact] must be a table")
    for key in ("frame", "link"):
        if key in contact and not (isinstance(contact[key], str) and contact[key]):
            raise SidecarError(f"sidecar {path}: [contact] {key} must be a non-empty string")
    try:
        locked_f = {str(k): float(v) for k, v in locked.items()}
    except (TypeError, ValueError) as exc:
        raise SidecarError(f"sidecar {path}: [joints] locked values must be numbers") from exc
    if not all(abs(v) <= _MAX_SIDECAR_NUMBER for v in locked_f.values()):  # NaN fails too
        raise SidecarError(
            f"sidecar {path}: [joints] locked values must be finite, within "
            f"±{_MAX_SIDECAR_NUMBER:g}"
        )
    energy = raw.get("energy", {})
    if not isinstance(seed, dict) or not isinstance(energy, dict):
        raise SidecarError(f"sidecar {path}: [seed] and [energy] must be tables")
    _check_numbers(path, "[contact] offset", contact.get("offset"), (3,))
    _check_numbers(path, "[energy] reference_q", energy.get("reference_q"), None)
    _check_numbers(path, "[seed] c", seed.get("c"), None)
    T = seed.get("T")
    if T is not None:
        if not isinstance(T, list) or not T or not all(isinstance(r, list) for r in T):
            raise SidecarError(f"sidecar {path}: [seed] T must be a square matrix (list of rows)")
        for row in T:  # its shape is checked against the robot's coordinates by SeedCoordinates
            _check_numbers(path, "[seed] T", row, None)
    names = seed.get("coordinates")
    if names is not None and not (
        isinstance(names, list) and all(isinstance(x, str) and x for x in names)
    ):
        raise SidecarError(f"sidecar {path}: [seed] coordinates must be a list of names")
    return Sidecar(
        source=str(raw.get("robot", {}).get("source", "")),
        description=str(raw.get("robot", {}).get("description", "")),
        passive=passive,
        locked=locked_f,
        contact_frame=raw.get("contact", {}).get("frame"),
        energy_reference_q=raw.get("energy", {}).get("reference_q"),
        seed_coordinates=seed.get("coordinates"),
        seed_T=seed.get("T"),
        seed_c=seed.get("c"),
        root=root,
        tables=raw,
        path=path,
        text=text,
    )
