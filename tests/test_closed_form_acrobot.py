"""Pinocchio's M, N q̇ and G on urdf/acrobot and urdf/pendubot_p2 against the seed's closed forms.

Acrobot: Eq. (3.3)-(3.4) with the parameters of Eq. (3.32); also h1, h2 of Eqs. (3.9)-(3.10)
and b(θ2) of Eq. (3.39) (with the q1q2 erratum). Pendubot P-2: Eq. (4.16)-(4.17), written in
the coordinates (θ2, θ1), with the parameters of Eq. (2.1).
"""

from __future__ import annotations

import numpy as np
import pytest

from impctl.robot import load_robot

G = 9.81
ACROBOT = dict(m1=1.0, l1=1.0, d1=0.5, I1=0.083, m2=1.0, l2=2.0, d2=1.0, I2=0.33)  # Eq. (3.32)
P2 = dict(
    m1=1.0367, l1=0.1508, d1=0.1206, I1=0.0031, m2=0.5549, l2=0.2667, d2=0.1135, I2=0.0035
)  # Eq. (2.1)


def qs(p):
    """Eq. (3.4) / (4.17)."""
    q1 = p["m1"] * p["d1"] ** 2 + p["m2"] * p["l1"] ** 2 + p["I1"]
    q2 = p["m2"] * p["d2"] ** 2 + p["I2"]
    q3 = p["m2"] * p["l1"] * p["d2"]
    q4 = p["m1"] * p["d1"] + p["m2"] * p["l1"]
    q5 = p["m2"] * p["d2"]
    return q1, q2, q3, q4, q5


def closed_form(p, th, dth):
    """M, N θ̇, G of Eq. (3.3) in the coordinates (θ1, θ2)."""
    q1, q2, q3, q4, q5 = qs(p)
    C1, C2, S2 = np.cos(th[0]), np.cos(th[1]), np.sin(th[1])
    C12 = np.cos(th[0] + th[1])
    M = np.array([[q1 + q2 + 2 * q3 * C2, q2 + q3 * C2], [q2 + q3 * C2, q2]])
    N = q3 * S2 * np.array([[-dth[1], -(dth[0] + dth[1])], [dth[0], 0.0]])
    Gv = G * np.array([q4 * C1 + q5 * C12, q5 * C12])
    return M, N @ dth, Gv


def closed_form_pendubot_416(p, th, dth):
    """M, N q̇, G of Eq. (4.16), coordinates q = (θ2, θ1), mapped back to (θ1, θ2)."""
    a1, a2, a3, a4, a5 = qs(p)
    C1, C2, S2 = np.cos(th[0]), np.cos(th[1]), np.sin(th[1])
    C12 = np.cos(th[0] + th[1])
    M = np.array([[a2, a2 + a3 * C2], [a2 + a3 * C2, a1 + a2 + 2 * a3 * C2]])
    N = a3 * S2 * np.array([[0.0, dth[0]], [-(dth[0] + dth[1]), -dth[1]]])
    Gv = G * np.array([a5 * C12, a4 * C1 + a5 * C12])
    qd = np.array([dth[1], dth[0]])
    P = np.array([[0, 1], [1, 0]])  # (θ2, θ1) -> (θ1, θ2)
    return P @ M @ P, P @ (N @ qd), P @ Gv


def rel(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(np.linalg.norm(b), 1e-12)


def states(n=60, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5.0, 5.0, 2)


@pytest.mark.parametrize(
    "name, params, form",
    [
        ("acrobot", ACROBOT, closed_form),
        ("pendubot_p2", P2, closed_form),
        ("pendubot_p2", P2, closed_form_pendubot_416),
    ],
)
def test_pinocchio_matches_closed_form(name, params, form):
    robot = load_robot(name)
    worst = 0.0
    for th, dth in states():
        q, v = robot.from_seed(th, dth)
        M, Nv, Gv = form(params, th, dth)
        Gp = robot.gravity_seed(q)
        Nvp = robot.bias_seed(q, v) - Gp
        worst = max(worst, rel(robot.mass_matrix_seed(q), M), rel(Gp, Gv), rel(Nvp, Nv))
    assert worst <= 1e-9, f"{name}: worst relative error {worst:.3e}"


def test_acrobot_h1_h2_eq_3_9_3_10():
    """θ̈ = [−(q2+q3C2)τ2 + h1, (q1+q2+2q3C2)τ2 + h2]/(q1q2 − q3²C2²), Eq. (3.8)."""
    robot = load_robot("acrobot")
    q1, q2, q3, q4, q5 = qs(ACROBOT)
    rng = np.random.default_rng(3)
    for th, dth in states(seed=1):
        C1, C2, S2 = np.cos(th[0]), np.cos(th[1]), np.sin(th[1])
        C12 = np.cos(th[0] + th[1])
        w = dth[0] + dth[1]
        h1 = (
            q2 * q3 * w**2 * S2
            + q3**2 * dth[0] ** 2 * S2 * C2
            + G * (q3 * q5 * C2 * C12 - q2 * q4 * C1)
        )
        h2 = (
            -(w**2) * (q2 * q3 + q3**2 * C2) * S2
            - (q1 + q3 * C2) * q3 * dth[0] ** 2 * S2
            - G * (q3 * q5 * C2 * C12 - (q2 + q3 * C2) * q4 * C1 + q1 * q5 * C12)
        )
        det = q1 * q2 - q3**2 * C2**2
        tau2 = rng.uniform(-20, 20)
        acc = np.array([-(q2 + q3 * C2) * tau2 + h1, (q1 + q2 + 2 * q3 * C2) * tau2 + h2]) / det
        q, v = robot.from_seed(th, dth)
        acc_p = robot.forward_dynamics(q, v, robot.S @ np.array([tau2]))
        assert rel(acc_p, acc) <= 1e-9


def test_eq_3_39_erratum_b_has_q1q2_in_denominator():
    """b(θ2) = ∂θ̈2/∂τ2 = (M⁻¹)₂₂: derived from Pinocchio, it equals (q1+q2+2q3C2)/(q1q2 − q3²C2²).

    The printed (q1+q2+2q3C2)/(q1q1 − q3²C2²) differs (q1 = 1.333 ≠ q2 = 1.33 for Eq. 3.32),
    so the check is sharp: the printed form misses by more than 1e-4 relative at every state.
    """
    from impctl.swingup.holding import active_acceleration_affine

    robot = load_robot("acrobot")
    q1, q2, q3, _, _ = qs(ACROBOT)
    for th, dth in states(seed=2):
        q, v = robot.from_seed(th, dth)
        _, b = active_acceleration_affine(robot, q, v)
        C2 = np.cos(th[1])
        b_q1q2 = (q1 + q2 + 2 * q3 * C2) / (q1 * q2 - q3**2 * C2**2)
        b_printed = (q1 + q2 + 2 * q3 * C2) / (q1 * q1 - q3**2 * C2**2)
        assert abs(b - b_q1q2) <= 1e-9 * abs(b_q1q2)
        assert abs(b - b_printed) > 1e-4 * abs(b_q1q2)
