"""The one wrapper around Pinocchio: a robot described by a URDF and its TOML sidecar.

Notation (used across impctl): ``q`` and ``v`` are the robot's *independent* coordinates and
velocities, in the order of :attr:`Robot.coordinate_names`; ``nq``/``nv`` their sizes. Joints
declared ``<mimic>`` in the URDF (rolling contact) are not coordinates: impctl builds the
Pinocchio model without mimic support and maps ``q_full = J q + c`` with a constant ``J``, so
``M = Jᵀ M_full J`` and ``h = Jᵀ h_full`` exactly (Pinocchio 4.1's own mimic support
rejects ABA/energies and returns a wrong Coriolis matrix). Joints listed in ``[joints] locked``
are removed with :func:`pinocchio.buildReducedModel`. The construction steps live in
:mod:`impctl.robot.urdf_xml` (parsing, checks, preparation) and :mod:`impctl.robot.structure`
(locking, coordinates, actuation); the seed's coordinates ``q_seed = T q + c`` are the adapter
:class:`~impctl.robot.seed_coordinates.SeedCoordinates` (``robot.seed_map``).

The equations of motion are ``M(q) v̇ + h(q, v) = S τ`` with ``h = N(q, v) v + G(q)``
(Eq. 5.1 and its planar counterparts 3.1, 4.1), ``S`` the actuation matrix selecting the active
coordinates.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from impctl import _urdf_checks
from impctl.errors import RobotDescriptionError, SidecarError, StateError
from impctl.robot import structure, urdf_xml
from impctl.robot.seed_coordinates import SeedCoordinates
from impctl.robot.sidecar import Sidecar
from impctl.robot.urdf_xml import MimicCoupling

__all__ = [
    "Robot",
    "MimicCoupling",
]

FloatArray = NDArray[np.float64]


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
        seed_map: The seed's coordinates ``q_seed = T q + c`` (identity without ``[seed]``).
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
        contact = self.sidecar.tables.get("contact", {})
        frame = self.sidecar.contact_frame or "foot_contact"
        link = contact.get("link")
        offset: tuple[float, ...] = ()
        if link is not None:
            from impctl.robot.reroot import contact_offset

            offset = tuple(float(x) for x in contact_offset(self.sidecar))
        text, xml, self.rerooted, messages = urdf_xml.read_urdf(
            self.urdf_path,
            None if link is None else str(link),
            offset,
            frame,
            free_flyer=self.sidecar.root == "free_flyer",
        )
        self.warnings: list[str] = []
        if self.rerooted and self.sidecar.contact_frame is None:
            self.sidecar.contact_frame = frame
        for message in messages:
            self._warn(message)
        self.urdf_text = text
        mimics_of = urdf_xml.mimic_table(xml, where)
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
        self._urdf_joint_names = [str(n) for n in full.names[1:]]
        locked = dict(self.sidecar.locked)
        locked.update(extra_locked or {})
        self.model, self.locked = structure.lock_joints(
            full, locked, mimics_of, robot_name=self.name, where=self._sc_where()
        )
        self.data = self.model.createData()
        model = self.model
        self._tril = np.tril_indices(model.nv, -1)
        self._tril_T = (self._tril[1], self._tril[0])

        # ---- coordinates, mimic map -------------------------------------------------------
        self.mimics = urdf_xml.read_mimics(xml, [str(n) for n in model.names[1:]])
        mimic_names = {m.joint for m in self.mimics}
        self.free_flyer = self.sidecar.root == "free_flyer"
        names, self.J_mimic, self.c_mimic = structure.independent_coordinates(
            model, self.mimics, where
        )
        self.coordinate_names = names
        self.nv = len(names)
        self.nq = model.nq - (model.nv - self.nv)
        self._has_mimic = bool(self.mimics)

        # ---- passive / active --------------------------------------------------------------
        passive_joints = self.sidecar.passive
        if passive_joints is None and self.rerooted:
            from impctl.robot.reroot import EULER_JOINTS

            passive_joints = [jn for jn, _ in EULER_JOINTS]
        if passive_joints is None:
            passive_joints = urdf_xml.zero_effort_joints(xml, mimic_names | set(self.locked))
            if passive_joints and self.sidecar.path is None:
                self._warn(
                    f"{where}: no sidecar, so the zero-effort joints {', '.join(passive_joints)} "
                    "are taken as the passive joints; name them with [joints] passive = [...] "
                    "in a sidecar to choose"
                )
        self.passive_idx, self.active_idx, self.S = structure.actuation(
            names,
            passive_joints,
            free_flyer=self.free_flyer,
            robot_name=self.name,
            where=self._sc_where(),
        )

        # ---- contact frame, energy reference, seed map -------------------------------------
        self.contact_frame = self.sidecar.contact_frame
        self._contact_fid = structure.contact_frame_id(model, self.contact_frame, self._sc_where())
        ref = self.sidecar.energy_reference_q
        self._U0 = 0.0
        if ref is not None and self.locked and len(ref) != self.nq:
            # the reference is given for the unlocked robot: evaluate it on the full model
            self._U0 = structure.full_model_potential(full, xml, ref, self._sc_where())
            self.energy_reference_q = self.neutral()
        else:
            self.energy_reference_q = (
                self.neutral() if ref is None else self._vec(ref, self.nq, "q")
            )
            self._U0 = self.potential_energy(self.energy_reference_q)
        sc = self.sidecar
        self.seed_map = SeedCoordinates.from_sidecar(
            sc.seed_T, sc.seed_c, sc.seed_coordinates, names, where=self._sc_where()
        )
        per_coordinate = structure.per_coordinate
        self.velocity_limit = per_coordinate(model.velocityLimit, model, self.J_mimic, self.nv)
        self.effort_limit = per_coordinate(model.effortLimit, model, self.J_mimic, self.nv)
        self.lower_limit, self.upper_limit = structure.position_limits(
            model, self.J_mimic, self.nv, self.nq
        )

    # ------------------------------------------------------------------ construction helpers
    def _warn(self, message: str) -> None:
        self.warnings.append(message)
        _urdf_checks.warn(message)

    def _sc_where(self) -> str:
        return f"sidecar {self.sidecar.path}" if self.sidecar.path else f"robot {self.name}"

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
        return np.zeros(self.nq) if self._has_mimic else np.asarray(pin.neutral(self.model), float)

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

    @property
    def seed_T(self) -> FloatArray:
        """``T`` of the seed's coordinates ``q_seed = T q + c``."""
        return self.seed_map.T

    @property
    def seed_c(self) -> FloatArray:
        """``c`` of the seed's coordinates ``q_seed = T q + c`` [rad or m]."""
        return self.seed_map.c

    @property
    def _seed_T_inv(self) -> FloatArray:
        return self.seed_map.T_inv

    @property
    def seed_coordinates(self) -> list[str]:
        """Names of the seed's coordinates."""
        return self.seed_map.names

    def to_seed(self, q: ArrayLike, v: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
        """Map (q, v) to the seed's coordinates: q_s = T q + c, v_s = T v."""
        return self.seed_map.to_seed(q, v)

    def from_seed(
        self, q_seed: ArrayLike, v_seed: ArrayLike | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Inverse of :meth:`to_seed`."""
        return self.seed_map.from_seed(q_seed, v_seed)

    def mass_matrix_seed(self, q: FloatArray) -> FloatArray:
        """M in the seed's coordinates, T⁻ᵀ M T⁻¹."""
        return self.seed_map.mass_matrix(self.mass_matrix(q))

    def bias_seed(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """H in the seed's coordinates, T⁻ᵀ h (N q̇ + G of the seed's equations)."""
        return self.seed_map.force(self.bias(q, v))

    def gravity_seed(self, q: FloatArray) -> FloatArray:
        """G in the seed's coordinates, T⁻ᵀ G."""
        return self.seed_map.force(self.gravity(q))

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

    def forward_dynamics(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
        """Accelerations v̇ from M v̇ + h = tau (tau: generalized forces, shape (nv,))."""
        if not self._has_mimic:
            return np.array(pin.aba(self.model, self.data, q, v, tau))
        M = self.mass_matrix(q)
        return np.asarray(np.linalg.solve(M, tau - self.bias(q, v)), dtype=np.float64)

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
