"""Free fall of many states at once, each stopped at a lean angle (the library's hot loop).

Step A.3 of the safe-fall algorithm (Sec. 5.4) integrates every braked state C backward in free
fall until φ = φ̄_A (Eq. 5.4). The states of one library chunk share the robot, the target angle
and the direction of time, so impctl integrates them *together*: one Dormand–Prince 8(5,3)
method (DOP853, the coefficients of :mod:`scipy.integrate`, Hairer's PI step-size control) whose
stages are evaluated for the whole batch at once — numpy over the batch for the Runge–Kutta
algebra, Pinocchio's ABA (``pin.abaInParallel`` over a :class:`pinocchio.ModelPool`) for the
dynamics. Each state keeps its own time, step size and error control, so a state's solution does
not depend on which other states share its batch.

The lean angle is checked after every accepted step, as in :meth:`FallFlow.to_phi`; on the step
where it crosses the target (:func:`impctl.events.crossed`), the step's 7th-order dense output
(three more stages) gives the state as a polynomial in time, the crossing is located on it by
:func:`impctl.events.locate_crossing`, and the state there is read from the same polynomial —
no re-integration. A state whose φ exceeds ``phi_abort`` (through the
floor), or turns back (|φ − φ*| grows 5° above its smallest value), or does not cross within
``t_max``, gives None, as with :meth:`FallFlow.to_phi`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.polynomial import Polynomial
from numpy.typing import NDArray
from scipy.integrate._ivp import dop853_coefficients as _dop

from impctl.events import crossed, locate_crossing
from impctl.safe_fall.point_foot.flow import FallFlow, FlowResult

__all__ = ["free_fall_to_phi_batch"]

FloatArray = NDArray[np.float64]

_NS = _dop.N_STAGES  # 12 stages per step (the 13th is the next step's first: FSAL)
_A = _dop.A[:_NS, :_NS]
_B = _dop.B
_E3 = _dop.E3
_E5 = _dop.E5
_D = _dop.D
_A_EXTRA = _dop.A[_NS + 1 :]
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0
_EXPONENT = -1.0 / 8.0  # error estimator of order 7
# PI step-size control, h_new = h·0.9·err^(−1/8 + 0.75β)·err_old^β (Hairer's DOPRI5/DOP853
# codes; β = 0 is SciPy's plain controller). Measured on the humanoid7 library build
# (bench/README.md): β = 0.04 rejects fewer steps, 9 % fewer right-hand sides at equal rtol,
# with a smaller landing error; β = 0.06 already oscillates (33 % more right-hand sides).
_BETA = 0.04


def _dense_basis() -> FloatArray:
    """Coefficients (in x = (t − t₀)/h, degrees 0…8) of the dense output's seven terms.

    SciPy's DOP853 dense output is y(x) = y₀ + x(F₀ + (1−x)(F₁ + x(F₂ + … ))); it is linear in
    the Fₖ, so y(x) − y₀ = Σₖ pₖ(x) Fₖ with fixed polynomials pₖ, returned as shape (9, 7).
    """
    x = Polynomial([0.0, 1.0])
    out = np.zeros((9, _dop.INTERPOLATOR_POWER))
    for k in range(_dop.INTERPOLATOR_POWER):
        p = Polynomial([0.0])
        for i, j in enumerate(reversed(range(_dop.INTERPOLATOR_POWER))):
            p = p + (1.0 if j == k else 0.0)
            p = p * x if i % 2 == 0 else p * (1 - x)
        c = p.coef
        out[: len(c), k] = c
    return out


_P = _dense_basis()


def _combine(coef: FloatArray, K: FloatArray) -> FloatArray:
    """Σₛ coef[s] K[s] for K of shape (s, m, k), one element-wise operation per stage.

    Element-wise (no matrix product, whose blocking and rounding may depend on the batch's
    size), so every state's result is bit-for-bit the same whatever batch it is in.
    """
    out = np.zeros(K.shape[1:])
    for c, k in zip(coef, K):
        if c != 0.0:
            out += c * k
    return out


_POW = np.arange(9.0)


class _BatchDynamics:
    """ẏ = (v, ABA(q, v, 0)) for a batch of states y = (q, v), shape (m, 2n)."""

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.n = model.nv
        self.pool = pin.ModelPool(model, 1)
        self.calls = 0

    def __call__(self, y: FloatArray) -> FloatArray:
        n = self.n
        m = y.shape[0]
        self.calls += m
        q = np.asfortranarray(y[:, :n].T)
        v = np.asfortranarray(y[:, n:].T)
        tau = np.zeros((n, m), order="F")
        acc = np.zeros((n, m), order="F")
        pin.abaInParallel(1, self.pool, q, v, tau, acc)
        out = np.empty_like(y)
        out[:, :n] = y[:, n:]
        out[:, n:] = acc.T
        return out


def _error_norm(
    K: FloatArray, h_abs: FloatArray, y: FloatArray, y_new: FloatArray, rtol: float
) -> FloatArray:
    """Hairer's DOP853 error norm per state (SciPy's ``DOP853._estimate_error_norm``).

    ``K`` holds the 13 stages of the batch, shape (13, m, 2n).
    """
    scale = rtol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
    err5 = _combine(_E5, K) / scale
    err3 = _combine(_E3, K) / scale
    e5 = (err5 * err5).sum(axis=1)
    e3 = (err3 * err3).sum(axis=1)
    denom = e5 + 0.01 * e3
    out = np.zeros_like(h_abs)
    ok = denom > 0
    out[ok] = h_abs[ok] * e5[ok] / np.sqrt(denom[ok] * y.shape[1])
    return out


def _initial_step(
    f: _BatchDynamics,
    y0: FloatArray,
    f0: FloatArray,
    sgn: float,
    t_max: float,
    max_step: float,
    rtol: float,
) -> FloatArray:
    """Hairer's initial step per state (SciPy's ``select_initial_step``, order 7)."""
    scale = rtol + np.abs(y0) * rtol
    k = y0.shape[1]
    d0 = np.sqrt(((y0 / scale) ** 2).sum(axis=1) / k)
    d1 = np.sqrt(((f0 / scale) ** 2).sum(axis=1) / k)
    h0 = np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / np.maximum(d1, 1e-300))
    h0 = np.minimum(h0, t_max)
    f1 = f(y0 + (sgn * h0)[:, None] * f0)
    d2 = np.sqrt((((f1 - f0) / scale) ** 2).sum(axis=1) / k) / h0
    dm = np.maximum(d1, d2)
    h1 = np.where(
        dm <= 1e-15, np.maximum(1e-6, h0 * 1e-3), (0.01 / np.maximum(dm, 1e-300)) ** (1 / 8)
    )
    return np.minimum.reduce([100 * h0, h1, np.full_like(h0, t_max), np.full_like(h0, max_step)])


def free_fall_to_phi_batch(
    flow: FallFlow,
    q: FloatArray,
    v: FloatArray,
    phi_target: float,
    *,
    backward: bool = False,
    t_max: float = 3.0,
    rtol: float = 2e-8,
    max_step: float = 0.05,
    dynamics: _BatchDynamics | None = None,
) -> list[FlowResult | None]:
    """Free fall (zero torque) of every state until φ(q) = ``phi_target`` (Eq. 5.4).

    Args:
        flow: The robot's flows (its model, φ and the abort angles are used).
        q: Start configurations, shape (m, n).
        v: Start velocities, shape (m, n).
        phi_target: Lean angle to stop at [rad].
        backward: Integrate backward in time.
        t_max: Longest time to try [s].
        rtol: Relative (and absolute) tolerance of DOP853.
        max_step: Largest step [s] (φ is checked once per step).
        dynamics: A reusable batch right-hand side (built from ``flow.model`` if None).

    Returns:
        One :class:`FlowResult` per state (signed time, state at the crossing), or None where
        the state went through the floor, turned back or did not cross within ``t_max``.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    v = np.atleast_2d(np.asarray(v, dtype=float))
    m, n = q.shape
    f = dynamics or _BatchDynamics(flow.model)
    phi = flow.phi
    sgn = -1.0 if backward else 1.0
    results: list[FlowResult | None] = [None] * m
    y = np.concatenate([q, v], axis=1)
    g = np.array([phi(qi) for qi in q]) - phi_target
    on_target = g == 0.0
    for i in np.flatnonzero(on_target):
        results[i] = FlowResult(0.0, q[i].copy(), v[i].copy())
    idx = np.flatnonzero(~on_target)
    if idx.size == 0:
        return results
    y = y[idx]
    g = g[idx]
    best = np.abs(g)
    t = np.zeros(idx.size)
    fy = f(y)
    h_abs = _initial_step(f, y, fy, sgn, t_max, max_step, rtol)
    rejected = np.zeros(idx.size, dtype=bool)
    err_old = np.full(idx.size, 1e-4)
    n_k = _NS + 1 + len(_A_EXTRA)  # stages of a step, and of its dense output
    while idx.size:
        mb = idx.size
        h_abs = np.minimum(h_abs, np.minimum(max_step, t_max - np.abs(t)))
        h = sgn * h_abs
        hc = h[:, None]
        Kc = np.empty((n_k, mb, 2 * n))
        Kc[0] = fy
        for s in range(1, _NS):
            Kc[s] = f(y + _combine(_A[s, :s], Kc[:s]) * hc)
        y_new = y + hc * _combine(_B, Kc[:_NS])
        f_new = f(y_new)
        Kc[_NS] = f_new
        err = _error_norm(Kc[: _NS + 1], h_abs, y, y_new, rtol)
        acc = err < 1.0
        with np.errstate(divide="ignore"):
            grow = np.where(err == 0.0, _MAX_FACTOR, _SAFETY * err**_EXPONENT)
            pi = _SAFETY * err ** (_EXPONENT + 0.75 * _BETA) * err_old**_BETA if _BETA else grow
        factor = np.where(acc, np.minimum(_MAX_FACTOR, pi), np.maximum(_MIN_FACTOR, grow))
        err_old = np.where(acc, np.maximum(err, 1e-4), err_old)
        factor = np.where(acc & rejected, np.minimum(1.0, factor), factor)
        min_step = 10 * np.abs(np.nextafter(t, sgn * np.inf) - t)
        done = ~acc & (h_abs * factor < min_step)  # step size underflow: give up on the state
        rejected = ~acc
        t = np.where(acc, t + h, t)
        ja = np.flatnonzero(acc)
        ph = np.array([phi(y_new[j, :n]) for j in ja])
        g_acc = ph - phi_target
        cross = np.array([crossed(a, b) for a, b in zip(g[ja], g_acc)], dtype=bool)
        gone = ~cross & (
            (ph > flow.phi_abort)  # through the floor: this branch is not a fall
            | (np.abs(g_acc) > best[ja] + flow.turn_back)  # turned back
            | (np.abs(t[ja]) >= t_max * (1 - 1e-12))  # out of time
        )
        jc = ja[cross]
        if jc.size:
            for j, res in zip(
                jc,
                _crossings(
                    f,
                    phi,
                    phi_target,
                    Kc[:, jc],
                    y[jc],
                    y_new[jc],
                    t[jc] - h[jc],
                    h[jc],
                    g[jc],
                    g_acc[cross],
                ),
            ):
                results[idx[j]] = res
        done[ja[cross | gone]] = True
        best[ja] = np.minimum(best[ja], np.abs(g_acc))
        g[ja] = g_acc
        y[ja] = y_new[ja]
        fy[ja] = f_new[ja]
        h_abs = h_abs * factor
        keep = ~done
        if not keep.all():
            idx, rejected, err_old = idx[keep], rejected[keep], err_old[keep]
            y, fy, g, best, t, h_abs = (a[keep] for a in (y, fy, g, best, t, h_abs))
    return results


def _crossings(
    f: _BatchDynamics,
    phi,
    phi_target: float,
    K: FloatArray,
    y_old: FloatArray,
    y_new: FloatArray,
    t_old: FloatArray,
    h: FloatArray,
    g_old: FloatArray,
    g_new: FloatArray,
) -> list[FlowResult]:
    """Crossings of φ = φ* inside one step each, on the steps' dense output (SciPy's DOP853).

    Args:
        f: The batch right-hand side (three more stages per step).
        phi: Lean angle φ(q) [rad].
        phi_target: φ* [rad].
        K: Stages of the steps, shape (16, m, 2n) (the first 13 filled).
        y_old: States at the start of the steps, shape (m, 2n).
        y_new: States at the end of the steps, shape (m, 2n).
        t_old: Start times of the steps [s], shape (m,).
        h: Signed sizes of the steps [s], shape (m,).
        g_old: φ − φ* at the start of the steps, shape (m,).
        g_new: φ − φ* at the end of the steps, shape (m,).

    Returns:
        The time and state of each crossing, located by :func:`impctl.events.locate_crossing`
        on the step's dense output (in the step's own variable x = (t − t₀)/h ∈ [0, 1], to
        1e-14) and read from it.
    """
    m, k = y_old.shape
    n = k // 2
    hc = h[:, None]
    for s, a in enumerate(_A_EXTRA, start=_NS + 1):  # autonomous: the stage times are unused
        K[s] = f(y_old + _combine(a[:s], K[:s]) * hc)
    dy = y_new - y_old
    F = np.empty((_dop.INTERPOLATOR_POWER, m, k))
    F[0] = dy
    F[1] = hc * K[0] - dy
    F[2] = 2 * dy - hc * (K[_NS] + K[0])
    for r in range(len(_D)):
        F[3 + r] = hc * _combine(_D[r], K)
    out: list[FlowResult] = []
    for i in range(m):
        Pi, yi = _P @ F[:, i, :], y_old[i]  # y(x) = y_old + Σ x^j Pi[j], shape (9, 2n)

        def state_at(x: float, Pi=Pi, yi=yi) -> FloatArray:
            return yi + (x**_POW) @ Pi

        c = locate_crossing(
            lambda x, y: phi(y[:n]) - phi_target,
            state_at,
            0.0,
            1.0,
            state_before=yi,
            state_after=y_new[i],
            g_before=float(g_old[i]),
            g_after=float(g_new[i]),
            tol=1e-14,
        )
        ys = c.state
        out.append(FlowResult(float(t_old[i] + c.t * h[i]), ys[:n].copy(), ys[n:].copy()))
    return out
