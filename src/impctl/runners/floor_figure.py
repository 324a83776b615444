"""Figures and the browser animation of a fall planned on the floor (contact engine).

:func:`landing_figure` draws the definition of the landing measure for one planned and one
default fall, seen from above: the initial pivot p₀, the centre of mass's path until the first
non-foot impact, the impact point and the body, and the azimuths measured from p₀ (the landing
direction ψ_L of the COM, the impact point's, the lean direction ψ₀ at detection).
:func:`animate_floor_fall` writes the MuJoCo fall (every body drawn from the URDF's visuals) with
the impact flashed and the measured and default landing directions as arrows.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from impctl._io import atomic_write

__all__ = ["animate_floor_fall", "landing_figure"]


def _path(fr: Any, knots: Any, brake: float) -> np.ndarray:
    """COM path (x, y) until the landing of one profile (None: the default fall)."""
    b = fr.default if knots is None else fr.run(np.asarray(knots, float)[None], brake=brake)
    c = fr.cm.com_sensor
    sens = b.sensordata[0]
    hit = np.any(sens[:, fr.cm.body_sensors] > 0, axis=1)
    k = int(np.argmax(hit)) if hit.any() else len(sens) - 1
    return np.asarray(sens[: k + 1, c : c + 2])


def landing_figure(
    fr: Any, knots: Any, planned: Any, default: Any, path: str | Path, brake: float = 1.0
) -> Path:
    """Top view of the landing measure of a planned and the default fall (PNG).

    Args:
        fr: The :class:`~impctl.safe_fall.floor.profiles.FloorRollouts` of the detection state.
        knots: The planned profile's knots, shape (n_a, K).
        planned: Its :class:`~impctl.safe_fall.floor.landing.Landing`.
        default: The default fall's landing.
        path: Output PNG.
        brake: The planned profile's brake level.

    Returns:
        The written file.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 6.4))
    ax = fig.add_subplot(1, 1, 1)
    p0 = fr.pivot
    reach = 1.2 * max(
        float(np.linalg.norm(planned.impact_point[:2] - p0[:2])),
        float(np.linalg.norm(planned.com[:2] - p0[:2])),
        0.3,
    )
    for land, knot, color, name in (
        (planned, knots, "tab:green", "planned"),
        (default, None, "tab:grey", "default"),
    ):
        xy = _path(fr, knot, brake)
        ax.plot(xy[:, 0], xy[:, 1], color=color, lw=1.5, label=f"{name}: COM path")
        ax.plot(*land.com[:2], "o", color=color)
        ax.plot(*land.impact_point[:2], "x", color=color, ms=9, mew=2)
        a = math.radians(land.com_azimuth_deg)
        ax.plot(
            [p0[0], p0[0] + reach * math.cos(a)],
            [p0[1], p0[1] + reach * math.sin(a)],
            "--",
            color=color,
            lw=1,
            label=f"{name}: ψ_L {land.com_azimuth_deg:+.1f}° ({land.body}, "
            f"{land.t_impact:.2f} s, impact point {land.point_azimuth_deg:+.1f}°)",
        )
    a0 = fr.psi_reference
    ax.plot(
        [p0[0], p0[0] + reach * math.cos(a0)],
        [p0[1], p0[1] + reach * math.sin(a0)],
        ":",
        color="k",
        lw=1,
        label=f"lean direction ψ₀ {math.degrees(a0):+.1f}°",
    )
    ax.plot(*p0[:2], "ks", label="initial pivot p₀")
    ax.set_xlim(p0[0] - 0.2 * reach, p0[0] + 1.1 * reach)
    ax.set_ylim(p0[1] - 0.65 * reach, p0[1] + 0.65 * reach)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{fr.cm.robot.name}: landing at the first non-foot impact (o COM, x impact)")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=1)
    fig.subplots_adjust(bottom=0.38)
    out = Path(path)

    def _write(p: Path) -> None:
        fig.savefig(p, dpi=110, format="png")

    atomic_write(out, _write)
    return out


def animate_floor_fall(
    fr: Any, knots: Any, planned: Any, default: Any, path: str | Path, brake: float = 1.0
) -> Path:
    """Browser animation of the planned MuJoCo fall, the impact flashed, both directions drawn.

    Args:
        fr: The rollouts of the detection state.
        knots: The planned profile's knots, shape (n_a, K).
        planned: Its landing.
        default: The default fall's landing.
        path: Output HTML.
        brake: The planned profile's brake level.

    Returns:
        The written file.
    """
    import mujoco

    from impctl.safe_fall.floor.landing import STATE_SPEC
    from impctl.viz.animation import Markers, animate_frames

    cm = fr.cm
    b = fr.run(np.asarray(knots, float)[None], brake=brake)
    k_end = min(len(b.states[0]), round((planned.t_impact + 0.3) / fr.dt))
    every = max(1, round((1 / 60) / fr.dt))
    d = mujoco.MjData(cm.model)
    ts, qs, world = [], [], []
    for k in range(0, k_end, every):
        mujoco.mj_setState(cm.model, d, b.states[0][k], STATE_SPEC)
        mujoco.mj_kinematics(cm.model, d)
        q, off = cm.robot_q(d)
        W = np.eye(4)
        W[:3, 3] = off
        ts.append(float(b.states[0][k][0]))
        qs.append(q)
        world.append(W)
    markers = Markers(
        impulses=True,
        flash=0.4,
        lean_line=True,
        ground=0.0,
        desired_psi=math.radians(planned.com_azimuth_deg),
        reference_psi=math.radians(default.com_azimuth_deg),
        arrow_origin=(float(fr.pivot[0]), float(fr.pivot[1]), 0.0),
    )
    title = (
        f"{cm.robot.name} on a floor (MuJoCo, every body pushes, mu {cm.friction:g}): lands "
        f"on {planned.body} at {planned.t_impact:.2f} s, impact point "
        f"({planned.impact_point[0]:.2f}, {planned.impact_point[1]:.2f}) m; green: landing "
        f"direction {planned.com_azimuth_deg:+.1f}°, grey: default fall "
        f"{default.com_azimuth_deg:+.1f}°"
    )
    return animate_frames(
        cm.robot,
        np.array(ts),
        np.array(qs),
        path,
        world=world,
        markers=markers,
        events=[planned.t_impact],
        title=title,
        label="MuJoCo (floor plan)",
    )
