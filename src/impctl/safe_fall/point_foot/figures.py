"""Figures like Figs. 5.4, 5.5 and 5.6 of the seed.

Joint angles and velocities (5.4), lean-line angles (5.5) and impulses (5.6): the controlled
fall solid, the one-brake baseline dashed, the default fall dotted.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from impctl._io import atomic_write
from impctl.safe_fall.point_foot.flow import FallFlow

__all__ = ["plot_safe_fall"]


def plot_safe_fall(run, path: str | Path) -> Path:
    """Write a 3-panel-row PNG with Figs. 5.4–5.6 for a :class:`SafeFallRun`."""
    from matplotlib.figure import Figure

    robot = run.robot
    flow = FallFlow(robot)
    names = robot.seed_coordinates
    fig = Figure(figsize=(14, 13))
    axes = fig.subplots(4, 3)
    styles = (
        ("two impulse sets", run.controlled, "-"),
        ("baseline (brake at φ̄_A)", run.baseline, "--"),
        ("default fall", run.default, ":"),
    )
    for label, tr, ls in styles:
        qs = np.array([robot.to_seed(q, v)[0] for q, v in zip(tr.q, tr.v)])
        vs = np.array([robot.to_seed(q, v)[1] for q, v in zip(tr.q, tr.v)])
        for i in range(min(6, robot.nv)):
            ax = axes[i // 3, i % 3] if i < 3 else axes[1, i - 3]
            ax.plot(tr.t, np.degrees(qs[:, i]), ls, label=label)
            ax.set_title(f"{names[i]} [deg]")
            axv = axes[2, i % 3] if i < 3 else None
            if axv is not None:
                axv.plot(tr.t, np.degrees(vs[:, i]), ls)
                axv.set_title(f"d{names[i]}/dt [deg/s] (Fig. 5.4)")
        phis = [math.degrees(flow.phi(q)) for q in tr.q]
        psis = [math.degrees(flow.psi(q)) for q in tr.q]
        axes[3, 0].plot(tr.t, phis, ls, label=label)
        axes[3, 1].plot(tr.t, psis, ls, label=label)
    axes[3, 0].set_title("φ [deg] (Fig. 5.5)")
    axes[3, 1].set_title("ψ [deg] (Fig. 5.5)")
    ax = axes[3, 2]
    ev = run.controlled.events
    a = robot.active_idx
    if ev:
        width = 0.25
        x = np.arange(len(a))
        for k, e in enumerate(ev):
            ax.bar(x + k * width, e.impulse[a], width, label=f"{e.label} (t = {e.t:.3f} s)")
        ax.set_xticks(x + width / 2, [names[i] for i in a])
    ax.set_title("active impulses Ī [N·m·s] (Fig. 5.6)")
    ax.legend(fontsize=7)
    axes[0, 0].legend(fontsize=7)
    for axr in axes.flat:
        axr.grid(alpha=0.3)
    fig.suptitle(
        f"{robot.name}: change of fall direction {run.metrics['change_deg']:.2f}° "
        f"(desired {run.metrics['desired_change_deg']:.1f}°)"
    )
    fig.tight_layout()
    out = atomic_write(path, lambda p: fig.savefig(p, dpi=80, format="png"))
    return out
