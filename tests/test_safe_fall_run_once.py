"""A safe-fall run computes the default fall once and builds each of its planners once.

The README's main job (``impctl safe-fall run humanoid7 --change 20``) used to build seven
planners and integrate the default fall twice (once for the run, once for the library's
nominal fall). Counted here by wrapping the constructor and the function.
"""

from __future__ import annotations

from collections import Counter

import pytest

from impctl.robot import load_robot
from impctl.safe_fall import run as run_module
from impctl.safe_fall.point_foot import nominal
from impctl.safe_fall.point_foot.online import SafeFallPlanner
from impctl.safe_fall.run import initial_state, run_safe_fall


@pytest.fixture
def counted(monkeypatch):
    planners: Counter[tuple[bool, str, str]] = Counter()
    falls = []
    init = SafeFallPlanner.__init__

    def counting_init(self, robot, library=None, **kw):
        planners[(library is None, kw.get("metric", "invariant"), kw.get("lookup", "planes"))] += 1
        init(self, robot, library, **kw)

    fall = nominal.default_fall_direction

    def counting_fall(*args, **kw):
        falls.append(args[1:3])
        return fall(*args, **kw)

    monkeypatch.setattr(SafeFallPlanner, "__init__", counting_init)
    monkeypatch.setattr(nominal, "default_fall_direction", counting_fall)
    monkeypatch.setattr(run_module, "default_fall_direction", counting_fall)
    return planners, falls


@pytest.mark.parametrize("within_limits", [False, True])
def test_a_run_builds_each_planner_once_and_the_default_fall_once(counted, within_limits):
    planners, falls = counted
    robot = load_robot("humanoid7")
    q0, v0 = initial_state(robot)
    run = run_safe_fall(
        robot,
        q0,
        v0,
        change_deg=2.0 if within_limits else 20.0,
        samples=(16, 4),
        workers=1,
        cache=False,
        within_limits=within_limits,
    )
    assert run.metrics["desired_change_deg"] in (2.0, 20.0)
    assert len(falls) == 1, "the default fall is integrated once"
    # one planner without a library (default fall, nominal fall, limits), one on the library,
    # and the seed's and the invariant metric's nearest-state look-ups reported beside it
    assert planners == Counter(
        {
            (True, "invariant", "planes"): 1,
            (False, "invariant", "planes"): 1,
            (False, "seed", "nearest"): 1,
            (False, "invariant", "nearest"): 1,
        }
    )
