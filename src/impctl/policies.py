"""Controllers as policies for any simulator or hardware loop: ``get_control_output(x, t)``.

Over 400 lines: the Policy's event tracking, impulse realisation (high-gain and saturated
pulses) and angle unwrapping share one per-call state machine; :func:`controller_policy` is a
thin constructor around it.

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
* **noise and delay** (``observer="model"``, ``delay=``): the controller, its guards and the
  pulses act on the model-based estimate of :mod:`impctl.state_observer` instead of the bare
  sample (after unwrapping).

A Policy wraps a (robot, controller) pair (:func:`controller_policy`); building one from a
swing-up scenario name is the runner floor's :func:`impctl.runners.policy.policy`, re-exported as
``impctl.policy("acrobot_xin_kaneda")``. The policy never calls impctl's simulator.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.angles import unwrap_near
from impctl.errors import PolicyError, StateError, UnknownOptionError
from impctl.events import crossed
from impctl.hybrid import (
    ActiveVelocityTarget,
    PassiveVelocityTarget,
    Reset,
    Terminate,
)
from impctl.state_observer import DEFAULT_NOISE, StateObserver
from impctl.torque_pulse import TorquePulse
from impctl.trajectory import RealisedImpulse

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "PolicyImpulse",
    "Policy",
    "POLICY_OPTIONS",
    "CONVENTIONS",
    "controller_policy",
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
    "convention",
    "control_period",
    "deadbeat_fraction",
    "observer",
    "observer_noise",
    "delay",
)
#: State conventions: ``"impctl"`` (the URDF's joint angles as they are) or ``"realaigym"``
#: (angles measured from the hanging configuration, the robot's energy reference: RealAIGym's
#: double pendulum has q = 0 hanging and q1 = π upright).
CONVENTIONS = ("impctl", "realaigym")
#: When a pulse ends: ``"tol"`` (|v_a − v_a,des| < tol, or the timeout) or ``"settled"``
#: (also as soon as the unsaturated law stops halving the error: its floor on this plant).
IMPULSE_ENDS = ("tol", "settled")
#: What the controller sees: ``"none"`` (each sample as it is) or ``"model"`` (the
#: predict-correct estimate of :class:`~impctl.state_observer.StateObserver`).
OBSERVERS = ("none", "model")


#: One impulse realised by a :class:`Policy` (kept as a name of this module).
PolicyImpulse = RealisedImpulse


class Policy:
    """A hybrid controller as ``get_control_output(x, t) -> tau`` (module docstring).

    Args:
        robot: The :class:`~impctl.robot.model.Robot` the controller is designed on.
        factory: Builds a fresh controller (called now and by :meth:`reset`).
        impulse_gain: k of the pulse law [1/s] (Eqs. 3.11, 4.3).
        torque_limit: Symmetric effort limit [N·m], one number for every actuator or one per
            actuator; pulses and continuous torques are clipped to it. Default: the URDF's
            ``<limit effort>`` of each actuated joint (``math.inf`` for none).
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
        convention: ``"impctl"``: ``x`` holds the URDF's angles. ``"realaigym"``: the angles of
            ``x`` are measured from the hanging configuration (the robot's energy reference,
            e.g. (−π/2, 0) for ``urdf/acrobot``), as in RealAIGym's double pendulum; velocities
            and torques are the same in both.
        control_period: Sample period [s] assumed when ``get_control_output`` is called
            without a time (``t=None``); None: ``t`` must be given.
        deadbeat_fraction: β of the pulse gain k_eff = min(k, β/Δt), 0 < β ≤ 1. β = 1 is the
            dead-beat gain. With one sample of delay the sampled law e⁺ = e − β e₋₁ has the
            poles z² − z + β = 0, on the unit circle at β = 1 (the pulse oscillates forever)
            and of modulus √β inside it: β = 0.5 damps them (|z| = 0.71) at the cost of a
            pulse that halves its error per sample instead of ending in one.
        observer: ``"none"``: the controller acts on each sample. ``"model"``: on the
            estimate of :class:`~impctl.state_observer.StateObserver` (one RK4 step of the
            model with the torque held since the previous sample, corrected by a steady-state
            Kalman gain), which smooths noisy velocities without lag on the model.
        observer_noise: (σ_q [rad], σ_v [rad/s], σ_a [rad/s²]) of the observer: sensor noise
            and the model's acceleration error (default
            :data:`~impctl.state_observer.DEFAULT_NOISE`).
        delay: Known measurement delay d [s]: each sample is of the state d ago, and the
            state now is predicted over d on the model with the torques sent since (with
            ``observer="none"`` the sample itself is predicted, unfiltered). 0: none.
            ``"onset"``: identified from the first response of a robot that starts at rest
            (:mod:`impctl.state_observer`).

    Attributes:
        impulses: The realised pulses, in order.
        events: (t, guard name, phase before) of every event fired.
        params: The scenario parameters (empty for a controller given directly).
        terminated: The controller asked to stop (e.g. the linear controller diverged); the
            policy then outputs zero torque.

    Raises:
        PolicyError: A non-positive gain, limit, tolerance, timeout or period, a
            ``deadbeat_fraction`` outside (0, 1], or an unknown convention.
    """

    def __init__(
        self,
        robot: Robot,
        factory: Callable[[], Any],
        *,
        impulse_gain: float = 1e4,
        torque_limit: float | ArrayLike | None = None,
        impulse_tol: float = 1e-3,
        impulse_timeout: float = 0.2,
        impulse_end: str = "tol",
        unwrap_angles: bool = True,
        convention: str = "impctl",
        control_period: float | None = None,
        deadbeat_fraction: float = 1.0,
        observer: str = "none",
        observer_noise: tuple[float, float, float] | None = None,
        delay: float | str = 0.0,
    ) -> None:
        if convention not in CONVENTIONS:
            raise PolicyError(
                f"convention must be one of {', '.join(CONVENTIONS)}, got {convention!r}"
            )
        if not (isinstance(deadbeat_fraction, (int, float)) and 0.0 < deadbeat_fraction <= 1.0):
            raise PolicyError(f"deadbeat_fraction must be in (0, 1], got {deadbeat_fraction!r}")
        if control_period is not None and not (
            isinstance(control_period, (int, float)) and 0.0 < control_period < math.inf
        ):
            raise PolicyError(f"control_period must be a number > 0 s, got {control_period!r}")
        if impulse_end not in IMPULSE_ENDS:
            raise PolicyError(
                f"impulse_end must be one of {', '.join(IMPULSE_ENDS)}, got {impulse_end!r}"
            )
        if observer not in OBSERVERS:
            raise PolicyError(f"observer must be one of {', '.join(OBSERVERS)}, got {observer!r}")
        self.impulse_end = impulse_end
        self.observer = observer
        self._observer: StateObserver | None = None
        if observer != "none" or delay != 0.0 or observer_noise is not None:
            self._observer = StateObserver(
                robot,
                noise=DEFAULT_NOISE if observer_noise is None else observer_noise,
                delay=delay,
                filter=observer != "none",
            )
        self.torque_limit = _torque_limits(robot, torque_limit)
        for name, val in (
            ("impulse_gain", impulse_gain),
            ("impulse_tol", impulse_tol),
            ("impulse_timeout", impulse_timeout),
        ):
            if not (isinstance(val, (int, float)) and val > 0):
                raise PolicyError(f"{name} must be a number > 0, got {val!r}")
        self.robot = robot
        self.factory = factory
        self.gain = float(impulse_gain)
        self.convention = convention
        self.control_period = None if control_period is None else float(control_period)
        self.deadbeat_fraction = float(deadbeat_fraction)
        self._offset = (
            np.asarray(robot.energy_reference_q, float).copy()
            if convention == "realaigym"
            else np.zeros(robot.nq)
        )
        self.tol = float(impulse_tol)
        self.timeout = float(impulse_timeout)
        self.unwrap_angles = bool(unwrap_angles)
        self._angles = np.asarray(_revolute_indices(robot), dtype=int)
        self.params: dict[str, Any] = {}
        self.reset()

    # ---------------------------------------------------------------- public
    def init(self) -> None:
        """Start afresh before a run (RealAIGym's ``AbstractController.init``): :meth:`reset`."""
        self.reset()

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
        self._pulse: TorquePulse | None = None
        self._queued: list[Reset] = []
        self._tau_prev: FloatArray | None = None
        self._err_prev = math.inf
        self._saturated = True
        self._observe = getattr(self.controller, "observe", None)
        if self._observer is not None:
            self._observer.reset()

    @property
    def phase(self) -> str:
        """``"impulse"`` during a pulse, ``"terminated"``, or the controller's phase."""
        if self.terminated:
            return "terminated"
        return "impulse" if self._pulse is not None else str(self.controller.phase)

    def get_control_output(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """Joint torques for the sampled state ``x = [q, v]`` at time ``t``.

        Args:
            x: State, shape (nq + nv,), URDF joint order [rad, rad/s]; angles in the policy's
                ``convention``.
            t: Time [s], non-decreasing between calls. None: the previous call's time plus
                ``control_period`` (0 at the first call).

        Returns:
            Generalized torques, shape (nv,) [N·m] (S τ: zero on passive joints).

        Raises:
            StateError: Wrong length or non-finite entries.
            PolicyError: Time ran backward, ``t`` omitted without a ``control_period``, or the
                controller requested a reset that a torque cannot realise (a velocity
                disturbance, a robot switch, locking joints).
        """
        if t is None:
            if self._t_prev is None:
                t = 0.0
            elif self.control_period is None:
                raise PolicyError(
                    "get_control_output(x) without t needs the policy option control_period [s]"
                )
            else:
                t = self._t_prev + self.control_period
        q, v = self._split(x)
        t = float(t)
        if self._t_prev is not None:
            if t < self._t_prev:
                raise PolicyError(f"time ran backward: t = {t} after t = {self._t_prev}")
            if t > self._t_prev:
                self._dt = t - self._t_prev
        self._t_prev = t
        if self._observer is not None:
            q, v = self._observer.update(t, q, v, self._tau_prev)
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
        if self._pulse is not None:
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
        q, v = arr[: self.robot.nq] + self._offset, arr[self.robot.nq :].copy()
        if self.unwrap_angles and self._q_prev is not None and self._angles.size:
            i = self._angles
            q[i] = unwrap_near(q[i], self._q_prev[i])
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
            if crossed(prev, val, d):  # the simulator's detection rule (impctl.events)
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
                pulse = TorquePulse.start(self.robot, r, t, q, v)
                if pulse.error(v) < self.tol:
                    continue  # already there
                self._pulse = pulse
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

    # ---------------------------------------------------------------- pulses
    def _pulse_over(self, t: float, v: FloatArray) -> bool:
        if self._pulse is None:
            return True
        err = self._pulse.error(v)
        prev, self._err_prev = self._err_prev, err
        if err < self.tol or t - self._pulse.t_start >= self.timeout:
            return True
        # the unsaturated law contracts the error by 1 − β per sample on the model: it has
        # settled when a sample does not get halfway there (½ for the dead-beat β = 1)
        ratio = 1.0 - 0.5 * min(self.deadbeat_fraction, self._k_dt())
        return self.impulse_end == "settled" and not self._saturated and err >= ratio * prev

    def _k_dt(self) -> float:
        """k_eff Δt of the pulse law (1 for the dead-beat gain)."""
        if self._dt is None:
            return self.deadbeat_fraction
        return min(self.gain * self._dt, self.deadbeat_fraction)

    def _finish_pulse(self, t: float, q: FloatArray, v: FloatArray) -> None:
        if self._pulse is not None:
            self.impulses.append(self._pulse.record(t, v, self._pulse.error(v) >= self.tol))
        self._pulse = None
        queued, self._queued = self._queued, []
        self._apply(queued, t, q, v)

    def _output(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        if self.terminated:
            return np.zeros(self.robot.nv)
        if self._pulse is not None:
            k = self.gain if self._dt is None else min(self.gain, self.deadbeat_fraction / self._dt)
            tau, self._saturated = self._pulse.torque(q, v, k, self.torque_limit)
        else:
            tau = np.clip(
                np.asarray(self.controller.torque(t, q, v), float).reshape(-1),
                -self.torque_limit,
                self.torque_limit,
            )
        return np.asarray(self.robot.S @ tau, float)


def _torque_limits(robot: Robot, torque_limit: float | ArrayLike | None) -> FloatArray:
    """Per-actuator effort limits [N·m], shape (na,): given, or the URDF's ``effort``.

    Raises:
        PolicyError: A limit that is not > 0, or the wrong number of them.
    """
    na = len(robot.active_idx)
    if torque_limit is None:
        eff = np.asarray(robot.effort_limit, float)[robot.active_idx]
        return np.where(eff > 0.0, eff, math.inf)
    arr = np.asarray(torque_limit, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.full(na, float(arr[0]))
    if arr.size != na or not np.all(arr > 0.0):
        raise PolicyError(
            f"torque_limit must be a number > 0 or {na} of them (one per actuator), "
            f"got {torque_limit!r}"
        )
    return arr


def _revolute_indices(robot: Robot) -> list[int]:
    """Configuration indices of revolute (angle) coordinates, one per revolute joint."""
    model = robot.model
    if model.nq != robot.nq:  # projected coordinates (mimic joints): no 1-to-1 joint map
        return []
    return [
        int(model.joints[j].idx_q)
        for j in range(1, model.njoints)
        if model.joints[j].nq == 1 and model.joints[j].shortname().startswith("JointModelR")
    ]


def controller_policy(obj: Any, **options: Any) -> Policy:
    """A :class:`Policy` for a ``(robot, controller)`` pair or a controller with ``robot``.

    Args:
        obj: A ``(robot, controller)`` pair, or a controller with a ``robot`` attribute — any
            :mod:`impctl.hybrid` controller (with ``start(t, q, v)`` if it has one);
            :meth:`Policy.reset` then cannot rebuild it, so pass a zero-argument factory in
            place of the controller to make ``reset`` start afresh.
        **options: The :class:`Policy` options (``POLICY_OPTIONS``).

    Raises:
        UnknownOptionError: An option that is not a policy option (lists the valid ones).
        PolicyError: An object that is neither a controller nor a factory, or a bad option.
    """
    unknown = tuple(sorted(k for k in options if k not in POLICY_OPTIONS))
    if unknown:
        raise UnknownOptionError(
            f"unknown policy options {', '.join(unknown)}; options are: "
            f"{', '.join(POLICY_OPTIONS)}",
            unknown,
            tuple(sorted(POLICY_OPTIONS)),
        )
    if isinstance(obj, tuple) and len(obj) == 2:
        robot, ctrl = obj
    else:
        robot, ctrl = getattr(obj, "robot", None), obj
    protocol = all(hasattr(ctrl, a) for a in ("torque", "guards", "on_guard"))
    if robot is None or not (protocol or callable(ctrl)):
        raise PolicyError(
            "a policy needs a swing-up scenario name, a Scenario, (robot, controller) or a "
            "controller with a robot attribute (torque, guards, on_guard)"
        )
    if protocol:
        return Policy(robot, lambda: ctrl, **options)
    return Policy(robot, ctrl, **options)  # a factory
