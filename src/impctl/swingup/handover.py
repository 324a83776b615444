"""Robust hand-over to the linear stabiliser: switch only inside its verified ROA estimate.

Over 400 lines: the ROA-verified hand-over: level estimates by V̇ and by simulation, rollout
checks and the switching controller are one rule (Ch. 4 applied to Ch. 2-3).

The swing-ups of Chapters 2–3 switch to the linear controller at an exact event of the ideal
hybrid system (the potential-energy maximum of Sec. 3.3.2 step 3, or a capture measure for the
storage-function laws). With finite impulses, sampled control or model error the state at that
event can lie outside the linear controller's region of attraction, and the linear controller
diverges. Chapter 4's tool decides the switch instead:

* the linear controller τ = τ_eq − K x̃ about the upright equilibrium (LQR of
  :func:`impctl.swingup.staged.upright_lqr`) and the quadratic Lyapunov function
  V = x̃ᵀ P x̃ with A_clᵀ P + P A_cl = −I (Eqs. 4.19–4.20, Q = I);
* the ROA estimate Ω_c = {V ≤ c} (Secs. 4.3, 4.5) with c the largest level on which V̇ < 0
  along the *nonlinear* closed loop, torque saturated at the effort limit
  (:func:`verified_level`): the first level with V̇ ≥ 0 is bracketed along random rays, the
  minimum over rays is shrunk until a second, independent set of samples of Ω_c (inside, not
  only on the boundary) has V̇ < 0 everywhere;
* :class:`RoaHandover` wraps a :class:`~impctl.swingup.staged.StagedController` whose last
  stage is the linear one: it enters the linear stage as soon as V < ``enter_fraction`` · c
  (from any regulation stage), refuses the swing-up's own switch when V > c, and leaves the
  linear stage for the regulation stage ``regulate_from`` when V rises above c (hysteresis:
  enter at a fraction of c, leave at c). Outside Ω_c the swing-up keeps pumping/regulating.
  Because Ω_c of a quadratic V is small next to the simulated region of attraction, a state
  outside Ω_c is also accepted (``rollout``) when a simulation of the nominal linear loop from
  it converges — tested at the swing-up's own switch and, every ``probe_interval`` s, while
  V < ``probe_factor`` · c.

The sampling of Ω_c, the check of V̇ on it and the rollout test are those of the ROA maps
(:mod:`impctl.roa.level_set`); this module adds the searches for the level c.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from impctl.errors import HandoverError
from impctl.hybrid import Guard, Reset
from impctl.linear import LinearStateFeedback, linearize, lyapunov_matrix
from impctl.roa.level_set import closed_loop_rhs, ellipsoid_states, rollout_converges, vdot_check

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "UprightRoa",
    "verified_level",
    "simulated_level",
    "upright_roa",
    "RoaHandover",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class UprightRoa:
    """Ω_c = {V ≤ c} of a linear state feedback, V = x̃ᵀ P x̃ (Eqs. 4.19–4.20).

    Attributes:
        feedback: The linear controller (its ``error`` wraps angles).
        P: Lyapunov matrix, shape (2n, 2n).
        level: c, the verified level.
        enter_fraction: The hand-over enters the linear controller when V < fraction · c.
        torque_limit: Effort limit used in the verification [N·m] (∞: none).
    """

    feedback: LinearStateFeedback
    P: FloatArray
    level: float
    enter_fraction: float = 0.5
    torque_limit: float = math.inf

    def V(self, q: FloatArray, v: FloatArray) -> float:  # noqa: N802 - the seed's symbol
        """V = x̃ᵀ P x̃ (angles wrapped about the equilibrium)."""
        x = self.feedback.error(q, v)
        return float(x @ self.P @ x)

    @property
    def enter_level(self) -> float:
        """Fraction · c."""
        return self.enter_fraction * self.level


def _vdot(
    robot: Robot, fb: LinearStateFeedback, P: FloatArray, limit: float
) -> Callable[[FloatArray], float]:
    """V̇(x̃) = 2 x̃ᵀ P ẋ of the saturated closed loop (:func:`closed_loop_rhs`)."""
    f = closed_loop_rhs(robot, fb, limit)
    return lambda x: float(2.0 * x @ P @ f(x, 0.0))


def verified_level(
    robot: Robot,
    feedback: LinearStateFeedback,
    P: FloatArray,
    *,
    torque_limit: float = math.inf,
    n_rays: int = 200,
    n_check: int = 2000,
    rng_seed: int = 0,
) -> float:
    """The largest sampled level c with V̇ < 0 on Ω_c without 0 (Sec. 4.3's ROA estimate).

    Along ``n_rays`` random directions the first level with V̇ ≥ 0 is located on a geometric
    grid of 160 levels from 1e-4 to 1e4 and refined by bisection; c is the minimum over the
    rays. Then ``n_check`` further states (half on the boundary V = c, half uniform inside)
    are checked; if any has V̇ ≥ 0, c is shrunk by 10 % and the check repeated. The level
    returned is 0.8 × the one that passed: a margin for thin sets of directions that no
    sample hit (a fresh set of 400 boundary samples found V̇ > 0 without it).

    Args:
        robot: The :class:`~impctl.robot.model.Robot` (the model the controller is designed on).
        feedback: The linear controller.
        P: Lyapunov matrix, shape (2n, 2n), positive definite.
        torque_limit: Symmetric saturation of the linear torque in the check [N·m].
        n_rays: Rays of the first pass.
        n_check: Samples of the verification pass.
        rng_seed: Seed of ``np.random.default_rng``.

    Returns:
        c > 0.

    Raises:
        HandoverError: P is not positive definite or no level passes.
    """
    P = np.asarray(P, float)
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError as exc:
        raise HandoverError("the Lyapunov matrix P is not positive definite") from exc
    if not torque_limit > 0:
        raise HandoverError(f"torque_limit must be > 0, got {torque_limit}")
    rng = np.random.default_rng(rng_seed)
    dim = P.shape[0]
    Linv_t = np.linalg.inv(L).T  # x = L⁻ᵀ z has V = |z|²
    levels = np.geomspace(1e-4, 1e4, 160)
    vdot = _vdot(robot, feedback, P, torque_limit)
    c = math.inf
    for z in rng.normal(size=(n_rays, dim)):
        d = Linv_t @ (z / np.linalg.norm(z))  # V(d) = 1
        prev = 0.0
        for lv in levels:
            if lv >= c:
                break
            if vdot(math.sqrt(lv) * d) >= 0.0:
                lo, hi = prev, lv
                for _ in range(20):
                    mid = 0.5 * (lo + hi)
                    if vdot(math.sqrt(mid) * d) >= 0.0:
                        hi = mid
                    else:
                        lo = mid
                c = min(c, lo)
                break
            prev = lv
    if not math.isfinite(c):
        c = float(levels[-1])
    for _ in range(60):
        # half on the boundary V = c, where V̇ ≥ 0 first appears
        pts = ellipsoid_states(P, c, n_check, rng, n_boundary=n_check // 2)
        if vdot_check(vdot, pts, stop_at_violation=True).holds:
            return float(0.8 * c)  # margin for directions no sample hit
        c *= 0.9
    raise HandoverError("no level of V passes the sampled check V̇ < 0")


def simulated_level(
    robot: Robot,
    feedback: LinearStateFeedback,
    P: FloatArray,
    *,
    torque_limit: float = math.inf,
    horizon: float = 6.0,
    n_rays: int = 64,
    n_check: int = 200,
    rng_seed: int = 0,
) -> float:
    """The largest sampled level c with Ω_c inside the simulated region of attraction.

    Sec. 4.4 decides membership of the region of attraction by simulation ("using numerical
    simulations, it was ascertained to be outside the R_A"); here the same test bounds a level
    set of V. Along ``n_rays`` random directions (uniform on the ellipsoid V = 1) the level
    where the closed loop (torque saturated at ``torque_limit``) stops converging within
    ``horizon`` s is bracketed on a geometric grid and refined by bisection; c is the minimum
    over rays. ``n_check`` states uniform in Ω_c must then all converge, else c shrinks by 20 %.

    Returns:
        c > 0.

    Raises:
        HandoverError: P not positive definite, or no level passes.
    """
    P = np.asarray(P, float)
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError as exc:
        raise HandoverError("the Lyapunov matrix P is not positive definite") from exc
    rng = np.random.default_rng(rng_seed)
    dim = P.shape[0]
    Linv_t = np.linalg.inv(L).T
    levels = np.geomspace(1e-3, 1e4, 29)
    c = math.inf
    for z in rng.normal(size=(n_rays, dim)):
        d = Linv_t @ (z / np.linalg.norm(z))
        prev = 0.0
        for lv in levels:
            if lv >= c:
                break
            if not rollout_converges(robot, feedback, P, math.sqrt(lv) * d, torque_limit, horizon):
                lo, hi = prev, lv
                for _ in range(6):
                    mid = math.sqrt(lo * hi) if lo > 0 else 0.5 * hi
                    if rollout_converges(
                        robot, feedback, P, math.sqrt(mid) * d, torque_limit, horizon
                    ):
                        lo = mid
                    else:
                        hi = mid
                c = min(c, lo)
                break
            prev = lv
    if not math.isfinite(c):
        c = float(levels[-1])
    for _ in range(30):
        if c <= 0.0:
            break
        pts = ellipsoid_states(P, c, n_check, rng)
        if all(rollout_converges(robot, feedback, P, x, torque_limit, horizon) for x in pts):
            return float(c)
        c *= 0.8
    raise HandoverError("no level of V passes the simulated region-of-attraction check")


ROA_METHODS = ("simulation", "vdot")
#: When the linear stage is left: V above the exit level (the seed's hysteresis), or that and
#: the rollout test failing from the state there.
ROA_EXITS = ("level", "rollout")
_LEVELS: dict[tuple[Any, ...], float] = {}  # verified levels already computed in this process


def upright_roa(
    robot: Robot,
    feedback: LinearStateFeedback,
    *,
    torque_limit: float = math.inf,
    enter_fraction: float = 0.5,
    method: str = "simulation",
    rng_seed: int = 0,
) -> UprightRoa:
    """Ω_c of ``feedback`` with P from Eq. (4.20), Q = I.

    Args:
        robot: The model the controller is designed on.
        feedback: The linear controller.
        torque_limit: Saturation of the linear torque [N·m].
        enter_fraction: Hand-over enters the linear controller below fraction · c.
        method: ``"simulation"`` (:func:`simulated_level`, default) or ``"vdot"``
            (:func:`verified_level`: V̇ < 0 on Ω_c; sound for the nominal continuous loop but
            far smaller — 0.137 against 0.72 (simulated, 125 N·m) for the Acrobot of
            Eq. 3.32, because P of Eq. 4.20 is ill-conditioned, eigenvalues 0.03 … 2.2e3).
        rng_seed: Seed of the samples.

    Raises:
        HandoverError: ``enter_fraction`` not in (0, 1], unknown method, or no level verifies.
    """
    if not 0.0 < enter_fraction <= 1.0:
        raise HandoverError(f"enter_fraction must be in (0, 1], got {enter_fraction}")
    if method not in ROA_METHODS:
        raise HandoverError(f"method must be one of {', '.join(ROA_METHODS)}, got {method!r}")
    if not torque_limit > 0:
        raise HandoverError(f"torque_limit must be > 0, got {torque_limit}")
    A, B = linearize(robot, feedback.q_eq, feedback.tau_eq)
    P = lyapunov_matrix(A - B @ feedback.K, np.eye(A.shape[0]))
    key = (robot.description_hash(), feedback.K.tobytes(), float(torque_limit), method, rng_seed)
    if key in _LEVELS:
        return UprightRoa(feedback, P, _LEVELS[key], float(enter_fraction), float(torque_limit))
    if method == "vdot":
        c = verified_level(robot, feedback, P, torque_limit=torque_limit, rng_seed=rng_seed)
    else:
        c = simulated_level(robot, feedback, P, torque_limit=torque_limit, rng_seed=rng_seed)
    _LEVELS[key] = c
    return UprightRoa(feedback, P, c, float(enter_fraction), float(torque_limit))


class RoaHandover:
    """A staged swing-up whose switch into its last (linear) stage is decided by Ω_c.

    Args:
        staged: A :class:`~impctl.swingup.staged.StagedController`, last stage linear.
        roa: The verified estimate (:func:`upright_roa`) of that linear controller.
        regulate_from: Stage index re-entered when the hand-over is refused or V leaves Ω_c
            (the energy regulation: rest-to-rest or the storage-function law).
        robot: The controller's model; needed for ``rollout``.
        rollout: At the swing-up's own switch (potential maximum, capture) outside Ω_c,
            accept the state if a simulation of the nominal linear loop from it converges
            within ``rollout_horizon`` s (V falls by 1e4) — Ω_c of a quadratic V is small for
            the Acrobot, the simulated region of attraction is not.
        probe_factor: While regulating with V < probe_factor · c, probe the rollout test
            every ``probe_interval`` s and enter the linear controller when it passes
            (0: never probe).
        probe_interval: Time between probes [s].
        restart_from: Stage index re-entered instead of ``regulate_from`` when, at a fall-back,
            the regulation stage's energy is more than ``restart_deficit`` (relative) from its
            target: a regulation meant for small deficits (rest-to-rest) hands a large one
            back to the swing-up law (None: always ``regulate_from``).
        restart_deficit: See ``restart_from``.
        exit: ``"level"``: leave the linear stage when V rises above max(c, 2 V(entry)).
            ``"rollout"``: there, leave only if the rollout test (``accepts``) fails from the
            current state; if it passes, stay and double the exit level. A state accepted by
            a rollout outside Ω_c is not monotone in V: along the nominal loop V can rise
            above twice its entry value and still converge.
    """

    def __init__(
        self,
        staged: Any,
        roa: UprightRoa,
        regulate_from: int,
        *,
        robot: Robot | None = None,
        rollout: bool = True,
        rollout_horizon: float = 3.0,
        probe_factor: float = 10.0,
        probe_interval: float = 0.25,
        restart_from: int | None = None,
        restart_deficit: float = 0.1,
        exit: str = "level",
    ) -> None:
        if exit not in ROA_EXITS:
            raise HandoverError(f"exit must be one of {', '.join(ROA_EXITS)}, got {exit!r}")
        self.exit = exit
        self.restart_from = restart_from
        self.restart_deficit = float(restart_deficit)
        if not 0 <= regulate_from < len(staged.stages) - 1:
            raise HandoverError(
                f"regulate_from must name a stage before the linear one (0..."
                f"{len(staged.stages) - 2}), got {regulate_from}"
            )
        self.staged = staged
        self.roa = roa
        self.regulate_from = int(regulate_from)
        self.robot = robot
        self.rollout = bool(rollout and robot is not None)
        self.rollout_horizon = float(rollout_horizon)
        if probe_factor < 0 or not probe_interval > 0:
            raise HandoverError(
                f"probe_factor must be ≥ 0 and probe_interval > 0 s, got {probe_factor}, "
                f"{probe_interval}"
            )
        self.probe_factor = float(probe_factor)
        self.probe_interval = float(probe_interval)
        self._exit_level = roa.level
        self._t_probe = -1e9  # [s] first probe as soon as V < probe_factor · c
        self._pending = ""
        self._last = len(staged.stages) - 1

    # forwarded attributes used by metrics
    @property
    def transitions(self) -> list[tuple[float, str]]:
        """The wrapped controller's (time, phase) list."""
        return list(self.staged.transitions)

    def time_entered(self, phase_prefix: str) -> float | None:
        """First time a phase starting with ``phase_prefix`` was entered."""
        return self.staged.time_entered(phase_prefix)

    def last_time_entered(self, phase_prefix: str) -> float | None:
        """Last time a phase starting with ``phase_prefix`` was entered."""
        return self.staged.last_time_entered(phase_prefix)

    @property
    def phase(self) -> str:
        """The wrapped controller's phase."""
        return str(self.staged.phase)

    @property
    def in_linear(self) -> bool:
        """Whether the linear stage is active."""
        return bool(self.staged.i == self._last)

    def start(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Start the wrapped controller."""
        self.staged.start(t, q, v)
        self._check_switch(t, q, v)

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """The wrapped controller's torque."""
        return self.staged.torque(t, q, v)

    def guards(self) -> Sequence[Guard]:
        """Wrapped guards plus V falling below fraction · c (regulating) or rising above c."""
        V = self.roa.V
        if self.in_linear:
            c = self._exit_level
            return [Guard("roa_exit", lambda t, q, v: V(q, v) - c, +1)]
        ce = self.roa.enter_level
        gs = [*self.staged.guards(), Guard("roa_enter", lambda t, q, v: ce - V(q, v), +1)]
        if self.rollout and self.probe_factor > 0:
            lv, tn = self.probe_factor * self.roa.level, self._t_probe

            def probe(t: float, q: FloatArray, v: FloatArray) -> float:
                return t - tn if V(q, v) < lv else -1.0

            gs.append(Guard("roa_probe", probe, +1))
        return gs

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> Sequence[Reset]:
        """Hand-over events here; every other guard goes to the wrapped controller."""
        if name in ("roa_enter", "roa_exit"):
            self._pending = name
            return []
        if name == "roa_probe":
            self._t_probe = t + self.probe_interval
            if self.accepts(q, v):
                self._pending = "roa_enter"
            return []
        return self.staged.on_guard(name, t, q, v)

    def on_reset_done(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Apply a pending hand-over, else delegate and check the swing-up's own switch."""
        pending, self._pending = self._pending, ""
        if pending == "roa_enter":
            self._set_exit(q, v)
            self.staged.goto(self._last, t, q, v)
            return
        if pending == "roa_exit":
            if self.exit == "rollout" and self.accepts(q, v):
                self._exit_level = max(self._exit_level, 2.0 * self.roa.V(q, v))
                return
            self._fall_back(t, q, v)
            return
        was_linear = self.in_linear
        self.staged.on_reset_done(t, q, v)
        self._check_switch(t, q, v)
        if self.in_linear and not was_linear:
            self._set_exit(q, v)

    def _set_exit(self, q: FloatArray, v: FloatArray) -> None:
        """Leave the linear stage above max(c, 2 V(entry)).

        A state accepted by a rollout outside Ω_c must still be able to trigger the exit.
        """
        self._exit_level = max(self.roa.level, 2.0 * self.roa.V(q, v))

    def accepts(self, q: FloatArray, v: FloatArray) -> bool:
        """Whether (q, v) is a safe hand-over state.

        Inside Ω_c, or (``rollout``) shown by a simulation of the nominal linear loop to
        converge (the membership test of Sec. 4.4).
        """
        if self.roa.V(q, v) <= self.roa.level:
            return True
        if not self.rollout or self.robot is None:  # a rollout needs the robot
            return False
        fb = self.roa.feedback
        return rollout_converges(
            self.robot,
            fb,
            self.roa.P,
            fb.error(q, v),
            self.roa.torque_limit,
            self.rollout_horizon,
            drop=1e-4,
        )

    def _check_switch(self, t: float, q: FloatArray, v: FloatArray) -> None:
        if self.in_linear and not self.accepts(q, v):
            self._fall_back(t, q, v)

    def _fall_back(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Back to ``regulate_from`` (or ``restart_from`` for a large energy deficit)."""
        index = self.regulate_from
        if self.restart_from is not None:
            st = self.staged.stages[self.regulate_from]
            target = st._target_energy(q) if hasattr(st, "_target_energy") else st.E_des
            energy = st.energy if hasattr(st, "energy") else st.robot.energy
            if abs(target - float(energy(q, v))) > self.restart_deficit * abs(target):
                index = self.restart_from
        self.staged.goto(index, t, q, v)
