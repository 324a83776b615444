"""Declared scenario parameters: every runner declares them, and bad values never run."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from impctl.cli import main
from impctl.errors import ScenarioError, SimulationError
from impctl.runners.params import Param, declaration_for, markdown, validate
from impctl.runners.params_doc import _all_declarations
from impctl.runners.scenario import apply_overrides, list_scenarios, load_scenario, validate_params

DOCS = Path(__file__).resolve().parents[1] / "docs" / "scenario-parameters.md"


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("impctl: "), err
    assert "\n" not in err and "Traceback" not in err
    return err


@pytest.mark.parametrize("name", list_scenarios())
def test_every_bundled_scenario_is_declared_and_valid(name):
    sc = load_scenario(name)
    decl = declaration_for(sc.runner)
    assert decl is not None, f"{sc.runner} declares no SCENARIO_PARAMS"
    validate_params(sc)  # the bundled values fit their declaration
    names = [p.name for p in decl]
    assert len(names) == len(set(names))
    for p in decl:  # every bounded number has a stated maximum or a closed set of choices
        if p.kind in ("float", "int", "floats", "ints", "complex", "matrix"):
            assert p.hi is not None and p.lo is not None, (sc.runner, p.name)


def test_docs_page_is_generated_from_the_declarations():
    assert DOCS.read_text(encoding="utf-8") == markdown(*_all_declarations()), (
        "regenerate: python -m impctl.runners.params_doc > docs/scenario-parameters.md"
    )


# ------------------------------------------------------------------- the corpus
@pytest.mark.parametrize(
    ("scenario", "override", "needle"),
    [
        ("iot_table_8_1", "rows=[1e308, 1e308]", "expected a table"),
        ("acrobot_xin_kaneda", "gain=[1]", "expected a number"),
        ("safe_fall_humanoid7", "samples={}", "expected a list"),
        ("biped5_gait_one_step", 'a2=""', "expected a number"),
        ("roa_pendubot_1", "poles=0", "expected a list"),
        ("roa_pendubot_1", "poles=[0, -1, -2, -3]", "out of range"),
        ("roa_pendubot_1", "t_end=1e9", "out of range"),
        ("roa_pendubot_1", "t_end=inf", "finite"),
        ("roa_pendubot_1", "t_end=nan", "finite"),
        ("roa_pendubot_1", "t_end=1e308", "out of range"),
        ("roa_pendubot_1", "t_end=-1", "out of range"),
        ("roa_pendubot_1", "t_end=1e-300", "out of range"),  # shorter than any control period
        ("acrobot_swingup_impulsive", "t_end=0.0005", "out of range"),
        ("roa_pendubot_1", "v0=[1e6, 1e6]", "out of range"),
        ("iot_nmp_stable", "search.delta_n=100000000", "out of range"),
        ("iot_nmp_stable", "den=[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14]", "entries"),
        ("roa_pendubot_1", "stabilizer='nope'", "one of"),
        ("biped5_walking_closed_loop", "n_steps=1.5", "integer"),
        ("biped5_walking_closed_loop", "n_steps=100000", "out of range"),
        ("safe_fall_humanoid7", "samples=[1.5, 2]", "integer"),
        ("swb_push_recovery_1", "disturbances=[{t = 1.0}]", "required key 'velocity'"),
        ("roa_pendubot_1", "constraints=[{coordinate = 'elbow', bound = 1, x = 2}]", "unknown"),
        ("acrobot_swingup_impulsive", "impulses=true", "expected a string"),
    ],
)
def test_bad_set_values_are_refused_before_the_run(scenario, override, needle, capsys):
    assert main(["run", scenario, "--set", override]) == 2
    err = _one_line(capsys)
    assert needle in err, err


def test_unknown_set_key_lists_the_declared_ones(capsys):
    assert main(["run", "roa_pendubot_1", "--set", "t_ned=3"]) == 2
    err = _one_line(capsys)
    assert "t_end" in err and "vdot_trigger" in err  # declared, though not in the file


def test_declared_key_absent_from_the_file_can_be_set():
    sc = apply_overrides(load_scenario("roa_pendubot_1"), ["vdot_trigger=0.5"])
    assert sc.params["vdot_trigger"] == 0.5


def test_help_params_lists_every_declared_key(capsys):
    assert main(["run", "iot_nmp_unstable", "--help-params"]) == 0
    out = capsys.readouterr().out
    for p in declaration_for(load_scenario("iot_nmp_unstable").runner) or ():
        assert p.name in out
    assert "search.delta_n" in out and "1 ≤ x ≤ 500" in out


def _scenario_file(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "bad.toml"
    p.write_text('runner = "impctl.runners.roa:run_roa"\n' + body, encoding="utf-8")
    return p


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ('params = "x"\n', "[params] must be a table"),
        ("expected = [1, 2]\n", "[expected] must be a table"),
        ("name = 3\n", "'name' must be a string"),
        ("[params]\nq0 = [0.1, 0.0]\nv0 = [0.0, 0.0]\nwho = 1\n", "unknown parameter 'who'"),
        ("[params]\nv0 = [0.0, 0.0]\n", "required parameter 'q0'"),
        ('[expected.V0]\nseed = 1.0\nsource = "x"\nrtol = "abc"\n', "rtol = 'abc'"),
        ('[expected.V0]\nseed = 1.0\nsource = "x"\ntol = nan\n', "finite number >= 0"),
        ('[expected.V0]\nseed = 1.0\nsource = "x"\nop = "<"\n', "valid: '<='"),
        ('[expected.V0]\nseed = {a = 1}\nsource = "x"\n', "seed must be"),
        ("[[[\n", "malformed TOML"),
    ],
)
def test_malformed_scenario_files_give_one_line(tmp_path, body, needle, capsys):
    """Wrong structure in the file: one line, before the runner is imported."""
    path = _scenario_file(tmp_path, body)
    assert main(["run", str(path)]) == 2
    err = _one_line(capsys)
    assert needle in err, err


# ------------------------------------------------------------------------ properties
@settings(max_examples=200, deadline=None)
@given(
    lo=st.floats(-1e6, 1e6),
    width=st.floats(1e-3, 1e6),
    x=st.floats(allow_nan=True, allow_infinity=True),
)
def test_a_number_is_accepted_exactly_when_it_is_finite_and_in_range(lo, width, x):
    hi = lo + width
    p = Param("x", "float", lo=lo, hi=hi)
    ok = math.isfinite(x) and lo <= x <= hi
    try:
        validate({"x": x}, (p,), "s")
        accepted = True
    except ScenarioError as exc:
        accepted = False
        assert "\n" not in str(exc)
    assert accepted == ok


@settings(max_examples=100, deadline=None)
@given(
    value=st.one_of(
        st.text(max_size=5),
        st.booleans(),
        st.lists(st.integers(), max_size=3),
        st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
    )
)
def test_non_numbers_are_never_accepted_as_numbers(value):
    with pytest.raises(ScenarioError):
        validate({"x": value}, (Param("x", "float", lo=0.0, hi=1.0),), "s")


def test_open_bounds_exclude_their_endpoint():
    p = Param("x", "float", lo=0.0, lo_open=True, hi=1.0, hi_open=True)
    for bad in (0.0, 1.0):
        with pytest.raises(ScenarioError, match="out of range"):
            validate({"x": bad}, (p,), "s")
    validate({"x": 0.5}, (p,), "s")


def test_a_utf16_scenario_file_gives_one_line(tmp_path, capsys):
    p = _scenario_file(tmp_path, "")
    p.write_text(p.read_text(encoding="utf-8"), encoding="utf-16")
    assert main(["run", str(p)]) == 2
    assert "not UTF-8" in _one_line(capsys)


@pytest.mark.parametrize(
    "runner",
    [
        "impctl.runners.scenario:list_scenarios",
        "impctl.cli:main",
        "impctl.commands.run:run_one",  # noqa: E501
        "impctl._io:atomic_write",
    ],
)
def test_a_module_that_holds_no_runners_is_refused(tmp_path, runner, capsys):
    p = tmp_path / "x.toml"
    p.write_text(f'runner = "{runner}"\n', encoding="utf-8")
    assert main(["run", str(p)]) == 2  # refused when the file is read, before any import
    assert "not a runner module" in _one_line(capsys)
    assert os.listdir(tmp_path) == ["x.toml"]


def test_a_function_of_a_runner_module_that_is_not_a_runner_is_refused(tmp_path, capsys):
    p = tmp_path / "x.toml"
    p.write_text('runner = "impctl.runners.iot:_get"\n', encoding="utf-8")
    assert main(["run", str(p)]) == 1  # a scenario that cannot run: one line, exit 1
    assert "not a scenario runner" in _one_line(capsys)
    assert os.listdir(tmp_path) == ["x.toml"]


def test_wrong_number_of_poles_is_one_line_not_a_scipy_traceback(capsys):
    assert main(["run", "roa_pendubot_1", "--set", "poles=[-1.0, -2.0]"]) == 2
    assert "4 poles" in _one_line(capsys)


def test_step_budget_stops_a_long_run_with_a_clear_message():
    from impctl.hybrid import ZeroTorque
    from impctl.robot import load_robot
    from impctl.simulate import simulate

    robot = load_robot("acrobot")
    with pytest.raises(SimulationError, match="step budget exceeded: 500 steps"):
        simulate(robot, ZeroTorque(1), [0.1, 0.0], [0.0, 0.0], 100.0, max_samples=500)


def test_a_duration_flag_has_the_scenario_durations_range(capsys):
    """``roa-map --t-end`` takes what a scenario's ``t_end`` takes: a run too short for one
    control period is refused, not run to an empty report."""
    assert main(["roa-map", "roa_pendubot_1", "--t-end", "1e-300"]) == 2
    err = _one_line(capsys)
    assert "0.001" in err and "1000" in err, err
