"""Region-of-attraction enlargement by impulsive inputs (Secs. 4.3 and 4.5 of the seed).

Over 400 lines: the supervisor's impulse search and its options are one unit.

Any robot, any stabilising controller with a Lyapunov function: the supervisor applies the
controller's continuous torque at all times and adds an impulse when

* V̇(q, q̇) ≥ 0 (step 2 of the algorithm of Sec. 4.3),
* the state leaves the estimate Ω of the region of attraction (Sec. 4.5, Eq. 4.32), or
* a state constraint h_i(q, q̇) ≥ 0 is reached (Remark 4.3.3, Eq. 4.14),

choosing the post-impulse velocity q̇⁺ on the set reachable by one impulse — the impulse line
(4.13) for one actuator, an n_a-dimensional affine subspace for more
(:func:`impctl.impulse.impulse_line`) — for the largest decrease of V subject to

    V(q, q̇⁺) < V(q, q̇⁻),   V̇(q, q̇⁺) < 0                         Eqs. (4.12), (4.14), (4.32)

and, at a constraint, ḣ_i(q, q̇⁺) < 0 (the impulse "kicks back" the constrained state). When no
impulse satisfies the conditions (Remark 4.3.1) the system is left to evolve and the search is
repeated every ``retry_interval`` seconds while the trigger holds.

The stabiliser protocol (:class:`LyapunovStabilizer`) is small: ``torque(t, q, v)``,
``V(q, v)``, ``Vdot(q, v)`` (along the closed loop, without impulses); optionally
``in_region(q, v)`` / ``region_margin(q, v)`` for Ω (margin > 0 outside). States are in the
robot's coordinates (URDF joint order).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from impctl.errors import RoaConfigError
from impctl.hybrid import ActiveVelocityTarget, Guard, Reset, Terminate
from impctl.impulse import impulse_line, partition

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "LyapunovStabilizer",
    "StateConstraint",
    "ImpulseChoice",
    "SearchOptions",
    "search_impulse",
    "RoaSupervisor",
    "vdot_numeric",
]

FloatArray = NDArray[np.float64]


@runtime_checkable
class LyapunovStabilizer(Protocol):
    """A stabilising controller with a Lyapunov function V (Sec. 4.3, step 1)."""

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Continuous active torques τ, shape (n_a,)."""
        ...

    def V(self, q: FloatArray, v: FloatArray) -> float:  # noqa: N802 - the seed's symbol
        """The Lyapunov function at (q, q̇)."""
        ...

    def Vdot(self, q: FloatArray, v: FloatArray) -> float:  # noqa: N802
        """V̇ along the closed loop without impulses."""
        ...


def vdot_numeric(
    robot: Robot,
    V: Callable[[FloatArray, FloatArray], float],  # noqa: N803
    torque: Callable[[float, FloatArray, FloatArray], FloatArray],
    q: FloatArray,
    v: FloatArray,
    eps: float = 1e-6,
) -> float:
    """V̇ = ∂V/∂q · q̇ + ∂V/∂q̇ · q̈ along the closed loop, by central differences of V.

    Args:
        robot: The :class:`~impctl.robot.model.Robot`.
        V: Lyapunov function V(q, v).
        torque: Active torques τ(t, q, v), shape (n_a,).
        q: Configuration, shape (n,).
        v: Velocity, shape (n,).
        eps: Difference step.
    """
    n = robot.nv
    a = robot.forward_dynamics(q, v, robot.S @ np.asarray(torque(0.0, q, v), float))
    out = 0.0
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        out += (V(q + e, v) - V(q - e, v)) / (2 * eps) * v[i]
        out += (V(q, v + e) - V(q, v - e)) / (2 * eps) * a[i]
    return float(out)


class SeedCoordinateStabilizer:
    """Base of the nonlinear stabilisers of Sec. 4.5, written in the seed's two coordinates.

    Subclasses set ``robot`` and ``_u_seed`` (the seed coordinate the input acts on) and define
    ``seed_input(x1, ẋ1, x2, ẋ2)`` and ``V_seed(x1, ẋ1, x2, ẋ2)``; this class maps them to the
    :class:`LyapunovStabilizer` protocol in the robot's coordinates.
    """

    robot: Robot
    _u_seed: FloatArray

    def _seed(self, q: FloatArray, v: FloatArray) -> tuple[float, float, float, float]:
        qs, vs = self.robot.to_seed(q, v)
        return float(qs[0]), float(vs[0]), float(qs[1]), float(vs[1])

    def seed_input(self, x1: float, dx1: float, x2: float, dx2: float) -> float:
        """The control input in the seed's coordinates."""
        raise NotImplementedError

    def V_seed(self, x1: float, dx1: float, x2: float, dx2: float) -> float:  # noqa: N802
        """The Lyapunov function in the seed's coordinates."""
        raise NotImplementedError

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Active generalized force, shape (n_a,): the seed input mapped by Tᵀ."""
        u = self.seed_input(*self._seed(q, v))
        gen = self.robot.seed_T.T @ (self._u_seed * u)  # seed forces → robot coordinates
        return np.asarray(gen[self.robot.active_idx], dtype=float)

    def V(self, q: FloatArray, v: FloatArray) -> float:  # noqa: N802
        """The Lyapunov function at (q, q̇)."""
        return self.V_seed(*self._seed(q, v))

    def Vdot(self, q: FloatArray, v: FloatArray) -> float:  # noqa: N802
        """V̇ along the closed loop (central differences of V)."""
        return vdot_numeric(self.robot, self.V, self.torque, q, v)


@dataclass(frozen=True)
class StateConstraint:
    """A state constraint h(q, q̇) ≤ 0 (Eq. 4.31, Sec. 4.5.1.3, Eq. 4.51's |r| ≤ L).

    Attributes:
        name: Label (used in guard names, ``"constraint:<name>"``).
        h: Constraint function; violated when h > 0.
        hdot: Its time derivative ḣ(q, q̇) (None: by central differences along q̇ only, valid
            for position constraints h(q)).
        kick_back: Whether an impulse may be applied when h reaches 0 (Remark 4.3.3). False
            for constraints an impulse cannot affect (Remark 4.5.3, the ball on the beam).
    """

    name: str
    h: Callable[[FloatArray, FloatArray], float]
    hdot: Callable[[FloatArray, FloatArray], float] | None = None
    kick_back: bool = True

    def rate(self, q: FloatArray, v: FloatArray, eps: float = 1e-7) -> float:
        """ḣ(q, q̇) (position constraints: ∂h/∂q · q̇ by central differences)."""
        if self.hdot is not None:
            return float(self.hdot(q, v))
        return float((self.h(q + eps * v, v) - self.h(q - eps * v, v)) / (2 * eps))


def _constraint_guard(c: StateConstraint) -> Callable[[float, FloatArray, FloatArray], float]:
    """Guard function ``(t, q, v) -> c.h(q, v)`` bound to this constraint."""
    return lambda t, q, v: c.h(q, v)


@dataclass(frozen=True)
class SearchOptions:
    """Settings of the search over the reachable post-impulse velocities.

    Attributes:
        max_jump: Largest |Δq̇_a| per actuator considered [rad/s or m/s].
        n_grid: Grid points along the impulse line (one actuator) or samples (more).
        vdot_margin: Required V̇(q, q̇⁺) ≤ −vdot_margin (strict negativity, Eq. 4.12).
        hdot_margin: Required ḣ(q, q̇⁺) ≤ −hdot_margin at an active constraint.
        min_decrease: Required relative decrease (V⁻ − V⁺)/V⁻ of a retry impulse while the
            state stays outside Ω with V̇ < 0 (avoids chattering of vanishing impulses).
        rng_seed: Seed of the random samples for more than one actuator.
    """

    max_jump: float = 20.0
    n_grid: int = 801
    vdot_margin: float = 1e-6
    hdot_margin: float = 1e-6
    min_decrease: float = 1e-3
    rng_seed: int = 4

    def __post_init__(self) -> None:
        if not (self.max_jump > 0 and self.n_grid >= 3 and self.vdot_margin >= 0):
            raise RoaConfigError(
                f"search options need max_jump > 0, n_grid >= 3, vdot_margin >= 0; got {self}"
            )


@dataclass(frozen=True)
class ImpulseChoice:
    """Outcome of :func:`search_impulse`.

    Attributes:
        feasible: Whether a q̇⁺ satisfying Eq. (4.12)/(4.14) (and ḣ⁺ < 0) was found.
        v_plus: Chosen post-impulse velocity, shape (n,) (``v_minus`` when infeasible).
        s: Step along the impulse line/subspace, q̇⁺ = q̇⁻ + D s, shape (n_a,).
        V_minus, V_plus: V before and after [J or the Lyapunov function's unit].
        Vdot_minus, Vdot_plus: V̇ before and after.
        D: Directions of the impulse line/subspace, shape (n, n_a) (Eq. 4.13).
    """

    feasible: bool
    v_plus: FloatArray
    s: FloatArray
    V_minus: float  # noqa: N815
    V_plus: float  # noqa: N815
    Vdot_minus: float  # noqa: N815
    Vdot_plus: float  # noqa: N815
    D: FloatArray = field(repr=False)


def search_impulse(
    robot: Robot,
    stabilizer: LyapunovStabilizer,
    q: FloatArray,
    v_minus: FloatArray,
    *,
    constraints: Sequence[StateConstraint] = (),
    options: SearchOptions | None = None,
) -> ImpulseChoice:
    """Largest decrease of V over the reachable q̇⁺ with V̇⁺ < 0 (Eqs. 4.12–4.14, 4.32).

    One actuator: a grid over the impulse line q̇⁺ = q̇⁻ + D s (Eq. 4.13), |s| ≤ max_jump,
    refined by a second grid around the best feasible point. More actuators: seeded random
    samples of the subspace plus a local refinement (SLSQP).

    Args:
        robot: The :class:`~impctl.robot.model.Robot`.
        stabilizer: Controller with V and V̇.
        q: Configuration (unchanged by the impulse), shape (n,).
        v_minus: Pre-impulse velocity, shape (n,).
        constraints: Constraints that must have ḣ(q, q̇⁺) < 0 (those at or beyond h = 0).
        options: Search settings.

    Returns:
        The :class:`ImpulseChoice`.
    """
    opt = options or SearchOptions()
    q = np.asarray(q, float)
    vm = np.asarray(v_minus, float)
    part = partition(robot.mass_matrix(q), robot.passive_idx, robot.active_idx)
    _, D = impulse_line(part, vm)
    V0 = float(stabilizer.V(q, vm))
    Vd0 = float(stabilizer.Vdot(q, vm))
    active = [c for c in constraints if c.kick_back]

    def evaluate(s: FloatArray) -> tuple[float, bool, float]:
        vp = vm + D @ s
        Vp = float(stabilizer.V(q, vp))
        Vdp = float(stabilizer.Vdot(q, vp))
        ok = Vp < V0 and Vdp <= -opt.vdot_margin
        ok = ok and all(c.rate(q, vp) <= -opt.hdot_margin for c in active)
        return Vp, ok, Vdp

    na = D.shape[1]
    best: tuple[float, FloatArray, float] | None = None
    if na == 1:
        grid = np.linspace(-opt.max_jump, opt.max_jump, opt.n_grid)
        step = grid[1] - grid[0]
        d0 = D[:, 0]
        for _ in range(2):
            # The grid point of least V⁺ that is feasible: V⁺ first (cheap) for every point,
            # then V̇⁺ and ḣ⁺ in increasing order of V⁺ (stable order: ties go to the lower
            # grid index, as a plain scan with "<" would choose).
            Vps = np.array([float(stabilizer.V(q, vm + d0 * sv)) for sv in grid])
            for j in np.argsort(Vps, kind="stable"):
                if not Vps[j] < V0 or (best is not None and not Vps[j] < best[0]):
                    break
                s = np.array([grid[j]])
                Vp, ok, Vdp = evaluate(s)
                if ok:
                    best = (Vp, s, Vdp)
                    break
            if best is None:
                break
            c0 = float(best[1][0])
            grid = np.linspace(c0 - 2 * step, c0 + 2 * step, 201)
            step = grid[1] - grid[0]
    else:
        best = _search_subspace(evaluate, na, opt)
    if best is None:
        return ImpulseChoice(False, vm.copy(), np.zeros(na), V0, V0, Vd0, Vd0, D)
    Vp, s, Vdp = best
    return ImpulseChoice(True, vm + D @ s, s, V0, Vp, Vd0, Vdp, D)


def _search_subspace(evaluate, na: int, opt: SearchOptions):
    """Random samples of the n_a-dimensional box, then SLSQP from the best feasible one."""
    from scipy.optimize import minimize

    rng = np.random.default_rng(opt.rng_seed)
    best = None
    for s in rng.uniform(-opt.max_jump, opt.max_jump, (opt.n_grid, na)):
        Vp, ok, Vdp = evaluate(s)
        if ok and (best is None or Vp < best[0]):
            best = (Vp, s, Vdp)
    if best is None:
        return None
    res = minimize(
        lambda s: evaluate(s)[0],
        best[1],
        method="SLSQP",
        bounds=[(-opt.max_jump, opt.max_jump)] * na,
        constraints=[{"type": "ineq", "fun": lambda s: -evaluate(s)[2] - opt.vdot_margin}],
    )
    Vp, ok, Vdp = evaluate(res.x)
    if ok and Vp < best[0]:
        best = (Vp, np.asarray(res.x, float), Vdp)
    return best


class RoaSupervisor:
    """The impulsive supervisor of Secs. 4.3 and 4.5 as an :mod:`impctl.hybrid` controller.

    Phases: ``"continuous"`` (V̇ < 0, inside Ω, constraints satisfied) and ``"retry"`` (a
    trigger holds but no admissible impulse was found yet, or the state is still outside Ω:
    the search is repeated every ``retry_interval``). The first check happens at
    ``t0 + 1e-9`` s, so an initial state with V̇₀ ≥ 0 or outside Ω gets its impulse at t ≈ 0.

    With ``impulses=False`` the same object is the baseline: the stabiliser alone, with the
    same monitors (constraint crossings and divergence terminate the run).

    Args:
        robot: The :class:`~impctl.robot.model.Robot`.
        stabilizer: Controller with V and V̇ (:class:`LyapunovStabilizer`).
        constraints: State constraints (Remark 4.3.3).
        impulses: Apply impulses (False: baseline).
        use_region: Trigger on leaving Ω (needs ``in_region`` or ``region_margin``).
        options: Search settings.
        retry_interval: Period of repeated searches while a trigger holds [s].
        divergence_level: Terminate when V exceeds this (unbounded trajectories).
        retry_outside_region: Keep applying impulses every ``retry_interval`` while the state
            is outside Ω after a successful impulse (default False: Ω triggers an impulse at
            the start and whenever the state leaves Ω, as in Sec. 4.5.1.3/4.5.2.3, where one
            impulse at t = 0 is reported).
        vdot_trigger: V̇ threshold of the trigger (V̇ ≥ vdot_trigger; 0 in Sec. 4.3).
        t0: Start time of the simulation [s].
    """

    def __init__(
        self,
        robot: Robot,
        stabilizer: LyapunovStabilizer,
        *,
        constraints: Sequence[StateConstraint] = (),
        impulses: bool = True,
        use_region: bool = True,
        options: SearchOptions | None = None,
        retry_interval: float = 0.05,
        divergence_level: float = math.inf,
        retry_outside_region: bool = False,
        vdot_trigger: float = 0.0,
        t0: float = 0.0,
    ) -> None:
        if not isinstance(stabilizer, LyapunovStabilizer):
            raise RoaConfigError("stabilizer must provide torque(t, q, v), V(q, v) and Vdot(q, v)")
        if retry_interval <= 0:
            raise RoaConfigError(f"retry_interval must be > 0 s, got {retry_interval}")
        self.robot = robot
        self.stabilizer = stabilizer
        self.constraints = tuple(constraints)
        self.impulses = impulses
        self.use_region = use_region and (
            hasattr(stabilizer, "region_margin") or hasattr(stabilizer, "in_region")
        )
        self.options = options or SearchOptions()
        self.retry_interval = float(retry_interval)
        self.divergence_level = float(divergence_level)
        self.retry_outside_region = bool(retry_outside_region)
        self.vdot_trigger = float(vdot_trigger)
        self.phase = "continuous"
        self._t_check = float(t0) + 1e-9
        self.choices: list[tuple[float, str, ImpulseChoice]] = []
        self.failed_searches: list[tuple[float, str]] = []
        self.violations: list[tuple[float, str]] = []

    # ---------------------------------------------------------------- the hybrid protocol
    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """The stabiliser's continuous torque, applied at all times (Sec. 4.3, step 2)."""
        return self.stabilizer.torque(t, q, v)

    def region_margin(self, q: FloatArray, v: FloatArray) -> float:
        """> 0 outside Ω, ≤ 0 inside (Eqs. 4.40, 4.51)."""
        st = self.stabilizer
        if hasattr(st, "region_margin"):
            return float(st.region_margin(q, v))
        if hasattr(st, "in_region"):
            return -0.5 if st.in_region(q, v) else 0.5
        return -1.0

    def triggers(self, q: FloatArray, v: FloatArray) -> list[str]:
        """Which impulse conditions hold at (q, q̇): "vdot", "region", "constraint:<name>"."""
        out = []
        if self.stabilizer.Vdot(q, v) >= self.vdot_trigger:
            out.append("vdot")
        if self.use_region and self.region_margin(q, v) > 0.0:
            out.append("region")
        for c in self.constraints:
            if c.kick_back and c.h(q, v) >= 0.0 and c.rate(q, v) > 0.0:
                out.append(f"constraint:{c.name}")
        return out

    def guards(self) -> Sequence[Guard]:
        """V̇ crossing 0 upward, leaving Ω, constraints, divergence, the scheduled check."""
        st = self.stabilizer
        vt = self.vdot_trigger
        gs = [Guard("vdot", lambda t, q, v: st.Vdot(q, v) - vt, +1)]
        if self.use_region:
            gs.append(Guard("region", lambda t, q, v: self.region_margin(q, v), +1))
        for c in self.constraints:
            gs.append(Guard(f"constraint:{c.name}", _constraint_guard(c), +1))
        if math.isfinite(self.divergence_level):
            lvl = self.divergence_level
            gs.append(Guard("diverged", lambda t, q, v: st.V(q, v) - lvl, +1))
        if math.isfinite(self._t_check):
            tc = self._t_check
            gs.append(Guard("check", lambda t, q, v: t - tc, +1))
        return gs

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> Sequence[Reset]:
        """Search an impulse satisfying (4.12)/(4.14)/(4.32) when a trigger holds."""
        if name == "diverged":
            return [Terminate("diverged")]
        if name.startswith("constraint:"):
            c = next(c for c in self.constraints if f"constraint:{c.name}" == name)
            if not self.impulses or not c.kick_back:
                self.violations.append((t, c.name))
                return [Terminate(f"violated {c.name}")] if not self.impulses else []
        if name == "check":
            self._t_check = math.inf
        if not self.impulses:
            return []
        trig = self.triggers(q, v)
        if name.startswith("constraint:") and name not in trig and self._constraint_hit(name, q, v):
            trig.append(name)
        if not trig:
            self.phase = "continuous"
            return []
        active_c = [c for c in self.constraints if f"constraint:{c.name}" in trig]
        choice = search_impulse(
            self.robot, self.stabilizer, q, v, constraints=active_c, options=self.options
        )
        only_region = trig == ["region"]
        useful = choice.feasible and (
            not only_region
            or choice.V_minus - choice.V_plus >= self.options.min_decrease * abs(choice.V_minus)
        )
        label = "+".join(trig)
        if not useful:
            self.failed_searches.append((t, label))
            for c in active_c:
                self.violations.append((t, c.name))
            self._schedule_retry(t)
            return []
        self.choices.append((t, label, choice))
        vp = choice.v_plus
        if self.retry_outside_region and self.use_region and self.region_margin(q, vp) > 0.0:
            self._schedule_retry(t)
        else:
            self.phase = "continuous"
        return [ActiveVelocityTarget(vp[self.robot.active_idx].tolist(), label=label)]

    # ---------------------------------------------------------------- helpers
    def _constraint_hit(self, name: str, q: FloatArray, v: FloatArray) -> bool:
        c = next(c for c in self.constraints if f"constraint:{c.name}" == name)
        return c.rate(q, v) > 0.0

    def _schedule_retry(self, t: float) -> None:
        self.phase = "retry"
        self._t_check = t + self.retry_interval
