"""The one wrapper around Pinocchio: a robot described by a URDF and its TOML sidecar.

Over 400 lines: the Robot wrapper's constructor still carries the seed's coordinate maps; they
become a separate adapter.

Notation (used across impctl): ``q`` and ``v`` are the robot's *independent* coordinates and
velocities, in the order of :attr:`Robot.coordinate_names`; ``nq``/``nv`` their sizes. Joints
declared ``<mimic>`` in the URDF (rolling contact) are not coordinates: impctl builds the
Pinocchio model without mimic support and maps ``q_full = J q + c`` with a constant ``J``, so
``M = Jᵀ M_full J`` and ``h = Jᵀ h_full`` exactly (Pinocchio 4.1's own mimic support
rejects ABA/energies and returns a wrong Coriolis matrix). Joints listed in ``[joints] locked``
are removed with :func:`pinocchio.buildReducedModel`.

The equations of motion are ``M(q) v̇ + h(q, v) = S τ`` with ``h = N(q, v) v + G(q)``
(Eq. 5.1 and its planar counterparts 3.1, 4.1), ``S`` the actuation matrix selecting the active
coordinates.
"""

from __future__ import annotations

import hashlib
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from impctl import _urdf_checks
from impctl._paths import example_robot_data_dir
from impctl.errors import RobotDescriptionError, RobotNotFoundError, SidecarError, StateError
from impctl.robot.sidecar import Sidecar

__all__ = [
    "Robot",
    "MimicCoupling",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MimicCoupling:
    """``q[joint] = multiplier * q[master] + offset`` from a URDF ``<mimic>`` tag."""

    joint: str
    master: str
    multiplier: float
    offset: float


def _parse_urdf(text: str, where: str) -> ET.Element:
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
    return root


def _check_tree(root: ET.Element, where: str) -> None:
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


def _mimic_table(root: ET.Element, where: str) -> dict[str, tuple[str, float, float]]:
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
def _prepare_urdf(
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
    xml = _parse_urdf(text, where)
    _check_tree(xml, where)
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


class Robot:
    """A robot: Pinocchio model and data plus impctl's derived structure.

    Build one with :func:`load_robot` (bundled name, example-robot-data name, or URDF path).

    Attributes:
        name: Robot name (URDF stem).
        model: The Pinocchio model (mimic joints as ordinary joints, locked joints removed).
        data: Its Pinocchio data.
        coordinate_names: Names of the independent coordinates (one per velocity dof).
        passive_idx: Indices of passive coordinates in ``v`` (sorted).
        active_idx: Indices of active (actuated) coordinates in ``v`` (sorted).
        S: Actuation matrix, shape (nv, na): generalized force = S @ τ.
        sidecar: The parsed sidecar.
    """

    def __init__(
        self,
        urdf_path: Path,
        sidecar: Sidecar | None = None,
        *,
        name: str | None = None,
        extra_locked: dict[str, float] | None = None,
    ) -> None:
        self.urdf_path = Path(urdf_path)
        self.sidecar = sidecar or Sidecar()
        where = str(self.urdf_path)
        try:
            raw = self.urdf_path.read_bytes()
        except OSError as exc:
            raise RobotNotFoundError(f"cannot read URDF {where}: {exc.strerror}") from exc
        contact = self.sidecar.tables.get("contact", {})
        frame = self.sidecar.contact_frame or "foot_contact"
        link = contact.get("link")
        offset: tuple[float, ...] = ()
        if link is not None:
            from impctl.robot.reroot import contact_offset

            offset = tuple(float(x) for x in contact_offset(self.sidecar))
        text, self.rerooted, regularised = _prepare_urdf(
            raw, where, None if link is None else str(link), offset, frame, self._source_label()
        )
        xml = _parse_urdf(text, where)
        self.warnings: list[str] = []
        if self.rerooted and self.sidecar.contact_frame is None:
            self.sidecar.contact_frame = frame
        if regularised:
            self._warn(
                f"{where}: link(s) {', '.join(regularised)} have mass but a (near-)zero inertia "
                f"(not positive definite, every entry <= {_urdf_checks.POINT_MASS_INERTIA:g} "
                f"kg·m²): given the inertia of a solid sphere of radius "
                f"{_urdf_checks.POINT_MASS_RADIUS:g} m"
            )
        floating = _urdf_checks.floating_root(xml)
        if floating is not None and not self.rerooted and self.sidecar.root != "free_flyer":
            self._warn(
                f"{where}: root link {floating!r} carries the legs of a floating-base robot but "
                "is modelled as bolted to the world; re-root it at a foot with [contact] link = "
                '"<foot link>" in the sidecar (`impctl robot init URDF --stance LINK` writes '
                "one), or load it with --free-flyer"
            )
        self.urdf_text = text
        mimic_table = _mimic_table(xml, where)
        self.name = name or self.urdf_path.stem
        self._xml = xml
        try:
            if self.sidecar.root == "free_flyer":
                full = pin.buildModelFromXML(self.urdf_text, pin.JointModelFreeFlyer(), mimic=False)
            else:
                full = pin.buildModelFromXML(self.urdf_text, mimic=False)
        except (RuntimeError, ValueError) as exc:
            raise RobotDescriptionError(
                f"{where}: Pinocchio cannot build the model ({exc})"
            ) from exc
        _urdf_checks.check_model_mass(
            xml, float(sum(inertia.mass for inertia in full.inertias)), where
        )
        self.full_model = full
        joint_names = [str(n) for n in full.names[1:]]
        self._urdf_joint_names = joint_names

        # ---- locking (reduced model) -------------------------------------------------------
        locked = dict(self.sidecar.locked)
        locked.update(extra_locked or {})
        for jn in locked:
            if jn not in joint_names:
                raise SidecarError(
                    f"{self._sc_where()}: locked joint {jn!r} is not a joint of {self.name}; "
                    f"joints are: {', '.join(joint_names)}"
                )
        # a locked leader holds its <mimic> followers too (q_f = multiplier q_l + offset)
        for follower, (leader, mult, off) in mimic_table.items():
            if leader in locked and follower not in locked and follower in joint_names:
                locked[follower] = mult * locked[leader] + off
        self.locked = locked
        if locked:
            q_ref = pin.neutral(full)
            ids = []
            for jn, val in locked.items():
                jid = full.getJointId(jn)
                if full.joints[jid].nq != 1:
                    raise SidecarError(
                        f"{self._sc_where()}: only 1-dof joints can be locked ({jn!r})"
                    )
                q_ref[full.joints[jid].idx_q] = val
                ids.append(jid)
            self.model = pin.buildReducedModel(full, ids, q_ref)
        else:
            self.model = full
        self.data = self.model.createData()
        model = self.model
        self._tril = np.tril_indices(model.nv, -1)
        self._tril_T = (self._tril[1], self._tril[0])

        # ---- coordinates, mimic map -------------------------------------------------------
        self.mimics = self._read_mimics(xml, [str(n) for n in model.names[1:]])
        mimic_names = {m.joint for m in self.mimics}
        self.free_flyer = self.sidecar.root == "free_flyer"
        if self.mimics and model.nq != model.nv:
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
        self.coordinate_names = names
        self.nv = len(names)
        self.nq = model.nq - (model.nv - self.nv)
        self._has_mimic = bool(self.mimics)
        J = np.zeros((model.nv, self.nv))
        c = np.zeros(model.nv)
        for i, k in enumerate(full_idx):
            J[k, i] = 1.0
        for m in self.mimics:
            jk = model.joints[model.getJointId(m.joint)].idx_v
            mk = model.joints[model.getJointId(m.master)].idx_v
            J[jk, full_idx.index(mk)] = m.multiplier
            c[jk] = m.offset
        self.J_mimic: FloatArray = J
        self.c_mimic: FloatArray = c

        # ---- passive / active --------------------------------------------------------------
        passive_joints = self.sidecar.passive
        if passive_joints is None and self.rerooted:
            from impctl.robot.reroot import EULER_JOINTS

            passive_joints = [jn for jn, _ in EULER_JOINTS]
        if passive_joints is None:
            passive_joints = self._zero_effort_joints(xml, mimic_names | set(locked))
            if passive_joints and self.sidecar.path is None:
                self._warn(
                    f"{where}: no sidecar, so the zero-effort joints {', '.join(passive_joints)} "
                    "are taken as the passive joints; name them with [joints] passive = [...] "
                    "in a sidecar to choose"
                )
        for jn in passive_joints:
            if jn not in names and not any(n.startswith(jn + "_") for n in names):
                raise SidecarError(
                    f"{self._sc_where()}: passive joint {jn!r} is not a coordinate of "
                    f"{self.name}; coordinates are: {', '.join(names)}"
                )
        passive = [
            i
            for i, n in enumerate(names)
            if n in passive_joints or any(n.startswith(p + "_") for p in passive_joints)
        ]
        if self.free_flyer:
            passive = sorted(set(passive) | set(range(6)))
        self.passive_idx = np.array(sorted(passive), dtype=int)
        self.active_idx = np.array([i for i in range(self.nv) if i not in set(passive)], dtype=int)
        self.S = np.zeros((self.nv, len(self.active_idx)))
        self.S[self.active_idx, np.arange(len(self.active_idx))] = 1.0

        # ---- contact frame, energy reference, seed map -------------------------------------
        self.contact_frame = self.sidecar.contact_frame
        if self.contact_frame is not None and not model.existFrame(self.contact_frame):
            frames = [str(f.name) for f in model.frames]
            raise SidecarError(
                f"{self._sc_where()}: contact frame {self.contact_frame!r} not found; "
                f"frames are: {', '.join(frames)}"
            )
        self._contact_fid = (
            model.getFrameId(self.contact_frame) if self.contact_frame is not None else None
        )
        ref = self.sidecar.energy_reference_q
        self._U0 = 0.0
        if ref is not None and locked and len(ref) != self.nq:
            # the reference is given for the unlocked robot: evaluate it on the full model
            self._U0 = self._full_model_potential(ref)
            self.energy_reference_q = self.neutral()
        else:
            self.energy_reference_q = (
                self.neutral() if ref is None else self._vec(ref, self.nq, "q")
            )
            self._U0 = self.potential_energy(self.energy_reference_q)
        n = self.nv
        T = self.sidecar.seed_T
        self.seed_T: FloatArray = np.eye(n) if T is None else np.asarray(T, dtype=float)
        self.seed_c: FloatArray = (
            np.zeros(n) if self.sidecar.seed_c is None else np.asarray(self.sidecar.seed_c, float)
        )
        if self.seed_T.shape != (n, n) or self.seed_c.shape != (n,):
            raise SidecarError(f"{self._sc_where()}: [seed] T must be {n}x{n} and c of length {n}")
        self.seed_coordinates = self.sidecar.seed_coordinates or list(names)
        self._seed_T_inv = np.linalg.inv(self.seed_T)
        self.velocity_limit = self._per_coordinate(model.velocityLimit)
        self.effort_limit = self._per_coordinate(model.effortLimit)
        self.lower_limit, self.upper_limit = self._position_limits()

    def _full_model_potential(self, ref) -> float:
        full = self.full_model
        mimic = {m.joint for m in self._read_mimics(self._xml, [str(n) for n in full.names[1:]])}
        names = [
            str(full.names[j]) for j in range(1, full.njoints) if str(full.names[j]) not in mimic
        ]
        if len(ref) != len(names):
            raise SidecarError(
                f"{self._sc_where()}: [energy] reference_q needs {len(names)} values"
            )
        qf = pin.neutral(full)
        values = dict(zip(names, ref))
        for m in self._read_mimics(self._xml, [str(n) for n in full.names[1:]]):
            values[m.joint] = m.multiplier * values[m.master] + m.offset
        for jn, val in values.items():
            qf[full.joints[full.getJointId(jn)].idx_q] = float(val)
        return float(pin.computePotentialEnergy(full, full.createData(), qf))

    # ------------------------------------------------------------------ construction helpers
    def _warn(self, message: str) -> None:
        self.warnings.append(message)
        _urdf_checks.warn(message)

    def _source_label(self) -> str:
        base = example_robot_data_dir()
        if base is not None:
            try:
                return f"example-robot-data {self.urdf_path.resolve().relative_to(base.resolve())}"
            except ValueError:
                pass
        return self.urdf_path.name

    def _sc_where(self) -> str:
        return f"sidecar {self.sidecar.path}" if self.sidecar.path else f"robot {self.name}"

    @staticmethod
    def _read_mimics(xml: ET.Element, present: Sequence[str]) -> list[MimicCoupling]:
        out = []
        for j in xml.iter("joint"):
            m = j.find("mimic")
            if m is None or j.get("name") not in present:
                continue
            master = m.get("joint", "")
            if master not in present:
                raise RobotDescriptionError(
                    f"joint {j.get('name')!r} mimics unknown joint {master!r}"
                )
            out.append(
                MimicCoupling(
                    str(j.get("name")),
                    master,
                    float(m.get("multiplier", "1")),
                    float(m.get("offset", "0")),
                )
            )
        return out

    @staticmethod
    def _zero_effort_joints(xml: ET.Element, skip: set[str]) -> list[str]:
        out = []
        for j in xml.iter("joint"):
            if j.get("type") in ("fixed", None) or j.get("name") in skip:
                continue
            lim = j.find("limit")
            if lim is not None and float(lim.get("effort", "1")) == 0.0:
                out.append(str(j.get("name")))
        return out

    def _per_coordinate(self, full: FloatArray) -> FloatArray:
        full = np.asarray(full, dtype=float)
        if self.model.nq == self.model.nv:
            idx = np.argmax(self.J_mimic != 0, axis=0) if self.nv else np.zeros(0, int)
            return full[idx] if full.shape[0] == self.model.nv else np.full(self.nv, np.inf)
        return np.full(self.nv, np.inf)

    def _position_limits(self) -> tuple[FloatArray, FloatArray]:
        lo = np.asarray(self.model.lowerPositionLimit, float)
        hi = np.asarray(self.model.upperPositionLimit, float)
        if self.model.nq == self.model.nv:
            idx = np.argmax(self.J_mimic != 0, axis=0) if self.nv else np.zeros(0, int)
            return lo[idx], hi[idx]
        return np.full(self.nq, -np.inf), np.full(self.nq, np.inf)

    def _vec(self, x: ArrayLike, n: int, what: str) -> FloatArray:
        a = np.asarray(x, dtype=float).reshape(-1)
        if a.shape[0] != n:
            raise StateError(
                f"{what} of {self.name} must have length {n} "
                f"({', '.join(self.coordinate_names)}), got {a.shape[0]}"
            )
        if not np.all(np.isfinite(a)):
            raise StateError(f"{what} of {self.name} contains NaN or infinity: {a.tolist()}")
        return a

    # ------------------------------------------------------------------ properties
    @property
    def na(self) -> int:
        """Number of actuated coordinates."""
        return int(len(self.active_idx))

    @property
    def passive_names(self) -> list[str]:
        """Names of the passive coordinates."""
        return [self.coordinate_names[i] for i in self.passive_idx]

    @property
    def active_names(self) -> list[str]:
        """Names of the active coordinates."""
        return [self.coordinate_names[i] for i in self.active_idx]

    @property
    def total_mass(self) -> float:
        """Total mass [kg]."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    def description_hash(self) -> str:
        """SHA-256 of the URDF text, the sidecar text and the locked joints (library keys)."""
        h = hashlib.sha256()
        h.update(self.urdf_text.encode())
        h.update(b"\0")
        h.update(self.sidecar.text.encode())
        h.update(repr(sorted(self.locked.items())).encode())
        return h.hexdigest()

    def check_state(
        self, q: ArrayLike, v: ArrayLike | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Validate and convert a state.

        Raises:
            StateError: Wrong length, NaN or infinity.
        """
        qa = self._vec(q, self.nq, "q")
        va = self._vec(np.zeros(self.nv) if v is None else v, self.nv, "v")
        return qa, va

    def neutral(self) -> FloatArray:
        """Neutral configuration (zeros for joint-space robots)."""
        qf = pin.neutral(self.model)
        if self._has_mimic or self.model.nq == self.model.nv:
            return np.zeros(self.nq) if self._has_mimic else np.asarray(qf, float)
        return np.asarray(qf, float)

    def locked_robot(self, joints: dict[str, float]) -> Robot:
        """Return a new Robot with extra joints locked at the given values [rad]."""
        extra = dict(self.locked)
        extra.update(joints)
        return Robot(self.urdf_path, self.sidecar, name=self.name, extra_locked=extra)

    # ------------------------------------------------------------------ coordinate maps
    def full_q(self, q: FloatArray) -> FloatArray:
        """Configuration of the Pinocchio model (mimic joints filled in)."""
        if type(q) is not np.ndarray:
            q = np.asarray(q, dtype=float)
        return self.J_mimic @ q + self.c_mimic if self._has_mimic else q

    def full_v(self, v: FloatArray) -> FloatArray:
        """Velocity of the Pinocchio model (mimic joints filled in)."""
        return self.J_mimic @ v if self._has_mimic else v

    def to_seed(self, q: ArrayLike, v: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
        """Map (q, v) to the seed's coordinates: q_s = T q + c, v_s = T v."""
        qa = np.asarray(q, float)
        va = np.zeros(self.nv) if v is None else np.asarray(v, float)
        return self.seed_T @ qa + self.seed_c, self.seed_T @ va

    def from_seed(
        self, q_seed: ArrayLike, v_seed: ArrayLike | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Inverse of :meth:`to_seed`."""
        qs = np.asarray(q_seed, float)
        vs = np.zeros(self.nv) if v_seed is None else np.asarray(v_seed, float)
        return self._seed_T_inv @ (qs - self.seed_c), self._seed_T_inv @ vs

    def mass_matrix_seed(self, q: FloatArray) -> FloatArray:
        """M in the seed's coordinates, T⁻ᵀ M T⁻¹."""
        Ti = self._seed_T_inv
        return Ti.T @ self.mass_matrix(q) @ Ti

    def bias_seed(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """H in the seed's coordinates, T⁻ᵀ h (N q̇ + G of the seed's equations)."""
        return self._seed_T_inv.T @ self.bias(q, v)

    def gravity_seed(self, q: FloatArray) -> FloatArray:
        """G in the seed's coordinates, T⁻ᵀ G."""
        return self._seed_T_inv.T @ self.gravity(q)

    # ------------------------------------------------------------------ dynamics
    def mass_matrix(self, q: FloatArray) -> FloatArray:
        """Joint-space inertia matrix M(q) by CRBA, symmetric, shape (nv, nv)."""
        M = pin.crba(self.model, self.data, self.full_q(q))
        M[self._tril] = M[self._tril_T]  # CRBA fills the upper triangle only
        if self._has_mimic:
            return self.J_mimic.T @ M @ self.J_mimic
        return M

    def bias(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """h(q, v) = N(q, v) v + G(q) by RNEA, shape (nv,) [N·m or N]."""
        h = pin.nonLinearEffects(self.model, self.data, self.full_q(q), self.full_v(v))
        return self.J_mimic.T @ h if self._has_mimic else np.array(h)

    def gravity(self, q: FloatArray) -> FloatArray:
        """G(q), shape (nv,)."""
        g = pin.computeGeneralizedGravity(self.model, self.data, self.full_q(q))
        return self.J_mimic.T @ g if self._has_mimic else np.array(g)

    def coriolis_matrix(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """Coriolis/centrifugal matrix N(q, v) with N v = h − G (Christoffel form)."""
        C = pin.computeCoriolisMatrix(self.model, self.data, self.full_q(q), self.full_v(v))
        return self.J_mimic.T @ C @ self.J_mimic if self._has_mimic else np.array(C)

    def forward_dynamics(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
        """Accelerations v̇ from M v̇ + h = tau (tau: generalized forces, shape (nv,))."""
        if not self._has_mimic:
            return np.array(pin.aba(self.model, self.data, q, v, tau))
        M = self.mass_matrix(q)
        return np.asarray(np.linalg.solve(M, tau - self.bias(q, v)), dtype=np.float64)

    def inverse_dynamics(self, q: FloatArray, v: FloatArray, a: FloatArray) -> FloatArray:
        """Generalized forces M a + h."""
        if not self._has_mimic:
            return np.array(pin.rnea(self.model, self.data, q, v, a))
        return self.mass_matrix(q) @ a + self.bias(q, v)

    def kinetic_energy(self, q: FloatArray, v: FloatArray) -> float:
        """½ vᵀ M v [J]."""
        va = np.asarray(v, dtype=float)
        return float(0.5 * va @ self.mass_matrix(np.asarray(q, dtype=float)) @ va)

    def potential_energy(self, q: FloatArray) -> float:
        """Gravitational potential energy, zero at the sidecar's ``energy.reference_q`` [J]."""
        return float(pin.computePotentialEnergy(self.model, self.data, self.full_q(q))) - self._U0

    def energy(self, q: FloatArray, v: FloatArray) -> float:
        """Total mechanical energy [J] with the robot's energy reference."""
        return self.kinetic_energy(q, v) + self.potential_energy(q)

    def com(self, q: FloatArray) -> FloatArray:
        """Centre of mass in the world frame, Eq. (5.3), shape (3,) [m]."""
        return np.array(pin.centerOfMass(self.model, self.data, self.full_q(q)))

    def frame_id(self, frame: str) -> int:
        """Pinocchio id of a frame.

        Raises:
            SidecarError: Unknown frame (lists the valid ones).
        """
        if not self.model.existFrame(frame):
            frames = [str(f.name) for f in self.model.frames]
            raise SidecarError(
                f"unknown frame {frame!r} of {self.name}; frames are: {', '.join(frames)}"
            )
        return int(self.model.getFrameId(frame))

    def frame_placement(self, q: FloatArray, frame: str | int) -> pin.SE3:
        """World placement of a frame (a copy)."""
        fid = self.frame_id(frame) if isinstance(frame, str) else frame
        pin.forwardKinematics(self.model, self.data, self.full_q(q))
        return pin.updateFramePlacement(self.model, self.data, fid).copy()

    def contact_point(self, q: FloatArray) -> FloatArray:
        """World position of the sidecar's contact frame."""
        if self._contact_fid is None:
            raise SidecarError(
                f"robot {self.name} has no contact frame: set [contact] frame in its sidecar"
            )
        return np.array(self.frame_placement(q, self._contact_fid).translation)

    def lean_line(self, q: FloatArray) -> FloatArray:
        """Vector from the contact point to the centre of mass, Eq. (5.3)."""
        return self.com(q) - self.contact_point(q)

    def lean_line_angles(self, q: FloatArray) -> tuple[float, float]:
        """Lean-line angles (φ, ψ) of Eq. (5.4) [rad]: φ from the vertical, ψ azimuth from x."""
        r = self.lean_line(q)
        phi = math.atan2(math.hypot(r[0], r[1]), r[2])
        psi = math.atan2(r[1], r[0])
        return phi, psi

    def __repr__(self) -> str:
        return (
            f"Robot({self.name!r}, nv={self.nv}, passive={self.passive_names}, "
            f"active={self.active_names})"
        )
