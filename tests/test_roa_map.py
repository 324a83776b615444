"""ROA maps (beyond the seed, Ch. 4): intervals, slice, Monte-Carlo volume, Dask path, CLI."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from impctl.errors import RoaMapError
from impctl.roa.maps import evaluate_states, roa_slice, roa_volume, sublevel_check
from impctl.roa.statistics import (
    enlargement_interval_bootstrap,
    enlargement_interval_delta,
    enlargement_ratio,
    wilson_interval,
)
from impctl.runners.roa_map import map_setup, spec_from_scenario


@pytest.fixture(scope="module")
def pendubot_spec():
    return spec_from_scenario("roa_pendubot_1", stabilized_V_tol=1e-3, t_end=20.0, max_step=0.03)


def test_wilson_interval_known_value():
    # 5 of 10: Wilson 95 % interval (0.2366, 0.7634)
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4)
    assert hi == pytest.approx(0.7634, abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0
    with pytest.raises(RoaMapError):
        wilson_interval(0, 0)


def test_enlargement_delta_interval_paired():
    # independent-looking counts: interval brackets the ratio, symmetric on the log scale
    lo, hi = enlargement_interval_delta(20, 60, 20, 200)
    assert lo < 3.0 < hi
    assert math.log(hi / 3.0) == pytest.approx(math.log(3.0 / lo))
    # positive correlation (every baseline success is a supervised success) narrows it
    lo_ind, hi_ind = enlargement_interval_delta(20, 60, 6, 200)
    assert hi / lo < hi_ind / lo_ind
    assert all(math.isnan(x) for x in enlargement_interval_delta(0, 5, 0, 10))


def test_enlargement_bootstrap_brackets_estimate():
    rng = np.random.default_rng(3)
    base = rng.random(300) < 0.1
    sup = base | (rng.random(300) < 0.3)
    o = np.c_[base, sup]
    r = sup.sum() / base.sum()
    lo, hi = enlargement_interval_bootstrap(o, n_boot=2000, rng_seed=1)
    assert lo < r < hi
    assert (lo, hi) == enlargement_interval_bootstrap(o, n_boot=2000, rng_seed=1)
    with pytest.raises(RoaMapError):
        enlargement_interval_bootstrap(np.zeros((0, 2), bool))


def test_scenario_initial_state_outcome(pendubot_spec):
    # Sec. 4.4.1.3: the linear controller alone fails from this state, the supervisor succeeds
    p = pendubot_spec["params"]
    assert evaluate_states(pendubot_spec, [p["q0"] + p["v0"]]) == [(False, True)]


def test_stop_level_is_invariant(pendubot_spec):
    chk = sublevel_check(pendubot_spec, 1e-3, n=200)
    assert chk["fraction_Vdot_negative"] == 1.0


def test_volume_tiny_box(pendubot_spec):
    setup = map_setup("roa_pendubot_1", pendubot_spec)
    lo, hi = setup.box(pendubot_spec)
    calls = []
    vol = roa_volume(
        pendubot_spec, lo, hi, 4, rng_seed=2, workers=0, progress=lambda d, t: calls.append((d, t))
    )
    assert vol.outcomes.shape == (4, 2)
    assert vol.baseline_fraction == vol.outcomes[:, 0].mean()
    for f, (a, b) in (
        (vol.baseline_fraction, vol.baseline_ci),
        (vol.supervised_fraction, vol.supervised_ci),
    ):
        assert a <= f <= b
    assert calls[-1] == (4, 4)
    assert vol.box_volume == pytest.approx(np.prod(hi - lo))
    d = vol.as_dict()
    json.dumps(d)
    assert d["supervised_volume"] == pytest.approx(vol.supervised_fraction * vol.box_volume)
    assert vol.both_fraction <= min(vol.baseline_fraction, vol.supervised_fraction)


def test_slice_shapes_and_errors(pendubot_spec):
    setup = map_setup("roa_pendubot_1", pendubot_spec)
    sl = roa_slice(
        pendubot_spec,
        setup.base(pendubot_spec),
        (2, 3),
        (-0.6, -0.3),
        (0.1, 0.2),
        (2, 1),
        workers=0,
        progress=lambda d, t: None,
    )
    assert sl.baseline.shape == (1, 2) and sl.supervised.shape == (1, 2)
    with pytest.raises(RoaMapError):
        roa_slice(pendubot_spec, setup.base(pendubot_spec), (2, 2), (0, 1), (0, 1))
    with pytest.raises(RoaMapError):
        roa_volume(pendubot_spec, [0, 0, 0, 0], [1, -1, 1, 1], 3)
    with pytest.raises(RoaMapError):
        roa_volume(pendubot_spec, [0] * 4, [0.1] * 4, 1, scheduler="localhost:8786")
    with pytest.raises(RoaMapError):
        spec_from_scenario("acrobot_swingup_impulsive")


def test_dask_path_matches_local(pendubot_spec):
    distributed = pytest.importorskip("dask.distributed")
    states = [[1.5, 0.05, 0.2, -0.1], [1.45, 0.1, -0.5, 0.3]]
    local = evaluate_states(pendubot_spec, states)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        vol = roa_volume(
            pendubot_spec,
            [1.4, 0.0, -0.5, -0.1],
            [1.5, 0.1, 0.2, 0.3],
            2,
            rng_seed=7,
            scheduler=cluster.scheduler_address,
            batch=1,
            progress=lambda d, t: None,
        )
    ref = roa_volume(
        pendubot_spec,
        [1.4, 0.0, -0.5, -0.1],
        [1.5, 0.1, 0.2, 0.3],
        2,
        rng_seed=7,
        workers=0,
        progress=lambda d, t: None,
    )
    assert np.array_equal(vol.outcomes, ref.outcomes)
    assert len(local) == 2


def _parser():
    from impctl.commands.roa import add_commands

    p = argparse.ArgumentParser()
    add_commands(p.add_subparsers())
    return p


def test_cli_roa_map(tmp_path, capsys):
    out = tmp_path / "m.json"
    png = tmp_path / "m.png"
    args = _parser().parse_args(
        [
            "roa-map",
            "pendubot",
            "--grid",
            "2",
            "--samples",
            "2",
            "--workers",
            "0",
            "--slice-half-width",
            "0.2,0.2",
            "--json",
            str(out),
            "--plot",
            str(png),
        ]
    )
    assert args.func(args) == 0
    d = json.loads(out.read_text())
    assert d["scenario"] == "roa_pendubot_1"
    assert len(d["slice"]["baseline"]) == 2 and d["volume"]["n"] == 2
    assert png.stat().st_size > 1000
    assert "enlargement" in capsys.readouterr().out


def test_cli_bad_input():
    from impctl.commands.roa import resolve_case
    from impctl.errors import RoaCliError

    assert resolve_case("acrobot") == "roa_acrobot_1"
    with pytest.raises(RoaCliError, match="no region-of-attraction case"):
        resolve_case("no_such_robot")
    args = _parser().parse_args(["roa-map", "pendubot", "--box", "0.1,0.1", "--workers", "0"])
    with pytest.raises(RoaCliError, match="needs 4 half-widths"):
        args.func(args)


def test_enlargement_ratio_is_undefined_when_neither_controller_stabilises():
    """0/0 is not an infinite gain: nan, which the command line reports as undefined."""
    assert enlargement_ratio(4, 10) == 2.5
    assert enlargement_ratio(0, 3) == math.inf
    assert math.isnan(enlargement_ratio(0, 0))
    assert enlargement_ratio(5, 0) == 0.0


def test_cli_says_undefined_when_no_sample_is_stabilised(capsys):
    """A box far outside both regions: the command line says so instead of printing inf."""
    args = _parser().parse_args(
        [
            "roa-map",
            "pendubot",
            "--grid",
            "0",
            "--samples",
            "4",
            "--box",
            "3,3,30,30",
            "--t-end",
            "0.5",
            "--workers",
            "0",
        ]
    )
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "enlargement undefined: neither controller stabilised any sample" in out
    assert "inf" not in out
