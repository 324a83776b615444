"""``impctl safe-fall run``'s summary: what a limit flag refers to, and a miss reported as one."""

from __future__ import annotations

import math
from types import SimpleNamespace

from impctl.cli import main
from impctl.commands.safe_fall.run import _summary, missed_by

R = math.radians


def _metrics(**over):
    m = {
        "robot": "g1",
        "psi_default_deg": -80.0,
        "psi_baseline_deg": -78.0,
        "baseline_change_deg": 2.0,
        "psi_final_deg": -75.45,
        "desired_change_deg": 5.0,
        "change_deg": 4.55,
        "error_deg": -0.45,
        "within_limits": True,
        "tolerance_deg": 0.5,
        "realisation": "ideal",
        "velocity_limits_rad_s": [R(100.0), R(100.0)],
        "impulses": [
            {  # the jump is within the limits, the velocity after it is not
                "label": "first set",
                "phi_deg": 30.0,
                "impulse_Nms": [0.1, -0.2],
                "active_velocity_jump_rad_s": [R(60.0), R(-20.0)],
                "active_velocity_after_rad_s": [R(130.0), R(-20.0)],
                "exceeds_velocity_limits": True,
            },
            {
                "label": "braking set",
                "phi_deg": 70.0,
                "impulse_Nms": [0.1, 0.1],
                "active_velocity_jump_rad_s": [R(-50.0), R(10.0)],
                "active_velocity_after_rad_s": [R(10.0), R(5.0)],
                "exceeds_velocity_limits": False,
            },
        ],
        "online_decision_us": 30.0,
        "online_decision_warm_us": 20.0,
        "refine_ms": 10.0,
        "library_size": 100,
    }
    m.update(over)
    return m


def test_the_limit_mark_says_it_is_the_velocity_after_the_set():
    text = _summary(_metrics())
    first = next(line for line in text.splitlines() if "first set" in line)
    assert "exceeds the URDF velocity limits +-(100, 100) deg/s: velocities after it +130" in first
    assert "its jumps" not in first  # the printed jumps are within the limits
    braking = next(line for line in text.splitlines() if "braking set" in line)
    assert "exceeds" not in braking


def test_a_landing_within_the_tolerance_says_so():
    m = _metrics()
    assert missed_by(m) is None
    assert "within the 0.5 deg tolerance of --within-limits" in _summary(m)


def test_a_landing_beyond_the_tolerance_is_a_miss():
    m = _metrics(change_deg=4.3, error_deg=-0.7)
    assert missed_by(m) == 0.7
    assert "MISSED: beyond the 0.5 deg tolerance of --within-limits" in _summary(m)
    assert missed_by(_metrics(error_deg=-0.7, realisation="high-gain")) is None
    assert missed_by(_metrics(error_deg=-9.0, tolerance_deg=None)) is None  # --no-refine


def test_the_command_exits_1_on_a_miss_after_writing_its_outputs(tmp_path, monkeypatch, capsys):
    import impctl.safe_fall.run as sf_run

    m = _metrics(change_deg=4.3, error_deg=-0.7)
    monkeypatch.setattr(sf_run, "run_safe_fall", lambda *a, **k: SimpleNamespace(metrics=m))
    out = tmp_path / "fall.json"
    rc = main(["safe-fall", "run", "humanoid7", "--change", "5", "--json", str(out)])
    assert rc == 1 and out.is_file()
    err = capsys.readouterr().err.strip()
    assert err == (
        "impctl: the fall misses the requested change +5.00 deg by 0.70 deg, beyond the plan's "
        "0.5 deg tolerance"
    )


def test_an_unreached_direction_is_said_as_changes_with_what_to_try():
    """As on a quadruped stance: absolute directions only, before; now the change and a hint."""
    from impctl.errors import UnreachableTargetError
    from impctl.safe_fall.point_foot.nominal import change_not_reached

    exc = UnreachableTargetError("fall direction -47.62 deg not reached", closest=-47.87)
    out = change_not_reached("go2", R(-52.62), 5.0, exc)
    text = str(out)
    assert "requested change of fall direction +5.00 deg is not reached" in text
    assert "the closest found is a change of +4.75 deg, 0.25 deg short" in text
    assert "try --change +4.7" in text and "--state FILE" in text  # towards 0, not past +4.75
    assert out.closest == -47.87 and abs(out.closest_change - 4.75) < 1e-9


def test_an_unreachable_change_of_humanoid7_names_the_closest_change():
    import pytest

    from impctl.errors import UnreachableTargetError
    from impctl.robot.loading import load_robot
    from impctl.safe_fall.point_foot.nominal import nominal_fall
    from impctl.safe_fall.run import initial_state

    robot = load_robot("humanoid7")
    q0, v0 = initial_state(robot)
    with pytest.raises(
        UnreachableTargetError, match=r"change of fall direction \+170\.00 deg"
    ) as ei:
        nominal_fall(robot, q0, v0, 170.0)
    assert ei.value.closest_change is not None and ei.value.closest_change < 170.0
    inside = math.trunc(ei.value.closest_change * 10) / 10
    assert f"try --change {inside:+.1f}" in str(ei.value)


def test_the_command_refuses_an_unreachable_change_in_one_line_naming_the_change(tmp_path, capsys):
    out = tmp_path / "fall.json"
    rc = main(["safe-fall", "run", "humanoid7", "--change", "170", "--json", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and not out.exists()
    assert err.startswith("impctl: humanoid7: the requested change of fall direction +170.00")
    assert "\n" not in err and "try --change" in err
