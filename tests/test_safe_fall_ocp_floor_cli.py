"""``impctl safe-fall ocp ROBOT --floor``: bad input in one line (exit 2), and one real solve."""

from __future__ import annotations

import json
import math
import sys

import pytest

pytest.importorskip("mujoco")
pytest.importorskip("mujoco.rollout")

from impctl.cli import main  # noqa: E402
from impctl.safe_fall.ocp import common as ocp_common  # noqa: E402

needs_crocoddyl = pytest.mark.skipif(
    not ocp_common.crocoddyl_available(), reason="crocoddyl is not installed"
)


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_floor_ocp_bad_input_is_one_line_exit_2(tmp_path, capsys):
    floor = ["safe-fall", "ocp", "humanoid7_foot", "--floor"]
    assert main([*floor, "--change", "5", "--friction", "0"]) == 2
    assert "friction" in _one_line(capsys)
    assert main([*floor, "--change", "5", "--friction", "-0.3"]) == 2
    assert "friction" in _one_line(capsys)
    assert main([*floor, "--change", "181"]) == 2
    assert "(-180, 180]" in _one_line(capsys)
    assert main([*floor, "--change", "-180"]) == 2
    assert "(-180, 180]" in _one_line(capsys)
    assert main(floor) == 2
    assert "--change C [deg], or --range" in _one_line(capsys)
    assert main([*floor, "--change", "5", "--solver", "slsqp"]) == 2
    assert "box-FDDP only" in _one_line(capsys)
    assert main([*floor, "--change", "5", "--same-peak-torque"]) == 2
    assert "--same-peak-torque" in _one_line(capsys)
    # a robot without collision geometry cannot stand on the floor
    assert main(["safe-fall", "ocp", "humanoid7", "--floor", "--change", "5"]) == 2
    assert "no <collision> geometry" in _one_line(capsys)
    # the output path is checked before any work
    out = tmp_path / "missing_dir" / "sub" / "x.json"
    out.parent.parent.write_text("a file, not a directory")
    assert main([*floor, "--change", "5", "--json", str(out)]) == 2
    assert "--json" in _one_line(capsys)


def test_floor_ocp_without_crocoddyl_names_the_install(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "crocoddyl", None)  # import crocoddyl -> ImportError
    assert main(["safe-fall", "ocp", "humanoid7_foot", "--floor", "--change", "5"]) == 2
    assert ocp_common.CROCODDYL_INSTALL in _one_line(capsys)


@needs_crocoddyl
def test_floor_ocp_refuses_a_mismatched_crocoddyl_in_one_line(monkeypatch, capsys):
    from impctl.safe_fall.ocp import pairing

    real = pairing.check_compiled_dynamics

    def mismatched(model, **kw):
        wrong = model.copy()
        wrong.gravity.linear = model.gravity.linear * 0.9  # 10 % too weak
        return real(model, **{**kw, "crocoddyl_model": wrong})

    monkeypatch.setattr(pairing, "check_compiled_dynamics", mismatched)
    assert main(["safe-fall", "ocp", "humanoid7_foot", "--floor", "--change", "5"]) == 2
    line = _one_line(capsys)
    assert "binary mismatch" in line and "pin" in line and "crocoddyl" in line


@needs_crocoddyl
@pytest.mark.slow
def test_floor_ocp_solves_replays_and_writes_the_landing_beside_the_default(tmp_path, capsys):
    out = tmp_path / "floor.json"
    args = ["safe-fall", "ocp", "humanoid7_foot", "--floor", "--change", "-20"]
    assert main([*args, "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "zero-torque fall" in text and "MuJoCo open loop" in text and "with the feedback" in text
    rec = json.loads(out.read_text())
    assert rec["request_deg"] == -20 and "range" not in rec  # no range unless asked
    assert rec["dynamics_check"]["aba_error"] <= 1e-9
    default, tracked = rec["default"], rec["tracked"]
    assert default["landed"] and tracked["landing"]["landed"]
    for key in ("com_azimuth_deg", "point_azimuth_deg", "t_impact", "body", "normal_speed",
                "peak_force", "psi_E_deg"):  # fmt: skip
        assert key in default and key in tracked["landing"]
        assert key in tracked["feedback"]["landing"]
    assert "seed" in rec["seed_psi_E_note"]
    side = tracked["beside_default"]["com_azimuth_deg"]
    assert side["open_loop"] == tracked["landing"]["com_azimuth_deg"]
    assert side["zero_torque"] == default["com_azimuth_deg"]
    assert side["feedback"] == tracked["feedback"]["landing"]["com_azimuth_deg"]
    # the replay's change is the landing's CoM azimuth from the lean direction at detection
    change = tracked["landing"]["com_azimuth_deg"] - rec["lean_direction_deg"]
    assert math.isclose((change + 180) % 360 - 180, tracked["change_deg"], abs_tol=1e-9)
    # the request turned the landing away from the zero-torque fall's, the way it was asked
    default_change = (default["com_azimuth_deg"] - rec["lean_direction_deg"] + 180) % 360 - 180
    assert rec["default_change_deg"] == pytest.approx(default_change, abs=1e-9)
    assert tracked["change_deg"] < default_change - 5.0
