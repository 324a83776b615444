"""``impctl run SCENARIO`` and ``impctl reproduce``: the seed's simulations, seed vs. impctl.

Over 400 lines: `impctl run` and `impctl reproduce` with its report writer; the report writer
(`_report_markdown`, `_variant_markdown`) is to move to `runners/report.py`.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import TYPE_CHECKING, Any

from impctl._cli_types import bounded_int, output_path
from impctl._io import atomic_write, check_output_path, jsonable, safe_name, write_json
from impctl.errors import ImpctlError, OutputPathError, ScenarioError

if TYPE_CHECKING:
    from impctl.runners.scenario import Check

__all__ = ["add_commands", "run_one", "format_checks", "record_status"]


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``run`` and ``reproduce``."""
    p = sub.add_parser(
        "run",
        help="run one scenario of the seed and compare with the seed's numbers",
        description="Run a scenario (bundled name or .toml path), print a seed-vs-impctl table; "
        "--json writes {scenario, metrics, checks}, --plot a PNG figure, --animate an HTML "
        "animation. Exit 0 when every check holds or misses as a finding recorded in the "
        "scenario file, 1 when a check misses without one or the scenario cannot run, 2 for bad "
        "input.",
    )
    p.add_argument("scenario", nargs="?", help="scenario name or .toml path")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a [params] key (TOML value), e.g. --set 'q0=[0.1, 0]'",
    )
    p.add_argument(
        "--variant",
        metavar="NAME",
        help="run the scenario's [variants.NAME] reading (its misses are reported, exit 0)",
    )
    p.add_argument("--json", type=output_path, dest="json_out")
    p.add_argument("--plot", type=output_path)
    p.add_argument("--animate", type=output_path)
    p.add_argument("--list", action="store_true", help="list the bundled scenarios and exit")
    p.add_argument(
        "--help-params",
        action="store_true",
        help="list the scenario's declared parameters (type, unit, valid range, value) and exit",
    )
    p.set_defaults(func=_run)
    r = sub.add_parser(
        "reproduce",
        help="run many scenarios and write DIR/report.md and DIR/report.json",
        description="Run scenarios and their [variants] in parallel (progress on stderr) and "
        "write DIR/report.md, DIR/report.json and DIR/<scenario>.png figures. Exit 1 if a "
        "check of a default reading fails without a recorded finding or a scenario cannot run.",
    )
    r.add_argument("names", nargs="*", help="scenario names (default with --all: every one)")
    r.add_argument("--all", action="store_true", help="every bundled scenario")
    r.add_argument("--out", type=output_path, required=True, help="output directory")
    r.add_argument(
        "--workers",
        type=bounded_int(1, 1024),
        default=min(2, os.cpu_count() or 1),
        help="worker processes, 1 or more (at most the machine's cores are started)",
    )
    r.add_argument("--no-figures", action="store_true")
    r.set_defaults(func=_reproduce)


def format_checks(name: str, checks: list[Check]) -> str:
    """A seed-vs-impctl table; a miss shows as ``finding`` (recorded) or ``FAIL`` (not)."""
    lines = [f"{name}", f"  {'metric':<34} {'seed':>14} {'impctl':>14}  {'rule':<22} ok  source"]
    for c in checks:

        def fmt(x: Any) -> str:
            if isinstance(x, float):
                return f"{x:.6g}"
            s = str(x)
            return s if len(s) <= 14 else s[:13] + "…"

        lines.append(
            f"  {c.metric:<34} {fmt(c.seed):>14} {fmt(c.value):>14}  {c.rule:<22} "
            f"{_mark(c.passed, c.finding is not None)}   {c.source}"
        )
    return "\n".join(lines)


def _mark(passed: bool, finding: bool) -> str:
    if passed:
        return "✓" if not finding else "✓ (stale finding)"
    return "✗ finding" if finding else "✗ FAIL"


def run_one(
    name: str,
    overrides: list[str] | None = None,
    out_dir: str | None = None,
    figures: bool = True,
    variant: str | None = None,
) -> dict[str, Any]:
    """Run one scenario (or one of its variants); returns the JSON record.

    The figure is written into ``out_dir`` (default readings only).
    """
    from impctl.runners.scenario import apply_overrides, load_scenario, run_scenario, with_variant

    sc = load_scenario(name)
    if variant is not None:
        sc = with_variant(sc, variant)
        figures = False
    if overrides:
        sc = apply_overrides(sc, overrides)
    t0 = time.perf_counter()
    result, checks = run_scenario(sc)
    rec = {
        "scenario": sc.name,
        "title": sc.title,
        "metrics": jsonable(result.metrics),
        "checks": [c.as_dict() for c in checks],
        "notes": result.notes,
        "seconds": time.perf_counter() - t0,
    }
    if variant is not None:
        rec["variant"] = variant
        rec["description"] = sc.variants[variant]["description"]
    else:
        rec["variants"] = sorted(sc.variants)
    if out_dir and figures and result.plot is not None:
        png = Path(out_dir) / f"{safe_name(sc.name)}.png"  # never outside out_dir
        try:
            atomic_write(png, result.plot, "figure")
            rec["figure"] = png.name
        except Exception as exc:  # noqa: BLE001 - a figure must not sink the report
            rec["figure_error"] = f"{type(exc).__name__}: {exc}"
    rec["_checks"] = checks
    return rec


def _run(args: argparse.Namespace) -> int:
    from impctl.runners.scenario import list_scenarios

    if args.list:
        print("\n".join(list_scenarios()))
        return 0
    from impctl.runners.scenario import (
        RunResult,
        apply_overrides,
        check,
        load_scenario,
        unexplained_failures,
        validate_params,
        with_variant,
    )

    if args.scenario is None:
        raise ScenarioError("give a scenario name; bundled: " + ", ".join(list_scenarios()))
    sc = load_scenario(args.scenario)
    if args.help_params:
        from impctl.runners.params import declaration_for, format_params

        decl = declaration_for(sc.runner)
        if decl is None:
            raise ScenarioError(f"scenario {sc.name!r}: runner {sc.runner} declares no parameters")
        print(f"{sc.name}: parameters of {sc.runner} (value: this scenario's, else the default)")
        print(format_params(decl, sc.params))
        return 0
    if args.variant is not None:
        sc = with_variant(sc, args.variant)
    sc = apply_overrides(sc, args.set)
    for flag, path in (("--json", args.json_out), ("--plot", args.plot),
                       ("--animate", args.animate)):
        if path is not None:
            check_output_path(path, flag)  # refuse a bad path before the run, not after
    # A scenario that cannot run (missing runner, a runner that crashes) is a failure (exit 1),
    # not bad input of the user (exit 2): one line, no traceback.
    try:
        runner = sc.resolve_runner()
    except ScenarioError as exc:
        print(f"impctl: scenario {sc.name} cannot run: {exc}", file=sys.stderr)
        return 1
    validate_params(sc)
    try:
        result = runner(sc.params, sc)
    except ImpctlError:
        raise
    except Exception as exc:  # noqa: BLE001 - a crashing runner is reported as a failed run
        print(
            f"impctl: scenario {sc.name} cannot run: runner {sc.runner} raised "
            f"{type(exc).__name__}: {exc}",
            file=sys.stderr,
        )
        return 1
    if not isinstance(result, RunResult):
        print(
            f"impctl: scenario {sc.name} cannot run: {sc.runner} is not a scenario runner "
            f"(it returned {type(result).__name__}, not a RunResult)",
            file=sys.stderr,
        )
        return 1
    checks = check(sc, result.metrics)
    if sc.variant is not None:
        print(f"{sc.title}, variant {sc.variant}: {sc.variants[sc.variant]['description']}")
    else:
        print(f"{sc.title}")
    print(format_checks(sc.name, checks))
    for c in checks:
        if c.finding is not None and not c.passed:
            ev = c.finding["evidence"]
            print(f"  finding {c.metric}: {c.finding['reason']} (evidence: {ev})")
        elif c.finding is not None:
            print(f"  stale finding {c.metric}: the check holds now; remove the finding")
    for n in result.notes:
        print(f"  note: {n}")
    if args.json_out:
        write_json(
            args.json_out,
            {
                "scenario": sc.name,
                "metrics": result.metrics,
                "checks": [c.as_dict() for c in checks],
            },
            "--json",
        )
        print(f"wrote {args.json_out}")
    if args.plot:
        if result.plot is None:
            raise ScenarioError(f"scenario {sc.name} has no figure")
        atomic_write(args.plot, result.plot, "--plot")
        print(f"wrote {args.plot}")
    if args.animate:
        if result.animate is None:
            raise ScenarioError(f"scenario {sc.name} has no animation")
        atomic_write(args.animate, result.animate, "--animate")
        print(f"wrote {args.animate}")
    failed = unexplained_failures(checks)
    if sc.variant is not None:
        if failed:
            print(
                f"  variant {sc.variant} misses (an alternative reading, not gated): "
                + ", ".join(c.metric for c in failed)
            )
        return 0
    if failed:
        print(
            f"impctl: {len(failed)} check(s) of {sc.name} fail without a recorded finding: "
            + ", ".join(c.metric for c in failed),
            file=sys.stderr,
        )
        return 1
    return 0


def _worker(name: str, out: str, figures: bool, variant: str | None = None) -> dict[str, Any]:
    try:
        rec = run_one(name, out_dir=out, figures=figures, variant=variant)
        rec.pop("_checks", None)
        return rec
    except ImpctlError as exc:
        return {"scenario": name, "error": str(exc), "checks": [], "metrics": {}}
    except Exception as exc:  # noqa: BLE001 - one failing scenario must not hide the others
        return {
            "scenario": name,
            "error": f"{type(exc).__name__}: {exc}",
            "checks": [],
            "metrics": {},
        }


def _variants_of(name: str) -> list[str]:
    from impctl.runners.scenario import load_scenario

    try:
        return sorted(load_scenario(name).variants)
    except ImpctlError:
        return []  # the default run reports the error


def record_status(rec: Mapping[str, Any]) -> str:
    """``"error"`` (could not run), ``"fail"`` (a miss without a finding), ``"findings"``, ``"ok"``.

    A scenario without any check counts as ``"error"``: "0/0 checks" proves nothing.
    """
    if "error" in rec or not rec.get("checks"):
        return "error"
    checks = rec["checks"]
    if any(not c["passed"] and not c.get("finding") for c in checks):
        return "fail"
    if any(not c["passed"] for c in checks):
        return "findings"
    return "ok"


def _reproduce(args: argparse.Namespace) -> int:
    from impctl.runners.scenario import list_scenarios

    names = list_scenarios() if args.all else list(args.names)
    if not names:
        raise ScenarioError("give scenario names or --all; bundled: " + ", ".join(list_scenarios()))
    known = set(list_scenarios())
    for n in names:
        if n not in known and not n.endswith(".toml"):
            raise ScenarioError(
                f"unknown scenario {n!r}; bundled scenarios are: " + ", ".join(sorted(known))
            )
    from impctl.runners.scenario import load_scenario

    for n in names:  # a malformed scenario file is bad input (exit 2), refused before any run
        load_scenario(n)
    if args.workers < 1:
        raise ScenarioError(f"--workers {args.workers}: give 1 or more worker processes")
    workers = min(args.workers, os.cpu_count() or 1, len(names))
    _output_dir(args.out)
    t0 = time.perf_counter()
    records: dict[tuple[str, str | None], dict[str, Any]] = {}
    jobs: list[tuple[str, str | None]] = [(n, None) for n in names]
    jobs += [(n, v) for n in names for v in _variants_of(n)]
    with ProcessPoolExecutor(max_workers=workers) as ex:
        futs = {
            ex.submit(_worker, n, str(args.out), not args.no_figures, v): (n, v) for n, v in jobs
        }
        for k, fut in enumerate(as_completed(futs), 1):
            rec = fut.result()
            rec["status"] = record_status(rec)
            n, v = futs[fut]
            records[(n, v)] = rec
            if v is None:
                label, state = n, rec["status"]
            else:  # an alternative reading: its misses are reported, not gated
                n_ok = sum(c["passed"] for c in rec["checks"])
                label = f"{n} [variant {v}]"
                state = "error" if "error" in rec else f"{n_ok}/{len(rec['checks'])} checks"
            sys.stderr.write(
                f"[{k}/{len(jobs)}] {label}: {state} ({rec.get('seconds', 0):.1f} s)\n"
            )
    wall = time.perf_counter() - t0
    ordered = [records[(n, None)] for n in names]
    for r, n in zip(ordered, names):
        r["variant_runs"] = [records[(m, v)] for m, v in jobs if v is not None and m == n]
    n_checks = sum(len(r["checks"]) for r in ordered)
    n_pass = sum(c["passed"] for r in ordered for c in r["checks"])
    n_find = sum(1 for r in ordered for c in r["checks"] if not c["passed"] and c.get("finding"))
    failing = [r["scenario"] for r in ordered if r["status"] in ("fail", "error")]
    # a variant's misses are not gated, but a variant that cannot run is a failure
    failing += [
        f"{n} [variant {v}]" for n, v in jobs if v is not None and "error" in records[(n, v)]
    ]
    report = {
        "wall_seconds": wall,
        "scenarios": ordered,
        "checks_passed": n_pass,
        "checks_total": n_checks,
        "checks_findings": n_find,
        "checks_unexplained": n_checks - n_pass - n_find,
        "scenarios_failed": failing,
    }
    write_json(args.out / "report.json", report, "--out")
    text = _report_markdown(ordered, n_pass, n_checks, n_find, failing, wall, workers)

    def _write(p: Path) -> None:
        p.write_text(text, encoding="utf-8")

    atomic_write(args.out / "report.md", _write, "--out")
    print(
        f"{n_pass}/{n_checks} checks within tolerance, {n_find} recorded findings, "
        f"{len(failing)} scenario(s) failing; wrote {args.out / 'report.md'} "
        f"and report.json ({wall:.1f} s)"
    )
    if failing:
        print("impctl: failing scenarios: " + ", ".join(failing), file=sys.stderr)
        return 1
    return 0


def _report_markdown(
    ordered: list[dict[str, Any]],
    n_pass: int,
    n_checks: int,
    n_find: int,
    failing: list[str],
    wall: float,
    workers: int,
) -> str:
    """report.md: the seed-vs-impctl table of every scenario and every miss with its reason."""
    lines = [
        "# impctl reproduce: seed vs. impctl",
        "",
        f"{len(ordered)} scenarios, {n_pass}/{n_checks} checks within tolerance, "
        f"{n_find} misses recorded as findings, {n_checks - n_pass - n_find} unexplained; "
        f"{len(failing)} scenario(s) failing"
        + (f" ({', '.join(failing)})" if failing else "")
        + f"; {wall:.1f} s wall time on {workers} workers.",
        "",
        "A *finding* is a seed claim that impctl does not reproduce, recorded with its reason and "
        "the test that proves it in the scenario file (`[findings.<metric>]`). A miss without a "
        "finding (`✗ FAIL`) fails `impctl run` and `impctl reproduce`.",
        "",
    ]
    for r in ordered:
        lines.append(f"## {r['scenario']}" + (f" — {r.get('title', '')}" if r.get("title") else ""))
        if "error" in r:
            lines += ["", f"**cannot run** (a failure): {r['error']}", ""]
            continue
        if not r["checks"]:
            lines += ["", "**no checks** (a failure: nothing is compared with the seed)", ""]
            continue
        lines += [
            "",
            "| metric | seed | impctl | rule | ok | source |",
            "|---|---|---|---|---|---|",
        ]
        for c in r["checks"]:
            lines.append(
                f"| {c['metric']} | {c['seed']} | {_short(c['impctl'])} | {c['rule']} | "
                f"{_mark(c['passed'], bool(c.get('finding')))} | {c['source']} |"
            )
        misses = [c for c in r["checks"] if not c["passed"]]
        if misses:
            lines += ["", "Misses:", ""]
            for c in misses:
                f = c.get("finding")
                if f:
                    extra = "".join(
                        f"; {k}: {v}" for k, v in f.items() if k not in ("reason", "evidence")
                    )
                    lines.append(
                        f"- `{c['metric']}` (finding): {f['reason']}{extra} "
                        f"(evidence: `{f['evidence']}`)"
                    )
                else:
                    lines.append(f"- `{c['metric']}` **FAIL**: no finding recorded for this miss")
        stale = [c for c in r["checks"] if c["passed"] and c.get("finding")]
        for c in stale:
            lines.append(f"- `{c['metric']}`: recorded as a finding but holds now (stale)")
        for n in r.get("notes", []):
            lines.append(f"\n> {n}")
        for vr in r.get("variant_runs", []):
            lines += _variant_markdown(r, vr)
        if r.get("figure"):
            lines.append(f"\n![{r['scenario']}]({r['figure']})")
        lines.append("")
    return "\n".join(lines) + "\n"


def _variant_markdown(default: Mapping[str, Any], vr: Mapping[str, Any]) -> list[str]:
    """The checks of one alternative reading, beside the default's outcome."""
    name = vr.get("variant") or "?"
    lines = ["", f"**Alternative reading `{name}`**: {vr.get('description', '')}"]
    if "error" in vr:
        return lines + ["", f"cannot run: {vr['error']}"]
    base = {c["metric"]: c for c in default.get("checks", [])}
    lines += [
        "",
        "| metric | seed | impctl (variant) | ok (variant) | impctl (default) | ok (default) |",
        "|---|---|---|---|---|---|",
    ]
    for c in vr["checks"]:
        d = base.get(c["metric"], {})
        lines.append(
            f"| {c['metric']} | {c['seed']} | {_short(c['impctl'])} | "
            f"{'✓' if c['passed'] else '✗'} | {_short(d.get('impctl'))} | "
            f"{'✓' if d.get('passed') else '✗'} |"
        )
    n_v = sum(c["passed"] for c in vr["checks"])
    n_d = sum(c["passed"] for c in default.get("checks", []))
    lines.append(
        f"\n{n_v}/{len(vr['checks'])} checks within tolerance with `{name}`, "
        f"{n_d}/{len(default.get('checks', []))} with the default reading."
    )
    return lines


def _output_dir(out: Path) -> None:
    """Create the report directory ``--out`` (one missing level at a time) or refuse it."""
    text = str(out)
    if not text.strip():
        raise OutputPathError("--out: empty path; give a directory")
    if out.is_dir():
        probe = out / "report.json"
        check_output_path(probe, "--out")
        return
    if out.exists() or out.is_symlink():
        raise OutputPathError(f"--out {text}: exists and is not a directory")
    check_output_path(out, "--out")  # parent chain, length, permissions
    try:
        out.mkdir(parents=True)
    except OSError as exc:
        raise OutputPathError(f"--out {text}: cannot create ({exc.strerror})") from exc


def _short(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:.6g}"
    s = str(x)
    return s if len(s) < 60 else s[:57] + "…"
