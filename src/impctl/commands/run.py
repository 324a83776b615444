"""``impctl run SCENARIO`` and ``impctl reproduce``: the seed's simulations, seed vs. impctl.

The report (the seed-vs-impctl tables, report.json and report.md) is written by
:mod:`impctl.runners.report`.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from impctl._cli_types import bounded_int, output_path
from impctl._io import atomic_write, check_output_path, jsonable, safe_name, write_json
from impctl.errors import ImpctlError, OutputPathError, ScenarioError
from impctl.runners.report import format_checks, record_status, report_markdown, summary

__all__ = ["add_commands", "run_one", "format_checks", "record_status"]


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``run`` and ``reproduce``."""
    p = sub.add_parser(
        "run",
        help="run one scenario of the seed and compare with the seed's numbers",
        description="Run a scenario (bundled name or .toml path), print a seed-vs-impctl table; "
        "--json writes {scenario, metrics, checks}, --plot a PNG figure, --animate an HTML "
        "animation (which scenarios have one, and of what: --list; e.g. the closed-loop walks "
        "biped5_walking_closed_loop and swb_walking_closed_loop). Exit 0 when every check holds, "
        "misses as a finding recorded in the scenario file or does not apply (--set), 1 when a "
        "check misses without one or the scenario cannot run, 2 for bad input.",
    )
    p.add_argument("scenario", nargs="?", help="scenario name or .toml path")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a [params] key (TOML value), e.g. --set 'q0=[0.1, 0]'; the checks whose "
        "seed values depend on it are then reported as not applicable (n/a) and do not fail",
    )
    p.add_argument(
        "--variant",
        metavar="NAME",
        help="run the scenario's [variants.NAME] reading (its misses are reported, exit 0)",
    )
    p.add_argument("--json", type=output_path, dest="json_out")
    p.add_argument("--plot", type=output_path)
    p.add_argument("--animate", type=output_path)
    p.add_argument(
        "--list",
        action="store_true",
        help="list the bundled scenarios, each with its title and what --animate draws, and exit",
    )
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
        from impctl.runners.catalogue import scenario_lines

        print("\n".join(scenario_lines()))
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
    for flag, path in (
        ("--json", args.json_out),
        ("--plot", args.plot),
        ("--animate", args.animate),
    ):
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
    na = [c for c in checks if not c.applicable]
    if na:
        print(
            f"  not applicable (n/a): {len(na)} of {len(checks)} check(s) — the seed's numbers "
            f"are for its own {', '.join(sc.overridden)}, overridden with --set; computed, "
            "shown, not gated"
        )
    for c in checks:
        if not c.applicable:
            continue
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
    # a variant's misses are not gated, but a variant that cannot run is a failure
    broken = [f"{n} [variant {v}]" for n, v in jobs if v is not None and "error" in records[(n, v)]]
    report = summary(ordered, broken, wall)
    write_json(args.out / "report.json", report, "--out")
    text = report_markdown(ordered, report, workers)
    n_pass, n_checks = report["checks_passed"], report["checks_total"]
    n_find, failing = report["checks_findings"], report["scenarios_failed"]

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
