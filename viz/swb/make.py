"""Regenerate ``viz/swb/``: the Chapter 6 push-recovery animations and figures.

One command::

    PYTHONPATH=src python viz/swb/make.py [--out viz/swb]

For ``swb_push_recovery_1`` (Eqs. 6.32–6.33, Fig. 6.3) and ``swb_push_recovery_2``
(Eqs. 6.34–6.35, Fig. 6.4) it runs the scenario and calls its callables: ``OUT/<name>.html``
(``RunResult.animate``, :func:`impctl.runners.swb_animation.animate_push_recovery`: the biped
rolling along the ground, inner/outer legs coloured so the leg interchanges show, red flashes at
the disturbances and braking impulses) and ``OUT/<name>.png`` (``RunResult.plot``, angles,
velocities, torques and impulses like Figs. 6.3/6.4). Each page must stay below 3 MB.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "src"))

SCENARIOS = ("swb_push_recovery_1", "swb_push_recovery_2")
MAX_HTML_BYTES = 3_000_000


def main(argv: list[str] | None = None) -> int:
    """Run both scenarios, write their pages and figures; 1 if a page is too large."""
    from impctl.runners.scenario import load_scenario, run_scenario

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "viz" / "swb")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    failed = 0
    for name in SCENARIOS:
        t0 = time.perf_counter()
        result, checks = run_scenario(load_scenario(name))
        if result.animate is None or result.plot is None:
            print(f"{name}: the runner gives no animate/plot callable", file=sys.stderr)
            return 1
        html, png = args.out / f"{name}.html", args.out / f"{name}.png"
        result.animate(html)
        result.plot(png)
        size = html.stat().st_size
        ok = sum(c.passed for c in checks)
        kb = png.stat().st_size / 1e3
        print(
            f"{name}: {html.name} {size / 1e6:.2f} MB, {png.name} {kb:.0f} kB, "
            f"checks {ok}/{len(checks)} passed, {time.perf_counter() - t0:.1f} s"
        )
        if size >= MAX_HTML_BYTES:
            print(f"{name}: {html} is {size} bytes, over {MAX_HTML_BYTES}", file=sys.stderr)
            failed += 1
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
