import math

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from impctl.errors import SystemDescriptionError
from impctl.iot import (
    SaturatedExponential,
    ScaledArctan,
    design_iot,
    normal_form,
    normal_form_transform,
    simulate_iot,
    transfer_function,
)
from impctl.iot._validate import tf_to_state_space
from impctl.iot.stabilise import pole_placement_gain
from impctl.iot.tracking import chain_gain

STABLE = ([10.0, -10.0, 0.0], np.poly([-1, -1, -10]))  # Eq. (8.50)


@settings(max_examples=30, deadline=None)
@given(
    zeros=st.lists(st.floats(-6, -0.2), min_size=0, max_size=3),
    poles=st.lists(st.floats(-6, 3), min_size=4, max_size=4),
    beta=st.floats(0.2, 5) | st.floats(-5, -0.2),
)
def test_normal_form_realises_the_transfer_function(zeros, poles, beta):
    num = beta * np.poly(zeros) if zeros else np.array([beta])
    den = np.poly(poles)
    nf = normal_form(num, den)
    got_num, got_den = transfer_function(nf.A, nf.B, nf.C)
    np.testing.assert_allclose(got_den, den, atol=1e-8 * np.max(np.abs(den)))
    np.testing.assert_allclose(got_num, num, atol=1e-7 * max(1, np.max(np.abs(den))))
    assert nf.rho == 4 - len(zeros)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(nf.A0).real), np.sort(zeros), atol=1e-6)


def test_normal_form_transform_maps_realisations():
    a, b, c = tf_to_state_space([2.0, 3.0, 1.0], np.poly([-1, -2, -4, -5]))
    nf = normal_form([2.0, 3.0, 1.0], np.poly([-1, -2, -4, -5]))
    t = normal_form_transform(a, b, c, nf)
    np.testing.assert_allclose(t @ a @ np.linalg.inv(t), nf.A, atol=1e-9)
    np.testing.assert_allclose(t @ b, nf.B, atol=1e-9)
    np.testing.assert_allclose(c @ np.linalg.inv(t), nf.C, atol=1e-9)


def test_chain_gain_places_poles():
    k = chain_gain([-1.0, -2.0, -3.0])
    nf = normal_form([1.0], np.poly([-1, -1, -1]))
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(nf.Ac - nf.Bc @ k).real), [-3, -2, -1])


@pytest.mark.parametrize("ref,order", [(ScaledArctan(5.0), 3), (SaturatedExponential(3.0), 2)])
def test_reference_derivatives_by_finite_differences(ref, order):
    h = 1e-5
    for t in (0.3, 1.7, 2.5):
        d = ref.derivatives(t, order)
        for k in range(order):
            fd = (ref.derivatives(t + h, order)[k] - ref.derivatives(t - h, order)[k]) / (2 * h)
            assert fd == pytest.approx(d[k + 1], rel=1e-6, abs=1e-6)
    assert ScaledArctan(5.0).derivatives(2.0, 0)[0] == pytest.approx(5 * math.atan(2.0))
    assert SaturatedExponential().derivatives(4.0, 1).tolist() == [math.exp(3) - 1, 0.0]


@pytest.fixture(scope="module")
def stable_sim():
    a, b, c = tf_to_state_space(*STABLE)
    d = design_iot(a, b, c, 0.75, 0.75, [-10.0])
    return d, simulate_iot(d, SaturatedExponential(), 4.5, samples_per_interval=20)


def test_iot_plant_state_at_switching_instants_is_exact(stable_sim):
    """Replay the switched input (8.44) independently with matrix exponentials."""
    d, sim = stable_sim
    x = np.zeros(3)
    for j, ua in enumerate(sim.u_avg):
        e1 = sla.expm(np.block([[d.A, d.B * ua], [np.zeros((1, 4))]]) * d.p * d.delta)
        x = e1[:3, :3] @ x + e1[:3, 3]
        x = sla.expm(d.A * (1 - d.p) * d.delta) @ x
        assert float(d.C.ravel() @ x) == pytest.approx(sim.y_switch[j + 1], abs=1e-9)


def test_theorem_8_4_1_b_error_decomposition(stable_sim):
    _, sim = stable_sim
    # e_o = ē_o − ē_ya with ē_ya = ȳ − ȳ_a (Lemma 8.4.1's definition)
    np.testing.assert_allclose(sim.switch_error[1:], sim.e_mp - sim.e_avg, atol=1e-9)


def test_larger_gain_shrinks_the_mp_error():
    a, b, c = tf_to_state_space(*STABLE)
    e = []
    for w in (2.0, 20.0):
        sim = simulate_iot(
            design_iot(a, b, c, 0.75, 0.75, [-w]),
            SaturatedExponential(),
            3.0,
            samples_per_interval=10,
        )
        e.append(np.max(np.abs(sim.e_mp)))
    assert e[1] < 1e-3 * e[0]  # Remark 8.4.1(b)


def test_smaller_delta_reduces_the_iot_error():
    """Remark 8.4.1(a)/8.4.3: a smaller δ gives a smaller IOT error (same p, same gain)."""
    a, b, c = tf_to_state_space(*STABLE)
    errs = []
    # not monotone near the edge of the feasible region; a clear pair with p = 0.3
    for delta in (1.0, 0.5):
        d = design_iot(a, b, c, delta, 0.3, [-10.0])
        sim = simulate_iot(d, SaturatedExponential(), 3.0, samples_per_interval=10)
        errs.append(np.max(np.abs(sim.switch_error)))
    assert errs[1] < 0.5 * errs[0]


def test_stabilised_iot_eq_8_49_keeps_states_bounded():
    num, den = [1.0, -15.0, 1.0, -15.0], np.real(np.poly([1, 2, -1 + 2j, -1 - 2j]))
    a, b, c = tf_to_state_space(num, den)
    k = pole_placement_gain(a, b, [-1, -2, -1 + 2j, -1 - 2j])
    d = design_iot(a, b, c, 0.5, 0.7, [-10.0], K=k)
    sim = simulate_iot(d, ScaledArctan(5.0), 6.0, samples_per_interval=10)
    assert np.max(np.abs(sim.switch_error[2:])) < 0.1
    assert np.max(np.linalg.norm(sim.x, axis=1)) < 5.0
    # u = −Kx + v: the input is not zero in the off phase
    assert np.count_nonzero(np.abs(sim.u) > 1e-6) > 0.9 * sim.u.size


def test_design_rejects_nmp_de_and_unstable_plant():
    a, b, c = tf_to_state_space(*STABLE)
    with pytest.raises(SystemDescriptionError, match="not minimum phase"):
        design_iot(a, b, c, 0.01, 0.5, [-10.0])
    au, bu, cu = tf_to_state_space(
        [1.0, -15.0, 1.0, -15.0], np.real(np.poly([1, 2, -1 + 2j, -1 - 2j]))
    )
    with pytest.raises(SystemDescriptionError, match="not Hurwitz"):
        design_iot(au, bu, cu, 0.5, 0.7, [-10.0])
    with pytest.raises(SystemDescriptionError, match="tracking poles"):
        design_iot(a, b, c, 0.75, 0.75, [-10.0, -11.0])


def test_interval_map_predicts_the_homogeneous_response():
    """With r ≡ 0 the simulated sampled states follow x_{j+1} = Ψ x_j exactly."""
    from impctl.iot.tracking import interval_map

    class Zero:
        breakpoints = ()

        def derivatives(self, t, order):
            return np.zeros(order + 1)

    a, b, c = tf_to_state_space(*STABLE)
    d = design_iot(a, b, c, 0.75, 0.75, [-10.0])
    x0 = np.array([0.3, -0.2, 0.5])
    sim = simulate_iot(d, Zero(), 3 * 0.75, x0=x0, samples_per_interval=10)
    psi = interval_map(d)
    x = x0
    for j in range(1, 4):
        x = psi @ x
        assert float(d.C.ravel() @ x) == pytest.approx(sim.y_switch[j], abs=1e-8)
    assert np.max(np.abs(np.linalg.eigvals(psi))) < 1.0
