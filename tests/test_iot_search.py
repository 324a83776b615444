import numpy as np
import pytest

from impctl.errors import SystemDescriptionError
from impctl.iot import (
    averaging_error_factor,
    de_input_matrix,
    discrete_equivalent,
    search_switching_parameters,
)
from impctl.iot._validate import tf_to_state_space
from impctl.iot.stabilise import is_stabilisable, mirrored_poles, pole_placement_gain

STABLE = ([10.0, -10.0, 0.0], np.poly([-1, -1, -10]))  # Eq. (8.50)
UNSTABLE = ([1.0, -15.0, 1.0, -15.0], np.real(np.poly([1, 2, -1 + 2j, -1 - 2j])))  # Eq. (8.54)


@pytest.fixture(scope="module")
def stable_search():
    a, b, c = tf_to_state_space(*STABLE)
    return (
        a,
        b,
        c,
        search_switching_parameters(
            a, b, c, deltas=np.linspace(0.1, 2.0, 20), ps=np.linspace(0.05, 0.95, 10)
        ),
    )


@pytest.mark.slow
def test_search_finds_the_seed_point_and_every_reported_point_is_demp(stable_search):
    a, b, c, res = stable_search
    assert res.is_feasible(0.75, 0.75, a, b, c)
    assert res.regions and sum(r.size for r in res.regions) == int(res.feasible.sum())
    rng = np.random.default_rng(1)
    idx = np.argwhere(res.feasible)
    for i, j in idx[rng.choice(len(idx), 10, replace=False)]:
        assert discrete_equivalent(a, b, c, res.deltas[i], res.ps[j]).minimum_phase
    bad = np.argwhere(~res.feasible)
    for i, j in bad[:5]:
        assert not discrete_equivalent(a, b, c, res.deltas[i], res.ps[j]).minimum_phase


def test_tradeoff_is_a_pareto_front(stable_search):
    *_, res = stable_search
    d = [t.delta for t in res.tradeoff]
    f = [t.error_factor for t in res.tradeoff]
    assert d == sorted(d) and f == sorted(f)
    assert res.recommended().error_factor == min(f)
    loose = res.recommended(max_error_factor=f[-1])
    assert loose.delta == d[-1]
    with pytest.raises(SystemDescriptionError, match="averaging-error factor"):
        res.recommended(max_error_factor=0.5 * f[0])


def test_averaging_error_factor_first_order_closed_form():
    # C e^{aτ} B̄ is largest at τ = 0 for a < 0
    b_bar = de_input_matrix([[-2.0]], [[1.0]], 0.5, 0.4)
    f = averaging_error_factor([[-2.0]], b_bar, [[3.0]], 0.5)
    assert f == pytest.approx(3.0 * b_bar[0, 0] * 0.25, rel=1e-12)


def test_no_demp_in_range_raises():
    a, b, c = tf_to_state_space([1.0, -1.0], np.poly([-1, -2]))
    with pytest.raises(SystemDescriptionError, match="no DEMP system found"):
        search_switching_parameters(a, b, c, deltas=[1e-3, 2e-3], ps=[0.3, 0.6])


def test_unstable_plant_needs_stabilisation():
    a, b, c = tf_to_state_space(*UNSTABLE)
    with pytest.raises(SystemDescriptionError, match="not Hurwitz"):
        search_switching_parameters(a, b, c, deltas=[0.5], ps=[0.7])
    k = pole_placement_gain(a, b, [-1, -2, -1 + 2j, -1 - 2j])
    res = search_switching_parameters(a, b, c, deltas=[0.5], ps=[0.7], K=k)
    assert res.feasible[0, 0]
    res2 = search_switching_parameters(
        a, b, c, deltas=np.linspace(0.2, 1, 5), ps=[0.5, 0.7], stabilise=True
    )
    assert res2.notes and res2.feasible.any()


def test_unstable_uncontrollable_mode_is_rejected():
    a = np.diag([1.0, -1.0])
    b = np.array([[0.0], [1.0]])
    c = np.array([[1.0, 1.0]])
    assert not is_stabilisable(a, b)
    with pytest.raises(SystemDescriptionError, match="not stabilisable"):
        search_switching_parameters(a, b, c, deltas=[0.5], ps=[0.5], stabilise=True)


def test_pole_placement_with_uncontrollable_stable_mode():
    a = np.array([[1.0, 0.0], [0.0, -3.0]])
    b = np.array([[1.0], [0.0]])
    k = pole_placement_gain(a, b, [-2.0])
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(a - b @ k).real), [-3.0, -2.0])
    np.testing.assert_allclose(mirrored_poles(a), [-1.0, -3.0])


def test_search_rejects_bad_grids():
    a, b, c = tf_to_state_space(*STABLE)
    with pytest.raises(SystemDescriptionError, match="delta"):
        search_switching_parameters(a, b, c, deltas=[0.0, 0.5], ps=[0.5])
    with pytest.raises(SystemDescriptionError, match="open interval"):
        search_switching_parameters(a, b, c, deltas=[0.5], ps=[0.5, 1.0])
