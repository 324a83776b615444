"""The model-based state observer: noise reduction, no lag on the model, delay prediction."""

from __future__ import annotations

import numpy as np
import pytest

import impctl
from impctl.errors import PolicyError
from impctl.robot.double_pendulum import double_pendulum_robot
from impctl.state_observer import StateObserver, steady_state_gain
from test_policy_api import DESIGN_C1  # RealAIGym's design C.1 / model 1.0

DT = 2e-3  # [s], RealAIGym's leaderboard period


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    return double_pendulum_robot(DESIGN_C1, "elbow", directory=tmp_path_factory.mktemp("c1"))


def _truth(robot, n, torque_bias=0.0, substeps=10, x0=None):
    """A swinging trajectory at the samples, its torques held (ZOH), fine RK4 in between.

    ``torque_bias`` [N·m] is added on the elbow in the plant only: a model error the
    observer does not know.
    """
    obs = StateObserver(robot, filter=False)  # its RK4 step, used as the plant's integrator
    x = np.array([-np.pi / 2 + 1.0, 0.3, 0.0, 0.0]) if x0 is None else np.asarray(x0, float)
    xs, taus = [x.copy()], []
    for k in range(n):
        tau = np.array([0.0, 2.0 * np.sin(3.0 * k * DT)])  # [N·m], generalized
        for _ in range(substeps):
            x = obs._step(x, tau + [0.0, torque_bias], DT / substeps)
        xs.append(x.copy())
        taus.append(tau)
    return np.array(xs), np.array(taus)


def _run(obs, xs, taus, noise, rng):
    est = []
    for k, x in enumerate(xs):
        z = x + rng.normal(0.0, 1.0, 4) * noise
        q, v = obs.update(k * DT, z[:2], z[2:], taus[k - 1] if k else None)
        est.append(np.concatenate([q, v]))
    return np.array(est)


def test_gain_is_the_fixed_point_of_the_riccati_recursion():
    K = steady_state_gain(DT, 1e-4, 0.1, 10.0)
    F = np.array([[1.0, DT], [0.0, 1.0]])
    Q = 100.0 * np.array([[DT**4 / 4, DT**3 / 2], [DT**3 / 2, DT**2]])
    R = np.diag([1e-8, 1e-2])
    P = Q.copy()
    for _ in range(20_000):
        Pm = F @ P @ F.T + Q
        Kr = Pm @ np.linalg.inv(Pm + R)
        P = (np.eye(2) - Kr) @ Pm
    np.testing.assert_allclose(K, Kr, rtol=1e-6)


def test_exact_samples_on_the_model_are_reproduced(robot):
    # no noise, plant = model: the prediction is the truth up to RK4's error, so no lag
    xs, taus = _truth(robot, 500)
    est = _run(StateObserver(robot), xs, taus, np.zeros(4), np.random.default_rng(0))
    assert np.max(np.abs(est - xs)) < 1e-6


def test_velocity_noise_is_reduced_without_bias(robot):
    xs, taus = _truth(robot, 2500)  # 5 s
    rng = np.random.default_rng(1)
    sigma_v = 0.3  # [rad/s]
    est = _run(StateObserver(robot), xs, taus, np.array([1e-4, 1e-4, sigma_v, sigma_v]), rng)
    err = (est - xs)[250:, 2:]  # after the first 0.5 s
    rms = np.sqrt(np.mean(err**2, axis=0))
    assert np.all(rms < sigma_v / 5), rms  # measured: ≈ 0.04 rad/s
    assert np.all(np.abs(err.mean(axis=0)) < 0.01)


def test_unknown_torque_error_leaves_the_closed_form_lag(robot):
    # a 0.5 N·m elbow torque the model does not know, no noise: the constant-gain filter of
    # gain K = [[α, ·], [β/Δt, ·]] (position-dominated, K_qv ≈ 0) follows a constant
    # acceleration error a with the velocity bias a·Δt (α − β/2)/β and the position bias
    # (1 − α) a Δt²/β (the α-β tracker's steady state): a lag of a few ms, not a drift
    obs = StateObserver(robot)
    K = obs.gain(DT)
    alpha, beta = K[0, 0], K[1, 0] * DT
    xs, taus = _truth(robot, 1500, torque_bias=0.5)
    est = _run(obs, xs, taus, np.zeros(4), np.random.default_rng(2))
    a = np.array([np.abs(np.linalg.solve(robot.mass_matrix(x[:2]), [0.0, 0.5])) for x in xs])
    lag_v = DT * (alpha - beta / 2) / beta  # [s], 3.8 ms with the default noise levels
    lag_q = (1 - alpha) * DT**2 / beta  # [s²]
    err = np.abs(est - xs)[50:]
    assert np.all(err[:, 2:] <= 1.2 * a.max(axis=0) * lag_v)
    assert np.all(err[:, :2] <= 1.2 * a.max(axis=0) * lag_q)
    assert np.max(err[:, 2:]) > 0.5 * np.max(a * lag_v)  # the bound is tight, not vacuous


def test_delayed_samples_are_predicted_to_now(robot):
    n = 5
    xs, taus = _truth(robot, 600)
    obs = StateObserver(robot, delay=n * DT)
    est = []
    for k in range(len(xs)):
        z = xs[max(k - n, 0)]  # the state n samples ago (the start before that)
        q, v = obs.update(k * DT, z[:2], z[2:], taus[k - 1] if k else None)
        est.append(np.concatenate([q, v]))
    # the first n samples repeat the start (held there, as RealAIGym's simulator does), which
    # the model cannot explain; once the filter has absorbed that (0.2 s) it is exact
    err = np.abs(np.array(est) - xs)[100:]
    assert np.max(err) < 1e-5
    # without the prediction the estimate lags by n samples
    lag = np.abs(xs[n + 1 : -n] - xs[1 : -2 * n])
    assert np.max(lag[:, 2:]) > 100 * np.max(err)


@pytest.mark.parametrize(("n", "sigma_v"), [(0, 0.0), (3, 0.0), (14, 0.0), (0, 0.5), (7, 0.5)])
def test_delay_is_identified_from_the_response_onset(robot, n, sigma_v):
    # at rest hanging, torque from t = 0; samples n periods late (the start until then),
    # exact angles, velocities with noise σ_v (which must not move the model's rollout)
    rng = np.random.default_rng(n)
    hang = np.concatenate([robot.energy_reference_q, [0.0, 0.0]])
    xs, taus = _truth(robot, 300, x0=hang)
    obs = StateObserver(robot, delay="onset")
    est = []
    for k in range(len(xs)):
        z = xs[max(k - n, 0)] + [0.0, 0.0, *rng.normal(0.0, 1.0, 2) * sigma_v]
        q, v = obs.update(k * DT, z[:2], z[2:], taus[k - 1] if k else None)
        est.append(np.concatenate([q, v]))
    assert obs.delay == pytest.approx(n * DT)
    if sigma_v == 0.0:
        assert np.max(np.abs(np.array(est) - xs)[n + 30 :]) < 1e-5


def test_policy_options_are_checked(robot):
    with pytest.raises(PolicyError, match="observer must be one of"):
        impctl.policy("acrobot_swingup_impulsive", robot=robot, observer="kalmann")
    with pytest.raises(PolicyError, match="observer_noise"):
        impctl.policy("acrobot_swingup_impulsive", robot=robot, observer_noise=(0.1, 0.0, 1.0))
    with pytest.raises(PolicyError, match="delay"):
        impctl.policy("acrobot_swingup_impulsive", robot=robot, delay=-0.01)
    with pytest.raises(PolicyError, match="onset"):
        impctl.policy("acrobot_swingup_impulsive", robot=robot, delay="auto")


def test_policy_with_observer_swings_up_through_noisy_velocities(robot):
    # σ_v = 0.125 rad/s on the velocities, exact angles, 2 ms ZOH: the raw-sample policy
    # stays in its first stages; the observer's reaches the upright under the linear
    # controller (RealAIGym's velocity-noise criterion, one value)
    from impctl.loop import run_loop

    rng = np.random.default_rng(3)
    pol = impctl.policy(
        "acrobot_swingup_impulsive",
        robot=robot,
        torque_limit=6.0,
        observer="model",
        delta=0.015,
        hold="feedback",
        stroke="deficit",
        alpha_max_deg=30.0,
        impulse_end="settled",
        deadbeat_fraction=0.5,
    )

    class Noisy:
        def get_control_output(self, x, t):
            return pol.get_control_output(np.asarray(x) + [0, 0, *rng.normal(0, 0.125, 2)], t)

    res = run_loop(robot, Noisy(), [-np.pi / 2, 0.0], [0.0, 0.0], 6.0, control_period=DT)
    assert pol.phase == "linear"
    q_end = res.q[-1]
    assert abs(np.angle(np.exp(1j * (q_end[0] - np.pi / 2)))) < 0.1
