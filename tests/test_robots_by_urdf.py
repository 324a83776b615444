"""A new user's path from a downloaded humanoid URDF to a browser animation, on five robots.

For Talos, G1, Romeo, iCub and Bolt from example-robot-data: ``impctl robot init`` → ``impctl
inspect`` → ``impctl safe-fall run --change 5`` with and without ``--within-limits`` (exit 0 with
a plan, or exit 2 with the reachable range or the joint that makes it empty, naming the CLI flags)
→ the animation opened in headless Chromium, which must raise no page error, log no console
error, unpack its scene and contain non-empty meshes.
"""

from __future__ import annotations

import json
import math
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from impctl._paths import example_robot_data_dir
from impctl.cli import main
from tests.browser_utils import _need_chromium, open_page, scene_area

pytestmark = [
    pytest.mark.skipif(example_robot_data_dir() is None, reason="needs example-robot-data"),
    pytest.mark.filterwarnings("ignore::impctl.errors.RobotModelWarning"),
]

#: (example-robot-data name, stance link)
ROBOTS = [
    ("talos_reduced", "left_sole_link"),
    ("g1_29dof_rev_1_0", "left_ankle_roll_link"),
    ("romeo", "l_sole"),
    ("icub_reduced", "l_sole"),
    ("bolt", "FL_LOWER_LEG"),
]

#: JavaScript: every mesh of the scene with its vertex count.
_MESHES = """(function () {
  var n = 0, empty = 0;
  viewer.scene.traverse(function (o) {
    if (o.isMesh) {
      var pos = o.geometry && o.geometry.attributes && o.geometry.attributes.position;
      if (pos && pos.count > 0) n++; else empty++;
    }
  });
  return {n: n, empty: empty};
})()"""


def page_errors(dt) -> list[str]:
    """Uncaught exceptions and console errors the page produced so far."""
    out = []
    for ev in dt.events:
        m, p = ev.get("method"), ev.get("params", {})
        if m == "Runtime.exceptionThrown":
            out.append(json.dumps(p.get("exceptionDetails", {}))[:300])
        elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            out.append(" ".join(str(a.get("value", a.get("description", ""))) for a in p["args"]))
        elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            out.append(str(p["entry"].get("text")))
    return out


def check_page(exe: str, html: Path, profile: Path) -> dict:
    """Open ``html``; fail on page errors or an empty scene; return the mesh counts."""
    dt = open_page(exe, html, profile, enable=("Runtime", "Log"))
    try:
        time.sleep(0.3)
        dt.js("1")  # drain pending events
        assert dt.js("window.impctl.error === undefined"), dt.js("window.impctl.error")
        meshes = dt.js(_MESHES)
        assert meshes["n"] > 0, f"{html.name}: empty scene"
        assert meshes["empty"] == 0, f"{html.name}: {meshes['empty']} meshes without vertices"
        img = scene_area(dt.screenshot())
        assert img.std() > 10.0, f"{html.name}: blank frame"
        errors = page_errors(dt)
        assert not errors, f"{html.name}: page errors {errors}"
        return meshes
    finally:
        dt.close()


@pytest.mark.slow
@pytest.mark.browser
@pytest.mark.parametrize(("name", "stance"), ROBOTS, ids=[r[0] for r in ROBOTS])
def test_robot_init_to_browser_animation(name, stance, tmp_path, capsys) -> None:
    exe = _need_chromium()
    out = tmp_path / "robot"
    assert main(["robot", "init", name, "--stance", stance, "--out", str(out)]) == 0
    urdf = out / f"{name}.urdf"
    assert urdf.is_file() and urdf.with_suffix(".toml").is_file()
    capsys.readouterr()
    assert main(["inspect", str(urdf), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["passive"] == ["alpha", "beta", "gamma"]
    # the impulses reach the passive coordinates (Eq. 5.12); at the zero pose beta = 0, where
    # the z-x-z angles alpha and gamma share an axis, so rank 2 is the most there is
    assert info["M2_rank"] == 2
    assert info["total_mass"] > 1.0
    # in the zero pose the robot stands on its contact point, at the world origin
    assert math.hypot(*info["contact_point"]) < 1e-9

    html = tmp_path / f"{name}.html"
    metrics = tmp_path / f"{name}.json"
    argv = ["safe-fall", "run", str(urdf), "--change", "5", "--samples", "16x4"]
    assert main([*argv, "--animate", str(html), "--json", str(metrics)]) == 0
    m = json.loads(metrics.read_text())
    assert abs(m["change_deg"] - 5.0) < 0.5, m["change_deg"]
    capsys.readouterr()
    rc = main([*argv, "--within-limits"])
    err = capsys.readouterr().err
    if rc != 0:  # no plan within the limits: a reachable range (or the joint) and the flags
        assert rc == 2
        assert err.count("\n") == err.count("impctl: ")  # one line per message
        assert "--torque-factor" in err or "--active" in err, err
        assert "range" in err or "faster than twice" in err, err
    meshes = check_page(exe, html, tmp_path / "profile")
    assert meshes["n"] >= 5
    # every mesh of these URDFs lies in its package and parses: all embedded, none refused
    page = html.read_text(encoding="utf-8")
    root = ET.fromstring(urdf.read_text(encoding="utf-8"))
    n_meshes = len({m.get("filename") for m in root.iterfind(".//visual/geometry/mesh")})
    assert f"{n_meshes} mesh files embedded</summary>" in page
