"""A walking animation of the five-dof biped renders and plays in headless Chromium.

The page is the one ``impctl run biped5_gait_one_step --animate`` writes (four designed steps
of the Eq. 7.45 gait chained with leg interchange, the stance foot advancing each step).
Uses the DevTools driver of ``tests/test_browser.py``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from impctl.cli import main
from tests.browser_utils import _need_chromium, changed_fraction, open_page, scene_area

pytestmark = pytest.mark.browser


def test_walking_animation_renders_and_plays(tmp_path: Path) -> None:
    exe = _need_chromium()
    html = tmp_path / "walk.html"
    assert main(["run", "biped5_gait_one_step", "--animate", str(html)]) == 0
    assert 100_000 < html.stat().st_size < 3_000_000
    dt = open_page(exe, html, tmp_path / "profile")
    try:
        dur = dt.js("impctl.duration")
        assert 4.0 < dur < 4.5  # four steps of 1.053 s (Sec. 7.4.4 gait at 100 deg/s)
        dt.js("viewer.animator.pause()")
        frames = []
        for s in (0.05, 0.55 * dur, 0.95 * dur):
            dt.seek(s)
            frames.append(scene_area(dt.screenshot()))
        assert all(f.std() > 10.0 for f in frames)  # not blank
        # the biped walks: first step, mid-walk and last step look different
        assert changed_fraction(frames[0], frames[1]) > 0.002
        assert changed_fraction(frames[1], frames[2]) > 0.002
        dt.js("viewer.animator.play(); 0")
        dt.wait_for("viewer.animator.playing")
        dt.wait_played()  # it plays: the clock moves
    finally:
        dt.close()
