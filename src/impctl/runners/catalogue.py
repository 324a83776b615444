"""The bundled scenarios at a glance: ``impctl run --list``.

One line per scenario: its name, its title (what it simulates, with the seed's section) and what
``impctl run NAME --animate OUT.html`` draws, if its runner writes an animation.
"""

from __future__ import annotations

from impctl.runners.scenario import list_scenarios, load_scenario

__all__ = ["ANIMATIONS", "scenario_lines"]

#: What each runner's ``--animate`` draws (a self-contained meshcat HTML page). A runner not
#: listed writes no animation; ``tests/test_scenario_list.py`` keeps the table in step with the
#: runners (every runner that defines an ``animate`` callable is listed, and only those).
ANIMATIONS: dict[str, str] = {
    "impctl.runners.swingup:run_pendubot_p2": "the swing-up, the robot in 3-D",
    "impctl.runners.swingup:run_acrobot_rest_to_rest": "the swing-up, the robot in 3-D",
    "impctl.runners.swingup:run_acrobot_impulsive": "the swing-up, the robot in 3-D",
    "impctl.runners.swingup:run_storage_function": "the swing-up, the robot in 3-D",
    "impctl.runners.roa:run_roa": "the supervised run from the scenario's initial state",
    "impctl.runners.safe_fall:run_safe_fall_scenario": (
        "the controlled fall beside the default fall (ghost), impulses and lean line"
    ),
    "impctl.runners.swb:run_swb_push_recovery": "the push and the recovery of the wheel biped",
    "impctl.runners.gait:run_five_dof_gait": "the designed gait walking four steps",
    "impctl.runners.walking:run_biped5_walking": "the closed-loop walk of the five-dof biped",
    "impctl.runners.walking:run_swb_walking": "the closed-loop walk of the wheel biped",
}


def scenario_lines() -> list[str]:
    """``name  title  [--animate: what]`` for every bundled scenario, sorted by name."""
    names = list_scenarios()
    width = max((len(n) for n in names), default=0)
    out = []
    for name in names:
        sc = load_scenario(name)
        what = ANIMATIONS.get(sc.runner)
        tail = f"  [--animate: {what}]" if what else ""
        out.append(f"{name:<{width}}  {sc.title}{tail}")
    return out
