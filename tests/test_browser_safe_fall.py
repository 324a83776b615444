"""The safe-fall animation of the README's first command renders and plays in headless Chromium.

Uses the DevTools driver of ``tests/test_browser.py``; the page is the one
``impctl safe-fall run humanoid7 --change 20 --animate`` writes (default fall as a ghost,
impulse flashes, lean line, ground, direction arrows).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from impctl.cli import main
from tests.browser_utils import _need_chromium, changed_fraction, open_page, scene_area

pytestmark = pytest.mark.browser


def test_safe_fall_animation_renders_and_plays(tmp_path: Path) -> None:
    exe = _need_chromium()
    html = tmp_path / "fall.html"
    assert (
        main(
            [
                "safe-fall",
                "run",
                "humanoid7",
                "--change",
                "20",
                "--samples",
                "16x4",
                "--animate",
                str(html),
            ]
        )
        == 0
    )
    assert html.stat().st_size > 100_000
    dt = open_page(exe, html, tmp_path / "profile")
    try:
        dur = dt.js("impctl.duration")
        assert 0.5 < dur < 2.0  # the fall to the floor lasts 0.85 s
        dt.js("viewer.animator.pause()")
        frames = []
        for s in (0.05, 0.8 * dur):
            dt.seek(s)
            frames.append(scene_area(dt.screenshot()))
        assert frames[0].std() > 10.0 and frames[1].std() > 10.0  # not blank
        assert changed_fraction(frames[0], frames[1]) > 0.002  # standing vs. falling
        dt.js("viewer.animator.play(); 0")
        dt.wait_for("viewer.animator.playing")
        dt.wait_played()  # it plays: the clock moves
    finally:
        dt.close()
