"""Each swing-up scenario runs and its checks are reported; seed claims that do not reproduce
are strict xfails with the evidence."""

from __future__ import annotations

import pytest

from impctl.scenario import load_scenario, run_scenario

NAMES = ["pendubot_p2_swingup", "acrobot_swingup_rest_to_rest", "acrobot_swingup_impulsive",
         "acrobot_xin_kaneda", "acrobot_xin_kaneda_impulsive", "acrobot_alternate_impulsive"]

_cache: dict[str, tuple] = {}


def _run(name):
    if name not in _cache:
        _cache[name] = run_scenario(load_scenario(name))
    return _cache[name]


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
    from impctl.scenario import apply_overrides

    sc = apply_overrides(load_scenario("acrobot_xin_kaneda"),
                         ["q0=[-1.5707963267948966, 0.0]", "t_end=10.0"])
    res, _ = run_scenario(sc)
    assert not res.metrics["switched_to_linear"]
    assert res.metrics["max_continuous_torque_Nm"] < 1e-6  # it never leaves the equilibrium


def test_xin_kaneda_impulsive_time_and_stability():
    m, c = _checks("acrobot_xin_kaneda_impulsive")
    assert c["swingup_time_s"].passed and c["stabilized"].passed
    assert m["n_impulses"] > 0


@pytest.mark.xfail(strict=True, reason=(
    "Appendix A for Eq. (3.65) does not reproduce: S2 has two points (pre-images of the folded "
    "equilibria θ2 = ±2.909 rad, which satisfy A.1) with V = 714.2 < V(x0) = 1185.5 and "
    "θ̇2·θ2⁽³⁾ = −16.0 < 0, so condition (3.64) fails; the seed says S2 is empty"))
def test_xin_kaneda_impulsive_theorem_check():
    m, c = _checks("acrobot_xin_kaneda_impulsive")
    assert c["S2_empty_below_V0"].passed and c["theorem_3_4_1_condition_holds"].passed


def test_alternate_theorem_check():
    m, c = _checks("acrobot_alternate_impulsive")
    assert c["S2_empty_below_V0"].passed and c["theorem_3_4_1_condition_holds"].passed


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "Sec. 3.4.3.2 (7.33 s, ≈15 N·m) does not reproduce with the gains (3.71): E creeps to "
    "E_des (47.7 J at 20 s); see the scenario metrics for the measured time and torque"))
def test_alternate_reproduces_seed_time():
    m, c = _checks("acrobot_alternate_impulsive")
    assert c["swingup_time_s"].passed and c["max_continuous_torque_Nm"].passed


@pytest.mark.xfail(strict=True, reason=(
    "Sec. 3.3.3.2 does not reproduce: with the torque between pumping impulses unstated, τ = 0 "
    "stalls (elbow max 28.6° < γ = 60°) and the holding choice gives 3 pumping impulses, not 5, "
    "and a brake at ≈1.2 s, not 2.42 s"))
def test_acrobot_impulsive_reproduces_timeline():
    m, c = _checks("acrobot_swingup_impulsive")
    assert c["n_pumping_impulses"].passed and c["brake_time_s"].passed


def test_acrobot_impulsive_swings_up_from_hanging():
    m, c = _checks("acrobot_swingup_impulsive")
    assert c["stabilized"].passed and c["E_des_J"].passed


@pytest.mark.slow
def test_acrobot_rest_to_rest_runs():
    m, c = _checks("acrobot_swingup_rest_to_rest")
    assert "swingup_time_s" in m and c["E_des_J"].passed
