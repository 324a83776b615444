"""Browser animation of a Synthetic-Wheel Biped push recovery (Chapter 6, Sec. 6.5).

The SWB rolls on its arc feet: each URDF of the pair (``swb_ch6`` / ``swb_ch6_swapped``) places
the hip at x = −R θ through the ``rolling`` mimic joint of its own stance leg. At a leg
interchange (Eqs. 6.7–6.8) θ jumps by ψ and the robot switches, so the hip would jump back along
the ground. Every stance phase (a maximal run of samples on one robot) is therefore drawn by its
own display copy of the robot whose ``rolling`` joint is shifted by the offset that keeps the hip
continuous (:meth:`~impctl.swb.push_recovery.PushRecoveryRun.hip_positions`): the contact
point, the lean line and the impulse flashes then all sit where the biped really is.

(A per-sample ``world`` placement would move the drawn links as well, but the impulse flashes of
:func:`impctl.viz.animation.animate_frames` are placed at the unshifted contact point, so the
shifted copies are used instead.)

The inner and outer legs of Table 6.1 get their own colours, so the interchange of stance and
swing legs is visible; the red flashes mark the disturbances (Eqs. 6.32, 6.34; the one at t = 0
is the initial velocity) and the swing-leg/torso braking impulses (6.28), (6.29).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from impctl.errors import ScenarioError
from impctl.robot.model import Robot

if TYPE_CHECKING:  # pragma: no cover
    from impctl.swb.push_recovery import PushRecoveryRun

__all__ = ["LEG_COLORS", "stance_segments", "display_robot", "animate_push_recovery"]

#: RGBA of the legs of Table 6.1 and of the torso (Tableau 10 orange, blue, grey).
LEG_COLORS = {
    "inner": (0.949, 0.557, 0.169, 1.0),
    "outer": (0.306, 0.475, 0.655, 1.0),
    "torso": (0.729, 0.690, 0.675, 1.0),
}

#: Link of each role in the SWB URDFs.
_ROLE_LINKS = {"stance": "stance_leg", "swing": "swing_leg", "torso": "torso_link"}


def stance_segments(names: list[str]) -> list[tuple[int, int]]:
    """Index ranges [start, stop) of the maximal runs of samples on one robot."""
    out: list[tuple[int, int]] = []
    start = 0
    for i in range(1, len(names) + 1):
        if i == len(names) or names[i] != names[start]:
            out.append((start, i))
            start = i
    return out


def _coloured_urdf(robot: Robot) -> str:
    """The robot's URDF text with a material on every visual (inner/outer leg, torso)."""
    gait = robot.sidecar.tables.get("gait", {})
    roles = {"stance": gait.get("stance_leg"), "swing": gait.get("swing_leg"), "torso": "torso"}
    if roles["stance"] not in LEG_COLORS or roles["swing"] not in LEG_COLORS:
        raise ScenarioError(
            f"robot {robot.name} needs [gait] stance_leg and swing_leg = 'inner' | 'outer'"
        )
    root = ET.fromstring(robot.urdf_text)
    for role, link_name in _ROLE_LINKS.items():
        link = root.find(f"link[@name='{link_name}']")
        if link is None:
            raise ScenarioError(f"robot {robot.name} has no link {link_name!r}")
        rgba = LEG_COLORS[str(roles[role])]
        for visual in link.findall("visual"):
            for old in visual.findall("material"):
                visual.remove(old)
            mat = ET.SubElement(visual, "material", name=str(roles[role]))
            ET.SubElement(mat, "color", rgba=" ".join(f"{c:.3f}" for c in rgba))
    return ET.tostring(root, encoding="unicode")


def display_robot(robot: Robot, offset: float, name: str) -> Robot:
    """A copy of ``robot`` drawn with coloured legs and its hip shifted by ``offset`` along x.

    Only the drawing changes: the ``rolling`` joint placement (x_hip = offset − R θ) and the
    visual materials; masses and the rest of the kinematics are the robot's own.

    Raises:
        ScenarioError: The robot is not an SWB URDF (no ``rolling`` joint or leg links).
    """
    copy = Robot(robot.urdf_path, robot.sidecar, name=name)
    model = copy.model
    if not model.existJointName("rolling"):
        raise ScenarioError(f"robot {robot.name} has no 'rolling' joint to shift")
    jid = model.getJointId("rolling")
    M = model.jointPlacements[jid]
    model.jointPlacements[jid] = pin.SE3(M.rotation, M.translation + np.array([offset, 0, 0]))
    copy.data = model.createData()
    copy.urdf_text = _coloured_urdf(robot)  # read by the viewer only (same kinematics)
    return copy


def animate_push_recovery(
    run: PushRecoveryRun, path: str | Path, *, title: str | None = None, fps: float = 30.0
) -> Path:
    """Write a self-contained meshcat HTML animation of a push recovery.

    Args:
        run: The simulated recovery (:func:`~impctl.swb.push_recovery.simulate_push_recovery`).
        path: Output ``.html`` file.
        title: Page title.
        fps: Frames per second.

    Returns:
        The written file.
    """
    from impctl.viz.animation import Markers, animate_frames

    tr = run.traj
    names = list(tr.robot)
    qs, _ = run.seed_arrays()
    R = float(run.robots[names[0]].sidecar.tables["gait"]["R"])
    x_hip = run.hip_positions()
    table: dict[str, Robot] = {}
    seg_names: list[str] = []
    for k, (i0, i1) in enumerate(stance_segments(names)):
        offset = float(x_hip[i0] + R * qs[i0, 0])  # hip x minus the mimic's own −R θ
        nm = f"{names[i0]} step {k}"
        table[nm] = display_robot(run.robots[names[i0]], offset, nm)
        seg_names += [nm] * (i1 - i0)
    first = table[seg_names[0]]
    events = sorted({0.0, *(float(e.t) for e in tr.events)})  # t = 0: disturbance as v0
    n_dist = 1 + sum(1 for e in tr.events if e.kind == "disturbance")
    return animate_frames(
        first,
        tr.t,
        tr.q,
        path,
        robot_names=seg_names,
        robots=table,
        markers=Markers(impulses=True, flash=0.3, lean_line=True, ground=0.0),
        events=events,
        title=title or "SWB push recovery",
        fps=fps,
        label=f"SWB: inner leg orange, outer leg blue; {n_dist} disturbances, "
        f"{len(events) - n_dist} braking impulses",
    )
