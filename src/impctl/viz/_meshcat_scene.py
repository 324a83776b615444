"""A meshcat scene built without a server and exported as one self-contained HTML file.

meshcat's own static export (``Visualizer.static_html()``) asks its ZMQ/websocket server for the
scene tree and inlines the viewer's ``main.min.js`` plus one msgpack blob per drawing command.
This module produces the same page directly: the commands are lowered with meshcat's own classes
(:mod:`meshcat.geometry`, :mod:`meshcat.commands`, :mod:`meshcat.animation`), packed with
msgpack, base64-encoded, and replayed in order by ``viewer.handle_command_bytearray`` when the
page loads. No server is started, no port is opened, and the page loads nothing from the
network: the viewer's JavaScript is inlined from the installed meshcat package.
"""

from __future__ import annotations

import base64
import gzip
import html
import json
import os
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import umsgpack
from numpy.typing import NDArray

from impctl._io import put_in_place

with warnings.catch_warnings():
    # meshcat's package __init__ imports its ZMQ server module, which imports a deprecated
    # pyzmq event loop; nothing of it is used here (no server is started).
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat.animation as mc_anim
    import meshcat.commands as mc_cmd
    import meshcat.geometry as mc_geom
    from meshcat.path import Path as McPath

__all__ = ["Scene", "write_atomic", "viewer_js_path", "to_local_camera"]

FloatArray = NDArray[np.float64]

#: Above this many bytes of commands the page carries them gzip-compressed (decompressed by the
#: browser's DecompressionStream), about 2.3 times smaller for STL-heavy scenes.
COMPRESS_ABOVE = 1_000_000

#: Repetitions of a looping animation (three.js LoopRepeat counts; effectively endless).
LOOP_FOREVER = 2**31 - 1


def viewer_js_path() -> Path:
    """The meshcat viewer bundle shipped inside the installed meshcat package."""
    return Path(mc_geom.__file__).resolve().parent / "viewer" / "dist" / "main.min.js"


def _path(p: str) -> McPath:
    return McPath(tuple(e for e in p.split("/") if e))


def to_local_camera(p: Sequence[float] | NDArray[np.float64]) -> list[float]:
    """World (z up) point → the frame of meshcat's ``/Cameras/default/rotated`` (y up).

    The viewer rotates that group by +90° about x, so local (x, y, z) is world (x, −z, y).
    """
    return [float(p[0]), float(p[2]), float(-p[1])]


def write_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same folder and os.replace."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        put_in_place(Path(tmp), path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


class Scene:
    """An ordered list of meshcat drawing commands plus one animation.

    Paths are meshcat scene paths such as ``"/meshcat/robot/link1"``. Animation keyframes are
    given in frame numbers at the scene's ``fps``.
    """

    def __init__(self, fps: float) -> None:
        self.fps = float(fps)
        self._blobs: list[bytes] = []
        self._anim = mc_anim.Animation(default_framerate=self.fps)
        self.n_tracks = 0
        #: Mesh files embedded in the page, as (URI as the URDF wrote it, size in bytes).
        self.embedded: dict[str, int] = {}
        #: Meshes the URDF named that were not embedded, as (URI, reason).
        self.refused: dict[str, str] = {}

    # ---------------------------------------------------------------- commands
    def _send(self, command: Any) -> None:
        self._blobs.append(umsgpack.packb(command.lower()))

    def set_object(self, path: str, geometry: Any, material: Any) -> None:
        """Put a geometry with a material at ``path`` (meshcat stores it at ``path/<object>``)."""
        self._send(mc_cmd.SetObject(geometry, material, _path(path)))

    def set_transform(self, path: str, matrix: FloatArray) -> None:
        """Set the 4×4 homogeneous transform of the group at ``path``."""
        self._send(mc_cmd.SetTransform(np.asarray(matrix, dtype=float), _path(path)))

    def set_property(self, path: str, key: str, value: Any) -> None:
        """Set a three.js property (``visible``, ``position``...) of the object at ``path``."""
        self._send(mc_cmd.SetProperty(key, value, _path(path)))

    def track(
        self,
        path: str,
        prop: str,
        jstype: str,
        frames: Sequence[float] | NDArray[np.float64],
        values: Sequence[Any],
    ) -> None:
        """Add an animation track of the object at ``path``.

        ``prop``/``jstype`` are ``position``/``vector3``, ``quaternion``/``quaternion``,
        ``scale``/``vector3`` or ``visible``/``boolean``; ``frames`` strictly increasing.
        """
        p = _path(path)
        clip = self._anim.clips.get(p)
        if clip is None:
            clip = mc_anim.AnimationClip(fps=self.fps)
            self._anim.clips[p] = clip
        clip.tracks[prop] = mc_anim.AnimationTrack(
            prop, jstype, [float(f) for f in frames], list(values)
        )
        self.n_tracks += 1

    # ---------------------------------------------------------------- export
    def blobs(self, *, autoplay: bool = True, loop: bool = True) -> list[bytes]:
        """The msgpack-encoded commands, the animation (if any) last."""
        out = list(self._blobs)
        if self._anim.clips:
            cmd = mc_cmd.SetAnimation(
                self._anim, play=autoplay, repetitions=LOOP_FOREVER if loop else 1
            )
            out.append(umsgpack.packb(cmd.lower()))
        return out

    def to_html(
        self,
        *,
        title: str,
        legend: Sequence[tuple[str, str]] = (),
        duration: float = 0.0,
        n_frames: int = 1,
        t0: float = 0.0,
        autoplay: bool = True,
        loop: bool = True,
        compress: bool | None = None,
    ) -> str:
        """One self-contained HTML page: the viewer bundle, the commands, a legend overlay.

        Args:
            title: Page title and overlay heading.
            legend: (CSS colour, label) rows of the overlay.
            duration: Animation length [s] (0 for a still scene).
            n_frames: Number of animation frames.
            t0: Time [s] of the first frame, shown in the overlay's clock.
            autoplay: Start playing on load.
            loop: Repeat the animation endlessly (otherwise it plays once).
            compress: Carry the commands as one gzip stream (length-prefixed msgpack blobs);
                ``None`` compresses when they exceed :data:`COMPRESS_ABOVE` bytes.
        """
        js = viewer_js_path().read_text(encoding="utf-8")
        blobs = self.blobs(autoplay=autoplay, loop=loop)
        if compress is None:
            compress = sum(len(b) for b in blobs) > COMPRESS_ABOVE
        if compress:
            stream = b"".join(len(b).to_bytes(4, "little") + b for b in blobs)
            packed = base64.b64encode(gzip.compress(stream, compresslevel=6, mtime=0)).decode()
            cmds = ""
        else:
            packed = ""
            cmds = ",\n".join(json.dumps(base64.b64encode(b).decode("ascii")) for b in blobs)
        rows = "".join(
            f'<div><span class="sw" style="background:{html.escape(c)}"></span>'
            f"{html.escape(label)}</div>"
            for c, label in legend
        )
        info = json.dumps(
            {
                "duration": duration,
                "fps": self.fps,
                "frames": n_frames,
                "t0": t0,
                "embedded": sorted(self.embedded),
                "refused": sorted(self.refused),
            }
        )
        files = "".join(
            f"<li>{html.escape(uri)} ({size} bytes)</li>"
            for uri, size in sorted(self.embedded.items())
        ) + "".join(
            f"<li>not embedded: {html.escape(uri)} ({html.escape(why)})</li>"
            for uri, why in sorted(self.refused.items())
        )
        return _TEMPLATE.format(
            files=(
                f'<details id="impctl-files"><summary>{len(self.embedded)} mesh files embedded'
                f"{f', {len(self.refused)} refused' if self.refused else ''}</summary>"
                f"<ul>{files}</ul></details>"
                if files
                else ""
            ),
            title=html.escape(title),
            viewer_js=js,
            commands=cmds,
            packed=json.dumps(packed),
            legend=rows,
            info=info,
        )


_TEMPLATE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#impctl-overlay {{ position: absolute; left: 10px; bottom: 10px; padding: 6px 10px;
  font: 13px/1.45 sans-serif; color: #fff; background: rgba(0, 0, 0, 0.45);
  border-radius: 4px; pointer-events: none; }}
#impctl-overlay .title {{ font-weight: bold; }}
#impctl-files {{ position: absolute; right: 10px; bottom: 10px; max-height: 40vh; overflow: auto;
  font: 11px/1.3 sans-serif; color: #fff; background: rgba(0, 0, 0, 0.45); padding: 4px 8px;
  border-radius: 4px; }}
#impctl-overlay .sw {{ display: inline-block; width: 10px; height: 10px; margin-right: 6px;
  border-radius: 2px; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="impctl-overlay"><div class="title">{title}</div>{legend}<div id="impctl-clock"></div></div>
{files}
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
window.impctl = {info};
window.impctl.viewer = viewer;
(function () {{
  function bytes(b64) {{
    var bin = atob(b64);
    var out = new Uint8Array(bin.length);
    for (var k = 0; k < bin.length; k++) out[k] = bin.charCodeAt(k);
    return out;
  }}
  function finish() {{
    window.impctl.loaded = true;
    var clock = document.getElementById("impctl-clock");
    function tick() {{
      if (window.impctl.duration > 0) {{
        var t = window.impctl.t0 + viewer.animator.time;
        clock.textContent = "t = " + t.toFixed(2) + " s";
      }}
      requestAnimationFrame(tick);
    }}
    tick();
  }}
  var commands = [
{commands}
  ];
  var packed = {packed};
  if (packed.length === 0) {{
    for (var i = 0; i < commands.length; i++) viewer.handle_command_bytearray(bytes(commands[i]));
    finish();
    return;
  }}
  // gzip stream of length-prefixed (uint32, little endian) msgpack commands
  var gz = new Blob([bytes(packed)]).stream().pipeThrough(new DecompressionStream("gzip"));
  new Response(gz).arrayBuffer().then(function (buffer) {{
    var all = new Uint8Array(buffer);
    var view = new DataView(buffer);
    for (var off = 0; off < all.length; ) {{
      var n = view.getUint32(off, true);
      viewer.handle_command_bytearray(all.slice(off + 4, off + 4 + n));
      off += 4 + n;
    }}
    finish();
  }}).catch(function (err) {{
    window.impctl.error = String(err);
    document.getElementById("impctl-clock").textContent = "cannot unpack the scene: " + err;
  }});
}})();
</script>
</body>
</html>
"""
