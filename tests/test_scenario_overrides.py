"""``impctl run SCEN --set``: the seed's numbers for the seed's parameters are not applicable."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from impctl.cli import main
from impctl.errors import ScenarioError
from impctl.runners.scenario import apply_overrides, check, load_scenario, unexplained_failures

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def test_an_override_makes_the_dependent_checks_not_applicable(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["run", "iot_example_8_2_1", "--set", "delta=0.6", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "not applicable (n/a): 3 of 4 check(s)" in text and "own delta" in text
    checks = {c["metric"]: c for c in json.loads(out.read_text())["checks"]}
    assert checks["de_zero"]["applicable"] is False
    assert "delta" in checks["de_zero"]["not_applicable_because"]
    # depends_on = []: Definition 8.2.1 holds for any delta, so it is still checked (and holds)
    assert checks["state_match_max_err"]["applicable"] is True
    assert checks["state_match_max_err"]["passed"] is True


def _wrong_seed(tmp_path: Path) -> Path:
    """The scenario with a seed value impctl misses (no finding recorded)."""
    text = (SCENARIOS / "iot_example_8_2_1.toml").read_text(encoding="utf-8")
    text = text.replace("seed = -7.137", "seed = -70.0")
    p = tmp_path / "wrong.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_a_miss_still_fails_without_an_override(tmp_path, capsys):
    assert main(["run", str(_wrong_seed(tmp_path))]) == 1
    assert "fail without a recorded finding: de_zero" in capsys.readouterr().err


def test_the_same_miss_is_not_applicable_under_an_override(tmp_path, capsys):
    assert main(["run", str(_wrong_seed(tmp_path)), "--set", "delta=0.5"]) == 0
    out = capsys.readouterr().out
    de_zero = next(line for line in out.splitlines() if line.strip().startswith("de_zero"))
    assert "n/a" in de_zero and "FAIL" not in de_zero


def test_a_check_independent_of_the_override_still_gates(tmp_path):
    sc = apply_overrides(load_scenario(_wrong_seed(tmp_path)), ["delta=0.5"])
    metrics = {"state_match_max_err": 1.0, "de_zero": 0.0}  # a miss on the invariant
    failed = unexplained_failures(check(sc, metrics))
    assert [c.metric for c in failed] == ["state_match_max_err"]


def test_depends_on_must_list_key_names(tmp_path):
    text = (SCENARIOS / "iot_example_8_2_1.toml").read_text(encoding="utf-8")
    p = tmp_path / "bad.toml"
    p.write_text(text.replace("depends_on = []", "depends_on = 3"), encoding="utf-8")
    with pytest.raises(ScenarioError, match="depends_on must be a list"):
        load_scenario(p)


def test_depends_on_must_name_parameters(tmp_path):
    text = (SCENARIOS / "iot_example_8_2_1.toml").read_text(encoding="utf-8")
    p = tmp_path / "bad.toml"
    p.write_text(text.replace("depends_on = []", 'depends_on = ["delat"]'), encoding="utf-8")
    with pytest.raises(
        ScenarioError, match=r"depends_on names unknown keys delat; keys are: .*delta"
    ):
        load_scenario(p)
