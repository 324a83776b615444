"""Crocoddyl on the Pinocchio it was built for: the guard of the compiled dynamics.

Crocoddyl's compiled libraries read Pinocchio's ``Model`` and ``Data`` structs directly, so they
must run on the libpinocchio they were compiled against: the libcrocoddyl 3.2.1 wheel is built
against libpinocchio 4.0.0, its metadata asks for ``libpinocchio`` without a version, and the
shared-library names carry none, so pip lets pin 4.1 sit beside it. Pinocchio 4.1 adds four
vectors to the model ahead of ``frames`` and ``gravity``; code compiled against 4.0 then reads
gravity 64 bytes off (denormals, ~1e-309: q̈ = 0 for a body at rest) and ``frames`` wrongly
(the 6D contact model crashes). :data:`PAIRING` is the combination the ``ocp`` extra installs.

The guard compares, at random non-singular states of the robot at hand,

* Crocoddyl's ``DifferentialActionModelFreeFwdDynamics`` with ``pin.aba`` — the unconstrained
  q̈ = M⁻¹(τ − h), at each state and at rest without torque (q̈ = −M⁻¹G) —, and
* its ``DifferentialActionModelContactFwdDynamics`` (a rigid 6D or 3D contact on the deepest
  body, Baumgarte gains zero) with a KKT solve written here from ``pin.crba``, ``pin.rnea`` and
  the frame's Jacobian and drift:

  [M Jᵀ; J 0] [q̈; −λ] = [τ − h; −γ],   γ = J̇ v (the frame's acceleration at q̈ = 0),

and :func:`require_compiled_dynamics` refuses the compiled path in one line naming the installed
versions and the pairing to install. The free dynamics are checked first: on a mismatched
install the contact model can crash the interpreter, and a wrong gravity already fails the
first comparison.
"""

from __future__ import annotations

import importlib.metadata
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import CrocoddylMismatchError
from impctl.safe_fall.ocp.common import CROCODDYL_INSTALL, import_crocoddyl

__all__ = [
    "PAIRING",
    "DynamicsCheck",
    "check_compiled_dynamics",
    "installed_versions",
    "pairing_text",
    "random_states",
    "require_compiled_dynamics",
]

FloatArray = NDArray[np.float64]

#: Crocoddyl's version → the Pinocchio version its wheel was compiled against (the ``ocp`` extra
#: of pyproject.toml installs exactly this pair; ``tests/test_ocp_pairing.py`` checks both agree).
PAIRING: dict[str, str] = {"3.2.1": "4.0.0"}

#: Largest accepted relative difference max|q̈_crocoddyl − q̈_pinocchio| / max(1, max|q̈|): the
#: two evaluate the same recursions in double precision (measured ≤ 1e-13 on a paired install).
TOLERANCE = 1e-9

#: The contact comparison skips a state where the condition number of the contact's Delassus
#: matrix J M⁻¹ Jᵀ exceeds this: Crocoddyl solves for λ through it, and its rounding grows
#: with it (bolt, a 6D foot contact: 1.8e-12 at cond 7.6e5, 4.7e-10 at 5.3e6).
MAX_CONDITION = 1e5

_DISTRIBUTIONS = ("pin", "libpinocchio", "crocoddyl", "libcrocoddyl")


def installed_versions() -> dict[str, str]:
    """The installed versions of Pinocchio and Crocoddyl (Python and C++ distributions).

    Returns:
        ``{"pin": ..., "libpinocchio": ..., "crocoddyl": ..., "libcrocoddyl": ...}``; a
        distribution that is not installed as such (e.g. a conda or source build) maps to
        ``"?"``.
    """
    out = {}
    for name in _DISTRIBUTIONS:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "?"
    return out


def pairing_text(versions: dict[str, str] | None = None) -> str:
    """One clause naming the installed versions and the pairing to install.

    Args:
        versions: As :func:`installed_versions` returns (default: read now).
    """
    v = installed_versions() if versions is None else versions
    built = PAIRING.get(v["crocoddyl"])
    known = ", ".join(f"crocoddyl=={c} with pin=={p}" for c, p in PAIRING.items())
    want = f"crocoddyl {v['crocoddyl']} needs pin=={built}" if built else f"known pairs: {known}"
    return (
        f"installed crocoddyl {v['crocoddyl']} (libcrocoddyl {v['libcrocoddyl']}) beside pin "
        f"{v['pin']} (libpinocchio {v['libpinocchio']}); {want}: {CROCODDYL_INSTALL}"
    )


@dataclass(frozen=True)
class DynamicsCheck:
    """The guard's measurement on one model.

    Attributes:
        aba_error: max over the states (and each at rest) of
            max|q̈_crocoddyl − ``pin.aba``| / max(1, max|q̈|).
        contact_error: The same for the contact model against the KKT solve (nan if the
            free dynamics already disagreed, or no body has a rigid contact of full rank).
        contact: ``"6D <frame>"``, ``"3D <frame>"`` or ``"2D <frame>"``, or ``""`` when no
            contact was checked.
        states: Number of states compared (free dynamics).
        contact_states: Of those, the states the contact was compared at (its Delassus
            matrix conditioned within :data:`MAX_CONDITION`).
    """

    aba_error: float
    contact_error: float
    contact: str
    states: int
    contact_states: int = 0

    @property
    def ok(self) -> bool:
        """Both errors within :data:`TOLERANCE` (an unchecked contact does not count)."""
        contact_ok = not np.isfinite(self.contact_error) or self.contact_error <= TOLERANCE
        return bool(self.aba_error <= TOLERANCE and contact_ok and not np.isnan(self.aba_error))


def random_states(
    model: pin.Model,
    rng: np.random.Generator,
    n: int,
    *,
    q_ref: FloatArray | None = None,
    candidates: int = 40,
) -> list[tuple[FloatArray, FloatArray, FloatArray]]:
    """The ``n`` best-conditioned of ``candidates`` random states (q, v, τ).

    q = q_ref ⊕ δ with δ uniform in [−π, π] per velocity coordinate (``pin.integrate``, so a
    free-flyer's quaternion stays unit), v ~ N(0, 1) [rad/s, m/s] and τ = RNEA(q, v, a) for
    a ~ N(0, 1) [rad/s²], so that the true q̈ is of order one on every coordinate and a relative
    error is not drowned by a huge acceleration of a light body. Joint limits are ignored: the
    dynamics identity holds anywhere.
    A candidate whose M is not finite or numerically singular (cond(M) ε ≥ 1) is dropped; of
    the rest the ``n`` with the smallest cond(M) are kept, which keeps away from the point-foot
    models' Euler singularity (the neutral pose) and still serves a model whose M is
    ill-conditioned everywhere (ball_beam's 1e-13 kg·m² spin inertia: cond(M) ≈ 3e13).

    Args:
        model: The Pinocchio model.
        rng: Random generator (``np.random.default_rng(seed)``).
        n: States wanted.
        q_ref: Centre of the configurations (default ``pin.neutral``).
        candidates: Random states drawn.

    Returns:
        Up to ``n`` states, best-conditioned first.
    """
    data = model.createData()
    q0 = pin.neutral(model) if q_ref is None else np.asarray(q_ref, float)
    found: list[tuple[float, FloatArray, FloatArray, FloatArray]] = []
    for _ in range(candidates):
        q = pin.integrate(model, q0, rng.uniform(-np.pi, np.pi, model.nv))
        v = rng.normal(0.0, 1.0, model.nv)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        cond = float(np.linalg.cond(M)) if np.all(np.isfinite(M)) else math.inf
        tau = pin.rnea(model, data, q, v, rng.normal(0.0, 1.0, model.nv))
        if cond * np.finfo(float).eps < 1.0:
            found.append((cond, q, v, tau))
    found.sort(key=lambda s: s[0])
    return [(q, v, tau) for _, q, v, tau in found[:n]]


def _relative(a: FloatArray, ref: FloatArray) -> float:
    with np.errstate(invalid="ignore", over="ignore"):
        err = float(np.max(np.abs(np.asarray(a) - ref))) / max(1.0, float(np.max(np.abs(ref))))
    return err if np.isfinite(err) else float("inf")


def _free_dynamics_error(cr: Any, model: pin.Model, croc_model: pin.Model, states: list) -> float:
    state = cr.StateMultibody(croc_model)
    dam = cr.DifferentialActionModelFreeFwdDynamics(
        state, cr.ActuationModelFull(state), cr.CostModelSum(state, croc_model.nv)
    )
    dd = dam.createData()
    data = model.createData()
    worst = 0.0
    zero = np.zeros(model.nv)
    for q, v, tau in states:
        # the state, and the body at rest without torque (q̈ = −M⁻¹G: gravity alone)
        for vv, tt in ((v, tau), (zero, zero)):
            dam.calc(dd, np.concatenate([q, vv]), tt)
            worst = max(worst, _relative(dd.xout, pin.aba(model, data, q, vv, tt)))
    return worst


#: The rows of the LOCAL frame Jacobian each contact dimension holds (Crocoddyl's 6D, 3D, 2D).
_CONTACT_ROWS = {6: [0, 1, 2, 3, 4, 5], 3: [0, 1, 2], 2: [0, 2]}


def _contact_frame(model: pin.Model, q: FloatArray) -> tuple[int, int] | None:
    """(frame id, dimension) of a rigid contact on the deepest body, of full rank at q.

    The body frame on the joint with the most degrees of freedom above it; the largest of 6D
    (spatial), 3D (point) or 2D (the x–z point of a planar robot) whose Jacobian rows have full
    rank at q; None when none has.
    """
    depth = [sum(model.joints[j].nv for j in model.supports[i][1:]) for i in range(model.njoints)]
    deepest = int(np.argmax(depth))
    fid = next(
        (
            f
            for f, frame in enumerate(model.frames)
            if frame.parentJoint == deepest and frame.type == pin.FrameType.BODY
        ),
        None,
    )
    if fid is None:
        return None
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL)
    for dim, rows in _CONTACT_ROWS.items():
        sv = np.linalg.svd(J[rows], compute_uv=False)
        if len(rows) <= model.nv and sv[-1] > 1e-6 * max(sv[0], 1e-300):
            return fid, dim
    return None


def kkt_contact_acceleration(
    model: pin.Model, fid: int, dim: int, q: FloatArray, v: FloatArray, tau: FloatArray
) -> tuple[FloatArray, float]:
    """q̈ of a rigid contact on frame ``fid`` from the KKT system (module docstring).

    Args:
        model: The Pinocchio model.
        fid: Contact frame id.
        dim: 6 (the frame's spatial velocity held), 3 (its origin's velocity) or 2 (the
            origin's x and z, a planar robot), all in the frame (LOCAL).
        q: Configuration [rad, m].
        v: Velocity [rad/s, m/s].
        tau: Joint torques [N·m].

    Returns:
        (q̈ (nv,), condition number of the Delassus matrix J M⁻¹ Jᵀ); (nan, inf) when it is
        singular.
    """
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.rnea(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data, q)
    J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    rows = _CONTACT_ROWS[dim]
    if dim == 6:
        gamma = pin.getFrameAcceleration(model, data, fid, pin.ReferenceFrame.LOCAL).vector
    else:
        gamma = pin.getFrameClassicalAcceleration(
            model, data, fid, pin.ReferenceFrame.LOCAL
        ).linear[rows]
    J = J[rows]
    nv, m = model.nv, J.shape[0]
    K = np.block([[M, J.T], [J, np.zeros((m, m))]])
    cond = float(np.linalg.cond(J @ np.linalg.solve(M, J.T)))
    if not cond * np.finfo(float).eps < 1.0:  # J rank deficient: no unique q̈
        return np.full(nv, np.nan), math.inf
    return np.linalg.solve(K, np.concatenate([tau - h, -gamma]))[:nv], cond


def _contact_error(
    cr: Any, model: pin.Model, croc_model: pin.Model, states: list, fid: int, dim: int
) -> tuple[float, int]:
    state = cr.StateMultibody(croc_model)
    contacts = cr.ContactModelMultiple(state, croc_model.nv)
    gains = np.zeros(2)
    if dim == 6:
        c = cr.ContactModel6D(state, fid, pin.SE3.Identity(), pin.ReferenceFrame.LOCAL, gains)
    elif dim == 3:
        c = cr.ContactModel3D(state, fid, np.zeros(3), pin.ReferenceFrame.LOCAL, gains)
    else:
        c = cr.ContactModel2D(state, fid, np.zeros(2), croc_model.nv, gains)
    contacts.addContact("contact", c)
    dam = cr.DifferentialActionModelContactFwdDynamics(
        state,
        cr.ActuationModelFull(state),
        contacts,
        cr.CostModelSum(state, croc_model.nv),
        0.0,
        True,
    )
    dd = dam.createData()
    worst, used = 0.0, 0
    for q, v, tau in states:
        a, cond = kkt_contact_acceleration(model, fid, dim, q, v, tau)
        if not cond <= MAX_CONDITION:  # J (nearly) rank deficient: λ ill-determined
            continue
        dam.calc(dd, np.concatenate([q, v]), tau)
        worst = max(worst, _relative(dd.xout, a))
        used += 1
    return (worst if used else float("nan")), used


def check_compiled_dynamics(
    model: pin.Model,
    *,
    rng_seed: int = 0,
    samples: int = 6,
    q_ref: FloatArray | None = None,
    crocoddyl_model: pin.Model | None = None,
    contact_frame: tuple[int, int] | None = None,
) -> DynamicsCheck:
    """Compare Crocoddyl's compiled dynamics with Pinocchio's at random states (module docstring).

    Args:
        model: The model the reference (``pin.aba``, the KKT solve) is computed on.
        rng_seed: Seed of the random states.
        samples: States compared.
        q_ref: Centre of the random configurations (default ``pin.neutral``).
        crocoddyl_model: The model handed to Crocoddyl (default ``model``); a test hands it a
            deliberately wrong one to show that the guard fires.
        contact_frame: (frame id, dimension 6, 3 or 2) of the contact compared (default: a
            rigid contact on the deepest body, :func:`_contact_frame`), e.g. the floor OCP's own
            sole point.

    Returns:
        The errors (:class:`DynamicsCheck`); the contact is compared only when the free
        dynamics agree.

    Raises:
        OcpSolverMissingError: Crocoddyl does not import.
    """
    cr = import_crocoddyl()
    croc = model if crocoddyl_model is None else crocoddyl_model
    states = random_states(model, np.random.default_rng(rng_seed), samples, q_ref=q_ref)
    aba = _free_dynamics_error(cr, model, croc, states)
    frame = contact_frame
    if frame is None:
        frame = _contact_frame(model, states[0][0]) if states else None
    if not aba <= TOLERANCE or frame is None:
        return DynamicsCheck(aba, float("nan"), "", len(states))
    fid, dim = frame
    contact, used = _contact_error(cr, model, croc, states, fid, dim)
    name = f"{dim}D {model.frames[fid].name}" if used else ""
    return DynamicsCheck(aba, contact, name, len(states), used)


def require_compiled_dynamics(
    model: pin.Model,
    *,
    robot_name: str = "",
    q_ref: FloatArray | None = None,
    crocoddyl_model: pin.Model | None = None,
    contact_frame: tuple[int, int] | None = None,
) -> DynamicsCheck:
    """:func:`check_compiled_dynamics`, raising when Crocoddyl's dynamics are not Pinocchio's.

    Args:
        model: The robot's Pinocchio model.
        robot_name: Named in the message.
        q_ref: Centre of the random configurations (e.g. the state at hand).
        crocoddyl_model: As in :func:`check_compiled_dynamics` (tests).
        contact_frame: As in :func:`check_compiled_dynamics`.

    Returns:
        The passing check.

    Raises:
        CrocoddylMismatchError: An error above :data:`TOLERANCE`, in one line naming the
            installed versions and the pairing to install.
    """
    chk = check_compiled_dynamics(
        model, q_ref=q_ref, crocoddyl_model=crocoddyl_model, contact_frame=contact_frame
    )
    if chk.ok:
        return chk
    what = (
        f"forward dynamics differ from pin.aba by {chk.aba_error:.1e} (relative)"
        if not chk.aba_error <= TOLERANCE
        else f"{chk.contact} contact dynamics differ from a KKT solve by {chk.contact_error:.1e}"
    )
    raise CrocoddylMismatchError(
        f"Crocoddyl's compiled {what} on {robot_name or 'this model'} at random states "
        f"(accepted {TOLERANCE:.0e}), a binary mismatch: {pairing_text()}",
        aba_error=chk.aba_error,
        contact_error=chk.contact_error,
    )
