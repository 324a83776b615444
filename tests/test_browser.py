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

import base64
import contextlib
import io
import json
import os
import subprocess
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from impctl.hybrid import ZeroTorque
from impctl.robot import load_robot
from impctl.simulate import simulate
from impctl.viz.animation import Ghost, Markers, animate_trajectory

CHROMIUM = "/usr/bin/chromium"
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    # WebGL through SwiftShader: Chromium no longer falls back to it silently.
    "--enable-unsafe-swiftshader",
    "--window-size=800,600",
    "--remote-debugging-address=127.0.0.1",
    "--remote-debugging-port=0",
]

pytestmark = pytest.mark.browser


def _need_chromium() -> str:
    if os.path.exists(CHROMIUM) and os.access(CHROMIUM, os.X_OK):
        return CHROMIUM
    if os.environ.get("CI"):
        pytest.fail(f"CI is set but {CHROMIUM} is missing: .ci/run must apt-get install chromium")
    pytest.skip(f"{CHROMIUM} not installed (Debian package 'chromium')")


class DevTools:
    """A minimal synchronous DevTools-protocol client for one page target."""

    def __init__(self, exe: str, profile: Path, timeout: float = 30.0) -> None:
        from websockets.sync.client import connect

        self.proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={profile}", "about:blank"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + timeout
        while not port_file.exists() or not port_file.read_text().strip():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.close()
                raise RuntimeError("chromium did not start its DevTools endpoint")
            time.sleep(0.05)
        port = int(port_file.read_text().split()[0])
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
            targets = json.loads(r.read())
        page = next(t for t in targets if t.get("type") == "page")
        self._stack = contextlib.ExitStack()
        self.ws = self._stack.enter_context(
            connect(page["webSocketDebuggerUrl"], max_size=None, open_timeout=10)
        )
        self._id = 0
        self.events: list[dict] = []

    def call(self, method: str, timeout: float = 30.0, **params):
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        deadline = time.monotonic() + timeout
        while True:
            msg = json.loads(self.ws.recv(timeout=max(0.1, deadline - time.monotonic())))
            if msg.get("id") == self._id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self.events.append(msg)

    def js(self, expression: str):
        res = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in res:
            raise RuntimeError(f"JS error in {expression!r}: {res['exceptionDetails']}")
        return res["result"].get("value")

    def wait_for(self, expression: str, timeout: float = 20.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = self.js(expression)
            if value:
                return value
            time.sleep(0.05)
        raise TimeoutError(f"page never satisfied {expression!r}")

    def screenshot(self) -> np.ndarray:
        from PIL import Image

        data = self.call("Page.captureScreenshot", format="png")["data"]
        img = Image.open(io.BytesIO(base64.b64decode(data))).convert("RGB")
        return np.asarray(img, dtype=float)

    def close(self) -> None:
        stack = getattr(self, "_stack", None)
        if stack is not None:
            stack.close()
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=10)


def open_page(exe: str, html: Path, profile: Path, enable: tuple[str, ...] = ()) -> DevTools:
    """Start Chromium, open ``html`` and wait until its scene is loaded.

    ``enable`` names more DevTools domains to enable first (e.g. ``"Runtime"``, ``"Log"``, whose
    events then collect in ``dt.events``).
    """
    dt = DevTools(exe, profile)
    try:
        for domain in enable:
            dt.call(f"{domain}.enable")
        dt.call("Page.enable")
        dt.call("Page.navigate", url=html.resolve().as_uri())
        dt.wait_for("window.impctl !== undefined && window.impctl.loaded === true")
    except BaseException:
        dt.close()
        raise
    return dt


def scene_area(img: np.ndarray) -> np.ndarray:
    """The 3-D view without the legend overlay (bottom-left) and meshcat's control bar (top)."""
    h, w, _ = img.shape
    return img[int(0.05 * h) : int(0.72 * h), :]


def changed_fraction(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean(np.abs(a - b).max(axis=2) > 24))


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
    t_start = time.monotonic()
    dt = open_page(exe, acrobot_html, tmp_path / "profile")
    try:
        info = dt.js("({d: impctl.duration, f: impctl.frames, a: viewer.animator.actions.length})")
        assert info["d"] == pytest.approx(1.0, abs=1e-9)
        assert info["f"] == 31
        assert info["a"] > 0  # the animation was loaded into three.js's mixer

        # ---- plays by itself: the clock advances and the picture changes
        dt.wait_for("viewer.animator.playing && viewer.animator.time > 0")
        time.sleep(0.3)
        t1 = dt.js("viewer.animator.time")
        img1 = dt.screenshot()
        time.sleep(0.45)
        t2 = dt.js("viewer.animator.time")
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
            dt.js(f"viewer.animator.seek({s}); viewer.render(); 0")
            time.sleep(0.15)
            frames.append(scene_area(dt.screenshot()))
        assert changed_fraction(frames[0], frames[1]) > 0.002
        assert changed_fraction(frames[0], frames[2]) < 0.0005, "seeking is not reproducible"
    finally:
        dt.close()
    assert time.monotonic() - t_start < 60.0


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
            dt.js(f"viewer.animator.seek({s}); viewer.render(); 0")
            time.sleep(0.15)
            shots.append(scene_area(dt.screenshot()))
        assert shots[0].std() > 10.0
        assert changed_fraction(shots[0], shots[1]) > 0.002
    finally:
        dt.close()
