"""The high-gain impulse (Eqs. 3.7, 3.11, 4.3-4.5) converges to the ideal jump as k → ∞.

Set-up: the Acrobot (Eq. 3.32) swinging freely; at t = 0.1 s the controller asks for θ̇2 = 3 rad/s
(as the first impulse of Sec. 3.3.3). ``simulate(..., impulses="high-gain", gain=k)`` realises it
by θ̈2 = −k (θ̇2 − θ̇2,des) for the duration d = ln(1/settle)/k; the ideal reference is the jump of
Eq. (3.19) at the same instant followed by the free flow over the same d, so both are compared at
the same time t1 = t_ev + d.

Rate (why the slope is 1): during the impulse the active velocity is
θ̇2(t) = θ̇2,des + (θ̇2⁻ − θ̇2,des) e^{−k t}, so θ2 lags the ideal one by
∫₀^d (θ̇2⁻ − θ̇2,des) e^{−k t} dt = Δv (1 − settle)/k = O(Δv/k), and θ1 by the same order through the
coupling. The passive momentum balance then sees M(q), the Coriolis and the gravity terms at
configurations and velocities that differ by O(Δv/k) and O(Δv) over a window of length O(1/k):
the post-impulse state differs from the ideal one by C/k, a log-log slope of −1 (rate 1) in the
asymptotic regime. At k = 1e2 the impulse lasts ln(1/settle)/k = 0.14 s and the error is O(1)
(pre-asymptotic), so the slope is asserted on the fit over k ≥ 1e3 and on the local rate between
the two largest gains; the fit over all four gains is printed too. The settling residual
settle·Δv is a k-independent floor: with the default settle = 1e-6 it is 3.8e-6 rad/s, about 1 %
of the k = 1e5 error, so it does not bend the curve. Integration tolerances are 1e-12, far below
the smallest error measured.

Peak torque: at the start of the impulse Eq. (3.11) gives
τ2 = −[k Δ (q1q2 − q3²C2²) + h2]/(q1 + q2 + 2q3C2), so the peak grows ∝ k and the product
peak × duration stays bounded (→ |Δv| (q1q2 − q3²C2²)/(q1+q2+2q3C2) · ln(1/settle)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from impctl.hybrid import ActiveVelocityTarget, Guard
from impctl.impulse import jump_from_active_velocities, partition
from impctl.robot import Robot
from impctl.simulate import integrate_flow, simulate

GAINS = [1e2, 1e3, 1e4, 1e5]
SETTLE = 1e-6  # simulate's default
T_IMP = 0.1
V2_DES = 3.0
Q0 = np.array([-math.pi / 2 + 0.4, 0.3])
V0 = np.array([0.5, -0.8])
TOL = {"rtol": 1e-12, "atol": 1e-12}

# Eqs. (3.4), (3.32)
_Q1 = 1.0 * 0.5**2 + 1.0 * 1.0**2 + 0.083
_Q2 = 1.0 * 1.0**2 + 0.33
_Q3 = 1.0 * 1.0 * 1.0
_Q4 = 1.0 * 0.5 + 1.0 * 1.0
_Q5 = 1.0 * 1.0
_G = 9.81


def _tau_3_11(th, thd, k, th2_des):
    """Eq. (3.11) with h2 from Eq. (3.10)."""
    c1, c2, s2, c12 = math.cos(th[0]), math.cos(th[1]), math.sin(th[1]), math.cos(th[0] + th[1])
    h2 = (
        -((thd[0] + thd[1]) ** 2) * (_Q2 * _Q3 + _Q3**2 * c2) * s2
        - (_Q1 + _Q3 * c2) * _Q3 * thd[0] ** 2 * s2
        - _G * (_Q3 * _Q5 * c2 * c12 - (_Q2 + _Q3 * c2) * _Q4 * c1 + _Q1 * _Q5 * c12)
    )
    det = _Q1 * _Q2 - _Q3**2 * c2**2
    return -(k * (thd[1] - th2_des) * det + h2) / (_Q1 + _Q2 + 2 * _Q3 * c2)


class _Kick:
    """Zero torque; at t = T_IMP request θ̇2 = V2_DES."""

    def __init__(self) -> None:
        self.phase = "coast"

    def torque(self, t, q, v):
        return np.zeros(1)

    def guards(self):
        if self.phase != "coast":
            return []
        return [Guard("kick", lambda t, q, v: t - T_IMP, +1)]

    def on_guard(self, name, t, q, v):
        self.phase = "after"
        return [ActiveVelocityTarget([V2_DES], "kick")]


def _run(robot: Robot, k: float):
    d = math.log(1.0 / SETTLE) / k
    traj = simulate(
        robot, _Kick(), Q0, V0, T_IMP + d, impulses="high-gain", gain=k, settle=SETTLE, **TOL
    )
    (ev,) = traj.events
    # the ideal reference: jump at the same instant and state, then free flow over d
    part = partition(robot.mass_matrix(ev.q), robot.passive_idx, robot.active_idx)
    v_id = jump_from_active_velocities(part, ev.v_minus, [V2_DES])
    t1 = ev.t + ev.duration
    q_ref, v_ref = integrate_flow(robot, lambda t, q, v: np.zeros(1), ev.q, v_id, t1, t0=ev.t)
    return traj, ev, t1, q_ref, v_ref


@pytest.fixture(scope="module")
def table(acrobot: Robot):
    rows = []
    for k in GAINS:
        traj, ev, t1, q_ref, v_ref = _run(acrobot, k)
        assert traj.t[-1] == pytest.approx(t1, abs=1e-12)
        rows.append(
            {
                "k": k,
                "traj": traj,
                "ev": ev,
                "err_v": float(np.linalg.norm(traj.v[-1] - v_ref)),
                "err_q": float(np.linalg.norm(traj.q[-1] - q_ref)),
                "duration": ev.duration,
                "peak": ev.peak_torque,
            }
        )
    ks = np.log10([r["k"] for r in rows])
    slope_v = float(np.polyfit(ks, np.log10([r["err_v"] for r in rows]), 1)[0])
    slope_q = float(np.polyfit(ks, np.log10([r["err_q"] for r in rows]), 1)[0])
    # fit over k ≥ 1e3 (the asymptotic regime, see the module docstring)
    slope_v3 = float(np.polyfit(ks[1:], np.log10([r["err_v"] for r in rows[1:]]), 1)[0])
    slope_q3 = float(np.polyfit(ks[1:], np.log10([r["err_q"] for r in rows[1:]]), 1)[0])
    slope_p = float(np.polyfit(ks, np.log10([r["peak"] for r in rows]), 1)[0])
    print("\nhigh-gain impulse vs ideal jump (Acrobot, θ̇2 → 3 rad/s, settle 1e-6)")
    print(
        f"{'k [1/s]':>9} {'|v_hg - v_id|':>14} {'|q_hg - q_id|':>14} {'duration [s]':>13}"
        f" {'peak |τ| [N m]':>15} {'peak*duration':>14}"
    )
    for r in rows:
        print(
            f"{r['k']:9.0e} {r['err_v']:14.3e} {r['err_q']:14.3e} {r['duration']:13.3e}"
            f" {r['peak']:15.4e} {r['peak'] * r['duration']:14.4f}"
        )
    ev_ = np.log10([r["err_v"] for r in rows])
    local = [float(-(ev_[i + 1] - ev_[i]) / (ks[i + 1] - ks[i])) for i in range(len(rows) - 1)]
    print(
        f"log-log slopes (fit over all k): velocity error {slope_v:.3f}, position error "
        f"{slope_q:.3f}, peak torque {slope_p:.3f}"
    )
    print(
        f"log-log slopes (fit over k >= 1e3): velocity error {slope_v3:.3f}, position error "
        f"{slope_q3:.3f}"
    )
    print("local convergence rates of the velocity error: " + ", ".join(f"{r:.3f}" for r in local))
    return {
        "rows": rows,
        "slope_v": slope_v,
        "slope_q": slope_q,
        "slope_p": slope_p,
        "slope_v3": slope_v3,
        "slope_q3": slope_q3,
        "local": local,
    }


def test_convergence_rate_is_one(table) -> None:
    """Error ∝ 1/k: the measured log-log slope is −1 within ±0.2 (derivation in the docstring)."""
    errs = [r["err_v"] for r in table["rows"]]
    assert all(b < a for a, b in zip(errs, errs[1:]))
    assert -1.2 <= table["slope_v3"] <= -0.8
    assert -1.2 <= table["slope_q3"] <= -0.8
    assert 0.9 <= table["local"][-1] <= 1.1  # asymptotic rate, k = 1e4 → 1e5
    assert errs[-1] < 1e-3 * abs(V2_DES - V0[1])


def test_duration_and_peak_torque_scale(table) -> None:
    """d = ln(1/settle)/k; peak |τ| ∝ k (slope 1) and equals Eq. (3.11) at the impulse start."""
    assert 0.95 <= table["slope_p"] <= 1.05
    for r in table["rows"]:
        ev = r["ev"]
        assert ev.kind == "high-gain"
        assert ev.duration == pytest.approx(math.log(1 / SETTLE) / r["k"], rel=1e-12)
        tau0 = abs(_tau_3_11(ev.q, ev.v_minus, r["k"], V2_DES))
        # the peak is sampled (start and accepted steps); at the start Eq. (3.11) applies exactly
        assert ev.peak_torque >= tau0 * (1 - 1e-9)
        assert ev.peak_torque == pytest.approx(tau0, rel=1e-2)


def test_recorded_torque_is_eq_3_11(table) -> None:
    """The torque samples recorded in the "impulse" phase are Eq. (3.11) at each sample."""
    for r in table["rows"]:
        traj = r["traj"]
        mask = traj.phase_mask("impulse")
        assert mask.sum() >= 10
        for q, v, tau in zip(traj.q[mask], traj.v[mask], traj.tau[mask]):
            ref = _tau_3_11(q, v, r["k"], V2_DES)
            assert tau[0] == pytest.approx(ref, rel=1e-9, abs=1e-9 * r["k"])


def test_high_gain_event_record(table) -> None:
    """The event keeps v⁻ at the start, v⁺ at the end, and θ̇2 reaches θ̇2,des to settle·Δv."""
    for r in table["rows"]:
        ev = r["ev"]
        traj = r["traj"]
        np.testing.assert_array_equal(ev.v_plus, traj.v[-1])
        assert abs(ev.v_plus[1] - V2_DES) <= 10 * SETTLE * abs(V2_DES - ev.v_minus[1]) + 1e-10
        assert ev.t == pytest.approx(T_IMP, abs=1e-9)
