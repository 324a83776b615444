"""The CLI: the README's commands run, and bad input gives one line and exit status 2."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import pytest

from impctl.cli import main

README = Path(__file__).resolve().parents[1] / "README.md"


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("impctl: "), err
    assert "\n" not in err and "Traceback" not in err
    return err


def _readme_commands() -> list[str]:
    text = README.read_text(encoding="utf-8")
    cmds = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            line = line.split("#")[0].strip()
            for part in line.split("&&"):
                part = part.strip()
                if part.startswith("impctl "):
                    cmds.append(part)
    return cmds


def test_readme_has_the_main_job_first():
    cmds = _readme_commands()
    assert cmds[0].startswith("impctl safe-fall run humanoid7 --change 20")


@pytest.mark.parametrize("cmd", _readme_commands())
def test_readme_command_runs(cmd, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    argv = shlex.split(cmd)[1:]
    if argv[:2] == ["reproduce", "--all"]:  # the whole reproduction is CI-sized elsewhere
        argv = ["reproduce", "safe_fall_humanoid7", "iot_example_8_2_1", "--out", "report"]
    if argv[0] == "safe-fall" and "--samples" in argv:  # keep the suite fast
        argv[argv.index("--samples") + 1] = "512"
    if argv[:2] == ["safe-fall", "run"] and "--library" in argv and not Path("lib.npz").exists():
        assert (
            main(
                [
                    "safe-fall",
                    "plan",
                    "humanoid7",
                    "--change",
                    "20",
                    "--out",
                    "lib.npz",
                    "--samples",
                    "256",
                    "--workers",
                    "1",
                ]
            )
            == 0
        )
    assert main(argv) == 0, capsys.readouterr().err
    for flag in ("--animate", "--json", "--plot", "--out"):
        if flag in argv:
            out = Path(argv[argv.index(flag) + 1])
            assert out.exists() and (out.is_dir() or out.stat().st_size > 0)


def test_robots_json(capsys):
    assert main(["robots", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    names = {r["name"] for r in data["robots"]}
    assert {"humanoid7", "acrobot", "pendubot", "biped5", "swb_ch6"} <= names


def test_inspect_json_matches_robot(capsys):
    assert main(["inspect", "acrobot", "--q", "-1.5707963", "0", "--v", "0", "1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["M2_rank"] == 1
    assert d["kinetic_energy"] == pytest.approx(0.5 * d["mass_matrix"][1][1], rel=1e-12)


def test_bad_inputs_one_line_exit_2(tmp_path, capsys):
    assert main(["inspect", "no_such_robot"]) == 2
    assert "known robots are" in _one_line(capsys)
    assert main(["inspect", "acrobot", "--q", "1"]) == 2
    assert "needs 2 values" in _one_line(capsys)
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    assert main(["inspect", str(bad)]) == 2
    assert "malformed XML" in _one_line(capsys)
    assert main(["inspect", str(tmp_path / "missing.urdf")]) == 2
    assert "not found" in _one_line(capsys)
    assert main(["run", "no_such_scenario"]) == 2
    assert "bundled scenarios are" in _one_line(capsys)
    assert main(["run", "safe_fall_humanoid7", "--set", "nonsense=1"]) == 2
    assert "unknown key" in _one_line(capsys)
    assert main(["run", "safe_fall_humanoid7", "--set", "noequals"]) == 2
    assert "key=value" in _one_line(capsys)
    assert main(["no-such-command"]) == 2
    _one_line(capsys)


def test_help_and_version_do_not_load_the_dynamics_stack():
    """``impctl --help``/``--version`` stay fast: no NumPy, SciPy, Pinocchio, meshcat, ..."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from impctl.cli import build_parser\n"
        "build_parser().format_help()\n"
        "heavy = sorted({m.split('.')[0] for m in sys.modules} & "
        "{'numpy', 'scipy', 'pinocchio', 'meshcat', 'matplotlib', 'mujoco', 'dask'})\n"
        "print(','.join(heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"--help imports {out.stdout.strip()}"
