"""Regenerate ``viz/gait/``: walking animations and figures of the five-dof biped (Ch. 7).

One command::

    PYTHONPATH=src python viz/gait/make.py [--out viz/gait] [--only NAME ...]

For each scenario below it runs the scenario, writes ``OUT/<name>.html`` through the runner's
animate callable (self-contained meshcat page) and ``OUT/<name>.png`` through its plot callable,
and prints the scenario's checks:

* ``biped5_gait_one_step`` — four designed steps of the Eq. (7.45) gait, chained with leg
  interchange, the stance foot advancing each step (no impact: Eq. 7.4);
* ``biped5_gait_two_step`` and ``biped5_dissimilar_gait_two_step`` — two cycles (four steps) of
  the two-step gaits (Eqs. 7.55–7.58);
* ``biped5_walking_closed_loop`` — ten steps in closed loop (virtual-constraint controller,
  plastic impacts, beyond the seed; the figure also shows the 1 % mass-error walks);
* ``swb_walking_closed_loop`` — the Synthetic-Wheel Biped, ten steps in closed loop on its
  gait (7.26)–(7.27), rolling impacts.

Each page must stay below 3 MB.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "src"))

SCENARIOS = [
    "biped5_gait_one_step",
    "biped5_gait_two_step",
    "biped5_dissimilar_gait_two_step",
    "biped5_walking_closed_loop",
    "swb_walking_closed_loop",
]
MAX_HTML_BYTES = 3_000_000


def make(name: str, out: Path) -> list[str]:
    """Run scenario ``name``, write its page and figure; return report lines."""
    from impctl.runners.scenario import load_scenario, run_scenario

    t0 = time.perf_counter()
    sc = load_scenario(name)
    result, checks = run_scenario(sc)
    html, png = out / f"{name}.html", out / f"{name}.png"
    if result.animate is None or result.plot is None:
        raise SystemExit(f"{name}: the runner returned no animate or plot callable")
    result.animate(html)
    result.plot(png)
    size = html.stat().st_size
    if size > MAX_HTML_BYTES:
        raise SystemExit(f"{html} is {size} bytes, more than {MAX_HTML_BYTES}")
    lines = [
        f"{name}: {html.name} ({size / 1e6:.2f} MB), {png.name}, {time.perf_counter() - t0:.1f} s"
    ]
    for c in checks:
        lines.append(
            f"  {'ok ' if c.passed else 'FAIL'} {c.metric}: seed {c.seed}, "
            f"impctl {c.value} ({c.rule})"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "viz" / "gait")
    ap.add_argument("--only", nargs="*", choices=SCENARIOS, default=None)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.only or SCENARIOS:
        print("\n".join(make(name, args.out)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
