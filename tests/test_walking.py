"""Closed-loop walking of the five-dof biped (beyond the seed): impctl.gait.walking."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from conftest import bundled_scenario_run
from impctl.errors import GaitError
from impctl.gait.impact import touchdown_impact
from impctl.gait.motion import constrained_motion
from impctl.gait.solve import GaitDesign, design_one_step
from impctl.gait.trajectory_family import swb_step
from impctl.gait.walking import G_ACC, RollingArcContact, WalkResult, perturbed_masses, walk
from impctl.robot import load_robot

SDOT = math.radians(-100.0)  # Sec. 7.4.4
R_SWB = 0.635  # SWB arc-foot radius, Table 7.1


@pytest.fixture(scope="module")
def biped5():
    return load_robot("biped5")


@pytest.fixture(scope="module")
def design(biped5):
    return design_one_step(biped5, math.pi / 4, 1.2, 0.0, -0.55)  # Eq. (7.45)


@pytest.fixture(scope="module")
def nominal(design) -> WalkResult:
    return walk(design, SDOT, n_steps=10, omega=120.0)


@pytest.fixture(scope="module")
def heavy(biped5, design) -> WalkResult:
    return walk(design, SDOT, n_steps=10, plants=[perturbed_masses(biped5, 1.01)], omega=120.0)


@pytest.mark.slow
def test_nominal_walk_completes_ten_steps_on_the_gait(nominal: WalkResult, design) -> None:
    assert nominal.steps_completed == 10 and nominal.stop_reason == "steps done"
    s_f = design.steps[0].s_f
    for r in nominal.steps:
        # every touchdown at the designed end of the step, none at the mid-step graze
        assert abs(r.touchdown_theta1 - s_f) < 1e-6
        assert abs(r.touchdown_height) < 1e-9
        assert r.max_tracking_error < 1e-6
    # the mid-step graze is there (foot height ~ 0 away from the step's ends) ...
    assert min(r.min_mid_height for r in nominal.steps) < 1e-5
    # ... and on the gait there is no impact: losses and net work vanish, speed is kept
    assert max(nominal.impact_losses()) < 1e-9
    assert abs(nominal.cost_of_transport()) < 1e-6
    assert nominal.steps[-1].sdot_minus == pytest.approx(SDOT, abs=1e-5)


@pytest.mark.slow
def test_mass_error_slows_the_walk_down(heavy: WalkResult) -> None:
    assert heavy.steps_completed == 10
    losses = heavy.impact_losses()
    assert min(losses) > 1e-5  # real impacts now
    assert all(r.net_work < 0.0 for r in heavy.steps)  # actuators absorb energy every step
    sd = [abs(r.sdot_minus) for r in heavy.steps]
    assert all(b < a for a, b in zip(sd, sd[1:]))
    assert abs(heavy.cost_of_transport()) < 0.005


def test_perturbed_masses_scales_every_link(biped5) -> None:
    p = perturbed_masses(biped5, 1.01)
    assert p.total_mass == pytest.approx(1.01 * biped5.total_mass, rel=1e-12)
    q = np.array([0.1, -0.2, 0.3, 0.4, -0.5])
    assert not np.allclose(p.mass_matrix(q), biped5.mass_matrix(q))
    with pytest.raises(GaitError):
        perturbed_masses(biped5, -1.0)
    with pytest.raises(GaitError):
        perturbed_masses(biped5, 1.01, links=["no_such_link"])


def _angular_momentum_about(model, data, qe, ve, point) -> float:
    """y-component of the whole system's angular momentum about a world point."""
    pin.computeCentroidalMomentum(model, data, qe, ve)
    h = data.hg
    c = data.com[0]
    lin = np.array(h.linear)
    ang = np.array(h.angular) + np.cross(c - point, lin)
    return float(ang[1])


def test_impact_stops_the_foot_and_conserves_angular_momentum(biped5, design) -> None:
    """Plastic impact: J q̇⁺ = 0 and momentum about the new contact point is conserved."""
    m = constrained_motion(biped5, design.steps[0], SDOT, n_samples=51)
    rng = np.random.default_rng(5)
    root = pin.JointModelComposite(2)
    root.addJoint(pin.JointModelPX())
    root.addJoint(pin.JointModelPZ())
    model = pin.buildModelFromXML(biped5.urdf_text, root, mimic=False)
    data = model.createData()
    fid = model.getFrameId("swing_foot")
    for _ in range(5):
        v_minus = m.v[-1] + 0.3 * rng.standard_normal(5)
        imp = touchdown_impact(biped5, m.q[-1], v_minus)
        qe = np.concatenate(([0.0, 0.0], m.q[-1]))
        ve_m = np.concatenate(([0.0, 0.0], v_minus))
        ve_p = np.concatenate((imp.base_velocity_plus, imp.v_plus))
        pin.forwardKinematics(model, data, qe, ve_p)
        pin.updateFramePlacements(model, data)
        foot = np.array(data.oMf[fid].translation)
        v_foot = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
        assert np.max(np.abs(np.array(v_foot)[[0, 2]])) < 1e-10  # contact constraint
        L_m = _angular_momentum_about(model, data, qe, ve_m, foot)
        L_p = _angular_momentum_about(model, data, qe, ve_p, foot)
        assert L_p == pytest.approx(L_m, abs=1e-10 * max(1.0, abs(L_m)))
        # kinetic energy lost, as reported
        M = pin.crba(model, data, qe)
        M = np.triu(M) + np.triu(M, 1).T
        loss = 0.5 * ve_m @ M @ ve_m - 0.5 * ve_p @ M @ ve_p
        assert imp.energy_loss == pytest.approx(loss, abs=1e-12)
        assert imp.energy_loss >= -1e-12


def test_interchange_keeps_the_post_impact_energy(heavy: WalkResult) -> None:
    """Energy after the relabelling = energy before the impact − the impact loss.

    The relabelled model puts the new stance foot on the ground: if it touched down at height
    h (the tracking error, when the angle branch of the guard fires), the potential drops by
    m g h.
    """
    mg = heavy.mass * G_ACC
    for a, b in zip(heavy.steps, heavy.steps[1:]):
        expected = a.energy_touchdown - a.impact.energy_loss - mg * a.touchdown_height
        assert b.energy_start == pytest.approx(expected, abs=1e-9)


def test_cost_of_transport_recomputed_from_the_trajectory(heavy: WalkResult) -> None:
    """C_mt (energy balance) = ∫ Σ τ_j q̇_j dt / (m g d) by quadrature and forward kinematics."""
    tr = heavy.traj
    plant = heavy.system.plants[0]
    work = 0.0
    work_abs = 0.0
    for r in heavy.steps:
        sel = (tr.t >= r.t_start) & (tr.t <= r.t_touchdown)
        idx = np.nonzero(sel)[0]
        # drop the relabelled sample at t_start of the previous step's touchdown (pre-impact)
        idx = [
            i
            for i in idx
            if not (tr.t[i] == r.t_start and i + 1 < len(tr.t) and tr.t[i + 1] == r.t_start)
        ]
        t = tr.t[idx]
        P = np.sum(tr.tau[idx] * tr.v[idx][:, plant.active_idx], axis=1)
        work += float(np.trapezoid(P, t))
        work_abs += float(np.trapezoid(np.abs(P), t))
    d = 0.0
    for ev in tr.events:  # the touchdown impulses: the swing foot's x at the pre-impact state
        d += float(plant.frame_placement(ev.q, "swing_foot").translation[0])
    assert len(tr.events) == heavy.steps_completed
    cot = work / (plant.total_mass * G_ACC * d)
    assert d == pytest.approx(heavy.distance, rel=1e-9)
    assert abs(work - heavy.net_work) < 1e-5 * work_abs
    assert cot == pytest.approx(heavy.cost_of_transport(), rel=0.02)


@pytest.mark.parametrize("name", ["biped5_walking_closed_loop", "swb_walking_closed_loop"])
def test_scenario_checks_pass(name: str) -> None:
    result, checks = bundled_scenario_run(name)
    assert all(c.passed for c in checks), [c for c in checks if not c.passed]
    m = result.metrics
    assert m["zero_dynamics_work_ratio_mass_error"] < 1e-9
    # Eq. (1.1)'s work: energy balance vs quadrature of the recorded power
    assert m["work_balance_residual_J"] < 1e-5 * m["absolute_work_J"]
    if name.startswith("biped5"):
        assert m["steps_completed_mass_error_omega_low"] < 10  # the low-gain controller stalls
    assert result.plot is not None and result.animate is not None


# ---- Synthetic-Wheel Biped: rolling arc feet ----------------------------------------------


@pytest.fixture(scope="module")
def swb():
    return load_robot("swb_ch7")


@pytest.mark.slow
def test_swb_walk_completes_ten_steps_without_impacts(swb) -> None:
    step = swb_step(math.radians(22.5), 0.0)  # Eqs. (7.26)-(7.27), A = 0 (Figs. 7.4-7.5)
    res = walk(GaitDesign("swb", [step], [swb]), math.radians(45.0), n_steps=10, omega=120.0)
    assert res.steps_completed == 10
    assert max(res.impact_losses()) < 1e-12  # psi_dot^f = 0 (Eq. 7.17): no impact
    assert abs(res.cost_of_transport()) < 1e-9
    assert res.distance == pytest.approx(10 * R_SWB * math.radians(22.5), rel=1e-6)  # rolls R beta


def test_swb_rolling_impact_stops_the_new_contact(swb) -> None:
    """Off the gait: the new rolling arc's contact point stops, momentum about it is kept."""
    step = swb_step(math.radians(22.5), 0.0)
    m = constrained_motion(swb, step, math.radians(45.0), n_samples=21)
    contact = RollingArcContact()
    rng = np.random.default_rng(7)
    model, data = swb.model, swb.data
    for _ in range(5):
        q, v = m.q[-1], m.v[-1] + 0.5 * rng.standard_normal(3)
        imp = contact.impact(swb, q, v)
        assert imp.energy_loss > 0.0
        qn, vn = contact.interchange(swb, swb, q, imp.v_plus)
        x_dot_plus = imp.base_velocity_plus[0] + swb.full_v(imp.v_plus)[0]
        # the hip moves on continuously: the relabelled (rolling) model reproduces ẋ⁺
        assert swb.full_v(vn)[0] == pytest.approx(x_dot_plus, abs=1e-10)
        qe = swb.full_q(q)
        ve_m = swb.full_v(v)
        ve_p = np.concatenate(([x_dot_plus], imp.v_plus))
        hip = swb.frame_placement(q, "hip").translation
        point = hip - np.array([0.0, 0.0, R_SWB])
        L_m = _angular_momentum_about(model, data, qe, ve_m, point)
        L_p = _angular_momentum_about(model, data, qe, ve_p, point)
        assert L_p == pytest.approx(L_m, abs=1e-10 * max(1.0, abs(L_m)))
        # the energy after the relabelling is the post-impact kinetic energy
        assert swb.energy(qn, vn) == pytest.approx(swb.energy(q, v) - imp.energy_loss, abs=1e-10)
