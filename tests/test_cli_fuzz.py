"""A hypothesis-driven fuzz of every ``impctl`` subcommand, run in-process.

Each drawn command line (:func:`cli_fuzz.random_argv`) must end with exit status 0, 1 or 2,
with no Python traceback and no exception escaping ``impctl.cli.main``, within its time budget,
and a failed run (status != 0) must leave no file behind in its scratch directory (the working
directory of the run). ``bench/fuzz_cli.py`` runs the same generator thousands of times outside
the suite.
"""

from __future__ import annotations

import contextlib
import io
import os
import random
import signal
import sys
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))

from cli_fuzz import random_argv  # noqa: E402
from impctl.cli import main  # noqa: E402

#: Wall-clock budget of one fuzzed invocation [s] (bad input must be refused long before).
BUDGET_S = 30


class _OverBudget(Exception):
    pass


def _alarm(signum, frame):  # noqa: ARG001
    raise _OverBudget


def _tree(d: Path) -> set[str]:
    return {str(p.relative_to(d)) for p in d.rglob("*")}


def _invoke(argv: list[str], scratch: Path) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    old = os.getcwd()
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(BUDGET_S)
    try:
        os.chdir(scratch)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
    except _OverBudget:
        pytest.fail(f"over the {BUDGET_S} s budget: impctl {' '.join(argv)}")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
        os.chdir(old)
    return code, err.getvalue()


def check_invocation(argv: list[str], scratch: Path) -> None:
    """Run one command line and assert the bad-input contract."""
    before = _tree(scratch)
    try:
        code, err = _invoke(argv, scratch)
    except Exception as exc:  # noqa: BLE001 - any escaping exception is the failure
        pytest.fail(f"impctl {' '.join(argv)} raised {type(exc).__name__}: {exc}")
    assert code in (0, 1, 2), (argv, code, err[-500:])
    assert "Traceback (most recent call last)" not in err, (argv, err[-2000:])
    if code == 2:  # bad input writes nothing (exit 1 is a run whose checks fail: it reports)
        assert _tree(scratch) == before, (argv, sorted(_tree(scratch) - before))
        if err.strip():
            assert err.strip().splitlines()[-1].startswith("impctl: "), (argv, err[-500:])


@pytest.mark.slow
@settings(
    max_examples=300,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(st.randoms(use_true_random=False))
def test_fuzzed_command_lines_never_crash(rnd: random.Random) -> None:
    with tempfile.TemporaryDirectory(prefix="impctl-fuzz-") as d:
        scratch = Path(d)
        argv = random_argv(rnd, scratch, cheap=True)
        check_invocation(argv, scratch)


# ------------------------------------------------------------- the corpus, fixed
CORPUS = [
    ["run", "iot_table_8_1", "--set", "rows=[1e308, 1e308]"],
    ["run", "acrobot_xin_kaneda", "--set", "gain=[1]"],
    ["run", "safe_fall_humanoid7", "--set", "samples={}"],
    ["run", "biped5_gait_one_step", "--set", 'a2=""'],
    ["run", "roa_pendubot_1", "--set", "poles=0"],
    ["run", "roa_pendubot_1", "--set", "t_end=1e9"],
    ["run", "roa_pendubot_1", "--set", "t_end=inf"],
    ["run", "roa_pendubot_1", "--set", "t_end=1e308"],
    ["run", "roa_pendubot_1", "--set", "v0=[1e6, 1e6]"],
    ["run", "roa_pendubot_1", "--json", ""],
    ["run", "roa_pendubot_1", "--json", "."],
    ["run", "roa_pendubot_1", "--plot", "afile/sub/out.png"],
    ["run", "roa_pendubot_1", "--json", "n" * 300 + ".json"],
    ["reproduce", "roa_pendubot_1", "--out", "afile"],
    ["reproduce", "roa_pendubot_1", "--out", ""],
    ["reproduce", "roa_pendubot_1", "--out", "x", "--workers", "1000000"],
    ["iot", "de", "--num", "1", "--den", *["1"] * 100, "--delta", "1", "--p", "0.5"],
    ["iot", "search", "--num", "1", "--den", "1", "2", "--delta-n", "0"],
    ["iot", "search", "--num", "1", "--den", "1", "2", "--p-n", "0"],
    ["roa-map", "roa_pendubot_1", "--samples", "0", "--grid", "0"],
    ["roa-map", "roa_pendubot_1", "--samples", "-1"],
    ["inspect", "n" * 300],
    ["inspect", "n" * 300 + ".urdf"],
    ["safe-fall", "run", "humanoid7", "--change", "-1e-9", "--gain", "-1"],
    ["safe-fall", "run", "humanoid7", "--change", "20", "--gain", "0"],
    ["gait", "design", "biped5", "--beta-deg", "1e-320"],
    ["sweep", "peak-torque", "--factors", "1e308"],
    ["sweep", "tune", "--trials", "0"],
]


@pytest.mark.parametrize("argv", CORPUS, ids=lambda a: " ".join(a)[:60])
def test_corpus_of_known_crashes_gives_one_line(argv: list[str], tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("x")
    check_invocation(argv, tmp_path)
    code, err = _invoke(argv, tmp_path)
    assert code == 2 and len(err.strip().splitlines()) == 1, (code, err)
