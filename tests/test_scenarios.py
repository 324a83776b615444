"""Every bundled scenario runs, and each check holds unless it is a recorded finding.

Findings live in the scenario files (``[findings.<metric>]``: reason and evidence); the tests
read the same list, and a finding whose check holds again fails here (strict). ``impctl run``
and ``impctl reproduce`` fail (exit 1) on a miss that is not a finding and on a scenario that
cannot run.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from conftest import bundled_scenario_run
from impctl._paths import cache_dir, scenarios_dir
from impctl.cli import main
from impctl.errors import ScenarioError
from impctl.runners.scenario import (
    list_scenarios,
    load_scenario,
    stale_findings,
    unexplained_failures,
    with_variant,
)

ROOT = Path(__file__).resolve().parents[1]
NAMES = list_scenarios()
#: A scenario that runs in well under a second (Example 8.2.1), the base of planted errors.
QUICK = "iot_example_8_2_1"


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_bundled_scenario_checks(name: str) -> None:
    """Each check holds, or fails as its recorded finding; no finding is stale."""
    sc = load_scenario(name)
    result, checks = bundled_scenario_run(name)
    assert checks, f"{name} has no [expected] checks"
    assert {c.metric for c in checks} == set(sc.expected)
    table = {c.metric: (c.seed, c.value) for c in checks}
    assert not unexplained_failures(checks), (
        f"{name}: misses without a finding: "
        + ", ".join(
            f"{c.metric} seed {c.seed} vs impctl {c.value}" for c in unexplained_failures(checks)
        )
        + f"; {table}"
    )
    assert not stale_findings(checks), (
        f"{name}: the findings of {[c.metric for c in stale_findings(checks)]} hold now: "
        "remove them from the scenario file"
    )
    json.dumps(result.metrics, default=str)


def test_scenarios_cover_the_bundled_directory() -> None:
    assert len(NAMES) == len(list(scenarios_dir().glob("*.toml"))) >= 30
    assert "safe_fall_humanoid7" in NAMES


@pytest.mark.parametrize("name", NAMES)
def test_findings_cite_an_existing_test(name: str) -> None:
    """A finding names an [expected] metric, a reason and a test that exists."""
    sc = load_scenario(name)
    for metric, f in sc.findings.items():
        assert metric in sc.expected
        assert len(f["reason"]) > 20, (name, metric)
        path, sep, func = f["evidence"].partition("::")
        assert sep and path.startswith("tests/"), f["evidence"]
        text = (ROOT / path).read_text(encoding="utf-8")
        assert re.search(rf"^def {re.escape(func.split('[')[0])}\(", text, re.M), f["evidence"]


def _copy(tmp_path: Path, text_edit=None, name: str = "planted") -> Path:
    text = (scenarios_dir() / f"{QUICK}.toml").read_text(encoding="utf-8")
    if text_edit is not None:
        text = text_edit(text)
    p = tmp_path / f"{name}.toml"
    p.write_text(text.replace(f'name = "{QUICK}"', f'name = "{name}"'), encoding="utf-8")
    return p


def test_run_exits_0_when_every_check_holds(tmp_path: Path, capsys) -> None:
    assert main(["run", str(_copy(tmp_path))]) == 0


def test_planted_wrong_expectation_makes_run_exit_1(tmp_path: Path, capsys) -> None:
    p = _copy(tmp_path, lambda t: t.replace("seed = -7.137", "seed = -7.5", 1))
    assert main(["run", str(p)]) == 1
    err = capsys.readouterr().err
    assert "de_zero" in err and "without a recorded finding" in err


def test_planted_miss_recorded_as_finding_exits_0(tmp_path: Path, capsys) -> None:
    def edit(t: str) -> str:
        t = t.replace("seed = -7.137", "seed = -7.5", 1)
        return (
            t + '\n[findings.de_zero]\nreason = "planted: the seed value was changed"\n'
            'evidence = "tests/test_scenarios.py::test_planted_miss_recorded_as_finding_exits_0"\n'
        )

    assert main(["run", str(_copy(tmp_path, edit))]) == 0
    assert "planted: the seed value was changed" in capsys.readouterr().out


def test_finding_for_an_unknown_metric_is_bad_input(tmp_path: Path) -> None:
    p = _copy(tmp_path, lambda t: t + '\n[findings.nope]\nreason = "x"\nevidence = "y"\n')
    with pytest.raises(ScenarioError, match="names no \\[expected\\] metric"):
        load_scenario(p)
    assert main(["run", str(p)]) == 2
    p = _copy(tmp_path, lambda t: t + '\n[findings.de_zero]\nreason = "x"\n')
    with pytest.raises(ScenarioError, match="'evidence'"):
        load_scenario(p)


def test_missing_runner_makes_run_and_reproduce_exit_1(tmp_path: Path, capsys) -> None:
    p = _copy(
        tmp_path,
        lambda t: t.replace("impctl.runners.iot:run_example_8_2_1", "impctl.runners.iot:gone"),
        name="no_runner",
    )
    assert main(["run", str(p)]) == 1
    assert "cannot run" in capsys.readouterr().err
    out = tmp_path / "rep"
    assert main(["reproduce", str(p), "--out", str(out), "--workers", "1", "--no-figures"]) == 1
    rep = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert rep["scenarios_failed"] == [str(p)]
    assert "cannot run" in (out / "report.md").read_text(encoding="utf-8")


def test_raising_runner_makes_run_and_reproduce_exit_1(tmp_path: Path, capsys, monkeypatch) -> None:
    # a declared runner that crashes (a bug, not bad input); the pool's workers are forked, so
    # they see the patched runner too
    import impctl.runners.iot as iot_scenarios

    def crash(params, scenario):
        raise TypeError("planted crash")

    monkeypatch.setattr(iot_scenarios, "run_example_8_2_1", crash)
    p = _copy(tmp_path, name="raising")
    assert main(["run", str(p)]) == 1
    assert "TypeError" in capsys.readouterr().err
    out = tmp_path / "rep"
    assert main(["reproduce", str(p), "--out", str(out), "--workers", "1", "--no-figures"]) == 1


def test_reproduce_lists_every_miss_with_its_reason(tmp_path: Path, capsys) -> None:
    """Only recorded findings miss: exit 0, and report.md prints each reason from the file."""
    name = "biped5_gait_two_step"
    good = _copy(tmp_path, name="good")
    out = tmp_path / "rep"
    args = ["reproduce", name, str(good), "--out", str(out), "--workers", "1", "--no-figures"]
    assert main(args) == 0
    md = (out / "report.md").read_text(encoding="utf-8")
    for f in load_scenario(name).findings.values():
        assert f["reason"] in md and f["evidence"] in md
    rep = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert rep["checks_findings"] == len(load_scenario(name).findings)
    assert [r["status"] for r in rep["scenarios"]] == ["findings", "ok"]
    # a planted miss beside them fails the whole run
    bad = _copy(tmp_path, lambda t: t.replace("seed = -7.137", "seed = -7.5", 1), name="bad")
    assert main(["reproduce", name, str(bad), "--out", str(out), "--no-figures"]) == 1
    assert "**FAIL**" in (out / "report.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("name", [n for n in NAMES if load_scenario(n).variants])
def test_variants_override_declared_params(name: str) -> None:
    """A variant changes keys of [params], carries no findings, and is named in its copy."""
    sc = load_scenario(name)
    for v, spec in sc.variants.items():
        alt = with_variant(sc, v)
        assert alt.variant == v and alt.findings == {}
        assert any(alt.params[k] != sc.params[k] for k in spec["params"]), (name, v)
        assert len(spec["description"]) > 20


def test_unknown_variant_is_bad_input(tmp_path: Path, capsys) -> None:
    with pytest.raises(ScenarioError, match="variants are: zero_torque"):
        with_variant(load_scenario("acrobot_swingup_impulsive"), "nope")
    assert main(["run", "acrobot_swingup_impulsive", "--variant", "nope"]) == 2
    p = _copy(
        tmp_path,
        lambda t: t + '\n[variants.x]\ndescription = "d"\nparams = { no_such_key = 1 }\n',
    )
    with pytest.raises(ScenarioError, match="unknown \\[params\\] keys no_such_key"):
        load_scenario(p)


def test_reproduce_reports_variants_beside_the_default(tmp_path: Path, capsys) -> None:
    """The zero-torque reading of Sec. 3.3.3.2 stalls after one impulse; shown, not gated."""
    out = tmp_path / "rep"
    name = "acrobot_swingup_impulsive"
    assert main(["reproduce", name, "--out", str(out), "--workers", "1", "--no-figures"]) == 0
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "**Alternative reading `zero_torque`**" in md
    rep = json.loads((out / "report.json").read_text(encoding="utf-8"))
    (vr,) = rep["scenarios"][0]["variant_runs"]
    assert vr["variant"] == "zero_torque" and vr["metrics"]["n_pumping_impulses"] == 1
    assert not vr["metrics"]["stabilized"]
    assert rep["checks_total"] == len(load_scenario(name).expected)  # defaults only
    assert main(["run", name, "--variant", "zero_torque"]) == 0
    assert "variant zero_torque" in capsys.readouterr().out


def test_variant_that_cannot_run_fails_reproduce(tmp_path: Path, capsys) -> None:
    p = _copy(
        tmp_path,
        lambda t: (
            t + '\n[variants.broken]\ndescription = "a delta the runner refuses"\n'
            'params = { delta = "soon" }\n'
        ),
    )
    out = tmp_path / "rep"
    assert main(["reproduce", str(p), "--out", str(out), "--workers", "1", "--no-figures"]) == 1
    rep = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert rep["scenarios_failed"] == [f"{p} [variant broken]"]
    assert rep["scenarios"][0]["status"] == "ok"


def test_tests_use_a_temporary_cache(_temporary_cache: Path) -> None:
    assert cache_dir() == _temporary_cache / "impctl"
    assert Path.home() / ".cache" not in cache_dir().parents
