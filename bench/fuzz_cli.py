"""Fuzz the ``impctl`` command line outside the test suite and print the statistics.

Usage::

    PYTHONPATH=src python bench/fuzz_cli.py --n 5000 --timeout 30 --seed 1 [--log FILE]

Every invocation runs ``impctl.cli.main(argv)`` in a forked child (the parent imports impctl
once, so an invocation costs milliseconds, not an interpreter start) inside its own empty
scratch directory, with its own process group so that worker pools die with it. It records the
exit code, whether stderr holds a Python traceback, whether the run exceeded ``--timeout``, and
whether a refused run (exit 2, bad input) left a file behind (exit 1 is a run whose checks
fail: it writes its report). The command lines come from
``tests/cli_fuzz.py`` (the generator of the fuzz test).
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import random
import re
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import impctl.cli  # noqa: E402
from cli_fuzz import random_argv  # noqa: E402


def _prepare() -> None:
    impctl.cli.build_parser()  # import every subcommand module once, before forking


def _snapshot(d: Path) -> set[str]:
    return {str(p.relative_to(d)) for p in d.rglob("*")}


def run_one(argv: list[str], tmp: Path, timeout: float) -> dict:
    """Run one command line in a forked child; returns its record."""
    before = _snapshot(tmp)
    out, err = tmp.parent / "stdout", tmp.parent / "stderr"
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:  # child
        code = 99
        try:
            os.setpgid(0, 0)
            os.chdir(tmp)
            fo = os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            fe = os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            os.dup2(fo, 1)
            os.dup2(fe, 2)
            sys.stdin = open(os.devnull)  # noqa: SIM115
            code = impctl.cli.main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException:  # noqa: BLE001 - the traceback is what we count
            import traceback

            traceback.print_exc()
            code = 1
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code if isinstance(code, int) else 1)
    timed_out = False
    while True:
        wpid, status = os.waitpid(pid, os.WNOHANG)
        if wpid:
            break
        if time.perf_counter() - t0 > timeout:
            timed_out = True
            try:
                os.killpg(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            os.waitpid(pid, 0)
            status = 9 << 8
            break
        time.sleep(0.005)
    seconds = time.perf_counter() - t0
    try:  # kill anything the run left in its process group (orphaned workers)
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    code = os.waitstatus_to_exitcode(status) if not timed_out else None
    stderr = err.read_text(errors="replace")
    tb = "Traceback (most recent call last)" in stderr
    site = None
    if tb:
        frames = re.findall(r'File "([^"]+)", line (\d+), in (\S+)', stderr)
        exc_line = stderr.strip().splitlines()[-1] if stderr.strip() else ""
        if frames:
            f, line, fn = frames[-1]
            site = f"{Path(f).name}:{line} {fn}: {exc_line[:80]}"
    left = sorted(_snapshot(tmp) - before) if code == 2 else []  # bad input writes nothing
    return {
        "argv": argv,
        "code": code,
        "timed_out": timed_out,
        "traceback": tb,
        "site": site,
        "left_behind": left,
        "seconds": seconds,
        "stderr_tail": stderr.strip().splitlines()[-1][:200] if stderr.strip() else "",
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--timeout", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--log", type=Path, help="write one JSON record per line here")
    args = ap.parse_args()
    _prepare()
    rng = random.Random(args.seed)
    codes: collections.Counter[str] = collections.Counter()
    sites: collections.Counter[str] = collections.Counter()
    n_tb = n_to = n_left = 0
    log = args.log.open("w") if args.log else None
    t_start = time.perf_counter()
    root = Path(tempfile.mkdtemp(prefix="impctl-fuzz-"))
    try:
        for i in range(args.n):
            case = root / f"case{i % 2}"
            shutil.rmtree(case, ignore_errors=True)
            case.mkdir()
            argv = random_argv(rng, case)
            rec = run_one(argv, case, args.timeout)
            codes["timeout" if rec["timed_out"] else str(rec["code"])] += 1
            n_tb += rec["traceback"]
            n_to += rec["timed_out"]
            n_left += bool(rec["left_behind"])
            if rec["site"]:
                sites[rec["site"]] += 1
            if log:
                log.write(json.dumps(rec) + "\n")
                log.flush()
            if (i + 1) % 100 == 0:
                sys.stderr.write(
                    f"[{i + 1}/{args.n}] tracebacks {n_tb}, timeouts {n_to}, left-behind {n_left}\n"
                )
    finally:
        shutil.rmtree(root, ignore_errors=True)
    wall = time.perf_counter() - t_start
    print(f"{args.n} invocations in {wall:.0f} s (timeout {args.timeout:g} s, seed {args.seed})")
    print("exit codes:", dict(sorted(codes.items())))
    print(
        f"tracebacks: {n_tb} from {len(sites)} distinct sites; timeouts: {n_to}; "
        f"failed runs leaving files: {n_left}"
    )
    for s, k in sites.most_common():
        print(f"  {k:5d}  {s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
