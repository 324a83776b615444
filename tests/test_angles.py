"""impctl.angles.wrap_angle: the one angle wrap, onto [−π, π)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from impctl.angles import unwrap_near, wrap_angle, wrap_angle_positive

angles = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, allow_infinity=False)


@given(angles)
def test_the_result_lies_in_the_half_open_interval(x):
    w = wrap_angle(x)
    assert isinstance(w, float)
    assert -math.pi <= w < math.pi


@given(angles)
def test_the_result_differs_by_a_whole_number_of_turns(x):
    turns = (x - wrap_angle(x)) / (2 * math.pi)
    assert abs(turns - round(turns)) < 1e-9 * max(1.0, abs(x))


@given(st.floats(min_value=-3.0, max_value=3.0))
def test_an_angle_inside_the_interval_is_kept(x):
    assert wrap_angle(x) == _rounded_near_pi(x)


def _rounded_near_pi(x: float) -> float:
    # (x + π) − π rounds x to the spacing of floats near π
    return float(np.float64(x + math.pi) - math.pi)


def test_the_ends_of_the_interval():
    assert wrap_angle(math.pi) == -math.pi  # open on the right: π maps to −π
    assert wrap_angle(-math.pi) == -math.pi
    assert wrap_angle(3 * math.pi) == -math.pi
    assert wrap_angle(0.0) == 0.0
    assert math.isclose(wrap_angle(2 * math.pi + 0.5), 0.5, abs_tol=1e-12)
    assert math.isclose(wrap_angle(-2 * math.pi - 0.5), -0.5, abs_tol=1e-12)


@given(st.lists(angles, min_size=1, max_size=20))
def test_arrays_wrap_elementwise_as_scalars_do(xs):
    out = wrap_angle(np.array(xs))
    assert isinstance(out, np.ndarray) and out.shape == (len(xs),)
    assert out.tolist() == [wrap_angle(x) for x in xs]


def test_numpy_scalars_and_zero_d_arrays_give_floats():
    for x in (np.float64(4.0), np.array(4.0), 4, np.float32(4.0)):
        assert isinstance(wrap_angle(x), float)
        assert math.isclose(wrap_angle(x), 4.0 - 2 * math.pi, rel_tol=1e-6)


@given(st.lists(angles, min_size=1, max_size=20))
def test_the_positive_wrap_lies_in_zero_to_two_pi_and_keeps_the_turns(xs):
    x = np.array(xs)
    w = wrap_angle_positive(x)
    assert w.shape == x.shape
    assert np.all((w >= 0.0) & (w < 2 * math.pi))
    turns = (x - w) / (2 * math.pi)
    assert np.all(np.abs(turns - np.round(turns)) < 1e-9 * np.maximum(1.0, np.abs(x)))


def test_the_ends_of_the_positive_interval():
    w = wrap_angle_positive([0.0, 2 * math.pi, -0.5, math.pi, -math.pi, 4 * math.pi + 0.25])
    assert w[0] == 0.0 and w[1] == 0.0  # open on the right: 2π maps to 0
    assert math.isclose(w[2], 2 * math.pi - 0.5, abs_tol=1e-12)
    assert w[3] == math.pi and w[4] == math.pi  # π stays: near π the wrap does not cut
    assert math.isclose(w[5], 0.25, abs_tol=1e-12)


@given(
    st.floats(-1e3, 1e3, allow_nan=False),
    st.floats(-1e3, 1e3, allow_nan=False),
)
def test_unwrap_near_moves_by_whole_turns_to_within_half_a_turn(x, ref):
    u = float(unwrap_near(x, ref))
    turns = (u - x) / (2 * math.pi)
    assert abs(turns - round(turns)) < 1e-9  # a whole number of turns
    assert abs(u - ref) <= math.pi * (1 + 1e-12)


def test_unwrap_near_makes_a_wrapped_sensor_continuous():
    true = np.linspace(0.0, 20.0, 400)  # several turns
    sensed = wrap_angle(true)
    out = [float(sensed[0])]
    for s in sensed[1:]:
        out.append(float(unwrap_near(s, out[-1])))
    assert np.allclose(out, true, atol=1e-9)
