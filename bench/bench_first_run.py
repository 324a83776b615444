"""First run of the README's main command with an empty cache: wall time, CPU time, phases.

Run on demand (not a test)::

    PYTHONPATH=src python bench/bench_first_run.py --repeats 5

* ``command``: ``impctl safe-fall run humanoid7 --change 20 --animate fall.html`` in a fresh
  process with a fresh, empty cache directory each time (so the library is built every time),
  ``--repeats`` times; median wall time and CPU time (user + system, the process and its
  worker processes). Interleaved with it, the import floor: ``import impctl.cli`` and building
  the parser, which every command pays.
* ``phases``: the same work through the API in one fresh process (imports, library with 2
  workers, the three falls, the animation), for the batch build and the one-at-a-time build
  it replaced (``method="scalar"``, rtol 1e-7) timed in the same run.

Wall times on a shared machine move with its load (printed); CPU times move much less.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

README_COMMAND = ["safe-fall", "run", "humanoid7", "--change", "20", "--animate"]

PHASES = r"""
import json, sys, time
t0 = time.perf_counter(); c0 = time.process_time()
marks = []
def mark(name):
    marks.append((name, time.perf_counter() - t0))
import impctl.cli
impctl.cli.build_parser()
mark("imports")
from impctl.robot import load_robot
from impctl.safe_fall.library.offline import build_library
import impctl.safe_fall.library.builders as builders
import impctl.safe_fall.run as run_mod
method, rtol = sys.argv[1], float(sys.argv[2])
real = builders.build_library
def patched(robot, spec, **kw):
    from dataclasses import replace
    return real(robot, replace(spec, rtol=rtol), method=method, **kw)
builders.build_library = patched
robot = load_robot("humanoid7")
q0, v0 = run_mod.initial_state(robot)
lib = run_mod.default_library(robot, q0, v0, 20.0, workers=2, cache=False)
mark("nominal fall + library")
run = run_mod.run_safe_fall(robot, q0, v0, library=lib)
mark("three falls")
from impctl.runners.safe_fall_animation import animate_safe_fall
animate_safe_fall(run, sys.argv[3])
mark("animation (+ meshcat import)")
print(json.dumps({"marks": marks, "n": len(lib)}))
"""


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float, str]:
    c0, t0 = _children_cpu(), time.perf_counter()
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
    return time.perf_counter() - t0, _children_cpu() - c0, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    env = dict(os.environ)
    print(f"load average at start {os.getloadavg()[0]:.1f}; {os.cpu_count()} cores")
    rows: dict[str, list[tuple[float, float]]] = {"command": [], "imports": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            env["XDG_CACHE_HOME"] = str(Path(tmp) / f"cache{i}")  # empty: the library is built
            html = str(Path(tmp) / "fall.html")
            cmd = [sys.executable, "-m", "impctl.cli", *README_COMMAND, html]
            rows["command"].append(_timed(cmd, env)[:2])
            imp = [sys.executable, "-c", "import impctl.cli; impctl.cli.build_parser()"]
            rows["imports"].append(_timed(imp, env)[:2])
        print("| what | median wall s | min wall s | median CPU s |")
        print("|---|---|---|---|")
        for name, label in (
            ("command", "README command, empty cache"),
            ("imports", "import impctl.cli + parser"),
        ):
            w = np.array([r[0] for r in rows[name]])
            c = np.array([r[1] for r in rows[name]])
            print(f"| {label} | {np.median(w):.2f} | {w.min():.2f} | {np.median(c):.2f} |")
        print(f"load average at end {os.getloadavg()[0]:.1f}")
        print("\nphases (cumulative wall s since the start of the process):")
        for method, rtol in (("scalar", "1e-7"), ("batch", "2e-8")):
            html = str(Path(tmp) / f"fall-{method}.html")
            wall, cpu, out = _timed([sys.executable, "-c", PHASES, method, rtol, html], env)
            res = json.loads(out.strip().splitlines()[-1])
            marks = ", ".join(f"{name} {t:.2f}" for name, t in res["marks"])
            print(f"{method:>6} (rtol {rtol}): {marks}; CPU {cpu:.2f} s; {res['n']} states")


if __name__ == "__main__":
    main()
