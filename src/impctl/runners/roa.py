"""Scenario runners of Chapter 4: region-of-attraction enlargement (Secs. 4.4–4.5, Figs. 4.3–4.18).

One runner, :func:`run_roa`, serves every case; the scenario's ``[params]`` say which robot,
which stabiliser (``stabilizer = "pole_placement" | "controlled_lagrangian" | "ida_pbc"``),
the equilibrium, poles, constraints, initial state and duration. Each run simulates

* the **baseline**: the stabiliser alone (terminated when V exceeds ``divergence_level``,
  when a constraint is violated, or when the integrator fails on an unbounded trajectory);
* the **supervised** system: the same stabiliser under
:class:`~impctl.roa.supervisor.RoaSupervisor`.

Metrics: ``V0``, ``Vdot0``, ``n_impulses``, ``impulse_times_s``, ``impulse_labels``,
``stabilized``, ``baseline_stabilized``, ``baseline_status``, ``constraint_violated``,
``baseline_constraint_violated``, ``max_constraint``, ``V_final``, ``V_after_first_impulse``,
and, when the scenario states the seed's window of the later impulses, ``later_impulses_in_window``
(every impulse after t = 0 inside [lo·(1 − rtol), hi·(1 + rtol)]).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from impctl.errors import ScenarioError, SimulationError
from impctl.roa.build import (
    DEFAULT_KICK_BACK,
    DEFAULT_STABILIZER,
    STABILIZERS,
    build_constraints,
    build_stabilizer,
)
from impctl.roa.supervisor import RoaSupervisor, SearchOptions
from impctl.robot.loading import load_robot
from impctl.runners.params import ParamValues
from impctl.runners.scenario import RunResult, Scenario
from impctl.simulate import simulate
from impctl.trajectory import Trajectory

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "run_roa",
]


def _simulate(robot: Robot, sup, q0, v0, t_end) -> tuple[Trajectory | None, str]:
    try:
        tr = simulate(robot, sup, q0, v0, t_end, rtol=1e-9, atol=1e-9)
    except SimulationError as exc:  # unbounded trajectory (e.g. singular controller)
        return None, f"integration failed: {exc}"
    last = tr.log[-1].label if tr.status == "terminated" and tr.log else ""
    return tr, tr.status if not last else f"{tr.status} ({last})"


def _converged(st, tr: Trajectory | None, tol: float) -> bool:
    if tr is None or tr.status != "finished":
        return False
    q, v = tr.final_state
    return bool(np.isfinite(st.V(q, v)) and st.V(q, v) <= tol)


def _max_h(cons, tr: Trajectory | None) -> float:
    if tr is None or not cons:
        return -math.inf
    return float(max(c.h(q, v) for c in cons for q, v in zip(tr.q, tr.v)))


def run_roa(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """Run one Chapter 4 case: baseline and supervised (module docstring lists the metrics)."""
    p = ParamValues(params, SCENARIO_PARAMS["run_roa"])
    robot_name = p.text("robot") if p.given("robot") else scenario.robot
    if not robot_name:
        raise ScenarioError(f"scenario {scenario.name!r} names no robot")
    robot = load_robot(str(robot_name))
    st = build_stabilizer(robot, params)
    cons = build_constraints(robot, params)
    q0, v0 = robot.check_state(params["q0"], params["v0"])
    t_end = p.number("t_end")
    search = SearchOptions(**(p.value("search") or {}))
    common: dict[str, Any] = dict(
        constraints=cons,
        options=search,
        divergence_level=p.number("divergence_level"),
        vdot_trigger=p.number("vdot_trigger"),
        retry_interval=p.number("retry_interval"),  # [s], Remark 4.3.1
    )
    base_sup = RoaSupervisor(robot, st, impulses=False, **common)
    base, base_status = _simulate(robot, base_sup, q0, v0, t_end)
    sup = RoaSupervisor(robot, st, impulses=True, **common)
    traj, status = _simulate(robot, sup, q0, v0, t_end)
    tol_v = p.number("stabilized_V_tol")
    h_tol = 1e-6
    base_h = _max_h(cons, base)
    sup_h = _max_h(cons, traj)
    events = traj.events if traj is not None else []
    metrics: dict[str, Any] = {
        "V0": st.V(q0, v0),
        "Vdot0": st.Vdot(q0, v0),
        "n_impulses": len(events),
        "impulse_times_s": [round(e.t, 4) for e in events],
        "impulse_labels": [e.label for e in events],
        "stabilized": _converged(st, traj, tol_v) and not sup_h > h_tol,
        "converged": _converged(st, traj, tol_v),
        "status": status,
        "baseline_stabilized": _converged(st, base, tol_v)
        and not (base_h > h_tol or base_sup.violations),
        "baseline_status": base_status,
        "baseline_end_time_s": float(base.t[-1]) if base is not None else None,
        "V_final": st.V(*traj.final_state) if traj is not None else None,
        "failed_searches": len(sup.failed_searches),
    }
    if cons:
        metrics["constraint_violated"] = bool(sup_h > h_tol)
        metrics["baseline_constraint_violated"] = bool(base_h > h_tol or base_sup.violations)
        metrics["max_constraint"] = sup_h
    if events:
        e0 = events[0]
        metrics["V_after_first_impulse"] = st.V(e0.q, e0.v_plus)
        metrics["Vdot_after_first_impulse"] = st.Vdot(e0.q, e0.v_plus)
        metrics["every_impulse_decreases_V"] = all(
            st.V(e.q, e.v_plus) < st.V(e.q, e.v_minus) and st.Vdot(e.q, e.v_plus) < 0
            for e in events
        )
    window = p.value("seed_window_s")
    if window is not None:
        lo, hi = float(window[0]), float(window[1])
        r = p.number("window_rtol")
        later = [e.t for e in events if e.t > 1e-3]
        metrics["later_impulses_in_window"] = bool(later) and all(
            lo * (1 - r) <= t <= hi * (1 + r) for t in later
        )
    notes = list(p.value("notes") or [])
    plane = p.flag("velocity_plane")

    def plot(path: Path) -> None:
        from impctl.roa.figures import plot_run, plot_velocity_plane
        from impctl.roa.maps import velocity_plane

        plot_run(path, robot, st, traj, base, title=scenario.title, constraints=cons)
        if plane and events:
            vp = velocity_plane(robot, st, events[0].q, events[0].v_minus, v_plus=events[0].v_plus)
            plot_velocity_plane(vp, Path(path).with_name(Path(path).stem + "_velocity_plane.png"))

    def animate(path: Path) -> None:
        from impctl.viz.animation import animate_trajectory  # type: ignore[import-not-found]

        if traj is not None:
            animate_trajectory(robot, traj, path)

    return RunResult(metrics=metrics, plot=plot, animate=animate, notes=notes)


# ----------------------------------------------------------------- declared [params] (run_roa)
def _roa_params() -> tuple[Any, ...]:
    from impctl.runners.params import NOTES, Param, duration_param, q0_param, v0_param

    pos: dict[str, Any] = {"lo": 0.0, "lo_open": True}
    return (
        Param("robot", "str", doc="bundled robot name or URDF path (default: the file's robot)"),
        Param(
            "stabilizer",
            "str",
            default=DEFAULT_STABILIZER,
            choices=STABILIZERS,
            doc="stabilising controller with a Lyapunov function (Secs. 4.3-4.5)",
        ),
        q0_param(required=True),
        v0_param(required=True),
        Param(
            "q_eq",
            "floats",
            unit="rad or m",
            length=(1, 64),
            lo=-100.0,
            hi=100.0,
            doc="equilibrium of pole_placement (Eqs. 4.19-4.20)",
        ),
        Param(
            "poles",
            "floats",
            unit="1/s",
            length=(2, 128),
            lo=-1000.0,
            hi=0.0,
            hi_open=True,
            doc="closed-loop poles of pole_placement, 2 nv of them (Eq. 4.19)",
        ),
        Param(
            "gains",
            "table",
            doc="plant/controller constants of the Sec. 4.5 stabilisers",
            fields=tuple(
                Param(k, "float", lo=-1e3, hi=1e3)
                for k in (
                    "m",
                    "M",
                    "l",
                    "psi",
                    "kappa",
                    "rho",
                    "eps",
                    "c",
                    "c_bar",
                    "g",
                    "L",
                    "kp",
                    "kv",
                )
            )
            + (
                Param(
                    "hamiltonian_momenta",
                    "str",
                    default="eq_4_47",
                    choices=("eq_4_47", "velocities"),
                    doc="momenta in V of the ball and beam (Eq. 4.47, or the velocities that "
                    "reproduce the seed's printed V0)",
                ),
            ),
        ),
        Param(
            "retry_interval",
            "float",
            unit="s",
            default=0.05,
            **pos,
            hi=10.0,
            doc="period of repeated impulse searches while a trigger holds (Remark 4.3.1)",
        ),
        duration_param(default=20.0),
        Param(
            "divergence_level",
            "float",
            default=1e4,
            lo=0.0,
            lo_open=True,
            hi=1e12,
            doc="V above which a run counts as diverged",
        ),
        Param(
            "vdot_trigger",
            "float",
            default=0.0,
            lo=-1e6,
            hi=1e6,
            doc="apply an impulse when dV/dt >= this (Eq. 4.12)",
        ),
        Param(
            "stabilized_V_tol",
            "float",
            default=1e-6,
            **pos,
            hi=1e6,
            doc="final V below which the run counts as stabilised",
        ),
        Param(
            "search",
            "table",
            doc="search over the post-impulse velocities (Eq. 4.14)",
            fields=(
                Param("max_jump", "float", unit="rad/s", **pos, hi=1e3, default=20.0),
                Param("n_grid", "int", lo=3, hi=100_000, default=801),
                Param("vdot_margin", "float", lo=0.0, hi=1e6, default=1e-6),
                Param("hdot_margin", "float", lo=0.0, hi=1e6, default=1e-6),
                Param("min_decrease", "float", lo=0.0, hi=1.0, default=1e-3),
                Param(
                    "rng_seed",
                    "int",
                    lo=0,
                    hi=2**32 - 1,
                    default=4,
                    doc="seed of the random samples for more than one actuator",
                ),
            ),
        ),
        Param(
            "seed_window_s",
            "floats",
            unit="s",
            length=2,
            lo=0.0,
            hi=1000.0,
            doc="time window of the seed's impulses (Fig. 4.x)",
        ),
        Param(
            "window_rtol",
            "float",
            default=0.1,
            lo=0.0,
            hi=10.0,
            doc="relative tolerance of seed_window_s",
        ),
        Param("velocity_plane", "bool", default=False, doc="add the Fig. 4.4 velocity-plane plot"),
        Param(
            "constraints",
            "tables",
            length=(0, 16),
            doc="state constraints |q_i| <= bound (Eq. 4.31)",
            fields=(
                Param("name", "str"),
                Param("coordinate", "str", required=True, doc="joint name"),
                Param("bound", "float", unit="rad or m", required=True, **pos, hi=100.0),
                Param("kick_back", "bool", default=DEFAULT_KICK_BACK),
            ),
        ),
        NOTES,
    )


#: Declared ``[params]`` of the runners of this module (see :mod:`impctl.runners.params`).
SCENARIO_PARAMS = {"run_roa": _roa_params()}
