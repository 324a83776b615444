"""Energy swing-ups that adapt to model error: energy identification and the apex rule.

The swing-up laws of Chapters 2–3 regulate the *model's* energy E(q, v) to E_des = E(upright)
(Eqs. 3.29–3.31 rest-to-rest, 3.33 pumping, 3.38 / 3.69 storage functions). On a plant whose link
parameters differ from the model's (±5 % in the robustness table), E(q, v) of the model is not
conserved along the plant's free motion and E(upright) of the plant differs from E_des, so a
regulation that converges on the model leaves the real orbit short of (or past) the upright.
Two corrections, both driven only by the samples a policy sees:

* **energy identification** (:mod:`impctl.swingup.identify`). For a planar chain of two
  parallel revolute joints (the Acrobot and the Pendubot of Eq. 3.3) the energy is *linear*
  in a vector of lumped parameters p (the seed's q1 … q5 of Eq. 3.3 plus the off-axis terms
  of a general COM), E = φ(q, v)ᵀ p with

      φ = [½ θ̇1², θ̇1 θ̇2 + ½ θ̇2², cos θ2 (θ̇1² + θ̇1 θ̇2), sin θ2 (θ̇1² + θ̇1 θ̇2),
           sin θ1, cos θ1, sin(θ1 + θ2), cos(θ1 + θ2)]

  (M11 = q1 + q2 + 2 q3 cos θ2, M12 = q2 + q3 cos θ2, M22 = q2 and P = g (q4 sin θ1 + q5
  sin(θ1 + θ2)) in the seed's coordinates; a COM off the link axis adds the sine/cosine twins).
  The plant's energy balance Ė = θ̇_aᵀ τ (the work of the actuator, zero on passive joints)
  integrates, between the first sample and sample k, to φ(x_k)ᵀ p + c = W_k with
  W_k = Σ τ_j · ½ (v_j + v_{j+1}) Δt_j (the torque is held over each period) and c = −E(x_0):
  linear least squares in (p, c). A ridge prior pulls p towards the nominal p_n (fitted to the
  model's own Pinocchio energy, residual ~1e-12 J), so p̂ = p_n before any data. The controller
  then uses Ê(q, v) = (φ(q, v) − φ(q_ref, 0))ᵀ p̂ (zero at the robot's energy reference) and
  Ê_des = Ê(q_up, 0).
* **the apex rule** (:class:`EnergyAdaptation`, a correction of the target itself). At an apex
  of the passive link (its velocity changes sign between samples) the state is at rest in the
  passive coordinate; if the orbit reached the upright there, Ê(apex) = Ê(q_up, 0). The
  deficit d = Ê_des − Ê(apex) is added to the energy target (E_target ← E_target + κ d) when
  the controller is in a coasting phase (``storage``, ``storage_impulsive``, ``hold``) and
  |d| < ``d_max`` (the swing is within the model-error band of the upright: during pumping the
  deficit is tens of joules and no update is made). At the fixed point Ê(apex) = Ê(q_up, 0),
  i.e. the apex *is* the upright (P has its unique maximum there) — the condition the energy
  laws are meant to reach, now measured on the plant instead of assumed from the model. The
  storage-function laws (3.38), (3.69) need it even with the exact energy: V̇ = −k_c θ̇2²
  (3.41) uses the model's a(q, v), b(q) of Eq. (3.39), and with a wrong a, b the closed loop
  settles on a swing with θ2 ≈ 0 and E − E_des ≈ (k_d/k_e)(a b_r/a_r − b) ≠ 0 (the invariance
  condition of the law, with a_r, b_r the plant's).

:class:`EnergyAdaptation` wraps a swing-up controller (a :class:`~.staged.StagedController` or
a :class:`~.handover.RoaHandover` around one); :class:`impctl.policies.Policy` feeds it every
sample through ``observe(t, q, v, tau)``. impctl's own simulator does not call ``observe``: in
``impctl.simulate`` the wrapped controller runs unchanged (its model is the plant there).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.angles import wrap_angle
from impctl.errors import AdaptationError
from impctl.hybrid import Guard, Reset
from impctl.swingup.friction import JointFriction, urdf_friction
from impctl.swingup.identify import EnergyIdentifier, IdentifiedModel, nominal_energy_parameters

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "EnergyAdaptation",
    "adaptation_plan",
    "ADAPT_MODES",
    "APEX_PHASES",
    "MODELS",
]

FloatArray = NDArray[np.float64]

#: ``adapt`` options: none, the apex rule on the model's energy, identification + apex rule.
ADAPT_MODES = ("none", "apex", "identify", "identify+apex")
#: Models the hand-over's rollout test and the linear stage's gain are computed on
#: (``rollout_model``, ``linear_model``).
MODELS = ("nominal", "identified")
#: Phases in which the apex rule updates the energy target (the swing coasts or is regulated
#: by the storage function; pumping and rest-to-rest maneuvers change E on purpose).
APEX_PHASES = ("storage", "storage_impulsive", "hold")


class EnergyAdaptation:
    """A swing-up controller whose energy and energy target adapt to the plant (module doc).

    Args:
        inner: The controller (``StagedController`` or ``RoaHandover``).
        staged: The :class:`~.staged.StagedController` (``inner`` itself or the one it wraps).
        robot: The nominal model.
        mode: ``"apex"`` (the apex rule on the model's energy) or ``"identify"``
            (identification of the energy, then the apex rule on Ê).
        q_up: Upright configuration.
        gain: κ of the apex rule (1: the whole deficit per apex).
        d_max: Largest |deficit| the apex rule acts on [J] (default 0.1 E_des: ±5 % links).
        rollout_model: ``"identified"`` (with identification): the ROA hand-over's rollout
            test simulates the identified model instead of the nominal one.
        friction: Identify joint friction too (``mode="identify..."``): the prior mean of the
            damping and Coulomb coefficients (:class:`~impctl.swingup.friction.JointFriction`,
            e.g. the URDF's); the identified model's bias then includes it. None: a
            frictionless chain.
        friction_prior: Prior standard deviations (σ_b, σ_c) of the friction
            (:class:`~impctl.swingup.identify.EnergyIdentifier`); tiny: the given values fixed.
        identify_links: Identify the link parameters (False: they keep the nominal values,
            only the friction is identified).
        linear_model: ``"identified"`` (with identification): the linear stage's LQR gain
            (Q = I, R = 1, as designed) is recomputed on the identified model's linearisation
            whenever p̂ changes outside the linear stage. A ±5 % plant under the nominal
            gain can have its slowest closed-loop mode at ≈ −1 s⁻¹ against −2.2 s⁻¹ designed.
            The ROA's P and level stay nominal.

    Attributes:
        offset: Current correction of the energy target [J].
        apexes: (t, deficit, applied) of every apex seen.
        identifier: The :class:`EnergyIdentifier` (``mode="identify"``), else None.

    Raises:
        AdaptationError: Unknown mode or rollout model, κ not in (0, 2), d_max ≤ 0, or
            (``identify``) a robot that is not a planar two-revolute chain.
    """

    def __init__(
        self,
        inner: Any,
        staged: Any,
        robot: Robot,
        *,
        mode: str = "identify",
        q_up: ArrayLike = (np.pi / 2, 0.0),
        gain: float = 1.0,
        d_max: float | None = None,
        stall: float = 0.5,
        min_interval: float = 0.25,
        rollout_model: str = "nominal",
        friction: JointFriction | None = None,
        friction_prior: tuple[float, float] = (0.5, 0.5),
        identify_links: bool = True,
        linear_model: str = "nominal",
    ) -> None:
        if mode not in ADAPT_MODES[1:]:
            raise AdaptationError(
                f"adapt mode must be one of {', '.join(ADAPT_MODES[1:])}, got {mode!r}"
            )
        if not 0.0 < gain < 2.0:
            raise AdaptationError(f"apex gain κ must be in (0, 2), got {gain}")
        if rollout_model not in MODELS:
            raise AdaptationError(
                f"rollout_model must be one of {', '.join(MODELS)}, got {rollout_model!r}"
            )
        if linear_model not in MODELS:
            raise AdaptationError(
                f"linear_model must be one of {', '.join(MODELS)}, got {linear_model!r}"
            )
        self.linear_model = linear_model
        self.inner, self.staged, self.robot, self.mode = inner, staged, robot, mode
        self.q_up = np.asarray(q_up, float)
        self.gain = float(gain)
        self.E_des_nominal = float(robot.energy(self.q_up, np.zeros(robot.nv)))
        self.d_max = 0.1 * self.E_des_nominal if d_max is None else float(d_max)
        if not self.d_max > 0:
            raise AdaptationError(f"d_max must be > 0 J, got {self.d_max}")
        self.p_passive = int(robot.passive_idx[0])
        self.identifier: EnergyIdentifier | None = None
        self.model: Any = robot
        self.use_apex = mode in ("apex", "identify+apex")
        if mode in ("identify", "identify+apex"):
            p_n, _ = nominal_energy_parameters(robot)
            self.identifier = EnergyIdentifier(
                p_n,
                prior_rel=0.05 if identify_links else 1e-6,
                friction=friction,
                friction_prior=friction_prior,
            )
            self.model = IdentifiedModel(robot, p_n, friction)
            self._install_model()
            if rollout_model == "identified" and hasattr(inner, "roa"):
                inner.robot = self.model  # the hand-over's rollouts run on the identified plant
        self.offset = 0.0
        self.apexes: list[tuple[float, float, bool]] = []
        self._vp_prev: float | None = None
        self._up_prev: float | None = None
        self._d_prev: float | None = None
        self.stall = float(stall)
        self.min_interval = float(min_interval)
        self._t_event = -math.inf
        # the passive link's absolute angle: sum of the joint angles up to the passive one
        self._chain = np.array([1.0 if i <= self.p_passive else 0.0 for i in range(robot.nq)])
        self._abs_up = float(self._chain @ self.q_up)
        self._push_target()

    # -------------------------------------------------------------- forwarding
    def __getattr__(self, name: str) -> Any:  # transitions, time_entered, …
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    @property
    def phase(self) -> str:
        """The wrapped controller's phase."""
        return str(self.inner.phase)

    def start(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Start the wrapped controller."""
        self.inner.start(t, q, v)

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """The wrapped controller's torque."""
        return np.asarray(self.inner.torque(t, q, v), float)

    def guards(self) -> Sequence[Guard]:
        """The wrapped controller's guards."""
        return self.inner.guards()

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> Sequence[Reset]:
        """Delegate."""
        return self.inner.on_guard(name, t, q, v)

    def on_reset_done(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Delegate."""
        self.inner.on_reset_done(t, q, v)

    # -------------------------------------------------------------- adaptation
    @property
    def E_target(self) -> float:  # noqa: N802 - the seed's symbol
        """The energy target the stages regulate to now [J] (Ê_des + offset)."""
        return self.E_des_hat + self.offset

    @property
    def E_des_hat(self) -> float:  # noqa: N802
        """Ê(q_up, 0) of the current energy model [J]."""
        return float(self.model.energy(self.q_up, np.zeros(self.robot.nv)))

    def observe(self, t: float, q: FloatArray, v: FloatArray, tau: FloatArray | None) -> None:
        """One sample: ``tau`` was held since the previous one (called by the policy)."""
        changed = False
        if self.identifier is not None and self.identifier.update(t, q, v, tau):
            self.model.p = self.identifier.p
            self.model.friction = self.identifier.friction
            changed = True
            if self.linear_model == "identified" and self.phase != "linear":
                self._redesign_linear()
        event = self._passive_event(q, v)
        if event and t - self._t_event < self.min_interval:
            event = ""  # chatter (e.g. at rest near the upright under a hand-over): not a swing
        if event:
            self._t_event = float(t)
            d = self.E_des_hat - float(self.model.energy(q, v))
            prev = self._d_prev
            self._d_prev = d
            stalled = prev is not None and abs(d - prev) < self.stall * abs(d)
            applied = (
                self.use_apex and self.phase in APEX_PHASES and abs(d) < self.d_max and stalled
            )
            self.apexes.append((float(t), d, applied))
            if applied:
                self.offset = float(np.clip(self.offset + self.gain * d, -self.d_max, self.d_max))
                self._d_prev = None  # the next event sees the new target: no stall yet
                changed = True
        if changed:
            self._push_target()

    def _passive_event(self, q: FloatArray, v: FloatArray) -> str:
        """The passive event since the previous sample: ``"apex"``, ``"passage"`` or ``""``.

        ``"apex"``: the passive velocity changed sign; ``"passage"``: the passive link passed
        its upright angle.
        """
        vp = float(v[self.p_passive])
        up = wrap_angle(float(self._chain @ q - self._abs_up))
        vprev, uprev = self._vp_prev, self._up_prev
        self._vp_prev, self._up_prev = vp, up
        if vprev is None or uprev is None:
            return ""
        if (vprev > 0.0 >= vp) or (vprev < 0.0 <= vp):
            return "apex"
        if abs(up) < 0.5 and abs(uprev) < 0.5 and (uprev < 0.0 <= up or uprev > 0.0 >= up):
            return "passage"
        return ""

    def _redesign_linear(self) -> None:
        """The linear stage's gain from the identified model's linearisation (same Q, R)."""
        from impctl.linear import linearize, lqr

        fb = getattr(self.staged.stages[-1], "feedback", None)
        if fb is None:
            return
        A, B = linearize(self.model, fb.q_eq, fb.tau_eq)
        fb.K[...] = lqr(A, B, np.eye(A.shape[0]), np.eye(B.shape[1]))

    def _install_model(self) -> None:
        for st in self.staged.stages:
            if hasattr(st, "robot"):
                st.robot = self.model
            if hasattr(st, "energy"):
                st.energy = self.model.energy

    def _push_target(self) -> None:
        for st in self.staged.stages:
            if hasattr(st, "target_offset"):  # rest-to-rest: E_des or its held target, + offset
                st.E_des = self.E_des_hat
                st.target_offset = self.offset
            elif hasattr(st, "E_des"):
                st.E_des = self.E_target


def adaptation_plan(adapt: str, friction: str, robot: Robot) -> tuple[str, dict[str, Any]] | None:
    """The :class:`EnergyAdaptation` mode and options for a swing-up's ``adapt`` and ``friction``.

    ``friction="identify"`` identifies b and c from the samples with the URDF's as the prior
    (the link parameters only if ``adapt`` identifies them too); ``friction="urdf"`` with an
    identifying ``adapt`` keeps the URDF's friction in the identified model, fixed. None: no
    adaptation (``adapt="none"`` and no friction identification).
    """
    identify = adapt.startswith("identify")
    if adapt == "none" and friction != "identify":
        return None
    kw: dict[str, Any] = {}
    if friction != "none" and (identify or friction == "identify"):
        kw = {"friction": urdf_friction(robot), "identify_links": identify}
        if friction == "urdf":
            kw["friction_prior"] = (1e-9, 1e-9)
    mode = adapt
    if friction == "identify" and not identify:
        mode = "identify+apex" if adapt == "apex" else "identify"
    return mode, kw
