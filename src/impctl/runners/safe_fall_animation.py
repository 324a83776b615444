"""Browser animation of a safe fall.

The controlled fall, the default fall as a ghost, the impulse instants, the lean line, the
ground and the desired direction.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # MuJoCo is an optional extra: only the validation's page needs it
    from impctl.safe_fall.floor.validate import Validation

__all__ = [
    "animate_safe_fall",
    "animate_validation",
]


def animate_safe_fall(run, path: str | Path) -> Path:
    """Write a self-contained meshcat HTML of a :class:`~impctl.safe_fall.run.SafeFallRun`."""
    from impctl.viz.animation import Ghost, Markers, animate_trajectory

    m = run.metrics
    markers = Markers(
        impulses=True,
        lean_line=True,
        ground=0.0,
        desired_psi=math.radians(m["psi_default_deg"] + m["desired_change_deg"]),
        reference_psi=math.radians(m["psi_default_deg"]),
    )
    ghost = Ghost(run.robot, run.default, opacity=0.3, label="default fall")
    title = (
        f"{run.robot.name}: fall direction changed by {m['change_deg']:.2f}° "
        f"(desired {m['desired_change_deg']:.1f}°); ghost: default fall"
    )
    return animate_trajectory(
        run.robot,
        run.controlled,
        path,
        ghosts=[ghost],
        markers=markers,
        title=title,
        label="two impulse sets",
    )


def animate_validation(val: Validation, path: str | Path, label: str | None = None) -> Path:
    """Browser animation: the MuJoCo fall (solid) beside the planner's fall (ghost).

    Args:
        val: A validation.
        path: Output HTML file.
        label: Which MuJoCo run to show ("ideal", "high-gain"; default: the first).

    Returns:
        The written file.
    """
    from impctl.viz.animation import Ghost, Markers, animate_frames

    name = label or next(iter(val.runs))
    run = val.runs[name]
    m = val.metrics
    world = []
    for off in run.offset:
        W = np.eye(4)
        W[:3, 3] = off
        world.append(W)
    psi_def = m["planned"]["psi_default_deg"]
    markers = Markers(
        impulses=True,
        lean_line=True,
        ground=0.0,
        desired_psi=math.radians(psi_def + m["desired_change_deg"]),
        reference_psi=math.radians(psi_def),
    )
    events = [e["t"] for e in run.impulses]
    x = m["contact"][name]
    title = (
        f"{val.robot.name} on a floor (MuJoCo, {name} impulses, friction {m['friction']:g}): "
        f"change {x['change_deg']:+.1f}° vs planned {m['planned']['change_deg']:+.1f}°; "
        "ghost: the planner's point-foot fall"
    )
    return animate_frames(
        val.robot,
        run.t,
        run.q,
        path,
        world=world,
        ghosts=[Ghost(val.robot, val.plan.controlled, opacity=0.3, label="planned (point foot)")],
        markers=markers,
        events=events,
        title=title,
        label=f"MuJoCo ({name})",
    )
