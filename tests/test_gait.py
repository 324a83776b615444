"""Chapter 7: energy-conserving gaits — conditions, solvers, zero work, no impact, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from impctl.cli import main
from impctl.errors import GaitError
from impctl.gait.conditions import check_step, swing_contact_point
from impctl.gait.five_dof import evaluate_gait, interchanged_robot
from impctl.gait.impact import touchdown_impact
from impctl.gait.motion import constrained_motion
from impctl.gait.solve import (
    design_one_step,
    design_two_step,
    solve_a5_G_symmetric,
)
from impctl.gait.swb_gait import swb_gait_step, with_com
from impctl.gait.three_link import no_gait_evidence
from impctl.gait.trajectory_family import GaitStep, SinusoidalJoint, five_dof_step, swb_step
from impctl.robot import load_robot
from impctl.runners.scenario import load_scenario, run_scenario

SDOT = math.radians(-100.0)


@pytest.fixture(scope="module")
def biped5():
    return load_robot("biped5")


@pytest.fixture(scope="module")
def one_step(biped5):
    return design_one_step(biped5)


@pytest.fixture(scope="module")
def one_step_eval(one_step):
    return evaluate_gait(one_step, SDOT)


# ------------------------------------------------------------------ solvers vs the seed
def test_a5_G_closed_form_and_erratum():
    a5, G = solve_a5_G_symmetric(math.pi / 4)
    assert a5 == pytest.approx(-1.683, abs=5e-4)
    assert G == pytest.approx(-0.379, abs=5e-4)  # Eq. (7.45) prints -0.739 (a transposition)
    assert abs(G - (-0.739)) > 0.3


def test_printed_G_violates_7_41_and_7_43():
    """With the printed 𝒢 = −0.739 neither (7.41) nor (7.43) holds."""
    st = five_dof_step(math.pi / 4, 1.2, 0.0, -1.2, -1.683, 0.308, -0.55, 0.008, -0.739)
    th5 = st.joints[3]
    assert abs(th5.value(st.s_i) - (math.pi - st.s_i)) > 0.1
    assert abs(th5.d1(st.s_f) - 1.0) > 1.0


def test_one_step_design_reproduces_eq_7_45(one_step):
    p = one_step.parameters()
    assert p["a4"] == -p["a2"] == -1.2
    for k, v in dict(a5=-1.683, G=-0.379, A=0.308, E=0.008).items():
        assert p[k] == pytest.approx(v, abs=5e-4), k


def test_two_step_design_reproduces_eq_7_55_7_56(biped5):
    p = design_two_step(biped5).parameters()
    printed = dict(
        a5=-1.267,
        G=-0.321,
        A=0.261,
        E=-0.059,
        a2_hat=2.176,
        a3_hat=0.435,
        a4_hat=-1.741,
        a5_hat=-2.288,
        G_hat=-0.321,
        A_hat=0.276,
        E_hat=-0.073,
    )
    for k, v in printed.items():
        assert p[k] == pytest.approx(v, abs=1e-3), k
    assert p["beta_hat"] / math.pi == pytest.approx(0.172, abs=1e-3)


def test_dissimilar_design_reproduces_eq_7_57_7_58():
    r = load_robot("biped5_dissimilar")
    p = design_two_step(r, interchanged_robot(r), a4=-0.8, C=-0.55).parameters()
    printed = dict(
        a5=-2.236,
        G=-0.458,
        A=0.364,
        E=-0.013,
        a2_hat=0.567,
        a3_hat=0.213,
        a4_hat=-0.850,
        a5_hat=-1.292,
        G_hat=-0.458,
        A_hat=0.223,
        E_hat=0.152,
    )
    for k, v in printed.items():
        assert p[k] == pytest.approx(v, abs=1e-3), k
    assert p["beta_hat"] / math.pi == pytest.approx(0.353, abs=1e-3)


@pytest.mark.parametrize(
    "name,a4,C,derived,printed",
    [
        ("biped5", -1.5, -0.5, -0.281, -0.293),
        ("biped5_dissimilar", -0.8, -0.55, -0.686, -0.671),
    ],
)
def test_C_hat_follows_from_eq_7_52(name, a4, C, derived, printed):
    """(7.52) with the printed a3, C, beta, beta_hat gives C_hat = -0.281 / -0.686, not the
    printed -0.293 / -0.671 of (7.56)/(7.58) (a finding of the two-step gait scenarios)."""
    r = load_robot(name)
    p = design_two_step(r, interchanged_robot(r), a4=a4, C=C).parameters()
    assert p["C_hat"] == pytest.approx(derived, abs=1e-3)
    assert abs(p["C_hat"] - printed) > 1e-2


def test_interchanged_robot(biped5):
    """Similar legs: the interchange is the same robot; dissimilar: Table 7.3's second step."""
    q = np.random.default_rng(2).uniform(-1, 1, 5)
    assert np.allclose(interchanged_robot(biped5).mass_matrix(q), biped5.mass_matrix(q), atol=1e-14)
    rd = interchanged_robot(load_robot("biped5_dissimilar"))
    z = np.zeros(5)
    assert rd.frame_placement(z, "knee_stance").translation[2] == pytest.approx(0.4)
    assert rd.frame_placement(z, "hip_torso").translation[2] == pytest.approx(1.0)
    # Table 7.3, 2nd step: l1 = 0.4, l2 = 0.6, l4 = 0.4, l5 = 0.6
    assert rd.frame_placement(z, "knee_swing").translation[2] == pytest.approx(0.6)
    assert rd.frame_placement(z, "swing_foot").translation[2] == pytest.approx(0.0, abs=1e-12)


# ------------------------------------------------------------------ conditions, both sides
def test_conditions_hold_on_the_gait(one_step_eval):
    for ev in one_step_eval.steps:
        assert all(ev.conditions.satisfied(1e-9).values())


def test_each_condition_detects_its_violation(biped5, one_step):
    m = constrained_motion(biped5, one_step.steps[0], SDOT, n_samples=11)
    qi, vi, qf, vf = m.q[0], m.v[0], m.q[-1], m.v[-1]
    base = check_step(biped5, qi, vi, qf, vf).satisfied(1e-9)
    assert all(base.values())
    # (7.2): move the torso at the end
    bad_q = qf.copy()
    bad_q[2] += 0.05
    assert not check_step(biped5, qi, vi, bad_q, vf).satisfied(1e-9)["eq_7_2"]
    # (7.3): change the torso's absolute velocity at the end (the foot does not move)
    qs, vs = biped5.to_seed(qf, vf)
    vs[2] += 0.1
    bad_v = biped5.from_seed(qs, vs)[1]
    s = check_step(biped5, qi, vi, qf, bad_v).satisfied(1e-9)
    assert not s["eq_7_3"] and s["eq_7_4"]
    # (7.4): swing knee moving at touchdown
    bad_v = vf.copy()
    bad_v[4] += 0.1
    assert not check_step(biped5, qi, vi, qf, bad_v).satisfied(1e-9)["eq_7_4"]


def test_swb_conditions_and_arc_contact():
    r = load_robot("swb_ch7")
    m, cond = swb_gait_step(r, 0.0, math.radians(45.0))
    assert all(cond.satisfied(1e-9).values())
    # the arc contact point moves at R psi_dot (Eq. 7.17)
    q, v = m.q[len(m.q) // 3], m.v[len(m.q) // 3]
    _, vel = swing_contact_point(r, q, v)
    assert vel[0] == pytest.approx(0.635 * v[2], abs=1e-12)
    assert vel[1] == pytest.approx(0.0, abs=1e-12)
    bad = m.v[-1].copy()
    bad[2] = 0.2
    assert not check_step(r, m.q[0], m.v[0], m.q[-1], bad).satisfied(1e-9)["eq_7_4"]


# ------------------------------------------------------------------ zero work, no impact
def test_zero_work_every_step(one_step_eval):
    for ev in one_step_eval.steps:
        m = ev.motion
        assert abs(m.work) <= 1e-6 * m.work_abs
        assert m.work_abs > 1.0  # the actuators do work, it just sums to zero
        assert np.max(np.abs(m.tau_passive)) < 1e-9  # the passive ankle stays torque-free


def test_work_detects_a_non_conserving_step(biped5, one_step):
    """A torso offset b3 = 0.2 rad ≠ kπ breaks (7.39): net work, and the check sees it.

    (Any a_j, amplitudes with b_j = kπ conserve energy: the work is zero by symmetry alone.)
    """
    j = one_step.steps[0].joints
    st = GaitStep(
        (j[0], SinusoidalJoint(j[1].a, 0.2, j[1].amp, j[1].freq), j[2], j[3]),
        math.pi / 8,
        -math.pi / 8,
    )
    m = constrained_motion(biped5, st, SDOT)
    assert m.completed
    energy_change = biped5.energy(m.q[-1], m.v[-1]) - biped5.energy(m.q[0], m.v[0])
    assert m.work == pytest.approx(energy_change, rel=1e-8, abs=1e-9)
    assert abs(m.work) > 1e-3 * m.work_abs


def test_no_impact_by_contact_impulse(one_step_eval, biped5):
    for ev in one_step_eval.steps:
        assert np.max(np.abs(ev.impact.impulse)) < 1e-9
        assert ev.impact.velocity_change < 1e-9
        assert ev.interchange_residual < 1e-9
    # a foot arriving with velocity is hit: impulse and energy loss
    m = one_step_eval.steps[0].motion
    v = m.v[-1].copy()
    v[4] += 0.5
    imp = touchdown_impact(biped5, m.q[-1], v)
    assert np.max(np.abs(imp.impulse)) > 1e-2 and imp.energy_loss > 1e-3


def test_two_step_gaits_zero_work_no_impact():
    rd = load_robot("biped5_dissimilar")
    d = design_two_step(rd, interchanged_robot(rd), a4=-0.8, C=-0.55)
    metrics = evaluate_gait(d, math.radians(-130.0)).metrics()
    assert metrics["zero_work"] and metrics["no_impact"] and metrics["steps_completed"]
    assert abs(metrics["c_mt"]) < 1e-9


def test_swing_foot_grazes_at_mid_step(biped5, one_step, one_step_eval):
    """Phi(0) = (0, 0, 0, pi, pi): the swing foot is on the ground, moving (the seed: no scuff)."""
    assert not one_step_eval.metrics()["no_scuffing"]
    st = one_step.steps[0]
    q, v = biped5.from_seed(st.phi(0.0), st.dphi(0.0) * SDOT)
    p, vel = swing_contact_point(biped5, q, v)
    assert abs(p[1]) < 1e-12 and abs(vel[0]) > 0.5


# ------------------------------------------------------------------ SWB and three-link
def test_swb_sweep_claim():
    """Fig. 7.3: A <= 0.06 steps. With Appendix B's torso COM the threshold is ~0.145."""
    r = load_robot("swb_ch7")
    for A in (0.06, 0.04, 0.0):
        assert constrained_motion(r, swb_step(math.radians(22.5), A), math.radians(45), 5).completed
    assert not constrained_motion(
        r, swb_step(math.radians(22.5), 0.2), math.radians(45), 5
    ).completed


def test_swb_appendix_b_torso_com_steps_at_A_010():
    """Fig. 7.3 says A = 0.10 fails; with Appendix B's torso COM (0.150 m) it completes."""
    r = load_robot("swb_ch7")
    assert constrained_motion(r, swb_step(math.radians(22.5), 0.10), math.radians(45), 5).completed


def test_swb_whatif_torso_com_reproduces_fig_7_3():
    """With the torso COM 0.307 m from the hip, A = 0.10 and 0.08 fail and A <= 0.06 steps."""
    alt = with_com(load_robot("swb_ch7"), "torso_link", (0.0, 0.0, -0.307))
    res = {
        A: constrained_motion(alt, swb_step(math.radians(22.5), A), math.radians(45), 5).completed
        for A in (0.10, 0.08, 0.06, 0.0)
    }
    assert res == {0.10: False, 0.08: False, 0.06: True, 0.0: True}


@pytest.mark.slow
def test_swb_gait_variant_torso_com_at_d_t():
    """The scenario's variant (COM 0.307 m from the hip) reproduces every check of Fig. 7.3; the
    default (Appendix B as printed) misses exactly the threshold checks (its findings)."""
    from conftest import bundled_scenario_run

    _, vchecks = bundled_scenario_run("swb_gait", "torso_com_at_d_t")
    assert all(c.passed for c in vchecks), [c for c in vchecks if not c.passed]
    res, checks = bundled_scenario_run("swb_gait")
    missed = {c.metric for c in checks if not c.passed}
    assert missed == {"completes_step_A_0_10", "completes_step_A_0_08", "critical_A"}
    assert res.metrics["critical_A"] == pytest.approx(0.145, abs=1e-3)
    assert res.metrics["critical_A_torso_com_at_d_t"] == pytest.approx(0.0778, abs=1e-3)


def test_three_link_impossibility():
    ev = no_gait_evidence(load_robot("biped3_pointfoot"))
    assert np.all(ev.min_singular_values > 1e-3)  # (7.31) forces theta_dot^f = 0
    assert not ev.gait_possible
    # the torso shifts the COM oddly: consecutive margins sum to twice the upright one (< 0)
    assert np.allclose(
        ev.com_margin_start + ev.com_margin_next,
        2 * np.interp(0.0, ev.torso_leans, ev.com_margin_start),
        atol=1e-9,
    )


def test_bad_inputs():
    r = load_robot("biped5")
    with pytest.raises(GaitError):
        five_dof_step(0.0, 1.2, 0, -1.2, -1.6, 0.3, -0.5, 0.0, -0.3)
    with pytest.raises(GaitError):
        constrained_motion(r, design_one_step(r).steps[0], +1.0)  # wrong direction
    with pytest.raises(GaitError):
        design_two_step(r, c_v=-1.0)


# ------------------------------------------------------------------ scenarios and CLI
@pytest.mark.parametrize(
    "name",
    [
        "biped3_no_gait",
        "biped5_gait_one_step",
        "biped5_gait_two_step",
        "biped5_dissimilar_gait_two_step",
    ],
)
def test_scenarios_run(name, tmp_path):
    sc = load_scenario(name)
    res, checks = run_scenario(sc)
    by = {c.metric: c for c in checks}
    known_findings = {"no_scuffing", "C_hat"}
    for c in checks:
        if c.metric not in known_findings:
            assert c.passed, (c.metric, c.seed, c.value)
    if "no_scuffing" in by:
        assert not by["no_scuffing"].passed
    res.plot(tmp_path / "fig.png")
    assert (tmp_path / "fig.png").stat().st_size > 1000


def test_swb_scenario(tmp_path):
    from conftest import bundled_scenario_run

    res, checks = bundled_scenario_run("swb_gait")
    failed = {c.metric for c in checks if not c.passed}
    assert failed == {"completes_step_A_0_10", "completes_step_A_0_08", "critical_A"}
    assert 0.06 < res.metrics["critical_A_torso_com_at_d_t"] < 0.08
    res.plot(tmp_path / "swb.png")


def test_cli_gait_design_default(tmp_path, capsys):
    out = tmp_path / "g.json"
    assert main(["gait", "design", "biped5", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["a5"] == pytest.approx(-1.683, abs=5e-4)
    assert data["G"] == pytest.approx(-0.379, abs=5e-4)
    assert data["A"] == pytest.approx(0.308, abs=5e-4)
    assert data["E"] == pytest.approx(0.008, abs=5e-4)
    assert data["inputs"] == dict(beta_deg=45.0, a2=1.2, a3=0.0, C=-0.55, sdot_deg=-100.0)
    assert "eq_7_4_no_impact_m_s" in capsys.readouterr().out
    assert not list(tmp_path.glob(".g.json.*"))  # the temporary file was replaced


def test_cli_two_step_and_errors(tmp_path, capsys):
    out = tmp_path / "g2.json"
    assert (
        main(
            [
                "gait",
                "design",
                "biped5",
                "--kind",
                "two_step",
                "--a3",
                "-0.3",
                "--a4",
                "-1.5",
                "--C",
                "-0.5",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    assert json.loads(out.read_text())["beta_hat_over_pi"] == pytest.approx(0.172, abs=1e-3)
    assert main(["gait", "design", "biped3_pointfoot"]) == 2
    assert main(["gait", "design", "biped5", "--cv", "2"]) == 2
    (tmp_path / "afile").write_text("x")  # a path under a file (missing folders are created)
    assert main(["gait", "design", "biped5", "--json", str(tmp_path / "afile" / "x.json")]) == 2
    assert main(["gait", "design", "nonexistent_robot"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("impctl:") == 4
