"""The animation's frame grid: a trajectory in time order, resampled at ``fps`` frames a second.

Inside a flow the configuration is interpolated linearly on the configuration manifold
(``pin.interpolate``), at a reset the post-reset sample is used, and there is no interpolation
across a robot switch (a ``SwitchRobot`` reset).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from impctl.errors import AnimationError, StateError
from impctl.robot.model import Robot
from impctl.trajectory import Trajectory

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MotionFrames:
    """A motion at the animation's frames: per frame, its robot and its configuration.

    Attributes:
        robots: The robots by name.
        names: The robot of each frame, by name.
        q: The configuration of each frame, shape (nq,) in that robot's coordinates.
        world: The 4×4 world placement of the model's root at each frame (``None``: the
            identity throughout).
    """

    robots: Mapping[str, Robot]
    names: Sequence[str]
    q: Sequence[FloatArray]
    world: Sequence[FloatArray] | None = None

    def to_world(self, i: int, p: FloatArray) -> FloatArray:
        """A point of frame ``i``'s model (shape (3,) [m]) in the world."""
        if self.world is None:
            return p
        W = self.world[i]
        return W[:3, :3] @ p + W[:3, 3]


def frame_times(duration: float, fps: float) -> FloatArray:
    n = int(math.ceil(duration * fps - 1e-9)) + 1
    return np.minimum(np.arange(n) / fps, duration)


def check_fps(fps: float) -> float:
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise AnimationError(f"fps must be a positive number of frames per second, got {fps!r}")
    return float(fps)


def ordered(traj: Trajectory) -> tuple[FloatArray, FloatArray, list[str]]:
    """(t, q, robot names) in increasing time (a backward trajectory is reversed)."""
    t = np.asarray(traj.t, dtype=float)
    q = np.asarray(traj.q, dtype=float)
    names = list(traj.robot) if len(traj.robot) == len(t) else [""] * len(t)
    if t.ndim != 1 or len(t) == 0 or q.ndim != 2 or q.shape[0] != len(t):
        raise AnimationError(
            f"trajectory needs t of shape (N,) and q of shape (N, nq) with N ≥ 1, got "
            f"t {t.shape} and q {q.shape}"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise StateError("trajectory contains NaN or infinity; cannot animate it")
    if len(t) > 1 and t[-1] < t[0]:
        t, q, names = t[::-1], q[::-1], names[::-1]
    return t, q, names


def resample(
    robots: Mapping[str, Robot],
    t: FloatArray,
    q: FloatArray,
    names: list[str],
    times: FloatArray,
    default: str,
) -> tuple[list[FloatArray], list[FloatArray], list[str]]:
    """Independent and full Pinocchio configurations and robot names at ``times``.

    ``times`` are relative to ``t[0]``. Inside a flow the configuration is interpolated
    linearly (``pin.interpolate`` on a free-flyer's quaternion); at a repeated time (a reset)
    the later sample is used; there is no interpolation across a robot switch.
    """
    rel = t - t[0]
    out_q: list[FloatArray] = []
    out_f: list[FloatArray] = []
    out_n: list[str] = []
    for s in times:
        i = int(np.searchsorted(rel, s, side="right")) - 1
        i = min(max(i, 0), len(rel) - 1)
        name = names[i] or default
        robot = robots[name]
        qa = q[i, : robot.nq]
        j = i + 1
        if j < len(rel) and rel[j] > rel[i] and (names[j] or default) == name and s > rel[i]:
            u = min(1.0, (s - rel[i]) / (rel[j] - rel[i]))
            qb = q[j, : robot.nq]
            if robot.model.nq == robot.model.nv:
                qa = (1.0 - u) * qa + u * qb
            else:
                qa = np.asarray(pin.interpolate(robot.model, qa, qb, u))
        qa = np.asarray(qa, dtype=float)
        out_q.append(qa)
        out_f.append(np.asarray(robot.full_q(qa), dtype=float))
        out_n.append(name)
    return out_q, out_f, out_n


def robot_table(robot: Robot, extra: Mapping[str, Robot] | None, names: list[str]):
    table = {robot.name: robot, **(dict(extra) if extra else {})}
    missing = sorted({n for n in names if n and n not in table})
    if missing:
        raise AnimationError(
            f"trajectory switches to robot(s) {', '.join(missing)}; pass them in robots= "
            f"(known: {', '.join(sorted(table))})"
        )
    return table
