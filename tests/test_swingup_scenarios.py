"""Each swing-up scenario runs and its checks are reported.

Seed claims that do not reproduce are findings of the scenario files; the tests here are their
evidence (they assert what impctl measures instead).
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import bundled_scenario_run
from impctl.runners.scenario import load_scenario, run_scenario

NAMES = [
    "pendubot_p2_swingup",
    "acrobot_swingup_rest_to_rest",
    "acrobot_swingup_impulsive",
    "acrobot_xin_kaneda",
    "acrobot_xin_kaneda_impulsive",
    "acrobot_alternate_impulsive",
]


def _run(name):
    return bundled_scenario_run(name)


@pytest.mark.parametrize("name", NAMES)
def test_scenario_loads_and_cites_sources(name):
    sc = load_scenario(name)
    assert "q0" in sc.params and "v0" in sc.params
    for spec in sc.expected.values():
        assert any(w in spec["source"] for w in ("Sec", "Eq.", "Fig.", "Theorem"))


def _checks(name):
    res, checks = _run(name)
    return res.metrics, {c.metric: c for c in checks}


def test_pendubot_p2():
    m, c = _checks("pendubot_p2_swingup")
    assert c["stabilized"].passed and c["swingup_time_s"].passed
    assert c["pumping_start_time_s"].passed


def test_xin_kaneda_continuous_reproduces():
    m, c = _checks("acrobot_xin_kaneda")
    assert all(ch.passed for ch in c.values()), c
    assert m["n_impulses"] == 0


def test_xin_kaneda_baseline_fails_from_hanging():
    """Footnote 1 of Sec. 3.3.3.2: (−π/2, 0, 0, 0) 'cannot be handled by' [3]."""
    from impctl.runners.scenario import apply_overrides

    sc = apply_overrides(
        load_scenario("acrobot_xin_kaneda"), ["q0=[-1.5707963267948966, 0.0]", "t_end=10.0"]
    )
    res, _ = run_scenario(sc)
    assert not res.metrics["switched_to_linear"]
    assert res.metrics["max_continuous_torque_Nm"] < 1e-6  # it never leaves the equilibrium


def test_xin_kaneda_impulsive_time_and_stability():
    m, c = _checks("acrobot_xin_kaneda_impulsive")
    assert c["swingup_time_s"].passed and c["stabilized"].passed
    assert m["n_impulses"] > 0


def test_xin_kaneda_impulsive_S2_has_points_below_V0():
    """Appendix A for (3.65): S2 is not empty below V(x0), and (3.64) fails there (finding)."""
    m, c = _checks("acrobot_xin_kaneda_impulsive")
    assert m["V0"] == pytest.approx(1185.5, abs=0.1)
    below = [p for p in m["S2_points"] if p["below_V0"]]
    assert len(below) == 2
    for p in below:
        assert p["V"] == pytest.approx(714.18, abs=0.01) and p["V"] < m["V0"]
        assert abs(p["q"][1]) == pytest.approx(2.909, abs=1e-3)  # the folded equilibria
        assert p["va_qa3"] == pytest.approx(-15.98, abs=0.01)  # θ̇2·θ2⁽³⁾ < 0: (3.64) fails
    assert not c["S2_empty_below_V0"].passed and not c["theorem_3_4_1_condition_holds"].passed


def test_alternate_theorem_check():
    m, c = _checks("acrobot_alternate_impulsive")
    assert c["S2_empty_below_V0"].passed and c["theorem_3_4_1_condition_holds"].passed


def test_alternate_never_captures():
    """(3.69) with (3.71): E stays below E_des, no hand-over to the linear controller (finding)."""
    m, c = _checks("acrobot_alternate_impulsive")
    assert m["status"] == "finished" and not m["switched_to_linear"] and not m["stabilized"]
    assert m["swingup_time_s"] is None or np.isnan(m["swingup_time_s"])
    assert m["max_continuous_torque_Nm"] > 15.0 * 1.1
    assert m["S2_empty_below_V0"]  # the alternate law's Appendix A check holds (unlike D)


def test_acrobot_impulsive_pumping_under_hold():
    """Sec. 3.3.3.2 under 'hold' (θ̈2 = 0 between impulses): 3 pumping impulses, not 5.

    The first impulse sets θ̇2 = 3 rad/s at t = 0; each later one fires when |θ2| = γ = 60°.
    Three suffice to exceed E_des, and the brake follows at 1.173 s (seed 2.42 s); the energy
    after braking then needs 8 rest-to-rest maneuvers (seed 1) and the hand-over is at 8.04 s.
    """
    m, c = _checks("acrobot_swingup_impulsive")
    assert m["n_pumping_impulses"] == 3
    assert m["energy_after_pumping_J"] == pytest.approx(76.49, abs=0.01)
    assert m["energy_after_pumping_J"] > m["E_des_J"]
    assert m["brake_time_s"] == pytest.approx(1.1727, abs=1e-3)
    assert m["n_rest_to_rest"] == 8
    assert m["swingup_time_s"] == pytest.approx(8.036, abs=1e-2)
    assert not c["n_pumping_impulses"].passed and not c["brake_time_s"].passed


def test_acrobot_impulsive_swings_up_from_hanging():
    m, c = _checks("acrobot_swingup_impulsive")
    assert c["stabilized"].passed and c["E_des_J"].passed


@pytest.mark.slow
def test_acrobot_rest_to_rest_runs():
    m, c = _checks("acrobot_swingup_rest_to_rest")
    assert "swingup_time_s" in m and c["E_des_J"].passed
