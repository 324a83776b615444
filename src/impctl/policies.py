"""Controllers as policies for any simulator or hardware loop: ``get_control_output(x, t)``.

Over 400 lines: the Policy's event tracking, impulse realisation (high-gain and saturated
pulses) and angle unwrapping share one per-call state machine; `scenario_controller`/`policy`
are thin constructors around it.

impctl's controllers are hybrid: their switches (pumping → rest-to-rest → linear) and impulse
requests happen in guard callbacks that :func:`impctl.simulate` locates exactly. A
:class:`Policy` runs the same controller on the bare samples a caller gives it (the convention
of RealAIGym's controllers):

* ``x = [q, v]`` in the URDF's joint order (robot coordinates), ``t`` in s; the return value is
  the generalized joint torque, shape (nv,), in the same order (zero on passive joints);
* **events**: the controller's guards are evaluated at every call; a guard fires when its sign
  changed between the previous call and this one in its direction (a value exactly on zero
  counts as crossed); of several, the one whose linear interpolation crosses first fires. The
  event happens at the caller's sample, not at the exact crossing;
* **impulses** (:class:`~impctl.hybrid.ActiveVelocityTarget`,
  :class:`~impctl.hybrid.PassiveVelocityTarget`) become torque pulses of the high-gain law of
  Eqs. (3.11), (4.3): v̇_a = −k_eff (v_a − v_a,des), passive rows free, saturated at
  ``torque_limit``, until |v_a − v_a,des| < ``impulse_tol`` or ``impulse_timeout``. Held over a
  sample period Δt, the law with k Δt > 2 diverges, so the gain used is k_eff = min(k, 1/Δt)
  (Δt measured between calls; 1/Δt is the dead-beat gain). The controller sees the end of the
  pulse as the end of its impulse (``on_reset_done``);
* **angles**: revolute coordinates are unwrapped between calls (each sample is moved by a
  multiple of 2π to the copy nearest the previous one), so a caller that wraps angles to
  [−π, π) gets the same torques as one that does not. Every law then sees a continuous angle,
  which is what the storage-function laws (3.37)–(3.38), (3.69) need: their k_p (θ2 − c) term
  and V count turns of the elbow. The linear controllers wrap the error themselves; energies,
  holding and rest-to-rest torques are 2π-periodic.

* **observations**: a controller with ``observe(t, q, v, tau)`` is given every sample (after
  unwrapping) with the torque held since the previous one, before its guards are evaluated —
  the hook of the adaptive swing-ups (``adapt=``, :mod:`impctl.swingup.adapt`).

:func:`policy` builds one from a swing-up scenario name (``impctl.policy("acrobot_xin_kaneda",
impulse_gain=1e4)``) or wraps a controller object. The policy never calls impctl's simulator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.errors import PolicyError, StateError
from impctl.hybrid import (
    ActiveVelocityTarget,
    PassiveVelocityTarget,
    Reset,
    Terminate,
)
from impctl.trajectory import RealisedImpulse

__all__ = [
    "PolicyImpulse",
    "Policy",
    "policy",
    "scenario_controller",
]

FloatArray = NDArray[np.float64]

#: Options of :func:`policy` that configure the policy rather than the scenario.
POLICY_OPTIONS = (
    "impulse_gain",
    "torque_limit",
    "impulse_tol",
    "impulse_timeout",
    "impulse_end",
    "unwrap_angles",
)
#: When a pulse ends: ``"tol"`` (|v_a − v_a,des| < tol, or the timeout) or ``"settled"``
#: (also as soon as the unsaturated law stops halving the error: its floor on this plant).
IMPULSE_ENDS = ("tol", "settled")


#: One impulse realised by a :class:`Policy` (kept as a name of this module).
PolicyImpulse = RealisedImpulse


class Policy:
    """A hybrid controller as ``get_control_output(x, t) -> tau`` (module docstring).

    Args:
        robot: The :class:`~impctl.robot.model.Robot` the controller is designed on.
        factory: Builds a fresh controller (called now and by :meth:`reset`).
        impulse_gain: k of the pulse law [1/s] (Eqs. 3.11, 4.3).
        torque_limit: Symmetric effort limit of every actuator [N·m]; pulses and continuous
            torques are clipped to it (∞: none).
        impulse_tol: End of a pulse when max |v_a − v_a,des| < tol [rad/s].
        impulse_timeout: Longest pulse [s].
        impulse_end: ``"tol"``: a pulse ends at ``impulse_tol`` or the timeout. ``"settled"``:
            it also ends when, unsaturated, the error of a sample is not below half the
            previous one's. The dead-beat law on a plant that differs from the model settles
            at |v_a − v_a,des| ≈ Δt·|δv̇_a| (δv̇_a the model's acceleration error; 0.009 rad/s
            for the Acrobot's elbow at 14 rad/s, ±5 % links, 1 ms), above a 1e-3 tolerance;
            held there until the timeout the pulse keeps v_a constant against the dynamics
            and does work (−33 J in 0.07 s on one perturbed Acrobot).
        unwrap_angles: Unwrap revolute coordinates between calls.

    Attributes:
        impulses: The realised pulses, in order.
        events: (t, guard name, phase before) of every event fired.
        params: The scenario parameters (empty for a controller given directly).
        terminated: The controller asked to stop (e.g. the linear controller diverged); the
            policy then outputs zero torque.

    Raises:
        PolicyError: A non-positive gain, limit, tolerance or timeout.
    """

    def __init__(
        self,
        robot: Any,
        factory: Callable[[], Any],
        *,
        impulse_gain: float = 1e4,
        torque_limit: float = math.inf,
        impulse_tol: float = 1e-3,
        impulse_timeout: float = 0.2,
        impulse_end: str = "tol",
        unwrap_angles: bool = True,
    ) -> None:
        if impulse_end not in IMPULSE_ENDS:
            raise PolicyError(
                f"impulse_end must be one of {', '.join(IMPULSE_ENDS)}, got {impulse_end!r}"
            )
        self.impulse_end = impulse_end
        for name, val in (
            ("impulse_gain", impulse_gain),
            ("torque_limit", torque_limit),
            ("impulse_tol", impulse_tol),
            ("impulse_timeout", impulse_timeout),
        ):
            if not (isinstance(val, (int, float)) and val > 0):
                raise PolicyError(f"{name} must be a number > 0, got {val!r}")
        self.robot = robot
        self.factory = factory
        self.gain = float(impulse_gain)
        self.torque_limit = float(torque_limit)
        self.tol = float(impulse_tol)
        self.timeout = float(impulse_timeout)
        self.unwrap_angles = bool(unwrap_angles)
        self._angles = np.asarray(_revolute_indices(robot), dtype=int)
        self.params: dict[str, Any] = {}
        self.reset()

    # ---------------------------------------------------------------- public
    def reset(self) -> None:
        """Forget every event and build a fresh controller (next call starts it)."""
        self.controller = self.factory()
        self.impulses: list[PolicyImpulse] = []
        self.events: list[tuple[float, str, str]] = []
        self.terminated = False
        self._started = False
        self._t_prev: float | None = None
        self._dt: float | None = None
        self._q_prev: FloatArray | None = None
        self._memory: dict[str, float] = {}
        self._memory_phase = ""
        self._target: FloatArray | None = None
        self._label = ""
        self._t_start = 0.0
        self._peak = 0.0
        self._queued: list[Reset] = []
        self._tau_prev: FloatArray | None = None
        self._err_prev = math.inf
        self._saturated = True
        self._observe = getattr(self.controller, "observe", None)

    @property
    def phase(self) -> str:
        """``"impulse"`` during a pulse, ``"terminated"``, or the controller's phase."""
        if self.terminated:
            return "terminated"
        return "impulse" if self._target is not None else str(self.controller.phase)

    def get_control_output(self, x: ArrayLike, t: float) -> FloatArray:
        """Joint torques for the sampled state ``x = [q, v]`` at time ``t``.

        Args:
            x: State, shape (nq + nv,), URDF joint order [rad, rad/s].
            t: Time [s], non-decreasing between calls.

        Returns:
            Generalized torques, shape (nv,) [N·m] (S τ: zero on passive joints).

        Raises:
            StateError: Wrong length or non-finite entries.
            PolicyError: Time ran backward, or the controller requested a reset that a torque
                cannot realise (a velocity disturbance, a robot switch, locking joints).
        """
        q, v = self._split(x)
        t = float(t)
        if self._t_prev is not None:
            if t < self._t_prev:
                raise PolicyError(f"time ran backward: t = {t} after t = {self._t_prev}")
            if t > self._t_prev:
                self._dt = t - self._t_prev
        self._t_prev = t
        if self._observe is not None:
            self._observe(t, q, v, self._tau_prev)
        tau = self._control(t, q, v)
        self._tau_prev = tau
        return tau

    def _control(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        if not self._started:
            self._started = True
            if hasattr(self.controller, "start"):
                self.controller.start(t, q, v)
            self._remember(t, q, v)
            return self._output(t, q, v)
        if self.terminated:
            return np.zeros(self.robot.nv)
        if self._target is not None:
            if self._pulse_over(t, v):
                self._finish_pulse(t, q, v)
            return self._output(t, q, v)
        fired = self._fired(t, q, v)
        if fired is not None:
            self.events.append((t, fired, self.phase))
            self._apply(list(self.controller.on_guard(fired, t, q, v)), t, q, v)
        return self._output(t, q, v)

    def __call__(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """``get_control_output`` with the (t, q, v) order of impctl's dynamics callables."""
        return self.get_control_output(np.concatenate([q, v]), t)

    # ---------------------------------------------------------------- samples
    def _split(self, x: ArrayLike) -> tuple[FloatArray, FloatArray]:
        arr = np.asarray(x, dtype=float).reshape(-1)
        n = self.robot.nq + self.robot.nv
        if arr.shape[0] != n:
            raise StateError(
                f"x must have {n} entries [q ({self.robot.nq}), v ({self.robot.nv})], "
                f"got {arr.shape[0]}"
            )
        if not np.all(np.isfinite(arr)):
            raise StateError("x contains NaN or infinity")
        q, v = arr[: self.robot.nq].copy(), arr[self.robot.nq :].copy()
        if self.unwrap_angles and self._q_prev is not None and self._angles.size:
            i = self._angles
            q[i] = q[i] - 2 * np.pi * np.round((q[i] - self._q_prev[i]) / (2 * np.pi))
        self._q_prev = q
        return q, v

    # ---------------------------------------------------------------- events
    def _guard_values(self, t: float, q: FloatArray, v: FloatArray) -> dict[str, tuple[float, int]]:
        return {g.name: (float(g.fn(t, q, v)), int(g.direction)) for g in self.controller.guards()}

    def _remember(self, t: float, q: FloatArray, v: FloatArray) -> None:
        self._memory = {k: val for k, (val, _) in self._guard_values(t, q, v).items()}
        self._memory_phase = str(self.controller.phase)

    def _fired(self, t: float, q: FloatArray, v: FloatArray) -> str | None:
        now = self._guard_values(t, q, v)
        if str(self.controller.phase) != self._memory_phase:
            self._remember(t, q, v)
            return None
        best, first = None, math.inf
        for name, (val, d) in now.items():
            prev = self._memory.get(name)
            if prev is None or not math.isfinite(prev) or not math.isfinite(val):
                continue
            up = prev < 0.0 <= val
            down = prev > 0.0 >= val
            if (d > 0 and up) or (d < 0 and down) or (d == 0 and (up or down)):
                frac = prev / (prev - val) if prev != val else 0.0
                if frac < first:
                    best, first = name, frac
        self._memory = {k: val for k, (val, _) in now.items()}
        return best

    def _apply(self, resets: list[Reset], t: float, q: FloatArray, v: FloatArray) -> None:
        """Start a pulse at the first velocity target; the rest waits until it ends."""
        for i, r in enumerate(resets):
            if isinstance(r, Terminate):
                self.terminated = True
                return
            if isinstance(r, (ActiveVelocityTarget, PassiveVelocityTarget)):
                target = self._active_target(r, q, v)
                if np.max(np.abs(v[self.robot.active_idx] - target)) < self.tol:
                    continue  # already there
                self._target = target
                self._label = r.label
                self._t_start = t
                self._peak = 0.0
                self._err_prev = math.inf
                self._saturated = True
                self._queued = resets[i + 1 :]
                return
            raise PolicyError(
                f"the controller requested {type(r).__name__} ({getattr(r, 'label', '')}); a "
                "policy realises only velocity targets (impulses) and Terminate by torque"
            )
        if hasattr(self.controller, "on_reset_done"):
            self.controller.on_reset_done(t, q, v)
        self._remember(t, q, v)

    def _active_target(self, r: Reset, q: FloatArray, v: FloatArray) -> FloatArray:
        if isinstance(r, ActiveVelocityTarget):
            return np.asarray(r.v_active, float).reshape(-1)
        from impctl.impulse import jump_from_passive_velocities, partition

        assert isinstance(r, PassiveVelocityTarget)
        part = partition(self.robot.mass_matrix(q), self.robot.passive_idx, self.robot.active_idx)
        pj = jump_from_passive_velocities(part, v, r.v_passive)
        return np.asarray(pj.v_plus, float)[self.robot.active_idx]

    # ---------------------------------------------------------------- pulses
    def _pulse_error(self, v: FloatArray) -> float:
        if self._target is None:
            return 0.0
        return float(np.max(np.abs(v[self.robot.active_idx] - self._target)))

    def _pulse_over(self, t: float, v: FloatArray) -> bool:
        err = self._pulse_error(v)
        prev, self._err_prev = self._err_prev, err
        if err < self.tol or t - self._t_start >= self.timeout:
            return True
        return self.impulse_end == "settled" and not self._saturated and err >= 0.5 * prev

    def _finish_pulse(self, t: float, q: FloatArray, v: FloatArray) -> None:
        assert self._target is not None
        err = self._pulse_error(v)
        self.impulses.append(
            PolicyImpulse(
                self._t_start,
                self._label,
                t - self._t_start,
                self._peak,
                tuple(self._target.tolist()),
                err,
                err >= self.tol,
            )
        )
        self._target = None
        queued, self._queued = self._queued, []
        self._apply(queued, t, q, v)

    def _pulse_torque(self, q: FloatArray, v: FloatArray) -> FloatArray:
        from impctl.swingup.holding import torque_for_active_acceleration

        assert self._target is not None
        k = self.gain if self._dt is None else min(self.gain, 1.0 / self._dt)
        va = v[self.robot.active_idx]
        return torque_for_active_acceleration(self.robot, q, v, -k * (va - self._target))

    def _output(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        if self.terminated:
            return np.zeros(self.robot.nv)
        if self._target is not None:
            raw = self._pulse_torque(q, v)
            tau = np.clip(raw, -self.torque_limit, self.torque_limit)
            self._saturated = bool(np.any(tau != raw))
            self._peak = max(self._peak, float(np.max(np.abs(tau))))
        else:
            tau = np.clip(
                np.asarray(self.controller.torque(t, q, v), float).reshape(-1),
                -self.torque_limit,
                self.torque_limit,
            )
        return np.asarray(self.robot.S @ tau, float)


def _revolute_indices(robot: Any) -> list[int]:
    """Configuration indices of revolute (angle) coordinates, one per revolute joint."""
    model = robot.model
    if model.nq != robot.nq:  # projected coordinates (mimic joints): no 1-to-1 joint map
        return []
    return [
        int(model.joints[j].idx_q)
        for j in range(1, model.njoints)
        if model.joints[j].nq == 1 and model.joints[j].shortname().startswith("JointModelR")
    ]


def scenario_controller(scenario: Any, **overrides: Any) -> Any:
    """The controller of a swing-up scenario (:class:`~impctl.runners.swingup.SwingUp`).

    Args:
        scenario: Scenario name, path or :class:`~impctl.runners.scenario.Scenario`.
        **overrides: Scenario parameters (e.g. ``handover="roa"``, ``torque_limit=125``).

    Raises:
        ScenarioError: Not a swing-up scenario, or bad parameters.
    """
    from impctl.runners.swingup import build_swingup

    return build_swingup(scenario, **overrides)


def policy(scenario_or_controller: Any, **overrides: Any) -> Policy:
    """A :class:`Policy` for a swing-up scenario or for a controller.

    Args:
        scenario_or_controller: A swing-up scenario (name, path or
            :class:`~impctl.runners.scenario.Scenario`); or a ``(robot, controller)`` pair / a
            controller with a ``robot`` attribute — any :mod:`impctl.hybrid` controller
            (with ``start(t, q, v)`` if it has one); :meth:`Policy.reset` then cannot rebuild
            it, so pass a zero-argument factory in place of the controller to make
            ``reset`` start afresh.
        **overrides: The policy options ``impulse_gain``, ``torque_limit``, ``impulse_tol``,
            ``impulse_timeout``, ``impulse_end``, ``unwrap_angles``; for a scenario, every
            other keyword is a scenario parameter (``handover="roa"``, ``alpha_deg=4`` ...).
            ``torque_limit`` is also passed to the scenario (it bounds the linear torque in
            the ROA check).

    Raises:
        PolicyError: Bad policy option, or an object that is neither a scenario nor a
            controller.
        ScenarioError: Bad scenario or scenario parameter.
    """
    opts = {k: overrides.pop(k) for k in list(overrides) if k in POLICY_OPTIONS}
    from impctl.runners.scenario import Scenario

    if isinstance(scenario_or_controller, (str, Scenario)) or hasattr(
        scenario_or_controller, "__fspath__"
    ):
        sc = scenario_or_controller
        params: Mapping[str, Any] = dict(overrides)
        if "torque_limit" in opts:
            params = {**params, "torque_limit": opts["torque_limit"]}
        first = scenario_controller(sc, **params)

        def factory() -> Any:
            nonlocal first
            if first is not None:
                ctrl, first = first.controller, None
                return ctrl
            return scenario_controller(sc, **params).controller

        robot, sc_params = first.robot, dict(first.params)
        pol = Policy(robot, factory, **opts)
        pol.params = sc_params
        return pol
    if overrides:
        raise PolicyError(
            f"unknown policy options {', '.join(sorted(overrides))}; options are: "
            f"{', '.join(POLICY_OPTIONS)}"
        )
    obj = scenario_or_controller
    if isinstance(obj, tuple) and len(obj) == 2:
        robot, ctrl = obj
    else:
        robot, ctrl = getattr(obj, "robot", None), obj
    if (
        robot is None
        or not all(hasattr(ctrl, a) for a in ("torque", "guards", "on_guard"))
        and not callable(ctrl)
    ):
        raise PolicyError(
            "policy() needs a swing-up scenario name, a Scenario, (robot, controller) or a "
            "controller with a robot attribute (torque, guards, on_guard)"
        )
    if all(hasattr(ctrl, a) for a in ("torque", "guards", "on_guard")):
        return Policy(robot, lambda: ctrl, **opts)
    return Policy(robot, ctrl, **opts)  # a factory
