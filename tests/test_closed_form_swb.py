"""Pinocchio on urdf/swb_ch6*.urdf equals the closed form of Appendix B (Synthetic-Wheel Biped).

The closed form below is typed from Appendix B of the seed with the parameters of Table 6.1;
it is independent of the URDF. Pinocchio's M, N q̇ (= h − G) and G, projected through the
rolling ``<mimic>`` joint and mapped to the seed's coordinates by the sidecar's ``[seed] T, c``,
must agree at 60 random states to a relative error ≤ 1e-9.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from impctl.robot import load_robot

G_ACC = 9.81  # Pinocchio's default gravity [m/s²]
R = 0.635  # foot radius = leg length [m] (Table 6.1)
L_T = 0.457  # torso length [m] (Table 6.1)
TORSO = {"m": 11.87, "I": 0.198, "d": 0.307}  # Table 6.1
INNER = {"m": 1.64, "I": 0.094, "d": 0.285}  # Table 6.1
OUTER = {"m": 3.64, "I": 0.128, "d": 0.355}  # Table 6.1


def appendix_b(q, qd, st, sw):
    """M, N q̇ and G of Appendix B for stance-leg parameters ``st`` and swing ``sw``."""
    th, ph, ps = q
    thd, phd, psd = qd
    mt, It, dt = TORSO["m"], TORSO["I"], TORSO["d"]
    mst, Ist, dst = st["m"], st["I"], st["d"]
    msw, Isw, dsw = sw["m"], sw["I"], sw["d"]
    lt = L_T
    c_tp, s_tp = math.cos(th + ph), math.sin(th + ph)
    c_ts, s_ts = math.cos(th + ps), math.sin(th + ps)
    M = np.zeros((3, 3))
    M[0, 0] = (
        It
        + Ist
        + Isw
        + mt * (dt**2 + lt**2 + R**2 + 2 * R * (dt - lt) * c_tp - 2 * dt * lt)
        + mst * (dst**2 + 2 * R * (R + (dst - R) * math.cos(th) - dst))
        + msw * (dsw**2 + 2 * R * (R + (dsw - R) * c_ts - dsw))
    )
    M[0, 1] = It + mt * (dt - lt) * (dt - lt + R * c_tp)
    M[0, 2] = Isw + msw * (dsw - R) * (dsw - R + R * c_ts)
    M[1, 1] = It + mt * (dt - lt) ** 2
    M[1, 2] = 0.0
    M[2, 2] = Isw + msw * (dsw - R) ** 2
    M = np.triu(M) + np.triu(M, 1).T
    N = np.zeros((3, 3))
    N[0, 0] = (
        mt * R * (lt - dt) * s_tp * (thd + phd)
        + mst * R * (R - dst) * math.sin(th) * thd
        + msw * R * (R - dsw) * s_ts * (thd + psd)
    )
    N[0, 1] = mt * R * (lt - dt) * s_tp * (thd + phd)
    N[0, 2] = msw * R * (R - dsw) * s_ts * (thd + psd)
    G = np.array(
        [
            (mt * (lt - dt) * s_tp + mst * (R - dst) * math.sin(th) + msw * (R - dsw) * s_ts)
            * G_ACC,
            mt * (lt - dt) * s_tp * G_ACC,
            msw * (R - dsw) * s_ts * G_ACC,
        ]
    )
    return M, N @ np.asarray(qd), G


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


@pytest.mark.parametrize(
    ("name", "stance", "swing"),
    [("swb_ch6", INNER, OUTER), ("swb_ch6_swapped", OUTER, INNER)],
)
def test_pinocchio_equals_appendix_b(name, stance, swing):
    robot = load_robot(name)
    rng = np.random.default_rng(6)
    worst = 0.0
    for _ in range(60):
        q_seed = np.array(
            [rng.uniform(-0.5, 0.5), rng.uniform(np.pi - 1, np.pi + 1), rng.uniform(-1.0, 1.0)]
        )
        v_seed = rng.normal(0.0, 2.0, 3)
        q, v = robot.from_seed(q_seed, v_seed)
        M_cf, Nqd_cf, G_cf = appendix_b(q_seed, v_seed, stance, swing)
        M = robot.mass_matrix_seed(q)
        G = robot.gravity_seed(q)
        Nqd = robot.bias_seed(q, v) - G
        for got, want in ((M, M_cf), (Nqd, Nqd_cf), (G, G_cf)):
            err = _rel(got, want)
            worst = max(worst, err)
            assert err <= 1e-9, (name, q_seed, v_seed, got, want)
    assert worst <= 1e-9


def test_rolling_projection_hip_moves_minus_r_theta():
    """The mimic projection: hip x = −R θ, contact point directly below the hip (Sec. 6.2.1)."""
    robot = load_robot("swb_ch6")
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = np.array([rng.uniform(-0.3, 0.3), rng.uniform(2.5, 3.8), rng.uniform(-0.5, 0.5)])
        hip = robot.frame_placement(q, "hip").translation
        contact = robot.contact_point(q)
        assert hip[0] == pytest.approx(-R * q[0], abs=1e-12)
        assert hip[2] == pytest.approx(R, abs=1e-12)
        assert contact[0] == pytest.approx(hip[0], abs=1e-12)
        assert contact[2] == pytest.approx(0.0, abs=1e-12)


def test_swapped_file_swaps_only_the_legs():
    """Table 6.1: the pair of URDFs differ exactly by the inner/outer leg parameters."""
    a, b = load_robot("swb_ch6"), load_robot("swb_ch6_swapped")
    assert a.total_mass == pytest.approx(b.total_mass, abs=1e-12)
    assert a.sidecar.tables["gait"]["interchange_robot"] == "swb_ch6_swapped"
    assert b.sidecar.tables["gait"]["interchange_robot"] == "swb_ch6"
    q = np.array([0.0, np.pi, 0.0])
    assert a.potential_energy(q) == pytest.approx(0.0, abs=1e-12)
    assert b.potential_energy(q) == pytest.approx(0.0, abs=1e-12)
