"""Energy identification of a planar two-revolute chain from sampled states and torques.

For the Acrobot and the Pendubot (Eq. 3.3) the energy is linear in lumped parameters p,
E = φ(q, v)ᵀ p (see :func:`planar_energy_features`); the energy balance Ė = θ̇_aᵀ τ integrates
to a linear least-squares problem (:class:`EnergyIdentifier`), and p fixes the Lagrangian, hence
M, h, G (:class:`IdentifiedModel`). Used by :mod:`impctl.swingup.adapt`, whose docstring gives
the derivation.

Joint friction F_i = b_i v_i + c_i s(v_i) (:mod:`impctl.swingup.friction`) dissipates vᵀF, so the
balance becomes φ(x_k)ᵀ p + Σ_i (b_i D_i,k + c_i C_i,k) + c = W_k with the integrated
dissipation features D_i,k = ∫ v_i² dt and C_i,k = ∫ v_i s(v_i) dt (trapezoidal like W_k):
still linear, in (p, b, c) (``EnergyIdentifier(friction=...)``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.errors import AdaptationError
from impctl.swingup.friction import JointFriction, smooth_sign

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "N_FEATURES",
    "planar_energy_features",
    "nominal_energy_parameters",
    "EnergyIdentifier",
    "IdentifiedModel",
]

FloatArray = NDArray[np.float64]
N_FEATURES = 8


def planar_energy_features(q: FloatArray, v: FloatArray) -> FloatArray:
    """φ(q, v) with E = φᵀ p for a planar two-revolute chain (module docstring), shape (8,)."""
    q1, q2 = float(q[0]), float(q[1])
    w1, w2 = float(v[0]), float(v[1])
    c2, s2 = math.cos(q2), math.sin(q2)
    x = w1 * w1 + w1 * w2
    return np.array(
        [
            0.5 * w1 * w1,
            w1 * w2 + 0.5 * w2 * w2,
            c2 * x,
            s2 * x,
            math.sin(q1),
            math.cos(q1),
            math.sin(q1 + q2),
            math.cos(q1 + q2),
        ]
    )


def nominal_energy_parameters(
    robot: Robot, n: int = 64, rng_seed: int = 0
) -> tuple[FloatArray, float]:
    """p_n with φᵀ p_n + const = robot.energy, fitted on random states; (p_n, max residual [J]).

    Raises:
        AdaptationError: The robot is not a planar chain of two revolute joints (residual > 1e-6 J:
            its energy is not of the form of :func:`planar_energy_features`).
    """
    if robot.nq != 2 or robot.nv != 2:
        raise AdaptationError(
            f"energy identification needs a planar two-revolute chain (nq = nv = 2); robot "
            f"{robot.name} has nq = {robot.nq}, nv = {robot.nv}"
        )
    rng = np.random.default_rng(rng_seed)
    rows, rhs = [], []
    for _ in range(n):
        q = rng.uniform(-np.pi, np.pi, 2)
        v = rng.uniform(-5.0, 5.0, 2)
        rows.append([*planar_energy_features(q, v), 1.0])
        rhs.append(robot.energy(q, v))
    A, b = np.array(rows), np.array(rhs)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    resid = float(np.max(np.abs(A @ sol - b)))
    if resid > 1e-6:
        raise AdaptationError(
            f"robot {robot.name}: energy is not that of a planar two-revolute chain (fit "
            f"residual {resid:.3g} J); energy identification needs such a chain"
        )
    return sol[:N_FEATURES], resid


class EnergyIdentifier:
    """Least squares on the integrated energy balance φ(x_k)ᵀ p + c = W_k (module docstring).

    Args:
        p_nominal: Prior mean p_n (:func:`nominal_energy_parameters`).
        prior_rel: Prior standard deviation of each parameter relative to its scale
            (max(|p_n,i|, 0.05 max|p_n|)) — the parameter uncertainty, 0.05 for ±5 % links.
        noise_J: Standard deviation of one sample's energy residual [J] (angle noise σ times
            |∂E/∂q|: 0.002 rad × ~25 J/rad ≈ 0.05 J for the Acrobot).
        refit_every: Solve the normal equations every this many samples.
        friction: Also identify each joint's damping b and Coulomb friction c: None (no),
            or their prior mean (e.g. :func:`~impctl.swingup.friction.urdf_friction`).
        friction_prior: Prior standard deviations (σ_b [N·m·s], σ_c [N·m]) of b and c: wide
            (the data decide), finite so that a joint that has not moved keeps its prior.

    Attributes:
        p: The current estimate p̂.
        friction: The current estimate of b, c (None without ``friction``).
        n: Samples used.
    """

    def __init__(
        self,
        p_nominal: ArrayLike,
        *,
        prior_rel: float = 0.05,
        noise_J: float = 0.05,
        refit_every: int = 20,
        friction: JointFriction | None = None,
        friction_prior: tuple[float, float] = (0.5, 0.5),
    ) -> None:
        if not (prior_rel > 0 and noise_J > 0 and refit_every >= 1):
            raise AdaptationError(
                f"prior_rel and noise_J must be > 0 and refit_every ≥ 1, got {prior_rel}, "
                f"{noise_J}, {refit_every}"
            )
        if not all(s > 0 and math.isfinite(s) for s in friction_prior):
            raise AdaptationError(f"friction_prior must be two numbers > 0, got {friction_prior}")
        self.p_nominal = np.asarray(p_nominal, float).reshape(-1)
        scale = np.maximum(np.abs(self.p_nominal), 0.05 * np.max(np.abs(self.p_nominal)))
        lam = (noise_J / (prior_rel * scale)) ** 2  # ridge weights (data rows have unit weight)
        self.friction_nominal = friction
        nf = 0 if friction is None else 2 * friction.damping.size
        prior = np.asarray(lam, float)
        mean = self.p_nominal
        if friction is not None:
            sb, sc = friction_prior
            n2 = friction.damping.size
            prior = np.concatenate([prior, np.full(n2, (noise_J / sb) ** 2)])
            prior = np.concatenate([prior, np.full(n2, (noise_J / sc) ** 2)])
            mean = np.concatenate([mean, friction.damping, friction.coulomb])
        self._nf = nf
        m = N_FEATURES + nf + 1
        self._A0 = np.zeros((m, m))
        self._A0[: m - 1, : m - 1] = np.diag(prior)
        self._b0 = np.zeros(m)
        self._b0[: m - 1] = prior * mean
        self.refit_every = int(refit_every)
        self.reset()

    def reset(self) -> None:
        """Forget every sample (p̂ = p_n)."""
        self._A = self._A0.copy()
        self._b = self._b0.copy()
        self.p = self.p_nominal.copy()
        self.friction = self.friction_nominal
        self.n = 0
        self._W = 0.0
        self._D = np.zeros(self._nf)  # ∫ v_i² dt, then ∫ v_i s(v_i) dt
        self._prev: tuple[float, FloatArray, FloatArray] | None = None

    def update(self, t: float, q: FloatArray, v: FloatArray, tau_prev: FloatArray | None) -> bool:
        """Add sample (t, q, v); ``tau_prev`` is the torque held since the previous sample.

        Returns:
            True when p̂ was re-solved at this sample.
        """
        if self._prev is not None and tau_prev is not None:
            t0, _, v0 = self._prev
            self._W += float(np.dot(tau_prev, 0.5 * (v0 + v))) * (t - t0)
        if self._nf and self._prev is not None:
            t0, _, v0 = self._prev
            va, vb = np.asarray(v0, float), np.asarray(v, float)
            dt = t - t0
            self._D += (
                0.5
                * dt
                * np.concatenate([va * va + vb * vb, va * smooth_sign(va) + vb * smooth_sign(vb)])
            )
        self._prev = (float(t), q, v)
        r = np.empty(N_FEATURES + self._nf + 1)
        r[:N_FEATURES] = planar_energy_features(q, v)
        r[N_FEATURES : N_FEATURES + self._nf] = self._D
        r[-1] = 1.0
        self._A += np.outer(r, r)
        self._b += r * self._W
        self.n += 1
        if self.n % self.refit_every:
            return False
        sol = np.linalg.solve(self._A, self._b)
        self.p = sol[:N_FEATURES]
        if self._nf:
            n2 = self._nf // 2
            f = sol[N_FEATURES : N_FEATURES + self._nf]
            self.friction = JointFriction(f[:n2], f[n2:])
        return True


class IdentifiedModel:
    """The controller's robot with the dynamics of the identified energy parameters p̂.

    The energy parameters fix the Lagrangian T − P of the planar two-revolute chain, hence its
    whole dynamics: with β = −p̂₂ sin θ2 + p̂₃ cos θ2,

    * M11 = p̂₀ + 2 (p̂₂ cos θ2 + p̂₃ sin θ2), M12 = p̂₁ + p̂₂ cos θ2 + p̂₃ sin θ2, M22 = p̂₁
      (Eq. 3.3: q1 + q2 + 2 q3 cos θ2, q2 + q3 cos θ2, q2);
    * Coriolis/centrifugal terms (Christoffel symbols): h1 = β (2 θ̇1 θ̇2 + θ̇2²), h2 = −β θ̇1²;
    * G = ∂P/∂q with P = p̂₄ sin θ1 + p̂₅ cos θ1 + p̂₆ sin(θ1 + θ2) + p̂₇ cos(θ1 + θ2);
    * energy Ê = (φ(q, v) − φ(q_ref, 0))ᵀ p̂, zero at the robot's energy reference.

    Every other attribute (actuation, joint split, names) is the nominal robot's. The swing-up
    stages are given this model, so their energies, holding torques, a(q, v), b(q) (Eq. 3.39)
    and effective inertias are the identified ones. With p̂ = p_n it reproduces Pinocchio's
    M, h, G and energy of the nominal robot (``tests/test_swingup_adapt.py``).
    """

    def __init__(self, robot: Robot, p: ArrayLike, friction: JointFriction | None = None) -> None:
        self._robot = robot
        self.p = np.asarray(p, float)
        #: Joint friction added to the bias (None: a frictionless chain).
        self.friction = friction
        self._q_ref = np.asarray(robot.energy_reference_q, float)
        self._z = np.zeros(robot.nv)

    def __getattr__(self, name: str) -> Any:
        if name == "_robot":
            raise AttributeError(name)
        return getattr(self._robot, name)

    def mass_matrix(self, q: FloatArray) -> FloatArray:
        """M̂(q), shape (2, 2)."""
        p = self.p
        c2, s2 = math.cos(float(q[1])), math.sin(float(q[1]))
        x = p[2] * c2 + p[3] * s2
        return np.array([[p[0] + 2.0 * x, p[1] + x], [p[1] + x, p[1]]])

    def gravity(self, q: FloatArray) -> FloatArray:
        """Ĝ(q) = ∂P̂/∂q, shape (2,)."""
        p = self.p
        q1, q12 = float(q[0]), float(q[0]) + float(q[1])
        g2 = p[6] * math.cos(q12) - p[7] * math.sin(q12)
        return np.array([p[4] * math.cos(q1) - p[5] * math.sin(q1) + g2, g2])

    def bias(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """ĥ(q, v) = Ĉ(q, v) v + Ĝ(q) (+ F̂(v) with friction), shape (2,)."""
        p = self.p
        c2, s2 = math.cos(float(q[1])), math.sin(float(q[1]))
        beta = -p[2] * s2 + p[3] * c2
        w1, w2 = float(v[0]), float(v[1])
        h = np.array([beta * (2.0 * w1 * w2 + w2 * w2), -beta * w1 * w1]) + self.gravity(q)
        return h if self.friction is None else h + self.friction.torque(v)

    def forward_dynamics(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
        """v̇ = M̂⁻¹ (τ − ĥ)."""
        return np.linalg.solve(self.mass_matrix(q), np.asarray(tau, float) - self.bias(q, v))

    def energy(self, q: FloatArray, v: FloatArray) -> float:
        """Ê(q, v) [J]."""
        return float(
            (planar_energy_features(q, v) - planar_energy_features(self._q_ref, self._z)) @ self.p
        )

    def potential_energy(self, q: FloatArray) -> float:
        """Ê(q, 0) [J]."""
        return self.energy(q, self._z)

    def kinetic_energy(self, q: FloatArray, v: FloatArray) -> float:
        """½ vᵀ M̂ v [J]."""
        va = np.asarray(v, float)
        return float(0.5 * va @ self.mass_matrix(q) @ va)
