import numpy as np
import pytest

from impctl.iot import compare_zoh_de, euler_frobenius_zeros, zoh_zeros
from impctl.iot._validate import tf_to_state_space


def test_euler_frobenius_zeros_closed_form():
    np.testing.assert_allclose(euler_frobenius_zeros(2), [-1.0])
    np.testing.assert_allclose(euler_frobenius_zeros(3).real, [-2 - np.sqrt(3), -2 + np.sqrt(3)])
    assert euler_frobenius_zeros(1).size == 0


@pytest.mark.parametrize("rho", [2, 3, 4])
def test_zoh_sampling_zeros_tend_to_limiting_zeros(rho):
    a, b, c = tf_to_state_space([1.0], np.poly([-1.0] * rho))
    z = zoh_zeros(a, b, c, 1e-3)
    np.testing.assert_allclose(z, euler_frobenius_zeros(rho), atol=1e-2)
    if rho >= 3:
        assert np.max(np.abs(z)) > 1.0  # Åström et al. [142]


def test_table_8_1_row_1_zoh_is_nmp_but_de_is_mp():
    a, b, c = tf_to_state_space(np.poly([5.0]), np.poly([-2, -2, -5, -5]))
    cmp = compare_zoh_de(a, b, c, 0.95, 0.15)
    assert cmp.de_minimum_phase and not cmp.zoh_minimum_phase
    d = cmp.as_dict()
    assert len(d["zoh_zeros"]) == 3 and len(d["limiting_zeros"]) == 2


def test_zoh_maps_continuous_zero_for_small_delta():
    a, b, c = tf_to_state_space([1.0, 2.0], np.poly([-1.0, -3.0]))
    z = zoh_zeros(a, b, c, 0.01)
    assert z[0].real == pytest.approx(np.exp(-2.0 * 0.01), abs=1e-4)
