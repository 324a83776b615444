"""The floor model in which every body pushes; the landing at the first non-foot impact."""

from __future__ import annotations

import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
rollout = pytest.importorskip("mujoco.rollout")

from conftest import cached_robot  # noqa: E402
from impctl.errors import ContactModelError  # noqa: E402
from impctl.safe_fall.floor.landing import landing_directions, landing_of, state_of  # noqa: E402
from impctl.safe_fall.floor.mujoco_model import build_contact_model, placed_on_floor  # noqa: E402
from impctl.safe_fall.run import initial_state  # noqa: E402

DT = 1e-3  # [s]


def _default_fall(name: str, seconds: float = 1.6):
    robot = cached_robot(name)
    cm = build_contact_model(robot, every_body_pushes=True, timestep=DT)
    q, v = initial_state(robot)
    d = placed_on_floor(cm, q, v)
    s0 = state_of(cm, d)
    n = round(seconds / DT)
    states, sens = rollout.rollout(
        cm.model, mujoco.MjData(cm.model), s0[None], np.zeros((1, n, cm.model.nu))
    )
    return robot, cm, s0, states[0], sens[0]


def test_default_fall_of_humanoid7_foot_lands_on_its_torso_in_the_lean_plane():
    """The seed's initial state leans in a vertical plane: the landing lies in it (Eq. 5.18)."""
    robot, cm, s0, states, sens = _default_fall("humanoid7_foot")
    land = landing_of(cm, s0, states, sens, math.radians(90.0))
    assert land.landed and land.body == "torso"
    psi0 = math.degrees(robot.lean_line_angles(initial_state(robot)[0])[1])
    assert land.com_azimuth_deg == pytest.approx(psi0, abs=0.05)
    assert land.point_azimuth_deg == pytest.approx(psi0, abs=0.05)
    assert abs(land.impact_point[2]) < 3e-3  # on the floor plane
    assert 0.3 < land.t_impact < 1.5 and land.normal_speed > 0 and land.peak_force > 0
    assert np.allclose(land.pivot, 0.0, atol=1e-6)
    # the batch reader agrees with the record
    psi, k = landing_directions(cm, sens[None], land.pivot)
    assert math.degrees(psi[0]) == pytest.approx(land.com_azimuth_deg, abs=1e-9)
    assert k[0] * DT == pytest.approx(land.t_impact)


def test_landing_comes_before_the_seeds_end_angle():
    """The torso meets the floor before φ̄_E = 90°: ψ(φ̄_E) is not reached before the impact."""
    robot, cm, s0, states, sens = _default_fall("humanoid7_foot")
    land = landing_of(cm, s0, states, sens, math.radians(90.0))
    c = cm.com_sensor
    rel = sens[:, c : c + 3] - sens[:, c + 3 : c + 6]
    phi = np.degrees(np.arctan2(np.hypot(rel[:, 0], rel[:, 1]), rel[:, 2]))
    k = round(land.t_impact / DT)
    assert 45.0 < phi[k] < 80.0


def test_every_body_pushes_no_geom_sinks_into_the_floor():
    robot = cached_robot("humanoid7_foot")
    cm = build_contact_model(robot, every_body_pushes=True, timestep=DT)
    assert not cm.detector_geoms and {link for _, link in cm.body_geoms} == {
        "shank",
        "thigh",
        "torso",
        "arms",
    }
    assert cm.foot_links == ("foot",)  # the shank, fixed to the foot, is not sole
    q, v = initial_state(robot)
    d = placed_on_floor(cm, q, v)
    deepest, touched = 0.0, set()
    for _ in range(round(1.6 / DT)):
        mujoco.mj_step(cm.model, d)
        for i in range(d.ncon):
            deepest = min(deepest, float(d.contact[i].dist))
            touched |= {int(d.contact[i].geom1), int(d.contact[i].geom2)}
    assert deepest > -5e-3  # [m]
    assert {g for g, _ in cm.body_geoms} & touched  # a body, not only the foot, pushed


def test_double_support_robot_stands_on_both_feet_with_fitted_soles():
    robot = cached_robot("talos_reduced")
    cm = build_contact_model(robot, every_body_pushes=True, timestep=DT)
    assert cm.foot_links == ("leg_left_6_link", "leg_right_6_link")
    for sole in cm.soles:  # thin boxes at the bottom of the foot meshes, not the bounding box
        assert sole["kind"] == "fitted" and 2 * sole["half_size"][2] <= 0.011
        assert 0.15 < 2 * sole["half_size"][0] < 0.3
    q, v = initial_state(robot)
    d = placed_on_floor(cm, q, v)
    for _ in range(50):
        mujoco.mj_step(cm.model, d)
    links = dict(cm.foot_geoms)
    on_floor = {
        links[g]
        for i in range(d.ncon)
        for g in (d.contact[i].geom1, d.contact[i].geom2)
        if g in links
    }
    assert on_floor == {"leg_left_6_link", "leg_right_6_link"}


def test_landing_needs_the_pushing_model():
    robot = cached_robot("humanoid7_foot")
    cm = build_contact_model(robot, detectors=False)
    with pytest.raises(ContactModelError, match="every_body_pushes"):
        landing_directions(cm, np.zeros((1, 2, 1)), np.zeros(3))
    with pytest.raises(ContactModelError, match="exclude"):
        build_contact_model(robot, every_body_pushes=True, pinned=True)
