"""Optional extras are imported only by the feature that needs them.

Every check runs in a subprocess whose ``sitecustomize`` blocks the optional packages (MuJoCo,
Crocoddyl, Dask) the way a core install lacks them, and records every attempt to import one:
``import impctl``, ``import impctl.safe_fall``, every subcommand's ``--help`` and the README's
main command must attempt none; a feature that needs a blocked extra must refuse in one line
naming the install, exit 2, and write nothing.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from impctl._optional import EXTRAS

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"

#: The optional extras a core install does not have (fast-simplification only decimates meshes
#: that are too large for a page, and the main job's robot has none).
BLOCKED = ("mujoco", "crocoddyl", "dask", "distributed")

_SITECUSTOMIZE = """
import os, sys
_LOG = os.environ["IMPCTL_BLOCK_LOG"]
class _Block:
    names = {names!r}
    def find_spec(self, name, path=None, target=None):
        top = name.split(".")[0]
        if top in self.names:
            with open(_LOG, "a") as fh:
                fh.write(name + "\\n")
            raise ModuleNotFoundError(f"No module named {{name!r}} (blocked)", name=name)
        return None
sys.meta_path.insert(0, _Block())
"""


def _blocked_env(tmp_path: Path) -> tuple[dict[str, str], Path]:
    shim = tmp_path / "shim"
    shim.mkdir(exist_ok=True)
    (shim / "sitecustomize.py").write_text(_SITECUSTOMIZE.format(names=BLOCKED))
    log = tmp_path / "blocked.log"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(shim), str(SRC), env.get("PYTHONPATH", "")])
    env["IMPCTL_BLOCK_LOG"] = str(log)
    env["MPLBACKEND"] = "Agg"
    return env, log


def _run(args: list[str], env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """``python ARGS`` under the blocker, in ``cwd``."""
    return subprocess.run(
        [sys.executable, *args], env=env, capture_output=True, text=True, timeout=300, cwd=cwd
    )


def _attempts(log: Path) -> list[str]:
    return sorted(set(log.read_text().split())) if log.exists() else []


def test_every_blocked_name_is_a_declared_extra():
    assert set(BLOCKED) <= set(EXTRAS)


def test_the_blocker_catches_a_real_import(tmp_path):
    """The check can fail: a module that does import MuJoCo is caught."""
    env, log = _blocked_env(tmp_path)
    r = _run(["-c", "import impctl.safe_fall.floor.mujoco_model"], env, tmp_path)
    assert r.returncode != 0
    assert "mujoco" in _attempts(log)


_WALK = """
import argparse, json, sys
import impctl, impctl.safe_fall
from impctl.cli import build_parser, main

def walk(parser, prefix):
    yield prefix
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from walk(sub, prefix + [name])

paths = list(walk(build_parser(), []))
codes = {}
for argv in paths:
    try:
        codes[" ".join(argv)] = main(argv + ["--help"])
    except SystemExit as exc:
        codes[" ".join(argv)] = exc.code
json.dump(codes, sys.stderr)
"""


def test_import_and_every_help_import_no_extra(tmp_path):
    env, log = _blocked_env(tmp_path)
    r = _run(["-c", _WALK], env, tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    codes = json.loads(r.stderr.strip().splitlines()[-1])
    assert len(codes) > 15, codes  # the walk reached the subcommands
    assert all(c in (0, None) for c in codes.values()), codes
    assert _attempts(log) == []


def _readme_main_command() -> str:
    spec = ROOT / ".ci" / "quickstart.py"
    r = subprocess.run(
        [sys.executable, str(spec), "main"], capture_output=True, text=True, check=True
    )
    return r.stdout.strip()


def _readme_main_job() -> list[str]:
    line = _readme_main_command()
    install, _, job = line.partition("&&")
    assert "pip install -e ." in install and job.strip().startswith("impctl safe-fall run")
    return shlex.split(job)[1:]


@pytest.mark.parametrize(
    "argv",
    [
        pytest.param(_readme_main_job(), id="readme-main-job"),
        pytest.param(["run", "safe_fall_humanoid7", "--animate", "run.html"], id="run-animate"),
    ],
)
def test_the_main_job_runs_on_a_core_install(tmp_path, argv):
    """The README's main command (after its install step), and the safe-fall scenario's
    animation, run with every optional extra missing."""
    env, log = _blocked_env(tmp_path)
    r = _run(["-m", "impctl", *argv], env, tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    page = tmp_path / argv[argv.index("--animate") + 1]
    assert page.stat().st_size > 100_000 and b"</html>" in page.read_bytes()[-2000:]
    assert _attempts(log) == []


@pytest.mark.parametrize(
    ("argv", "needs"),
    [
        (["safe-fall", "validate", "humanoid7_foot", "--change", "10"], "MuJoCo"),
        (
            ["safe-fall", "ocp", "humanoid7_foot", "--change", "3", "--solver", "crocoddyl"],
            "Crocoddyl",
        ),
        (
            [
                "safe-fall",
                "plan",
                "humanoid7",
                "--change",
                "20",
                "--samples",
                "64",
                "--scheduler",
                "tcp://127.0.0.1:8786",
            ],
            "Dask",
        ),
    ],
)
def test_a_missing_extra_is_one_line_exit_2_nothing_written(tmp_path, argv, needs):
    env, _ = _blocked_env(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    extra = ["--json", "r.json"] if argv[1] != "plan" else ["--out", "lib.npz"]
    r = _run(["-m", "impctl", *argv, *extra], env, out)
    assert r.returncode == 2, r.stderr[-2000:]
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("impctl: "), r.stderr
    assert needs in lines[0] and "pip install 'impctl[" in lines[0], lines[0]
    assert list(out.iterdir()) == []
