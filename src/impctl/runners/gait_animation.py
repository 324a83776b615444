"""Browser animations of walking bipeds: designed gaits chained over steps, and closed-loop walks.

A biped model is pinned at its stance foot; after each leg interchange the stance foot moves
forward by the step length, which :func:`impctl.viz.animation.animate_frames` receives as the
per-sample world placement of the model's root (``world``). The designed steps (the constrained
motion of :mod:`impctl.gait.motion`) are chained over a gait's cycle with the relabelling of
:func:`impctl.gait.solve.interchange_seed`; at every step boundary the time repeats (a reset).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from impctl.errors import GaitError
from impctl.gait.conditions import swing_contact_point
from impctl.gait.motion import StepMotion, constrained_motion
from impctl.gait.solve import GaitDesign, interchange_seed
from impctl.robot.model import Robot

__all__ = ["chain_design", "animate_design", "animate_walk", "ChainedWalk"]

FloatArray = NDArray[np.float64]


class ChainedWalk:
    """Samples of a multi-step walk: times, configurations, robot names, stance-foot x."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.q: list[FloatArray] = []
        self.names: list[str] = []
        self.foot_x: list[float] = []
        self.robots: dict[str, Robot] = {}
        self.touchdowns: list[float] = []

    def add_step(self, robot: Robot, m: StepMotion, t0: float, x0: float) -> None:
        """Append one step's samples (times offset by t0, stance foot at x0)."""
        self.robots[robot.name] = robot
        for tk, qk in zip(m.t, m.q):
            self.t.append(t0 + float(tk))
            self.q.append(np.asarray(qk, float))
            self.names.append(robot.name)
            self.foot_x.append(x0)

    def world(self) -> list[FloatArray]:
        """4×4 root placements (translation (x, 0, 0)) per sample."""
        out = []
        for x in self.foot_x:
            T = np.eye(4)
            T[0, 3] = x
            out.append(T)
        return out


def chain_design(design: GaitDesign, sdot_i: float, n_steps: int, n_samples: int = 161):
    """Chain the designed steps of ``design`` over ``n_steps`` steps (cycle repeated).

    Each step is the constrained motion from the relabelled end state of the previous one.

    Raises:
        GaitError: A step does not complete.
    """
    walk = ChainedWalk()
    sdot, t0, x0 = sdot_i, 0.0, 0.0
    n = len(design.steps)
    for k in range(n_steps):
        step, robot = design.steps[k % n], design.robots[k % n]
        m = constrained_motion(robot, step, sdot, n_samples=n_samples)
        if not m.completed:
            raise GaitError(f"designed step {k + 1} does not complete (stops at {m.s_end:.4f})")
        walk.add_step(robot, m, t0, x0)
        t0 += m.duration
        walk.touchdowns.append(t0)
        x0 += float(swing_contact_point(robot, m.q[-1], m.v[-1])[0][0])
        qs, vs = robot.to_seed(m.q[-1], m.v[-1])
        _, v_next = interchange_seed(qs, vs)
        sdot = float(v_next[0])
    return walk


def _write(robot: Robot, walk: ChainedWalk, path: Path, title: str, events: list[float]) -> Path:
    from impctl.viz.animation import Markers, animate_frames

    others = {k: v for k, v in walk.robots.items() if k != robot.name}
    return animate_frames(
        robot,
        np.array(walk.t),
        np.array(walk.q),
        path,
        robot_names=walk.names,
        robots=others or None,
        world=walk.world(),
        markers=Markers(ground=0.0, lean_line=False),
        events=events,
        title=title,
    )


def animate_design(
    design: GaitDesign, sdot_i: float, path: str | Path, n_steps: int = 4, title: str = ""
) -> Path:
    """Write the HTML animation of ``design`` walking ``n_steps`` steps (≥ 4 by default)."""
    walk = chain_design(design, sdot_i, n_steps)
    name = design.robots[0].name
    # the designed touchdowns have no impact (Eq. 7.4): no impulse flashes
    return _write(design.robots[0], walk, Path(path), title or f"{name}: {design.kind} gait", [])


def animate_walk(result, path: str | Path, title: str = "") -> Path:
    """Write the HTML animation of a closed-loop walk (:class:`impctl.gait.walking.WalkResult`).

    The stance foot advances by each completed step's length at the touchdown sample.
    """
    tr = result.traj
    plants = {r.name: r for r in result.system.plants}
    walk = ChainedWalk()
    walk.robots = plants
    tds = [r.t_touchdown for r in result.steps]
    lengths = [r.step_length for r in result.steps]
    k, x = 0, 0.0
    for i in range(len(tr.t)):
        # the sample after a touchdown's pre-impact sample (same time) starts the next step
        if (
            k < len(tds)
            and i > 0
            and tr.t[i] == tr.t[i - 1]
            and math.isclose(tr.t[i], tds[k], abs_tol=1e-12)
            and tr.robot[i] in plants
            and _is_interchange(tr, i)
        ):
            x += lengths[k]
            k += 1
        walk.t.append(float(tr.t[i]))
        walk.q.append(np.asarray(tr.q[i], float))
        walk.names.append(tr.robot[i])
        walk.foot_x.append(x)
    walk.touchdowns = tds
    robot = result.system.plants[0]
    return _write(robot, walk, Path(path), title or f"{robot.name}: closed-loop walk", tds)


def _is_interchange(tr, i: int) -> bool:
    """True if sample i is the relabelled state after sample i−1 (configuration jumps)."""
    return bool(np.max(np.abs(np.asarray(tr.q[i]) - np.asarray(tr.q[i - 1]))) > 1e-9)
