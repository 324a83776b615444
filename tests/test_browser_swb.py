"""The Synthetic-Wheel Biped push-recovery animations (Ch. 6) render and play in headless Chromium.

Uses the DevTools driver of ``tests/test_browser.py``. ``swb_push_recovery_1`` is exported the
way ``impctl run swb_push_recovery_1 --animate OUT`` does; ``swb_push_recovery_2`` through
:func:`impctl.runners.swb_animation.animate_push_recovery`. In the browser, paused and seeked:

* the page is not blank and two moments differ; playing advances the clock;
* the biped rolls along the ground: the drawn hip (origin of the visible ``stance_leg`` link)
  moves by the same amounts as ``PushRecoveryRun.hip_positions()`` (x = −R θ carried across the
  leg interchanges), and it stays at hip height R;
* the legs interchange visibly: one robot group is visible at a time, and the stance leg is drawn
  in the inner leg's colour before the first interchange and in the outer leg's after it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from impctl.cli import main
from impctl.runners.scenario import load_scenario
from impctl.runners.swb_animation import LEG_COLORS, display_robot, stance_segments
from impctl.swb.push_recovery import simulate_push_recovery
from tests.browser_utils import _need_chromium, changed_fraction, open_page, scene_area

R_HIP = 0.635  # Table 6.1: foot radius = leg length = hip height

_VISIBLE_HIP = """(() => {
  const robot = viewer.scene_tree.find(['meshcat', 'robot']);
  const out = [];
  for (const [name, node] of Object.entries(robot.children)) {
    if (!node.object.visible) continue;
    const leg = node.children['stance_leg'];
    leg.object.updateWorldMatrix(true, false);
    const e = leg.object.matrixWorld.elements;
    const mesh = leg.children['visual0'].object.children[0];
    out.push([name, e[12], e[13], e[14], mesh.material.color.getHexString()]);
  }
  return out;
})()"""


def _hex(rgba: tuple[float, ...]) -> str:
    return "".join(f"{int(round(255 * c)):02x}" for c in rgba[:3])


def _check_page(html: Path, run, profile: Path, moments: tuple[float, float]) -> None:
    exe = _need_chromium()
    tr = run.traj
    x_hip = run.hip_positions()
    segs = stance_segments(list(tr.robot))
    assert len(segs) >= 3, "the run should interchange legs at least twice"
    t_first_switch = float(tr.t[segs[1][0]])
    probe = [0.5 * t_first_switch, t_first_switch + 0.07, *moments]  # 2 frames after
    dt = open_page(exe, html, profile)
    try:
        assert dt.js("window.impctl.error === undefined")
        assert dt.js("impctl.duration") == pytest.approx(float(tr.t[-1] - tr.t[0]), abs=1e-9)
        assert dt.js("viewer.animator.actions.length") > 0
        dt.js("viewer.animator.pause()")
        drawn, shots = [], []
        for s in probe:
            dt.seek(s)
            vis = dt.js(_VISIBLE_HIP)
            assert len(vis) == 1, f"exactly one robot group must be visible at t = {s}: {vis}"
            drawn.append(vis[0])
            shots.append(scene_area(dt.screenshot()))
        # ---- renders and the two moments differ
        a, b = shots[2], shots[3]
        assert a.std() > 10.0 and b.std() > 10.0, "blank page"
        assert changed_fraction(a, b) > 0.002, "two moments of the recovery look the same"
        # ---- rolling contact: drawn hip displacements = hip_positions() displacements.
        # meshcat's world is z-up inside a y-up three.js scene: world x stays x, world z is y.
        x_ref = np.interp(probe, tr.t - tr.t[0], x_hip)
        xs = np.array([d[1] for d in drawn])
        assert np.allclose(xs - xs[0], x_ref - x_ref[0], atol=5e-3), (xs, x_ref)
        heights = np.array([d[2] for d in drawn])
        assert np.ptp(heights) < 1e-6  # the hip stays at height R above the ground
        assert np.max(np.abs(x_ref - x_ref[0])) > 0.2, "the biped should travel along the ground"
        # ---- leg interchange: another robot group, stance leg now the other leg (the scenarios
        # start with the outer leg in stance, robot swb_ch6_swapped)
        start_outer = tr.robot[0] == "swb_ch6_swapped"
        first, second = ("outer", "inner") if start_outer else ("inner", "outer")
        assert drawn[0][0] != drawn[1][0]
        assert drawn[0][4] == _hex(LEG_COLORS[first])
        assert drawn[1][4] == _hex(LEG_COLORS[second])
        # ---- it plays by itself
        dt.js("viewer.animator.play(); 0")
        dt.wait_for("viewer.animator.playing")
        dt.wait_played()  # it plays: the clock moves
    finally:
        dt.close()


@pytest.mark.browser
def test_push_recovery_1_cli_animation(tmp_path: Path) -> None:
    """``impctl run swb_push_recovery_1 --animate`` writes a page that renders and plays."""
    html = tmp_path / "swb1.html"
    assert main(["run", "swb_push_recovery_1", "--animate", str(html)]) == 0
    assert 100_000 < html.stat().st_size < 3_000_000
    run = simulate_push_recovery(load_scenario("swb_push_recovery_1").params)
    _check_page(html, run, tmp_path / "profile", (1.0, 5.0))


@pytest.mark.slow
@pytest.mark.browser
def test_push_recovery_2_animation(tmp_path: Path) -> None:
    """The five-push recovery (Eqs. 6.34–6.35) walks several metres; the page stays < 3 MB."""
    from impctl.runners.swb_animation import animate_push_recovery

    run = simulate_push_recovery(load_scenario("swb_push_recovery_2").params)
    html = animate_push_recovery(run, tmp_path / "swb2.html", title="SWB push recovery 2")
    assert html.stat().st_size < 3_000_000
    _check_page(html, run, tmp_path / "profile", (3.0, 10.0))


def test_display_copies_keep_the_hip_continuous() -> None:
    """The shifted display robot of every stance phase puts its contact point at the hip
    abscissa of ``hip_positions()``, on the ground, at every sample (no jump at interchanges)."""
    run = simulate_push_recovery(load_scenario("swb_push_recovery_1").params)
    tr = run.traj
    qs, _ = run.seed_arrays()
    x_hip = run.hip_positions()
    for k, (i0, i1) in enumerate(stance_segments(list(tr.robot))):
        base = run.robots[tr.robot[i0]]
        offset = float(x_hip[i0] + R_HIP * qs[i0, 0])
        shown = display_robot(base, offset, f"seg{k}")
        for i in (i0, (i0 + i1) // 2, i1 - 1):
            p = shown.contact_point(tr.q[i])
            assert p[0] == pytest.approx(x_hip[i], abs=1e-9)
            assert p[2] == pytest.approx(0.0, abs=1e-12)
        # masses and dynamics untouched: only the drawing is shifted
        assert np.allclose(shown.mass_matrix(tr.q[i0]), base.mass_matrix(tr.q[i0]))
