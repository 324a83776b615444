"""Pinocchio on the Chapter 7 URDFs equals the seed's closed forms (Appendices B and C).

Appendix C is tested in its corrected form (typesetting errors of the seed): M(3,3) = I3 + d3² m3,
M(4,4) = I4 + d4² m4 + l4² m5, N(2,5) = d5 l2 m5 sin(θ2 − θ5) θ̇5 and
G(2) = −g [d2 m2 + l2 (m3 + m4 + m5)] sin θ2. Each erratum has its own test: the printed entry
disagrees with Pinocchio, the corrected one agrees.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from impctl.robot import load_robot

G_ACC = 9.81
N_STATES = 60
RTOL = 1e-9

# Table 7.2 (similar legs) and Table 7.3, 1st-step labelling (dissimilar legs): (l, d, m, I).
TABLE_7_2 = [
    (0.6, 0.3, 2.0, 0.06),
    (0.4, 0.2, 2.0, 0.027),
    (0.6, 0.3, 4.0, 0.12),
    (0.4, 0.2, 2.0, 0.027),
    (0.6, 0.3, 2.0, 0.06),
]
TABLE_7_3 = [
    (0.6, 0.3, 2.0, 0.06),
    (0.4, 0.2, 2.0, 0.027),
    (0.6, 0.3, 4.0, 0.12),
    (0.6, 0.3, 2.0, 0.06),
    (0.4, 0.2, 2.0, 0.027),
]
BIPEDS = {"biped5": TABLE_7_2, "biped5_dissimilar": TABLE_7_3}


def appendix_c(th, thd, table, printed=frozenset()):
    """M, N q̇, G of Appendix C; ``printed`` selects entries to take as printed (errata)."""
    l = [0.0] + [r[0] for r in table]
    d = [0.0] + [r[1] for r in table]
    m = [0.0] + [r[2] for r in table]
    inertia = [0.0] + [r[3] for r in table]
    t = [0.0] + list(th)
    td = [0.0] + list(thd)
    c = lambda i, j: math.cos(t[i] - t[j])  # noqa: E731
    s = lambda i, j: math.sin(t[i] - t[j])  # noqa: E731
    k12 = l[1] * (d[2] * m[2] + l[2] * (m[3] + m[4] + m[5]))
    k14 = l[1] * (d[4] * m[4] + l[4] * m[5])
    k24 = l[2] * (d[4] * m[4] + l[4] * m[5])
    M = np.zeros((6, 6))
    M[1, 1] = inertia[1] + d[1] ** 2 * m[1] + l[1] ** 2 * (m[2] + m[3] + m[4] + m[5])
    M[1, 2] = k12 * c(1, 2)
    M[1, 3] = d[3] * l[1] * m[3] * c(1, 3)
    M[1, 4] = k14 * c(1, 4)
    M[1, 5] = d[5] * l[1] * m[5] * c(1, 5)
    M[2, 2] = inertia[2] + d[2] ** 2 * m[2] + l[2] ** 2 * (m[3] + m[4] + m[5])
    M[2, 3] = d[3] * l[2] * m[3] * c(2, 3)
    M[2, 4] = k24 * c(2, 4)
    M[2, 5] = d[5] * l[2] * m[5] * c(2, 5)
    if "M33" in printed:
        M[3, 3] = inertia[3] * d[3] ** 2 * m[3]  # printed: "I3 d3^2 m3"
    else:
        M[3, 3] = inertia[3] + d[3] ** 2 * m[3]
    if "M44" in printed:
        M[4, 4] = (
            inertia[4] + d[4] ** 2 * m[4] * l[4] ** 2 * m[5]
        )  # printed: "I4 + d4^2 m4 l4^2 m5"
    else:
        M[4, 4] = inertia[4] + d[4] ** 2 * m[4] + l[4] ** 2 * m[5]
    M[4, 5] = d[5] * l[4] * m[5] * c(4, 5)
    M[5, 5] = inertia[5] + d[5] ** 2 * m[5]
    M = np.triu(M) + np.triu(M, 1).T
    N = np.zeros((6, 6))
    N[1, 2] = k12 * s(1, 2) * td[2]
    N[1, 3] = d[3] * l[1] * m[3] * s(1, 3) * td[3]
    N[1, 4] = k14 * s(1, 4) * td[4]
    N[1, 5] = d[5] * l[1] * m[5] * s(1, 5) * td[5]
    N[2, 1] = -k12 * s(1, 2) * td[1]
    N[2, 3] = d[3] * l[2] * m[3] * s(2, 3) * td[3]
    N[2, 4] = k24 * s(2, 4) * td[4]
    if "N25" in printed:
        N[2, 5] = d[5] * l[1] * m[5] * s(1, 5) * td[5]  # printed: "d5 l1 m5 sin(θ1 − θ5) θ̇5"
    else:
        N[2, 5] = d[5] * l[2] * m[5] * s(2, 5) * td[5]
    N[3, 1] = -d[3] * l[1] * m[3] * s(1, 3) * td[1]
    N[3, 2] = -d[3] * l[2] * m[3] * s(2, 3) * td[2]
    N[4, 1] = -k14 * s(1, 4) * td[1]
    N[4, 2] = -k24 * s(2, 4) * td[2]
    N[4, 5] = d[5] * l[4] * m[5] * s(4, 5) * td[5]
    N[5, 1] = -d[5] * l[1] * m[5] * s(1, 5) * td[1]
    N[5, 2] = -d[5] * l[2] * m[5] * s(2, 5) * td[2]
    N[5, 4] = -d[5] * l[4] * m[5] * s(4, 5) * td[4]
    G = np.zeros(6)
    G[1] = -G_ACC * (d[1] * m[1] + l[1] * (m[2] + m[3] + m[4] + m[5])) * math.sin(t[1])
    g2 = (d[2] * m[2] + l[2] * (m[3] + m[4] + m[5])) * math.sin(t[2])
    # printed G(2) is garbled ("N[d2 m2 + l2(m3+m4+m5)] sin θ2"): the literal reading drops -g
    G[2] = g2 if "G2" in printed else -G_ACC * g2
    G[3] = -G_ACC * d[3] * m[3] * math.sin(t[3])
    G[4] = -G_ACC * (d[4] * m[4] + l[4] * m[5]) * math.sin(t[4])
    G[5] = -G_ACC * d[5] * m[5] * math.sin(t[5])
    return M[1:, 1:], (N @ np.array(td))[1:], G[1:]


def _relerr(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def _states(n, nv, seed):
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-math.pi, math.pi, nv), rng.uniform(-5.0, 5.0, nv)) for _ in range(n)]


def _pinocchio_seed(robot, q, v):
    """Pinocchio's M, N v and G in the seed's coordinates, at the seed state of (q, v)."""
    qs, vs = robot.to_seed(q, v)
    M = robot.mass_matrix_seed(q)
    G = robot.gravity_seed(q)
    Nv = robot.bias_seed(q, v) - G
    return qs, vs, M, Nv, G


@pytest.mark.parametrize("name", sorted(BIPEDS))
def test_appendix_c_corrected_matches_pinocchio(name):
    robot = load_robot(name)
    worst = 0.0
    for q, v in _states(N_STATES, 5, seed=7):
        qs, vs, M, Nv, G = _pinocchio_seed(robot, q, v)
        Mc, Nvc, Gc = appendix_c(qs, vs, BIPEDS[name])
        worst = max(worst, _relerr(M, Mc), _relerr(Nv, Nvc), _relerr(G, Gc))
    assert worst <= RTOL, f"{name}: worst relative error {worst:.3e}"


@pytest.mark.parametrize("entry", ["M33", "M44", "N25", "G2"])
@pytest.mark.parametrize("name", sorted(BIPEDS))
def test_each_appendix_c_erratum(name, entry):
    """The printed entry disagrees with Pinocchio at every state; the corrected one agrees."""
    robot = load_robot(name)
    part, idx = {"M33": (0, (2, 2)), "M44": (0, (3, 3)), "N25": (1, (1,)), "G2": (2, (1,))}[entry]
    disagree = 0
    for q, v in _states(N_STATES, 5, seed=11):
        qs, vs, *pino = _pinocchio_seed(robot, q, v)
        corrected = appendix_c(qs, vs, BIPEDS[name])[part]
        printed = appendix_c(qs, vs, BIPEDS[name], printed={entry})[part]
        assert _relerr(pino[part], corrected) <= RTOL
        scale = float(np.max(np.abs(pino[part])))
        disagree += abs(printed[idx] - pino[part][idx]) > 1e-3 * scale
    # the printed entry is wrong at (nearly) every random state: it can only coincide where the
    # two expressions happen to cross (e.g. sin θ2 ≈ 0 for G(2))
    assert disagree >= 0.9 * N_STATES, f"printed {entry} disagrees at only {disagree} states"


# --------------------------------------------------------------------------- Appendix B (SWB)
def appendix_b(q, qd):
    """M, N q̇, G of Appendix B with the parameters of Table 7.1."""
    R, lt = 0.635, 0.457
    mst = msw = 2.640
    ist = isw = 0.111
    dst = dsw = 0.320
    mt, it, dt = 11.87, 0.198, 0.307
    th, ph, ps = q
    thd, phd, psd = qd
    M = np.zeros((3, 3))
    M[0, 0] = (
        it
        + ist
        + isw
        + mt * (dt**2 + lt**2 + R**2 + 2 * R * (dt - lt) * math.cos(th + ph) - 2 * dt * lt)
        + mst * (dst**2 + 2 * R * (R + (dst - R) * math.cos(th) - dst))
        + msw * (dsw**2 + 2 * R * (R + (dsw - R) * math.cos(th + ps) - dsw))
    )
    M[0, 1] = M[1, 0] = it + mt * (dt - lt) * (dt - lt + R * math.cos(th + ph))
    M[0, 2] = M[2, 0] = isw + msw * (dsw - R) * (dsw - R + R * math.cos(th + ps))
    M[1, 1] = it + mt * (dt - lt) ** 2
    M[2, 2] = isw + msw * (dsw - R) ** 2
    N = np.zeros((3, 3))
    N[0, 0] = (
        mt * R * (lt - dt) * math.sin(th + ph) * (thd + phd)
        + mst * R * (R - dst) * math.sin(th) * thd
        + msw * R * (R - dsw) * math.sin(th + ps) * (thd + psd)
    )
    N[0, 1] = mt * R * (lt - dt) * math.sin(th + ph) * (thd + phd)
    N[0, 2] = msw * R * (R - dsw) * math.sin(th + ps) * (thd + psd)
    G = G_ACC * np.array(
        [
            mt * (lt - dt) * math.sin(th + ph)
            + mst * (R - dst) * math.sin(th)
            + msw * (R - dsw) * math.sin(th + ps),
            mt * (lt - dt) * math.sin(th + ph),
            msw * (R - dsw) * math.sin(th + ps),
        ]
    )
    return M, N @ np.array(qd), G


def test_appendix_b_matches_pinocchio_swb_ch7():
    robot = load_robot("swb_ch7")
    worst = 0.0
    for q, v in _states(N_STATES, 3, seed=3):
        qs, vs, M, Nv, G = _pinocchio_seed(robot, q, v)
        Mc, Nvc, Gc = appendix_b(qs, vs)
        worst = max(worst, _relerr(M, Mc), _relerr(Nv, Nvc), _relerr(G, Gc))
    assert worst <= RTOL, f"swb_ch7: worst relative error {worst:.3e}"


def test_seed_map_of_biped5_is_absolute_angles():
    """The sidecar's affine map gives the seed's absolute link angles (Fig. 7.7, Appendix C)."""
    robot = load_robot("biped5")
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(-1.0, 1.0, 5)
        th, _ = robot.to_seed(q)
        # swing foot relative to the stance foot: sum of l_j (-sin θ_j, cos θ_j), j = 1, 2, 4, 5
        lengths = {0: 0.6, 1: 0.4, 3: 0.4, 4: 0.6}
        x = sum(-lj * math.sin(th[j]) for j, lj in lengths.items())
        z = sum(lj * math.cos(th[j]) for j, lj in lengths.items())
        foot = robot.frame_placement(q, "swing_foot").translation
        assert foot[0] == pytest.approx(x, abs=1e-12)
        assert foot[2] == pytest.approx(z, abs=1e-12)
