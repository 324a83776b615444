"""Event location (impctl.events): one utility for every zero crossing impctl locates.

References: closed-form roots of constructed guards, SciPy's ``brentq`` run to 1e-15 on the
same function (a dense root independent of impctl), and the ideal-impulse pumping of
Sec. 3.3.3.2, whose impulses fire where θ2 reaches ±γ exactly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from impctl.errors import EventLocationError, ImpctlError
from impctl.events import Crossing, crossed, locate_crossing
from impctl.hybrid import Guard, ZeroTorque
from impctl.robot import Robot
from impctl.simulate import simulate


def _time_only(g):
    """A guard of time alone; the 'state' at t is t itself."""
    return (lambda t, s: g(t)), (lambda t: t)


def _check_side(c: Crossing, g, t_after: float) -> None:
    """The returned point is on the crossing or past it, never before it."""
    gt = g(c.t)
    assert c.g == gt
    assert gt == 0.0 or math.copysign(1.0, gt) == math.copysign(1.0, g(t_after))
    assert c.exact == (gt == 0.0)


# ------------------------------------------------------------------------------ regression
@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("reverse", [False, True])
def test_secant_trial_exactly_on_the_root_ends_the_search(sign: float, reverse: bool) -> None:
    """g = ±(0.25 − t) on [0, 0.5]: the first secant trial is exactly 0.25, which is the root.

    Before the fix, a falling guard put that trial on the wrong side and returned a time up to
    the whole bracket early.
    """
    guard, state_at = _time_only(lambda t: sign * (0.25 - t))
    a, b = (0.5, 0.0) if reverse else (0.0, 0.5)
    c = locate_crossing(guard, state_at, a, b)
    assert c.t == 0.25 and c.exact and c.g == 0.0 and c.state == 0.25


@pytest.mark.parametrize("t_end", [1.0, -1.0])
def test_falling_time_guard_in_simulate(acrobot: Robot, t_end: float) -> None:
    """simulate() locates g = 0.25 − t at t = 0.25 (and t − 0.25 alike), forward, and their
    mirror images at t = −0.25 backward in time (where t + 0.25 falls as time runs back)."""
    q0, v0 = np.array([-1.2, 0.4]), np.zeros(2)
    r = math.copysign(0.25, t_end)
    for name, fn, d in (
        ("falling", lambda t, q, v: r - t, -1),
        ("rising", lambda t, q, v: t - r, +1),
    ):
        ctl = ZeroTorque(1, [Guard(name, fn, d)])
        traj = simulate(acrobot, ctl, q0, v0, t_end, max_step=0.5)
        assert traj.status == "terminated"
        assert abs(traj.log[0].t - r) <= 1e-10, (name, traj.log[0].t)
        # on or past the crossing, in the order of integration
        assert fn(traj.t[-1], traj.q[-1], traj.v[-1]) * d * t_end >= 0.0


# ------------------------------------------------------------------------------ properties
_roots_fraction = st.one_of(
    st.floats(1e-9, 1e-3),  # near the start of the bracket
    st.floats(1.0 - 1e-3, 1.0 - 1e-9),  # near its end
    st.floats(0.0, 1.0, exclude_min=True, exclude_max=True),
)


def _smooth_guard(kind: int, r: float, sign: float, k: float, a: float, w: float):
    """Smooth guards with a single simple root at r, rising (sign > 0) or falling."""
    if kind == 0:
        return lambda t: sign * (t - r) * (1.0 + a * math.sin(w * t))
    if kind == 1:
        return lambda t: sign * math.expm1(k * (t - r))
    if kind == 2:
        return lambda t: sign * math.tanh(k * (t - r))
    return lambda t: sign * ((t - r) + a * (t - r) ** 3)


@settings(max_examples=300, deadline=None)
@given(
    kind=st.integers(0, 3),
    t0=st.floats(-5.0, 5.0),
    width=st.floats(1e-6, 2.0),
    frac=_roots_fraction,
    sign=st.sampled_from([1.0, -1.0]),
    backward=st.booleans(),
    k=st.floats(0.1, 50.0),
    a=st.floats(0.0, 0.9),
    w=st.floats(0.0, 20.0),
)
def test_located_time_agrees_with_a_dense_root(
    kind: int, t0: float, width: float, frac: float, sign: float, backward: bool,
    k: float, a: float, w: float,
) -> None:  # fmt: skip
    """Random smooth rising and falling guards, roots anywhere (also next to either end),
    integration forward or backward: the located time is within 1e-9 s of the root."""
    lo, hi = t0, t0 + width
    r = lo + frac * width
    if not lo < r < hi:
        return
    g = _smooth_guard(kind, r, sign, k, a, w)
    if not (g(lo) != 0.0 and g(hi) != 0.0 and (g(lo) > 0) != (g(hi) > 0)):
        return  # the root is closer to an end than g can resolve there
    ta, tb = (hi, lo) if backward else (lo, hi)
    guard, state_at = _time_only(g)
    c = locate_crossing(guard, state_at, ta, tb, tol=1e-10)
    dense = brentq(g, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps)
    assert abs(c.t - dense) <= 1e-9
    assert abs(c.t - r) <= 1e-9
    assert c.state == c.t
    _check_side(c, g, tb)
    assert abs(c.t - c.t_before) <= 1e-10
    assert c.evaluations < 150


@settings(max_examples=200, deadline=None)
@given(
    m=st.integers(-(2**20), 2**20),
    e=st.integers(-10, 3),
    slope=st.sampled_from([0.5, 1.0, 2.0, 4.0, -0.5, -1.0, -2.0, -8.0]),
    backward=st.booleans(),
)
def test_affine_guard_on_a_symmetric_bracket_lands_on_the_root(
    m: int, e: int, slope: float, backward: bool
) -> None:
    """Dyadic root and half-width: the first secant trial is the root, exactly representable."""
    r = m * 2.0**-20
    h = 2.0**e
    g = lambda t: slope * (t - r)  # noqa: E731
    guard, state_at = _time_only(g)
    ta, tb = (r + h, r - h) if backward else (r - h, r + h)
    c = locate_crossing(guard, state_at, ta, tb)
    assert c.t == r and c.exact and c.evaluations == 3  # the two ends, then one trial


@settings(max_examples=200, deadline=None)
@given(
    r=st.floats(-3.0, 3.0),
    h1=st.floats(1e-8, 1.0),
    h2=st.floats(1e-8, 1.0),
    slope=st.floats(-10.0, 10.0).filter(lambda s: abs(s) > 1e-3),
    backward=st.booleans(),
)
def test_affine_guard_any_bracket(r: float, h1: float, h2: float, slope: float, backward: bool):
    """Affine guards: the secant trial is the root up to rounding, on either side of it."""
    g = lambda t: slope * (t - r)  # noqa: E731
    lo, hi = r - h1, r + h2
    if not (g(lo) != 0.0 and g(hi) != 0.0):
        return
    ta, tb = (hi, lo) if backward else (lo, hi)
    c = locate_crossing(*_time_only(g), ta, tb)
    assert abs(c.t - r) <= 1e-9
    _check_side(c, g, tb)


# ------------------------------------------------------------------------------ contract
def test_state_comes_from_the_callable_and_ends_are_not_re_evaluated() -> None:
    """The state returned is state_at(t); given end states are not recomputed."""
    calls: list[float] = []

    def state_at(t: float) -> np.ndarray:
        calls.append(t)
        return np.array([math.cos(t), t])

    def guard(t: float, y: np.ndarray) -> float:
        return float(y[0])

    c = locate_crossing(
        guard, state_at, 0.0, 3.0, state_before=state_at(0.0), state_after=state_at(3.0),
        tol=1e-12,
    )  # fmt: skip
    assert abs(c.t - math.pi / 2) <= 1e-12
    assert c.state[1] == c.t and c.state[0] <= 0.0
    assert c.evaluations == len(calls) - 2
    assert all(0.0 < t < 3.0 for t in calls[2:])


def test_zero_at_an_end_is_the_root() -> None:
    guard, state_at = _time_only(lambda t: t - 1.0)
    assert locate_crossing(guard, state_at, 0.0, 1.0).t == 1.0
    assert locate_crossing(guard, state_at, 1.0, 2.0).t == 1.0


@pytest.mark.parametrize(
    ("g", "match"),
    [(lambda t: 1.0 + t, "does not change sign"), (lambda t: math.nan, "not finite")],
)
def test_bad_bracket_is_refused(g, match: str) -> None:
    with pytest.raises(EventLocationError, match=match) as err:
        locate_crossing(*_time_only(g), 0.0, 1.0)
    assert isinstance(err.value, ImpctlError) and isinstance(err.value, ValueError)


def test_crossed_needs_a_signed_value_before() -> None:
    assert crossed(-1.0, 0.0) and crossed(1.0, 0.0) and crossed(-1.0, 2.0)
    assert not crossed(0.0, 1.0) and not crossed(0.0, -1.0) and not crossed(1.0, 2.0)
    assert crossed(-1.0, 1.0, +1) and not crossed(-1.0, 1.0, -1)
    assert crossed(1.0, -1.0, -1) and not crossed(1.0, -1.0, +1)


# ------------------------------------------------------------------------------ users
def test_gait_integration_stops_at_the_stall() -> None:
    """The gait step's integrator stops at z = 0 for dz/ds = −2 (s − s0), forward and backward."""
    from impctl.gait.motion import _integrate_until

    for s_i, s_f in ((0.0, 2.0), (0.0, -2.0)):
        z0, s0 = 0.49, 0.1 * math.copysign(1.0, s_f)
        # z(s) = z0 − (s − s0)² + s0²: z = 0 at s = s0 ± √(z0 + s0²)
        s_root = s0 + math.copysign(math.sqrt(z0 + s0**2), s_f)

        def rhs(s, y, s0=s0):
            return np.array([-2.0 * (s - s0)])

        sol = _integrate_until(
            rhs, s_i, np.array([z0]), s_f, ((lambda s, y: y[0], -1),), rtol=1e-12, atol=1e-14,
            max_step=0.05,
        )  # fmt: skip
        assert sol.status == 1 and sol.event == 0
        assert abs(sol.t[-1] - s_root) <= 1e-9
        assert sol.y[0, -1] <= 1e-12
        assert sol.sol is not None and abs(sol.sol(sol.t[-1])[0] - sol.y[0, -1]) <= 1e-15


@pytest.mark.parametrize("backward", [False, True])
def test_fall_flow_stops_on_the_lean_angle(backward: bool) -> None:
    """FallFlow.to_phi: φ at the returned state equals the target (forward and backward)."""
    from conftest import cached_robot
    from impctl.safe_fall.point_foot.flow import FallFlow

    robot = cached_robot("humanoid7")
    flow = FallFlow(robot, rtol=1e-11)
    q0, v0 = np.deg2rad([90, 10, 0, -10, 0, 0]), np.deg2rad([0, 5, 0, 0, 0, 0])
    a = flow.to_phi(q0, v0, math.radians(30.0))
    assert a is not None and abs(flow.phi(a.q) - math.radians(30.0)) <= 1e-10
    if backward:  # and back up from φ = 30° to φ = 20°
        b = flow.to_phi(a.q, a.v, math.radians(20.0), backward=True)
        assert b is not None and b.dt < 0.0
        assert abs(flow.phi(b.q) - math.radians(20.0)) <= 1e-10


# ------------------------------------------------------------------------------ Sec. 3.3.3.2
def test_ideal_pumping_fires_where_the_elbow_reaches_gamma() -> None:
    """Sec. 3.3.3.2 with ideal impulses, holding torque: the pumping impulses fire at 0, then at
    θ2 = +γ and −γ (γ = 60°), i.e. at 0, 0.349066 and 0.628319 s (only the pumping part is
    simulated: its later numbers are checked by the scenario)."""
    from impctl.runners.scenario import apply_overrides, load_scenario, run_scenario

    sc = apply_overrides(
        load_scenario("acrobot_swingup_impulsive"),
        ["t_end=0.7", 'pumping_torque="hold"', 'impulses="ideal"'],
    )
    res, _ = run_scenario(sc)
    m = res.metrics
    pumps = [
        t for t, lab in zip(m["impulse_times_s"], m["impulse_labels"]) if lab.startswith("pump")
    ]
    assert pumps == [0.0, 0.349066, 0.628319]
