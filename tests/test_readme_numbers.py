"""The numbers README.md and docs/ quote come from docs/numbers.toml, which impctl computes.

``bench/readme_numbers.py --write`` computes every number and writes the file. Here: (a) the
cheap numbers are recomputed and must match the file; (b) every number the docs tag
(``TEXT<!--#KEY-->``) must be the file's text for that key, every key of the file is quoted
somewhere and no tag names an unknown key.
"""

from __future__ import annotations

import importlib.util
import re
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "readme_numbers", ROOT / "bench" / "readme_numbers.py"
)
assert _spec is not None and _spec.loader is not None
numbers = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = numbers  # its dataclasses look their module up
_spec.loader.exec_module(numbers)

STORED = numbers.load_numbers()
TAG = re.compile(r"<!--#([a-z0-9_]+)-->")


def _docs() -> dict[str, str]:
    return {d: (ROOT / d).read_text(encoding="utf-8") for d in numbers.DOCS if (ROOT / d).is_file()}


def test_the_file_holds_every_number_of_the_registry_as_rendered():
    assert set(STORED) == set(numbers.REGISTRY)
    for key, num in numbers.REGISTRY.items():
        assert STORED[key]["text"] == num.text(STORED[key]["value"]), key
        assert STORED[key]["cheap"] == num.cheap, key


def test_the_file_is_what_the_script_writes():
    """Hand edits of docs/numbers.toml are refused: it is the script's output."""
    values = {k: v["value"] for k, v in STORED.items()}
    assert numbers.render(values) == numbers.NUMBERS.read_text(encoding="utf-8")


@pytest.mark.parametrize("key", sorted(k for k, n in numbers.REGISTRY.items() if n.cheap))
def test_a_cheap_number_recomputed_matches_the_file(key):
    if key == "viz_tracked_reports" and (
        shutil.which("git") is None or not (ROOT / ".git").exists()
    ):
        pytest.skip("not a git checkout")
    num = numbers.REGISTRY[key]
    assert num.text(num.compute()) == STORED[key]["text"], (
        f"{key} changed: run `PYTHONPATH=src python bench/readme_numbers.py --write` and "
        "update the docs' tagged text"
    )


def check_tags(docs: dict[str, str]) -> set[str]:
    """Every tag's preceding text is the file's text for its key; returns the keys quoted."""
    found: set[str] = set()
    for doc, text in docs.items():
        for m in TAG.finditer(text):
            key = m.group(1)
            assert key in STORED, f"{doc}: tag <!--#{key}--> names no number of docs/numbers.toml"
            want = STORED[key]["text"]
            assert text[: m.start()].endswith(want), (
                f"{doc}: the text before <!--#{key}--> is not {want!r}: "
                f"{text[max(0, m.start() - len(want) - 20) : m.start()]!r}"
            )
            found.add(key)
    return found


def test_every_tagged_number_in_the_docs_is_the_files():
    found = check_tags(_docs())
    assert found == set(STORED), f"numbers never quoted: {sorted(set(STORED) - found)}"


def test_a_stale_quote_fails():
    """A hand-copied number beside its tag (the README's old G1 range) is caught."""
    text = _docs()["README.md"]
    key = "g1_within_limits_range"
    stale = text.replace(f"{STORED[key]['text']}<!--#{key}-->", f"−6.8°…+10.0°<!--#{key}-->", 1)
    assert stale != text
    with pytest.raises(AssertionError, match=f"the text before <!--#{key}--> is not"):
        check_tags({"README.md": stale})
    with pytest.raises(AssertionError, match="names no number"):
        check_tags({"README.md": "x<!--#no_such_number-->"})


def test_the_readme_no_longer_quotes_the_stale_numbers():
    text = _docs()["README.md"]
    for stale in ("−6.8°…+10.0°", "−2.6e-8", "−4e-15"):
        assert stale not in text, stale
