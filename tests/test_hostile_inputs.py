"""Hostile inputs the project's own fuzz lists did not name: each class refused in one line.

Every test runs the command line in-process (``impctl.cli.main``) on files in a temporary folder
and checks the one ``impctl:`` line, the exit status, and that nothing was written.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from impctl.cli import main


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("impctl: "), err
    assert "Traceback" not in err
    return lines[0]


# --- scenario runners are checked before anything is imported ------------------------------


@pytest.mark.parametrize(
    "runner",
    ["impctl.__main__:main", "impctl.cli:main", "impctl.runners.report:write_report", "impctl.x:y"],
)
def test_runner_module_is_checked_before_import(
    runner: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mod = runner.partition(":")[0]
    sys.modules.pop("impctl.__main__", None)
    f = tmp_path / "s.toml"
    f.write_text(f'runner = "{runner}"\n[params]\nx = 1\n', encoding="utf-8")
    code, _out, err = _run(["run", str(f)], capsys)
    assert code == 2
    line = _one_line(err)
    assert "is not a runner module" in line and "impctl.runners.roa" in line
    if mod == "impctl.__main__":
        assert "impctl.__main__" not in sys.modules  # never imported (it re-enters the CLI)


# --- exit 2 writes nothing ------------------------------------------------------------------


def test_json_is_not_written_when_animate_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    argv = ["run", "iot_table_8_1", "--json", str(out / "a.json"), "--animate", str(out / "b.html")]
    code, _out, err = _run(argv, capsys)
    assert code == 2
    assert "has no animation" in _one_line(err)
    assert list(out.iterdir()) == []
