"""Pinocchio's M, N q̇ and G on the Chapter 4 URDFs equal the seed's closed forms.

Eqs. (4.16) Pendubot, (4.23) Acrobot, (4.27) Rolling Acrobot, (4.34) cart-pendulum on a slope
and (4.44) ball and beam, at 60 random states each, in the seed's coordinates (the sidecar's
``[seed] T`` map), relative error ≤ 1e-9. The rolling acrobot and the ball and beam go through
impctl's ``<mimic>`` projection (M = Jᵀ M_full J, h = Jᵀ h_full).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from impctl.robot import load_robot

G = 9.81  # [m/s²], Pinocchio's default gravity
N_STATES = 60
RTOL = 1e-9

Closed = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def _alphas(m1, l1, d1, I1, m2, d2, I2):  # noqa: N803 - the seed's symbols
    """Eq. (4.17)."""
    return (
        m1 * d1**2 + m2 * l1**2 + I1,
        m2 * d2**2 + I2,
        m2 * l1 * d2,
        m1 * d1 + m2 * l1,
        m2 * d2,
    )


def pendubot_closed(q: np.ndarray, qd: np.ndarray):
    """Eq. (4.16) with (4.17), (4.21); q = [θ2, θ1] (Eq. 4.15)."""
    a1, a2, a3, a4, a5 = _alphas(1.0, 2.0, 1.0, 0.333, 1.0, 1.0, 0.333)
    th2, th1 = q
    dth2, dth1 = qd
    C2, S2, C1, C12 = math.cos(th2), math.sin(th2), math.cos(th1), math.cos(th1 + th2)
    M = np.array([[a2, a2 + a3 * C2], [a2 + a3 * C2, a1 + a2 + 2 * a3 * C2]])
    N = a3 * S2 * np.array([[0.0, dth1], [-(dth1 + dth2), -dth2]])
    Gv = G * np.array([a5 * C12, a4 * C1 + a5 * C12])
    return M, N, Gv


def acrobot_closed(q: np.ndarray, qd: np.ndarray):
    """Eq. (4.23) with (4.17), (4.25); q = [θ1, θ2] (Eq. 4.22)."""
    a1, a2, a3, a4, a5 = _alphas(1.0, 1.0, 0.5, 0.083, 1.0, 1.0, 0.333)
    th1, th2 = q
    dth1, dth2 = qd
    C2, S2, C1, C12 = math.cos(th2), math.sin(th2), math.cos(th1), math.cos(th1 + th2)
    M = np.array([[a1 + a2 + 2 * a3 * C2, a2 + a3 * C2], [a2 + a3 * C2, a2]])
    N = a3 * S2 * np.array([[-dth2, -(dth1 + dth2)], [dth1, 0.0]])
    Gv = G * np.array([a4 * C1 + a5 * C12, a5 * C12])
    return M, N, Gv


def rolling_acrobot_closed(q: np.ndarray, qd: np.ndarray):
    """Eq. (4.27) with (4.28), (4.30) (d2 = .05 as printed); q = [θ1, θ2] (Eq. 4.26)."""
    m1, l1, d1, I1 = 1.0, 1.0, 0.5, 0.083
    m2, l2, d2, I2 = 2.0, 1.0, 0.05, 0.167
    g1 = I1 + m1 * d1**2 - 2 * m1 * l1 * d1 + (2 * m1 + m2) * l1**2
    g2 = I2 + m2 * (l2 - d2) ** 2
    g3 = m1 * l1 * (l1 - d1)
    g4 = m2 * l1 * (l2 - d2)
    g5 = m1 * (l1 - d1)
    g6 = m2 * (l2 - d2)
    th1, th2 = q
    dth1, dth2 = qd
    C1, S1 = math.cos(th1), math.sin(th1)
    C12, S12 = math.cos(th1 + th2), math.sin(th1 + th2)
    M = np.array([[g1 + g2 - 2 * g3 * C1 - 2 * g4 * C12, g2 - g4 * C12], [g2 - g4 * C12, g2]])
    N = np.array(
        [
            [(g3 * S1 + g4 * S12) * dth1 + 2 * g4 * S12 * dth2, g4 * S12 * dth2],
            [0.0, 0.0],
        ]
    )
    Gv = G * np.array([g5 * S1 + g6 * S12, g6 * S12])
    return M, N, Gv


def cart_slope_closed(q: np.ndarray, qd: np.ndarray):
    """Eq. (4.34) with (4.35), (4.41); q = [φ, s] (Eq. 4.33)."""
    m, Mc, ell, psi = 0.14, 0.44, 0.215, math.pi / 9
    gam, alp, bet = Mc + m, m * ell**2, m * ell
    phi, _s = q
    dphi, _ds = qd
    c, s_ = math.cos(phi - psi), math.sin(phi - psi)
    M = np.array([[alp, bet * c], [bet * c, gam]])
    N = np.array([[0.0, 0.0], [-bet * s_ * dphi, 0.0]])
    Gv = G * np.array([-bet * math.sin(phi), -gam * math.sin(psi)])
    return M, N, Gv


def ball_beam_closed(q: np.ndarray, qd: np.ndarray):
    """Eq. (4.44) with (4.48), (4.52): M = 1, J = L² = 1, J_b = 0; q = [r, θ] (Eq. 4.43)."""
    Mb, J, Jb, R = 1.0, 1.0, 0.0, 0.05
    r, th = q
    _dr, dth = qd
    M = np.array([[Jb / R**2 + Mb, 0.0], [0.0, Mb * r**2 + J + Jb]])
    N = np.array([[0.0, -Mb * r * dth], [2 * Mb * r * dth, 0.0]])
    Gv = G * np.array([Mb * math.sin(th), Mb * r * math.cos(th)])
    return M, N, Gv


CASES: dict[str, tuple[Closed, float]] = {
    # robot: (closed form, position span of the random states in the seed's coordinates)
    "pendubot": (pendubot_closed, math.pi),
    "acrobot_roa": (acrobot_closed, math.pi),
    "rolling_acrobot": (rolling_acrobot_closed, math.pi),
    "cart_pendulum_slope": (cart_slope_closed, math.pi),
    "ball_beam": (ball_beam_closed, 1.0),
}


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


@pytest.mark.parametrize("name", sorted(CASES))
def test_mass_bias_gravity_match_closed_form(name: str) -> None:
    """M(q), N(q, q̇) q̇ and G(q) agree with the seed at 60 random states (rel. error ≤ 1e-9)."""
    closed, span = CASES[name]
    robot = load_robot(name)
    rng = np.random.default_rng(4_16 + len(name))
    worst = {"M": 0.0, "Nqd": 0.0, "G": 0.0}
    for _ in range(N_STATES):
        q_seed = rng.uniform(-span, span, 2)
        v_seed = rng.uniform(-3.0, 3.0, 2)
        q, v = robot.from_seed(q_seed, v_seed)
        M_ref, N_ref, G_ref = closed(q_seed, v_seed)
        M = robot.mass_matrix_seed(q)
        Gv = robot.gravity_seed(q)
        Nqd = robot.bias_seed(q, v) - Gv
        worst["M"] = max(worst["M"], _rel(M, M_ref))
        worst["G"] = max(worst["G"], _rel(Gv, G_ref))
        worst["Nqd"] = max(worst["Nqd"], _rel(Nqd, N_ref @ v_seed))
    assert max(worst.values()) <= RTOL, f"{name}: worst relative errors {worst}"


def test_coordinate_maps_are_the_seed_orderings() -> None:
    """Pendubot q = [θ2, θ1], cart q = [φ, s], ball and beam q = [r, θ]; the others identity."""
    expect = {
        "pendubot": (["theta2", "theta1"], [0.2, 0.1]),
        "cart_pendulum_slope": (["phi", "s"], [0.2, 0.1]),
        "ball_beam": (["r", "theta"], [0.2, 0.1]),
        "acrobot_roa": (["theta1", "theta2"], [0.1, 0.2]),
        "rolling_acrobot": (["theta1", "theta2"], [0.1, 0.2]),
    }
    for name, (coords, q_seed_ref) in expect.items():
        robot = load_robot(name)
        assert robot.seed_coordinates == coords
        q_seed, _ = robot.to_seed(np.array([0.1, 0.2]))
        assert np.allclose(q_seed, q_seed_ref), name


def test_rolling_acrobot_mimic_projection() -> None:
    """The rolling joint is not a coordinate; the elbow moves by −R θ1 (R = l1 = 1 m)."""
    robot = load_robot("rolling_acrobot")
    assert robot.coordinate_names == ["foot", "elbow"]
    assert robot.nv == 2 and robot.model.nv == 3
    q = np.array([0.7, 2.0])
    hub = robot.frame_placement(q, "hub").translation
    assert hub[0] == pytest.approx(-1.0 * 0.7, abs=1e-12)
    assert hub[2] == pytest.approx(1.0, abs=1e-12)
    # the contact point (foot arc at radius l1 straight below the hub) has zero velocity:
    # d/dt x_hub = -R θ̇1 and the arc point below the hub moves by +R θ̇1 relative to it.
    J = robot.J_mimic
    assert J.shape == (3, 2) and J[0, 0] == pytest.approx(-1.0)


def test_ball_beam_rolling_projection_with_ball_inertia(tmp_urdf) -> None:
    """With J_b > 0 the mimic projection gives the exact rolling-ball M.

    M_11 = M + J_b/R² and M_22 = M r² + J + J_b as in Eq. (4.44), plus the coupling
    M_12 = −J_b/R, which Eq. (4.44) neglects (it is exact only for J_b = 0, Eq. 4.48).
    """
    from impctl._paths import urdf_dir

    text = (urdf_dir() / "ball_beam.urdf").read_text(encoding="utf-8")
    R, Mb, J = 0.05, 1.0, 1.0
    Jb = 0.4 * Mb * R**2  # solid sphere
    text = text.replace(
        'ixx="1e-13" ixy="0" ixz="0" iyy="1e-13" iyz="0" izz="1e-13"',
        f'ixx="{Jb}" ixy="0" ixz="0" iyy="{Jb}" iyz="0" izz="{Jb}"',
    )
    side = (urdf_dir() / "ball_beam.toml").read_text(encoding="utf-8")
    robot = load_robot(tmp_urdf(text, side, name="ball_beam_jb"))
    rng = np.random.default_rng(444)
    for _ in range(N_STATES):
        r, th, dr, dth = rng.uniform(-1, 1, 4)
        q, v = robot.from_seed([r, th], [dr, dth])
        M = robot.mass_matrix_seed(q)
        M_ref = np.array([[Mb + Jb / R**2, -Jb / R], [-Jb / R, Mb * r**2 + J + Jb]])
        assert _rel(M, M_ref) <= RTOL
        # kinetic energy of the ball: ½ M v_c² + ½ J_b ω², ω = θ̇ − ṙ/R (rolling, absolute)
        T_ref = 0.5 * Mb * (dr**2 + (r * dth) ** 2) + 0.5 * Jb * (dth - dr / R) ** 2
        T_ref += 0.5 * J * dth**2
        assert robot.kinetic_energy(q, v) == pytest.approx(T_ref, rel=1e-9)
