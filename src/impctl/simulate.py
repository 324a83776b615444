"""The hybrid simulator: continuous flow under a controller, guards, resets, both time directions.

Over 400 lines: the hybrid simulator's event loop (flows, guards, resets, both time directions) is
one unit.

Integrator (chosen by measurement, see ``bench/bench_acrobot.py`` and the README): SciPy's
Fortran DOP853 through :class:`scipy.integrate.ode`, whose step loop runs in Fortran and calls
back into Python only for the right-hand side and once per accepted step (``solout``). Guards
are evaluated at every accepted step; ``max_step`` (default 0.01 s) bounds the step so that a
guard cannot cross twice unseen. A sign change is located by
:func:`impctl.events.locate_crossing` (Illinois iteration, the side of a trial decided by the
crossing's direction), each trial state
obtained by re-integrating from the last point known to lie before the crossing, to
``event_tol`` (default 1e-10 s). The state returned is the one just *past* the crossing — or
exactly on it, when a trial lands on g = 0 — so the guard cannot fire again at the restart (a
crossing needs a strictly signed value before it, :func:`impctl.events.crossed`). The
integrator is restarted after every reset.

Impulses requested by a controller (:class:`~impctl.hybrid.ActiveVelocityTarget`,
:class:`~impctl.hybrid.PassiveVelocityTarget`) are realised either ideally — an instantaneous
jump by Eq. (5.11)/(5.12) — or by the high-gain torque of Eqs. (3.11), (4.3)–(4.5),
``v̇_a = −k (v_a − v_a,des)``, integrated for the duration ``ln(1/settle)/k`` with its duration
and peak torque recorded; as ``k → ∞`` the high-gain result converges to the ideal one.

:class:`~impctl.hybrid.LockJoints` / :class:`~impctl.hybrid.UnlockJoints` lock and release
coordinates: a lock brakes them by an ideal impulse on exactly those rows, then the flow keeps
them at rest (M_ff v̇_f = (S τ − h)_f on the free coordinates f), so the number of coordinates
never changes; a SwitchRobot that would change it is refused.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import ode

from impctl.errors import SimulationError
from impctl.events import crossed, locate_crossing
from impctl.hybrid import (
    ActiveVelocityTarget,
    Controller,
    Guard,
    LockJoints,
    PassiveVelocityTarget,
    Reset,
    SwitchRobot,
    Terminate,
    UnlockJoints,
    VelocityJump,
)
from impctl.impulse import (
    energy_jump,
    jump_from_active_velocities,
    jump_from_passive_velocities,
    partition,
)
from impctl.trajectory import ImpulseEvent, LogEntry, Trajectory

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = ["simulate", "integrate_flow", "SimOptions"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SimOptions:
    """Integrator settings.

    Attributes:
        rtol: Relative tolerance of DOP853.
        atol: Absolute tolerance.
        max_step: Largest step [s]; guards are checked once per step.
        event_tol: Width of the final bracket around a guard crossing [s].
        impulses: "ideal" or "high-gain".
        gain: k of the high-gain realisation [1/s].
        settle: Remaining fraction of the velocity error at the end of a high-gain impulse.
        max_events: Maximum number of events before giving up (Zeno protection).
        nsteps: Maximum number of internal steps per integrator call.
        max_samples: Step budget of one run: most accepted steps recorded in the Trajectory
            (bounds its time and memory; about 100 bytes per step and coordinate).
    """

    rtol: float = 1e-10
    atol: float = 1e-10
    max_step: float = 0.01
    event_tol: float = 1e-10
    impulses: str = "ideal"
    gain: float = 1e4
    settle: float = 1e-6
    max_events: int = 100_000
    nsteps: int = 10_000_000
    max_samples: int = 1_000_000


def _rhs_factory(
    robot: Robot,
    torque: Callable[[float, FloatArray, FloatArray], FloatArray],
    locked: frozenset[int] = frozenset(),
):
    n = robot.nv
    nq = robot.nq
    act = robot.active_idx
    gen = np.zeros(n)
    fd = robot.forward_dynamics
    out = np.empty(nq + n)
    if locked:
        free = np.array([i for i in range(n) if i not in locked], dtype=int)
        ff = np.ix_(free, free)

        def f_locked(t: float, y: FloatArray) -> FloatArray:
            q = y[:nq]
            v = y[nq:]
            gen[act] = torque(t, q, v)
            M = robot.mass_matrix(q)
            h = robot.bias(q, v)
            out[:nq] = v
            out[nq:] = 0.0
            out[nq + free] = np.linalg.solve(M[ff], gen[free] - h[free])
            return out

        return f_locked

    def f(t: float, y: FloatArray) -> FloatArray:
        q = y[:nq]
        v = y[nq:]
        gen[act] = torque(t, q, v)
        out[:nq] = v
        out[nq:] = fd(q, v, gen)
        return out

    return f


def _new_ode(f, t0: float, y0: FloatArray, opt: SimOptions, solout=None, max_step=None):
    r = ode(f).set_integrator(
        "dop853",
        rtol=opt.rtol,
        atol=opt.atol,
        nsteps=opt.nsteps,
        max_step=opt.max_step if max_step is None else max_step,
    )
    if solout is not None:
        r.set_solout(solout)
    r.set_initial_value(y0, t0)
    return r


def _integrate_to(f, t0: float, y0: FloatArray, t1: float, opt: SimOptions) -> FloatArray:
    if t1 == t0:
        return y0.copy()
    r = _new_ode(f, t0, y0, opt)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        y = r.integrate(t1)
    if not r.successful():
        raise SimulationError(f"integration failed between t = {t0:g} and {t1:g} s")
    return np.array(y)


def integrate_flow(
    robot: Robot,
    torque: Callable[[float, FloatArray, FloatArray], FloatArray],
    q0: ArrayLike,
    v0: ArrayLike,
    t1: float,
    *,
    t0: float = 0.0,
    options: SimOptions | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Integrate the smooth flow from t0 to t1 (either direction) and return (q, v) at t1."""
    opt = options or SimOptions()
    f = _rhs_factory(robot, torque)
    y = _integrate_to(f, t0, np.concatenate([q0, v0]).astype(float), t1, opt)
    return y[: robot.nq], y[robot.nq :]


class _Recorder:
    def __init__(self) -> None:
        self.t: list[float] = []
        self.y: list[FloatArray] = []
        self.tau: list[FloatArray] = []
        self.phase: list[str] = []
        self.robot: list[str] = []

    def add(self, t: float, y: FloatArray, tau: FloatArray, phase: str, robot: str) -> None:
        self.t.append(float(t))
        self.y.append(np.array(y, dtype=float))
        self.tau.append(np.array(tau, dtype=float))
        self.phase.append(phase)
        self.robot.append(robot)

    def pop(self) -> None:
        for lst in (self.t, self.y, self.tau, self.phase, self.robot):
            lst.pop()


def simulate(
    robot: Robot,
    controller: Controller,
    q0: ArrayLike,
    v0: ArrayLike,
    t_end: float,
    *,
    t0: float = 0.0,
    options: SimOptions | None = None,
    **overrides,
) -> Trajectory:
    """Simulate the hybrid system from (q0, v0) at ``t0`` to ``t_end`` (forward or backward).

    Args:
        robot: A :class:`~impctl.robot.model.Robot` (nq == nv).
        controller: See :mod:`impctl.hybrid`.
        q0: Initial configuration, shape (nq,) [rad or m].
        v0: Initial velocity, shape (nv,).
        t_end: Final time [s]; ``t_end < t0`` integrates backward in time.
        t0: Initial time [s].
        options: Integrator settings.
        **overrides: Single :class:`SimOptions` fields replacing those of ``options``.

    Returns:
        The :class:`~impctl.trajectory.Trajectory`.

    Raises:
        StateError: Initial state of the wrong length or not finite.
        SimulationError: Integrator failure, more than ``max_events`` events, or more than
            ``max_samples`` steps (the step budget).
    """
    opt = options or SimOptions()
    if overrides:
        unknown = sorted(set(overrides) - set(opt.__dict__))
        if unknown:
            raise SimulationError(
                f"simulate: unknown option(s) {', '.join(unknown)}; options are: "
                + ", ".join(sorted(opt.__dict__))
            )
        opt = SimOptions(**{**opt.__dict__, **overrides})
    if opt.impulses not in ("ideal", "high-gain"):
        raise SimulationError(f"impulses must be 'ideal' or 'high-gain', got {opt.impulses!r}")
    q, v = robot.check_state(q0, v0)
    if robot.nq != robot.nv:
        raise SimulationError(f"simulate() needs nq == nv; {robot.name} has a free-flyer root")
    direction = 1.0 if t_end >= t0 else -1.0
    rec = _Recorder()
    events: list[ImpulseEvent] = []
    log: list[LogEntry] = []
    t = float(t0)
    y = np.concatenate([q, v])
    n_events = 0
    status = "finished"
    locked: set[int] = set()
    rec.add(t, y, controller.torque(t, q, v), controller.phase, robot.name)

    while (t_end - t) * direction > 0:
        nq = robot.nq
        guards: Sequence[Guard] = tuple(controller.guards())
        f = _rhs_factory(robot, controller.torque, frozenset(locked))
        g_prev = [g.fn(t, y[:nq], y[nq:]) for g in guards]
        hit: dict[str, object] = {}
        last = {"t": t, "y": y.copy()}
        phase = controller.phase
        rname = robot.name

        def solout(ts: float, ys: FloatArray) -> int:
            if len(rec.t) >= opt.max_samples:  # step budget (see SimOptions.max_samples)
                hit.update(budget=ts)
                return -1
            if ts == last["t"]:
                return 0
            qs, vs = ys[:nq], ys[nq:]
            for i, g in enumerate(guards):
                gv = g.fn(ts, qs, vs)
                if crossed(g_prev[i], gv, g.direction * int(direction)):
                    hit.update(i=i, t0=last["t"], y0=last["y"], t1=ts, y1=np.array(ys))
                    return -1
                if gv != 0.0:
                    g_prev[i] = gv
            rec.add(ts, ys, controller.torque(ts, qs, vs), phase, rname)
            last["t"] = ts
            last["y"] = np.array(ys)
            return 0

        r = _new_ode(f, t, y, opt, solout=solout)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            r.integrate(t_end)
        if "budget" in hit:
            raise SimulationError(
                f"step budget exceeded: {opt.max_samples} steps by t = {hit['budget']:g} s of "
                f"t_end = {t_end:g} s; shorten the run or raise SimOptions.max_samples"
            )
        if not hit:
            if not r.successful():
                raise SimulationError(
                    f"integration failed near t = {r.t:g} s (phase {phase!r}, robot {rname})"
                )
            t = float(t_end)
            y = np.array(r.y)
            if rec.t[-1] != t:
                rec.add(t, y, controller.torque(t, y[:nq], y[nq:]), phase, rname)
            break
        # ---- locate the crossing ----------------------------------------------------------
        gi = int(hit["i"])  # type: ignore[call-overload]
        guard = guards[gi]
        t_ev, y_ev = _locate(f, guard, hit, opt, direction)
        t = t_ev
        y = y_ev
        qe, ve = y[:nq].copy(), y[nq:].copy()
        rec.add(t, y, controller.torque(t, qe, ve), phase, rname)
        log.append(LogEntry(t, "guard", guard.name, {"phase": phase}))
        n_events += 1
        if n_events > opt.max_events:
            raise SimulationError(
                f"more than {opt.max_events} events by t = {t:g} s (Zeno behaviour?)"
            )
        resets = list(controller.on_guard(guard.name, t, qe, ve))
        stop = False
        for reset in resets:
            if isinstance(reset, (LockJoints, UnlockJoints)):
                ve = _lock(robot, reset, t, qe, ve, locked, events, log)
                continue
            out = _apply_reset(
                robot, controller, reset, t, qe, ve, opt, events, log, rec, direction
            )
            robot, t, qe, ve, stop_now = out
            stop = stop or stop_now
            if stop:
                break
        y = np.concatenate([qe, ve])
        if hasattr(controller, "on_reset_done"):
            controller.on_reset_done(t, qe, ve)
        rec.add(t, y, controller.torque(t, qe, ve), controller.phase, robot.name)
        if stop:
            status = "terminated"
            break

    return Trajectory(
        t=np.array(rec.t),
        q=np.array([yy[: len(yy) // 2] for yy in rec.y]),
        v=np.array([yy[len(yy) // 2 :] for yy in rec.y]),
        tau=np.array(rec.tau) if rec.tau and rec.tau[0].size else np.zeros((len(rec.t), 0)),
        phase=rec.phase,
        events=events,
        log=log,
        robot=rec.robot,
        coordinate_names=list(robot.coordinate_names),
        status=status,
    )


def _locate(f, guard: Guard, hit, opt: SimOptions, direction: float) -> tuple[float, FloatArray]:
    """Locate a guard crossing between two accepted steps (either time direction).

    Each trial state is re-integrated from the latest point already known to precede it in
    the direction of integration, which inside the bracket is always the last point before
    the crossing.

    Args:
        f: Right-hand side ``f(t, y)``.
        guard: The guard that changed sign.
        hit: Mapping with ``t0, y0`` (before) and ``t1, y1`` (after the crossing).
        opt: Integrator settings (``event_tol`` is the width of the final bracket).
        direction: +1.0 forward, −1.0 backward in time.

    Returns:
        (t, y) exactly on the crossing or just past it (within ``opt.event_tol``).
    """
    ta, ya = float(hit["t0"]), np.array(hit["y0"])
    tb, yb = float(hit["t1"]), np.array(hit["y1"])
    n = len(ya) // 2
    known: list[tuple[float, FloatArray]] = [(ta, ya)]

    def state_at(tt: float) -> FloatArray:
        t_base, y_base = max(
            (p for p in known if (tt - p[0]) * direction >= 0.0), key=lambda p: p[0] * direction
        )
        y = _integrate_to(f, t_base, y_base, tt, opt)
        known.append((tt, y))
        return y

    def gval(tt: float, yy: FloatArray) -> float:
        return float(guard.fn(tt, yy[:n], yy[n:]))

    c = locate_crossing(gval, state_at, ta, tb, state_before=ya, state_after=yb, tol=opt.event_tol)
    return c.t, c.state


def _event(t, label, q, v_minus, v_plus, M, kind, M_energy=None, **extra) -> ImpulseEvent:
    """An ImpulseEvent with the generalized impulse M (v⁺ − v⁻) and the kinetic-energy jump."""
    v_plus = np.array(v_plus, dtype=float)
    M_e = M if M_energy is None else M_energy
    return ImpulseEvent(
        t, label, q.copy(), v_minus.copy(), v_plus, M @ (v_plus - v_minus),
        energy_jump(M_e, v_minus, v_plus), kind=kind, **extra,
    )  # fmt: skip


def _lock(robot: Robot, reset, t, q, v, locked: set[int], events, log) -> FloatArray:
    """Apply LockJoints / UnlockJoints; returns the (possibly braked) velocity."""
    idx = []
    for j in reset.joints:
        if isinstance(j, str):
            if j not in robot.coordinate_names:
                raise SimulationError(
                    f"cannot lock {j!r}: coordinates are {', '.join(robot.coordinate_names)}"
                )
            idx.append(robot.coordinate_names.index(j))
        else:
            idx.append(int(j))
    if isinstance(reset, UnlockJoints):
        for i in idx or list(locked):
            locked.discard(i)
        log.append(LogEntry(t, "unlock", reset.label, {"joints": idx}))
        return v
    new = sorted(set(idx))
    vp = v
    if np.any(v[new] != 0.0):
        M = robot.mass_matrix(q)
        others = [i for i in range(robot.nv) if i not in new]
        part = partition(M, others, new)
        vp = jump_from_active_velocities(part, v, np.zeros(len(new)))
        events.append(_event(t, reset.label, q, v, vp, M, "lock"))
    locked.update(new)
    log.append(LogEntry(t, "lock", reset.label, {"joints": new}))
    return vp


def _apply_reset(robot: Robot, controller, reset: Reset, t, q, v, opt, events, log, rec, direction):
    """Apply one reset; returns (robot, t, q, v, stop)."""
    if isinstance(reset, Terminate):
        log.append(LogEntry(t, "terminate", reset.label))
        return robot, t, q, v, True
    if isinstance(reset, SwitchRobot):
        if reset.robot.nq != robot.nq:
            raise SimulationError(
                f"SwitchRobot from {robot.name} (nq={robot.nq}) to {reset.robot.name} "
                f"(nq={reset.robot.nq}): a switch must keep the number of coordinates; lock "
                "joints through the controller (holding torque) instead"
            )
        new_q, new_v = reset.robot.check_state(reset.q, reset.v)
        log.append(LogEntry(t, "switch", reset.label, {"robot": reset.robot.name, **reset.data}))
        return reset.robot, t, new_q, new_v, False
    M = robot.mass_matrix(q)
    if isinstance(reset, VelocityJump):
        if reset.v_plus is not None:
            vp = np.asarray(reset.v_plus, float)
        elif reset.dv is not None:
            vp = v + np.asarray(reset.dv, float)
        else:
            raise SimulationError("VelocityJump needs v_plus or dv")
        robot.check_state(q, vp)
        events.append(_event(t, reset.label, q, v, vp, M, "disturbance"))
        log.append(LogEntry(t, "jump", reset.label))
        return robot, t, q, vp, False
    part = partition(M, robot.passive_idx, robot.active_idx)
    residual = 0.0
    if isinstance(reset, PassiveVelocityTarget):
        pj = jump_from_passive_velocities(part, v, reset.v_passive)
        va_des = pj.v_plus[robot.active_idx]
        residual = pj.residual
        label = reset.label
    elif isinstance(reset, ActiveVelocityTarget):
        va_des = np.asarray(reset.v_active, float)
        label = reset.label
    else:
        raise SimulationError(f"unknown reset {reset!r}")
    if opt.impulses == "ideal":
        vp = jump_from_active_velocities(part, v, va_des)
        events.append(_event(t, label, q, v, vp, M, "ideal", residual=residual))
        log.append(LogEntry(t, "impulse", label))
        return robot, t, q, vp, False
    # ---- high-gain realisation, Eqs. (3.11), (4.3)-(4.5) ---------------------------------
    t1, q1, v1, peak, n_in = _high_gain(robot, t, q, v, va_des, opt, rec, controller, direction)
    M1 = robot.mass_matrix(q1)
    events.append(
        _event(t, label, q, v, v1, M, "high-gain", M_energy=M1, duration=abs(t1 - t),
               peak_torque=peak, residual=residual)
    )  # fmt: skip
    log.append(LogEntry(t, "impulse", label, {"samples": n_in}))
    return robot, t1, q1, v1, False


def _high_gain(robot: Robot, t, q, v, va_des, opt: SimOptions, rec, controller, direction):
    """Integrate v̇_a = −k(v_a − v_a,des) with the passive rows free; return end state."""
    k = float(opt.gain)
    act, pas = robot.active_idx, robot.passive_idx
    nq = robot.nq
    va_des = np.asarray(va_des, float)

    def torque_and_acc(q_, v_):
        M = robot.mass_matrix(q_)
        h = robot.bias(q_, v_)
        acc = np.empty(robot.nv)
        acc[act] = -k * (v_[act] - va_des)
        if len(pas):
            acc[pas] = -np.linalg.solve(
                M[np.ix_(pas, pas)], M[np.ix_(pas, act)] @ acc[act] + h[pas]
            )
        tau = M[act, :] @ acc + h[act]
        return tau, acc

    def f(tt, y):
        _, acc = torque_and_acc(y[:nq], y[nq:])
        return np.concatenate([y[nq:], acc])

    duration = math.log(1.0 / opt.settle) / k
    peak = [float(np.max(np.abs(torque_and_acc(q, v)[0]))) if robot.na else 0.0]
    n_in = [0]
    phase = "impulse"

    def solout(ts, ys):
        tau, _ = torque_and_acc(ys[:nq], ys[nq:])
        peak[0] = max(peak[0], float(np.max(np.abs(tau))) if tau.size else 0.0)
        rec.add(ts, ys, tau, phase, robot.name)
        n_in[0] += 1
        return 0

    r = _new_ode(f, t, np.concatenate([q, v]), opt, solout=solout, max_step=duration / 20)
    t1 = t + direction * duration
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        y = r.integrate(t1)
    if not r.successful():
        raise SimulationError(f"high-gain impulse integration failed at t = {t:g} s")
    rec.pop()  # the end sample is re-added by simulate() after the reset
    return t1, np.array(y[:nq]), np.array(y[nq:]), peak[0], n_in[0]
