"""The exported animation renders and plays in a real headless Chromium.

Chromium (Debian package ``chromium``) is driven over the DevTools protocol on 127.0.0.1 (a
random port chosen by Chromium, read from ``DevToolsActivePort``) with the ``websockets``
client. The page is opened from a ``file://`` URL with networking disabled, so a page that
needed anything from the network would fail to render.

What is checked:
* the page loads and replays all its meshcat commands (``window.impctl.loaded``), and renders
  a non-blank WebGL frame (pixel variance of the 3-D area);
* it plays by itself: the animation clock advances between two moments, and the screenshots
  taken at those moments differ in the 3-D area (the legend overlay and its clock are cropped
  out, so a changing clock alone cannot pass the test);
* the animation data drive the scene: paused and seeked to two times, the frames differ, and
  seeking back to the first time reproduces the first frame.

Skipped when ``/usr/bin/chromium`` is absent and ``CI`` is unset; fails in CI without it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from impctl.hybrid import ZeroTorque
from impctl.robot import load_robot
from impctl.simulate import simulate
from impctl.viz.animation import Ghost, Markers, animate_trajectory
from tests.browser_utils import _need_chromium, changed_fraction, open_page, scene_area


@pytest.fixture(scope="module")
def acrobot_html(tmp_path_factory) -> Path:
    robot = load_robot("acrobot")
    # a large swing: 1 s of free fall from near horizontal (ZeroTorque: Sec. 3.2 free flow)
    main = simulate(robot, ZeroTorque(1), [-0.2, 0.6], [0.0, 0.0], 1.0)
    ghost = simulate(robot, ZeroTorque(1), [-0.6, 0.0], [0.0, 0.0], 1.0)
    out = tmp_path_factory.mktemp("anim") / "acrobot.html"
    return animate_trajectory(
        robot,
        main,
        out,
        ghosts=[Ghost(robot, ghost, label="other start")],
        markers=Markers(desired_psi=0.0),
        title="acrobot free fall",
    )


def test_renders_and_plays(acrobot_html: Path, tmp_path: Path) -> None:
    exe = _need_chromium()
    dt = open_page(exe, acrobot_html, tmp_path / "profile")
    try:
        info = dt.js("({d: impctl.duration, f: impctl.frames, a: viewer.animator.actions.length})")
        assert info["d"] == pytest.approx(1.0, abs=1e-9)
        assert info["f"] == 31
        assert info["a"] > 0  # the animation was loaded into three.js's mixer

        # ---- plays by itself: the clock advances and the picture changes
        dt.wait_for("viewer.animator.playing && viewer.animator.time > 0")
        dt.rendered()
        img1 = dt.screenshot()
        t1, t2 = dt.wait_played(by=0.3)  # the clock moves (a condition: load only slows it)
        dt.rendered()
        img2 = dt.screenshot()
        assert t1 != t2, f"the animation clock did not move ({t1} → {t2})"
        a1, a2 = scene_area(img1), scene_area(img2)
        # not blank: a rendered WebGL frame has a background gradient plus the robots
        assert a1.std() > 10.0 and a2.std() > 10.0
        assert changed_fraction(a1, a2) > 0.002, "two moments of playback look the same"

        # ---- the animation data drive the scene: seek while paused
        dt.js("viewer.animator.pause()")
        frames = []
        for s in (0.1, 0.8, 0.1):
            dt.seek(s)
            frames.append(scene_area(dt.screenshot()))
        assert changed_fraction(frames[0], frames[1]) > 0.002
        assert changed_fraction(frames[0], frames[2]) < 0.0005, "seeking is not reproducible"
    finally:
        dt.close()


def test_packed_page_unpacks_and_renders(tmp_path: Path) -> None:
    """A gzip-packed scene (the form STL-heavy robots get) is unpacked by the browser."""
    exe = _need_chromium()
    robot = load_robot("acrobot")
    traj = simulate(robot, ZeroTorque(1), [-0.2, 0.6], [0.0, 0.0], 1.0)
    html = animate_trajectory(robot, traj, tmp_path / "packed.html", compress=True)
    assert "var commands = [\n\n  ];" in html.read_text(encoding="utf-8")  # nothing unpacked
    dt = open_page(exe, html, tmp_path / "profile")
    try:
        assert dt.js("window.impctl.error === undefined")
        assert dt.js("viewer.animator.actions.length") > 0
        dt.js("viewer.animator.pause()")
        shots = []
        for s in (0.0, 0.9):
            dt.seek(s)
            shots.append(scene_area(dt.screenshot()))
        assert shots[0].std() > 10.0
        assert changed_fraction(shots[0], shots[1]) > 0.002
    finally:
        dt.close()
