"""Intermittent output tracking (IOT) control, Sec. 8.4.

* tracking controller of the DEMP system in normal form, Eq. (8.32), closed loop (8.33);
* its average over each switching interval, Eqs. (8.45)/(8.48);
* the switched IOT input, Eqs. (8.44)/(8.47), with pre-stabilising feedback, Eq. (8.49);
* simulation of the switched-input plant against the reference with a preview of one period,
  re-initialising the DEMP design from the plant state at every ``t₀ + jδ`` (Corollary 8.4.1).

The plant segments are propagated exactly (matrix exponentials); the MP closed loop of
Eq. (8.33) on each interval by ``solve_ivp`` at tight tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_ivp

from impctl.errors import SimulationError, SystemDescriptionError
from impctl.iot._validate import FloatArray, as_siso_state_space, check_switching
from impctl.iot.discrete_equivalent import (
    DiscreteEquivalent,
    discrete_equivalent,
    integrated_exponential,
)
from impctl.iot.normal_form import NormalForm, normal_form, normal_form_transform
from impctl.iot.reference import Reference
from impctl.iot.stabilise import is_hurwitz

__all__ = [
    "IOTDesign",
    "IOTSimulation",
    "chain_gain",
    "design_iot",
    "interval_map",
    "mp_tracking_control",
    "simulate_iot",
]


def chain_gain(poles: npt.ArrayLike) -> FloatArray:
    """Gain K̄ (shape (1, ρ)) with ``eig(A_c − B_c K̄)`` at ``poles`` for the chain of Eq. (8.29).

    ``A_c − B_c K̄`` is a companion matrix, so ``K̄ = [a_ρ, …, a_1]`` for the desired
    polynomial ``s^ρ + a_1 s^{ρ−1} + … + a_ρ``.
    """
    coeffs = np.real_if_close(np.poly(np.asarray(poles, dtype=complex)), tol=1e6).real
    return np.asarray(coeffs[1:][::-1], dtype=float).reshape(1, -1)


def mp_tracking_control(
    nf: NormalForm, k_bar: FloatArray, x_nf: FloatArray, r_derivs: FloatArray
) -> float:
    """MP tracking control ``ū`` of Eq. (8.32) in normal-form coordinates ``x̄ = [η̄, ζ̄]``.

    ``ū = (1/β₁)[−γᵀ(ē + R_d) + β₁C₀η̄ + r^{(ρ)} − K̄ē]`` with ``ē = ζ̄ − R_d`` (Eq. (8.30)).

    Args:
        nf: Normal form of the DEMP system.
        k_bar: Gain K̄, shape (1, ρ).
        x_nf: Normal-form state, shape (n,).
        r_derivs: ``[r, ṙ, …, r^{(ρ)}]``, shape (ρ + 1,).

    Returns:
        The scalar ``ū``.
    """
    m = nf.m
    eta = x_nf[:m]
    zeta = x_nf[m:]
    e_bar = zeta - r_derivs[: nf.rho]
    val = (
        -float(nf.gamma.ravel() @ zeta)
        + nf.beta1 * (float(nf.C0.ravel() @ eta) if m else 0.0)
        + r_derivs[nf.rho]
        - float(k_bar.ravel() @ e_bar)
    )
    return val / nf.beta1


@dataclass(frozen=True)
class IOTDesign:
    """An IOT controller (Theorem 8.4.2 / Remark 8.4.2).

    Attributes:
        A: Plant A, shape (n, n).
        B: Plant B, shape (n, 1).
        C: Plant C, shape (1, n).
        K: Pre-stabilising gain of Eq. (8.49), shape (1, n) (zeros if none).
        de: DEMP system of ``(A − BK, B, C)``.
        nf: Normal form of the DEMP transfer function, Eq. (8.28).
        T: ``x̄ = T x`` (plant coordinates → normal form of the DEMP system).
        k_bar: Tracking gain K̄ of Eq. (8.32), shape (1, ρ).
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    K: FloatArray
    de: DiscreteEquivalent
    nf: NormalForm
    T: FloatArray
    k_bar: FloatArray

    @property
    def delta(self) -> float:
        """Switching period δ [s]."""
        return self.de.delta

    @property
    def p(self) -> float:
        """Duty fraction p."""
        return self.de.p


def design_iot(
    A: npt.ArrayLike,
    B: npt.ArrayLike,
    C: npt.ArrayLike,
    delta: float,
    p: float,
    tracking_poles: npt.ArrayLike,
    K: npt.ArrayLike | None = None,
) -> IOTDesign:
    """Design the IOT controller for ``(δ, p)`` (steps 1–3 of Sec. 8.5).

    Args:
        A: Plant state matrix, shape (n, n).
        B: Plant input column, shape (n, 1).
        C: Plant output row, shape (1, n).
        delta: Switching period δ [s].
        p: Duty fraction p ∈ (0, 1).
        tracking_poles: ρ poles of ``A_c − B_c K̄`` (Eq. (8.32)), all in the open LHP.
        K: Pre-stabilising gain (1, n) of Eq. (8.49); None for a stable plant.

    Returns:
        The :class:`IOTDesign`.

    Raises:
        SystemDescriptionError: Non-SISO plant, invalid (δ, p), ``A − BK`` not Hurwitz, DE
            system not minimum phase, or wrong number of tracking poles.
    """
    a, b, c = as_siso_state_space(A, B, C)
    delta, p = check_switching(delta, p)
    k = np.zeros((1, a.shape[0])) if K is None else np.asarray(K, dtype=float).reshape(1, -1)
    a_s = a - b @ k
    if not is_hurwitz(a_s):
        raise SystemDescriptionError(
            "the (pre-stabilised) plant A - B K is not Hurwitz; give a stabilising K "
            "(Remark 8.4.2, pole_placement_gain)"
        )
    de = discrete_equivalent(a_s, b, c, delta, p)
    if not de.minimum_phase:
        raise SystemDescriptionError(
            f"the DE system for delta = {delta:g}, p = {p:g} is not minimum phase (zeros "
            f"{np.round(de.zeros, 4).tolist()}); search for DEMP switching parameters first"
        )
    nf = normal_form(de.num, de.den)
    poles = np.asarray(tracking_poles, dtype=complex).ravel()
    if poles.size != nf.rho or np.any(poles.real >= 0.0):
        raise SystemDescriptionError(
            f"need {nf.rho} tracking poles (relative degree) in the open LHP; got {poles.tolist()}"
        )
    t = normal_form_transform(a_s, de.B_bar, c, nf)
    return IOTDesign(a, b, c, k, de, nf, t, chain_gain(poles))


def interval_map(design: IOTDesign) -> FloatArray:
    """Homogeneous part Ψ of the sampled IOT loop ``x((j+1)δ) = Ψ x(jδ) + (terms in r)``.

    With r ≡ 0 the control (8.32) is linear, ``ū = L x̄`` with ``L = [C₀, −(γᵀ + K̄)/β₁]``,
    so the average (8.45) is ``ū_a = L Φ_cl(δ) T x(jδ)/δ`` and the switched input (8.44)/(8.49)
    gives ``Ψ = e^{A_sδ} + e^{A_s(1−p)δ} Φ_s(pδ) B L Φ_cl(δ) T / δ`` (``A_s = A − BK``). The
    states stay bounded for every bounded r (Theorem 8.4.1(a)) iff its spectral radius is < 1.

    Args:
        design: The :class:`IOTDesign`.

    Returns:
        Ψ, shape (n, n).
    """
    d = design
    nf = d.nf
    gain = np.hstack([nf.C0, -(nf.gamma + d.k_bar) / nf.beta1])
    a_cl = nf.A + nf.B @ gain
    _, phi_cl = integrated_exponential(a_cl, d.delta)
    a_s = d.A - d.B @ d.K
    e_full, _ = integrated_exponential(a_s, d.delta)
    e_off, _ = integrated_exponential(a_s, (1.0 - d.p) * d.delta)
    _, phi_on = integrated_exponential(a_s, d.p * d.delta)
    return np.asarray(e_full + e_off @ phi_on @ d.B @ gain @ phi_cl @ d.T / d.delta, dtype=float)


@dataclass
class IOTSimulation:
    """Result of :func:`simulate_iot` (the data of Figs. 8.3 and 8.4).

    Attributes:
        t: Fine time grid [s], shape (N,).
        y: Plant output, shape (N,).
        r: Reference, shape (N,).
        u: Plant input ``−Kx + v`` (Eq. (8.49)), shape (N,).
        u_bar: MP tracking control ū of Eq. (8.32) on its interval, shape (N,).
        x: Plant state, shape (N, n).
        eta: Internal states η̄ of the normal form (``(T x)[:m]``), shape (N, m).
        t_switch: Interval starts ``t₀ + jδ``, shape (J + 1,).
        y_switch: ``y(t₀ + jδ)``, shape (J + 1,).
        r_switch: ``r(t₀ + jδ)``, shape (J + 1,).
        u_avg: Averaged inputs ``ū_aj`` of Eq. (8.48), shape (J,).
        e_mp: ``ē_o(t₀ + jδ)`` of the MP closed loop at each interval end, shape (J,).
        e_avg: Averaging error ``ē_ya(t₀ + jδ)`` of Lemma 8.4.1, shape (J,).
        preview: Preview of r the controller needed [s] (one period δ).
    """

    t: FloatArray
    y: FloatArray
    r: FloatArray
    u: FloatArray
    u_bar: FloatArray
    x: FloatArray
    eta: FloatArray
    t_switch: FloatArray
    y_switch: FloatArray
    r_switch: FloatArray
    u_avg: FloatArray
    e_mp: FloatArray
    e_avg: FloatArray
    preview: float
    notes: list[str] = field(default_factory=list)

    @property
    def switch_error(self) -> FloatArray:
        """IOT error ``y(t₀ + jδ) − r(t₀ + jδ)``, shape (J + 1,)."""
        return self.y_switch - self.r_switch


def _mp_interval(
    design: IOTDesign, reference: Reference, t0: float, x_nf0: FloatArray, n_plot: int
) -> tuple[float, FloatArray, FloatArray, FloatArray]:
    """Integrate the MP closed loop (8.33) on [t0, t0+δ]; return ū_a, x̄(t0+δ), grid, ū(grid)."""
    nf, kb, delta = design.nf, design.k_bar, design.delta
    a_nf, b_nf = nf.A, nf.B.ravel()

    def rhs(t: float, z: FloatArray) -> FloatArray:
        u = mp_tracking_control(nf, kb, z[:-1], reference.derivatives(t, nf.rho))
        return np.concatenate([a_nf @ z[:-1] + b_nf * u, [u]])

    t1 = t0 + delta
    cuts = [t0] + [b for b in reference.breakpoints if t0 < b < t1] + [t1]
    z = np.concatenate([x_nf0, [0.0]])
    grid = np.linspace(t0, t1, n_plot + 1)
    u_grid = np.zeros_like(grid)
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        sol = solve_ivp(
            rhs, (lo, hi), z, method="DOP853", rtol=1e-10, atol=1e-12, dense_output=True
        )
        if not sol.success:
            raise SimulationError(
                f"MP closed-loop integration failed on [{lo:g}, {hi:g}]: {sol.message}"
            )
        sel = (grid >= lo) & (grid <= hi)
        for i in np.flatnonzero(sel):
            zi = sol.sol(grid[i])
            u_grid[i] = mp_tracking_control(nf, kb, zi[:-1], reference.derivatives(grid[i], nf.rho))
        z = sol.y[:, -1]
    return float(z[-1] / delta), z[:-1], grid, u_grid


def simulate_iot(
    design: IOTDesign,
    reference: Reference,
    t_final: float,
    x0: npt.ArrayLike | None = None,
    samples_per_interval: int = 40,
) -> IOTSimulation:
    """Simulate the switched-input plant under the IOT control of Eqs. (8.47)/(8.49).

    On every interval ``[t₀, t₀ + δ]`` (Corollary 8.4.1): ``x̄(t₀) = T x(t₀)``; the MP closed
    loop (8.33) is integrated with the preview of r on the interval; ``ū_a`` is its average
    (Eq. (8.45)); the plant receives ``u = −Kx + ū_a`` for ``pδ`` then ``u = −Kx``.

    Args:
        design: The :class:`IOTDesign`.
        reference: The reference trajectory.
        t_final: Simulated duration [s] (rounded down to whole periods).
        x0: Initial plant state, shape (n,); zeros by default.
        samples_per_interval: Plot samples per period.

    Returns:
        The :class:`IOTSimulation`.
    """
    d = design
    n = d.A.shape[0]
    m = d.nf.m
    delta, p = d.delta, d.p
    a_s = d.A - d.B @ d.K
    n_int = int(np.floor(t_final / delta + 1e-9))
    n_on = max(1, int(round(samples_per_interval * p)))
    n_off = max(1, samples_per_interval - n_on)
    e_on, phi_on = integrated_exponential(a_s, p * delta / n_on)
    e_off, _ = integrated_exponential(a_s, (1.0 - p) * delta / n_off)
    g_on = (phi_on @ d.B).ravel()
    e_full, phi_full = integrated_exponential(d.nf.A, delta)
    t_inv = np.linalg.inv(d.T)
    x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(n)
    ts, xs, vs, ubs = [], [], [], []
    t_sw = [0.0]
    y_sw = [float(d.C.ravel() @ x)]
    u_avg, e_mp, e_avg = [], [], []
    for j in range(n_int):
        t0 = j * delta
        x_nf0 = d.T @ x
        ua, x_nf1, grid, u_grid = _mp_interval(d, reference, t0, x_nf0, samples_per_interval)
        u_avg.append(ua)
        y_mp = float(d.nf.C.ravel() @ x_nf1)
        x_avg = e_full @ x_nf0 + (phi_full @ d.nf.B).ravel() * ua  # Eq. (8.38)
        y_a = float(d.nf.C.ravel() @ x_avg)
        r1 = reference.derivatives(t0 + delta, 0)[0]
        e_mp.append(y_mp - r1)
        e_avg.append(y_mp - y_a)
        seg_t = np.concatenate(
            [
                t0 + np.arange(n_on) * p * delta / n_on,
                t0 + p * delta + np.arange(n_off) * (1 - p) * delta / n_off,
            ]
        )
        for i, ti in enumerate(seg_t):
            ts.append(ti)
            xs.append(x.copy())
            on = i < n_on
            vs.append(ua if on else 0.0)
            ubs.append(float(np.interp(ti, grid, u_grid)))
            x = (e_on @ x + g_on * ua) if on else (e_off @ x)
        t_sw.append(t0 + delta)
        y_sw.append(float(d.C.ravel() @ x))
    ts.append(n_int * delta)
    xs.append(x.copy())
    vs.append(0.0)
    ubs.append(ubs[-1] if ubs else 0.0)
    t_arr = np.asarray(ts)
    x_arr = np.asarray(xs)
    v_arr = np.asarray(vs)
    y_arr = x_arr @ d.C.ravel()
    u_arr = v_arr - x_arr @ d.K.ravel()
    r_arr = np.array([reference.derivatives(t, 0)[0] for t in t_arr])
    eta = (x_arr @ d.T.T)[:, :m]
    t_sw_arr = np.asarray(t_sw)
    r_sw = np.array([reference.derivatives(t, 0)[0] for t in t_sw_arr])
    del t_inv
    return IOTSimulation(
        t=t_arr,
        y=y_arr,
        r=r_arr,
        u=u_arr,
        u_bar=np.asarray(ubs),
        x=x_arr,
        eta=eta,
        t_switch=t_sw_arr,
        y_switch=np.asarray(y_sw),
        r_switch=r_sw,
        u_avg=np.asarray(u_avg),
        e_mp=np.asarray(e_mp),
        e_avg=np.asarray(e_avg),
        preview=delta,
    )
