import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from impctl.errors import SystemDescriptionError
from impctl.iot import (
    de_transfer_function_repeated,
    de_zero_polynomial,
    de_zero_polynomial_expanded,
    discrete_equivalent_tf,
    distinct_pole_residues,
    second_order_conditions,
    switching_gain,
)


@settings(max_examples=30, deadline=None)
@given(
    poles=st.lists(st.floats(-9.0, -0.1), min_size=2, max_size=5, unique=True),
    seed=st.integers(0, 10_000),
    delta=st.floats(0.1, 2.0),
    p=st.floats(0.05, 0.95),
)
def test_zero_polynomial_eqs_8_19_to_8_21_equal_direct_computation(poles, seed, delta, p):
    lam = np.asarray(poles)
    assume(np.min(np.abs(lam[:, None] - lam[None, :]) + np.eye(lam.size) * 9) > 0.2)
    rng = np.random.default_rng(seed)
    num = rng.normal(size=lam.size)
    den = np.poly(lam)
    pol, c = distinct_pole_residues(num, den)
    z1 = de_zero_polynomial(pol, c, delta, p)
    z2 = de_zero_polynomial_expanded(pol, c, delta, p)
    de = discrete_equivalent_tf(num, den, delta, p)
    direct = np.concatenate([np.zeros(lam.size - de.num.size), de.num])
    # The residue forms (8.19)-(8.21) sum terms of the size of the residues c_i, which grow as
    # poles come close (e.g. -7 and -7.25): their rounding error scales with max |c_i|, not with
    # the result.
    scale = max(np.max(np.abs(direct)), float(np.max(np.abs(c))))
    np.testing.assert_allclose(z1.real, direct, atol=1e-8 * scale)
    np.testing.assert_allclose(z2.real, direct, atol=1e-8 * scale)
    np.testing.assert_allclose(z1.imag, 0, atol=1e-8 * scale)


def test_distinct_pole_residues_rejects_repeated_poles():
    with pytest.raises(SystemDescriptionError, match="repeated"):
        distinct_pole_residues([1, -5], np.poly([-2, -2, -3]))


@settings(max_examples=50, deadline=None)
@given(
    l1=st.floats(-20, -0.01),
    gap=st.floats(0.01, 10),
    delta=st.floats(0.05, 3),
    p=st.floats(0.02, 0.98),
)
def test_lemma_8_3_1_h_is_increasing_on_negative_reals(l1, gap, delta, p):
    h1, h2 = switching_gain([l1, l1 - gap], delta, p).real
    assert h2 < h1
    assert 0 < h2 < 1 and 0 < h1 < 1


params = dict(
    l1=st.floats(-5, -0.1),
    gap=st.floats(0.1, 10),
    c1=st.floats(-10, 10),
    c2=st.floats(-10, 10),
    delta=st.floats(0.05, 3),
    p=st.floats(0.05, 0.95),
)


@settings(max_examples=200, deadline=None)
@given(**params)
def test_theorem_8_3_1_conditions_are_sufficient(l1, gap, c1, c2, delta, p):
    assume(abs(c1) > 1e-3 and abs(c2) > 1e-3 and abs(abs(c1) - abs(c2)) > 1e-6)
    cond = second_order_conditions(l1, l1 - gap, c1, c2, delta, p)
    if cond.sufficient:
        assert cond.de_minimum_phase
    # direct check of the DE zero agrees with the function's verdict
    num = [c1 + c2, -(c1 * (l1 - gap) + c2 * l1)]
    de = discrete_equivalent_tf(num, np.poly([l1, l1 - gap]), delta, p)
    assert de.minimum_phase == cond.de_minimum_phase


def test_theorem_8_3_1_each_condition_on_both_sides():
    l1, l2, d, p = -1.0, -3.0, 0.8, 0.5
    # (a) holds / fails by the sign of c1 c2
    assert second_order_conditions(l1, l2, 1.0, 2.0, d, p).a
    assert not second_order_conditions(l1, l2, 1.0, -2.0, d, p).a
    # (b) holds for |c1| >= |c2|, fails just beyond
    assert second_order_conditions(l1, l2, 2.0, -1.9, d, p).b
    assert not second_order_conditions(l1, l2, 1.9, -2.0, d, p).b
    # (c): c1 c2 < 0, |c1| <= |c2|; c1 b̄1 > 0 decides
    h1, h2 = switching_gain([l1, l2], d, p).real
    c2 = -1.0
    c1_edge = -c2 * h2 / h1  # b̄1 = 0 here; h2 < h1 so |c1_edge| < |c2|
    yes = second_order_conditions(l1, l2, c1_edge * 1.05, c2, d, p)
    no = second_order_conditions(l1, l2, c1_edge * 0.95, c2, d, p)
    assert yes.c and yes.de_minimum_phase
    assert not no.c and not no.sufficient
    assert not no.de_minimum_phase  # here the DE is indeed NMP


def test_conditions_a_b_imply_the_plant_is_already_minimum_phase():
    """Observation: under (a) or (b) the plant zero -b2/b1 is in the LHP (Thm 8.3.1 assumes RHP)."""
    rng = np.random.default_rng(0)
    for _ in range(500):
        l1 = -rng.uniform(0.1, 5)
        l2 = l1 - rng.uniform(0.1, 5)
        c1, c2 = rng.uniform(-5, 5, size=2)
        cond = second_order_conditions(l1, l2, c1, c2, 0.5, 0.5)
        if cond.a or (cond.b and abs(c1) > abs(c2)):
            b1, b2 = c1 + c2, -(c1 * l2 + c2 * l1)
            assert -b2 / b1 < 0


def test_second_order_conditions_validate_poles():
    with pytest.raises(SystemDescriptionError, match="lambda2 < lambda1 < 0"):
        second_order_conditions(-3.0, -1.0, 1, 1, 0.5, 0.5)


TABLE_8_1 = [
    ([5], [-2, -2, -5, -5], 0.95, 0.15, [-33.61, -6.72 - 1.84j, -6.72 + 1.84j]),
    ([-1, 5], [-2, -2, -2], 0.85, 0.3, [-5.86, -1.0]),
    ([3, 4], [-4, -4, -5, -10], 1.0, 0.1, [-13.49, -9.46 - 1.45j, -9.46 + 1.45j]),
    ([-1, 3 + 1j, 3 - 1j], [-3, -3, -5 + 1j, -5 - 1j], 0.5, 0.75, [-29.39, -0.59, -0.22]),
]


def _sorted(z):
    z = np.asarray(z, dtype=complex)
    return z[np.lexsort((z.imag, z.real))]


@pytest.mark.parametrize("zeros,poles,delta,p,printed", TABLE_8_1)
def test_table_8_1_de_zeros(zeros, poles, delta, p, printed):
    num, den = np.real(np.poly(zeros)), np.real(np.poly(poles))
    de = discrete_equivalent_tf(num, den, delta, p)
    np.testing.assert_allclose(de.zeros, _sorted(printed), atol=0.01)
    assert de.minimum_phase
    b_j, _ = de_transfer_function_repeated(num, den, delta, p)
    np.testing.assert_allclose(_sorted(np.roots(b_j)), de.zeros, atol=1e-6)


def test_table_8_1_row_3_erratum_pole_minus_10_not_plus_10():
    num = np.poly([3, 4])
    printed = _sorted([-13.49, -9.46 - 1.45j, -9.46 + 1.45j])
    minus = discrete_equivalent_tf(num, np.poly([-4, -4, -5, -10]), 1.0, 0.1).zeros
    plus = discrete_equivalent_tf(num, np.poly([-4, -4, -5, 10]), 1.0, 0.1).zeros
    assert np.max(np.abs(minus - printed)) < 0.01
    assert np.max(np.abs(plus - printed)) > 1.0


def test_repeated_formula_reduces_to_eq_8_18_for_simple_poles():
    num, den = [1.0, -2.0], np.poly([-1.0, -3.0, -4.0])
    b_j, a_j = de_transfer_function_repeated(num, den, 0.6, 0.4)
    de = discrete_equivalent_tf(num, den, 0.6, 0.4)
    np.testing.assert_allclose(b_j[-de.num.size :], de.num, rtol=1e-8)
    np.testing.assert_allclose(a_j, de.den, rtol=1e-10)
