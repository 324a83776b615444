"""Figures of the swing-up scenarios (like Figs. 2.2, 3.3, 3.5–3.7): angles, torque, energy."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = ["plot_swingup"]


def plot_swingup(
    robot: Robot,
    traj,
    path: Path | str,
    *,
    title: str = "",
    E_des: float | None = None,
    t_switch: float | None = None,
) -> None:
    """Write a 4-panel PNG: θ1, θ2; velocities; torque; total and potential energy.

    Impulse times are marked with dotted lines, the switch to the linear controller dashed.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 9))
    ax = fig.subplots(4, 1, sharex=True)
    t = traj.t
    names = traj.coordinate_names
    for i, n in enumerate(names):
        ax[0].plot(t, traj.q[:, i], label=f"q[{n}]")
        ax[1].plot(t, traj.v[:, i], label=f"v[{n}]")
    ax[0].set_ylabel("angle [rad]")
    ax[1].set_ylabel("velocity [rad/s]")
    ax[2].plot(t, traj.tau[:, 0], "k")
    ax[2].set_ylabel("torque [N·m]")
    E = np.array([robot.energy(q, v) for q, v in zip(traj.q, traj.v)])
    P = np.array([robot.potential_energy(q) for q in traj.q])
    ax[3].plot(t, E, "k", label="E")
    ax[3].plot(t, P, "k--", label="P")
    if E_des is not None:
        ax[3].axhline(E_des, color="gray", lw=0.8)
    ax[3].set_ylabel("energy [J]")
    ax[3].set_xlabel("t [s]")
    for a in ax:
        for e in traj.events:
            a.axvline(e.t, color="tab:red", ls=":", lw=0.6)
        if t_switch is not None:
            a.axvline(t_switch, color="tab:blue", ls="--", lw=1.0)
    ax[0].legend(loc="upper right", fontsize=8)
    ax[3].legend(loc="lower right", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
