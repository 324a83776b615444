"""What each part of the event search buys, measured by its cost on guards with a known root.

:func:`impctl.events.locate_crossing` is regula falsi with three additions; each is needed:

* the **Illinois** halving of the stale end's value keeps the secant superlinear on a convex
  guard (plain regula falsi keeps one end fixed and converges linearly);
* the **bisection safeguard** bounds the cost on a guard whose secant is poor (a kink with
  slopes 1 and 1e9 either side of the root);
* the **inset** of a secant trial (at least tol/2 inside the bracket) closes the bracket in one
  trial once the secant approaches the root from one side.

The counts are those of the deterministic search; each bound is the current cost and fails
when the corresponding part is removed (plain regula falsi, no bisection, no inset each cost
more: the numbers in the comments).
"""

from __future__ import annotations

import math

import pytest

from impctl.events import locate_crossing


def _locate(g, tol: float, backward: bool = False):
    a, b = (1.0, 0.0) if backward else (0.0, 1.0)
    return locate_crossing(lambda t, s: g(s), lambda t: t, a, b, tol=tol, max_iter=400)


def _kink(t: float) -> float:
    return (t - 0.3) if t < 0.3 else 1e9 * (t - 0.3)


# (guard, its root, evaluations at most; without the Illinois halving)
SMOOTH = {
    "quadratic": (lambda t: (t - 0.3) + 0.5 * (t - 0.3) ** 2, 0.3, 12),  # 17
    "exponential": (lambda t: math.exp(10 * t) - 2.0, math.log(2.0) / 10, 21),  # 27
    "sine": (lambda t: math.sin(2 * t) - 0.5, math.pi / 12, 11),  # 15
    "cubic": (lambda t: t**3 - 0.1, 0.1 ** (1 / 3), 14),  # 19
}


@pytest.mark.parametrize("name", sorted(SMOOTH))
def test_illinois_keeps_the_secant_fast_on_smooth_guards(name: str) -> None:
    g, root, most = SMOOTH[name]
    c = _locate(g, 1e-10)
    assert abs(c.t - root) <= 1e-10
    assert c.evaluations <= most


@pytest.mark.parametrize(
    ("tol", "most"),
    [
        (1e-10, 120),  # without the bisection safeguard 195
        (1e-6, 70),  # without the safeguard 130, without the inset 80
        (1e-4, 50),  # without the safeguard 91, without the inset 56
    ],
)
def test_bisection_and_inset_bound_the_cost_on_a_kinked_guard(tol: float, most: int) -> None:
    c = _locate(_kink, tol)
    assert c.exact or (_kink(c.t_before) < 0.0 < _kink(c.t))
    assert abs(c.t - 0.3) <= tol
    assert c.evaluations <= most


def test_the_inset_closes_a_one_sided_approach() -> None:
    # g = (t − 0.3)|t − 0.3|: flat at the root, the secant creeps up from one side
    c = _locate(lambda t: (t - 0.3) * abs(t - 0.3), 1e-4)
    assert abs(c.t - 0.3) <= 1e-4
    assert c.evaluations <= 40  # without the inset 48


@pytest.mark.parametrize("name", sorted(SMOOTH))
def test_backward_brackets_cost_no_more_than_forward_ones(name: str) -> None:
    g, root, most = SMOOTH[name]
    c = _locate(g, 1e-10, backward=True)
    assert abs(c.t - root) <= 1e-10
    assert c.evaluations <= most + 3
