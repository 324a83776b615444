"""The shooting step: a finite-difference Jacobian of a shot and a backtracking step on a merit.

Both of the safe fall's shooting corrections iterate this one step on the active velocities
after the first impulse set, x = v_a⁺, whose shot gives y(x) = [ψ_E, ...]:

* :meth:`~impctl.safe_fall.point_foot.online.SafeFallPlanner.refine` — no limits: y = [ψ_E],
  the step is the minimum-norm Newton step −F ∇ψ/‖∇ψ‖² onto the linearised ψ_E = ψ*
  (:func:`newton_step`) and the merit is |ψ_E − ψ*|;
* the within-limits SQP (:mod:`~impctl.safe_fall.limits.within_limits`) — y also holds the
  constrained quantities of the shot, the step is a QP's (the Newton step itself when the
  limits are inactive) and the merit adds the limits' violation.

Each iteration: the forward-difference Jacobian of y (ψ_E's difference wrapped, a backward
difference where the forward shot does not reach the floor), one step, then up to
:data:`BACKTRACKS` halvings until the merit decreases.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from impctl.angles import wrap_angle

__all__ = ["BACKTRACKS", "fd_jacobian", "newton_step", "shooting_iterations"]

FloatArray = NDArray[np.float64]
#: A shot's outputs y(x), ψ_E first, or None where the shot does not reach the floor.
Evaluate = Callable[[FloatArray], "FloatArray | None"]

#: Step halvings of the backtracking line search.
BACKTRACKS = 8


def fd_jacobian(evaluate: Evaluate, x: FloatArray, y: FloatArray, step: float) -> FloatArray:
    """Forward-difference Jacobian of y at x (the ψ_E row's differences wrapped).

    A column whose forward shot fails takes the backward difference; a column where both
    fail is zero.

    Args:
        evaluate: y(x), or None.
        x: The point, shape (n,).
        y: y(x), shape (m,).
        step: The difference step on x [rad/s].

    Returns:
        J, shape (m, n).
    """
    J = np.zeros((len(y), len(x)))
    for j in range(len(x)):
        xp = np.array(x, float)
        xp[j] += step
        yp = evaluate(xp)
        sign = 1.0
        if yp is None:
            xp[j] -= 2 * step
            yp = evaluate(xp)
            sign = -1.0
        if yp is None:
            continue
        d = yp - y
        d[0] = wrap_angle(yp[0] - y[0])
        J[:, j] = sign * d / step
    return J


def newton_step(g: FloatArray, F: float) -> FloatArray | None:
    """The minimum-norm step −F g/‖g‖² onto the linearised surface g·s + F = 0 (None: g = 0).

    Started from "no impulse", the iteration converges to the smallest active velocity jump
    that reaches the target.
    """
    gg = float(g @ g)
    if gg == 0.0:
        return None
    return -F * g / gg


def shooting_iterations(
    evaluate: Evaluate,
    x: FloatArray,
    y: FloatArray,
    psi_target: float,
    *,
    tol_deg: float,
    max_iter: int,
    jacobian: Callable[[FloatArray, FloatArray], FloatArray],
    step: Callable[[FloatArray, FloatArray, FloatArray, float], FloatArray | None],
    merit: Callable[[FloatArray, FloatArray], float],
    done: Callable[[FloatArray, FloatArray], bool] = lambda x, y: True,
    project: Callable[[FloatArray], FloatArray] | None = None,
) -> tuple[FloatArray, FloatArray, int, list[float]]:
    """Shooting steps from (x, y) until ψ_E lands within ``tol_deg`` of ψ* (and ``done``).

    Args:
        evaluate: y(x) = [ψ_E, ...], or None where the shot fails.
        x: Start, shape (n,).
        y: y(x) (its shot reaches the floor).
        psi_target: ψ* [rad].
        tol_deg: Landing tolerance [deg].
        max_iter: Iterations at most.
        jacobian: J(x, y) (e.g. :func:`fd_jacobian`).
        step: s(x, y, J, F) with F = ψ_E − ψ* wrapped (None: stop).
        merit: The merit the line search decreases (of a shot that reaches the floor).
        done: A further stopping condition besides the landing (e.g. the limits hold).
        project: Maps each trial point back into the admissible box (default: none).

    Returns:
        (x, y, iterations, ψ_E after each iteration [deg], the start's first).
    """
    hist = [math.degrees(y[0])]
    m = merit(x, y)
    it = 0
    while it < max_iter:
        F = wrap_angle(y[0] - psi_target)
        if abs(math.degrees(F)) < tol_deg and done(x, y):
            break
        it += 1
        s = step(x, y, jacobian(x, y), F)
        if s is None:
            break
        improved = False
        lam = 1.0
        for _ in range(BACKTRACKS):
            xn = x + lam * s if project is None else project(x + lam * s)
            yn = evaluate(xn)
            if yn is not None:
                mn = merit(xn, yn)
                if mn < m:
                    x, y, m = xn, yn, mn
                    improved = True
                    break
            lam *= 0.5
        hist.append(math.degrees(y[0]))
        if not improved:
            break
    return x, y, it, hist
