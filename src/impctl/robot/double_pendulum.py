"""A planar double pendulum (Acrobot or Pendubot) from lumped link parameters.

RealAIGym's double pendulum (dfki-ric-underactuated-lab/double_pendulum) describes its robots
by masses m, link lengths l, centre-of-mass distances r from the joint, inertias I of each link
*about its joint*, viscous damping b, Coulomb friction cf, gravity g and a torque limit per
motor — its ``model_parameters.yml`` (keys ``m1, m2, l1, l2, r1, r2, I1, I2, b1, b2, cf1, cf2,
g, tl1, tl2``). :func:`double_pendulum_urdf` writes the same robot as an impctl URDF with a
sidecar, in the coordinates of ``urdf/acrobot`` and ``urdf/pendubot_p2`` (θ1 of link 1 from the
horizontal, θ2 relative, hanging (−π/2, 0), upright (π/2, 0), potential zero at hanging), so
every swing-up of Chs. 2–3 can be designed on it (``impctl.policy(name, robot=...)``); with
``convention="realaigym"`` a policy then reads RealAIGym's states (q = 0 hanging) directly.
The mass matrix is that of Eq. (3.3) with q1 = I1 + m2 l1², q2 = I2, q3 = m2 l1 r2
(tested against the closed form).

Damping and Coulomb friction are written as URDF ``<dynamics damping friction>``: RealAIGym's
joint friction b v + cf atan(100 v) is the law of :mod:`impctl.swingup.friction` with
damping = b and friction (the torque at speed) = (π/2) cf. Pinocchio's forward dynamics ignores
them; the swing-up laws use them with ``friction="urdf"`` (or identify them, ``"identify"``).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from impctl.errors import RobotDescriptionError

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = ["PARAMETER_KEYS", "double_pendulum_urdf", "double_pendulum_robot"]

#: The keys of a RealAIGym ``model_parameters.yml`` read here.
PARAMETER_KEYS = ("m1", "m2", "l1", "l2", "r1", "r2", "I1", "I2", "g")
ACTUATED = ("elbow", "shoulder")


def _get(p: Mapping[str, Any], key: str, default: float | None = None) -> float:
    if key not in p:
        if default is None:
            raise RobotDescriptionError(
                f"double pendulum parameters lack {key!r}; needed: {', '.join(PARAMETER_KEYS)}"
            )
        return default
    x = float(p[key])
    if not math.isfinite(x):
        raise RobotDescriptionError(f"double pendulum parameter {key} = {x} is not finite")
    return x


def double_pendulum_urdf(
    params: Mapping[str, Any], actuated: str = "elbow", torque_limit: float | None = None
) -> tuple[str, str]:
    """URDF and sidecar text of a double pendulum given by lumped parameters.

    Args:
        params: ``m1, m2`` [kg], ``l1, l2`` [m], ``r1, r2`` (COM distance from the joint) [m],
            ``I1, I2`` (link inertia about its joint) [kg·m²], ``g`` [m/s²] (must be 9.81:
            impctl's gravity); optional ``b1, b2`` [N·m·s], ``cf1, cf2`` [N·m] and ``tl1,
            tl2`` [N·m] (RealAIGym's keys; the URDF's friction is (π/2)·|cf|, see the module
            docstring).
        actuated: ``"elbow"`` (Acrobot) or ``"shoulder"`` (Pendubot).
        torque_limit: Effort limit of the actuated joint [N·m] (default: ``tl1``/``tl2``).

    Returns:
        (URDF text, sidecar TOML text).

    Raises:
        RobotDescriptionError: A missing or non-finite parameter, an inertia below m r²
            (negative about the COM), a gravity other than 9.81, or an unknown ``actuated``.
    """
    if actuated not in ACTUATED:
        raise RobotDescriptionError(
            f"actuated must be one of {', '.join(ACTUATED)}, got {actuated!r}"
        )
    m1, m2, l1, l2 = (_get(params, k) for k in ("m1", "m2", "l1", "l2"))
    r1, r2, i1, i2 = (_get(params, k) for k in ("r1", "r2", "I1", "I2"))
    if abs(_get(params, "g", 9.81) - 9.81) > 1e-9:
        raise RobotDescriptionError("impctl's gravity is 9.81 m/s²; got g = " + str(params["g"]))
    ic1, ic2 = i1 - m1 * r1**2, i2 - m2 * r2**2  # about the COM [kg·m²]
    if not (m1 > 0 and m2 > 0 and ic1 > 0 and ic2 > 0 and l1 > 0 and l2 > 0):
        raise RobotDescriptionError(
            "double pendulum needs m > 0, l > 0 and I > m r² (positive inertia about the COM); "
            f"got m = ({m1}, {m2}), l = ({l1}, {l2}), I − m r² = ({ic1:.3g}, {ic2:.3g})"
        )
    elbow_active = actuated == "elbow"
    key = "tl2" if elbow_active else "tl1"
    effort = float(torque_limit) if torque_limit is not None else _get(params, key, 1e3)
    if not effort > 0:
        raise RobotDescriptionError(f"torque limit must be > 0 N·m, got {effort}")
    eff1, eff2 = (0.0, effort) if elbow_active else (effort, 0.0)
    b1, b2 = _get(params, "b1", 0.0), _get(params, "b2", 0.0)
    # RealAIGym's cf atan(100 v) saturates at (π/2) cf: the URDF's friction is that torque
    cf1, cf2 = (0.5 * math.pi * _get(params, k, 0.0) for k in ("cf1", "cf2"))

    def joint(name: str, parent: str, child: str, x: float, eff: float, b: float, cf: float) -> str:
        return (
            f'  <joint name="{name}" type="revolute">\n'
            f'    <parent link="{parent}"/><child link="{child}"/>\n'
            f'    <origin xyz="{x!r} 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>\n'
            f'    <limit lower="-1e3" upper="1e3" effort="{eff!r}" velocity="1e3"/>\n'
            f'    <dynamics damping="{abs(b)!r}" friction="{abs(cf)!r}"/>\n'
            "  </joint>\n"
        )

    def link(name: str, m: float, r: float, ic: float) -> str:
        return (
            f'  <link name="{name}">\n    <inertial>\n'
            f'      <origin xyz="{r!r} 0 0" rpy="0 0 0"/><mass value="{m!r}"/>\n'
            f'      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="{ic!r}" iyz="0" izz="{ic!r}"/>\n'
            "    </inertial>\n  </link>\n"
        )

    name = "acrobot" if elbow_active else "pendubot"
    urdf = (
        '<?xml version="1.0"?>\n'
        "<!-- A double pendulum from lumped parameters (impctl.robot.double_pendulum): theta1 of\n"
        "     link 1 from the horizontal, theta2 relative, hanging (-pi/2, 0). -->\n"
        f'<robot name="{name}_lumped">\n  <link name="base"/>\n'
        + joint("shoulder", "base", "link1", 0.0, eff1, b1, cf1)
        + link("link1", m1, r1, ic1)
        + joint("elbow", "link1", "link2", l1, eff2, b2, cf2)
        + link("link2", m2, r2, ic2)
        + '  <joint name="tip_joint" type="fixed">\n'
        f'    <parent link="link2"/><child link="tip"/><origin xyz="{l2!r} 0 0"/>\n'
        '  </joint>\n  <link name="tip"/>\n</robot>\n'
    )
    passive = "shoulder" if elbow_active else "elbow"
    sidecar = (
        "[robot]\n"
        'source = "lumped double pendulum parameters (RealAIGym model_parameters.yml keys)"\n'
        f'description = "{name}: passive {passive}"\n\n'
        f'[joints]\npassive = ["{passive}"]\n\n'
        "[energy]\nreference_q = [-1.5707963267948966, 0.0]\n\n"
        '[seed]\ncoordinates = ["theta1", "theta2"]\n'
    )
    return urdf, sidecar


def double_pendulum_robot(
    params: Mapping[str, Any],
    actuated: str = "elbow",
    torque_limit: float | None = None,
    directory: str | Path | None = None,
) -> Robot:
    """Load the double pendulum of :func:`double_pendulum_urdf` as a :class:`Robot`.

    Args:
        params: See :func:`double_pendulum_urdf`.
        actuated: ``"elbow"`` (Acrobot) or ``"shoulder"`` (Pendubot).
        torque_limit: Effort limit of the actuated joint [N·m] (default ``tl1``/``tl2``).
        directory: Where to write the URDF and sidecar (default: impctl's cache directory,
            one file pair per parameter set).

    Raises:
        RobotDescriptionError: See :func:`double_pendulum_urdf`.
    """
    from impctl._io import atomic_write
    from impctl._paths import cache_dir
    from impctl.robot.loading import load_robot

    urdf, sidecar = double_pendulum_urdf(params, actuated, torque_limit)
    digest = hashlib.sha256((urdf + sidecar).encode()).hexdigest()[:16]
    out = Path(directory) if directory is not None else cache_dir() / "double_pendulum" / digest
    out.mkdir(parents=True, exist_ok=True)
    path, side = out / "double_pendulum.urdf", out / "double_pendulum.toml"
    for target, text in ((path, urdf), (side, sidecar)):
        if not target.is_file() or target.read_text(encoding="utf-8") != text:

            def write(tmp: Path, text: str = text) -> None:
                tmp.write_text(text, encoding="utf-8")

            atomic_write(target, write)
    return load_robot(path, sidecar=side)
