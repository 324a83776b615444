"""The numbers README.md and docs/ quote, computed by impctl: ``docs/numbers.toml``.

Each number has a key, a function computing it with impctl, the text it is quoted as and a
cost. The README and docs quote a number as that text followed by its tag, an HTML comment that
renders as nothing: ``G1 reaches −6.8°…+8.2°<!--#g1_within_limits_range-->``.
``tests/test_readme_numbers.py`` checks every tag against ``docs/numbers.toml`` and recomputes
the cheap numbers (seconds); the expensive ones (whole walks, reachable ranges of the
example-robot-data humanoids) are recomputed here, on demand.

Run (from the repository root)::

    PYTHONPATH=src python bench/readme_numbers.py            # compute, print, compare with the file
    PYTHONPATH=src python bench/readme_numbers.py --write    # ... and rewrite docs/numbers.toml
    PYTHONPATH=src python bench/readme_numbers.py --cheap    # only the cheap ones
    PYTHONPATH=src python bench/readme_numbers.py --write --only floor_h7_accuracy ... \
        --floor-records DIR   # the floor numbers from bench/floor_study.py --json DIR/<robot>.json

``--write`` keeps the stored value of a number it did not compute (``--cheap``, ``--only``).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
NUMBERS = ROOT / "docs" / "numbers.toml"
#: The files whose tags are checked.
DOCS = (
    "README.md",
    "docs/architecture.md",
    "docs/validation.md",
    "docs/policies.md",
    "docs/floor.md",
)


def _signed(x: float, digits: int = 1) -> str:
    """``+8.2`` / ``−6.8`` (a minus sign, as the README writes it)."""
    s = f"{x:+.{digits}f}"
    return s.replace("-", "−")


def _sci(x: float) -> str:
    """``6.4e-9`` / ``−3.5e-14``: two significant digits, the README's style."""
    mant, exp = f"{x:.1e}".split("e")
    return f"{mant}e{int(exp)}".replace("-", "−", 1) if x < 0 else f"{mant}e{int(exp)}"


# ---------------------------------------------------------------------------- computations


def _within_limits_range(name: str) -> list[float]:
    """The change of fall direction reachable within the URDF limits [deg] (``--within-limits``)."""
    from impctl.robot import load_robot
    from impctl.safe_fall.limits.within_limits import reachable_range_detail
    from impctl.safe_fall.point_foot.nominal import default_fall_direction
    from impctl.safe_fall.point_foot.online import SafeFallPlanner
    from impctl.safe_fall.run import initial_state

    robot = load_robot(name)
    q0, v0 = initial_state(robot)
    _, qA, vA = default_fall_direction(robot, q0, v0)
    rr = reachable_range_detail(SafeFallPlanner(robot), qA, vA)
    return [round(rr.min_change_deg, 4), round(rr.max_change_deg, 4)]


@functools.cache
def _scenario_metrics(scenario: str) -> dict[str, Any]:
    from impctl.runners.scenario import load_scenario, run_scenario

    result, _ = run_scenario(load_scenario(scenario))
    return result.metrics


def _walk_cost_of_transport(scenario: str, key: str = "cost_of_transport") -> float:
    """Net C_mt (Eq. 1.1) of a closed-loop walk of a scenario (10 steps; ``key``: which walk)."""
    return float(f"{_scenario_metrics(scenario)[key]:.4g}")


def _lean_at_q0(name: str) -> float:
    """The lean-line angle φ at the sidecar's initial state [deg] (Eqs. 5.3–5.4)."""
    from impctl.robot import load_robot
    from impctl.safe_fall.run import initial_state

    robot = load_robot(name)
    q0, _ = initial_state(robot)
    phi, _ = robot.lean_line_angles(q0)
    return round(math.degrees(phi), 4)


def _gait_745() -> list[float]:
    """Eq. (7.45)'s gait of the five-dof biped: a5, 𝒢, 𝒜, ℰ."""
    from impctl.gait.design import design_for_robot
    from impctl.robot import load_robot

    p = design_for_robot(load_robot("biped5"))["parameters"]
    return [round(float(p[k]), 6) for k in ("a5", "G", "A", "E")]


def _reproduce_tally() -> list[int]:
    """``viz/reproduce/report.json``: scenarios, checks within tolerance, checks, variant runs,
    misses without a recorded finding."""
    rep = json.loads((ROOT / "viz" / "reproduce" / "report.json").read_text(encoding="utf-8"))
    records = rep["scenarios"]
    n_var = sum(len(r.get("variant_runs", [])) for r in records)
    return [
        len(records),
        int(rep["checks_passed"]),
        int(rep["checks_total"]),
        n_var,
        int(rep["checks_unexplained"]),
    ]


def _tally_text(v: list[int]) -> str:
    misses = "every miss a recorded finding" if v[4] == 0 else f"{v[4]} misses without a finding"
    return f"{v[0]} scenarios, {v[1]}/{v[2]} checks within tolerance, {misses}; {v[3]} variant runs"


def _tracked_reports() -> list[str]:
    """The generated files under viz/ that git tracks (reports; figures and pages are not)."""
    out = subprocess.run(
        ["git", "ls-files", "viz"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    return sorted(p for p in out if not p.endswith(".py"))


#: Held-out falls of the floor planner's study per robot (``bench/floor_study.py``).
FLOOR_FALLS = {"humanoid7_foot": 40, "g1_29dof_rev_1_0": 20, "talos_reduced": 20, "romeo": 20}
#: A directory of ``bench/floor_study.py --json`` records, ``<robot>.json``, to read the floor
#: numbers from instead of running the study again (``--floor-records``).
FLOOR_RECORDS: Path | None = None


@functools.cache
def _floor(name: str) -> dict[str, Any]:
    """``bench/floor_study.py`` for one robot: its library built once, held-out falls replayed."""
    if FLOOR_RECORDS is not None:
        return dict(json.loads((FLOOR_RECORDS / f"{name}.json").read_text(encoding="utf-8")))
    import importlib.util

    spec = importlib.util.spec_from_file_location("floor_study", ROOT / "bench" / "floor_study.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return dict(mod.floor_study(name, falls=FLOOR_FALLS[name]))


def _held_out(name: str, measure: str = "promised") -> dict[str, Any]:
    return dict(_floor(name)["held_out"][measure])


def _floor_accuracy(name: str) -> list[float]:
    """Shares within 1° nominal and 3° under the variants of held-out falls, requests from each
    state's promise: look-up, refined, falls; the old measure (requests anywhere in the range):
    refined, the share not promised, falls."""
    h, old = _held_out(name), _held_out(name, "range")
    p = h.get("plans", {})
    shares = [
        p[w][k][f"within_{d}deg"] if p else 0.0
        for w in ("lookup", "refined")
        for k, d in (("nominal_abs_error_deg", 1), ("variants_abs_error_deg", 3))
    ]
    r = old["plans"]["refined"]
    return [
        *(round(x, 4) for x in shares),
        h["falls"],
        round(r["nominal_abs_error_deg"]["within_1deg"], 4),
        round(r["variants_abs_error_deg"]["within_3deg"], 4),
        round(old["share_not_promised"], 4),
        old["falls"],
    ]


def _floor_accuracy_text(v: list[float]) -> str:
    pc = [f"{100 * x:.0f} %" for x in (*v[:4], *v[5:8])]
    old = (
        f"requests anywhere in the library's range: {pc[4]} / {pc[5]}, {pc[6]} of them not "
        f"promised ({v[8]:.0f} falls)"
    )
    if v[4] == 0:
        return f"no held-out state is promised a landing direction; {old}"
    return (
        f"{pc[2]} within 1° nominal, {pc[3]} within 3° under the variants refined, requests "
        f"from each state's promise (look-up only {pc[0]} / {pc[1]}; {v[4]:.0f} held-out "
        f"falls); {old}"
    )


def _floor_errors(name: str) -> list[float]:
    """Median and p90 of |error| [deg], nominal and under the variants, refined plans, requests
    from each state's promise."""
    p = _held_out(name).get("plans", {}).get("refined")
    if p is None:
        return [0.0, 0.0, 0.0, 0.0]
    n, va = p["nominal_abs_error_deg"], p["variants_abs_error_deg"]
    return [round(n["median"], 3), round(n["p90"], 3), round(va["median"], 3), round(va["p90"], 3)]


def _floor_timing(name: str) -> list[float]:
    """Refinement median and p99 [ms], its median rollouts; decision p99 wall, thread CPU [µs]."""
    f = _floor(name)
    h, lk = _held_out(name), f["lookup"]
    if not h.get("falls"):  # no state promised anything: the old measure's refinements
        h = _held_out(name, "range")
    return [
        round(1e3 * h["refine_s_median"]),
        round(1e3 * h["refine_s_p99"]),
        h["refine_rollouts"]["median"],
        round(lk["p99_us"]) if lk["queries_timed"] else 0,
        round(lk["thread_cpu_p99_us"]) if lk["queries_timed"] else 0,
        round(lk["promise_p99_us"]),
    ]


def _floor_timing_text(v: list[float]) -> str:
    return (
        f"refinement median {v[0]:.0f} ms, p99 {v[1]:.0f} ms ({v[2]:.0f} rollouts); decision p99 "
        f"{v[3]:.0f} µs wall, {v[4]:.0f} µs thread CPU; the promise alone {v[5]:.0f} µs p99"
    )


def _floor_ranges(name: str) -> list[float]:
    """Nominal state's extremes; turns from the brakes-only fall without a jump of the landing
    (medians over states); library range [deg]; states whose connected stretch a jump ends
    below, above; states."""
    f = _floor(name)
    e, c, r = f["nominal_extremes_deg"], f["connected_turn_deg"], f["range_deg"]
    ends = f["connected_range_ends"]
    return [
        *(round(x, 2) for x in (*e, *c, *r)),
        ends["low"].get("jump", 0),
        ends["high"].get("jump", 0),
        f["library"]["states"],
    ]


def _floor_ranges_text(v: list[float]) -> str:
    return (
        f"extremes from the nominal state {_signed(v[0])}° / {_signed(v[1])}°; from the "
        f"brakes-only fall, turns without a jump of the landing {_signed(v[2])}° / "
        f"{_signed(v[3])}° (medians over {v[8]:.0f} states; a jump ends them in {v[6]:.0f} / "
        f"{v[7]:.0f}); library range {_signed(v[4])}°…{_signed(v[5])}° with holes"
    )


def _floor_promise(name: str) -> list[float]:
    """The promise of the held-out states: medians of its total width, lowest and highest
    change [deg] and number of intervals; the share of states promised nothing."""
    f = _floor(name)
    p, falls = f["held_out_promise"], len(f["held_out_falls"])
    none = sum(not x["promised_deg"] for x in f["held_out_falls"])
    lo, hi = p["lowest_deg_median"], p["highest_deg_median"]
    return [
        round(p["total_width_deg_median"], 2),
        round(lo if lo is not None else 0.0, 2),
        round(hi if hi is not None else 0.0, 2),
        p["intervals_median"],
        round(none / falls, 4),
    ]


def _floor_promise_text(v: list[float]) -> str:
    return (
        f"promised per held-out state (medians): {v[0]:.1f}° in all, in {v[3]:.0f} intervals "
        f"from {_signed(v[1])}° to {_signed(v[2])}°; {100 * v[4]:.0f} % of the states promised "
        "nothing"
    )


def _floor_impact(name: str) -> list[float]:
    """Peak impact force [N] and impact speed [m/s] of the planned and the default falls of the
    held-out states (requests from the promise): p10, median, p90 each, median per-fall ratio."""
    im = _held_out(name).get("impact")
    if im is None:
        return [0.0] * 14
    out: list[float] = []
    for key, digits in (("peak_force", 0), ("normal_speed", 3)):
        for who in ("planned", "default"):
            out += [round(im[key][who][q], digits) for q in ("p10", "median", "p90")]
        out.append(round(im[key]["median_ratio_planned_to_default"], 3))
    return out


def _floor_impact_text(v: list[float]) -> str:
    def kn(a: float, b: float, c: float) -> str:
        return f"{b / 1e3:.1f} kN (p10–p90 {a / 1e3:.1f}–{c / 1e3:.1f})"

    def ms(a: float, b: float, c: float) -> str:
        return f"{b:.2f} m/s ({a:.2f}–{c:.2f})"

    return (
        f"peak impact force {kn(*v[0:3])} planned, {kn(*v[3:6])} default, per-fall ratio "
        f"{v[6]:.2f}; impact speed {ms(*v[7:10])} planned, {ms(*v[10:13])} default, ratio "
        f"{v[13]:.2f}"
    )


@dataclass(frozen=True)
class Number:
    """One quoted number: how it is computed, how it is written, what it costs."""

    compute: Callable[[], Any]
    text: Callable[[Any], str]
    cheap: bool
    how: str


def _range_text(v: list[float]) -> str:
    return f"{_signed(v[0])}°…{_signed(v[1])}°"


def _floor_errors_text(v: list[float]) -> str:
    return (
        f"median {v[0]:.2f}°, p90 {v[1]:.1f}° nominal; median {v[2]:.2f}°, "
        f"p90 {v[3]:.1f}° under the variants"
    )


def _floor_numbers(prefix: str, name: str) -> dict[str, Number]:
    """The floor planner's numbers of one robot, all from one ``bench/floor_study.py`` run."""
    how = f"bench/floor_study.py --robot {name}"
    table = {
        "ranges": (_floor_ranges, _floor_ranges_text, "its library (plan defaults)"),
        "promise": (_floor_promise, _floor_promise_text, "held-out states (seed 1000)"),
        "accuracy": (
            _floor_accuracy,
            _floor_accuracy_text,
            "held-out falls (seed 1000), 8 variants",
        ),
        "errors": (_floor_errors, _floor_errors_text, "|error| of the refined plans"),
        "impact": (_floor_impact, _floor_impact_text, "landing records of the held-out falls"),
        "timing": (_floor_timing, _floor_timing_text, "time.perf_counter, 2 rollout threads"),
    }
    return {
        f"{prefix}_{key}": Number(functools.partial(f, name), text, cheap=False, how=f"{how}: {h}")
        for key, (f, text, h) in table.items()
    }


REGISTRY: dict[str, Number] = {
    "g1_within_limits_range": Number(
        lambda: _within_limits_range("g1_29dof_rev_1_0"),
        _range_text,
        cheap=False,
        how="reachable_range_detail from the sidecar's push, budget 10 x effort x 0.02 s",
    ),
    "talos_within_limits_range": Number(
        lambda: _within_limits_range("talos_reduced"),
        _range_text,
        cheap=False,
        how="reachable_range_detail from the sidecar's push, budget 10 x effort x 0.02 s",
    ),
    "biped5_walking_cmt": Number(
        lambda: _walk_cost_of_transport("biped5_walking_closed_loop"),
        _sci,
        cheap=False,
        how="metric cost_of_transport of impctl run biped5_walking_closed_loop",
    ),
    "biped5_walking_cmt_mass_error": Number(
        lambda: _walk_cost_of_transport(
            "biped5_walking_closed_loop", "cost_of_transport_mass_error"
        ),
        _sci,
        cheap=False,
        how="metric cost_of_transport_mass_error of impctl run biped5_walking_closed_loop",
    ),
    "swb_walking_cmt": Number(
        lambda: _walk_cost_of_transport("swb_walking_closed_loop"),
        _sci,
        cheap=False,
        how="metric cost_of_transport of impctl run swb_walking_closed_loop",
    ),
    **_floor_numbers("floor_h7", "humanoid7_foot"),
    **_floor_numbers("floor_g1", "g1_29dof_rev_1_0"),
    **_floor_numbers("floor_talos", "talos_reduced"),
    **_floor_numbers("floor_romeo", "romeo"),
    "humanoid7_lean_at_q0": Number(
        lambda: _lean_at_q0("humanoid7"),
        lambda v: f"φ = {v:.1f}°",
        cheap=True,
        how="Robot.lean_line_angles at Eq. (5.18)'s q0",
    ),
    "gait_7_45": Number(
        _gait_745,
        lambda v: (
            f"a5 = {_signed(v[0], 3)}, 𝒢 = {_signed(v[1], 3)}, 𝒜 = {v[2]:.3f}, ℰ = {v[3]:.3f}"
        ),
        cheap=True,
        how="impctl gait design biped5 (design_for_robot)",
    ),
    "reproduce_tally": Number(
        _reproduce_tally,
        _tally_text,
        cheap=True,
        how="viz/reproduce/report.json (written by impctl reproduce --all)",
    ),
    "viz_tracked_reports": Number(
        _tracked_reports,
        lambda v: ", ".join(f"`{p}`" for p in v),
        cheap=True,
        how="git ls-files viz, without the scripts",
    ),
}


# ---------------------------------------------------------------------------- the file


def load_numbers(path: Path = NUMBERS) -> dict[str, dict[str, Any]]:
    """The stored numbers: key -> {value, text, cheap, how}."""
    return tomllib.loads(path.read_text(encoding="utf-8"))


def _toml_value(v: Any) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v)


def render(values: dict[str, Any]) -> str:
    """The text of docs/numbers.toml for ``values`` (key -> value), in the registry's order."""
    lines = [
        "# The numbers README.md and docs/ quote, each computed by impctl.",
        "# Generated by `PYTHONPATH=src python bench/readme_numbers.py --write`: do not edit.",
        "# Quoted as `text` followed by the tag <!--#KEY--> (checked by",
        "# tests/test_readme_numbers.py, which also recomputes the cheap ones).",
    ]
    for key, num in REGISTRY.items():
        v = values[key]
        lines += [
            "",
            f"[{key}]",
            f"value = {_toml_value(v)}",
            f"text = {_toml_value(num.text(v))}",
            f"cheap = {_toml_value(num.cheap)}",
            f"how = {_toml_value(num.how)}",
        ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Compute the numbers, print them beside the stored ones; ``--write`` stores them."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="rewrite docs/numbers.toml")
    ap.add_argument("--cheap", action="store_true", help="only the cheap numbers")
    ap.add_argument("--only", nargs="+", metavar="KEY", choices=sorted(REGISTRY))
    ap.add_argument(
        "--floor-records",
        type=Path,
        metavar="DIR",
        help="read the floor numbers from DIR/<robot>.json (bench/floor_study.py --json) "
        "instead of running the study again",
    )
    args = ap.parse_args(argv)
    global FLOOR_RECORDS
    FLOOR_RECORDS = args.floor_records
    stored = load_numbers() if NUMBERS.is_file() else {}
    values = {k: v["value"] for k, v in stored.items() if k in REGISTRY}
    changed = []
    for key, num in REGISTRY.items():
        if (args.cheap and not num.cheap) or (args.only and key not in args.only):
            continue
        v = num.compute()
        old = stored.get(key, {}).get("text")
        mark = "" if old == num.text(v) else f"   (stored: {old})"
        print(f"{key}: {num.text(v)}{mark}", flush=True)
        if mark:
            changed.append(key)
        values[key] = v
    missing = sorted(set(REGISTRY) - set(values))
    if args.write:
        if missing:
            print(f"cannot write: not computed and not stored: {', '.join(missing)}")
            return 1
        NUMBERS.write_text(render(values), encoding="utf-8")
        print(f"wrote {NUMBERS.relative_to(ROOT)}")
    elif changed:
        print(f"differ from docs/numbers.toml: {', '.join(changed)} (--write to store)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
