"""Browser animation of a safe fall.

The controlled fall, the default fall as a ghost, the impulse instants, the lean line, the
ground and the desired direction.
"""

from __future__ import annotations

import math
from pathlib import Path

__all__ = ["animate_safe_fall"]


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
