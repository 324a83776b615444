import json
import math

import numpy as np
import pytest

from conftest import bundled_scenario_run
from impctl.cli import main
from impctl.errors import ImpctlError, SystemDescriptionError
from impctl.iot import discrete_equivalent, discrete_equivalent_tf, search_switching_parameters
from impctl.iot._validate import tf_to_state_space
from impctl.runners.scenario import load_scenario


@pytest.mark.parametrize(
    "num,den,match",
    [
        ([1.0, 2.0, 3.0], [1.0, 2.0], "strictly proper"),
        ([1.0, 2.0], [1.0, 3.0], "strictly proper"),
        ([[1.0, 2.0], [1.0, 0.0]], [1.0, 2.0, 3.0], "SISO"),
        ([0.0], [1.0, 2.0], "numerator is zero"),
        ([1.0], [0.0, 0.0], "denominator is zero"),
    ],
)
def test_bad_transfer_functions(num, den, match):
    with pytest.raises(SystemDescriptionError, match=match):
        discrete_equivalent_tf(num, den, 0.5, 0.5)


def test_non_siso_state_space():
    a = -np.eye(3)
    with pytest.raises(SystemDescriptionError, match="SISO"):
        discrete_equivalent(a, np.ones((3, 2)), np.ones((1, 3)), 0.5, 0.5)
    with pytest.raises(SystemDescriptionError, match="SISO"):
        discrete_equivalent(a, np.ones((3, 1)), np.ones((2, 3)), 0.5, 0.5)


@pytest.mark.parametrize("delta", [0.0, -1.0, math.inf, math.nan])
def test_bad_delta(delta):
    with pytest.raises(SystemDescriptionError, match="delta"):
        discrete_equivalent_tf([1.0], [1.0, 1.0], delta, 0.5)


@pytest.mark.parametrize("p", [0.0, 1.0, -0.2, 1.5, math.nan])
def test_bad_p(p):
    with pytest.raises(SystemDescriptionError, match=r"open interval \(0, 1\)"):
        discrete_equivalent_tf([1.0], [1.0, 1.0], 0.5, p)


def test_no_demp_raises_specific_error():
    a, b, c = tf_to_state_space([1.0, -1.0], [1.0, 3.0, 2.0])
    with pytest.raises(SystemDescriptionError, match="no DEMP"):
        search_switching_parameters(a, b, c, deltas=[1e-3], ps=[0.5])
    assert issubclass(SystemDescriptionError, ImpctlError)
    assert issubclass(SystemDescriptionError, ValueError)


def test_cli_de_prints_and_writes_json(tmp_path, capsys):
    out = tmp_path / "sub" / "de.json"
    rc = main(
        [
            "iot",
            "de",
            "--num",
            "10",
            "-10",
            "0",
            "--den",
            "1",
            "12",
            "21",
            "10",
            "--delta",
            "0.75",
            "--p",
            "0.75",
            "--json",
            str(out),
        ]
    )
    assert rc == 0
    data = json.loads(out.read_text())
    assert set(data) >= {"B_bar", "zeros", "gain", "minimum_phase"}
    assert data["minimum_phase"] is True
    assert data["gain"] == pytest.approx(-0.17, abs=5e-3)  # Eq. (8.53)
    assert sorted(z[0] for z in data["zeros"]) == pytest.approx([-110.22, -0.28], abs=0.01)
    assert "minimum phase: yes" in capsys.readouterr().out
    assert [p.name for p in out.parent.iterdir()] == ["de.json"]  # no temp file left


@pytest.mark.parametrize(
    "argv,match",
    [
        (
            ["--num", "1", "2", "3", "--den", "1", "2", "--delta", "1", "--p", "0.5"],
            "strictly proper",
        ),
        (["--num", "1", "--den", "1", "2", "--delta", "0", "--p", "0.5"], "delta"),
        (["--num", "1", "--den", "1", "2", "--delta", "1", "--p", "1.5"], "open interval"),
    ],
)
def test_cli_de_errors_exit_2_with_one_line(argv, match, capsys):
    rc = main(["iot", "de", *argv])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("impctl: ") and match in err
    assert err.count("\n") == 1


def test_cli_search(tmp_path, capsys):
    out = tmp_path / "s.json"
    rc = main(
        [
            "iot",
            "search",
            "--num",
            "1",
            "-15",
            "1",
            "-15",
            "--den",
            "1",
            "-1",
            "1",
            "-11",
            "10",
            "--stabilise",
            "--delta-min",
            "0.2",
            "--delta-max",
            "1.0",
            "--delta-n",
            "5",
            "--p-n",
            "5",
            "--json",
            str(out),
        ]
    )
    assert rc == 0
    data = json.loads(out.read_text())
    assert data["n_feasible"] > 0 and data["regions"] and data["tradeoff"]
    assert "region 1" in capsys.readouterr().out


def test_cli_search_no_demp_exit_2(capsys):
    rc = main(
        [
            "iot",
            "search",
            "--num",
            "1",
            "-1",
            "--den",
            "1",
            "3",
            "2",
            "--delta-min",
            "0.001",
            "--delta-max",
            "0.002",
            "--delta-n",
            "2",
        ]
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert "no DEMP" in err and err.count("\n") == 1


def test_cli_search_unstable_without_stabilise_exit_2(capsys):
    rc = main(["iot", "search", "--num", "1", "--den", "1", "-1", "--delta-n", "2", "--p-n", "2"])
    assert rc == 2
    assert "not Hurwitz" in capsys.readouterr().err


SCENARIOS = [
    "iot_example_8_2_1",
    "iot_table_8_1",
    pytest.param("iot_nmp_stable", marks=pytest.mark.slow),
    "iot_nmp_unstable",
]


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenarios_reproduce_the_seed(name, tmp_path):
    sc = load_scenario(name)
    assert sc.runner.startswith("impctl.runners.iot:")
    for spec in sc.expected.values():
        assert any(k in spec["source"] for k in ("Eq.", "Table", "Fig.", "Sec."))
    result, checks = bundled_scenario_run(name)  # one run per session, shared
    json.dumps(result.metrics)
    failed = [c for c in checks if not c.passed]
    assert not failed, failed
    if name in ("iot_example_8_2_1", "iot_nmp_stable"):
        png = tmp_path / "fig.png"
        result.plot(png)
        assert png.stat().st_size > 10_000
