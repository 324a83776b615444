"""Impulsive velocity change, braking and rest-to-rest maneuvers, Eqs. (3.11)–(3.31).

Over 400 lines: the rest-to-rest stage with the seed's stroke rule and the deficit rule
(``stroke="deficit"``, its maneuver prediction) is one hold/maneuver/brake state machine.

Robot-agnostic for one actuator (Acrobot: link 2 in [−α, α], Sec. 3.3.1; Pendubot: link 1 in
[π/2 − α, π/2 + α], Sec. 2.2): with v̇_a = a + b τ (:mod:`impctl.swingup.holding`) and the
effective inertia m = 1/b,

* high-gain velocity change (3.11): τ = (v̇_a,des − a)/b with v̇_a,des = −k1 (v_a − v_a,des);
  braking (3.12) is v_a,des = 0. In simulation these are requested as
  :class:`~impctl.hybrid.ActiveVelocityTarget` resets, realised ideally or by the simulator's
  high-gain mode (the same law);
* energy jump of an impulse (3.23): ΔE = ½ m (v_a,des² − v_a⁻²); braking (3.25): −½ m v_a⁻²;
* rest-to-rest torque (3.27)/(3.31): τ_c = k2 v̇_a ⇔ τ_c = k2 a/(1 − k2 b);
  energy change per maneuver (3.29): ΔE = ½ (k2 − m) v_a⁻², so k2 > m adds energy (3.30).

Energy is the robot's total energy :meth:`~impctl.robot.model.Robot.energy` (potential zero at the
hanging equilibrium, sidecar ``reference_q``), so E_des = 49.05 J for the Acrobot (3.32).

Angle convention: the torques (3.11), (3.12), (3.31) and the energies are 2π-periodic in every
angle (any convention); :class:`RestToRest` compares the active angle with the bounds of its
interval, re-centred on entry to the copy nearest the current angle, so within a stage it needs
a continuous angle (:class:`impctl.policies.Policy` unwraps sampled angles).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from impctl.errors import ImpctlError
from impctl.hybrid import ActiveVelocityTarget, Guard, Reset
from impctl.swingup.friction import coast_dissipation
from impctl.swingup.holding import (
    active_acceleration_affine,
    effective_inertia,
    held_torque,
)

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "velocity_change_torque",
    "braking_torque",
    "impulse_energy_change",
    "braking_energy_change",
    "rest_to_rest_torque",
    "maneuver_energy_change",
    "predict_maneuver",
    "STROKES",
    "RestToRest",
]

#: How a rest-to-rest maneuver's end is chosen: the seed's far bound of [c − α, c + α]
#: (``"fixed"``) or the point where the predicted energy after the brake meets the target
#: (``"deficit"``, within [c − α_max, c + α_max]).
STROKES = ("fixed", "deficit")

#: When a maneuver may start and when it is braked, for the joint's velocity v_a against the
#: maneuver's direction d (:class:`RestToRest` ``wrong_way``).
WRONG_WAYS = ("start", "wait")
#: The declared scenario parameter's text (:mod:`impctl.runners.swingup_params`).
WRONG_WAY_DOC = (
    "rest-to-rest maneuvers start whatever the active joint's velocity (seed: 'start'), or "
    "only once it runs against the stroke slower than WRONG_WAY_TOL, and are braked when "
    "it runs against it faster ('wait')"
)
#: |d·v_a| [rad/s] against the stroke a maneuver tolerates with ``wrong_way="wait"``.
WRONG_WAY_TOL = 1.0

FloatArray = NDArray[np.float64]


def velocity_change_torque(
    robot: Robot, q: FloatArray, v: FloatArray, v_active_des: float, k1: float
) -> float:
    """High-gain torque of Eq. (3.11): v̇_a = −k1 (v_a − v_a,des) [N·m]."""
    a, b = active_acceleration_affine(robot, q, v)
    va = float(v[robot.active_idx[0]])
    return (-k1 * (va - v_active_des) - a) / b


def braking_torque(robot: Robot, q: FloatArray, v: FloatArray, k1: float) -> float:
    """Impulsive braking torque of Eq. (3.12) (Eq. 3.11 with v_a,des = 0) [N·m]."""
    return velocity_change_torque(robot, q, v, 0.0, k1)


def impulse_energy_change(
    robot: Robot, q: FloatArray, v_active_minus: float, v_active_des: float
) -> float:
    """ΔE of Eq. (3.23): ½ (q1q2 − q3²C2²)/(q1+q2+2q3C2) (v_des² − v⁻²) for the Acrobot [J]."""
    return 0.5 * effective_inertia(robot, q) * (v_active_des**2 - v_active_minus**2)


def braking_energy_change(robot: Robot, q: FloatArray, v_active_minus: float) -> float:
    """ΔE of Eq. (3.25), the energy lost by impulsive braking [J] (≤ 0)."""
    return impulse_energy_change(robot, q, v_active_minus, 0.0)


def rest_to_rest_torque(robot: Robot, q: FloatArray, v: FloatArray, k2: float) -> float:
    """τ_c = k2 v̇_a written explicitly, Eq. (3.31): k2 h2/(q1q2 − q3²C2² − k2(q1+q2+2q3C2)).

    Raises:
        ImpctlError: k2 equals the effective inertia (the singular case excluded by 3.30).
    """
    a, b = active_acceleration_affine(robot, q, v)
    den = 1.0 - k2 * b
    if abs(den) < 1e-12:
        raise ImpctlError(f"k2 = {k2:g} equals the effective inertia 1/b; choose k2 ≠ {1 / b:g}")
    return k2 * a / den


def maneuver_energy_change(robot: Robot, q: FloatArray, v_active_minus: float, k2: float) -> float:
    """ΔE of one rest-to-rest maneuver, Eq. (3.29): ½ (k2 − m) v_a⁻² [J]."""
    return 0.5 * (k2 - effective_inertia(robot, q)) * v_active_minus**2


def predict_maneuver(
    robot: Robot,
    energy: Callable[[FloatArray, FloatArray], float],
    q: FloatArray,
    v: FloatArray,
    k2: float,
    direction: int,
    x_far: float,
    *,
    torque_limit: float = float("inf"),
    dt: float = 2e-3,
    t_max: float = 3.0,
) -> tuple[FloatArray, FloatArray]:
    """One rest-to-rest maneuver (τ_c of Eq. 3.31) simulated on ``robot`` from (q, v).

    RK4 with step ``dt`` until the active coordinate passes ``x_far`` in ``direction``, its
    velocity reverses, |τ_c| exceeds ``torque_limit`` or ``t_max`` elapses. Along the way the
    energy an ideal brake (3.12) would leave is recorded: E(q, v) − ½ m v_a² (Eq. 3.25).

    Returns:
        (x_a, E_after_brake) at the start and after every step, shapes (N,) [rad], [J].
    """
    k = int(robot.active_idx[0])
    S = np.asarray(robot.S, float)
    d = 1.0 if direction > 0 else -1.0

    def after_brake(qq: FloatArray, vv: FloatArray) -> float:
        return float(energy(qq, vv)) - 0.5 * effective_inertia(robot, qq) * float(vv[k]) ** 2

    def f(qq: FloatArray, vv: FloatArray) -> tuple[FloatArray, FloatArray] | None:
        tau = rest_to_rest_torque(robot, qq, vv, k2)
        if not abs(tau) <= torque_limit:
            return None
        return vv, np.asarray(robot.forward_dynamics(qq, vv, S @ np.array([tau])), float)

    qc, vc = np.array(q, float), np.array(v, float)
    x0 = float(qc[k])
    xs, es = [x0], [after_brake(qc, vc)]
    for _ in range(int(t_max / dt)):
        k1 = f(qc, vc)
        k2_ = None if k1 is None else f(qc + 0.5 * dt * k1[0], vc + 0.5 * dt * k1[1])
        k3 = None if k2_ is None else f(qc + 0.5 * dt * k2_[0], vc + 0.5 * dt * k2_[1])
        k4 = None if k3 is None else f(qc + dt * k3[0], vc + dt * k3[1])
        if k1 is None or k2_ is None or k3 is None or k4 is None:
            break  # the torque would saturate: stop the maneuver before
        qc = qc + dt / 6.0 * (k1[0] + 2 * k2_[0] + 2 * k3[0] + k4[0])
        vc = vc + dt / 6.0 * (k1[1] + 2 * k2_[1] + 2 * k3[1] + k4[1])
        if not (np.all(np.isfinite(qc)) and np.all(np.isfinite(vc))):
            break
        xs.append(float(qc[k]))
        es.append(after_brake(qc, vc))
        if d * (qc[k] - x_far) >= 0.0 or (d * vc[k] < 0.0 and d * (qc[k] - x0) > 0.0):
            break
    return np.array(xs), np.array(es)


class RestToRest:
    """Stage: regulate E to E_des by rest-to-rest maneuvers of the active joint (Secs. 2.2, 3.3.2).

    Sub-phases: ``hold`` (holding torque 3.6, waiting until τ_c of 3.31 moves the joint the
    desired way: τ_c > τ_h for positive motion, Remark 3.3.1) and ``maneuver`` (τ_c until the
    joint reaches the far bound of [c − α, c + α], then an impulsive brake, 3.12). The gain is
    k2 = ratio_up·m (E < E_des) or ratio_down·m (E > E_des), m the effective inertia at the
    start of the maneuver, so the sign of ΔE follows Eq. (3.30). Done when, after a brake,
    |E − E_des| < δ. If the joint starts outside the interval, the first maneuver brakes at the
    bound it enters by ("it will be brought inside by the first rest-to-rest maneuver").
    A maneuver whose joint velocity returns to zero before the bound is braked there (no energy
    change) and the next maneuver goes the other way.

    Args:
        robot: One-actuator robot.
        center: c, the middle of the interval [rad] (Acrobot 0, Pendubot π/2).
        alpha: α, the half-width [rad].
        E_des: Desired energy [J].
        delta: δ [J].
        ratio_up: k2/m when adding energy (> 1).
        ratio_down: k2/m when removing energy (in (0, 1)).
        energy: Energy function (q, v) → E [J]; default ``robot.energy``.
        held_target: Regulate E to the highest potential energy reachable with the active
            joint held where it is (Sec. 2.2: "the energy of the second link ≈ E_des"), instead
            of to E_des; used for the Pendubot, whose link 1 rests up to α off upright.
        hold_gains: (k_p, k_d) holding the joint by feedback about where it came to rest
            (:func:`~impctl.swingup.holding.held_torque`); None: Eq. (3.6) as printed.
        stroke: ``"fixed"`` (the seed: every maneuver runs to the far bound of
            [c − α, c + α]) or ``"deficit"``: each maneuver starts in the direction τ_c moves
            the joint now (if there is room, else it waits as the seed does) and ends where
            the energy after the brake, predicted by simulating the maneuver on ``robot``
            (:func:`predict_maneuver`), meets the target — within [c − α_max, c + α_max],
            at least ``0.2 α`` long and before |τ_c| would exceed ``torque_limit``.
        alpha_max: α_max of ``stroke="deficit"`` [rad] (default α).
        torque_limit: Effort limit the ``"deficit"`` prediction respects [N·m].
        coast_loss: Add to the target what the passive joint's friction (``robot.friction``,
            e.g. identified) dissipates on the held coast to the top from the current state
            (:func:`~impctl.swingup.friction.coast_dissipation`); False: the seed's target.
        wrong_way: ``"start"`` (the seed): a maneuver starts as soon as τ_c moves the joint
            the chosen way d, whatever its velocity, and is braked when d·v_a falls through
            zero. A brake that does not stop the joint (saturated torque, a push from outside)
            then starts the next maneuver with the joint running against d; "reversed" can
            no longer fire, the bound is never reached, and τ_c (1 − k2 b < 0 when adding
            energy) drives the joint round for good. ``"wait"``: the hold waits until
            d·v_a > −``WRONG_WAY_TOL`` (its feedback slows the joint) and a maneuver is
            braked when d·v_a falls below −``WRONG_WAY_TOL``.
    """

    def __init__(
        self,
        robot: Robot,
        center: float,
        alpha: float,
        E_des: float,
        delta: float,
        ratio_up: float = 2.0,
        ratio_down: float = 0.5,
        energy: Callable[[FloatArray, FloatArray], float] | None = None,
        name: str = "rest_to_rest",
        held_target: bool = False,
        hold_gains: tuple[float, float] | None = None,
        stroke: str = "fixed",
        alpha_max: float | None = None,
        torque_limit: float = float("inf"),
        coast_loss: bool = False,
        wrong_way: str = "start",
    ) -> None:
        if wrong_way not in WRONG_WAYS:
            raise ImpctlError(
                f"wrong_way must be one of {', '.join(WRONG_WAYS)}, got {wrong_way!r}"
            )
        self._v_wrong = 0.0 if wrong_way == "start" else WRONG_WAY_TOL
        self._wait = wrong_way == "wait"
        if stroke not in STROKES:
            raise ImpctlError(f"stroke must be one of {', '.join(STROKES)}, got {stroke!r}")
        self.stroke = stroke
        self.alpha_max = float(alpha) if alpha_max is None else float(alpha_max)
        if not self.alpha_max >= float(alpha) > 0.0:
            raise ImpctlError(f"need α_max ≥ α > 0, got α = {alpha}, α_max = {self.alpha_max}")
        self.torque_limit = float(torque_limit)
        self.coast_loss = bool(coast_loss)
        self.min_stroke = 0.2 * float(alpha)
        self.hold_gains = (
            None if hold_gains is None else (float(hold_gains[0]), float(hold_gains[1]))
        )
        self._anchor = 0.0
        self.strokes: list[tuple[float, float, float]] = []  # (t, stroke [rad], predicted ΔE)
        self.held_target = bool(held_target)
        self.target_offset = 0.0  # [J] added to the target (impctl.swingup.adapt)
        if not ratio_up > 1.0 or not 0.0 < ratio_down < 1.0:
            raise ImpctlError(
                f"ratio_up must be > 1 and ratio_down in (0, 1) (Eq. 3.30); "
                f"got {ratio_up}, {ratio_down}"
            )
        self.robot = robot
        self.k = int(robot.active_idx[0])
        self.center, self.alpha = float(center), float(alpha)
        self.E_des, self.delta = float(E_des), float(delta)
        self.ratio_up, self.ratio_down = float(ratio_up), float(ratio_down)
        self.energy = energy or robot.energy
        self.name = name
        self.sub = "hold"
        self.direction = 0
        self.target = 0.0
        self.k2 = 0.0
        self.done = False
        self.n_maneuvers = 0
        self.n_retries = 0
        self._braked = ""
        self.maneuver_starts: list[float] = []

    @property
    def phase(self) -> str:
        """``<name>:hold`` or ``<name>:maneuver``."""
        return f"{self.name}:{self.sub}"

    # ---------------------------------------------------------------- decisions
    def _k2(self, q: FloatArray, v: FloatArray) -> float:
        """k2 = ratio_up · max m or ratio_down · min m over the maneuver's range (3.30, 3.31).

        m (the effective inertia) is sampled for the active coordinate between its current
        value and the target and the passive coordinates over a full turn, so 1 − k2 b keeps its
        sign during the maneuver and Eq. (3.31) is never singular.
        """
        up = self.energy(q, v) < self._target_energy(q, v)
        ms = []
        qq = np.array(q, float)
        a0, a1 = float(q[self.k]), self.target
        if self.stroke == "deficit":  # the end is chosen later: cover the whole interval
            a0 = min(a0, self.center - self.alpha_max)
            a1 = max(a1, self.center + self.alpha_max)
        for xa in np.linspace(a0, a1, 7):
            for xp in np.linspace(-np.pi, np.pi, 37):
                qq[self.k] = xa
                qq[self.robot.passive_idx] = xp
                ms.append(effective_inertia(self.robot, qq))
        return self.ratio_up * max(ms) if up else self.ratio_down * min(ms)

    def _acc_c(self, q: FloatArray, v: FloatArray) -> float:
        """Active acceleration under τ_c: v̇_a = a/(1 − k2 b)."""
        a, b = active_acceleration_affine(self.robot, q, v)
        return a / (1.0 - self.k2 * b)

    def _plan(self, q: FloatArray, v: FloatArray) -> None:
        """Choose direction and target bound for the next maneuver (at rest)."""
        lo, hi = self.center - self.alpha, self.center + self.alpha
        x = float(q[self.k])
        tol = 1e-7
        if x < lo - tol:
            self.direction, self.target = 1, lo
        elif x > hi + tol:
            self.direction, self.target = -1, hi
        else:
            if x <= lo + tol:
                d = 1
            elif x >= hi - tol:
                d = -1
            elif self.direction == 0:
                # at rest v̇_a = a/(1 − k2 b): against a when adding energy (k2 b > 1), with a
                # when removing it; start at once in the direction τ_c moves the joint
                a, _ = active_acceleration_affine(self.robot, q, v)
                up = self.energy(q, v) < self._target_energy(q, v)
                d = 1 if (a >= 0.0) != up else -1
            else:
                d = self.direction
            self.direction = d
            self.target = hi if d > 0 else lo
        self.k2 = self._k2(q, v)

    def _target_energy(self, q: FloatArray, v: FloatArray | None = None) -> float:
        """E_des, or with ``held_target`` the highest potential with the active joint held.

        With ``coast_loss`` (and ``v``), plus the held coast's friction dissipation from (q, v).
        """
        fr = getattr(self.robot, "friction", None) if self.coast_loss and v is not None else None
        loss = 0.0 if fr is None or v is None else coast_dissipation(self.robot, fr, q, v)
        if not self.held_target:
            return self.E_des + self.target_offset + loss
        from scipy.optimize import minimize_scalar

        p = int(self.robot.passive_idx[0])
        qq = np.array(q, float)

        def neg_p(x: float) -> float:
            qq[p] = x
            return -self.robot.potential_energy(qq)

        xs = np.linspace(-np.pi, np.pi, 73)
        x0 = xs[int(np.argmin([neg_p(x) for x in xs]))]
        res = minimize_scalar(
            neg_p, bounds=(x0 - 0.1, x0 + 0.1), method="bounded", options={"xatol": 1e-10}
        )
        return float(-res.fun) + self.target_offset + loss

    def _within(self, q: FloatArray, v: FloatArray) -> bool:
        if abs(self.energy(q, v) - self._target_energy(q, v)) >= self.delta:
            return False
        # stroke="deficit" may rest up to α_max off c: done only back in [c − α, c + α]
        # (with a margin of α/2 for the brake's overshoot of a bound)
        return self.stroke != "deficit" or abs(float(q[self.k]) - self.center) <= 1.5 * self.alpha

    def _plan_deficit(self, q: FloatArray, v: FloatArray) -> None:
        """``stroke="deficit"``: head where τ_c moves the joint now if there is room."""
        lo, hi = self.center - self.alpha_max, self.center + self.alpha_max
        x = float(q[self.k])
        self.target = hi
        self.k2 = self._k2(q, v)
        want = 1 if self._acc_c(q, v) > 0.0 else -1
        room = hi - x if want > 0 else x - lo
        d = want if room >= self.min_stroke else -want
        if abs(self.energy(q, v) - self._target_energy(q, v)) < self.delta:
            d = 1 if x < self.center else -1  # energy right, joint off c (_within): go back
        if x < lo:
            d = 1
        elif x > hi:
            d = -1
        self.direction = d
        self.target = hi if d > 0 else lo

    def _size_stroke(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """``stroke="deficit"``: end the maneuver where the predicted energy meets the target."""
        if self.stroke != "deficit":
            return
        lo, hi = self.center - self.alpha_max, self.center + self.alpha_max
        d = self.direction
        far = hi if d > 0 else lo
        e_t = self._target_energy(q, v)
        xs, es = predict_maneuver(
            self.robot, self.energy, q, v, self.k2, d, far, torque_limit=self.torque_limit
        )
        x0 = float(q[self.k])
        inner = (self.center - self.alpha, self.center + self.alpha)
        xs, es = xs[1:], es[1:]
        if xs.size == 0:
            x_end, de = x0 + d * self.min_stroke, 0.0
        else:
            sign = 1.0 if self.energy(q, v) < e_t else -1.0
            reached = sign * (es - e_t) >= 0.0
            ins = (xs >= inner[0]) & (xs <= inner[1])
            if reached.any() and ins.any():
                # the target is met on the way: end inside [c − α, c + α] (the seed's interval,
                # so the link can reach the upright) where the energy is closest to it
                j = int(np.argmin(np.where(ins, np.abs(es - e_t), np.inf)))
            elif reached.any():
                j = int(np.argmax(reached))
            else:  # short of the target all the way: the whole stroke
                j = len(xs) - 1
            x_end, de = float(xs[j]), float(es[j] - self.energy(q, v))
        x_end = d * max(d * x_end, d * x0 + self.min_stroke)
        # within [c − α_max, c + α_max]; from outside, brought inside (Sec. 3.3.3.1)
        self.target = float(np.clip(x_end, lo, hi))
        self.strokes.append((float(t), abs(self.target - x0), de))

    def _start_maneuver(self, t: float, q: FloatArray, v: FloatArray) -> None:
        self.sub = "maneuver"
        self.maneuver_starts.append(float(t))
        self._size_stroke(t, q, v)

    def _enter_hold(self, t: float, q: FloatArray, v: FloatArray, reverse: bool = False) -> None:
        self._anchor = float(q[self.k])
        if self.stroke == "deficit":
            self._plan_deficit(q, v)
            self.sub = "hold"
            if self._start_value(q, v) > 0.0:
                self._start_maneuver(t, q, v)
            return
        lo, hi = self.center - self.alpha, self.center + self.alpha
        if reverse:  # braked at a bound: head for the other one
            reached = self.target
            self.target = lo if reached == hi else hi
            self.direction = 1 if self.target > reached else -1
            self.k2 = self._k2(q, v)
        elif self.direction != 0 and lo <= float(q[self.k]) <= hi:
            # the joint stopped inside the interval: try the other way
            self.direction = -self.direction
            self.target = hi if self.direction > 0 else lo
            self.k2 = self._k2(q, v)
        else:
            self._plan(q, v)
        self.sub = "hold"
        if self._start_value(q, v) > 0.0:
            self._start_maneuver(t, q, v)

    def _start_value(self, q: FloatArray, v: FloatArray) -> float:
        """> 0 when a maneuver may start: τ_c moves the joint its way d.

        With ``wrong_way="wait"`` also: the joint does not run against d faster than
        ``WRONG_WAY_TOL``.
        """
        go = self.direction * self._acc_c(q, v)
        if not self._wait:
            return go
        return min(go, self.direction * float(v[self.k]) + self._v_wrong)

    # ---------------------------------------------------------------- stage protocol
    def enter(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Start holding (or finish at once if already at rest with |E − E_des| < δ).

        Re-entrant: a robust hand-over that refuses the linear controller comes back here.
        """
        self.done = False
        self._braked = ""
        if self._within(q, v) and abs(v[self.k]) < 1e-9:
            self.done = True
            return
        # the active angle may have wound round: use the copy of the interval nearest to it
        turns = round((float(q[self.k]) - self.center) / (2 * np.pi))
        self.center += 2 * np.pi * turns
        self.direction = 0
        self._enter_hold(t, q, v)

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """Holding torque (3.6) or rest-to-rest torque (3.31)."""
        if self.sub == "maneuver":
            return np.array([rest_to_rest_torque(self.robot, q, v, self.k2)])
        return held_torque(self.robot, q, v, self._anchor, self.hold_gains)

    def guards(self) -> Sequence[Guard]:
        """Start of a maneuver (hold) or bound reached / velocity reversed (maneuver)."""
        d, k, vw = self.direction, self.k, self._v_wrong
        if self.sub == "hold":
            return [Guard("start", lambda t, q, v: self._start_value(q, v), +1)]
        tgt = self.target
        return [
            Guard("bound", lambda t, q, v: d * (q[k] - tgt), +1),
            Guard("reversed", lambda t, q, v: d * v[k] + vw, -1),
        ]

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> list[Reset]:
        """Brake at the bound (3.12); start the maneuver when τ_c moves the joint the right way."""
        if name == "start":
            self._start_maneuver(t, q, v)
            return []
        self._braked = name
        if name == "bound":
            self.n_maneuvers += 1
            return [ActiveVelocityTarget([0.0], "brake")]
        self.n_retries += 1
        return [ActiveVelocityTarget([0.0], "brake_reversed")]

    def on_reset_done(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """After a brake: done if |E − E_des| < δ, else hold for the next maneuver."""
        braked, self._braked = self._braked, ""
        if not braked:
            return
        if self._within(q, v):
            self.done = True
            return
        self._enter_hold(t, q, v, reverse=braked == "bound")
