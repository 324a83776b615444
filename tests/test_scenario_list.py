"""``impctl run --list``: every scenario with its title and what ``--animate`` draws."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import pytest

from impctl.cli import main
from impctl.runners.catalogue import ANIMATIONS
from impctl.runners.scenario import list_scenarios, load_scenario


def _defines_animate(runner: str) -> bool:
    """The runner (or a function of its module it calls, transitively) defines ``animate``."""
    mod, _, func = runner.partition(":")
    spec = importlib.util.find_spec(mod)
    assert spec is not None and spec.origin is not None
    tree = ast.parse(Path(spec.origin).read_text(encoding="utf-8"))
    defs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    seen: set[str] = set()
    todo = [func]
    while todo:
        name = todo.pop()
        if name in seen or name not in defs:
            continue
        seen.add(name)
        for n in ast.walk(defs[name]):
            if isinstance(n, ast.FunctionDef) and n.name == "animate":
                return True
            if isinstance(n, ast.Call) and isinstance(n.func, ast.Name):
                todo.append(n.func.id)
    return False


RUNNERS = sorted({load_scenario(n).runner for n in list_scenarios()})


@pytest.mark.parametrize("runner", RUNNERS)
def test_the_animation_table_is_in_step_with_the_runners(runner):
    assert (runner in ANIMATIONS) == _defines_animate(runner), runner


def test_the_table_names_only_runners_of_bundled_scenarios():
    assert set(ANIMATIONS) <= set(RUNNERS)


def test_list_prints_each_scenario_with_title_and_animation(capsys):
    assert main(["run", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == list_scenarios()
    walk = next(ln for ln in lines if ln.startswith("biped5_walking_closed_loop "))
    assert load_scenario("biped5_walking_closed_loop").title in walk
    assert "[--animate: the closed-loop walk" in walk
    iot = next(ln for ln in lines if ln.startswith("iot_table_8_1 "))
    assert "--animate" not in iot and "Table 8.1" in iot


def test_gait_help_points_at_the_walking_animation(capsys):
    assert main(["gait", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "impctl run biped5_walking_closed_loop --animate walk.html" in out
