import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from impctl.errors import SystemDescriptionError
from impctl.iot import (
    de_input_matrix,
    discrete_equivalent,
    discrete_equivalent_tf,
    switching_gain,
    transfer_function,
)

# Eq. (8.9) as printed, Eq. (8.10)
A = np.array([[-1.0, 0, 0], [1, -5, -2.45], [0, 2.45, 0]])
B = np.array([[1.0], [0], [0]])
C = np.array([[1.0, -6, -3.27]])
M, DELTA, P = 2.0, 0.8, 0.2


def eq_8_7(a, b, delta, p):
    e = sla.expm(a * delta)
    return np.linalg.solve(e - np.eye(len(a)), (e - sla.expm(a * (1 - p) * delta)) @ b)


def test_b_bar_example_8_2_1_matches_eq_8_7_and_eq_8_11():
    b_bar = de_input_matrix(A, B, DELTA, P)
    np.testing.assert_allclose(b_bar, eq_8_7(A, B, DELTA, P), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(b_bar.ravel(), [0.14, 0.028, 0.015], atol=2.5e-3)


def test_de_zero_example_8_2_1_moves_rhp_zero_to_lhp():
    de = discrete_equivalent_tf([1, -1, -2], [1, 6, 11, 6], DELTA, P)
    moved = [z for z in de.zeros if abs(z + 1) > 1e-6]
    assert len(moved) == 1
    assert moved[0].real == pytest.approx(-7.137, abs=1e-3)
    assert de.minimum_phase
    # the plant itself is NMP (zero at +2)
    assert np.max(np.roots([1, -1, -2]).real) == pytest.approx(2.0)


def _segments(periods, delta, p):
    out = []
    for j in range(periods):
        out.append((j * delta, (j + p) * delta, 1.0))
        out.append(((j + p) * delta, (j + 1) * delta, 0.0))
    return out


def test_fig_8_2_state_match_against_solve_ivp():
    """Independent simulation (solve_ivp, tight tolerance) of both systems of Fig. 8.2."""
    b_bar = de_input_matrix(A, B, DELTA, P)
    periods = 6
    x_sw = np.zeros(3)
    x_de = np.zeros(3)
    errs, between = [], []
    for lo, hi, on in _segments(periods, DELTA, P):
        s1 = solve_ivp(
            lambda t, x, on=on: A @ x + B.ravel() * M * on,
            (lo, hi),
            x_sw,
            method="DOP853",
            rtol=1e-13,
            atol=1e-15,
        )
        s2 = solve_ivp(
            lambda t, x: A @ x + b_bar.ravel() * M,
            (lo, hi),
            x_de,
            method="DOP853",
            rtol=1e-13,
            atol=1e-15,
        )
        x_sw, x_de = s1.y[:, -1], s2.y[:, -1]
        (errs if on == 0.0 else between).append(np.linalg.norm(x_sw - x_de))
    assert max(errs) < 1e-9
    assert max(between) > 1e-3  # they do differ inside the period


def test_diagonal_system_gives_h_of_eq_8_17():
    lam = np.array([-0.5, -2.0, -7.0])
    b_bar = de_input_matrix(np.diag(lam), np.ones(3), 0.9, 0.35)
    np.testing.assert_allclose(b_bar.ravel(), switching_gain(lam, 0.9, 0.35).real, rtol=1e-12)
    h = switching_gain(lam, 0.9, 0.35).real
    assert np.all((h > 0) & (h < 1))


def test_pole_at_origin_has_gain_p():
    # integrator: the DE input is the average p*M over a period (Eq. (8.17) limit)
    b_bar = de_input_matrix([[0.0]], [[1.0]], 0.7, 0.3)
    assert b_bar[0, 0] == pytest.approx(0.3, rel=1e-12)
    assert switching_gain(0.0, 0.7, 0.3).real == pytest.approx(0.3)
    assert switching_gain(1e-10, 0.7, 0.3).real == pytest.approx(0.3, rel=1e-8)


def test_resonant_delta_is_rejected():
    w = 2 * np.pi  # eigenvalues ±2πi, δ = 1 → e^{Aδ} = I
    with pytest.raises(SystemDescriptionError, match="resonant"):
        de_input_matrix([[0, w], [-w, 0]], [[0], [1]], 1.0, 0.5)


def test_de_transfer_function_is_realisation_independent():
    rng = np.random.default_rng(3)
    de1 = discrete_equivalent(A, B, C, DELTA, P)
    t = rng.normal(size=(3, 3)) + 3 * np.eye(3)
    de2 = discrete_equivalent(t @ A @ np.linalg.inv(t), t @ B, C @ np.linalg.inv(t), DELTA, P)
    np.testing.assert_allclose(de1.num, de2.num, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(de1.den, de2.den, rtol=1e-9)


stable_poles = st.lists(st.floats(-8.0, -0.2), min_size=2, max_size=4, unique=True)


@settings(max_examples=30, deadline=None)
@given(poles=stable_poles, z=st.floats(0.3, 5.0), delta=st.floats(0.05, 2.0))
def test_p_to_one_recovers_the_continuous_system(poles, z, delta):
    den = np.poly(poles)
    num = [1.0, -z]
    de = discrete_equivalent_tf(num, den, delta, 1.0 - 1e-9)
    padded = np.concatenate([np.zeros(len(poles) - 2), num])
    got = np.concatenate([np.zeros(len(poles) - de.num.size), de.num])
    np.testing.assert_allclose(got, padded, atol=1e-6)


@settings(max_examples=30, deadline=None)
@given(poles=stable_poles, z=st.floats(0.3, 5.0), p=st.floats(0.05, 0.95))
def test_delta_to_zero_gives_the_averaged_continuous_system(poles, z, p):
    den = np.poly(poles)
    de = discrete_equivalent_tf([1.0, -z], den, 1e-6, p)
    # B̄ → pB: same zeros as the plant, gain scaled by p
    got = np.concatenate([np.zeros(len(poles) - de.num.size), de.num])
    want = np.concatenate([np.zeros(len(poles) - 2), [p, -p * z]])
    np.testing.assert_allclose(got, want, atol=1e-4)
    assert not de.minimum_phase


def test_transfer_function_trims_roundoff_leading_coefficients():
    num, den = transfer_function(np.diag([-1.0, -2.0]), [[1.0], [1.0]], [[1.0, -1.0]])
    np.testing.assert_allclose(num, [1.0])  # 1/(s+1) - 1/(s+2) = 1/((s+1)(s+2))
    np.testing.assert_allclose(den, [1, 3, 2])
