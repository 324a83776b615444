"""Colours and materials of the animations' drawing elements (Tableau 10)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from impctl.viz._meshcat_scene import mc_geom

#: Colours (Tableau 10) of the drawing elements.
GHOST_COLOR = 0xB07AA1  # purple
IMPULSE_COLOR = 0xE15759  # red
LEAN_COLOR = 0xEDC948  # yellow
DESIRED_COLOR = 0x59A14F  # green
REFERENCE_COLOR = 0xBAB0AC  # grey
GROUND_COLOR = 0x8C8C8C


def rgb_int(rgba: Sequence[float]) -> int:
    r, g, b = (int(round(255 * min(max(c, 0.0), 1.0))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def css(color: int, opacity: float = 1.0) -> str:
    return f"rgba({color >> 16 & 255}, {color >> 8 & 255}, {color & 255}, {opacity:.2f})"


def material(color: int, opacity: float) -> Any:
    return mc_geom.MeshPhongMaterial(
        color=color, opacity=opacity, transparent=opacity < 1.0, reflectivity=0.5
    )
