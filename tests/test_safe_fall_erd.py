"""The safe-fall planner of humanoid7 runs unchanged on a re-rooted example-robot-data robot.

Unitree G1 (``g1_29dof_rev_1_0``), re-rooted at the left toe (:mod:`impctl.robot.reroot`), waist yaw
and pitch and both shoulder pitches active, from its sidecar's push (10° forward lean, 5°/s):
the default fall, the one-brake baseline and the two-impulse-set algorithm (Sec. 5.4) with a
small library (32 floor states × 8 braking velocities). A +10° change of the fall direction is
reached within the URDF's joint velocity limits; +20° is not reached by the planner's Newton
shooting from this push (closest about +15.6°, see bench/report_erd.py), so it is not asserted.
"""

from __future__ import annotations

import math

import pytest

from impctl._paths import example_robot_data_dir
from impctl.robot.loading import load_rerooted
from impctl.safe_fall.run import initial_state, run_safe_fall

pytestmark = pytest.mark.skipif(
    example_robot_data_dir() is None, reason="example-robot-data is not installed"
)


def test_g1_changes_its_fall_direction_by_10_degrees_within_velocity_limits() -> None:
    robot = load_rerooted("g1_29dof_rev_1_0")
    q0, v0 = initial_state(robot)
    run = run_safe_fall(robot, q0, v0, change_deg=10.0, samples=(32, 8), cache=False)
    m = run.metrics
    assert m["library_size"] > 0
    assert math.isfinite(m["psi_default_deg"])
    # the controlled fall lands 10° away from the default one (shooting correction on)
    assert abs(m["change_deg"] - 10.0) < 1.0
    assert abs(m["error_deg"]) < 1.0
    labels = [e["label"] for e in m["impulses"]]
    assert labels == ["first set", "braking set"]
    # every active velocity after and the jumps stay within the URDF's velocity limits
    assert m["exceeds_velocity_limits"] is False
    limits = m["velocity_limits_rad_s"]
    for ev in m["impulses"]:
        for v, lim in zip(ev["active_velocity_after_rad_s"], limits):
            assert abs(v) <= lim
    # the controlled fall differs from the default one, and the baseline is a different fall too
    assert abs(m["psi_final_deg"] - m["psi_default_deg"]) > 5.0
    assert m["online_decision_us"] is not None and m["online_decision_us"] > 0.0
