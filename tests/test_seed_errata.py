"""Seed errata proven by computation (those not tied to one module's tests)."""

from __future__ import annotations

import math

import numpy as np
import pytest

G = 9.81
L, KP = 1.0, 1.0  # Eq. (4.52)


def _V(r: float, rdot: float, th: float, thdot: float, swapped: bool) -> float:
    """Eqs. (4.49)-(4.50); ``swapped`` evaluates it with P = (θ̇, ṙ) instead of (p1, p2)."""
    s = L**2 + r**2
    Md = np.array([[math.sqrt(2) / math.sqrt(s), 1.0], [1.0, math.sqrt(2 * s)]])
    P = np.array([thdot, rdot]) if swapped else np.array([rdot, s * thdot])  # Eq. (4.47)
    Vd = G * (1 - math.cos(th)) + KP / 2 * (th - math.asinh(r / L) / math.sqrt(2)) ** 2
    return float(0.5 * P @ np.linalg.solve(Md, P) + Vd)


@pytest.mark.parametrize(
    "x0, V0_seed",
    [((0.8, 0.0, 0.175, -1.0), 1.113), ((-0.6, -0.5, 0.0, 0.5), 0.689)],  # Sec. 4.5.2.3
)
def test_ball_beam_V0_printed_values_use_a_swapped_momentum(x0, V0_seed):
    """The printed V0 of both ball-and-beam simulations are not V of Eq. (4.49) with
    P = (ṙ, (L²+r²)θ̇) of Eq. (4.47) (1.694 and 0.907), but V evaluated with P = (θ̇, ṙ):
    1.114 and 0.689 — the seed evaluated its Lyapunov function with the wrong vector."""
    as_printed = _V(*x0, swapped=False)
    swapped = _V(*x0, swapped=True)
    assert abs(as_printed - V0_seed) / V0_seed > 0.3
    assert swapped == pytest.approx(V0_seed, rel=2e-3)


def test_ball_beam_Vdot0_of_the_first_simulation_also_uses_the_swapped_momentum():
    """V̇ along the closed loop of Eq. (4.46) on impctl's ball_beam: the printed −2.439 is the
    derivative of the swapped V (−2.4390), not of Eq. (4.49) (−3.126). (For the second
    simulation the swapped V gives −1.897 against the printed −1.98: closer, not equal.)"""
    from impctl.roa.ida_pbc import BallBeamIdaPbc
    from impctl.roa.supervisor import vdot_numeric
    from impctl.robot import load_robot

    robot = load_robot("ball_beam")
    ctl = BallBeamIdaPbc(robot)
    q, v = robot.from_seed(np.array([0.8, 0.175]), np.array([0.0, -1.0]))

    def V_swapped(qq, vv):
        qs, vs = robot.to_seed(qq, vv)
        return _V(qs[0], vs[0], qs[1], vs[1], swapped=True)

    assert ctl.Vdot(q, v) == pytest.approx(-3.126, abs=2e-3)
    assert vdot_numeric(robot, V_swapped, ctl.torque, q, v) == pytest.approx(-2.439, abs=1e-3)
