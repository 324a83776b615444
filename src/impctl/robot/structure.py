"""Which coordinates a URDF gives: locked joints, the mimic map, passive and active coordinates.

The steps of :class:`~impctl.robot.model.Robot`'s construction that turn a Pinocchio model of a
URDF into impctl's structure (Secs. 3.2, 4.2, 5.2):

* :func:`lock_joints` removes the sidecar's locked joints with
  :func:`pinocchio.buildReducedModel` (a locked ``<mimic>`` leader holds its followers too);
* :func:`independent_coordinates` names the independent coordinates and builds the constant
  mimic map ``q_full = J q + c``, so ``M = Jᵀ M_full J`` and ``h = Jᵀ h_full`` exactly;
* :func:`actuation` splits them into passive and active coordinates and builds ``S``
  (Eq. 5.1: ``M v̇ + h = S τ``).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import RobotDescriptionError, SidecarError
from impctl.robot.urdf_xml import MimicCoupling, read_mimics

__all__ = [
    "lock_joints",
    "independent_coordinates",
    "actuation",
    "per_coordinate",
    "position_limits",
    "contact_frame_id",
    "full_model_potential",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int_]


def lock_joints(
    full: pin.Model,
    locked: Mapping[str, float],
    mimic_table: Mapping[str, tuple[str, float, float]],
    *,
    robot_name: str,
    where: str,
) -> tuple[pin.Model, dict[str, float]]:
    """The reduced model with ``locked`` joints held at their values [rad].

    A locked ``<mimic>`` leader holds its followers at ``multiplier q_leader + offset``.

    Returns:
        The model (``full`` itself when nothing is locked) and every locked joint with its value.

    Raises:
        SidecarError: An unknown joint, or one with more than one dof.
    """
    joint_names = [str(n) for n in full.names[1:]]
    out = dict(locked)
    for jn in out:
        if jn not in joint_names:
            raise SidecarError(
                f"{where}: locked joint {jn!r} is not a joint of {robot_name}; "
                f"joints are: {', '.join(joint_names)}"
            )
    for follower, (leader, mult, off) in mimic_table.items():
        if leader in out and follower not in out and follower in joint_names:
            out[follower] = mult * out[leader] + off
    if not out:
        return full, out
    q_ref = pin.neutral(full)
    ids = []
    for jn, val in out.items():
        jid = full.getJointId(jn)
        if full.joints[jid].nq != 1:
            raise SidecarError(f"{where}: only 1-dof joints can be locked ({jn!r})")
        q_ref[full.joints[jid].idx_q] = val
        ids.append(jid)
    return pin.buildReducedModel(full, ids, q_ref), out


def independent_coordinates(
    model: pin.Model, mimics: Sequence[MimicCoupling], where: str
) -> tuple[list[str], FloatArray, FloatArray]:
    """Independent coordinates' names and the mimic map ``v_full = J v``, ``q_full = J q + c``.

    A joint of several dofs ``j`` gives coordinates ``j_0, j_1, ...``; mimic followers give none.

    Raises:
        RobotDescriptionError: ``<mimic>`` joints on a model with nq != nv.
    """
    mimic_names = {m.joint for m in mimics}
    if mimics and model.nq != model.nv:
        raise RobotDescriptionError(
            f"{where}: <mimic> joints are supported only on models with nq == nv"
        )
    names: list[str] = []
    full_idx: list[int] = []  # index in the model's v of each independent coordinate
    for jid in range(1, model.njoints):
        jn = str(model.names[jid])
        jm = model.joints[jid]
        if jn in mimic_names:
            continue
        if jm.nv == 1:
            names.append(jn)
            full_idx.append(jm.idx_v)
        else:
            for k in range(jm.nv):
                names.append(f"{jn}_{k}")
                full_idx.append(jm.idx_v + k)
    J = np.zeros((model.nv, len(names)))
    c = np.zeros(model.nv)
    for i, k in enumerate(full_idx):
        J[k, i] = 1.0
    for m in mimics:
        jk = model.joints[model.getJointId(m.joint)].idx_v
        mk = model.joints[model.getJointId(m.master)].idx_v
        J[jk, full_idx.index(mk)] = m.multiplier
        c[jk] = m.offset
    return names, J, c


def actuation(
    names: Sequence[str],
    passive_joints: Sequence[str],
    *,
    free_flyer: bool,
    robot_name: str,
    where: str,
) -> tuple[IntArray, IntArray, FloatArray]:
    """Passive and active coordinate indices and the actuation matrix ``S`` (nv × na).

    A passive joint of several dofs makes all of its coordinates passive; a free flyer's six
    coordinates are always passive.

    Raises:
        SidecarError: A passive joint that is not a coordinate.
    """
    for jn in passive_joints:
        if jn not in names and not any(n.startswith(jn + "_") for n in names):
            raise SidecarError(
                f"{where}: passive joint {jn!r} is not a coordinate of "
                f"{robot_name}; coordinates are: {', '.join(names)}"
            )
    passive = [
        i
        for i, n in enumerate(names)
        if n in passive_joints or any(n.startswith(p + "_") for p in passive_joints)
    ]
    if free_flyer:
        passive = sorted(set(passive) | set(range(6)))
    passive_idx = np.array(sorted(passive), dtype=int)
    active_idx = np.array([i for i in range(len(names)) if i not in set(passive)], dtype=int)
    S = np.zeros((len(names), len(active_idx)))
    S[active_idx, np.arange(len(active_idx))] = 1.0
    return passive_idx, active_idx, S


def per_coordinate(values: FloatArray, model: pin.Model, J: FloatArray, n: int) -> FloatArray:
    """A per-velocity model quantity (a limit) per independent coordinate; ∞ where undefined."""
    values = np.asarray(values, dtype=float)
    if model.nq == model.nv and values.shape[0] == model.nv:
        idx = np.argmax(J != 0, axis=0) if n else np.zeros(0, int)
        return values[idx]
    return np.full(n, np.inf)


def position_limits(
    model: pin.Model, J: FloatArray, nv: int, nq: int
) -> tuple[FloatArray, FloatArray]:
    """Lower and upper position limits per independent coordinate; ±∞ where undefined."""
    lo = np.asarray(model.lowerPositionLimit, float)
    hi = np.asarray(model.upperPositionLimit, float)
    if model.nq == model.nv:
        idx = np.argmax(J != 0, axis=0) if nv else np.zeros(0, int)
        return lo[idx], hi[idx]
    return np.full(nq, -np.inf), np.full(nq, np.inf)


def contact_frame_id(model: pin.Model, frame: str | None, where: str) -> int | None:
    """Pinocchio id of the sidecar's contact frame (None without one).

    Raises:
        SidecarError: The frame does not exist (lists the frames).
    """
    if frame is None:
        return None
    if not model.existFrame(frame):
        frames = [str(f.name) for f in model.frames]
        raise SidecarError(
            f"{where}: contact frame {frame!r} not found; frames are: {', '.join(frames)}"
        )
    return int(model.getFrameId(frame))


def full_model_potential(
    full: pin.Model, xml: ET.Element, ref: Sequence[float], where: str
) -> float:
    """Potential energy [J] of the unlocked model at ``ref`` (its independent coordinates).

    Raises:
        SidecarError: ``ref`` has the wrong length.
    """
    present = [str(n) for n in full.names[1:]]
    mimics = read_mimics(xml, present)
    mimic = {m.joint for m in mimics}
    names = [n for n in present if n not in mimic]
    if len(ref) != len(names):
        raise SidecarError(f"{where}: [energy] reference_q needs {len(names)} values")
    qf = pin.neutral(full)
    values = dict(zip(names, ref))
    for m in mimics:
        values[m.joint] = m.multiplier * values[m.master] + m.offset
    for jn, val in values.items():
        qf[full.joints[full.getJointId(jn)].idx_q] = float(val)
    return float(pin.computePotentialEnergy(full, full.createData(), qf))
