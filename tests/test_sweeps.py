"""Realisable impulses under a peak-torque cap and Sec. 3.3.3 tuning (beyond the seed)."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from impctl.errors import SweepError
from impctl.hybrid import ActiveVelocityTarget, Guard
from impctl.robot import load_robot
from impctl.runners.sweeps import (
    SaturatedImpulses,
    _run,
    format_cap_table,
    peak_torque_sweep,
    tune_impulsive_pumping,
)
from impctl.simulate import simulate
from impctl.swingup.holding import effective_inertia


class _KickOnce:
    """Zero torque; at t = 0.1 s requests the active velocity 2 rad/s (one impulse)."""

    phase = "free"

    def __init__(self) -> None:
        self.kicked = False
        self.reset_done: list[tuple[float, float]] = []

    def torque(self, t, q, v):
        return np.zeros(1)

    def guards(self):
        return [] if self.kicked else [Guard("kick", lambda t, q, v: t - 0.1, +1)]

    def on_guard(self, name, t, q, v):
        self.kicked = True
        return [ActiveVelocityTarget([2.0], "kick")]

    def on_reset_done(self, t, q, v):
        self.reset_done.append((t, float(v[1])))


def test_saturated_impulse_holds_cap_and_reaches_target():
    robot = load_robot("acrobot")
    q0, v0 = np.array([-np.pi / 2, 0.0]), np.zeros(2)
    cap = 50.0
    inner = _KickOnce()
    ctrl = SaturatedImpulses(robot, inner, cap=cap, gain=1e4, tol=1e-3)
    tr = simulate(robot, ctrl, q0, v0, 0.5)
    imp = np.array([p == "impulse" for p in tr.phase])
    assert imp.any()
    assert np.max(np.abs(tr.tau[imp])) <= cap + 1e-9
    assert np.isclose(np.max(np.abs(tr.tau[imp])), cap)  # saturated at the start
    (rec,) = ctrl.records
    assert not rec.timed_out and rec.final_error <= 1e-3 + 1e-9
    # the wrapped controller learns of the impulse once, at its end, with v_a at the target
    assert len(inner.reset_done) == 1
    t_done, va = inner.reset_done[0]
    assert t_done == pytest.approx(0.1 + rec.duration)
    assert va == pytest.approx(2.0, abs=1e-3)
    # duration ≈ m Δv / cap (momentum of the active joint; m the effective inertia, Eq. 3.11)
    m = effective_inertia(robot, q0)
    assert 0.7 < rec.duration / (m * 2.0 / cap) < 1.3


_IDEAL_VS_SATURATED: dict[str, dict] = {}


def _ideal_and_saturated() -> tuple[dict, dict]:
    if not _IDEAL_VS_SATURATED:
        _IDEAL_VS_SATURATED["ideal"] = _run("acrobot_swingup_impulsive", {"impulses": "ideal"})
        _IDEAL_VS_SATURATED["sat"] = _run(
            "acrobot_swingup_impulsive", {"impulses": "saturated", "impulse_cap_Nm": math.inf}
        )
    return _IDEAL_VS_SATURATED["ideal"], _IDEAL_VS_SATURATED["sat"]


def test_unbounded_cap_approaches_ideal_swingup():
    """Pumping impulses and the brake at the potential maximum (the first four) match."""
    ideal, sat = _ideal_and_saturated()
    assert sat["n_impulse_timeouts"] == 0
    assert sat["max_impulse_duration_s"] < 2e-3
    assert sat["impulse_labels"][:4] == ideal["impulse_labels"][:4]
    assert sat["impulse_times_s"][:4] == pytest.approx(ideal["impulse_times_s"][:4], rel=0.01)


@pytest.mark.xfail(
    strict=True,
    reason=(
        "the swing-up time is discontinuous near the ideal run: after the rest-to-rest brake at "
        "t = 6.60 s, |E - E_des| is 0.10017 J (ideal) vs 0.09983 J (high gain k = 1e6) against "
        "delta = 0.1 J, so the ideal run needs two more maneuvers: 8.036 s (8 maneuvers; k = 1e7 "
        "gives 8.036 s too) vs 7.790 s (6; k = 1e5, 1e6, and the saturated k = 1e4 run: 7.778 s)"
    ),
)
def test_unbounded_cap_swingup_time_matches_ideal():
    ideal, sat = _ideal_and_saturated()
    assert sat["swingup_time_s"] == pytest.approx(ideal["swingup_time_s"], rel=0.01)


def test_saturated_swingup_respects_cap():
    cap = 10 * 18.29  # 10× the ideal run's max continuous torque
    m = _run("acrobot_swingup_impulsive", {"impulses": "saturated", "impulse_cap_Nm": cap})
    assert m["n_impulses"] >= 5
    assert m["max_impulse_peak_torque_Nm"] <= cap + 1e-9
    assert m["n_impulse_timeouts"] == 0
    assert m["max_impulse_duration_s"] > 0.01  # finite-length impulses, not jumps


def test_bad_saturation_arguments():
    robot = load_robot("acrobot")
    with pytest.raises(SweepError):
        SaturatedImpulses(robot, _KickOnce(), cap=0.0)
    with pytest.raises(SweepError):
        peak_torque_sweep(["pendubot_p2_swingup"], (10.0, -1.0), workers=1)
    with pytest.raises(SweepError):
        tune_impulsive_pumping(0, workers=1)


@pytest.mark.slow
def test_peak_torque_sweep_one_scenario():
    rows = peak_torque_sweep(["pendubot_p2_swingup"], (10.0,), workers=1)
    assert [r["mode"] for r in rows] == ["ideal", "high-gain", "saturated", "saturated"]
    tau_c = rows[0]["max_continuous_torque_Nm"]
    capped = rows[-1]
    assert capped["cap_Nm"] == pytest.approx(10 * tau_c)
    assert capped["max_impulse_peak_torque_Nm"] <= capped["cap_Nm"] + 1e-9
    assert rows[2]["max_impulse_peak_torque_Nm"] > capped["cap_Nm"]  # ∞ cap: unsaturated
    table = format_cap_table(rows)
    assert len(table.splitlines()) == len(rows) + 2


def test_the_cap_table_shows_a_run_that_never_swung_up_as_no_time():
    """A run that never swings up has no swing-up time (NaN in the row): the table says so
    with a dash, as for a missing value, not with the word "nan"."""
    row = {
        "scenario": "pendubot_p2_swingup",
        "mode": "saturated",
        "factor": 5.0,
        "cap_Nm": 15.3,
        "swingup_time_s": math.nan,
        "stabilized": False,
        "max_impulse_peak_torque_Nm": 4.5,
        "max_continuous_torque_Nm": math.nan,
        "n_impulse_timeouts": 2,
    }
    line = format_cap_table([row]).splitlines()[-1]
    assert "nan" not in line.lower()
    assert line.split("|")[4].strip() == "—" and "False" in line


def test_tuning_includes_seed_point():
    res = tune_impulsive_pumping(1, rng_seed=0, workers=1, n_refine=0)
    assert len(res["trials"]) == 2
    s0 = res["seed_point"]
    assert (s0["lam"], s0["gamma_deg"], s0["alpha_deg"], s0["v_first"]) == (2.5, 60.0, 5.0, 3.0)
    ref = _run("acrobot_swingup_impulsive", {})
    assert s0["swingup_time_s"] == pytest.approx(ref["swingup_time_s"])
    if res["best"] is not None:
        assert res["best"]["max_continuous_torque_Nm"] <= 12.5
    assert res["n_admissible"] == sum(
        1
        for t in res["trials"]
        if t.get("stabilized") and t.get("max_continuous_torque_Nm", math.inf) <= 12.5
    )


def test_cli_sweep_parser(tmp_path, capsys):
    from impctl.commands.sweeps import add_commands
    from impctl.errors import SweepCliError

    p = argparse.ArgumentParser()
    add_commands(p.add_subparsers())
    args = p.parse_args(["sweep", "peak-torque", "pendubot_p2_swingup", "--factors", "x"])
    with pytest.raises(SweepCliError):
        args.func(args)
    out = tmp_path / "t.json"
    args = p.parse_args(
        ["sweep", "tune", "--trials", "1", "--refine", "0", "--workers", "1", "--json", str(out)]
    )
    assert args.func(args) == 0
    assert "seed point" in capsys.readouterr().out
    assert len(json.loads(out.read_text())["trials"]) == 2


def test_the_sweep_refuses_a_gain_too_low_to_be_impulsive(capsys):
    """k = 1 1/s was accepted and made a sweep of minutes whose "impulses" last seconds; the
    sweep takes the safe fall's range of k."""
    from impctl.cli import main

    assert main(["sweep", "peak-torque", "--gain", "7"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "10 ≤ x ≤ 1e+06" in err[0], err
