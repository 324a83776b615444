"""Xin–Kaneda storage-function swing-up (Eqs. 3.37–3.42) and its impulsive variant (3.45–3.50).

Conventions (read before comparing with other ports): q = (θ1, θ2), θ1 of link 1 from the
horizontal, θ2 relative, counter-clockwise positive; upright (π/2, 0), hanging (−π/2, 0).
Energy E is the robot's total energy with the potential **zero at the hanging equilibrium**
(sidecar ``reference_q``), so E_des = 49.05 J for Eq. (3.32) and E ≥ 0 everywhere. Xin and
Kaneda's own paper and many ports put the potential zero at the pivot (E_des = 24.5 J) or
measure θ1 from the downward vertical; the law (3.38) only sees E − E_des and is unchanged, but
the printed non-singularity condition (3.40), k_d min b > k_e E_des, is not: with the seed's
E_des = 49.05 J and the gains (3.65) it reads 30.7 > 49.05 and fails, while the exact condition
min over q of k_d b(θ2) + k_e (P(q) − E_des) > 0 holds (:func:`singularity_margin`).

The active coordinate (θ2 for the Acrobot) is written ``q_a``; with v̇_a = a + b τ
(:func:`~impctl.swingup.holding.active_acceleration_affine`, Eq. 3.39 with q1q2 in b's
denominator — the seed prints q1q1):

* storage function (3.37): V = ½[k_p (q_a − c)² + k_d v_a² + k_e (E − E_des)²];
* control (3.38), (3.42): τ_c = −(k_p (q_a − c) + k_d a + k_c v_a)/(k_d b + k_e (E − E_des)),
  giving V̇ = −k_c v_a² (3.41); k_c may depend on V (Eq. 3.65: k_c = 100/(1 + 0.14 V));
* impulsive braking on ρ(x) = {v_a v̇_a < 0} (3.49)–(3.50): v_a⁺ = 0, i.e. the impulse (3.47)
  τ_i = −m v_a⁻ with m the effective inertia; ΔV of Eq. (3.54) ≤ 0;
* Appendix A / Theorem 3.4.1: :func:`theorem_3_4_1_check` finds Ω (A.1–A.2), S₂ (A.3–A.4),
  compares V on S₂ with V(x0) and checks v_a·q_a⁽³⁾ ≥ 0 (3.64) where V ≤ V(x0).

Angle convention: the laws expect the **continuous (unwrapped) active angle** q_a — V and the
k_p (q_a − c) term count turns of the elbow, so the same physical state with q_a wrapped to
[−π, π) gives a torque different by 2π k_p/(k_d b + k_e (E − E_des)) (up to ≈217 N·m along the
Xin–Kaneda swing-up of Eq. 3.65). No wrap-invariant form exists without changing the law (it
would jump at q_a = c ± π); :class:`impctl.policies.Policy` unwraps the samples it is given,
which makes the policy independent of the caller's convention. θ1 enters only through E and
a, b, which are 2π-periodic.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq, fsolve

from impctl.angles import wrap_angle
from impctl.errors import ImpctlError
from impctl.hybrid import ActiveVelocityTarget, Guard, Reset
from impctl.swingup.holding import active_acceleration_affine

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "StorageGains",
    "storage_function",
    "xin_kaneda_torque",
    "singularity_margin",
    "StorageFunctionSwingUp",
    "capture_measure",
    "omega_equilibria",
    "theorem_3_4_1_check",
]

FloatArray = NDArray[np.float64]
TorqueLaw = Callable[..., float]


@dataclass(frozen=True)
class StorageGains:
    """Gains of Eqs. (3.37)–(3.42).

    Attributes:
        kp: k_p [N·m/rad]. kd: k_d. ke: k_e [1/J].
        kc: k_c, a constant or, when ``kc_V`` is given, k_c = kc / (1 + kc_V V) (Eq. 3.65).
        kc_V: Coefficient of V in the denominator of a V-dependent k_c (0: constant).
    """

    kp: float
    kd: float
    ke: float
    kc: float
    kc_V: float = 0.0

    def kc_of(self, V: float) -> float:
        """k_c at storage value V."""
        return self.kc / (1.0 + self.kc_V * V) if self.kc_V else self.kc


def storage_function(
    robot: Robot, q: FloatArray, v: FloatArray, g: StorageGains, E_des: float, center: float = 0.0
) -> float:
    """V of Eq. (3.37) [J·(1/J)... as printed: ½(k_p e² + k_d v_a² + k_e (E − E_des)²)]."""
    k = int(robot.active_idx[0])
    e = float(q[k]) - center
    Et = robot.energy(q, v) - E_des
    return 0.5 * (g.kp * e**2 + g.kd * float(v[k]) ** 2 + g.ke * Et**2)


def _denominator_check(den: float) -> None:
    if abs(den) < 1e-9:
        raise ImpctlError(
            "storage-function control is singular (k_d b + k_e (E − E_des) = 0); "
            "choose k_d/k_e larger (Eq. 3.40)"
        )


def xin_kaneda_torque(
    robot: Robot, q: FloatArray, v: FloatArray, g: StorageGains, E_des: float, center: float = 0.0
) -> float:
    """Continuous control of Eqs. (3.38), (3.42) [N·m]."""
    k = int(robot.active_idx[0])
    a, b = active_acceleration_affine(robot, q, v)
    Et = robot.energy(q, v) - E_des
    kc = g.kc_of(storage_function(robot, q, v, g, E_des, center))
    den = g.kd * b + g.ke * Et
    _denominator_check(den)
    return -(g.kp * (float(q[k]) - center) + g.kd * a + kc * float(v[k])) / den


def singularity_margin(
    robot: Robot, g: StorageGains, E_des: float, n: int = 181
) -> dict[str, float]:
    """The printed condition (3.40) and the exact one, on a grid of configurations.

    Returns:
        ``kd_min_b`` (k_d min b), ``ke_E_des`` (k_e E_des), ``printed_holds`` (bool as float),
        ``exact_min`` = min over q of k_d b(q) + k_e (P(q) − E_des) (> 0: never singular, since
        E ≥ P), ``exact_holds``.
    """
    th = np.linspace(-np.pi, np.pi, n)
    bmin, exact = np.inf, np.inf
    z = np.zeros(robot.nv)
    for t1 in th:
        for t2 in th:
            q = np.array([t1, t2])
            _, b = active_acceleration_affine(robot, q, z)
            bmin = min(bmin, b)
            exact = min(exact, g.kd * b + g.ke * (robot.potential_energy(q) - E_des))
    return {
        "kd_min_b": float(g.kd * bmin),
        "ke_E_des": float(g.ke * E_des),
        "printed_holds": bool(g.kd * bmin > g.ke * E_des),
        "exact_min": float(exact),
        "exact_holds": bool(exact > 0.0),
    }


def capture_measure(q: FloatArray, v: FloatArray, q_up: ArrayLike) -> float:
    """|Δθ1| + |Δθ2| + 0.1(|θ̇1| + |θ̇2|), angles wrapped to [−π, π) (switching function)."""
    dq = np.asarray(q, float) - np.asarray(q_up, float)
    dq = wrap_angle(dq)
    return float(np.sum(np.abs(dq)) + 0.1 * np.sum(np.abs(v)))


class StorageFunctionSwingUp:
    """Stage: storage-function control until the state enters the capture region.

    Args:
        robot: One-actuator robot.
        gains: :class:`StorageGains`.
        E_des: Desired energy [J].
        law: Torque law (robot, q, v, gains, E_des, center) → τ; default Eq. (3.38);
            :func:`impctl.swingup.alternate.alternate_torque` gives Eq. (3.69).
        impulsive: Brake the active joint whenever x enters ρ(x) (Eqs. 3.47–3.50).
        q_up: Upright configuration.
        capture_eps: The stage ends when :func:`capture_measure` < capture_eps.
        center: Desired active coordinate [rad].
        stall_exit: Also end the stage when the law has stalled short of the target: at an
            apex of the passive link (its velocity changes sign; events closer than 0.25 s
            are ignored) the deficit d = E_des − E is within ``stall_band`` · E_des and
            changed by less than ½|d| since the previous apex (V̇ = −k_c v_a² of Eq. 3.41
            vanishes on such a swing). A following stage (e.g. rest-to-rest regulation) then
            closes d.
        stall_band: See ``stall_exit`` (relative to E_des).
    """

    def __init__(
        self,
        robot: Robot,
        gains: StorageGains,
        E_des: float,
        *,
        law: TorqueLaw | None = None,
        impulsive: bool = False,
        q_up: ArrayLike = (np.pi / 2, 0.0),
        capture_eps: float = 0.2,
        center: float = 0.0,
        stall_exit: bool = False,
        stall_band: float = 0.1,
    ) -> None:
        self.stall_exit = bool(stall_exit)
        self.stall_band = float(stall_band)
        self.stalls: list[tuple[float, float]] = []  # (t, deficit) when the stage stalled
        self._d_prev: float | None = None
        self._t_apex = -np.inf
        self._stalled = False
        self.robot, self.gains, self.E_des = robot, gains, float(E_des)
        self.law = law or xin_kaneda_torque
        self.impulsive = impulsive
        self.q_up = np.asarray(q_up, float)
        self.capture_eps = float(capture_eps)
        self.center = float(center)
        self.k = int(robot.active_idx[0])
        self.phase = "storage_impulsive" if impulsive else "storage"
        self.done = False
        self._captured = False

    def enter(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Nothing to prepare (re-entrant: a refused hand-over may come back here)."""
        self.done = False
        self._captured = False
        self._stalled = False
        self._d_prev = None

    def tau_c(self, q: FloatArray, v: FloatArray) -> float:
        """The continuous law."""
        return self.law(self.robot, q, v, self.gains, self.E_des, self.center)

    def active_acc(self, q: FloatArray, v: FloatArray) -> float:
        """v̇_a = a + b τ_c under the continuous law."""
        a, b = active_acceleration_affine(self.robot, q, v)
        return a + b * self.tau_c(q, v)

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """τ_c of Eq. (3.38) (or the law given)."""
        return np.array([self.tau_c(q, v)])

    def guards(self) -> Sequence[Guard]:
        """Capture region; with impulses also entry into ρ(x) (v_a v̇_a falls through 0)."""
        eps, qu, k = self.capture_eps, self.q_up, self.k
        gs = [Guard("capture", lambda t, q, v: eps - capture_measure(q, v, qu), +1)]
        if self.impulsive:
            gs.append(Guard("rho", lambda t, q, v: float(v[k]) * self.active_acc(q, v), -1))
        if self.stall_exit:
            p = int(self.robot.passive_idx[0])
            gs.append(Guard("passive_apex", lambda t, q, v: float(v[p]), 0))
        return gs

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> list[Reset]:
        """Brake (3.47) on ρ; finish on capture."""
        if name == "rho":
            return [ActiveVelocityTarget([0.0], "rho_brake")]
        if name == "passive_apex":
            if t - self._t_apex >= 0.25:
                self._t_apex = float(t)
                d = self.E_des - float(self.robot.energy(q, v))
                prev, self._d_prev = self._d_prev, d
                if (
                    prev is not None
                    and abs(d) < self.stall_band * self.E_des
                    and abs(d - prev) < 0.5 * abs(d)
                ):
                    self._stalled = True
                    self.stalls.append((float(t), d))
            return []
        self._captured = True
        return []

    def on_reset_done(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Done once captured (or, with ``stall_exit``, stalled)."""
        self.done = self._captured or self._stalled


# ----------------------------------------------------------------------- Appendix A
def omega_equilibria(
    robot: Robot, g: StorageGains, E_des: float, center: float = 0.0, grid: int = 25
) -> list[FloatArray]:
    """Closed-loop equilibria (q̄, 0) of the storage-function laws other than the goal (Ω, 3.44).

    At rest, q̄ is an equilibrium iff the passive gravity vanishes, G_p(q̄) = 0, and
    k_p (q̄_a − c) + k_e (P(q̄) − E_des) G_a(q̄) = 0 (A.2 with τ_h = G_a, k_e kept); the same set
    for Eqs. (3.38) and (3.69). Solved from a grid of starts; angles wrapped to [−π, π).
    """
    p, a = int(robot.passive_idx[0]), int(robot.active_idx[0])

    def F(x: FloatArray) -> FloatArray:
        G = robot.gravity(x)
        Et = robot.potential_energy(x) - E_des
        return np.array([G[p], g.kp * (x[a] - center) + g.ke * Et * G[a]])

    sols: list[FloatArray] = []
    for s1 in np.linspace(-np.pi, np.pi, grid, endpoint=False):
        for s2 in np.linspace(-np.pi, np.pi, grid, endpoint=False):
            x, _, ier, _ = fsolve(F, np.array([s1, s2]), full_output=True, xtol=1e-13)
            if ier != 1 or np.max(np.abs(F(x))) > 1e-8:
                continue
            x = wrap_angle(x)
            if not any(np.allclose(x, s, atol=1e-6) for s in sols):
                sols.append(x)
    z = np.zeros(robot.nv)
    return [s for s in sols if storage_function(robot, s, z, g, E_des, center) > 1e-9]


@dataclass
class TheoremCheck:
    """Result of the Appendix A procedure for Theorem 3.4.1."""

    V0: float
    omega: list[list[float]]
    S2: list[dict[str, Any]] = field(default_factory=list)
    condition_holds: bool = True
    S2_empty_below_V0: bool = True

    def as_dict(self) -> dict[str, Any]:
        """JSON-able."""
        return {
            "V0": self.V0,
            "omega": self.omega,
            "S2": self.S2,
            "condition_holds": self.condition_holds,
            "S2_empty_below_V0": self.S2_empty_below_V0,
        }


def theorem_3_4_1_check(
    robot: Robot,
    g: StorageGains,
    E_des: float,
    q0: ArrayLike,
    v0: ArrayLike,
    law: TorqueLaw | None = None,
    center: float = 0.0,
    v_max: float = 60.0,
    n_scan: int = 6001,
) -> TheoremCheck:
    """Appendix A: Ω (A.1–A.2), S₂ (A.3–A.4), V on S₂ vs V(x0), condition (3.64).

    For each q̄ in Ω, the pre-impulse states that the brake (3.47) maps onto (q̄, 0) have
    v_p⁻ = −M_pp⁻¹ M_pa v_a⁻ (A.3: zero passive velocity after braking) and lie on S(x), i.e.
    v̇_a(q̄, v⁻) = 0 under the continuous law (A.4); the non-zero roots v_a⁻ are found by a scan
    of [−v_max, v_max] and Brent's method. At each, V(x⁻) is compared with V(x0) and
    v_a q_a⁽³⁾ (q_a⁽³⁾ = ∇v̇_a · ẋ by central differences along the flow) is evaluated.

    Returns:
        :class:`TheoremCheck`: ``S2_empty_below_V0`` (the seed's finding for 3.65 and 3.71) and
        ``condition_holds`` (3.64 on every S₂ point with V ≤ V(x0)).
    """
    law = law or xin_kaneda_torque
    p, a = robot.passive_idx, int(robot.active_idx[0])
    q0a, v0a = robot.check_state(q0, v0)
    V0 = storage_function(robot, q0a, v0a, g, E_des, center)

    def vel(qb: FloatArray, va: float) -> FloatArray:
        M = robot.mass_matrix(qb)
        v = np.zeros(robot.nv)
        v[a] = va
        pi = np.asarray(p, dtype=np.intp)
        v[pi] = -np.linalg.solve(M[np.ix_(pi, pi)], M[pi, a] * va)
        return v

    def acc_a(qb: FloatArray, v: FloatArray) -> float:
        aa, bb = active_acceleration_affine(robot, qb, v)
        return aa + bb * law(robot, qb, v, g, E_des, center)

    def flow(qb: FloatArray, v: FloatArray) -> FloatArray:
        tau = law(robot, qb, v, g, E_des, center)
        return np.concatenate([v, robot.forward_dynamics(qb, v, robot.S @ np.array([tau]))])

    omega = omega_equilibria(robot, g, E_des, center)
    out = TheoremCheck(V0=V0, omega=[o.tolist() for o in omega])
    grid = np.linspace(-v_max, v_max, n_scan)
    for qb in omega:
        vals = np.array([acc_a(qb, vel(qb, x)) for x in grid])
        for i in range(len(grid) - 1):
            x0_, x1_ = grid[i], grid[i + 1]
            if vals[i] == 0.0 or vals[i] * vals[i + 1] < 0.0:
                r = (
                    x0_
                    if vals[i] == 0.0
                    else brentq(lambda s, qb=qb: acc_a(qb, vel(qb, s)), x0_, x1_, xtol=1e-12)
                )
                if abs(r) < 1e-6:
                    continue
                v = vel(qb, r)
                Vm = storage_function(robot, qb, v, g, E_des, center)
                f = flow(qb, v)
                h = 1e-6
                x3 = (
                    acc_a(qb + h * f[: robot.nq], v + h * f[robot.nq :])
                    - acc_a(qb - h * f[: robot.nq], v - h * f[robot.nq :])
                ) / (2 * h)
                cond = float(v[a] * x3)
                pt = {
                    "q": qb.tolist(),
                    "v_minus": v.tolist(),
                    "V": Vm,
                    "below_V0": bool(Vm <= V0),
                    "va_qa3": cond,
                }
                out.S2.append(pt)
                if Vm <= V0:
                    out.S2_empty_below_V0 = False
                    if cond < 0.0:
                        out.condition_holds = False
    return out
