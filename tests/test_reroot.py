"""Re-rooted example-robot-data humanoids equal the floating base with a fixed contact point.

The re-rooted model (:mod:`impctl.robot.reroot`) has coordinates ``alpha, beta, gamma`` (z-x-z Euler
angles at the contact, Eq. 5.2) plus the joint angles. The reference is the original URDF with
a free-flyer root and the contact point held fixed (a 3-d constraint). Let ``Φ(q)`` map a
re-rooted velocity to the free-flyer velocity (columns: a basis of the velocities that keep
the contact point fixed); then, where the models overlap:

* ``J_c Φ = 0`` and rank Φ = nv_ff − 3 (Φ spans the null space of the contact Jacobian);
* ``M_r = Φᵀ M_ff Φ`` and ``G_r = Φᵀ G_ff``;
* forward dynamics with torques agree with the contact-constrained free-flyer dynamics;
* the impulse response of Eq. (5.11) (active velocities prescribed, passive ones jump) equals
  the impulsive free-flyer dynamics with the contact impulse: ``M_ff Δv = S τ̂ + J_cᵀ λ``,
  ``J_c v⁺ = 0``, ``v⁺_a`` prescribed.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from impctl._paths import example_robot_data_dir, urdf_dir
from impctl.errors import RobotDescriptionError, RobotNotFoundError
from impctl.impulse import impulse_vector, jump_from_active_velocities, partition
from impctl.robot import EXAMPLE_ROBOT_DATA
from impctl.robot.loading import load_rerooted
from impctl.robot.reroot import regularise_point_masses, reroot_urdf
from impctl.robot.sidecar import load_sidecar

pytestmark = pytest.mark.skipif(
    example_robot_data_dir() is None, reason="example-robot-data is not installed"
)

ROBOTS = ["talos_reduced", "g1_29dof_rev_1_0"]


class Pair:
    """A re-rooted Pinocchio model and its floating-base original, joints matched by name."""

    def __init__(self, name: str, locked: dict[str, float] | None = None) -> None:
        side = load_sidecar(urdf_dir() / "example_robot_data" / f"{name}.toml")
        c = side.tables["contact"]
        self.foot, self.offset = c["link"], np.array(c["offset"], float)
        text = (example_robot_data_dir() / EXAMPLE_ROBOT_DATA[name]).read_text()
        rr = pin.buildModelFromXML(reroot_urdf(text, self.foot, self.offset), mimic=False)
        ff = pin.buildModelFromXML(
            regularise_point_masses(text), pin.JointModelFreeFlyer(), mimic=False
        )
        if locked:
            rr = pin.buildReducedModel(rr, [rr.getJointId(j) for j in locked], pin.neutral(rr))
            ff = pin.buildReducedModel(ff, [ff.getJointId(j) for j in locked], pin.neutral(ff))
        self.rr, self.ff = rr, ff
        self.rd, self.fd = rr.createData(), ff.createData()
        self.joints = [str(n) for n in ff.names[2:]]
        self.rr_idx = [rr.joints[rr.getJointId(j)].idx_q for j in self.joints]
        self.foot_r, self.foot_f = rr.getFrameId(self.foot), ff.getFrameId(self.foot)
        # the contact point as a frame of the free-flyer model
        fr = ff.frames[self.foot_f]
        self.contact_f = ff.addFrame(
            pin.Frame(
                "contact",
                fr.parentJoint,
                self.foot_f,
                fr.placement * pin.SE3(np.eye(3), self.offset),
                pin.FrameType.OP_FRAME,
            )
        )
        self.fd = ff.createData()

    def q_ff(self, q: np.ndarray) -> np.ndarray:
        """Free-flyer configuration of the same posture (base from the foot placement)."""
        qf = pin.neutral(self.ff)
        qf[7:] = q[self.rr_idx]
        pin.framesForwardKinematics(self.rr, self.rd, q)
        oMfoot = self.rd.oMf[self.foot_r]
        pin.framesForwardKinematics(self.ff, self.fd, qf)
        baseMfoot = self.fd.oMf[self.foot_f]
        qf[:7] = pin.SE3ToXYZQUAT(oMfoot * baseMfoot.inverse())
        return qf

    def phi(self, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
        """Φ = ∂v_ff/∂v_r by central differences on the configuration manifold."""
        cols = []
        for i in range(self.rr.nv):
            e = np.zeros(self.rr.nv)
            e[i] = eps
            cols.append(pin.difference(self.ff, self.q_ff(q - e), self.q_ff(q + e)) / (2 * eps))
        return np.array(cols).T

    def contact_jacobian(self, qf: np.ndarray) -> np.ndarray:
        pin.computeJointJacobians(self.ff, self.fd, qf)
        pin.framesForwardKinematics(self.ff, self.fd, qf)
        J = pin.getFrameJacobian(self.ff, self.fd, self.contact_f, pin.LOCAL_WORLD_ALIGNED)
        return J[:3]

    def random_q(self, rng: np.random.Generator) -> np.ndarray:
        q = rng.uniform(-0.4, 0.4, self.rr.nq)
        q[:3] = [1.5, 0.2, -1.4]  # alpha, beta, gamma: leaning over the toe, away from beta = 0
        return q


@pytest.fixture(scope="module", params=ROBOTS)
def full_pair(request) -> Pair:
    return Pair(request.param)


def test_contact_point_fixed_and_phi_spans_the_null_space(full_pair: Pair) -> None:
    p = full_pair
    q = p.random_q(np.random.default_rng(1))
    qf = p.q_ff(q)
    pin.framesForwardKinematics(p.ff, p.fd, qf)
    np.testing.assert_allclose(p.fd.oMf[p.contact_f].translation, 0.0, atol=1e-12)
    np.testing.assert_allclose(
        pin.centerOfMass(p.ff, p.fd, qf), pin.centerOfMass(p.rr, p.rd, q), atol=1e-12
    )
    Phi = p.phi(q)
    Jc = p.contact_jacobian(qf)
    assert p.ff.nv - 3 == p.rr.nv
    assert np.linalg.matrix_rank(Phi, tol=1e-6) == p.rr.nv
    np.testing.assert_allclose(Jc @ Phi, 0.0, atol=1e-8)
    # joint velocities are carried over unchanged (axes flipped, angles keep their sign)
    perm = np.zeros((p.ff.nv - 6, p.rr.nv))
    perm[np.arange(len(p.rr_idx)), p.rr_idx] = 1.0
    np.testing.assert_allclose(Phi[6:], perm, atol=1e-8)


def test_mass_matrix_and_gravity_are_the_projected_free_flyer_ones(full_pair: Pair) -> None:
    p = full_pair
    rng = np.random.default_rng(2)
    for _ in range(2):
        q = p.random_q(rng)
        qf = p.q_ff(q)
        Phi = p.phi(q)
        Mr = pin.crba(p.rr, p.rd, q)
        Mr = np.triu(Mr) + np.triu(Mr, 1).T
        Mf = pin.crba(p.ff, p.fd, qf)
        Mf = np.triu(Mf) + np.triu(Mf, 1).T
        scale = np.abs(Mr).max()
        np.testing.assert_allclose(Mr, Phi.T @ Mf @ Phi, atol=1e-7 * scale)
        Gr = pin.computeGeneralizedGravity(p.rr, p.rd, q)
        Gf = pin.computeGeneralizedGravity(p.ff, p.fd, qf)
        np.testing.assert_allclose(Gr, Phi.T @ Gf, atol=1e-7 * np.abs(Gr).max())


def test_forward_dynamics_equal_the_contact_constrained_free_flyer(full_pair: Pair) -> None:
    p = full_pair
    rng = np.random.default_rng(3)
    q = p.random_q(rng)
    v = rng.uniform(-1.0, 1.0, p.rr.nv)
    tau_j = rng.uniform(-5.0, 5.0, p.rr.nv - 3)
    tau_r = np.zeros(p.rr.nv)
    tau_r[p.rr_idx] = tau_j  # tau_j in the free-flyer's joint order
    a_r = pin.aba(p.rr, p.rd, q, v, tau_r)
    qf = p.q_ff(q)
    vf = p.phi(q) @ v
    Mf = pin.crba(p.ff, p.fd, qf)
    Mf = np.triu(Mf) + np.triu(Mf, 1).T
    hf = pin.nonLinearEffects(p.ff, p.fd, qf, vf)
    Jc = p.contact_jacobian(qf)
    pin.forwardKinematics(p.ff, p.fd, qf, vf, np.zeros(p.ff.nv))
    drift = pin.getFrameClassicalAcceleration(p.ff, p.fd, p.contact_f, pin.LOCAL_WORLD_ALIGNED)
    n = p.ff.nv
    K = np.block([[Mf, -Jc.T], [Jc, np.zeros((3, 3))]])
    rhs = np.concatenate([np.concatenate([np.zeros(6), tau_j]) - hf, -drift.linear])
    a_f = np.linalg.solve(K, rhs)[:n]
    # joint accelerations and the foot's spatial acceleration agree
    np.testing.assert_allclose(a_r[p.rr_idx], a_f[6:], rtol=1e-6, atol=1e-6 * np.abs(a_r).max())
    pin.forwardKinematics(p.rr, p.rd, q, v, a_r)
    pin.forwardKinematics(p.ff, p.fd, qf, vf, a_f)
    acc_r = pin.getFrameAcceleration(p.rr, p.rd, p.foot_r, pin.LOCAL_WORLD_ALIGNED).vector
    acc_f = pin.getFrameAcceleration(p.ff, p.fd, p.foot_f, pin.LOCAL_WORLD_ALIGNED).vector
    np.testing.assert_allclose(acc_r, acc_f, atol=1e-6 * np.abs(acc_r).max())


@pytest.mark.parametrize("name", ROBOTS)
def test_impulse_response_eq_5_11_agrees_with_the_free_flyer_contact_impulse(name: str) -> None:
    robot = load_rerooted(name)  # the sidecar's locked joints, four active joints
    p = Pair(name, locked=robot.locked)
    rng = np.random.default_rng(4)
    q = p.random_q(rng)
    # the Robot's coordinates are the reduced re-rooted model's
    assert robot.coordinate_names == [str(n) for n in p.rr.names[1:]]
    v_minus = rng.uniform(-0.5, 0.5, robot.nv)
    va_des = rng.uniform(-2.0, 2.0, robot.na)
    part = partition(robot.mass_matrix(q), robot.passive_idx, robot.active_idx)
    v_plus = jump_from_active_velocities(part, v_minus, va_des)
    tau_hat = impulse_vector(part, v_minus, v_plus)  # Eq. (5.13)

    qf = p.q_ff(q)
    Phi = p.phi(q)
    Mf = pin.crba(p.ff, p.fd, qf)
    Mf = np.triu(Mf) + np.triu(Mf, 1).T
    Jc = p.contact_jacobian(qf)
    n, na = p.ff.nv, robot.na
    # active joints in the free-flyer velocity
    act_f = [6 + p.rr_idx.index(i) for i in robot.active_idx]
    S = np.zeros((n, na))
    S[act_f, np.arange(na)] = 1.0
    sel = np.zeros((na, n))
    sel[np.arange(na), act_f] = 1.0
    # unknowns [v⁺ (n), τ̂ (na), λ (3)]
    K = np.block(
        [
            [Mf, -S, -Jc.T],
            [Jc, np.zeros((3, na)), np.zeros((3, 3))],
            [sel, np.zeros((na, na)), np.zeros((na, 3))],
        ]
    )
    vf_minus = Phi @ v_minus
    sol = np.linalg.solve(K, np.concatenate([Mf @ vf_minus, np.zeros(3), va_des]))
    vf_plus, tau_f = sol[:n], sol[n : n + na]
    np.testing.assert_allclose(Phi @ v_plus, vf_plus, atol=1e-7 * np.abs(vf_plus).max())
    np.testing.assert_allclose(tau_hat, tau_f, atol=1e-7 * np.abs(tau_f).max())


def test_reroot_errors_name_what_is_valid() -> None:
    text = (example_robot_data_dir() / EXAMPLE_ROBOT_DATA["g1_29dof_rev_1_0"]).read_text()
    with pytest.raises(RobotDescriptionError, match="not a link of the URDF; links are: .*pelvis"):
        reroot_urdf(text, "left_foot", [0.0, 0.0, 0.0])
    with pytest.raises(RobotNotFoundError, match="known: .*g1_29dof_rev_1_0, .*talos_reduced"):
        load_rerooted("talos")


@pytest.mark.parametrize("name", ROBOTS)
def test_rerooted_robot_stands_on_its_contact_point(name: str) -> None:
    robot = load_rerooted(name)
    q = robot.neutral()
    np.testing.assert_allclose(robot.contact_point(q), 0.0, atol=1e-12)
    assert robot.passive_names == ["alpha", "beta", "gamma"]
    assert robot.na == 4
    assert np.all(np.isfinite(robot.velocity_limit[robot.active_idx]))
    # standing upright in the URDF's zero pose: the CoM is above the foot, about a metre up
    com = robot.com(q)
    assert 0.5 < com[2] < 1.2
    assert abs(com[0]) < 0.2 and abs(com[1]) < 0.2


@pytest.mark.parametrize("name", ROBOTS)
def test_rerooted_urdf_keeps_every_visual_and_its_meshes_resolve(name: str) -> None:
    from impctl.robot._urdf_visuals import read_visuals
    from impctl.robot.loading import rerooted_urdf_path

    src = example_robot_data_dir() / EXAMPLE_ROBOT_DATA[name]
    path = rerooted_urdf_path(name)
    assert path.stat().st_size < 1_000_000
    new = read_visuals(path.read_text(), path)  # raises if a mesh does not resolve
    old = read_visuals(src.read_text(), src)
    assert len(new) == len(old) > 0
    assert all(v.mesh is None or v.mesh.is_file() for v in new)


def test_visuals_sit_where_they_sat_on_the_floating_base(full_pair: Pair) -> None:
    """World pose of every visual (link placement × visual origin) is the same in both models."""
    from impctl.robot._urdf_visuals import read_visuals

    p = full_pair
    name = next(
        n
        for n in ROBOTS
        if (example_robot_data_dir() / EXAMPLE_ROBOT_DATA[n]).read_text().find(f'"{p.foot}"') >= 0
    )
    src = example_robot_data_dir() / EXAMPLE_ROBOT_DATA[name]
    text = src.read_text()
    new = read_visuals(reroot_urdf(text, p.foot, p.offset), src)
    old = read_visuals(text, src)
    q = p.random_q(np.random.default_rng(5))
    qf = p.q_ff(q)
    pin.framesForwardKinematics(p.rr, p.rd, q)
    pin.framesForwardKinematics(p.ff, p.fd, qf)
    for vn, vo in zip(new, old):
        assert vn.link == vo.link
        Xn = p.rd.oMf[p.rr.getFrameId(vn.link)].homogeneous @ vn.origin
        Xo = p.fd.oMf[p.ff.getFrameId(vo.link)].homogeneous @ vo.origin
        np.testing.assert_allclose(Xn, Xo, atol=1e-9)
