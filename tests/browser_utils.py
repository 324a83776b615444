"""Headless Chromium over the DevTools protocol, for the browser tests.

Chromium (Debian package ``chromium``) is driven on 127.0.0.1 (a random port chosen by
Chromium, read from ``DevToolsActivePort``) with the ``websockets`` client; pages are opened
from ``file://`` URLs with networking disabled. ``_need_chromium`` skips a test when
``/usr/bin/chromium`` is absent and ``CI`` is unset, and fails it in CI.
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

CHROMIUM = "/usr/bin/chromium"

#: How long any browser wait may take before it fails [s]. Every wait is a condition polled until
#: it holds (the page loaded, a frame rendered, the clock moved), so a loaded machine only makes
#: a test slower, never red; the limit only catches a page that never gets there.
WAIT_LIMIT = 300.0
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

    def __init__(self, exe: str, profile: Path, timeout: float = WAIT_LIMIT) -> None:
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
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=timeout) as r:
            targets = json.loads(r.read())
        page = next(t for t in targets if t.get("type") == "page")
        self._stack = contextlib.ExitStack()
        self.ws = self._stack.enter_context(
            connect(page["webSocketDebuggerUrl"], max_size=None, open_timeout=timeout)
        )
        self._id = 0
        self.events: list[dict] = []

    def call(self, method: str, timeout: float = WAIT_LIMIT, **params):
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

    def wait_for(self, expression: str, timeout: float = WAIT_LIMIT):
        """Poll ``expression`` until it is truthy; its value."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = self.js(expression)
            if value:
                return value
            time.sleep(0.05)
        raise TimeoutError(f"page never satisfied {expression!r} within {timeout:g} s")

    def rendered(self) -> None:
        """Wait until the browser has drawn two more animation frames (what was set is shown)."""
        res = self.call(
            "Runtime.evaluate",
            expression="new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))",
            awaitPromise=True,
        )
        if "exceptionDetails" in res:
            raise RuntimeError(f"JS error waiting for a frame: {res['exceptionDetails']}")

    def seek(self, t: float) -> None:
        """Pause-free seek of the animation to ``t`` [s], rendered before returning."""
        self.js(f"viewer.animator.seek({t}); viewer.render(); 0")
        self.rendered()

    def wait_played(self, by: float = 0.1) -> tuple[float, float]:
        """Wait until the playing animation's clock has advanced by ``by`` [s]; (start, end)."""
        t1 = float(self.js("viewer.animator.time"))
        t2 = float(
            self.wait_for(
                f"(viewer.animator.time > {t1} + {by} || viewer.animator.time < {t1}) "
                "&& viewer.animator.time"
            )
        )
        return t1, t2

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
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=30)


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
