"""impctl.angles.wrap_angle: the one angle wrap, onto [−π, π)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from impctl.angles import wrap_angle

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
