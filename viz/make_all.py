"""Regenerate every gallery of ``viz/`` with one command.

The galleries (browser animations and figures) are build outputs: they are not kept in git.
This script runs each generator into ``OUT`` (default: ``viz/``, the layout the reports link to)::

    python viz/make_all.py [--out viz] [--quick] [--skip NAME ...]

* ``reproduce``  — ``impctl reproduce --all --out OUT/reproduce`` (report.md/json, one PNG each);
* ``safe_fall``  — the README's main job: ``OUT/safe_fall_humanoid7.{html,png,json}``;
* ``gallery``    — Chapters 2–4 (``viz/make_gallery.py``);
* ``swb``        — Chapter 6 push recovery (``viz/swb/make.py``);
* ``gait``       — Chapter 7 walking (``viz/gait/make.py``);
* ``erd``        — Talos and G1 within limits (``bench/report_erd.py``; skipped with ``--quick``).

Each step runs in its own process; a failing step is reported and the others still run; the
exit status is 1 when any step failed.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _steps(out: Path) -> dict[str, list[str]]:
    py = sys.executable
    cli = [py, "-m", "impctl"]
    return {
        "reproduce": [*cli, "reproduce", "--all", "--out", str(out / "reproduce")],
        "safe_fall": [
            *cli, "safe-fall", "run", "humanoid7", "--change", "20",
            "--animate", str(out / "safe_fall_humanoid7.html"),
            "--plot", str(out / "safe_fall_humanoid7.png"),
            "--json", str(out / "safe_fall_humanoid7.json"),
        ],
        "gallery": [py, str(ROOT / "viz" / "make_gallery.py"), "--out", str(out / "gallery")],
        "swb": [py, str(ROOT / "viz" / "swb" / "make.py"), "--out", str(out / "swb")],
        "gait": [py, str(ROOT / "viz" / "gait" / "make.py"), "--out", str(out / "gait")],
        "erd": [py, str(ROOT / "bench" / "report_erd.py")],
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Run the generators; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "viz", help="output directory")
    ap.add_argument("--quick", action="store_true", help="skip the slow erd report")
    ap.add_argument("--skip", nargs="*", default=[], help="steps to skip")
    args = ap.parse_args(argv)
    steps = _steps(args.out.resolve())
    skip = set(args.skip) | ({"erd"} if args.quick else set())
    unknown = skip - set(steps)
    if unknown:
        ap.error(f"unknown step(s) {sorted(unknown)}; steps are: {', '.join(steps)}")
    failed = []
    for name, cmd in steps.items():
        if name in skip:
            continue
        t0 = time.perf_counter()
        rc = subprocess.run(cmd, cwd=ROOT).returncode
        print(f"[{name}] exit {rc} in {time.perf_counter() - t0:.1f} s", flush=True)
        if rc != 0:
            failed.append(name)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
