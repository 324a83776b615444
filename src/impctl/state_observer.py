"""A model-based state observer for sampled [q, v]: predict with the dynamics, correct.

A policy in someone else's loop gets one sample x_k = [q, v] per period Δt, possibly noisy
(velocities from differentiated encoders are the noisy part) and possibly late (a measurement
delay d). The robot's dynamics and the torque the policy itself has held since the previous
sample say where the state went; :class:`StateObserver` combines that prediction with the
sample:

* **predict**: x̂⁻_k = Φ(x̂_{k−1}, τ_{k−1}, Δt), one RK4 step of M(q) v̇ + h(q, v) = τ
  (:meth:`~impctl.robot.model.Robot.forward_dynamics`) with the torque held (ZOH);
* **correct**: x̂_k = x̂⁻_k + K (z_k − x̂⁻_k), per joint, with K the steady-state Kalman gain of
  the prediction error as a double integrator driven by white acceleration noise
  (e_{k+1} = F e_k + w, F = [[1, Δt], [0, 1]],
  Q = σ_a² [[Δt⁴/4, Δt³/2], [Δt³/2, Δt²]]) measured in both coordinates (H = I,
  R = diag(σ_q², σ_v²)). σ_a is how wrong the model's acceleration may be (parameter errors,
  torque noise, pushes); σ_q and σ_v the sensors' noise. The torque is known, so the prediction
  carries no lag; what the correction lags behind is only the model's acceleration error;
* **delay** (optional): when each sample is d = n Δt old, the estimate above is of x(t − d),
  and the current state is predicted from it by n more RK4 steps with the n torques sent
  since then (the measurement-delay compensation of a Smith predictor, on the nonlinear model);
* **delay identified at the start** (``delay="onset"``): a robot that starts at rest moves
  when the policy's first torques reach it, and the samples show it n periods after the model
  does. The model's own response is rolled out from the first sample's angles at rest with
  the torques sent;
  the first sample whose angles leave the start by more than 3 σ_q (at least 1e-9 rad) and the
  first rollout step that does give n = k_measured − k_model ≥ 0, and the samples so far are
  filtered again with that delay. Until then the delay is taken as 0; a robot that moves
  before the model says it should (it did not start at rest) keeps 0.

With ``filter=False`` the gain is K = I: the sample is taken as it is and only the delay
prediction runs.
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from impctl.errors import PolicyError

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = ["StateObserver", "steady_state_gain"]

FloatArray = NDArray[np.float64]

#: Default noise levels (σ_q [rad], σ_v [rad/s], σ_a [rad/s²]): a 16-bit encoder's step
#: (2π/2¹⁶ ≈ 1e-4 rad), a differentiated velocity of 0.1 rad/s, and a model acceleration error
#: of 10 rad/s² (1 N·m on a link of 0.1 kg·m²).
DEFAULT_NOISE = (1e-4, 0.1, 10.0)


def steady_state_gain(dt: float, sigma_q: float, sigma_v: float, sigma_a: float) -> FloatArray:
    """The steady-state Kalman gain of one joint's [q, v] error, shape (2, 2).

    P⁻ is the stabilising solution of the filter's discrete algebraic Riccati equation
    P⁻ = F (P⁻ − P⁻ (P⁻ + R)⁻¹ P⁻) Fᵀ + Q (``scipy.linalg.solve_discrete_are``) of the model in
    the module docstring, and K = P⁻ (P⁻ + R)⁻¹.

    Args:
        dt: Sample period Δt [s].
        sigma_q: Position noise σ_q [rad] (> 0).
        sigma_v: Velocity noise σ_v [rad/s] (> 0).
        sigma_a: Acceleration (model) noise σ_a [rad/s²] (> 0).

    Returns:
        K with x̂ = x̂⁻ + K (z − x̂⁻) for x = [q, v] of one joint.
    """
    from scipy.linalg import solve_discrete_are

    F = np.array([[1.0, dt], [0.0, 1.0]])
    Q = sigma_a**2 * np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]])
    R = np.diag([sigma_q**2, sigma_v**2])
    Pm = solve_discrete_are(F.T, np.eye(2), Q, R)
    return np.asarray(np.linalg.solve((Pm + R).T, Pm.T).T, float)


class StateObserver:
    """Predict-correct estimate of [q, v] from samples and the torques held (module docstring).

    Args:
        robot: The model (:class:`~impctl.robot.model.Robot`).
        noise: (σ_q [rad], σ_v [rad/s], σ_a [rad/s²]), each > 0.
        delay: Measurement delay d [s] (≥ 0): each sample is of the state d ago; the estimate
            is predicted over it with the torques sent since. ``"onset"``: identified from
            the start (module docstring), for a robot that starts at rest.
        filter: Correct by the Kalman gain (True) or take each sample as it is (False: K = I;
            only the delay prediction then acts).

    Raises:
        PolicyError: A noise level that is not > 0, or a negative delay.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        noise: tuple[float, float, float] = DEFAULT_NOISE,
        delay: float | str = 0.0,
        filter: bool = True,
    ) -> None:
        vals = tuple(noise)
        if len(vals) != 3 or not all(
            isinstance(s, (int, float)) and 0.0 < s < math.inf for s in vals
        ):
            raise PolicyError(
                "observer_noise must be three numbers > 0 (σ_q [rad], σ_v [rad/s], "
                f"σ_a [rad/s²]), got {noise!r}"
            )
        self.identify_delay = delay == "onset"
        if not self.identify_delay and not (
            isinstance(delay, (int, float)) and 0.0 <= delay < math.inf
        ):
            raise PolicyError(f"delay must be a number ≥ 0 s or 'onset', got {delay!r}")
        if robot.nq != robot.nv:
            raise PolicyError(
                f"the state observer integrates q̇ = v and needs nq = nv (got nq = {robot.nq}, "
                f"nv = {robot.nv})"
            )
        self.robot = robot
        self.noise = (float(vals[0]), float(vals[1]), float(vals[2]))
        self._delay_given = 0.0 if isinstance(delay, str) else float(delay)
        self.delay = self._delay_given
        self.filter = bool(filter)
        self._gains: dict[float, FloatArray] = {}
        self.reset()

    def reset(self) -> None:
        """Forget the estimate and the torque history."""
        self._x: FloatArray | None = None  # estimate of x(t − d)
        self._t: float | None = None
        self._taus: deque[FloatArray] = deque()
        self._out: tuple[FloatArray, FloatArray] | None = None
        self.delay = self._delay_given
        #: onset identification: the samples so far (t, q, v, τ), the model's rollout, the
        #: first moving sample of each; None once decided
        self._onset: dict[str, Any] | None = (
            {"log": [], "x": None, "k_model": None, "k_meas": None} if self.identify_delay else None
        )

    def gain(self, dt: float) -> FloatArray:
        """K for the period ``dt``, shape (2, 2) (I without ``filter``); cached per period."""
        if not self.filter:
            return np.eye(2)
        key = round(dt, 12)
        if key not in self._gains:
            self._gains[key] = steady_state_gain(dt, *self.noise)
        return self._gains[key]

    def delay_samples(self, dt: float) -> int:
        """The samples n = round(d / Δt) a measurement is late."""
        return int(round(self.delay / dt)) if self.delay > 0.0 else 0

    def update(
        self, t: float, q: FloatArray, v: FloatArray, tau_prev: FloatArray | None
    ) -> tuple[FloatArray, FloatArray]:
        """The estimate of the current [q, v] from the sample at ``t``.

        Args:
            t: Time of the sample [s], non-decreasing.
            q: Measured configuration, shape (nq,) (angles already unwrapped).
            v: Measured velocity, shape (nv,).
            tau_prev: Generalized torque held since the previous sample, shape (nv,)
                (None at the first sample).

        Returns:
            (q̂, v̂) at ``t``, shapes (nq,), (nv,).
        """
        if self._onset is not None:
            return self._update_onset(self._onset, t, q, v, tau_prev)
        return self._update(t, q, v, tau_prev)

    def _update_onset(
        self,
        on: dict[str, Any],
        t: float,
        q: FloatArray,
        v: FloatArray,
        tau_prev: FloatArray | None,
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`update` while the delay is being identified (module docstring)."""
        nq = self.robot.nq
        log = on["log"]
        log.append((t, q.copy(), v.copy(), None if tau_prev is None else tau_prev.copy()))
        k = len(log) - 1
        if on["x"] is None:  # the premise: at rest (a noisy velocity would move the rollout)
            on["x"] = np.concatenate([q, np.zeros(self.robot.nv)]).astype(float)
        elif t > log[-2][0]:
            tau = np.zeros(self.robot.nv) if tau_prev is None else tau_prev
            on["x"] = self._step(on["x"], tau, t - log[-2][0])
        q0 = log[0][1]
        thr = max(3.0 * self.noise[0], 1e-9)
        if on["k_model"] is None and np.max(np.abs(on["x"][:nq] - q0)) > thr:
            on["k_model"] = k
        if on["k_meas"] is None and np.max(np.abs(q - q0)) > thr:
            on["k_meas"] = k
        if on["k_meas"] is None:
            return self._update(t, q, v, tau_prev)
        self._onset = None
        n = 0 if on["k_model"] is None else max(on["k_meas"] - on["k_model"], 0)
        if n == 0:
            return self._update(t, q, v, tau_prev)
        dt = (log[-1][0] - log[0][0]) / k
        self.delay = n * dt
        self._x, self._t, self._out = None, None, None
        self._taus.clear()
        for tk, qk, vk, tk_prev in log:  # the samples so far again, with the delay
            out = self._update(tk, qk, vk, tk_prev)
        return out

    def _update(
        self, t: float, q: FloatArray, v: FloatArray, tau_prev: FloatArray | None
    ) -> tuple[FloatArray, FloatArray]:
        nq = self.robot.nq
        z = np.concatenate([q, v]).astype(float)
        if self._x is None or self._t is None:
            self._x, self._t = z, t
            self._out = (z[:nq].copy(), z[nq:].copy())
        if t <= self._t and self._out is not None:  # the first sample, or one repeated
            return self._out[0].copy(), self._out[1].copy()
        dt = t - self._t
        self._t = t
        n = self.delay_samples(dt)
        zero = np.zeros(self.robot.nv)
        self._taus.append(zero if tau_prev is None else np.asarray(tau_prev, float))
        while len(self._taus) > n + 1:
            self._taus.popleft()
        # the torque held over the step that ended at the (delayed) sample's time
        tau_old = self._taus[0] if len(self._taus) == n + 1 else zero
        x_pred = self._step(self._x, tau_old, dt)
        K = self.gain(dt)
        e = z - x_pred
        eq, ev = e[:nq], e[nq:]
        x = x_pred.copy()
        x[:nq] += K[0, 0] * eq + K[0, 1] * ev
        x[nq:] += K[1, 0] * eq + K[1, 1] * ev
        self._x = x
        self._out = self._predict_ahead(x, dt, nq)
        return self._out[0].copy(), self._out[1].copy()

    def _predict_ahead(self, x: FloatArray, dt: float, nq: int) -> tuple[FloatArray, FloatArray]:
        """x̂(t) from x̂(t − d): n RK4 steps with the torques sent since."""
        n = self.delay_samples(dt)
        if n == 0:
            return x[:nq].copy(), x[nq:].copy()
        sent = list(self._taus)[1:] if len(self._taus) == n + 1 else list(self._taus)
        sent = [np.zeros(self.robot.nv)] * (n - len(sent)) + sent
        y = x
        for tau in sent:
            y = self._step(y, tau, dt)
        return y[:nq].copy(), y[nq:].copy()

    def _step(self, x: FloatArray, tau: FloatArray, dt: float) -> FloatArray:
        """One RK4 step of ẋ = [v, M⁻¹(τ − h)] with τ held."""
        nq = self.robot.nq
        fd = self.robot.forward_dynamics

        def f(y: FloatArray) -> FloatArray:
            return np.concatenate([y[nq:], fd(y[:nq], y[nq:], tau)])

        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        return np.asarray(x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), float)
