"""Print one of the README's two quick-start commands, so CI runs them verbatim.

``python .ci/quickstart.py main`` prints the first command of the README's "Quick start"
section (install the core and run the main job), ``... test`` the second (install and run the
tests), ``... page`` the file the main job's ``--animate`` writes. Nothing is copied by hand,
so the README and CI cannot drift apart.
"""

from __future__ import annotations

import re
import shlex
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def quickstart_commands(text: str) -> list[str]:
    """The two commands of the first two ``bash`` blocks of the README's "Quick start" section."""
    m = re.search(r"^## Quick start.*?$(.*?)^## ", text, flags=re.S | re.M)
    if m is None:
        raise SystemExit("README.md has no '## Quick start' section")
    cmds = []
    for block in re.findall(r"```bash\n(.*?)```", m.group(1), flags=re.S)[:2]:
        lines = [ln.strip() for ln in block.splitlines()]
        lines = [ln for ln in lines if ln and not ln.startswith("#")]
        if len(lines) != 1:
            raise SystemExit(f"a quick-start block of README.md holds {len(lines)} commands, not 1")
        cmds.append(lines[0])
    if len(cmds) != 2:
        raise SystemExit(f"README.md's quick start has {len(cmds)} command blocks, expected 2")
    return cmds


def main(which: str) -> str:
    """The command (``main`` / ``test``) or the main job's page (``page``)."""
    main_cmd, test_cmd = quickstart_commands(README.read_text(encoding="utf-8"))
    if which == "main":
        return main_cmd
    if which == "test":
        return test_cmd
    if which == "page":
        words = shlex.split(main_cmd.split("&&")[-1])
        return words[words.index("--animate") + 1]
    raise SystemExit(f"unknown {which!r}: use main, test or page")


if __name__ == "__main__":
    print(main(sys.argv[1] if len(sys.argv) > 1 else "main"))
